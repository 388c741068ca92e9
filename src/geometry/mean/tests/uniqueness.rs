//! Sets without a unique mean: half-turn pairs, symmetric sets, and the two-rotation cases of
//! each method.

use super::*;

#[test]
fn two_rotations_a_half_turn_apart_have_no_unique_mean_under_any_method() {
    let mut rng = rng(6);
    for trial in 0..20 {
        let a = random_quat(&mut rng);
        let b = a.compose(&half_turn(random_axis(&mut rng)));
        let set = [a, b];
        for method in MeanMethod::ALL {
            let r = rotation_mean(&set, None, method).unwrap();
            assert!(!r.unique, "{trial} {method:?}: {r:?}");
            assert!(r.reason.is_some() && r.converged);
            // The result is still a minimiser: π²/2 for Σ Φ6², π for Σ Φ6, 4 for Σ Φ5², and
            // 2√2 (one data point, the other at 2√2) for Σ Φ5.
            let want = match method {
                MeanMethod::Chordal => 8.0,
                MeanMethod::Geodesic => PI * PI / 2.0,
                MeanMethod::GeodesicMedian => PI,
                MeanMethod::ChordalMedian => 2.0 * std::f64::consts::SQRT_2,
            };
            let f = objective_reference(&set, None, method, &r.mean);
            assert!(
                (f - want).abs() < 1e-12,
                "{trial} {method:?}: {f} vs {want}"
            );
        }
        // The chordal tie is an eigenvalue tie of multiplicity two.
        let r = rotation_mean(&set, None, MeanMethod::Chordal).unwrap();
        assert!(matches!(
            r.reason,
            Some(NonUniqueMean::EigenvalueTie {
                multiplicity: 2,
                ..
            })
        ));
    }
}

#[test]
fn symmetric_sets_have_no_unique_mean_under_any_method() {
    let mut rng = rng(7);
    for trial in 0..10 {
        let g = random_quat(&mut rng);
        // The Klein four-group {I, X, Y, Z half-turns}, and the cyclic group of order 3 about a
        // random axis, both moved by a random rotation g.
        let klein: Vec<UnitQuat> = [
            [1.0, 0.0, 0.0, 0.0],
            [0.0, 1.0, 0.0, 0.0],
            [0.0, 0.0, 1.0, 0.0],
            [0.0, 0.0, 0.0, 1.0],
        ]
        .map(|q| g.compose(&quat(q)))
        .to_vec();
        let axis = random_axis(&mut rng);
        let cyclic: Vec<UnitQuat> = (0..3)
            .map(|k| {
                g.compose(&UnitQuat::from_axis_angle(&axis, 2.0 * PI * k as f64 / 3.0).unwrap())
            })
            .collect();
        for (name, set, multiplicity) in [("klein", &klein, 4), ("cyclic", &cyclic, 2)] {
            for method in MeanMethod::ALL {
                let r = rotation_mean(set, None, method).unwrap();
                assert!(!r.unique, "{trial} {name} {method:?}: {r:?}");
                assert!(r.converged, "{trial} {name} {method:?}");
                if method == MeanMethod::Chordal {
                    assert!(
                        matches!(
                            r.reason,
                            Some(NonUniqueMean::EigenvalueTie { multiplicity: m, .. }) if m == multiplicity
                        ),
                        "{name}: {:?}",
                        r.reason
                    );
                } else {
                    Claim::new(set, None, method, r.mean, name).assert_optimal();
                }
            }
        }
    }
}

#[test]
fn the_geodesic_median_of_two_rotations_is_the_whole_segment_between_them() {
    for (a, b, r) in pair_means(8, MeanMethod::GeodesicMedian) {
        assert!(
            matches!(r.reason, Some(NonUniqueMean::FlatDirection { .. })),
            "{r:?}"
        );
        let d = geodesic_distance(&a, &b);
        let on_segment = geodesic_distance(&r.mean, &a) + geodesic_distance(&r.mean, &b);
        assert!((on_segment - d).abs() < 1e-12);
        // Unequal weights: the heavier rotation, exactly, and unique.
        assert_heavier_wins(MeanMethod::GeodesicMedian, [a, b], [1.0, 1.5], b);
    }
}

#[test]
fn the_chordal_median_of_two_rotations_is_either_of_them() {
    // Σ Φ5 is concave along the geodesic between them: its minima are the two ends.
    for (a, b, r) in pair_means(9, MeanMethod::ChordalMedian) {
        assert!(r.mean == a || r.mean == b, "{r:?}");
        assert!(
            matches!(r.reason, Some(NonUniqueMean::DistinctMinimisers { .. })),
            "{r:?}"
        );
        assert_heavier_wins(MeanMethod::ChordalMedian, [a, b], [2.0, 1.0], a);
    }
}

#[test]
fn the_karcher_mean_of_two_rotations_is_their_midpoint_and_unique_below_a_half_turn() {
    let mut rng = rng(10);
    for _ in 0..50 {
        let a = random_quat(&mut rng);
        let axis = random_axis(&mut rng);
        let t = rng.random_range(0.01..3.1);
        let b = a.compose(&rotvec(axis * t));
        let r = rotation_mean(&[a, b], None, MeanMethod::Geodesic).unwrap();
        let mid = a.compose(&rotvec(axis * (0.5 * t)));
        assert!(same_rotation_within(&r.mean, &mid, 1e-14), "{t}");
        assert!(r.unique, "{t}: {r:?}");
    }
}
