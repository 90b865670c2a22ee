// The queue: every job with its state, priority, progress, samples/s and ETA, a state filter,
// the control buttons, and live updates from the global event stream GET /v1/events.
import { json, send, keepStreaming } from './api.js';
import { el, clear, badge, fmtRate, fmtSeconds, progressBar, progressOf, errorBox,
  JOB_STATES } from './ui.js';

const ACTIONS = [
  // label, which states allow it, request
  ['Pause', ['queued', 'prepass', 'rendering'], (id) => send('POST', `/v1/jobs/${id}/pause`)],
  ['Resume', ['paused'], (id) => send('POST', `/v1/jobs/${id}/resume`)],
  ['Retry', ['failed'], (id) => send('POST', `/v1/jobs/${id}/retry`)], // else 409
  ['Cancel', ['queued', 'prepass', 'rendering', 'stitching', 'paused'],
    (id) => send('DELETE', `/v1/jobs/${id}`)],
];

export function queueView(root, params) {
  const jobs = new Map();
  let filter = params.get('state') || '';
  const refreshSoon = new Map(); // id -> timer, to re-read a job after tile events
  const editing = new Map(); // id -> priority typed but not yet set

  const select = el('select', { id: 'state-filter', 'aria-label': 'filter by state' },
    el('option', { value: '', text: 'all states' }),
    JOB_STATES.map((s) => el('option', { value: s, text: s, selected: s === filter })));
  select.addEventListener('change', () => { filter = select.value; render(); });
  const live = el('span', { class: 'live', id: 'live-state', text: 'connecting…' });
  const msg = el('div', { class: 'msg' });
  const body = el('div', { class: 'jobs', id: 'jobs' });
  root.append(el('section', { class: 'queue' },
    el('div', { class: 'toolbar' }, el('h2', { text: 'Queue' }),
      el('label', {}, 'Show ', select), live),
    msg, body));

  function row(j) {
    const actions = el('div', { class: 'actions' });
    for (const [label, states, fn] of ACTIONS) {
      const b = el('button', { type: 'button', class: 'act-' + label.toLowerCase(),
        disabled: !states.includes(j.state), text: label });
      b.addEventListener('click', async () => {
        b.disabled = true;
        try { upsert(await fn(j.id)); } catch (e) { clear(msg).append(errorBox(e)); }
      });
      actions.append(b);
    }
    // A value being typed survives the re-renders that live events cause.
    const typed = editing.get(j.id);
    const prio = el('input', { type: 'number', class: 'prio', value: typed ?? String(j.priority),
      'aria-label': `priority of ${j.id}`, min: '-1000', max: '1000', step: '1' });
    prio.addEventListener('input', () => editing.set(j.id, prio.value));
    const setPrio = el('button', { type: 'button', class: 'act-priority', text: 'Set' });
    setPrio.addEventListener('click', async () => {
      const v = editing.get(j.id) ?? prio.value;
      try {
        const updated = await send('PATCH', `/v1/jobs/${j.id}`, { priority: Number(v) });
        editing.delete(j.id);
        upsert(updated);
      } catch (e) { clear(msg).append(errorBox(e)); }
    });
    const t = j.tiles || {};
    const frac = progressOf(j);
    const label = t.total ? `${t.done}/${t.total} tiles · ${(frac * 100).toFixed(0)} %`
      : (j.state === 'done' ? '100 %' : j.state);
    return el('article', { class: 'job', dataset: { id: j.id, state: j.state } },
      el('div', { class: 'c-name' }, el('a', { href: `#/job/${j.id}`, class: 'jname',
        text: j.name || j.id }), el('span', { class: 'jid', text: ' ' + j.id }),
      el('div', { class: 'jmeta', text: `${j.mode} · ${j.width}×${j.height} · ≤${j.max_spp} spp` })),
      el('div', { class: 'c-state' }, badge(j.state)),
      el('div', { class: 'c-prio' }, el('span', { class: 'k', text: 'priority ' }), prio, setPrio),
      el('div', { class: 'c-progress' }, progressBar(frac, label)),
      el('div', { class: 'c-rate', dataset: { value: String(j.samples_per_second ?? '') } },
        el('span', { class: 'k', text: 'rate ' }), el('span', { class: 'v', text: fmtRate(j.samples_per_second) })),
      el('div', { class: 'c-eta', dataset: { value: String(j.eta_seconds ?? '') } },
        el('span', { class: 'k', text: 'ETA ' }), el('span', { class: 'v', text: fmtSeconds(j.eta_seconds) })),
      actions,
      j.error ? el('div', { class: 'c-error', text: j.error }) : null);
  }

  function render() {
    const focused = document.activeElement && document.activeElement.classList.contains('prio')
      ? document.activeElement.closest('article.job').dataset.id : null;
    const list = [...jobs.values()].sort((a, b) => (a.id < b.id ? 1 : -1))
      .filter((j) => !filter || j.state === filter);
    clear(body);
    if (!list.length) body.append(el('p', { class: 'empty', text: filter ?
      `No ${filter} jobs.` : 'No jobs yet: submit one with xsclient submit.' }));
    else body.append(el('div', { class: 'jhead', 'aria-hidden': 'true' },
      ['job', 'state', 'priority', 'progress', 'samples/s', 'ETA', ''].map((h) =>
        el('span', { text: h }))), ...list.map(row));
    if (focused) {
      const input = body.querySelector(`article.job[data-id="${focused}"] input.prio`);
      if (input) input.focus();
    }
  }

  function upsert(j) {
    if (!j || !j.id) return;
    jobs.set(j.id, { ...(jobs.get(j.id) || {}), ...j });
    render();
  }

  function refreshJob(id) {
    if (refreshSoon.has(id)) return;
    refreshSoon.set(id, setTimeout(async () => {
      refreshSoon.delete(id);
      try { upsert(await json(`/v1/jobs/${id}`)); } catch (e) { /* banner says it */ }
    }, 700));
  }

  async function loadAll() {
    try {
      const r = await json('/v1/jobs?limit=500');
      jobs.clear();
      for (const j of r.jobs) jobs.set(j.id, j);
      clear(msg);
      render();
    } catch (e) {
      clear(msg).append(errorBox(e));
    }
  }

  function onEvent(ev) {
    if (ev.event === 'state') {
      const { event, ...job } = ev;
      upsert(job);
    } else if (ev.event === 'tile') {
      const j = jobs.get(ev.id);
      if (j) {
        j.tiles = { ...(j.tiles || {}), done: ev.tiles_done, total: ev.tiles_total };
        render();
      }
      refreshJob(ev.id);
    }
  }

  // samples/s and ETA move between events: re-read the rendering jobs every 3 s.
  const poll = setInterval(() => {
    for (const j of jobs.values()) if (j.state === 'rendering' || j.state === 'prepass') refreshJob(j.id);
  }, 3000);
  const stop = keepStreaming('/v1/events', onEvent, (s) => {
    live.textContent = s === 'open' ? 'live' : 'reconnecting…';
    live.dataset.state = s;
    if (s === 'open') loadAll(); // whatever happened while the stream was down
  });
  return () => {
    stop();
    clearInterval(poll);
    for (const t of refreshSoon.values()) clearTimeout(t);
  };
}
