/**
 * Screen builders: each returns the DOM for one screen of the participant flow and
 * reports what the participant did through callbacks. No network, no storage here.
 */
import { h, paragraphs, uniqueId } from './dom';
import { samQuestion } from './manikin';
import { unanswered, type GodspeedGroup } from './questionnaire';
import type { GodspeedItem, LikertItem, SamAnswers, SamDimension, Study, StudyObject } from './types';

/** Paper Table 1, used only if the server sends no items. */
export const DEFAULT_LIKERT_ITEMS: LikertItem[] = [
  { id: 'reaction_wanted', text: "How did you experience the robot's reactions when given an object it wanted?" },
  { id: 'visual_wanted', text: "How did you experience the robot's visual response when given an object it wanted?" },
  { id: 'audible_wanted', text: "How did you experience the robot's audible response when given an object it wanted?" },
  { id: 'response_unwanted', text: "How did you experience the robot's response when given an object it didn't want?" },
  { id: 'appearance', text: "What was your impression of the robot's appearance?" },
];

const LIKERT_LABELS = ['Very negative', 'Negative', 'Neutral', 'Positive', 'Very positive'];

function heading(text: string): HTMLHeadingElement {
  return h('h1', { tabindex: -1 }, text);
}

function alertBox(): HTMLParagraphElement {
  return h('p', { class: 'form-error', role: 'alert' });
}

function primary(label: string, onclick: () => void, attrs: Record<string, string> = {}): HTMLButtonElement {
  return h('button', { type: 'button', class: 'button primary', onclick, ...attrs }, label);
}

export function loadingScreen(): HTMLElement {
  return h('section', { class: 'screen' }, heading('Loading…'), h('p', {}, 'Please wait a moment.'));
}

export function errorScreen(message: string, onRetry: () => void): HTMLElement {
  return h('section', { class: 'screen' }, heading('Something went wrong'), h('p', {}, message), primary('Try again', onRetry));
}

export function consentScreen(study: Study, onAccept: () => Promise<void>): HTMLElement {
  const box = h('input', { type: 'checkbox', id: uniqueId('consent') });
  const error = alertBox();
  const accept = async () => {
    if (!box.checked) {
      error.textContent = 'Please tick the box to say that you agree, or close this page if you do not wish to take part.';
      box.focus();
      return;
    }
    error.textContent = '';
    await onAccept();
  };
  return h(
    'section',
    { class: 'screen' },
    heading(study.title),
    h('h2', {}, 'Information and consent'),
    h('div', { class: 'study-text' }, ...paragraphs(study.consent_text)),
    h('div', { class: 'check' }, box, h('label', { for: box.id }, 'I have read the information above and I agree to take part.')),
    error,
    primary('Continue', () => void accept()),
  );
}

export function instructionsScreen(study: Study, onDone: () => void): HTMLElement {
  return h(
    'section',
    { class: 'screen' },
    heading('How it works'),
    h('div', { class: 'study-text' }, ...paragraphs(study.instructions_text)),
    h('p', {}, howToGive(study.objects)),
    primary('Continue', onDone),
  );
}

/** The three ways to give, spelled out for participants new to computers. */
function howToGive(objects: StudyObject[]): string {
  const keys = objects.map((o) => `${o.key} for the ${o.label.toLowerCase()}`).join(', ');
  return `To give the robot an object, tap or click its button, or click the object on the table. With a keyboard, press ${keys}.`;
}

export function startScreen(stageHost: HTMLElement, resuming: boolean, onStart: () => void): HTMLElement {
  return h(
    'section',
    { class: 'screen' },
    heading(resuming ? 'Welcome back' : 'Ready?'),
    h('p', {}, resuming ? 'Tap the button to continue where you left off. Please turn your sound on.' : 'Please turn your sound on. The robot will speak when you start.'),
    primary(resuming ? 'Tap to continue' : 'Tap to start', onStart, { class: 'button primary huge' }),
    stageHost,
  );
}

export interface TrialView {
  root: HTMLElement;
  buttons: Map<string, HTMLButtonElement>;
  caption: HTMLElement | null;
  status: HTMLElement;
  title: HTMLHeadingElement;
  replay: HTMLButtonElement;
}

export function trialScreen(study: Study, stageHost: HTMLElement, onGive: (id: string) => void, onReplay: () => void): TrialView {
  const buttons = new Map(study.objects.map((o) => [o.id, objectButton(o, onGive)]));
  const caption = study.caption ? h('p', { class: 'caption' }) : null;
  const status = h('p', { class: 'trial-status' });
  const title = heading('Round');
  const replay = h('button', { type: 'button', class: 'button secondary', onclick: onReplay }, 'Hear the robot again');
  const root = h(
    'section',
    { class: 'screen trial' },
    title,
    stageHost,
    caption,
    status,
    h('div', { class: 'objects', role: 'group', 'aria-label': 'Give the robot an object' }, ...buttons.values()),
    replay,
  );
  return { root, buttons, caption, status, title, replay };
}

function objectButton(object: StudyObject, onGive: (id: string) => void): HTMLButtonElement {
  // The key hint is hidden from assistive tech so the accessible name is exactly the label.
  return h(
    'button',
    { type: 'button', class: 'button object', 'data-object': object.id, 'aria-keyshortcuts': object.key, onclick: () => onGive(object.id) },
    h('span', { class: 'key', 'aria-hidden': 'true' }, object.key),
    object.label,
  );
}

export function samScreen(draft: Partial<SamAnswers>, onChange: (d: SamDimension, v: number) => void, onNext: () => void, nextLabel: string): HTMLElement {
  const error = alertBox();
  const dims: SamDimension[] = ['valence', 'arousal', 'dominance'];
  const next = () => {
    if (dims.some((d) => draft[d] === undefined)) {
      error.textContent = 'Please choose one picture in each row.';
      return;
    }
    onNext();
  };
  return h(
    'section',
    { class: 'screen' },
    heading('How did you feel?'),
    h('p', {}, 'In each row, choose the picture that best shows how you felt while teaching the robot.'),
    ...dims.map((d) => samQuestion(d, draft[d], (v) => onChange(d, v))),
    error,
    primary(nextLabel, next),
  );
}

export function likertScreen(items: LikertItem[], draft: Record<string, number>, onChange: (id: string, v: number) => void, onNext: () => void, nextLabel: string): HTMLElement {
  const error = alertBox();
  const next = () => {
    if (unanswered(items.map((item) => item.id), draft).length > 0) {
      error.textContent = 'Please answer every question.';
      return;
    }
    onNext();
  };
  return h(
    'section',
    { class: 'screen' },
    heading('About the robot'),
    h('p', {}, 'Please answer each question from 1 (very negative) to 5 (very positive).'),
    ...items.map((item) => likertItem(item, draft[item.id], (v) => onChange(item.id, v))),
    error,
    primary(nextLabel, next),
  );
}

function likertItem(item: LikertItem, value: number | undefined, onChange: (v: number) => void): HTMLFieldSetElement {
  const name = uniqueId(`likert-${item.id}`);
  const options = LIKERT_LABELS.map((label, i) => {
    const input = h('input', { type: 'radio', name, value: i + 1, 'data-item': item.id, onchange: () => onChange(i + 1) });
    input.checked = value === i + 1;
    return h('label', { class: 'likert-option' }, input, h('span', { class: 'likert-number' }, String(i + 1)), h('span', { class: 'likert-label' }, label));
  });
  return h('fieldset', { class: 'likert-question' }, h('legend', {}, item.text), h('div', { class: 'likert-row' }, ...options));
}

export function godspeedScreen(groups: GodspeedGroup[], draft: Record<string, number>, onChange: (id: string, v: number) => void, onNext: () => void, nextLabel: string): HTMLElement {
  const error = alertBox();
  const root = h('section', { class: 'screen' });
  const next = () => {
    const missing = unanswered(groups.flatMap((g) => g.items.map((item) => item.id)), draft);
    if (missing.length > 0) {
      error.textContent = `Please choose a number in each row (${missing.length} left).`;
      // With 24 rows the gap may be far up the page: take the participant to it.
      root.querySelector<HTMLInputElement>(`input[data-item="${missing[0]}"]`)?.focus();
      return;
    }
    onNext();
  };
  root.append(
    heading('Your impressions'),
    h('p', {}, 'Each row has two opposite words. Choose a number from 1 to 5: 1 is closest to the word on the left, 5 is closest to the word on the right, and 3 is in between.'),
    ...groups.map((group) => godspeedGroup(group, draft, onChange)),
    error,
    primary(nextLabel, next),
  );
  return root;
}

function godspeedGroup(group: GodspeedGroup, draft: Record<string, number>, onChange: (id: string, v: number) => void): HTMLElement {
  return h('div', { class: 'differential-group' }, h('h2', {}, group.prompt), ...group.items.map((item) => differentialRow(item, draft[item.id], (v) => onChange(item.id, v))));
}

/** A 5-point semantic differential: the anchors at the ends, five native radios between. */
function differentialRow(item: GodspeedItem, value: number | undefined, onChange: (v: number) => void): HTMLFieldSetElement {
  const name = uniqueId(`godspeed-${item.id}`);
  const options = [1, 2, 3, 4, 5].map((score) => {
    const input = h('input', { type: 'radio', name, value: score, 'data-item': item.id, onchange: () => onChange(score) });
    input.checked = value === score;
    // The end points say their anchor to screen readers, which do not hear the visible words.
    const anchor = score === 1 ? item.left : score === 5 ? item.right : '';
    return h('label', { class: 'differential-option' }, input, h('span', { class: 'differential-number' }, String(score)), anchor ? h('span', { class: 'visually-hidden' }, `, ${anchor}`) : null);
  });
  return h(
    'fieldset',
    { class: 'differential' },
    h('legend', { class: 'visually-hidden' }, `${item.left} or ${item.right}`),
    h('span', { class: 'differential-anchor left', 'aria-hidden': 'true' }, item.left),
    h('div', { class: 'differential-options' }, ...options),
    h('span', { class: 'differential-anchor right', 'aria-hidden': 'true' }, item.right),
  );
}

export function commentsScreen(draft: string, onChange: (text: string) => void, onSubmit: () => Promise<void>): HTMLElement {
  const id = uniqueId('comments');
  const area = h('textarea', { id, rows: 6, maxlength: 5000, oninput: () => onChange(area.value) });
  area.value = draft;
  return h(
    'section',
    { class: 'screen' },
    heading('Any comments?'),
    h('label', { for: id }, 'If you like, tell us about your experience with the robot (optional).'),
    area,
    primary('Submit answers', () => void onSubmit()),
  );
}

export function finishScreen(onSubmit: () => Promise<void>): HTMLElement {
  return h('section', { class: 'screen' }, heading('All done'), h('p', {}, 'Thank you for teaching the robot.'), primary('Finish', () => void onSubmit()));
}

export function debriefScreen(study: Study, code: string | null): HTMLElement {
  return h(
    'section',
    { class: 'screen' },
    heading('Thank you!'),
    h('div', { class: 'study-text' }, ...paragraphs(study.debrief_text)),
    code ? h('h2', {}, 'Your completion code') : null,
    code ? h('p', { class: 'completion-code', 'data-testid': 'completion-code' }, code) : null,
    code ? h('p', {}, 'Please copy this code and keep it. You can now close this page.') : h('p', {}, 'You can now close this page.'),
  );
}
