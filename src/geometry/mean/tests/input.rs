//! Bad input as typed errors, single rotations, weights as multiplicities, bi-invariance.

use super::*;

#[test]
fn bad_sets_and_weights_are_typed_errors() {
    let set = [UnitQuat::IDENTITY, half_turn(Vector3::x())];
    for method in MeanMethod::ALL {
        assert_eq!(rotation_mean(&[], None, method), Err(MeanError::Empty));
        assert_eq!(
            rotation_mean(&set, Some(&[1.0]), method),
            Err(MeanError::WeightCountMismatch {
                rotations: 2,
                weights: 1
            })
        );
        assert_eq!(
            rotation_mean(&set, Some(&[1.0, -0.5]), method),
            Err(MeanError::NegativeWeight {
                index: 1,
                value: -0.5
            })
        );
        assert_eq!(
            rotation_mean(&set, Some(&[f64::NAN, 1.0]), method),
            Err(MeanError::NonFiniteWeight { index: 0 })
        );
        assert_eq!(
            rotation_mean(&set, Some(&[1.0, f64::INFINITY]), method),
            Err(MeanError::NonFiniteWeight { index: 1 })
        );
        assert_eq!(
            rotation_mean(&set, Some(&[0.0, 0.0]), method),
            Err(MeanError::AllWeightsZero)
        );
        // −0 is a zero weight, not a negative one.
        assert_eq!(
            rotation_mean(&set, Some(&[-0.0, 0.0]), method),
            Err(MeanError::AllWeightsZero)
        );
    }
    assert_eq!(
        spread(&set, None, &UnitQuat::IDENTITY, &[Metric::Euler], None),
        Err(MeanError::EulerSequenceRequired)
    );
    assert_eq!(
        MeanMethod::parse("karcher"),
        Err(UnknownMeanMethod("karcher".into()))
    );
    for m in MeanMethod::ALL {
        assert_eq!(MeanMethod::parse(m.name()), Ok(m));
    }
}

#[test]
fn a_single_rotation_is_its_own_mean_exactly_with_at_most_one_iteration() {
    let mut rng = rng(11);
    for _ in 0..50 {
        let q = random_quat(&mut rng);
        for method in MeanMethod::ALL {
            for weights in [None, Some(&[2.5][..])] {
                let r = rotation_mean(&[q], weights, method).unwrap();
                assert_eq!(r.mean, q, "{method:?}");
                assert!(r.iterations <= 1 && r.converged && r.unique && r.objective == 0.0);
            }
            // With zero-weight companions the rotation with the weight is the mean.
            let others = [random_quat(&mut rng), q, random_quat(&mut rng)];
            let r = rotation_mean(&others, Some(&[0.0, 1.0, 0.0]), method).unwrap();
            assert_eq!(r.mean, q, "{method:?}");
            assert!(r.iterations <= 1);
        }
    }
}

#[test]
fn weights_count_as_multiplicities() {
    let mut rng = rng(12);
    for trial in 0..30 {
        let set = random_cluster(&mut rng, 4, 0.4);
        let counts = [1usize, 3, 2, 5];
        let weights: Vec<f64> = counts.iter().map(|&c| c as f64).collect();
        let repeated: Vec<UnitQuat> = set
            .iter()
            .zip(counts)
            .flat_map(|(q, c)| std::iter::repeat_n(*q, c))
            .collect();
        for method in MeanMethod::ALL {
            let a = rotation_mean(&set, Some(&weights), method).unwrap();
            let b = rotation_mean(&repeated, None, method).unwrap();
            assert!(
                same_rotation_within(&a.mean, &b.mean, 1e-13),
                "{trial} {method:?}"
            );
            assert!((a.objective - b.objective).abs() <= 1e-12 * a.objective.max(1e-300));
            // Scaling every weight changes nothing.
            let scaled: Vec<f64> = weights.iter().map(|w| w * 1e-300).collect();
            let c = rotation_mean(&set, Some(&scaled), method).unwrap();
            assert!(
                same_rotation_within(&a.mean, &c.mean, 1e-14),
                "{trial} {method:?}"
            );
        }
    }
}

#[test]
fn every_method_is_bi_invariant() {
    let mut rng = rng(13);
    for trial in 0..40 {
        let set = random_cluster(&mut rng, 7, 0.3);
        let weights = random_weights(&mut rng, 7);
        let (g, h) = (random_quat(&mut rng), random_quat(&mut rng));
        let moved: Vec<UnitQuat> = set.iter().map(|q| g.compose(q).compose(&h)).collect();
        for method in MeanMethod::ALL {
            let a = rotation_mean(&set, Some(&weights), method).unwrap();
            let b = rotation_mean(&moved, Some(&weights), method).unwrap();
            let want = g.compose(&a.mean).compose(&h);
            assert!(
                same_rotation_within(&b.mean, &want, 1e-13),
                "{trial} {method:?}"
            );
        }
    }
}
