//! The six distance functions Φ1–Φ6 of Huynh 2009 (eqs 17–23), their catalog (Table 1, §4) and
//! accurate batch kernels for them.
//!
//! Φ2–Φ6 are all functions of one number, the half-angle h ∈ [0, π/2] of the relative rotation
//! q₁* q₂ (Φ3 itself, [Huynh09 eq 19]), by the functional relations of §4.2. The kernels compute
//! h from the quaternions as given (any non-zero length, not normalised first), as the pair
//! (sin, cos) = n₁n₂ (sin h, cos h) of [`sine_cosine`], σ = sign(q₁·q₂), d = q₁ − σq₂:
//!
//! ```text
//! n₁n₂ cos h = |q₁·q₂|,   n₁n₂ sin h = ‖q₁ ∧ d‖                  (n = ‖q‖)
//! Φ2 = 2 sin(h/2) = √(2(1 − cos h))  = min ‖q̂₁ ∓ q̂₂‖             [Huynh09 eq 18, eq 31]
//! Φ3 = h  = atan2(sin, cos)          = arccos|q̂₁·q̂₂|            [Huynh09 eq 19]
//! Φ4 = 1 − cos h = sin²h/(1 + cos h) = 1 − |q̂₁·q̂₂|              [Huynh09 eq 20, eq 32]
//! Φ5 = 2√2 sin h                     = ‖I − R₁R₂ᵀ‖_F             [Huynh09 eq 21, eqs 27, 33]
//! Φ6 = 2h = 2 atan2(sin, cos)        = ‖log(R₁R₂ᵀ)‖              [Huynh09 eq 23, eq 34]
//! ```
//!
//! This avoids the cancellation of `1 − |q₁·q₂|` and of `acos` near 1: Φ4 of two rotations
//! 1e-12 rad apart is 1.25e-25, exact, where the direct formula gives 0. The components of
//! d are exact differences for nearby quaternions (Sterbenz) and the wedge is formed from them,
//! and no input is divided by its float norm (which moves every component by up to an ulp, a
//! 1e-4 part of a 5e-13 difference): the tiny-angle values keep full relative accuracy against
//! any reference, for unit inputs and for inputs of one common length. Only Φ3 and Φ6 need a
//! transcendental, the branch-free [`fastmath::atan2_nonneg`], and the batch kernels
//! ([`metric_into`], [`chords_into`]) are compiled for AVX2 where the CPU has it.

use super::euler::euler_distance;
use super::fastmath::{self, multiversion};
use super::rotation::UnitQuat;
use std::f64::consts::{FRAC_PI_2, PI, SQRT_2};
use std::fmt;

/// One of Huynh's six distance functions.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Metric {
    /// Φ1, Euclidean distance of Euler angles [Huynh09 eq 17].
    Euler,
    /// Φ2, norm of the difference of quaternions [Huynh09 eq 18].
    QuaternionDifference,
    /// Φ3, angle of the inner product of unit quaternions [Huynh09 eq 19].
    QuaternionAngle,
    /// Φ4, one minus the inner product of unit quaternions [Huynh09 eq 20].
    QuaternionInner,
    /// Φ5, deviation from the identity matrix [Huynh09 eq 21].
    Frobenius,
    /// Φ6, geodesic on SO(3) [Huynh09 eq 23].
    Geodesic,
}

/// A metric name that is neither a name nor an alias.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct UnknownMetric(pub String);

/// "unknown metric "x": expected one of euler, …, geodesic, their aliases phi1…phi6, or "all"",
/// the names listed from [`Metric::ALL`].
impl fmt::Display for UnknownMetric {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "unknown metric {:?}: expected one of ", self.0)?;
        for metric in Metric::ALL {
            write!(f, "{}, ", metric.name())?;
        }
        f.write_str("their aliases phi1…phi6, or \"all\"")
    }
}

impl std::error::Error for UnknownMetric {}

/// The catalog entry of a metric: Huynh's analysis as data (§3, §4, Table 1).
#[derive(Debug, Clone, PartialEq)]
pub struct MetricInfo {
    /// The metric (its name and alias: [`Metric::name`], [`Metric::alias`]).
    pub metric: Metric,
    /// Huynh's symbol.
    pub symbol: &'static str,
    /// The defining equation in Huynh 2009.
    pub equation: &'static str,
    /// The definition, in Unicode.
    pub formula: &'static str,
    /// The range: smallest value.
    pub range_min: f64,
    /// The range: largest value (in radians for angle-valued metrics).
    pub range_max: f64,
    /// The range as Huynh writes it.
    pub range_text: &'static str,
    /// `"radian"` (converted to degrees with `"degrees": true`) or `"dimensionless"`.
    pub unit: &'static str,
    /// Whether it is a metric on SO(3) (Φ1 only on its canonical domain).
    pub metric_on_so3: bool,
    /// Whether it is left and right invariant (Huynh Theorem 2, §4.2).
    pub bi_invariant: bool,
    /// The metrics it is boundedly equivalent to (§4.1, eqs 28–30).
    pub boundedly_equivalent_to: &'static [Metric],
    /// The functional relation to Φ3 (§4.2, eqs 31–34).
    pub relation_to_phi3: &'static str,
    /// Operation counts from Huynh Table 1 (Φ1 is not in the table).
    pub cost: &'static [&'static str],
    /// A remark on the metric.
    pub note: &'static str,
}

const BOUNDEDLY_EQUIVALENT_GROUP: [Metric; 4] = [
    Metric::QuaternionDifference,
    Metric::QuaternionAngle,
    Metric::Frobenius,
    Metric::Geodesic,
];

impl Metric {
    /// All six, in Huynh's order Φ1 … Φ6.
    pub const ALL: [Metric; 6] = [
        Metric::Euler,
        Metric::QuaternionDifference,
        Metric::QuaternionAngle,
        Metric::QuaternionInner,
        Metric::Frobenius,
        Metric::Geodesic,
    ];

    /// Parses a name or an alias (case-sensitive).
    ///
    /// # Errors
    /// [`UnknownMetric`] for anything else.
    pub fn parse(s: &str) -> Result<Self, UnknownMetric> {
        Metric::ALL
            .into_iter()
            .find(|m| m.name() == s || m.alias() == s)
            .ok_or_else(|| UnknownMetric(s.to_owned()))
    }

    /// The metric's name (`quaternion_angle`, …).
    pub fn name(self) -> &'static str {
        match self {
            Metric::Euler => "euler",
            Metric::QuaternionDifference => "quaternion_difference",
            Metric::QuaternionAngle => "quaternion_angle",
            Metric::QuaternionInner => "quaternion_inner",
            Metric::Frobenius => "frobenius",
            Metric::Geodesic => "geodesic",
        }
    }

    /// The alias `phi1` … `phi6`.
    pub fn alias(self) -> &'static str {
        match self {
            Metric::Euler => "phi1",
            Metric::QuaternionDifference => "phi2",
            Metric::QuaternionAngle => "phi3",
            Metric::QuaternionInner => "phi4",
            Metric::Frobenius => "phi5",
            Metric::Geodesic => "phi6",
        }
    }

    /// Whether the value is an angle (converted by `"degrees": true`).
    pub fn is_angle(self) -> bool {
        matches!(
            self,
            Metric::Euler | Metric::QuaternionAngle | Metric::Geodesic
        )
    }

    /// The value of Φ2–Φ6 from the half-angle h ∈ [0, π/2] of the relative rotation.
    /// Φ1 is not a function of h (it depends on the Euler representation) and gives NaN here:
    /// use [`euler_distance`].
    #[inline]
    pub fn from_half_angle(self, h: f64) -> f64 {
        match self {
            Metric::Euler => f64::NAN,
            // [Huynh09 eq 31]: √(2(1 − cos h)) = 2 sin(h/2)
            Metric::QuaternionDifference => 2.0 * (0.5 * h).sin(),
            // [Huynh09 eq 19]
            Metric::QuaternionAngle => h,
            // [Huynh09 eq 32]: 1 − cos h = 2 sin²(h/2), no cancellation
            Metric::QuaternionInner => {
                let s = (0.5 * h).sin();
                2.0 * s * s
            }
            // [Huynh09 eq 33]
            Metric::Frobenius => 2.0 * SQRT_2 * h.sin(),
            // [Huynh09 eq 34]
            Metric::Geodesic => 2.0 * h,
        }
    }

    /// The value of Φ2–Φ6 from (n₁n₂ sin h, n₁n₂ cos h) of a pair ([`sine_cosine`]; any common
    /// positive factor drops out), by the relations of the module documentation. Φ1 gives NaN
    /// here: use [`euler_distance`].
    #[inline(always)]
    pub fn from_sine_cosine(self, sin: f64, cos: f64) -> f64 {
        // r = n₁n₂, and 1 − cos h = sin²h / (1 + cos h), without cancellation.
        let r = || (sin * sin + cos * cos).sqrt();
        let one_minus_cos = || {
            let r = r();
            sin * sin / (r * (r + cos))
        };
        match self {
            Metric::Euler => f64::NAN,
            // [Huynh09 eqs 18, 31]: d = 2 sin(h/2) = √(2(1 − cos h))
            Metric::QuaternionDifference => (2.0 * one_minus_cos()).sqrt(),
            // [Huynh09 eq 19]
            Metric::QuaternionAngle => fastmath::atan2_nonneg(sin, cos),
            // [Huynh09 eqs 20, 32]: 1 − |q₁·q₂| = 1 − cos h
            Metric::QuaternionInner => one_minus_cos(),
            // [Huynh09 eqs 21, 33]: 2√2 sin h
            Metric::Frobenius => 2.0 * SQRT_2 * (sin / r()),
            // [Huynh09 eqs 23, 34]: 2h
            Metric::Geodesic => 2.0 * fastmath::atan2_nonneg(sin, cos),
        }
    }

    /// The catalog entry.
    pub fn info(self) -> MetricInfo {
        let none: &'static [Metric] = &[];
        match self {
            Metric::Euler => MetricInfo {
                metric: self,
                symbol: "Φ1",
                equation: "eq 17",
                formula: "√(d(α₁,α₂)² + d(β₁,β₂)² + d(γ₁,γ₂)²), d(a,b) = min(|a−b|, 2π−|a−b|)",
                range_min: 0.0,
                range_max: PI * 1.732_050_807_568_877_2,
                range_text: "[0, π√3]",
                unit: "radian",
                metric_on_so3: true,
                bi_invariant: false,
                boundedly_equivalent_to: none,
                relation_to_phi3: "none: depends on the Euler representation, not only on R₁R₂ᵀ",
                cost: &[
                    "not in Table 1: two conversions to Euler angles, 3 angle differences, 3 multiplications, 1 square root",
                ],
                note: "a metric on SO(3) only on a canonical domain of the angles (§3.2); here the canonical domain of `euler_sequence` (scipy's as_euler). Nearby rotations can be far apart in Φ1 (§4).",
            },
            Metric::QuaternionDifference => MetricInfo {
                metric: self,
                symbol: "Φ2",
                equation: "eq 18",
                formula: "min(‖q₁ − q₂‖, ‖q₁ + q₂‖)",
                range_min: 0.0,
                range_max: SQRT_2,
                range_text: "[0, √2]",
                unit: "dimensionless",
                metric_on_so3: true,
                bi_invariant: true,
                boundedly_equivalent_to: &BOUNDEDLY_EQUIVALENT_GROUP,
                relation_to_phi3: "Φ2 = h₃₂(Φ3) = √(2(1 − cos Φ3)) (eq 31)",
                cost: &["8 multiplications", "1 comparison"],
                note: "a pseudometric on unit quaternions, a metric on SO(3)",
            },
            Metric::QuaternionAngle => MetricInfo {
                metric: self,
                symbol: "Φ3",
                equation: "eq 19",
                formula: "arccos |q₁·q₂|",
                range_min: 0.0,
                range_max: FRAC_PI_2,
                range_text: "[0, π/2]",
                unit: "radian",
                metric_on_so3: true,
                bi_invariant: true,
                boundedly_equivalent_to: &BOUNDEDLY_EQUIVALENT_GROUP,
                relation_to_phi3: "Φ3 (the reference of eqs 31–34)",
                cost: &["4 multiplications", "1 arccos", "1 comparison"],
                note: "half the rotation angle of R₁R₂ᵀ; computed here by atan2 of the parts of q₁*q₂, not arccos",
            },
            Metric::QuaternionInner => MetricInfo {
                metric: self,
                symbol: "Φ4",
                equation: "eq 20",
                formula: "1 − |q₁·q₂|",
                range_min: 0.0,
                range_max: 1.0,
                range_text: "[0, 1]",
                unit: "dimensionless",
                metric_on_so3: false,
                bi_invariant: true,
                boundedly_equivalent_to: none,
                relation_to_phi3: "Φ4 = h₃₄(Φ3) = 1 − cos Φ3 (eq 32)",
                cost: &["4 multiplications", "1 comparison"],
                note: "not boundedly equivalent to any other metric: it vanishes quadratically near the identity (eq 29). Huynh (§4) calls all six metrics, but Φ4 fails the triangle inequality: for rotations by 0, x and 2x about one axis, Φ4 = 1 − cos x against 2(1 − cos(x/2)) ≈ x²/2 against x²/4 (see the test `phi4_fails_the_triangle_inequality`); it is a distance function that respects the topology of SO(3), not a metric",
            },
            Metric::Frobenius => MetricInfo {
                metric: self,
                symbol: "Φ5",
                equation: "eq 21",
                formula: "‖I − R₁R₂ᵀ‖_F",
                range_min: 0.0,
                range_max: 2.0 * SQRT_2,
                range_text: "[0, 2√2]",
                unit: "dimensionless",
                metric_on_so3: true,
                bi_invariant: true,
                boundedly_equivalent_to: &BOUNDEDLY_EQUIVALENT_GROUP,
                relation_to_phi3: "Φ5 = h₃₅(Φ3) = 2√2 sin Φ3 (eq 33)",
                cost: &[
                    "36 multiplications, 1 square root (matrices)",
                    "7 multiplications, 1 square root (quaternions, eq 27)",
                ],
                note: "the most expensive on matrices (Table 1); equal to 2√(2(1 − |q₁·q₂|²)) (eq 27)",
            },
            Metric::Geodesic => MetricInfo {
                metric: self,
                symbol: "Φ6",
                equation: "eq 23",
                formula: "‖log(R₁R₂ᵀ)‖",
                range_min: 0.0,
                range_max: PI,
                range_text: "[0, π]",
                unit: "radian",
                metric_on_so3: true,
                bi_invariant: true,
                boundedly_equivalent_to: &BOUNDEDLY_EQUIVALENT_GROUP,
                relation_to_phi3: "Φ6 = h₃₆(Φ3) = 2 Φ3 (eq 34)",
                cost: &[
                    "30 multiplications, 1 square root, 1 arccos (matrices)",
                    "4 multiplications, 1 arccos, 1 comparison (quaternions, as Φ3)",
                ],
                note: "the rotation angle of R₁R₂ᵀ; the maximum angle between R₁p and R₂p over unit p (Theorem 1)",
            },
        }
    }
}

/// The squared chords (d², s²) = (‖q̂₁ − σq̂₂‖², ‖q̂₁ + σq̂₂‖²) of the normalised pair q̂ = q/‖q‖,
/// σ = sign(q₁·q₂), so that d ≤ s and d² + s² = 4 [Huynh09 eq 18], from quaternions of any
/// non-zero length (from [`sine_cosine`], which the kernels use directly).
#[inline(always)]
pub fn chords(q1: &[f64; 4], q2: &[f64; 4]) -> (f64, f64) {
    let (sin, cos) = sine_cosine(q1, q2);
    let r = (sin * sin + cos * cos).sqrt();
    // [Huynh09 eq 31]: d² = 2(1 − cos h) = 2 sin²h / (1 + cos h), without cancellation.
    let d2 = 2.0 * sin * sin / (r * (r + cos));
    (d2, 2.0 * (r + cos) / r)
}

/// (n₁n₂ sin h, n₁n₂ cos h) for the half-angle h ∈ [0, π/2] of the relative rotation q̂₁* q̂₂
/// (Φ3, [Huynh09 eq 19]), n = ‖q‖, from quaternions of any non-zero length (scalar first, or
/// both in one order: h does not depend on it) that the fast kernels take as they are (of one
/// scale, neither tiny nor huge: [`fast_pair`]; [`sine_cosine_robust`] takes any pair). Every
/// metric follows from this pair ([`Metric::from_sine_cosine`]); the common factor n₁n₂ drops
/// out.
///
/// h is the angle between q₁ and σq₂ (σ = sign(q₁·q₂)) in R⁴, so
///
/// ```text
/// n₁n₂ cos h = |q₁·q₂|,   n₁n₂ sin h = ‖q₁ ∧ q₂‖ = ‖q₁ ∧ d‖,   d = q₁ − σq₂
/// ```
///
/// The components q₁ᵢdⱼ − q₁ⱼdᵢ of the wedge are formed from the exact differences d of nearby
/// quaternions of one scale (Sterbenz), so two rotations 1e-12 rad apart keep h to a few ulps
/// whatever the reference and whatever the inputs' common length: no input is divided by its
/// float norm, which would move every component by up to an ulp — a 1e-4 part of their 5e-13
/// difference — and no cosine near 1 is inverted. (Inputs of different lengths lose what their
/// radial difference carries: for q₁ = 2q₂ the exact d = q₂ is radial, and its wedge with q₁ is
/// rounded at ε‖q₂‖².)
#[inline(always)]
pub fn sine_cosine(q1: &[f64; 4], q2: &[f64; 4]) -> (f64, f64) {
    let [w1, x1, y1, z1] = *q1;
    let [w2, x2, y2, z2] = *q2;
    let dot = w1 * w2 + x1 * x2 + y1 * y2 + z1 * z2;
    let sigma = dot.signum();
    let (dw, dx, dy, dz) = (
        w1 - sigma * w2,
        x1 - sigma * x2,
        y1 - sigma * y2,
        z1 - sigma * z2,
    );
    let (a, b, c) = (w1 * dx - x1 * dw, w1 * dy - y1 * dw, w1 * dz - z1 * dw);
    let (e, f, g) = (x1 * dy - y1 * dx, x1 * dz - z1 * dx, y1 * dz - z1 * dy);
    let wedge = (a * a + b * b + c * c + e * e + f * f + g * g).sqrt();
    (wedge, dot.abs())
}

/// [`sine_cosine`] for any two finite non-zero quaternions, scaled exactly by powers of two
/// first: q₂ to q₁'s scale when their largest components differ by more than a factor of four
/// (else a pair of nearly equal quaternions would lose its exact differences), then both to a
/// largest component of q₁ in [1, 2). The kernels' slow path, for the rare pairs that the fast
/// one cannot take as they are ([`metric_into`] says when).
pub fn sine_cosine_robust(q1: &[f64; 4], q2: &[f64; 4]) -> (f64, f64) {
    let (e1, e2) = (max_exponent(q1), max_exponent(q2));
    let k2 = if (e1 - e2).abs() >= 2 { e1 - e2 } else { 0 };
    let q1 = scaled(q1, -e1);
    let q2 = scaled(q2, k2 - e1);
    sine_cosine(&q1, &q2)
}

/// The binary exponent of the largest component (subnormals included: their exponent as if
/// normalised); 0 for a zero or non-finite quaternion.
fn max_exponent(q: &[f64; 4]) -> i32 {
    let max = q.iter().fold(0.0_f64, |m, c| m.max(c.abs()));
    if !(max.is_finite() && max > 0.0) {
        return 0;
    }
    if max < f64::MIN_POSITIVE {
        return max_exponent(&q.map(|c| c * power_of_two(600))) - 600;
    }
    ((max.to_bits() >> 52) & 0x7ff) as i32 - 1023
}

/// `q` times 2ᵏ, exactly (but for components that fall into the subnormals), for any k a pair
/// of finite quaternions asks for.
fn scaled(q: &[f64; 4], k: i32) -> [f64; 4] {
    let (a, b) = (k / 2, k - k / 2);
    q.map(|c| c * power_of_two(a) * power_of_two(b))
}

/// 2ᵏ for |k| ≤ 1022, exactly.
fn power_of_two(k: i32) -> f64 {
    f64::from_bits(((1023 + k.clamp(-1022, 1023)) as u64) << 52)
}

/// The half-angle h ∈ [0, π/2] of the relative rotation q₁* q₂: Φ3 [Huynh09 eq 19], computed as
/// 2 atan2(d, s) of the chords.
#[inline]
pub fn relative_half_angle(q1: &UnitQuat, q2: &UnitQuat) -> f64 {
    let (sin, cos) = sine_cosine(q1.wxyz_ref(), q2.wxyz_ref());
    Metric::QuaternionAngle.from_sine_cosine(sin, cos)
}

/// One side of a batch of pairs: a slice walked along the output, or one item repeated
/// (broadcast).
#[derive(Debug, Clone, Copy)]
pub enum Side<'a, T> {
    /// The k-th output uses the k-th item.
    Each(&'a [T]),
    /// Every output uses this item.
    One(&'a T),
}

/// [`pairs_map`] over quaternion pairs, and whether every pair was one the fast kernels take as
/// it is ([`fast_pair`]); a mask in a local, so that the loop still vectorises.
#[inline(always)]
fn quat_pairs_map<R: Copy, F: Fn(&[f64; 4], &[f64; 4]) -> R>(
    a: Side<'_, [f64; 4]>,
    b: Side<'_, [f64; 4]>,
    out: &mut [R],
    f: F,
) -> bool {
    let mut bad = 0u64;
    let mut each = |o: &mut R, x: &[f64; 4], y: &[f64; 4]| {
        *o = f(x, y);
        bad |= u64::from(!fast_pair(x, y));
    };
    match (a, b) {
        (Side::Each(a), Side::Each(b)) => {
            for ((o, x), y) in out.iter_mut().zip(a).zip(b) {
                each(o, x, y);
            }
        }
        (Side::One(x), Side::Each(b)) => {
            for (o, y) in out.iter_mut().zip(b) {
                each(o, x, y);
            }
        }
        (Side::Each(a), Side::One(y)) => {
            for (o, x) in out.iter_mut().zip(a) {
                each(o, x, y);
            }
        }
        (Side::One(x), Side::One(y)) => {
            if let Some((first, rest)) = out.split_first_mut() {
                each(first, x, y);
                let v = *first;
                rest.fill(v);
            }
        }
    }
    bad == 0
}

/// Whether [`sine_cosine`] takes the pair as it is: both squared norms within
/// [`SQUARED_NORMS`] (so that every product and square it forms is a normal double, also sin²h
/// down to h = 2⁻⁴⁰ rad; zero, NaN and infinite inputs fail), and within a factor of sixteen of
/// each other (quaternions of one scale: the differences q₁ − σq₂ carry the angle).
#[inline(always)]
fn fast_pair(q1: &[f64; 4], q2: &[f64; 4]) -> bool {
    let a2 = q1[0] * q1[0] + q1[1] * q1[1] + q1[2] * q1[2] + q1[3] * q1[3];
    let b2 = q2[0] * q2[0] + q2[1] * q2[1] + q2[2] * q2[2] + q2[3] * q2[3];
    let (lo, hi) = SQUARED_NORMS;
    (a2 >= lo) & (a2 <= hi) & (b2 >= lo) & (b2 <= hi) & (a2 <= 16.0 * b2) & (b2 <= 16.0 * a2)
}

/// The squared norms [`fast_pair`] lets through, 2⁻⁴⁰⁰ to 2⁴⁰⁰ (quaternions whose largest
/// components lie between about 1e-60 and 1e60).
const SQUARED_NORMS: (f64, f64) = (
    f64::from_bits((1023 - 400) << 52),
    f64::from_bits((1023 + 400) << 52),
);

/// `out[k] = f(a_k, b_k)` for every k of `out` (a slice side shorter than `out` leaves the rest
/// untouched; callers pass equal lengths).
#[inline(always)]
pub(crate) fn pairs_map<T, U, R: Copy, F: Fn(&T, &U) -> R>(
    a: Side<'_, T>,
    b: Side<'_, U>,
    out: &mut [R],
    f: F,
) {
    match (a, b) {
        (Side::Each(a), Side::Each(b)) => {
            for ((o, x), y) in out.iter_mut().zip(a).zip(b) {
                *o = f(x, y);
            }
        }
        (Side::One(x), Side::Each(b)) => {
            for (o, y) in out.iter_mut().zip(b) {
                *o = f(x, y);
            }
        }
        (Side::Each(a), Side::One(y)) => {
            for (o, x) in out.iter_mut().zip(a) {
                *o = f(x, y);
            }
        }
        (Side::One(x), Side::One(y)) => out.fill(f(x, y)),
    }
}

/// Runs `$body` with `$m` bound to `$metric` as a constant, one copy per Φ2–Φ6, so that each
/// kernel loop is compiled for one metric (no per-item `match`); Φ1 fills `$out` with NaN.
macro_rules! for_quaternion_metric {
    ($metric:expr, $out:expr, |$m:ident| $body:expr) => {
        for_quaternion_metric!(@each $metric, $out, $m, $body;
            QuaternionDifference QuaternionAngle QuaternionInner Frobenius Geodesic)
    };
    (@each $metric:expr, $out:expr, $m:ident, $body:expr; $($variant:ident)*) => {
        match $metric {
            Metric::Euler => $out.fill(f64::NAN),
            $(Metric::$variant => {
                // A constant, not a local: the metric's `match` in `from_sine_cosine` is then folded
                // at compile time and each loop vectorises (a local captured by the closure was
                // not always folded: 3× slower Φ3/Φ6 kernels).
                #[allow(non_upper_case_globals)]
                const $m: Metric = Metric::$variant;
                $body
            })*
        }
    };
}

#[inline(always)]
fn metric_into_generic(
    metric: Metric,
    a: Side<'_, [f64; 4]>,
    b: Side<'_, [f64; 4]>,
    scale: f64,
    out: &mut [f64],
) -> bool {
    let mut fine = true;
    for_quaternion_metric!(metric, out, |m| fine = quat_pairs_map(a, b, out, |x, y| {
        let (sin, cos) = sine_cosine(x, y);
        m.from_sine_cosine(sin, cos) * scale
    }));
    fine
}

multiversion! {
    /// `out[k] = scale · metric(a_k, b_k)` for Φ2–Φ6 (Φ1 fills NaN and reads nothing: see
    /// [`super::euler::EulerSequence::angles_into`] and [`super::euler::euler_distances_into`]),
    /// and whether every pair was one the fast kernel takes as it is (else the values of some
    /// pairs are meaningless: zero, NaN or infinite inputs, or inputs of very different or
    /// extreme lengths; [`metric_into_robust`] gives every finite non-zero pair its value).
    pub fn metric_into(
        metric: Metric,
        a: Side<'_, [f64; 4]>,
        b: Side<'_, [f64; 4]>,
        scale: f64,
        out: &mut [f64],
    ) -> bool => metric_into_generic
}

#[inline(always)]
fn chords_into_generic(a: Side<'_, [f64; 4]>, b: Side<'_, [f64; 4]>, out: &mut [[f64; 2]]) -> bool {
    quat_pairs_map(a, b, out, |x, y| {
        let (sin, cos) = sine_cosine(x, y);
        [sin, cos]
    })
}

multiversion! {
    /// `out[k] = [n₁n₂ sin h, n₁n₂ cos h]` of (a_k, b_k) ([`sine_cosine`]), for several metrics
    /// of one batch ([`metric_from_chords_into`]), and whether every pair was one the fast
    /// kernel takes as it is (as [`metric_into`]).
    pub fn chords_into(a: Side<'_, [f64; 4]>, b: Side<'_, [f64; 4]>, out: &mut [[f64; 2]])
        -> bool => chords_into_generic
}

/// [`metric_into`] for any pairs of finite non-zero quaternions, by [`sine_cosine_robust`]: the
/// slow path for a batch the fast kernel did not take.
pub fn metric_into_robust(
    metric: Metric,
    a: Side<'_, [f64; 4]>,
    b: Side<'_, [f64; 4]>,
    scale: f64,
    out: &mut [f64],
) {
    pairs_map(a, b, out, |x, y| {
        let (sin, cos) = sine_cosine_robust(x, y);
        metric.from_sine_cosine(sin, cos) * scale
    });
}

/// [`chords_into`] for any pairs of finite non-zero quaternions, by [`sine_cosine_robust`].
pub fn chords_into_robust(a: Side<'_, [f64; 4]>, b: Side<'_, [f64; 4]>, out: &mut [[f64; 2]]) {
    pairs_map(a, b, out, |x, y| {
        let (sin, cos) = sine_cosine_robust(x, y);
        [sin, cos]
    });
}

#[inline(always)]
fn metric_from_chords_into_generic(
    metric: Metric,
    chords: &[[f64; 2]],
    scale: f64,
    out: &mut [f64],
) {
    for_quaternion_metric!(
        metric,
        out,
        |m| for (o, [sin, cos]) in out.iter_mut().zip(chords) {
            *o = m.from_sine_cosine(*sin, *cos) * scale;
        }
    );
}

multiversion! {
    /// `out[k] = scale · metric` from the chords of [`chords_into`].
    pub fn metric_from_chords_into(metric: Metric, chords: &[[f64; 2]], scale: f64, out: &mut [f64])
        => metric_from_chords_into_generic
}

/// Φ2 [Huynh09 eq 18].
pub fn quaternion_difference(q1: &UnitQuat, q2: &UnitQuat) -> f64 {
    let (sin, cos) = sine_cosine(q1.wxyz_ref(), q2.wxyz_ref());
    Metric::QuaternionDifference.from_sine_cosine(sin, cos)
}

/// Φ3 [Huynh09 eq 19] (radians).
pub fn quaternion_angle(q1: &UnitQuat, q2: &UnitQuat) -> f64 {
    relative_half_angle(q1, q2)
}

/// Φ4 [Huynh09 eq 20].
pub fn quaternion_inner(q1: &UnitQuat, q2: &UnitQuat) -> f64 {
    let (sin, cos) = sine_cosine(q1.wxyz_ref(), q2.wxyz_ref());
    Metric::QuaternionInner.from_sine_cosine(sin, cos)
}

/// Φ5 [Huynh09 eq 21].
pub fn frobenius_distance(q1: &UnitQuat, q2: &UnitQuat) -> f64 {
    let (sin, cos) = sine_cosine(q1.wxyz_ref(), q2.wxyz_ref());
    Metric::Frobenius.from_sine_cosine(sin, cos)
}

/// Φ6 [Huynh09 eq 23] (radians).
pub fn geodesic_distance(q1: &UnitQuat, q2: &UnitQuat) -> f64 {
    let (sin, cos) = sine_cosine(q1.wxyz_ref(), q2.wxyz_ref());
    Metric::Geodesic.from_sine_cosine(sin, cos)
}

/// Φ1 of two rotations through their Euler angles in the canonical domain of `sequence`
/// [Huynh09 eq 17, §3.2].
pub fn euler_angle_distance(
    q1: &UnitQuat,
    q2: &UnitQuat,
    sequence: &super::euler::EulerSequence,
) -> f64 {
    euler_distance(&sequence.angles(q1), &sequence.angles(q2))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::euler::EulerSequence;
    use crate::geometry::testing::random_quat;
    use nalgebra::{Matrix3, Vector3};
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    const QUAT_METRICS: [Metric; 5] = [
        Metric::QuaternionDifference,
        Metric::QuaternionAngle,
        Metric::QuaternionInner,
        Metric::Frobenius,
        Metric::Geodesic,
    ];

    /// Φ2–Φ6 of one pair through the batch kernel (the path the service takes).
    fn all_values(q1: &UnitQuat, q2: &UnitQuat) -> [f64; 5] {
        QUAT_METRICS.map(|m| {
            let mut out = [0.0];
            metric_into(
                m,
                Side::Each(std::slice::from_ref(q1.wxyz_ref())),
                Side::Each(std::slice::from_ref(q2.wxyz_ref())),
                1.0,
                &mut out,
            );
            out[0]
        })
    }

    #[test]
    fn batch_kernels_equal_the_per_pair_functions_bit_for_bit_for_every_pairing() {
        let mut rng = ChaCha8Rng::seed_from_u64(61);
        // Quaternions of any length, as requests give them.
        let raw = |rng: &mut ChaCha8Rng| {
            let scale = 10f64.powf(rng.random_range(-3.0..3.0));
            random_quat(rng).wxyz().map(|c| c * scale)
        };
        for n in [1, 2, 3, 5, 8, 13, 64, 1001] {
            let a: Vec<[f64; 4]> = (0..n).map(|_| raw(&mut rng)).collect();
            let b: Vec<[f64; 4]> = (0..n).map(|_| raw(&mut rng)).collect();
            let per_pair = |m: Metric, x: &[f64; 4], y: &[f64; 4]| {
                let (sin, cos) = sine_cosine(x, y);
                m.from_sine_cosine(sin, cos) * 3.0
            };
            let mut chords_out = vec![[0.0; 2]; n];
            chords_into(Side::Each(&a), Side::Each(&b), &mut chords_out);
            for m in QUAT_METRICS {
                let mut out = vec![0.0; n];
                metric_into(m, Side::Each(&a), Side::Each(&b), 3.0, &mut out);
                let mut from_chords = vec![0.0; n];
                metric_from_chords_into(m, &chords_out, 3.0, &mut from_chords);
                let mut one_a = vec![0.0; n];
                metric_into(m, Side::One(&a[0]), Side::Each(&b), 3.0, &mut one_a);
                let mut one_b = vec![0.0; n];
                metric_into(m, Side::Each(&a), Side::One(&b[0]), 3.0, &mut one_b);
                for k in 0..n {
                    let want = per_pair(m, &a[k], &b[k]);
                    assert_eq!(out[k].to_bits(), want.to_bits(), "{m:?} {k}/{n}");
                    assert_eq!(from_chords[k].to_bits(), want.to_bits(), "{m:?} {k}/{n}");
                    assert_eq!(one_a[k].to_bits(), per_pair(m, &a[0], &b[k]).to_bits());
                    assert_eq!(one_b[k].to_bits(), per_pair(m, &a[k], &b[0]).to_bits());
                }
            }
        }
    }

    #[test]
    fn chord_forms_equal_the_half_angle_relations_of_section_4_2() {
        // [Huynh09 eqs 31–34]: the chord forms are the functional relations h₃ₖ of Φ3.
        let mut rng = ChaCha8Rng::seed_from_u64(62);
        for _ in 0..20_000 {
            let (q1, q2) = (random_quat(&mut rng), random_quat(&mut rng));
            let (sin, cos) = sine_cosine(q1.wxyz_ref(), q2.wxyz_ref());
            let (d2, s2) = chords(q1.wxyz_ref(), q2.wxyz_ref());
            assert!((d2 + s2 - 4.0).abs() < 1e-14);
            let h = relative_half_angle(&q1, &q2);
            for m in QUAT_METRICS {
                let (got, want) = (m.from_sine_cosine(sin, cos), m.from_half_angle(h));
                assert!(
                    (got - want).abs() <= 2e-15 * want.max(1.0),
                    "{m:?}: {got} vs {want}"
                );
            }
        }
    }

    #[test]
    fn values_match_the_mpmath_reference_including_tiny_and_near_pi_angles() {
        let r: serde_json::Value =
            serde_json::from_str(include_str!("../../tests/data/distances.json")).unwrap();
        let names = [
            "quaternion_difference",
            "quaternion_angle",
            "quaternion_inner",
            "frobenius",
            "geodesic",
        ];
        for c in r["cases"].as_array().unwrap() {
            let label = c["label"].as_str().unwrap();
            let q = |k: &str| {
                UnitQuat::from_wxyz(std::array::from_fn(|i| c[k][i].as_f64().unwrap())).unwrap()
            };
            let got = all_values(&q("q1"), &q("q2"));
            for (name, value) in names.iter().zip(got) {
                let e = c["expected"][name].as_f64().unwrap();
                let err = (value - e).abs();
                let ok = if label.starts_with("tiny-vs-identity") {
                    err <= 1e-9 * e.abs()
                } else if label.starts_with("tiny-vs-random") {
                    err <= 1e-14
                } else {
                    err <= 1e-12
                };
                assert!(ok, "{label} {name}: {value} vs {e} (err {err:e})");
            }
        }
    }

    /// Pairs 1e-12 to 1e-6 rad apart against random references, as float quaternions of unit
    /// or one common length (tests/data/tiny_angles.json: mpmath 1.4.1 at 60 digits, each input
    /// normalised exactly, scripts/gen_tiny_angle_reference.py), through the batch kernels as
    /// the service calls them, scalar first and (the components in another order) scalar last.
    #[test]
    fn tiny_angles_against_random_references_are_exact_to_1e_9_in_every_metric() {
        let r: serde_json::Value =
            serde_json::from_str(include_str!("../../tests/data/tiny_angles.json")).unwrap();
        let quat =
            |v: &serde_json::Value| -> [f64; 4] { std::array::from_fn(|i| v[i].as_f64().unwrap()) };
        let mut worst = [0.0_f64; 5];
        let mut worst_independent = 0.0_f64;
        for c in r["cases"].as_array().unwrap() {
            let (q1, q2) = (quat(&c["q1"]), quat(&c["q2"]));
            let last = |q: [f64; 4]| [q[1], q[2], q[3], q[0]];
            for (i, m) in QUAT_METRICS.iter().enumerate() {
                let want = c["expected"][m.name()].as_f64().unwrap();
                for (a, b) in [(q1, q2), (last(q1), last(q2))] {
                    let mut out = [0.0];
                    if !metric_into(*m, Side::Each(&[a]), Side::Each(&[b]), 1.0, &mut out) {
                        metric_into_robust(*m, Side::Each(&[a]), Side::Each(&[b]), 1.0, &mut out);
                    }
                    let rel = ((out[0] - want) / want).abs();
                    if c["scales"] == "independent" {
                        worst_independent = worst_independent.max(rel);
                    } else {
                        worst[i] = worst[i].max(rel);
                        assert!(rel <= 1e-9, "{m:?} {c}: {} vs {want} ({rel:e})", out[0]);
                    }
                }
            }
        }
        // Printed for the README's accuracy table (`cargo test -- --nocapture`).
        println!(
            "relative error, unit or common scale: {worst:?}; independent scales: \
             {worst_independent:e}"
        );
        assert!(worst.iter().all(|w| *w < 1e-13), "{worst:?}");
    }

    #[test]
    fn the_chords_of_any_pair_satisfy_d2_plus_s2_equals_4_to_the_last_bits() {
        let mut rng = ChaCha8Rng::seed_from_u64(27);
        let ulp4 = 4.0 * f64::EPSILON;
        for _ in 0..200_000 {
            let scale = 10f64.powf(rng.random_range(-3.0..3.0));
            let q1 = random_quat(&mut rng).wxyz().map(|c| c * scale);
            let q2 = if rng.random_bool(0.5) {
                random_quat(&mut rng).wxyz()
            } else {
                let turn = 10f64.powf(rng.random_range(-12.0..0.0));
                let r = UnitQuat::from_rotation_vector(&Vector3::new(turn, 0.0, -turn)).unwrap();
                UnitQuat::from_unit_components(q1)
                    .compose(&r)
                    .wxyz()
                    .map(|c| -c * scale)
            };
            let (d2, s2) = chords(&q1, &q2);
            assert!(d2 <= s2, "{q1:?} {q2:?}");
            assert!(
                (d2 + s2 - 4.0).abs() <= 2.0 * ulp4,
                "{q1:?} {q2:?}: {}",
                d2 + s2 - 4.0
            );
        }
    }

    #[test]
    fn pairs_the_fast_kernel_does_not_take_are_said_and_the_robust_one_takes_them() {
        let mut rng = ChaCha8Rng::seed_from_u64(28);
        let geodesic = |a: [f64; 4], b: [f64; 4], robust: bool| {
            let mut out = [0.0];
            let fast = if robust {
                metric_into_robust(
                    Metric::Geodesic,
                    Side::Each(&[a]),
                    Side::Each(&[b]),
                    1.0,
                    &mut out,
                );
                true
            } else {
                metric_into(
                    Metric::Geodesic,
                    Side::Each(&[a]),
                    Side::Each(&[b]),
                    1.0,
                    &mut out,
                )
            };
            (out[0], fast)
        };
        for _ in 0..2000 {
            let (a, b) = (random_quat(&mut rng).wxyz(), random_quat(&mut rng).wxyz());
            let (want, fast) = geodesic(a, b, false);
            assert!(fast);
            // Scaled together, and apart (the fast kernel says it did not take those).
            for (ea, eb) in [
                (-1000, -1000),
                (-900, -900),
                (-300, -300),
                (300, 300),
                (900, 1000),
                (0, 40),
                (-40, 0),
                (-1000, 1000),
            ] {
                let f =
                    |q: [f64; 4], e: i32| q.map(|c| c * 2f64.powi(e / 2) * 2f64.powi(e - e / 2));
                let (sa, sb) = (f(a, ea), f(b, eb));
                let (got, _) = geodesic(sa, sb, true);
                assert!(
                    (got - want).abs() <= 1e-12,
                    "2^{ea}, 2^{eb}: {got} vs {want}"
                );
                let (_, fast) = geodesic(sa, sb, false);
                let one_scale = ea == eb && (-100..=100).contains(&ea);
                assert_eq!(fast, one_scale, "2^{ea}, 2^{eb}");
            }
        }
        // Zero, NaN and infinite inputs are never taken.
        for bad in [
            [0.0; 4],
            [f64::NAN, 0.0, 0.0, 1.0],
            [f64::INFINITY, 0.0, 0.0, 0.0],
        ] {
            assert!(!geodesic(bad, [1.0, 0.0, 0.0, 0.0], false).1, "{bad:?}");
            assert!(!geodesic([1.0, 0.0, 0.0, 0.0], bad, false).1, "{bad:?}");
        }
        // Subnormal and huge quaternions of exact rotations.
        let tiny = f64::from_bits(1); // 5e-324
        assert_eq!(
            geodesic([tiny, 0.0, 0.0, 0.0], [1.0, 0.0, 0.0, 0.0], true).0,
            0.0
        );
        let (half_turn, _) = geodesic([tiny, 0.0, 0.0, 0.0], [0.0, f64::MAX, f64::MAX, 0.0], true);
        assert!((half_turn - PI).abs() < 1e-15, "{half_turn}");
    }

    #[test]
    fn tiny_angle_against_identity_is_exact_in_relative_terms() {
        for k in 1..=12 {
            let theta = 10f64.powi(-k);
            let q = UnitQuat::from_axis_angle(&Vector3::new(1.0, 2.0, -0.5), theta).unwrap();
            let i = UnitQuat::IDENTITY;
            let rel = |got: f64, want: f64| ((got - want) / want).abs();
            assert!(rel(geodesic_distance(&i, &q), theta) < 1e-15);
            assert!(rel(quaternion_angle(&i, &q), theta / 2.0) < 1e-15);
            assert!(rel(quaternion_difference(&i, &q), 2.0 * (theta / 4.0).sin()) < 1e-15);
            assert!(rel(quaternion_inner(&i, &q), 2.0 * (theta / 4.0).sin().powi(2)) < 1e-15);
            assert!(
                rel(
                    frobenius_distance(&i, &q),
                    2.0 * SQRT_2 * (theta / 2.0).sin()
                ) < 1e-15
            );
        }
    }

    #[test]
    fn metric_axioms_hold_on_thousands_of_random_rotations() {
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        for _ in 0..3000 {
            let (a, b, c) = (
                random_quat(&mut rng),
                random_quat(&mut rng),
                random_quat(&mut rng),
            );
            let (ab, ba, bc, ac) = (
                all_values(&a, &b),
                all_values(&b, &a),
                all_values(&b, &c),
                all_values(&a, &c),
            );
            let aa = all_values(&a, &a);
            let minus_a = UnitQuat::from_wxyz(a.wxyz().map(|x| -x)).unwrap();
            let am = all_values(&a, &minus_a);
            for k in 0..5 {
                assert_eq!(aa[k], 0.0, "identity of indiscernibles");
                assert!(am[k] < 1e-15, "q and −q are one rotation");
                assert!(ab[k] > 0.0);
                assert!((ab[k] - ba[k]).abs() < 1e-15, "symmetry");
                // Φ4 is not a metric in the strict sense of the triangle inequality away from
                // the identity (Huynh proves it only up to functional equivalence), so check the
                // triangle inequality for the boundedly equivalent ones.
                if k != 2 {
                    assert!(ac[k] <= ab[k] + bc[k] + 1e-14, "triangle inequality");
                }
            }
        }
    }

    #[test]
    fn every_metric_is_bi_invariant_huynh_theorem_2() {
        let mut rng = ChaCha8Rng::seed_from_u64(12);
        for _ in 0..3000 {
            let (a, b, g) = (
                random_quat(&mut rng),
                random_quat(&mut rng),
                random_quat(&mut rng),
            );
            let base = all_values(&a, &b);
            let left = all_values(&g.compose(&a), &g.compose(&b));
            let right = all_values(&a.compose(&g), &b.compose(&g));
            for k in 0..5 {
                assert!((base[k] - left[k]).abs() < 1e-13);
                assert!((base[k] - right[k]).abs() < 1e-13);
            }
        }
    }

    #[test]
    fn functional_relations_h32_to_h36_hold_eqs_31_to_34() {
        let mut rng = ChaCha8Rng::seed_from_u64(13);
        for _ in 0..3000 {
            let (a, b) = (random_quat(&mut rng), random_quat(&mut rng));
            let [p2, p3, p4, p5, p6] = all_values(&a, &b);
            assert!(
                (p2 - (2.0 * (1.0 - p3.cos())).sqrt()).abs() < 1e-12,
                "eq 31"
            );
            assert!((p4 - (1.0 - p3.cos())).abs() < 1e-12, "eq 32");
            assert!((p5 - 2.0 * SQRT_2 * p3.sin()).abs() < 1e-12, "eq 33");
            assert!((p6 - 2.0 * p3).abs() < 1e-15, "eq 34");
            // And against the defining formulas on quaternions and matrices (eqs 18, 20, 21).
            let (qa, qb) = (a.wxyz(), b.wxyz());
            let dot: f64 = qa.iter().zip(qb.iter()).map(|(x, y)| x * y).sum();
            let minus: f64 = qa.iter().zip(qb.iter()).map(|(x, y)| (x - y).powi(2)).sum();
            let plus: f64 = qa.iter().zip(qb.iter()).map(|(x, y)| (x + y).powi(2)).sum();
            assert!((p2 - minus.sqrt().min(plus.sqrt())).abs() < 1e-12, "eq 18");
            assert!((p4 - (1.0 - dot.abs())).abs() < 1e-12, "eq 20");
            let d = Matrix3::identity() - a.to_matrix() * b.to_matrix().transpose();
            assert!((p5 - d.norm()).abs() < 1e-12, "eq 21");
        }
    }

    #[test]
    fn values_stay_in_the_ranges_of_table_1() {
        let mut rng = ChaCha8Rng::seed_from_u64(14);
        let seq: EulerSequence = "ZYX".parse().unwrap();
        let mut maxima = [0.0_f64; 6];
        for _ in 0..20000 {
            let (a, b) = (random_quat(&mut rng), random_quat(&mut rng));
            let h = relative_half_angle(&a, &b);
            for (k, m) in Metric::ALL.into_iter().enumerate() {
                let v = if m == Metric::Euler {
                    euler_angle_distance(&a, &b, &seq)
                } else {
                    m.from_half_angle(h)
                };
                let info = m.info();
                assert!(
                    v >= info.range_min && v <= info.range_max,
                    "{}: {v}",
                    m.name()
                );
                maxima[k] = maxima[k].max(v);
            }
        }
        // The upper ends are reached (within sampling) by the half turn.
        let half_turn = UnitQuat::from_axis_angle(&Vector3::z(), PI).unwrap();
        let h = relative_half_angle(&UnitQuat::IDENTITY, &half_turn);
        for m in Metric::ALL.into_iter().skip(1) {
            assert!(
                (m.from_half_angle(h) - m.info().range_max).abs() < 1e-15,
                "{}",
                m.name()
            );
        }
        assert!(maxima[0] > 0.8 * PI * 3f64.sqrt());
    }

    #[test]
    fn geodesic_is_the_maximum_angle_between_r1p_and_r2p_huynh_theorem_1() {
        let mut rng = ChaCha8Rng::seed_from_u64(15);
        for _ in 0..200 {
            let (a, b) = (random_quat(&mut rng), random_quat(&mut rng));
            let (ra, rb) = (a.to_matrix(), b.to_matrix());
            let phi6 = geodesic_distance(&a, &b);
            let mut best = 0.0_f64;
            for _ in 0..2000 {
                let p = Vector3::new(
                    rng.random_range(-1.0..1.0),
                    rng.random_range(-1.0..1.0),
                    rng.random_range(-1.0..1.0),
                );
                if p.norm() < 1e-3 {
                    continue;
                }
                let p = p.normalize();
                let (u, v) = (ra * p, rb * p);
                let ang = u.cross(&v).norm().atan2(u.dot(&v));
                assert!(ang <= phi6 + 1e-12, "no point is separated by more than Φ6");
                best = best.max(ang);
            }
            // The maximum is attained for p ⟂ axis of R₂ᵀR₁; sampling gets close to it.
            let rel = rb.transpose() * ra;
            let axis = UnitQuat::from_rotation_matrix(&rel).to_axis_angle().0;
            let p = axis
                .cross(&Vector3::x())
                .try_normalize(1e-6)
                .unwrap_or(Vector3::y());
            let (u, v) = (ra * p, rb * p);
            let ang = u.cross(&v).norm().atan2(u.dot(&v));
            assert!((ang - phi6).abs() < 1e-10);
            assert!(best > phi6 - 0.1);
        }
    }

    #[test]
    fn phi4_fails_the_triangle_inequality() {
        let x = 0.2;
        let r = |t: f64| UnitQuat::from_axis_angle(&Vector3::z(), t).unwrap();
        let (a, b, c) = (r(0.0), r(x), r(2.0 * x));
        let direct = quaternion_inner(&a, &c);
        let via_b = quaternion_inner(&a, &b) + quaternion_inner(&b, &c);
        assert!(direct > 1.9 * via_b, "{direct} vs {via_b}");
        // The boundedly equivalent ones do satisfy it here, with equality for Φ3 and Φ6.
        assert!((geodesic_distance(&a, &c) - 2.0 * geodesic_distance(&a, &b)).abs() < 1e-15);
    }

    #[test]
    fn near_pi_geodesic_is_accurate() {
        for eps in [1e-3, 1e-6, 1e-9, 1e-12, 0.0] {
            let q = UnitQuat::from_axis_angle(&Vector3::new(0.3, -1.0, 2.0), PI - eps).unwrap();
            let d = geodesic_distance(&UnitQuat::IDENTITY, &q);
            assert!((d - (PI - eps)).abs() < 1e-15, "{eps}: {d}");
        }
    }

    #[test]
    fn names_and_aliases_parse_and_the_catalog_is_complete() {
        for m in Metric::ALL {
            assert_eq!(Metric::parse(m.name()), Ok(m));
            assert_eq!(Metric::parse(m.alias()), Ok(m));
            let info = m.info();
            assert!(info.equation.starts_with("eq "));
            assert_eq!(info.unit == "radian", m.is_angle());
        }
        // Huynh Table 1, the operation counts and ranges as printed (Φ1 is not in the table).
        let table_1: [(Metric, f64, &[&str]); 5] = [
            (
                Metric::QuaternionDifference,
                2f64.sqrt(),
                &["8 multiplications", "1 comparison"],
            ),
            (
                Metric::QuaternionAngle,
                FRAC_PI_2,
                &["4 multiplications", "1 arccos", "1 comparison"],
            ),
            (
                Metric::QuaternionInner,
                1.0,
                &["4 multiplications", "1 comparison"],
            ),
            (
                Metric::Frobenius,
                2.0 * 2f64.sqrt(),
                &[
                    "36 multiplications, 1 square root (matrices)",
                    "7 multiplications, 1 square root (quaternions, eq 27)",
                ],
            ),
            (
                Metric::Geodesic,
                PI,
                &[
                    "30 multiplications, 1 square root, 1 arccos (matrices)",
                    "4 multiplications, 1 arccos, 1 comparison (quaternions, as Φ3)",
                ],
            ),
        ];
        for (metric, range_max, cost) in table_1 {
            let info = metric.info();
            assert_eq!(
                (info.range_min, info.range_max),
                (0.0, range_max),
                "{metric:?}"
            );
            assert_eq!(info.cost, cost, "{metric:?}");
        }
        assert!(Metric::Euler.info().cost[0].starts_with("not in Table 1"));
        let unknown = Metric::parse("geodesic_distance").unwrap_err();
        assert_eq!(
            unknown.to_string(),
            "unknown metric \"geodesic_distance\": expected one of euler, quaternion_difference, \
             quaternion_angle, quaternion_inner, frobenius, geodesic, their aliases phi1…phi6, or \
             \"all\""
        );
        // Huynh §4.1: Φ2, Φ3, Φ5, Φ6 are boundedly equivalent; Φ4 to none.
        assert!(
            Metric::QuaternionInner
                .info()
                .boundedly_equivalent_to
                .is_empty()
        );
        assert_eq!(Metric::Geodesic.info().boundedly_equivalent_to.len(), 4);
        assert!(!Metric::Euler.info().bi_invariant);
    }
}
