//! Against scipy: the chordal mean of `tests/data/means.json`, and the plain iterations of the
//! other three methods on clustered sets.

use super::*;

fn json_set(set: &Value) -> (String, Vec<UnitQuat>, Option<Vec<f64>>) {
    let label = set["label"].as_str().unwrap().to_owned();
    let rotations = set["quaternions"]
        .as_array()
        .unwrap()
        .iter()
        .map(|q| quat(std::array::from_fn(|i| q[i].as_f64().unwrap())))
        .collect();
    let weights = set["weights"]
        .as_array()
        .map(|w| w.iter().map(|x| x.as_f64().unwrap()).collect());
    (label, rotations, weights)
}

fn json_quat(v: &Value) -> UnitQuat {
    quat(std::array::from_fn(|i| v[i].as_f64().unwrap()))
}

#[test]
fn chordal_mean_matches_scipy_within_1e_12_weighted_and_unweighted() {
    let data: Value = serde_json::from_str(MEANS_JSON).unwrap();
    let sets = data["sets"].as_array().unwrap();
    assert_eq!(sets.len(), 20);
    for set in sets {
        let (label, rotations, weights) = json_set(set);
        let r = rotation_mean(&rotations, weights.as_deref(), MeanMethod::Chordal).unwrap();
        let want = json_quat(&set["chordal"]);
        let got = r.mean.canonical();
        let diff = got
            .iter()
            .zip(want.wxyz())
            .fold(0.0_f64, |m, (a, b)| m.max((a - b).abs()));
        assert!(
            diff <= 1e-12,
            "{label}: {got:?} vs scipy {:?} ({diff:e})",
            want.wxyz()
        );
        assert!(r.unique && r.converged && r.iterations == 0, "{label}");
        let f = objective_reference(&rotations, weights.as_deref(), MeanMethod::Chordal, &r.mean);
        assert!(
            (r.objective - f).abs() <= 1e-12 * f.max(1.0),
            "{label}: {} vs {f}",
            r.objective
        );
    }
}

#[test]
fn iterative_means_match_the_scipy_plain_iterations_on_clustered_sets() {
    let data: Value = serde_json::from_str(MEANS_JSON).unwrap();
    let mut compared = 0;
    for set in data["sets"].as_array().unwrap() {
        let (label, rotations, weights) = json_set(set);
        for method in ITERATIVE {
            let Some(want) = set.get(method.name()) else {
                continue;
            };
            let r = rotation_mean(&rotations, weights.as_deref(), method).unwrap();
            let d = geodesic_distance(&r.mean, &json_quat(want));
            // The plain iterations stop at a step of 1e-15 rad; Weiszfeld and MM converge
            // linearly, so their own error is up to ~1e-13 rad (slowest on the 3-point sets).
            assert!(
                d <= 1e-11,
                "{label} {method:?}: {d:e} from scipy's iteration"
            );
            assert!(r.converged && r.unique, "{label} {method:?}: {r:?}");
            compared += 1;
        }
    }
    assert_eq!(compared, 18);
}
