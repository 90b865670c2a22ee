// End-to-end test of xsd's web page in headless Debian Chromium (playwright-core, no
// downloaded browser), against the real daemon that tests/integration/test_web_browser.sh
// started on loopback TCP with a token and four jobs submitted through the API:
// XS_BIG (a long gold render), XS_SMALL (xs), XS_TWIN (gold, same film as XS_SMALL) and
// XS_DOOMED (gold, whose worker dies on tile 0 until it is out of attempts).
//
// It checks, through the page as a user sees it:
//   - a missing and a wrong token give a clear message (not a blank page);
//   - the queue lists the jobs, a progress bar advances while XS_BIG renders, the live job
//     view shows its partial preview with every tile drawn and labelled by state;
//   - Cancel on the page cancels XS_BIG (state shown, and in the API); a priority change and
//     the state filter work;
//   - the job view of XS_SMALL loads the preview and the five maps as images of the film's
//     size with more than one pixel value, the exposure slider changes the final image, a
//     click on a tile shows that tile's log;
//   - the job view of XS_DOOMED draws tile 0 as failed (and says so on a click), the queue shows
//     the job failed with its error;
//   - the comparison view shows both images, the ꟻLIP map and the same metrics as the API, and
//     plots the benchmark CSV;
//   - a scripted participant runs one session per condition of the user study; the stored
//     answers are its clicks, the display times are the paper's (4 s, 2 s grey, 4 s; 8 s), the
//     background is 50% grey and the images are at 1:1 pixels; the results view's chi-square
//     and p-value match values computed here by other means (p by numerical integration of the
//     normal density, not erfc), also for the known table 20 of 24 (chi2 10.667, p 0.00109),
//     and its CSV export downloads that table;
//   - samples/s and ETA of a rendering job (queue and job view) are numbers > 0, their text is
//     the number rounded, the number is what the page's GET /v1/jobs answered, and the API's
//     numbers agree with its sample counts (done + ETA x rate = total);
//   - Pause on the queue pauses a job it submits while it renders (API paused, no samples/s or
//     ETA, nothing renders for 2 s), Resume puts it back and it ends done with the tiles done
//     before the pause kept; Retry on the job view of XS_DOOMED (its fault removed) ends it done;
//   - the batch view lists batches the test submits with their state, progress and counts;
//     Pause, Resume, Retry (of a batch whose jobs failed) and Cancel on it change every job
//     they apply to (the page says how many, the API agrees) and the batches end done or
//     cancelled; a batch's bar is the share of its jobs done, failed and cancelled jobs in
//     segments of their own (a cancelled or failed batch is 0 % done, not 100 %);
//   - the page fits a phone's width; and once xsd is stopped, the page says it cannot reach it;
//   - no script error, and every "Failed to load resource" is a named case the test provokes
//     (EXPECTED_LOAD_ERRORS), in its phase.
// Screenshots of every view go to XS_OUT.
import { chromium } from 'playwright-core';
import fs from 'node:fs';
import path from 'node:path';

const URL0 = process.env.XS_URL, TOKEN = process.env.XS_TOKEN, OUT = process.env.XS_OUT;
const BIG = process.env.XS_BIG, SMALL = process.env.XS_SMALL, TWIN = process.env.XS_TWIN;
const DOOMED = process.env.XS_DOOMED;
// The job paused and resumed from the page (submitted by this script): gold, long enough to
// be paused while it renders on this loaded machine.
const MID_W = 128, MID_H = 96, MID_SPP = 96;
let checks = 0, failures = 0;
function check(what, ok, detail = '') {
  checks++;
  if (!ok) { failures++; console.error(`FAIL: ${what}${detail ? ': ' + detail : ''}`); }
  else console.log(`ok   ${what}`);
  return ok;
}
const sleep = (ms) => new Promise((r) => setTimeout(r, ms));

async function api(p, opts = {}) {
  const res = await fetch(URL0 + p, { ...opts, headers: { Authorization: 'Bearer ' + TOKEN,
    'Content-Type': 'application/json', ...(opts.headers || {}) } });
  const body = await res.text();
  if (!res.ok) throw new Error(`${opts.method || 'GET'} ${p}: ${res.status} ${body}`);
  return body && body[0] === '{' ? JSON.parse(body) : body;
}
async function waitState(id, want, seconds = 180) {
  for (let i = 0; i < seconds * 4; i++) {
    const j = await api(`/v1/jobs/${id}`);
    if (j.state === want) return j;
    if (['done', 'failed', 'cancelled'].includes(j.state) && j.state !== want)
      throw new Error(`${id} ended ${j.state}, wanted ${want}`);
    await sleep(250);
  }
  throw new Error(`${id} not ${want} after ${seconds}s`);
}
async function shot(page, name) {
  await page.screenshot({ path: path.join(OUT, name + '.png'), fullPage: true });
}

// p-value of chi-square(1) at x, as 2 (1 - Phi(sqrt x)) with Phi by Simpson's rule.
function pChi2df1(x) {
  const z = Math.sqrt(x), n = 20000, h = z / n;
  let sum = 0;
  for (let i = 0; i <= n; i++) {
    const t = i * h, f = Math.exp(-t * t / 2) / Math.sqrt(2 * Math.PI);
    sum += f * (i === 0 || i === n ? 1 : i % 2 ? 4 : 2);
  }
  return 2 * (0.5 - sum * h / 3);
}

// Image statistics in the page: natural size and the number of distinct RGB values.
async function imgStats(page, selector) {
  return page.$eval(selector, (im) => {
    const c = document.createElement('canvas');
    c.width = im.naturalWidth; c.height = im.naturalHeight;
    if (!c.width) return { w: 0, h: 0, distinct: 0, mean: 0 };
    const g = c.getContext('2d');
    g.drawImage(im, 0, 0);
    const d = g.getImageData(0, 0, c.width, c.height).data;
    const seen = new Set();
    let sum = 0;
    for (let i = 0; i < d.length; i += 4) { seen.add((d[i] << 16) | (d[i + 1] << 8) | d[i + 2]); sum += d[i] + d[i + 1] + d[i + 2]; }
    return { w: im.naturalWidth, h: im.naturalHeight, distinct: seen.size, mean: sum / (d.length / 4) / 3 };
  });
}
async function waitImage(page, selector, timeout = 30000) {
  await page.waitForFunction((sel) => { const im = document.querySelector(sel); return im && im.complete && im.naturalWidth > 0; },
    selector, { timeout });
  return imgStats(page, selector);
}

// The page's samples/s and ETA texts back to numbers: "12.3 k/s", "850 /s", "1.20 M/s";
// "850 ms", "12.3 s", "4.5 min", "1.2 h". NaN for anything else. Also the rounding step of the
// text, so that text and number can be compared.
function parseRate(t) {
  const m = /^(\d+(?:\.\d+)?) (M\/s|k\/s|\/s)$/.exec(t.trim());
  if (!m) return { v: NaN, step: 0 };
  const unit = { 'M/s': 1e6, 'k/s': 1e3, '/s': 1 }[m[2]];
  const decimals = (m[1].split('.')[1] || '').length;
  return { v: Number(m[1]) * unit, step: unit * 10 ** -decimals };
}
function parseSeconds(t) {
  const m = /^(\d+(?:\.\d+)?) (ms|s|min|h)$/.exec(t.trim());
  if (!m) return { v: NaN, step: 0 };
  const unit = { ms: 1e-3, s: 1, min: 60, h: 3600 }[m[2]];
  const decimals = (m[1].split('.')[1] || '').length;
  return { v: Number(m[1]) * unit, step: unit * 10 ** -decimals };
}

// samples/s and ETA of a rendering job as shown at rate/eta (page, selector of the element with
// the number in data-value / data-rate, and its text): numbers, > 0, finite, the text the
// number rounded, both exactly what a GET /v1/jobs/{id} the page made answered; and the API's
// own numbers consistent (samples done + ETA x rate = samples total; ETA within the test's
// time budget).
async function checkRateEta(pg, id, where, read) {
  await pg.waitForFunction(read.ready, id, { timeout: 60000 });
  // The page may still show a number from an event line (not seen here) until its next poll.
  let shown, rate, eta, from, answers;
  for (let i = 0; i < 40; i++) {
    shown = await pg.evaluate(read.get, id);
    rate = Number(shown.rate); eta = Number(shown.eta);
    answers = jobAnswers[id] || [];
    from = answers.find((j) => j.samples_per_second === rate && j.eta_seconds === eta);
    if (from && rate > 0) break;
    await sleep(250);
  }
  check(`${where}: samples/s is a number > 0 (${shown.rate}, "${shown.rateText}")`, shown.rate !== '' && isFinite(rate) && rate > 0);
  check(`${where}: ETA is a finite number > 0 (${shown.eta}, "${shown.etaText}")`, shown.eta !== '' && isFinite(eta) && eta > 0);
  const pr = parseRate(shown.rateText), pe = parseSeconds(shown.etaText);
  check(`${where}: "${shown.rateText}" is ${rate.toFixed(1)} samples/s rounded`, Math.abs(pr.v - rate) <= pr.step / 2 + 1e-9 * rate);
  check(`${where}: "${shown.etaText}" is ${eta.toFixed(2)} s rounded`, Math.abs(pe.v - eta) <= pe.step / 2 + 1e-9 * eta);
  check(`${where}: the page shows what a GET of /v1/jobs answered it (one of ${answers.length} answers)`, !!from);
  const j = await api(`/v1/jobs/${id}`);
  const r = j.samples_per_second, e = j.eta_seconds;
  check(`${where}: the API's samples/s ${r} and ETA ${e} are > 0 while ${j.state}`, j.state === 'rendering' && r > 0 && e > 0 && isFinite(e));
  const predicted = j.samples.done + r * e;
  check(`${where}: samples done ${j.samples.done} + ETA x rate = ${predicted.toFixed(1)} = samples total ${j.samples.total}`,
    Math.abs(predicted - j.samples.total) <= 1e-6 * j.samples.total);
  check(`${where}: the ETA ${e.toFixed(1)} s is within the test's budget (< 300 s)`, e < 300);
  return { rate, eta, api: j };
}
const QUEUE_RATE = {
  ready: (id) => { const r = document.querySelector(`article.job[data-id="${id}"] .c-rate`); return r && Number(r.dataset.value) > 0; },
  get: (id) => { const q = (c) => document.querySelector(`article.job[data-id="${id}"] ${c}`);
    return { rate: q('.c-rate').dataset.value, eta: q('.c-eta').dataset.value, rateText: q('.c-rate .v').textContent, etaText: q('.c-eta .v').textContent }; },
};
const JOB_RATE = {
  ready: () => { const r = document.getElementById('job-rate'); return r && Number(r.dataset.rate) > 0; },
  get: () => { const r = document.getElementById('job-rate'); const m = /rate (.*) · ETA (.*)$/.exec(r.textContent) || [];
    return { rate: r.dataset.rate, eta: r.dataset.eta, rateText: m[1] || '', etaText: m[2] || '' }; },
};

// A persistent context on a fresh, empty profile folder is Chromium's --user-data-dir.
const ctx = await chromium.launchPersistentContext(process.env.XS_PROFILE, {
  executablePath: process.env.CHROMIUM || '/usr/bin/chromium',
  headless: true,
  args: ['--headless', '--no-sandbox', '--disable-gpu', '--disable-quic', '--no-first-run',
    '--disable-background-networking', '--disable-component-update', '--disable-sync'],
  viewport: { width: 1280, height: 900 },
  acceptDownloads: true,
  timeout: 60000,
});
let exitCode = 1, page = null;
const consoleLines = [];
// Chromium logs "Failed to load resource: ..." for every answer >= 400 and every broken
// connection. Each one must be a case the test provokes on purpose, named here and allowed only
// in its phase of the test (phase below); any other is a failure, listed with its URL.
let phase = 'start';
const EXPECTED_LOAD_ERRORS = [
  { name: 'no token yet: 401', phase: 'no-token', text: /status of 401/, url: /\/v1\// },
  { name: 'a wrong token: 401', phase: 'wrong-token', text: /status of 401/, url: /\/v1\// },
  { name: 'xsd stopped: 503 while it shuts down, then no connection', phase: 'stopped',
    text: /status of 503|net::ERR_(CONNECTION_REFUSED|CONNECTION_RESET|EMPTY_RESPONSE|INCOMPLETE_CHUNKED_ENCODING)/, url: /./ },
];
const loadErrors = { expected: {}, unexpected: [] };
// Every job object the page was given by GET /v1/jobs/{id}, per job: what samples/s and ETA on
// screen are compared with.
const jobAnswers = {};
try {
  const pageErrors = [];
  ctx.on('weberror', (e) => pageErrors.push(String(e.error())));
  ctx.on('console', (m) => {
    const where = (m.location() && m.location().url) || '?';
    consoleLines.push(`${m.type()}: ${m.text()} (${where})`);
    if (m.type() !== 'error') return;
    if (!/^Failed to load resource/.test(m.text())) { pageErrors.push(m.text()); return; }
    const known = EXPECTED_LOAD_ERRORS.find((e) => e.phase === phase && e.text.test(m.text()) && e.url.test(where));
    if (known) loadErrors.expected[known.name] = (loadErrors.expected[known.name] || 0) + 1;
    else loadErrors.unexpected.push(`[${phase}] ${m.text()} ${where}`);
  });
  ctx.on('response', (r) => {
    const path = new URL(r.url()).pathname;
    if (r.request().method() !== 'GET' || r.status() !== 200 || !/^\/v1\/jobs(\/j-\d+)?$/.test(path)) return;
    r.json().then((a) => { for (const j of a.jobs || [a]) (jobAnswers[j.id] = jobAnswers[j.id] || []).push(j); }, () => {});
  });
  page = ctx.pages()[0] || await ctx.newPage();

  // --- no token, then a wrong token ---
  phase = 'no-token';
  await page.goto(URL0 + '/#/queue');
  await page.waitForSelector('#banner:not([hidden])', { timeout: 15000 });
  let banner = await page.textContent('#banner');
  check('without a token the page says it needs one', /needs a token/.test(banner) && /401|token/i.test(banner), banner);
  check('the page is not blank without a token', (await page.textContent('main')).trim().length > 0);
  await shot(page, 'token-missing');
  phase = 'wrong-token';
  await page.fill('#token', 'wrong-token-000');
  await page.click('#token-form button');
  await page.waitForFunction(() => /refused this token/.test(document.getElementById('banner').textContent), null, { timeout: 15000 });
  banner = await page.textContent('#banner');
  check('a wrong token gives a clear message', /refused this token/.test(banner) && /wrong bearer token/.test(banner), banner);
  await shot(page, 'token-wrong');

  // --- the queue with the right token ---
  await page.fill('#token', TOKEN);
  await page.click('#token-form button');
  await page.waitForSelector(`article.job[data-id="${BIG}"]`, { timeout: 15000 });
  await page.waitForSelector(`article.job[data-id="${SMALL}"]`, { timeout: 15000 });
  check('the banner is gone with the right token', await page.$eval('#banner', (b) => b.hidden));
  phase = 'main';
  check('both jobs are listed', (await page.$$(`article.job[data-id="${BIG}"], article.job[data-id="${SMALL}"]`)).length === 2);
  check('the queue shows the names', (await page.textContent(`article.job[data-id="${BIG}"] .jname`)) === 'big-gold');
  await page.waitForSelector('#live-state[data-state="open"]');

  // the progress bar of BIG advances (live, without reloading)
  const progressOf = () => page.$eval(`article.job[data-id="${BIG}"] .progress`, (p) => Number(p.dataset.value)).catch(() => -1);
  await page.waitForFunction((id) => { const p = document.querySelector(`article.job[data-id="${id}"] .progress`); return p && Number(p.dataset.value) > 0; }, BIG, { timeout: 120000 });
  const p1 = await progressOf();
  await page.waitForFunction(([id, v]) => { const p = document.querySelector(`article.job[data-id="${id}"] .progress`); return p && Number(p.dataset.value) > v; }, [BIG, p1], { timeout: 120000 });
  const p2 = await progressOf();
  check(`the progress bar advances live (${p1} -> ${p2})`, p2 > p1 && p1 > 0 && p2 < 1);
  // samples/s and ETA of BIG on the queue, twice: the page re-reads them while it renders
  const q1 = await checkRateEta(page, BIG, 'queue, BIG', QUEUE_RATE);
  await page.waitForFunction(([id, r]) => { const e = document.querySelector(`article.job[data-id="${id}"] .c-rate`);
    return e && Number(e.dataset.value) > 0 && Number(e.dataset.value) !== r; }, [BIG, q1.rate], { timeout: 30000 });
  const q2 = await checkRateEta(page, BIG, 'queue, BIG later', QUEUE_RATE);
  check(`the queue's samples/s moves while BIG renders (${q1.rate.toFixed(0)} -> ${q2.rate.toFixed(0)})`, q2.rate !== q1.rate);
  await shot(page, 'queue');

  // the live job view of BIG: the partial preview with every tile drawn by state
  const live = await ctx.newPage();
  await live.goto(`${URL0}/#/job/${BIG}`);
  await live.waitForFunction(() => { const c = document.getElementById('tiles-canvas'); if (!c || !c.dataset.tiles) return false;
    const t = JSON.parse(c.dataset.tiles); return t.some((x) => x[1] === 'done') && t.some((x) => x[1] !== 'done'); }, null, { timeout: 60000 });
  const pv = await waitImage(live, '#preview-img');
  check(`the live preview is the film's size (${pv.w}x${pv.h})`, pv.w === 192 && pv.h === 144);
  const tilesApi = (await api(`/v1/jobs/${BIG}/tiles`)).tiles;
  const drawn = JSON.parse(await live.$eval('#tiles-canvas', (c) => c.dataset.tiles));
  check(`every tile is drawn (${drawn.length} of ${tilesApi.length})`, drawn.length === tilesApi.length);
  // kill the worker of a rendering tile: the tile is retried and drawn as such
  const victim = (await api(`/v1/jobs/${BIG}/tiles`)).tiles.find((t) => t.state === 'rendering' && t.pid);
  if (check('a tile of BIG is rendering with a worker pid', !!victim)) {
    process.kill(victim.pid, 'SIGKILL');
    await live.waitForFunction((id) => JSON.parse(document.getElementById('tiles-canvas').dataset.tiles)
      .some((x) => x[0] === id && x[1] === 'retried'), victim.id, { timeout: 60000 });
    check(`tile ${victim.id} is drawn as retried after its worker was killed`, true);
    check('the daemon counts the worker restart', (await api(`/v1/jobs/${BIG}`)).worker_restarts >= 1);
    await shot(live, 'job-live-retried');
  }
  await checkRateEta(live, BIG, 'job view, BIG', JOB_RATE);
  const legend = await live.textContent('.legend');
  check('the legend names every tile state', ['queued', 'rendering', 'done', 'failed', 'retried'].every((s) => legend.includes(s)), legend);
  await shot(live, 'job-live');
  await live.close();

  // priority change from the page
  await page.fill(`article.job[data-id="${SMALL}"] input.prio`, '5');
  await page.click(`article.job[data-id="${SMALL}"] button.act-priority`);
  let prio = -1;
  for (let i = 0; i < 40 && prio !== 5; i++) { await sleep(250); prio = (await api(`/v1/jobs/${SMALL}`)).priority; }
  check(`the priority set on the page reaches the daemon (${prio})`, prio === 5);
  await page.waitForFunction((id) => document.querySelector(`article.job[data-id="${id}"] input.prio`).value === '5', SMALL);

  // cancel BIG from the page
  check('BIG is still rendering before the cancel', (await api(`/v1/jobs/${BIG}`)).state === 'rendering');
  const bigButtons = await page.$$eval(`article.job[data-id="${BIG}"] .actions button`, (bs) => bs.filter((b) => !b.disabled).map((b) => b.textContent));
  check(`on a rendering job only Pause and Cancel are enabled (${bigButtons})`, bigButtons.join() === 'Pause,Cancel');
  await page.click(`article.job[data-id="${BIG}"] button.act-cancel`);
  await page.waitForSelector(`article.job[data-id="${BIG}"][data-state="cancelled"]`, { timeout: 15000 });
  check('the page shows BIG cancelled', (await page.textContent(`article.job[data-id="${BIG}"] .badge`)).includes('cancelled'));
  check('the daemon has BIG cancelled', (await api(`/v1/jobs/${BIG}`)).state === 'cancelled');
  await page.selectOption('#state-filter', 'cancelled');
  const shown = await page.$$eval('article.job', (a) => a.map((x) => x.dataset.id));
  check(`the state filter shows only cancelled jobs (${shown})`, shown.length === 1 && shown[0] === BIG);
  await shot(page, 'queue-filter-cancelled');
  await page.selectOption('#state-filter', '');

  // --- job view of SMALL once done ---
  await waitState(SMALL, 'done');
  await page.waitForSelector(`article.job[data-id="${SMALL}"][data-state="done"]`, { timeout: 15000 });
  await page.goto(`${URL0}/#/job/${SMALL}`);
  const prev = await waitImage(page, '#preview-img');
  check(`the preview loads at the film's size (${prev.w}x${prev.h})`, prev.w === 64 && prev.h === 48);
  check(`the preview is not empty (${prev.distinct} distinct colours)`, prev.distinct > 10);
  for (const m of ['x', 's', 'xs', 'spp', 'depth']) {
    const st = await waitImage(page, `#map-${m}`);
    check(`map ${m} loads at the film's size (${st.w}x${st.h})`, st.w === 64 && st.h === 48);
    check(`map ${m} is not empty (${st.distinct} values)`, st.distinct > 1);
  }
  await page.waitForFunction(() => { const c = document.getElementById('tiles-canvas'); return c && c.dataset.tiles && JSON.parse(c.dataset.tiles).every((t) => t[1] === 'done' || t[1] === 'retried'); });
  check('every tile of the done job is drawn as done', true);
  const rows = await page.$$eval('#timings tr', (r) => r.map((x) => x.textContent));
  check(`the stage timings are shown (${rows.length} rows)`, rows.length >= 5 && rows.some((r) => r.startsWith('rendering')));
  const f0 = await waitImage(page, '#final-img');
  await page.$eval('#exposure', (e) => { e.value = '2'; e.dispatchEvent(new Event('change')); });
  await page.waitForSelector('#final-img[data-exposure="2"]');
  await sleep(300);
  const f2 = await waitImage(page, '#final-img');
  check(`+2 EV brightens the final image (${f0.mean.toFixed(1)} -> ${f2.mean.toFixed(1)})`, f2.mean > f0.mean + 5);
  // a tile's log on click
  const t0 = (await api(`/v1/jobs/${SMALL}/tiles`)).tiles[0];
  const box = await page.$eval('#tiles-canvas', (c) => { const r = c.getBoundingClientRect(); return { x: r.left, y: r.top, sx: r.width / c.width }; });
  const sc = await page.$eval('#tiles-canvas', (c) => c.width / 64);
  await page.mouse.click(box.x + ((t0.rect[0] + t0.rect[2]) / 2) * sc * box.sx, box.y + ((t0.rect[1] + t0.rect[3]) / 2) * sc * box.sx);
  await page.waitForSelector(`pre.log[data-tile="${t0.id}"]`, { timeout: 15000 });
  const logText = await page.textContent('pre.log');
  const apiLog = await api(`/v1/jobs/${SMALL}/log?tile=${t0.id}`);
  check(`a click on tile ${t0.id} shows its log`, logText.length > 0 && logText === (apiLog || '(empty log)'));
  await shot(page, 'job-done');

  // --- comparison ---
  await waitState(TWIN, 'done');
  await page.goto(`${URL0}/#/compare?a=${TWIN}&b=${SMALL}`);
  const cm = await waitImage(page, '#cmp-img-map');
  check(`the ꟻLIP map loads (${cm.w}x${cm.h})`, cm.w === 64 && cm.h === 48 && cm.distinct > 1);
  for (const s of ['#cmp-img-a', '#cmp-img-b']) { const st = await waitImage(page, s); check(`${s} loads`, st.w === 64); }
  const flipShown = Number(await page.textContent('#cmp-metrics tr[data-metric="flip_ldr"] td'));
  const cmpApi = await api(`/v1/compare?a=${TWIN}&b=${SMALL}`);
  check(`the page's LDR-ꟻLIP is the API's (${flipShown} vs ${cmpApi.metrics.flip_ldr})`,
    Math.abs(flipShown - cmpApi.metrics.flip_ldr) <= 1e-4 * Math.abs(cmpApi.metrics.flip_ldr) + 1e-9);
  await page.waitForSelector('#plot-svg svg .series', { timeout: 15000 });
  const series = await page.$$eval('#plot-svg svg .series', (g) => g.map((x) => x.dataset.method));
  check(`the time-error plot has one curve per method (${series})`, series.length === 3 && series.includes('xs-adaptive'));
  await shot(page, 'compare');

  // --- a job whose tile 0 ran out of attempts ---
  await waitState(DOOMED, 'failed');
  const dj = await api(`/v1/jobs/${DOOMED}`);
  const dt = (await api(`/v1/jobs/${DOOMED}/tiles`)).tiles.find((t) => t.id === 0);
  check(`the API has DOOMED's tile 0 failed (${dt && dt.state}, ${dt && dt.attempts} attempts)`, dt && dt.state === 'failed' && dt.attempts === 2);
  await page.goto(`${URL0}/#/job/${DOOMED}`);
  await page.waitForFunction(() => { const c = document.getElementById('tiles-canvas'); return c && c.dataset.tiles && JSON.parse(c.dataset.tiles).length > 0; }, null, { timeout: 15000 });
  const dd = JSON.parse(await page.$eval('#tiles-canvas', (c) => c.dataset.tiles));
  check(`the job view draws tile 0 as failed (${JSON.stringify(dd.find((x) => x[0] === 0))})`, dd.some((x) => x[0] === 0 && x[1] === 'failed'));
  check('and no other tile as failed', dd.filter((x) => x[1] === 'failed').length === 1);
  const dbox = await page.$eval('#tiles-canvas', (c) => { const r = c.getBoundingClientRect(); return { x: r.left, y: r.top, sx: r.width / c.width }; });
  const dsc = await page.$eval('#tiles-canvas', (c) => c.width / 64);
  await page.mouse.click(dbox.x + ((dt.rect[0] + dt.rect[2]) / 2) * dsc * dbox.sx, dbox.y + ((dt.rect[1] + dt.rect[3]) / 2) * dsc * dbox.sx);
  await page.waitForSelector('pre.log[data-tile="0"]', { timeout: 15000 });
  const dinfo = await page.textContent('#tile-log h4');
  check(`a click on tile 0 labels it failed (${dinfo})`, /Tile 0: failed, 2 attempt/.test(dinfo));
  check('tile 0\'s log shows the worker dying', /doomed: this worker dies on tile 0/.test(await page.textContent('pre.log')));
  await shot(page, 'job-failed-tile');
  await page.goto(`${URL0}/#/queue`);
  await page.waitForSelector(`article.job[data-id="${DOOMED}"][data-state="failed"]`, { timeout: 15000 });
  check('the queue shows DOOMED failed', (await page.textContent(`article.job[data-id="${DOOMED}"] .badge`)).includes('failed'));
  const doomedButtons = await page.$$eval(`article.job[data-id="${DOOMED}"] .actions button`, (bs) => bs.filter((b) => !b.disabled).map((b) => b.textContent));
  check(`on a failed job only Retry is enabled (${doomedButtons})`, doomedButtons.join() === 'Retry');
  const qerr = await page.textContent(`article.job[data-id="${DOOMED}"] .c-error`).catch(() => '');
  check(`the queue shows DOOMED's error (${qerr})`, !!dj.error && qerr === dj.error && /tile 0/.test(qerr));
  await shot(page, 'queue-failed');

  // --- pause and resume from the queue: a job submitted now, so that it renders alone ---
  const MID = (await api('/v1/jobs', { method: 'POST', body: JSON.stringify({ scene_path: 'scene.json', name: 'mid-gold',
    film: { width: MID_W, height: MID_H }, render: { mode: 'gold', max_spp: MID_SPP } }) })).id;
  await page.waitForSelector(`article.job[data-id="${MID}"]`, { timeout: 15000 });
  await waitState(MID, 'rendering', 60);
  await checkRateEta(page, MID, 'queue, MID', QUEUE_RATE);
  check('MID is still rendering before the pause', (await api(`/v1/jobs/${MID}`)).state === 'rendering');
  await page.click(`article.job[data-id="${MID}"] button.act-pause`);
  await page.waitForSelector(`article.job[data-id="${MID}"][data-state="paused"]`, { timeout: 15000 });
  const pj = await api(`/v1/jobs/${MID}`);
  const pausedTiles = (await api(`/v1/jobs/${MID}/tiles`)).tiles;
  check(`the daemon has MID paused from rendering (${pj.state}, from ${pj.paused_from})`, pj.state === 'paused' && pj.paused_from === 'rendering');
  check(`the paused job has no samples/s and no ETA in the API (${pj.samples_per_second}, ${pj.eta_seconds})`,
    pj.samples_per_second === 0 && pj.eta_seconds === null);
  check(`and no tile rendering, no worker (${JSON.stringify(pj.tiles)}, ${pj.workers} workers)`, pj.tiles.rendering === 0 && pj.workers === 0);
  const pshown = await page.evaluate(QUEUE_RATE.get, MID);
  check(`the queue shows no samples/s and ETA for the paused job ("${pshown.rateText}", "${pshown.etaText}")`,
    pshown.rateText === '–' && pshown.etaText === '–');
  const btn = (sel) => page.$eval(`article.job[data-id="${MID}"] ${sel}`, (b) => !b.disabled);
  check('on the paused job Resume is enabled and Pause is not', (await btn('button.act-resume')) && !(await btn('button.act-pause')));
  await shot(page, 'queue-paused');
  await sleep(2000);
  const pj2 = await api(`/v1/jobs/${MID}`);
  check(`nothing renders while paused (tiles done ${pj.tiles.done} -> ${pj2.tiles.done}, samples ${pj.samples.done} -> ${pj2.samples.done})`,
    pj2.state === 'paused' && pj2.tiles.done === pj.tiles.done && pj2.samples.done === pj.samples.done);
  await page.click(`article.job[data-id="${MID}"] button.act-resume`);
  await page.waitForFunction((id) => { const a = document.querySelector(`article.job[data-id="${id}"]`); return a && a.dataset.state !== 'paused'; }, MID, { timeout: 15000 });
  const rj = await api(`/v1/jobs/${MID}`);
  check(`the daemon has MID back in its state after Resume (${rj.state})`, ['rendering', 'stitching', 'done'].includes(rj.state) && !('paused_from' in rj));
  const mdone = await waitState(MID, 'done', 150);
  await page.waitForSelector(`article.job[data-id="${MID}"][data-state="done"]`, { timeout: 15000 });
  check(`the page shows MID done after the resume (${mdone.tiles.done}/${mdone.tiles.total} tiles)`, mdone.tiles.done === mdone.tiles.total);
  check(`MID's time paused counts the 2 s wait (${mdone.timings.paused.toFixed(2)} s)`, mdone.timings.paused >= 2);
  const mtiles = (await api(`/v1/jobs/${MID}/tiles`)).tiles;
  const kept = pausedTiles.filter((t) => t.state === 'done');
  check(`the ${kept.length} tiles done before the pause were kept, not rendered again`,
    kept.length >= 1 && kept.every((t) => { const n = mtiles.find((x) => x.id === t.id); return n.state === 'done' && n.attempts === t.attempts; }));

  // --- retry from the job view: the fault "fixed", DOOMED's failed tile renders and it ends done ---
  fs.unlinkSync(process.env.XS_DOOM_FLAG);
  await page.goto(`${URL0}/#/job/${DOOMED}`);
  await page.waitForSelector('.jobhead button.act-retry:not([disabled])', { timeout: 15000 });
  await page.click('.jobhead button.act-retry');
  await page.waitForSelector('.jobhead .badge[data-state="done"]', { timeout: 120000 });
  const rd = await api(`/v1/jobs/${DOOMED}`);
  check(`the daemon has DOOMED done after Retry on the page (${rd.state}, error ${rd.error})`, rd.state === 'done' && rd.tiles.done === rd.tiles.total);
  const rt0 = (await api(`/v1/jobs/${DOOMED}/tiles`)).tiles.find((t) => t.id === 0);
  check(`its tile 0 is done now (${rt0.state}, ${rt0.attempts} attempts)`, rt0.state === 'done');
  await page.waitForFunction(() => { const c = document.getElementById('tiles-canvas'); return c && c.dataset.tiles &&
    JSON.parse(c.dataset.tiles).every((t) => t[1] === 'done' || t[1] === 'retried'); }, null, { timeout: 15000 });
  check('the job view draws no tile failed any more', true);
  await shot(page, 'job-retried-done');
  await page.goto(`${URL0}/#/queue`);
  await page.waitForSelector(`article.job[data-id="${DOOMED}"][data-state="done"]`, { timeout: 15000 });
  check('the queue shows DOOMED done, without an error', !(await page.$(`article.job[data-id="${DOOMED}"] .c-error`)));

  // --- the batch view: pause, resume, retry and cancel of whole batches ---
  const mkBatch = (name, w, h, spp, seeds) => api('/v1/batches', { method: 'POST', body: JSON.stringify({ name,
    base: { scene_path: 'scene.json', film: { width: w, height: h }, render: { mode: 'gold', max_spp: spp } },
    sweep: { field: 'film.seed', values: seeds } }) });
  const batchOf = (id) => api(`/v1/batches/${id}`);
  async function batchUntil(id, what, ok, seconds = 120) {
    for (let i = 0; i < seconds * 4; i++) { const b = await batchOf(id); if (ok(b)) return b; await sleep(250); }
    throw new Error(`batch ${id} not ${what} after ${seconds}s`);
  }
  const changedBy = async (id, label) => {
    const h = await page.waitForSelector(`#batch-msg p[data-batch="${id}"]`, { timeout: 15000 });
    const n = Number(await h.getAttribute('data-changed'));
    check(`the page says how many jobs ${label} changed (${await h.textContent()})`, n >= 1);
    return n;
  };
  const brow = (id) => `article.batch[data-id="${id}"]`;
  // The batch's bar: its value (the share done), its label, and each segment's share.
  const bbar = (id) => page.$eval(`${brow(id)} .progress`, (p) => ({
    value: Number(p.dataset.value), now: p.getAttribute('aria-valuenow'),
    label: p.querySelector('.plabel').textContent,
    seg: Object.fromEntries([...p.querySelectorAll('.seg')].map((s) => [s.dataset.kind, Number(s.dataset.share)])),
    width: Object.fromEntries([...p.querySelectorAll('.seg')].map((s) => [s.dataset.kind, s.getBoundingClientRect().width])),
    full: p.getBoundingClientRect().width,
  }));
  const benabled = (id, act) => page.$eval(`${brow(id)} button.act-${act}`, (b) => !b.disabled);
  await page.goto(`${URL0}/#/batches`);
  const B1 = (await mkBatch('e2e-pause', 64, 48, 160, [1, 2, 3])).id;
  await page.waitForSelector(brow(B1), { timeout: 15000 });
  await batchUntil(B1, 'rendering', (b) => b.counts.rendering >= 1, 60);
  await page.waitForSelector(`${brow(B1)}[data-state="running"]`, { timeout: 15000 });
  await page.click(`${brow(B1)} button.act-pause`);
  const np = await changedBy(B1, 'Pause');
  await page.waitForSelector(`${brow(B1)}[data-state="paused"]`, { timeout: 15000 });
  const bp = await batchOf(B1);
  check(`the daemon has batch ${B1} paused, every unfinished job (${JSON.stringify(bp.counts)}, ${np} changed)`,
    bp.state === 'paused' && bp.counts.paused === np && bp.counts.paused + bp.counts.done === 3);
  check(`the batch view shows its counts (${await page.textContent(`${brow(B1)} .c-counts`)})`,
    (await page.textContent(`${brow(B1)} .c-counts`)).includes(`${bp.counts.paused} paused`));
  check('on the paused batch Resume and Cancel are enabled, Pause and Retry are not',
    (await benabled(B1, 'resume')) && (await benabled(B1, 'cancel')) && !(await benabled(B1, 'pause')) && !(await benabled(B1, 'retry')));
  await shot(page, 'batches-paused');
  await sleep(1500);
  const bp2 = await batchOf(B1);
  check(`nothing of the paused batch renders (samples done ${bp.samples.done} -> ${bp2.samples.done})`, bp2.samples.done === bp.samples.done && bp2.state === 'paused');
  await page.click(`${brow(B1)} button.act-resume`);
  await page.waitForSelector(`#batch-msg p[data-batch="${B1}"]:has-text("Resume")`, { timeout: 15000 });
  const nr = Number(await page.getAttribute(`#batch-msg p[data-batch="${B1}"]`, 'data-changed'));
  check(`Resume changed the ${np} paused jobs (${nr})`, nr === np);
  const bd = await batchUntil(B1, 'done', (b) => b.state === 'done', 150);
  await page.waitForSelector(`${brow(B1)}[data-state="done"]`, { timeout: 15000 });
  const bprog = await page.$eval(`${brow(B1)} .progress`, (p) => Number(p.dataset.value));
  check(`the batch view shows ${B1} done, progress ${bprog}, "${await page.textContent(`${brow(B1)} .c-counts`)}"`,
    bd.counts.done === 3 && bprog === 1 && (await page.textContent(`${brow(B1)} .c-counts`)) === '3/3 done');
  const bb1 = await bbar(B1);
  check(`the done batch's bar is all done, 100 % (${JSON.stringify(bb1)})`, bb1.label === '100 % done' &&
    bb1.now === '100' && bb1.seg.done === 1 && bb1.seg.failed === 0 && bb1.seg.cancelled === 0);
  await page.click(`${brow(B1)} button.act-jobs`);
  await page.waitForSelector(`${brow(B1)} .bjoblist li`, { timeout: 15000 });
  const listed = await page.$$eval(`${brow(B1)} .bjoblist li`, (li) => li.map((x) => x.dataset.id + ':' + x.querySelector('.badge').dataset.state));
  const want = bd.jobs.map((j) => j.id + ':done');
  check(`its jobs are listed, in batch order, done (${listed})`, JSON.stringify(listed) === JSON.stringify(want));

  // a batch whose jobs fail (tile 0 of each dies while the fault is on), retried from the page
  fs.writeFileSync(process.env.XS_DOOM_FLAG, '');
  const B2 = (await mkBatch('doomed-e2e', 32, 24, 8, [1, 2])).id;
  await page.waitForSelector(brow(B2), { timeout: 15000 });
  const bf = await batchUntil(B2, 'failed', (b) => b.state === 'failed', 120);
  await page.waitForSelector(`${brow(B2)}[data-state="failed"]`, { timeout: 15000 });
  check(`batch ${B2} failed with both jobs (${JSON.stringify(bf.counts)})`, bf.counts.failed === 2);
  const bb2 = await bbar(B2);
  check(`the failed batch's bar shows its jobs failed, 0 % done (${JSON.stringify(bb2)})`, bb2.value === 0 &&
    bb2.label === '0 % done · 2 failed' && bb2.seg.failed === 1 && bb2.seg.done === 0 &&
    bb2.width.failed > bb2.full - 3);
  check('on the failed batch only Retry is enabled', (await benabled(B2, 'retry')) && !(await benabled(B2, 'pause')) &&
    !(await benabled(B2, 'resume')) && !(await benabled(B2, 'cancel')));
  await shot(page, 'batches-failed');
  fs.unlinkSync(process.env.XS_DOOM_FLAG);
  await page.click(`${brow(B2)} button.act-retry`);
  check('Retry changed both failed jobs', (await changedBy(B2, 'Retry')) === 2);
  const br = await batchUntil(B2, 'done', (b) => b.state === 'done', 120);
  await page.waitForSelector(`${brow(B2)}[data-state="done"]`, { timeout: 15000 });
  check(`the retried batch ends done (${JSON.stringify(br.counts)})`, br.counts.done === 2);

  // a batch cancelled from the page: frames of about a minute each, so none ends before
  const B3 = (await mkBatch('e2e-cancel', 64, 48, 4096, [1, 2])).id;
  await page.waitForSelector(`${brow(B3)} button.act-cancel:not([disabled])`, { timeout: 15000 });
  await page.click(`${brow(B3)} button.act-cancel`);
  check('Cancel changed both jobs', (await changedBy(B3, 'Cancel')) === 2);
  await page.waitForSelector(`${brow(B3)}[data-state="cancelled"]`, { timeout: 15000 });
  const bc = await batchOf(B3);
  check(`the daemon has batch ${B3} cancelled (${JSON.stringify(bc.counts)})`, bc.state === 'cancelled' && bc.counts.cancelled === 2);
  const bb3 = await bbar(B3);
  check(`the cancelled batch's bar shows it cancelled, 0 % done, not 100 % (${JSON.stringify(bb3)})`,
    bb3.value === 0 && bb3.now === '0' && bb3.label === '0 % done · 2 cancelled' && bb3.seg.cancelled === 1 &&
    bb3.seg.done === 0 && bb3.seg.running === 0 && bb3.width.cancelled > bb3.full - 3);
  check('on the cancelled batch no control is enabled',
    !(await Promise.all(['pause', 'resume', 'retry', 'cancel'].map((a) => benabled(B3, a)))).some(Boolean));
  await shot(page, 'batches');

  // --- the user study: a scripted participant ---
  const record = []; // {scene, condition, correct}
  async function runSession(condition, participant, plan) {
    await page.goto(`${URL0}/#/study?participant=${participant}&condition=${condition}&pairs=sa:${TWIN}:${SMALL},sb:${TWIN}:${SMALL}`);
    await page.waitForSelector('.pair .p-gold option', { state: 'attached' });
    await page.click('#study-start');
    await page.waitForSelector('#stage:not([hidden])');
    const session = Number(await page.$eval('#stage', (s) => s.dataset.session || 0).catch(() => 0))
      || Number(await page.waitForFunction(() => document.getElementById('stage').dataset.session).then((h) => h.jsonValue()));
    const bg = await page.$eval('#stage', (s) => getComputedStyle(s).backgroundColor);
    check(`the study background is 50% grey (${bg})`, bg === 'rgb(128, 128, 128)');
    const clicks = [];
    for (let k = 0; k < 2; k++) {
      await page.waitForSelector('#stage[data-phase="ready"] #trial-go', { timeout: 30000 });
      const seq = Number(await page.$eval('#stage', (s) => s.dataset.trial));
      await page.click('#trial-go');
      let shownJobs;
      if (condition === 'no_reference') {
        await page.waitForSelector('#stage[data-phase="first"] img.stim');
        const a = await page.$eval('img.stim', (im) => ({ job: im.dataset.job, w: im.getBoundingClientRect().width, nw: im.naturalWidth, dpr: devicePixelRatio }));
        check(`stimulus at 1:1 pixels (${a.w} css px for ${a.nw} px)`, Math.abs(a.w - a.nw / a.dpr) < 0.01);
        if (k === 0) await shot(page, 'study-first');
        await page.waitForSelector('#stage[data-phase="grey"]', { timeout: 10000 });
        check('nothing but grey between the images', (await page.$$('#stage img')).length === 0);
        await page.waitForSelector('#stage[data-phase="second"] img.stim', { timeout: 10000 });
        const b = await page.$eval('img.stim', (im) => im.dataset.job);
        shownJobs = [a.job, b];
      } else {
        await page.waitForSelector('#stage[data-phase="view"] img.stim');
        const v = await page.$$eval('img.stim', (ims) => ims.map((im) => im.dataset.job));
        const ref = await page.$eval('.reftop img', (im) => im.dataset.job);
        check(`the reference on top is the gold image (${ref})`, ref === TWIN && v.length === 3);
        shownJobs = [await page.$eval('.slot-left img', (im) => im.dataset.job), await page.$eval('.slot-right img', (im) => im.dataset.job)];
        if (k === 0) await shot(page, 'study-reference');
      }
      await page.waitForSelector('#stage[data-phase="question"] button.answer', { timeout: 15000 });
      if (k === 0) await shot(page, 'study-question');
      // plan[k]: answer right or wrong on purpose. Right = the selective image is the worse
      // one (no reference) / the gold image is the closer one (reference).
      const target = condition === 'no_reference' ? SMALL : TWIN;
      const right = shownJobs.indexOf(target);
      const choice = plan[k] ? right : 1 - right;
      await page.click(`button.answer[data-choice="${choice}"]`);
      await page.waitForFunction((s) => window.__xsStudyLog.some((e) => e.phase === 'answered' && e.seq === s), seq);
      clicks.push({ seq, choice, shownJobs });
      const scene = (await api(`/v1/study/sessions/${session}`)).trials.find((t) => t.seq === seq).scene;
      record.push({ scene, condition, correct: plan[k] });
    }
    await page.waitForSelector('#stage[data-phase="done"]', { timeout: 15000 });
    // display times from the page's own log
    const logs = await page.evaluate(() => window.__xsStudyLog);
    const at = (ph, seq) => logs.find((e) => e.phase === ph && e.seq === seq).t;
    for (const { seq } of clicks) {
      if (condition === 'no_reference') {
        const d1 = at('grey', seq) - at('first', seq), d2 = at('second', seq) - at('grey', seq), d3 = at('question', seq) - at('second', seq);
        check(`trial ${seq}: 4 s, 2 s grey, 4 s (${d1.toFixed(0)}, ${d2.toFixed(0)}, ${d3.toFixed(0)} ms)`,
          Math.abs(d1 - 4000) < 400 && Math.abs(d2 - 2000) < 400 && Math.abs(d3 - 4000) < 400);
      } else {
        const d = at('question', seq) - at('view', seq);
        check(`trial ${seq}: 8 s with the reference (${d.toFixed(0)} ms)`, Math.abs(d - 8000) < 400);
      }
    }
    // the stored answers are the clicks
    const stored = await api(`/v1/study/sessions/${session}`);
    for (const c of clicks) {
      const t = stored.trials.find((x) => x.seq === c.seq);
      const goldSlot = c.shownJobs.indexOf(TWIN);
      check(`stored trial ${c.seq}: choice ${t.choice} = click ${c.choice}, gold slot ${t.gold_slot} = shown ${goldSlot}`,
        t.choice === c.choice && t.gold_slot === goldSlot);
      const want = condition === 'no_reference' ? c.choice !== goldSlot : c.choice === goldSlot;
      check(`stored trial ${c.seq} scored ${t.correct}, expected ${want}`, t.correct === want);
    }
    return session;
  }
  await runSession('no_reference', 'w1', [true, false]);
  await runSession('reference', 'w2', [true, true]);

  // the known table: 24 participants, 20 choosing the gold image as closer
  for (let p = 0; p < 24; p++) {
    const s = await api('/v1/study/sessions', { method: 'POST', body: JSON.stringify({ participant: `k${p}`, condition: 'reference', pairs: [{ scene: 'table3', gold: TWIN, test: SMALL }] }) });
    const gs = s.trials[0].images.indexOf(TWIN);
    await api('/v1/study/answers', { method: 'POST', body: JSON.stringify({ session: s.session, seq: 0, choice: p < 20 ? gs : 1 - gs }) });
    record.push({ scene: 'table3', condition: 'reference', correct: p < 20 });
  }

  // the results view against values computed here
  await page.goto(`${URL0}/#/results`);
  await page.waitForSelector('#results-table tbody tr');
  const table = await page.$$eval('#results-table tbody tr', (trs) => trs.map((tr) => ({ ...tr.dataset,
    cells: [...tr.children].map((td) => td.textContent) })));
  const groups = {};
  for (const r of record) {
    const k = r.scene + '/' + r.condition;
    groups[k] = groups[k] || { n: 0, c: 0 };
    groups[k].n++;
    if (r.correct) groups[k].c++;
  }
  check(`one results row per scene and condition (${table.length} vs ${Object.keys(groups).length})`, table.length === Object.keys(groups).length);
  for (const [k, g] of Object.entries(groups)) {
    const [scene, condition] = k.split('/');
    const row = table.find((t) => t.scene === scene && t.condition === condition);
    if (!check(`results row ${k}`, !!row)) continue;
    const chi2 = (g.c - g.n / 2) ** 2 / (g.n / 2) + ((g.n - g.c) - g.n / 2) ** 2 / (g.n / 2);
    const p = pChi2df1(chi2);
    check(`${k}: ${g.c}/${g.n} shown (${row.cells[2]}, ${row.cells[3]})`, row.cells[2] === String(g.n) && row.cells[3] === String(g.c));
    check(`${k}: chi2 ${row.chi2} = ${chi2.toFixed(6)}`, Math.abs(Number(row.chi2) - chi2) < 1e-9);
    check(`${k}: p ${row.p} = ${p.toFixed(8)}`, Math.abs(Number(row.p) - p) < 1e-8 * Math.max(1, p) + 1e-10);
    check(`${k}: % correct ${row.cells[4]}`, row.cells[4].startsWith((100 * g.c / g.n).toFixed(1)));
  }
  const t3 = table.find((t) => t.scene === 'table3');
  check(`table3 (20 of 24) shows chi2 10.667 and p 0.00109 (${t3 && t3.cells[5]}, ${t3 && t3.cells[6]})`,
    t3 && t3.cells[5] === '10.667' && t3.cells[6].startsWith('0.00109'));
  check('the figure 8 chart has a bar per row', (await page.$$('#results-chart rect.bar[data-scene]')).length === table.length);
  await shot(page, 'results');
  const [dl] = await Promise.all([page.waitForEvent('download'), page.click('#csv-results')]);
  const csv = fs.readFileSync(await dl.path(), 'utf8');
  check('the CSV export has the table3 row', /^table3,reference,24,20,83\.3333,7\.6073,10\.666667,0\.00109/m.test(csv), csv);

  // --- phone width ---
  const phone = await ctx.newPage();
  await phone.setViewportSize({ width: 390, height: 844 });
  await phone.goto(URL0 + '/#/queue');
  await phone.waitForSelector(`article.job[data-id="${SMALL}"]`);
  const sw = await phone.evaluate(() => document.documentElement.scrollWidth);
  check(`the queue fits a phone's width (${sw} px)`, sw <= 391);
  await shot(phone, 'phone-queue');
  await phone.goto(`${URL0}/#/job/${SMALL}`);
  await waitImage(phone, '#map-xs');
  const sw2 = await phone.evaluate(() => document.documentElement.scrollWidth);
  check(`the job view fits a phone's width (${sw2} px)`, sw2 <= 391);
  await shot(phone, 'phone-job');
  await phone.goto(URL0 + '/#/batches');
  await phone.waitForSelector('article.batch');
  const sw3 = await phone.evaluate(() => document.documentElement.scrollWidth);
  check(`the batch view fits a phone's width (${sw3} px)`, sw3 <= 391);
  await shot(phone, 'phone-batches');
  await phone.close();

  // --- the daemon goes away ---
  await page.goto(URL0 + '/#/queue');
  await page.waitForSelector('#live-state[data-state="open"]');
  // The queue on screen first (on a loaded machine the list can come after the live feed).
  await page.waitForFunction(() => document.querySelectorAll('article.job').length >= 2, null, { timeout: 20000 });
  phase = 'stopped';
  process.kill(Number(process.env.XSD_PID), 'SIGTERM');
  await page.waitForFunction(() => /Cannot reach the xsd daemon/.test(document.getElementById('banner').textContent), null, { timeout: 20000 });
  const b2 = await page.textContent('#banner');
  check('with xsd stopped the page says it cannot reach it', /Cannot reach the xsd daemon at 127\.0\.0\.1:\d+: is it running\?/.test(b2), b2);
  check('and the queue is still on screen', (await page.$$('article.job')).length >= 2);
  await shot(page, 'unreachable');

  check(`no script errors on the page (${pageErrors.join(' | ')})`, pageErrors.length === 0);
  const seen = Object.entries(loadErrors.expected).map(([k, n]) => `${k}: ${n}`).join('; ');
  check(`every failed load is an expected case (${seen || 'none'})`, loadErrors.unexpected.length === 0,
    `${loadErrors.unexpected.length} not expected:\n  ${loadErrors.unexpected.join('\n  ')}`);
  check('the 401s provoked without and with a wrong token were seen',
    loadErrors.expected['no token yet: 401'] > 0 && loadErrors.expected['a wrong token: 401'] > 0, seen);
  exitCode = failures ? 1 : 0;
} catch (e) {
  console.error('FAIL: ' + (e.stack || e));
  failures++;
  if (page) {
    await shot(page, 'failure').catch(() => {});
    console.error('page console:\n' + consoleLines.slice(-30).join('\n'));
    console.error('page text: ' + (await page.textContent('body').catch(() => '?')).slice(0, 2000));
  }
} finally {
  await ctx.close();
}
console.log(`${checks} browser checks, ${failures} failed`);
process.exit(failures ? 1 : exitCode);
