//! `POST /v1/rotations/convert` through the real server.

use crate::helpers::{assert_problem, f64s, spawn_app};
use serde_json::{Value, json};

#[tokio::test]
async fn the_contract_example_converts_to_every_representation() {
    let app = spawn_app().await;
    let resp = app
        .post_json(
            "/v1/rotations/convert",
            &json!({"rotations": {"euler": [[0.1, 0.2, 0.3]], "sequence": "ZYX"},
                    "to": ["quaternion", "matrix", "rotation_vector", "axis_angle", "euler"],
                    "euler_sequence": "xyz", "scalar_last": false, "degrees": false}),
        )
        .await;
    assert_eq!(resp.status, 200, "{}", resp.text());
    let v = resp.json();
    assert_eq!(v["count"], 1);
    // Intrinsic ZYX (0.1, 0.2, 0.3) is extrinsic xyz (0.3, 0.2, 0.1).
    let e = f64s(&v["euler"][0]);
    for (x, y) in e.iter().zip([0.3, 0.2, 0.1]) {
        assert!((x - y).abs() < 1e-15);
    }
    // R = Rz(0.1) Ry(0.2) Rx(0.3): entry (3,1) is −sin(0.2).
    let m = &v["matrices"][0];
    assert!((m[2][0].as_f64().unwrap() + 0.2f64.sin()).abs() < 1e-15);
    let q = f64s(&v["quaternions"][0]);
    assert!(q[0] > 0.0);
    let rv = f64s(&v["rotation_vectors"][0]);
    let aa = f64s(&v["axis_angles"][0]);
    let norm = (rv[0] * rv[0] + rv[1] * rv[1] + rv[2] * rv[2]).sqrt();
    assert!((norm - aa[3]).abs() < 1e-15);
    for k in 0..3 {
        assert!((rv[k] / norm - aa[k]).abs() < 1e-15);
    }
}

#[tokio::test]
async fn conversions_match_scipy_for_every_sequence() {
    let app = spawn_app().await;
    let r: Value = serde_json::from_str(include_str!("../data/euler.json")).unwrap();
    for c in r["conversions"].as_array().unwrap() {
        let seq = c["sequence"].as_str().unwrap();
        let resp = app
            .post_json(
                "/v1/rotations/convert",
                &json!({"rotations": {"quaternions": [c["quaternion"]]}, "to": "euler", "euler_sequence": seq}),
            )
            .await;
        assert_eq!(resp.status, 200, "{}", resp.text());
        let got = f64s(&resp.json()["euler"][0]);
        let want = f64s(&c["angles"]);
        for (g, w) in got.iter().zip(want) {
            assert!((g - w).abs() < 1e-12, "{seq}: {got:?}");
        }
        // And back: the angles give the quaternion (canonical sign).
        let resp = app
            .post_json(
                "/v1/rotations/convert",
                &json!({"rotations": {"euler": [c["angles"]], "sequence": seq}, "to": ["quaternion"]}),
            )
            .await;
        let q = f64s(&resp.json()["quaternions"][0]);
        let mut e = f64s(&c["quaternion"]);
        if e[0] < 0.0 {
            e.iter_mut().for_each(|x| *x = -*x);
        }
        for (g, w) in q.iter().zip(e) {
            assert!((g - w).abs() < 1e-12, "{seq}");
        }
    }
}

#[tokio::test]
async fn quaternions_come_back_canonical_and_in_the_requested_order() {
    let app = spawn_app().await;
    let resp = app
        .post_json(
            "/v1/rotations/convert",
            &json!({"rotations": {"quaternions": [[0, 0, 0, -2], [-1, 0, 0, 0], [0, 0, 3, 0]], "scalar_last": true},
                    "to": ["quaternion"], "scalar_last": false}),
        )
        .await;
    assert_eq!(resp.status, 200, "{}", resp.text());
    let v = resp.json();
    // [x,y,z,w] = [0,0,0,-2] is w = −1 → canonical [1,0,0,0]; [-1,0,0,0] is x = −1, w = 0 →
    // [0,1,0,0]; [0,0,3,0] is z = 1 → [0,0,0,1].
    assert_eq!(
        v["quaternions"],
        json!([
            [1.0, 0.0, 0.0, 0.0],
            [0.0, 1.0, 0.0, 0.0],
            [0.0, 0.0, 0.0, 1.0]
        ])
    );
    let resp = app
        .post_json(
            "/v1/rotations/convert",
            &json!({"rotations": {"quaternions": [[0.5, 0.5, 0.5, 0.5]]}, "to": "quaternion", "scalar_last": true}),
        )
        .await;
    assert_eq!(resp.json()["quaternions"], json!([[0.5, 0.5, 0.5, 0.5]]));
}

#[tokio::test]
async fn degrees_apply_to_inputs_and_outputs() {
    let app = spawn_app().await;
    let resp = app
        .post_json(
            "/v1/rotations/convert",
            &json!({"rotations": {"axis_angles": [[0, 0, 2, 90]]}, "to": ["rotation_vector", "axis_angle", "euler"],
                    "euler_sequence": "ZYX", "degrees": true}),
        )
        .await;
    assert_eq!(resp.status, 200, "{}", resp.text());
    let v = resp.json();
    let rv = f64s(&v["rotation_vectors"][0]);
    assert!((rv[2] - 90.0).abs() < 1e-12);
    let aa = f64s(&v["axis_angles"][0]);
    assert!((aa[2] - 1.0).abs() < 1e-15 && (aa[3] - 90.0).abs() < 1e-12);
    let e = f64s(&v["euler"][0]);
    assert!((e[0] - 90.0).abs() < 1e-12 && e[1].abs() < 1e-12 && e[2].abs() < 1e-12);
}

#[tokio::test]
async fn default_targets_and_errors() {
    let app = spawn_app().await;
    let resp = app
        .post_json(
            "/v1/rotations/convert",
            &json!({"rotations": {"rotation_vectors": [[0, 0, 0]]}}),
        )
        .await;
    assert_eq!(resp.status, 200);
    let v = resp.json();
    for k in ["quaternions", "matrices", "rotation_vectors", "axis_angles"] {
        assert!(v.get(k).is_some(), "{k}");
    }
    assert!(v.get("euler").is_none());
    let resp = app
        .post_json(
            "/v1/rotations/convert",
            &json!({"rotations": {"rotation_vectors": [[0, 0, 0]]}, "to": "euler"}),
        )
        .await;
    assert_problem(&resp, 422, "/euler_sequence");
    let resp = app
        .post_json(
            "/v1/rotations/convert",
            &json!({"rotations": {"rotation_vectors": [[0, 0, 0]]}, "to": ["matrix", "spinor"]}),
        )
        .await;
    assert_problem(&resp, 422, "/to");
    let resp = app
        .post_json(
            "/v1/rotations/convert",
            &json!({"rotations": {"rotation_vectors": [[0, 0, "x"]]}}),
        )
        .await;
    assert_problem(&resp, 422, "/rotations/rotation_vectors/0/2");
}
