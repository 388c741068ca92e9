"""scipy counterparts of the service's rotation means (geometry::mean, chordal method).

scipy's `Rotation.mean` is the chordal L2 mean: the dominant eigenvector of Σ wᵢ qᵢqᵢᵀ
(Markley et al. 2007; Hartley et al. 2013, §5.3). Two workloads, as functions that bench/run
(or any caller) imports and times beside the service:

- `time_mean_large(n=100_000)`: one `Rotation.mean` over n random rotations (the Rotation is
  built outside the timed region, as a caller holding a Rotation would have it);
- `time_mean_loop(sets=10_000, size=10)`: a Python loop of `Rotation.mean` over `sets` sets of
  `size` rotations each (the per-call overhead dominates; this is how a user averages many
  small sets with scipy).

Each returns a dict `{"name", "seconds", "cpu_seconds", "n", "sets", "size", "reps",
"scipy"}`: the best wall time (time.perf_counter) and the best CPU time of this thread
(time.thread_time) over `reps` calls, and the result of the last call under "mean" (the
canonical scalar-first quaternion, w ≥ 0) so that a caller can check the service against it.
BLAS is limited to one thread (threadpoolctl, when installed), as in bench/kernels.py.

Run directly, it prints one JSON object per line:
    env -u OPENBLAS_CORETYPE -u OPENBLAS_L2_SIZE bench/.venv/bin/python bench/means_scipy.py
"""

import argparse
import contextlib
import json
import time

import numpy as np
import scipy
from scipy.spatial.transform import Rotation

try:
    from threadpoolctl import threadpool_limits
except ImportError:  # the timings are then whatever BLAS threading the machine has
    threadpool_limits = None

SEED = 20130617  # fixed: the same rotations on every run
LARGE_N = 100_000
LOOP_SETS = 10_000
LOOP_SIZE = 10


def _one_thread():
    if threadpool_limits is None:
        return contextlib.nullcontext()
    return threadpool_limits(limits=1)


def _best_of(fn, reps):
    best = best_cpu = float("inf")
    result = None
    for _ in range(reps):
        c0 = time.thread_time()
        t0 = time.perf_counter()
        result = fn()
        best = min(best, time.perf_counter() - t0)
        best_cpu = min(best_cpu, time.thread_time() - c0)
    return best, best_cpu, result


def random_quaternions(n, seed=SEED):
    """n random unit quaternions, scalar last (scipy's order), uniform on SO(3)."""
    q = np.random.default_rng(seed).standard_normal((n, 4))
    return q / np.linalg.norm(q, axis=1, keepdims=True)


def _canonical_wxyz(rotation):
    x, y, z, w = rotation.as_quat()
    q = np.array([w, x, y, z])
    return (-q if q[0] < 0 else q).tolist()


def time_mean_large(n=LARGE_N, reps=5, weights=None):
    """Best time of `Rotation.mean` over n random rotations (optionally weighted)."""
    rotations = Rotation.from_quat(random_quaternions(n))
    with _one_thread():
        seconds, cpu, mean = _best_of(lambda: rotations.mean(weights=weights), reps)
    return {
        "name": "scipy Rotation.mean",
        "seconds": seconds,
        "cpu_seconds": cpu,
        "n": n,
        "sets": 1,
        "size": n,
        "reps": reps,
        "scipy": scipy.__version__,
        "mean": _canonical_wxyz(mean),
    }


def time_mean_loop(sets=LOOP_SETS, size=LOOP_SIZE, reps=3):
    """Best time of a Python loop of `Rotation.mean` over `sets` sets of `size` rotations."""
    q = random_quaternions(sets * size).reshape(sets, size, 4)
    rotations = [Rotation.from_quat(block) for block in q]

    def loop():
        return [r.mean() for r in rotations]

    with _one_thread():
        seconds, cpu, means = _best_of(loop, reps)
    return {
        "name": "scipy Rotation.mean loop",
        "seconds": seconds,
        "cpu_seconds": cpu,
        "n": sets * size,
        "sets": sets,
        "size": size,
        "reps": reps,
        "scipy": scipy.__version__,
        "mean": _canonical_wxyz(means[0]),
    }


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--reps", type=int, default=5)
    parser.add_argument("--n", type=int, default=LARGE_N)
    parser.add_argument("--sets", type=int, default=LOOP_SETS)
    parser.add_argument("--size", type=int, default=LOOP_SIZE)
    args = parser.parse_args()
    for row in (
        time_mean_large(args.n, args.reps),
        time_mean_loop(args.sets, args.size, max(1, args.reps // 2)),
    ):
        print(json.dumps(row), flush=True)


if __name__ == "__main__":
    main()
