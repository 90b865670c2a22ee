// Small DOM and formatting helpers shared by the views.

export function el(tag, attrs = {}, ...kids) {
  const e = document.createElement(tag);
  for (const [k, v] of Object.entries(attrs)) {
    if (v === undefined || v === null || v === false) continue;
    if (k === 'class') e.className = v;
    else if (k === 'text') e.textContent = v;
    else if (k.startsWith('on')) e.addEventListener(k.slice(2), v);
    else if (k === 'dataset') Object.assign(e.dataset, v);
    else e.setAttribute(k, v === true ? '' : v);
  }
  for (const kid of kids.flat()) {
    if (kid === null || kid === undefined || kid === false) continue;
    e.append(kid instanceof Node ? kid : document.createTextNode(String(kid)));
  }
  return e;
}

const SVG_NS = 'http://www.w3.org/2000/svg';

// An SVG element: every attribute set verbatim, kids appended (the charts of compare and results).
export function svgEl(tag, attrs, ...kids) {
  const e = document.createElementNS(SVG_NS, tag);
  for (const [k, v] of Object.entries(attrs || {})) e.setAttribute(k, v);
  for (const k of kids) e.append(k);
  return e;
}

// Appends kids (nested arrays flattened, null/false skipped) and returns node.
export function put(node, ...kids) {
  for (const kid of kids.flat(2))
    if (kid !== null && kid !== undefined && kid !== false) node.append(kid);
  return node;
}

export function clear(node) {
  while (node.firstChild) node.firstChild.remove();
  return node;
}

// State badges: the word is always shown, and each state has its own symbol and border
// pattern in app.css, so the states stay readable without colour.
const SYMBOLS = {
  queued: '○', prepass: '◔', rendering: '◑', stitching: '◕', paused: '‖', done: '●',
  failed: '✕', cancelled: '⊘', retried: '↻',
};

export function badge(state) {
  return el('span', { class: 'badge st-' + state, dataset: { state } },
    el('span', { class: 'sym', 'aria-hidden': 'true', text: SYMBOLS[state] || '?' }), ' ', state);
}

export function fmtSeconds(s) {
  if (s === null || s === undefined || !isFinite(s)) return '–';
  if (s < 1) return (s * 1000).toFixed(0) + ' ms';
  if (s < 90) return s.toFixed(1) + ' s';
  if (s < 5400) return (s / 60).toFixed(1) + ' min';
  return (s / 3600).toFixed(1) + ' h';
}

export function fmtRate(r) {
  if (!r) return '–';
  if (r >= 1e6) return (r / 1e6).toFixed(2) + ' M/s';
  if (r >= 1e3) return (r / 1e3).toFixed(1) + ' k/s';
  return r.toFixed(0) + ' /s';
}

export function fmtNum(x, digits = 4) {
  if (x === null || x === undefined) return '–';
  if (typeof x !== 'number') return String(x);
  if (x === 0) return '0';
  const a = Math.abs(x);
  if (a >= 1e5 || a < 1e-3) return x.toExponential(digits - 1);
  return x.toPrecision(digits);
}

// The fraction done of a job, 0..1: tiles done over tiles, 1 once done.
export function progressOf(job) {
  if (job.state === 'done') return 1;
  const t = job.tiles || {};
  if (t.total > 0) return t.done / t.total;
  return 0;
}

export function progressBar(frac, label) {
  const pct = Math.round(frac * 1000) / 10;
  const bar = el('div', { class: 'bar' });
  bar.style.width = pct + '%'; // CSSOM, which the page's CSP allows (inline styles it does not)
  return el('div', { class: 'progress', role: 'progressbar', 'aria-valuemin': '0',
    'aria-valuemax': '100', 'aria-valuenow': String(pct), dataset: { value: String(frac) } },
  bar, el('span', { class: 'plabel', text: label || pct.toFixed(0) + ' %' }));
}

export function errorBox(err) {
  return el('p', { class: 'error-box', role: 'alert', text: err.message || String(err) });
}

export const JOB_STATES = ['queued', 'prepass', 'rendering', 'stitching', 'paused', 'done',
  'failed', 'cancelled'];
