//! Euler angles for all twelve axis sequences, with scipy's semantics and canonical domains, and
//! Huynh's Φ1 on them (Huynh 2009 §3.2, eq 17).
//!
//! A sequence is three axis letters: upper case is intrinsic (rotations about the moving axes,
//! `"ZYX"`: R = Rz(α) Ry(β) Rx(γ)), lower case extrinsic (rotations about the fixed axes, `"xyz"`:
//! R = Rz(γ) Ry(β) Rx(α)), exactly as `scipy.spatial.transform.Rotation.from_euler`.
//!
//! Conversion to angles follows the quaternion method of Bernardes & Viollet (2022) that scipy's
//! `as_euler` uses, including its canonical domains and its gimbal-lock rule:
//!
//! ```text
//! Tait–Bryan (three different axes):  α, γ ∈ [−π, π],  β ∈ [−π/2, π/2]
//! proper Euler (first = third axis):  α, γ ∈ [−π, π],  β ∈ [0, π]
//! gimbal lock (β within 1e-7 of its end points): the third angle is set to 0
//! ```
//!
//! The middle angle is taken as `2·atan2(‖(c, d)‖, ‖(a, b)‖)` (as scipy ≥ 1.11 does), not by
//! `acos`, so it stays accurate next to the gimbal-lock points.
// Indexing here is over fixed-size 3×3 / 4×4 arrays and constant tables with loop counters and
// internal indices, never with input data (which reaches this module as typed fixed-size
// values): the crate-wide `indexing_slicing` lint is relaxed for this module only.
#![allow(clippy::indexing_slicing)]

use super::distance::{Side, pairs_map};
use super::fastmath::{atan2, atan2_nonneg, multiversion};
use super::rotation::UnitQuat;
use std::f64::consts::{FRAC_PI_2, PI};
use std::fmt;

/// scipy's gimbal-lock threshold on the middle angle (radians): closer than this to 0 or π (to
/// ±π/2 for Tait–Bryan) the first and third axes are treated as aligned.
pub const GIMBAL_LOCK_EPS: f64 = 1e-7;

/// An axis sequence such as `"ZYX"` (intrinsic) or `"xyz"` (extrinsic).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct EulerSequence {
    axes: [usize; 3],
    extrinsic: bool,
}

unknown_name_error!(
    /// Why a string is not an Euler sequence.
    pub struct SequenceError(String),
    "invalid Euler sequence",
    "expected three axis letters from x, y, z, all upper case (intrinsic) or all lower case (extrinsic), no axis twice in a row, e.g. \"ZYX\", \"xyz\", \"ZXZ\""
);

impl std::str::FromStr for EulerSequence {
    type Err = SequenceError;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let err = || SequenceError(s.to_owned());
        let bytes = s.as_bytes();
        let [b0, b1, b2] = <[u8; 3]>::try_from(bytes).map_err(|_| err())?;
        let extrinsic = if [b0, b1, b2].iter().all(u8::is_ascii_lowercase) {
            true
        } else if [b0, b1, b2].iter().all(u8::is_ascii_uppercase) {
            false
        } else {
            return Err(err());
        };
        let axis = |b: u8| match b.to_ascii_lowercase() {
            b'x' => Ok(0),
            b'y' => Ok(1),
            b'z' => Ok(2),
            _ => Err(err()),
        };
        let axes = [axis(b0)?, axis(b1)?, axis(b2)?];
        if axes[0] == axes[1] || axes[1] == axes[2] {
            return Err(err());
        }
        Ok(Self { axes, extrinsic })
    }
}

impl fmt::Display for EulerSequence {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        for a in self.axes {
            let c = [b'x', b'y', b'z'][a] as char;
            let c = if self.extrinsic {
                c
            } else {
                c.to_ascii_uppercase()
            };
            write!(f, "{c}")?;
        }
        Ok(())
    }
}

impl EulerSequence {
    /// Whether the rotations are about the fixed axes (lower case).
    pub fn is_extrinsic(&self) -> bool {
        self.extrinsic
    }

    /// Whether the first and third axes coincide (`"ZXZ"`): proper Euler angles.
    pub fn is_proper(&self) -> bool {
        self.axes[0] == self.axes[2]
    }

    /// The rotation given by the three angles (radians), as scipy's `from_euler`.
    pub fn to_quat(&self, angles: [f64; 3]) -> UnitQuat {
        let elem = |axis: usize, angle: f64| {
            let (s, c) = (0.5 * angle).sin_cos();
            let mut q = [c, 0.0, 0.0, 0.0];
            q[axis + 1] = s;
            q
        };
        let q1 = elem(self.axes[0], angles[0]);
        let q2 = elem(self.axes[1], angles[1]);
        let q3 = elem(self.axes[2], angles[2]);
        use super::rotation::quat_mul;
        let q = if self.extrinsic {
            // R = R3(γ) R2(β) R1(α)
            quat_mul(&quat_mul(&q3, &q2), &q1)
        } else {
            // R = R1(α) R2(β) R3(γ)
            quat_mul(&quat_mul(&q1, &q2), &q3)
        };
        UnitQuat::from_unit_components(q)
    }

    /// The angles of `q` in the canonical domain of the sequence, as scipy's `as_euler`.
    pub fn angles(&self, q: &UnitQuat) -> [f64; 3] {
        angles_with(&self.plan(), q)
    }

    /// [`angles`](Self::angles) of every quaternion of `qs` into `out` (equal lengths), compiled
    /// for AVX2 where the CPU has it; bit-identical to the one-by-one conversion.
    pub fn angles_into(&self, qs: &[UnitQuat], out: &mut [[f64; 3]]) {
        angles_into_plan(&self.plan(), qs, out);
    }

    /// What the conversion needs to know about the sequence, decided once per batch.
    fn plan(&self) -> Plan {
        // The method is written for extrinsic sequences; an intrinsic one is the reversed
        // extrinsic sequence with the angles reversed.
        let seq = if self.extrinsic {
            self.axes
        } else {
            [self.axes[2], self.axes[1], self.axes[0]]
        };
        let (i, j) = (seq[0], seq[1]);
        let proper = seq[0] == seq[2];
        let k = if proper { 3 - i - j } else { seq[2] };
        // +1 for an even permutation of (x, y, z), −1 for an odd one.
        let sign =
            ((i as i64 - j as i64) * (j as i64 - k as i64) * (k as i64 - i as i64) / 2) as f64;
        Plan {
            i,
            j,
            k,
            sign,
            proper,
            extrinsic: self.extrinsic,
        }
    }
}

/// The sequence-dependent constants of the Bernardes–Viollet conversion.
#[derive(Debug, Clone, Copy)]
struct Plan {
    i: usize,
    j: usize,
    k: usize,
    sign: f64,
    proper: bool,
    extrinsic: bool,
}

/// Component `axis` (0, 1, 2) of the vector part, by selects (no indexing), so that a loop over
/// quaternions vectorises.
#[inline(always)]
fn pick(axis: usize, x: f64, y: f64, z: f64) -> f64 {
    if axis == 0 {
        x
    } else if axis == 1 {
        y
    } else {
        z
    }
}

/// `a` wrapped once into [−π, π] (enough for the sums and differences of two angles in
/// [−π, π]).
#[inline(always)]
fn wrap(a: f64) -> f64 {
    if a < -PI {
        a + 2.0 * PI
    } else if a > PI {
        a - 2.0 * PI
    } else {
        a
    }
}

/// The Bernardes–Viollet conversion, written with selects instead of branches.
#[inline(always)]
fn angles_with(p: &Plan, q: &UnitQuat) -> [f64; 3] {
    let [w, x, y, z] = q.wxyz();
    let (vi, vj, vk) = (
        pick(p.i, x, y, z),
        pick(p.j, x, y, z),
        pick(p.k, x, y, z) * p.sign,
    );
    let (a, b, c, d) = if p.proper {
        (w, vi, vj, vk)
    } else {
        (w - vj, vi + vk, vj + w, vk - vi)
    };
    // Unit-quaternion components are at most 2 in size: no overflow without hypot.
    let middle = 2.0 * atan2_nonneg((c * c + d * d).sqrt(), (a * a + b * b).sqrt());
    let locked_at_zero = middle.abs() <= GIMBAL_LOCK_EPS;
    let locked_at_pi = (middle - PI).abs() <= GIMBAL_LOCK_EPS;
    let locked = locked_at_zero || locked_at_pi;
    let half_sum = atan2(b, a);
    let half_diff = atan2(d, c);
    // Gimbal lock: scipy sets the third angle to zero. For an intrinsic sequence the first
    // angle of the reversed sequence is the third of the result.
    let locked_angle = if locked_at_zero {
        2.0 * half_sum
    } else if p.extrinsic {
        -2.0 * half_diff
    } else {
        2.0 * half_diff
    };
    let (first, third) = if !locked {
        (half_sum - half_diff, half_sum + half_diff)
    } else if p.extrinsic {
        (locked_angle, 0.0)
    } else {
        (0.0, locked_angle)
    };
    let (third, middle) = if p.proper {
        (third, middle)
    } else {
        (third * p.sign, middle - FRAC_PI_2)
    };
    let (first, middle, third) = (wrap(first), wrap(middle), wrap(third));
    if p.extrinsic {
        [first, middle, third]
    } else {
        [third, middle, first]
    }
}

#[inline(always)]
fn angles_into_generic(p: &Plan, qs: &[UnitQuat], out: &mut [[f64; 3]]) {
    for (o, q) in out.iter_mut().zip(qs) {
        *o = angles_with(p, q);
    }
}

multiversion! {
    fn angles_into_plan(p: &Plan, qs: &[UnitQuat], out: &mut [[f64; 3]]) => angles_into_generic
}

/// `d(a, b)` of [`angle_difference`] for angles already in [−π, π] (no `fmod`).
#[inline(always)]
fn canonical_angle_difference(a: f64, b: f64) -> f64 {
    let d = (a - b).abs();
    d.min(2.0 * PI - d)
}

#[inline(always)]
fn euler_distances_into_generic(
    a: Side<'_, [f64; 3]>,
    b: Side<'_, [f64; 3]>,
    scale: f64,
    out: &mut [f64],
) {
    pairs_map(a, b, out, |x, y| {
        let d0 = canonical_angle_difference(x[0], y[0]);
        let d1 = canonical_angle_difference(x[1], y[1]);
        let d2 = canonical_angle_difference(x[2], y[2]);
        (d0 * d0 + d1 * d1 + d2 * d2).sqrt() * scale
    });
}

multiversion! {
    /// `out[k] = scale · Φ1(a_k, b_k)` [Huynh09 eq 17] for angles in the canonical domain of
    /// [`EulerSequence::angles`] (each in [−π, π]); equal to [`euler_distance`] there.
    pub fn euler_distances_into(
        a: Side<'_, [f64; 3]>,
        b: Side<'_, [f64; 3]>,
        scale: f64,
        out: &mut [f64],
    ) => euler_distances_into_generic
}

/// The normalised difference of two angles, `d(a, b) = min(|a − b|, 2π − |a − b|)` ∈ [0, π]
/// [Huynh09 eq 17].
pub fn angle_difference(a: f64, b: f64) -> f64 {
    let d = (a - b).abs() % (2.0 * PI);
    d.min(2.0 * PI - d)
}

/// Huynh's Φ1: the Euclidean distance of two triples of Euler angles [Huynh09 eq 17].
///
/// ```text
/// Φ1 = √(d(α₁, α₂)² + d(β₁, β₂)² + d(γ₁, γ₂)²),   range [0, π√3]
/// ```
///
/// It is a metric on SO(3) only on a canonical domain (§3.2): pass angles from
/// [`EulerSequence::angles`].
pub fn euler_distance(a: &[f64; 3], b: &[f64; 3]) -> f64 {
    let d0 = angle_difference(a[0], b[0]);
    let d1 = angle_difference(a[1], b[1]);
    let d2 = angle_difference(a[2], b[2]);
    (d0 * d0 + d1 * d1 + d2 * d2).sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    const ALL_SEQUENCES: [&str; 24] = [
        "XYZ", "XZY", "YXZ", "YZX", "ZXY", "ZYX", "XYX", "XZX", "YXY", "YZY", "ZXZ", "ZYZ", "xyz",
        "xzy", "yxz", "yzx", "zxy", "zyx", "xyx", "xzx", "yxy", "yzy", "zxz", "zyz",
    ];

    fn reference() -> serde_json::Value {
        serde_json::from_str(include_str!("../../tests/data/euler.json")).unwrap()
    }

    fn arr<const N: usize>(v: &serde_json::Value) -> [f64; N] {
        std::array::from_fn(|i| v[i].as_f64().unwrap())
    }

    fn same_rotation(a: &UnitQuat, b: &UnitQuat, tol: f64) -> bool {
        let d: f64 = a
            .wxyz()
            .iter()
            .zip(b.wxyz().iter())
            .map(|(x, y)| x * y)
            .sum();
        1.0 - d.abs() <= tol
    }

    #[test]
    fn every_sequence_spelling_parses_and_bad_ones_do_not() {
        for s in ALL_SEQUENCES {
            let seq: EulerSequence = s.parse().unwrap();
            assert_eq!(seq.to_string(), s);
        }
        for bad in ["", "XY", "XYZW", "xYz", "XXY", "XYY", "abc", "ZYXé"] {
            assert!(bad.parse::<EulerSequence>().is_err(), "{bad}");
        }
    }

    #[test]
    fn conversions_match_scipy_for_all_24_spellings() {
        let r = reference();
        let cases = r["conversions"].as_array().unwrap();
        let mut seen = std::collections::HashSet::new();
        for c in cases {
            let seq: EulerSequence = c["sequence"].as_str().unwrap().parse().unwrap();
            seen.insert(seq.to_string());
            let q = UnitQuat::from_wxyz(arr::<4>(&c["quaternion"])).unwrap();
            let expected = arr::<3>(&c["angles"]);
            let got = seq.angles(&q);
            for k in 0..3 {
                assert!(
                    angle_difference(got[k], expected[k]) < 1e-12,
                    "{seq}: {got:?} vs {expected:?}"
                );
            }
            let back = seq.to_quat(expected);
            assert!(same_rotation(&back, &q, 1e-15), "{seq}");
        }
        assert_eq!(seen.len(), 24);
    }

    #[test]
    fn phi1_matches_scipy_angles_and_eq_17() {
        let r = reference();
        for c in r["phi1"].as_array().unwrap() {
            let seq: EulerSequence = c["sequence"].as_str().unwrap().parse().unwrap();
            let q1 = UnitQuat::from_wxyz(arr::<4>(&c["q1"])).unwrap();
            let q2 = UnitQuat::from_wxyz(arr::<4>(&c["q2"])).unwrap();
            let d = euler_distance(&seq.angles(&q1), &seq.angles(&q2));
            let e = c["euler_distance"].as_f64().unwrap();
            assert!((d - e).abs() < 1e-12, "{seq}: {d} vs {e}");
        }
    }

    #[test]
    fn angles_round_trip_and_stay_in_the_canonical_domain_for_every_sequence() {
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        for s in ALL_SEQUENCES {
            let seq: EulerSequence = s.parse().unwrap();
            for _ in 0..500 {
                let q: [f64; 4] = std::array::from_fn(|_| rng.random_range(-1.0..1.0));
                let Ok(q) = UnitQuat::from_wxyz(q) else {
                    continue;
                };
                let a = seq.angles(&q);
                assert!(a[0].abs() <= PI && a[2].abs() <= PI);
                if seq.is_proper() {
                    assert!((0.0..=PI).contains(&a[1]));
                } else {
                    assert!(a[1].abs() <= FRAC_PI_2);
                }
                assert!(same_rotation(&seq.to_quat(a), &q, 2e-15), "{s}");
            }
        }
    }

    #[test]
    fn gimbal_lock_sets_the_third_angle_to_zero_and_keeps_the_rotation() {
        for s in ALL_SEQUENCES {
            let seq: EulerSequence = s.parse().unwrap();
            let locks = if seq.is_proper() {
                [0.0, PI]
            } else {
                [FRAC_PI_2, -FRAC_PI_2]
            };
            for beta in locks {
                let q = seq.to_quat([0.3, beta, -0.4]);
                let a = seq.angles(&q);
                assert_eq!(a[2], 0.0, "{s}");
                assert!((a[1] - beta).abs() < 1e-7, "{s}");
                assert!(same_rotation(&seq.to_quat(a), &q, 1e-14), "{s} {a:?}");
            }
        }
    }

    #[test]
    fn known_values_intrinsic_and_extrinsic_are_reversed_compositions() {
        // Intrinsic ZYX (yaw, pitch, roll) equals extrinsic xyz with the angles reversed.
        let zyx: EulerSequence = "ZYX".parse().unwrap();
        let xyz: EulerSequence = "xyz".parse().unwrap();
        let q1 = zyx.to_quat([0.1, 0.2, 0.3]);
        let q2 = xyz.to_quat([0.3, 0.2, 0.1]);
        assert!(same_rotation(&q1, &q2, 1e-16));
        // A quarter turn about z, as every sequence containing z sees it.
        let z: EulerSequence = "zyx".parse().unwrap();
        let q = z.to_quat([FRAC_PI_2, 0.0, 0.0]);
        let m = q.to_matrix();
        assert!((m[(0, 1)] + 1.0).abs() < 1e-16 && (m[(1, 0)] - 1.0).abs() < 1e-16);
    }

    #[test]
    fn batch_conversion_and_phi1_kernel_equal_the_one_by_one_functions_bit_for_bit() {
        let mut rng = ChaCha8Rng::seed_from_u64(9);
        for s in ALL_SEQUENCES {
            let seq: EulerSequence = s.parse().unwrap();
            let mut qs: Vec<UnitQuat> = (0..203)
                .filter_map(|_| {
                    let q: [f64; 4] = std::array::from_fn(|_| rng.random_range(-1.0..1.0));
                    UnitQuat::from_wxyz(q).ok()
                })
                .collect();
            // Gimbal-locked rotations of both kinds, and the identity, inside the batch.
            let locks = if seq.is_proper() {
                [0.0, PI]
            } else {
                [FRAC_PI_2, -FRAC_PI_2]
            };
            qs.extend(locks.map(|beta| seq.to_quat([0.3, beta, -0.4])));
            qs.push(UnitQuat::IDENTITY);
            let mut batch = vec![[0.0; 3]; qs.len()];
            seq.angles_into(&qs, &mut batch);
            for (q, got) in qs.iter().zip(&batch) {
                let want = seq.angles(q);
                assert_eq!(got.map(f64::to_bits), want.map(f64::to_bits), "{s}");
            }
            let mut phi1 = vec![0.0; qs.len() - 1];
            euler_distances_into(
                Side::Each(&batch[1..]),
                Side::Each(&batch[..qs.len() - 1]),
                1.0,
                &mut phi1,
            );
            for (k, got) in phi1.iter().enumerate() {
                let want = euler_distance(&batch[k + 1], &batch[k]);
                assert!(
                    (got - want).abs() <= 4.0 * f64::EPSILON * want.max(1.0),
                    "{s}"
                );
            }
        }
    }

    #[test]
    fn phi1_differences_wrap_around_two_pi() {
        assert!((angle_difference(PI - 0.1, -PI + 0.1) - 0.2).abs() < 1e-15);
        assert!(
            (euler_distance(&[PI, 0.0, 0.0], &[-PI, 0.0, 0.0])).abs() < 1e-15,
            "±π are the same angle"
        );
        assert!((euler_distance(&[0.0; 3], &[PI, FRAC_PI_2, PI]) - 1.5 * PI).abs() < 1e-12);
    }
}
