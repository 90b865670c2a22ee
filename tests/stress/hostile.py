#!/usr/bin/env python3
"""Hostile requests against xsd on a Unix socket (used by test_xsd_hostile.sh).

  hostile.py SOCK ROOT

Sends each case on a fresh connection and checks the answer: an HTTP status from the
expected set and a JSON body {"error": {"code": ..., "message": ...}} (or, for the cases that
are valid requests, the expected success). Cases that need files (symlinks out of the scene
root, a mesh that is /etc/passwd, allocation bombs) are made under ROOT. Prints one line per
case, "KIND NAME ok|FAIL STATUS CODE detail", then "cases N failed K"; exits 1 when any failed.
With HOSTILE_DUMP=FILE it also writes each answer, "KIND NAME STATUS BODY" a line, to FILE (the
golden corpus of the JSON readers, tests/stress/test_xsd_fields_api.sh, replays them).
"""
import json
import os
import socket
import sys
import time

SOCK, ROOT = sys.argv[1], sys.argv[2]
TINY = json.load(open(os.path.join(ROOT, "tiny.json")))
results = []
DUMP = open(os.environ["HOSTILE_DUMP"], "w") if os.environ.get("HOSTILE_DUMP") else None


def dump(kind, name, status, body):
    if DUMP:
        DUMP.write("%s %s %s %s\n" % (kind, name, status, body.decode("latin-1").replace("\n", "\\n")))
        DUMP.flush()


def exchange(raw, timeout=20, expect_close=True):
    s = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    s.connect(SOCK)
    s.settimeout(timeout)
    try:
        s.sendall(raw)
    except OSError:
        pass  # the server may cut us off mid-send; read what it said
    data = b""
    try:
        while True:
            chunk = s.recv(65536)
            if not chunk:
                break
            data += chunk
            if not expect_close and data.count(b"\r\n\r\n") >= 1:
                # one answer is enough when the server keeps the connection
                head, _, rest = data.partition(b"\r\n\r\n")
                n = 0
                for line in head.split(b"\r\n")[1:]:
                    k, _, v = line.partition(b":")
                    if k.strip().lower() == b"content-length":
                        n = int(v)
                if len(rest) >= n:
                    break
    except socket.timeout:
        pass
    except OSError:
        pass
    s.close()
    return data


def responses(data):
    """Splits a byte stream into (status, body) answers with Content-Length."""
    out = []
    while data.startswith(b"HTTP/"):
        head, sep, rest = data.partition(b"\r\n\r\n")
        if not sep:
            break
        lines = head.split(b"\r\n")
        status = int(lines[0].split()[1])
        n = 0
        for line in lines[1:]:
            k, _, v = line.partition(b":")
            if k.strip().lower() == b"content-length":
                n = int(v)
        out.append((status, rest[:n]))
        data = rest[n:]
    return out


def err_code(body):
    try:
        e = json.loads(body)["error"]
        if isinstance(e.get("code"), str) and isinstance(e.get("message"), str) and e["message"]:
            return e["code"]
    except (ValueError, KeyError, TypeError):
        pass
    return None


def record(kind, name, ok, status, code, detail=""):
    results.append(ok)
    print("%s %s %s %s %s %s" % (kind, name, "ok" if ok else "FAIL", status, code,
                                 detail.replace("\n", " ")[:300]))
    sys.stdout.flush()


def case(kind, name, raw, statuses, codes=None, **kw):
    """One request; the answer must be an error in statuses with a JSON error body."""
    data = exchange(raw, **kw)
    rs = responses(data)
    if not rs:
        dump(kind, name, "-", b"")
        record(kind, name, False, "-", "-", "no HTTP answer: %r" % data[:120])
        return
    status, body = rs[0]
    dump(kind, name, status, body)
    code = err_code(body)
    ok = status in statuses and code is not None and (codes is None or code in codes)
    record(kind, name, ok, status, code, "" if ok else body[:200].decode("latin-1"))


def get(path):
    return b"GET " + path + b" HTTP/1.1\r\nHost: x\r\nConnection: close\r\n\r\n"


def post(path, body, extra=b""):
    if isinstance(body, str):
        body = body.encode()
    return (b"POST " + path + b" HTTP/1.1\r\nHost: x\r\nConnection: close\r\n"
            b"Content-Type: application/json\r\n" + extra +
            b"Content-Length: %d\r\n\r\n" % len(body) + body)


def job_with(scene):
    return json.dumps({"scene": scene, "render": {"mode": "gold", "max_spp": 1}})


# --- NULs -----------------------------------------------------------------------------------
case("nul", "request_line", b"GET /v1/hea\0lth HTTP/1.1\r\nHost: x\r\n\r\n", {400, 404})
case("nul", "method", b"G\0T /v1/health HTTP/1.1\r\nHost: x\r\n\r\n", {400, 405})
case("nul", "header_name", b"GET /v1/health HTTP/1.1\r\nHo\0st: x\r\n\r\n", {400})
case("nul", "header_value", b"GET /v1/health HTTP/1.1\r\nHost: x\0y\r\n\r\n", {400})
case("nul", "body_raw", post(b"/v1/jobs", b'{"scene_path": "tiny\0.json"}'), {400}, {"bad_json"})
case("nul", "body_escaped", post(b"/v1/jobs", '{"scene_path": "tiny\\u0000.json"}'), {400})
case("nul", "body_after_json", post(b"/v1/jobs", b'{"scene_path": "tiny.json"}\0\0'), {400},
     {"bad_json"})
case("nul", "query", get(b"/v1/jobs?limit=1%00"), {400})

# --- sizes ----------------------------------------------------------------------------------
mb = b"a" * (1 << 20)
case("size", "header_line_1mb", b"GET /v1/health HTTP/1.1\r\nHost: x\r\nX-Big: " + mb + b"\r\n\r\n",
     {413, 431})
case("size", "request_line_1mb", b"GET /" + mb + b" HTTP/1.1\r\nHost: x\r\n\r\n", {413, 414, 431})
case("size", "many_headers", b"GET /v1/health HTTP/1.1\r\n" + b"X-A: b\r\n" * 20000 + b"\r\n",
     {413, 431})
case("size", "content_length_absurd",
     b"POST /v1/jobs HTTP/1.1\r\nHost: x\r\nContent-Length: 99999999999999999999999\r\n\r\n{}",
     {400, 413})
case("size", "content_length_over_limit",
     b"POST /v1/jobs HTTP/1.1\r\nHost: x\r\nContent-Length: 1000000000\r\n\r\n{}", {413})
case("size", "content_length_negative",
     b"POST /v1/jobs HTTP/1.1\r\nHost: x\r\nContent-Length: -5\r\n\r\n{}", {400})
case("size", "content_length_twice",
     b"POST /v1/jobs HTTP/1.1\r\nHost: x\r\nContent-Length: 2\r\nContent-Length: 40\r\n\r\n{}",
     {400})
case("size", "content_length_junk",
     b"POST /v1/jobs HTTP/1.1\r\nHost: x\r\nContent-Length: 12abc\r\n\r\n{}", {400})
case("size", "limit_query_huge", get(b"/v1/jobs?limit=99999999999999999999999"), {400})

# --- chunked --------------------------------------------------------------------------------
CH = b"POST /v1/jobs HTTP/1.1\r\nHost: x\r\nTransfer-Encoding: chunked\r\n\r\n"
case("chunked", "bad_size", CH + b"zz\r\n{}\r\n0\r\n\r\n", {400})
case("chunked", "size_overflow", CH + b"ffffffffffffffffffffff\r\n{}\r\n0\r\n\r\n", {400, 413})
case("chunked", "missing_crlf", CH + b"2\r\n{}XX0\r\n\r\n", {400})
case("chunked", "over_body_limit", CH + b"".join(b"10000\r\n" + b" " * 0x10000 + b"\r\n"
                                                 for _ in range(20)) + b"0\r\n\r\n", {413})
case("chunked", "with_content_length",
     b"POST /v1/jobs HTTP/1.1\r\nHost: x\r\nTransfer-Encoding: chunked\r\nContent-Length: 5\r\n\r\n"
     b"2\r\n{}\r\n0\r\n\r\n", {400})
case("chunked", "unknown_coding",
     b"POST /v1/jobs HTTP/1.1\r\nHost: x\r\nTransfer-Encoding: gzip\r\n\r\n{}", {400, 501})
case("chunked", "truncated", CH + b"10\r\n{}", {408}, timeout=30)
case("size", "body_shorter_than_length",
     b"POST /v1/jobs HTTP/1.1\r\nHost: x\r\nContent-Length: 100\r\n\r\n{}", {408}, timeout=30)

# --- framing --------------------------------------------------------------------------------
case("framing", "http09", b"GET /v1/health\r\n\r\n", {400, 505})
case("framing", "http2_version", b"GET /v1/health HTTP/2.0\r\nHost: x\r\n\r\n", {400, 505})
case("framing", "bad_method", b"BREW /v1/health HTTP/1.1\r\nHost: x\r\n\r\n", {400, 405})
case("framing", "header_no_colon", b"GET /v1/health HTTP/1.1\r\nHost x\r\n\r\n", {400})
case("framing", "bare_lf_junk", b"\x16\x03\x01\x02\x00\x01\x00\x01\xfc\x03\x03" + b"\xff" * 64, {400})
case("framing", "space_in_path", b"GET /v1/he alth HTTP/1.1\r\nHost: x\r\n\r\n", {400, 404})

# Pipelined: three requests in one write, answered in order.
data = exchange(b"GET /v1/health HTTP/1.1\r\nHost: x\r\n\r\n"
                b"GET /v2/none HTTP/1.1\r\nHost: x\r\n\r\n"
                b"GET /v1/jobs/j-999999 HTTP/1.1\r\nHost: x\r\n\r\n"
                b"GET /v1/health HTTP/1.1\r\nHost: x\r\nConnection: close\r\n\r\n")
got = [st for st, _ in responses(data)]
dump("pipelined", "four_in_one_write", got, b"")
record("pipelined", "four_in_one_write", got == [200, 404, 404, 200], got, "-")
# Pipelined after a bad one: the bad request is answered, then the connection closes.
data = exchange(b"GET /v1/health HTTP/1.1\r\nHost: x\r\n\r\n"
                b"GET /v1/health HTTP/1.1\r\nHost x\r\n\r\n"
                b"GET /v1/health HTTP/1.1\r\nHost: x\r\n\r\n")
got = [st for st, _ in responses(data)]
dump("pipelined", "bad_in_the_middle", got, b"")
record("pipelined", "bad_in_the_middle", got == [200, 400], got, "-")

# --- paths ----------------------------------------------------------------------------------
for name, path in [("dotdot", b"/v1/jobs/../"), ("dotdot_health", b"/v1/jobs/../health"),
                   ("encoded_dotdot", b"/v1/jobs/%2e%2e/"), ("encoded_dotdot_upper", b"/v1/jobs/%2E%2E/health"),
                   ("encoded_slash", b"/v1/jobs%2fj-000001"), ("double_slash", b"//v1//jobs"),
                   ("job_escape", b"/v1/jobs/j-000001/../../../etc/passwd"),
                   ("encoded_nul_id", b"/v1/jobs/%00"), ("backslash", b"/v1/jobs/..\\..\\etc"),
                   ("absolute_uri", b"http://evil/v1/jobs/../../etc/passwd"),
                   ("overlong_utf8", b"/v1/jobs/%c0%ae%c0%ae/")]:
    case("path", name, get(path), {400, 404})

# --- scene files --------------------------------------------------------------------------
os.makedirs(os.path.join(ROOT, "assets"), exist_ok=True)


def link(name, target):
    p = os.path.join(ROOT, name)
    if os.path.lexists(p):
        os.unlink(p)
    os.symlink(target, p)


link("passwd.json", "/etc/passwd")
link("etc", "/etc")
link("assets/evil.ply", "/etc/passwd")
link("up.json", "../outside.json")
with open(os.path.join(os.path.dirname(ROOT.rstrip("/")), "outside.json"), "w") as f:
    json.dump(TINY, f)
for name, sp in [("symlink_file_out", "passwd.json"), ("symlink_dir_out", "etc/passwd"),
                 ("symlink_relative_out", "up.json"), ("dotdot", "assets/../../outside.json"),
                 ("absolute", "/etc/passwd"), ("proc", "../../../../proc/self/environ")]:
    case("scene_path", name, post(b"/v1/jobs", json.dumps({"scene_path": sp})), {400},
         {"bad_path"})


def mesh_scene(file):
    s = json.loads(json.dumps(TINY))
    s["shapes"].append({"type": "mesh", "file": file, "material": "floor"})
    return s


for name, f in [("mesh_etc_passwd", "/etc/passwd"), ("mesh_dotdot", "../../../../etc/passwd"),
                ("mesh_symlink_out", "assets/evil.ply")]:
    case("asset", name, post(b"/v1/jobs", job_with(mesh_scene(f))), {400}, {"bad_path"})


def grid_scene(file):
    s = json.loads(json.dumps(TINY))
    s["media"][0]["density"] = {"type": "grid", "file": file, "scale": 1}
    return s


case("asset", "grid_etc_passwd", post(b"/v1/jobs", job_with(grid_scene("/etc/passwd"))), {400},
     {"bad_path"})

# --- JSON -----------------------------------------------------------------------------------
case("json", "nested_100000_arrays", post(b"/v1/jobs", "[" * 100000 + "]" * 100000), {400, 413},
     {"bad_json", "too_large"})
case("json", "nested_100000_objects", post(b"/v1/jobs", '{"a":' * 100000 + "1" + "}" * 100000),
     {400, 413}, {"bad_json", "too_large"})
case("json", "nested_scene_100000", post(b"/v1/jobs", '{"scene": ' + '{"x":' * 100000 + "1" +
                                         "}" * 100001), {400, 413}, {"bad_json", "too_large"})
case("json", "huge_number", post(b"/v1/jobs", '{"scene_path": "tiny.json", "priority": 1e999999}'),
     {400})
case("json", "invalid_utf8", post(b"/v1/jobs", b'{"scene_path": "tiny\xff\xfe.json"}'), {400})
case("json", "duplicate_keys", post(b"/v1/jobs", '{"scene_path": "tiny.json", "scene_path": "x"}'),
     {400})
case("json", "not_an_object", post(b"/v1/jobs", '"tiny.json"'), {400})
case("json", "empty_body", post(b"/v1/jobs", ""), {400})
case("json", "long_string_keys", post(b"/v1/jobs", '{"' + "k" * 500000 + '": 1}'), {400, 413})

n_fail = results.count(False)
print("cases %d failed %d" % (len(results), n_fail))
sys.exit(1 if n_fail else 0)
