"""End-to-end rotation means: POST /v1/rotations/mean on a running server against scipy's
`Rotation.mean` on the same rotations (bench/means_scipy.py), in one run so that the ratios see
the same moments of a noisy machine.

    means_e2e.py --url http://127.0.0.1:8080 [--n 100000] [--sets 10000] [--size 10] [--reps 4]
                 [--out bench/out/means.jsonl]

Two workloads, the same as bench/means_scipy.py's and with its data (its seed):

- `e2e_mean_1e5`: one request with the chordal mean of n rotations, against one
  `Rotation.mean` over a Rotation built beforehand;
- `e2e_mean_loop_1e4x10`: one request with `{"problems": [...]}` of `sets` sets of `size`
  rotations, against a Python loop of `Rotation.mean` over `sets` Rotations built beforehand;
- `npy_mean_1e5`, `npy_mean_loop_1e4x10`: the same two as NPY parts (`rotations.quaternions`
  (n, 4); `problems.rotations.quaternions` (sets, size, 4)) with an NPZ answer, checked against
  scipy the same way.

The quaternions are sent as scipy holds them, `[x, y, z, w]` with `"scalar_last": true`. A request
is timed from the first byte sent to the last byte received on a fresh connection (the body is
encoded beforehand; its encoding time is reported on its own), best of --reps; the first answer
is checked against scipy's mean (`max_abs_diff` over the canonical quaternion's components).
The ratio is service / scipy (below 1: the service, HTTP and JSON included, is faster).

Prints one JSON object per line (and writes them to --out when given); a server without the
endpoint (404) gives rows with "skipped". Only the standard library talks HTTP (http.client).
"""

import argparse
import io
import json
import os
import sys
import time
import urllib.parse

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import means_scipy  # noqa: E402  (the scipy side and the data)
import common  # noqa: E402
from common import emit, open_log  # noqa: E402

PATH = "/v1/rotations/mean"
NPZ = "application/x-npz"


def post(url, body, timeout=600, content_type="application/json", accept=None):
    """One request to the mean endpoint of the server at `url`: (status, bytes, seconds)."""
    u = urllib.parse.urlsplit(url)
    return common.post(u.port or 80, u.path.rstrip("/") + PATH, body, content_type=content_type,
                       accept=accept, timeout=timeout, host=u.hostname)


def time_request(url, body, reps, content_type="application/json", accept=None):
    """Best of `reps` requests (each must answer 200) and the first answer, decoded (JSON, or
    the NPZ answer's arrays)."""
    best, first = float("inf"), None
    for _ in range(reps):
        status, data, seconds = post(url, body, content_type=content_type, accept=accept)
        if status != 200:
            raise RuntimeError(f"{PATH}: HTTP {status}: {data[:500]!r}")
        best = min(best, seconds)
        if first is None:
            first = dict(np.load(io.BytesIO(data))) if accept == NPZ else json.loads(data)
    return best, first, len(data)


def wxyz(q):
    """Scalar-last quaternions (scipy's order) → scalar first (the NPY parts' order)."""
    return q[..., [3, 0, 1, 2]]


def diff(got, want):
    """max |Δ| of two quaternions as one rotation (q ~ −q)."""
    got, want = np.asarray(got), np.asarray(want)
    if got @ want < 0:
        got = -got
    return float(np.max(np.abs(got - want)))


def encoded(value):
    t0 = time.perf_counter()
    body = json.dumps(value).encode()
    return body, time.perf_counter() - t0


def large(url, n, reps):
    q = means_scipy.random_quaternions(n)  # scalar last, as scipy holds them
    body, encode_s = encoded({"rotations": {"quaternions": q.tolist(), "scalar_last": True}})
    seconds, answer, response_bytes = time_request(url, body, reps)
    scipy_row = means_scipy.time_mean_large(n, reps)
    emit(name="e2e_mean_1e5", seconds=seconds, scipy_s=scipy_row["seconds"],
         scipy_cpu_s=scipy_row["cpu_seconds"], ratio_service_over_scipy=seconds / scipy_row["seconds"],
         max_abs_diff=diff(answer["mean"]["quaternion"], scipy_row["mean"]),
         client_encode_s=encode_s, body_bytes=len(body), response_bytes=response_bytes, n=n,
         scipy=scipy_row["scipy"])
    return scipy_row


def loop(url, sets, size, reps):
    q = means_scipy.random_quaternions(sets * size).reshape(sets, size, 4)
    body, encode_s = encoded(
        {"problems": [{"rotations": {"quaternions": block.tolist(), "scalar_last": True}} for block in q]}
    )
    seconds, answer, response_bytes = time_request(url, body, reps)
    results = answer["results"]
    if len(results) != sets:
        raise RuntimeError(f"{len(results)} results for {sets} sets")
    scipy_row = means_scipy.time_mean_loop(sets, size, max(1, reps // 2))
    emit(name="e2e_mean_loop_1e4x10", seconds=seconds, scipy_s=scipy_row["seconds"],
         scipy_cpu_s=scipy_row["cpu_seconds"], ratio_service_over_scipy=seconds / scipy_row["seconds"],
         max_abs_diff=diff(results[0]["mean"]["quaternion"], scipy_row["mean"]),
         client_encode_s=encode_s, body_bytes=len(body), response_bytes=response_bytes,
         n=sets * size, sets=sets, size=size, scipy=scipy_row["scipy"])
    return scipy_row


def npy_large(url, n, reps, scipy_row):
    q = means_scipy.random_quaternions(n)
    ctype, body = common.multipart([("rotations.quaternions", common.npy(wxyz(q)))])
    seconds, answer, response_bytes = time_request(url, body, reps, ctype, NPZ)
    emit(name="npy_mean_1e5", seconds=seconds, scipy_s=scipy_row["seconds"],
         ratio_service_over_scipy=seconds / scipy_row["seconds"],
         max_abs_diff=diff(answer["mean.quaternion"], scipy_row["mean"]), body_bytes=len(body),
         response_bytes=response_bytes, n=n)


def npy_loop(url, sets, size, reps, scipy_row, rounds=7):
    """The list as one (sets, size, 4) part with an NPZ answer, side by side with the scipy loop:
    `rounds` rounds each of one scipy loop (one thread) and the best of `reps` requests, so that
    both sides of a round see the same moment of a noisy machine; the median of the rounds'
    ratios is the row's."""
    from scipy.spatial.transform import Rotation

    q = means_scipy.random_quaternions(sets * size).reshape(sets, size, 4)
    ctype, body = common.multipart([
        ("request", b'{"problems": {}}'),
        ("problems.rotations.quaternions", common.npy(wxyz(q))),
    ])
    rotations = [Rotation.from_quat(block) for block in q]
    ratios, best_service, best_scipy, answer, response_bytes = [], float("inf"), float("inf"), None, 0
    with means_scipy._one_thread():
        for _ in range(rounds):
            t0 = time.perf_counter()
            [r.mean() for r in rotations]
            scipy_s = time.perf_counter() - t0
            seconds, first, response_bytes = time_request(url, body, reps, ctype, NPZ)
            answer = answer or first
            ratios.append(scipy_s / seconds)
            best_service, best_scipy = min(best_service, seconds), min(best_scipy, scipy_s)
    means = answer["results.mean.quaternion"]
    if means.shape != (sets, 4):
        raise RuntimeError(f"results.mean.quaternion has shape {means.shape}")
    ratios.sort()
    emit(name="npy_mean_loop_1e4x10", seconds=best_service, scipy_s=best_scipy,
         ratio_service_over_scipy=best_service / best_scipy,
         median_round_ratio_scipy_over_service=ratios[len(ratios) // 2],
         round_ratios=ratios, rounds=rounds,
         max_abs_diff=diff(means[0], scipy_row["mean"]), body_bytes=len(body),
         response_bytes=response_bytes, n=sets * size, sets=sets, size=size)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--url", required=True, help="the running server, e.g. http://127.0.0.1:8080")
    ap.add_argument("--n", type=int, default=means_scipy.LARGE_N)
    ap.add_argument("--sets", type=int, default=means_scipy.LOOP_SETS)
    ap.add_argument("--size", type=int, default=means_scipy.LOOP_SIZE)
    ap.add_argument("--reps", type=int, default=4)
    ap.add_argument("--out", help="also write the rows to this file")
    args = ap.parse_args()
    if args.out:
        open_log(args.out)
    status, data, _ = post(args.url, json.dumps({"rotations": {"quaternions": [[1, 0, 0, 0]]}}).encode(), 30)
    if status != 200:
        why = "endpoint missing" if status == 404 else f"probe answered HTTP {status}: {data[:300]!r}"
        for name in ("e2e_mean_1e5", "e2e_mean_loop_1e4x10", "npy_mean_1e5", "npy_mean_loop_1e4x10"):
            emit(name=name, skipped=why)
        return
    scipy_large = large(args.url, args.n, args.reps)
    scipy_loop = loop(args.url, args.sets, args.size, args.reps)
    npy_large(args.url, args.n, args.reps, scipy_large)
    npy_loop(args.url, args.sets, args.size, args.reps, scipy_loop)


if __name__ == "__main__":
    main()
