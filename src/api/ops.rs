//! Operations middleware: request ids, Prometheus metrics (prometheus-client), API keys
//! (constant-time, `subtle`), and for `/v1` the concurrency limit with load shedding and the
//! request timeout (tower's `GlobalConcurrencyLimit`, `LoadShed` and `Timeout`).

use super::budget::MemoryBudget;
use super::error::ApiError;
use super::pipeline::ItemCount;
use super::state::AppState;
use axum::extract::{MatchedPath, Request, State};
use axum::http::{HeaderValue, StatusCode, header};
use axum::middleware::Next;
use axum::response::{IntoResponse, Response};
use prometheus_client::encoding::EncodeLabelSet;
use prometheus_client::metrics::counter::Counter;
use prometheus_client::metrics::family::Family;
use prometheus_client::metrics::gauge::Gauge;
use prometheus_client::metrics::histogram::Histogram;
use prometheus_client::registry::Registry;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Instant;
use subtle::ConstantTimeEq;
use tower_http::request_id::{MakeRequestId, RequestId};

/// Upper bounds (seconds) of the latency histogram buckets.
const LATENCY_BUCKETS: [f64; 12] = [
    0.0005, 0.001, 0.0025, 0.005, 0.01, 0.025, 0.05, 0.1, 0.25, 1.0, 5.0, 30.0,
];
/// Upper bounds of the items-per-request histogram buckets.
const ITEM_BUCKETS: [f64; 8] = [1.0, 10.0, 100.0, 1e3, 1e4, 1e5, 1e6, 1e7];

/// Seconds suggested to a client whose request was shed.
pub const RETRY_AFTER_SECS: u64 = 1;

#[derive(Debug, Clone, Hash, PartialEq, Eq, EncodeLabelSet)]
struct RequestLabels {
    route: String,
    method: String,
    status: u16,
}

#[derive(Debug, Clone, Hash, PartialEq, Eq, EncodeLabelSet)]
struct RouteLabels {
    route: String,
}

type HistogramFamily = Family<RouteLabels, Histogram, fn() -> Histogram>;

fn latency_histogram() -> Histogram {
    Histogram::new(LATENCY_BUCKETS)
}

fn items_histogram() -> Histogram {
    Histogram::new(ITEM_BUCKETS)
}

/// The service's Prometheus metrics. The names and meanings are part of the operations
/// contract (README "Operations"): `rotsvc_requests_total{route,method,status}`,
/// `rotsvc_request_duration_seconds{route}`, `rotsvc_items_per_request{route}`,
/// `rotsvc_in_flight_requests`, `rotsvc_shed_requests_total`, `rotsvc_timed_out_requests_total`.
#[derive(Debug)]
pub struct Metrics {
    registry: Registry,
    budget: MemoryBudget,
    memory_budget: Gauge,
    memory_reserved: Gauge,
    requests: Family<RequestLabels, Counter>,
    latency: HistogramFamily,
    items: HistogramFamily,
    in_flight: Gauge,
    /// Requests shed at the concurrency limit.
    pub shed: Counter,
    /// Requests answered 503 at the request timeout.
    pub timed_out: Counter,
    started: AtomicU64,
}

impl Metrics {
    /// The metrics of a service with this memory budget (its size, reservations and counters
    /// are exported too).
    pub fn new(budget: &MemoryBudget) -> Self {
        let requests = Family::<RequestLabels, Counter>::default();
        let latency = HistogramFamily::new_with_constructor(latency_histogram);
        let items = HistogramFamily::new_with_constructor(items_histogram);
        let in_flight = Gauge::default();
        let shed = Counter::default();
        let timed_out = Counter::default();
        let mut registry = Registry::default();
        registry.register(
            "rotsvc_requests",
            "Requests answered, by route, method and status",
            requests.clone(),
        );
        registry.register(
            "rotsvc_request_duration_seconds",
            "Request latency, by route",
            latency.clone(),
        );
        registry.register(
            "rotsvc_items_per_request",
            "Items (rotations, pairs, problems, matrices, frames) per request, by route",
            items.clone(),
        );
        registry.register(
            "rotsvc_in_flight_requests",
            "Requests being processed",
            in_flight.clone(),
        );
        registry.register(
            "rotsvc_shed_requests",
            "Requests refused with 503 because the concurrency limit was reached",
            shed.clone(),
        );
        registry.register(
            "rotsvc_timed_out_requests",
            "Requests answered with 503 at the request timeout",
            timed_out.clone(),
        );
        let memory_budget = Gauge::default();
        let memory_reserved = Gauge::default();
        registry.register(
            "rotsvc_memory_budget_bytes",
            "Bytes that in-flight /v1 requests may hold at once",
            memory_budget.clone(),
        );
        registry.register(
            "rotsvc_memory_reserved_bytes",
            "Bytes reserved by in-flight /v1 requests",
            memory_reserved.clone(),
        );
        registry.register(
            "rotsvc_memory_waited_requests",
            "Requests that waited for room in the memory budget",
            budget.stats().waited.clone(),
        );
        registry.register(
            "rotsvc_memory_shed_requests",
            "Requests answered 503 because the memory budget had no room within the wait",
            budget.stats().shed.clone(),
        );
        Self {
            registry,
            budget: budget.clone(),
            memory_budget,
            memory_reserved,
            requests,
            latency,
            items,
            in_flight,
            shed,
            timed_out,
            started: AtomicU64::new(0),
        }
    }
}

impl Metrics {
    /// Requests in flight now, and requests started since the server started: together they tell
    /// whether the server has been idle since an earlier look.
    pub fn activity(&self) -> (i64, u64) {
        (self.in_flight.get(), self.started.load(Ordering::Relaxed))
    }

    fn record(&self, method: &str, route: &str, status: u16, seconds: f64, items: Option<usize>) {
        self.requests
            .get_or_create(&RequestLabels {
                route: route.to_owned(),
                method: method.to_owned(),
                status,
            })
            .inc();
        let route = RouteLabels {
            route: route.to_owned(),
        };
        self.latency.get_or_create(&route).observe(seconds);
        if let Some(n) = items {
            self.items.get_or_create(&route).observe(n as f64);
        }
    }

    /// The Prometheus text exposition (format 0.0.4).
    pub fn render(&self) -> String {
        let gauge = |bytes: usize| i64::try_from(bytes).unwrap_or(i64::MAX);
        self.memory_budget.set(gauge(self.budget.total()));
        self.memory_reserved.set(gauge(self.budget.reserved()));
        let mut out = String::new();
        // Writing into a String cannot fail.
        let _ = prometheus_client::encoding::prometheus_text::encode(&mut out, &self.registry);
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
    let metrics = &state.metrics;
    metrics.in_flight.inc();
    metrics.started.fetch_add(1, Ordering::Relaxed);
    let start = Instant::now();
    let resp = next.run(req).await;
    metrics.in_flight.dec();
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

/// Whether the request carries one of the configured keys. Every key is compared, in time that
/// depends only on the lengths, so the time tells neither whether nor which key matched.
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
        .fold(subtle::Choice::from(0), |ok, k| {
            ok | k.as_bytes().ct_eq(token)
        })
        .into()
}

/// API keys for `/v1` routes (401 with `WWW-Authenticate: Bearer`). Health, readiness, metrics
/// and the spec stay open.
pub async fn authenticate(State(state): State<AppState>, req: Request, next: Next) -> Response {
    if state.api_keys.is_empty() || authorized(&state, &req) {
        return next.run(req).await;
    }
    let mut resp = ApiError::unauthorized().into_response();
    resp.headers_mut()
        .insert(header::WWW_AUTHENTICATE, HeaderValue::from_static("Bearer"));
    resp
}

/// The request content codings the service decompresses (tower-http's `RequestDecompression`).
pub const REQUEST_ENCODINGS: [&str; 2] = ["gzip", "zstd"];

/// For `/v1` routes: a request body in a content coding other than gzip, zstd or identity is a
/// 415 naming it (with `Accept-Encoding` listing what is read). A supported coding spelled in
/// another case or with spaces is rewritten to its canonical name for the decompression layer,
/// which compares bytes.
pub async fn check_content_encoding(mut req: Request, next: Next) -> Response {
    let Some(value) = req.headers().get(header::CONTENT_ENCODING) else {
        return next.run(req).await;
    };
    let coding = value.to_str().unwrap_or("").trim().to_ascii_lowercase();
    let canonical = match coding.as_str() {
        "gzip" | "x-gzip" => "gzip",
        "zstd" => "zstd",
        "identity" | "" => "identity",
        _ => {
            let mut resp = ApiError::unsupported_encoding(&coding).into_response();
            resp.headers_mut().insert(
                header::ACCEPT_ENCODING,
                HeaderValue::from_static("gzip, zstd"),
            );
            return resp;
        }
    };
    req.headers_mut().insert(
        header::CONTENT_ENCODING,
        HeaderValue::from_static(canonical),
    );
    next.run(req).await
}

/// The answer to an error of the load guard: 503 + `Retry-After` for shedding and for the
/// timeout, each counted; anything else (never expected) is a 500.
pub fn overload_response(state: &AppState, error: &tower::BoxError) -> Response {
    let e = if error.is::<tower::load_shed::error::Overloaded>() {
        state.metrics.shed.inc();
        ApiError::unavailable(
            format!(
                "the service is at its limit of {} concurrent requests",
                state.settings.concurrency_limit
            ),
            RETRY_AFTER_SECS,
        )
    } else if error.is::<tower::timeout::error::Elapsed>() {
        state.metrics.timed_out.inc();
        ApiError::unavailable(
            format!(
                "the request took longer than {} ms",
                state.settings.request_timeout.as_millis()
            ),
            RETRY_AFTER_SECS,
        )
    } else {
        tracing::error!(%error, "request failed in the load guard");
        return (StatusCode::INTERNAL_SERVER_ERROR, "internal error").into_response();
    };
    e.into_response()
}

/// `GET /metrics`: Prometheus text.
#[utoipa::path(get, path = "/metrics", tag = "operations",
    responses((status = 200, description = "Prometheus text exposition: requests by route and status, latency and items-per-request histograms, in-flight, shed and timed-out requests", body = String, content_type = "text/plain")))]
pub async fn metrics(State(state): State<AppState>) -> Response {
    let mut resp = (StatusCode::OK, state.metrics.render()).into_response();
    resp.headers_mut().insert(
        header::CONTENT_TYPE,
        HeaderValue::from_static(prometheus_client::encoding::prometheus_text::CONTENT_TYPE),
    );
    resp
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn histograms_are_cumulative_and_named_as_before() {
        let m = Metrics::new(&MemoryBudget::new(1 << 30, std::time::Duration::ZERO));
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
        assert!(text.contains(
            "rotsvc_request_duration_seconds_bucket{route=\"/v1/distances\",le=\"+Inf\"} 2"
        ));
        assert!(text.contains("rotsvc_items_per_request_count{route=\"/v1/distances\"} 1"));
        assert!(
            text.contains(
                "rotsvc_items_per_request_bucket{route=\"/v1/distances\",le=\"100.0\"} 0"
            ) || text
                .contains("rotsvc_items_per_request_bucket{route=\"/v1/distances\",le=\"100\"} 0")
        );
        assert!(
            text.contains(
                "# TYPE rotsvc_shed_requests_total counter\nrotsvc_shed_requests_total 0\n"
            )
        );
        assert!(
            text.contains("# TYPE rotsvc_in_flight_requests gauge\nrotsvc_in_flight_requests 0\n")
        );
    }
}
