"""The service's side of the trajectory benchmark (bench/run, section "Trajectories"), against
evo's own cost (bench/trajectory_evo.py) measured in the same run.

    trajectory_service.py --port P --out bench/out [--tum DIR] [--reps N] [--poses 1000000]

Rows (JSON lines on stdout and in OUT/trajectory.jsonl):

- `traj_fr2_desk`: TUM fr2/desk (ORB-SLAM against ground truth) posted as `{"format": "tum",
  "text": ...}`: APE with se3 alignment (translation and geodesic angle) and RPE of the
  translation over 1 frame with se3 alignment, the two requests' times summed, best of N, from
  the first byte sent to the last byte received (the body encoded beforehand); the service
  parses the text, so evo's row adds its reading time (`evo_fr2_desk`).
- `evo_fr2_desk`: trajectory_evo.time_evo on the same files (skipped when evo is not installed).
- `traj_synthetic_1e6`: a synthetic pair of `--poses` poses (a random walk and a noisy copy
  with stamps 1 ms off), APE with se3 alignment (translation and geodesic), once (reps 1: the
  body is ~140 MB), with its server-side µs per pose.
- `evo_synthetic_1e6`: evo on the same pair written to temporary files (read + associate +
  align + APE translation and angle), when evo is installed and `--evo-synthetic` is given.

Only the standard library talks HTTP (http.client); numpy makes the synthetic pair.
"""

import argparse
import json
import os
import sys
import tempfile
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
from common import emit, open_log, post  # noqa: E402


def best_of(port, path, body, reps):
    best, answer = float("inf"), None
    for _ in range(reps):
        status, data, seconds = post(port, path, body, timeout=1200)
        if status != 200:
            raise RuntimeError(f"{path}: {status} {data[:300]!r}")
        best = min(best, seconds)
        answer = data
    return best, json.loads(answer)


def fr2_desk(port, tum_dir, reps):
    import trajectory_evo

    def text(name):
        with open(os.path.join(tum_dir, name)) as f:
            return f.read()

    reference = {"format": "tum", "text": text(trajectory_evo.REFERENCE)}
    estimate = {"format": "tum", "text": text(trajectory_evo.ESTIMATE)}
    ape_body = json.dumps({"reference": reference, "estimate": estimate, "alignment": "se3",
                           "errors": ["translation", "geodesic"]}).encode()
    rpe_body = json.dumps({"reference": reference, "estimate": estimate, "alignment": "se3",
                           "errors": ["translation"], "delta": 1, "delta_unit": "frames"}).encode()
    ape_s, ape = best_of(port, "/v1/trajectories/ape", ape_body, reps)
    rpe_s, rpe = best_of(port, "/v1/trajectories/rpe", rpe_body, reps)
    emit(name="traj_fr2_desk", seconds=ape_s + rpe_s, ape_seconds=ape_s, rpe_seconds=rpe_s,
         poses=ape["count"], body_bytes=len(ape_body) + len(rpe_body),
         ape_translation_rmse=ape["statistics"]["translation"]["rmse"],
         ape_rotation_angle_rmse=ape["statistics"]["geodesic"]["rmse"],
         rpe_translation_rmse=rpe["statistics"]["translation"]["rmse"])
    try:
        import evo  # noqa: F401
    except ImportError:
        emit(name="evo_fr2_desk", skipped="evo is not installed (pip install -r bench/requirements.txt)")
        return
    r = trajectory_evo.time_evo(tum_dir, reps)
    r["name"] = "evo_fr2_desk"
    r["read_seconds"] = r["steps"]["read"]["seconds"]
    emit(**r)


def synthetic_tum(n, seed=16):
    """A random walk of n poses (10 ms apart) and a noisy copy of it, 1 ms late, as TUM text."""
    rng = np.random.default_rng(seed)
    t = np.arange(n) * 0.01
    p = np.cumsum(rng.normal(scale=0.01, size=(n, 3)), axis=0)
    # Orientations: a random walk of the quaternion's vector part with w = 1, normalised: a
    # smooth path of valid rotations (the steps are ~0.005 rad).
    q = np.empty((n, 4))
    q[:, :3] = np.cumsum(rng.normal(scale=0.0025, size=(n, 3)), axis=0)
    q[:, 3] = 1.0
    q /= np.linalg.norm(q, axis=1)[:, None]
    pe = p + rng.normal(scale=0.002, size=(n, 3))
    qe = q + rng.normal(scale=0.001, size=(n, 4))
    qe /= np.linalg.norm(qe, axis=1)[:, None]

    def text(stamps, pos, quat):
        rows = np.column_stack([stamps, pos, quat])
        return "\n".join(" ".join(f"{v:.9f}" for v in row) for row in rows) + "\n"

    return text(t, p, q), text(t + 0.001, pe, qe)


def synthetic(port, n, evo_too):
    t0 = time.perf_counter()
    ref_text, est_text = synthetic_tum(n)
    body = json.dumps({"reference": {"format": "tum", "text": ref_text},
                       "estimate": {"format": "tum", "text": est_text},
                       "alignment": "se3", "errors": ["translation", "geodesic"]}).encode()
    make_s = time.perf_counter() - t0
    status, data, seconds = post(port, "/v1/trajectories/ape", body, timeout=1200)
    if status != 200:
        emit(name="traj_synthetic_1e6", skipped=f"status {status}: {data[:300]!r}")
        return
    r = json.loads(data)
    emit(name="traj_synthetic_1e6", seconds=seconds, poses=r["count"], body_bytes=len(body),
         response_bytes=len(data), microseconds_per_pose=1e6 * seconds / max(r["count"], 1),
         client_make_s=make_s, ape_translation_rmse=r["statistics"]["translation"]["rmse"])
    if not evo_too:
        return
    try:
        from evo.core import metrics, sync
        from evo.core.metrics import PoseRelation
        from evo.tools import file_interface
    except ImportError:
        emit(name="evo_synthetic_1e6", skipped="evo is not installed")
        return
    with tempfile.TemporaryDirectory() as d:
        paths = [os.path.join(d, "ref.txt"), os.path.join(d, "est.txt")]
        for path, text in zip(paths, (ref_text, est_text)):
            with open(path, "w") as f:
                f.write(text)
        t0 = time.perf_counter()
        ref = file_interface.read_tum_trajectory_file(paths[0])
        est = file_interface.read_tum_trajectory_file(paths[1])
        ref, est = sync.associate_trajectories(ref, est, max_diff=0.01)
        est.align(ref, correct_scale=False)
        out = {}
        for relation in (PoseRelation.translation_part, PoseRelation.rotation_angle_rad):
            m = metrics.APE(relation)
            m.process_data((ref, est))
            out[relation.name] = m.get_statistic(metrics.StatisticsType.rmse)
        seconds = time.perf_counter() - t0
    emit(name="evo_synthetic_1e6", seconds=seconds, poses=ref.num_poses,
         ape_translation_rmse=out["translation_part"])


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--port", type=int, required=True)
    ap.add_argument("--out", default=None)
    ap.add_argument("--tum", default=os.path.join(HERE, "..", "..", "shared", "data", "tum"))
    ap.add_argument("--reps", type=int, default=3)
    ap.add_argument("--poses", type=int, default=1_000_000)
    ap.add_argument("--evo-synthetic", action="store_true")
    args = ap.parse_args()
    if args.out:
        os.makedirs(args.out, exist_ok=True)
        open_log(os.path.join(args.out, "trajectory.jsonl"))
    status, _, _ = post(args.port, "/v1/trajectories/ape", b"{}")
    if status == 404:
        emit(name="trajectories", skipped="endpoint missing")
        return
    if os.path.isfile(os.path.join(args.tum, "fr2_desk_groundtruth.txt")):
        fr2_desk(args.port, args.tum, args.reps)
    else:
        emit(name="traj_fr2_desk", skipped=f"no TUM data at {args.tum}")
    synthetic(args.port, args.poses, args.evo_synthetic)


if __name__ == "__main__":
    main()
