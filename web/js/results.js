// The study's results as the paper's table 3 and figure 8: per scene and condition the
// percentage correct (with one standard deviation of the proportion), the one-sample
// chi-square against chance (df 1) and its p-value, all computed by xsd (daemon/stats.c);
// CSV export of the table and of every answer.
import { json, download } from './api.js';
import { el, svgEl as s, clear, errorBox } from './ui.js';

export function resultsView(root) {
  const box = el('div', { id: 'results' });
  const csv = el('button', { type: 'button', id: 'csv-results', text: 'Export the table (CSV)' });
  const csvAll = el('button', { type: 'button', id: 'csv-answers', text: 'Export every answer (CSV)' });
  csv.addEventListener('click', () => download('/v1/study/results.csv', 'study-results.csv').catch((e) => box.prepend(errorBox(e))));
  csvAll.addEventListener('click', () => download('/v1/study/answers.csv', 'study-answers.csv').catch((e) => box.prepend(errorBox(e))));
  root.append(el('section', { class: 'results' }, el('h2', { text: 'Study results' }),
    el('div', { class: 'actions' }, csv, csvAll), box));
  json('/v1/study/results').then((r) => render(r), (e) => box.append(errorBox(e)));

  function render(r) {
    clear(box);
    if (!r.rows.length) { box.append(el('p', { class: 'empty', text: 'No answers yet.' })); return; }
    box.append(el('table', { class: 'restable', id: 'results-table' },
      el('thead', {}, el('tr', {}, ['scene', 'condition', 'answers', 'correct', '% correct', 'χ² (df 1)', 'p', ''].map((h) => el('th', { text: h })))),
      el('tbody', {}, r.rows.map((x) => el('tr', { dataset: { scene: x.scene, condition: x.condition, chi2: String(x.chi2), p: String(x.p) } },
        el('td', { text: x.scene }), el('td', { text: x.condition.replace('_', ' ') }), el('td', { text: String(x.n) }),
        el('td', { text: String(x.correct) }), el('td', { class: 'pct', text: `${x.percent.toFixed(1)} ± ${x.sd.toFixed(1)}` }),
        el('td', { class: 'chi2', text: x.chi2.toFixed(3) }), el('td', { class: 'p', text: x.p < 1e-4 ? x.p.toExponential(2) : x.p.toFixed(5) }),
        el('td', { text: x.p < 0.05 ? 'p < 0.05: differs from chance' : 'not significant' }))))),
    el('p', { class: 'hint', text: `${r.answers} answers. Chance is 50 %; ± is one standard deviation of the proportion.` }),
    chart(r.rows));
  }
}

// Figure 8: % correct per scene, one bar per condition (solid = no reference, hatched =
// reference, so the conditions differ without colour), error bars, and the 50 % chance line.
function chart(rows) {
  const scenes = [...new Set(rows.map((r) => r.scene))];
  const W = Math.max(320, 90 * scenes.length + 80), H = 260, L = 44, B = 40, T = 24;
  const bw = 28, gw = (W - L - 10) / scenes.length;
  const Y = (p) => H - B - (p / 100) * (H - B - T);
  const svg = s('svg', { viewBox: `0 0 ${W} ${H}`, class: 'chart bars', id: 'results-chart', role: 'img', 'aria-label': 'percentage correct per scene and condition' });
  svg.append(s('defs', {}, s('pattern', { id: 'hatch', width: 6, height: 6, patternUnits: 'userSpaceOnUse', patternTransform: 'rotate(45)' },
    s('rect', { width: 6, height: 6, class: 'hatch-bg' }), s('line', { x1: 0, y1: 0, x2: 0, y2: 6, class: 'hatch-line' }))));
  for (const p of [0, 25, 50, 75, 100]) {
    svg.append(s('line', { x1: L, x2: W - 10, y1: Y(p), y2: Y(p), class: p === 50 ? 'chance' : 'grid' }));
    svg.append(s('text', { x: L - 4, y: Y(p) + 4, 'text-anchor': 'end', class: 'tick' }, `${p}%`));
  }
  scenes.forEach((sc, i) => {
    ['no_reference', 'reference'].forEach((c, k) => {
      const r = rows.find((x) => x.scene === sc && x.condition === c);
      if (!r) return;
      const x = L + i * gw + gw / 2 - bw + k * bw;
      svg.append(s('rect', { x, y: Y(r.percent), width: bw - 2, height: Y(0) - Y(r.percent), class: 'bar ' + c,
        'data-scene': sc, 'data-condition': c }));
      const cx = x + bw / 2 - 1;
      svg.append(s('line', { x1: cx, x2: cx, y1: Y(Math.min(100, r.percent + r.sd)), y2: Y(Math.max(0, r.percent - r.sd)), class: 'err' }));
    });
    svg.append(s('text', { x: L + i * gw + gw / 2, y: H - B + 16, 'text-anchor': 'middle', class: 'tick' }, sc));
  });
  svg.append(s('rect', { x: L, y: H - 14, width: 10, height: 10, class: 'bar no_reference' }),
    s('text', { x: L + 14, y: H - 5, class: 'tick' }, 'no reference'),
    s('rect', { x: L + 110, y: H - 14, width: 10, height: 10, class: 'bar reference' }),
    s('text', { x: L + 124, y: H - 5, class: 'tick' }, 'reference'));
  return svg;
}
