// The page's only way to the daemon: the public JSON API of docs/API.md, same origin.
// Every call carries the bearer token the user typed (kept in localStorage), and every failure
// becomes an ApiError whose kind says what the user should do: "unreachable" (the daemon is
// not answering), "unauthorized" (missing or wrong token) or "http" (any other error answer).

const TOKEN_KEY = 'xsfarm-token';

export class ApiError extends Error {
  constructor(kind, message, status = 0, field = null) {
    super(message);
    this.kind = kind;
    this.status = status;
    this.field = field;
  }
}

export function getToken() {
  return localStorage.getItem(TOKEN_KEY) || '';
}

export function setToken(t) {
  if (t) localStorage.setItem(TOKEN_KEY, t);
  else localStorage.removeItem(TOKEN_KEY);
}

function headers(extra = {}) {
  const h = { ...extra };
  const t = getToken();
  if (t) h.Authorization = 'Bearer ' + t;
  return h;
}

async function errorOf(res) {
  let msg = res.status + ' ' + res.statusText, field = null;
  try {
    const j = await res.json();
    if (j && j.error) {
      msg = j.error.message;
      field = j.error.field || null;
    }
  } catch (e) { /* not JSON */ }
  const kind = res.status === 401 ? 'unauthorized' : 'http';
  return new ApiError(kind, msg, res.status, field);
}

// Listeners told about every call's outcome (the banner uses it).
const listeners = new Set();
export function onHealth(fn) { listeners.add(fn); }
function tell(err) { for (const fn of listeners) fn(err); }

export async function raw(path, opts = {}) {
  let res;
  try {
    res = await fetch(path, { ...opts, headers: headers(opts.headers || {}) });
  } catch (e) {
    if (e.name === 'AbortError') throw e;
    const err = new ApiError('unreachable',
      `Cannot reach the xsd daemon at ${location.host}: is it running? (${e.message})`);
    tell(err);
    throw err;
  }
  if (!res.ok) {
    const err = await errorOf(res);
    if (err.kind === 'unauthorized') tell(err);
    throw err;
  }
  tell(null);
  return res;
}

export async function json(path, opts = {}) {
  const res = await raw(path, opts);
  return res.json();
}

export function send(method, path, body) {
  const opts = { method };
  if (body !== undefined) {
    opts.body = JSON.stringify(body);
    opts.headers = { 'Content-Type': 'application/json' };
  }
  return json(path, opts);
}

// An image answer as an object URL (an <img src> cannot carry the Authorization header).
export async function imageURL(path) {
  const res = await raw(path);
  const blob = await res.blob();
  return URL.createObjectURL(blob);
}

export async function text(path) {
  const res = await raw(path);
  return res.text();
}

// Reads an NDJSON stream (/v1/events, /v1/jobs/{id}/events): onLine gets each parsed object.
// Resolves when the stream ends; rejects with ApiError or AbortError.
export async function stream(path, onLine, signal) {
  const res = await raw(path, { signal });
  const reader = res.body.getReader();
  const dec = new TextDecoder();
  let buf = '';
  for (;;) {
    let r;
    try {
      r = await reader.read();
    } catch (e) {
      if (e.name === 'AbortError') throw e;
      const err = new ApiError('unreachable', `The connection to xsd at ${location.host} broke (${e.message})`);
      tell(err);
      throw err;
    }
    if (r.done) break;
    buf += dec.decode(r.value, { stream: true });
    let nl;
    while ((nl = buf.indexOf('\n')) >= 0) {
      const line = buf.slice(0, nl).trim();
      buf = buf.slice(nl + 1);
      if (!line) continue;
      try { onLine(JSON.parse(line)); } catch (e) { console.error('bad event line', line, e); }
    }
  }
}

// A stream kept open: reconnects with a growing pause after it ends or breaks, until stopped.
// With until(), a stream that ended normally is not reopened once until() is true (a finished
// job's stream ends after its first line).
export function keepStreaming(path, onLine, onState, until) {
  const ctl = new AbortController();
  let delay = 500;
  (async () => {
    while (!ctl.signal.aborted) {
      try {
        onState && onState('open');
        await stream(path, onLine, ctl.signal);
        delay = 500;
        onState && onState('ended');
        if (until && until()) return;
      } catch (e) {
        if (ctl.signal.aborted) return;
        onState && onState('error', e);
        delay = Math.min(delay * 2, 8000);
      }
      await new Promise((r) => setTimeout(r, delay));
    }
  })();
  return () => ctl.abort();
}

// Downloads an answer (CSV export) through fetch, so the token goes with it.
export async function download(path, name) {
  const res = await raw(path);
  const url = URL.createObjectURL(await res.blob());
  const a = document.createElement('a');
  a.href = url;
  a.download = name;
  document.body.append(a);
  a.click();
  a.remove();
  setTimeout(() => URL.revokeObjectURL(url), 10000);
}
