//! SIGTERM to the real binary during a large request: the request completes, readiness turns
//! off, and the process exits 0.

use bytes::Bytes;
use http_body_util::{BodyExt, Full};
use hyper_util::client::legacy::Client;
use hyper_util::rt::TokioExecutor;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

/// One request with hyper's client on a runtime of its own (the test's threads are plain
/// threads): the status and the body, or the connection error.
fn http(port: u16, method: &str, path: &str, body: &[u8]) -> Result<(u16, Vec<u8>), String> {
    let runtime = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .map_err(|e| e.to_string())?;
    runtime.block_on(async {
        let client: Client<_, Full<Bytes>> = Client::builder(TokioExecutor::new()).build_http();
        let req = hyper::Request::builder()
            .method(method)
            .uri(format!("http://127.0.0.1:{port}{path}"))
            .header("content-type", "application/json")
            .body(Full::new(Bytes::copy_from_slice(body)))
            .map_err(|e| e.to_string())?;
        let resp = tokio::time::timeout(Duration::from_secs(120), client.request(req))
            .await
            .map_err(|e| e.to_string())?
            .map_err(|e| e.to_string())?;
        let status = resp.status().as_u16();
        let body = resp
            .into_body()
            .collect()
            .await
            .map_err(|e| e.to_string())?
            .to_bytes()
            .to_vec();
        Ok((status, body))
    })
}

#[test]
fn sigterm_during_a_large_request_lets_it_finish_and_exits_zero() {
    let port = free_port();
    let mut child = Command::new(env!("CARGO_BIN_EXE_rotation-service"))
        .env("ROTSVC_BIND", format!("127.0.0.1:{port}"))
        .env("ROTSVC_DRAIN", "1")
        .env("ROTSVC_SHUTDOWN_GRACE", "60")
        .env("ROTSVC_LOG", "warn")
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let start = Instant::now();
    while http(port, "GET", "/healthz", b"").is_err() {
        assert!(
            start.elapsed() < Duration::from_secs(20),
            "the service did not start"
        );
        std::thread::sleep(Duration::from_millis(50));
    }
    // A request large enough to be in flight when the signal arrives.
    let n = 400_000;
    let mut body = String::from(r#"{"a":{"rotation_vectors":["#);
    for i in 0..n {
        if i > 0 {
            body.push(',');
        }
        body.push_str(&format!("[{},0.5,0.25]", (i % 1000) as f64 * 1e-3));
    }
    body.push_str(r#"]},"b":{"quaternions":[[1,0,0,0]]},"metrics":"all","euler_sequence":"ZYX","summary":true}"#);
    let big = std::thread::spawn(move || http(port, "POST", "/v1/distances", body.as_bytes()));
    std::thread::sleep(Duration::from_millis(150));
    let pid = child.id().to_string();
    let killed = Command::new("kill").args(["-TERM", &pid]).status().unwrap();
    assert!(killed.success());
    // During the drain, readiness is off while health still answers.
    std::thread::sleep(Duration::from_millis(200));
    if let Ok((status, _)) = http(port, "GET", "/readyz", b"") {
        assert_eq!(status, 503, "readiness is off once shutdown began");
    }
    let (status, resp) = big
        .join()
        .unwrap()
        .expect("the in-flight request completed");
    assert_eq!(
        status,
        200,
        "{}",
        String::from_utf8_lossy(&resp[..resp.len().min(300)])
    );
    let v: serde_json::Value = serde_json::from_slice(&resp).unwrap();
    assert_eq!(v["count"], n);
    let deadline = Instant::now() + Duration::from_secs(60);
    loop {
        if let Some(code) = child.try_wait().unwrap() {
            assert_eq!(code.code(), Some(0), "clean exit");
            break;
        }
        assert!(Instant::now() < deadline, "the process did not exit");
        std::thread::sleep(Duration::from_millis(50));
    }
}
