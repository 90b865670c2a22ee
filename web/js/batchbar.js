// A batch's progress as one bar of segments, from its job counts (docs/API.md "A batch
// object"): done jobs from the left, then the partial work of the unfinished ones, and failed
// and cancelled jobs at the right end, each with its own colour and pattern (app.css), so a
// cancelled batch reads as cancelled and not as finished. The API's `progress` counts every
// final job as complete; here the number shown is the share of the batch that is done (done
// jobs, plus the fraction of each unfinished job), 100 % only when every job is done.
import { el } from './ui.js';

// { done, running, failed, cancelled } as fractions of the batch, and value, the share done.
export function batchShares(b) {
  const c = b.counts || {};
  const total = c.total > 0 ? c.total : 0;
  if (!total) return { done: 0, running: 0, failed: 0, cancelled: 0, value: 0, complete: false };
  const n = (k) => (c[k] > 0 ? c[k] : 0);
  const final = n('done') + n('failed') + n('cancelled');
  const mean = typeof b.progress === 'number' ? b.progress : 0;
  // progress * total counts each final job as 1; what is left is the unfinished jobs' work.
  const partial = Math.min(Math.max(mean * total - final, 0), total - final);
  const done = n('done') / total;
  return {
    done, running: partial / total, failed: n('failed') / total, cancelled: n('cancelled') / total,
    value: Math.min(done + partial / total, 1), complete: n('done') === total,
  };
}

export function batchBar(b) {
  const s = batchShares(b);
  const c = b.counts || {};
  // Rounded down, and never 100 % before every job is done.
  const pct = s.complete ? 100 : Math.min(99, Math.floor(s.value * 100));
  const extra = ['failed', 'cancelled'].filter((k) => c[k] > 0).map((k) => `${c[k]} ${k}`);
  const label = [`${pct} % done`, ...extra].join(' · ');
  const seg = (kind, frac, title) => {
    const e = el('div', { class: 'seg seg-' + kind, title, dataset: { kind, share: String(frac) } });
    e.style.width = (frac * 100).toFixed(2) + '%'; // CSSOM, allowed by the page's CSP
    return e;
  };
  return el('div', { class: 'progress segmented', role: 'progressbar', 'aria-valuemin': '0',
    'aria-valuemax': '100', 'aria-valuenow': String(pct), 'aria-valuetext': label,
    dataset: { value: String(s.complete ? 1 : s.value) } },
  seg('done', s.done, `${c.done || 0} done`),
  seg('running', s.running, 'work done in unfinished jobs'),
  el('div', { class: 'seg-gap' }),
  seg('failed', s.failed, `${c.failed || 0} failed`),
  seg('cancelled', s.cancelled, `${c.cancelled || 0} cancelled`),
  el('span', { class: 'plabel', text: label }));
}
