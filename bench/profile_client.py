"""Sends the same large request several times, for a profiler attached to the server.

    ROTSVC_BIND=127.0.0.1:18931 target/release/rotation-service &
    bench/.venv/bin/python bench/profile_client.py 18931 geodesic 6 &   # or fit, or ape
    perf record -F 999 -g --call-graph dwarf,16384 -p <server pid> -o bench/out/npy.data
    perf report -i bench/out/npy.data --no-children --sort dso,symbol --stdio

geodesic: 1e6 pairs as NPY parts with an NPZ answer; fit: 1e5 × 10 points as (P, N, 3) NPY parts
with an NPZ answer; ape: TUM fr2/desk (ground truth and ORB-SLAM text in JSON), se3 alignment.
"""
import json
import os
import sys

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import kernels  # noqa: E402
from common import multipart, npy, post  # noqa: E402

TUM = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "shared", "data", "tum")


def request(what):
    rng = np.random.default_rng(20090103)
    if what == "geodesic":
        qa, qb = kernels.random_quats(rng, 1_000_000), kernels.random_quats(rng, 1_000_000)
        ctype, body = multipart([("a.quaternions", npy(qa)),
                                 ("b.quaternions", npy(qb)),
                                 ("request", b'{"metrics": ["geodesic"]}')])
        return "/v1/distances", ctype, body, "application/x-npz"
    if what == "fit":
        src, tgt = kernels.rigid_problems(rng, 100_000, 10)
        ctype, body = multipart([("problems.source", npy(src)),
                                 ("problems.target", npy(tgt))])
        return "/v1/fit", ctype, body, "application/x-npz"
    text = lambda name: open(os.path.join(TUM, name)).read()  # noqa: E731
    body = json.dumps({"reference": {"format": "tum", "text": text("fr2_desk_groundtruth.txt")},
                       "estimate": {"format": "tum", "text": text("fr2_desk_ORB.txt")},
                       "alignment": "se3", "errors": ["translation", "geodesic"]}).encode()
    return "/v1/trajectories/ape", "application/json", body, "application/json"


def main():
    port, what, reps = int(sys.argv[1]), sys.argv[2], int(sys.argv[3])
    path, ctype, body, accept = request(what)
    for _ in range(reps):
        status, data, seconds = post(port, path, body, ctype, accept)
        assert status == 200, data[:300]
        print(f"{what}: {seconds:.4f} s, {len(data)} bytes", flush=True)


if __name__ == "__main__":
    main()
