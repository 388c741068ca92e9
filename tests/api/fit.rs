//! `POST /v1/fit` through the real server: the reference problems, noise-free recovery by every
//! method, reflections, degenerate data, correlation input, lists with bad problems, covariance,
//! and every error with its pointer.

use crate::helpers::{TestApp, assert_problem, f64s, spawn_app, spawn_app_with};
use crate::support::{
    json_points as points_json, matrix_of as matrix, random_rotation, vector_of as vector,
};
use nalgebra::{Matrix3, UnitQuaternion, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde_json::{Value, json};

const METHODS: [&str; 3] = ["svd", "polar", "quaternion"];

fn reference() -> Value {
    serde_json::from_str(include_str!("../data/fit.json")).unwrap()
}

fn random_points(rng: &mut ChaCha8Rng, n: usize) -> Vec<Vector3<f64>> {
    crate::support::random_points(rng, n, 2.0)
}

/// The quaternion of the result is the canonical quaternion of its matrix.
fn assert_rotation_value(rotation: &Value) {
    let m = matrix(&rotation["matrix"]);
    let q = f64s(&rotation["quaternion"]);
    assert!(q[0] >= 0.0, "{rotation}");
    let from_q = UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(q[0], q[1], q[2], q[3]))
        .to_rotation_matrix()
        .into_inner();
    assert!((from_q - m).amax() < 1e-14, "{rotation}");
    assert!((m.determinant() - 1.0).abs() < 1e-14);
}

async fn fit(app: &TestApp, body: &Value) -> Value {
    let resp = app.post_json("/v1/fit", body).await;
    assert_eq!(resp.status, 200, "{}", resp.text());
    resp.json()
}

fn problem_of(p: &Value, method: &str) -> Value {
    json!({
        "source": p["source"], "target": p["target"], "weights": p["weights"],
        "translation": p["translation"], "scale": p["scale"], "method": method
    })
}

fn assert_matches_reference(got: &Value, p: &Value) {
    let label = p["label"].as_str().unwrap();
    let e = &p["expected"];
    let r = matrix(&got["rotation"]["matrix"]);
    assert!(
        (r - matrix(&e["rotation"])).amax() < 1e-10,
        "{label}: {r} vs {}",
        e["rotation"]
    );
    assert_rotation_value(&got["rotation"]);
    assert!(
        (vector(&got["translation"]) - vector(&e["translation"])).amax() < 1e-10,
        "{label}"
    );
    assert!((got["scale"].as_f64().unwrap() - e["scale"].as_f64().unwrap()).abs() < 1e-12);
    assert!(
        (got["rmsd"].as_f64().unwrap() - e["rmsd"].as_f64().unwrap()).abs() < 1e-10,
        "{label}: {} vs {}",
        got["rmsd"],
        e["rmsd"]
    );
    let (s, es) = (f64s(&got["singular_values"]), f64s(&e["singular_values"]));
    for (a, b) in s.iter().zip(&es) {
        assert!((a - b).abs() < 1e-10 * es[0], "{label}: {s:?} vs {es:?}");
    }
    assert_eq!(
        got["reflection_corrected"], e["reflection_corrected"],
        "{label}"
    );
}

#[tokio::test]
async fn the_reference_problems_of_fit_json_are_reproduced_through_http() {
    let app = spawn_app().await;
    let data = reference();
    let problems = data["problems"].as_array().unwrap();
    for p in problems {
        let got = fit(&app, &problem_of(p, "svd")).await;
        assert_matches_reference(&got, p);
        assert_eq!(got["method"], "svd");
        assert_eq!(got["rank"], if p["label"] == "coplanar" { 2 } else { 3 });
        assert_eq!(got["unique"], true);
    }
    // Every method, all problems in one list: same answers, in order.
    let list: Vec<Value> = METHODS
        .iter()
        .flat_map(|m| problems.iter().map(move |p| problem_of(p, m)))
        .collect();
    let got = fit(&app, &json!({ "problems": list })).await;
    let results = got["results"].as_array().unwrap();
    assert_eq!(results.len(), 3 * problems.len());
    for (k, r) in results.iter().enumerate() {
        assert_matches_reference(r, &problems[k % problems.len()]);
        assert_eq!(r["method"], METHODS[k / problems.len()]);
    }
}

#[tokio::test]
async fn noise_free_data_give_back_rotation_translation_and_scale_by_every_method() {
    let app = spawn_app().await;
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    for method in METHODS {
        for scale in [false, true] {
            let r = random_rotation(&mut rng);
            let t = Vector3::new(0.3, -1.2, 2.0);
            let s = if scale { 1.7 } else { 1.0 };
            let source = random_points(&mut rng, 20);
            let target: Vec<_> = source.iter().map(|p| s * r * p + t).collect();
            let weights: Vec<f64> = (0..20).map(|_| rng.random_range(0.5..2.0)).collect();
            let got = fit(
                &app,
                &json!({"source": points_json(&source), "target": points_json(&target),
                        "weights": weights, "method": method, "scale": scale}),
            )
            .await;
            assert!(
                (matrix(&got["rotation"]["matrix"]) - r).amax() < 1e-12,
                "{method}"
            );
            assert!((vector(&got["translation"]) - t).amax() < 1e-12, "{method}");
            assert!(
                (got["scale"].as_f64().unwrap() - s).abs() < 1e-12,
                "{method}"
            );
            assert!(got["rmsd"].as_f64().unwrap() < 1e-12);
            assert_eq!(got["unique"], true);
            assert_eq!(got["rank"], 3);
            assert_eq!(got["reflection_corrected"], false);
            assert!(got.get("reason").is_none() && got.get("non_unique").is_none());
            assert!(got.get("covariance").is_none() && got.get("rms_angle").is_none());
            assert_rotation_value(&got["rotation"]);
        }
    }
    // Vectors without translation: t is zero and the rotation is still exact.
    let r = random_rotation(&mut rng);
    let source = random_points(&mut rng, 5);
    let target: Vec<_> = source.iter().map(|p| r * p).collect();
    let got = fit(
        &app,
        &json!({"source": points_json(&source), "target": points_json(&target), "translation": false}),
    )
    .await;
    assert!((matrix(&got["rotation"]["matrix"]) - r).amax() < 1e-12);
    assert_eq!(got["translation"], json!([0.0, 0.0, 0.0]));
}

#[tokio::test]
async fn a_mirrored_target_gives_a_proper_rotation_with_the_reflection_corrected() {
    let app = spawn_app().await;
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    let source = random_points(&mut rng, 10);
    let target: Vec<_> = source
        .iter()
        .map(|p| Vector3::new(-p.x, p.y, p.z))
        .collect();
    for method in METHODS {
        let got = fit(
            &app,
            &json!({"source": points_json(&source), "target": points_json(&target), "method": method}),
        )
        .await;
        let r = matrix(&got["rotation"]["matrix"]);
        assert!((r.determinant() - 1.0).abs() < 1e-12, "{method}");
        assert!((r.transpose() * r - Matrix3::identity()).amax() < 1e-12);
        assert_eq!(got["reflection_corrected"], true, "{method}");
        assert!(got["rmsd"].as_f64().unwrap() > 0.01);
    }
}

#[tokio::test]
async fn collinear_points_give_a_non_unique_fit_with_the_axis() {
    let app = spawn_app().await;
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let r = random_rotation(&mut rng);
    let d = Vector3::new(1.0, 2.0, 2.0) / 3.0;
    let source: Vec<_> = [-1.5, -0.5, 0.25, 1.0, 2.0]
        .iter()
        .map(|&k| d * k)
        .collect();
    let target: Vec<_> = source.iter().map(|p| r * p + Vector3::x()).collect();
    let got = fit(
        &app,
        &json!({"source": points_json(&source), "target": points_json(&target)}),
    )
    .await;
    assert_eq!(got["unique"], false);
    assert_eq!(got["rank"], 1);
    let n = r * d; // the line in the target frame
    let axis = vector(&got["non_unique"]["axis"]);
    assert!(axis.cross(&n).norm() < 1e-12, "{axis} vs {n}");
    assert_eq!(got["non_unique"]["kind"], "any_rotation_about");
    assert_eq!(got["non_unique"]["cause"], "rank_1");
    let reason = got["reason"].as_str().unwrap();
    assert!(reason.starts_with("rank 1 (collinear points)"), "{reason}");
    let printed = format!("[{:.6}, {:.6}, {:.6}]", axis.x, axis.y, axis.z);
    assert!(reason.contains(&printed), "{reason} lacks {printed}");
    // The returned rotation is one of the optima: it maps the line onto the line.
    let fitted = matrix(&got["rotation"]["matrix"]);
    assert!((fitted * d).cross(&n).norm() < 1e-12);
    assert!(got["rmsd"].as_f64().unwrap() < 1e-12);
    // With noise asked, the covariance is null: the rotation about n is not determined.
    let got = fit(
        &app,
        &json!({"source": points_json(&source), "target": points_json(&target), "noise_sigma": 0.01}),
    )
    .await;
    assert_eq!(got["covariance"], Value::Null);
    assert_eq!(got["rms_angle"], Value::Null);
    // Coincident points: rank 0, any rotation, the identity.
    let same = vec![Vector3::new(1.0, 2.0, 3.0); 3];
    let got = fit(
        &app,
        &json!({"source": points_json(&same), "target": points_json(&same)}),
    )
    .await;
    assert_eq!(got["rank"], 0);
    assert_eq!(
        got["non_unique"],
        json!({"kind": "any_rotation", "cause": "rank_0"})
    );
    assert!(got["reason"].as_str().unwrap().starts_with("rank 0"));
    assert!((matrix(&got["rotation"]["matrix"]) - Matrix3::identity()).amax() < 1e-15);
}

#[tokio::test]
async fn a_correlation_matrix_gives_the_rotation_maximising_the_trace() {
    let app = spawn_app().await;
    let mut rng = ChaCha8Rng::seed_from_u64(4);
    let r = random_rotation(&mut rng);
    let k = r * Matrix3::from_diagonal(&Vector3::new(3.0, 2.0, 0.5));
    let rows: Vec<[f64; 3]> = (0..3).map(|i| [k[(i, 0)], k[(i, 1)], k[(i, 2)]]).collect();
    for method in METHODS {
        let got = fit(&app, &json!({"correlation": rows, "method": method})).await;
        assert!(
            (matrix(&got["rotation"]["matrix"]) - r).amax() < 1e-12,
            "{method}"
        );
        let s = f64s(&got["singular_values"]);
        for (a, b) in s.iter().zip([3.0, 2.0, 0.5]) {
            assert!((a - b).abs() < 1e-12);
        }
        assert_eq!(got["unique"], true);
        assert_eq!(got["method"], method);
        for key in ["translation", "scale", "rmsd", "covariance"] {
            assert!(got.get(key).is_none(), "{key}: {got}");
        }
    }
    // A rank-1 K: any rotation about v₁.
    let got = fit(
        &app,
        &json!({"correlation": [[0, 0, 0], [0, 0, 0], [0, 0, 2]]}),
    )
    .await;
    assert_eq!(got["rank"], 1);
    assert!(got["reason"].as_str().unwrap().starts_with("rank 1:"));
    assert!((vector(&got["non_unique"]["axis"]) - Vector3::z()).amax() < 1e-15);
}

#[tokio::test]
async fn a_bad_problem_in_a_list_spoils_only_itself() {
    let app = spawn_app().await;
    let data = reference();
    let good = problem_of(&data["problems"][0], "svd");
    let mut negative = good.clone();
    let mut w = vec![json!(1.0); 12];
    w[7] = json!(-0.5);
    negative["weights"] = json!(w);
    let mut shape = good.clone();
    shape["source"][0][1] = json!("zero");
    let list = json!({"problems": [good, negative, good, shape, {"correlation": [[1, 0, 0], [0, 1, 0], [0, 0, 1]]}]});
    let got = fit(&app, &list).await;
    let results = got["results"].as_array().unwrap();
    assert_eq!(results.len(), 5);
    for k in [0, 2] {
        assert_matches_reference(&results[k], &data["problems"][0]);
    }
    let e = &results[1]["error"];
    assert_eq!(e["status"], 422);
    assert_eq!(e["errors"][0]["pointer"], "/problems/1/weights/7");
    assert!(
        e["detail"]
            .as_str()
            .unwrap()
            .starts_with("/problems/1/weights/7")
    );
    let e = &results[3]["error"];
    assert_eq!(e["status"], 422);
    assert_eq!(e["errors"][0]["pointer"], "/problems/3/source/0/1");
    assert_eq!(results[4]["rank"], 3);
    // The same bad problem alone is a plain 422.
    let resp = app.post_json("/v1/fit", &list["problems"][1]).await;
    assert_problem(&resp, 422, "/weights/7");
    let resp = app.post_json("/v1/fit", &list["problems"][3]).await;
    assert_problem(&resp, 422, "/source/0/1");
    // A number out of range (no f64 holds 1e999) in one problem spoils only that problem.
    let mut huge = good.clone();
    huge["target"][2][0] = json!(12345.5);
    let body = format!(r#"{{"problems": [{good}, {huge}, {good}]}}"#).replace("12345.5", "1e999");
    let resp = app.post_raw("/v1/fit", body.as_bytes()).await;
    assert_eq!(resp.status, 200, "{}", resp.text());
    let results = resp.json()["results"].as_array().unwrap().clone();
    assert_matches_reference(&results[0], &data["problems"][0]);
    assert_matches_reference(&results[2], &data["problems"][0]);
    assert_eq!(results[1]["error"]["status"], 422);
    assert_eq!(
        results[1]["error"]["errors"][0]["pointer"],
        "/problems/1/target/2/0"
    );
}

#[tokio::test]
async fn target_noise_gives_the_covariance_and_rms_angle() {
    let app = spawn_app().await;
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let r = random_rotation(&mut rng);
    let source = random_points(&mut rng, 12);
    let target: Vec<_> = source.iter().map(|p| r * p).collect();
    let body = json!({"source": points_json(&source), "target": points_json(&target), "noise_sigma": 0.01});
    let got = fit(&app, &body).await;
    let v = matrix(&got["covariance"]);
    assert!((v - v.transpose()).amax() < 1e-18);
    assert!(v.symmetric_eigenvalues().min() > 0.0);
    let rms = got["rms_angle"].as_f64().unwrap();
    assert!((rms - v.trace().sqrt()).abs() < 1e-15);
    assert!(rms > 0.0 && rms < 0.05, "{rms}");
    // σ²I given as covariances is the same; degrees changes rms_angle only.
    let covs = vec![[[1e-4, 0.0, 0.0], [0.0, 1e-4, 0.0], [0.0, 0.0, 1e-4]]; 12];
    let mut body = body;
    body.as_object_mut().unwrap().remove("noise_sigma");
    body["covariances"] = json!(covs);
    body["degrees"] = json!(true);
    let got = fit(&app, &body).await;
    assert!((matrix(&got["covariance"]) - v).amax() < 1e-15 * v.amax().max(1.0));
    let deg = got["rms_angle"].as_f64().unwrap();
    assert!((deg - rms.to_degrees()).abs() < 1e-12, "{deg} vs {rms}");
}

#[tokio::test]
async fn every_invalid_problem_is_a_422_naming_its_element() {
    let app = spawn_app().await;
    let p3 = json!([[1, 0, 0], [0, 1, 0], [0, 0, 1]]);
    let eye = json!([[1, 0, 0], [0, 1, 0], [0, 0, 1]]);
    let cases: Vec<(Value, &str)> = vec![
        // fewer points than the fit needs
        (json!({"source": [], "target": []}), "/source"),
        (
            json!({"source": [[1, 2, 3]], "target": [[1, 2, 3]]}),
            "/source",
        ),
        (
            json!({"source": [], "target": [], "translation": false}),
            "/source",
        ),
        // mismatched lengths
        (
            json!({"source": p3, "target": [[1, 0, 0], [0, 1, 0]]}),
            "/target",
        ),
        (
            json!({"source": p3, "target": p3, "weights": [1, 1]}),
            "/weights",
        ),
        // weights
        (
            json!({"source": p3, "target": p3, "weights": [1, -1, 1]}),
            "/weights/1",
        ),
        (
            json!({"source": p3, "target": p3, "weights": [1, 1, "NaN"]}),
            "/weights/2",
        ),
        (
            json!({"source": p3, "target": p3, "weights": [1, null, 1]}),
            "/weights/1",
        ),
        (
            json!({"source": p3, "target": p3, "weights": [0, 0, 0]}),
            "/weights",
        ),
        // points
        (
            json!({"source": [[1, 0, 0], [0, true, 0], [0, 0, 1]], "target": p3}),
            "/source/1/1",
        ),
        (
            json!({"source": p3, "target": [[1, 0, 0], [0, 1, 0], [0, 0]]}),
            "/target/2",
        ),
        // scale with a target without spread
        (
            json!({"source": p3, "target": [[1, 1, 1], [1, 1, 1], [1, 1, 1]], "scale": true}),
            "/target",
        ),
        (
            json!({"source": [[1, 1, 1], [1, 1, 1], [1, 1, 1]], "target": p3, "scale": true}),
            "/source",
        ),
        // covariances
        (
            json!({"source": p3, "target": p3, "covariances": [eye, eye]}),
            "/covariances",
        ),
        (
            json!({"source": p3, "target": p3, "covariances": [eye, [[1, 0.1, 0], [0, 1, 0], [0, 0, 1]], eye]}),
            "/covariances/1",
        ),
        (
            json!({"source": p3, "target": p3, "covariances": [eye, eye, [[1, 0, 0], [0, 1, 0], [0, 0, -0.5]]]}),
            "/covariances/2",
        ),
        (
            json!({"source": p3, "target": p3, "covariances": [eye, eye, eye], "noise_sigma": 0.1}),
            "/noise_sigma",
        ),
        (
            json!({"source": p3, "target": p3, "noise_sigma": -0.1}),
            "/noise_sigma",
        ),
        // points and correlation, or neither
        (
            json!({"source": p3, "target": p3, "correlation": eye}),
            "/correlation",
        ),
        (json!({"target": p3, "correlation": eye}), "/correlation"),
        (json!({}), ""),
        (json!({"method": "polar"}), ""),
        (json!({"source": p3}), "/target"),
        (json!({"target": p3}), "/source"),
        (
            json!({"correlation": eye, "weights": [1, 1, 1]}),
            "/weights",
        ),
        (
            json!({"correlation": eye, "noise_sigma": 0.1}),
            "/noise_sigma",
        ),
        (
            json!({"correlation": [[1, 0, 0], [0, 1, "x"], [0, 0, 1]]}),
            "/correlation/1/2",
        ),
        // shape
        (
            json!({"source": p3, "target": p3, "method": "lsq"}),
            "/method",
        ),
        (
            json!({"source": p3, "target": p3, "translation": 1}),
            "/translation",
        ),
        // lists
        (json!({"problems": []}), "/problems"),
        (json!({"problems": {"source": p3}}), "/problems"),
    ];
    for (body, pointer) in cases {
        let resp = app.post_json("/v1/fit", &body).await;
        assert_problem(&resp, 422, pointer);
    }
    // Unknown keys are rejected, in a problem and next to `problems`.
    let resp = app
        .post_json(
            "/v1/fit",
            &json!({"source": p3, "target": p3, "wieghts": [1, 1, 1]}),
        )
        .await;
    assert_problem(&resp, 422, "/wieghts");
    let resp = app
        .post_json(
            "/v1/fit",
            &json!({"problems": [{"source": p3, "target": p3}], "scale": true}),
        )
        .await;
    assert_problem(&resp, 422, "/scale");
    // Malformed JSON is 400.
    let resp = app.post_raw("/v1/fit", b"{\"source\": [[1, 2, 3]").await;
    assert_eq!(resp.status, 400, "{}", resp.text());
}

#[tokio::test]
async fn the_item_limit_applies_to_points_and_problems() {
    let app = spawn_app_with(|c| c.max_items = 6).await;
    let p = |n: usize| {
        json!(
            (0..n)
                .map(|i| [i as f64, (i * i) as f64, 1.0])
                .collect::<Vec<_>>()
        )
    };
    let resp = app
        .post_json("/v1/fit", &json!({"source": p(7), "target": p(7)}))
        .await;
    assert_problem(&resp, 422, "/source");
    let one = json!({"source": p(2), "target": p(2)});
    let resp = app
        .post_json("/v1/fit", &json!({"problems": vec![one.clone(); 7]}))
        .await;
    assert_problem(&resp, 422, "/problems");
    // 2 + 2 + 2 points fit, the fourth problem crosses the limit.
    let resp = app
        .post_json("/v1/fit", &json!({"problems": vec![one.clone(); 4]}))
        .await;
    assert_problem(&resp, 422, "/problems/3/source");
    let resp = app
        .post_json("/v1/fit", &json!({"problems": vec![one; 3]}))
        .await;
    assert_eq!(resp.status, 200, "{}", resp.text());
}

#[tokio::test]
async fn a_large_list_is_computed_in_order() {
    let app = spawn_app().await;
    let mut rng = ChaCha8Rng::seed_from_u64(6);
    let source = random_points(&mut rng, 4);
    let rotations: Vec<Matrix3<f64>> = (0..5000).map(|_| random_rotation(&mut rng)).collect();
    let problems: Vec<Value> = rotations
        .iter()
        .map(|r| {
            let target: Vec<_> = source.iter().map(|p| r * p).collect();
            json!({"source": points_json(&source), "target": points_json(&target)})
        })
        .collect();
    let got = fit(&app, &json!({ "problems": problems })).await;
    let results = got["results"].as_array().unwrap();
    assert_eq!(results.len(), rotations.len());
    for (r, e) in results.iter().zip(&rotations) {
        assert!((matrix(&r["rotation"]["matrix"]) - e).amax() < 1e-12);
    }
}
