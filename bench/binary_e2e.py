"""End-to-end benchmarks of NPY parts in, NPZ out (api.md "Binary arrays"), started by bench/run.

    binary_e2e.py --server-bin target/release/rotation-service --parse-floor target/release/examples/parse_floor \
                  --out bench/out [--reps 4] [--pairs 1000000] [--fit-problems 100000] [--essentials 100000]

Starts its own fresh server on 127.0.0.1 (so that its peak RSS is this section's alone), then,
side by side in this one run:

1. a 1e6-pair geodesic request as two NPY parts with an NPZ answer (timed from the first byte
   sent to the last byte received, plus the client's np.load of the answer), against the wire
   floor (the same body posted to examples/wire_floor.rs, which only reads it into one buffer of
   Content-Length bytes and answers as many bytes as the service's answer has), against the
   exact JSON parse floor of the same pairs as JSON (sonic-rs, examples/parse_floor.rs, beside
   serde_json) and against accurate numpy computing the same distances on the client
   (4·atan2(‖q1 − σq2‖, ‖q1 + σq2‖), one thread), the three run just before each request; the
   server's peak RSS against the body;
2. a 1e5 × 10-point fit batch as (P, N, 3) parts against its JSON form, both through the service;
3. 1e5 essential matrices as a (P, 3, 3) part against their JSON form.

Prints JSON lines to stdout and to OUT/binary.jsonl.
"""

import argparse
import http.client
import io
import json
import os
import socket
import subprocess
import sys
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import e2e  # noqa: E402  (cpu_seconds, parse_floor)
import kernels  # noqa: E402
import common  # noqa: E402
from common import emit, multipart, npy  # noqa: E402


def post(port, path, body, content_type, accept=None):
    """One request that must answer 200: (response bytes, seconds)."""
    status, data, seconds = common.post(port, path, body, content_type, accept)
    if status != 200:
        raise RuntimeError(f"{path}: HTTP {status}: {data[:500]!r}")
    return data, seconds


def best(port, path, body, content_type, reps, accept=None, before=None):
    """Best of `reps` (seconds), the last answer, and the least server CPU per request; `before`
    runs before each request (the parse floor), its results are returned as a list."""
    t = cpu = float("inf")
    data = None
    befores = []
    for _ in range(reps):
        if before:
            befores.append(before())
        c0 = e2e.cpu_seconds(PID)
        data, s = post(port, path, body, content_type, accept)
        cpu = min(cpu, e2e.cpu_seconds(PID) - c0)
        t = min(t, s)
    return t, data, cpu, befores


def free_port():
    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    return port


PID = None


def main():
    global PID
    ap = argparse.ArgumentParser()
    ap.add_argument("--server-bin", required=True)
    ap.add_argument("--parse-floor", required=True)
    ap.add_argument("--wire-floor", required=True, help="examples/wire_floor binary")
    ap.add_argument("--out", required=True)
    ap.add_argument("--reps", type=int, default=4)
    ap.add_argument("--pairs", type=int, default=1_000_000)
    ap.add_argument("--fit-problems", type=int, default=100_000)
    ap.add_argument("--essentials", type=int, default=100_000)
    args = ap.parse_args()
    common.open_log(os.path.join(args.out, "binary.jsonl"))
    port = free_port()
    server = subprocess.Popen(
        [args.server_bin],
        env={**os.environ, "ROTSVC_BIND": f"127.0.0.1:{port}", "ROTSVC_LOG": "warn"},
        stdout=subprocess.DEVNULL,
        stderr=open(os.path.join(args.out, "server_binary.log"), "w"),
    )
    PID = server.pid
    wire_port = free_port()
    wire = subprocess.Popen([args.wire_floor, f"127.0.0.1:{wire_port}"], stdout=subprocess.PIPE)
    wire.stdout.readline()  # "listening"
    try:
        for _ in range(100):
            try:
                http.client.HTTPConnection("127.0.0.1", port, timeout=1).request("GET", "/healthz")
                break
            except OSError:
                time.sleep(0.1)
        run(args, port, wire_port)
    finally:
        server.terminate()
        server.wait(timeout=30)
        wire.terminate()
        wire.wait(timeout=30)


def run(args, port, wire_port):
    reps, n = args.reps, args.pairs
    rng = np.random.default_rng(20090103)
    qa = kernels.random_quats(rng, n)
    qb = kernels.random_quats(rng, n)

    # 1. geodesic, NPY parts + NPZ answer; first request on the fresh server for peak RSS.
    ctype, body = multipart([
        ("a.quaternions", npy(qa)),
        ("b.quaternions", npy(qb)),
        ("request", b'{"metrics": ["geodesic"]}'),
    ])
    before = common.proc_status(PID)
    data, first_s = post(port, "/v1/distances", body, ctype, "application/x-npz")
    after = common.proc_status(PID)
    emit(name="rss_npy_geodesic_1e6", body_bytes=len(body), hwm_before=before["VmHWM"],
         hwm_after=after["VmHWM"], first_request_s=first_s)
    json_path = os.path.join(args.out, "body_binary_geodesic.json")
    with open(json_path, "w") as f:
        json.dump({"a": {"quaternions": qa.tolist()}, "b": {"quaternions": qb.tolist()},
                   "metrics": ["geodesic"]}, f)
    answer_bytes = {"x-answer-bytes": str(len(data))}

    def floors_now():
        _, _, wire_s = common.post(wire_port, "/", body, ctype, extra_headers=answer_bytes)
        return e2e.parse_floor(args.parse_floor, "distances", json_path, 1), wire_s

    seconds, data, cpu, floors = best(port, "/v1/distances", body, ctype, reps, "application/x-npz",
                                      floors_now)
    t0 = time.perf_counter()
    got = np.load(io.BytesIO(data))["distances.geodesic"]
    load_s = time.perf_counter() - t0
    with kernels.threadpool_limits(limits=1):
        numpy_s, ref = kernels.best_of(lambda: kernels.np_geodesic(qa, qb), reps)
    emit(name="npy_geodesic_1e6", seconds=seconds, client_npz_load_s=load_s, server_cpu_s=cpu,
         parse_floor_s=min(f["best_s"] for f, _ in floors),
         serde_json_floor_s=min(f["serde_json_best_s"] for f, _ in floors),
         wire_floor_s=min(w for _, w in floors), numpy_s=numpy_s, body_bytes=len(body),
         response_bytes=len(data), max_abs_diff=float(np.max(np.abs(got - ref))), n=n)
    os.remove(json_path)
    del body, data, qa, qb

    # 2. fit batch 1e5 × 10 points: (P, N, 3) parts against the JSON list.
    m, k = args.fit_problems, 10
    src, tgt = kernels.rigid_problems(rng, m, k)
    ctype, body = multipart([
        ("problems.source", npy(src)),
        ("problems.target", npy(tgt)),
    ])
    json_body = json.dumps(
        {"problems": [{"source": s, "target": t} for s, t in zip(src.tolist(), tgt.tolist())]}
    ).encode()
    npy_s, npy_data, npy_cpu, _ = best(port, "/v1/fit", body, ctype, reps, "application/x-npz")
    json_s, json_data, json_cpu, _ = best(port, "/v1/fit", json_body, "application/json", reps)
    r = np.load(io.BytesIO(npy_data))["results.rotation.matrix"]
    assert r.shape == (m, 3, 3), r.shape
    emit(name="npy_fit_1e5x10", npy_seconds=npy_s, json_seconds=json_s, npy_server_cpu_s=npy_cpu,
         json_server_cpu_s=json_cpu, npy_body_bytes=len(body), json_body_bytes=len(json_body), n=m)
    del body, json_body

    # 3. essential matrices 1e5: a (P, 3, 3) part against the JSON list.
    e = args.essentials
    g = kernels.essentials(rng, e)
    ctype, body = multipart([("matrices", npy(g))])
    json_body = json.dumps({"matrices": g.tolist()}).encode()
    npy_s, npy_data, npy_cpu, _ = best(port, "/v1/essential/decompose", body, ctype, reps, "application/x-npz")
    json_s, _, json_cpu, _ = best(port, "/v1/essential/decompose", json_body, "application/json", reps)
    sol = np.load(io.BytesIO(npy_data))["results.solutions.rotation.matrix"]
    assert sol.shape[0] == e, sol.shape
    emit(name="npy_essential_1e5", npy_seconds=npy_s, json_seconds=json_s, npy_server_cpu_s=npy_cpu,
         json_server_cpu_s=json_cpu, npy_body_bytes=len(body), json_body_bytes=len(json_body), n=e)


if __name__ == "__main__":
    main()
