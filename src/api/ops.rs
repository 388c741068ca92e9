//! Operations middleware: request ids, Prometheus metrics, API keys, load shedding and the
//! request timeout.

use super::error::ApiError;
use super::state::AppState;
use axum::extract::{MatchedPath, Request, State};
use axum::http::{HeaderValue, StatusCode, header};
use axum::middleware::Next;
use axum::response::{IntoResponse, Response};
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::sync::Mutex;
use std::sync::atomic::{AtomicI64, AtomicU64, Ordering};
use std::time::{Duration, Instant};
use tower_http::request_id::{MakeRequestId, RequestId};

/// Upper bounds (seconds) of the latency histogram buckets.
const LATENCY_BUCKETS: [f64; 12] = [
    0.0005, 0.001, 0.0025, 0.005, 0.01, 0.025, 0.05, 0.1, 0.25, 1.0, 5.0, 30.0,
];
/// Upper bounds of the items-per-request histogram buckets.
const ITEM_BUCKETS: [f64; 8] = [1.0, 10.0, 100.0, 1e3, 1e4, 1e5, 1e6, 1e7];

/// Seconds suggested to a client whose request was shed.
pub const RETRY_AFTER_SECS: u64 = 1;

/// How many items a response carries (rotations, pairs, problems, matrices, frames): recorded
/// in the `rotsvc_items_per_request` histogram.
#[derive(Debug, Clone, Copy)]
pub struct ItemCount(pub usize);

/// A response type that knows its item count.
pub trait Counted {
    /// The number of items of the batch.
    fn item_count(&self) -> usize;
}

#[derive(Debug, Default, Clone)]
struct Histogram {
    counts: Vec<u64>,
    sum: f64,
    total: u64,
}

impl Histogram {
    fn observe(&mut self, bounds: &[f64], x: f64) {
        if self.counts.len() != bounds.len() {
            self.counts = vec![0; bounds.len()];
        }
        for (c, b) in self.counts.iter_mut().zip(bounds) {
            if x <= *b {
                *c += 1;
            }
        }
        self.sum += x;
        self.total += 1;
    }

    fn render(&self, out: &mut String, name: &str, labels: &str, bounds: &[f64]) {
        for (c, b) in self.counts.iter().zip(bounds) {
            let _ = writeln!(out, "{name}_bucket{{{labels},le=\"{b}\"}} {c}");
        }
        let _ = writeln!(out, "{name}_bucket{{{labels},le=\"+Inf\"}} {}", self.total);
        let _ = writeln!(out, "{name}_sum{{{labels}}} {}", self.sum);
        let _ = writeln!(out, "{name}_count{{{labels}}} {}", self.total);
    }
}

/// The value under `key`, inserted as the default when it is missing (always `Some`; an
/// `Option` only because the borrow checker cannot return the first lookup's borrow).
fn entry<'m, V: Default>(map: &'m mut BTreeMap<String, V>, key: &str) -> Option<&'m mut V> {
    if !map.contains_key(key) {
        map.insert(key.to_owned(), V::default());
    }
    map.get_mut(key)
}

#[derive(Debug, Default)]
struct Tables {
    /// route → method → status → count
    requests: BTreeMap<String, BTreeMap<String, BTreeMap<u16, u64>>>,
    latency: BTreeMap<String, Histogram>,
    items: BTreeMap<String, Histogram>,
}

/// The service's Prometheus metrics.
#[derive(Debug, Default)]
pub struct Metrics {
    tables: Mutex<Tables>,
    in_flight: AtomicI64,
    started: AtomicU64,
    shed: AtomicU64,
    timed_out: AtomicU64,
}

impl Metrics {
    /// Requests in flight now, and requests started since the server started: together they tell
    /// whether the server has been idle since an earlier look.
    pub fn activity(&self) -> (i64, u64) {
        (
            self.in_flight.load(Ordering::Relaxed),
            self.started.load(Ordering::Relaxed),
        )
    }

    fn record(&self, method: &str, route: &str, status: u16, seconds: f64, items: Option<usize>) {
        let mut t = match self.tables.lock() {
            Ok(t) => t,
            Err(poisoned) => poisoned.into_inner(),
        };
        // Looked up by the borrowed names; a String is allocated only for a new label value.
        if let Some(by_status) = entry(&mut t.requests, route).and_then(|m| entry(m, method)) {
            *by_status.entry(status).or_default() += 1;
        }
        if let Some(h) = entry(&mut t.latency, route) {
            h.observe(&LATENCY_BUCKETS, seconds);
        }
        if let Some(n) = items
            && let Some(h) = entry(&mut t.items, route)
        {
            h.observe(&ITEM_BUCKETS, n as f64);
        }
    }

    /// The Prometheus text exposition (format 0.0.4).
    pub fn render(&self) -> String {
        let t = match self.tables.lock() {
            Ok(t) => t,
            Err(poisoned) => poisoned.into_inner(),
        };
        let mut out = String::new();
        out.push_str("# HELP rotsvc_requests_total Requests answered, by route, method and status.\n# TYPE rotsvc_requests_total counter\n");
        for (route, by_method) in &t.requests {
            for (method, by_status) in by_method {
                for (status, n) in by_status {
                    let _ = writeln!(
                        out,
                        "rotsvc_requests_total{{route=\"{route}\",method=\"{method}\",status=\"{status}\"}} {n}"
                    );
                }
            }
        }
        out.push_str("# HELP rotsvc_request_duration_seconds Request latency, by route.\n# TYPE rotsvc_request_duration_seconds histogram\n");
        for (route, h) in &t.latency {
            h.render(
                &mut out,
                "rotsvc_request_duration_seconds",
                &format!("route=\"{route}\""),
                &LATENCY_BUCKETS,
            );
        }
        out.push_str("# HELP rotsvc_items_per_request Items (rotations, pairs, problems, matrices, frames) per request, by route.\n# TYPE rotsvc_items_per_request histogram\n");
        for (route, h) in &t.items {
            h.render(
                &mut out,
                "rotsvc_items_per_request",
                &format!("route=\"{route}\""),
                &ITEM_BUCKETS,
            );
        }
        let _ = writeln!(
            out,
            "# HELP rotsvc_in_flight_requests Requests being processed.\n# TYPE rotsvc_in_flight_requests gauge\nrotsvc_in_flight_requests {}",
            self.in_flight.load(Ordering::Relaxed)
        );
        let _ = writeln!(
            out,
            "# HELP rotsvc_shed_requests_total Requests refused with 503 because the concurrency limit was reached.\n# TYPE rotsvc_shed_requests_total counter\nrotsvc_shed_requests_total {}",
            self.shed.load(Ordering::Relaxed)
        );
        let _ = writeln!(
            out,
            "# HELP rotsvc_timed_out_requests_total Requests answered with 503 at the request timeout.\n# TYPE rotsvc_timed_out_requests_total counter\nrotsvc_timed_out_requests_total {}",
            self.timed_out.load(Ordering::Relaxed)
        );
        out
    }
}

/// Request ids: a per-process random prefix and a counter (ids need to be unique, not secret).
#[derive(Debug, Clone)]
pub struct MakeId {
    prefix: String,
    next: std::sync::Arc<AtomicU64>,
}

impl Default for MakeId {
    fn default() -> Self {
        let nanos = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map(|d| d.as_nanos())
            .unwrap_or(0);
        let seed = (nanos as u64) ^ (u64::from(std::process::id()) << 32);
        Self {
            prefix: format!("{seed:016x}"),
            next: std::sync::Arc::new(AtomicU64::new(1)),
        }
    }
}

impl MakeRequestId for MakeId {
    fn make_request_id<B>(&mut self, _req: &axum::http::Request<B>) -> Option<RequestId> {
        let n = self.next.fetch_add(1, Ordering::Relaxed);
        HeaderValue::from_str(&format!("{}-{n}", self.prefix))
            .ok()
            .map(RequestId::new)
    }
}

/// Records every request in the metrics: route (the matched pattern, never the raw path, so
/// label cardinality stays bounded), method, status, latency, items.
pub async fn record_metrics(State(state): State<AppState>, req: Request, next: Next) -> Response {
    let route = req.extensions().get::<MatchedPath>().cloned();
    let method = req.method().clone();
    let metrics = state.metrics.clone();
    metrics.in_flight.fetch_add(1, Ordering::Relaxed);
    metrics.started.fetch_add(1, Ordering::Relaxed);
    let start = Instant::now();
    let resp = next.run(req).await;
    metrics.in_flight.fetch_sub(1, Ordering::Relaxed);
    let items = resp.extensions().get::<ItemCount>().map(|c| c.0);
    metrics.record(
        method.as_str(),
        route.as_ref().map_or("unmatched", MatchedPath::as_str),
        resp.status().as_u16(),
        start.elapsed().as_secs_f64(),
        items,
    );
    resp
}

/// Compares two byte strings in time that depends only on their lengths.
fn constant_time_eq(a: &[u8], b: &[u8]) -> bool {
    if a.len() != b.len() {
        return false;
    }
    a.iter().zip(b).fold(0u8, |acc, (x, y)| acc | (x ^ y)) == 0
}

/// Whether the request carries one of the configured keys (checked against every key, so the
/// time does not tell which one matched).
fn authorized(state: &AppState, req: &Request) -> bool {
    let Some(value) = req.headers().get(header::AUTHORIZATION) else {
        return false;
    };
    let Some(token) = value.to_str().ok().and_then(|v| v.strip_prefix("Bearer ")) else {
        return false;
    };
    let token = token.trim().as_bytes();
    state
        .api_keys
        .iter()
        .fold(false, |ok, k| constant_time_eq(k.as_bytes(), token) | ok)
}

/// For `/v1` routes: API keys (401), the concurrency limit (503 + Retry-After when full, instead
/// of an unbounded queue) and the request timeout (503). Health, readiness, metrics and the
/// spec stay open and are never shed.
pub async fn guard(State(state): State<AppState>, req: Request, next: Next) -> Response {
    if !req.uri().path().starts_with("/v1/") {
        return next.run(req).await;
    }
    if !state.api_keys.is_empty() && !authorized(&state, &req) {
        let mut resp = ApiError::unauthorized().into_response();
        resp.headers_mut()
            .insert(header::WWW_AUTHENTICATE, HeaderValue::from_static("Bearer"));
        return resp;
    }
    let Ok(permit) = state.limiter.clone().try_acquire_owned() else {
        state.metrics.shed.fetch_add(1, Ordering::Relaxed);
        return ApiError::unavailable(
            format!(
                "the service is at its limit of {} concurrent requests",
                state.config.concurrency_limit
            ),
            RETRY_AFTER_SECS,
        )
        .into_response();
    };
    let timeout = Duration::from_millis(state.config.request_timeout_ms);
    let resp = match tokio::time::timeout(timeout, next.run(req)).await {
        Ok(resp) => resp,
        Err(_) => {
            state.metrics.timed_out.fetch_add(1, Ordering::Relaxed);
            ApiError::unavailable(
                format!("the request took longer than {} ms", timeout.as_millis()),
                RETRY_AFTER_SECS,
            )
            .into_response()
        }
    };
    drop(permit);
    resp
}

/// `GET /metrics`: Prometheus text.
#[utoipa::path(get, path = "/metrics", tag = "operations",
    responses((status = 200, description = "Prometheus text exposition: requests by route and status, latency and items-per-request histograms, in-flight, shed and timed-out requests", body = String, content_type = "text/plain")))]
pub async fn metrics(State(state): State<AppState>) -> Response {
    let mut resp = (StatusCode::OK, state.metrics.render()).into_response();
    resp.headers_mut().insert(
        header::CONTENT_TYPE,
        HeaderValue::from_static("text/plain; version=0.0.4; charset=utf-8"),
    );
    resp
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn constant_time_comparison_is_equality() {
        assert!(constant_time_eq(b"secret", b"secret"));
        assert!(!constant_time_eq(b"secret", b"secreT"));
        assert!(!constant_time_eq(b"secret", b"secret2"));
        assert!(constant_time_eq(b"", b""));
    }

    #[test]
    fn histograms_are_cumulative() {
        let m = Metrics::default();
        m.record("POST", "/v1/distances", 200, 0.002, Some(1000));
        m.record("POST", "/v1/distances", 422, 0.02, None);
        let text = m.render();
        assert!(text.contains(
            "rotsvc_requests_total{route=\"/v1/distances\",method=\"POST\",status=\"200\"} 1"
        ));
        assert!(text.contains(
            "rotsvc_request_duration_seconds_bucket{route=\"/v1/distances\",le=\"0.0025\"} 1"
        ));
        assert!(text.contains(
            "rotsvc_request_duration_seconds_bucket{route=\"/v1/distances\",le=\"0.025\"} 2"
        ));
        assert!(text.contains("rotsvc_items_per_request_count{route=\"/v1/distances\"} 1"));
    }
}
