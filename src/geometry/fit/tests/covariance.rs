//! The covariance V[R] of the fitted rotation: Kanatani's worked example (eqs 64–67), its
//! invariances, and Monte Carlo replicas.

use super::*;
use crate::geometry::fit::*;
use crate::geometry::testing::*;
use nalgebra::{Matrix3, Vector3};
use rand::Rng;
use rand_chacha::ChaCha8Rng;

#[test]
fn kanatani_worked_example_gives_the_rotation_of_eq_67_and_the_covariance_of_eq_64() {
    let data = reference(COVARIANCE_JSON);
    let frame = data["frames"]
        .as_array()
        .expect("frames")
        .iter()
        .find(|f| f["label"] == "kanatani-1994-example")
        .expect("the worked example");
    let target = vectors(&frame["vectors"]);
    let covariances: Vec<_> = frame["covariances"]
        .as_array()
        .expect("array")
        .iter()
        .map(matrix)
        .collect();
    // Weights ∝ 1 / tr V[mᵢ], normalised to sum 1 [Kanatani94 eq 54].
    let inverse: Vec<f64> = covariances.iter().map(|v| 1.0 / v.trace()).collect();
    let total: f64 = inverse.iter().sum();
    let weights: Vec<f64> = inverse.iter().map(|w| w / total).collect();
    let expected = &frame["expected"];
    for (ours, theirs) in weights.iter().zip(numbers(&expected["weights"])) {
        assert!((ours - theirs).abs() < 1e-14);
    }
    let source = [Vector3::x(), Vector3::y(), Vector3::z()];
    #[rustfmt::skip]
    let eq_67 = Matrix3::new(
        0.239, 0.320, -0.917,
        -0.780, 0.626, 0.015,
        0.578, 0.712, 0.399,
    );
    for method in FitMethod::ALL {
        let fit = fit_points(&PointProblem {
            weights: Some(&weights),
            translation: false,
            method,
            noise: Some(PointNoise::Covariances(&covariances)),
            ..PointProblem::new(&source, &target)
        })
        .expect("valid");
        let r = fit.fit.rotation;
        assert!((r - eq_67).amax() <= 0.002, "{method:?}: {r}");
        assert!(
            (r - matrix(&expected["rotation"])).amax() < 1e-12,
            "{method:?}"
        );
        let covariance = fit.covariance.expect("unique fit with noise");
        let reference = matrix(&expected["covariance"]);
        assert!(
            (covariance - reference).amax() < 1e-9 * reference.amax(),
            "{method:?}"
        );
        let rms = fit.rms_angle.expect("rms angle");
        assert!((rms - expected["rms_angle"].as_f64().expect("rms")).abs() < 1e-12);
        assert_eq!((rms.to_degrees() * 100.0).round() / 100.0, 0.49);
    }
}

#[test]
fn the_covariance_does_not_depend_on_where_the_points_sit() {
    let mut rng = rng(12);
    let source = random_points(&mut rng, 10);
    let r = random_rotation(&mut rng);
    let target: Vec<_> = source.iter().map(|p| r * p).collect();
    let covariances: Vec<_> = (0..10)
        .map(|_| {
            let a = Matrix3::from_fn(|_, _| rng.random_range(-0.01..0.01));
            a * a.transpose()
        })
        .collect();
    let weights: Vec<f64> = (0..10).map(|_| rng.random_range(0.5..2.0)).collect();
    let shift = (
        Vector3::new(40.0, -7.0, 3.0),
        Vector3::new(-100.0, 2.0, 9.0),
    );
    let shifted_source: Vec<_> = source.iter().map(|p| p + shift.0).collect();
    let shifted_target: Vec<_> = target.iter().map(|p| p + shift.1).collect();
    let centred = |points: &[Vector3<f64>]| -> Vec<Vector3<f64>> {
        let total: f64 = weights.iter().sum();
        let c = points
            .iter()
            .zip(&weights)
            .map(|(p, w)| p * *w)
            .sum::<Vector3<f64>>()
            / total;
        points.iter().map(|p| p - c).collect()
    };
    let (centred_source, centred_target) = (centred(&source), centred(&target));
    let with_translation = fit_points(&PointProblem {
        weights: Some(&weights),
        noise: Some(PointNoise::Covariances(&covariances)),
        ..PointProblem::new(&shifted_source, &shifted_target)
    })
    .expect("valid");
    let pre_centred = fit_points(&PointProblem {
        weights: Some(&weights),
        translation: false,
        noise: Some(PointNoise::Covariances(&covariances)),
        ..PointProblem::new(&centred_source, &centred_target)
    })
    .expect("valid");
    let (a, b) = (
        with_translation.covariance.expect("covariance"),
        pre_centred.covariance.expect("covariance"),
    );
    assert!((a - b).amax() < 1e-9 * b.amax());
    assert!((with_translation.translation - (shift.1 - r * shift.0)).amax() < 1e-10);
}

#[test]
fn the_covariance_is_none_when_the_rotation_is_not_determined() {
    let source: Vec<_> = (0..4).map(|i| Vector3::new(i as f64, 0.0, 0.0)).collect();
    let target = source.clone();
    let fit = fit_points(&PointProblem {
        noise: Some(PointNoise::Isotropic(0.01)),
        ..PointProblem::new(&source, &target)
    })
    .expect("valid");
    assert_eq!(fit.fit.rank, 1);
    assert_eq!(fit.covariance, None);
    assert_eq!(fit.rms_angle, None);
    let plain = fit_points(&PointProblem::new(&source, &target)).expect("valid");
    assert_eq!(plain.covariance, None);
}

/// Empirical E[Δl Δlᵀ] over `replicas` noisy copies of the exact problem agrees with the
/// predicted V[R] in trace and, as a matrix, to 10 % of its norm (the sampling error of 20 000
/// replicas is ≈ 1 %).
fn assert_monte_carlo_matches_the_prediction(
    seed: u64,
    replicas: usize,
    noise_of: &dyn Fn(&mut ChaCha8Rng, usize) -> Vector3<f64>,
    problem_noise: PointNoise<'_>,
    weights: &[f64],
    scale: bool,
    source: &[Vector3<f64>],
) {
    let mut rng = rng(seed);
    let r = random_rotation(&mut rng);
    let (s, t) = (if scale { 1.7 } else { 1.0 }, Vector3::new(0.4, -1.1, 2.0));
    let exact: Vec<_> = source.iter().map(|p| s * r * p + t).collect();
    let predicted = fit_points(&PointProblem {
        weights: Some(weights),
        scale,
        noise: Some(problem_noise),
        ..PointProblem::new(source, &exact)
    })
    .expect("valid")
    .covariance
    .expect("covariance");
    let mut empirical = Matrix3::zeros();
    let mut noisy = exact.clone();
    for _ in 0..replicas {
        for (index, (m, e)) in noisy.iter_mut().zip(&exact).enumerate() {
            *m = e + noise_of(&mut rng, index);
        }
        let fit = fit_points(&PointProblem {
            weights: Some(weights),
            scale,
            ..PointProblem::new(source, &noisy)
        })
        .expect("valid");
        let dl = small_rotation(&(fit.fit.rotation * r.transpose()));
        empirical += dl * dl.transpose();
    }
    empirical /= replicas as f64;
    let ratio = empirical.trace() / predicted.trace();
    assert!(
        (ratio - 1.0).abs() < 0.1,
        "ratio {ratio}: {empirical} vs {predicted}"
    );
    assert!((empirical - predicted).norm() < 0.1 * predicted.norm());
}

#[test]
fn monte_carlo_covariance_matches_the_prediction_for_anisotropic_point_covariances() {
    let mut rng = rng(13);
    let n = 12;
    let source = random_points(&mut rng, n);
    let covariances: Vec<Matrix3<f64>> = (0..n)
        .map(|_| {
            let q = random_rotation(&mut rng);
            let spread = Vector3::new(1.0, 0.3, 0.05) * rng.random_range(0.005..0.02);
            q * Matrix3::from_diagonal(&spread.component_mul(&spread)) * q.transpose()
        })
        .collect();
    let factors: Vec<Matrix3<f64>> = covariances
        .iter()
        .map(|v| {
            nalgebra::Cholesky::new(v + Matrix3::identity() * 1e-18)
                .expect("SPD")
                .l()
        })
        .collect();
    let weights: Vec<f64> = covariances.iter().map(|v| 1.0 / v.trace()).collect();
    let noise = |rng: &mut ChaCha8Rng, index: usize| factors[index] * gaussian_vector(rng);
    assert_monte_carlo_matches_the_prediction(
        14,
        20_000,
        &noise,
        PointNoise::Covariances(&covariances),
        &weights,
        false,
        &source,
    );
}

#[test]
fn monte_carlo_covariance_matches_the_prediction_for_noise_sigma() {
    let mut rng = rng(15);
    let n = 10;
    let source = random_points(&mut rng, n);
    let weights: Vec<f64> = (0..n).map(|_| rng.random_range(0.5..2.0)).collect();
    let sigma = 0.01;
    let noise = |rng: &mut ChaCha8Rng, _: usize| sigma * gaussian_vector(rng);
    assert_monte_carlo_matches_the_prediction(
        16,
        20_000,
        &noise,
        PointNoise::Isotropic(sigma),
        &weights,
        true,
        &source,
    );
}
