"""numpy/scipy/OpenCV counterparts of the Rust kernels in benches/distances.rs.

Each timing is the best of a few repetitions (time.perf_counter), and beside it the best CPU
time of the thread (time.thread_time, "cpu_seconds"), which the other tenants of a shared
machine barely move: bench/run judges the one-core ratios on it. Loops that are too slow to
run in full (scipy align_vectors, cv2.decomposeEssentialMat) are timed on a subset and scaled
linearly to the full count; the output says so ("scaled_from").

Prints one JSON object per line: {"name", "seconds", "n", ...}. The first line describes the
BLAS that threadpoolctl sees. Everything runs with BLAS limited to one thread, so that the
"1 core" rows compare like with like (numpy's elementwise code is single-threaded anyway).

Run it as bench/run does, with the OpenBLAS overrides of this machine removed:
    env -u OPENBLAS_CORETYPE -u OPENBLAS_L2_SIZE bench/.venv/bin/python bench/kernels.py
"""

import argparse
import json
import os
import sys
import time

import numpy as np
from scipy.spatial.transform import Rotation
from threadpoolctl import threadpool_info, threadpool_limits

try:
    import cv2
except ImportError as e:  # opencv-python-headless did not install: the row is skipped
    cv2 = None
    CV2_ERROR = str(e)

PAIRS = 1_000_000
FIT_POINTS = 1_000_000
FIT_PROBLEMS = 100_000
FIT_PROBLEM_POINTS = 10
ESSENTIALS = 100_000


def emit(**fields):
    print(json.dumps(fields), flush=True)


LAST_CPU = [None]


def best_of(fn, reps):
    """Best wall time (perf_counter) of `reps` calls, and the result of the last one. The best
    CPU time of this thread (thread_time) over the same calls is left in LAST_CPU[0]."""
    best = best_cpu = float("inf")
    result = None
    for _ in range(reps):
        c0 = time.thread_time()
        t0 = time.perf_counter()
        result = fn()
        best = min(best, time.perf_counter() - t0)
        best_cpu = min(best_cpu, time.thread_time() - c0)
    LAST_CPU[0] = best_cpu
    return best, result


def random_quats(rng, n):
    q = rng.standard_normal((n, 4))
    return q / np.linalg.norm(q, axis=1, keepdims=True)


def sign_fixed(q1, q2):
    """q2 flipped where q1·q2 < 0, so that q1 and q2 are on one hemisphere."""
    dot = np.einsum("ij,ij->i", q1, q2)
    return np.where((dot < 0)[:, None], -q2, q2)


def diff_sum_norms(q1, q2):
    """‖q1 − q2‖ and ‖q1 + q2‖ after the sign fix: the accurate building blocks."""
    q2 = sign_fixed(q1, q2)
    d = np.linalg.norm(q1 - q2, axis=1)
    s = np.linalg.norm(q1 + q2, axis=1)
    return d, s


# Accurate vectorised metrics (no arccos of a dot product near 1, no 1 − cos cancellation).
def np_geodesic(q1, q2):
    d, s = diff_sum_norms(q1, q2)
    return 4.0 * np.arctan2(d, s)


def np_quaternion_difference(q1, q2):
    return np.linalg.norm(q1 - sign_fixed(q1, q2), axis=1)


def np_quaternion_angle(q1, q2):
    d, s = diff_sum_norms(q1, q2)
    return 2.0 * np.arctan2(d, s)


def np_quaternion_inner(q1, q2):
    # 1 − |q1·q2| = ‖q1 − q2‖² / 2 for unit quaternions on one hemisphere.
    d = np.linalg.norm(q1 - sign_fixed(q1, q2), axis=1)
    return 0.5 * d * d


def np_frobenius(q1, q2):
    # 2√2 sin h with h = 2 atan2(d, s): sin h = d s / 2 since d² + s² = 4.
    d, s = diff_sum_norms(q1, q2)
    return np.sqrt(2.0) * d * s


def euler_distance(e1, e2):
    d = np.abs(e1 - e2)
    d = np.minimum(d, 2.0 * np.pi - d)
    return np.sqrt(np.einsum("ij,ij->i", d, d))


def np_euler(q1, q2, seq="ZYX"):
    # scipy is scalar-last; the data are uniform on S³, so the order does not matter here.
    e1 = Rotation.from_quat(q1).as_euler(seq)
    e2 = Rotation.from_quat(q2).as_euler(seq)
    return euler_distance(e1, e2)


def np_all(q1, q2, seq="ZYX"):
    d, s = diff_sum_norms(q1, q2)
    h = np.arctan2(d, s)
    return {
        "quaternion_difference": d,
        "quaternion_angle": 2.0 * h,
        "quaternion_inner": 0.5 * d * d,
        "frobenius": np.sqrt(2.0) * d * s,
        "geodesic": 4.0 * h,
        "euler": np_euler(q1, q2, seq),
    }


def scipy_geodesic(q1, q2):
    return (Rotation.from_quat(q1).inv() * Rotation.from_quat(q2)).magnitude()


def random_rotations(rng, n):
    return Rotation.from_quat(random_quats(rng, n)).as_matrix()


def rigid_problems(rng, problems, points):
    """Source points, and targets under a random rigid motion plus noise of 0.01."""
    r = random_rotations(rng, problems)
    t = rng.uniform(-5, 5, (problems, 1, 3))
    src = rng.uniform(-1, 1, (problems, points, 3))
    tgt = np.einsum("nij,nkj->nki", r, src) + t + rng.uniform(-0.01, 0.01, src.shape)
    return src, tgt


def weighted_kabsch(src, tgt, w):
    """Weighted Kabsch/Umeyama of one large problem: R, t, rmsd (as fit_points returns)."""
    wsum = w.sum()
    cs = w @ src / wsum
    ct = w @ tgt / wsum
    sc = src - cs
    tc = tgt - ct
    k = (tc * w[:, None]).T @ sc  # K = Σ w m̄ m̄′ᵀ (Kanatani eq 3)
    u, _, vt = np.linalg.svd(k)
    d = np.sign(np.linalg.det(u @ vt))
    r = u @ np.diag([1.0, 1.0, d]) @ vt
    t = ct - r @ cs
    res = tgt - (src @ r.T + t)
    rmsd = np.sqrt(np.einsum("ij,ij->i", res, res) @ w / wsum)
    return r, t, rmsd


def batched_kabsch(src, tgt):
    """Unweighted Kabsch of a stack of small problems: einsum + stacked SVD + det correction."""
    cs = src.mean(axis=1, keepdims=True)
    ct = tgt.mean(axis=1, keepdims=True)
    sc = src - cs
    tc = tgt - ct
    k = np.einsum("nki,nkj->nij", tc, sc)
    u, _, vt = np.linalg.svd(k)
    d = np.sign(np.linalg.det(u @ vt))
    u[:, :, 2] *= d[:, None]
    r = u @ vt
    t = ct[:, 0, :] - np.einsum("nij,nj->ni", r, cs[:, 0, :])
    res = tgt - (np.einsum("nij,nkj->nki", r, src) + t[:, None, :])
    rmsd = np.sqrt(np.einsum("nki,nki->n", res, res) / src.shape[1])
    return r, t, rmsd


def align_vectors_loop(src, tgt):
    out = []
    for s, t in zip(src, tgt):
        cs = s.mean(axis=0)
        ct = t.mean(axis=0)
        rot, rssd = Rotation.align_vectors(t - ct, s - cs)
        out.append((rot, ct - rot.apply(cs), rssd))
    return out


def skew(h):
    z = np.zeros(h.shape[0])
    return np.stack(
        [
            np.stack([z, -h[:, 2], h[:, 1]], axis=1),
            np.stack([h[:, 2], z, -h[:, 0]], axis=1),
            np.stack([-h[:, 1], h[:, 0], z], axis=1),
        ],
        axis=1,
    )


def essentials(rng, n):
    r = random_rotations(rng, n)
    h = rng.uniform(-1, 1, (n, 3))
    return np.einsum("nij,njk->nik", skew(h), r)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--reps", type=int, default=3, help="best of this many (default 3)")
    ap.add_argument("--align-subset", type=int, default=10_000)
    ap.add_argument("--cv2-subset", type=int, default=10_000)
    args = ap.parse_args()
    reps = args.reps

    emit(
        name="environment",
        seconds=None,
        numpy=np.__version__,
        scipy=__import__("scipy").__version__,
        cv2=(cv2.__version__ if cv2 else None),
        openblas_env={k: os.environ.get(k) for k in ("OPENBLAS_CORETYPE", "OPENBLAS_L2_SIZE")},
        threadpools=threadpool_info(),
    )

    rng = np.random.default_rng(20090101)
    q1 = random_quats(rng, PAIRS)
    q2 = random_quats(rng, PAIRS)

    with threadpool_limits(limits=1):
        # Accuracy check of the accurate formula against scipy (both in radians).
        geo_np = np_geodesic(q1, q2)
        geo_sp = scipy_geodesic(q1, q2)
        emit(
            name="check_geodesic_numpy_vs_scipy",
            seconds=None,
            max_abs_diff=float(np.max(np.abs(geo_np - geo_sp))),
        )

        for name, fn in [
            ("scipy_geodesic_1e6", scipy_geodesic),
            ("numpy_geodesic_1e6", np_geodesic),
            ("numpy_quaternion_difference_1e6", np_quaternion_difference),
            ("numpy_quaternion_angle_1e6", np_quaternion_angle),
            ("numpy_quaternion_inner_1e6", np_quaternion_inner),
            ("numpy_frobenius_1e6", np_frobenius),
            ("scipy_euler_1e6", np_euler),
            ("numpy_all_1e6", np_all),
        ]:
            seconds, _ = best_of(lambda: fn(q1, q2), reps)
            emit(name=name, seconds=seconds, cpu_seconds=LAST_CPU[0], n=PAIRS)
        del q1, q2, geo_np, geo_sp

        src, tgt = rigid_problems(rng, 1, FIT_POINTS)
        src, tgt = src[0], tgt[0]
        w = rng.uniform(0.5, 2.0, FIT_POINTS)
        seconds, _ = best_of(lambda: weighted_kabsch(src, tgt, w), reps)
        emit(name="numpy_fit_points_1e6", seconds=seconds, cpu_seconds=LAST_CPU[0], n=FIT_POINTS)
        del src, tgt, w

        src, tgt = rigid_problems(rng, FIT_PROBLEMS, FIT_PROBLEM_POINTS)
        seconds, (r, _, _) = best_of(lambda: batched_kabsch(src, tgt), reps)
        emit(name="numpy_fit_batch_1e5x10", seconds=seconds, cpu_seconds=LAST_CPU[0], n=FIT_PROBLEMS)

        m = min(args.align_subset, FIT_PROBLEMS)
        seconds, fits = best_of(lambda: align_vectors_loop(src[:m], tgt[:m]), 1)
        agree = max(float(np.max(np.abs(f[0].as_matrix() - r[i]))) for i, f in enumerate(fits[:100]))
        emit(
            name="scipy_align_vectors_1e5x10",
            seconds=seconds * FIT_PROBLEMS / m,
            cpu_seconds=LAST_CPU[0] * FIT_PROBLEMS / m,
            n=FIT_PROBLEMS,
            scaled_from=m,
            subset_seconds=seconds,
            max_abs_diff_vs_numpy=agree,
        )
        del src, tgt, fits

        if cv2 is None:
            emit(name="cv2_essential_1e5", seconds=None, skipped=f"opencv not importable: {CV2_ERROR}")
        else:
            g = essentials(rng, ESSENTIALS)
            m = min(args.cv2_subset, ESSENTIALS)
            sub = [np.ascontiguousarray(x) for x in g[:m]]
            seconds, _ = best_of(lambda: [cv2.decomposeEssentialMat(x) for x in sub], reps)
            emit(
                name="cv2_essential_1e5",
                seconds=seconds * ESSENTIALS / m,
                cpu_seconds=LAST_CPU[0] * ESSENTIALS / m,
                n=ESSENTIALS,
                scaled_from=m,
                subset_seconds=seconds,
            )


if __name__ == "__main__":
    sys.exit(main())
