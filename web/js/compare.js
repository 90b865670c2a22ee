// Comparison of two finished jobs of one scene (say gold and xs): both images and their
// LDR-ꟻLIP map side by side with the metrics of `xsworker compare` (GET /v1/compare), and the
// run time against error plot of the paper benchmark's curves.csv (served from xsd's
// --bench-dir, or a file the user picks; read locally, nothing is uploaded).
import { json, imageURL, text } from './api.js';
import { el, svgEl as s, clear, errorBox, fmtNum } from './ui.js';

const METRICS = [
  ['flip_ldr', 'LDR-ꟻLIP'], ['flip_hdr', 'HDR-ꟻLIP'], ['mse', 'MSE'], ['rmse', 'RMSE'],
  ['relmse', 'relMSE'], ['psnr', 'PSNR (dB)'], ['ssim', 'SSIM'],
  ['flip_pixels_over', 'pixels over the ꟻLIP threshold'], ['sq_pixels_over', 'pixels over the squared-error threshold'],
  ['vdp_mean', 'VDP mean P'], ['vdp_pixels_over_075', 'VDP pixels with P > 0.75'],
];

export function compareView(root, params) {
  const urls = [];
  const selA = el('select', { id: 'cmp-a', 'aria-label': 'reference job' });
  const selB = el('select', { id: 'cmp-b', 'aria-label': 'test job' });
  const go = el('button', { type: 'button', id: 'cmp-go', text: 'Compare' });
  const out = el('div', { class: 'cmp-out', id: 'cmp-out' });
  const plotBox = el('section', { class: 'plot', id: 'plot' });
  root.append(el('section', { class: 'compare' }, el('h2', { text: 'Compare two renders' }),
    el('div', { class: 'toolbar' }, el('label', {}, 'Reference ', selA),
      el('label', {}, 'Test ', selB), go), out, plotBox));

  (async () => {
    let jobs = [];
    try { jobs = (await json('/v1/jobs?state=done&limit=500')).jobs; } catch (e) { out.append(errorBox(e)); return; }
    for (const sel of [selA, selB])
      for (const j of jobs)
        sel.append(el('option', { value: j.id, text: `${j.id} ${j.name || ''} (${j.mode}, ${j.width}×${j.height})` }));
    // Defaults: the query's, else the newest gold as reference and the newest other job of its size.
    const gold = jobs.find((j) => j.mode === 'gold');
    const test = gold && jobs.find((j) => j.mode !== 'gold' && j.width === gold.width && j.height === gold.height);
    selA.value = params.get('a') || (gold ? gold.id : (jobs[1] || jobs[0] || {}).id || '');
    selB.value = params.get('b') || (test ? test.id : (jobs[0] || {}).id || '');
    if (params.get('a') && params.get('b')) run();
  })();

  async function run() {
    const a = selA.value, b = selB.value;
    clear(out).append(el('p', { class: 'hint', text: 'Comparing…' }));
    try {
      const r = await json(`/v1/compare?a=${encodeURIComponent(a)}&b=${encodeURIComponent(b)}`);
      const [ua, ub, um] = await Promise.all([imageURL(`/v1/jobs/${a}/preview.png`),
        imageURL(`/v1/jobs/${b}/preview.png`), imageURL(r.map)]);
      urls.push(ua, ub, um);
      const fig = (id, u, cap) => el('figure', {}, el('img', { id, src: u, alt: cap }), el('figcaption', { text: cap }));
      clear(out).append(
        el('div', { class: 'triple' }, fig('cmp-img-a', ua, `reference ${a}`), fig('cmp-img-b', ub, `test ${b}`),
          fig('cmp-img-map', um, 'LDR-ꟻLIP error (dark 0 … bright 1)')),
        el('table', { class: 'metrics', id: 'cmp-metrics' }, el('tbody', {},
          METRICS.filter(([k]) => k in r.metrics).map(([k, label]) =>
            el('tr', { dataset: { metric: k } }, el('th', { text: label }), el('td', { text: fmtNum(r.metrics[k], 5) }))))),
        el('p', { class: 'hint', text: `computed by xsworker compare in ${r.seconds.toFixed(2)} s` }));
    } catch (e) { clear(out).append(errorBox(e)); }
  }
  go.addEventListener('click', run);

  // --- run time against error ---
  const benchSel = el('select', { id: 'bench-file', 'aria-label': 'benchmark CSV' },
    el('option', { value: '', text: '(served CSVs)' }));
  const fileIn = el('input', { type: 'file', id: 'bench-local', accept: '.csv,text/csv' });
  const sceneSel = el('select', { id: 'plot-scene', 'aria-label': 'scene' });
  const metricSel = el('select', { id: 'plot-metric', 'aria-label': 'error metric' },
    ['flip_ldr', 'flip_hdr', 'mse', 'relmse', 'ssim', 'psnr', 'vdp_px'].map((m) => el('option', { value: m, text: m })));
  const svgBox = el('div', { class: 'svgbox', id: 'plot-svg' });
  clear(plotBox).append(el('h3', { text: 'Run time against error (tests/bench/paper.sh curves.csv)' }),
    el('div', { class: 'toolbar' }, benchSel, el('label', {}, 'or a local file ', fileIn),
      el('label', {}, 'scene ', sceneSel), el('label', {}, 'metric ', metricSel)), svgBox);
  let rows = [];
  json('/v1/bench').then((r) => {
    for (const f of r.files) benchSel.append(el('option', { value: f, text: f }));
    const curves = r.files.find((f) => f.endsWith('curves.csv'));
    if (curves) { benchSel.value = curves; loadServed(); }
    else svgBox.append(el('p', { class: 'hint', text: 'No benchmark CSV served (xsd --bench-dir); pick a local curves.csv.' }));
  }, () => {});
  async function loadServed() {
    if (!benchSel.value) return;
    try { setCSV(await text(`/v1/bench/file?path=${encodeURIComponent(benchSel.value)}`)); } catch (e) { clear(svgBox).append(errorBox(e)); }
  }
  benchSel.addEventListener('change', loadServed);
  fileIn.addEventListener('change', async () => { if (fileIn.files[0]) setCSV(await fileIn.files[0].text()); });
  sceneSel.addEventListener('change', plot);
  metricSel.addEventListener('change', plot);

  function setCSV(csv) {
    rows = parseCSV(csv);
    const scenes = [...new Set(rows.map((r) => r.scene))];
    clear(sceneSel).append(...scenes.map((s) => el('option', { value: s, text: s })));
    plot();
  }

  function plot() {
    clear(svgBox);
    const scene = sceneSel.value, m = metricSel.value;
    const pts = rows.filter((r) => r.scene === scene && isFinite(+r.wall_s) && isFinite(+r[m]) && +r.wall_s > 0);
    if (!pts.length) { svgBox.append(el('p', { class: 'hint', text: `No rows with wall_s and ${m} for this scene.` })); return; }
    svgBox.append(timeErrorSVG(pts, m));
  }
  return () => urls.forEach((u) => URL.revokeObjectURL(u));
}

export function parseCSV(csv) {
  const lines = csv.trim().split(/\r?\n/);
  const head = lines.shift().split(',');
  return lines.map((l) => {
    const v = l.split(',');
    return Object.fromEntries(head.map((h, i) => [h, v[i]]));
  });
}

// Log-log plot, one polyline per method, each with its own marker shape (not colour alone).
function timeErrorSVG(pts, metric) {
  const W = 560, H = 340, L = 64, R = 130, T = 16, B = 44;
  const logy = !['ssim', 'psnr'].includes(metric);
  const xs = pts.map((p) => Math.log10(+p.wall_s));
  const ys = pts.map((p) => (logy ? Math.log10(Math.max(+p[metric], 1e-12)) : +p[metric]));
  const [x0, x1] = [Math.min(...xs), Math.max(...xs) + 1e-9];
  const [y0, y1] = [Math.min(...ys), Math.max(...ys) + 1e-9];
  const X = (x) => L + ((x - x0) / (x1 - x0)) * (W - L - R);
  const Y = (y) => H - B - ((y - y0) / (y1 - y0)) * (H - T - B);
  const svg = s('svg', { viewBox: `0 0 ${W} ${H}`, class: 'chart', role: 'img',
    'aria-label': `run time against ${metric}` });
  svg.append(s('rect', { x: L, y: T, width: W - L - R, height: H - T - B, class: 'frame' }));
  for (let k = Math.ceil(x0); k <= Math.floor(x1); k++)
    svg.append(s('text', { x: X(k), y: H - B + 16, class: 'tick', 'text-anchor': 'middle' }, `${10 ** k} s`));
  svg.append(s('text', { x: (L + W - R) / 2, y: H - 6, 'text-anchor': 'middle', class: 'axis' }, 'wall time (s, log)'));
  svg.append(s('text', { x: 12, y: (T + H - B) / 2, class: 'axis', transform: `rotate(-90 12 ${(T + H - B) / 2})`,
    'text-anchor': 'middle' }, metric + (logy ? ' (log)' : '')));
  for (const yv of [y0, (y0 + y1) / 2, y1])
    svg.append(s('text', { x: L - 4, y: Y(yv) + 4, class: 'tick', 'text-anchor': 'end' },
      fmtNum(logy ? 10 ** yv : yv, 2)));
  const methods = [...new Set(pts.map((p) => p.method))];
  const marks = ['circle', 'square', 'triangle', 'diamond', 'cross'];
  methods.forEach((meth, i) => {
    const ps = pts.filter((p) => p.method === meth).sort((a, b) => +a.wall_s - +b.wall_s);
    const coords = ps.map((p) => [X(Math.log10(+p.wall_s)), Y(logy ? Math.log10(Math.max(+p[metric], 1e-12)) : +p[metric])]);
    const g = s('g', { class: `series s${i % 5}`, 'data-method': meth });
    g.append(s('polyline', { points: coords.map((c) => c.join(',')).join(' ') }));
    for (const [cx, cy] of coords) g.append(marker(marks[i % 5], cx, cy));
    g.append(marker(marks[i % 5], W - R + 14, T + 14 + 18 * i));
    g.append(s('text', { x: W - R + 24, y: T + 18 + 18 * i, class: 'legend' }, meth));
    svg.append(g);
  });
  return svg;
}

function marker(kind, x, y) {
  const r = 4;
  if (kind === 'circle') return s('circle', { cx: x, cy: y, r });
  if (kind === 'square') return s('rect', { x: x - r, y: y - r, width: 2 * r, height: 2 * r });
  if (kind === 'triangle') return s('polygon', { points: `${x},${y - r} ${x - r},${y + r} ${x + r},${y + r}` });
  if (kind === 'diamond') return s('polygon', { points: `${x},${y - r} ${x + r},${y} ${x},${y + r} ${x - r},${y}` });
  return s('path', { d: `M${x - r},${y - r}L${x + r},${y + r}M${x - r},${y + r}L${x + r},${y - r}` });
}
