//! The fit reproduces exact and reference solutions, agrees across methods and with a direct
//! evaluation, and keeps its accuracy at any magnitude, offset and number of points.

use super::*;
use crate::geometry::fit::*;
use crate::geometry::linalg::scaling::power_of_two;
use crate::geometry::testing::*;
use nalgebra::{Matrix3, Vector3};
use rand::Rng;
use rand_distr::StandardNormal;

#[test]
fn noise_free_problems_recover_rotation_translation_and_scale() {
    let mut rng = rng(1);
    for case in 0..3000 {
        let n = rng.random_range(4..=20);
        let source = random_points(&mut rng, n);
        let r = random_rotation(&mut rng);
        let translation = case % 2 == 0;
        let scale = case % 3 == 0;
        let t = if translation {
            random_vector(&mut rng, 5.0)
        } else {
            Vector3::zeros()
        };
        let s = if scale {
            rng.random_range(0.2..5.0)
        } else {
            1.0
        };
        let target: Vec<_> = source.iter().map(|p| s * r * p + t).collect();
        let weights: Vec<f64> = (0..n).map(|_| rng.random_range(0.1..2.0)).collect();
        for method in FitMethod::ALL {
            let problem = PointProblem {
                weights: (case % 4 < 2).then_some(weights.as_slice()),
                translation,
                scale,
                method,
                ..PointProblem::new(&source, &target)
            };
            let fit = fit_points(&problem).expect("valid problem");
            assert!(
                (fit.fit.rotation - r).amax() < 1e-12,
                "case {case} {method:?}"
            );
            assert!(
                (fit.translation - t).amax() < 1e-12 * (1.0 + t.amax()),
                "case {case}"
            );
            assert!((fit.scale - s).abs() < 1e-12 * s, "case {case}");
            assert!(fit.rmsd < 1e-12, "case {case}: rmsd {}", fit.rmsd);
            assert!(fit.fit.unique && fit.fit.rank == 3 && !fit.fit.reflection_corrected);
        }
    }
}

#[test]
fn the_three_methods_agree_on_thousands_of_noisy_weighted_problems() {
    let mut rng = rng(2);
    let mut worst: f64 = 0.0;
    for case in 0..3000 {
        let n = rng.random_range(3..=15);
        let source = random_points(&mut rng, n);
        let r = random_rotation(&mut rng);
        let mirror = if case % 5 == 0 { -1.0 } else { 1.0 };
        let target: Vec<_> = source
            .iter()
            .map(|p| {
                let q = r * p + random_vector(&mut rng, 0.05);
                Vector3::new(q.x, q.y, mirror * q.z)
            })
            .collect();
        let weights: Vec<f64> = (0..n).map(|_| rng.random_range(0.0..3.0)).collect();
        let fits = FitMethod::ALL.map(|method| {
            let problem = PointProblem {
                weights: (case % 2 == 0).then_some(weights.as_slice()),
                translation: case % 3 != 0,
                method,
                ..PointProblem::new(&source, &target)
            };
            fit_points(&problem).expect("valid problem")
        });
        let [svd, polar, quaternion] = fits;
        if !svd.fit.unique {
            continue;
        }
        for other in [&polar, &quaternion] {
            let difference = (other.fit.rotation - svd.fit.rotation).amax();
            worst = worst.max(difference);
            assert!(
                difference < 1e-12,
                "case {case}: {difference:e} {:?} {:?} n {n} rank {}",
                svd.fit.singular_values,
                other.fit.rotation - svd.fit.rotation,
                svd.fit.rank
            );
            assert_eq!(other.fit.singular_values, svd.fit.singular_values);
            assert!((other.rmsd - svd.rmsd).abs() < 1e-12);
        }
        for fit in &fits {
            assert!(is_rotation(&fit.fit.rotation, 1e-14));
        }
    }
    assert!(worst < 1e-12);
}

#[test]
fn nearly_collinear_points_give_the_same_rotation_with_every_method() {
    let mut rng = rng(21);
    for case in 0..2000 {
        // σ₂/σ₁ ≈ thinness² ∈ 1e-2 … 1e-7.
        let thinness = [1e-2_f64, 1e-3, 1e-4, 1e-5, 1e-6, 1e-7][case % 6].sqrt();
        let r = random_rotation(&mut rng);
        let source = points_in_random_frame(&mut rng, 10, [1.0, thinness, thinness]);
        let target: Vec<_> = source.iter().map(|p| r * p).collect();
        let fits = FitMethod::ALL.map(|method| {
            fit_points(&PointProblem {
                method,
                ..PointProblem::new(&source, &target)
            })
            .expect("valid")
            .fit
        });
        let sigma = fits[0].singular_values;
        assert!(fits[0].rank >= 2 && fits[0].unique, "case {case}");
        // The rotation about the line is determined to ≈ ε·σ₁/σ₂ by any method.
        let tolerance = 1e-14 * sigma[0] / sigma[1];
        for fit in &fits {
            let error = (fit.rotation - r).amax();
            assert!(error < tolerance, "case {case}: {error:e} vs {tolerance:e}");
        }
    }
}

#[test]
fn random_correlation_matrices_reach_theorem_one_maximum_with_every_method() {
    let mut rng = rng(3);
    for case in 0..3000 {
        let k = Matrix3::from_fn(|_, _| rng.sample::<f64, _>(StandardNormal));
        let svd = fit_correlation(&k, FitMethod::Svd);
        let best = max_trace(svd.singular_values, k.determinant() < 0.0);
        assert_eq!(svd.reflection_corrected, k.determinant() < 0.0);
        for method in FitMethod::ALL {
            let fit = fit_correlation(&k, method);
            assert!(is_rotation(&fit.rotation, 1e-14), "case {case} {method:?}");
            let score = (fit.rotation.transpose() * k).trace();
            assert!((score - best).abs() < 1e-12, "case {case} {method:?}");
            assert!(
                (fit.rotation - svd.rotation).amax() < 1e-10,
                "case {case} {method:?}"
            );
        }
        // No rotation scores higher (independent check of optimality).
        for _ in 0..20 {
            let q = random_rotation(&mut rng);
            assert!((q.transpose() * k).trace() <= best + 1e-12);
        }
    }
}

#[test]
fn reference_problems_from_fit_json_are_reproduced_by_every_method() {
    let data = reference(FIT_JSON);
    let problems = data["problems"].as_array().expect("problems");
    assert_eq!(problems.len(), 6);
    for p in problems {
        let label = p["label"].as_str().expect("label");
        let source = vectors(&p["source"]);
        let target = vectors(&p["target"]);
        let weights = p["weights"].as_array().map(|_| numbers(&p["weights"]));
        let expected = &p["expected"];
        for method in FitMethod::ALL {
            let problem = PointProblem {
                weights: weights.as_deref(),
                translation: p["translation"].as_bool().expect("bool"),
                scale: p["scale"].as_bool().expect("bool"),
                method,
                ..PointProblem::new(&source, &target)
            };
            let fit = fit_points(&problem).expect("reference problem is valid");
            let what = format!("{label} {method:?}");
            assert!(
                (fit.fit.rotation - matrix(&expected["rotation"])).amax() < 1e-10,
                "{what}"
            );
            assert!(
                (fit.translation - vector(&expected["translation"])).amax() < 1e-10,
                "{what}"
            );
            assert!(
                (fit.scale - expected["scale"].as_f64().expect("s")).abs() < 1e-10,
                "{what}"
            );
            assert!(
                (fit.rmsd - expected["rmsd"].as_f64().expect("rmsd")).abs() < 1e-10,
                "{what}"
            );
            let sigma = numbers(&expected["singular_values"]);
            for (ours, theirs) in fit.fit.singular_values.iter().zip(&sigma) {
                assert!((ours - theirs).abs() < 1e-10 * sigma[0], "{what}");
            }
            assert_eq!(
                fit.fit.reflection_corrected,
                expected["reflection_corrected"].as_bool().expect("flag"),
                "{what}"
            );
            assert!(fit.fit.unique, "{what}");
            let rank = if label == "coplanar" { 2 } else { 3 };
            assert_eq!(fit.fit.rank, rank, "{what}");
        }
    }
}

#[test]
fn problems_of_all_sizes_match_the_direct_evaluation() {
    let mut rng = rng(22);
    for case in 0..40 {
        // From 2 points (odd and even counts) to a few thousand.
        let n = [2, 255, 256, 257, 511, 513, 1000, 3077][case % 8];
        let offset = [1.0, 10.0, 1e4][case % 3];
        let translation = case % 5 != 0;
        // (Without translation an offset only makes K ill-conditioned.)
        let centre = if translation {
            random_vector(&mut rng, offset)
        } else {
            Vector3::zeros()
        };
        let source: Vec<_> = (0..n)
            .map(|_| centre + random_vector(&mut rng, 1.0))
            .collect();
        let r = random_rotation(&mut rng);
        let s = rng.random_range(0.5..2.0);
        let t = random_vector(&mut rng, 5.0);
        let target: Vec<_> = source
            .iter()
            .map(|p| s * r * p + t + random_vector(&mut rng, 0.01))
            .collect();
        // Some weights zero, also a long run of them.
        let weights: Vec<f64> = (0..n)
            .map(|i| {
                if (300..600).contains(&i) || rng.random_range(0.0..1.0) < 0.1 {
                    0.0
                } else {
                    rng.random_range(0.1..3.0)
                }
            })
            .collect();
        let problem = PointProblem {
            weights: (case % 2 == 0).then_some(weights.as_slice()),
            translation,
            scale: case % 3 == 0,
            method: FitMethod::ALL[case % 3],
            ..PointProblem::new(&source, &target)
        };
        if n == 2 && problem.weights.is_some() && weights[..2].contains(&0.0) {
            continue; // one point left: K = O up to the direct evaluation's round-off
        }
        let fit = fit_points(&problem).expect("valid");
        let (direct, translation, scale, rmsd) = direct_fit(&problem);
        let what = format!("case {case}: n {n}, offset {offset}");
        assert!(
            (fit.fit.rotation - direct.rotation).amax() < 1e-12,
            "{what}"
        );
        for (ours, theirs) in fit.fit.singular_values.iter().zip(&direct.singular_values) {
            assert!(
                (ours - theirs).abs() <= 1e-12 * direct.singular_values[0],
                "{what}"
            );
        }
        assert_eq!(fit.fit.rank, direct.rank, "{what}");
        assert!(
            (fit.translation - translation).amax() < 1e-9 * (1.0 + offset),
            "{what}"
        );
        assert!((fit.scale - scale).abs() < 1e-12 * scale, "{what}");
        assert!((fit.rmsd - rmsd).abs() < 1e-12 * (1.0 + rmsd), "{what}");
    }
}

#[test]
fn a_million_collinear_points_far_from_the_origin_are_rank_one() {
    let mut rng = rng(23);
    let r = random_rotation(&mut rng);
    let a = Vector3::new(1e6, -3e5, 7e5) + random_vector(&mut rng, 1e3);
    let d = random_vector(&mut rng, 1.0);
    let n = 1_000_000;
    // Steps of 1/3: the points are not representable, so centring leaves round-off.
    let source: Vec<_> = (0..n).map(|i| a + (i as f64 / 3e5) * d).collect();
    let target: Vec<_> = source
        .iter()
        .map(|p| r * p + Vector3::new(-2e5, 1.5e5, 3e4))
        .collect();
    let weights: Vec<f64> = (0..n).map(|_| rng.random_range(0.5..2.0)).collect();
    for weights in [None, Some(weights.as_slice())] {
        let fit = fit_points(&PointProblem {
            weights,
            ..PointProblem::new(&source, &target)
        })
        .expect("valid");
        // Known to ≈ ε·‖a‖/spread ≈ 1e-10 (the direct evaluation gets ≈ 2e-14).
        assert_rank_one_along(&fit.fit, &(r * d), 1e-10);
        // Input rounding ε·‖a‖ ≈ 2e-10; centroids from 1e6 raw sums alone would err by
        // ≈ 1e-8 (pass 1 sums about the first point instead).
        assert!(fit.rmsd < 1e-9, "rmsd {}", fit.rmsd);
    }
    // And many coincident points are rank 0.
    let (p, q) = (
        Vector3::new(0.1, 1e6 / 3.0, -0.7),
        Vector3::new(2.0 / 3.0, 5.0, 9.1),
    );
    let fit = fit_points(&PointProblem::new(&vec![p; 5000], &vec![q; 5000])).expect("valid");
    assert_eq!(fit.fit.rank, 0);
    assert_eq!(fit.fit.non_unique, Some(NonUnique::AnyRotation));
}

#[test]
fn an_outlying_first_point_does_not_cost_accuracy() {
    // Pass 1 sums about the first point. Here it lies far outside the cloud (with little
    // or no weight): the shifted sums exceed the centred ones by 1e6 to 1e12, and K would
    // lose as many digits to cancellation unless the moments are recomputed about the
    // centroid. The cloud sits at the origin or at 1e6, where centring is exact.
    let mut rng = rng(26);
    let cases = [
        (0.0, 0.0, 1e6),
        (1e-12, 0.0, 1e6),
        (1e-30, 0.0, 1e6),
        (1e-6, 1e6, 1e3),
        (0.0, 1e6, 1e3),
    ];
    for (case, (first_weight, offset, distance)) in cases.into_iter().enumerate() {
        let n = 600;
        let centre = Vector3::new(1.0, -2.0, 0.5) * offset;
        let mut source: Vec<_> = random_points(&mut rng, n)
            .iter()
            .map(|p| p + centre)
            .collect();
        source[0] = centre + Vector3::new(1.0, -2.0, 0.5) * distance;
        let r = random_rotation(&mut rng);
        let target: Vec<_> = source
            .iter()
            .map(|p| r * p + Vector3::new(1.0, 2.0, 3.0) + random_vector(&mut rng, 1e-3))
            .collect();
        let mut weights: Vec<f64> = (0..n).map(|_| rng.random_range(0.5..2.0)).collect();
        weights[0] = first_weight;
        let problem = PointProblem {
            weights: Some(&weights),
            scale: true,
            ..PointProblem::new(&source, &target)
        };
        let fit = fit_points(&problem).expect("valid");
        let (direct, translation, scale, rmsd) = direct_fit(&problem);
        assert_eq!(fit.fit.rank, 3, "case {case}");
        assert!(
            (fit.fit.rotation - direct.rotation).amax() < 1e-12,
            "case {case}"
        );
        assert!((fit.fit.rotation - r).amax() < 1e-3, "case {case}");
        assert!(
            (fit.translation - translation).amax() < 1e-9 * (1.0 + offset),
            "case {case}"
        );
        assert!((fit.scale - scale).abs() < 1e-12, "case {case}");
        assert!((fit.rmsd - rmsd).abs() < 1e-6 * rmsd, "case {case}");
        let sigma = direct.singular_values;
        for (ours, theirs) in fit.fit.singular_values.iter().zip(&sigma) {
            assert!((ours - theirs).abs() < 1e-12 * sigma[0], "case {case}");
        }
    }
}

#[test]
fn the_unscaled_and_the_rescaled_pass_give_the_same_fit() {
    // Data at 2^40 run unscaled, at 2^90 (outside the band) rescaled; the arithmetic
    // differs by powers of two only, so the fits agree to the last bit, with and without
    // weights (whose screens differ).
    let mut rng = rng(24);
    for case in 0..20 {
        let n = [10, 700][case % 2];
        let source = random_points(&mut rng, n);
        let r = random_rotation(&mut rng);
        let target: Vec<_> = source
            .iter()
            .map(|p| r * p + Vector3::new(0.5, 0.25, -1.0) + random_vector(&mut rng, 0.01))
            .collect();
        let weights: Vec<f64> = (0..n).map(|_| rng.random_range(0.5..2.0)).collect();
        let fit_at = |e: i32| {
            let f = power_of_two(e);
            let s: Vec<_> = source.iter().map(|p| p * f).collect();
            let t: Vec<_> = target.iter().map(|p| p * f).collect();
            let w: Vec<_> = weights.iter().map(|x| x * f).collect();
            fit_points(&PointProblem {
                weights: (case % 4 < 2).then_some(w.as_slice()),
                scale: case % 3 == 0,
                ..PointProblem::new(&s, &t)
            })
            .expect("valid")
        };
        let (inside, outside) = (fit_at(40), fit_at(90));
        assert_eq!(inside.fit.rotation, outside.fit.rotation, "case {case}");
        assert_eq!(inside.scale, outside.scale, "case {case}");
        assert_eq!(inside.translation * power_of_two(50), outside.translation);
        assert_eq!(inside.rmsd * power_of_two(50), outside.rmsd);
        // K scales with the weights too (2^50 each, when given).
        let k_scale = power_of_two(if case % 4 < 2 { 150 } else { 100 });
        let sigma = inside.fit.singular_values.map(|s| s * k_scale);
        assert_eq!(sigma, outside.fit.singular_values, "case {case}");
    }
}

#[test]
fn extreme_magnitudes_give_the_same_fit_without_overflow() {
    let mut rng = rng(17);
    let source = random_points(&mut rng, 8);
    let r = random_rotation(&mut rng);
    let target: Vec<_> = source
        .iter()
        .map(|p| r * p + Vector3::new(0.5, 0.25, -1.0))
        .collect();
    let weights: Vec<f64> = (0..8).map(|_| rng.random_range(0.5..2.0)).collect();
    let reference = fit_points(&PointProblem {
        weights: Some(&weights),
        scale: true,
        ..PointProblem::new(&source, &target)
    })
    .expect("valid");
    // Magnitudes whose products (K, Σ W‖x‖²) overflow or underflow unless rescaled, while
    // the singular values themselves stay representable.
    for (ms, mt, mw) in [
        (1e150, 1e100, 1e-200),
        (1e-200, 1e-100, 1e250),
        (1e-150, 1e150, 1e-300),
    ] {
        let s: Vec<_> = source.iter().map(|p| p * ms).collect();
        let t: Vec<_> = target.iter().map(|p| p * mt).collect();
        let w: Vec<_> = weights.iter().map(|x| x * mw).collect();
        let fit = fit_points(&PointProblem {
            weights: Some(&w),
            scale: true,
            noise: Some(PointNoise::Isotropic(0.01 * mt)),
            ..PointProblem::new(&s, &t)
        })
        .expect("valid");
        assert!((fit.fit.rotation - reference.fit.rotation).amax() < 1e-12);
        assert!((fit.scale / (mt / ms) - 1.0).abs() < 1e-12);
        assert!((fit.translation / mt - reference.translation).amax() < 1e-12);
        assert!(fit.rmsd.is_finite() && fit.rmsd <= 1e-12 * mt);
        assert!(fit.rms_angle.expect("covariance").is_finite());
        let expected = reference.fit.singular_values[0] * ms * mt * mw;
        assert!(
            (fit.fit.singular_values[0] / expected - 1.0).abs() < 1e-12,
            "{ms} {mt} {mw}: {:?} vs {expected}",
            fit.fit.singular_values
        );
    }
}

#[test]
fn rmsd_comes_from_the_residuals_and_resolves_tiny_misfits() {
    let mut rng = rng(20);
    for case in 0..200 {
        let source: Vec<_> = random_points(&mut rng, 12)
            .iter()
            .map(|p| p * 100.0)
            .collect();
        let r = random_rotation(&mut rng);
        let t = Vector3::new(50.0, -20.0, 10.0);
        let level = [1e-9, 1e-11, 1e-13][case % 3];
        let target: Vec<_> = source
            .iter()
            .map(|p| r * p + t + random_vector(&mut rng, level))
            .collect();
        let fit = fit_points(&PointProblem::new(&source, &target)).expect("valid");
        // Independent evaluation of the residuals of the returned (R, t).
        let sum: f64 = source
            .iter()
            .zip(&target)
            .map(|(p, q)| (q - (fit.fit.rotation * p + fit.translation)).norm_squared())
            .sum();
        let direct = (sum / 12.0).sqrt();
        // Round-off of the direct evaluation itself is ≈ ε·|target| ≈ 3e-14.
        assert!(
            (fit.rmsd - direct).abs() < 1e-13,
            "case {case}: {} vs {direct}",
            fit.rmsd
        );
        if level >= 1e-11 {
            assert!(
                fit.rmsd > 0.3 * level && fit.rmsd < 1.5 * level,
                "case {case}: {}",
                fit.rmsd
            );
        }
    }
}
