//! Position-and-yaw alignment against rpg_trajectory_evaluation's align_posyaw (and the
//! contract's formulas for the scale and the orientation weight) on a turned, tilted, noisy copy.

use super::{Worst, f, fixture, floats, quat_xyzw, vector};
use crate::geometry::rotation::UnitQuat;
use crate::geometry::trajectory::{
    AlignmentMethod, AlignmentOptions, PoseSlices, Statistics, fit_alignment,
};
use nalgebra::{Matrix3, Vector3};

/// Agreement with numpy on the fitted rotation, translation and scale: sums over 120 poses
/// of magnitude ~5 and one atan2, ~1e-15 relative; 1e-12 leaves room for the summation order.
const FIT_RTOL: f64 = 1e-12;

fn positions(v: &serde_json::Value) -> Vec<Vector3<f64>> {
    v.as_array().unwrap().iter().map(vector).collect()
}

fn quats(v: &serde_json::Value) -> Vec<UnitQuat> {
    v.as_array().unwrap().iter().map(quat_xyzw).collect()
}

fn matrix(v: &serde_json::Value) -> Matrix3<f64> {
    let rows: Vec<Vec<f64>> = v.as_array().unwrap().iter().map(floats).collect();
    Matrix3::from_fn(|r, c| rows[r][c])
}

#[test]
fn posyaw_gives_rpgs_align_posyaw_and_the_contracts_scale_and_weighted_yaw() {
    let data = &fixture()["posyaw"];
    let (rp, rq) = (
        positions(&data["reference_positions"]),
        quats(&data["reference_quaternions_xyzw"]),
    );
    let (ep0, eq) = (
        positions(&data["estimate_positions"]),
        quats(&data["estimate_quaternions_xyzw"]),
    );
    let mut worst = Worst::default();
    for case in data["cases"].as_array().unwrap() {
        let w = f(&case["orientation_weight"]);
        let with_scale = case["with_scale"].as_bool().unwrap();
        let at = format!("w {w}, scale {with_scale}");
        let ep: Vec<Vector3<f64>> = ep0.iter().map(|p| p * f(&case["estimate_scale"])).collect();
        let options = AlignmentOptions {
            method: if with_scale {
                AlignmentMethod::PosYawSim3
            } else {
                AlignmentMethod::PosYaw
            },
            align_poses: None,
            orientation_weight: w,
        };
        let a = fit_alignment(
            PoseSlices::new(&rp, &rq),
            PoseSlices::new(&ep, &eq),
            &options,
        )
        .unwrap()
        .unwrap();
        let r = a.rotation.to_matrix();
        let expected = [(&case["rotation"], &case["translation"])]
            .into_iter()
            .chain(
                case.get("rpg")
                    .map(|rpg| (&rpg["rotation"], &rpg["translation"])),
            );
        for (rotation, translation) in expected {
            let dr = (r - matrix(rotation)).amax();
            assert!(dr < 1e-14, "{at}: rotation off by {dr:e}");
            for (k, (x, y)) in a.translation.iter().zip(floats(translation)).enumerate() {
                worst.check(|| format!("{at}: t[{k}]"), *x, y, FIT_RTOL);
            }
        }
        worst.check(
            || format!("{at}: scale"),
            a.scale,
            f(&case["scale"]),
            FIT_RTOL,
        );
        // The yaw itself, and rpg's (π/2 − atan2(B, A), the same angle modulo 2π).
        let [qw, _, _, qz] = a.rotation.wxyz();
        let theta = 2.0 * qz.atan2(qw);
        let wrap = |x: f64| {
            (x + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU) - std::f64::consts::PI
        };
        assert!(
            wrap(theta - f(&case["theta"])).abs() < 1e-14,
            "{at}: θ {theta}"
        );
        if let Some(rpg) = case.get("rpg") {
            assert!(wrap(theta - f(&rpg["theta"])).abs() < 1e-14, "{at}: rpg θ");
        }
        // The APE translation after the alignment, as numpy computes it.
        let (mut p, mut q) = (ep.clone(), eq.clone());
        a.apply(&mut p, &mut q);
        let errors: Vec<f64> = rp.iter().zip(&p).map(|(x, y)| (x - y).norm()).collect();
        let s = Statistics::of(&errors).unwrap();
        worst.check(
            || format!("{at}: APE rmse"),
            s.rmse,
            f(&case["ape_translation"]["rmse"]),
            1e-9,
        );
        worst.check(
            || format!("{at}: APE max"),
            s.max,
            f(&case["ape_translation"]["max"]),
            1e-9,
        );
    }
    eprintln!(
        "posyaw vs rpg/numpy: worst relative deviation {:.1e} at {}",
        worst.deviation, worst.at
    );
}
