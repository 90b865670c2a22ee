// One job: its state and timings, the live preview with the tiles drawn over it (coloured and
// labelled by state; click a tile for its log), the final image with an exposure slider, and
// the prepass maps side by side. Live from GET /v1/jobs/{id}/events.
import { json, imageURL, text, keepStreaming, send } from './api.js';
import { el, clear, put, badge, fmtSeconds, fmtRate, progressBar, progressOf, errorBox } from './ui.js';

const MAPS = [
  ['x', 'X-map (light decay)'], ['s', 'S: saliency'], ['xs', 'XS-map'],
  ['spp', 'samples per pixel'], ['depth', 'depth'],
];

// A tile's display state: "retried" is a tile that lost an attempt (its worker died, erred or
// timed out) and was queued again or then finished; "failed" ran out of attempts.
function tileState(t) {
  if (t.state === 'done' && t.attempts > 1) return 'retried';
  if (t.state === 'queued' && t.error) return 'retried';
  return t.state;
}

const TILE_STYLE = {
  queued: { fill: 'rgba(128,128,128,0.25)', stroke: '#9aa0a6', label: 'Q', dash: [2, 3] },
  rendering: { fill: 'rgba(255,170,0,0.35)', stroke: '#ffb300', label: 'R', dash: [6, 3] },
  done: { fill: 'rgba(0,0,0,0)', stroke: '#2e7d32', label: '✓', dash: [] },
  failed: { fill: 'rgba(220,0,0,0.45)', stroke: '#e53935', label: 'F', dash: [1, 2] },
  retried: { fill: 'rgba(120,60,255,0.25)', stroke: '#7c4dff', label: '↻', dash: [8, 2, 2, 2] },
};

export function jobView(root, id) {
  let job = null, tiles = [], scale = 1, previewTimer = null, lastPreview = 0;
  const urls = new Set();
  const head = el('div', { class: 'jobhead' });
  const msg = el('div', { class: 'msg' });
  const timings = el('table', { class: 'timings', id: 'timings' });
  const img = el('img', { id: 'preview-img', alt: 'preview of the finished tiles' });
  const canvas = el('canvas', { id: 'tiles-canvas', 'aria-label': 'tiles by state; click one for its log' });
  const legend = el('ul', { class: 'legend' }, Object.entries(TILE_STYLE).map(([s, st]) =>
    el('li', { class: 'tl-' + s }, el('span', { class: 'sw', 'aria-hidden': 'true' }), `${st.label} ${s}`)));
  const tileInfo = el('div', { class: 'tileinfo', id: 'tile-log' },
    el('p', { class: 'hint', text: 'Click a tile to see its log.' }));
  const finalImg = el('img', { id: 'final-img', alt: 'final image' });
  const exposure = el('input', { type: 'range', id: 'exposure', min: '-6', max: '6', step: '0.5', value: '0' });
  const expLabel = el('output', { for: 'exposure', text: '0 EV' });
  const maps = el('div', { class: 'maps', id: 'maps' });
  const finalBox = el('section', { class: 'final', hidden: true },
    el('h3', { text: 'Final image' }), el('div', { class: 'imgwrap' }, finalImg),
    el('label', { class: 'exposure' }, 'Exposure ', exposure, ' ', expLabel));

  root.append(el('section', { class: 'jobview' },
    el('p', {}, el('a', { href: '#/queue', text: '← queue' })), head, msg,
    el('div', { class: 'cols' },
      el('section', { class: 'live' }, el('h3', { text: 'Preview and tiles' }),
        el('div', { class: 'stack', id: 'preview-stack' }, img, canvas), legend),
      el('section', {}, el('h3', { text: 'Stage timings' }), timings, tileInfo)),
    finalBox,
    el('section', {}, el('h3', { text: 'Prepass maps' }), maps)));

  function track(u) { urls.add(u); return u; }

  function renderHead() {
    const t = job.tiles || {};
    const controls = el('div', { class: 'actions' });
    const add = (label, ok, fn) => {
      const b = el('button', { type: 'button', class: 'act-' + label.toLowerCase(), disabled: !ok, text: label });
      b.addEventListener('click', async () => {
        try { job = await fn(); renderAll(); loadTiles(); follow(); } catch (e) { clear(msg).append(errorBox(e)); }
      });
      controls.append(b);
    };
    const st = job.state;
    add('Pause', ['queued', 'prepass', 'rendering'].includes(st), () => send('POST', `/v1/jobs/${id}/pause`));
    add('Resume', st === 'paused', () => send('POST', `/v1/jobs/${id}/resume`));
    add('Retry', st === 'failed', () => send('POST', `/v1/jobs/${id}/retry`));
    add('Cancel', !['done', 'failed', 'cancelled'].includes(st), () => send('DELETE', `/v1/jobs/${id}`));
    put(clear(head),
      el('h2', {}, job.name || job.id, ' ', el('span', { class: 'jid', text: job.id }), ' ', badge(job.state)),
      el('p', { class: 'jmeta', text: `${job.mode} · ${job.width}×${job.height} · spp ${job.min_spp}..${job.max_spp}` +
        (job.mode !== 'gold' ? ` · weights ${job.weights.join(', ')} (${job.op})` : '') }),
      progressBar(progressOf(job), t.total ? `${t.done}/${t.total} tiles` : job.state),
      el('p', { class: 'jmeta', id: 'job-rate', dataset: { rate: String(job.samples_per_second ?? ''),
        eta: String(job.eta_seconds ?? '') }, text: `rate ${fmtRate(job.samples_per_second)} · ETA ${fmtSeconds(job.eta_seconds)}` }),
      controls, job.error ? el('p', { class: 'error-box', text: job.error }) : null);
  }

  function renderTimings() {
    const tm = job.timings || {};
    const wall = job.finished && job.started ? job.finished - job.started : null;
    clear(timings).append(el('tbody', {},
      ['queued', 'prepass', 'rendering', 'stitching', 'paused'].map((k) =>
        el('tr', { dataset: { stage: k } }, el('th', { text: k }), el('td', { text: fmtSeconds(tm[k]) }))),
      el('tr', {}, el('th', { text: 'start to finish' }), el('td', { text: fmtSeconds(wall) }))));
  }

  function drawTiles() {
    if (!job) return;
    const W = job.width, H = job.height;
    scale = Math.max(1, Math.min(8, Math.floor(Math.min(640, root.clientWidth - 24 || 640) / W)));
    img.style.width = W * scale + 'px';
    img.style.height = H * scale + 'px';
    canvas.width = W * scale;
    canvas.height = H * scale;
    const g = canvas.getContext('2d');
    g.clearRect(0, 0, canvas.width, canvas.height);
    g.font = `${Math.max(9, Math.min(14, scale * 6))}px sans-serif`;
    g.textAlign = 'center';
    g.textBaseline = 'middle';
    for (const t of tiles) {
      const s = TILE_STYLE[tileState(t)] || TILE_STYLE.queued;
      const [x0, y0, x1, y1] = t.rect.map((v) => v * scale);
      g.fillStyle = s.fill;
      g.fillRect(x0, y0, x1 - x0, y1 - y0);
      g.setLineDash(s.dash);
      g.lineWidth = 1;
      g.strokeStyle = s.stroke;
      g.strokeRect(x0 + 0.5, y0 + 0.5, x1 - x0 - 1, y1 - y0 - 1);
      if (x1 - x0 >= 18 && y1 - y0 >= 12) {
        const label = `${t.id} ${s.label}`;
        g.fillStyle = 'rgba(0,0,0,0.6)';
        const w = g.measureText(label).width + 4;
        const cx = (x0 + x1) / 2, cy = (y0 + y1) / 2;
        g.fillRect(cx - w / 2, cy - 8, w, 16);
        g.fillStyle = '#fff';
        g.fillText(label, cx, cy);
      }
    }
    canvas.dataset.tiles = JSON.stringify(tiles.map((t) => [t.id, tileState(t)]));
  }

  async function loadPreview() {
    lastPreview = Date.now();
    try {
      const u = track(await imageURL(`/v1/jobs/${id}/preview.png`));
      img.src = u;
    } catch (e) { /* none yet */ }
  }

  // While rendering, at most one preview per 1.5 s.
  function previewSoon() {
    if (previewTimer) return;
    const wait = Math.max(0, 1500 - (Date.now() - lastPreview));
    previewTimer = setTimeout(() => { previewTimer = null; loadPreview(); }, wait);
  }

  async function loadTiles() {
    try { tiles = (await json(`/v1/jobs/${id}/tiles`)).tiles; } catch (e) { tiles = []; }
    drawTiles();
  }

  async function loadFinal() {
    finalBox.hidden = false;
    const e = Number(exposure.value);
    expLabel.textContent = (e > 0 ? '+' : '') + e + ' EV';
    try {
      finalImg.src = track(await imageURL(`/v1/jobs/${id}/preview.png?exposure=${e}`));
      finalImg.dataset.exposure = String(e);
    } catch (err) { clear(msg).append(errorBox(err)); }
  }
  exposure.addEventListener('input', () => {
    expLabel.textContent = (exposure.value > 0 ? '+' : '') + exposure.value + ' EV';
  });
  exposure.addEventListener('change', loadFinal);

  async function loadMaps() {
    const done = job.state === 'done';
    const want = MAPS.filter(([n]) => (n === 'spp' ? done : job.mode !== 'gold'));
    clear(maps);
    if (job.mode === 'gold')
      maps.append(el('p', { class: 'hint', text: 'Gold jobs have no prepass maps (every pixel gets max_spp).' }));
    for (const [name, title] of want) {
      const im = el('img', { class: 'map', id: 'map-' + name, alt: title });
      const fig = el('figure', { dataset: { map: name } }, im, el('figcaption', { text: title }));
      maps.append(fig);
      imageURL(`/v1/jobs/${id}/maps/${name}.png`).then((u) => { im.src = track(u); },
        (e) => fig.append(el('p', { class: 'hint', text: e.message })));
    }
  }

  canvas.addEventListener('click', async (ev) => {
    const r = canvas.getBoundingClientRect();
    const x = (ev.clientX - r.left) * (canvas.width / r.width) / scale;
    const y = (ev.clientY - r.top) * (canvas.height / r.height) / scale;
    const t = tiles.find((t) => x >= t.rect[0] && x < t.rect[2] && y >= t.rect[1] && y < t.rect[3]);
    if (!t) return;
    put(clear(tileInfo), el('h4', { text: `Tile ${t.id}: ${tileState(t)}, ${t.attempts} attempt(s), ` +
      `rect ${t.rect.join(', ')}` }), t.error ? el('p', { class: 'error-box', text: t.error }) : null);
    try {
      const log = await text(`/v1/jobs/${id}/log?tile=${t.id}`);
      tileInfo.append(el('pre', { class: 'log', dataset: { tile: String(t.id) }, text: log || '(empty log)' }));
    } catch (e) { tileInfo.append(errorBox(e)); }
  });

  let mapsFor = '';
  function renderAll() {
    renderHead();
    renderTimings();
    drawTiles();
    const key = job.state === 'done' ? 'done' : (['rendering', 'stitching'].includes(job.state) ? 'r' : '');
    if (key && key !== mapsFor) { mapsFor = key; loadMaps(); }
  }

  function onEvent(ev) {
    if (ev.event === 'state') {
      const { event, ...j } = ev;
      const was = job && job.state;
      job = j;
      renderAll();
      if (j.state === 'rendering' && was !== 'rendering') loadTiles();
      if (j.state === 'done' && was !== 'done') { loadTiles(); loadPreview(); loadFinal(); }
    } else if (ev.event === 'tile') {
      const t = tiles.find((t) => t.id === ev.tile);
      if (t) { t.state = ev.state; t.attempts = ev.attempts; if (ev.error) t.error = ev.error; }
      else loadTiles();
      if (job) job.tiles = { ...job.tiles, done: ev.tiles_done, total: ev.tiles_total };
      renderHead();
      drawTiles();
      if (ev.state === 'done') previewSoon();
    }
  }

  (async () => {
    try {
      job = await json(`/v1/jobs/${id}`);
    } catch (e) {
      clear(head).append(el('h2', { text: id }), errorBox(e));
      return;
    }
    renderAll();
    await loadTiles();
    loadPreview();
    if (job.state === 'done') loadFinal();
  })();
  const final = () => job && ['done', 'failed', 'cancelled'].includes(job.state);
  // The stream of a finished job ends after its first line and is not reopened; a retry from
  // here makes the job unfinished again, so follow() opens it anew.
  let stop = null;
  function follow() {
    if (stop) return;
    stop = keepStreaming(`/v1/jobs/${id}/events`, onEvent, (s) => {
      if (s === 'ended' && final()) stop = null;
    }, final);
  }
  follow();
  // samples/s and ETA move between events (tile lines do not carry them): re-read the job
  // every 3 s while it renders.
  let polling = false;
  const poll = setInterval(async () => {
    if (polling || !job || !['prepass', 'rendering'].includes(job.state)) return;
    polling = true;
    try {
      const j = await json(`/v1/jobs/${id}`);
      if (job && j.state === job.state) { job = { ...job, ...j }; renderHead(); renderTimings(); }
    } catch (e) { /* the banner says it */ }
    polling = false;
  }, 3000);
  return () => {
    if (stop) stop();
    clearInterval(poll);
    clearTimeout(previewTimer);
    for (const u of urls) URL.revokeObjectURL(u);
  };
}
