/** DOM of the dashboard's pictures: level bars, the Q heat map, the MAR curve, Fig. 3 and Fig. 4. */

import { h } from '../dom';
import { clamp, cssColour, heatColour, textColour } from './scale';
import { bandPath, barLayout, fmt, integerTicks, linePath, linearScale, spread, type Scale } from './svg';
import type { Curve, Stat } from './types';

const SVG_NS = 'http://www.w3.org/2000/svg';
// Series colours with at least 3:1 contrast on white (WCAG 1.4.11), plus a dash pattern each,
// so conditions differ by more than colour.
const SERIES = [
  { colour: '#0b57b0', dash: '' },
  { colour: '#b34700', dash: '7 4' },
  { colour: '#2e7d32', dash: '2 4' },
  { colour: '#6a1b9a', dash: '10 4 2 4' },
];
const POOLED_COLOUR = '#4d4d4d';

type SvgAttrs = Record<string, string | number>;

export function svg<K extends keyof SVGElementTagNameMap>(tag: K, attrs: SvgAttrs = {}, ...children: (Node | string)[]): SVGElementTagNameMap[K] {
  const el = document.createElementNS(SVG_NS, tag);
  for (const [name, value] of Object.entries(attrs)) el.setAttribute(name, String(value));
  for (const child of children) el.append(child);
  return el;
}

export function seriesStyle(index: number): { colour: string; dash: string } {
  return SERIES[index % SERIES.length];
}

function signed(value: number): string {
  return `${value >= 0 ? '+' : '−'}${Math.abs(value).toFixed(2)}`;
}

/** An accessible chart shell: role img, a title and a text description of what it shows. */
function chart(id: string, width: number, height: number, title: string, description: string): SVGSVGElement {
  return svg('svg', { viewBox: `0 0 ${width} ${height}`, role: 'img', 'aria-labelledby': `${id}-title ${id}-desc`,
    'data-testid': id, class: 'chart' },
  svg('title', { id: `${id}-title` }, title), svg('desc', { id: `${id}-desc` }, description));
}

interface Frame { left: number; right: number; top: number; bottom: number }

function yAxis(frame: Frame, sy: Scale, ticks: number[], label: string): SVGGElement {
  const g = svg('g', { class: 'axis' });
  for (const t of ticks) {
    g.append(svg('line', { x1: frame.left, x2: frame.right, y1: fmt(sy(t)), y2: fmt(sy(t)), class: 'grid' }));
    g.append(svg('text', { x: frame.left - 6, y: fmt(sy(t) + 4), 'text-anchor': 'end' }, String(t)));
  }
  g.append(svg('text', { x: 12, y: (frame.top + frame.bottom) / 2, transform: `rotate(-90 12 ${(frame.top + frame.bottom) / 2})`,
    'text-anchor': 'middle' }, label));
  return g;
}

function xAxis(frame: Frame, sx: Scale, ticks: number[], label: string): SVGGElement {
  const g = svg('g', { class: 'axis' });
  g.append(svg('line', { x1: frame.left, x2: frame.right, y1: frame.bottom, y2: frame.bottom, class: 'baseline' }));
  for (const t of ticks) g.append(svg('text', { x: fmt(sx(t)), y: frame.bottom + 16, 'text-anchor': 'middle' }, String(t)));
  g.append(svg('text', { x: (frame.left + frame.right) / 2, y: frame.bottom + 34, 'text-anchor': 'middle' }, label));
  return g;
}

/** Homeostatic levels x_i in [0, 1] as labelled meters. */
export function levelBars(needs: string[], levels: number[]): HTMLElement {
  return h('div', { class: 'levels', 'data-testid': 'levels' }, ...needs.map((need, i) => {
    const value = levels[i] ?? 0;
    const id = `level-${need}`;
    return h('div', { class: 'level' },
      h('span', { id, class: 'level-name' }, need),
      h('div', { class: 'meter', role: 'meter', 'aria-labelledby': id, 'aria-valuemin': 0, 'aria-valuemax': 1,
        'aria-valuenow': value.toFixed(2), 'aria-valuetext': `${Math.round(value * 100)} %` },
      h('div', { class: 'meter-fill', style: `width: ${Math.max(0, Math.min(1, value)) * 100}%` })),
      h('span', { class: 'level-value', 'aria-hidden': 'true' }, value.toFixed(2)));
  }));
}

/** The robot's word values Q[need, word] as a table whose cells are coloured by value. */
export function qHeatMap(needs: string[], vocabulary: string[], q: number[][], prompt?: { need: string | null; word: string } | null): HTMLTableElement {
  const head = h('tr', {}, h('th', { scope: 'col' }, h('span', { class: 'visually-hidden' }, 'need')),
    ...vocabulary.map((word) => h('th', { scope: 'col' }, word)));
  const rows = needs.map((need, i) => h('tr', {}, h('th', { scope: 'row' }, need), ...vocabulary.map((word, j) => {
    const value = q[i]?.[j] ?? 0;
    const background = heatColour(value);
    const current = prompt !== null && prompt !== undefined && prompt.need === need && prompt.word === word;
    return h('td', { style: `background: ${cssColour(background)}; color: ${cssColour(textColour(background))}`,
      class: current ? 'current' : undefined, title: current ? 'the word being babbled now' : undefined }, signed(value));
  })));
  return h('table', { class: 'heatmap', 'data-testid': 'q-table' },
    h('caption', {}, 'Word values Q (rows: needs, columns: words; red −1 … white 0 … blue +1)'),
    h('thead', {}, head), h('tbody', {}, ...rows));
}

/** The session's MAR curve (window m) with one dot per trial, filled when rewarded. */
export function marCurve(mar: number[], rewards: number[]): SVGSVGElement {
  const width = 560;
  const height = 240;
  const frame = { left: 48, right: width - 12, top: 12, bottom: height - 44 };
  const last = Math.max(5, mar.length);
  const sx = linearScale([1, last], [frame.left, frame.right]);
  const sy = linearScale([-1, 1], [frame.bottom, frame.top]);
  const xs = mar.map((_, i) => i + 1);
  const text = mar.length ? `MAR after ${mar.length} trials: ${mar[mar.length - 1].toFixed(2)}.` : 'No trials yet.';
  const root = chart('mar-curve', width, height, 'Moving average of rewards (MAR) per trial', text);
  root.append(yAxis(frame, sy, [-1, -0.5, 0, 0.5, 1], 'MAR'), xAxis(frame, sx, integerTicks(1, last), 'trial'));
  root.append(svg('path', { d: linePath(xs, mar, sx, sy), class: 'series', stroke: seriesStyle(0).colour }));
  mar.forEach((value, i) => root.append(svg('circle', { cx: fmt(sx(i + 1)), cy: fmt(sy(value)), r: 4.5,
    class: rewards[i] > 0 ? 'dot rewarded' : 'dot', 'data-iteration': i + 1 })));
  return root;
}

/** Fig. 3: mean MAR over iterations per condition, ±1 SD band, with sessions still running. */
export function fig3Chart(curves: Record<string, Curve>): HTMLElement {
  const width = 620;
  const height = 300;
  const frame = { left: 48, right: width - 12, top: 12, bottom: height - 44 };
  const names = Object.keys(curves);
  const last = Math.max(5, ...names.map((n) => Math.max(0, ...curves[n].iteration)));
  const sx = linearScale([1, last], [frame.left, frame.right]);
  const sy = linearScale([-1, 1], [frame.bottom, frame.top]);
  const description = names.length
    ? names.map((n) => {
      const c = curves[n];
      const end = c.mean[c.mean.length - 1];
      return `${n}: ${c.iteration.length} iterations, final mean MAR ${end === null ? 'n/a' : end.toFixed(2)}, ${c.n_running[0] ?? 0} sessions`;
    }).join('; ') + '.'
    : 'No finished sessions yet.';
  const root = chart('fig3', width, height, 'Fig. 3: mean MAR per condition (±1 SD)', description);
  root.append(yAxis(frame, sy, [-1, -0.5, 0, 0.5, 1], 'mean MAR'), xAxis(frame, sx, integerTicks(1, last), 'iteration'));
  names.forEach((name, i) => {
    const c = curves[name];
    const style = seriesStyle(i);
    // MAR lives in [-1, 1]; a band of mean ± SD may not leave the plot.
    const inside = (values: (number | null)[]) => values.map((v) => (v === null ? null : clamp(v, -1, 1)));
    root.append(svg('path', { d: bandPath(c.iteration, inside(spread(c.mean, c.sd, -1)), inside(spread(c.mean, c.sd, 1)), sx, sy),
      fill: style.colour, class: 'band' }));
    root.append(svg('path', { d: linePath(c.iteration, c.mean, sx, sy), stroke: style.colour,
      'stroke-dasharray': style.dash, class: 'series', 'data-condition': name }));
  });
  return h('figure', { class: 'plot' }, root, legend(names.map((n, i) => ({ name: n, ...seriesStyle(i),
    note: `n = ${curves[n].n_running[0] ?? 0}` }))));
}

/** Fig. 4: SAM means ± SE per dimension, per condition and pooled. */
export function fig4Chart(groups: Record<string, Record<string, Stat>>): HTMLElement {
  const width = 620;
  const height = 280;
  const frame = { left: 48, right: width - 12, top: 12, bottom: height - 44 };
  const names = Object.keys(groups);
  const dimensions = ['valence', 'arousal', 'dominance'];
  const sy = linearScale([1, 5], [frame.bottom, frame.top]);
  const bars = barLayout(dimensions, names, frame.left + 8, frame.right - 8);
  const answered = names.some((g) => dimensions.some((d) => (groups[g][d]?.n ?? 0) > 0));
  const description = answered
    ? dimensions.map((d) => `${d}: ${names.map((g) => `${g} ${groups[g][d]?.mean?.toFixed(2) ?? 'n/a'}`).join(', ')}`).join('; ') + '.'
    : 'No questionnaire answers yet.';
  const root = chart('fig4', width, height, 'Fig. 4: Self-Assessment Manikin, mean ± SE', description);
  root.append(yAxis(frame, sy, [1, 2, 3, 4, 5], 'rating'));
  root.append(svg('line', { x1: frame.left, x2: frame.right, y1: frame.bottom, y2: frame.bottom, class: 'baseline' }));
  dimensions.forEach((d, k) => {
    const cluster = bars.filter((b) => b.dimension === d);
    if (!cluster.length) return;
    const middle = (cluster[0].x + cluster[cluster.length - 1].x + cluster[0].width) / 2;
    root.append(svg('text', { x: fmt(middle), y: frame.bottom + 18, 'text-anchor': 'middle', class: 'axis-label' }, dimensions[k]));
  });
  for (const bar of bars) {
    const stat = groups[bar.group][bar.dimension];
    if (!stat || stat.mean === null) continue;
    const index = names.indexOf(bar.group);
    const colour = bar.group === 'pooled' ? POOLED_COLOUR : seriesStyle(index).colour;
    const top = sy(stat.mean);
    root.append(svg('rect', { x: fmt(bar.x + 2), width: fmt(bar.width - 4), y: fmt(top), height: fmt(frame.bottom - top),
      fill: colour, class: 'bar', 'data-group': bar.group, 'data-dimension': bar.dimension, 'data-mean': stat.mean }));
    if (stat.se !== null) {
      const cx = bar.x + bar.width / 2;
      root.append(svg('path', { class: 'error-bar', d: `M${fmt(cx)},${fmt(sy(stat.mean - stat.se))}V${fmt(sy(stat.mean + stat.se))}`
        + `M${fmt(cx - 5)},${fmt(sy(stat.mean - stat.se))}H${fmt(cx + 5)}M${fmt(cx - 5)},${fmt(sy(stat.mean + stat.se))}H${fmt(cx + 5)}` }));
    }
  }
  return h('figure', { class: 'plot' }, root, legend(names.map((n, i) => ({ name: n,
    colour: n === 'pooled' ? POOLED_COLOUR : seriesStyle(i).colour, dash: '',
    note: `n = ${Math.max(0, ...dimensions.map((d) => groups[n][d]?.n ?? 0))}` })), 'box'));
}

function legend(items: { name: string; colour: string; dash: string; note: string }[], swatch: 'line' | 'box' = 'line'): HTMLElement {
  const mark = (item: { colour: string; dash: string }) => (swatch === 'box'
    ? svg('rect', { x: 8, y: 0, width: 12, height: 12, fill: item.colour })
    : svg('line', { x1: 0, x2: 28, y1: 6, y2: 6, stroke: item.colour, 'stroke-width': 4, 'stroke-dasharray': item.dash }));
  return h('figcaption', {}, h('ul', { class: 'legend' }, ...items.map((item) => h('li', {},
    svg('svg', { width: 28, height: 12, 'aria-hidden': 'true' }, mark(item)), ` ${item.name} (${item.note})`))));
}
