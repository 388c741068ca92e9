"""The rotation-means targets timed side by side, in interleaved rounds.

The criterion rows of bench/run and scipy's rows are measured minutes apart, and this shared
machine's speed changes by up to 2x from one minute to the next (other tenants), so their ratio
carries that change. Here each round times scipy and the Rust library on the same rotations
in three windows per side that alternate with the other side's (each side's best over its
windows, the windows of about the same length on both sides), and the ratio of each round is
reported:

- one large set (1e5 rotations): `Rotation.mean` (one thread) against `rotation_mean` (the
  service's call; every core from 65,536 rotations), best wall time on both sides;
- 1e4 sets of 10: a Python loop of `Rotation.mean` against one `rotation_means` call, one
  thread each, best thread CPU time on both sides (wall time beside it).

The Rust half is examples/mean_side_by_side.rs, run as a subprocess on files of the same
quaternions (scalar first). Both sides' means are checked against each other (max |Δ| over
components). Prints one JSON line per round and one summary line (`name`: "side_by_side"),
with the median, min and max ratio over the rounds:

    bench/.venv/bin/python bench/means_side_by_side.py --example target/release/examples/mean_side_by_side
"""

import argparse
import json
import os
import statistics
import subprocess
import tempfile

import numpy as np

import means_scipy


# Alternating timing windows per side in each round.
WINDOWS = 3


def _write_wxyz(path, xyzw):
    """Scalar-last quaternions (scipy's order) to a file of little-endian f64, scalar first."""
    wxyz = np.ascontiguousarray(xyzw[:, [3, 0, 1, 2]], dtype="<f8")
    wxyz.tofile(path)


def _max_diff(a, b):
    return float(np.max(np.abs(np.asarray(a) - np.asarray(b))))


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--example", required=True, help="the built examples/mean_side_by_side")
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--out", help="append the JSON lines to this file too")
    args = parser.parse_args()

    n, sets, size = means_scipy.LARGE_N, means_scipy.LOOP_SETS, means_scipy.LOOP_SIZE
    large = means_scipy.random_quaternions(n)
    small = means_scipy.random_quaternions(sets * size, seed=means_scipy.SEED + 1)
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        large_path, sets_path = os.path.join(tmp, "large.f64"), os.path.join(tmp, "sets.f64")
        _write_wxyz(large_path, large)
        _write_wxyz(sets_path, small)
        rotations = means_scipy.Rotation.from_quat(large)
        blocks = [means_scipy.Rotation.from_quat(b) for b in small.reshape(sets, size, 4)]
        for k in range(args.rounds):
            # Each side is timed in three windows that alternate with the other side's, and
            # its best over them is taken; the windows are of about the same length on both
            # sides (≈ 15 ms for the large set, ≈ 0.15 s for the sets). This machine's speed
            # changes within seconds, so a side timed over a much shorter window, or at one
            # moment only, is more likely to see only a slow phase of it.
            big_s = loop_s = loop_cpu = float("inf")
            rust = None
            for _ in range(WINDOWS):
                with means_scipy._one_thread():
                    s, _, big_mean = means_scipy._best_of(rotations.mean, 17)
                    big_s = min(big_s, s)
                    s, c, loop_means = means_scipy._best_of(
                        lambda: [b.mean() for b in blocks], 1
                    )
                    loop_s, loop_cpu = min(loop_s, s), min(loop_cpu, c)
                window = json.loads(
                    subprocess.run(
                        [args.example, large_path, sets_path, str(size), "100", "100"],
                        check=True,
                        capture_output=True,
                        text=True,
                    ).stdout
                )
                if rust is None:
                    rust = window
                else:
                    for key in ("large_best_s", "sets_best_s", "sets_best_cpu_s"):
                        rust[key] = min(rust[key], window[key])
            row = {
                "name": "side_by_side_round",
                "round": k,
                "scipy_large_s": big_s,
                "rust_large_s": rust["large_best_s"],
                "ratio_large": big_s / rust["large_best_s"],
                "scipy_loop_s": loop_s,
                "scipy_loop_cpu_s": loop_cpu,
                "rust_sets_s": rust["sets_best_s"],
                "rust_sets_cpu_s": rust["sets_best_cpu_s"],
                "ratio_sets_cpu": loop_cpu / rust["sets_best_cpu_s"],
                "ratio_sets_wall": loop_s / rust["sets_best_s"],
                "max_abs_diff_large": _max_diff(
                    rust["large_mean"], means_scipy._canonical_wxyz(big_mean)
                ),
                "max_abs_diff_first_set": _max_diff(
                    rust["first_set_mean"], means_scipy._canonical_wxyz(loop_means[0])
                ),
            }
            rows.append(row)
            print(json.dumps(row), flush=True)

    def spread(key):
        values = [r[key] for r in rows]
        return {"median": statistics.median(values), "min": min(values), "max": max(values)}

    summary = {
        "name": "side_by_side",
        "rounds": len(rows),
        "n": n,
        "sets": sets,
        "size": size,
        "ratio_large": spread("ratio_large"),
        "ratio_sets_cpu": spread("ratio_sets_cpu"),
        "ratio_sets_wall": spread("ratio_sets_wall"),
        "median_s": {
            key: statistics.median(r[key] for r in rows)
            for key in ("scipy_large_s", "rust_large_s", "scipy_loop_cpu_s", "rust_sets_cpu_s")
        },
        "max_abs_diff_large": max(r["max_abs_diff_large"] for r in rows),
        "max_abs_diff_first_set": max(r["max_abs_diff_first_set"] for r in rows),
    }
    print(json.dumps(summary), flush=True)
    if args.out:
        with open(args.out, "a") as f:
            for r in rows + [summary]:
                f.write(json.dumps(r) + "\n")


if __name__ == "__main__":
    main()
