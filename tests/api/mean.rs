//! `POST /v1/rotations/mean` through the real server: scipy's `Rotation.mean` and scipy-side
//! iterations (tests/data/means.json), the first-order conditions and objectives of the
//! iterative methods computed here on nalgebra, an outlier that pulls the means but not the
//! medians, non-unique sets, a single rotation, degrees, spreads, lists with bad sets, and every
//! error with its pointer.

use crate::helpers::{TestApp, assert_problem, f64s, spawn_app};
use crate::support::{matrix_of, random_quaternion, random_unit, rng};
use nalgebra::{Matrix3, Quaternion, UnitQuaternion, Vector3};
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;
use serde_json::{Value, json};
use std::f64::consts::{PI, SQRT_2};

const PATH: &str = "/v1/rotations/mean";
const METHODS: [&str; 4] = ["chordal", "geodesic", "geodesic_median", "chordal_median"];
const ITERATIVE: [&str; 3] = ["geodesic", "geodesic_median", "chordal_median"];

/// First-order residuals, computed here from nalgebra quaternion products (≈ ε per term): the
/// Karcher gradient scales with the spread s, the medians' residuals are sums of unit vectors
/// and get a fixed bound. The service stops at steps of 1e-12·s (the geometry's STEP_RTOL).
const GRADIENT_RTOL: f64 = 1e-10;
const GRADIENT_ATOL: f64 = 1e-13;

fn reference() -> Value {
    serde_json::from_str(include_str!("../data/means.json")).unwrap()
}

async fn mean_of(app: &TestApp, body: &Value) -> Value {
    let resp = app.post_json(PATH, body).await;
    assert_eq!(resp.status, 200, "{}", resp.short());
    resp.json()
}

fn unit(q: &Value) -> UnitQuaternion<f64> {
    let q = f64s(q);
    assert_eq!(q.len(), 4, "not a quaternion: {q:?}");
    UnitQuaternion::from_quaternion(Quaternion::new(q[0], q[1], q[2], q[3]))
}

fn wxyz(q: &UnitQuaternion<f64>) -> [f64; 4] {
    [q.w, q.i, q.j, q.k]
}

fn json_quats(set: &[UnitQuaternion<f64>]) -> Value {
    json!(set.iter().map(wxyz).collect::<Vec<_>>())
}

/// The returned mean, checked to be one rotation in both forms (canonical quaternion = matrix).
fn returned_mean(result: &Value) -> UnitQuaternion<f64> {
    let q = f64s(&result["mean"]["quaternion"]);
    assert!(q[0] >= 0.0, "not canonical: {result}");
    let q = unit(&result["mean"]["quaternion"]);
    let m = matrix_of(&result["mean"]["matrix"]);
    assert!(
        (q.to_rotation_matrix().into_inner() - m).amax() < 1e-14,
        "{result}"
    );
    q
}

/// log(RᵀRᵢ) from nalgebra's product, the angle by atan2.
fn log_between(r: &UnitQuaternion<f64>, ri: &UnitQuaternion<f64>) -> Vector3<f64> {
    let p = r.inverse() * ri;
    let (w, v) = (p.w, p.vector().into_owned());
    let (w, v) = if w < 0.0 { (-w, -v) } else { (w, v) };
    let n = v.norm();
    if n == 0.0 {
        Vector3::zeros()
    } else {
        v * (2.0 * n.atan2(w) / n)
    }
}

fn matrix(q: &UnitQuaternion<f64>) -> Matrix3<f64> {
    q.to_rotation_matrix().into_inner()
}

fn weight(weights: Option<&[f64]>, i: usize) -> f64 {
    weights.map_or(1.0, |w| w[i])
}

/// The objective of `method` at `r`, from matrices and logs: Σ wᵢ‖R − Rᵢ‖², Σ wᵢθᵢ², Σ wᵢθᵢ,
/// Σ wᵢ‖R − Rᵢ‖.
fn objective(
    set: &[UnitQuaternion<f64>],
    weights: Option<&[f64]>,
    method: &str,
    r: &UnitQuaternion<f64>,
) -> f64 {
    let m = matrix(r);
    set.iter()
        .enumerate()
        .map(|(i, q)| {
            let chord = (m - matrix(q)).norm();
            let theta = log_between(r, q).norm();
            weight(weights, i)
                * match method {
                    "chordal" => chord * chord,
                    "geodesic" => theta * theta,
                    "geodesic_median" => theta,
                    "chordal_median" => chord,
                    _ => unreachable!("{method}"),
                }
        })
        .sum()
}

/// The first-order residual at `r` divided by Σ w (≤ 0 at an optimal data point of a median),
/// and the mean distance s of the set from `r`.
fn optimality(
    set: &[UnitQuaternion<f64>],
    weights: Option<&[f64]>,
    method: &str,
    r: &UnitQuaternion<f64>,
) -> (f64, f64) {
    let total: f64 = (0..set.len()).map(|i| weight(weights, i)).sum();
    let m = matrix(r);
    let (mut s, mut at_point) = (0.0, 0.0);
    let mut pull = Vector3::zeros();
    let mut a = Matrix3::zeros();
    for (i, q) in set.iter().enumerate() {
        let wi = weight(weights, i);
        let v = log_between(r, q);
        let theta = v.norm();
        s += wi * theta;
        if theta < 1e-13 {
            at_point += wi;
            continue;
        }
        match method {
            // [Hartley13 §6.1]: Σ wᵢ log(RᵀRᵢ) = 0
            "geodesic" => pull += v * wi,
            // [Hartley13 §6.3]: Σ wᵢ log(RᵀRᵢ)/θᵢ = 0 (or ≤ the weight at a data point)
            "geodesic_median" => pull += v * (wi / theta),
            // d/dω Σ wᵢ‖R exp([ω]×) − Rᵢ‖ = −√2 skew(Σ wᵢ RᵀRᵢ/‖R − Rᵢ‖) = 0
            "chordal_median" => {
                let mi = matrix(q);
                a += m.transpose() * mi * (wi / (m - mi).norm());
            }
            _ => unreachable!("{method}"),
        }
    }
    let g = if method == "chordal_median" {
        ((a - a.transpose()) * 0.5).norm()
    } else {
        pull.norm()
    };
    let g = if method != "geodesic" && at_point > 0.0 {
        g - at_point
    } else {
        g
    };
    (g / total, s / total)
}

fn assert_optimal(
    set: &[UnitQuaternion<f64>],
    weights: Option<&[f64]>,
    method: &str,
    r: &UnitQuaternion<f64>,
    label: &str,
) {
    let (g, s) = optimality(set, weights, method, r);
    let bound = if method == "geodesic" {
        GRADIENT_RTOL * s + GRADIENT_ATOL
    } else {
        GRADIENT_RTOL
    };
    assert!(
        g <= bound,
        "{label} {method}: residual {g:e} at spread {s:e}"
    );
}

/// No R·exp(τ s u), for 48 random axes u and τ = 0.1, 0.01, 0.001, has a lower objective.
fn assert_no_perturbation_lowers(
    rng: &mut ChaCha8Rng,
    set: &[UnitQuaternion<f64>],
    weights: Option<&[f64]>,
    method: &str,
    r: &UnitQuaternion<f64>,
    label: &str,
) {
    let (_, s) = optimality(set, weights, method, r);
    let f0 = objective(set, weights, method, r);
    for _ in 0..48 {
        let u = random_unit(rng);
        for tau in [1e-1, 1e-2, 1e-3] {
            let p = r * UnitQuaternion::from_scaled_axis(u * (tau * s));
            let f = objective(set, weights, method, &p);
            assert!(
                f >= f0 - 1e-13 * f0,
                "{label} {method}: the objective falls from {f0} to {f} at τ = {tau}"
            );
        }
    }
}

/// `n` rotations centre·exp(ξ), ξ normal with `sigma` per axis.
fn cluster(
    rng: &mut ChaCha8Rng,
    centre: &UnitQuaternion<f64>,
    n: usize,
    sigma: f64,
) -> Vec<UnitQuaternion<f64>> {
    (0..n)
        .map(|_| {
            let xi = Vector3::from_fn(|_, _| sigma * rng.sample::<f64, _>(StandardNormal));
            centre * UnitQuaternion::from_scaled_axis(xi)
        })
        .collect()
}

/// Whether two quaternions are one rotation within `tol` per component (q ~ −q).
fn same_rotation(a: &[f64], b: &[f64], tol: f64) -> bool {
    let dot: f64 = a.iter().zip(b).map(|(x, y)| x * y).sum();
    let s = if dot < 0.0 { -1.0 } else { 1.0 };
    a.iter().zip(b).all(|(x, y)| (x - s * y).abs() <= tol)
}

#[tokio::test]
async fn the_chordal_mean_matches_scipy_within_1e_12_weighted_and_unweighted() {
    let app = spawn_app().await;
    let data = reference();
    let sets = data["sets"].as_array().unwrap();
    assert_eq!(sets.len(), 20);
    // All twenty sets in one list, and each set alone.
    let problems: Vec<Value> = sets
        .iter()
        .map(|s| {
            let mut p = json!({"rotations": {"quaternions": s["quaternions"]}});
            if !s["weights"].is_null() {
                p["weights"] = s["weights"].clone();
            }
            p
        })
        .collect();
    let list = mean_of(&app, &json!({ "problems": problems })).await;
    let results = list["results"].as_array().unwrap();
    assert_eq!(results.len(), 20);
    for ((set, problem), listed) in sets.iter().zip(&problems).zip(results) {
        let label = set["label"].as_str().unwrap();
        let one = mean_of(&app, problem).await;
        assert_eq!(&one, listed, "{label}: a set alone and in a list");
        let got = f64s(&one["mean"]["quaternion"]);
        let want = f64s(&set["chordal"]);
        assert!(
            same_rotation(&got, &want, 1e-12),
            "{label}: {got:?} vs scipy {want:?}"
        );
        returned_mean(&one);
        assert_eq!(one["method"], "chordal");
        assert_eq!(one["iterations"], 0);
        assert_eq!(one["converged"], true);
    }
}

#[tokio::test]
async fn the_iterative_methods_match_scipy_side_iterations_on_the_clustered_sets() {
    let app = spawn_app().await;
    let data = reference();
    let mut compared = 0;
    for set in data["sets"].as_array().unwrap() {
        let label = set["label"].as_str().unwrap();
        for method in ITERATIVE {
            let Some(want) = set.get(method) else {
                continue;
            };
            let mut body =
                json!({"rotations": {"quaternions": set["quaternions"]}, "method": method});
            if !set["weights"].is_null() {
                body["weights"] = set["weights"].clone();
            }
            let r = mean_of(&app, &body).await;
            let d = log_between(&returned_mean(&r), &unit(want)).norm();
            // scipy's plain iterations stop at a step of 1e-15 rad; Weiszfeld and MM converge
            // linearly, so their own error is up to ~1e-13 rad.
            assert!(
                d <= 1e-11,
                "{label} {method}: {d:e} rad from scipy's iteration"
            );
            assert_eq!(r["unique"], true, "{label} {method}: {r}");
            assert_eq!(r["converged"], true, "{label} {method}: {r}");
            assert_eq!(r["method"], method);
            compared += 1;
        }
    }
    assert_eq!(compared, 18);
}

#[tokio::test]
async fn every_iterative_method_meets_its_optimality_condition_and_no_perturbation_lowers_it() {
    let app = spawn_app().await;
    let mut rng = rng(17);
    for trial in 0..6 {
        let n = [3, 5, 10, 25, 60, 200][trial];
        let sigma = [0.05, 0.3, 0.6][trial % 3];
        let centre = random_quaternion(&mut rng);
        let set = cluster(&mut rng, &centre, n, sigma);
        let weights: Option<Vec<f64>> =
            (trial % 2 == 1).then(|| (0..n).map(|_| rng.random_range(0.1..3.0)).collect());
        for method in ITERATIVE {
            let mut body =
                json!({"rotations": {"quaternions": json_quats(&set)}, "method": method});
            if let Some(w) = &weights {
                body["weights"] = json!(w);
            }
            let r = mean_of(&app, &body).await;
            let label = format!("trial {trial} (n {n}, σ {sigma})");
            assert_eq!(r["converged"], true, "{label} {method}: {r}");
            assert_eq!(r["unique"], true, "{label} {method}: {r}");
            let mean = returned_mean(&r);
            assert_optimal(&set, weights.as_deref(), method, &mean, &label);
            assert_no_perturbation_lowers(
                &mut rng,
                &set,
                weights.as_deref(),
                method,
                &mean,
                &label,
            );
            // The objective reported is the objective at the mean.
            let f = objective(&set, weights.as_deref(), method, &mean);
            let got = r["objective"].as_f64().unwrap();
            assert!(
                (got - f).abs() <= 1e-12 * f,
                "{label} {method}: {got} vs {f}"
            );
        }
    }
}

/// A tight cluster about the identity and one rotation 2.5 rad away (rotation vectors): the
/// README example.
fn outlier_set() -> Value {
    json!([
        [0.01, -0.005, 0.012],
        [0.02, 0.0, 0.0],
        [-0.02, 0.0, 0.0],
        [0.0, 0.02, 0.0],
        [0.0, -0.02, 0.0],
        [0.0, 0.0, 0.02],
        [0.0, 0.0, -0.02],
        [0.015, 0.015, 0.0],
        [-0.015, -0.015, 0.0],
        [0.0, 1.5, 2.0]
    ])
}

#[tokio::test]
async fn an_outlier_pulls_the_means_away_from_the_cluster_but_not_the_medians() {
    let app = spawn_app().await;
    let mut moved = [0.0; 4];
    for (k, method) in METHODS.into_iter().enumerate() {
        let body = json!({"rotations": {"rotation_vectors": outlier_set()}, "method": method});
        let r = mean_of(&app, &body).await;
        // The cluster's centre is the identity: the distance is the mean's angle.
        moved[k] = returned_mean(&r).angle();
        eprintln!("{method}: {:.4} rad from the cluster centre", moved[k]);
    }
    // The Karcher mean moves by about a tenth of the outlier's 2.5 rad, the chordal mean (whose
    // sin² saturates) by less; the medians stay inside the cluster (spread 0.02 rad).
    assert!(moved[0] > 0.05 && moved[1] > 0.2, "{moved:?}");
    assert!(moved[2] < 0.01 && moved[3] < 0.01, "{moved:?}");
    assert!(moved[1] > 20.0 * moved[2].max(moved[3]), "{moved:?}");
}

#[tokio::test]
async fn two_rotations_a_half_turn_apart_have_no_unique_mean_and_say_why() {
    let app = spawn_app().await;
    let mut rng = rng(6);
    for trial in 0..4 {
        let a = random_quaternion(&mut rng);
        let b = a * UnitQuaternion::from_scaled_axis(random_unit(&mut rng) * PI);
        let set = [a, b];
        for method in METHODS {
            let body = json!({"rotations": {"quaternions": json_quats(&set)}, "method": method});
            let r = mean_of(&app, &body).await;
            assert_eq!(r["unique"], false, "{trial} {method}: {r}");
            assert_eq!(r["converged"], true, "{trial} {method}: {r}");
            assert!(
                r["reason"].as_str().is_some_and(|s| !s.is_empty()),
                "{trial} {method}: {r}"
            );
            let kind = r["non_unique"]["kind"].as_str().unwrap();
            assert!(
                ["eigenvalue_tie", "distinct_minimisers", "flat_direction"].contains(&kind),
                "{kind}"
            );
            // The returned mean is still a minimiser: 8 = 2·(2√2)²/2 for Σ Φ5², π²/2 for Σ Φ6²
            // (the midpoint), π for Σ Φ6, 2√2 for Σ Φ5 (at one of the two).
            let want = match method {
                "chordal" => 8.0,
                "geodesic" => PI * PI / 2.0,
                "geodesic_median" => PI,
                _ => 2.0 * SQRT_2,
            };
            let f = objective(&set, None, method, &returned_mean(&r));
            assert!((f - want).abs() < 1e-12, "{trial} {method}: {f} vs {want}");
        }
        let body = json!({"rotations": {"quaternions": json_quats(&set)}});
        let r = mean_of(&app, &body).await;
        assert_eq!(r["non_unique"]["kind"], "eigenvalue_tie", "{r}");
        assert_eq!(r["non_unique"]["multiplicity"], 2, "{r}");
    }
}

#[tokio::test]
async fn a_single_rotation_is_its_own_mean_under_every_method() {
    let app = spawn_app().await;
    let mut rng = rng(3);
    let q = random_quaternion(&mut rng);
    for method in METHODS {
        let body = json!({
            "rotations": {"quaternions": [wxyz(&q)]},
            "weights": [0.7],
            "method": method,
            "spread": ["geodesic", "frobenius"]
        });
        let r = mean_of(&app, &body).await;
        let got = f64s(&r["mean"]["quaternion"]);
        assert!(same_rotation(&got, &wxyz(&q), 1e-15), "{method}: {r}");
        assert!(r["iterations"].as_u64().unwrap() <= 1, "{method}: {r}");
        assert_eq!(r["unique"], true, "{method}: {r}");
        assert!(r.get("reason").is_none() && r.get("non_unique").is_none());
        assert!(
            r["objective"].as_f64().unwrap().abs() < 1e-15,
            "{method}: {r}"
        );
        for metric in ["geodesic", "frobenius"] {
            for stat in ["mean", "rmse", "max"] {
                let x = r["spread"][metric][stat].as_f64().unwrap();
                assert!(x.abs() < 1e-15, "{method} {metric} {stat}: {x}");
            }
        }
    }
}

#[tokio::test]
async fn the_spread_is_the_weighted_mean_rms_and_max_of_the_distances_from_the_mean() {
    let app = spawn_app().await;
    let mut rng = rng(11);
    let centre = random_quaternion(&mut rng);
    let mut set = cluster(&mut rng, &centre, 12, 0.2);
    let mut weights: Vec<f64> = (0..12).map(|_| rng.random_range(0.2..2.0)).collect();
    // A far rotation of weight zero: it changes neither the mean nor any spread (max included).
    set.push(centre * UnitQuaternion::from_scaled_axis(Vector3::new(0.0, 3.0, 0.0)));
    weights.push(0.0);
    let body = json!({
        "rotations": {"quaternions": json_quats(&set)},
        "weights": weights,
        "method": "geodesic",
        "spread": ["frobenius", "phi6", "quaternion_angle"]
    });
    let r = mean_of(&app, &body).await;
    let spread = r["spread"].as_object().unwrap();
    let names: Vec<&str> = spread.keys().map(String::as_str).collect();
    assert_eq!(
        names,
        ["frobenius", "geodesic", "quaternion_angle"],
        "in the order asked"
    );
    let mean = returned_mean(&r);
    let total: f64 = weights.iter().sum();
    for metric in ["frobenius", "geodesic", "quaternion_angle"] {
        let d = |q: &UnitQuaternion<f64>| match metric {
            "frobenius" => (matrix(&mean) - matrix(q)).norm(),
            "geodesic" => log_between(&mean, q).norm(),
            _ => log_between(&mean, q).norm() / 2.0,
        };
        let ds: Vec<f64> = set.iter().map(d).collect();
        let want_mean = ds.iter().zip(&weights).map(|(d, w)| w * d).sum::<f64>() / total;
        let want_rmse =
            (ds.iter().zip(&weights).map(|(d, w)| w * d * d).sum::<f64>() / total).sqrt();
        let want_max = ds
            .iter()
            .zip(&weights)
            .filter(|(_, w)| **w > 0.0)
            .map(|(d, _)| *d)
            .fold(0.0, f64::max);
        for (stat, want) in [("mean", want_mean), ("rmse", want_rmse), ("max", want_max)] {
            let got = spread[metric][stat].as_f64().unwrap();
            assert!(
                (got - want).abs() < 1e-13,
                "{metric} {stat}: {got} vs {want}"
            );
        }
    }
    // Without the zero-weight rotation: the same mean.
    let body = json!({
        "rotations": {"quaternions": json_quats(&set[..12])},
        "weights": weights[..12],
        "method": "geodesic"
    });
    let without = mean_of(&app, &body).await;
    assert!(log_between(&mean, &returned_mean(&without)).norm() < 1e-14);
}

#[tokio::test]
async fn degrees_apply_to_input_angles_spreads_and_the_geodesic_objectives() {
    let app = spawn_app().await;
    let mut rng = rng(12);
    let vectors: Vec<[f64; 3]> = (0..7)
        .map(|_| {
            let v = random_unit(&mut rng) * rng.random_range(0.0..0.8);
            [v.x, v.y, v.z]
        })
        .collect();
    let degrees: Vec<[f64; 3]> = vectors.iter().map(|v| v.map(f64::to_degrees)).collect();
    let weights = [1.0, 2.0, 0.5, 1.5, 1.0, 3.0, 0.25];
    let total: f64 = weights.iter().sum();
    for method in METHODS {
        let body = |v: &Value, deg: bool| {
            json!({
                "rotations": {"rotation_vectors": v},
                "weights": weights,
                "method": method,
                "spread": ["all"],
                "euler_sequence": "ZYX",
                "degrees": deg
            })
        };
        let rad = mean_of(&app, &body(&json!(vectors), false)).await;
        let deg = mean_of(&app, &body(&json!(degrees), true)).await;
        let (qr, qd) = (returned_mean(&rad), returned_mean(&deg));
        assert!(log_between(&qr, &qd).norm() < 1e-12, "{method}");
        assert_eq!(rad["spread"].as_object().unwrap().len(), 6);
        for (metric, angle) in [
            ("euler", true),
            ("quaternion_difference", false),
            ("quaternion_angle", true),
            ("quaternion_inner", false),
            ("frobenius", false),
            ("geodesic", true),
        ] {
            let k = if angle { 180.0 / PI } else { 1.0 };
            for stat in ["mean", "rmse", "max"] {
                let (r, d) = (
                    rad["spread"][metric][stat].as_f64().unwrap(),
                    deg["spread"][metric][stat].as_f64().unwrap(),
                );
                assert!(
                    (d - r * k).abs() <= 1e-9 * (r * k).abs().max(1e-12),
                    "{method} {metric} {stat}: {d} vs {r}·{k}"
                );
            }
        }
        // The objective in the spreads' unit: Σ wΦ6² = W·rmse², Σ wΦ6 = W·mean.
        for r in [&rad, &deg] {
            let g = &r["spread"]["geodesic"];
            let f = r["objective"].as_f64().unwrap();
            let want = match method {
                "geodesic" => total * g["rmse"].as_f64().unwrap().powi(2),
                "geodesic_median" => total * g["mean"].as_f64().unwrap(),
                "chordal" => total * r["spread"]["frobenius"]["rmse"].as_f64().unwrap().powi(2),
                _ => total * r["spread"]["frobenius"]["mean"].as_f64().unwrap(),
            };
            assert!((f - want).abs() <= 1e-11 * want, "{method}: {f} vs {want}");
        }
    }
}

#[tokio::test]
async fn the_euler_spread_takes_the_sequence_of_an_euler_batch() {
    let app = spawn_app().await;
    let body = json!({
        "rotations": {"euler": [[10, 0, 0], [30, 0, 0]], "sequence": "ZYX"},
        "spread": ["euler", "geodesic"],
        "degrees": true,
        "method": "geodesic"
    });
    let r = mean_of(&app, &body).await;
    // Rotations about one axis: the Karcher mean is the mean angle, 20°, 10° from each.
    assert!(
        (returned_mean(&r).angle().to_degrees() - 20.0).abs() < 1e-12,
        "{r}"
    );
    for metric in ["geodesic", "euler"] {
        for stat in ["mean", "rmse", "max"] {
            let x = r["spread"][metric][stat].as_f64().unwrap();
            assert!((x - 10.0).abs() < 1e-10, "{metric} {stat}: {x}");
        }
    }
    let body = json!({"rotations": {"quaternions": [[1, 0, 0, 0]]}, "spread": ["phi1"]});
    assert_problem(&app.post_json(PATH, &body).await, 422, "/euler_sequence");
    let body = json!({"rotations": {"quaternions": [[1, 0, 0, 0]]}, "spread": ["euler"], "euler_sequence": "ZZY"});
    assert_problem(&app.post_json(PATH, &body).await, 422, "/euler_sequence");
}

#[tokio::test]
async fn bad_sets_are_422_at_the_element_they_name() {
    let app = spawn_app().await;
    let two = json!({"quaternions": [[1, 0, 0, 0], [0, 1, 0, 0]]});
    let cases = [
        (json!({"rotations": two, "weights": [0, 0]}), "/weights"),
        (json!({"rotations": two, "weights": [1, 0, 3]}), "/weights"),
        (json!({"rotations": two, "weights": [1]}), "/weights"),
        (
            json!({"rotations": {"quaternions": [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0]]}, "weights": [1, 2, -0.5]}),
            "/weights/2",
        ),
        (json!({"rotations": two, "weights": [1, "2"]}), "/weights/1"),
        (
            json!({"rotations": two, "weights": [1, true]}),
            "/weights/1",
        ),
        (
            json!({"rotations": {"quaternions": []}}),
            "/rotations/quaternions",
        ),
        (json!({"rotations": {}}), "/rotations"),
        (json!({"weights": [1]}), "/rotations"),
        (
            json!({"rotations": {"quaternions": [[0, 0, 0, 0]]}}),
            "/rotations/quaternions/0",
        ),
        (json!({"rotations": two, "method": "median"}), "/method"),
        (json!({"rotations": two, "method": "Chordal"}), "/method"),
        (json!({"rotations": two, "spread": []}), "/spread"),
        (
            json!({"rotations": two, "spread": ["geodesic", "l1"]}),
            "/spread/1",
        ),
        (json!({"rotations": two, "spread": "geodesic"}), "/spread"),
        (json!({"rotations": two, "colour": "red"}), "/colour"),
    ];
    for (body, pointer) in cases {
        let resp = app.post_json(PATH, &body).await;
        assert_problem(&resp, 422, pointer);
    }
    let resp = app.post_raw(PATH, b"{\"rotations\": ").await;
    crate::helpers::problem_of(&resp, 400);
}

#[tokio::test]
async fn a_list_answers_every_good_set_and_gives_each_bad_one_its_error() {
    let app = spawn_app().await;
    let good = json!({"rotations": {"rotation_vectors": [[0.1, 0, 0], [0.3, 0, 0]]}, "method": "geodesic"});
    let body = json!({"problems": [
        good,
        {"rotations": {"quaternions": [[1, 0, 0, 0], [0, 1, 0, 0]]}, "weights": [-1, 1]},
        {"rotations": {"rotation_vectors": [[0, 0.2, 0]]}},
        {"rotations": {"rotation_vectors": [[0, 0.2, 0]]}, "method": "karcher"},
        {"rotations": {"rotation_vectors": [[0, 0.2, 0]]}, "weights": "one"},
        {"rotations": {"quaternions": [[1, 0, 0, 0], [0, 1, 0, 0]]}, "weights": [0, 0]}
    ]});
    let v = mean_of(&app, &body).await;
    let results = v["results"].as_array().unwrap();
    assert_eq!(results.len(), 6);
    assert_eq!(results[0], mean_of(&app, &good).await);
    assert!((returned_mean(&results[0]).angle() - 0.2).abs() < 1e-15);
    assert!((returned_mean(&results[2]).angle() - 0.2).abs() < 1e-15);
    for (i, pointer) in [
        (1, "/problems/1/weights/0"),
        (3, "/problems/3/method"),
        (4, "/problems/4/weights"),
        (5, "/problems/5/weights"),
    ] {
        let e = &results[i]["error"];
        assert_eq!(e["status"], 422, "{i}: {e}");
        assert_eq!(e["errors"][0]["pointer"], pointer, "{i}: {e}");
    }
    assert_problem(
        &app.post_json(PATH, &json!({"problems": []})).await,
        422,
        "/problems",
    );
    assert_problem(
        &app.post_json(PATH, &json!({"problems": [good], "method": "geodesic"}))
            .await,
        422,
        "/method",
    );
}

#[tokio::test]
async fn a_long_list_is_answered_in_runs_each_set_as_if_alone() {
    // 150 sets (the list is solved in runs of consecutive sets, four at a time in registers):
    // sets of 4 to 30 rotations, weighted or not, every method, with bad sets scattered so
    // that runs and groups of four are broken up. Each good set's entry equals its answer as
    // a request of its own; each bad one names its element.
    let app = spawn_app().await;
    let mut rng = rng(20130622);
    let methods = [
        "chordal",
        "chordal",
        "geodesic",
        "geodesic_median",
        "chordal_median",
    ];
    let mut problems = Vec::new();
    let mut bad = Vec::new();
    for k in 0..150 {
        let n = rng.random_range(4..30);
        let center =
            UnitQuaternion::from_scaled_axis(Vector3::new(0.3, -0.2, 1.0) * (k as f64 / 50.0));
        let set = cluster(&mut rng, &center, n, 0.3);
        // The first 80 all chordal (whole groups of four take the chordal objective in lanes).
        let method = if k < 80 { "chordal" } else { methods[k % 5] };
        let mut problem = json!({"rotations": {"quaternions": json_quats(&set)}, "method": method});
        if k % 3 == 0 {
            let w: Vec<f64> = (0..n).map(|_| rng.random_range(0.1..2.0)).collect();
            problem["weights"] = json!(w);
        }
        match k % 17 {
            3 => {
                problem["weights"] = json!(vec![-1.0; n]);
                bad.push((k, format!("/problems/{k}/weights/0")));
            }
            9 => {
                problem["method"] = json!("mean");
                bad.push((k, format!("/problems/{k}/method")));
            }
            _ => {}
        }
        problems.push(problem);
    }
    let v = mean_of(&app, &json!({ "problems": problems })).await;
    let results = v["results"].as_array().unwrap();
    assert_eq!(results.len(), 150);
    for (k, pointer) in &bad {
        assert_eq!(
            results[*k]["error"]["errors"][0]["pointer"], *pointer,
            "{k}"
        );
    }
    for (k, (problem, result)) in problems.iter().zip(results).enumerate() {
        if bad.iter().all(|(b, _)| *b != k) {
            assert_eq!(*result, mean_of(&app, problem).await, "set {k}");
        }
    }
}
