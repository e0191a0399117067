/** Pure geometry of the dashboard's SVG charts: scales, line and band paths, ticks, bar layout. */

export type Scale = (value: number) => number;

/** Maps [d0, d1] linearly onto [r0, r1]; a zero-width domain maps to the range's middle. */
export function linearScale([d0, d1]: [number, number], [r0, r1]: [number, number]): Scale {
  if (d1 === d0) return () => (r0 + r1) / 2;
  return (value) => r0 + ((value - d0) / (d1 - d0)) * (r1 - r0);
}

/** One decimal is finer than a pixel at these sizes, and keeps the path strings short. */
export function fmt(value: number): string {
  const rounded = Math.round(value * 10) / 10;
  return Object.is(rounded, -0) ? '0' : String(rounded);
}

/** Runs of consecutive indices where every given series has a number (nulls split the runs). */
export function runs(length: number, ...series: (number | null | undefined)[][]): number[][] {
  const out: number[][] = [];
  let current: number[] = [];
  for (let i = 0; i < length; i += 1) {
    const ok = series.every((s) => typeof s[i] === 'number' && Number.isFinite(s[i] as number));
    if (ok) current.push(i);
    else if (current.length) {
      out.push(current);
      current = [];
    }
  }
  if (current.length) out.push(current);
  return out;
}

/** An SVG path through (x, y) points; a missing y breaks the line instead of joining across it. */
export function linePath(xs: number[], ys: (number | null)[], sx: Scale, sy: Scale): string {
  return runs(xs.length, ys)
    .map((run) => run.map((i, k) => `${k === 0 ? 'M' : 'L'}${fmt(sx(xs[i]))},${fmt(sy(ys[i] as number))}`).join(''))
    .join('');
}

/** A closed band between low and high (e.g. mean ± SD); one sub-path per run of known values. */
export function bandPath(xs: number[], lows: (number | null)[], highs: (number | null)[], sx: Scale, sy: Scale): string {
  return runs(xs.length, lows, highs)
    .map((run) => {
      const top = run.map((i, k) => `${k === 0 ? 'M' : 'L'}${fmt(sx(xs[i]))},${fmt(sy(highs[i] as number))}`);
      const bottom = [...run].reverse().map((i) => `L${fmt(sx(xs[i]))},${fmt(sy(lows[i] as number))}`);
      return `${top.join('')}${bottom.join('')}Z`;
    })
    .join('');
}

/** mean ± sd per point, null where either is missing (an SD of one session is undefined). */
export function spread(means: (number | null)[], sds: (number | null)[], sign: 1 | -1): (number | null)[] {
  return means.map((m, i) => (m === null || sds[i] === null || sds[i] === undefined ? null : m + sign * (sds[i] as number)));
}

/** At most about `count` whole-number ticks from low to high, at a step of 1, 2 or 5 × 10^k. */
export function integerTicks(low: number, high: number, count = 6): number[] {
  if (high < low) return [];
  const span = Math.max(1, high - low);
  const raw = span / Math.max(1, count - 1);
  const power = 10 ** Math.floor(Math.log10(raw));
  const step = Math.max(1, [1, 2, 5, 10].map((m) => m * power).find((s) => s >= raw) ?? raw);
  const out: number[] = [];
  for (let t = Math.ceil(low / step) * step; t <= high; t += step) out.push(t);
  return out;
}

export interface Bar {
  group: string;
  dimension: string;
  x: number;
  width: number;
}

/**
 * Grouped bars: one cluster per dimension, one bar per group inside it, with a gap of one bar
 * between clusters. `left`/`right` are the plot's x extent.
 */
export function barLayout(dimensions: string[], groups: string[], left: number, right: number): Bar[] {
  const slots = dimensions.length * (groups.length + 1) - 1;
  if (slots <= 0) return [];
  const width = (right - left) / slots;
  const bars: Bar[] = [];
  dimensions.forEach((dimension, d) => {
    groups.forEach((group, g) => {
      bars.push({ group, dimension, x: left + (d * (groups.length + 1) + g) * width, width });
    });
  });
  return bars;
}
