"""evo's own cost of a trajectory evaluation on TUM fr2/desk (ORB-SLAM against ground truth),
the baseline of the service's /v1/trajectories/ape and /v1/trajectories/rpe.

Times evo's Python API (evo 1.38.1, pinned in bench/requirements.txt) as evo_ape / evo_rpe run
it: association (sync.associate_trajectories, max_diff 0.01), SE(3) Umeyama alignment
(traj.align), APE of the translation and of the rotation angle, and RPE of the translation over
1 frame. Reading the two files is timed apart (the service parses the same text). Each step is
the best of `reps` runs, wall (perf_counter) and this thread's CPU time (thread_time).

    time_evo(tum_dir) -> dict        (the function bench/run calls)
    python bench/trajectory_evo.py [--tum DIR] [--reps N]   (prints that dict as one JSON line)
"""

import argparse
import copy
import json
import os
import time

REFERENCE = "fr2_desk_groundtruth.txt"
ESTIMATE = "fr2_desk_ORB.txt"


def _best(fn, reps):
    best = best_cpu = float("inf")
    result = None
    for _ in range(reps):
        c0, t0 = time.thread_time(), time.perf_counter()
        result = fn()
        best = min(best, time.perf_counter() - t0)
        best_cpu = min(best_cpu, time.thread_time() - c0)
    return best, best_cpu, result


def time_evo(tum_dir, reps=3):
    """Times evo on fr2/desk; returns {"name", "seconds", "cpu_seconds", "poses", "steps", ...}
    where "seconds" is the evaluation (association, alignment, APE, RPE) without reading."""
    import evo
    from evo.core import metrics, sync
    from evo.core.metrics import PoseRelation, Unit
    from evo.tools import file_interface

    ref_path = os.path.join(tum_dir, REFERENCE)
    est_path = os.path.join(tum_dir, ESTIMATE)
    steps = {}

    def read():
        return (file_interface.read_tum_trajectory_file(ref_path),
                file_interface.read_tum_trajectory_file(est_path))

    steps["read"] = _best(read, reps)
    ref, est = steps["read"][2]

    def associate():
        return sync.associate_trajectories(ref, est, max_diff=0.01)

    steps["associate"] = _best(associate, reps)
    r, e = steps["associate"][2]

    def align():
        aligned = copy.deepcopy(e)
        aligned.align(r, correct_scale=False)
        return aligned

    steps["align_se3"] = _best(align, reps)
    aligned = steps["align_se3"][2]

    def ape(relation):
        def run():
            m = metrics.APE(relation)
            m.process_data((r, aligned))
            return m.get_all_statistics()
        return run

    def rpe():
        m = metrics.RPE(PoseRelation.translation_part, 1, Unit.frames)
        m.process_data((r, aligned))
        return m.get_all_statistics()

    steps["ape_translation"] = _best(ape(PoseRelation.translation_part), reps)
    steps["ape_rotation_angle"] = _best(ape(PoseRelation.rotation_angle_rad), reps)
    steps["rpe_translation_1_frame"] = _best(rpe, reps)

    evaluation = [k for k in steps if k != "read"]
    seconds = sum(steps[k][0] for k in evaluation)
    cpu = sum(steps[k][1] for k in evaluation)
    poses = r.num_poses
    return {
        "name": "evo fr2/desk: associate + se3 align + APE (translation, angle) + RPE 1 frame",
        "evo_version": evo.__version__,
        "seconds": seconds,
        "cpu_seconds": cpu,
        "poses": poses,
        "reference_poses": ref.num_poses,
        "estimate_poses": est.num_poses,
        "microseconds_per_pose": 1e6 * seconds / poses,
        "steps": {k: {"seconds": v[0], "cpu_seconds": v[1]} for k, v in steps.items()},
        "ape_translation_rmse": steps["ape_translation"][2]["rmse"],
        "ape_rotation_angle_rmse": steps["ape_rotation_angle"][2]["rmse"],
        "rpe_translation_rmse": steps["rpe_translation_1_frame"][2]["rmse"],
    }


def main():
    here = os.path.dirname(os.path.abspath(__file__))
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--tum", default=os.path.join(here, "..", "..", "shared", "data", "tum"))
    ap.add_argument("--reps", type=int, default=3)
    args = ap.parse_args()
    print(json.dumps(time_evo(args.tum, args.reps)), flush=True)


if __name__ == "__main__":
    main()
