// The page's entry: the token form, the banner that says when the daemon cannot be reached or
// refuses the token, and the hash router (#/queue, #/batches, #/job/ID, #/compare, #/study,
// #/results).
import { getToken, setToken, onHealth, json } from './api.js';
import { clear, el } from './ui.js';
import { queueView } from './queue.js';
import { batchesView } from './batches.js';
import { jobView } from './job.js';
import { compareView } from './compare.js';
import { studyView } from './study.js';
import { resultsView } from './results.js';

const view = document.getElementById('view');
const banner = document.getElementById('banner');
const tokenInput = document.getElementById('token');
let stopCurrent = null;

function showBanner(err) {
  if (!err) {
    banner.hidden = true;
    banner.textContent = '';
    banner.className = 'banner';
    delete document.body.dataset.problem;
    return;
  }
  banner.hidden = false;
  banner.className = 'banner error';
  document.body.dataset.problem = err.kind;
  if (err.kind === 'unauthorized') {
    banner.textContent = (getToken() ? 'The daemon refused this token' : 'The daemon needs a token') +
      ` (${err.message}). Enter the token from xsd's --token-file above.`;
    tokenInput.focus();
  } else {
    banner.textContent = err.message + ' Retrying in the background.';
  }
}
onHealth(showBanner);

document.getElementById('token-form').addEventListener('submit', (ev) => {
  ev.preventDefault();
  setToken(tokenInput.value.trim());
  route();
});
tokenInput.value = getToken();

function route() {
  if (stopCurrent) {
    try { stopCurrent(); } catch (e) { console.error(e); }
    stopCurrent = null;
  }
  const hash = location.hash || '#/queue';
  const [path, query] = hash.slice(1).split('?');
  const parts = path.split('/').filter(Boolean);
  const params = new URLSearchParams(query || '');
  for (const a of document.querySelectorAll('nav a'))
    a.classList.toggle('active', a.dataset.nav === parts[0]);
  clear(view);
  const views = {
    queue: () => queueView(view, params),
    batches: () => batchesView(view, params),
    job: () => jobView(view, decodeURIComponent(parts[1] || '')),
    compare: () => compareView(view, params),
    study: () => studyView(view, params),
    results: () => resultsView(view, params),
  };
  const make = views[parts[0]];
  if (!make) {
    view.append(el('p', { class: 'error-box', text: `No such page: ${hash}` }));
    return;
  }
  stopCurrent = make() || null;
}

window.addEventListener('hashchange', route);
route();
// A first health check, so an unreachable daemon or a wrong token shows at once.
json('/v1/health').catch(() => {});
