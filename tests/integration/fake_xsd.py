#!/usr/bin/env python3
"""A stand-in for xsd that speaks its HTTP API (docs/API.md) just well enough to test xsclient
alone: over a Unix socket or TCP, it keeps jobs in memory, records every request it gets as a
JSON line (method, path, headers, body) so a test can check what the client sent, and plays
a scripted life for each job when the client follows its /events stream.

A job's name picks its script: "...fail..." ends failed, "noevents" has no event stream (404)
and advances one step per GET instead, "vanish" kills this server in mid-stream (to test a
lost daemon); any other job renders four tiles and is done. Not the daemon: the real xsd's
own tests exercise the client against it.
"""
import argparse
import json
import os
import socketserver
import sys
import threading
import time
from http.server import BaseHTTPRequestHandler
from urllib.parse import parse_qs, urlsplit

STATES = ("queued", "prepass", "rendering", "stitching", "done", "failed", "cancelled", "paused")
MODES = ("gold", "xs", "x", "s", "xs-adaptive")
FINAL = ("done", "failed", "cancelled")
EXR_MAGIC = b"\x76\x2f\x31\x01"

lock = threading.Lock()
jobs = {}
order = []
batches = {}
args = None


def new_job(jid, body):
    render = body.get("render", {})
    film = body.get("film", {})
    return {
        "id": jid, "name": body.get("name", ""), "state": "queued",
        "priority": body.get("priority", 0),
        "mode": render.get("mode", "xs"), "max_spp": render.get("max_spp", 16),
        "min_spp": render.get("min_spp", 1), "weights": render.get("weights", [0.5, 0.5]),
        "op": render.get("op", "add"),
        "width": film.get("width", 64), "height": film.get("height", 48),
        "tiles": {"total": 4, "done": 0, "failed": 0, "rendering": 0, "queued": 4},
        "samples": {"total": 4000, "done": 0},
        "samples_per_second": None, "eta_seconds": None,
        "workers": 2, "worker_restarts": 0,
        "created": time.time(), "started": None, "finished": None,
        "timings": {"queued": 0.1},
        "error": None,
    }


def set_progress(job, done):
    job["tiles"].update(done=done, rendering=0 if done == 4 else 1, queued=max(0, 3 - done))
    job["samples"]["done"] = done * 1000
    job["samples_per_second"] = 2000.0
    job["eta_seconds"] = (4 - done) * 0.5


def finish(job):
    failing = "fail" in job["name"]
    job["state"] = "failed" if failing else "done"
    job["error"] = "tile 2: the worker crashed: boom" if failing else None
    if failing:
        job["tiles"].update(failed=1, done=3, rendering=0, queued=0)
    job["finished"] = time.time()
    job["timings"].update(prepass=0.2, rendering=1.5, stitching=0.1)


def step(job):
    """One step of the polled life of a "noevents" job."""
    s = job["state"]
    if s == "queued":
        job["state"], job["started"] = "rendering", time.time()
        set_progress(job, 0)
    elif s == "rendering" and job["tiles"]["done"] < 4:
        set_progress(job, job["tiles"]["done"] + 2)
    elif s == "rendering":
        finish(job)


def error(code, message, field=None):
    e = {"code": code, "message": message}
    if field:
        e["field"] = field
    return {"error": e}


class Handler(BaseHTTPRequestHandler):
    protocol_version = "HTTP/1.1"

    def log_message(self, fmt, *a):
        pass

    def address_string(self):
        return "client"

    def record(self, body):
        line = {"method": self.command, "path": self.path,
                "headers": {k.lower(): v for k, v in self.headers.items()},
                "body": body.decode("utf-8", "replace")}
        with lock, open(args.record, "a") as f:
            f.write(json.dumps(line) + "\n")

    def send(self, status, obj=None, raw=None, ctype="application/json", extra=()):
        data = raw if raw is not None else (json.dumps(obj) + "\n").encode()
        self.send_response(status)
        self.send_header("Content-Type", ctype)
        self.send_header("Content-Length", str(len(data)))
        for k, v in extra:
            self.send_header(k, v)
        self.end_headers()
        self.wfile.write(data)

    def start_chunked(self, ctype):
        self.send_response(200)
        self.send_header("Content-Type", ctype)
        self.send_header("Transfer-Encoding", "chunked")
        self.end_headers()
        self.close_connection = True

    def chunk(self, data):
        if isinstance(data, str):
            data = data.encode()
        self.wfile.write(b"%x\r\n%s\r\n" % (len(data), data))
        self.wfile.flush()

    def end_chunked(self):
        self.wfile.write(b"0\r\n\r\n")
        self.wfile.flush()

    def handle_any(self):
        n = int(self.headers.get("Content-Length") or 0)
        body = self.rfile.read(n) if n else b""
        self.record(body)
        if args.token and self.headers.get("Authorization") != "Bearer " + args.token:
            return self.send(401, error("unauthorized", "a valid bearer token is required"))
        url = urlsplit(self.path)
        query = parse_qs(url.query)
        parts = url.path.strip("/").split("/")
        if parts == ["v1", "health"]:
            return self.send(200, {"status": "ok", "version": "fake", "uptime_seconds": 1.0})
        if parts == ["v1", "jobs"] and self.command == "POST":
            return self.submit(body)
        if parts == ["v1", "jobs"] and self.command == "GET":
            with lock:
                sel = [jobs[j] for j in reversed(order)
                       if "state" not in query or jobs[j]["state"] in query["state"]]
            return self.send(200, {"jobs": sel})
        if parts == ["v1", "batches"] and self.command == "POST":
            return self.submit_batch(body)
        if parts[:2] == ["v1", "batches"] and len(parts) == 3 and self.command == "GET":
            with lock:
                ids = batches.get(parts[2])
                if ids is None:
                    return self.send(404, error("not_found", "no batch " + parts[2], "id"))
                for j in ids:
                    step(jobs[j])
                snap = json.loads(json.dumps([jobs[j] for j in ids]))
            counts = {"total": len(snap)}
            for st in ("queued", "prepass", "rendering", "stitching", "paused", "done", "failed",
                       "cancelled"):
                counts[st] = sum(1 for j in snap if j["state"] == st)
            final = all(j["state"] in FINAL for j in snap)
            state = ("done" if counts["done"] == len(snap) else "failed") if final else "running"
            return self.send(200, {"id": parts[2], "name": "batch", "state": state,
                                   "progress": counts["done"] / len(snap), "counts": counts,
                                   "jobs": snap})
        if len(parts) < 3 or parts[:2] != ["v1", "jobs"]:
            return self.send(404, error("not_found", "no route " + url.path))
        jid = parts[2]
        with lock:
            job = jobs.get(jid)
        if job is None:
            return self.send(404, error("not_found", "no such job " + jid))
        sub = parts[3] if len(parts) > 3 else ""
        return self.job_route(job, sub, query, body)

    def submit(self, body):
        try:
            req = json.loads(body)
        except ValueError:
            return self.send(400, error("bad_json", "the body is not valid JSON"))
        if ("scene" in req) == ("scene_path" in req):
            return self.send(400, error("invalid_field",
                                        "give exactly one of scene and scene_path", "scene"))
        w = req.get("film", {}).get("width", 64)
        if not isinstance(w, int) or not 1 <= w <= 16384:
            return self.send(400, error(
                "invalid_field", "film.width: must be an integer in 1..16384, got %s" % w,
                "film.width"))
        mode = req.get("render", {}).get("mode", "xs")
        if mode not in MODES:
            return self.send(400, error("invalid_field", "unknown mode \"%s\"" % mode,
                                        "render.mode"))
        with lock:
            jid = "j-%06d" % (len(order) + 1)
            jobs[jid] = new_job(jid, req)
            order.append(jid)
        return self.send(201, {"id": jid, "state": "queued"},
                         extra=[("Location", "/v1/jobs/" + jid)])

    def submit_batch(self, body):
        try:
            req = json.loads(body)
        except ValueError:
            return self.send(400, error("bad_json", "the body is not valid JSON"))
        elems = req["jobs"] if "jobs" in req else [req]
        made = []
        for el in elems:
            n = 1
            if "base" in el:
                cp, sw = el.get("camera_path"), el.get("sweep")
                n = cp["frames"] if cp else len(sw["values"]) if "values" in sw else sw["steps"]
                el = el["base"]
            made += [el] * n
        ids = []
        with lock:
            for el in made:
                jid = "j-%06d" % (len(order) + 1)
                jobs[jid] = new_job(jid, el)
                order.append(jid)
                ids.append(jid)
            bid = "b-%06d" % (len(batches) + 1)
            batches[bid] = ids
        return self.send(201, {"id": bid, "name": req.get("name", "batch"), "state": "queued",
                               "jobs": ids}, extra=[("Location", "/v1/batches/" + bid)])

    def job_route(self, job, sub, query, body):
        jid, m = job["id"], self.command
        if sub == "" and m == "GET":
            with lock:
                if job["name"] == "noevents":
                    step(job)
                snap = json.loads(json.dumps(job))
            return self.send(200, snap)
        if sub == "" and m == "DELETE":
            if job["state"] in FINAL:
                return self.send(409, error("conflict", "job %s is already %s" % (jid, job["state"])))
            job["state"] = "cancelled"
            return self.send(200, job)
        if sub == "" and m == "PATCH":
            job["priority"] = json.loads(body)["priority"]
            return self.send(200, job)
        if sub in ("pause", "resume", "retry") and m == "POST":
            job["state"] = {"pause": "paused", "resume": "queued", "retry": "rendering"}[sub]
            return self.send(200, job)
        if sub == "events" and m == "GET":
            return self.events(job)
        if sub == "log" and m == "GET":
            return self.log(job, query)
        if sub == "result" and m == "GET":
            if job["state"] != "done":
                return self.send(409, error("conflict", "the result is ready when the job is done"))
            return self.send(200, raw=EXR_MAGIC + b"FAKE-EXR " + jid.encode(), ctype="image/x-exr")
        if sub == "maps" and m == "GET":
            if job["mode"] == "gold":
                return self.send(404, error("not_found", "a gold job has no maps"))
            return self.send(200, raw=EXR_MAGIC + b"FAKE-MAPS " + jid.encode(), ctype="image/x-exr")
        if sub == "preview.png" and m == "GET":
            return self.send(200, raw=b"\x89PNG FAKE " + jid.encode(), ctype="image/png")
        return self.send(405 if sub in ("", "events", "log") else 404,
                         error("not_found", "no route " + self.path))

    def events(self, job):
        if job["name"] == "noevents":
            return self.send(404, error("not_found", "no route " + self.path))
        self.start_chunked("application/x-ndjson")
        with lock:
            if job["state"] in ("queued", "paused"):
                job["state"], job["started"] = "rendering", time.time()
                set_progress(job, 0)
        self.chunk(json.dumps(dict(job, event="state")) + "\n")
        if job["name"] == "vanish":
            time.sleep(0.1)
            os._exit(0)
        for t in range(4):
            time.sleep(0.05)
            with lock:
                set_progress(job, t + 1)
            # Even tiles carry the job's counts, odd ones only the tile (the client re-reads).
            ev = {"event": "tile", "tile": t, "state": "done"}
            if t % 2 == 0:
                ev.update(tiles=job["tiles"], samples=job["samples"])
            line = json.dumps(ev) + "\n"
            # Split a line across chunks: the client must join them.
            self.chunk(line[:7])
            self.chunk(line[7:] + ("\n" if t == 1 else ""))
        with lock:
            finish(job)
        self.chunk(json.dumps(dict(job, event="state")) + "\n")
        self.end_chunked()

    def log(self, job, query):
        tiles = [int(query["tile"][0])] if "tile" in query else range(4)
        text = "".join("== tile %d (attempt 1) ==\nrendered tile %d of %s\n" % (t, t, job["id"])
                       for t in tiles)
        if query.get("follow") != ["1"]:
            return self.send(200, raw=text.encode(), ctype="text/plain")
        self.start_chunked("text/plain")
        self.chunk("first line\n")
        time.sleep(2)
        self.chunk(text)
        self.chunk("last line\n")
        self.end_chunked()

    do_GET = do_POST = do_DELETE = do_PATCH = do_PUT = handle_any


class Quiet:
    """A client that hangs up once it has what it needs (the final event) is fine."""

    def handle_error(self, request, client_address):
        if not isinstance(sys.exc_info()[1], (BrokenPipeError, ConnectionResetError)):
            super().handle_error(request, client_address)


class UnixServer(Quiet, socketserver.ThreadingUnixStreamServer):
    daemon_threads = True


class TCPServer(Quiet, socketserver.ThreadingTCPServer):
    daemon_threads = True
    allow_reuse_address = True


def main():
    global args
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--socket")
    p.add_argument("--listen", action="store_true", help="TCP on 127.0.0.1, a free port")
    p.add_argument("--port-file")
    p.add_argument("--token")
    p.add_argument("--record", required=True)
    args = p.parse_args()
    if args.socket:
        if os.path.exists(args.socket):
            os.unlink(args.socket)
        srv = UnixServer(args.socket, Handler)
    else:
        srv = TCPServer(("127.0.0.1", 0), Handler)
        tmp = args.port_file + ".tmp"
        with open(tmp, "w") as f:
            f.write("%d\n" % srv.server_address[1])
        os.rename(tmp, args.port_file)
    sys.stdout.flush()
    srv.serve_forever()


if __name__ == "__main__":
    main()
