//! Tests of the iso-error grid: the closed form against explicit rotations and the distance
//! reference vectors, its symmetries and accuracy near 0 and π, the axes, the levels and the
//! errors.

use super::*;
use crate::geometry::testing::{at, linspace, random_unit, reference, rng, rotation_angle};
use nalgebra::{Rotation3, Unit, Vector3};
use rand::Rng;
use rand_chacha::ChaCha8Rng;

// ---- independent references, written out here ----

/// Hamilton product of quaternions [w, x, y, z].
fn quat_mul(a: [f64; 4], b: [f64; 4]) -> [f64; 4] {
    let [aw, ax, ay, az] = a;
    let [bw, bx, by, bz] = b;
    [
        aw * bw - ax * bx - ay * by - az * bz,
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
    ]
}

fn axis_angle_quat(axis: Vector3<f64>, angle: f64) -> [f64; 4] {
    let (s, c) = (0.5 * angle).sin_cos();
    [c, s * axis.x, s * axis.y, s * axis.z]
}

/// Angle of R0 R1ᵀ from the quaternion q0 q̄1, by atan2 of its parts.
fn geodesic_by_quaternions(q0: [f64; 4], q1: [f64; 4]) -> f64 {
    let [w, x, y, z] = quat_mul(q0, [q1[0], -q1[1], -q1[2], -q1[3]]);
    2.0 * (x * x + y * y + z * z).sqrt().atan2(w.abs())
}

/// Angle of R0 R1ᵀ from rotation matrices, by atan2.
fn geodesic_by_matrices(r0: &Rotation3<f64>, r1: &Rotation3<f64>) -> f64 {
    rotation_angle(&(r0 * r1.transpose()).into_inner())
}

/// A random unit u and a unit v with arccos(u·v) = deviation.
fn axes_with_deviation(rng: &mut ChaCha8Rng, deviation: f64) -> (Vector3<f64>, Vector3<f64>) {
    let u = random_unit(rng);
    let r = random_unit(rng);
    let perp = (r - u * r.dot(&u)).normalize();
    (u, u * deviation.cos() + perp * deviation.sin())
}

/// An angle reduced to the rotation angle it stands for, in [0, π].
fn wrap(angle: f64) -> f64 {
    let r = angle.rem_euclid(TAU);
    if r > PI { TAU - r } else { r }
}

fn axis(min: f64, max: f64, steps: usize) -> Axis {
    Axis { min, max, steps }
}

// ---- the closed form ----

#[test]
fn grid_matches_the_geodesic_distance_of_explicit_rotations_at_random_grid_points() {
    let mut rng = rng(0x150_e220);
    let mut checked = 0;
    for _ in 0..60 {
        let theta0 = rng.random_range(-2.0 * TAU..2.0 * TAU);
        let (a, b) = (rng.random_range(0.0..PI), rng.random_range(0.0..PI));
        let deviation = axis(a.min(b), a.max(b) + 1e-3, rng.random_range(2..80));
        let (c, d) = (rng.random_range(-TAU..TAU), rng.random_range(-TAU..TAU));
        let difference = axis(c.min(d), c.max(d) + 1e-3, rng.random_range(2..80));
        let grid = iso_error_grid(theta0, &deviation, &difference).unwrap();
        assert_eq!(grid.values.len(), difference.steps);
        for _ in 0..20 {
            let i = rng.random_range(0..difference.steps);
            let j = rng.random_range(0..deviation.steps);
            let (delta, diff) = (grid.deviation[j], grid.difference[i]);
            let value = grid.values[i][j];
            let (u, v) = axes_with_deviation(&mut rng, delta);
            let theta1 = theta0 + diff;
            let by_quat =
                geodesic_by_quaternions(axis_angle_quat(u, theta0), axis_angle_quat(v, theta1));
            assert!(
                (value - by_quat).abs() < 1e-12,
                "θ0={theta0} δ={delta} Δ={diff}: {value} vs {by_quat}"
            );
            let by_matrix = geodesic_by_matrices(
                &Rotation3::from_axis_angle(&Unit::new_unchecked(u), theta0),
                &Rotation3::from_axis_angle(&Unit::new_unchecked(v), theta1),
            );
            assert!(
                (value - by_matrix).abs() < 1e-12,
                "θ0={theta0} δ={delta} Δ={diff}: {value} vs {by_matrix}"
            );
            // The single-point function is the same computation, bit for bit.
            assert_eq!(iso_error(theta0, delta, diff).to_bits(), value.to_bits());
            checked += 1;
        }
    }
    assert_eq!(checked, 1200);
}

#[test]
fn the_distance_reference_vectors_are_reproduced_from_axis_angle_parameters() {
    let data = reference(include_str!("../../../tests/data/distances.json"));
    let quat = |v: &serde_json::Value| -> (f64, Vector3<f64>) {
        let q: Vec<f64> = v
            .as_array()
            .unwrap()
            .iter()
            .map(|x| x.as_f64().unwrap())
            .collect();
        let n = q.iter().map(|x| x * x).sum::<f64>().sqrt();
        let (w, vec) = (q[0] / n, Vector3::new(q[1], q[2], q[3]) / n);
        let angle = 2.0 * vec.norm().atan2(w);
        let axis = if vec.norm() > 0.0 {
            vec.normalize()
        } else {
            Vector3::x()
        };
        (angle, axis)
    };
    let cases = data["cases"].as_array().unwrap();
    assert_eq!(cases.len(), 54);
    for case in cases {
        let label = case["label"].as_str().unwrap();
        let expected = case["expected"]["geodesic"].as_f64().unwrap();
        let (theta0, u) = quat(&case["q1"]);
        let (theta1, v) = quat(&case["q2"]);
        let deviation = u.cross(&v).norm().atan2(u.dot(&v));
        let got = iso_error(theta0, deviation, theta1 - theta0);
        let error = (got - expected).abs();
        if label.starts_with("tiny-vs-identity") {
            assert!(error <= 1e-9 * expected, "{label}: {got} vs {expected}");
        } else if label.starts_with("tiny-vs-random") {
            assert!(error <= 1e-14, "{label}: {got} vs {expected}");
        } else {
            assert!(error <= 1e-12, "{label}: {got} vs {expected}");
        }
    }
}

#[test]
fn the_theta1_zero_row_is_the_constant_theta0_wrapped_into_0_pi() {
    let mut rng = rng(7);
    for _ in 0..500 {
        let theta0 = rng.random_range(-3.0 * PI..3.0 * PI);
        let grid = iso_error_grid(
            theta0,
            &Axis::default_deviation(),
            &axis(-theta0, -theta0 + 1.0, 3),
        )
        .unwrap();
        let row = &grid.values[0];
        assert!(row.iter().all(|v| v.to_bits() == row[0].to_bits()));
        assert!(
            (row[0] - wrap(theta0)).abs() < 4e-15,
            "θ0={theta0}: {}",
            row[0]
        );
    }
    // At random deviations through the single-point function too.
    for _ in 0..2000 {
        let theta0 = rng.random_range(-3.0 * PI..3.0 * PI);
        let deviation = rng.random_range(0.0..=PI);
        let value = iso_error(theta0, deviation, -theta0);
        assert!(
            (value - wrap(theta0)).abs() < 4e-15,
            "θ0={theta0} δ={deviation}"
        );
    }
}

#[test]
fn at_zero_deviation_the_error_is_the_wrapped_angle_difference() {
    let mut rng = rng(8);
    for _ in 0..5000 {
        let theta0 = rng.random_range(-3.0 * PI..3.0 * PI);
        let diff = rng.random_range(-3.0 * PI..3.0 * PI);
        let value = iso_error(theta0, 0.0, diff);
        assert!((value - wrap(diff)).abs() < 4e-15, "θ0={theta0} Δ={diff}");
    }
}

#[test]
fn equal_angles_give_four_arcsin_of_the_half_angle_sines() {
    // θ1 = θ0: cos(Φ6/2) = 1 − 2 (s0 sin(δ/2))², so Φ6 = 4 asin|s0 sin(δ/2)| (wrapped into
    // [0, π]), which is accurate for tiny δ as well.
    let mut rng = rng(9);
    for _ in 0..5000 {
        let theta0 = rng.random_range(-TAU..TAU);
        let deviation = if rng.random_bool(0.5) {
            rng.random_range(0.0..=PI)
        } else {
            10f64.powf(rng.random_range(-14.0..-2.0))
        };
        let expected = wrap(
            4.0 * ((0.5 * theta0).sin() * (0.5 * deviation).sin())
                .abs()
                .asin(),
        );
        let value = iso_error(theta0, deviation, 0.0);
        assert!(
            (value - expected).abs() <= 1e-13 * expected.max(1e-3),
            "θ0={theta0} δ={deviation}: {value} vs {expected}"
        );
    }
}

#[test]
fn the_reflection_through_the_pair_of_lines_of_section_5_1_leaves_the_error_unchanged() {
    // δ = 90° and θ1 = 0 are lines of reflection together: (δ, θ1) → (π − δ, −θ1), i.e.
    // Δ → −2θ0 − Δ.
    let mut rng = rng(10);
    for _ in 0..10_000 {
        let theta0 = rng.random_range(-PI..PI);
        let deviation = rng.random_range(0.0..=PI);
        let diff = rng.random_range(-TAU..TAU);
        let a = iso_error(theta0, deviation, diff);
        let b = iso_error(theta0, PI - deviation, -2.0 * theta0 - diff);
        assert!((a - b).abs() < 1e-14, "θ0={theta0} δ={deviation} Δ={diff}");
    }
}

#[test]
fn tiny_errors_keep_their_relative_accuracy() {
    for theta0 in [
        0.0,
        1e-3,
        0.3,
        40f64.to_radians(),
        2.0,
        PI - 1e-6,
        5.0,
        -2.5,
    ] {
        for tiny in [1e-12, -1e-12, 3.7e-9, 1e-15, 1e-200] {
            let value = iso_error(theta0, 0.0, tiny);
            assert!(
                (value - tiny.abs()).abs() <= 1e-12 * tiny.abs(),
                "θ0={theta0} Δ={tiny}: {value}"
            );
        }
    }
    // The mirror image near δ = π: θ1 = −θ0 + ε about the reversed axis is R0 itself, up
    // to ε. (ε is taken as what −2θ0 + 1e-12 rounds to: the sum is exact by Sterbenz.)
    for theta0 in [0.3, 40f64.to_radians(), 2.0] {
        let diff = -2.0 * theta0 + 1e-12;
        let eps = diff + 2.0 * theta0;
        let value = iso_error(theta0, PI, diff);
        assert!(
            (value - eps).abs() <= 1e-9 * eps,
            "θ0={theta0}: {value} vs {eps}"
        );
    }
}

#[test]
fn errors_near_a_half_turn_keep_their_absolute_accuracy() {
    for theta0 in [0.0, 0.3, 40f64.to_radians(), 2.0, -1.0] {
        for eps in [1e-3, 1e-9, 1e-13, 0.0] {
            let value = iso_error(theta0, 0.0, PI - eps);
            assert!((value - (PI - eps)).abs() <= 1e-15, "θ0={theta0} ε={eps}");
            let value = iso_error(theta0, PI, -2.0 * theta0 + PI - eps);
            assert!((value - (PI - eps)).abs() <= 2e-15, "θ0={theta0} ε={eps}");
        }
    }
    assert!(iso_error(0.0, 0.0, PI) <= PI);
}

#[test]
fn a_deviation_outside_0_pi_means_the_axis_angle_with_the_same_cosine() {
    let mut rng = rng(11);
    for _ in 0..1000 {
        let theta0 = rng.random_range(-PI..PI);
        let diff = rng.random_range(-PI..PI);
        let deviation = rng.random_range(0.0..PI);
        let same = iso_error(theta0, deviation, diff);
        for other in [-deviation, TAU - deviation, deviation + 2.0 * TAU] {
            assert!((iso_error(theta0, other, diff) - same).abs() < 1e-13);
        }
    }
}

// ---- axes and validation ----

#[test]
fn axes_start_and_end_exactly_at_their_bounds_and_increase() {
    let grid = iso_error_grid(0.5, &axis(0.0, PI, 181), &axis(-0.5, PI - 0.5, 7)).unwrap();
    assert_eq!(grid.deviation.len(), 181);
    assert_eq!(grid.deviation[0], 0.0);
    assert_eq!(grid.deviation[180], PI);
    assert_eq!(
        grid.difference,
        linspace(-0.5, PI - 0.5, 7)[..6]
            .iter()
            .copied()
            .chain([PI - 0.5])
            .collect::<Vec<_>>()
    );
    assert!(grid.deviation.windows(2).all(|w| w[0] < w[1]));
    assert!(grid.values.iter().all(|row| row.len() == 181));
    assert!(grid.values.iter().flatten().all(|v| (0.0..=PI).contains(v)));
}

#[test]
fn the_api_defaults_span_0_to_180_degrees_of_deviation_and_theta1() {
    let theta0 = 40f64.to_radians();
    let grid = iso_error_grid(
        theta0,
        &Axis::default_deviation(),
        &Axis::default_difference(theta0),
    )
    .unwrap();
    assert_eq!(grid.deviation.len(), DEFAULT_STEPS);
    assert_eq!(grid.difference.len(), DEFAULT_STEPS);
    assert_eq!(grid.difference[0], -theta0);
    assert!((grid.difference[180] + theta0 - PI).abs() < 1e-15);
}

#[test]
fn a_deviation_of_180_degrees_converted_to_radians_is_accepted() {
    let grid = iso_error_grid(
        1.0,
        &axis(0f64.to_radians(), 180f64.to_radians(), 5),
        &axis(-1.0, 1.0, 5),
    )
    .unwrap();
    assert_eq!(grid.deviation[4], PI);
    let grid = iso_error_grid(1.0, &axis(-1e-13, PI + 1e-13, 5), &axis(-1.0, 1.0, 5)).unwrap();
    assert_eq!((grid.deviation[0], grid.deviation[4]), (0.0, PI));
}

#[test]
fn each_invalid_input_is_reported_at_its_field_with_its_reason() {
    use AxisField::{Max, Min, Steps};
    use ContourField::{Axis as AxisOf, Theta0};
    use GridAxis::{Deviation, Difference};
    let good = axis(0.0, 1.0, 3);
    let err = |theta0: f64, dev: Axis, diff: Axis| iso_error_grid(theta0, &dev, &diff).unwrap_err();
    let cases = [
        (
            err(f64::NAN, good, good),
            at(Theta0, &[]),
            "theta0: must be a finite number",
        ),
        (
            err(2e6, good, good),
            at(Theta0, &[]),
            "theta0: |2000000| rad is more than the 1000000 rad accepted",
        ),
        (
            err(0.0, axis(f64::INFINITY, 1.0, 3), good),
            at(AxisOf(Deviation, Min), &[]),
            "deviation.min: must be a finite number",
        ),
        (
            err(0.0, good, axis(0.0, f64::NAN, 3)),
            at(AxisOf(Difference, Max), &[]),
            "difference.max: must be a finite number",
        ),
        (
            err(0.0, good, axis(f64::NEG_INFINITY, 1.0, 3)),
            at(AxisOf(Difference, Min), &[]),
            "difference.min: must be a finite number",
        ),
        (
            err(0.0, axis(1.0, 1.0, 3), good),
            at(AxisOf(Deviation, Max), &[]),
            "deviation.max: must be greater than min",
        ),
        (
            err(0.0, good, axis(2.0, 1.0, 3)),
            at(AxisOf(Difference, Max), &[]),
            "difference.max: must be greater than min",
        ),
        (
            err(0.0, good, axis(0.0, 1.5e6, 3)),
            at(AxisOf(Difference, Max), &[]),
            "difference.max: |1500000| rad is more than the 1000000 rad accepted",
        ),
        (
            err(0.0, good, axis(1.0, 1.0 + 2.0 * f64::EPSILON, 10)),
            at(AxisOf(Difference, Steps), &[]),
            "difference.steps: the range is too narrow for 10 distinct samples",
        ),
        (
            err(0.0, axis(-0.1, 1.0, 3), good),
            at(AxisOf(Deviation, Min), &[]),
            "deviation.min: an axis deviation must lie in [0, π] radians (0–180°), got -0.1 rad",
        ),
        (
            err(0.0, axis(0.0, 3.2, 3), good),
            at(AxisOf(Deviation, Max), &[]),
            "deviation.max: an axis deviation must lie in [0, π] radians (0–180°), got 3.2 rad",
        ),
    ];
    for (e, location, message) in cases {
        assert_eq!(e.location(), location, "{e:?}");
        assert_eq!(e.to_string(), message);
        assert_eq!(message, format!("{location}: {}", e.reason()));
    }
    for steps in [0, 1, MAX_STEPS + 1] {
        let e = err(0.0, axis(0.0, 1.0, steps), good);
        assert_eq!(
            e,
            ContourError::StepsOutOfRange {
                axis: Deviation,
                steps
            }
        );
        assert_eq!(e.location(), at(AxisOf(Deviation, Steps), &[]));
        assert_eq!(e.reason(), format!("{steps} samples is outside 2..=1000"));
        let e = err(0.0, good, axis(0.0, 1.0, steps));
        assert_eq!(e.location(), at(AxisOf(Difference, Steps), &[]));
    }
    assert_eq!(
        err(0.0, good, axis(-f64::MAX, f64::MAX, 3)),
        ContourError::AngleTooLarge {
            field: AxisOf(Difference, Min),
            value: -f64::MAX
        }
    );
    assert!(iso_error_grid(0.0, &axis(0.0, 1.0, MAX_STEPS), &axis(0.0, 1.0, 2)).is_ok());
    assert!(iso_error_grid(-MAX_ANGLE, &good, &axis(-MAX_ANGLE, MAX_ANGLE, 3)).is_ok());
}

#[test]
fn levels_are_checked_for_count_and_finiteness_with_their_index() {
    assert!(validate_levels(&[0.1, 0.2]).is_ok());
    assert!(validate_levels(&[]).is_ok());
    let e = validate_levels(&[0.1, 0.2, f64::NAN]).unwrap_err();
    assert_eq!(e.location(), at(ContourField::Levels, &[2]));
    assert_eq!(e.to_string(), "levels[2]: must be a finite number");
    let many = vec![0.5; MAX_LEVELS + 1];
    let e = validate_levels(&many).unwrap_err();
    assert_eq!(
        e,
        ContourError::TooManyLevels {
            count: MAX_LEVELS + 1
        }
    );
    assert_eq!(e.location(), at(ContourField::Levels, &[]));
    assert_eq!(e.reason(), "101 levels is more than 100");
}

#[test]
fn default_levels_are_round_degrees_strictly_inside_the_value_range() {
    let full = iso_error_grid(
        40f64.to_radians(),
        &Axis::default_deviation(),
        &Axis::default_difference(40f64.to_radians()),
    )
    .unwrap();
    let (lo, hi) = full.value_range().unwrap();
    assert!(lo < 1e-12 && (hi - PI).abs() < 1e-12);
    let expected: Vec<f64> = (1..=8).map(|k| (20.0 * k as f64).to_radians()).collect();
    assert_eq!(default_levels(&full), expected);

    let grid = IsoErrorGrid {
        deviation: vec![0.0, 1.0],
        difference: vec![0.0, 1.0],
        values: vec![vec![0.0, 45f64.to_radians()], vec![0.1, 0.2]],
    };
    let expected: Vec<f64> = (1..=4).map(|k| (10.0 * k as f64).to_radians()).collect();
    assert_eq!(default_levels(&grid), expected);

    let grid = IsoErrorGrid {
        deviation: vec![0.0, 1.0],
        difference: vec![0.0, 1.0],
        values: vec![vec![1e-6, 2e-6], vec![3e-6, 1.5e-6]],
    };
    let levels = default_levels(&grid);
    assert!((3..=10).contains(&levels.len()), "{levels:?}");
    assert!(levels.iter().all(|l| *l > 1e-6 && *l < 3e-6));
    assert!(levels.windows(2).all(|w| w[0] < w[1]));

    let constant = IsoErrorGrid {
        deviation: vec![0.0, 1.0],
        difference: vec![0.0, 1.0],
        values: vec![vec![0.5; 2]; 2],
    };
    assert!(default_levels(&constant).is_empty());
}
