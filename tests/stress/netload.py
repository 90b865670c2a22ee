#!/usr/bin/env python3
"""Network load against xsd for the stress tests (standard library only).

  netload.py idle SOCK N HOLD      open N idle connections to the Unix socket SOCK, then time
                                   20 health requests on a fresh connection while they are
                                   held; prints "opened N closed_by_server K p50_ms X max_ms Y"
  netload.py loris SOCK N GAP      N clients that send a request head one byte every GAP
                                   seconds; prints each one's seconds until the server cut it
                                   and its first status line, then "health_ms X" for a normal
                                   request made while they trickle
  netload.py submit SOCK N THREADS BODY
                                   N POST /v1/jobs of BODY (its "name" made unique: q-K) from
                                   THREADS keep-alive clients; prints "K STATUS ID" a line
"""
import json
import socket
import sys
import threading
import time


def connect(path):
    s = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    s.connect(path)
    return s


def read_response(s, buf=b""):
    """One HTTP/1.1 response with Content-Length; returns (status, body, rest)."""
    while b"\r\n\r\n" not in buf:
        chunk = s.recv(65536)
        if not chunk:
            raise ConnectionError("closed before the head")
        buf += chunk
    head, rest = buf.split(b"\r\n\r\n", 1)
    lines = head.decode("latin-1").split("\r\n")
    status = int(lines[0].split()[1])
    length = 0
    for line in lines[1:]:
        k, _, v = line.partition(":")
        if k.strip().lower() == "content-length":
            length = int(v.strip())
    while len(rest) < length:
        chunk = s.recv(65536)
        if not chunk:
            raise ConnectionError("closed in the body")
        rest += chunk
    return status, rest[:length], rest[length:]


def health_ms(path):
    t0 = time.monotonic()
    s = connect(path)
    s.settimeout(10)
    s.sendall(b"GET /v1/health HTTP/1.1\r\nHost: x\r\nConnection: close\r\n\r\n")
    status, _, _ = read_response(s)
    s.close()
    if status != 200:
        raise RuntimeError("health answered %d" % status)
    return (time.monotonic() - t0) * 1000


def cmd_idle(path, n, hold):
    socks = []
    for _ in range(n):
        socks.append(connect(path))
    times = []
    t_end = time.monotonic() + hold
    while time.monotonic() < t_end or len(times) < 20:
        times.append(health_ms(path))
        time.sleep(max(0.0, hold / 20))
    closed = 0
    for s in socks:
        s.setblocking(False)
        try:
            if s.recv(1) == b"":
                closed += 1
        except BlockingIOError:
            pass
        except OSError:
            closed += 1
        s.close()
    times.sort()
    print("opened %d closed_by_server %d p50_ms %.1f max_ms %.1f" %
          (n, closed, times[len(times) // 2], times[-1]))


def cmd_loris(path, n, gap):
    head = b"GET /v1/health HTTP/1.1\r\nHost: x\r\nX-Slow: " + b"a" * 200 + b"\r\n\r\n"
    results = [None] * n

    def one(i):
        s = connect(path)
        t0 = time.monotonic()
        got = b""
        try:
            for byte in head:
                s.sendall(bytes([byte]))
                s.settimeout(gap)
                try:
                    chunk = s.recv(4096)
                    if not chunk:
                        break
                    got += chunk
                    if b"\r\n" in got:
                        break
                except socket.timeout:
                    pass
        except OSError:
            pass
        s.settimeout(5)
        try:
            while b"\r\n" not in got:
                chunk = s.recv(4096)
                if not chunk:
                    break
                got += chunk
        except OSError:
            pass
        results[i] = (time.monotonic() - t0, got.split(b"\r\n")[0].decode("latin-1") or "-")
        s.close()

    threads = [threading.Thread(target=one, args=(i,)) for i in range(n)]
    for t in threads:
        t.start()
    time.sleep(gap * 2)
    h = health_ms(path)
    for t in threads:
        t.join()
    for secs, line in results:
        print("%.2f %s" % (secs, line.replace(" ", "_")))
    print("health_ms %.1f" % h)


def cmd_submit(path, n, n_threads, body):
    job = json.loads(body)
    out = []
    lock = threading.Lock()
    counter = iter(range(1, n + 1))

    def worker():
        s = connect(path)
        s.settimeout(30)
        rest = b""
        while True:
            with lock:
                k = next(counter, None)
            if k is None:
                break
            job["name"] = "q-%d" % k
            data = json.dumps(job).encode()
            req = (b"POST /v1/jobs HTTP/1.1\r\nHost: x\r\nContent-Type: application/json\r\n"
                   b"Content-Length: %d\r\n\r\n" % len(data)) + data
            try:
                s.sendall(req)
                status, resp, rest = read_response(s, rest)
            except (OSError, ConnectionError) as e:
                with lock:
                    out.append("%d 000 %s" % (k, type(e).__name__))
                s.close()
                s = connect(path)
                s.settimeout(30)
                rest = b""
                continue
            jid = "-"
            if status == 201:
                jid = json.loads(resp)["id"]
            elif status == 429:
                jid = json.loads(resp)["error"]["code"]
            with lock:
                out.append("%d %d %s" % (k, status, jid))
        s.close()

    threads = [threading.Thread(target=worker) for _ in range(n_threads)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    print("\n".join(out))


def main():
    a = sys.argv[1:]
    if a and a[0] == "idle" and len(a) == 4:
        cmd_idle(a[1], int(a[2]), float(a[3]))
    elif a and a[0] == "loris" and len(a) == 4:
        cmd_loris(a[1], int(a[2]), float(a[3]))
    elif a and a[0] == "submit" and len(a) == 5:
        cmd_submit(a[1], int(a[2]), int(a[3]), a[4])
    else:
        sys.exit(__doc__)


if __name__ == "__main__":
    main()
