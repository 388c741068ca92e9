//! Rank-deficient and improper problems (Kanatani 1994 Theorem 1, Lemmas 1–2) and the nearest
//! rotation of any matrix.

use super::*;
use crate::geometry::fit::*;
use crate::geometry::linalg::canonical_sign;
use crate::geometry::testing::*;
use nalgebra::{Matrix3, Rotation3, Vector3};
use rand::Rng;
use rand_distr::StandardNormal;

#[test]
fn a_mirrored_target_gives_a_proper_rotation_with_reflection_corrected() {
    let mut rng = rng(4);
    let source = random_points(&mut rng, 10);
    let r = random_rotation(&mut rng);
    let target: Vec<_> = source.iter().map(|p| -(r * p)).collect();
    for method in FitMethod::ALL {
        let fit = fit_points(&PointProblem {
            method,
            ..PointProblem::new(&source, &target)
        })
        .expect("valid");
        assert!(is_rotation(&fit.fit.rotation, 1e-14), "{method:?}");
        assert!(fit.fit.reflection_corrected && fit.fit.unique, "{method:?}");
        assert_eq!(fit.fit.rank, 3);
    }
}

#[test]
fn coplanar_points_give_a_unique_rank_two_fit() {
    let mut rng = rng(5);
    let r = random_rotation(&mut rng);
    let source = points_in_random_frame(&mut rng, 7, [1.0, 1.0, 0.0]);
    let target: Vec<_> = source
        .iter()
        .map(|p| r * p + Vector3::new(0.1, 0.2, 0.3))
        .collect();
    for method in FitMethod::ALL {
        let fit = fit_points(&PointProblem {
            method,
            ..PointProblem::new(&source, &target)
        })
        .expect("valid");
        assert_eq!(fit.fit.rank, 2, "{method:?}");
        assert!(fit.fit.unique && fit.fit.non_unique.is_none());
        assert!(!fit.fit.reflection_corrected);
        assert!((fit.fit.rotation - r).amax() < 1e-12, "{method:?}");
    }
}

#[test]
fn collinear_points_give_rank_one_and_the_target_line_as_axis() {
    let mut rng = rng(6);
    let r = random_rotation(&mut rng);
    let d = Vector3::new(0.3, -0.7, 1.1);
    let a = Vector3::new(0.1, 0.7, -1.3);
    let source: Vec<_> = (0..9).map(|i| a + (0.1 * i as f64) * d).collect();
    let target: Vec<_> = source
        .iter()
        .map(|p| r * p + Vector3::new(2.0, 0.0, -1.0))
        .collect();
    let rd = r * d;
    let mut rotations = Vec::new();
    for method in FitMethod::ALL {
        let fit = fit_points(&PointProblem {
            method,
            ..PointProblem::new(&source, &target)
        })
        .expect("valid");
        assert_rank_one_along(&fit.fit, &rd, 1e-14);
        // The returned rotation is optimal: it maps the source line onto the target line.
        assert!((fit.fit.rotation * d.normalize() - rd.normalize()).norm() < 1e-12);
        assert!(fit.rmsd < 1e-12);
        assert!(is_rotation(&fit.fit.rotation, 1e-14));
        rotations.push(fit.fit.rotation);
    }
    // The canonical choice is the same for every method.
    assert!((rotations[0] - rotations[1]).amax() < 1e-12);
    assert!((rotations[0] - rotations[2]).amax() < 1e-12);
}

#[test]
fn collinear_points_with_round_off_far_from_the_origin_are_still_rank_one() {
    let mut rng = rng(7);
    for case in 0..200 {
        let offset = [1.0, 1e3, 1e6][case % 3];
        let r = random_rotation(&mut rng);
        let a = random_vector(&mut rng, offset);
        let d = random_vector(&mut rng, 1.0);
        let source: Vec<_> = (0..12).map(|i| a + (0.1 * i as f64 + 0.3) * d).collect();
        let target: Vec<_> = source
            .iter()
            .map(|p| r * p + Vector3::repeat(0.7))
            .collect();
        let fit = fit_points(&PointProblem::new(&source, &target)).expect("valid");
        // The line direction itself is known to ≈ ε·offset / spread.
        assert_rank_one_along(&fit.fit, &(r * d), 1e-13 * offset / d.norm());
    }
}

#[test]
fn coincident_points_are_rank_zero_and_not_unique() {
    let p = Vector3::new(0.1, -0.3, 0.7);
    let q = Vector3::new(1.0 / 3.0, 2.0, -0.9);
    let source = vec![p; 5];
    let target = vec![q; 5];
    for method in FitMethod::ALL {
        let fit = fit_points(&PointProblem {
            method,
            ..PointProblem::new(&source, &target)
        })
        .expect("valid");
        assert_eq!(fit.fit.rank, 0);
        assert_eq!(fit.fit.non_unique, Some(NonUnique::AnyRotation));
        assert!(!fit.fit.unique);
        assert_eq!(fit.fit.rotation, Matrix3::identity());
        assert!((fit.translation - (q - p)).amax() < 1e-15);
    }
    assert_eq!(
        fit_correlation(&Matrix3::zeros(), FitMethod::Polar).non_unique,
        Some(NonUnique::AnyRotation)
    );
}

#[test]
fn an_improper_optimum_with_equal_minor_singular_values_is_not_unique() {
    let mut rng = rng(8);
    for _ in 0..100 {
        let v = random_rotation(&mut rng);
        let u = random_rotation(&mut rng) * Matrix3::from_diagonal(&Vector3::new(1.0, 1.0, -1.0));
        let k = v * Matrix3::from_diagonal(&Vector3::new(3.0, 1.0, 1.0)) * u.transpose();
        let axis = canonical_sign(&v.column(0).into_owned());
        for method in FitMethod::ALL {
            let fit = fit_correlation(&k, method);
            assert_eq!(fit.rank, 3);
            assert!(fit.reflection_corrected && !fit.unique);
            match fit.non_unique {
                Some(NonUnique::ReflectionAbout(n)) => assert!((n - axis).norm() < 1e-12),
                other => panic!("expected ReflectionAbout, got {other:?}"),
            }
            assert!(is_rotation(&fit.rotation, 1e-13));
            assert!(
                ((fit.rotation.transpose() * k).trace() - 3.0).abs() < 1e-12,
                "{method:?}"
            );
        }
    }
}

#[test]
fn nearest_rotation_returns_rotations_unchanged() {
    let mut rng = rng(9);
    for _ in 0..10_000 {
        let r = random_rotation(&mut rng);
        assert_eq!(nearest_rotation(&r), r);
    }
    assert_eq!(nearest_rotation(&Matrix3::identity()), Matrix3::identity());
}

#[test]
fn nearest_rotation_is_always_a_proper_rotation() {
    let mut rng = rng(10);
    for case in 0..10_000 {
        let r = random_rotation(&mut rng);
        let h = random_vector(&mut rng, 2.0);
        let (a, b) = (random_vector(&mut rng, 1.0), random_vector(&mut rng, 1.0));
        let magnitude = [1.0, 1e-300, 1e300, 1e-160, 1e160][case % 5];
        let m = match case % 6 {
            0 => Matrix3::from_fn(|_, _| rng.sample::<f64, _>(StandardNormal)),
            1 => -r,                   // det −1
            2 => h.cross_matrix() * r, // rank 2
            3 => a * b.transpose(),    // rank 1
            4 => r + Matrix3::from_fn(|_, _| rng.random_range(-1e-9..1e-9)),
            _ => Matrix3::from_diagonal(&Vector3::new(1.0, 1.0, -1e-12)),
        } * magnitude;
        let n = nearest_rotation(&m);
        assert!(is_rotation(&n, 1e-14), "case {case}: {m} → {n}");
    }
    assert_eq!(nearest_rotation(&Matrix3::zeros()), Matrix3::identity());
    assert!(
        nearest_rotation(&Matrix3::from_element(f64::NAN))
            .iter()
            .all(|x| x.is_nan())
    );
}

#[test]
fn nearest_rotation_of_a_rank_two_matrix_is_its_trace_maximiser() {
    let mut rng = rng(11);
    for case in 0..2000 {
        let (h, r) = (random_vector(&mut rng, 3.0), random_rotation(&mut rng));
        let m = h.cross_matrix() * r; // an essential matrix [h]×R
        let n = nearest_rotation(&m);
        // [h]× = ‖h‖ P_h J_h, so the maximiser is J_h R (Kanatani Prop. 2, Cor. 1).
        let j = Rotation3::from_axis_angle(
            &nalgebra::Unit::new_normalize(h),
            std::f64::consts::FRAC_PI_2,
        );
        assert!((n - j.matrix() * r).amax() < 1e-12, "case {case}");
        let best = (n.transpose() * m).trace();
        for _ in 0..20 {
            let q = random_rotation(&mut rng);
            assert!((q.transpose() * m).trace() <= best + 1e-12);
            let nudge = Rotation3::new(random_vector(&mut rng, 1e-4)).into_inner();
            assert!(((nudge * n).transpose() * m).trace() <= best + 1e-12);
        }
    }
}
