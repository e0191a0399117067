/** Pure update rules: what a change message means for the page on screen. */

import type { Change, ChangeMessage, SessionRow } from './types';

export type View =
  | { page: 'login' }
  | { page: 'studies' }
  | { page: 'study'; study: string }
  | { page: 'session'; study: string; session: string };

export interface Refresh {
  studies: boolean;
  sessions: boolean;
  plots: boolean;
  live: boolean;
}

const NOTHING: Refresh = { studies: false, sessions: false, plots: false, live: false };

/**
 * Which views to refetch. The stream only names what changed, so the page refetches exactly
 * the views that show a changed session: the study list on any change, a study's sessions on
 * a change in that study, its plots once a session of it has finished (plots cover finished
 * sessions only; a questionnaire arrives after the end, so later changes of a finished session
 * count too), and the live view on a change of the session watched.
 */
export function planRefresh(view: View, message: ChangeMessage): Refresh {
  const changes = message.changes;
  if (!changes.length) return NOTHING;
  switch (view.page) {
    case 'login':
      return NOTHING;
    case 'studies':
      return { ...NOTHING, studies: true };
    case 'study': {
      const mine = changes.filter((c) => c.study === view.study);
      return { ...NOTHING, sessions: mine.length > 0, plots: mine.some((c) => c.finished) };
    }
    case 'session': {
      const mine = changes.filter((c) => c.study === view.study);
      return { ...NOTHING, live: changes.some((c) => c.session_id === view.session), plots: mine.some((c) => c.finished) };
    }
  }
}

/**
 * Applies changes to the session rows at once (status, finished) so the table never shows a
 * finished session as running while its refetch is in flight. `unknown` lists sessions of this
 * study the table does not have yet (a new participant joined).
 */
export function mergeSessionRows(rows: SessionRow[], changes: Change[], study: string): { rows: SessionRow[]; unknown: string[] } {
  const byId = new Map(changes.filter((c) => c.study === study).map((c) => [c.session_id, c]));
  const known = new Set(rows.map((r) => r.session_id));
  const merged = rows.map((row) => {
    const change = byId.get(row.session_id);
    return change ? { ...row, status: change.status, finished: row.finished || change.finished } : row;
  });
  return { rows: merged, unknown: [...byId.keys()].filter((id) => !known.has(id)) };
}

/**
 * Keeps the newer of two fetched views. Refetches can overlap (two changes in quick
 * succession) and finish out of order; a view built from older events must not replace one
 * built from newer events.
 */
export function newer<T extends { last_event_id: number }>(current: T | null, incoming: T): T {
  if (current === null || incoming.last_event_id >= current.last_event_id) return incoming;
  return current;
}

/** The view a location hash names: `#/study/<slug>`, `#/session/<slug>/<id>`, else the study list. */
export function viewFromHash(hash: string): View {
  const parts = hash.replace(/^#\/?/, '').split('/').filter(Boolean).map(decodeURIComponent);
  if (parts[0] === 'study' && parts.length === 2) return { page: 'study', study: parts[1] };
  if (parts[0] === 'session' && parts.length === 3) return { page: 'session', study: parts[1], session: parts[2] };
  return { page: 'studies' };
}

export function hashOf(view: View): string {
  if (view.page === 'study') return `#/study/${encodeURIComponent(view.study)}`;
  if (view.page === 'session') return `#/session/${encodeURIComponent(view.study)}/${encodeURIComponent(view.session)}`;
  return '#/';
}
