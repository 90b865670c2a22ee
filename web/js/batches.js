// The batches (docs/BATCH.md): each with its state, progress (batchbar.js: done, failed and
// cancelled jobs apart), job counts and the controls that
// act on every job of it at once (POST /v1/batches/{id}/pause|resume|retry, DELETE), which
// answer with the batch and the number of jobs they changed. The list is re-read every 2 s
// and after each control; a batch's jobs are listed on demand (GET /v1/batches/{id}).
import { json, send } from './api.js';
import { el, clear, badge, errorBox } from './ui.js';
import { batchBar } from './batchbar.js';

const UNFINISHED = ['queued', 'prepass', 'rendering', 'stitching', 'paused'];

// label, whether it applies (from the counts), request. The daemon answers 409 when no job of
// the batch is in a state the control applies to; the buttons are disabled then.
const ACTIONS = [
  ['Pause', (c) => c.queued + c.prepass + c.rendering > 0, (id) => send('POST', `/v1/batches/${id}/pause`)],
  ['Resume', (c) => c.paused > 0, (id) => send('POST', `/v1/batches/${id}/resume`)],
  ['Retry', (c) => c.failed > 0, (id) => send('POST', `/v1/batches/${id}/retry`)],
  ['Cancel', (c) => UNFINISHED.some((s) => c[s] > 0), (id) => send('DELETE', `/v1/batches/${id}`)],
];

// "3/5 done · 1 rendering · 1 failed": the counts that are not zero.
function countsText(c) {
  const parts = [`${c.done}/${c.total} done`];
  for (const s of ['queued', 'prepass', 'rendering', 'stitching', 'paused', 'failed', 'cancelled'])
    if (c[s] > 0) parts.push(`${c[s]} ${s}`);
  return parts.join(' · ');
}

export function batchesView(root) {
  const batches = new Map();
  const open = new Set(); // ids whose job list is shown
  const msg = el('div', { class: 'msg', id: 'batch-msg' });
  const body = el('div', { class: 'batches', id: 'batches' });
  root.append(el('section', { class: 'batchlist' },
    el('div', { class: 'toolbar' }, el('h2', { text: 'Batches' }),
      el('span', { class: 'hint', text: 'submit one with xsclient batch FILE' })),
    msg, body));

  function row(b) {
    const c = b.counts || {};
    const actions = el('div', { class: 'actions' });
    for (const [label, applies, fn] of ACTIONS) {
      const btn = el('button', { type: 'button', class: 'act-' + label.toLowerCase(),
        disabled: !applies(c), text: label });
      btn.addEventListener('click', async () => {
        btn.disabled = true;
        try {
          const r = await fn(b.id);
          clear(msg).append(el('p', { class: 'hint', dataset: { changed: String(r.changed), batch: b.id },
            text: `${label} ${b.id}: ${r.changed} job${r.changed === 1 ? '' : 's'} changed.` }));
          upsert(r);
        } catch (e) { clear(msg).append(errorBox(e)); }
        load();
      });
      actions.append(btn);
    }
    const toggle = el('button', { type: 'button', class: 'act-jobs', text: open.has(b.id) ? 'Jobs ▴' : 'Jobs ▾',
      'aria-expanded': String(open.has(b.id)) });
    toggle.addEventListener('click', () => {
      if (open.has(b.id)) open.delete(b.id); else open.add(b.id);
      render();
    });
    actions.append(toggle);
    const jobsBox = el('div', { class: 'bjobs' });
    if (open.has(b.id)) loadJobs(b.id, jobsBox);
    return el('article', { class: 'batch', dataset: { id: b.id, state: b.state } },
      el('div', { class: 'c-name' }, el('span', { class: 'bname', text: b.name || b.id }),
        el('span', { class: 'jid', text: ' ' + b.id })),
      el('div', { class: 'c-state' }, badge(b.state)),
      el('div', { class: 'c-progress' }, batchBar(b)),
      el('div', { class: 'c-counts', text: countsText(c) }),
      actions, jobsBox);
  }

  async function loadJobs(id, box) {
    try {
      const b = await json(`/v1/batches/${id}`);
      clear(box).append(el('ul', { class: 'bjoblist' }, (b.jobs || []).map((j) =>
        el('li', { dataset: { id: j.id } }, el('a', { href: `#/job/${j.id}`, text: j.name || j.id }), ' ', badge(j.state)))));
    } catch (e) { clear(box).append(errorBox(e)); }
  }

  // Rows are rebuilt only when their batch changed, so a button being clicked stays in place.
  const rows = new Map(); // id -> { key, node }
  function render() {
    const list = [...batches.values()].sort((a, b) => (a.id < b.id ? 1 : -1));
    const nodes = list.map((b) => {
      const key = JSON.stringify(b) + open.has(b.id);
      const have = rows.get(b.id);
      if (have && have.key === key) return have.node;
      const node = row(b);
      rows.set(b.id, { key, node });
      return node;
    });
    clear(body);
    if (!list.length) body.append(el('p', { class: 'empty', text: 'No batches yet.' }));
    else body.append(...nodes);
  }

  function upsert(b) {
    if (!b || !b.id) return;
    const { changed, jobs, ...rest } = b;
    batches.set(b.id, { ...(batches.get(b.id) || {}), ...rest });
    render();
  }

  let loading = false;
  async function load() {
    if (loading) return;
    loading = true;
    try {
      const r = await json('/v1/batches?limit=200');
      batches.clear();
      for (const b of r.batches) batches.set(b.id, b);
      render();
    } catch (e) { clear(msg).append(errorBox(e)); }
    loading = false;
  }
  load();
  const poll = setInterval(load, 2000);
  return () => clearInterval(poll);
}
