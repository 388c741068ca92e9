#!/usr/bin/env python3
"""Writes tests/data/handeye.json: OpenCV's hand-eye calibrations of seeded synthetic rigs.

    python3 -m venv /work/venv-handeye
    /work/venv-handeye/bin/pip install numpy==2.4.6 scipy==1.17.1 opencv-python-headless==4.14.0.94
    /work/venv-handeye/bin/python scripts/gen_handeye_reference.py > tests/data/handeye.json

Reference: OpenCV 4.14.0 (opencv-python-headless 4.14.0.94), `cv2.calibrateHandEye` and
`cv2.calibrateRobotWorldHandEye`, with numpy 2.4.6 and scipy 1.17.1. The same script run under
opencv-python-headless 5.1.0.95 writes the same OpenCV results (checked: equal to the last bit
or to 1e-15).

A rig: the true camera_to_gripper X (random rotation, translation N(0, 0.1 m) per axis), the
true target_to_base W (random rotation, translation (0.6, 0, 0.3) + N(0, 0.1 m)), and n poses
gripper_to_base G_i (orientation R0 · exp(N(0, 0.5 rad) per axis), position (0.4, 0, 0.3) +
N(0, 0.2 m)); target_to_camera C_i = X⁻¹ G_i⁻¹ W, so that G_i X C_i = W for every i. Noise:
each pose of both lists is perturbed, rotation R ← exp(ω) R with ω ~ N(0, σ_r) per axis,
translation t ← t + N(0, σ_t) per axis, σ_r uniform in [0.05°, 0.5°] and σ_t uniform in
[0.5 mm, 2 mm] per rig. Rotations are written as unit quaternions [w, x, y, z] (w ≥ 0); OpenCV
was given the matrices scipy builds from those quaternions (the Rust test builds its own from
the same quaternions: they differ by ≈ 1e-16).

Sections:

- "noisy": 30 rigs of 6–12 poses with OpenCV's five hand-eye methods (TSAI, PARK, HORAUD,
  ANDREFF, DANIILIDIS) and both robot-world methods (SHAH, LI; world_to_camera = C_i,
  base_to_gripper = G_i⁻¹, true base_to_world W⁻¹ and gripper_to_camera X⁻¹).
- "park_reflection": a rig of 4 poses with small motions (orientations spread by 1° per
  axis) and 0.5° noise, the first of the seeded draws where det M < 0 for Park's M = Σ b aᵀ: OpenCV's PARK returns a reflection
  (det −1), reproduced as it is; Kanatani's determinant correction returns a rotation.
- "small_motions": a rig whose motions all rotate by less than 17.2° (‖2 q_xyz‖ < 0.3):
  OpenCV's TSAI discards every motion, logs "Not enough informative motions", and returns
  the identity and a zero translation (recorded here).
- "summary": over the 30 noisy rigs, the medians of the rotation error Φ6(R, R_true) (degrees)
  and the translation error ‖t − t_true‖ (mm) of each OpenCV method, of Kanatani's fit (the
  weighted SVD fit of the motions' rotation vectors with the determinant correction, computed
  here with numpy, then the linear least-squares translation) and of a joint refinement:
  rotation and translation together by scipy's `least_squares` (trust region, from the
  Kanatani start), minimising over all motions Σ ‖log((AX)⁻¹ XB)‖²/s_r² + ‖t(AX) − t(XB)‖²/s_t²
  with s_r, s_t the rms rotation and translation residuals of the Kanatani start (what a user
  without ground truth can estimate; weighting by the rig's true σ_r, σ_t instead does worse:
  0.264° and 2.17 mm).
"""

import json
import sys

import cv2
import numpy as np
import scipy
from scipy.optimize import least_squares
from scipy.spatial.transform import Rotation

SEED = 24_871
RIGS = 30

METHODS = {
    "tsai": cv2.CALIB_HAND_EYE_TSAI,
    "park": cv2.CALIB_HAND_EYE_PARK,
    "horaud": cv2.CALIB_HAND_EYE_HORAUD,
    "andreff": cv2.CALIB_HAND_EYE_ANDREFF,
    "daniilidis": cv2.CALIB_HAND_EYE_DANIILIDIS,
}
ROBOT_WORLD = {
    "shah": cv2.CALIB_ROBOT_WORLD_HAND_EYE_SHAH,
    "li": cv2.CALIB_ROBOT_WORLD_HAND_EYE_LI,
}


def wxyz(r):
    x, y, z, w = r.as_quat()
    q = np.array([w, x, y, z])
    return [float(c) for c in (-q if q[0] < 0 else q)]


def matrix(q):
    w, x, y, z = q
    return Rotation.from_quat([x, y, z, w]).as_matrix()


def pose(R, t):
    H = np.eye(4)
    H[:3, :3] = R
    H[:3, 3] = t
    return H


def inverse(H):
    return pose(H[:3, :3].T, -H[:3, :3].T @ H[:3, 3])


def rows(m):
    return [[float(c) for c in row] for row in m]


def vec(v):
    return [float(c) for c in np.ravel(v)]


def random_rotation(rng):
    return Rotation.random(random_state=int(rng.integers(1 << 31)))


def rig(rng, n, sigma_r, sigma_t, spread=0.5, translations=True):
    """Poses as quaternions and translations, and the truth, as described in the docstring."""
    X = pose(random_rotation(rng).as_matrix(), rng.normal(0, 0.1, 3) if translations else 0)
    W = pose(random_rotation(rng).as_matrix(), np.array([0.6, 0, 0.3]) + rng.normal(0, 0.1, 3))
    R0 = random_rotation(rng)
    grippers, targets = [], []
    for _ in range(n):
        R = R0 * Rotation.from_rotvec(rng.normal(0, spread, 3))
        G = pose(R.as_matrix(), np.array([0.4, 0, 0.3]) + rng.normal(0, 0.2, 3))
        C = inverse(X) @ inverse(G) @ W
        for H, out in ((G, grippers), (C, targets)):
            noise = Rotation.from_rotvec(rng.normal(0, sigma_r, 3))
            out.append((wxyz(noise * Rotation.from_matrix(H[:3, :3])),
                        H[:3, 3] + rng.normal(0, sigma_t, 3)))
    return X, W, grippers, targets


def homogeneous(poses):
    return [pose(matrix(q), t) for q, t in poses]


def column(H):
    """The translation of H as the 3×1 array OpenCV 5 requires (OpenCV 4 also takes 1-D)."""
    return H[:3, 3].reshape(3, 1).copy()


def opencv_hand_eye(grippers, targets, method):
    G, C = homogeneous(grippers), homogeneous(targets)
    R, t = cv2.calibrateHandEye([g[:3, :3] for g in G], [column(g) for g in G],
                                [c[:3, :3] for c in C], [column(c) for c in C], method=method)
    return pose(R, np.ravel(t))


def opencv_robot_world(grippers, targets, method):
    B = [inverse(g) for g in homogeneous(grippers)]
    A = homogeneous(targets)
    Rx, tx, Rz, tz = cv2.calibrateRobotWorldHandEye(
        [a[:3, :3] for a in A], [column(a) for a in A],
        [b[:3, :3] for b in B], [column(b) for b in B], method=method)
    return pose(Rx, np.ravel(tx)), pose(Rz, np.ravel(tz))


def motions(grippers, targets):
    """OpenCV's motions over all pairs i < j: A = G_j⁻¹ G_i, B = C_j C_i⁻¹."""
    G, C = homogeneous(grippers), homogeneous(targets)
    return [(inverse(G[j]) @ G[i], C[j] @ inverse(C[i]))
            for i in range(len(G)) for j in range(i + 1, len(G))]


def translation(moves, R):
    lhs = np.vstack([A[:3, :3] - np.eye(3) for A, _ in moves])
    rhs = np.concatenate([R @ B[:3, 3] - A[:3, 3] for A, B in moves])
    return np.linalg.lstsq(lhs, rhs, rcond=None)[0]


def kanatani(moves):
    """The SVD fit of the B rotation vectors onto the A ones, det-corrected [Kanatani94 Thm 1]."""
    K = sum(np.outer(Rotation.from_matrix(A[:3, :3]).as_rotvec(),
                     Rotation.from_matrix(B[:3, :3]).as_rotvec()) for A, B in moves)
    V, _, Ut = np.linalg.svd(K)
    R = V @ np.diag([1, 1, np.linalg.det(V @ Ut)]) @ Ut
    return pose(R, translation(moves, R))


def residuals_of(moves, H):
    """Per motion: the angle of (AX)⁻¹ XB and ‖t(AX) − t(XB)‖."""
    R, t = H[:3, :3], H[:3, 3]
    return ([Rotation.from_matrix((A[:3, :3] @ R).T @ R @ B[:3, :3]).magnitude() for A, B in moves],
            [np.linalg.norm(A[:3, :3] @ t + A[:3, 3] - R @ B[:3, 3] - t) for A, B in moves])


def refine(moves, start):
    R0 = start[:3, :3]
    sigma_r, sigma_t = (np.sqrt(np.mean(np.square(r))) for r in residuals_of(moves, start))

    def residuals(p):
        R = Rotation.from_rotvec(p[:3]).as_matrix() @ R0
        out = []
        for A, B in moves:
            AX_R, XB_R = A[:3, :3] @ R, R @ B[:3, :3]
            out.append(Rotation.from_matrix(AX_R.T @ XB_R).as_rotvec() / sigma_r)
            out.append((A[:3, :3] @ p[3:] + A[:3, 3] - R @ B[:3, 3] - p[3:]) / sigma_t)
        return np.concatenate(out)

    p = least_squares(residuals, np.concatenate([np.zeros(3), start[:3, 3]]),
                      xtol=1e-15, ftol=1e-15, gtol=1e-15).x
    return pose(Rotation.from_rotvec(p[:3]).as_matrix() @ R0, p[3:])


def errors(H, truth):
    angle = Rotation.from_matrix(H[:3, :3].T @ truth[:3, :3]).magnitude()
    return np.degrees(angle), 1e3 * np.linalg.norm(H[:3, 3] - truth[:3, 3])


def solution(H):
    return {"rotation": rows(H[:3, :3]), "translation": vec(H[:3, 3])}


def poses_json(poses):
    return {"quaternions": [q for q, _ in poses], "translations": [vec(t) for _, t in poses]}


def truth_json(X, W):
    return {"camera_to_gripper": solution(X), "target_to_base": solution(W)}


def noisy_rigs(rng):
    cases, errs = [], {name: [] for name in [*METHODS, "kanatani", "refined"]}
    for index in range(RIGS):
        n = 6 + index % 7
        sigma_r = np.radians(rng.uniform(0.05, 0.5))
        sigma_t = 1e-3 * rng.uniform(0.5, 2.0)
        X, W, grippers, targets = rig(rng, n, sigma_r, sigma_t)
        case = {
            "sigma_rotation_deg": float(np.degrees(sigma_r)),
            "sigma_translation_mm": float(1e3 * sigma_t),
            "gripper_to_base": poses_json(grippers),
            "target_to_camera": poses_json(targets),
            "truth": truth_json(X, W),
            "opencv": {},
            "robot_world": {},
        }
        for name, flag in METHODS.items():
            H = opencv_hand_eye(grippers, targets, flag)
            case["opencv"][name] = solution(H)
            errs[name].append(errors(H, X))
        for name, flag in ROBOT_WORLD.items():
            base_to_world, gripper_to_camera = opencv_robot_world(grippers, targets, flag)
            case["robot_world"][name] = {
                "base_to_world": solution(base_to_world),
                "gripper_to_camera": solution(gripper_to_camera),
            }
        moves = motions(grippers, targets)
        start = kanatani(moves)
        errs["kanatani"].append(errors(start, X))
        errs["refined"].append(errors(refine(moves, start), X))
        cases.append(case)
    summary = {
        name: {
            "median_rotation_error_deg": float(np.median([e[0] for e in values])),
            "median_translation_error_mm": float(np.median([e[1] for e in values])),
        }
        for name, values in errs.items()
    }
    return cases, summary


def park_reflection(rng):
    """The first seeded 4-pose rig of small motions where OpenCV's PARK returns a reflection."""
    for _ in range(1_000):
        sigma_r = np.radians(0.5)
        X, W, grippers, targets = rig(rng, 4, sigma_r, 1e-3, spread=np.radians(1.0))
        H = opencv_hand_eye(grippers, targets, cv2.CALIB_HAND_EYE_PARK)
        if np.linalg.det(H[:3, :3]) < 0:
            return {
                "sigma_rotation_deg": 0.5,
                "sigma_translation_mm": 1.0,
                "gripper_to_base": poses_json(grippers),
                "target_to_camera": poses_json(targets),
                "truth": truth_json(X, W),
                "opencv": {"park": solution(H), "park_determinant": float(np.linalg.det(H[:3, :3]))},
            }
    raise RuntimeError("no reflection found")


def small_motions(rng):
    X, W, grippers, targets = rig(rng, 5, np.radians(0.05), 5e-4, spread=np.radians(3))
    angles = [np.degrees(Rotation.from_matrix(A[:3, :3]).magnitude())
              for A, _ in motions(grippers, targets)]
    assert max(angles) < 17.0, angles
    H = opencv_hand_eye(grippers, targets, cv2.CALIB_HAND_EYE_TSAI)
    return {
        "gripper_to_base": poses_json(grippers),
        "target_to_camera": poses_json(targets),
        "truth": truth_json(X, W),
        "largest_motion_deg": float(max(angles)),
        "opencv": {"tsai": solution(H)},
    }


def main():
    rng = np.random.default_rng(SEED)
    cases, summary = noisy_rigs(rng)
    out = {
        "generator": "scripts/gen_handeye_reference.py",
        "reference": f"OpenCV {cv2.__version__} (opencv-python-headless), numpy {np.__version__}, "
                     f"scipy {scipy.__version__}",
        "noisy": cases,
        "park_reflection": park_reflection(rng),
        "small_motions": small_motions(rng),
        "summary": summary,
    }
    json.dump(out, sys.stdout, separators=(",", ":"))
    sys.stdout.write("\n")


if __name__ == "__main__":
    main()
