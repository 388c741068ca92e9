//! Test helpers: spawn the real service on 127.0.0.1:0 and talk HTTP to it with hyper's client.

#![allow(dead_code)]

pub use crate::support::f64s;
use bytes::Bytes;
use http_body_util::{BodyExt, Full};
use hyper_util::client::legacy::Client;
use hyper_util::client::legacy::connect::HttpConnector;
use hyper_util::rt::TokioExecutor;
use rotation_service::server::ServeOptions;
use rotation_service::{AppState, Config, app};
use serde_json::Value;
use std::net::SocketAddr;
use std::time::Duration;

/// A running service; stopped when dropped.
pub struct TestApp {
    pub addr: SocketAddr,
    pub state: AppState,
    client: Client<HttpConnector, Full<Bytes>>,
    handle: tokio::task::JoinHandle<()>,
}

impl Drop for TestApp {
    fn drop(&mut self) {
        self.handle.abort();
    }
}

/// A response: status, headers (lower-case names) and body.
#[derive(Debug)]
pub struct TestResponse {
    pub status: u16,
    pub headers: Vec<(String, String)>,
    pub body: Vec<u8>,
}

impl TestResponse {
    pub fn json(&self) -> Value {
        serde_json::from_slice(&self.body)
            .unwrap_or_else(|e| panic!("not JSON ({e}): {}", String::from_utf8_lossy(&self.body)))
    }

    pub fn header(&self, name: &str) -> Option<&str> {
        self.headers
            .iter()
            .find(|(k, _)| k == name)
            .map(|(_, v)| v.as_str())
    }

    pub fn text(&self) -> String {
        String::from_utf8_lossy(&self.body).into_owned()
    }

    /// The start of the body, for assertion messages.
    pub fn short(&self) -> String {
        let text = self.text();
        match text.char_indices().nth(400) {
            Some((i, _)) => format!("{}… ({} bytes)", &text[..i], self.body.len()),
            None => text,
        }
    }
}

/// Starts the service with the default configuration changed by `tweak`.
pub async fn spawn_app_with(tweak: impl FnOnce(&mut Config)) -> TestApp {
    let mut config = Config {
        bind: "127.0.0.1:0".parse().unwrap(),
        ..Default::default()
    };
    tweak(&mut config);
    let state = AppState::new(&config);
    let listener = tokio::net::TcpListener::bind("127.0.0.1:0").await.unwrap();
    let addr = listener.local_addr().unwrap();
    let router = app(state.clone());
    let serve_state = state.clone();
    let options = ServeOptions {
        drain: Duration::ZERO,
        grace: Duration::from_secs(1),
        ..ServeOptions::from(&config)
    };
    let handle = tokio::spawn(async move {
        let _ = rotation_service::server::serve(
            listener,
            router,
            serve_state,
            std::future::pending::<()>(),
            options,
        )
        .await;
    });
    // One connection per request, as a pipeline's client or curl would use.
    let client = Client::builder(TokioExecutor::new())
        .pool_max_idle_per_host(0)
        .build_http();
    TestApp {
        addr,
        state,
        client,
        handle,
    }
}

/// Starts the service with the default configuration.
pub async fn spawn_app() -> TestApp {
    spawn_app_with(|_| {}).await
}

impl TestApp {
    /// Sends one request and reads the whole response.
    pub async fn request(
        &self,
        method: &str,
        path: &str,
        headers: &[(&str, &str)],
        body: &[u8],
    ) -> TestResponse {
        let mut req = hyper::Request::builder()
            .method(method)
            .uri(format!("http://{}{path}", self.addr));
        for (k, v) in headers {
            req = req.header(*k, *v);
        }
        let req = req
            .body(Full::new(Bytes::copy_from_slice(body)))
            .expect("a valid request");
        let resp = self.client.request(req).await.expect("a response");
        let status = resp.status().as_u16();
        let headers = resp
            .headers()
            .iter()
            .map(|(k, v)| {
                (
                    k.as_str().to_owned(),
                    String::from_utf8_lossy(v.as_bytes()).into_owned(),
                )
            })
            .collect();
        let body = resp
            .into_body()
            .collect()
            .await
            .expect("a whole body")
            .to_bytes()
            .to_vec();
        TestResponse {
            status,
            headers,
            body,
        }
    }

    pub async fn get(&self, path: &str) -> TestResponse {
        self.request("GET", path, &[], b"").await
    }

    pub async fn post_json(&self, path: &str, body: &Value) -> TestResponse {
        self.post_raw(path, serde_json::to_vec(body).unwrap().as_slice())
            .await
    }

    pub async fn post_raw(&self, path: &str, body: &[u8]) -> TestResponse {
        self.request("POST", path, &[("Content-Type", "application/json")], body)
            .await
    }
}

/// Asserts a problem+json answer with `status`; returns the problem.
pub fn problem_of(resp: &TestResponse, status: u16) -> Value {
    assert_eq!(resp.status, status, "{}", resp.short());
    assert_eq!(
        resp.header("content-type"),
        Some("application/problem+json"),
        "{}",
        resp.short()
    );
    let v = resp.json();
    assert_eq!(v["status"], status);
    assert!(v["type"].is_string() && v["title"].is_string() && v["detail"].is_string());
    v
}

/// Asserts a problem+json answer with `status` whose first error has `pointer`.
pub fn assert_problem(resp: &TestResponse, status: u16, pointer: &str) -> Value {
    let v = problem_of(resp, status);
    let pointers: Vec<&str> = v["errors"]
        .as_array()
        .unwrap()
        .iter()
        .map(|e| e["pointer"].as_str().unwrap())
        .collect();
    assert!(
        pointers.first() == Some(&pointer),
        "expected pointer {pointer}, got {pointers:?}: {}",
        resp.text()
    );
    v
}

/// One part of a `multipart/form-data` request.
#[derive(Debug, Clone)]
pub struct Part {
    pub name: String,
    pub filename: Option<String>,
    pub content_type: &'static str,
    pub bytes: Vec<u8>,
}

impl Part {
    /// The `request` part: JSON.
    pub fn request(json: &Value) -> Self {
        Self {
            name: "request".into(),
            filename: None,
            content_type: "application/json",
            bytes: serde_json::to_vec(json).unwrap(),
        }
    }

    /// An NPY part named by its dotted JSON place.
    pub fn npy(name: &str, bytes: Vec<u8>) -> Self {
        Self {
            name: name.into(),
            filename: Some(format!("{name}.npy")),
            content_type: "application/octet-stream",
            bytes,
        }
    }

    /// A text file part (a trajectory file).
    pub fn file(name: &str, filename: &str, text: &str) -> Self {
        Self {
            name: name.into(),
            filename: Some(filename.into()),
            content_type: "text/plain",
            bytes: text.as_bytes().to_vec(),
        }
    }
}

/// The `Content-Type` and the body of a multipart request of `parts`, as `curl -F` frames it.
pub fn multipart_body(parts: &[Part]) -> (String, Vec<u8>) {
    let boundary = "------------------------rotsvc7c0ffee";
    let mut body = Vec::new();
    for p in parts {
        body.extend_from_slice(format!("--{boundary}\r\n").as_bytes());
        let filename = p
            .filename
            .as_ref()
            .map(|f| format!("; filename=\"{f}\""))
            .unwrap_or_default();
        body.extend_from_slice(
            format!(
                "Content-Disposition: form-data; name=\"{}\"{filename}\r\nContent-Type: {}\r\n\r\n",
                p.name, p.content_type
            )
            .as_bytes(),
        );
        body.extend_from_slice(&p.bytes);
        body.extend_from_slice(b"\r\n");
    }
    body.extend_from_slice(format!("--{boundary}--\r\n").as_bytes());
    (format!("multipart/form-data; boundary={boundary}"), body)
}

impl TestApp {
    /// Posts `parts` as `multipart/form-data`, with an `Accept` header when given.
    pub async fn post_multipart(
        &self,
        path: &str,
        parts: &[Part],
        accept: Option<&str>,
    ) -> TestResponse {
        let (content_type, body) = multipart_body(parts);
        let mut headers = vec![("Content-Type", content_type.as_str())];
        if let Some(accept) = accept {
            headers.push(("Accept", accept));
        }
        self.request("POST", path, &headers, &body).await
    }
}
