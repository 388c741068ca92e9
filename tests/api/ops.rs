//! Operations: metrics, request ids, API keys, CORS, load shedding, the request timeout and the
//! slow-client header timeout.

use crate::helpers::{spawn_app, spawn_app_with};
use serde_json::json;
use std::time::Duration;
use tokio::io::{AsyncReadExt, AsyncWriteExt};

fn one_pair() -> Vec<u8> {
    serde_json::to_vec(
        &json!({"a": {"quaternions": [[1, 0, 0, 0]]}, "b": {"quaternions": [[0, 1, 0, 0]]}}),
    )
    .unwrap()
}

#[tokio::test]
async fn metrics_count_requests_by_route_and_status_with_histograms() {
    let app = spawn_app().await;
    assert_eq!(app.post_raw("/v1/distances", &one_pair()).await.status, 200);
    assert_eq!(app.post_raw("/v1/distances", b"{").await.status, 400);
    let text = app.get("/metrics").await.text();
    assert!(
        text.contains(
            r#"rotsvc_requests_total{route="/v1/distances",method="POST",status="200"} 1"#
        ),
        "{text}"
    );
    assert!(
        text.contains(
            r#"rotsvc_requests_total{route="/v1/distances",method="POST",status="400"} 1"#
        )
    );
    assert!(text.contains(r#"rotsvc_request_duration_seconds_count{route="/v1/distances"} 2"#));
    assert!(text.contains(r#"rotsvc_items_per_request_bucket{route="/v1/distances",le="1"} 1"#));
    assert!(
        text.contains("rotsvc_in_flight_requests 1"),
        "the /metrics request itself"
    );
    assert!(text.contains("rotsvc_shed_requests_total 0"));
    // Unknown paths share one label: raw paths never become label values.
    app.get("/no/such/path/123").await;
    let text = app.get("/metrics").await.text();
    assert!(text.contains(r#"route="unmatched""#) && !text.contains("/no/such/path/123"));
}

#[tokio::test]
async fn every_operation_records_its_items_per_request() {
    let app = spawn_app().await;
    let v = json!([[1e-4, 0, 0], [0, 1e-4, 0], [0, 0, 1e-4]]);
    let k = json!({"vectors": [[1, 0, 0], [0, 1, 0], [0, 0, 1]], "covariances": [v, v, v]});
    let g = json!([[0, -1, 0], [1, 0, 0], [0, 0, 0]]);
    let fit = json!({"source": [[0, 0, 0], [1, 0, 0], [0, 1, 0]], "target": [[0, 0, 0], [1, 0, 0], [0, 1, 0]]});
    let calls = [
        ("/v1/fit", json!({"problems": [fit, fit, fit]}), 3),
        ("/v1/essential/decompose", json!({"matrices": [g, g]}), 2),
        ("/v1/covariance", json!({"frames": [k, k, k, k]}), 4),
        (
            "/v1/rotations/convert",
            json!({"rotations": {"quaternions": vec![[1, 0, 0, 0]; 5]}}),
            5,
        ),
        (
            "/v1/iso-error",
            json!({"theta0": 1.0, "deviation": {"steps": 3}, "difference": {"steps": 4}}),
            12,
        ),
    ];
    for (route, body, _) in &calls {
        let r = app.post_json(route, body).await;
        assert_eq!(r.status, 200, "{route}: {}", r.text());
    }
    let text = app.get("/metrics").await.text();
    for (route, _, items) in calls {
        let line = format!("rotsvc_items_per_request_sum{{route=\"{route}\"}} {items}");
        assert!(
            text.contains(&line) || text.contains(&format!("{line}.0")),
            "{line} not in\n{text}"
        );
    }
}

#[tokio::test]
async fn request_ids_are_echoed_or_generated() {
    let app = spawn_app().await;
    let r = app
        .request(
            "POST",
            "/v1/distances",
            &[
                ("Content-Type", "application/json"),
                ("x-request-id", "trace-abc-1"),
            ],
            &one_pair(),
        )
        .await;
    assert_eq!(r.header("x-request-id"), Some("trace-abc-1"));
    let a = app.get("/healthz").await;
    let b = app.get("/healthz").await;
    let (ia, ib) = (
        a.header("x-request-id").unwrap(),
        b.header("x-request-id").unwrap(),
    );
    assert!(!ia.is_empty() && ia != ib);
}

#[tokio::test]
async fn api_keys_guard_v1_routes_only() {
    let app = spawn_app_with(|c| c.api_keys = vec!["k1-secret".into(), "k2-secret".into()]).await;
    let r = app.post_raw("/v1/distances", &one_pair()).await;
    assert_eq!(r.status, 401);
    assert_eq!(r.header("content-type"), Some("application/problem+json"));
    assert_eq!(r.header("www-authenticate"), Some("Bearer"));
    for bad in [
        "Bearer nope",
        "Bearer k1-secre",
        "k1-secret",
        "Basic k1-secret",
    ] {
        let r = app
            .request(
                "POST",
                "/v1/distances",
                &[("Content-Type", "application/json"), ("Authorization", bad)],
                &one_pair(),
            )
            .await;
        assert_eq!(r.status, 401, "{bad}");
    }
    for good in ["Bearer k1-secret", "Bearer k2-secret"] {
        let r = app
            .request(
                "POST",
                "/v1/distances",
                &[
                    ("Content-Type", "application/json"),
                    ("Authorization", good),
                ],
                &one_pair(),
            )
            .await;
        assert_eq!(r.status, 200, "{good}");
    }
    assert_eq!(app.get("/v1/distances/metrics").await.status, 401);
    for open in ["/healthz", "/readyz", "/metrics", "/openapi.json"] {
        assert_eq!(app.get(open).await.status, 200, "{open}");
    }
}

#[tokio::test]
async fn cors_answers_preflight_for_configured_origins() {
    let app = spawn_app_with(|c| c.cors_origins = vec!["https://viewer.example".into()]).await;
    let r = app
        .request(
            "OPTIONS",
            "/v1/distances",
            &[
                ("Origin", "https://viewer.example"),
                ("Access-Control-Request-Method", "POST"),
            ],
            b"",
        )
        .await;
    assert_eq!(
        r.header("access-control-allow-origin"),
        Some("https://viewer.example")
    );
    let r = app
        .request(
            "GET",
            "/healthz",
            &[("Origin", "https://evil.example")],
            b"",
        )
        .await;
    assert_eq!(r.header("access-control-allow-origin"), None);
}

#[tokio::test]
async fn a_full_service_sheds_v1_requests_with_503_and_retry_after() {
    let app = spawn_app_with(|c| c.concurrency_limit = 2).await;
    let held = app
        .state
        .limiter
        .clone()
        .acquire_many_owned(2)
        .await
        .unwrap();
    let r = app.post_raw("/v1/distances", &one_pair()).await;
    assert_eq!(r.status, 503, "{}", r.text());
    assert_eq!(r.header("retry-after"), Some("1"));
    assert_eq!(r.header("content-type"), Some("application/problem+json"));
    // Health is never shed.
    assert_eq!(app.get("/healthz").await.status, 200);
    drop(held);
    assert_eq!(app.post_raw("/v1/distances", &one_pair()).await.status, 200);
    assert!(
        app.get("/metrics")
            .await
            .text()
            .contains("rotsvc_shed_requests_total 1")
    );
}

#[tokio::test]
async fn a_request_past_the_timeout_gets_503() {
    let app = spawn_app_with(|c| c.request_timeout_ms = 1).await;
    // Parsing 200,000 pairs alone takes far longer than a millisecond.
    let q: Vec<[f64; 4]> = (0..200_000)
        .map(|i| [1.0, i as f64 * 1e-6, 0.5, 0.25])
        .collect();
    let body =
        serde_json::to_vec(&json!({"a": {"quaternions": q}, "b": {"quaternions": [[1, 0, 0, 0]]}}))
            .unwrap();
    let r = app.post_raw("/v1/distances", &body).await;
    assert_eq!(r.status, 503, "{}", r.text());
    assert_eq!(r.header("retry-after"), Some("1"));
}

#[tokio::test]
async fn a_client_that_never_finishes_its_head_is_disconnected() {
    let app = spawn_app_with(|c| c.header_timeout_secs = 1).await;
    let mut s = tokio::net::TcpStream::connect(app.addr).await.unwrap();
    s.write_all(b"POST /v1/distances HTTP/1.1\r\nHost: x\r\n")
        .await
        .unwrap();
    let mut buf = Vec::new();
    let read = tokio::time::timeout(Duration::from_secs(5), s.read_to_end(&mut buf)).await;
    assert!(
        read.is_ok(),
        "the server closed the connection within the header timeout"
    );
}
