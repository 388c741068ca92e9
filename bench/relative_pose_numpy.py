"""glue-factory's two-view pose evaluation in numpy, the baseline of /v1/relative-poses/evaluate.

glue-factory (github.com/cvg/glue-factory) scores relative poses with
`gluefactory/geometry/epipolar.py` `relative_pose_error` (per pair: arccos of the clipped
normalised t·t_gt, folded to min(e, 180 − e); arccos of the clipped (tr(RᵀR_gt) − 1)/2; degrees),
`gluefactory/eval/utils.py` (error = max of the two) and `gluefactory/utils/tools.py`
`cal_error_auc` (sort, prepend 0, per threshold searchsorted + trapezoid). The same
transcription, with the fixture values it produces, is in scripts/gen_relative_pose_reference.py;
this file holds only what is timed (numpy alone, so the bench venv needs nothing more). Two
workloads on the same arrays (N estimated and reference rotation matrices (N, 3, 3) and
translations (N, 3), as NPY parts would carry them):

- `time_vectorized(n=1_000_000)`: glue-factory's formulas on whole arrays (einsum for the traces
  and the dot products, one arccos per column) and `cal_error_auc` of the maxima at 5/10/20°:
  the fastest numpy form of glue-factory's code, the fair baseline;
- `time_loop(n=100_000)`: `relative_pose_error` called once per pair in a Python loop, as
  glue-factory's evaluation calls it, then `cal_error_auc`: what glue-factory itself costs
  (scale to 1e6 pairs linearly; a loop of 1e6 takes tens of seconds).

Each returns `{"name", "seconds", "cpu_seconds", "n", "reps", "numpy", "auc"}`: the best wall
time (time.perf_counter) and the best CPU time of this thread (time.thread_time) over `reps`
calls, the arrays built outside the timed region, and the AUCs of the last call (unrounded:
glue-factory rounds them to 4 decimals) to check the service's answer against.

Run directly, it prints one JSON object per line:
    bench/.venv/bin/python bench/relative_pose_numpy.py [--n 1000000] [--loop-n 100000] [--reps 3]
"""

import argparse
import json
import time

import numpy as np

SEED = 20200619  # fixed: the same pairs on every run
THRESHOLDS = (5, 10, 20)


def make_arrays(n, seed=SEED):
    """N random pairs: uniform reference rotations, estimates turned by ~8° (σ 0.04 per quaternion component), Gaussian
    translations with perturbed directions; as matrices and translations."""
    rng = np.random.default_rng(seed)

    def rotations(q):
        q = q / np.linalg.norm(q, axis=1, keepdims=True)
        w, x, y, z = q.T
        return np.stack(
            [
                np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
                np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
                np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1),
            ],
            1,
        )

    q_gt = rng.standard_normal((n, 4))
    small = np.c_[np.ones(n), rng.normal(0, 0.04, (n, 3))]
    R_gt = rotations(q_gt)
    R = np.einsum("nij,njk->nik", R_gt, rotations(small))
    t_gt = rng.standard_normal((n, 3))
    t = t_gt + rng.normal(0, 0.15, (n, 3))
    return R, t, R_gt, t_gt


def cal_error_auc(errors, thresholds):
    """gluefactory/utils/tools.py cal_error_auc, without its np.round(·, 4)."""
    sort_idx = np.argsort(errors)
    errors = np.array(errors.copy())[sort_idx]
    recall = (np.arange(len(errors)) + 1) / len(errors)
    errors = np.r_[0.0, errors]
    recall = np.r_[0.0, recall]
    aucs = []
    for t in thresholds:
        last_index = np.searchsorted(errors, t)
        r = np.r_[recall[:last_index], recall[last_index - 1]]
        e = np.r_[errors[:last_index], t]
        aucs.append(float(np.trapezoid(r, x=e) / t))
    return aucs


def relative_pose_error(R_gt, t_gt, R, t, ignore_gt_t_thr=0.0):
    """gluefactory/geometry/epipolar.py relative_pose_error, one pair (T_0to1 = (R_gt, t_gt))."""
    n = np.linalg.norm(t) * np.linalg.norm(t_gt)
    t_err = np.rad2deg(np.arccos(np.clip(np.dot(t, t_gt) / n, -1.0, 1.0)))
    t_err = np.minimum(t_err, 180 - t_err)
    if np.linalg.norm(t_gt) < ignore_gt_t_thr:
        t_err = 0
    cos = (np.trace(np.dot(R.T, R_gt)) - 1) / 2
    cos = np.clip(cos, -1.0, 1.0)
    R_err = np.rad2deg(np.abs(np.arccos(cos)))
    return t_err, R_err


def errors_vectorized(R, t, R_gt, t_gt):
    """relative_pose_error on whole arrays: the same operations, one numpy call per step."""
    n = np.linalg.norm(t, axis=1) * np.linalg.norm(t_gt, axis=1)
    t_err = np.rad2deg(np.arccos(np.clip(np.einsum("ni,ni->n", t, t_gt) / n, -1.0, 1.0)))
    t_err = np.minimum(t_err, 180 - t_err)
    cos = (np.einsum("nij,nij->n", R, R_gt) - 1) / 2  # tr(RᵀR_gt) = Σᵢⱼ Rᵢⱼ R_gtᵢⱼ
    R_err = np.rad2deg(np.abs(np.arccos(np.clip(cos, -1.0, 1.0))))
    return t_err, R_err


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


def time_vectorized(n=1_000_000, reps=3):
    R, t, R_gt, t_gt = make_arrays(n)

    def run():
        t_err, R_err = errors_vectorized(R, t, R_gt, t_gt)
        return cal_error_auc(np.maximum(R_err, t_err), THRESHOLDS)

    seconds, cpu, auc = _best_of(run, reps)
    return {"name": "glue-factory vectorized", "seconds": seconds, "cpu_seconds": cpu, "n": n,
            "reps": reps, "numpy": np.__version__, "auc": auc}


def time_loop(n=100_000, reps=1):
    R, t, R_gt, t_gt = make_arrays(n)

    def run():
        errors = []
        for i in range(n):
            t_err, R_err = relative_pose_error(R_gt[i], t_gt[i], R[i], t[i])
            errors.append(max(R_err, t_err))
        return cal_error_auc(np.array(errors), THRESHOLDS)

    seconds, cpu, auc = _best_of(run, reps)
    return {"name": "glue-factory per-pair loop", "seconds": seconds, "cpu_seconds": cpu, "n": n,
            "reps": reps, "numpy": np.__version__, "auc": auc}


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--n", type=int, default=1_000_000)
    parser.add_argument("--loop-n", type=int, default=100_000)
    parser.add_argument("--reps", type=int, default=3)
    args = parser.parse_args()
    print(json.dumps(time_vectorized(args.n, args.reps)), flush=True)
    print(json.dumps(time_loop(args.loop_n)), flush=True)


if __name__ == "__main__":
    main()
