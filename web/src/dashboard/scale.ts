/** Colour scale of the Q heat map: diverging, -1 (red) through 0 (white) to +1 (blue). */

export type RGB = [number, number, number];

// End colours dark enough that white text on them passes WCAG AA (checked in the tests).
export const NEGATIVE: RGB = [178, 24, 43];
export const ZERO: RGB = [255, 255, 255];
export const POSITIVE: RGB = [33, 102, 172];

export function clamp(value: number, low: number, high: number): number {
  if (Number.isNaN(value)) return 0;
  return Math.min(high, Math.max(low, value));
}

function mix(a: RGB, b: RGB, t: number): RGB {
  return [0, 1, 2].map((i) => Math.round(a[i] + (b[i] - a[i]) * t)) as RGB;
}

/** Colour of a value in [-limit, limit]; values outside are clamped, NaN is neutral. */
export function heatColour(value: number, limit = 1): RGB {
  const t = clamp(value / limit, -1, 1);
  return t < 0 ? mix(ZERO, NEGATIVE, -t) : mix(ZERO, POSITIVE, t);
}

export function cssColour([r, g, b]: RGB): string {
  return `rgb(${r}, ${g}, ${b})`;
}

/** WCAG 2.x relative luminance. */
export function luminance([r, g, b]: RGB): number {
  const channel = (c: number) => {
    const s = c / 255;
    return s <= 0.04045 ? s / 12.92 : ((s + 0.055) / 1.055) ** 2.4;
  };
  return 0.2126 * channel(r) + 0.7152 * channel(g) + 0.0722 * channel(b);
}

export function contrast(a: RGB, b: RGB): number {
  const [hi, lo] = [luminance(a), luminance(b)].sort((x, y) => y - x);
  return (hi + 0.05) / (lo + 0.05);
}

// Pure black: for any background, black or white then reaches at least √21 ≈ 4.58:1 (AA needs 4.5);
// the page's #1a1a1a ink does not (mid-scale cells would fall to 4.4:1).
const BLACK: RGB = [0, 0, 0];
const WHITE: RGB = [255, 255, 255];

/** Text colour (black or white) with the higher contrast on the cell's background. */
export function textColour(background: RGB): RGB {
  return contrast(background, BLACK) >= contrast(background, WHITE) ? BLACK : WHITE;
}
