//! `POST /v1/essential/decompose` through the real server: the reference cases, scale
//! invariance of the order, noisy matrices, the positive-depth choice, the OpenCV mapping of the
//! docs, lists with bad matrices, and the errors with their pointers.

use crate::helpers::{TestApp, assert_problem, f64s, spawn_app};
use crate::support::{
    json_rows as rows, matrix_of as matrix, random_rotation_within, random_unit,
    vector_of as vector,
};
use nalgebra::{Matrix3, UnitQuaternion, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde_json::{Value, json};

const PATH: &str = "/v1/essential/decompose";

fn random_rotation(rng: &mut ChaCha8Rng) -> Matrix3<f64> {
    random_rotation_within(rng, 3.1)
}

/// G = h × R [Kanatani94 eq 40].
fn essential(h: &Vector3<f64>, r: &Matrix3<f64>) -> Matrix3<f64> {
    h.cross_matrix() * r
}

type Points = Vec<[f64; 2]>;

/// `n` scene points in front of both cameras of the motion (h, R): X = h + R X′ (Kanatani §IV),
/// as normalised image coordinates in the first and the second view.
fn scene(
    rng: &mut ChaCha8Rng,
    h: &Vector3<f64>,
    r: &Matrix3<f64>,
    n: usize,
) -> Option<(Points, Points)> {
    let (mut points, mut points_prime) = (Vec::new(), Vec::new());
    for _ in 0..500 * n {
        if points.len() == n {
            return Some((points, points_prime));
        }
        let x = 0.5 * h + random_unit(rng) * rng.random_range(1.0..10.0);
        let x_prime = r.transpose() * (x - h);
        if x.z > 0.2 && x_prime.z > 0.2 {
            points.push([x.x / x.z, x.y / x.z]);
            points_prime.push([x_prime.x / x_prime.z, x_prime.y / x_prime.z]);
        }
    }
    None
}

/// A random motion whose cameras see `n` points in common.
fn motion_and_scene(
    rng: &mut ChaCha8Rng,
    n: usize,
) -> (Vector3<f64>, Matrix3<f64>, (Points, Points)) {
    loop {
        let (h, r) = (random_unit(rng), random_rotation(rng));
        if let Some(s) = scene(rng, &h, &r, n) {
            return (h, r, s);
        }
    }
}

async fn decompose(app: &TestApp, body: &Value) -> Value {
    let resp = app.post_json(PATH, body).await;
    assert_eq!(resp.status, 200, "{}", resp.text());
    resp.json()
}

fn assert_rotation_value(rotation: &Value) {
    let m = matrix(&rotation["matrix"]);
    let q = f64s(&rotation["quaternion"]);
    assert!(q[0] >= 0.0);
    let from_q = UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(q[0], q[1], q[2], q[3]))
        .to_rotation_matrix()
        .into_inner();
    assert!((from_q - m).amax() < 1e-14, "{rotation}");
}

fn largest_component_is_positive(h: &Vector3<f64>) -> bool {
    let i = h.iamax();
    h[i] > 0.0
}

fn assert_motion(m: &Value, h: &Vector3<f64>, r: &Matrix3<f64>, tol: f64) {
    let (got_h, got_r) = (vector(&m["translation"]), matrix(&m["rotation"]["matrix"]));
    assert!((got_h - h).amax() < tol, "{got_h} vs {h}");
    assert!((got_r - r).amax() < tol, "{got_r} vs {r}");
    assert_rotation_value(&m["rotation"]);
}

#[tokio::test]
async fn the_reference_cases_give_the_truth_and_its_twin() {
    let app = spawn_app().await;
    let data: Value = serde_json::from_str(include_str!("../data/essential.json")).unwrap();
    for case in data["cases"].as_array().unwrap() {
        let got = decompose(&app, &json!({"matrix": case["G"]})).await;
        assert_eq!(got["decomposable"], true);
        assert!(got["residual"].as_f64().unwrap() < 1e-12);
        let s = f64s(&got["singular_values"]);
        assert!((s[0] - 1.0).abs() < 1e-12 && (s[1] - 1.0).abs() < 1e-12 && s[2].abs() < 1e-12);
        assert_eq!(got["selected"], Value::Null);
        let solutions = got["solutions"].as_array().unwrap();
        assert_eq!(solutions.len(), 2);
        let first = vector(&solutions[0]["translation"]);
        assert!(largest_component_is_positive(&first), "{first}");
        let (truth, twin) = (&case["truth"], &case["twin"]);
        let truth_first = (first - vector(&truth["h"])).amax() < 1e-10;
        let (a, b) = if truth_first {
            (truth, twin)
        } else {
            (twin, truth)
        };
        assert_motion(&solutions[0], &vector(&a["h"]), &matrix(&a["R"]), 1e-10);
        assert_motion(&solutions[1], &vector(&b["h"]), &matrix(&b["R"]), 1e-10);
    }
}

#[tokio::test]
async fn a_scaled_matrix_gives_the_same_solutions_in_the_same_order() {
    let app = spawn_app().await;
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    for _ in 0..20 {
        let g = essential(&random_unit(&mut rng), &random_rotation(&mut rng));
        let one = decompose(&app, &json!({"matrix": rows(&g)})).await;
        let five = decompose(
            &app,
            &json!({"matrix": rows(&(g * 5.0)), "normalize": true}),
        )
        .await;
        for k in 0..2 {
            let (a, b) = (&one["solutions"][k], &five["solutions"][k]);
            assert!((vector(&a["translation"]) - vector(&b["translation"])).amax() < 1e-12);
            let (ra, rb) = (
                matrix(&a["rotation"]["matrix"]),
                matrix(&b["rotation"]["matrix"]),
            );
            assert!((ra - rb).amax() < 1e-12);
        }
        assert_eq!(five["decomposable"], true);
        // Without normalisation the singular values keep the scale, and ‖G‖ ≠ √2 is not
        // decomposable.
        let raw = decompose(
            &app,
            &json!({"matrix": rows(&(g * 5.0)), "normalize": false}),
        )
        .await;
        assert!((f64s(&raw["singular_values"])[0] - 5.0).abs() < 1e-12);
        assert_eq!(raw["decomposable"], false);
    }
}

#[tokio::test]
async fn a_noisy_matrix_is_not_decomposable_but_still_resolves() {
    let app = spawn_app().await;
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    let (h, r) = (random_unit(&mut rng), random_rotation(&mut rng));
    let noisy = essential(&h, &r) + Matrix3::from_fn(|_, _| rng.random_range(-1e-3..1e-3));
    let got = decompose(&app, &json!({"matrix": rows(&noisy)})).await;
    assert_eq!(got["decomposable"], false);
    let residual = got["residual"].as_f64().unwrap();
    assert!(residual > 1e-6 && residual < 1e-2, "{residual}");
    let near = got["solutions"]
        .as_array()
        .unwrap()
        .iter()
        .any(|m| (vector(&m["translation"]) - h).amax() < 1e-2);
    assert!(near);
    // A looser tolerance accepts it.
    let got = decompose(&app, &json!({"matrix": rows(&noisy), "tolerance": 0.1})).await;
    assert_eq!(got["decomposable"], true);
}

#[tokio::test]
async fn correspondences_select_the_true_motion() {
    let app = spawn_app().await;
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    for (i, factor) in [2.0, -0.5, 1.0, -3.0].into_iter().enumerate() {
        let n = 10 + i;
        let (h, r, (points, points_prime)) = motion_and_scene(&mut rng, n);
        let g = essential(&h, &r) * factor;
        let got = decompose(
            &app,
            &json!({"matrix": rows(&g), "correspondences": {"points": points, "points_prime": points_prime}}),
        )
        .await;
        let selected = &got["selected"];
        assert_motion(selected, &h, &r, 1e-10);
        assert_eq!(selected["points_in_front"], n);
        assert_eq!(selected["sign"], if factor > 0.0 { 1 } else { -1 });
    }
}

#[tokio::test]
async fn the_opencv_mapping_of_the_docs_holds() {
    // OpenCV: x₂ᵀ E x₁ = 0, E = [t]× R, X₂ = R X₁ + t (camera 1 to camera 2).
    let app = spawn_app().await;
    let mut rng = ChaCha8Rng::seed_from_u64(4);
    for _ in 0..5 {
        let (r_cv, t_cv) = (random_rotation(&mut rng), random_unit(&mut rng));
        let e_cv = t_cv.cross_matrix() * r_cv;
        let (mut x1, mut x2) = (Vec::new(), Vec::new());
        while x1.len() < 12 {
            let p1 = Vector3::new(
                rng.random_range(-3.0..3.0),
                rng.random_range(-3.0..3.0),
                rng.random_range(-3.0..3.0),
            );
            let p2 = r_cv * p1 + t_cv;
            if p1.z > 0.2 && p2.z > 0.2 {
                x1.push([p1.x / p1.z, p1.y / p1.z]);
                x2.push([p2.x / p2.z, p2.y / p2.z]);
            }
        }
        // Views in order (x̃ = x₁, x̃′ = x₂): G = Eᵀ, R_cv = Rᵀ, t_cv = −Rᵀh.
        let got = decompose(
            &app,
            &json!({"matrix": rows(&e_cv.transpose()), "correspondences": {"points": x1, "points_prime": x2}}),
        )
        .await;
        let s = &got["selected"];
        let (h, r) = (vector(&s["translation"]), matrix(&s["rotation"]["matrix"]));
        assert_eq!(s["sign"], 1);
        assert!((r.transpose() - r_cv).amax() < 1e-10);
        assert!((-(r.transpose() * h) - t_cv).amax() < 1e-10);
        // Views swapped (x̃ = x₂, x̃′ = x₁): G = E, R_cv = R, t_cv = h.
        let got = decompose(
            &app,
            &json!({"matrix": rows(&e_cv), "correspondences": {"points": x2, "points_prime": x1}}),
        )
        .await;
        let s = &got["selected"];
        assert_eq!(s["sign"], 1);
        assert_motion(s, &t_cv, &r_cv, 1e-10);
    }
}

#[tokio::test]
async fn a_bad_matrix_in_a_list_spoils_only_itself() {
    let app = spawn_app().await;
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let (h, r, (points, points_prime)) = motion_and_scene(&mut rng, 8);
    let g = rows(&essential(&h, &r));
    let zero = json!([[0, 0, 0], [0, 0, 0], [0, 0, 0]]);
    let text = json!([[0, 0, 0], [1, "one", 0], [0, 0, 0]]);
    let got = decompose(
        &app,
        &json!({"matrices": [g, zero, g, text, g],
                "correspondences": {"points": points, "points_prime": points_prime}}),
    )
    .await;
    let results = got["results"].as_array().unwrap();
    assert_eq!(results.len(), 5);
    for k in [0, 2, 4] {
        assert_motion(&results[k]["selected"], &h, &r, 1e-10);
        assert_eq!(results[k]["selected"]["points_in_front"], 8);
    }
    let e = &results[1]["error"];
    assert_eq!(e["status"], 422);
    assert_eq!(e["errors"][0]["pointer"], "/matrices/1");
    let e = &results[3]["error"];
    assert_eq!(e["errors"][0]["pointer"], "/matrices/3/1/1");
    // A number out of range in one matrix spoils only that matrix.
    let body = format!(r#"{{"matrices": [{g}, [[0, 0, 0], [1, 1e999, 0], [0, 0, 0]], {g}]}}"#);
    let resp = app.post_raw(PATH, body.as_bytes()).await;
    assert_eq!(resp.status, 200, "{}", resp.text());
    let results = resp.json()["results"].as_array().unwrap().clone();
    assert!(results[0]["solutions"].is_array() && results[2]["solutions"].is_array());
    assert_eq!(
        results[1]["error"]["errors"][0]["pointer"],
        "/matrices/1/1/1"
    );
    // Alone, the zero matrix is a plain 422.
    let resp = app.post_json(PATH, &json!({"matrix": zero})).await;
    assert_problem(&resp, 422, "/matrix");
}

#[tokio::test]
async fn invalid_requests_are_422_naming_the_element() {
    let app = spawn_app().await;
    let g = json!([[0, -1, 0], [1, 0, 0], [0, 0, 0]]);
    let cases: Vec<(Value, &str)> = vec![
        (
            json!({"matrix": [[0, -1, 0], [1, 0, 0], [0, 0, "0"]]}),
            "/matrix/2/2",
        ),
        (
            json!({"matrix": [[0, -1, 0], [1, 0, "1e999"], [0, 0, 0]]}),
            "/matrix/1/2",
        ),
        (
            json!({"matrix": [[0, -1, 0], [1, 0, null], [0, 0, 0]]}),
            "/matrix/1/2",
        ),
        (json!({"matrix": [[0, -1, 0], [1, 0, 0]]}), "/matrix"),
        (
            json!({"matrix": g, "correspondences": {"points": [[0, 0], [1, 1]], "points_prime": [[0, 0]]}}),
            "/correspondences/points_prime/1",
        ),
        (
            json!({"matrix": g, "correspondences": {"points": [], "points_prime": []}}),
            "/correspondences/points",
        ),
        (
            json!({"matrices": [g, g], "correspondences": {"points": [[0, 0]], "points_prime": [[0, "x"]]}}),
            "/correspondences/points_prime/0/1",
        ),
        (json!({"matrix": g, "matrices": [g]}), "/matrices"),
        (json!({"matrices": []}), "/matrices"),
        (json!({"normalize": true}), ""),
        (json!({"matrix": g, "tolerance": -1e-6}), "/tolerance"),
        (json!({"matrices": [g], "tolerance": "loose"}), "/tolerance"),
        (json!({"matrix": g, "normalise": true}), "/normalise"),
    ];
    for (body, pointer) in cases {
        let resp = app.post_json(PATH, &body).await;
        assert_problem(&resp, 422, pointer);
    }
    let resp = app.post_raw(PATH, b"{\"matrix\": [[0, -1, 0]").await;
    assert_eq!(resp.status, 400, "{}", resp.text());
}

#[tokio::test]
async fn negative_zeros_are_written_as_zeros() {
    let app = spawn_app().await;
    // h = (0, 0, 1), R = I: the decomposition computes some components as −0.
    let resp = app
        .post_json(PATH, &json!({"matrix": [[0, -2, 0], [2, 0, 0], [0, 0, 0]]}))
        .await;
    assert_eq!(resp.status, 200, "{}", resp.text());
    assert!(!resp.text().contains("-0.0"), "{}", resp.text());
    let got = resp.json();
    assert_eq!(got["solutions"][0]["translation"], json!([0.0, 0.0, 1.0]));
    assert_eq!(got["solutions"][1]["translation"], json!([0.0, 0.0, -1.0]));
}
