//! The passes of the point fit over the points (Kanatani 1994 eq 3; Chan, Golub & LeVeque
//! 1983 for the shifted sums): pass 1 accumulates the weighted moments about a shift (and
//! screens the inputs), pass 2 the residuals; both generic over the kind of weights and of
//! units, so that each combination is compiled as its own loop.

use super::PointProblem;
use nalgebra::{Matrix3, Vector3};

/// How many times the sums about the shift may exceed the centred ones, Σ W ‖m − c‖² against
/// Σ W ‖m − m̄_c‖² for source and target, before the moments are recomputed about the
/// centroids (see [`Moments::centred`]): moving them onto the centroids then cancels at most
/// this factor, so K and the norms keep the relative accuracy of centred sums to within a few
/// ulps. A first point inside the cloud is well within (2 on average; ≤ 4 for a uniform box).
pub(super) const SHIFT_MAX_RATIO: f64 = 8.0;

/// The magnitudes for which the fit runs unscaled: max |x| of the source and of the target
/// coordinates, and the largest weight, in [2^−64, 2^64] ([`Screen::passes`] checks sufficient
/// conditions; everything else, including a point set that is all 0, is rescaled).
///
/// The terms of every sum the fit forms have at most three data factors (W·m·m′, W·‖m‖²;
/// six in the covariance's middle matrix), and at most two such sums are multiplied (the
/// floor). Over at most 2^58 points (slices of 24-byte points), every quantity then stays
/// below 2^(2·(3·65 + 60)) = 2^510 within the band, so nothing overflows; and as rescaling by
/// powers of two is exact unless something overflows or underflows, it could only change
/// terms that are subnormal here, i.e. more than 2^(1022 − 3·64) = 2^830 below the product of
/// the largest magnitudes. Outside the band the data are rescaled.
pub(super) const UNSCALED_BAND: (f64, f64) = (
    1.0 / 18_446_744_073_709_551_616.0,
    18_446_744_073_709_551_616.0,
);

/// The weights of a problem as a type, so that the unweighted loops carry no weight at all.
pub(super) trait Weights: Copy {
    /// Every weight is 1.
    const UNIT: bool;
    /// The weights one by one (validated: one per point).
    fn each(self) -> impl Iterator<Item = f64>;
}

/// Every weight 1 (`weights: None`).
#[derive(Debug, Clone, Copy)]
pub(super) struct Unweighted;

impl Weights for Unweighted {
    const UNIT: bool = true;
    #[inline]
    fn each(self) -> impl Iterator<Item = f64> {
        std::iter::repeat(1.0)
    }
}

impl Weights for &[f64] {
    const UNIT: bool = false;
    #[inline]
    fn each(self) -> impl Iterator<Item = f64> {
        self.iter().copied()
    }
}

/// The units the passes compute in: the caller's, or rescaled by powers of two.
pub(super) trait Scaling: Copy {
    fn weight(self, w: f64) -> f64;
    fn source(self, s: &Vector3<f64>) -> Vector3<f64>;
    fn target(self, t: &Vector3<f64>) -> Vector3<f64>;
}

/// The caller's units (the screened fast path).
#[derive(Debug, Clone, Copy)]
pub(super) struct Unscaled;

impl Scaling for Unscaled {
    #[inline(always)]
    fn weight(self, w: f64) -> f64 {
        w
    }
    #[inline(always)]
    fn source(self, s: &Vector3<f64>) -> Vector3<f64> {
        *s
    }
    #[inline(always)]
    fn target(self, t: &Vector3<f64>) -> Vector3<f64> {
        *t
    }
}

/// Multiplication by 2^−e per input (exact).
#[derive(Debug, Clone, Copy)]
pub(super) struct Scales {
    pub(super) source: f64,
    pub(super) target: f64,
    pub(super) weight: f64,
}

impl Scaling for Scales {
    #[inline(always)]
    fn weight(self, w: f64) -> f64 {
        w * self.weight
    }
    #[inline(always)]
    fn source(self, s: &Vector3<f64>) -> Vector3<f64> {
        s * self.source
    }
    #[inline(always)]
    fn target(self, t: &Vector3<f64>) -> Vector3<f64> {
        t * self.target
    }
}

/// One pass over the points: accumulates one point pair (working units).
trait PointPass {
    fn step(&mut self, s: Vector3<f64>, t: Vector3<f64>, w: f64);
}

/// Runs `pass` over every point pair (source, target, weight) in working units.
#[inline(always)]
fn run_pass<P: PointPass, W: Weights, S: Scaling>(
    pass: &mut P,
    source: &[Vector3<f64>],
    target: &[Vector3<f64>],
    weights: W,
    scaling: S,
) {
    for ((s, t), w) in source.iter().zip(target).zip(weights.each()) {
        pass.step(scaling.source(s), scaling.target(t), scaling.weight(w));
    }
}

/// The source and target centroids (or shifts).
pub(super) type Centroids = (Vector3<f64>, Vector3<f64>);

/// Weighted moments about centres c′ (source) and c (target), in working units:
/// Σ W, the offsets Σ W (m′ − c′), Σ W (m − c), K = Σ W (m − c)(m′ − c′)ᵀ [Kanatani94 eq 3],
/// Σ W ‖m′ − c′‖², Σ W ‖m − c‖².
#[derive(Debug, Clone, Copy)]
pub(super) struct Moments {
    centres: Centroids,
    pub(super) weight: f64,
    source_offset: Vector3<f64>,
    target_offset: Vector3<f64>,
    pub(super) k: Matrix3<f64>,
    pub(super) source: f64,
    pub(super) target: f64,
}

impl Moments {
    fn is_finite(&self) -> bool {
        self.weight.is_finite()
            && self.source.is_finite()
            && self.target.is_finite()
            && self.source_offset.iter().all(|x| x.is_finite())
            && self.target_offset.iter().all(|x| x.is_finite())
            && self.k.iter().all(|x| x.is_finite())
    }

    /// The weighted centroids c + δ, δ = Σ W (m − c) / Σ W, and the moments moved onto them,
    /// exactly: Σ W (m − c − δ)(m′ − c′ − δ′)ᵀ = K − Σ W δ δ′ᵀ, likewise the norms.
    ///
    /// This is the shifted-data algorithm of Chan, Golub & LeVeque (1983), and with the
    /// centres from a previous pass their corrected two-pass algorithm \[Chan83\]. Rounding is
    /// that of the sums about the centres, ε·√(Σ W ‖m − c‖² · Σ W ‖m′ − c′‖²) for K (the
    /// cancellation in K − Σ W δ δ′ᵀ is bounded by the same), so it is as accurate as centred
    /// sums while the centres lie within the cloud; the point fit checks that
    /// ([`SHIFT_MAX_RATIO`]).
    #[inline(always)]
    pub(super) fn centred(&self) -> (Centroids, Moments) {
        let w = self.weight;
        let inverse = 1.0 / w;
        let ds = self.source_offset * inverse;
        let dt = self.target_offset * inverse;
        let centroids = (self.centres.0 + ds, self.centres.1 + dt);
        let moments = Moments {
            centres: centroids,
            weight: w,
            source_offset: Vector3::zeros(),
            target_offset: Vector3::zeros(),
            k: self.k - (w * dt) * ds.transpose(),
            source: (self.source - w * ds.norm_squared()).max(0.0),
            target: (self.target - w * dt.norm_squared()).max(0.0),
        };
        (centroids, moments)
    }
}

/// What pass 1 saw of the inputs, for the choice of the unscaled fit.
#[derive(Debug, Clone, Copy)]
pub(super) struct Screen {
    min_weight: f64,
    max_weight: f64,
    /// An upper bound of every |coordinate|, source and target.
    largest: f64,
}

impl Screen {
    /// True when the full validation would pass and the magnitudes are in [`UNSCALED_BAND`]. A NaN
    /// coordinate or weight makes the sums NaN (W·NaN is NaN for every W, also 0); an infinite
    /// one makes the bound infinite or a sum non-finite.
    ///
    /// The band's lower end is checked per point set on max |x| ≥ max(|x₀|, √(Σ W ‖x‖² / 3 Σ W))
    /// (x₀ the shift, the first point with translation; weights ≥ 0), so a point set that is
    /// all 0 takes the rescaled route too.
    #[inline(always)]
    pub(super) fn passes(&self, moments: &Moments) -> bool {
        let (low, high) = UNSCALED_BAND;
        let w = moments.weight;
        // max |x| ≥ low, from Σ W ‖x‖² = Σ W ‖x − x₀‖² + 2 x₀·Σ W (x − x₀) + Σ W ‖x₀‖² (a bound
        // only: the band leaves ample slack for its rounding).
        let large_enough = |shift: &Vector3<f64>, offset: &Vector3<f64>, shifted: f64| {
            let raw = shifted + 2.0 * shift.dot(offset) + w * shift.norm_squared();
            shift.amax() >= low || raw >= 3.0 * w * (low * low)
        };
        let (source_shift, target_shift) = &moments.centres;
        moments.is_finite()
            && self.min_weight >= 0.0
            && (low..=high).contains(&self.max_weight)
            && self.largest <= high
            && large_enough(source_shift, &moments.source_offset, moments.source)
            && large_enough(target_shift, &moments.target_offset, moments.target)
    }
}

/// Pass 1 accumulators: the [`Moments`] about fixed centres, and, with weights, their range
/// and the largest |coordinate| (the screen).
#[derive(Debug, Clone, Copy)]
struct MomentPass {
    moments: Moments,
    /// Track the weights and coordinates (not needed when every weight is 1).
    track: bool,
    min_weight: f64,
    max_weight: f64,
    /// Per axis, max |x| over source and target points.
    max_abs: Vector3<f64>,
}

impl PointPass for MomentPass {
    #[inline(always)]
    fn step(&mut self, s: Vector3<f64>, t: Vector3<f64>, w: f64) {
        let m = &mut self.moments;
        let (ds, dt) = (s - m.centres.0, t - m.centres.1);
        let (wds, wdt) = (w * ds, w * dt);
        m.weight += w;
        m.source_offset += wds;
        m.target_offset += wdt;
        m.k += wdt * ds.transpose(); // [Kanatani94 eq 3]
        m.source += wds.dot(&ds);
        m.target += wdt.dot(&dt);
        if self.track {
            // Comparisons that ignore NaN (the sums catch it).
            self.min_weight = if w < self.min_weight {
                w
            } else {
                self.min_weight
            };
            self.max_weight = if w > self.max_weight {
                w
            } else {
                self.max_weight
            };
            let larger = |m: f64, x: f64| if x.abs() > m { x.abs() } else { m };
            let point_max = s.zip_map(&t, |a, b| larger(a.abs(), b));
            self.max_abs = self.max_abs.zip_map(&point_max, larger);
        }
    }
}

/// Pass 1: the [`Moments`] about `centres` (working units) and the [`Screen`] of the inputs.
pub(super) fn moment_pass<W: Weights, S: Scaling>(
    source: &[Vector3<f64>],
    target: &[Vector3<f64>],
    weights: W,
    scaling: S,
    centres: Centroids,
) -> (Moments, Screen) {
    let mut pass = MomentPass {
        moments: Moments {
            centres,
            weight: 0.0,
            source_offset: Vector3::zeros(),
            target_offset: Vector3::zeros(),
            k: Matrix3::zeros(),
            source: 0.0,
            target: 0.0,
        },
        track: !W::UNIT,
        min_weight: 0.0,
        max_weight: 0.0,
        max_abs: Vector3::zeros(),
    };
    run_pass(&mut pass, source, target, weights, scaling);
    let m = &pass.moments;
    let screen = if W::UNIT {
        // Every weight 1: each ‖x − x₀‖² is at most Σ ‖x − x₀‖², so |x| ≤ ‖x₀‖ + √Σ ‖x − x₀‖².
        let bound = |shift: &Vector3<f64>, shifted: f64| shift.norm() + shifted.sqrt();
        Screen {
            min_weight: 1.0,
            max_weight: 1.0,
            largest: bound(&m.centres.0, m.source).max(bound(&m.centres.1, m.target)),
        }
    } else {
        Screen {
            min_weight: pass.min_weight,
            max_weight: pass.max_weight,
            largest: pass.max_abs.max(),
        }
    };
    (pass.moments, screen)
}

/// Pass 2 accumulator, the centroids and sR.
#[derive(Debug, Clone, Copy)]
struct ResidualPass {
    source_centroid: Vector3<f64>,
    target_centroid: Vector3<f64>,
    sr: Matrix3<f64>,
    sum: f64,
}

impl PointPass for ResidualPass {
    #[inline(always)]
    fn step(&mut self, s: Vector3<f64>, t: Vector3<f64>, w: f64) {
        let r = self.sr * (s - self.source_centroid);
        self.sum += w * (t - self.target_centroid - r).norm_squared();
    }
}

/// Pass 2 without noise: Σ W ‖m̄ − sR m̄′‖², point by point.
pub(super) fn residual_pass<W: Weights, S: Scaling>(
    source: &[Vector3<f64>],
    target: &[Vector3<f64>],
    weights: W,
    scaling: S,
    sr: &Matrix3<f64>,
    centroids: (Vector3<f64>, Vector3<f64>),
) -> f64 {
    let mut pass = ResidualPass {
        source_centroid: centroids.0,
        target_centroid: centroids.1,
        sr: *sr,
        sum: 0.0,
    };
    run_pass(&mut pass, source, target, weights, scaling);
    pass.sum
}

/// Pass 1 about the shift: the first point pair with translation, the origin without.
pub(super) fn shifted_moments<W: Weights, S: Scaling>(
    problem: &PointProblem<'_>,
    weights: W,
    scaling: S,
) -> (Moments, Screen) {
    let (source, target) = (problem.source, problem.target);
    let shift = match (problem.translation, source.first(), target.first()) {
        (true, Some(s), Some(t)) => (scaling.source(s), scaling.target(t)),
        _ => (Vector3::zeros(), Vector3::zeros()),
    };
    moment_pass(source, target, weights, scaling, shift)
}
