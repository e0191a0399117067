/**
 * The participant app's controller: loads the session from the server, decides the
 * screen with flow.ts, and runs trials (give -> robot's eye image -> feedback).
 */
import { ApiClient, ApiError, NetworkError } from './api';
import { AudioPlayer } from './audio';
import { EMPTY_PROGRESS, nextQuestionnaireStep, parseProgress, pendingOf, screenFor, type LocalProgress, type PageRuntime, type QuestionnaireStep, type Screen } from './flow';
import { h, LiveRegion } from './dom';
import { t, useLanguage } from './i18n';
import { ParticipantProblem, problemMessage } from './problems';
import { identifyingParams, joinBody, mayCarryPanelId, withoutParams, type AppLink } from './link';
import { godspeedGroups, godspeedPage, questionnaireAnswers } from './questionnaire';
import { resyncAfterRefusedGive } from './resync';
import * as screens from './screens';
import type { Stage } from './scene';
import { drawingFor, type Drawing } from './drawing';
import type { BodyView, Expression, GiveReply, JoinBody, ObjectId, ProbeResponse, ProgrammeInfo, Prompt, SessionState, StudyEntry, StudyObject, ViewName } from './types';

export interface TestHook {
  state: { screen: Screen | 'error' | 'programme_wait'; phase: string | null; iteration: number | null; probe: number | null; word: string | null; busy: boolean; lastOutcome: GiveReply | null };
  firstFrameAt: number | null;
  lastFeedbackFrameAt: number | null;
  lastGiveReplyAt: number | null;
  /** Which body the stage draws, once it draws one. */
  view: ViewName | null;
  /** Plays an expression on the stage out of turn, so a browser test can see each one drawn. */
  playExpression: ((expression: Expression) => Promise<void>) | null;
}

export interface AppDeps {
  root: HTMLElement;
  /** Visually hidden: how the robot reacted, for screen-reader users. */
  announcer: HTMLElement;
  /** Shown and read out: why the page moved on by itself (e.g. another window went on). */
  notice: HTMLElement;
  api: ApiClient;
  audio: AudioPlayer;
  storage: Storage | null;
  /** What the page's address says (study, invite, preview, panel parameters). */
  link: AppLink;
  address: Address;
  hook: TestHook;
  createStage: (canvas: HTMLCanvasElement, objects: StudyObject[], drawing: Drawing) => Stage;
}

/** The page's address bar, behind an interface so tests can watch it. */
export interface Address {
  search(): string;
  /** Replace the query string without a reload or a history entry (history.replaceState). */
  replaceSearch(search: string): void;
  /** Leave the app for another site (the recruitment panel's completion page). */
  go(url: string): void;
}

/** How long the finished screen shows the completion code before going back to the panel by itself. */
export const RETURN_DELAY_MS = 5000;

/** How long a retention probe's neutral "answer saved" shows before the next word. */
export const PROBE_PAUSE_MS = 1200;

/** The panel says this person has finished the study before (a join answered 409). */
class AlreadyTakenPart extends Error {}

const tokenKey = (slug: string) => `babblelab:token:${slug}`;
const progressKey = (sessionId: string) => `babblelab:progress:${sessionId}`;

export class App {
  private server: SessionState | null = null;
  private local: LocalProgress = { ...EMPTY_PROGRESS };
  private page: PageRuntime = { audioUnlocked: false, feedbackPlaying: false };
  private screen: Screen | 'error' | 'programme_wait' | null = null;
  /** A programme participant who came too early (or after the programme): no session was opened. */
  private waiting: ProgrammeInfo | null = null;
  private trial: screens.TrialView | null = null;
  private stage: Stage | null = null;
  /** The expressions of the body the stage draws, when the server sends them (not the bundled Reachy). */
  private served: BodyView | null = null;
  private readonly stageHost = h('div', { class: 'stage-host' });
  private busy = false;
  private spokenKey: string | null = null;
  /** An object whose give never reached the server: the next give resends it. */
  private unsent: ObjectId | null = null;
  /** When this page showed the pending prompt (and asked for its word): reaction times start here. */
  private promptShown: { key: string; at: number } | null = null;
  private readonly announcer: LiveRegion;
  private readonly notice: LiveRegion;
  private returnTimer: ReturnType<typeof setTimeout> | null = null;

  constructor(private readonly d: AppDeps) {
    this.announcer = new LiveRegion(d.announcer);
    this.notice = new LiveRegion(d.notice);
    document.addEventListener('keydown', (event) => this.onKey(event));
  }

  async boot(): Promise<void> {
    this.show('loading', screens.loadingScreen());
    try {
      await this.connect();
      await this.loadView();
      if (this.waiting) {
        useLanguage(this.waiting.language);
        document.documentElement.lang = this.waiting.language;
        this.show('programme_wait', screens.programmeWaitScreen(this.waiting, this.waiting.language));
        return;
      }
      this.render();
    } catch (error) {
      this.fail(error);
    }
  }

  /**
   * A link that names the person (invite, preview, panel id) always joins as them: the server
   * resumes their unfinished session. Otherwise the stored or given token is used, and the
   * study is joined only if there is none (or it is dead).
   */
  private async connect(): Promise<void> {
    const { api, link } = this.d;
    const slug = link.study;
    const entry = slug && !link.invite && mayCarryPanelId(link) ? await api.studyEntry(slug) : null;
    const named = joinBody(link, entry);
    if (named && slug) {
      await this.join(slug, named, entry);
      if (this.waiting) return;
    } else {
      if (!api.sessionToken && slug) {
        const stored = this.read(tokenKey(slug));
        if (stored) api.setToken(stored);
      }
      if (!api.sessionToken) {
        if (!slug) throw new ParticipantProblem('error.link_incomplete');
        await this.join(slug, {}, entry);
      }
    }
    try {
      this.setServer(await api.resume());
    } catch (error) {
      if (!(error instanceof ApiError && error.isAuthProblem && slug)) throw error;
      await this.join(slug, named ?? {}, entry); // the stored session is gone (e.g. a reset server)
      this.setServer(await api.resume());
    }
  }

  private async join(slug: string, body: JoinBody, entry: StudyEntry | null): Promise<void> {
    let reply;
    try {
      reply = await this.d.api.join(slug, body);
    } catch (error) {
      if (error instanceof ApiError && error.status === 409 && body.external_id) throw new AlreadyTakenPart(error.detail);
      throw error;
    }
    if (reply.session_token === null) {
      this.waiting = reply.programme ?? null; // nothing opened: the personal link stays as it is
      if (!this.waiting) throw new ParticipantProblem('error.server');
      return;
    }
    // Once the token is kept, a reload needs no code in the address, and nobody reading over a
    // shoulder, a screenshot or the history sees it.
    // No token: a programme participant between sessions (nothing was opened, nothing to keep).
    if (reply.session_token !== null && this.write(tokenKey(slug), reply.session_token)) {
      const search = this.d.address.search();
      const cleaned = withoutParams(search, identifyingParams(entry));
      if (cleaned !== search) this.d.address.replaceSearch(cleaned);
    }
  }

  private async loadView(): Promise<void> {
    const view = this.server?.study.body_view;
    if (view && view !== 'reachy' && this.served?.view !== view) this.served = await this.d.api.bodyView(view);
  }

  private setServer(state: SessionState): void {
    const first = this.server?.session_id !== state.session_id;
    this.server = state;
    useLanguage(state.study.language, state.study.messages);
    document.documentElement.lang = state.study.language;
    document.title = t('app.title');
    if (first) this.local = parseProgress(this.read(progressKey(state.session_id)));
    this.updateHook();
  }

  private saveLocal(): void {
    if (this.server) this.write(progressKey(this.server.session_id), JSON.stringify(this.local));
  }

  private render(): void {
    const screen = screenFor(this.server, this.local, this.page);
    if (screen === this.screen && screen === 'trial') {
      this.updateTrial();
      return;
    }
    this.show(screen, this.build(screen));
    if (screen === 'trial') this.updateTrial();
  }

  private build(screen: Screen): HTMLElement {
    const server = this.server;
    if (!server) return screens.loadingScreen();
    const study = server.study;
    switch (screen) {
      case 'loading':
        return screens.loadingScreen();
      case 'home':
        return screens.programmeHomeScreen(server.programme!, study.language, () => this.leaveHome(), () => void this.downloadCalendar());
      case 'consent':
        return screens.consentScreen(study, () => this.act(async () => this.setServer(await this.d.api.consent())));
      case 'instructions':
        return screens.instructionsScreen(study, () => this.finishInstructions());
      case 'start':
        this.ensureStage();
        return screens.startScreen(this.stageHost, server.iteration > 1 || server.last_outcome !== null, () => void this.unlockAudio());
      case 'trial':
        return this.buildTrial();
      case 'sam':
        return screens.samScreen(this.local.sam, (dim, v) => this.draft(() => (this.local.sam[dim] = v)), () => this.nextStep('sam'), this.nextLabel('sam'));
      case 'likert':
        return screens.likertScreen(this.likertItems(), this.local.likert, (id, v) => this.draft(() => (this.local.likert[id] = v)), () => this.nextStep('likert'), this.nextLabel('likert'));
      case 'godspeed':
        return this.buildGodspeed();
      case 'comments':
        return screens.commentsScreen(this.local.comments, (text) => this.draft(() => (this.local.comments = text)), () => this.submitQuestionnaire());
      case 'finish':
        return screens.finishScreen(() => this.submitQuestionnaire());
      case 'debrief':
        this.scheduleReturn(server.completion_url ?? null);
        return screens.debriefScreen(study, server.completion_code, server.completion_url ?? null, RETURN_DELAY_MS / 1000,
          server.programme ? { info: server.programme, onCalendar: () => void this.downloadCalendar() } : null);
    }
  }

  /** `newPage`: a new page of the same screen (the next Godspeed series), treated as a new screen. */
  private show(screen: Screen | 'error' | 'programme_wait', content: HTMLElement, newPage = false): void {
    const changed = this.screen !== null && (screen !== this.screen || newPage);
    if (changed) this.notice.clear(); // it explained the screen it came with
    if (screen !== 'trial') this.trial = null;
    if (screen !== 'trial' && screen !== 'start') this.stage?.stop();
    this.screen = screen;
    this.d.root.replaceChildren(...(this.server?.preview ? [screens.previewBanner()] : []), content);
    this.updateHook();
    // Move focus to the new heading so keyboard and screen-reader users start at the top.
    if (changed) content.querySelector<HTMLElement>('h1')?.focus();
    window.scrollTo?.(0, 0);
  }

  /** Back to the recruitment panel by itself after a few seconds (the button goes at once). */
  private scheduleReturn(url: string | null): void {
    if (!url || this.returnTimer !== null) return;
    this.returnTimer = setTimeout(() => this.d.address.go(url), RETURN_DELAY_MS);
  }

  private leaveHome(): void {
    this.local.homeDone = true;
    this.saveLocal();
    this.render();
  }

  /** The participant's calendar as a file download (the request needs the session token, so no plain link). */
  private async downloadCalendar(): Promise<void> {
    const url = this.server?.programme?.calendar_url;
    if (!url) return;
    try {
      const blob = await this.d.api.calendar(url);
      const link = h('a', { href: URL.createObjectURL(blob), download: 'sessions.ics', hidden: '' });
      document.body.append(link);
      link.click();
      link.remove();
      setTimeout(() => URL.revokeObjectURL(link.href), 10_000);
    } catch (error) {
      this.notice.say(problemMessage(error));
    }
  }

  private finishInstructions(): void {
    this.local.instructionsDone = true;
    this.saveLocal();
    this.render();
  }

  private async unlockAudio(): Promise<void> {
    await Promise.race([this.d.audio.unlock(), wait(1500)]);
    // Even without a working audio device the participant must be able to go on.
    this.page.audioUnlocked = true;
    this.render();
  }

  private ensureStage(): void {
    if (this.stage || !this.server) return;
    const canvas = h('canvas', { class: 'stage', role: 'img', 'aria-label': t('trial.stage_label') });
    this.stageHost.replaceChildren(canvas);
    try {
      this.stage = this.d.createStage(canvas, this.server.study.objects, drawingFor(this.server.study.body_view, this.served));
      canvas.addEventListener('click', (e) => this.onCanvasClick(e));
    } catch (error) {
      console.warn('babblelab: 3D view unavailable', error);
      this.stageHost.replaceChildren(h('p', { class: 'no-3d' }, t('trial.no_3d')));
      return;
    }
    this.stage.start();
  }

  private buildTrial(): HTMLElement {
    this.ensureStage();
    this.stage?.start();
    this.trial = screens.trialScreen(this.server!.study, this.server!.prompt?.iteration ?? this.server!.iteration, this.stageHost, (id) => void this.give(id), () => void this.speak(true));
    return this.trial.root;
  }

  private updateTrial(): void {
    const view = this.trial;
    const pending = pendingOf(this.server);
    if (!view) return;
    if (!pending) {
      view.status.textContent = t('trial.wait_for_robot');
      return;
    }
    view.title.textContent = pending.probe
      ? t('probe.title', { probe: pending.probe.number, of: pending.probe.of })
      : screens.roundTitle(this.server!.study, pending.iteration);
    if (view.caption) view.caption.textContent = t('trial.caption', { word: pending.word });
    if (!this.busy) view.status.textContent = t(pending.probe ? 'probe.listen' : 'trial.listen');
    if (!this.busy && this.promptShown?.key !== pending.key) this.promptShown = { key: pending.key, at: performance.now() };
    for (const button of view.buttons.values()) button.setAttribute('aria-disabled', String(this.busy));
    view.replay.setAttribute('aria-disabled', String(this.busy));
    void this.speak(false);
  }

  /** Babble the current word, once per prompt unless asked again. */
  private async speak(again: boolean): Promise<void> {
    const pending = pendingOf(this.server);
    if (!pending || this.busy || (!again && this.spokenKey === pending.key)) return;
    this.spokenKey = pending.key;
    if (!again && pending.spoken_by_robot) return; // the robot at the table says it
    await this.d.audio.play(pending.audio_url);
  }

  private onKey(event: KeyboardEvent): void {
    if (this.screen !== 'trial' || event.altKey || event.ctrlKey || event.metaKey) return;
    const target = event.target as HTMLElement | null;
    if (target && (target.tagName === 'TEXTAREA' || target.tagName === 'INPUT')) return;
    const object = this.server?.study.objects.find((o) => o.key === event.key);
    if (object) {
      event.preventDefault();
      void this.give(object.id);
    }
  }

  private onCanvasClick(event: MouseEvent): void {
    if (this.screen !== 'trial') return;
    const id = this.stage?.pickAt(event.clientX, event.clientY);
    if (id) void this.give(id);
  }

  /** One trial's second half: hand over, let the robot see, send, show feedback. */
  private async give(chosen: ObjectId): Promise<void> {
    const pending = pendingOf(this.server);
    if (this.busy || !pending || this.screen !== 'trial') return;
    const id = this.unsent ?? chosen;
    // Measured at the choice, before the hand-over animation; a resend keeps its first body.
    const shown = this.promptShown?.key === pending.key ? this.promptShown.at : null;
    const reactionTimeMs = shown === null ? undefined : performance.now() - shown;
    if (pending.probe) return this.answerProbe(pending.probe.number, id, reactionTimeMs);
    const prompt = this.server!.prompt!;
    this.notice.clear();
    this.setBusy(true, t('trial.gave', { object: this.labelOf(id) }));
    try {
      await this.stage?.give(id);
      const reply = await this.d.api.give(prompt.iteration, id, this.see(id), reactionTimeMs);
      this.d.hook.lastGiveReplyAt = performance.now();
      this.unsent = null;
      if (reply.next) this.d.audio.preload(reply.next.audio_url); // ready when the feedback ends
      await this.showFeedback(reply);
      await this.advance(reply);
    } catch (error) {
      await this.recoverFromGive(error, id);
    }
  }

  /** A retention probe: the robot takes the object and shows nothing; the page only says the answer is saved. */
  private async answerProbe(probe: number, id: ObjectId, reactionTimeMs: number | undefined): Promise<void> {
    this.notice.clear();
    this.setBusy(true, t('probe.gave', { object: this.labelOf(id) }));
    try {
      await this.stage?.give(id);
      const reply = await this.d.api.probe(probe, id, reactionTimeMs);
      this.unsent = null;
      this.trial?.status.replaceChildren(h('span', { class: 'wait-note' }, t('probe.noted')));
      this.announcer.say(t('probe.noted'));
      await wait(PROBE_PAUSE_MS);
      await this.stage?.returnObjects();
      this.afterProbe(reply);
    } catch (error) {
      await this.recoverFromGive(error, id);
    }
  }

  private afterProbe(reply: ProbeResponse): void {
    const server = this.server!;
    const phase = reply.next_probe ? 'probe' : 'trial';
    this.setServer({ ...server, phase, probe: reply.next_probe, prompt: reply.next, iteration: reply.next?.iteration ?? server.iteration });
    if (reply.next) this.d.audio.preload(reply.next.audio_url);
    this.setBusy(false);
    this.render();
  }

  private see(id: ObjectId): string | undefined {
    try {
      return this.stage?.captureEye(id);
    } catch (error) {
      console.warn('babblelab: robot eye failed', error);
      return undefined;
    }
  }

  private async showFeedback(reply: GiveReply): Promise<void> {
    this.page.feedbackPlaying = true;
    this.d.hook.state.lastOutcome = reply;
    const message = t(reply.reward > 0 ? 'trial.happy' : 'trial.sad');
    // Large when shown (a study may hide the written outcome, as the paper's participants had only
    // the expression and sound), and always why the buttons are pale: they wait, they are not broken.
    // Screen-reader users hear the outcome either way, as they cannot see the expression.
    const written = this.server?.study.outcome_text ? [h('strong', { class: 'feedback-message' }, `${message}.`), ' '] : [];
    this.trial?.status.replaceChildren(...written, h('span', { class: 'wait-note' }, t('trial.please_wait')));
    this.announcer.say(message);
    await Promise.all([this.stage?.playExpression(reply.expression) ?? wait(1200), this.d.audio.play(reply.sound_url)]);
    await this.stage?.returnObjects();
    this.page.feedbackPlaying = false;
  }

  private async advance(reply: GiveReply): Promise<void> {
    const server = this.server!;
    if (reply.ended || !reply.next) {
      this.setServer(await this.d.api.resume());
    } else {
      this.setServer({ ...server, iteration: reply.next.iteration, prompt: reply.next, last_outcome: reply });
    }
    this.setBusy(false);
    this.render();
  }

  /** A refused give (e.g. a stale iteration after another tab moved on): resync from the server, saying why. */
  private async recoverFromGive(error: unknown, id: ObjectId): Promise<void> {
    this.page.feedbackPlaying = false;
    await this.stage?.returnObjects();
    this.setBusy(false);
    if (error instanceof NetworkError) {
      // The server may or may not have it: resending the same choice is safe, a new one is not.
      this.unsent = id;
      const status = t('trial.connection_lost', { object: this.labelOf(id) });
      if (this.trial) this.trial.status.textContent = status;
      return;
    }
    this.unsent = null;
    try {
      const { state, notice } = await resyncAfterRefusedGive(this.d.api, error, this.server!);
      this.setServer(state);
      this.render();
      if (notice) this.notice.say(notice);
    } catch (again) {
      this.fail(again);
    }
  }

  private setBusy(busy: boolean, status?: string): void {
    this.busy = busy;
    if (this.trial && status) this.trial.status.textContent = status;
    if (this.trial) {
      for (const button of this.trial.buttons.values()) button.setAttribute('aria-disabled', String(busy));
      this.trial.replay.setAttribute('aria-disabled', String(busy));
    }
    this.updateHook();
  }

  private draft(change: () => void): void {
    change();
    this.saveLocal();
  }

  private buildGodspeed(): HTMLElement {
    const groups = godspeedGroups(this.server!.study);
    const index = godspeedPage(this.local.godspeedPage, groups.length);
    const last = index === groups.length - 1;
    const onNext = () => {
      if (last) return this.nextStep('godspeed');
      this.local.godspeedPage = index + 1;
      this.saveLocal();
      this.show('godspeed', this.buildGodspeed(), true);
    };
    const page = { group: groups[index], index, count: groups.length };
    return screens.godspeedScreen(page, this.local.godspeed, (id, v) => this.draft(() => (this.local.godspeed[id] = v)), onNext, last ? this.nextLabel('godspeed') : t('button.continue'));
  }

  private nextLabel(step: QuestionnaireStep): string {
    return t(nextQuestionnaireStep(this.server!.study, step) === 'finish' ? 'button.submit' : 'button.continue');
  }

  private nextStep(step: QuestionnaireStep): void {
    const next = nextQuestionnaireStep(this.server!.study, step);
    if (next === 'finish') {
      void this.submitQuestionnaire();
      return;
    }
    this.local.questionnaireStep = next;
    this.saveLocal();
    this.render();
  }

  private likertItems() {
    return this.server?.study.likert_items ?? [];  // the server sends the study's items, worded
  }

  private async submitQuestionnaire(): Promise<void> {
    const answers = questionnaireAnswers(this.server!.study, this.local);
    await this.act(async () => this.setServer(await this.d.api.questionnaire(answers)));
  }

  /** Run a server action, then re-render; a failure shows the error screen. */
  private async act(action: () => Promise<void>): Promise<void> {
    try {
      await action();
      this.render();
    } catch (error) {
      this.fail(error);
    }
  }

  private fail(error: unknown): void {
    console.error('babblelab:', error);
    if (error instanceof AlreadyTakenPart) {
      this.show('error', screens.alreadyTakenPartScreen());
      return;
    }
    this.show('error', screens.errorScreen(problemMessage(error), () => void this.boot()));
  }

  private labelOf(id: ObjectId): string {
    return this.server?.study.objects.find((o) => o.id === id)?.in_sentence ?? id;
  }

  private updateHook(): void {
    const s = this.d.hook.state;
    s.screen = this.screen ?? 'loading';
    s.phase = this.server?.phase ?? null;
    s.iteration = this.server?.prompt?.iteration ?? this.server?.iteration ?? null;
    s.probe = this.server?.probe?.probe ?? null;
    s.word = this.server?.prompt?.word ?? null;
    s.busy = this.busy;
  }

  private read(key: string): string | null {
    try {
      return this.d.storage?.getItem(key) ?? null;
    } catch {
      return null;
    }
  }

  /** Whether the value was kept (storage may be full, blocked or absent; the server still holds the session). */
  private write(key: string, value: string): boolean {
    try {
      if (!this.d.storage) return false;
      this.d.storage.setItem(key, value);
      return true;
    } catch {
      return false;
    }
  }
}

const wait = (ms: number) => new Promise<void>((resolve) => setTimeout(resolve, ms));

export type { Prompt };
