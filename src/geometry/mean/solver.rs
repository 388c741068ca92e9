//! The iterations of the geodesic (Karcher) mean and the two medians: Newton steps on so(3)
//! (and steps along negative curvature) guarded by each method's own descent step — Hartley's mean step [Hartley13 Alg. 1],
//! Weiszfeld [Hartley13 Alg. 2] with the data-point rule of [VardiZhang00], majorise–minimise
//! for the chordal median — and the tests of uniqueness (see the parent module).

use super::{
    COINCIDENT_ANGLE, ChordalMean, DISTINCT_RTOL, FLAT_RTOL, MAX_HALVINGS, MAX_ITERATIONS,
    MeanMethod, MeanResult, NEAR_DATA_RTOL, NonUniqueMean, OBJECTIVE_SLACK, Relative, STEP_ATOL,
    STEP_RTOL, TIE_RTOL, UnitQuat, Weights, compose_unit,
};
use crate::geometry::distance::geodesic_distance;
use crate::geometry::linalg::symmetric_eigen;
use nalgebra::{Matrix3, Matrix4, Vector3};
use std::f64::consts::SQRT_2;

/// Newton steps are taken only when the Hessian's smallest eigenvalue exceeds this fraction of
/// its largest: beyond a condition number of 1e8 the step is dominated by the rounding of the
/// gradient along the weak direction, and the fallback is the safer step.
const NEWTON_MIN_CURVATURE: f64 = 1e-8;

/// The per-term function ρ(θ) of an objective F = Σ wᵢ ρ(θᵢ), θ = Φ6 = 2h, written in the
/// half-angle h of the relative rotation (with sin h, cos h from [`Relative`]).
pub(crate) trait Loss {
    /// The method this loss defines.
    const METHOD: MeanMethod;
    /// ρ′(0): the radius, per unit weight, of the subgradient ball at a data point; 0 for a
    /// loss that is smooth there (θ²), which needs no data-point rule.
    const SLOPE_AT_ZERO: f64;
    /// Whether the fallback step is the majorise–minimise eigenvector step.
    const MAJORISE: bool;
    /// ρ(θ).
    fn rho(r: &Relative) -> f64;
    /// ρ′(θ).
    fn slope(r: &Relative) -> f64;
    /// (ρ″(θ), ρ′(θ)·½cot(θ/2)): the radial and transverse curvatures of one term.
    fn curvatures(r: &Relative) -> (f64, f64);
    /// The Hessian of one term at θ = 0 (a multiple of I) for a smooth loss.
    const HESSIAN_AT_ZERO: f64;
}

/// ρ = θ² = Φ6²: the Karcher mean [Hartley13 §6.1].
pub(crate) struct SquaredGeodesic;

impl Loss for SquaredGeodesic {
    const METHOD: MeanMethod = MeanMethod::Geodesic;
    const SLOPE_AT_ZERO: f64 = 0.0;
    const MAJORISE: bool = false;
    const HESSIAN_AT_ZERO: f64 = 2.0;
    #[inline(always)]
    fn rho(r: &Relative) -> f64 {
        4.0 * r.h * r.h // [Huynh09 eq 34]: Φ6 = 2h
    }
    #[inline(always)]
    fn slope(r: &Relative) -> f64 {
        4.0 * r.h
    }
    #[inline(always)]
    fn curvatures(r: &Relative) -> (f64, f64) {
        // θ·cot(θ/2) = 2h cos h / sin h → 2 as h → 0
        (2.0, 2.0 * r.h * r.cos_h / r.sin_h)
    }
}

/// ρ = θ = Φ6: the geodesic median [Hartley13 §6.3].
pub(crate) struct Geodesic;

impl Loss for Geodesic {
    const METHOD: MeanMethod = MeanMethod::GeodesicMedian;
    const SLOPE_AT_ZERO: f64 = 1.0;
    const MAJORISE: bool = false;
    const HESSIAN_AT_ZERO: f64 = 0.0;
    #[inline(always)]
    fn rho(r: &Relative) -> f64 {
        2.0 * r.h
    }
    #[inline(always)]
    fn slope(_: &Relative) -> f64 {
        1.0
    }
    #[inline(always)]
    fn curvatures(r: &Relative) -> (f64, f64) {
        (0.0, 0.5 * r.cos_h / r.sin_h)
    }
}

/// ρ = 2√2 sin(θ/2) = Φ5 [Huynh09 eq 33]: the chordal median.
pub(crate) struct Chordal;

impl Loss for Chordal {
    const METHOD: MeanMethod = MeanMethod::ChordalMedian;
    const SLOPE_AT_ZERO: f64 = SQRT_2;
    const MAJORISE: bool = true;
    const HESSIAN_AT_ZERO: f64 = 0.0;
    #[inline(always)]
    fn rho(r: &Relative) -> f64 {
        2.0 * SQRT_2 * r.sin_h
    }
    #[inline(always)]
    fn slope(r: &Relative) -> f64 {
        SQRT_2 * r.cos_h
    }
    #[inline(always)]
    fn curvatures(r: &Relative) -> (f64, f64) {
        let k = 0.5 * SQRT_2;
        (-k * r.sin_h, k * r.cos_h * r.cos_h / r.sin_h)
    }
}

/// Everything one pass over the set gives at a rotation q (weights scaled, data at q excluded
/// from every sum but `coincident`, `total` and, for θ², the Hessian).
#[derive(Debug, Clone)]
pub(crate) struct Eval {
    /// F(q) = Σ wᵢ ρ(θᵢ).
    pub(crate) f: f64,
    /// −∇F = Σ wᵢ ρ′(θᵢ) uᵢ.
    pub(crate) pull: Vector3<f64>,
    /// ∇²F.
    pub(crate) hessian: Matrix3<f64>,
    /// Σ wᵢ/θᵢ (the Weiszfeld denominator).
    inverse_distance: f64,
    /// Σ (wᵢ/sin hᵢ) pᵢpᵢᵀ, pᵢ = q* ⊗ σqᵢ (the majorising chordal problem), when used.
    majoriser: Matrix4<f64>,
    /// Weight of the data at q (θ ≤ [`COINCIDENT_ANGLE`]).
    pub(crate) coincident: f64,
    /// Σ wᵢ θᵢ.
    spread: f64,
    /// Σ wᵢ.
    total: f64,
    /// The nearest data rotation with a positive weight that is not at q: (index, θ).
    nearest: Option<(usize, f64)>,
}

impl Eval {
    /// The mean distance s of the data from q.
    pub(crate) fn mean_distance(&self) -> f64 {
        self.spread / self.total
    }

    /// Whether q is a data point that satisfies the subgradient condition.
    fn data_point_optimal<L: Loss>(&self) -> bool {
        L::SLOPE_AT_ZERO > 0.0
            && self.coincident > 0.0
            && self.pull.norm() <= L::SLOPE_AT_ZERO * self.coincident
    }
}

/// One pass: F, its gradient and Hessian at q, and the fallback's sums.
fn evaluate<L: Loss>(rotations: &[UnitQuat], w: &Weights<'_>, q: &UnitQuat) -> Eval {
    let qa = q.wxyz();
    let mut e = Eval {
        f: 0.0,
        pull: Vector3::zeros(),
        hessian: Matrix3::zeros(),
        inverse_distance: 0.0,
        majoriser: Matrix4::zeros(),
        coincident: 0.0,
        spread: 0.0,
        total: 0.0,
        nearest: None,
    };
    let mut nearest = f64::INFINITY;
    w.for_each(rotations, |i, qi, wi| {
        let r = Relative::new(&qa, &qi.wxyz());
        let theta = 2.0 * r.h;
        e.total += wi;
        if theta <= COINCIDENT_ANGLE {
            e.coincident += wi;
            e.hessian += Matrix3::identity() * (wi * L::HESSIAN_AT_ZERO);
            return;
        }
        let u = Vector3::new(r.v[0], r.v[1], r.v[2]) / r.norm_v;
        e.f += wi * L::rho(&r);
        e.spread += wi * theta;
        e.pull += u * (wi * L::slope(&r));
        let (radial, transverse) = L::curvatures(&r);
        // wᵢ [ρ″ uuᵀ + ρ′·½cot(θ/2) (I − uuᵀ)]
        e.hessian +=
            (Matrix3::identity() * transverse + u * u.transpose() * (radial - transverse)) * wi;
        e.inverse_distance += wi / theta;
        if L::MAJORISE {
            let p = nalgebra::Vector4::new(r.c, r.v[0], r.v[1], r.v[2]);
            e.majoriser += p * p.transpose() * (wi / r.sin_h);
        }
        if wi > 0.0 && theta < nearest {
            nearest = theta;
            e.nearest = Some((i, theta));
        }
    });
    e
}

/// q ⊗ exp(ξ).
fn exp_step(q: &UnitQuat, xi: &Vector3<f64>) -> UnitQuat {
    let t = xi.norm();
    if t == 0.0 {
        return *q;
    }
    let (s, c) = (0.5 * t).sin_cos();
    let k = s / t; // sin(t/2)/t, accurate for every t > 0
    compose_unit(q, &[c, k * xi.x, k * xi.y, k * xi.z])
}

/// The Newton step (∇²F)⁻¹(−∇F) when the Hessian is safely positive definite.
fn newton_step(e: &Eval) -> Option<Vector3<f64>> {
    let (values, vectors) = symmetric_eigen(&e.hessian);
    let (top, bottom) = (values[0], values[2]);
    if !(top > 0.0 && bottom > NEWTON_MIN_CURVATURE * top) {
        return None;
    }
    let mut xi = Vector3::zeros();
    for k in 0..3 {
        let v = vectors.column(k);
        xi += v * (v.dot(&e.pull) / values[k]);
    }
    // A step beyond π is not a step on SO(3): the quadratic model is meaningless there.
    (xi.iter().all(|c| c.is_finite()) && xi.norm() <= std::f64::consts::PI).then_some(xi)
}

/// The method's own descent step from q (see the parent module), shortened at a data point
/// by the factor of [VardiZhang00 eq 2.5].
fn fallback_step<L: Loss>(e: &Eval) -> Vector3<f64> {
    let xi = if L::MAJORISE {
        // Majorise–minimise: the weighted chordal mean with weights wᵢ/sin hᵢ, whose surrogate
        // Σ (wᵢ/‖R_k − Rᵢ‖) ‖R − Rᵢ‖² bounds F from above [Kanatani94 Thm 3] (Horn's form of
        // the projection of Σ αᵢRᵢ onto SO(3), [Kanatani94 Thm 1]).
        let (_, vectors) = symmetric_eigen(&e.majoriser);
        let p = vectors.column(0);
        let sign = if p[0] < 0.0 { -1.0 } else { 1.0 };
        let v = Vector3::new(p[1], p[2], p[3]) * sign;
        let nv = v.norm();
        if nv == 0.0 {
            Vector3::zeros()
        } else {
            v * (2.0 * nv.atan2(p[0] * sign) / nv)
        }
    } else if L::SLOPE_AT_ZERO == 0.0 {
        // [Hartley13 Alg. 1]: ξ = Σ wᵢ log(RᵀRᵢ) / Σ wᵢ, and −∇F = 2 Σ wᵢ log(RᵀRᵢ).
        e.pull / (2.0 * e.total)
    } else if e.inverse_distance > 0.0 {
        // [Hartley13 Alg. 2] (Weiszfeld): ξ = Σ (wᵢ/θᵢ) log(RᵀRᵢ) / Σ (wᵢ/θᵢ).
        e.pull / e.inverse_distance
    } else {
        Vector3::zeros()
    };
    if L::SLOPE_AT_ZERO > 0.0 && e.coincident > 0.0 {
        // [VardiZhang00 eq 2.5]: T̃(y) = (1 − η/r) T(y) + (η/r) y at a data point y.
        let r = e.pull.norm();
        let eta = L::SLOPE_AT_ZERO * e.coincident;
        return if r > eta {
            xi * (1.0 - eta / r)
        } else {
            Vector3::zeros()
        };
    }
    xi
}

/// The end of one run.
#[derive(Debug, Clone)]
struct Run {
    q: UnitQuat,
    e: Eval,
    iterations: usize,
    converged: bool,
    /// The other side of the first saddle the run stepped off, if it met one.
    mirror: Option<UnitQuat>,
}

/// One run of the guarded Newton iteration from `start`.
fn run<L: Loss>(rotations: &[UnitQuat], w: &Weights<'_>, start: UnitQuat) -> Run {
    let mut q = start;
    let mut e = evaluate::<L>(rotations, w, &q);
    let mut iterations = 0;
    let mut checked: Option<usize> = None;
    let mut mirror: Option<UnitQuat> = None;
    loop {
        let s = e.mean_distance();
        if s == 0.0 || e.data_point_optimal::<L>() {
            return Run {
                q,
                e,
                iterations,
                converged: true,
                mirror,
            };
        }
        if iterations >= MAX_ITERATIONS {
            return Run {
                q,
                e,
                iterations,
                converged: false,
                mirror,
            };
        }
        let ceiling = e.f + OBJECTIVE_SLACK * e.f;
        // Near a data point, test it (medians): Weiszfeld reaches a data-point median slowly.
        if L::SLOPE_AT_ZERO > 0.0
            && let Some((m, theta)) = e.nearest
            && theta <= NEAR_DATA_RTOL * s
            && checked != Some(m)
            && let Some(x) = rotations.get(m)
        {
            checked = Some(m);
            let ex = evaluate::<L>(rotations, w, x);
            if ex.data_point_optimal::<L>() && ex.f <= ceiling {
                return Run {
                    q: *x,
                    e: ex,
                    iterations: iterations + 1,
                    converged: true,
                    mirror,
                };
            }
        }
        let mut next: Option<(UnitQuat, Eval, f64)> = None;
        if (L::SLOPE_AT_ZERO == 0.0 || e.coincident == 0.0)
            && let Some(xi) = newton_step(&e)
        {
            let qn = exp_step(&q, &xi);
            let en = evaluate::<L>(rotations, w, &qn);
            if en.f <= ceiling {
                next = Some((qn, en, xi.norm()));
            }
        }
        // Negative curvature (the chordal median between data points): a step of the length
        // of the spread along it, halved until F clearly goes down. The fallbacks would crawl
        // there (their drift along a concave stretch is third order).
        if next.is_none()
            && (L::SLOPE_AT_ZERO == 0.0 || e.coincident == 0.0)
            && let Some((axis, lambda)) = negative_curvature(&e)
        {
            let along = axis.dot(&e.pull);
            let direction = if along < 0.0 { -axis } else { axis };
            let mut tau = s;
            for _ in 0..MAX_HALVINGS {
                let qn = exp_step(&q, &(direction * tau));
                let en = evaluate::<L>(rotations, w, &qn);
                if en.f < e.f - OBJECTIVE_SLACK * e.f {
                    // At a saddle (no slope along the axis) the other side is as good a way
                    // down: the caller runs from there too.
                    if mirror.is_none() && along.abs() <= DISTINCT_RTOL * (-lambda) * tau {
                        mirror = Some(exp_step(&q, &(direction * -tau)));
                    }
                    next = Some((qn, en, tau));
                    break;
                }
                tau *= 0.5;
            }
        }
        if next.is_none() {
            let mut xi = fallback_step::<L>(&e);
            for _ in 0..MAX_HALVINGS {
                if xi.norm() == 0.0 {
                    break;
                }
                let qn = exp_step(&q, &xi);
                let en = evaluate::<L>(rotations, w, &qn);
                if en.f <= ceiling {
                    next = Some((qn, en, xi.norm()));
                    break;
                }
                xi *= 0.5;
            }
        }
        // No step lowers F beyond its rounding: q is a minimiser to working precision.
        let Some((qn, en, step)) = next else {
            return Run {
                q,
                e,
                iterations,
                converged: true,
                mirror,
            };
        };
        let tolerance = (STEP_RTOL * s).max(STEP_ATOL);
        q = qn;
        e = en;
        iterations += 1;
        if step <= tolerance {
            return Run {
                q,
                e,
                iterations,
                converged: true,
                mirror,
            };
        }
    }
}

/// The axis and eigenvalue of clearly negative curvature of the Hessian, if it has one.
fn negative_curvature(e: &Eval) -> Option<(Vector3<f64>, f64)> {
    let (values, vectors) = symmetric_eigen(&e.hessian);
    (values[2] < -FLAT_RTOL * values[0].abs()).then(|| (vectors.column(2).into_owned(), values[2]))
}

/// A flat direction at the minimiser (a continuum of minimisers), if there is one.
fn flat_axis<L: Loss>(e: &Eval) -> Option<Vector3<f64>> {
    if e.spread == 0.0 {
        return None; // every datum at the mean: the unique minimiser
    }
    let (values, vectors) = symmetric_eigen(&e.hessian);
    if L::SLOPE_AT_ZERO > 0.0 && e.coincident > 0.0 {
        // At a data point: flat only if the subgradient condition is tight and the other
        // terms do not curve up along the pull.
        let r = e.pull.norm();
        let eta = L::SLOPE_AT_ZERO * e.coincident;
        if r < (1.0 - FLAT_RTOL) * eta || r == 0.0 {
            return None;
        }
        let axis = e.pull / r;
        let curvature = axis.dot(&(e.hessian * axis));
        return (curvature <= FLAT_RTOL * values[0].abs()).then_some(axis);
    }
    (values[2] <= FLAT_RTOL * values[0]).then(|| vectors.column(2).into_owned())
}

/// The minimiser of Σ wᵢ ρ(θᵢ) from the chordal mean (and, when that ties, from every tied
/// direction; from the mirror side of a saddle), with the uniqueness tests of the parent module.
pub(crate) fn solve<L: Loss>(
    rotations: &[UnitQuat],
    w: &Weights<'_>,
    chordal: &ChordalMean,
) -> MeanResult {
    let mut best: Option<Run> = None;
    let mut other: Option<UnitQuat> = None;
    let mut iterations = 0;
    let mut consider = |candidate: Run, iterations: &mut usize| {
        *iterations += candidate.iterations;
        let Some(b) = &best else {
            best = Some(candidate);
            return;
        };
        let (fb, fc) = (b.e.f, candidate.e.f);
        if fc < fb - TIE_RTOL * fb {
            best = Some(candidate);
            other = None;
        } else if (fc - fb).abs() <= TIE_RTOL * fb.max(fc) && other.is_none() {
            let distinct = DISTINCT_RTOL * b.e.mean_distance();
            if geodesic_distance(&b.q, &candidate.q) > distinct {
                other = Some(candidate.q);
            }
        }
    };
    for start in chordal.starts() {
        let first = run::<L>(rotations, w, start);
        let mirror = first.mirror;
        consider(first, &mut iterations);
        if let Some(from) = mirror {
            consider(run::<L>(rotations, w, from), &mut iterations);
        }
    }
    // The starts always include the chordal mean, so `best` is set; the fallback only
    // keeps this function total.
    let best = match best {
        Some(b) => b,
        None => run::<L>(rotations, w, chordal.mean),
    };
    let mut result = finish::<L>(best, other, w);
    result.iterations = result.iterations.max(iterations);
    result
}

/// The result of the best run, with its uniqueness verdict.
fn finish<L: Loss>(best: Run, other: Option<UnitQuat>, w: &Weights<'_>) -> MeanResult {
    let reason = match other {
        Some(o) => Some(NonUniqueMean::DistinctMinimisers {
            other: o,
            distance: geodesic_distance(&best.q, &o),
        }),
        None => flat_axis::<L>(&best.e).map(|axis| NonUniqueMean::FlatDirection { axis }),
    };
    MeanResult {
        mean: best.q,
        method: L::METHOD,
        iterations: best.iterations,
        converged: best.converged,
        unique: reason.is_none(),
        reason,
        objective: best.e.f * w.scale(),
    }
}
