import { describe, expect, it } from 'vitest';
import { EMPTY_PROGRESS, nextQuestionnaireStep, parseProgress, pendingOf, screenFor, type LocalProgress, type PageRuntime } from '../src/flow';
import type { Study } from '../src/types';
import { server, study } from './support';

const fresh: PageRuntime = { audioUnlocked: false, feedbackPlaying: false };
const unlocked: PageRuntime = { audioUnlocked: true, feedbackPlaying: false };
const read: LocalProgress = { ...EMPTY_PROGRESS, instructionsDone: true };

describe('screenFor', () => {
  it('waits for the server', () => {
    expect(screenFor(null, EMPTY_PROGRESS, fresh)).toBe('loading');
  });

  it('walks consent, instructions, tap to start, trial', () => {
    expect(screenFor(server({ consented: false }), EMPTY_PROGRESS, fresh)).toBe('consent');
    expect(screenFor(server(), EMPTY_PROGRESS, fresh)).toBe('instructions');
    expect(screenFor(server(), read, fresh)).toBe('start');
    expect(screenFor(server(), read, unlocked)).toBe('trial');
  });

  it('asks for a tap again after a reload mid-trial, but never repeats the instructions', () => {
    const midway = server({ iteration: 6, last_outcome: { iteration: 5, reward: 1, expression: 'head_nod', sound_url: '/s' } });
    expect(screenFor(midway, EMPTY_PROGRESS, fresh)).toBe('start');
    expect(screenFor(midway, EMPTY_PROGRESS, unlocked)).toBe('trial');
  });

  it('keeps showing the last feedback before the questionnaire', () => {
    const ended = server({ phase: 'questionnaire', prompt: null });
    expect(screenFor(ended, read, { audioUnlocked: true, feedbackPlaying: true })).toBe('trial');
    expect(screenFor(ended, read, unlocked)).toBe('sam');
  });

  it('resumes the questionnaire at the saved step, skipping disabled ones', () => {
    const q = server({ phase: 'questionnaire', prompt: null });
    expect(screenFor(q, { ...read, questionnaireStep: 'likert' }, fresh)).toBe('likert');
    const noSam = server({ phase: 'questionnaire', prompt: null, study: { ...study, questionnaires: { sam: false, likert: true, godspeed: false, comments: true } } });
    expect(screenFor(noSam, read, fresh)).toBe('likert');
    expect(screenFor(noSam, { ...read, questionnaireStep: 'sam' }, fresh)).toBe('likert');
    const none = server({ phase: 'questionnaire', prompt: null, study: { ...study, questionnaires: { sam: false, likert: false, godspeed: false, comments: false } } });
    expect(screenFor(none, read, fresh)).toBe('finish');
  });

  it('opens a programme session on its home screen, once, before consent', () => {
    const programme = { session: 2, of: 3, status: 'due' as const, due: '2026-12-17', next_due: '2026-12-19', calendar_url: '/c', language: 'en' };
    const first = server({ consented: false, programme });
    expect(screenFor(first, EMPTY_PROGRESS, fresh)).toBe('home');
    expect(screenFor(first, { ...EMPTY_PROGRESS, homeDone: true }, fresh)).toBe('consent');
    const midway = server({ iteration: 4, programme, last_outcome: { iteration: 3, reward: 1, expression: 'head_nod', sound_url: '/s' } });
    expect(screenFor(midway, EMPTY_PROGRESS, fresh)).toBe('start');
    expect(screenFor(server({ phase: 'done', programme }), EMPTY_PROGRESS, fresh)).toBe('debrief');
  });

  it('gives a retention probe the trial screen, after consent and the instructions', () => {
    const probing = server({ iteration: 0, phase: 'probe', prompt: null, probe: { probe: 1, of: 2, word: 'baba', audio_url: '/b' } });
    expect(screenFor({ ...probing, consented: false }, EMPTY_PROGRESS, fresh)).toBe('consent');
    expect(screenFor(probing, EMPTY_PROGRESS, fresh)).toBe('instructions');
    expect(screenFor(probing, read, unlocked)).toBe('trial');
  });

  it('shows the debrief once done, whatever this browser remembers', () => {
    expect(screenFor(server({ phase: 'done', completion_code: 'ABC' }), EMPTY_PROGRESS, fresh)).toBe('debrief');
    expect(screenFor(server({ phase: 'done', consented: false }), read, unlocked)).toBe('debrief');
  });
});

describe('questionnaire steps', () => {
  it('go SAM, Likert, comments, then finish', () => {
    expect(nextQuestionnaireStep(study, null)).toBe('sam');
    expect(nextQuestionnaireStep(study, 'sam')).toBe('likert');
    expect(nextQuestionnaireStep(study, 'likert')).toBe('comments');
    expect(nextQuestionnaireStep(study, 'comments')).toBe('finish');
    expect(nextQuestionnaireStep({ ...study, questionnaires: { sam: true, likert: true, godspeed: false, comments: false } }, 'likert')).toBe('finish');
  });
});

describe('parseProgress', () => {
  it('restores saved drafts and tolerates junk', () => {
    const saved = JSON.stringify({ instructionsDone: true, questionnaireStep: 'likert', sam: { valence: 4 }, likert: { appearance: 2 }, comments: 'hi' });
    expect(parseProgress(saved)).toEqual({ homeDone: false, instructionsDone: true, questionnaireStep: 'likert', sam: { valence: 4 }, likert: { appearance: 2 }, godspeed: {}, godspeedPage: 0, comments: 'hi' });
    expect(parseProgress('{not json')).toEqual(EMPTY_PROGRESS);
    expect(parseProgress(JSON.stringify({ questionnaireStep: 'nope' })).questionnaireStep).toBeNull();
    expect(parseProgress(null)).toEqual(EMPTY_PROGRESS);
  });

  it('restores a Godspeed draft and its step', () => {
    const saved = JSON.stringify({ questionnaireStep: 'godspeed', godspeed: { animacy_1: 5 }, godspeedPage: 2 });
    const progress = parseProgress(saved);
    expect(progress.questionnaireStep).toBe('godspeed');
    expect(progress.godspeedPage).toBe(2);
    expect(progress.godspeed).toEqual({ animacy_1: 5 });
    expect(parseProgress(JSON.stringify({ godspeed: 'junk' })).godspeed).toEqual({});
  });
});

describe('with Godspeed', () => {
  const godspeed: Study = { ...study, questionnaires: { sam: true, likert: true, godspeed: true, comments: true } };

  it('comes after the Likert items and before the comments', () => {
    expect(nextQuestionnaireStep(godspeed, 'likert')).toBe('godspeed');
    expect(nextQuestionnaireStep(godspeed, 'godspeed')).toBe('comments');
    expect(nextQuestionnaireStep({ ...godspeed, questionnaires: { sam: false, likert: false, godspeed: true, comments: false } }, null)).toBe('godspeed');
  });

  it('is resumed at after a reload, and skipped when the study does not ask it', () => {
    const q = server({ phase: 'questionnaire', prompt: null, study: godspeed });
    expect(screenFor(q, { ...read, questionnaireStep: 'godspeed' }, fresh)).toBe('godspeed');
    const without = server({ phase: 'questionnaire', prompt: null });
    expect(screenFor(without, { ...read, questionnaireStep: 'godspeed' }, fresh)).toBe('sam');
  });
});

describe('pendingOf', () => {
  const probe = { probe: 2, of: 3, word: 'baba', audio_url: '/b' };

  it('is the waiting probe before any training prompt, keyed apart from the trials', () => {
    const pending = pendingOf(server({ iteration: 0, phase: 'probe', prompt: null, probe }));
    expect(pending).toMatchObject({ key: 'probe 2', probe: { number: 2, of: 3 }, word: 'baba', spoken_by_robot: false });
    expect(pendingOf(server({}))).toMatchObject({ key: 'trial 1', probe: null, iteration: 1, word: 'nana' });
    expect(pendingOf(server({ prompt: null, probe: null }))).toBeNull();
  });

  it('leaves the word to the robot at the table when it says it, for a probe as for a trial', () => {
    expect(pendingOf(server({ iteration: 0, phase: 'probe', prompt: null, probe: { ...probe, spoken_by_robot: true } }))?.spoken_by_robot).toBe(true);
    expect(pendingOf(server({ prompt: { iteration: 1, word: 'nana', audio_url: '/a', spoken_by_robot: true } }))?.spoken_by_robot).toBe(true);
  });
});
