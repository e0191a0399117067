import { describe, expect, it } from 'vitest';
import { ApiError, NetworkError } from '../src/api';
import { client } from './support';

const state = (iteration: number) => ({ session_id: 's1', phase: 'trial', iteration, prompt: { iteration, word: 'nana', audio_url: '/a.wav' } });
const outcome = (iteration: number) => ({ iteration, reward: 1, expression: 'head_nod', sound_url: '/s.wav', next: null, ended: false });

describe('retry', () => {
  it('retries network errors with exponential backoff, then succeeds', async () => {
    const { api, calls, sleeps } = client(['network-error', 'network-error', { status: 200, body: state(3) }]);
    await expect(api.resume()).resolves.toMatchObject({ iteration: 3 });
    expect(calls).toHaveLength(3);
    expect(sleeps).toEqual([100, 200]);
  });

  it('retries 5xx replies', async () => {
    const { api, calls } = client([{ status: 503, body: { detail: 'busy' } }, { status: 200, body: state(1) }]);
    await expect(api.resume()).resolves.toMatchObject({ iteration: 1 });
    expect(calls).toHaveLength(2);
  });

  it('does not retry a 4xx and reports the server detail', async () => {
    const { api, calls } = client([{ status: 409, body: { detail: 'stale iteration' } }]);
    const error = await api.give(2, 'cookie').catch((e: unknown) => e);
    expect(error).toBeInstanceOf(ApiError);
    expect(error).toMatchObject({ status: 409, detail: 'stale iteration' });
    expect(calls).toHaveLength(1);
  });

  it('gives up after the configured retries', async () => {
    const { api, calls } = client(['network-error', 'network-error', 'network-error'], { retries: 2 });
    await expect(api.resume()).rejects.toBeInstanceOf(NetworkError);
    expect(calls).toHaveLength(3);
  });

  it('reports a persistent 5xx as an ApiError with its status', async () => {
    const { api } = client([{ status: 500, body: {} }, { status: 502, body: { detail: 'bad gateway' } }], { retries: 1 });
    await expect(api.resume()).rejects.toMatchObject({ status: 502, detail: 'bad gateway' });
  });
});

describe('session token and resume', () => {
  it('joins, then sends the new token as a bearer on resume', async () => {
    const { api, calls } = client(
      [{ status: 200, body: { session_token: 'new-token', session_id: 's9', condition_hidden: true } }, { status: 200, body: state(1) }],
      { token: '' },
    );
    await api.join('pilot study');
    await api.resume();
    expect(calls[0]).toMatchObject({ url: '/api/studies/pilot%20study/join', method: 'POST' });
    expect(calls[0].headers.Authorization).toBeUndefined();
    expect(calls[1]).toMatchObject({ url: '/api/session', method: 'GET' });
    expect(calls[1].headers.Authorization).toBe('Bearer new-token');
  });

  it('resumes from the server after a give that never got its reply', async () => {
    const { api } = client(['network-error', 'network-error', { status: 200, body: state(5) }], { retries: 1 });
    await expect(api.give(4, 'drink')).rejects.toBeInstanceOf(NetworkError);
    // The server did apply it: resume shows the next iteration.
    await expect(api.resume()).resolves.toMatchObject({ iteration: 5, prompt: { iteration: 5 } });
  });
});

describe('idempotent give', () => {
  it('resends the identical body for the same iteration after a failure', async () => {
    const { api, calls } = client(['network-error', { status: 200, body: outcome(4) }], { retries: 0 });
    await expect(api.give(4, 'drink', 'PNGDATA')).rejects.toBeInstanceOf(NetworkError);
    await expect(api.give(4, 'cookie')).resolves.toMatchObject({ iteration: 4 });
    expect(calls[1].body).toEqual(calls[0].body);
    expect(calls[1].body).toEqual({ iteration: 4, object: 'drink', image: 'PNGDATA' });
  });

  it('shares one request between repeated gives of the same iteration in flight', async () => {
    const { api, calls } = client([{ status: 200, body: outcome(2) }]);
    const [a, b] = await Promise.all([api.give(2, 'teddy'), api.give(2, 'teddy')]);
    expect(a).toEqual(b);
    expect(calls).toHaveLength(1);
  });

  it('sends the reaction time, rounded, and keeps the first one on a resend', async () => {
    const { api, calls } = client(['network-error', { status: 200, body: outcome(3) }], { retries: 0 });
    await expect(api.give(3, 'cookie', undefined, 1234.6)).rejects.toBeInstanceOf(NetworkError);
    await api.give(3, 'cookie', undefined, 9000);
    expect(calls[0].body).toEqual({ iteration: 3, object: 'cookie', reaction_time_ms: 1235 });
    expect(calls[1].body).toEqual(calls[0].body);
  });

  it('leaves out a reaction time that is not a finite, non-negative number', async () => {
    const { api, calls } = client([{ status: 200, body: outcome(1) }, { status: 200, body: outcome(2) }]);
    await api.give(1, 'drink', undefined, Number.NaN);
    await api.give(2, 'drink', undefined, -5);
    expect(calls.map((c) => c.body)).toEqual([{ iteration: 1, object: 'drink' }, { iteration: 2, object: 'drink' }]);
  });

  it('sends a fresh body for the next iteration', async () => {
    const { api, calls } = client([{ status: 200, body: outcome(1) }, { status: 200, body: outcome(2) }]);
    await api.give(1, 'cookie', 'IMG1');
    await api.give(2, 'teddy');
    expect(calls[1].body).toEqual({ iteration: 2, object: 'teddy' });
  });
});
