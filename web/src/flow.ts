/**
 * Which screen to show: a pure function of the server's session state, what this
 * browser remembers (localStorage) and what only this page load knows. Reloading
 * at any point recomputes the same screen, so nothing is repeated or skipped.
 */
import type { SamAnswers, SessionState, Study } from './types';

export type QuestionnaireStep = 'sam' | 'likert' | 'godspeed' | 'comments';
const QUESTIONNAIRE_STEPS: QuestionnaireStep[] = ['sam', 'likert', 'godspeed', 'comments'];

export type Screen =
  | 'loading'
  | 'home'
  | 'consent'
  | 'instructions'
  | 'start'
  | 'trial'
  | QuestionnaireStep
  | 'finish'
  | 'debrief';

/** Saved per session in localStorage: pre-trial progress and questionnaire drafts. */
export interface LocalProgress {
  /** A programme session's home screen (session k of n, next visit, calendar) was left with Start. */
  homeDone: boolean;
  instructionsDone: boolean;
  questionnaireStep: QuestionnaireStep | null;
  sam: Partial<SamAnswers>;
  likert: Record<string, number>;
  godspeed: Record<string, number>;
  /** The Godspeed page shown (one per series), from 0. */
  godspeedPage: number;
  comments: string;
}

/** Lost on reload, by nature: audio must be unlocked again by a tap on every page load. */
export interface PageRuntime {
  audioUnlocked: boolean;
  /** The last trial's feedback is still being shown, even if the server moved on. */
  feedbackPlaying: boolean;
}

export const EMPTY_PROGRESS: LocalProgress = {
  homeDone: false,
  instructionsDone: false,
  questionnaireStep: null,
  sam: {},
  likert: {},
  godspeed: {},
  godspeedPage: 0,
  comments: '',
};

export function questionnaireSteps(study: Study): QuestionnaireStep[] {
  return QUESTIONNAIRE_STEPS.filter((step) => study.questionnaires[step]);
}

/** The step after `step`, or 'finish' when the answers are ready to submit. */
export function nextQuestionnaireStep(study: Study, step: QuestionnaireStep | null): QuestionnaireStep | 'finish' {
  const steps = questionnaireSteps(study);
  const index = step === null ? -1 : steps.indexOf(step);
  return steps[index + 1] ?? 'finish';
}

/** Trials already under way (on this or another device) mean the instructions were read. */
function trialsStarted(server: SessionState): boolean {
  return server.last_outcome !== null || server.iteration > 1;
}

function questionnaireScreen(server: SessionState, local: LocalProgress): Screen {
  const steps = questionnaireSteps(server.study);
  if (local.questionnaireStep && steps.includes(local.questionnaireStep)) return local.questionnaireStep;
  return steps[0] ?? 'finish';
}

export function screenFor(server: SessionState | null, local: LocalProgress, page: PageRuntime): Screen {
  if (!server) return 'loading';
  if (server.phase === 'done') return 'debrief';
  if (server.programme && !local.homeDone && !trialsStarted(server)) return 'home';
  if (!server.consented) return 'consent';
  if (server.phase === 'questionnaire') {
    return page.feedbackPlaying ? 'trial' : questionnaireScreen(server, local);
  }
  if (!local.instructionsDone && !trialsStarted(server)) return 'instructions';
  if (!page.audioUnlocked) return 'start';
  return 'trial';
}

/** Restore saved progress, tolerating missing or old fields. */
export function parseProgress(raw: string | null): LocalProgress {
  if (!raw) return { ...EMPTY_PROGRESS };
  try {
    const data = JSON.parse(raw) as Partial<LocalProgress>;
    return {
      homeDone: data.homeDone === true,
      instructionsDone: data.instructionsDone === true,
      questionnaireStep: isStep(data.questionnaireStep) ? data.questionnaireStep : null,
      sam: typeof data.sam === 'object' && data.sam ? data.sam : {},
      likert: typeof data.likert === 'object' && data.likert ? data.likert : {},
      godspeed: typeof data.godspeed === 'object' && data.godspeed ? data.godspeed : {},
      godspeedPage: typeof data.godspeedPage === 'number' ? data.godspeedPage : 0,
      comments: typeof data.comments === 'string' ? data.comments : '',
    };
  } catch {
    return { ...EMPTY_PROGRESS };
  }
}

function isStep(value: unknown): value is QuestionnaireStep {
  return QUESTIONNAIRE_STEPS.includes(value as QuestionnaireStep);
}

/** What waits for an object: a training trial's prompt or a retention probe (which gets no feedback). */
export interface Pending {
  /** Unique within the session: which prompt a spoken word or a reaction time belongs to. */
  key: string;
  probe: { number: number; of: number } | null;
  iteration: number;
  word: string;
  audio_url: string;
  spoken_by_robot: boolean;
}

export function pendingOf(server: SessionState | null): Pending | null {
  if (server?.probe) {
    const p = server.probe;
    return { key: `probe ${p.probe}`, probe: { number: p.probe, of: p.of }, iteration: 0, word: p.word, audio_url: p.audio_url, spoken_by_robot: p.spoken_by_robot ?? false };
  }
  const prompt = server?.prompt;
  if (!prompt) return null;
  return { key: `trial ${prompt.iteration}`, probe: null, iteration: prompt.iteration, word: prompt.word, audio_url: prompt.audio_url, spoken_by_robot: prompt.spoken_by_robot ?? false };
}
