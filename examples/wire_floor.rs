//! The wire floor of `bench/run`'s binary rows: an HTTP/1.1 server on the service's own stack
//! (tokio, hyper) that does nothing but read each request body into one buffer of
//! `Content-Length` bytes, as the service's reader does, and answer `x-answer-bytes` bytes (zeros,
//! built once per size). A request through the service costs what this one costs plus the
//! service's own work.
//!
//! ```text
//! cargo run --release --example wire_floor -- 127.0.0.1:18932
//! ```
//!
//! Prints `listening` once bound; serves until killed.

use bytes::Bytes;
use http_body_util::{BodyExt, Full};
use hyper::body::Incoming;
use hyper::server::conn::http1;
use hyper::service::service_fn;
use hyper::{Request, Response};
use hyper_util::rt::TokioIo;
use std::sync::{Arc, Mutex};

// The server's allocator and its options, so that the floor allocates as the server does.
rotation_service::use_service_allocator!();

/// Reads the body into one buffer of its declared length; answers the asked number of bytes.
async fn answer(
    req: Request<Incoming>,
    cache: Arc<Mutex<Bytes>>,
) -> Result<Response<Full<Bytes>>, hyper::Error> {
    let declared = req
        .headers()
        .get(hyper::header::CONTENT_LENGTH)
        .and_then(|v| v.to_str().ok())
        .and_then(|v| v.parse::<usize>().ok())
        .unwrap_or(0);
    let wanted = req
        .headers()
        .get("x-answer-bytes")
        .and_then(|v| v.to_str().ok())
        .and_then(|v| v.parse::<usize>().ok())
        .unwrap_or(0);
    let mut body = req.into_body();
    let mut buf: Vec<u8> = Vec::with_capacity(declared);
    while let Some(frame) = body.frame().await {
        if let Ok(data) = frame?.into_data() {
            buf.extend_from_slice(&data);
        }
    }
    std::hint::black_box(&buf);
    drop(buf);
    let reply = {
        let mut cached = cache
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner);
        if cached.len() != wanted {
            *cached = Bytes::from(vec![0u8; wanted]);
        }
        cached.clone()
    };
    let mut resp = Response::new(Full::new(reply));
    resp.headers_mut().insert(
        hyper::header::CONTENT_TYPE,
        hyper::header::HeaderValue::from_static("application/octet-stream"),
    );
    Ok(resp)
}

#[tokio::main]
async fn main() -> std::io::Result<()> {
    let addr = std::env::args()
        .nth(1)
        .unwrap_or_else(|| "127.0.0.1:18932".to_owned());
    let listener = tokio::net::TcpListener::bind(&addr).await?;
    println!("listening");
    let cache = Arc::new(Mutex::new(Bytes::new()));
    loop {
        let (stream, _) = listener.accept().await?;
        let _ = stream.set_nodelay(true);
        let cache = cache.clone();
        tokio::spawn(async move {
            let service = service_fn(move |req| answer(req, cache.clone()));
            let _ = http1::Builder::new()
                .serve_connection(TokioIo::new(stream), service)
                .await;
        });
    }
}
