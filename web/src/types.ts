/**
 * Shapes of the BabbleLab API (participant, admin and dashboard), generated from the server's
 * OpenAPI document by `make docs` (python -m babblelab.server.typescript). Do not edit by hand:
 * change the pydantic models in src/babblelab/server/ and regenerate.
 */

/** How a body the screen can draw plays the four expressions: the keyframes of its retargeting file, which are the ones the body plays on the table. */
export interface BodyView {
  view: "reachy" | "reachy-mini";
  /** The body whose retargeted expressions these are (browser: the shared files). */
  body: string;
  /** Each joint's [low, high] degrees. */
  limits: Record<string, number[]>;
  /** sad, happy_arms, head_nod and antenna_wag. */
  expressions: Record<string, GestureOut>;
}

/** Over every session, each ended one's last MAR carried forward. */
export interface CarriedCurve {
  iteration: number[];
  mean: (number | null)[];
  sd: (number | null)[];
  ci95_low: (number | null)[];
  ci95_high: (number | null)[];
  /** Sessions already ended at each iteration. */
  n_ended: number[];
}

export interface DashboardSession {
  session_id: string;
  participant: string;
  condition: string;
  /** The condition's feedback kind (dot, nondot, common). */
  feedback: string | null;
  pilot: boolean;
  status: string;
  /** The trials are over (a session_ended event), whatever the status says. */
  finished: boolean;
  /** Answered trials. */
  iteration: number;
  /** The code the participant was shown at the end. */
  completion_code: string | null;
  created_at: string;
  ended_at: string | null;
}

export interface DashboardSessions {
  study: string;
  title: string;
  /** Sessions per participant of the study's training programme; 1 for a one-off study. */
  programme_sessions: number;
  sessions: DashboardSession[];
}

export interface DashboardStudy {
  slug: string;
  title: string;
  /** ISO 8601 time the study was created. */
  created_at: string;
  conditions: string[];
  /** Every session, pilot ones included. */
  sessions: number;
  pilot: number;
  /** Sessions whose trials are over (a session_ended event). */
  finished: number;
  /** sessions − finished. */
  running: number;
}

export interface ErrorResponse {
  detail: string;
}

export interface EventOut {
  seq: number;
  type: string;
  data: Record<string, unknown>;
  at: string;
}

export interface GestureOut {
  name: string;
  /** Seconds. */
  duration: number;
  /** The first (t = 0) names every joint the expression moves. */
  keyframes: KeyframeOut[];
}

export interface GiveRequest {
  /** The pending prompt's iteration. */
  iteration: number;
  /** Id of the object given. */
  object: string;
  /** Optional base64 PNG (or a data: URL) of the robot's view. */
  image?: string | null;
  /** Optional client-measured time from the prompt to the choice (ms). */
  reaction_time_ms?: number | null;
}

export interface GiveResponse {
  iteration: number;
  /** +1 when the object satisfied the robot's need, else -1. */
  reward: 1 | -1;
  expression: "sad" | "happy_arms" | "head_nod" | "antenna_wag";
  sound_url: string;
  /** The next prompt, or null when the session has ended. */
  next: Prompt | null;
  ended: boolean;
}

export interface GodspeedAnswers {
  /** Fake (1) to Natural (5) */
  anthropomorphism_1: number;
  /** Machinelike (1) to Humanlike (5) */
  anthropomorphism_2: number;
  /** Unconscious (1) to Conscious (5) */
  anthropomorphism_3: number;
  /** Artificial (1) to Lifelike (5) */
  anthropomorphism_4: number;
  /** Moving rigidly (1) to Moving elegantly (5) */
  anthropomorphism_5: number;
  /** Dead (1) to Alive (5) */
  animacy_1: number;
  /** Stagnant (1) to Lively (5) */
  animacy_2: number;
  /** Mechanical (1) to Organic (5) */
  animacy_3: number;
  /** Artificial (1) to Lifelike (5) */
  animacy_4: number;
  /** Inert (1) to Interactive (5) */
  animacy_5: number;
  /** Apathetic (1) to Responsive (5) */
  animacy_6: number;
  /** Dislike (1) to Like (5) */
  likeability_1: number;
  /** Unfriendly (1) to Friendly (5) */
  likeability_2: number;
  /** Unkind (1) to Kind (5) */
  likeability_3: number;
  /** Unpleasant (1) to Pleasant (5) */
  likeability_4: number;
  /** Awful (1) to Nice (5) */
  likeability_5: number;
  /** Incompetent (1) to Competent (5) */
  perceived_intelligence_1: number;
  /** Ignorant (1) to Knowledgeable (5) */
  perceived_intelligence_2: number;
  /** Irresponsible (1) to Responsible (5) */
  perceived_intelligence_3: number;
  /** Unintelligent (1) to Intelligent (5) */
  perceived_intelligence_4: number;
  /** Foolish (1) to Sensible (5) */
  perceived_intelligence_5: number;
  /** Anxious (1) to Relaxed (5) */
  perceived_safety_1: number;
  /** Agitated (1) to Calm (5) */
  perceived_safety_2: number;
  /** Quiescent (1) to Surprised (5) */
  perceived_safety_3: number;
}

export interface GodspeedItemInfo {
  id: string;
  /** Id of the item's series. */
  series: string;
  /** Anchor of score 1. */
  left: string;
  /** Anchor of score 5. */
  right: string;
}

export interface GodspeedSeriesInfo {
  id: string;
  name: string;
  /** What the participant rates in this series (a heading for its items). */
  prompt: string;
}

export interface InviteOut {
  participant: string;
  /** Shown only now; only its hash is stored. */
  code: string;
  join_url: string;
}

export interface InviteRequest {
  count?: number;
  label?: string;
  pilot?: boolean;
  /** A programme participant's e-mail address, for session reminders only (with count 1). Kept apart from the research data, never exported, deleted on withdrawal and when the programme is over. */
  email?: string | null;
}

export interface InviteResponse {
  invites: InviteOut[];
}

export interface JoinRequest {
  /** Code of a personal link created by an admin. */
  invite?: string | null;
  /** The recruitment panel's participant id (the study's recruitment.id_param, e.g. Prolific's PROLIFIC_PID). Stored, never sent back to a participant. */
  external_id?: string | null;
  /** Other URL parameters the study keeps (recruitment.keep_params), e.g. STUDY_ID. */
  params?: Record<string, string>;
  /** Token of an admin-made preview link. */
  preview?: string | null;
}

export interface JoinResponse {
  /** Bearer token of the new session (≥128 bits); keep it secret. null when a programme participant comes back before their next session is due, or after the programme: nothing was opened, and programme says when to come back. */
  session_token: string | null;
  session_id: string | null;
  /** Set for a participant of a training programme. */
  programme?: ProgrammeInfo | null;
  /** The condition is never sent to the participant. */
  condition_hidden?: true;
}

export interface KeyframeOut {
  /** Seconds from the start of the expression. */
  t: number;
  /** Joint angles in degrees; a joint left out holds its previous value. */
  joints: Record<string, number>;
}

export interface LikertAnswers {
  /** 1 to 5 (a JSON integer) */
  reaction_wanted: number;
  /** 1 to 5 (a JSON integer) */
  visual_wanted: number;
  /** 1 to 5 (a JSON integer) */
  audible_wanted: number;
  /** 1 to 5 (a JSON integer) */
  response_unwanted: number;
  /** 1 to 5 (a JSON integer) */
  appearance: number;
}

export interface LikertItem {
  id: string;
  text: string;
}

export interface LivePrompt {
  iteration: number;
  word: string;
  /** The need the robot expressed for this prompt. */
  need: string | null;
}

export interface LiveTrial {
  iteration: number;
  need: string;
  word: string;
  object: string;
  reward: number;
  expression: "sad" | "happy_arms" | "head_nod" | "antenna_wag";
}

export interface LiveView {
  session_id: string;
  participant: string;
  condition: string;
  pilot: boolean;
  status: string;
  study: string;
  needs: string[];
  vocabulary: string[];
  /** Homeostatic level of each need, in needs' order. */
  levels: number[];
  /** Q values: rows are needs, columns the vocabulary. */
  q: number[][];
  mar: number[];
  rewards: number[];
  iteration: number;
  prompt: LivePrompt | null;
  ended: boolean;
  end_reason: string | null;
  policy: string;
  perception: string;
  /** The last finished trials, newest first. */
  expressions: LiveTrial[];
  /** The newest event this view was built from. */
  last_event_id: number;
}

export interface LoginRequest {
  username: string;
  password: string;
}

export interface LoginResponse {
  token: string;
  token_type?: "bearer";
  expires_at: string;
}

/** Over the sessions still running at each iteration. */
export interface MarCurve {
  iteration: number[];
  mean: (number | null)[];
  sd: (number | null)[];
  ci95_low: (number | null)[];
  ci95_high: (number | null)[];
  label: string;
  n_running: number[];
  carried: CarriedCurve;
}

export interface ObjectInfo {
  id: string;
  label: string;
  /** The object as a sentence names it, e.g. "the cookie". */
  in_sentence: string;
  /** Keyboard key that gives this object. */
  key: string;
  /** The study's own picture of the object (PNG or JPEG), if any. */
  image_url?: string | null;
}

export interface ParticipantAdherenceOut {
  participant: string;
  pilot: boolean;
  planned: number;
  /** Sessions done within their window. */
  done: number;
  /** Of those, the ones done after their due day. */
  done_late: number;
  /** Sessions whose window closed before they were done. */
  missed: number;
  pending: number;
  /** done / (done + missed); null before either. */
  adherence: number | null;
  /** The session the participant is on; null when the programme is over. */
  current_session: number | null;
  current_status: string | null;
  next_due: string | null;
}

export interface PreviewRequest {
  /** How long the link stays valid (default 7 days). */
  hours?: number;
}

export interface PreviewResponse {
  /** The preview link: joins as a pilot session, marked PREVIEW, kept out of the export. */
  url: string;
  token: string;
  expires_at: string;
}

/** A retention probe: the robot says a word and takes the object without any reaction. */
export interface ProbePrompt {
  /** Probe number in this session, from 1. */
  probe: number;
  /** How many probes the session opens with. */
  of: number;
  word: string;
  audio_url: string;
  /** A robot body says this word on its own speaker (serve --body, or the study's [body]): the page plays it only when asked again. */
  spoken_by_robot?: boolean;
}

export interface ProbeRequest {
  /** The waiting probe's number. */
  probe: number;
  /** Id of the object given. */
  object: string;
  /** Optional client-measured time from the word to the choice (ms). */
  reaction_time_ms?: number | null;
}

/** The reply to a probe's object: no reward and no expression (the participant is not told). */
export interface ProbeResponse {
  probe: number;
  /** The next probe, or null after the last one. */
  next_probe: ProbePrompt | null;
  /** The first training trial's prompt once the last probe is answered. */
  next: Prompt | null;
}

export interface ProgrammeAdherence {
  study: string;
  sessions: number;
  /** The programme's: sessions done among done and missed, over everyone. */
  adherence: number | null;
  participants: ParticipantAdherenceOut[];
}

/** Where a participant stands in a training programme (the study's [programme]). */
export interface ProgrammeInfo {
  /** The programme session this is (or, between sessions, the next one), from 1. */
  session: number;
  /** Sessions in the programme. */
  of: number;
  /** This session's status: not_yet (come back on next_due), due (today), late (after its day, within its window), done, missed (its window closed). */
  status: "not_yet" | "due" | "late" | "done" | "missed";
  /** The day this session is (or was) due, in the programme's time zone. */
  due: string;
  /** The day of the participant's next visit; null when none is left. */
  next_due: string | null;
  /** The participant's calendar (iCalendar) with every planned session; needs the session token. */
  calendar_url?: string | null;
  /** The study's language, for a screen shown without a session (between sessions). */
  language: string;
}

export interface Prompt {
  /** Trial number, from 1. */
  iteration: number;
  word: string;
  audio_url: string;
  /** A robot body says this word on its own speaker (serve --body, or the study's [body]): the page plays it only when asked again. */
  spoken_by_robot?: boolean;
}

export interface QuestionnaireFlags {
  sam: boolean;
  likert: boolean;
  godspeed: boolean;
  comments: boolean;
}

export interface QuestionnaireRequest {
  /** Self-Assessment Manikin (required when the study asks it). */
  sam?: SamAnswers | null;
  /** The five items of the paper's Table 1 (required when asked). */
  likert?: LikertAnswers | null;
  /** Every Godspeed item (required when asked). */
  godspeed?: GodspeedAnswers | null;
  comments?: string;
}

export interface RecruitmentInfo {
  provider: string;
  /** URL parameter of the app link that holds the panel's participant id. */
  id_param: string;
  /** Other URL parameters to pass to join. */
  keep_params: string[];
}

export interface SamAnswers {
  /** 1 to 5 (a JSON integer) */
  valence: number;
  /** 1 to 5 (a JSON integer) */
  arousal: number;
  /** 1 to 5 (a JSON integer) */
  dominance: number;
}

export interface SamStat {
  n: number;
  mean: number | null;
  sd: number | null;
  se: number | null;
}

export interface SessionDetail {
  session_id: string;
  participant: string;
  condition: string;
  pilot: boolean;
  status: string;
  session_index: number;
  iterations: number;
  /** The code the participant was shown (check a panel submission). */
  completion_code: string | null;
  created_at: string;
  ended_at: string | null;
  study: string;
  seed: number;
  events: EventOut[];
  /** Replayed robot state (Session.snapshot()). */
  robot: Record<string, unknown>;
  robot_digest: string;
}

export interface SessionState {
  session_id: string;
  study: StudyInfo;
  consented: boolean;
  /** probe: a retention probe waits (a programme's later session opens with them), then trial. */
  phase: "probe" | "trial" | "questionnaire" | "done";
  /** The pending iteration, or the last one once the trials have ended (0 before any). */
  iteration: number;
  prompt: Prompt | null;
  last_outcome: Outcome | null;
  /** Shown once the phase is done. */
  completion_code: string | null;
  /** Where to send the participant back to (the study's recruitment.completion_url, filled in) once the phase is done; null without one. */
  completion_url?: string | null;
  /** A pilot session (preview link or pilot invite): show PREVIEW. */
  preview?: boolean;
  /** Set when the session is part of a training programme. */
  programme?: ProgrammeInfo | null;
  /** The retention probe waiting for an object (phase probe). */
  probe?: ProbePrompt | null;
}

export interface SessionSummary {
  session_id: string;
  participant: string;
  condition: string;
  pilot: boolean;
  status: string;
  session_index: number;
  iterations: number;
  /** The code the participant was shown (check a panel submission). */
  completion_code: string | null;
  created_at: string;
  ended_at: string | null;
}

export interface StudyEntry {
  slug: string;
  title: string;
  /** null when the study recruits from no panel. */
  recruitment: RecruitmentInfo | null;
}

export interface StudyInfo {
  slug: string;
  title: string;
  /** Language of every text here (the page's <html lang>). */
  language: string;
  /** Every catalogue text in the study's language, with the study's own wording applied (docs/languages.md). */
  messages: Record<string, string>;
  /** The most trials the session can have. */
  max_rounds: number;
  /** True when the session always has max_rounds trials (end rule max_iterations). */
  rounds_fixed: boolean;
  consent_text: string;
  instructions_text: string;
  debrief_text: string;
  /** Show the babbled word as a caption. */
  caption: boolean;
  /** Write "The robot is happy/sad" after each object. */
  outcome_text: boolean;
  objects: ObjectInfo[];
  questionnaires: QuestionnaireFlags;
  likert_items: LikertItem[];
  /** Empty unless the study asks Godspeed. */
  godspeed_series: GodspeedSeriesInfo[];
  /** Empty unless the study asks Godspeed; in order. */
  godspeed_items: GodspeedItemInfo[];
  /** The body the stage draws (the study's [body] view); its expressions are at /api/views/{body_view}. */
  body_view: "reachy" | "reachy-mini";
}

export interface StudyPlots {
  study: string;
  include_pilot: boolean;
  last_event_id: number;
  /** Sessions still running, left out of the plots. */
  running_excluded: number;
  sessions: number;
  /** Fig. 3: MAR curves per condition. */
  fig3: Record<string, MarCurve>;
  /** Group (condition or pooled) → SAM dimension → summary. */
  fig4: Record<string, Record<string, SamStat>>;
}

export interface StudySummary {
  slug: string;
  title: string;
  created_at: string;
  conditions: string[];
  sessions: number;
  ended: number;
  pilot: number;
}

export interface WithdrawRequest {
  /** The pseudonym, P-…. */
  participant?: string | null;
  /** Or the recruitment panel's id for the person. */
  external_id?: string | null;
}

export interface WithdrawalOut {
  participant: string;
  pilot: boolean;
  /** Sessions deleted. */
  sessions: number;
  /** Events (trials, answers) deleted. */
  events: number;
  withdrawn_by: string;
  withdrawn_at: string;
}

// Names the web app uses.
export type ObjectId = ObjectInfo['id'];
export type Expression = GiveResponse['expression'];
export type ViewName = BodyView['view'];
export type Phase = SessionState['phase'];
export type ProgrammeStatus = ProgrammeInfo['status'];
export type StudyObject = ObjectInfo;
export type GodspeedItem = GodspeedItemInfo;
export type GodspeedSeries = GodspeedSeriesInfo;
export type Study = StudyInfo;
export type JoinBody = JoinRequest;
export type JoinReply = JoinResponse;
export type GiveReply = GiveResponse;
export type SamDimension = keyof SamAnswers;
export type QuestionnaireAnswers = QuestionnaireRequest;
export type Outcome = Omit<GiveResponse, 'next' | 'ended'>;
