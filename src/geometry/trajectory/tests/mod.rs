//! Tests of the v1.2 trajectory protocols (KITTI segments, position-and-yaw alignment,
//! interpolated association) against tests/data/trajectory_protocols.json, written by
//! scripts/gen_trajectory_protocols_reference.py (Python 3.11, numpy 2.4.6, scipy 1.17.1,
//! mpmath 1.4.1: kitti-odom-eval's segment functions with the angles also in mpmath,
//! rpg_trajectory_evaluation's align_posyaw, scipy's Slerp), and their invariants.

mod interpolation;
mod posyaw;
mod segments;

use crate::geometry::rotation::UnitQuat;
use crate::geometry::trajectory::{
    ParseOptions, Trajectory, TrajectoryFormat, parse_trajectory_with,
};
use nalgebra::Vector3;
use serde_json::Value;
use std::path::PathBuf;
use std::sync::OnceLock;

const FIXTURE: &str = include_str!("../../../../tests/data/trajectory_protocols.json");

fn fixture() -> &'static Value {
    static DATA: OnceLock<Value> = OnceLock::new();
    DATA.get_or_init(|| serde_json::from_str(FIXTURE).unwrap())
}

fn f(v: &Value) -> f64 {
    v.as_f64().unwrap()
}

fn floats(v: &Value) -> Vec<f64> {
    v.as_array().unwrap().iter().map(f).collect()
}

fn indices(v: &Value) -> Vec<usize> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_u64().unwrap() as usize)
        .collect()
}

fn vector(v: &Value) -> Vector3<f64> {
    let c = floats(v);
    Vector3::new(c[0], c[1], c[2])
}

fn quat_xyzw(v: &Value) -> UnitQuat {
    let c = floats(v);
    UnitQuat::from_xyzw([c[0], c[1], c[2], c[3]]).unwrap()
}

/// A file of tests/data (`trajectories/…` or `tum/…`) read in `format`.
fn read(path: &str, format: TrajectoryFormat, options: &ParseOptions) -> Trajectory {
    let full = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data")
        .join(path);
    let text = std::fs::read_to_string(&full).unwrap();
    parse_trajectory_with(&text, format, options).unwrap()
}

/// The worst relative deviation of pairs (ours, reference), and where.
#[derive(Default)]
struct Worst {
    deviation: f64,
    at: String,
}

impl Worst {
    fn check(&mut self, at: impl Fn() -> String, ours: f64, theirs: f64, rtol: f64) {
        let deviation = (ours - theirs).abs() / theirs.abs().max(f64::MIN_POSITIVE);
        assert!(
            deviation <= rtol,
            "{}: ours {ours:e}, reference {theirs:e}",
            at()
        );
        if deviation > self.deviation {
            self.deviation = deviation;
            self.at = at();
        }
    }
}
