#!/usr/bin/env python3
"""Bounded mixed-load soak of a running rotation-service (stdlib only).

Every request is sent with the status it must get (and, for 422s, the JSON Pointer the problem
must name). The run reports requests, statuses, unexpected answers, p50/p99 latency and the
server's resident memory (VmRSS from /proc/PID/status) at start, after warm-up and at the end.

Endpoints that answer 404 to a valid request at the start (not merged yet) are reported as
skipped, not failed.

Exit status: 0 when every answer was expected (and, unless --no-rss-gate, RSS grew by at most
--rss-growth after warm-up), 1 otherwise, 2 on bad usage or an unreachable server.
"""

import argparse
import http.client
import json
import math
import random
import sys
import threading
import time
import urllib.parse
from collections import Counter, defaultdict

JSON = {"Content-Type": "application/json"}


class Case:
    """One kind of request and the answer it must get."""

    def __init__(self, name, method, path, body=None, headers=None, expect=200, pointer=None,
                 group=None, weight=1.0, close=False, check=None):
        self.name = name
        self.method = method
        self.path = path
        if isinstance(body, (dict, list)):
            body = json.dumps(body, separators=(",", ":")).encode()
        elif isinstance(body, str):
            body = body.encode()
        self.body = body
        self.headers = dict(JSON if headers is None and body is not None else (headers or {}))
        self.expect = expect
        self.pointer = pointer  # a 422 must list this pointer (exactly)
        self.group = group or path  # the endpoint, for skipping unmerged ones
        self.weight = weight
        self.close = close  # send on a fresh connection and close it after
        self.check = check  # extra check of a 200 body: returns an error string or None


def rng_quaternions(rng, n):
    out = []
    for _ in range(n):
        q = [rng.gauss(0, 1) for _ in range(4)]
        out.append(q)
    return out


def check_distances(count):
    def check(v):
        if v.get("count") != count:
            return f"count {v.get('count')} != {count}"
        for name, vals in v.get("distances", {}).items():
            flat = vals if not vals or not isinstance(vals[0], list) else sum(vals, [])
            if not all(isinstance(x, (int, float)) and math.isfinite(x) for x in flat):
                return f"non-finite {name}"
        return None
    return check


def cases(body_limit, seed):
    rng = random.Random(seed)
    q1 = [[1, 0, 0, 0]]
    quarter = [[[1, 0, 0], [0, 0, -1], [0, 1, 0]]]
    small_a, small_b = rng_quaternions(rng, 50), rng_quaternions(rng, 50)
    # Above the default 64 KiB blocking threshold, below the body limit: the blocking-pool path.
    n_big = 1
    while len(json.dumps(rng_quaternions(random.Random(0), n_big * 2))) < min(200_000, body_limit // 3):
        n_big *= 2
    big_a, big_b = rng_quaternions(rng, n_big), rng_quaternions(rng, n_big)
    # Above the (lowered) body limit: 413.
    unit = [0.5, 0.5, 0.5, 0.5]  # 18 bytes with its comma
    n_over = int(body_limit * 1.25 / 18) + 16
    over = {"a": {"quaternions": [unit] * n_over}, "b": {"quaternions": q1}}
    d = "/v1/distances"
    c = "/v1/rotations/convert"
    assert len(json.dumps(over, separators=(",", ":"))) > body_limit
    out = [
        # Operations.
        Case("healthz", "GET", "/healthz", weight=2),
        Case("readyz", "GET", "/readyz", weight=2),
        Case("openapi", "GET", "/openapi.json", weight=0.3,
             check=lambda v: None if "paths" in v else "no paths"),
        Case("docs", "GET", "/docs/", weight=0.3, check=False),
        Case("metrics-catalog", "GET", "/v1/distances/metrics",
             check=lambda v: None if v else "empty catalog"),
        Case("prometheus", "GET", "/metrics", group="/metrics", weight=0.5, check=False),
        # Distances, valid.
        Case("dist-contract", "POST", d, {
            "a": {"quaternions": q1}, "b": {"matrices": quarter},
            "metrics": ["geodesic", "frobenius"], "pairing": "elementwise",
            "euler_sequence": "ZYX", "degrees": False, "summary": True},
            weight=3, check=check_distances(1)),
        Case("dist-50-all", "POST", d, {
            "a": {"quaternions": small_a}, "b": {"quaternions": small_b}, "metrics": "all",
            "euler_sequence": "xyz", "summary": True}, weight=3, check=check_distances(50)),
        Case("dist-cross-degrees", "POST", d, {
            "a": {"euler": [[10, 20, 30], [0, 90, 0]], "sequence": "ZYX"},
            "b": {"rotation_vectors": [[0.1, 0, 0], [0, 0, 3.1], [1, 1, 1]]},
            "pairing": "cross", "metrics": ["phi1", "phi3", "phi6"], "euler_sequence": "ZYX",
            "degrees": True}, weight=2, check=check_distances(6)),
        Case("dist-axis-angle-broadcast", "POST", d, {
            "a": {"axis_angles": [[0, 0, 2, 1.0]]},
            "b": {"quaternions": [[0, 0, 0, 1], [0.5, 0.5, 0.5, 0.5]], "scalar_last": True},
            "metrics": ["quaternion_difference", "quaternion_inner"]}, check=check_distances(2)),
        Case("dist-orthonormalize", "POST", d, {
            "a": {"matrices": [[[1.001, 0.002, 0], [0, 0.999, 0.001], [0.001, 0, 1]]],
                  "orthonormalize": True},
            "b": {"quaternions": q1}}, check=check_distances(1)),
        Case(f"dist-big-{n_big}", "POST", d, {
            "a": {"quaternions": big_a}, "b": {"quaternions": big_b},
            "metrics": ["geodesic", "quaternion_angle"]}, weight=0.5,
            check=check_distances(n_big)),
        # Distances, invalid.
        Case("dist-malformed", "POST", d, b'{"a": {"quaternions": [[1,0,0,0]]', expect=400),
        Case("dist-not-json", "POST", d, b"not json", expect=400),
        Case("dist-trailing", "POST", d, b'{"a": {}} trailing', expect=400),
        Case("dist-empty-body", "POST", d, b"", expect=400),
        Case("dist-text-plain", "POST", d, {"a": {"quaternions": q1}, "b": {"quaternions": q1}},
             headers={"Content-Type": "text/plain"}, expect=415),
        Case("dist-no-content-type", "POST", d,
             {"a": {"quaternions": q1}, "b": {"quaternions": q1}}, headers={}, expect=415),
        Case("dist-form", "POST", d, b"a=1", headers={
            "Content-Type": "application/x-www-form-urlencoded"}, expect=415),
        Case("dist-zero-quaternion", "POST", d, {
            "a": {"quaternions": [[1, 0, 0, 0], [0, 0, 0, 0]]}, "b": {"quaternions": q1}},
            expect=422, pointer="/a/quaternions/1"),
        Case("dist-string-number", "POST", d, {
            "a": {"quaternions": [[1, 0, "0", 0]]}, "b": {"quaternions": q1}},
            expect=422, pointer="/a/quaternions/0/2"),
        Case("dist-bool-number", "POST", d, {
            "a": {"quaternions": q1}, "b": {"rotation_vectors": [[True, 0, 0]]}},
            expect=422, pointer="/b/rotation_vectors/0/0"),
        Case("dist-not-a-rotation", "POST", d, {
            "a": {"quaternions": q1}, "b": {"matrices": [[[1, 0, 0], [0, 1, 0], [0, 0, -1]]]}},
            expect=422, pointer="/b/matrices/0"),
        Case("dist-empty-batch", "POST", d, {
            "a": {"quaternions": []}, "b": {"quaternions": q1}}, expect=422),
        Case("dist-unknown-metric", "POST", d, {
            "a": {"quaternions": q1}, "b": {"quaternions": q1}, "metrics": ["geodesic", "nope"]},
            expect=422, pointer="/metrics/1"),
        Case("dist-length-mismatch", "POST", d, {
            "a": {"quaternions": q1 * 2}, "b": {"quaternions": q1 * 3}}, expect=422, pointer="/b"),
        Case("dist-euler-no-sequence", "POST", d, {
            "a": {"euler": [[0, 0, 0]]}, "b": {"quaternions": q1}}, expect=422,
            pointer="/a/sequence"),
        Case("dist-oversized", "POST", d, over, expect=413, weight=0.3, close=True),
        Case("dist-get", "GET", d, expect=405),
        Case("dist-delete", "DELETE", d, expect=405, headers={}),
        Case("unknown-route", "GET", "/v1/nothing", expect=404),
        # Conversions.
        Case("convert-all", "POST", c, {
            "rotations": {"euler": [[0.1, 0.2, 0.3]], "sequence": "ZYX"},
            "to": ["quaternion", "matrix", "rotation_vector", "axis_angle", "euler"],
            "euler_sequence": "xyz"}, weight=3,
            check=lambda v: None if v.get("count") == 1 and "euler" in v else "shape"),
        Case("convert-degrees", "POST", c, {
            "rotations": {"axis_angles": [[1, 1, 0, 90], [0, 0, 1, 180]]}, "degrees": True,
            "to": "rotation_vector"}, weight=2,
            check=lambda v: None if v.get("count") == 2 else "count"),
        Case("convert-euler-no-sequence", "POST", c, {
            "rotations": {"rotation_vectors": [[0, 0, 0]]}, "to": "euler"},
            expect=422, pointer="/euler_sequence"),
        Case("convert-bad-target", "POST", c, {
            "rotations": {"rotation_vectors": [[0, 0, 0]]}, "to": ["matrix", "spinor"]},
            expect=422, pointer="/to"),
        Case("convert-string", "POST", c, {"rotations": {"rotation_vectors": [[0, 0, "x"]]}},
             expect=422, pointer="/rotations/rotation_vectors/0/2"),
        Case("convert-malformed", "POST", c, b"{", expect=400),
        # Endpoints being added on other branches (api.md shapes): skipped while they 404.
        Case("fit-svd", "POST", "/v1/fit", {
            "source": [[1, 0, 0], [0, 1, 0], [0, 0, 1], [1, 1, 1]],
            "target": [[1, 0, 1], [0, 0, 2], [0, -1, 1], [1, -1, 2]],
            "method": "svd", "translation": True}, weight=2),
        Case("fit-batch-one-bad", "POST", "/v1/fit", {"problems": [
            {"source": [[1, 0, 0], [0, 1, 0], [0, 0, 1]], "target": [[0, 1, 0], [-1, 0, 0], [0, 0, 1]],
             "method": "quaternion"},
            {"source": [[1, 0, 0]], "target": [[0, 1, 0], [1, 1, 1]]}]}),
        Case("fit-string", "POST", "/v1/fit", {
            "source": [[1, 0, 0], [0, 1, 0]], "target": [[1, 0, 0], [0, 1, "x"]]}, expect=422),
        Case("fit-malformed", "POST", "/v1/fit", b'{"source": [', expect=400),
        Case("essential", "POST", "/v1/essential/decompose", {
            "matrix": [[0, 0, 0], [0, 0, -1], [0, 1, 0]]}, weight=2),
        Case("essential-batch", "POST", "/v1/essential/decompose", {
            "matrices": [[[0, 0, 0], [0, 0, -1], [0, 1, 0]], [[0, -1, 0], [1, 0, 0], [0, 0, 0]]]}),
        Case("essential-bad-shape", "POST", "/v1/essential/decompose", {
            "matrix": [[1, 0], [0, 1]]}, expect=422),
        Case("covariance", "POST", "/v1/covariance", {
            "vectors": [[1, 0, 0], [0, 1, 0], [0, 0, 1]],
            "covariances": [[[0.01, 0, 0], [0, 0.01, 0], [0, 0, 0.01]]] * 3}, weight=2),
        Case("covariance-string", "POST", "/v1/covariance", {"vectors": "x"}, expect=422),
        Case("iso-error", "POST", "/v1/iso-error", {
            "theta0": 40, "degrees": True, "deviation": {"min": 0, "max": 180, "steps": 19},
            "difference": {"min": -40, "max": 140, "steps": 19}, "levels": [10, 20, 40]}),
        Case("iso-error-svg", "POST", "/v1/iso-error", {
            "theta0": 40, "degrees": True, "deviation": {"min": 0, "max": 180, "steps": 19},
            "difference": {"min": -40, "max": 140, "steps": 19}},
            headers={"Content-Type": "application/json", "Accept": "image/svg+xml"},
            weight=0.5, check=False),
        Case("iso-error-no-theta0", "POST", "/v1/iso-error", {"degrees": True}, expect=422),
    ]
    return out


OPTIONAL_GROUPS = {"/v1/fit", "/v1/essential/decompose", "/v1/covariance", "/v1/iso-error",
                   "/metrics"}


class Stats:
    def __init__(self):
        self.lock = threading.Lock()
        self.requests = 0
        self.by_status = Counter()
        self.by_case = Counter()
        self.unexpected = Counter()
        self.examples = []
        self.latencies = []
        self.by_case_lat = defaultdict(list)

    def record(self, case, status, seconds, problem=None):
        with self.lock:
            self.requests += 1
            self.by_status[status] += 1
            self.by_case[case.name] += 1
            self.latencies.append(seconds)
            self.by_case_lat[case.name].append(seconds)
            if problem:
                self.unexpected[(case.name, str(status))] += 1
                if self.unexpected[(case.name, str(status))] <= 2 and len(self.examples) < 20:
                    self.examples.append(f"{case.name}: {problem}")


def send(conn, case):
    conn.request(case.method, case.path, body=case.body,
                 headers={**case.headers, **({"Connection": "close"} if case.close else {})})
    resp = conn.getresponse()
    data = resp.read()
    return resp.status, resp.getheader("Content-Type") or "", data


def judge(case, status, ctype, data):
    """None if the answer is the expected one, else what is wrong."""
    if status != case.expect:
        return f"status {status}, expected {case.expect}: {data[:200]!r}"
    if status >= 400:
        if not ctype.startswith("application/problem+json"):
            return f"content-type {ctype!r} for a {status}"
        try:
            v = json.loads(data)
        except ValueError:
            return "problem body is not JSON"
        if v.get("status") != status:
            return f"problem status {v.get('status')}"
        if case.pointer is not None:
            pointers = [e.get("pointer") for e in v.get("errors", [])]
            if case.pointer not in pointers:
                return f"pointers {pointers}, expected {case.pointer!r}"
        return None
    if case.check is False:
        return None
    try:
        v = json.loads(data)
    except ValueError:
        return f"body is not JSON: {data[:100]!r}"
    if case.check is not None:
        return case.check(v)
    return None


class Target:
    def __init__(self, base):
        u = urllib.parse.urlsplit(base)
        self.host, self.port = u.hostname, u.port or 80
        if self.host not in ("127.0.0.1", "localhost", "::1"):
            raise SystemExit(f"refusing a non-loopback target {self.host}")

    def connect(self, timeout):
        return http.client.HTTPConnection(self.host, self.port, timeout=timeout)


def worker(target, active, weights, deadline, stats, seed, timeout):
    rng = random.Random(seed)
    conn = target.connect(timeout)
    while time.monotonic() < deadline:
        case = rng.choices(active, weights)[0]
        c = target.connect(timeout) if case.close else conn
        t0 = time.perf_counter()
        try:
            status, ctype, data = send(c, case)
            problem = judge(case, status, ctype, data)
            stats.record(case, status, time.perf_counter() - t0, problem)
        except (OSError, http.client.HTTPException) as e:
            stats.record(case, f"conn:{type(e).__name__}", time.perf_counter() - t0,
                         f"{type(e).__name__}: {e}")
            if not case.close:
                conn.close()
                conn = target.connect(timeout)
        finally:
            if case.close:
                c.close()
    conn.close()


def rss_kib(pid):
    try:
        with open(f"/proc/{pid}/status") as f:
            for line in f:
                if line.startswith("VmRSS:"):
                    return int(line.split()[1])
    except OSError:
        return None
    return None


def pct(sorted_vals, p):
    if not sorted_vals:
        return float("nan")
    k = min(len(sorted_vals) - 1, max(0, math.ceil(p / 100 * len(sorted_vals)) - 1))
    return sorted_vals[k]


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--base", required=True, help="http://127.0.0.1:PORT")
    ap.add_argument("--seconds", type=float, default=60)
    ap.add_argument("--warmup", type=float, default=None,
                    help="seconds before the RSS baseline (default: 20%% of the run, <= 15 s)")
    ap.add_argument("--threads", type=int, default=4)
    ap.add_argument("--pid", type=int, help="server PID, for VmRSS")
    ap.add_argument("--body-limit", type=int, required=True,
                    help="the server's ROTSVC_BODY_LIMIT (for the 413 case)")
    ap.add_argument("--rss-growth", type=float, default=0.20)
    ap.add_argument("--no-rss-gate", action="store_true", help="report RSS growth, never fail")
    ap.add_argument("--timeout", type=float, default=30)
    ap.add_argument("--seed", type=int, default=20260101)
    ap.add_argument("--json-out", help="write the figures here as JSON")
    args = ap.parse_args()

    target = Target(args.base)
    all_cases = cases(args.body_limit, args.seed)

    # Which optional endpoints exist: a valid request that answers 404 means not merged yet.
    # Each probe on a connection of its own: the service closes a keep-alive connection after a
    # 404 or 405 to a request whose body it did not read (without saying `Connection: close`).
    skipped = set()
    for group in sorted(OPTIONAL_GROUPS):
        first = next(c for c in all_cases if c.group == group)
        probe = target.connect(args.timeout)
        try:
            status, _, _ = send(probe, first)
        except (OSError, http.client.HTTPException) as e:
            print(f"server unreachable at {args.base}: {e}", file=sys.stderr)
            return 2
        finally:
            probe.close()
        if status == 404:
            skipped.add(group)
    active = [c for c in all_cases if c.group not in skipped]
    weights = [c.weight for c in active]

    warmup = args.warmup if args.warmup is not None else min(15.0, 0.2 * args.seconds)
    stats = Stats()
    rss = {"start": rss_kib(args.pid) if args.pid else None}
    samples = []
    start = time.monotonic()
    deadline = start + args.seconds
    threads = [threading.Thread(target=worker, daemon=True,
                                args=(target, active, weights, deadline, stats,
                                      args.seed + i, args.timeout))
               for i in range(args.threads)]
    for t in threads:
        t.start()
    while time.monotonic() < deadline:
        time.sleep(min(1.0, max(0.0, deadline - time.monotonic())))
        if args.pid:
            r = rss_kib(args.pid)
            samples.append((time.monotonic() - start, r))
            if "after_warmup" not in rss and time.monotonic() - start >= warmup:
                rss["after_warmup"] = r
    for t in threads:
        t.join(args.timeout + 5)
    elapsed = time.monotonic() - start
    if args.pid:
        rss["end"] = rss_kib(args.pid)
        rss["max"] = max((r for _, r in samples if r is not None), default=None)

    lat = sorted(stats.latencies)
    unexpected_total = sum(stats.unexpected.values())
    print(f"soak: {stats.requests} requests in {elapsed:.1f} s "
          f"({stats.requests / elapsed:.0f}/s) with {args.threads} threads, "
          f"{len(active)} request kinds")
    if skipped:
        print(f"skipped (404, not merged yet): {', '.join(sorted(skipped))}")
    print("statuses: " + ", ".join(f"{k}={v}" for k, v in
                                   sorted(stats.by_status.items(), key=lambda kv: str(kv[0]))))
    print(f"latency: p50 {pct(lat, 50) * 1e3:.2f} ms, p99 {pct(lat, 99) * 1e3:.2f} ms, "
          f"max {lat[-1] * 1e3 if lat else float('nan'):.2f} ms")
    slow = sorted(((pct(sorted(v), 99), k) for k, v in stats.by_case_lat.items()), reverse=True)[:3]
    print("slowest p99 by kind: " + ", ".join(f"{k} {s * 1e3:.1f} ms" for s, k in slow))
    print(f"unexpected: {unexpected_total}")
    for (name, status), n in sorted(stats.unexpected.items()):
        print(f"  {name} -> {status}: {n}")
    for ex in stats.examples:
        print(f"  e.g. {ex}")
    growth_bad = False
    if args.pid:
        base = rss.get("after_warmup") or rss["start"]
        growth = (rss["end"] - base) / base if base and rss["end"] else float("nan")
        growth_bad = growth > args.rss_growth
        print(f"RSS (KiB): start {rss['start']}, after {warmup:.0f} s warm-up {rss.get('after_warmup')}, "
              f"max {rss['max']}, end {rss['end']}; growth after warm-up {growth * 100:+.1f}%"
              + (f"  ** over {args.rss_growth * 100:.0f}% **" if growth_bad else ""))
    never = [c.name for c in active if stats.by_case[c.name] == 0]
    if never:
        print(f"note: never sent (run too short): {', '.join(never)}")
    if args.json_out:
        with open(args.json_out, "w") as f:
            json.dump({
                "requests": stats.requests, "seconds": elapsed,
                "statuses": {str(k): v for k, v in stats.by_status.items()},
                "unexpected": unexpected_total, "examples": stats.examples,
                "p50_ms": pct(lat, 50) * 1e3, "p99_ms": pct(lat, 99) * 1e3,
                "rss_kib": rss, "skipped": sorted(skipped),
            }, f, indent=2)
    ok = unexpected_total == 0 and stats.requests > 0 and (args.no_rss_gate or not growth_bad)
    print("soak: PASS" if ok else "soak: FAIL")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
