#!/usr/bin/env python3
"""Writes tests/data/relative_poses.json: glue-factory's two-view pose errors and AUC, OpenCV's
recoverPose, and exact (mpmath) values, for the tests of src/geometry/relative_pose/.

    python3 -m venv /work/venv-relpose
    /work/venv-relpose/bin/pip install numpy opencv-python-headless mpmath
    /work/venv-relpose/bin/python scripts/gen_relative_pose_reference.py > tests/data/relative_poses.json

The committed file was written with Python 3.11.7, numpy 2.4.6, opencv-python-headless 5.1.0.95
(cv2 5.1.0) and mpmath 1.4.1. Everything is seeded: the file is reproducible.

What is transcribed from glue-factory (github.com/cvg/glue-factory, read from the code corpus,
not installed; it needs torch and kornia), line for line in numpy:

- `gluefactory/geometry/epipolar.py`, `relative_pose_error(T_0to1, R, t, ignore_gt_t_thr=0.0)`
  (commit 12640afd): t_err = rad2deg(arccos(clip(t·t_gt / (‖t‖‖t_gt‖), −1, 1))), folded to
  min(t_err, 180 − t_err) ("handle E ambiguity"), 0 when ‖t_gt‖ < ignore_gt_t_thr; R_err =
  rad2deg(|arccos(clip((tr(Rᵀ R_gt) − 1)/2, −1, 1))|). As `gf_relative_pose_error` below; the
  service's `"translation_sign": "signed"` is the same without the fold, and radians the same
  without rad2deg (and with π for 180).
- `gluefactory/eval/utils.py`, `eval_relative_pose_robust`: rel_pose_error = max(r_error, t_error),
  +inf when the estimator failed. The service's `combine` picks r or t instead of the maximum.
- `gluefactory/utils/tools.py`, `cal_error_auc(errors, thresholds)` (commit 002d090): errors sorted
  with 0 prepended, recall k/N, for each threshold searchsorted (left: errors equal to the
  threshold excluded), trapezoid up to the threshold, divided by it. glue-factory rounds each AUC
  to 4 decimals (np.round(·, 4)) and calls np.trapz; the service's contract is unrounded, so
  `gf_cal_error_auc` leaves the rounding out, and np.trapz (removed in numpy 2.4) is
  np.trapezoid, the same function under its new name.
- `gluefactory/utils/tools.py`, `RecallMetric.compute_`: accuracy = mean(errors < th).
- `gluefactory/eval/utils.py`, `eval_poses`: mAA = np.mean(aucs); medians np.median of each error
  (glue-factory rounds them to 3 decimals; not here). mean_accuracy = np.mean(accuracies).
- `gluefactory/robust_estimators/relative_pose/opencv.py`: the pose of an essential matrix is
  cv2.recoverPose(E, pts0, pts1, eye(3), 1e9) (distance threshold 1e9, as glue-factory calls it);
  it succeeded when the number of points passing the cheirality check is > 0.

Sections of the file:

- "pairs": 120 random pairs (reference rotation uniform, translation Gaussian with log-uniform
  length; estimate perturbed by 0.5°–90° in rotation and translation direction, some translations
  flipped, eight reference translations shorter than 1e-2, two zero estimated translations), as
  quaternions [w, x, y, z] and translations; "evaluations": option sets (folded / signed, degrees
  / radians, ignore threshold, combine, custom thresholds, listed failures) with glue-factory's
  per-pair errors, AUC, accuracy, mAA, mean accuracy, medians; and once per pair the exact
  errors in radians ("exact": mpmath, 40 digits, of the float inputs as given: Φ6, the folded
  and the signed translation angle), so that a test can tell glue-factory's arccos rounding
  from its own.
- "summaries": error lists given directly (ties, errors exactly at a threshold, +inf, even and
  odd counts, one element, 1000 random) with `gf_cal_error_auc`, accuracy and np.median.
- "tiny": pairs 1e-9 rad apart (and 1e-9 rad from antiparallel translations), inputs as IEEE bit
  patterns (hex) so that no decimal parsing can move them; quaternions chosen as fixed points of
  the service's normalisation (UnitQuat::from_wxyz, emulated here operation by operation) so the
  Rust code sees exactly these bits; exact values by mpmath; glue-factory's values (0: arccos of a
  rounded 1).
- "essential": synthetic two-view scenes (OpenCV's convention X₁ = R X₀ + t, E = [t]× R,
  x₁ᵀ E x₀ = 0), exact and noisy essential matrices, with cv2.recoverPose's (n, R, t),
  glue-factory's errors of those against the true pose, and their exact errors (mpmath; of
  the quaternion of recoverPose's R, in degrees): glue-factory's arccos turns the exact
  scenes' zero errors into 0 or ~1e-6°.

Angles of the errors are in degrees unless an evaluation says "degrees": false.
"""

import json
import sys

import cv2
import mpmath
import numpy as np

SEED = 2020_0619  # SuperGlue's arXiv date, fixed: the same file on every run
mpmath.mp.dps = 40


# ---------------------------------------------------------------------------------------------
# glue-factory, transcribed


def gf_relative_pose_error(R_gt, t_gt, R, t, ignore_gt_t_thr=0.0, fold=True, degrees=True):
    """gluefactory/geometry/epipolar.py relative_pose_error, T_0to1 = (R_gt, t_gt).

    fold=False leaves out the np.minimum line; degrees=False leaves out rad2deg (180 → π)."""
    to_unit = np.rad2deg if degrees else (lambda x: x)
    half_turn = 180 if degrees else np.pi
    # angle error between 2 vectors
    n = np.linalg.norm(t) * np.linalg.norm(t_gt)
    t_err = to_unit(np.arccos(np.clip(np.dot(t, t_gt) / n, -1.0, 1.0)))
    if fold:
        t_err = np.minimum(t_err, half_turn - t_err)  # handle E ambiguity
    if np.linalg.norm(t_gt) < ignore_gt_t_thr:  # pure rotation is challenging
        t_err = 0
    # angle error between 2 rotation matrices
    cos = (np.trace(np.dot(R.T, R_gt)) - 1) / 2
    cos = np.clip(cos, -1.0, 1.0)  # handle numercial errors
    R_err = to_unit(np.abs(np.arccos(cos)))
    return float(t_err), float(R_err)


def gf_cal_error_auc(errors, thresholds):
    """gluefactory/utils/tools.py cal_error_auc, without the np.round(·, 4) of each AUC."""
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
        aucs.append(float(np.trapezoid(r, x=e) / t))  # glue-factory: np.round(np.trapz(...), 4)
    return aucs


def gf_recall(errors, th):
    """gluefactory/utils/tools.py RecallMetric.compute_."""
    s = (np.array(errors) < th).sum()
    return float(s / len(errors))


def summary_of(rotation_error, translation_error, error, thresholds):
    aucs = gf_cal_error_auc(np.array(error), thresholds)
    accuracy = [gf_recall(error, th) for th in thresholds]
    return {
        "thresholds": list(thresholds),
        "auc": aucs,
        "accuracy": accuracy,
        "mAA": float(np.mean(aucs)),
        "mean_accuracy": float(np.mean(accuracy)),
        "median": {
            "rotation_error": json_number(np.median(rotation_error)),
            "translation_error": json_number(np.median(translation_error)),
            "error": json_number(np.median(error)),
        },
    }


# ---------------------------------------------------------------------------------------------
# helpers


def json_number(x):
    """A float, or None for +inf (the contract's null)."""
    x = float(x)
    if np.isinf(x):
        assert x > 0
        return None
    assert np.isfinite(x)
    return x


def numbers(a):
    return [json_number(x) for x in a]


def bits(x):
    return "0x%016x" % int(np.float64(x).view(np.uint64))


def quat_mul(a, b):
    w1, x1, y1, z1 = a
    w2, x2, y2, z2 = b
    return np.array(
        [
            w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
            w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
            w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
            w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2,
        ]
    )


def quat_of_rotvec(v):
    angle = np.linalg.norm(v)
    if angle == 0:
        return np.array([1.0, 0.0, 0.0, 0.0])
    return np.r_[np.cos(angle / 2), np.sin(angle / 2) * v / angle]


def matrix_of_quat(q):
    w, x, y, z = q / np.linalg.norm(q)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def quat_of_matrix(m):
    """Shepperd's method (any proper rotation matrix), w ≥ 0."""
    t = np.trace(m)
    cands = [t, m[0, 0], m[1, 1], m[2, 2]]
    k = int(np.argmax(cands))
    if k == 0:
        s = np.sqrt(1 + t) * 2
        q = [0.25 * s, (m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s]
    elif k == 1:
        s = np.sqrt(1 + m[0, 0] - m[1, 1] - m[2, 2]) * 2
        q = [(m[2, 1] - m[1, 2]) / s, 0.25 * s, (m[0, 1] + m[1, 0]) / s, (m[0, 2] + m[2, 0]) / s]
    elif k == 2:
        s = np.sqrt(1 + m[1, 1] - m[0, 0] - m[2, 2]) * 2
        q = [(m[0, 2] - m[2, 0]) / s, (m[0, 1] + m[1, 0]) / s, 0.25 * s, (m[1, 2] + m[2, 1]) / s]
    else:
        s = np.sqrt(1 + m[2, 2] - m[0, 0] - m[1, 1]) * 2
        q = [(m[1, 0] - m[0, 1]) / s, (m[0, 2] + m[2, 0]) / s, (m[1, 2] + m[2, 1]) / s, 0.25 * s]
    q = np.array(q)
    q = q / np.linalg.norm(q)
    return q if q[0] >= 0 else -q


def random_unit(rng, n):
    v = rng.standard_normal(n)
    return v / np.linalg.norm(v)


def rotate(q, v):
    return matrix_of_quat(q) @ v


def perturb_direction(rng, v, angle):
    """v turned by `angle` about a random axis perpendicular to it."""
    axis = np.cross(v, random_unit(rng, 3))
    axis /= np.linalg.norm(axis)
    return rotate(quat_of_rotvec(axis * angle), v)


# exact values (mpmath) of the float inputs as given


def mp_vec(v):
    return [mpmath.mpf(float(x)) for x in v]


def mp_norm(v):
    return mpmath.sqrt(sum(x * x for x in v))


def exact_geodesic(q1, q2):
    """Φ6 of the rotations of two (not necessarily unit) quaternions: 4 atan2(‖q̂₁ − σq̂₂‖,
    ‖q̂₁ + σq̂₂‖), σ the sign of q₁·q₂, in 40 digits."""
    a, b = mp_vec(q1), mp_vec(q2)
    na, nb = mp_norm(a), mp_norm(b)
    a = [x / na for x in a]
    b = [x / nb for x in b]
    sigma = 1 if sum(x * y for x, y in zip(a, b)) >= 0 else -1
    d = mp_norm([x - sigma * y for x, y in zip(a, b)])
    s = mp_norm([x + sigma * y for x, y in zip(a, b)])
    return 4 * mpmath.atan2(d, s)


def exact_vector_angle(t, g, fold):
    a, b = mp_vec(t), mp_vec(g)
    c = [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
    d = sum(x * y for x, y in zip(a, b))
    return mpmath.atan2(mp_norm(c), abs(d) if fold else d)


# ---------------------------------------------------------------------------------------------
# pairs and evaluations


def make_pairs(rng, n=120):
    q_ref, t_ref, q_est, t_est = [], [], [], []
    for i in range(n):
        qg = random_unit(rng, 4)
        qg = qg if qg[0] >= 0 else -qg
        tg = random_unit(rng, 3) * 10 ** rng.uniform(-1, 1)
        if i % 16 == 7:  # eight short reference translations, for the ignore threshold
            tg = random_unit(rng, 3) * 10 ** rng.uniform(-4, -2.2)
        rot_angle = np.deg2rad(10 ** rng.uniform(np.log10(0.5), np.log10(90)))
        q = quat_mul(qg, quat_of_rotvec(random_unit(rng, 3) * rot_angle))
        q = q / np.linalg.norm(q)
        if i % 3 == 0:
            q = -q  # either sign of a quaternion is the same rotation
        t_angle = np.deg2rad(10 ** rng.uniform(np.log10(0.5), np.log10(90)))
        t = perturb_direction(rng, tg, t_angle) * 10 ** rng.uniform(-1, 1)
        if i % 4 == 1:
            t = -t  # the sign an essential matrix cannot fix
        if i in (5, 99):
            t = np.zeros(3)  # zero-length estimate: a failure
        q_ref.append(qg)
        t_ref.append(tg)
        q_est.append(q)
        t_est.append(t)
    return [np.array(x) for x in (q_est, t_est, q_ref, t_ref)]


EVALUATIONS = [
    {"label": "default: folded, degrees, 5/10/20", "failed": []},
    {"label": "listed failures (one listed twice)", "failed": [3, 17, 42, 42, 119]},
    {"label": "signed translation angle", "translation_sign": "signed", "failed": [3]},
    {"label": "ignore short reference translations", "ignore_reference_translation_below": 1e-2},
    {"label": "combine rotation", "combine": "rotation", "failed": [0]},
    {"label": "combine translation", "combine": "translation"},
    {"label": "thresholds 1..10 (image-matching-benchmark's mAA)", "thresholds": list(range(1, 11))},
    {"label": "custom thresholds", "thresholds": [0.5, 2.5, 7.25, 45.0, 170.0]},
    {
        "label": "radians",
        "degrees": False,
        "thresholds": [float(np.deg2rad(5)), float(np.deg2rad(10)), float(np.deg2rad(20))],
        "failed": [8],
    },
    {
        "label": "radians, signed, ignore, thresholds 0.1 0.3",
        "degrees": False,
        "translation_sign": "signed",
        "ignore_reference_translation_below": 1e-2,
        "thresholds": [0.1, 0.3],
    },
]


def evaluate(pairs, ev):
    q_est, t_est, q_ref, t_ref = pairs
    fold = ev.get("translation_sign", "folded") == "folded"
    degrees = ev.get("degrees", True)
    ignore = ev.get("ignore_reference_translation_below", 0.0)
    combine = ev.get("combine", "max")
    thresholds = ev.get("thresholds", [5, 10, 20])
    failed = set(ev.get("failed", []))
    scale = float(np.rad2deg(1.0)) if degrees else 1.0
    rot, tra, err = [], [], []
    for i in range(len(q_est)):
        R, R_gt = matrix_of_quat(q_est[i]), matrix_of_quat(q_ref[i])
        zero = not np.any(t_est[i])
        if zero:
            t_err = np.inf  # the contract: no direction, a failure
            with np.errstate(invalid="ignore", divide="ignore"):
                _, r_err = gf_relative_pose_error(R_gt, t_ref[i], R, t_est[i], ignore, fold, degrees)
        else:
            t_err, r_err = gf_relative_pose_error(R_gt, t_ref[i], R, t_est[i], ignore, fold, degrees)
        e = {"max": max(r_err, t_err), "rotation": r_err, "translation": t_err}[combine]
        if zero or i in failed:
            e = np.inf  # eval_relative_pose_robust: a failed estimate has error inf
        rot.append(r_err)
        tra.append(t_err)
        err.append(e)
    out = dict(ev)
    out.setdefault("failed", [])
    out["expected"] = {
        "rotation_error": numbers(rot),
        "translation_error": numbers(tra),
        "error": numbers(err),
        "failed": int(np.sum(np.isinf(err))),
        "summary": summary_of(rot, tra, err, thresholds),
    }
    return out


# ---------------------------------------------------------------------------------------------
# summaries of given errors


def make_summaries(rng):
    cases = [
        ("errors exactly at the thresholds", [5.0, 10.0, 20.0, 5.0, 1.0, 19.999999999999996], [5, 10, 20]),
        ("ties and zeros", [0.0, 0.0, 3.0, 3.0, 3.0, 7.5, 7.5, 30.0], [5, 10, 20]),
        ("failures (+inf) counted, median +inf", [1.0, np.inf, np.inf, np.inf, 2.0], [5, 10, 20]),
        ("median between a finite error and +inf", [1.0, 4.0, np.inf, np.inf], [5, 10, 20]),
        ("all failed", [np.inf, np.inf, np.inf], [5, 10, 20]),
        ("one error", [2.5], [5, 10, 20]),
        ("all above every threshold", [25.0, 40.0, 90.0, 179.0], [5, 10, 20]),
        ("thresholds not sorted, one repeated", [0.3, 1.7, 2.2, 8.0, 12.0], [10, 1, 2.2, 10]),
        ("tiny thresholds", [1e-9, 2e-9, 1e-3], [1.5e-9, 1e-6]),
    ]
    random_errors = np.abs(rng.standard_normal(1000)) * 8
    random_errors[rng.choice(1000, 30, replace=False)] = np.inf
    random_errors[::97] = 10.0  # some exactly at a threshold
    cases.append(("1000 random errors with failures", list(random_errors), [5, 10, 20]))
    out = []
    for label, errors, thresholds in cases:
        errors = np.array(errors, dtype=float)
        summary = summary_of(errors, errors, errors, thresholds)
        out.append({"label": label, "errors": numbers(errors), "summary": summary})
    return out


# ---------------------------------------------------------------------------------------------
# tiny angles


def service_normalise(q):
    """UnitQuat::from_wxyz (src/geometry/rotation.rs, unit_direction), operation by operation:
    divide by the largest |component|, then by the root of the sum of squares (summed in order)."""
    q = [np.float64(c) for c in q]
    m = max(abs(c) for c in q)
    scaled = [c / m for c in q]
    s = np.float64(0.0)
    for c in scaled:
        s = s + c * c
    n = np.sqrt(s)
    return [c / n for c in scaled]


def fixed_point(q):
    for _ in range(20):
        p = service_normalise(q)
        if all(np.float64(a).view(np.uint64) == np.float64(b).view(np.uint64) for a, b in zip(p, q)):
            return np.array(p)
        q = p
    return None


def make_tiny(rng):
    cases = []
    while len(cases) < 24:
        k = len(cases)
        angle = 1e-9 * (1 + k % 3)
        qg = fixed_point(random_unit(rng, 4))
        if qg is None:
            continue
        q = quat_mul(qg, quat_of_rotvec(random_unit(rng, 3) * angle))
        q = fixed_point(q / np.linalg.norm(q))
        if q is None:
            continue
        tg = random_unit(rng, 3) * rng.uniform(0.5, 3)
        t = perturb_direction(rng, tg, angle) * rng.uniform(0.5, 3)
        antiparallel = k % 2 == 1
        if antiparallel:
            t = -t
        R, R_gt = matrix_of_quat(q), matrix_of_quat(qg)
        gf_t, gf_r = gf_relative_pose_error(R_gt, tg, R, t, 0.0, True, False)
        cases.append(
            {
                "label": f"tiny {angle:.0e} rad{' antiparallel' if antiparallel else ''}",
                "q": [bits(x) for x in q],
                "q_gt": [bits(x) for x in qg],
                "t": [bits(x) for x in t],
                "t_gt": [bits(x) for x in tg],
                "exact_rotation_error": float(exact_geodesic(q, qg)),
                "exact_translation_error_folded": float(exact_vector_angle(t, tg, True)),
                "exact_translation_error_signed": float(exact_vector_angle(t, tg, False)),
                "glue_factory_rotation_error": gf_r,
                "glue_factory_translation_error": gf_t,
            }
        )
    return cases


# ---------------------------------------------------------------------------------------------
# essential matrices


def skew(v):
    return np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]])


def make_scene(rng, n_points):
    """(R, t, pts0, pts1): X₁ = R X₀ + t, every point in front of both cameras (depth > 0.5)."""
    while True:
        R = matrix_of_quat(random_unit(rng, 4))
        t = random_unit(rng, 3)
        pts0, pts1 = [], []
        for _ in range(50 * n_points):
            X0 = np.r_[rng.uniform(-2, 2, 2), rng.uniform(2, 8)]
            X1 = R @ X0 + t
            if X1[2] > 0.5:
                pts0.append(X0[:2] / X0[2])
                pts1.append(X1[:2] / X1[2])
            if len(pts0) == n_points:
                return R, t, np.array(pts0), np.array(pts1)


def make_essential(rng, count=30):
    scenes = []
    for k in range(count):
        R_gt, t_gt, pts0, pts1 = make_scene(rng, 12 + k % 9)
        E = skew(t_gt) @ R_gt
        kind = ["exact", "noisy points", "noisy matrix"][k % 3]
        if kind == "noisy points":
            pts0 = pts0 + rng.normal(0, 2e-3, pts0.shape)
            pts1 = pts1 + rng.normal(0, 2e-3, pts1.shape)
        if kind == "noisy matrix":
            E = E + rng.normal(0, 3e-2, (3, 3))
        E = E * rng.uniform(0.2, 5) * (1 if k % 2 == 0 else -1)  # any scale and sign
        n, R, t, _mask = cv2.recoverPose(E, pts0, pts1, np.eye(3), 1e9)
        t = t[:, 0]
        assert n > 0
        t_err, r_err = gf_relative_pose_error(R_gt, t_gt, R, t)
        q_gt = quat_of_matrix(R_gt)
        exact_r = exact_geodesic(quat_of_matrix(R), q_gt)
        exact_t = exact_vector_angle(t, t_gt, True)
        scenes.append(
            {
                "label": f"scene {k} ({kind}, {len(pts0)} points)",
                "essential_opencv": E.tolist(),
                "points0": pts0.tolist(),
                "points1": pts1.tolist(),
                "recover_pose": {"points_in_front": int(n), "rotation": R.tolist(), "translation": t.tolist()},
                "reference": {"quaternion": q_gt.tolist(), "translation": t_gt.tolist()},
                "glue_factory": {"rotation_error": r_err, "translation_error": t_err},
                "exact": {
                    "rotation_error": float(np.rad2deg(float(exact_r))),
                    "translation_error": float(np.rad2deg(float(exact_t))),
                },
            }
        )
    errors = [max(s["glue_factory"]["rotation_error"], s["glue_factory"]["translation_error"]) for s in scenes]
    rot = [s["glue_factory"]["rotation_error"] for s in scenes]
    tra = [s["glue_factory"]["translation_error"] for s in scenes]
    return scenes, summary_of(rot, tra, errors, [5, 10, 20])


def exact_of(pairs):
    """Exact errors in radians of every pair: Φ6, folded and signed translation angles (None for
    a zero estimated translation)."""
    q_est, t_est, q_ref, t_ref = pairs
    out = {"rotation_error": [], "translation_error_folded": [], "translation_error_signed": []}
    for i in range(len(q_est)):
        out["rotation_error"].append(float(exact_geodesic(q_est[i], q_ref[i])))
        for fold, key in [(True, "translation_error_folded"), (False, "translation_error_signed")]:
            zero = not np.any(t_est[i])
            out[key].append(None if zero else float(exact_vector_angle(t_est[i], t_ref[i], fold)))
    return out


def gf_arccos_worst(pairs, exact):
    """Largest |glue-factory − exact| (degrees) over the pairs: what its arccos loses."""
    q_est, t_est, q_ref, t_ref = pairs
    worst = {"rotation": 0.0, "translation": 0.0}
    for i in range(len(q_est)):
        if not np.any(t_est[i]):
            continue
        R, R_gt = matrix_of_quat(q_est[i]), matrix_of_quat(q_ref[i])
        t_err, r_err = gf_relative_pose_error(R_gt, t_ref[i], R, t_est[i])
        exact_t = np.rad2deg(exact["translation_error_folded"][i])
        exact_r = np.rad2deg(exact["rotation_error"][i])
        worst["rotation"] = max(worst["rotation"], abs(r_err - exact_r))
        worst["translation"] = max(worst["translation"], abs(t_err - exact_t))
    return {k: float(v) for k, v in worst.items()}


def main():
    rng = np.random.default_rng(SEED)
    pairs = make_pairs(rng)
    evaluations = [evaluate(pairs, ev) for ev in EVALUATIONS]
    exact = exact_of(pairs)
    worst = gf_arccos_worst(pairs, exact)
    q_est, t_est, q_ref, t_ref = pairs
    scenes, essential_summary = make_essential(rng)
    doc = {
        "about": (
            "glue-factory's relative_pose_error, eval_relative_pose_robust and cal_error_auc "
            "(unrounded) transcribed in numpy, cv2.recoverPose, mpmath exact values: "
            "scripts/gen_relative_pose_reference.py. Quaternions [w, x, y, z]; +inf is null."
        ),
        "versions": {
            "python": sys.version.split()[0],
            "numpy": np.__version__,
            "opencv": cv2.__version__,
            "mpmath": mpmath.__version__,
        },
        "glue_factory_arccos_worst_degrees": worst,
        "pairs": {
            "estimate": {"quaternions": q_est.tolist(), "translations": t_est.tolist()},
            "reference": {"quaternions": q_ref.tolist(), "translations": t_ref.tolist()},
            "exact": exact,
        },
        "evaluations": evaluations,
        "summaries": make_summaries(rng),
        "tiny": make_tiny(rng),
        "essential": {"scenes": scenes, "summary": essential_summary},
    }
    json.dump(doc, sys.stdout, separators=(",", ":"))
    sys.stdout.write("\n")
    print(f"glue-factory's arccos against the exact errors, worst (degrees): {worst}", file=sys.stderr)


if __name__ == "__main__":
    main()
