// The user study of the paper's section 6.2 as a kit: a two-alternative forced choice between a
// gold render and a selective one of the same scene, in one of two conditions, one trial per
// scene per participant, on a 50% grey background with the images at 1:1 pixels.
//   no_reference: the two images one after the other, 4 s each with 2 s of grey between;
//                 "which one was worse?" (first / second)
//   reference:    the gold image on top, the pair side by side below, for 8 s;
//                 "which of the two is closer to the top one?" (left / right)
// The daemon randomises the order of the trials and which slot holds the gold image
// (POST /v1/study/sessions) and stores each answer (POST /v1/study/answers).
import { json, send, imageURL } from './api.js';
import { el, clear, errorBox } from './ui.js';

export const TIMING = { single: 4000, grey: 2000, reference: 8000 };

export function studyView(root, params) {
  const urls = [];
  let timers = [];
  const who = el('input', { id: 'participant', required: true, maxlength: '64', placeholder: 'p01' });
  const cond = el('select', { id: 'condition' },
    el('option', { value: 'no_reference', text: 'no reference (one after the other: which is worse?)' }),
    el('option', { value: 'reference', text: 'reference (gold on top: which is closer?)' }));
  if (params.get('condition')) cond.value = params.get('condition');
  const pairsBox = el('div', { class: 'pairs', id: 'pairs' });
  const msg = el('div', { class: 'msg' });
  const start = el('button', { type: 'submit', id: 'study-start', text: 'Start the session' });
  const addPair = el('button', { type: 'button', id: 'add-pair', text: 'Add a pair' });
  const form = el('form', { class: 'study-setup', id: 'study-form' },
    el('h2', { text: 'User study (2AFC, paper section 6.2)' }),
    el('p', { class: 'hint', text: 'Each pair is two finished jobs of one scene: the gold standard and a selective render. ' +
      'Each participant sees one trial per scene, in one condition.' }),
    el('label', {}, 'Participant ', who), el('label', {}, 'Condition ', cond),
    pairsBox, el('div', { class: 'actions' }, addPair, start), msg);
  const stage = el('div', { class: 'stage', id: 'stage', hidden: true, dataset: { phase: 'idle' } });
  root.append(form, stage);
  let jobs = [];

  function pairRow(p = {}) {
    const opts = (sel, want) => {
      for (const j of jobs)
        sel.append(el('option', { value: j.id, text: `${j.id} ${j.name || ''} (${j.mode})`, selected: j.id === want }));
      return sel;
    };
    const row = el('div', { class: 'pair' },
      el('label', {}, 'scene ', el('input', { class: 'p-scene', value: p.scene || '', required: true, maxlength: '64' })),
      el('label', {}, 'gold ', opts(el('select', { class: 'p-gold' }), p.gold)),
      el('label', {}, 'selective ', opts(el('select', { class: 'p-test' }), p.test)),
      el('button', { type: 'button', class: 'p-remove', text: 'Remove', onclick: () => row.remove() }));
    pairsBox.append(row);
  }
  addPair.addEventListener('click', () => pairRow());

  (async () => {
    try { jobs = (await json('/v1/jobs?state=done&limit=500')).jobs; } catch (e) { msg.append(errorBox(e)); return; }
    // ?pairs=scene:gold:test,... prefills the pairs.
    const pre = (params.get('pairs') || '').split(',').filter(Boolean).map((s) => {
      const [scene, gold, test] = s.split(':');
      return { scene, gold, test };
    });
    if (pre.length) pre.forEach(pairRow); else pairRow();
    if (params.get('participant')) who.value = params.get('participant');
  })();

  form.addEventListener('submit', async (ev) => {
    ev.preventDefault();
    clear(msg);
    const pairs = [...pairsBox.querySelectorAll('.pair')].map((r) => ({
      scene: r.querySelector('.p-scene').value.trim(),
      gold: r.querySelector('.p-gold').value, test: r.querySelector('.p-test').value }));
    try {
      const s = await send('POST', '/v1/study/sessions', { participant: who.value.trim(), condition: cond.value, pairs });
      await runSession(s);
    } catch (e) { msg.append(errorBox(e)); showSetup(); }
  });

  function showSetup() { stage.hidden = true; form.hidden = false; document.body.classList.remove('in-study'); }

  const log = (window.__xsStudyLog = []);
  function phase(p, seq, extra = {}) {
    stage.dataset.phase = p;
    stage.dataset.trial = seq === undefined ? '' : String(seq);
    log.push({ phase: p, seq, t: performance.now(), ...extra });
  }
  const wait = (ms) => new Promise((r) => timers.push(setTimeout(r, ms)));

  // An <img> shown at 1:1 device pixels, whatever the zoom.
  function onePixel(url, job) {
    return new Promise((resolve, reject) => {
      const im = el('img', { class: 'stim', alt: '', dataset: { job } });
      im.onload = () => {
        const dpr = window.devicePixelRatio || 1;
        im.style.width = im.naturalWidth / dpr + 'px';
        im.style.height = im.naturalHeight / dpr + 'px';
        resolve(im);
      };
      im.onerror = () => reject(new Error(`cannot load the image of ${job}`));
      im.src = url;
    });
  }

  async function loadImages(s) {
    const need = new Set();
    for (const t of s.trials) { t.images.forEach((i) => need.add(i)); if (t.reference) need.add(t.reference); }
    const map = {};
    for (const id of need) {
      const u = await imageURL(`/v1/jobs/${id}/preview.png`);
      urls.push(u);
      map[id] = u;
    }
    return map;
  }

  function choose(labels) {
    return new Promise((resolve) => {
      const t0 = performance.now();
      const box = el('div', { class: 'choice' });
      labels.forEach((l, i) => box.append(el('button', { type: 'button', class: 'answer', dataset: { choice: String(i) },
        text: l, onclick: () => resolve({ choice: i, ms: performance.now() - t0 }) })));
      stage.append(box);
    });
  }

  async function runSession(s) {
    form.hidden = true;
    stage.hidden = false;
    document.body.classList.add('in-study');
    stage.dataset.session = String(s.session);
    stage.dataset.condition = s.condition;
    clear(stage).append(el('p', { class: 'stage-text', text: 'Loading the images…' }));
    const url = await loadImages(s);
    const noRef = s.condition === 'no_reference';
    for (const t of s.trials) {
      clear(stage);
      phase('ready', t.seq);
      await new Promise((resolve) => stage.append(el('div', { class: 'stage-text' },
        el('p', { text: `Trial ${t.seq + 1} of ${s.trials.length}. ` + (noRef
          ? 'Two images will be shown one after the other. Afterwards say which one was worse.'
          : 'A reference image is shown on top and two images below it. Afterwards say which of the two is closer to the reference.') }),
        el('button', { type: 'button', id: 'trial-go', text: 'Show', onclick: resolve }))));
      clear(stage);
      let labels;
      if (noRef) {
        const [a, b] = await Promise.all(t.images.map((id) => onePixel(url[id], id)));
        stage.append(el('div', { class: 'single' }, a));
        phase('first', t.seq, { job: t.images[0] });
        await wait(TIMING.single);
        clear(stage);
        phase('grey', t.seq);
        await wait(TIMING.grey);
        stage.append(el('div', { class: 'single' }, b));
        phase('second', t.seq, { job: t.images[1] });
        await wait(TIMING.single);
        labels = ['First', 'Second'];
      } else {
        const [ref, a, b] = await Promise.all([onePixel(url[t.reference], t.reference),
          ...t.images.map((id) => onePixel(url[id], id))]);
        stage.append(el('div', { class: 'refview' }, el('div', { class: 'reftop' }, ref),
          el('div', { class: 'refpair' }, el('div', { class: 'slot-left' }, a), el('div', { class: 'slot-right' }, b))));
        phase('view', t.seq, { jobs: t.images });
        await wait(TIMING.reference);
        labels = ['Left', 'Right'];
      }
      clear(stage);
      stage.append(el('p', { class: 'stage-text', text: noRef ? 'Which image was worse?'
        : 'Which of the two lower images was closer to the top one?' }));
      phase('question', t.seq);
      const a = await choose(labels);
      await send('POST', '/v1/study/answers', { session: s.session, seq: t.seq, choice: a.choice,
        response_ms: Math.round(a.ms) });
      log.push({ phase: 'answered', seq: t.seq, choice: a.choice, t: performance.now() });
    }
    clear(stage).append(el('div', { class: 'stage-text' }, el('p', { text: 'Thank you: the session is complete.' }),
      el('button', { type: 'button', id: 'study-again', text: 'Next participant', onclick: () => { showSetup(); who.value = ''; } })));
    phase('done');
  }

  return () => {
    timers.forEach(clearTimeout);
    timers = [];
    urls.forEach((u) => URL.revokeObjectURL(u));
    document.body.classList.remove('in-study');
  };
}
