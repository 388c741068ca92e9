//! Every bad input is a typed error that names its field and index.

use super::*;
use crate::geometry::distance::Metric;
use crate::geometry::essential::{EssentialError, EssentialField, EssentialOptions};
use crate::geometry::testing::at;
use RelativePoseField as F;
use nalgebra::Matrix3;

fn evaluate(
    q: &[UnitQuat],
    t: &[[f64; 3]],
    q_gt: &[UnitQuat],
    t_gt: &[[f64; 3]],
    failed: &[usize],
    options: &RelativePoseOptions,
) -> Result<RelativePoseEvaluation, RelativePoseError> {
    evaluate_relative_poses(
        Estimate::Poses(RelativePoses::new(PoseSide::Estimate, q, t)?),
        RelativePoses::new(PoseSide::Reference, q_gt, t_gt)?,
        failed,
        options,
    )
}

#[test]
fn every_bad_input_names_its_field_and_index() {
    let q = [UnitQuat::IDENTITY; 3];
    let t = [[1.0, 0.0, 0.0]; 3];
    let good = RelativePoseOptions::degrees();
    let with = |f: &dyn Fn(&mut RelativePoseOptions)| {
        let mut o = good.clone();
        f(&mut o);
        o
    };
    let mut nan_t = t;
    nan_t[2][1] = f64::NAN;
    let mut inf_t = t;
    inf_t[1][0] = f64::NEG_INFINITY;
    let mut zero_t = t;
    zero_t[1] = [0.0; 3];
    let cases: Vec<(
        Result<RelativePoseEvaluation, RelativePoseError>,
        RelativePoseError,
        Location,
        &str,
    )> = vec![
        (
            evaluate(&[], &[], &[], &[], &[], &good),
            RelativePoseError::Empty,
            at(F::EstimateRotations, &[]),
            "there are no pairs to evaluate",
        ),
        (
            evaluate(&q, &t[..2], &q, &t, &[], &good),
            RelativePoseError::LengthMismatch {
                field: F::EstimateTranslations,
                found: 2,
                expected: 3,
            },
            at(F::EstimateTranslations, &[2]),
            "estimate translations has 2 entries, expected one per pair (3)",
        ),
        (
            evaluate(&q, &t, &q[..1], &t[..1], &[], &good),
            RelativePoseError::LengthMismatch {
                field: F::ReferenceRotations,
                found: 1,
                expected: 3,
            },
            at(F::ReferenceRotations, &[1]),
            "reference rotations has 1 entries, expected one per pair (3)",
        ),
        (
            evaluate(&q, &nan_t, &q, &t, &[], &good),
            RelativePoseError::NonFiniteTranslation {
                field: F::EstimateTranslations,
                index: 2,
                component: 1,
            },
            at(F::EstimateTranslations, &[2, 1]),
            "estimate translations[2] component 1 is not a finite number",
        ),
        (
            evaluate(&q, &t, &q, &inf_t, &[], &good),
            RelativePoseError::NonFiniteTranslation {
                field: F::ReferenceTranslations,
                index: 1,
                component: 0,
            },
            at(F::ReferenceTranslations, &[1, 0]),
            "reference translations[1] component 0 is not a finite number",
        ),
        (
            evaluate(&q, &t, &q, &zero_t, &[], &good),
            RelativePoseError::ZeroReferenceTranslation { index: 1 },
            at(F::ReferenceTranslations, &[1]),
            "reference translation 1 is zero, so the angle to it is undefined (set \
             ignore_reference_translation_below > 0 to ignore such pairs' translations)",
        ),
        (
            evaluate(&q, &t, &q, &t, &[0, 3], &good),
            RelativePoseError::FailedOutOfRange {
                position: 1,
                index: 3,
                count: 3,
            },
            at(F::Failed, &[1]),
            "failed[1] = 3 is not a pair (there are 3)",
        ),
        (
            evaluate(&q, &t, &q, &t, &[], &with(&|o| o.thresholds.clear())),
            RelativePoseError::NoThresholds,
            at(F::Thresholds, &[]),
            "at least one threshold is needed",
        ),
        (
            evaluate(
                &q,
                &t,
                &q,
                &t,
                &[],
                &with(&|o| o.thresholds = vec![5.0, 0.0]),
            ),
            RelativePoseError::InvalidThreshold {
                index: 1,
                value: 0.0,
            },
            at(F::Thresholds, &[1]),
            "threshold 1 must be finite and greater than 0, got 0",
        ),
        (
            evaluate(&q, &t, &q, &t, &[], &with(&|o| o.thresholds = vec![-5.0])),
            RelativePoseError::InvalidThreshold {
                index: 0,
                value: -5.0,
            },
            at(F::Thresholds, &[0]),
            "threshold 0 must be finite and greater than 0, got -5",
        ),
        (
            evaluate(
                &q,
                &t,
                &q,
                &t,
                &[],
                &with(&|o| o.thresholds = vec![1.0, 2.0, f64::INFINITY]),
            ),
            RelativePoseError::InvalidThreshold {
                index: 2,
                value: f64::INFINITY,
            },
            at(F::Thresholds, &[2]),
            "threshold 2 must be finite and greater than 0, got inf",
        ),
        (
            evaluate(
                &q,
                &t,
                &q,
                &t,
                &[],
                &with(&|o| o.pair.ignore_reference_translation_below = -1.0),
            ),
            RelativePoseError::InvalidIgnoreThreshold { value: -1.0 },
            at(F::IgnoreReferenceTranslationBelow, &[]),
            "ignore_reference_translation_below must be finite and non-negative, got -1",
        ),
        (
            evaluate(&q, &t, &q, &t, &[], &with(&|o| o.pair.angle_scale = 0.0)),
            RelativePoseError::InvalidAngleScale { value: 0.0 },
            at(F::AngleScale, &[]),
            "the angle scale must be finite and greater than 0, got 0",
        ),
    ];
    for (got, want, location, message) in cases {
        let got = got.unwrap_err();
        assert_eq!(got, want);
        assert_eq!(got.location(), location, "{got:?}");
        assert_eq!(got.to_string(), message);
    }
    for (got, want, location, message) in [
        (
            RotationMetric::new(Metric::Frobenius, None).unwrap_err(),
            RelativePoseError::NotAnAngle {
                metric: Metric::Frobenius,
            },
            at(F::RotationMetric, &[]),
            "the rotation error must be an angle; frobenius is not (use geodesic, \
             quaternion_angle or euler)",
        ),
        (
            RotationMetric::new(Metric::Euler, None).unwrap_err(),
            RelativePoseError::MissingEulerSequence,
            at(F::EulerSequence, &[]),
            "the euler rotation metric needs an Euler sequence",
        ),
    ] {
        assert_eq!(got, want);
        assert_eq!(got.location(), location);
        assert_eq!(got.to_string(), message);
    }
    // NaN thresholds and scales
    let nan = evaluate(
        &q,
        &t,
        &q,
        &t,
        &[],
        &with(&|o| o.thresholds = vec![f64::NAN]),
    )
    .unwrap_err();
    assert!(
        matches!(nan, RelativePoseError::InvalidThreshold { index: 0, value } if value.is_nan())
    );
    let nan = evaluate(
        &q,
        &t,
        &q,
        &t,
        &[],
        &with(&|o| o.pair.angle_scale = f64::NAN),
    )
    .unwrap_err();
    assert!(matches!(nan, RelativePoseError::InvalidAngleScale { .. }));
    // an empty summary
    assert_eq!(
        summarize(&[], &[], &[], &[5.0]),
        Err(RelativePoseError::Empty)
    );
}

type Location = crate::geometry::location::Location<RelativePoseField>;

#[test]
fn malformed_correspondences_name_their_pair_point_and_coordinate() {
    let g = Matrix3::new(0.0, -1.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0);
    let two = [[0.0, 0.0], [1.0, 1.0]];
    let one = [[0.0, 0.0]];
    let nan = [[0.0, 0.0], [f64::NAN, 1.0]];
    let options = EssentialOptions::default();
    let matrices = [g, g];
    for convention in [EssentialConvention::Kanatani, EssentialConvention::OpenCv] {
        let mismatch: [PointLists<'_>; 2] = [(&two, &two), (&two, &one)];
        let got = estimates_from_essential(&matrices, &mismatch, convention, &options).unwrap_err();
        let want_error = EssentialError::LengthMismatch {
            index: 1,
            points: 2,
            points_prime: 1,
        };
        assert_eq!(
            got,
            RelativePoseError::Correspondences {
                pair: 1,
                error: want_error
            }
        );
        assert_eq!(got.location(), at(F::PointsPrime, &[1, 1]));
        assert_eq!(
            got.to_string(),
            "correspondences of pair 1: points has 2 entries but points_prime has 1: \
             correspondences must pair up"
        );
        // a NaN in the second list is named as in the second list, whatever the convention
        let bad: [PointLists<'_>; 2] = [(&two, &nan), (&two, &two)];
        let got = estimates_from_essential(&matrices, &bad, convention, &options).unwrap_err();
        let want_error = EssentialError::NonFinitePoint {
            field: EssentialField::PointsPrime,
            index: 1,
            coordinate: 0,
        };
        assert_eq!(
            got,
            RelativePoseError::Correspondences {
                pair: 0,
                error: want_error
            },
            "{convention:?}"
        );
        assert_eq!(got.location(), at(F::PointsPrime, &[0, 1, 0]));
    }
    let short: [PointLists<'_>; 1] = [(&two, &two)];
    let got = estimates_from_essential(&matrices, &short, EssentialConvention::Kanatani, &options)
        .unwrap_err();
    assert_eq!(
        got,
        RelativePoseError::LengthMismatch {
            field: F::Correspondences,
            found: 1,
            expected: 2
        }
    );
    assert_eq!(got.location(), at(F::Correspondences, &[1]));
    let loose = EssentialOptions {
        tolerance: -1.0,
        ..options
    };
    let pairs: [PointLists<'_>; 2] = [(&two, &two), (&two, &two)];
    let got = estimates_from_essential(&matrices, &pairs, EssentialConvention::Kanatani, &loose)
        .unwrap_err();
    assert_eq!(got, RelativePoseError::InvalidTolerance { value: -1.0 });
    assert_eq!(got.location(), at(F::Tolerance, &[]));
    // one pair at a time, the tolerance is checked there too
    let got =
        resolve_essential(0, &g, &two, &two, EssentialConvention::OpenCv, &loose).unwrap_err();
    assert_eq!(got, RelativePoseError::InvalidTolerance { value: -1.0 });
}
