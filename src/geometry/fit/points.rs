//! The point fit of [`super::fit_points`]: the checks of its inputs, the choice between the
//! caller's units and an exact power-of-two rescaling, and everything after pass 1 (centroids,
//! rotation, scale, residuals, covariance, results back in the caller's units).

use super::covariance::{covariance_pass, sandwich_inverse};
use super::diagnostics::solve;
use super::moments::{
    Centroids, Moments, SHIFT_MAX_RATIO, Scales, Scaling, Unscaled, Weights, moment_pass,
    residual_pass, shifted_moments,
};
use super::{FitError, FitField, PointFit, PointNoise, PointProblem};
use crate::geometry::linalg::check_covariance;
use crate::geometry::linalg::scaling::{
    PowerOfTwo, binary_exponent, power_of_two, times_power_of_two,
};
use nalgebra::{Matrix3, Vector3};

/// Round-off floor factor for point data, in units of the data's own magnitude.
///
/// Centring a coordinate of magnitude |m| errs by a few ε·|m|; the error this puts into K is
/// bounded (Cauchy–Schwarz) by ε·(‖m‖_W ‖m̄′‖_W + ‖m̄‖_W ‖m′‖_W), with ‖x‖_W² = Σ W‖x‖², raw
/// (uncentred) and centred (bar) norms. A singular value below 64 times that bound cannot be
/// told apart from round-off, whatever σ₁ is (this is what makes coincident points rank 0).
/// The same factor decides when a spread is zero for the scale fit.
const ROUNDOFF_FLOOR: f64 = 64.0 * f64::EPSILON;

/// Binary exponents of the rescaling (all 0 for the unscaled fit).
#[derive(Debug, Default, Clone, Copy)]
struct Exponents {
    source: i32,
    target: i32,
    weight: i32,
}

/// Largest magnitudes of the validated inputs.
#[derive(Debug, Clone, Copy)]
struct Magnitudes {
    source: f64,
    target: f64,
    weight: f64,
}

/// [`super::fit_points`] after the shape checks, compiled once per kind of [`Weights`].
///
/// Pass 1 runs in the caller's units and screens the data as it goes. When the screen passes
/// (every input finite, weights ≥ 0 and not all 0, magnitudes inside
/// [`super::moments::UNSCALED_BAND`], valid covariances), the exact power-of-two rescaling
/// would change no product and no sum beyond round-off, so the fit proceeds with all exponents
/// 0. Otherwise [`validate`] reports the first bad element in index order or, for valid data of
/// extreme magnitude, pass 1 is repeated rescaled (x ↦ x·2^−e, max |x| ∈ [1, 2)).
#[inline]
pub(super) fn fit_weighted<W: Weights>(
    problem: &PointProblem<'_>,
    weights: W,
    covariances: &[Matrix3<f64>],
) -> Result<PointFit, FitError> {
    let (moments, screen) = shifted_moments(problem, weights, Unscaled);
    if screen.passes(&moments) && covariances.iter().all(|c| check_covariance(c).is_ok()) {
        return fit_in_units(problem, weights, Unscaled, moments, Exponents::default());
    }
    let magnitudes = validate(problem)?;
    let exponents = Exponents {
        source: binary_exponent(magnitudes.source),
        target: binary_exponent(magnitudes.target),
        weight: binary_exponent(magnitudes.weight),
    };
    let scales = Scales {
        source: power_of_two(-exponents.source),
        target: power_of_two(-exponents.target),
        weight: power_of_two(-exponents.weight),
    };
    let (moments, _) = shifted_moments(problem, weights, scales);
    fit_in_units(problem, weights, scales, moments, exponents)
}

/// Everything after pass 1, in the working units of `scaling`: the moments moved onto the
/// weighted centroids (re-centred by a second pass when the shift was too far off), the
/// rotation and scale, pass 2 (residuals and covariance sums), and the results scaled back to
/// the caller's units. The inputs are valid here.
#[inline]
fn fit_in_units<W: Weights, S: Scaling>(
    problem: &PointProblem<'_>,
    weights: W,
    scaling: S,
    shifted: Moments,
    exponents: Exponents,
) -> Result<PointFit, FitError> {
    let PointProblem {
        source,
        target,
        translation,
        scale,
        method,
        noise,
        ..
    } = *problem;
    // 2^−e_target and its (exact) inverse.
    let (target_scale, target_unscale) = (
        power_of_two(-exponents.target),
        power_of_two(exponents.target),
    );
    let weight = shifted.weight;
    let (mut centroids, mut moments) = if translation {
        shifted.centred()
    } else {
        ((Vector3::zeros(), Vector3::zeros()), shifted)
    };
    // Raw (uncentred) norms Σ W ‖x‖² = Σ W ‖x̄‖² + Σ W ‖x̄_c‖²: sums of non-negative terms.
    let raw_norms = |moments: &Moments, (source_centroid, target_centroid): Centroids| {
        (
            moments.source + weight * source_centroid.norm_squared(),
            moments.target + weight * target_centroid.norm_squared(),
        )
    };
    // The round-off scale of K centred on the centroids, ‖m‖_W ‖m̄′‖_W + ‖m̄‖_W ‖m′‖_W (see
    // [`ROUNDOFF_FLOOR`]).
    let error_scale = |moments: &Moments, (source_raw, target_raw): (f64, f64)| {
        (target_raw * moments.source).sqrt() + (moments.target * source_raw).sqrt()
    };
    if translation
        && !(shifted.source <= SHIFT_MAX_RATIO * moments.source
            && shifted.target <= SHIFT_MAX_RATIO * moments.target)
    {
        // The shift is far from the centroid (an outlying first point): centre properly.
        (centroids, moments) = moment_pass(source, target, weights, scaling, centroids)
            .0
            .centred();
    }
    let raw = raw_norms(&moments, centroids);
    let (source_centroid, target_centroid) = centroids;
    let k = moments.k;
    if scale {
        let (source_raw, target_raw) = raw;
        if moments.source <= ROUNDOFF_FLOOR * ROUNDOFF_FLOOR * source_raw {
            return Err(FitError::ZeroSpread {
                field: FitField::Source,
            });
        }
        if moments.target <= ROUNDOFF_FLOOR * ROUNDOFF_FLOOR * target_raw {
            return Err(FitError::ZeroSpread {
                field: FitField::Target,
            });
        }
    }
    let floor = ROUNDOFF_FLOOR * error_scale(&moments, raw);

    let mut fit = solve(&k, method, floor);
    let rotation = fit.rotation;
    // In scaled units the scale is s_s = s · 2^(e_source − e_target).
    let scaled_scale = if scale {
        // [Umeyama91 eq 42]: s = tr(D Σ_xy) / σ_x², with tr(D Σ_xy) = tr(RᵀK) for the chosen R.
        (rotation.transpose() * k).trace() / moments.source
    } else {
        times_power_of_two(1.0, exponents.source - exponents.target)
    };
    let sr = scaled_scale * rotation;

    // Pass 2: residuals, and the covariance sums when noise is given.
    let (residual_sum, covariance) = if noise.is_some() && fit.unique {
        let (residual_sum, normal, middle) =
            covariance_pass(problem, weights, scaling, &sr, centroids, target_scale);
        (residual_sum, sandwich_inverse(&normal, &middle))
    } else {
        let residual_sum = residual_pass(source, target, weights, scaling, &sr, centroids);
        (residual_sum, None)
    };

    let k_exponent = exponents.weight + exponents.source + exponents.target;
    let (up, [s1, s2, s3]) = (PowerOfTwo::new(k_exponent), fit.singular_values);
    fit.singular_values = [up.times(s1), up.times(s2), up.times(s3)];
    let translation_vector = if translation {
        (target_centroid - sr * source_centroid) * target_unscale // [Umeyama91 eq 41]
    } else {
        Vector3::zeros()
    };
    Ok(PointFit {
        fit,
        translation: translation_vector,
        scale: if scale {
            times_power_of_two(scaled_scale, exponents.target - exponents.source)
        } else {
            1.0
        },
        rmsd: (residual_sum / weight).sqrt() * target_unscale,
        covariance,
        rms_angle: covariance.map(|c| c.trace().max(0.0).sqrt()),
    })
}

/// The checks that need no pass over the points: counts, lengths, the noise σ. Returns the
/// covariances (empty without them).
pub(super) fn check_shape<'a>(problem: &PointProblem<'a>) -> Result<&'a [Matrix3<f64>], FitError> {
    let n = problem.source.len();
    let needed = if problem.translation { 2 } else { 1 };
    if n < needed {
        return Err(FitError::TooFewPoints { found: n, needed });
    }
    let check_length = |field: FitField, found: usize| {
        if found == n {
            Ok(())
        } else {
            Err(FitError::LengthMismatch {
                field,
                found,
                expected: n,
            })
        }
    };
    check_length(FitField::Target, problem.target.len())?;
    if let Some(weights) = problem.weights {
        check_length(FitField::Weights, weights.len())?;
    }
    match problem.noise {
        Some(PointNoise::Covariances(c)) => {
            check_length(FitField::Covariances, c.len())?;
            Ok(c)
        }
        Some(PointNoise::Isotropic(sigma)) => {
            if !(sigma.is_finite() && sigma >= 0.0) {
                return Err(FitError::InvalidNoiseSigma { value: sigma });
            }
            Ok(&[])
        }
        None => Ok(&[]),
    }
}

/// Checks every input of `problem`, in index order, and returns the largest magnitudes.
fn validate(problem: &PointProblem<'_>) -> Result<Magnitudes, FitError> {
    let covariances = check_shape(problem)?;
    let mut magnitudes = Magnitudes {
        source: 0.0,
        target: 0.0,
        weight: if problem.weights.is_some() { 0.0 } else { 1.0 },
    };
    for (index, (s, t)) in problem.source.iter().zip(problem.target).enumerate() {
        for (field, point, max) in [
            (FitField::Source, s, &mut magnitudes.source),
            (FitField::Target, t, &mut magnitudes.target),
        ] {
            if let Some(component) = point.iter().position(|x| !x.is_finite()) {
                return Err(FitError::NonFinitePoint {
                    field,
                    index,
                    component,
                });
            }
            *max = point.amax().max(*max);
        }
        if let Some(&w) = problem.weights.and_then(|w| w.get(index)) {
            if !w.is_finite() {
                return Err(FitError::NonFiniteWeight { index });
            }
            if w < 0.0 {
                return Err(FitError::NegativeWeight { index, value: w });
            }
            magnitudes.weight = magnitudes.weight.max(w);
        }
        if let Some(c) = covariances.get(index) {
            check_covariance(c).map_err(|defect| FitError::InvalidCovariance { index, defect })?;
        }
    }
    if magnitudes.weight == 0.0 {
        return Err(FitError::AllWeightsZero);
    }
    Ok(magnitudes)
}
