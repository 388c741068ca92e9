//! The memory budget, slow senders and compressed bodies: concurrent requests whose bodies
//! exceed the budget in sum are answered 200 or 503 with `Retry-After` (never a reset) and all
//! complete with retries; 40 trickling senders do not starve health checks and small requests;
//! gzip and zstd bodies are read, with the limit on their decompressed size; answers are
//! compressed when asked.

use crate::helpers::{TestApp, problem_of, spawn_app_with};
use serde_json::{Value, json};
use std::io::Write;
use std::sync::Arc;
use std::time::{Duration, Instant};
use tokio::io::AsyncWriteExt;

const MIB: usize = 1 << 20;

/// A distances request of `n` pairs (about 90 bytes of JSON a pair).
fn pairs_body(n: usize) -> Vec<u8> {
    let q: Vec<[f64; 4]> = (0..n)
        .map(|i| [1.0, (i % 997) as f64 * 1e-3, 0.5, 0.25])
        .collect();
    serde_json::to_vec(&json!({"a": {"quaternions": q}, "b": {"quaternions": q}})).unwrap()
}

fn one_pair() -> Vec<u8> {
    pairs_body(1)
}

/// The budget's gauges and counters as /metrics gives them.
async fn budget_metrics(app: &TestApp) -> (u64, u64, u64) {
    let text = app.get("/metrics").await.text();
    let value = |name: &str| -> u64 {
        text.lines()
            .find_map(|l| l.strip_prefix(name)?.strip_prefix(' '))
            .unwrap_or_else(|| panic!("{name} not in /metrics"))
            .parse()
            .unwrap()
    };
    (
        value("rotsvc_memory_reserved_bytes"),
        value("rotsvc_memory_shed_requests_total"),
        value("rotsvc_memory_budget_bytes"),
    )
}

#[tokio::test]
async fn concurrent_requests_past_the_budget_get_200_or_503_and_all_complete_with_retries() {
    let app = Arc::new(
        spawn_app_with(|c| {
            c.memory_budget = Some(64 * MIB);
            c.memory_wait_ms = 0;
        })
        .await,
    );
    // 12 bodies of about 6 MB, each reserving twice its size: 144 MB in sum, > 64 MiB.
    let body = Arc::new(pairs_body(150_000));
    assert!(body.len() > 5 * MIB && 12 * 2 * body.len() > 64 * MIB);
    let mut tasks = Vec::new();
    for _ in 0..12 {
        let (app, body) = (app.clone(), body.clone());
        tasks.push(tokio::spawn(async move {
            let mut statuses = Vec::new();
            loop {
                let r = app.post_raw("/v1/distances", &body).await;
                statuses.push(r.status);
                match r.status {
                    200 => {
                        assert_eq!(r.json()["count"], 150_000);
                        return statuses;
                    }
                    503 => {
                        assert_eq!(r.header("retry-after"), Some("1"), "{}", r.short());
                        let p = r.json();
                        assert_eq!(p["type"], "urn:rotation-service:problem:memory-budget-busy");
                        assert!(p["detail"].as_str().unwrap().contains("67108864"), "{p}");
                        // A client honours Retry-After; this one retries sooner to keep the
                        // test short.
                        tokio::time::sleep(Duration::from_millis(20)).await;
                    }
                    other => panic!("unexpected {other}: {}", r.short()),
                }
                assert!(statuses.len() < 500, "no progress: {statuses:?}");
            }
        }));
    }
    let mut shed = 0;
    for t in tasks {
        let statuses = t
            .await
            .expect("every request completes (no reset connection)");
        shed += statuses.iter().filter(|s| **s == 503).count();
    }
    assert!(
        shed > 0,
        "the bodies exceed the budget in sum: some must wait"
    );
    let (reserved, shed_metric, total) = budget_metrics(&app).await;
    assert_eq!(reserved, 0, "every reservation was returned");
    assert_eq!(shed_metric as usize, shed);
    assert_eq!(total as usize, 64 * MIB);
}

#[tokio::test]
async fn a_request_larger_than_the_whole_budget_is_413_naming_the_budget() {
    let app = spawn_app_with(|c| c.memory_budget = Some(4 * MIB)).await;
    let r = app.post_raw("/v1/distances", &pairs_body(100_000)).await;
    let p = problem_of(&r, 413);
    assert_eq!(
        p["type"],
        "urn:rotation-service:problem:memory-budget-exceeded"
    );
    assert!(p["detail"].as_str().unwrap().contains("4194304"), "{p}");
    assert_eq!(app.post_raw("/v1/distances", &one_pair()).await.status, 200);
}

/// Opens a connection that declares `length` bytes of body and sends one byte a second.
async fn trickle(app: &TestApp, length: usize) -> tokio::task::JoinHandle<Vec<u8>> {
    let mut s = tokio::net::TcpStream::connect(app.addr).await.unwrap();
    let head = format!(
        "POST /v1/distances HTTP/1.1\r\nHost: x\r\nContent-Type: application/json\r\nContent-Length: {length}\r\n\r\n{{"
    );
    s.write_all(head.as_bytes()).await.unwrap();
    tokio::spawn(async move {
        use tokio::io::AsyncReadExt;
        let (mut rd, mut wr) = s.into_split();
        let writer = tokio::spawn(async move {
            for _ in 0..30 {
                tokio::time::sleep(Duration::from_secs(1)).await;
                if wr.write_all(b" ").await.is_err() {
                    break;
                }
            }
        });
        let mut answer = Vec::new();
        let _ = tokio::time::timeout(Duration::from_secs(20), rd.read_to_end(&mut answer)).await;
        writer.abort();
        answer
    })
}

#[tokio::test]
async fn forty_trickling_senders_neither_starve_small_requests_nor_hold_memory_past_the_timeout() {
    let app = spawn_app_with(|c| {
        c.memory_budget = Some(256 * MIB);
        c.memory_wait_ms = 100;
        c.body_read_timeout_secs = 3;
    })
    .await;
    let start = Instant::now();
    let mut trickles = Vec::new();
    for _ in 0..40 {
        trickles.push(trickle(&app, 10 * MIB).await);
    }
    tokio::time::sleep(Duration::from_millis(300)).await;
    let (reserved, _, _) = budget_metrics(&app).await;
    assert!(
        reserved >= 100 * MIB as u64,
        "the trickles hold reservations: {reserved}"
    );
    // While they trickle, health checks and small requests are answered at once.
    for _ in 0..10 {
        let t = Instant::now();
        assert_eq!(app.get("/healthz").await.status, 200);
        let r = app.post_raw("/v1/distances", &one_pair()).await;
        assert_eq!(r.status, 200, "{}", r.short());
        assert!(t.elapsed() < Duration::from_secs(1), "{:?}", t.elapsed());
    }
    assert!(
        start.elapsed() < Duration::from_secs(3),
        "still within the trickles' timeout"
    );
    // Each trickle ends with 408 (it held a reservation until the body-read timeout) or 503
    // (the budget had no room for it): none is left holding memory.
    let (mut timed_out, mut refused) = (0, 0);
    for t in trickles {
        let answer = String::from_utf8_lossy(&t.await.unwrap()).into_owned();
        if answer.starts_with("HTTP/1.1 408") {
            assert!(
                answer.contains("urn:rotation-service:problem:request-timeout"),
                "{answer}"
            );
            timed_out += 1;
        } else if answer.starts_with("HTTP/1.1 503") {
            assert!(
                answer.to_ascii_lowercase().contains("retry-after: 1"),
                "{answer}"
            );
            refused += 1;
        } else {
            panic!("unexpected answer to a trickle: {answer}");
        }
    }
    assert!(
        timed_out > 0 && refused > 0,
        "{timed_out} timed out, {refused} refused"
    );
    assert_eq!(timed_out + refused, 40);
    let (reserved, _, _) = budget_metrics(&app).await;
    assert_eq!(reserved, 0);
}

fn gzip(data: &[u8]) -> Vec<u8> {
    let mut e = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::default());
    e.write_all(data).unwrap();
    e.finish().unwrap()
}

async fn post_encoded(app: &TestApp, encoding: &str, body: &[u8]) -> crate::helpers::TestResponse {
    app.request(
        "POST",
        "/v1/distances",
        &[
            ("Content-Type", "application/json"),
            ("Content-Encoding", encoding),
        ],
        body,
    )
    .await
}

#[tokio::test]
async fn gzip_and_zstd_bodies_are_read_and_other_encodings_are_415_naming_them() {
    let app = spawn_app_with(|_| {}).await;
    let plain = pairs_body(500);
    let want = app.post_raw("/v1/distances", &plain).await.json();
    for (coding, body) in [
        ("gzip", gzip(&plain)),
        ("GZip ", gzip(&plain)),
        ("zstd", zstd::encode_all(&plain[..], 3).unwrap()),
        ("identity", plain.clone()),
    ] {
        let r = post_encoded(&app, coding, &body).await;
        assert_eq!(r.status, 200, "{coding}: {}", r.short());
        assert_eq!(r.json(), want, "{coding}");
    }
    let r = post_encoded(&app, "br", &plain).await;
    let p = problem_of(&r, 415);
    assert_eq!(
        p["type"],
        "urn:rotation-service:problem:unsupported-content-encoding"
    );
    assert!(p["detail"].as_str().unwrap().contains("\"br\""), "{p}");
    assert_eq!(r.header("accept-encoding"), Some("gzip, zstd"));
    // A body that says gzip and is not: a 400, not a 5xx.
    let r = post_encoded(&app, "gzip", &plain).await;
    assert_eq!(r.status, 400, "{}", r.short());
}

#[tokio::test]
async fn a_gzip_bomb_is_413_at_the_decompressed_limit_and_holds_no_memory() {
    let app = spawn_app_with(|c| c.body_limit = 8 * MIB).await;
    // 64 MiB of spaces inside a valid JSON prefix compress to well under 100 KB.
    let mut raw = b"{\"a\": ".to_vec();
    raw.resize(64 * MIB, b' ');
    let bomb = gzip(&raw);
    assert!(bomb.len() < 200_000, "{}", bomb.len());
    let r = post_encoded(&app, "gzip", &bomb).await;
    let p = problem_of(&r, 413);
    assert!(p["detail"].as_str().unwrap().contains("8388608"), "{p}");
    let (reserved, _, _) = budget_metrics(&app).await;
    assert_eq!(reserved, 0);
}

#[tokio::test]
async fn answers_are_compressed_when_asked_and_large_enough() {
    let app = spawn_app_with(|_| {}).await;
    let body = pairs_body(20_000);
    let plain = app.post_raw("/v1/distances", &body).await;
    assert_eq!(plain.header("content-encoding"), None);
    let want: Value = plain.json();
    for (coding, decode) in [
        (
            "zstd",
            (|b: &[u8]| zstd::decode_all(b).unwrap()) as fn(&[u8]) -> Vec<u8>,
        ),
        ("gzip", |b: &[u8]| {
            let mut out = Vec::new();
            std::io::Read::read_to_end(&mut flate2::read::GzDecoder::new(b), &mut out).unwrap();
            out
        }),
    ] {
        let r = app
            .request(
                "POST",
                "/v1/distances",
                &[
                    ("Content-Type", "application/json"),
                    ("Accept-Encoding", coding),
                ],
                &body,
            )
            .await;
        assert_eq!(r.status, 200);
        assert_eq!(r.header("content-encoding"), Some(coding));
        assert!(r.body.len() < plain.body.len());
        let got: Value = serde_json::from_slice(&decode(&r.body)).unwrap();
        assert_eq!(got, want, "{coding}");
    }
    // A small answer is not worth compressing.
    let r = app
        .request(
            "POST",
            "/v1/distances",
            &[
                ("Content-Type", "application/json"),
                ("Accept-Encoding", "zstd"),
            ],
            &one_pair(),
        )
        .await;
    assert_eq!(r.status, 200);
    assert_eq!(r.header("content-encoding"), None);
}
