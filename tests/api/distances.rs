//! `POST /v1/distances` and `GET /v1/distances/metrics` through the real server.

use crate::helpers::{assert_problem, f64s, spawn_app};
use serde_json::{Value, json};
use std::f64::consts::{FRAC_PI_2, PI};

fn reference() -> Value {
    serde_json::from_str(include_str!("../data/distances.json")).unwrap()
}

#[tokio::test]
async fn the_contract_example_gives_a_quarter_turn() {
    let app = spawn_app().await;
    let r = app
        .post_json(
            "/v1/distances",
            &json!({
                "a": {"quaternions": [[1, 0, 0, 0]]},
                "b": {"matrices": [[[1, 0, 0], [0, 0, -1], [0, 1, 0]]]},
                "metrics": ["geodesic", "frobenius"],
                "pairing": "elementwise",
                "euler_sequence": "ZYX",
                "degrees": false,
                "summary": true
            }),
        )
        .await;
    assert_eq!(r.status, 200, "{}", r.text());
    let v = r.json();
    assert_eq!(v["count"], 1);
    let g = f64s(&v["distances"]["geodesic"]);
    assert!((g[0] - FRAC_PI_2).abs() < 1e-15);
    // Φ5 = 2√2 sin(θ/2) = 2 for θ = π/2 [Huynh09 eq 26]
    assert!((f64s(&v["distances"]["frobenius"])[0] - 2.0).abs() < 1e-15);
    let s = &v["summary"]["geodesic"];
    for k in ["count", "mean", "rmse", "median", "std", "min", "max"] {
        assert!(s.get(k).is_some(), "{k}");
    }
    let text = r.text();
    let (g, f) = (
        text.find("\"geodesic\"").unwrap(),
        text.find("\"frobenius\"").unwrap(),
    );
    assert!(g < f, "the order asked for: {text}");
}

#[tokio::test]
async fn every_reference_pair_matches_mpmath_through_http() {
    let app = spawn_app().await;
    let r = reference();
    let cases = r["cases"].as_array().unwrap();
    let a: Vec<Value> = cases.iter().map(|c| c["q1"].clone()).collect();
    let b: Vec<Value> = cases.iter().map(|c| c["q2"].clone()).collect();
    let resp = app
        .post_json(
            "/v1/distances",
            &json!({"a": {"quaternions": a}, "b": {"quaternions": b}, "metrics": "all", "euler_sequence": "xyz"}),
        )
        .await;
    assert_eq!(resp.status, 200, "{}", resp.text());
    let v = resp.json();
    for name in [
        "quaternion_difference",
        "quaternion_angle",
        "quaternion_inner",
        "frobenius",
        "geodesic",
    ] {
        let got = f64s(&v["distances"][name]);
        for (c, g) in cases.iter().zip(got) {
            let label = c["label"].as_str().unwrap();
            let e = c["expected"][name].as_f64().unwrap();
            let tol = if label.starts_with("tiny-vs-identity") {
                1e-9 * e
            } else if label.starts_with("tiny-vs-random") {
                1e-14
            } else {
                1e-12
            };
            assert!((g - e).abs() <= tol, "{label} {name}: {g} vs {e}");
        }
    }
    assert_eq!(v["distances"].as_object().unwrap().len(), 6);
}

#[tokio::test]
async fn aliases_broadcasting_and_degrees() {
    let app = spawn_app().await;
    let resp = app
        .post_json(
            "/v1/distances",
            &json!({
                "a": {"axis_angles": [[0, 0, 1, 0]]},
                "b": {"axis_angles": [[0, 0, 1, 10], [0, 0, 1, 90], [1, 1, 0, 180]]},
                "metrics": ["phi6", "phi3", "phi4"],
                "degrees": true
            }),
        )
        .await;
    assert_eq!(resp.status, 200, "{}", resp.text());
    let v = resp.json();
    assert_eq!(v["count"], 3);
    let g = f64s(&v["distances"]["geodesic"]);
    for (x, e) in g.iter().zip([10.0, 90.0, 180.0]) {
        assert!((x - e).abs() < 1e-12, "{x} vs {e}");
    }
    // Φ3 is half of Φ6, and also in degrees; Φ4 is dimensionless.
    let h = f64s(&v["distances"]["quaternion_angle"]);
    assert!((h[1] - 45.0).abs() < 1e-12);
    let p4 = f64s(&v["distances"]["quaternion_inner"]);
    assert!((p4[1] - (1.0 - (PI / 4.0).cos())).abs() < 1e-15);
}

#[tokio::test]
async fn cross_pairing_gives_rows_of_len_b() {
    let app = spawn_app().await;
    let resp = app
        .post_json(
            "/v1/distances",
            &json!({
                "a": {"rotation_vectors": [[0, 0, 0], [0, 0, 0.5]]},
                "b": {"rotation_vectors": [[0, 0, 0.1], [0, 0, 0.2], [0, 0, 0.3]]},
                "pairing": "cross",
                "summary": true
            }),
        )
        .await;
    assert_eq!(resp.status, 200, "{}", resp.text());
    let v = resp.json();
    assert_eq!(v["count"], 6);
    assert_eq!(v["shape"], json!([2, 3]));
    let rows = v["distances"]["geodesic"].as_array().unwrap();
    assert_eq!(rows.len(), 2);
    let expected = [[0.1, 0.2, 0.3], [0.4, 0.3, 0.2]];
    for (row, e) in rows.iter().zip(expected) {
        for (x, y) in f64s(row).iter().zip(e) {
            assert!((x - y).abs() < 1e-15);
        }
    }
    let s = &v["summary"]["geodesic"];
    assert_eq!(s["count"], 6);
    assert!((s["median"].as_f64().unwrap() - 0.25).abs() < 1e-15);
    assert!((s["max"].as_f64().unwrap() - 0.4).abs() < 1e-15);
}

#[tokio::test]
async fn euler_metric_uses_the_canonical_domain_of_the_sequence() {
    let app = spawn_app().await;
    let r: Value = serde_json::from_str(include_str!("../data/euler.json")).unwrap();
    let c = &r["phi1"][0];
    let seq = c["sequence"].as_str().unwrap();
    // Given as quaternions with euler_sequence.
    let resp = app
        .post_json(
            "/v1/distances",
            &json!({"a": {"quaternions": [c["q1"]]}, "b": {"quaternions": [c["q2"]]},
                    "metrics": "euler", "euler_sequence": seq}),
        )
        .await;
    assert_eq!(resp.status, 200, "{}", resp.text());
    let d = f64s(&resp.json()["distances"]["euler"])[0];
    assert!((d - c["euler_distance"].as_f64().unwrap()).abs() < 1e-12);
    // Given as Euler angles of that sequence, outside the canonical domain (+2π on the first
    // angle): the sequence is taken from the batches and the value is the same.
    let mut a1 = f64s(&c["angles1"]);
    a1[0] += 2.0 * PI;
    let resp = app
        .post_json(
            "/v1/distances",
            &json!({"a": {"euler": [a1], "sequence": seq}, "b": {"euler": [c["angles2"]], "sequence": seq},
                    "metrics": "phi1"}),
        )
        .await;
    assert_eq!(resp.status, 200, "{}", resp.text());
    let d2 = f64s(&resp.json()["distances"]["euler"])[0];
    assert!((d2 - c["euler_distance"].as_f64().unwrap()).abs() < 1e-12);
    // Without a sequence and without two euler batches: 422 naming euler_sequence.
    let resp = app
        .post_json(
            "/v1/distances",
            &json!({"a": {"quaternions": [c["q1"]]}, "b": {"quaternions": [c["q2"]]}, "metrics": "all"}),
        )
        .await;
    assert_problem(&resp, 422, "/euler_sequence");
}

#[tokio::test]
async fn tiny_angles_survive_the_round_trip_through_json() {
    let app = spawn_app().await;
    let theta = 1e-12;
    let resp = app
        .post_json(
            "/v1/distances",
            &json!({"a": {"quaternions": [[1, 0, 0, 0]]},
                    "b": {"rotation_vectors": [[theta, 0, 0]]},
                    "metrics": ["geodesic", "quaternion_inner", "frobenius"]}),
        )
        .await;
    let v = resp.json();
    let g = f64s(&v["distances"]["geodesic"])[0];
    assert!(((g - theta) / theta).abs() < 1e-15, "{g}");
    let p4 = f64s(&v["distances"]["quaternion_inner"])[0];
    assert!(
        ((p4 - theta * theta / 8.0) / (theta * theta / 8.0)).abs() < 1e-12,
        "{p4}"
    );
}

#[tokio::test]
async fn the_catalog_lists_the_six_metrics_with_table_1() {
    let app = spawn_app().await;
    let resp = app.get("/v1/distances/metrics").await;
    assert_eq!(resp.status, 200);
    let v = resp.json();
    let ms = v["metrics"].as_array().unwrap();
    assert_eq!(ms.len(), 6);
    let names: Vec<&str> = ms.iter().map(|m| m["name"].as_str().unwrap()).collect();
    assert_eq!(
        names,
        [
            "euler",
            "quaternion_difference",
            "quaternion_angle",
            "quaternion_inner",
            "frobenius",
            "geodesic"
        ]
    );
    let geo = &ms[5];
    assert_eq!(geo["alias"], "phi6");
    assert_eq!(geo["equation"], "eq 23");
    assert_eq!(geo["unit"], "radian");
    assert_eq!(geo["bi_invariant"], true);
    assert!((geo["range"]["max"].as_f64().unwrap() - PI).abs() < 1e-15);
    assert_eq!(ms[3]["boundedly_equivalent_to"], json!([]));
    assert!((ms[4]["range"]["max"].as_f64().unwrap() - 2.0 * 2f64.sqrt()).abs() < 1e-15);
    assert!(ms.iter().all(|m| !m["cost"].as_array().unwrap().is_empty()));
}

#[tokio::test]
async fn distance_errors_name_the_offending_element() {
    let app = spawn_app().await;
    let cases = [
        (
            json!({"a": {"quaternions": [[1, 0, 0, 0], [0, 0, 0, 0]]}, "b": {"quaternions": [[1, 0, 0, 0]]}}),
            "/a/quaternions/1",
        ),
        (
            json!({"a": {"quaternions": [[1, 0, 0, 0]]}, "b": {"quaternions": [[1, 0, 0, true]]}}),
            "/b/quaternions/0/3",
        ),
        (
            json!({"a": {"quaternions": [[1, 0, 0, 0]]}, "b": {"quaternions": [[1, 0, 0, null]]}}),
            "/b/quaternions/0/3",
        ),
        (
            json!({"a": {"quaternions": [[1, 0, 0, "0"]]}, "b": {"quaternions": [[1, 0, 0, 0]]}}),
            "/a/quaternions/0/3",
        ),
        (
            json!({"a": {"quaternions": [[1, 0, 0]]}, "b": {"quaternions": [[1, 0, 0, 0]]}}),
            "/a/quaternions/0",
        ),
        (
            json!({"a": {"quaternions": []}, "b": {"quaternions": [[1, 0, 0, 0]]}}),
            "/a/quaternions",
        ),
        (json!({"a": {}, "b": {"quaternions": [[1, 0, 0, 0]]}}), "/a"),
        (
            json!({"a": {"quaternions": [[1, 0, 0, 0]], "euler": [[0, 0, 0]]}, "b": {"quaternions": [[1, 0, 0, 0]]}}),
            "/a",
        ),
        (
            json!({"a": {"matrices": [[[1, 0, 0], [0, 1, 0], [0, 0, -1]]]}, "b": {"quaternions": [[1, 0, 0, 0]]}}),
            "/a/matrices/0",
        ),
        (
            json!({"a": {"matrices": [[[1.1, 0, 0], [0, 1, 0], [0, 0, 1]]]}, "b": {"quaternions": [[1, 0, 0, 0]]}}),
            "/a/matrices/0",
        ),
        (
            json!({"a": {"matrices": [[[1, 0, 0], [0, 1, 0], [0, 0, 1]]], "tolerance": -1}, "b": {"quaternions": [[1, 0, 0, 0]]}}),
            "/a/tolerance",
        ),
        (
            json!({"a": {"axis_angles": [[0, 0, 0, 1]]}, "b": {"quaternions": [[1, 0, 0, 0]]}}),
            "/a/axis_angles/0",
        ),
        (
            json!({"a": {"euler": [[0, 0, 0]]}, "b": {"quaternions": [[1, 0, 0, 0]]}}),
            "/a/sequence",
        ),
        (
            json!({"a": {"euler": [[0, 0, 0]], "sequence": "XXY"}, "b": {"quaternions": [[1, 0, 0, 0]]}}),
            "/a/sequence",
        ),
        (
            json!({"a": {"quaternion": [[1, 0, 0, 0]]}, "b": {"quaternions": [[1, 0, 0, 0]]}}),
            "/a/quaternion",
        ),
        (
            json!({"a": {"quaternions": [[1, 0, 0, 0]]}, "b": {"quaternions": [[1, 0, 0, 0]]}, "metrics": ["geodesic", "nope"]}),
            "/metrics/1",
        ),
        (
            json!({"a": {"quaternions": [[1, 0, 0, 0]]}, "b": {"quaternions": [[1, 0, 0, 0]]}, "metrics": []}),
            "/metrics",
        ),
        (
            json!({"a": {"quaternions": [[1, 0, 0, 0]]}, "b": {"quaternions": [[1, 0, 0, 0]]}, "pairing": "zip"}),
            "/pairing",
        ),
        (
            json!({"a": {"quaternions": [[1, 0, 0, 0], [1, 0, 0, 0]]}, "b": {"quaternions": [[1, 0, 0, 0], [1, 0, 0, 0], [1, 0, 0, 0]]}}),
            "/b",
        ),
        (json!({"a": {"quaternions": [[1, 0, 0, 0]]}}), ""),
        (
            json!({"a": {"quaternions": [[1, 0, 0, 0]]}, "b": {"quaternions": [[1, 0, 0, 0]]}, "summary": 1}),
            "/summary",
        ),
    ];
    for (body, pointer) in cases {
        let resp = app.post_json("/v1/distances", &body).await;
        assert_problem(&resp, 422, pointer);
    }
}

#[tokio::test]
async fn orthonormalize_projects_a_noisy_matrix_onto_the_nearest_rotation() {
    let app = spawn_app().await;
    let noisy = json!([
        [1.001, 0.002, 0],
        [-0.001, 0.999, 0.003],
        [0, -0.002, 1.002]
    ]);
    let resp = app
        .post_json(
            "/v1/distances",
            &json!({"a": {"matrices": [noisy.clone()]}, "b": {"quaternions": [[1, 0, 0, 0]]}}),
        )
        .await;
    assert_problem(&resp, 422, "/a/matrices/0");
    let resp = app
        .post_json(
            "/v1/distances",
            &json!({"a": {"matrices": [noisy], "orthonormalize": true}, "b": {"quaternions": [[1, 0, 0, 0]]}}),
        )
        .await;
    assert_eq!(resp.status, 200, "{}", resp.text());
    // The nearest rotation of I + E is exp of the antisymmetric part of E to first order:
    // ω ≈ ((E32 − E23)/2, (E13 − E31)/2, (E21 − E12)/2) = (−0.0025, 0, −0.0015).
    let g = f64s(&resp.json()["distances"]["geodesic"])[0];
    let expected = (0.0025f64.powi(2) + 0.0015f64.powi(2)).sqrt();
    assert!((g - expected).abs() < 1e-5, "{g} vs {expected}");
    // A reflection is projected onto a proper rotation, not rejected.
    let resp = app
        .post_json(
            "/v1/distances",
            &json!({"a": {"matrices": [[[1, 0, 0], [0, 1, 0], [0, 0, -1]]], "orthonormalize": true}, "b": {"quaternions": [[1, 0, 0, 0]]}}),
        )
        .await;
    assert_eq!(resp.status, 200, "{}", resp.text());
}

#[tokio::test]
async fn a_large_batch_is_computed_and_health_stays_responsive() {
    let app = spawn_app().await;
    let n = 50_000;
    let a: Vec<[f64; 4]> = (0..n)
        .map(|i| {
            let t = i as f64 * 5e-5;
            [(t / 2.0).cos(), (t / 2.0).sin(), 0.0, 0.0]
        })
        .collect();
    let body =
        serde_json::to_vec(&json!({"a": {"quaternions": a}, "b": {"quaternions": [[1, 0, 0, 0]]}}))
            .unwrap();
    let big = app.post_raw("/v1/distances", &body);
    let health = app.get("/healthz");
    let (big, health) = tokio::join!(big, health);
    assert_eq!(health.status, 200);
    assert_eq!(big.status, 200);
    let g = f64s(&big.json()["distances"]["geodesic"]);
    assert_eq!(g.len(), n);
    for (i, x) in g.iter().enumerate() {
        let t = i as f64 * 5e-5;
        assert!((x - t).abs() < 1e-12, "{i}");
    }
}

/// Pairs 1e-12 to 1e-6 rad apart against random references (tests/data/tiny_angles.json,
/// mpmath 1.4.1 at 60 digits from the float inputs normalised exactly), through HTTP as JSON
/// (read correctly rounded) and as NPY parts (the exact bits), scalar first and scalar last:
/// every quaternion metric within 1e-9 relative.
#[tokio::test]
async fn tiny_angles_against_random_references_are_exact_through_json_and_npy() {
    use crate::helpers::Part;
    use rotation_service::api::binary::npy::{Dtype, Version, write_npy};
    let app = spawn_app().await;
    let r: Value = serde_json::from_str(include_str!("../data/tiny_angles.json")).unwrap();
    let cases: Vec<&Value> = r["cases"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|c| c["scales"] != "independent")
        .collect();
    let quats = |key: &str, last: bool| -> Vec<[f64; 4]> {
        cases
            .iter()
            .map(|c| {
                let q: [f64; 4] = std::array::from_fn(|i| c[key][i].as_f64().unwrap());
                if last { [q[1], q[2], q[3], q[0]] } else { q }
            })
            .collect()
    };
    let metrics = [
        "quaternion_difference",
        "quaternion_angle",
        "quaternion_inner",
        "frobenius",
        "geodesic",
    ];
    let check = |v: &Value, how: &str| {
        for m in metrics {
            let got = f64s(&v["distances"][m]);
            for (c, g) in cases.iter().zip(&got) {
                let want = c["expected"][m].as_f64().unwrap();
                let rel = ((g - want) / want).abs();
                assert!(rel <= 1e-9, "{how} {m}: {g} vs {want} ({rel:e}) for {c}");
            }
        }
    };
    for last in [false, true] {
        let (a, b) = (quats("q1", last), quats("q2", last));
        let resp = app
            .post_json(
                "/v1/distances",
                &json!({"a": {"quaternions": a, "scalar_last": last},
                        "b": {"quaternions": b, "scalar_last": last}, "metrics": metrics}),
            )
            .await;
        assert_eq!(resp.status, 200, "{}", resp.short());
        check(&resp.json(), &format!("JSON, scalar last {last}"));
        let npy = |q: &[[f64; 4]]| {
            let flat: Vec<f64> = q.iter().flatten().copied().collect();
            write_npy(Version::V1, Dtype::F8Le, false, &[q.len(), 4], &flat).unwrap()
        };
        let parts = vec![
            Part::request(
                &json!({"a": {"scalar_last": last}, "b": {"scalar_last": last}, "metrics": metrics}),
            ),
            Part::npy("a.quaternions", npy(&a)),
            Part::npy("b.quaternions", npy(&b)),
        ];
        let resp = app.post_multipart("/v1/distances", &parts, None).await;
        assert_eq!(resp.status, 200, "{}", resp.short());
        check(&resp.json(), &format!("NPY, scalar last {last}"));
    }
}

/// Quaternions from the smallest subnormals to the largest doubles are the rotations they
/// stand for (scaled exactly into the kernels' range); a NaN, an infinity or a zero is still a
/// 422 naming it, whichever of the kernels' paths read it.
#[tokio::test]
async fn quaternions_of_any_magnitude_give_their_distances_and_bad_ones_their_pointer() {
    use crate::helpers::Part;
    use rotation_service::api::binary::npy::{Dtype, Version, write_npy};
    let app = spawn_app().await;
    let unit = [0.5, -0.5, 0.5, 0.5];
    let turned = [0.0, 1.0, 0.0, 0.0];
    let want = {
        let resp = app
            .post_json(
                "/v1/distances",
                &json!({"a": {"quaternions": [unit]}, "b": {"quaternions": [turned]}, "metrics": "all", "euler_sequence": "ZYX"}),
            )
            .await;
        resp.json()["distances"].clone()
    };
    for scale in [5e-324 / 0.5, 1e-300, 1e-30, 1e30, 1e300, 1.7e308] {
        let a: Vec<f64> = unit.iter().map(|c| c * scale).collect();
        let b: Vec<f64> = turned.iter().map(|c| c * scale.sqrt()).collect();
        for metrics in [json!("geodesic"), json!("all")] {
            let resp = app
                .post_json(
                    "/v1/distances",
                    &json!({"a": {"quaternions": [a]}, "b": {"quaternions": [b]}, "metrics": metrics, "euler_sequence": "ZYX"}),
                )
                .await;
            assert_eq!(resp.status, 200, "{scale}: {}", resp.short());
            let got = &resp.json()["distances"];
            for (m, v) in got.as_object().unwrap() {
                let (g, w) = (f64s(v)[0], f64s(&want[m])[0]);
                assert!(
                    (g - w).abs() <= 1e-15 * w.max(1.0),
                    "{scale} {m}: {g} vs {w}"
                );
            }
        }
    }
    let mut q = [1.0, 0.0, 0.0, 0.0].repeat(40);
    for (i, bad) in [(7, f64::NAN), (19, f64::INFINITY)] {
        q[i * 4 + 1] = bad;
    }
    q[30 * 4..31 * 4].fill(0.0);
    let file = write_npy(Version::V1, Dtype::F8Le, false, &[40, 4], &q).unwrap();
    for metrics in [json!("geodesic"), json!(["geodesic", "phi4"])] {
        let parts = vec![
            Part::request(&json!({"b": {"quaternions": [[1, 0, 0, 0]]}, "metrics": metrics})),
            Part::npy("a.quaternions", file.clone()),
        ];
        let resp = app.post_multipart("/v1/distances", &parts, None).await;
        let v = crate::helpers::problem_of(&resp, 422);
        let pointers: Vec<&str> = v["errors"]
            .as_array()
            .unwrap()
            .iter()
            .map(|e| e["pointer"].as_str().unwrap())
            .collect();
        assert_eq!(
            pointers,
            ["/a/quaternions/7", "/a/quaternions/19", "/a/quaternions/30"],
            "{v}"
        );
    }
}
