"""End-to-end benchmarks of a running rotation-service (started by bench/run).

    e2e.py large --port P --pid PID --out bench/out --parse-floor target/release/examples/parse_floor
    e2e.py small --port P --pid PID --out bench/out [--seconds 4] [--rounds 2]

`large`: a 1e6-pair geodesic request (first, on the fresh server, for peak RSS), a 1e6-pair
"all" request, a 1e5-problem fit batch and a 1e5-matrix essential batch. Each is timed from the
first byte sent to the last byte received, with the body encoded beforehand (the encode time is
reported on its own, as is the time to decode the answer), best of --reps. Each is set against
the parse-only floor (examples/parse_floor.rs on the same body, run just before each request so
that both see the same moments of a noisy machine) and scipy/numpy computing the same from arrays
already in memory. A section whose endpoint answers 404 is skipped.

`small`: wrk with bench/wrk.lua, one-pair POST /v1/distances and GET /healthz at 1, 16 and 64
connections, alternating, best of --rounds each, with the server's CPU time per request.

Only the standard library talks HTTP (http.client); numpy/scipy make the data and the baselines.
Prints JSON lines to stdout and to OUT/e2e.jsonl or OUT/small.jsonl.
"""

import argparse
import json
import os
import socket
import subprocess
import sys
import threading
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import kernels  # noqa: E402  (numpy/scipy counterparts)
from common import emit, open_log, post, proc_status  # noqa: E402

HERE = os.path.dirname(os.path.abspath(__file__))
def status_of(port, path, body):
    status, data, _ = post(port, path, body, timeout=30)
    return status, data


def cpu_seconds(pid):
    """utime + stime of a whole process (all threads), in seconds (clock-tick resolution)."""
    with open(f"/proc/{pid}/stat") as f:
        fields = f.read().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def parse_floor(exe, kind, path, reps):
    out = subprocess.run([exe, kind, path, str(reps)], check=True, capture_output=True, text=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


class LoopbackSink:
    """A local server that reads a request body and answers `reply_len` bytes at once: the floor
    of what the client and the loopback cost in `post`, with no service behind them."""

    def __init__(self, reply_len):
        self.reply = (
            b"HTTP/1.1 200 OK\r\nContent-Type: application/json\r\nConnection: close\r\n"
            + f"Content-Length: {reply_len}\r\n\r\n".encode()
            + b"0" * reply_len
        )
        self.sock = socket.socket()
        self.sock.bind(("127.0.0.1", 0))
        self.sock.listen(1)
        self.port = self.sock.getsockname()[1]
        self.thread = threading.Thread(target=self.serve, daemon=True)
        self.thread.start()

    def serve(self):
        while True:
            try:
                conn, _ = self.sock.accept()
            except OSError:
                return
            with conn:
                buf = b""
                while b"\r\n\r\n" not in buf:
                    buf += conn.recv(65536)
                head, _, rest = buf.partition(b"\r\n\r\n")
                length = 0
                for line in head.split(b"\r\n"):
                    if line.lower().startswith(b"content-length:"):
                        length = int(line.split(b":")[1])
                got = len(rest)
                while got < length:
                    chunk = conn.recv(1 << 20)
                    if not chunk:
                        break
                    got += len(chunk)
                conn.sendall(self.reply)

    def close(self):
        self.sock.close()


def client_floor(body, reply_len, reps):
    sink = LoopbackSink(reply_len)
    try:
        return min(post(sink.port, "/", body)[2] for _ in range(reps))
    finally:
        sink.close()


def time_request(port, path, body, reps, check, floor=None, pid=None):
    """Best of `reps` requests (status must be 200 each time); `check` validates the first answer
    and returns the seconds it spent decoding it (or None). With `floor` = (exe, kind, body
    path), the parse floor runs once before each request, so that both are sampled in the same
    moments of a noisy machine; its best is returned too. With `pid`, the least CPU time the
    server spent on one request (all its threads, user + system) is returned as well."""
    best = best_floor = best_floor_cpu = best_server_cpu = float("inf")
    data = None
    floor_type = None
    decode_s = None
    for i in range(reps):
        if floor:
            f = parse_floor(*floor, 1)
            best_floor = min(best_floor, f["best_s"])
            best_floor_cpu = min(best_floor_cpu, f.get("best_cpu_s") or float("inf"))
            floor_type = f["type"]
        cpu0 = cpu_seconds(pid) if pid else 0.0
        status, data, seconds = post(port, path, body)
        if pid:
            best_server_cpu = min(best_server_cpu, cpu_seconds(pid) - cpu0)
        if status != 200:
            raise RuntimeError(f"{path}: HTTP {status}: {data[:500]!r}")
        best = min(best, seconds)
        if i == 0:
            decode_s = check(data)
    finite = lambda x: x if x != float("inf") else None  # noqa: E731
    return {"seconds": best, "response_bytes": len(data), "client_decode_s": decode_s,
            "parse_floor_s": finite(best_floor), "parse_floor_cpu_s": finite(best_floor_cpu),
            "parse_floor_type": floor_type, "server_cpu_s": finite(best_server_cpu)}


def decoded(data):
    """json.loads of an answer and the seconds it took."""
    t0 = time.perf_counter()
    v = json.loads(data)
    return v, time.perf_counter() - t0


def probe(port, path, body):
    status, data = status_of(port, path, json.dumps(body).encode())
    return status, data


def large(args):
    port, pid, out = args.port, args.pid, args.out
    reps = args.reps
    n = args.pairs
    rng = np.random.default_rng(20090103)
    qa = kernels.random_quats(rng, n)  # [w, x, y, z], as the service reads them
    qb = kernels.random_quats(rng, n)
    # scipy reads [x, y, z, w]: the "already parsed" arrays for the baselines.
    qa_s = np.ascontiguousarray(qa[:, [1, 2, 3, 0]])
    qb_s = np.ascontiguousarray(qb[:, [1, 2, 3, 0]])

    t0 = time.perf_counter()
    ab = json.dumps({"a": {"quaternions": qa.tolist()}, "b": {"quaternions": qb.tolist()}})
    encode_s = time.perf_counter() - t0
    body_geo = (ab[:-1] + ', "metrics": ["geodesic"]}').encode()
    body_all = (ab[:-1] + ', "metrics": "all", "euler_sequence": "ZYX"}').encode()
    del ab
    paths = {}
    for name, body in (("geodesic", body_geo), ("all", body_all)):
        paths[name] = os.path.join(out, f"body_{name}.json")
        with open(paths[name], "wb") as f:
            f.write(body)

    with kernels.threadpool_limits(limits=1):
        ref_geo = kernels.np_geodesic(qa, qb)

    # 1. geodesic, first request on the fresh server: peak RSS.
    before = proc_status(pid)
    status, data, first_s = post(port, "/v1/distances", body_geo)
    after = proc_status(pid)
    if status != 200:
        raise RuntimeError(f"/v1/distances: HTTP {status}: {data[:500]!r}")
    emit(
        name="rss_geodesic_1e6",
        body_bytes=len(body_geo),
        rss_before=before["VmRSS"],
        hwm_before=before["VmHWM"],
        hwm_after=after["VmHWM"],
        rss_after=after["VmRSS"],
        first_request_s=first_s,
    )

    def check_geo(data):
        v, seconds = decoded(data)
        got = np.asarray(v["distances"]["geodesic"])
        assert v["count"] == n and got.shape == (n,)
        emit(name="check_e2e_geodesic_vs_numpy", max_abs_diff=float(np.max(np.abs(got - ref_geo))))
        return seconds

    r = time_request(port, "/v1/distances", body_geo, reps, check_geo,
                     (args.parse_floor, "distances", paths["geodesic"]), pid)
    client = client_floor(body_geo, r["response_bytes"], reps)
    with kernels.threadpool_limits(limits=1):
        scipy_s, _ = kernels.best_of(lambda: kernels.scipy_geodesic(qa_s, qb_s), reps)
    emit(name="e2e_geodesic_1e6", **r, scipy_s=scipy_s, client_encode_s=encode_s,
         client_loopback_floor_s=client, body_bytes=len(body_geo), n=n)

    # 2. all six metrics (Φ1 with ZYX).
    def check_all(data):
        # Not decoded (100+ MB of JSON takes the client longer than the server): checked cheaply.
        assert data.startswith(b'{"count":%d,' % n), data[:100]
        for m in ("euler", "quaternion_difference", "quaternion_angle", "quaternion_inner", "frobenius", "geodesic"):
            assert b'"%s":[' % m.encode() in data, m
        return None

    r = time_request(port, "/v1/distances", body_all, reps, check_all,
                     (args.parse_floor, "distances", paths["all"]), pid)
    client = client_floor(body_all, r["response_bytes"], reps)

    def scipy_all():
        # scipy where it has the metric (Φ6 magnitude, Φ1 as_euler), accurate numpy otherwise.
        r = kernels.np_all(qa, qb)
        r["geodesic"] = kernels.scipy_geodesic(qa_s, qb_s)
        r["euler"] = kernels.np_euler(qa_s, qb_s, "ZYX")
        return r

    with kernels.threadpool_limits(limits=1):
        scipy_s, _ = kernels.best_of(scipy_all, reps)
    emit(name="e2e_all_1e6", **r, scipy_s=scipy_s, client_encode_s=encode_s,
         client_loopback_floor_s=client, body_bytes=len(body_all), n=n)
    del body_geo, body_all, qa, qb, qa_s, qb_s, ref_geo
    for p in paths.values():
        os.remove(p)

    # 3. fit batch: 1e5 problems of 10 points.
    m, k = args.fit_problems, 10
    tiny = {"source": [[0, 0, 0], [1, 0, 0], [0, 1, 0]], "target": [[0, 0, 0], [1, 0, 0], [0, 1, 0]]}
    status, data = probe(port, "/v1/fit", {"problems": [tiny]})
    if status == 404:
        emit(name="e2e_fit_1e5x10", skipped="endpoint missing", probe_status=status)
    else:
        if status != 200:
            emit(name="e2e_fit_1e5x10", skipped=f"probe answered HTTP {status}: {data[:300]!r}")
        else:
            src, tgt = kernels.rigid_problems(rng, m, k)
            t0 = time.perf_counter()
            body = json.dumps(
                {"problems": [{"source": s, "target": t} for s, t in zip(src.tolist(), tgt.tolist())]}
            ).encode()
            fit_encode_s = time.perf_counter() - t0
            path = os.path.join(out, "body_fit.json")
            with open(path, "wb") as f:
                f.write(body)

            def check_fit(data):
                v, seconds = decoded(data)
                assert len(v["results"]) == m and "rotation" in v["results"][0], str(v)[:300]
                return seconds

            r = time_request(port, "/v1/fit", body, reps, check_fit, (args.parse_floor, "fit", path), pid)
            client = client_floor(body, r["response_bytes"], reps)
            with kernels.threadpool_limits(limits=1):
                numpy_s, _ = kernels.best_of(lambda: kernels.batched_kabsch(src, tgt), reps)
                sub = min(m, args.align_subset)
                align_s, _ = kernels.best_of(lambda: kernels.align_vectors_loop(src[:sub], tgt[:sub]), 1)
            emit(name="e2e_fit_1e5x10", **r, numpy_batched_s=numpy_s, scipy_s=align_s * m / sub,
                 scipy_scaled_from=sub, client_encode_s=fit_encode_s, client_loopback_floor_s=client,
                 body_bytes=len(body), n=m)
            os.remove(path)

    # 4. essential batch: 1e5 matrices.
    e = args.essentials
    status, data = probe(port, "/v1/essential/decompose", {"matrices": [[[0, -1, 0], [1, 0, 0], [0, 0, 0]]]})
    if status == 404:
        emit(name="e2e_essential_1e5", skipped="endpoint missing", probe_status=status)
    elif status != 200:
        emit(name="e2e_essential_1e5", skipped=f"probe answered HTTP {status}: {data[:300]!r}")
    else:
        g = kernels.essentials(rng, e)
        t0 = time.perf_counter()
        body = json.dumps({"matrices": g.tolist()}).encode()
        ess_encode_s = time.perf_counter() - t0
        path = os.path.join(out, "body_essential.json")
        with open(path, "wb") as f:
            f.write(body)

        def check_ess(data):
            v, seconds = decoded(data)
            assert len(v["results"]) == e and "solutions" in v["results"][0], str(v)[:300]
            return seconds

        r = time_request(port, "/v1/essential/decompose", body, reps, check_ess,
                         (args.parse_floor, "essential", path), pid)
        client = client_floor(body, r["response_bytes"], reps)
        row = dict(name="e2e_essential_1e5", **r, client_encode_s=ess_encode_s,
                   client_loopback_floor_s=client, body_bytes=len(body), n=e)
        if kernels.cv2 is not None:
            sub = min(e, args.cv2_subset)
            mats = [np.ascontiguousarray(x) for x in g[:sub]]
            cv_s, _ = kernels.best_of(lambda: [kernels.cv2.decomposeEssentialMat(x) for x in mats], reps)
            row.update(cv2_s=cv_s * e / sub, cv2_scaled_from=sub)
        emit(**row)
        os.remove(path)


def wrk(port, path, conns, seconds, body_file=None):
    env = dict(os.environ)
    env.pop("BENCH_BODY_FILE", None)
    if body_file:
        env["BENCH_BODY_FILE"] = body_file
    threads = 1 if conns == 1 else 2
    cmd = [
        "wrk",
        f"-t{threads}",
        f"-c{conns}",
        f"-d{seconds}s",
        "--timeout",
        "5s",
        "-s",
        os.path.join(HERE, "wrk.lua"),
        f"http://127.0.0.1:{port}{path}",
    ]
    res = subprocess.run(cmd, check=True, capture_output=True, text=True, env=env)
    lines = [ln for ln in res.stdout.splitlines() if ln.startswith("{") and '"p99_us"' in ln]
    if not lines:
        raise RuntimeError(f"wrk printed no summary:\n{res.stdout}\n{res.stderr}")
    s = json.loads(lines[-1])
    s["rps"] = s["requests"] / (s["duration_us"] / 1e6)
    return s


def small(args):
    body = {"a": {"quaternions": [[1, 0, 0, 0]]}, "b": {"quaternions": [[0.7071067811865476, 0.7071067811865476, 0, 0]]}}
    body_file = os.path.join(args.out, "body_one_pair.json")
    with open(body_file, "w") as f:
        json.dump(body, f)
    status, data = status_of(args.port, "/v1/distances", json.dumps(body).encode())
    if status != 200:
        raise RuntimeError(f"one-pair request: HTTP {status}: {data[:300]!r}")

    def run(path, conns, body_file=None):
        cpu0 = cpu_seconds(args.pid)
        r = wrk(args.port, path, conns, args.seconds, body_file)
        r["server_cpu_us_per_request"] = (cpu_seconds(args.pid) - cpu0) / max(r["requests"], 1) * 1e6
        return r

    def better(a, b):
        return b if a is None or b["rps"] > a["rps"] else a

    for conns in args.conns:
        # healthz and distances alternate, `rounds` times each; the best round of each is kept,
        # so that both are sampled in the same stretch of a noisy machine.
        h = d = None
        for _ in range(args.rounds):
            h = better(h, run("/healthz", conns))
            d = better(d, run("/v1/distances", conns, body_file))
        emit(name=f"small_c{conns}", conns=conns, seconds=args.seconds, rounds=args.rounds, healthz=h, distances=d)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    lg = sub.add_parser("large")
    lg.add_argument("--port", type=int, required=True)
    lg.add_argument("--pid", type=int, required=True)
    lg.add_argument("--out", required=True)
    lg.add_argument("--parse-floor", required=True)
    lg.add_argument("--reps", type=int, default=4)
    lg.add_argument("--pairs", type=int, default=1_000_000)
    lg.add_argument("--fit-problems", type=int, default=100_000)
    lg.add_argument("--essentials", type=int, default=100_000)
    lg.add_argument("--align-subset", type=int, default=10_000)
    lg.add_argument("--cv2-subset", type=int, default=10_000)
    sm = sub.add_parser("small")
    sm.add_argument("--port", type=int, required=True)
    sm.add_argument("--pid", type=int, required=True)
    sm.add_argument("--out", required=True)
    sm.add_argument("--seconds", type=int, default=4)
    sm.add_argument("--rounds", type=int, default=2)
    sm.add_argument("--conns", type=int, nargs="+", default=[1, 16, 64])
    args = ap.parse_args()
    os.makedirs(args.out, exist_ok=True)
    open_log(os.path.join(args.out, "e2e.jsonl" if args.cmd == "large" else "small.jsonl"))
    {"large": large, "small": small}[args.cmd](args)


if __name__ == "__main__":
    main()
