//! Status codes of the error envelope: 400, 413, 415, 404, 405, and that no input gives a 5xx.

use crate::helpers::{assert_problem, spawn_app, spawn_app_with};

use serde_json::json;

#[tokio::test]
async fn malformed_json_is_400_with_a_problem_body() {
    let app = spawn_app().await;
    for body in [&b"{\"a\": "[..], b"not json", b"{\"a\": {}} trailing", b""] {
        let resp = app.post_raw("/v1/distances", body).await;
        assert_eq!(resp.status, 400, "{}", resp.text());
        assert_eq!(
            resp.header("content-type"),
            Some("application/problem+json")
        );
        assert_eq!(resp.json()["status"], 400);
    }
}

#[tokio::test]
async fn wrong_or_missing_content_type_is_415() {
    let app = spawn_app().await;
    let body = serde_json::to_vec(
        &json!({"a": {"quaternions": [[1, 0, 0, 0]]}, "b": {"quaternions": [[1, 0, 0, 0]]}}),
    )
    .unwrap();
    let resp = app
        .request(
            "POST",
            "/v1/distances",
            &[("Content-Type", "text/plain")],
            &body,
        )
        .await;
    assert_eq!(resp.status, 415);
    assert_eq!(
        resp.header("content-type"),
        Some("application/problem+json")
    );
    assert_eq!(resp.json()["status"], 415);
    let resp = app.request("POST", "/v1/distances", &[], &body).await;
    assert_eq!(resp.status, 415);
    let resp = app
        .request(
            "POST",
            "/v1/distances",
            &[("Content-Type", "application/json; charset=utf-8")],
            &body,
        )
        .await;
    assert_eq!(resp.status, 200, "{}", resp.text());
}

#[tokio::test]
async fn a_body_over_the_limit_is_413() {
    let app = spawn_app_with(|c| c.body_limit = 1024).await;
    let q: Vec<[f64; 4]> = vec![[1.0, 0.0, 0.0, 0.0]; 200];
    let body =
        serde_json::to_vec(&json!({"a": {"quaternions": q}, "b": {"quaternions": [[1, 0, 0, 0]]}}))
            .unwrap();
    assert!(body.len() > 1024);
    let resp = app.post_raw("/v1/distances", &body).await;
    assert_eq!(resp.status, 413, "{}", resp.text());
    assert_eq!(
        resp.header("content-type"),
        Some("application/problem+json")
    );
    assert_eq!(resp.json()["status"], 413);
}

#[tokio::test]
async fn too_many_items_is_422() {
    let app = spawn_app_with(|c| c.max_items = 10).await;
    let q: Vec<[f64; 4]> = vec![[1.0, 0.0, 0.0, 0.0]; 11];
    let resp = app
        .post_json(
            "/v1/distances",
            &json!({"a": {"quaternions": q}, "b": {"quaternions": [[1, 0, 0, 0]]}}),
        )
        .await;
    assert_problem(&resp, 422, "/a/quaternions");
    let q4: Vec<[f64; 4]> = vec![[1.0, 0.0, 0.0, 0.0]; 4];
    let resp = app
        .post_json(
            "/v1/distances",
            &json!({"a": {"quaternions": q4}, "b": {"quaternions": q4}, "pairing": "cross"}),
        )
        .await;
    assert_problem(&resp, 422, "/pairing");
}

#[tokio::test]
async fn unknown_routes_and_methods_get_problem_bodies() {
    let app = spawn_app().await;
    let resp = app.get("/v1/nothing").await;
    assert_eq!(resp.status, 404);
    assert_eq!(
        resp.header("content-type"),
        Some("application/problem+json")
    );
    let resp = app.request("DELETE", "/v1/distances", &[], b"").await;
    assert_eq!(resp.status, 405);
    assert_eq!(
        resp.header("content-type"),
        Some("application/problem+json")
    );
}

#[tokio::test]
async fn hostile_numbers_never_give_a_server_error() {
    let app = spawn_app().await;
    let bodies: [&[u8]; 8] = [
        br#"{"a":{"quaternions":[[1e308,1e308,1e308,1e308]]},"b":{"quaternions":[[1,0,0,0]]}}"#,
        br#"{"a":{"quaternions":[[1e-320,0,0,0]]},"b":{"quaternions":[[1,0,0,0]]}}"#,
        br#"{"a":{"quaternions":[[1e999,0,0,0]]},"b":{"quaternions":[[1,0,0,0]]}}"#,
        br#"{"a":{"rotation_vectors":[[1e308,1e308,0]]},"b":{"quaternions":[[1,0,0,0]]}}"#,
        br#"{"a":{"axis_angles":[[1,0,0,1e308]]},"b":{"quaternions":[[1,0,0,0]]}}"#,
        br#"{"a":{"euler":[[1e308,-1e308,1e300]],"sequence":"ZYX"},"b":{"quaternions":[[1,0,0,0]]},"metrics":"all","euler_sequence":"zxz"}"#,
        br#"{"a":{"matrices":[[[1e308,0,0],[0,1e308,0],[0,0,1e308]]],"orthonormalize":true},"b":{"quaternions":[[1,0,0,0]]}}"#,
        br#"{"a":{"quaternions":[[NaN,0,0,0]]},"b":{"quaternions":[[1,0,0,0]]}}"#,
    ];
    for body in bodies {
        let resp = app.post_raw("/v1/distances", body).await;
        assert!(
            resp.status < 500,
            "{}: {}",
            String::from_utf8_lossy(body),
            resp.text()
        );
        if resp.status == 200 {
            let v = resp.json();
            for (_, vals) in v["distances"].as_object().unwrap() {
                assert!(vals.as_array().unwrap().iter().all(|x| x.is_f64()), "{v}");
            }
        }
    }
}
