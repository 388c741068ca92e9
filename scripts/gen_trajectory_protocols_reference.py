#!/usr/bin/env python3
"""Reference values of the v1.2 trajectory protocols: tests/data/trajectory_protocols.json.

Reference implementations (re-implemented here from their definitions, operation for operation;
neither is on PyPI) and libraries, in a development venv only:

  * KITTI odometry segments: kitti-odom-eval's ``kitti_odometry.py`` (Huangying Zhan, the Python
    port of the KITTI odometry devkit): ``KittiEvalOdom.trajectory_distances``,
    ``last_frame_from_segment_length``, ``calc_sequence_errors`` (step 10, lengths 100..800,
    ``pose_error = inv(inv(P'_s) P'_e) (inv(P_s) P_e)`` with ``np.linalg.inv``),
    ``rotation_error`` (arccos of the clipped (tr - 1)/2), ``translation_error`` and the averages
    of ``eval`` (t_rel = mean t_err x 100, r_rel = mean r_err / pi x 180 x 100).
    The devkit's arccos loses digits at small angles, so every rotation error is also computed
    in mpmath at 50 digits from the same double matrices (rotations as exact orthogonal
    matrices, inverses by transposition): angle = atan2(|vee(E - E^T)| / 2, (tr E - 1) / 2),
    and the Frobenius norm |E - I|_F. The tests compare with those accurate values (1e-9) and
    report how far the devkit's arccos is from them.
  * Position-and-yaw alignment: rpg_trajectory_evaluation's ``align_trajectory.align_umeyama(
    model=gt, data=est, known_scale=True, yaw_only=True)`` as ``align_utils.alignPositionYaw``
    calls it for n_aligned = -1 (all poses): rot_C = data_zc^T model_zc, ``get_best_yaw``
    theta = pi/2 - arctan2(B, A) with A = C01 - C10, B = C00 + C11, R = rot_z(theta),
    t = mu_M - R mu_D.
    posyaw_sim3 (the contract's Umeyama scale with R fixed, s = tr(R^T K) / sigma'^2) and the
    orientation weight (K + w sum R_i R'_i^T) are not in rpg; they are computed here from their
    formulas.
  * Interpolation: numpy's linear interpolation formula and scipy.spatial.transform.Slerp.
  * Umeyama (sim3/se3) alignment as evo's ``geometry.umeyama_alignment`` computes it (numpy SVD).

Run (Python 3.11, numpy 2.4.6, scipy 1.17.1, mpmath 1.4.1):

    python3 -m venv /work/venv-trajproto
    /work/venv-trajproto/bin/pip install numpy==2.4.6 scipy==1.17.1 mpmath==1.4.1
    /work/venv-trajproto/bin/python scripts/gen_trajectory_protocols_reference.py

It writes tests/data/trajectories/kitti_drift_{reference,estimate}.txt (a 3 km synthetic KITTI
run at 3 m a frame with an estimate whose rotation and scale drift (1 % longer steps), in another
frame, all written to 7 significant digits as KITTI's files are),
tests/data/trajectories/interp_{reference,estimate}.txt (TUM files of a smooth motion sampled at
shifted stamps) and the JSON. It reads tests/data/tum/fr2_desk_* (TUM RGB-D, CC BY 4.0).
"""

import json
import os

import mpmath
import numpy as np
import scipy
from scipy.spatial.transform import Rotation, Slerp

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
TRAJ_DIR = os.path.join(ROOT, "tests", "data", "trajectories")
TUM_DIR = os.path.join(ROOT, "tests", "data", "tum")
OUT_JSON = os.path.join(ROOT, "tests", "data", "trajectory_protocols.json")

mpmath.mp.dps = 50


def r17(x):
    """A double as JSON keeps it (shortest round trip)."""
    return float(x)


# ---------------------------------------------------------------------------------------------
# Files


def write_kitti(path, poses):
    """KITTI ground-truth style: 12 numbers a line, '%e' (7 significant digits)."""
    with open(path, "w") as f:
        for P in poses:
            f.write(" ".join("%e" % v for v in P[:3, :].reshape(-1)) + "\n")


def read_kitti(path):
    rows = np.loadtxt(path)
    poses = np.tile(np.eye(4), (len(rows), 1, 1))
    poses[:, :3, :] = rows.reshape(-1, 3, 4)
    return poses


def write_tum(path, stamps, positions, quats_xyzw, header):
    with open(path, "w") as f:
        f.write(header)
        for t, p, q in zip(stamps, positions, quats_xyzw):
            f.write(" ".join(repr(float(v)) for v in [t, *p, *q]) + "\n")


def read_tum(path):
    a = np.loadtxt(path, comments="#")
    return a[:, 0], a[:, 1:4], a[:, 4:8]


def nearest_rotation(m):
    """The proper rotation nearest to m (Kanatani 1994 Theorem 1): U diag(1, 1, det) V^T."""
    u, _, vt = np.linalg.svd(m)
    d = np.sign(np.linalg.det(u @ vt))
    return u @ np.diag([1.0, 1.0, d]) @ vt


def project_poses(poses):
    out = poses.copy()
    for P in out:
        P[:3, :3] = nearest_rotation(P[:3, :3])
    return out


# ---------------------------------------------------------------------------------------------
# Umeyama (evo geometry.umeyama_alignment: x estimate -> y reference)


def umeyama(x, y, with_scale):
    """x, y: n x 3. Returns (R, t, c) with y ~ c R x + t."""
    x, y = x.T, y.T
    m, n = x.shape
    mean_x, mean_y = x.mean(axis=1), y.mean(axis=1)
    sigma_x = 1.0 / n * (np.linalg.norm(x - mean_x[:, None]) ** 2)
    cov_xy = (y - mean_y[:, None]) @ (x - mean_x[:, None]).T / n
    u, d, v = np.linalg.svd(cov_xy)
    s = np.eye(m)
    if np.linalg.det(u) * np.linalg.det(v) < 0.0:
        s[m - 1, m - 1] = -1
    r = u @ s @ v
    c = 1 / sigma_x * np.trace(np.diag(d) @ s) if with_scale else 1.0
    t = mean_y - c * r @ mean_x
    return r, t, c


def apply_similarity(poses, r, t, c):
    """P' <- [R | t] [R' | c t'] (evo: scale, then the rigid transform)."""
    out = poses.copy()
    for P in out:
        P[:3, 3] = r @ (c * P[:3, 3]) + t
        P[:3, :3] = r @ P[:3, :3]
    return out


# ---------------------------------------------------------------------------------------------
# KITTI odometry segments, from kitti-odom-eval's definitions


def trajectory_distances(poses):
    dist = [0]
    for i in range(len(poses) - 1):
        p1, p2 = poses[i], poses[i + 1]
        dx = p1[0, 3] - p2[0, 3]
        dy = p1[1, 3] - p2[1, 3]
        dz = p1[2, 3] - p2[2, 3]
        dist.append(dist[i] + np.sqrt(dx ** 2 + dy ** 2 + dz ** 2))
    return dist


def last_frame_from_segment_length(dist, first_frame, length):
    for i in range(first_frame, len(dist)):
        if dist[i] > dist[first_frame] + length:
            return i
    return -1


def devkit_rotation_error(pose_error):
    d = 0.5 * (pose_error[0, 0] + pose_error[1, 1] + pose_error[2, 2] - 1.0)
    return np.arccos(max(min(d, 1.0), -1.0))


def devkit_translation_error(pose_error):
    dx, dy, dz = pose_error[0, 3], pose_error[1, 3], pose_error[2, 3]
    return np.sqrt(dx ** 2 + dy ** 2 + dz ** 2)


def mp_matrix(a):
    return mpmath.matrix([[mpmath.mpf(float(v)) for v in row] for row in a])


def accurate_errors(gt_s, gt_e, est_s, est_e):
    """The rotation angle and |R(E) - I|_F of E = (P's^-1 P'e)^-1 (Ps^-1 Pe), and |t(E)|, in
    mpmath from the double matrices (rotations taken as exact, inverses as transposes)."""
    rs, re = mp_matrix(gt_s[:3, :3]), mp_matrix(gt_e[:3, :3])
    rs2, re2 = mp_matrix(est_s[:3, :3]), mp_matrix(est_e[:3, :3])
    ts, te = mp_matrix(gt_s[:3, 3:]), mp_matrix(gt_e[:3, 3:])
    ts2, te2 = mp_matrix(est_s[:3, 3:]), mp_matrix(est_e[:3, 3:])
    rb, tb = rs.T * re, rs.T * (te - ts)
    ra, ta = rs2.T * re2, rs2.T * (te2 - ts2)
    e = ra.T * rb
    te_ = ra.T * (tb - ta)
    vee = [e[2, 1] - e[1, 2], e[0, 2] - e[2, 0], e[1, 0] - e[0, 1]]
    sin = mpmath.sqrt(sum(v * v for v in vee)) / 2
    cos = (e[0, 0] + e[1, 1] + e[2, 2] - 1) / 2
    angle = mpmath.atan2(sin, cos)
    frob = mpmath.sqrt(sum((e[i, j] - (1 if i == j else 0)) ** 2 for i in range(3) for j in range(3)))
    trans = mpmath.sqrt(sum(te_[i] ** 2 for i in range(3)))
    return float(angle), float(frob), float(trans)


def calc_sequence_errors(poses_gt, poses_result, lengths, step):
    """kitti-odom-eval calc_sequence_errors, with the accurate values beside the devkit's."""
    segs = []
    dist = trajectory_distances(poses_gt)
    for first_frame in range(0, len(poses_gt), step):
        for len_ in lengths:
            last_frame = last_frame_from_segment_length(dist, first_frame, len_)
            if last_frame == -1:
                continue
            pose_delta_gt = np.linalg.inv(poses_gt[first_frame]) @ poses_gt[last_frame]
            pose_delta_result = np.linalg.inv(poses_result[first_frame]) @ poses_result[last_frame]
            pose_error = np.linalg.inv(pose_delta_result) @ pose_delta_gt
            angle, frob, trans = accurate_errors(poses_gt[first_frame], poses_gt[last_frame],
                                                 poses_result[first_frame], poses_result[last_frame])
            segs.append({
                "first": first_frame, "last": last_frame, "length": len_,
                "translation_devkit": devkit_translation_error(pose_error) / len_,
                "geodesic_devkit": devkit_rotation_error(pose_error) / len_,
                "translation": trans / len_, "geodesic": angle / len_, "frobenius": frob / len_,
            })
    return segs, dist


def segment_case(name, gt, est, lengths, step, alignment, keys):
    est_used = est
    align = None
    if alignment in ("se3", "sim3"):
        r, t, c = umeyama(est[:, :3, 3], gt[:, :3, 3], alignment == "sim3")
        est_used = apply_similarity(est, r, t, c)
        align = {"scale": r17(c), "translation": [r17(v) for v in t]}
    segs, dist = calc_sequence_errors(gt, est_used, lengths, step)
    key = lambda k: [s[k] for s in segs]
    t_rel = np.mean(key("translation_devkit")) * 100
    r_rel = np.mean(key("geodesic_devkit")) / np.pi * 180 * 100
    by_length = []
    for L in lengths:
        sel = [s for s in segs if s["length"] == L]
        by_length.append({
            "length": L, "count": len(sel),
            "translation": r17(np.mean([s["translation"] for s in sel])) if sel else None,
            "geodesic": r17(np.mean([s["geodesic"] for s in sel])) if sel else None,
        })
    dev = [abs(s["geodesic_devkit"] - s["geodesic"]) / s["geodesic"] for s in segs]
    case = {
        "name": name, "lengths": lengths, "step": step, "alignment": alignment,
        "count": len(segs), "path_length": r17(dist[-1]),
        "translation_percent_devkit": r17(t_rel), "rotation_deg_per_100m_devkit": r17(r_rel),
        "translation_percent": r17(np.mean(key("translation")) * 100),
        "rotation_deg_per_100m": r17(np.degrees(np.mean(key("geodesic"))) * 100),
        "by_length": by_length, "alignment_fit": align,
        "devkit_geodesic_worst_relative_deviation": r17(max(dev)),
    }
    case["segments"] = {k: key(k) for k in keys}
    return case


def make_kitti_drift(rng):
    """A 3 km car-like run at 10 Hz (3 m a frame) and a drifting estimate integrated from its
    relative motions with a rotation bias, a scale drift and noise, seen in another frame."""
    n = 1000
    gt = [np.eye(4)]
    heading = 0.0
    for k in range(1, n):
        heading += 0.02 * np.sin(k / 60.0) + 0.004 * np.sin(k / 7.0)
        pitch = 0.01 * np.sin(k / 40.0)
        r = Rotation.from_euler("yxz", [heading, pitch, 0.003 * np.sin(k / 13.0)]).as_matrix()
        P = np.eye(4)
        P[:3, :3] = r
        P[:3, 3] = gt[-1][:3, 3] + r @ np.array([0.0, 0.0, 3.0])
        gt.append(P)
    gt = np.array(gt)
    est = [np.eye(4)]
    for k in range(1, n):
        rel = np.linalg.inv(gt[k - 1]) @ gt[k]
        noise = Rotation.from_rotvec(np.array([1e-4, 3e-4, -2e-4]) + rng.normal(0, 2e-4, 3))
        d = np.eye(4)
        d[:3, :3] = noise.as_matrix() @ rel[:3, :3]
        d[:3, 3] = rel[:3, 3] * (1.0 + 0.01 + 0.005 * np.sin(k / 100.0)) + rng.normal(0, 0.01, 3)
        est.append(est[-1] @ d)
    est = np.array(est)
    # Another frame for the estimate (a rigid motion): segments are invariant to it.
    frame = np.eye(4)
    frame[:3, :3] = Rotation.from_rotvec([0.1, -0.3, 0.2]).as_matrix()
    frame[:3, 3] = [5.0, -2.0, 1.0]
    est = np.array([frame @ P for P in est])
    return gt, est


# ---------------------------------------------------------------------------------------------
# Position and yaw, from rpg_trajectory_evaluation's definitions


def rpg_get_best_yaw(C):
    A = C[0, 1] - C[1, 0]
    B = C[0, 0] + C[1, 1]
    return np.pi / 2 - np.arctan2(B, A)


def rot_z(theta):
    c, s = np.cos(theta), np.sin(theta)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def rpg_align_posyaw(p_gt, p_es):
    """align_umeyama(model=p_gt, data=p_es, known_scale=True, yaw_only=True)."""
    mu_M, mu_D = p_gt.mean(0), p_es.mean(0)
    model_zc, data_zc = p_gt - mu_M, p_es - mu_D
    rot_C = data_zc.T @ model_zc
    theta = rpg_get_best_yaw(rot_C)
    R = rot_z(theta)
    t = mu_M - R @ mu_D
    return R, t, theta


def posyaw_formula(p_gt, q_gt, p_es, q_es, w, with_scale):
    """The contract's formula: theta = atan2(K10 - K01, K00 + K11), K = sum (p - p_bar)(p' -
    p_bar')^T + w sum R_i R'_i^T; posyaw_sim3: s = tr(R^T K_p) / sigma'^2."""
    a, b = p_gt - p_gt.mean(0), p_es - p_es.mean(0)
    kp = a.T @ b
    kr = sum(Rotation.from_quat(qg).as_matrix() @ Rotation.from_quat(qe).as_matrix().T
             for qg, qe in zip(q_gt, q_es))
    k = kp + w * kr
    theta = np.arctan2(k[1, 0] - k[0, 1], k[0, 0] + k[1, 1])
    R = rot_z(theta)
    s = np.trace(R.T @ kp) / np.sum(b * b) if with_scale else 1.0
    t = p_gt.mean(0) - s * R @ p_es.mean(0)
    return R, t, s, theta


def make_posyaw(rng):
    n = 120
    tt = np.linspace(0, 12, n)
    p = np.stack([3 * np.sin(0.4 * tt) + 0.3 * tt, 2 * np.cos(0.3 * tt), 0.5 * np.sin(0.7 * tt)], 1)
    q = Rotation.from_rotvec(np.stack([0.2 * np.sin(tt), 0.1 * np.cos(0.5 * tt), 0.8 * np.sin(0.2 * tt)], 1))
    yaw = Rotation.from_rotvec([0.0, 0.0, 2.3])
    shift = np.array([4.0, -1.5, 0.7])
    noise = rng.normal(0, 0.05, (n, 3))
    # Estimate: the reference in a frame turned by 2.3 rad about z, shifted, a little tilted
    # (0.02 rad about x) and noisy, its orientations likewise.
    tilt = Rotation.from_rotvec([0.02, 0.0, 0.0])
    g = (tilt * yaw).inv()
    p_es = g.apply(p - shift) + noise
    q_es = Rotation.from_rotvec(rng.normal(0, 0.01, (n, 3))) * g * q
    cases = []
    for w, with_scale, scale in [(0.0, False, 1.0), (0.0, True, 0.7), (2.0, False, 1.0), (2.0, True, 0.7)]:
        pe = p_es * scale
        R, t, s, theta = posyaw_formula(p, q.as_quat(), pe, q_es.as_quat(), w, with_scale)
        case = {"orientation_weight": w, "with_scale": with_scale, "estimate_scale": scale,
                "theta": r17(theta), "rotation": [[r17(v) for v in row] for row in R],
                "translation": [r17(v) for v in t], "scale": r17(s)}
        if w == 0.0 and not with_scale:
            Rr, tr, th = rpg_align_posyaw(p, pe)
            case["rpg"] = {"theta": r17(th), "rotation": [[r17(v) for v in row] for row in Rr],
                           "translation": [r17(v) for v in tr]}
        aligned = (s * (R @ pe.T)).T + t
        case["ape_translation"] = stats(np.linalg.norm(aligned - p, axis=1))
        cases.append(case)
    return {
        "reference_positions": p.tolist(), "reference_quaternions_xyzw": q.as_quat().tolist(),
        "estimate_positions": p_es.tolist(), "estimate_quaternions_xyzw": q_es.as_quat().tolist(),
        "cases": cases,
    }


# ---------------------------------------------------------------------------------------------
# Interpolation, with numpy's linear formula and scipy's Slerp


def interpolate(t_ref, t_est, p_est, q_est_xyzw, max_gap, offset):
    s = t_est + offset
    slerp = Slerp(s, Rotation.from_quat(q_est_xyzw))
    kept, pos, quat = [], [], []
    for i, t in enumerate(t_ref):
        k = np.searchsorted(s, t, side="right")  # the number of stamps <= t
        if k == 0:
            continue
        if t == s[k - 1]:
            kept.append(i)
            pos.append(p_est[k - 1])
            quat.append(q_est_xyzw[k - 1])
            continue
        if k == len(s) or s[k] - s[k - 1] > max_gap:
            continue
        u = (t - s[k - 1]) / (s[k] - s[k - 1])
        kept.append(i)
        pos.append(p_est[k - 1] + u * (p_est[k] - p_est[k - 1]))
        quat.append(slerp([t]).as_quat()[0])
    return np.array(kept), np.array(pos), np.array(quat)


def geodesic(q1_xyzw, q2_xyzw):
    return (Rotation.from_quat(q1_xyzw).inv() * Rotation.from_quat(q2_xyzw)).magnitude()


def stats(v):
    v = np.asarray(v)
    return {"rmse": r17(np.sqrt(np.mean(v ** 2))), "mean": r17(np.mean(v)),
            "median": r17(np.median(v)), "std": r17(np.std(v)), "min": r17(np.min(v)),
            "max": r17(np.max(v)), "sse": r17(np.sum(v ** 2))}


def smooth(t):
    t = np.asarray(t)
    p = np.stack([np.sin(0.9 * t) + 0.2 * t, 0.5 * np.cos(1.3 * t), 0.3 * np.sin(2.1 * t + 0.4)], 1)
    r = Rotation.from_rotvec(np.stack([0.4 * np.sin(0.8 * t), 0.3 * np.cos(0.6 * t + 1.0),
                                       1.2 * np.sin(0.35 * t)], 1))
    return p, r


def make_interpolation(rng):
    # Reference at 40 Hz with jitter and one stamp repeated; the estimate at ~25 Hz on a clock
    # 0.05 s behind (offset +0.05), with a 0.4 s gap (tracking lost).
    t_ref = 100.0 + 0.025 * np.arange(200) + rng.uniform(-0.003, 0.003, 200)
    t_ref.sort()
    t_ref[57] = t_ref[56]
    p_ref, r_ref = smooth(t_ref)
    t_true = 99.98 + 0.04 * np.arange(130) + rng.uniform(-0.002, 0.002, 130)
    t_true = np.delete(t_true, np.arange(60, 70))
    offset = 0.05
    t_est = t_true - offset
    # One estimate stamp that, after the offset, is a reference stamp exactly: that pose.
    j = int(np.argmin(np.abs(t_ref - t_true[5])))
    c = t_ref[j] - offset
    while c + offset != t_ref[j]:
        c = np.nextafter(c, t_ref[j] - offset + (t_ref[j] - (c + offset)))
    t_est[5] = c
    assert np.all(np.diff(t_est) > 0) and t_est[5] + offset == t_ref[j]
    p_est, r_est = smooth(t_est + offset)
    q_est = r_est.as_quat() * np.where(rng.uniform(size=(len(t_est), 1)) < 0.5, -1.0, 1.0)
    q_ref = r_ref.as_quat()
    write_tum(os.path.join(TRAJ_DIR, "interp_reference.txt"), t_ref, p_ref, q_ref,
              "# smooth motion at 40 Hz, one stamp repeated (gen_trajectory_protocols_reference.py)\n")
    write_tum(os.path.join(TRAJ_DIR, "interp_estimate.txt"), t_est, p_est, q_est,
              "# the same motion at 25 Hz on a clock 0.05 s behind, a 0.4 s gap\n")
    t_ref, p_ref, q_ref = read_tum(os.path.join(TRAJ_DIR, "interp_reference.txt"))
    t_est, p_est, q_est = read_tum(os.path.join(TRAJ_DIR, "interp_estimate.txt"))
    q_est = q_est / np.linalg.norm(q_est, axis=1, keepdims=True)
    q_ref = q_ref / np.linalg.norm(q_ref, axis=1, keepdims=True)
    cases = []
    for max_gap, off, poses in [(0.1, offset, True), (0.5, offset, False), (0.1, 0.0, False)]:
        kept, pos, quat = interpolate(t_ref, t_est, p_est, q_est, max_gap, off)
        trans = np.linalg.norm(pos - p_ref[kept], axis=1)
        ang = geodesic(q_ref[kept], quat)
        case = {"max_gap": max_gap, "offset": off, "kept": kept.tolist(),
                "translation": stats(trans), "geodesic": stats(ang)}
        if poses:
            case["positions"] = pos.tolist()
            case["quaternions_xyzw"] = quat.tolist()
        cases.append(case)
    return {"reference": "interp_reference.txt", "estimate": "interp_estimate.txt",
            "cases": cases}


def make_fr2_desk():
    t_ref, p_ref, q_ref = read_tum(os.path.join(TUM_DIR, "fr2_desk_groundtruth.txt"))
    t_est, p_est, q_est = read_tum(os.path.join(TUM_DIR, "fr2_desk_ORB.txt"))
    assert np.all(np.diff(t_est) > 0)
    assert np.any(np.diff(t_ref) == 0)
    q_est = q_est / np.linalg.norm(q_est, axis=1, keepdims=True)
    q_ref = q_ref / np.linalg.norm(q_ref, axis=1, keepdims=True)
    kept, pos, quat = interpolate(t_ref, t_est, p_est, q_est, 0.1, 0.0)
    r, t, c = umeyama(pos, p_ref[kept], False)
    aligned = (r @ pos.T).T + t
    rq = Rotation.from_matrix(r)
    trans = np.linalg.norm(aligned - p_ref[kept], axis=1)
    ang = (Rotation.from_quat(q_ref[kept]).inv() * rq * Rotation.from_quat(quat)).magnitude()
    return {"max_gap": 0.1, "offset": 0.0, "alignment": "se3", "matched": len(kept),
            "reference_poses": len(t_ref), "estimate_poses": len(t_est),
            "first_kept": kept[:5].tolist(), "last_kept": kept[-5:].tolist(),
            "translation": stats(trans), "geodesic": stats(ang)}


def main():
    rng = np.random.default_rng(20260415)
    os.makedirs(TRAJ_DIR, exist_ok=True)
    gt, est = make_kitti_drift(rng)
    write_kitti(os.path.join(TRAJ_DIR, "kitti_drift_reference.txt"), gt)
    write_kitti(os.path.join(TRAJ_DIR, "kitti_drift_estimate.txt"), est)
    gt = project_poses(read_kitti(os.path.join(TRAJ_DIR, "kitti_drift_reference.txt")))
    est = project_poses(read_kitti(os.path.join(TRAJ_DIR, "kitti_drift_estimate.txt")))
    out = {
        "generator": "scripts/gen_trajectory_protocols_reference.py",
        "versions": {"numpy": np.__version__, "scipy": scipy.__version__,
                     "mpmath": mpmath.__version__},
        "segments": {
            "reference": "kitti_drift_reference.txt",
            "cases": [
                dict(segment_case("devkit defaults", gt, est, [100, 200, 300, 400, 500, 600, 700, 800],
                                  10, "none", ["first", "last", "length", "translation", "geodesic"]),
                     estimate="kitti_drift_estimate.txt"),
                dict(segment_case("custom lengths and step, sim3", gt, est, [50, 150, 400, 1000],
                                  7, "sim3", ["first", "last", "length", "translation", "geodesic",
                                              "frobenius", "geodesic_devkit"]),
                     estimate="kitti_drift_estimate.txt"),
            ],
        },
        "posyaw": make_posyaw(rng),
        "interpolation": make_interpolation(rng),
        "fr2_desk_interpolated": make_fr2_desk(),
    }
    with open(OUT_JSON, "w") as f:
        json.dump(out, f, separators=(",", ":"))
        f.write("\n")
    print(f"wrote {OUT_JSON}: {os.path.getsize(OUT_JSON)} bytes")
    for c in out["segments"]["cases"]:
        print(c["name"], c["count"], "segments; t_rel", c["translation_percent"], "% r_rel",
              c["rotation_deg_per_100m"], "deg/100m; devkit arccos worst rel dev",
              c["devkit_geodesic_worst_relative_deviation"])


if __name__ == "__main__":
    main()
