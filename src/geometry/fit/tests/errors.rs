//! Every invalid input is reported as its own error variant, at its location in the problem,
//! with its message; among many points, the first bad element in index order.

use crate::geometry::fit::*;
use crate::geometry::linalg::CovarianceDefect;
use crate::geometry::location::Location;
use crate::geometry::testing::*;
use nalgebra::{Matrix3, Vector3};

/// Noise given as one covariance per point.
fn covariance_noise(c: &[Matrix3<f64>]) -> Option<PointNoise<'_>> {
    Some(PointNoise::Covariances(c))
}

/// `problem` with weights `w`.
fn weighted<'a>(problem: PointProblem<'a>, w: &'a [f64]) -> PointProblem<'a> {
    PointProblem {
        weights: Some(w),
        ..problem
    }
}

/// `problem` with target covariances `c`.
fn with_covariances<'a>(problem: PointProblem<'a>, c: &'a [Matrix3<f64>]) -> PointProblem<'a> {
    PointProblem {
        noise: covariance_noise(c),
        ..problem
    }
}

/// Asserts that `problem` fails with `expected`, located at `location`, saying `message`.
fn assert_fails(
    problem: &PointProblem<'_>,
    expected: FitError,
    location: Location<FitField>,
    message: &str,
) {
    let error = fit_points(problem).expect_err("invalid problem");
    assert_eq!(error, expected);
    assert_eq!(error.location(), location, "{error:?}");
    assert_eq!(error.to_string(), message);
}

/// The three unit axes, as source and target of a valid problem.
const AXES: [Vector3<f64>; 3] = [
    Vector3::new(1.0, 0.0, 0.0),
    Vector3::new(0.0, 1.0, 0.0),
    Vector3::new(0.0, 0.0, 1.0),
];

#[test]
fn too_few_points_and_lists_of_the_wrong_length_name_their_list() {
    let ok = PointProblem::new(&AXES, &AXES);
    for (n, translation, needed) in [(0, false, 1), (0, true, 2), (1, true, 2)] {
        let problem = PointProblem {
            source: &AXES[..n],
            target: &AXES[..n],
            translation,
            ..ok
        };
        let message = format!(
            "{n} point(s) given, the fit needs at least {needed} (1 without translation, 2 \
             with translation)"
        );
        let expected = FitError::TooFewPoints { found: n, needed };
        assert_fails(&problem, expected, at(FitField::Source, &[]), &message);
    }
    let short_target = PointProblem {
        target: &AXES[..2],
        ..ok
    };
    let two = [Matrix3::identity(); 2];
    for (problem, field, name) in [
        (short_target, FitField::Target, "target"),
        (weighted(ok, &[1.0, 1.0]), FitField::Weights, "weights"),
        (
            with_covariances(ok, &two),
            FitField::Covariances,
            "covariances",
        ),
    ] {
        let message = format!("`{name}` has 2 entries, expected one per source point (3)");
        let expected = FitError::LengthMismatch {
            field,
            found: 2,
            expected: 3,
        };
        assert_fails(&problem, expected, at(field, &[]), &message);
    }
    // One point is enough without translation.
    let one = PointProblem {
        source: &AXES[..1],
        target: &AXES[..1],
        translation: false,
        ..ok
    };
    assert!(fit_points(&one).is_ok());
}

#[test]
fn bad_points_and_weights_are_reported_at_their_element() {
    let ok = PointProblem::new(&AXES, &AXES);
    let (mut bad_target, mut bad_source) = (AXES, AXES);
    bad_target[2].y = f64::NAN;
    bad_source[1].z = f64::INFINITY;
    for (field, [index, component], name) in [
        (FitField::Target, [2, 1], "target"),
        (FitField::Source, [1, 2], "source"),
    ] {
        let problem = match field {
            FitField::Target => PointProblem {
                target: &bad_target,
                ..ok
            },
            _ => PointProblem {
                source: &bad_source,
                ..ok
            },
        };
        let expected = FitError::NonFinitePoint {
            field,
            index,
            component,
        };
        let message = format!("{name} point {index} has a non-finite coordinate {component}");
        assert_fails(&problem, expected, at(field, &[index, component]), &message);
    }
    let negative = FitError::NegativeWeight {
        index: 1,
        value: -0.5,
    };
    let cases: [(&[f64], FitError, &[usize], &str); 3] = [
        (
            &[1.0, -0.5, 1.0],
            negative,
            &[1],
            "weight 1 is negative (-0.5)",
        ),
        (
            &[1.0, 1.0, f64::NAN],
            FitError::NonFiniteWeight { index: 2 },
            &[2],
            "weight 2 is not finite",
        ),
        (
            &[0.0, 0.0, 0.0],
            FitError::AllWeightsZero,
            &[],
            "all weights are zero",
        ),
    ];
    for (weights, expected, indices, message) in cases {
        assert_fails(
            &weighted(ok, weights),
            expected,
            at(FitField::Weights, indices),
            message,
        );
    }
    // Scale needs a spread on both sides; without scale a target without spread is fine.
    let same = [AXES[0]; 3];
    for (field, name) in [(FitField::Source, "source"), (FitField::Target, "target")] {
        let problem = PointProblem {
            source: if field == FitField::Source {
                &same
            } else {
                &AXES
            },
            target: if field == FitField::Target {
                &same
            } else {
                &AXES
            },
            scale: true,
            ..ok
        };
        let message =
            format!("scale asked but the {name} points have no spread about their centroid");
        assert_fails(
            &problem,
            FitError::ZeroSpread { field },
            at(field, &[]),
            &message,
        );
    }
    let no_spread = PointProblem {
        target: &same,
        ..ok
    };
    assert!(fit_points(&no_spread).is_ok());
}

#[test]
fn bad_noise_is_reported_at_its_covariance_or_sigma() {
    let ok = PointProblem::new(&AXES, &AXES);
    let mut non_finite = [Matrix3::identity() * 1e-4; 3];
    non_finite[1][(0, 2)] = f64::NAN;
    let mut asymmetric = [Matrix3::identity(); 3];
    asymmetric[2][(0, 1)] = 1e-2;
    let defect = CovarianceDefect::NonFinite { row: 0, col: 2 };
    let expected = FitError::InvalidCovariance { index: 1, defect };
    let location = at(FitField::Covariances, &[1]);
    let message = "covariance 1 has a non-finite entry";
    assert_fails(
        &with_covariances(ok, &non_finite),
        expected,
        location,
        message,
    );
    let defect = CovarianceDefect::NotSymmetric {
        row: 0,
        col: 1,
        relative_asymmetry: 1e-2,
    };
    let expected = FitError::InvalidCovariance { index: 2, defect };
    let location = at(FitField::Covariances, &[2]);
    assert_fails(
        &with_covariances(ok, &asymmetric),
        expected,
        location,
        "covariance 2 is not symmetric",
    );
    let mut indefinite = [Matrix3::identity(); 3];
    indefinite[2] = Matrix3::from_diagonal(&Vector3::new(1.0, 1.0, -0.01));
    let error = fit_points(&with_covariances(ok, &indefinite)).expect_err("indefinite");
    assert!(matches!(
        error,
        FitError::InvalidCovariance {
            index: 2,
            defect: CovarianceDefect::NotPositiveSemidefinite { min_eigenvalue, max_eigenvalue }
        } if (min_eigenvalue + 0.01).abs() < 1e-7 && (max_eigenvalue - 1.0).abs() < 1e-7
    ));
    assert_eq!(
        error.to_string(),
        "covariance 2 is not positive semi-definite"
    );
    // An asymmetry at the level of three printed digits is no error.
    asymmetric[2][(0, 1)] = 1e-5;
    assert!(fit_points(&with_covariances(ok, &asymmetric)).is_ok());
    for sigma in [-1.0, f64::NAN, f64::INFINITY] {
        let problem = PointProblem {
            noise: Some(PointNoise::Isotropic(sigma)),
            ..ok
        };
        let error = fit_points(&problem).expect_err("invalid sigma");
        assert!(
            matches!(error, FitError::InvalidNoiseSigma { value } if value.to_bits() == sigma.to_bits())
        );
        assert_eq!(error.location(), at(FitField::NoiseSigma, &[]));
        assert_eq!(
            error.to_string(),
            format!("noise_sigma must be finite and ≥ 0, got {sigma}")
        );
    }
}

#[test]
fn a_non_finite_correlation_entry_is_reported_at_its_row_and_column() {
    let mut k = Matrix3::identity();
    k[(1, 2)] = f64::NEG_INFINITY;
    k[(2, 0)] = f64::NAN;
    let error = try_fit_correlation(&k, FitMethod::Svd).expect_err("non-finite K");
    assert_eq!(error, FitError::NonFiniteCorrelation { row: 1, column: 2 });
    assert_eq!(error.location(), at(FitField::Correlation, &[1, 2]));
    assert_eq!(error.to_string(), "correlation entry (1, 2) is not finite");
    assert!(
        fit_correlation(&k, FitMethod::Svd)
            .rotation
            .iter()
            .all(|x| x.is_nan())
    );
}

#[test]
fn errors_among_many_points_name_the_first_bad_element() {
    let mut rng = rng(25);
    let n = 2000;
    let source = random_points(&mut rng, n);
    let target = random_points(&mut rng, n);
    let weights = vec![1.0; n];
    let ok = PointProblem {
        weights: Some(&weights),
        ..PointProblem::new(&source, &target)
    };
    let mut bad_source = source.clone();
    bad_source[1500].x = f64::NAN;
    bad_source[1700].z = f64::INFINITY;
    let mut bad_target = target.clone();
    bad_target[900].y = f64::NEG_INFINITY;
    let mut bad_weights = weights.clone();
    bad_weights[1200] = -1.0;
    bad_weights[1900] = f64::NAN;
    let mut later_weights = weights.clone();
    later_weights[1900] = f64::NAN;
    let mut covariances = vec![Matrix3::identity() * 1e-4; n];
    covariances[1400][(0, 1)] = 1.0;
    let zeros = vec![0.0; n];
    let cases = [
        (
            PointProblem {
                source: &bad_source,
                ..ok
            },
            at(FitField::Source, &[1500, 0]),
        ),
        (
            PointProblem {
                target: &bad_target,
                ..ok
            },
            at(FitField::Target, &[900, 1]),
        ),
        (
            PointProblem {
                source: &bad_source,
                target: &bad_target,
                ..ok
            },
            at(FitField::Target, &[900, 1]),
        ),
        (
            PointProblem {
                source: &bad_source,
                weights: Some(&bad_weights),
                ..ok
            },
            at(FitField::Weights, &[1200]),
        ),
        (
            PointProblem {
                weights: Some(&later_weights),
                ..ok
            },
            at(FitField::Weights, &[1900]),
        ),
        (
            PointProblem {
                source: &bad_source,
                noise: Some(PointNoise::Covariances(&covariances)),
                ..ok
            },
            at(FitField::Covariances, &[1400]),
        ),
        (
            PointProblem {
                weights: Some(&zeros),
                ..ok
            },
            at(FitField::Weights, &[]),
        ),
    ];
    for (problem, location) in cases {
        let error = fit_points(&problem).expect_err("invalid problem");
        assert_eq!(error.location(), location, "{error:?}");
    }
    // A huge but finite coordinate is no error (it takes the rescaled pass).
    let mut huge = source.clone();
    huge[1999].y = 1e300;
    assert!(
        fit_points(&PointProblem {
            source: &huge,
            ..ok
        })
        .is_ok()
    );
}

#[test]
fn method_names_are_the_short_names_of_the_three_theorems() {
    let names = FitMethod::ALL.map(FitMethod::name);
    assert_eq!(names, ["svd", "polar", "quaternion"]);
    assert_eq!(FitMethod::default(), FitMethod::Svd);
}
