import { afterEach, describe, expect, it, vi } from 'vitest';
import { LiveRegion } from '../src/dom';

/** Only textContent matters to a live region, so a plain object stands in for the element. */
const region = () => new LiveRegion({ textContent: 'old' } as HTMLElement);

describe('LiveRegion', () => {
  afterEach(() => vi.useRealTimers());

  it('empties the region, then says the message a moment later (so a repeat is read out again)', () => {
    vi.useFakeTimers();
    const live = region();
    live.say('This session went on in another window.');
    expect(live.element.textContent).toBe('');
    vi.advanceTimersByTime(50);
    expect(live.element.textContent).toBe('This session went on in another window.');
  });

  it('withdraws a message that was not said yet', () => {
    vi.useFakeTimers();
    const live = region();
    live.say('stale');
    live.clear();
    vi.advanceTimersByTime(100);
    expect(live.element.textContent).toBe('');
  });
});
