//! Tests of the relative-pose evaluation. References: tests/data/relative_poses.json, written by
//! scripts/gen_relative_pose_reference.py with numpy 2.4.6, opencv-python-headless 5.1.0.95 and
//! mpmath 1.4.1 (glue-factory's `relative_pose_error`, `eval_relative_pose_robust` and
//! `cal_error_auc` transcribed in numpy, unrounded; `cv2.recoverPose`; exact values by mpmath).
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::indexing_slicing)]

mod errors;
mod essential;
mod glue_factory;
mod properties;

use super::*;
use crate::geometry::rotation::UnitQuat;
use crate::geometry::testing::{numbers, reference};
use serde_json::Value;

/// The fixture.
fn fixture() -> Value {
    reference(include_str!("../../../../tests/data/relative_poses.json"))
}

/// A JSON number, or +∞ for null (the contract's +∞).
fn number_or_infinity(v: &Value) -> f64 {
    if v.is_null() {
        f64::INFINITY
    } else {
        v.as_f64().unwrap()
    }
}

/// A JSON list of numbers and nulls.
fn numbers_or_infinity(v: &Value) -> Vec<f64> {
    v.as_array()
        .unwrap()
        .iter()
        .map(number_or_infinity)
        .collect()
}

/// Quaternions [w, x, y, z] of a JSON list.
fn quaternions(v: &Value) -> Vec<UnitQuat> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|q| UnitQuat::from_wxyz(numbers(q).try_into().unwrap()).unwrap())
        .collect()
}

/// Vectors [x, y, z] of a JSON list.
fn triples(v: &Value) -> Vec<[f64; 3]> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|t| numbers(t).try_into().unwrap())
        .collect()
}

/// An IEEE bit pattern written as "0x…".
fn from_bits(v: &Value) -> f64 {
    let s = v.as_str().unwrap();
    f64::from_bits(u64::from_str_radix(s.trim_start_matches("0x"), 16).unwrap())
}

/// Poses of one side.
fn poses<'a>(side: PoseSide, q: &'a [UnitQuat], t: &'a [[f64; 3]]) -> RelativePoses<'a> {
    RelativePoses::new(side, q, t).unwrap()
}

/// `got` is `want` within `tolerance`, both +∞ counting as equal.
fn close(got: f64, want: f64, tolerance: f64) -> bool {
    got == want || (got - want).abs() <= tolerance
}

/// Asserts a summary against the fixture's, every number within `tolerance`, the medians within
/// `median_tolerance` (a median is one of the errors, so it carries that error's difference).
fn assert_summary(label: &str, got: &Summary, want: &Value, tolerance: f64, median_tolerance: f64) {
    assert_eq!(got.thresholds, numbers(&want["thresholds"]), "{label}");
    for (name, got, want) in [
        ("auc", &got.auc, numbers(&want["auc"])),
        ("accuracy", &got.accuracy, numbers(&want["accuracy"])),
    ] {
        assert_eq!(got.len(), want.len(), "{label} {name}");
        for (k, (g, w)) in got.iter().zip(&want).enumerate() {
            assert!(close(*g, *w, tolerance), "{label} {name}[{k}]: {g} vs {w}");
        }
    }
    let m = &want["median"];
    for (name, g, w) in [
        ("mAA", got.m_aa, want["mAA"].as_f64().unwrap()),
        (
            "mean_accuracy",
            got.mean_accuracy,
            want["mean_accuracy"].as_f64().unwrap(),
        ),
    ] {
        assert!(close(g, w, tolerance), "{label} {name}: {g} vs {w}");
    }
    for (name, g, w) in [
        (
            "median rotation",
            got.median.rotation_error,
            number_or_infinity(&m["rotation_error"]),
        ),
        (
            "median translation",
            got.median.translation_error,
            number_or_infinity(&m["translation_error"]),
        ),
        (
            "median error",
            got.median.error,
            number_or_infinity(&m["error"]),
        ),
    ] {
        assert!(close(g, w, median_tolerance), "{label} {name}: {g} vs {w}");
    }
}
