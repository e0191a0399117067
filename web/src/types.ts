/** Shapes of the participant API (see docs/contracts.md and issue 5). */

export type ObjectId = string;
export type Expression = 'sad' | 'antenna_wag' | 'happy_arms' | 'head_nod';
export type Phase = 'trial' | 'questionnaire' | 'done';

export interface StudyObject {
  id: ObjectId;
  label: string;
  key: string;
}

export interface LikertItem {
  id: string;
  text: string;
}

export interface Study {
  slug: string;
  title: string;
  consent_text: string;
  instructions_text: string;
  debrief_text: string;
  caption: boolean;
  objects: StudyObject[];
  questionnaires: { sam: boolean; likert: boolean; comments: boolean };
  likert_items: LikertItem[];
}

export interface Prompt {
  iteration: number;
  word: string;
  audio_url: string;
}

export interface Outcome {
  iteration: number;
  reward: 1 | -1;
  expression: Expression;
  sound_url: string;
}

export interface SessionState {
  session_id: string;
  study: Study;
  consented: boolean;
  phase: Phase;
  iteration: number;
  prompt: Prompt | null;
  last_outcome: Outcome | null;
  completion_code: string | null;
}

export interface JoinReply {
  session_token: string;
  session_id: string;
  condition_hidden: boolean;
}

export interface GiveReply extends Outcome {
  next: Prompt | null;
  ended: boolean;
}

export type SamDimension = 'valence' | 'arousal' | 'dominance';
export type SamAnswers = Record<SamDimension, number>;

export interface QuestionnaireAnswers {
  sam?: SamAnswers;
  likert?: Record<string, number>;
  comments?: string;
}
