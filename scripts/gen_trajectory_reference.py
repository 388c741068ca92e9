#!/usr/bin/env python3
"""evo's APE/RPE values for the trajectory tests: tests/data/trajectory_evo.json.

Reference implementation: evo 1.38.1 from PyPI (pinned; numpy and scipy as evo pulls them in),
in a development venv only -- evo is no runtime dependency of the service:

    python3 -m venv /work/venv-traj && /work/venv-traj/bin/pip install evo==1.38.1
    /work/venv-traj/bin/python scripts/gen_trajectory_reference.py [--tum tests/data/tum]

It writes
  * tests/data/trajectories/*: three small synthetic pairs (seeded), a TUM pair with jittered
    stamps, a KITTI pair, an EuRoC reference (nanosecond stamps, extra columns) with a TUM
    estimate whose clock is offset by 0.25 s;
  * tests/data/trajectory_evo.json: for every case the statistics of every relation, and for
    the cases marked "full" the error arrays and the associated stamps (to check element-wise).

Cases run through evo's own API as evo_ape / evo_rpe do (main_ape.ape, main_rpe.rpe): association
by sync.associate_trajectories, then traj.align / traj.align_origin, then metrics.APE / metrics.RPE.
The TUM RGB-D data (fr1/xyz with an RGBD-SLAM estimate, fr2/desk with ORB-SLAM; CC BY 4.0, copied
unchanged into tests/data/tum, see tests/data/README.md) is read from there; its cases are marked
"shared" (the tests read those files from tests/data/tum).
"""

import argparse
import copy
import json
import os
import sys

import numpy as np
from scipy.spatial.transform import Rotation

import evo
from evo.core import metrics, sync
from evo.core.metrics import PoseRelation, Unit
from evo.core.trajectory import PosePath3D, PoseTrajectory3D
from evo.tools import file_interface

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
OUT_DIR = os.path.join(ROOT, "tests", "data", "trajectories")
OUT_JSON = os.path.join(ROOT, "tests", "data", "trajectory_evo.json")

RELATIONS = {
    "translation": PoseRelation.translation_part,
    "full": PoseRelation.full_transformation,
    "angle_rad": PoseRelation.rotation_angle_rad,
    "angle_deg": PoseRelation.rotation_angle_deg,
    "rotation_part": PoseRelation.rotation_part,
}
UNITS = {"frames": Unit.frames, "meters": Unit.meters, "radians": Unit.radians, "degrees": Unit.degrees}


# ---------------------------------------------------------------------------------------------
# Synthetic data


def smooth_motion(rng, times, scale=1.0):
    """Positions and rotation vectors as sums of random sinusoids of time (analytic, so that an
    estimate can be sampled at its own stamps)."""
    k = 4
    amp_p = rng.uniform(0.2, 1.0, (k, 3)) * scale
    amp_r = rng.uniform(0.05, 0.4, (k, 3))
    freq = rng.uniform(0.05, 0.6, (k, 3))
    phase = rng.uniform(0, 2 * np.pi, (k, 3))

    def at(t):
        t = np.asarray(t)[:, None, None]
        p = (amp_p * np.sin(2 * np.pi * freq * t + phase)).sum(axis=1)
        r = (amp_r * np.sin(2 * np.pi * freq[::-1] * t + phase[::-1])).sum(axis=1)
        return p, Rotation.from_rotvec(r)

    return at(times), at


def estimate_of(rng, positions, rotations, pos_noise, rot_noise):
    """The same poses seen in another frame (a random similarity), with noise and a slow drift."""
    g = Rotation.random(random_state=rng.integers(1 << 31))
    gs = 1.3
    gt = rng.uniform(-2, 2, 3)
    n = len(positions)
    drift = np.cumsum(rng.normal(0, pos_noise / 4, (n, 3)), axis=0)
    p = g.inv().apply(positions - gt) / gs + rng.normal(0, pos_noise, (n, 3)) + drift
    noise = Rotation.from_rotvec(rng.normal(0, rot_noise, (n, 3)))
    r = noise * g.inv() * rotations
    return p, r


def fmt(x):
    return repr(float(x))


def quats_xyzw(rng, rotations, wobble):
    """Scalar-last quaternions, with random signs and (wobble) non-unit lengths, which evo
    normalises when it builds the matrices."""
    q = rotations.as_quat()
    q *= rng.choice([-1.0, 1.0], (len(q), 1))
    if wobble:
        q *= rng.uniform(0.9, 1.1, (len(q), 1))
    return q


def write_tum(path, stamps, positions, quats_xyzw, header):
    with open(path, "w") as f:
        f.write(header)
        for t, p, q in zip(stamps, positions, quats_xyzw):
            f.write(" ".join(fmt(v) for v in [t, *p, *q]) + "\n")


def write_kitti(path, positions, rotations):
    with open(path, "w") as f:
        for p, m in zip(positions, rotations.as_matrix()):
            row = [m[0, 0], m[0, 1], m[0, 2], p[0], m[1, 0], m[1, 1], m[1, 2], p[1],
                   m[2, 0], m[2, 1], m[2, 2], p[2]]
            f.write(" ".join(fmt(v) for v in row) + "\n")


def write_euroc(path, stamps_ns, positions, quats_wxyz, rng):
    header = ("#timestamp, p_RS_R_x [m], p_RS_R_y [m], p_RS_R_z [m], q_RS_w [], q_RS_x [], "
              "q_RS_y [], q_RS_z [], v_RS_R_x [m s^-1], v_RS_R_y [m s^-1], v_RS_R_z [m s^-1], "
              "b_w_RS_S_x [rad s^-1], b_w_RS_S_y [rad s^-1], b_w_RS_S_z [rad s^-1], "
              "b_a_RS_S_x [m s^-2], b_a_RS_S_y [m s^-2], b_a_RS_S_z [m s^-2]\n")
    extra = rng.normal(0, 0.1, (len(stamps_ns), 9))
    with open(path, "w") as f:
        f.write(header)
        for t, p, q, e in zip(stamps_ns, positions, quats_wxyz, extra):
            f.write(",".join([str(int(t))] + [fmt(v) for v in [*p, *q, *e]]) + "\n")


def make_synthetic():
    os.makedirs(OUT_DIR, exist_ok=True)
    rng = np.random.default_rng(20240616)
    files = {}

    # 1. TUM pair: reference at 50 Hz, estimate at ~30 Hz with jitter (some stamps > 10 ms away).
    n_ref = 400
    t_ref = 1000.0 + 0.02 * np.arange(n_ref)
    (p_ref, r_ref), motion = smooth_motion(rng, t_ref)
    t_est = 1000.1 + 0.033 * np.arange(230) + rng.uniform(-0.004, 0.004, 230)
    p_true, r_true = motion(t_est)
    p_est, r_est = estimate_of(rng, p_true, r_true, 0.01, 0.01)
    # A gap of 0.3 s in the reference leaves the estimate's poses there unmatched.
    keep = (t_ref < 1002.0) | (t_ref > 1002.3)
    write_tum(os.path.join(OUT_DIR, "synth_tum_reference.txt"), t_ref[keep], p_ref[keep],
              quats_xyzw(rng, r_ref, False)[keep], "# timestamp tx ty tz qx qy qz qw\n")
    write_tum(os.path.join(OUT_DIR, "synth_tum_estimate.txt"), t_est, p_est,
              quats_xyzw(rng, r_est, True), "# synthetic estimate (non-unit quaternions)\n")
    files["synth_tum"] = ("synth_tum_reference.txt", "tum", "synth_tum_estimate.txt", "tum")

    # 2. KITTI pair: no stamps, equal lengths.
    n = 300
    t = 0.1 * np.arange(n)
    (p_ref, r_ref), _ = smooth_motion(rng, t, scale=3.0)
    p_est, r_est = estimate_of(rng, p_ref, r_ref, 0.02, 0.005)
    write_kitti(os.path.join(OUT_DIR, "synth_kitti_reference.txt"), p_ref, r_ref)
    write_kitti(os.path.join(OUT_DIR, "synth_kitti_estimate.txt"), p_est, r_est)
    files["synth_kitti"] = ("synth_kitti_reference.txt", "kitti", "synth_kitti_estimate.txt", "kitti")

    # 3. EuRoC reference at 200 Hz (ns stamps), TUM estimate at 20 Hz on a clock 0.25 s ahead.
    n_ref = 600
    ns0 = 1403636579758555392
    ns = ns0 + 5_000_000 * np.arange(n_ref, dtype=np.int64)
    t_ref = ns / 1e9
    (p_ref, r_ref), motion = smooth_motion(rng, t_ref - t_ref[0])
    t_true = t_ref[0] + 0.05 * np.arange(60) + rng.uniform(-0.001, 0.001, 60)
    p_true, r_true = motion(t_true - t_ref[0])
    p_est, r_est = estimate_of(rng, p_true, r_true, 0.005, 0.01)
    q_ref = np.roll(quats_xyzw(rng, r_ref, False), 1, axis=1)  # wxyz
    write_euroc(os.path.join(OUT_DIR, "synth_euroc_reference.csv"), ns, p_ref, q_ref, rng)
    write_tum(os.path.join(OUT_DIR, "synth_euroc_estimate.txt"), t_true + 0.25, p_est,
              quats_xyzw(rng, r_est, False), "")
    files["synth_euroc"] = ("synth_euroc_reference.csv", "euroc", "synth_euroc_estimate.txt", "tum")
    return files


# ---------------------------------------------------------------------------------------------
# evo runs


def read(path, fmt_):
    if fmt_ == "tum":
        return file_interface.read_tum_trajectory_file(path)
    if fmt_ == "kitti":
        return file_interface.read_kitti_poses_file(path)
    return file_interface.read_euroc_csv_trajectory(path)


def prepared(ref, est, case):
    """Association and alignment as main_ape.ape / main_rpe.rpe (and evo's CLI) do them."""
    a = case["association"]
    if isinstance(ref, PoseTrajectory3D) and isinstance(est, PoseTrajectory3D):
        ref, est = sync.associate_trajectories(
            ref, est, max_diff=a["max_difference"], offset_2=a["offset"])
    else:
        ref, est = copy.deepcopy(ref), copy.deepcopy(est)
    method = case["alignment"]
    n = case["align_poses"] if case["align_poses"] is not None else -1
    alignment = None
    if method in ("se3", "sim3", "scale"):
        correct_scale = method in ("sim3", "scale")
        only_scale = method == "scale"
        r, t, s = est.align(ref, correct_scale, only_scale, n=n)
        if only_scale:
            r, t = np.eye(3), np.zeros(3)
        alignment = {"rotation": r.tolist(), "translation": t.tolist(), "scale": float(s)}
    elif method == "origin":
        m = est.align_origin(ref)
        alignment = {"rotation": m[:3, :3].tolist(), "translation": m[:3, 3].tolist(), "scale": 1.0}
    return ref, est, alignment


def statistics(metric):
    return {k: float(v) for k, v in metric.get_all_statistics().items()}


def run_case(ref, est, case):
    r, e, alignment = prepared(ref, est, case)
    out = dict(case)
    out["matched"] = r.num_poses
    out["reference_poses"] = ref.num_poses
    out["estimate_poses"] = est.num_poses
    out["evo_alignment"] = alignment
    relations = {}
    for name, relation in RELATIONS.items():
        if case["kind"] == "ape":
            m = metrics.APE(relation)
        else:
            m = metrics.RPE(relation, case["delta"], UNITS[case["delta_unit"]],
                            case["rel_delta_tol"], case["all_pairs"])
        m.process_data((r, e))
        entry = {"statistics": statistics(m)}
        if case["full"]:
            entry["errors"] = [float(x) for x in m.error]
        relations[name] = entry
    out["relations"] = relations
    if case["full"] and case["kind"] == "ape" and isinstance(r, PoseTrajectory3D):
        out["reference_stamps"] = [float(x) for x in r.timestamps]
        out["estimate_stamps"] = [float(x) for x in e.timestamps]
    if case["kind"] == "rpe":
        pairs = metrics.id_pairs_from_delta(e.poses_se3, case["delta"], UNITS[case["delta_unit"]],
                                            case["rel_delta_tol"], case["all_pairs"])
        out["pairs"] = {
            "count": len(pairs),
            "head": [list(p) for p in pairs[:20]],
            "sum_i": int(sum(i for i, _ in pairs)),
            "sum_j": int(sum(j for _, j in pairs)),
            "sum_ij": int(sum(i * j for i, j in pairs)),
        }
        if case["full"]:
            out["pairs"]["all"] = [list(p) for p in pairs]
    return out


def ape(name, alignment="none", n=None, max_diff=0.01, offset=0.0, full=False):
    return {"name": name, "kind": "ape", "alignment": alignment, "align_poses": n,
            "association": {"max_difference": max_diff, "offset": offset}, "full": full}


def rpe(name, delta, unit, all_pairs=False, rel_tol=0.1, alignment="none", n=None,
        max_diff=0.01, offset=0.0, full=False):
    c = ape(name, alignment, n, max_diff, offset, full)
    c.update({"kind": "rpe", "delta": delta, "delta_unit": unit, "all_pairs": all_pairs,
              "rel_delta_tol": rel_tol,
              # The tolerance as the filter functions take it (absolute, in δ's unit).
              "tolerance": delta * rel_tol})
    return c


def cases_for(dataset, small, offset):
    """Every option of the contract; `small` datasets keep all error arrays."""
    n_align = 50 if small else 100
    out = [
        ape("ape none", full=True),
        ape("ape se3", "se3", full=True),
        ape("ape sim3", "sim3", full=True),
        ape("ape scale", "scale", full=small),
        ape("ape origin", "origin", full=small),
        ape(f"ape se3 n={n_align}", "se3", n=n_align, full=small),
        ape(f"ape sim3 n={n_align}", "sim3", n=n_align, full=small),
        ape(f"ape scale n={n_align}", "scale", n=n_align),
        ape("ape se3 max_diff 0.02", "se3", max_diff=0.02, full=small),
        ape(f"ape sim3 offset {offset}", "sim3", max_diff=0.01, offset=offset, full=small),
        rpe("rpe frames 1", 1, "frames", full=True),
        rpe("rpe frames 1 sim3", 1, "frames", alignment="sim3", full=small),
        rpe("rpe frames 10 se3", 10, "frames", alignment="se3", full=small),
        rpe("rpe frames 10 all pairs", 10, "frames", all_pairs=True, full=small),
        rpe("rpe meters 0.5 sim3", 0.5, "meters", alignment="sim3", full=small),
        rpe("rpe meters 0.5 all pairs sim3", 0.5, "meters", all_pairs=True, alignment="sim3"),
        rpe("rpe meters 1", 1.0, "meters", full=small),
        rpe("rpe meters 1 all pairs", 1.0, "meters", all_pairs=True),
        rpe("rpe radians 0.1", 0.1, "radians", full=small),
        rpe("rpe radians 0.1 all pairs", 0.1, "radians", all_pairs=True),
        rpe("rpe degrees 5 se3", 5.0, "degrees", alignment="se3", full=small),
        rpe("rpe degrees 10 all pairs se3", 10.0, "degrees", all_pairs=True, alignment="se3"),
    ]
    for c in out:
        c["dataset"] = dataset
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--tum", default=os.path.join(ROOT, "tests", "data", "tum"))
    args = ap.parse_args()

    files = make_synthetic()
    datasets = {}
    for name, (rf, rfmt, ef, efmt) in files.items():
        datasets[name] = {"reference": rf, "reference_format": rfmt, "estimate": ef,
                          "estimate_format": efmt, "shared": False}
    shared = {
        "fr1_xyz": ("freiburg1_xyz-groundtruth.txt", "freiburg1_xyz-rgbdslam.txt"),
        "fr2_desk": ("fr2_desk_groundtruth.txt", "fr2_desk_ORB.txt"),
    }
    if os.path.isdir(args.tum):
        for name, (rf, ef) in shared.items():
            datasets[name] = {"reference": rf, "reference_format": "tum", "estimate": ef,
                              "estimate_format": "tum", "shared": True}
    else:
        print(f"no TUM data at {args.tum}: shared cases skipped", file=sys.stderr)

    cases = []
    offsets = {"synth_tum": 0.005, "synth_kitti": 0.0, "synth_euroc": -0.25,
               "fr1_xyz": 0.005, "fr2_desk": 0.005}
    for name, d in datasets.items():
        base = args.tum if d["shared"] else OUT_DIR
        ref = read(os.path.join(base, d["reference"]), d["reference_format"])
        est = read(os.path.join(base, d["estimate"]), d["estimate_format"])
        for case in cases_for(name, not d["shared"], offsets[name]):
            try:
                cases.append(run_case(ref, est, case))
            except Exception as e:  # an evo error is a reference value too
                case["evo_error"] = f"{type(e).__name__}: {e}"
                cases.append(case)
            print(f"{name:12s} {case['name']:34s} "
                  f"{cases[-1].get('evo_error', cases[-1].get('matched'))}", file=sys.stderr)

    out = {
        "generator": "scripts/gen_trajectory_reference.py",
        "evo_version": evo.__version__,
        "numpy_version": np.__version__,
        "relations": {"translation": "translation", "full": "full",
                      "angle_rad": "geodesic (radians)", "angle_deg": "geodesic (degrees)",
                      "rotation_part": "frobenius"},
        "datasets": datasets,
        "cases": cases,
    }
    with open(OUT_JSON, "w") as f:
        json.dump(out, f, separators=(",", ":"))
        f.write("\n")
    print(f"{OUT_JSON}: {os.path.getsize(OUT_JSON) / 1e6:.2f} MB, {len(cases)} cases",
          file=sys.stderr)


if __name__ == "__main__":
    main()
