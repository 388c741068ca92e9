"""Working memory per body byte of each POST /v1 operation, measured: the factor the memory
budget reserves (api/pipeline/mod.rs: DATA.memory_per_body_byte for JSON bodies,
MULTIPART_PER_BODY_BYTE for NPY parts) must cover what a request really holds at its peak.

    memory_factors.py --server-bin target/release/rotation-service [--out bench/out]

For each operation and body kind, a fresh server (so that VmHWM is this request's alone) gets one
large request; the row is (VmHWM after − VmRSS idle) / body bytes. Prints JSON lines (and writes
OUT/memory.jsonl); the README's "Memory budget" quotes them.
"""

import argparse
import http.client
import json
import os
import socket
import subprocess
import sys
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import kernels  # noqa: E402
from common import multipart, npy, proc_status as status  # noqa: E402

def measure(server_bin, path, content_type, body, accept=None):
    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    proc = subprocess.Popen([server_bin], env={**os.environ, "ROTSVC_BIND": f"127.0.0.1:{port}",
                                               "ROTSVC_LOG": "warn"},
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        for _ in range(100):
            try:
                c = http.client.HTTPConnection("127.0.0.1", port, timeout=1)
                c.request("GET", "/healthz")
                c.getresponse().read()
                break
            except OSError:
                time.sleep(0.1)
        idle = status(proc.pid)
        c = http.client.HTTPConnection("127.0.0.1", port, timeout=600)
        headers = {"Content-Type": content_type}
        if accept:
            headers["Accept"] = accept
        c.request("POST", path, body=body, headers=headers)
        r = c.getresponse()
        data = r.read()
        if r.status != 200:
            raise RuntimeError(f"{path}: HTTP {r.status}: {data[:300]!r}")
        peak = status(proc.pid)
        return {"idle_rss": idle["VmRSS"], "hwm": peak["VmHWM"], "body_bytes": len(body),
                "response_bytes": len(data),
                "factor": (peak["VmHWM"] - idle["VmRSS"]) / len(body)}
    finally:
        proc.terminate()
        proc.wait(timeout=30)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--server-bin", required=True)
    ap.add_argument("--out", default=None)
    ap.add_argument("--scale", type=float, default=1.0, help="fraction of the default sizes")
    args = ap.parse_args()
    log = open(os.path.join(args.out, "memory.jsonl"), "w") if args.out else None
    rng = np.random.default_rng(13)
    n = int(1_000_000 * args.scale)
    p = int(100_000 * args.scale)
    qa, qb = kernels.random_quats(rng, n), kernels.random_quats(rng, n)
    src, tgt = kernels.rigid_problems(rng, p, 10)
    g = kernels.essentials(rng, p)
    rot = kernels.random_quats(rng, n)
    J = "application/json"
    cases = [
        ("distances geodesic", "/v1/distances", J,
         json.dumps({"a": {"quaternions": qa.tolist()}, "b": {"quaternions": qb.tolist()}, "metrics": "geodesic"}).encode()),
        ("distances all", "/v1/distances", J,
         json.dumps({"a": {"quaternions": qa.tolist()}, "b": {"quaternions": qb.tolist()}, "metrics": "all",
                     "euler_sequence": "ZYX"}).encode()),
        ("convert", "/v1/rotations/convert", J, json.dumps({"rotations": {"quaternions": rot[: n // 4].tolist()}}).encode()),
        ("fit 1e5 x 10", "/v1/fit", J,
         json.dumps({"problems": [{"source": s, "target": t} for s, t in zip(src.tolist(), tgt.tolist())]}).encode()),
        ("essential", "/v1/essential/decompose", J, json.dumps({"matrices": g.tolist()}).encode()),
    ]
    ct, body = multipart([("a.quaternions", npy(qa)), ("b.quaternions", npy(qb)),
                          ("request", b'{"metrics": "geodesic"}')])
    cases.append(("distances geodesic NPY", "/v1/distances", ct, body))
    ct, body = multipart([("a.quaternions", npy(qa)), ("b.quaternions", npy(qb)),
                          ("request", b'{"metrics": "all", "euler_sequence": "ZYX"}')])
    cases.append(("distances all NPY, NPZ answer", "/v1/distances", ct, body, "application/x-npz"))
    ct, body = multipart([("problems.source", npy(src)), ("problems.target", npy(tgt))])
    cases.append(("fit 1e5 x 10 NPY", "/v1/fit", ct, body))
    ct, body = multipart([("matrices", npy(g))])
    cases.append(("essential NPY", "/v1/essential/decompose", ct, body))
    for case in cases:
        name, path, ct, body = case[:4]
        accept = case[4] if len(case) > 4 else None
        row = {"name": name, **measure(args.server_bin, path, ct, body, accept)}
        line = json.dumps(row)
        print(line, flush=True)
        if log:
            log.write(line + "\n")


if __name__ == "__main__":
    main()
