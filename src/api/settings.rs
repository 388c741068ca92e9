//! What the HTTP layer needs to know of the configuration, as its own type: the command line and
//! the environment are the binary's business ([`crate::config::Config`]); the handlers, the
//! pipeline and the middleware read only this.

use crate::config::Config;
use std::time::Duration;

/// Limits and switches of the HTTP layer.
#[derive(Debug, Clone, PartialEq)]
pub struct Settings {
    /// Largest accepted request body in bytes (413 above).
    pub body_limit: usize,
    /// Largest number of items in one request (422 above).
    pub max_items: usize,
    /// Time a `/v1` request may take before it is answered 503.
    pub request_timeout: Duration,
    /// `/v1` requests processed at once; excess requests are shed with 503 and `Retry-After`.
    pub concurrency_limit: usize,
    /// Bodies from this many bytes are decoded and computed on the blocking pool.
    pub blocking_threshold: usize,
    /// Allowed CORS origins (`*` for any); empty: no CORS headers.
    pub cors_origins: Vec<String>,
    /// Whether `/metrics` is served on the main listener (false when it has its own).
    pub metrics_on_main_listener: bool,
    /// Bytes that in-flight `/v1` requests may hold at once.
    pub memory_budget: usize,
    /// Where the memory budget came from (the flag, or the limit it is a fraction of).
    pub memory_budget_source: String,
    /// Time a request waits for room in the memory budget.
    pub memory_wait: Duration,
    /// Time a client may take to send the whole body (408 after).
    pub body_read_timeout: Duration,
    /// Answers from this many bytes are compressed when `Accept-Encoding` asks (zstd, gzip).
    pub compress_min_bytes: u64,
}

impl From<&Config> for Settings {
    fn from(c: &Config) -> Self {
        let (memory_budget, memory_budget_source) = match c.memory_budget {
            Some(bytes) => (bytes, "--memory-budget".to_owned()),
            None => {
                let fraction = c.memory_budget_fraction.clamp(0.01, 1.0);
                let (bytes, limit) = crate::api::budget::default_budget(fraction);
                (bytes, format!("{fraction} of the {limit}"))
            }
        };
        Self {
            body_limit: c.body_limit,
            max_items: c.max_items,
            request_timeout: Duration::from_millis(c.request_timeout_ms),
            concurrency_limit: c.concurrency_limit.max(1),
            blocking_threshold: c.blocking_threshold,
            cors_origins: c.cors_origins.clone(),
            metrics_on_main_listener: c.metrics_bind.is_none(),
            memory_budget,
            memory_budget_source,
            memory_wait: Duration::from_millis(c.memory_wait_ms),
            body_read_timeout: Duration::from_secs(c.body_read_timeout_secs.max(1)),
            compress_min_bytes: c.compress_min_bytes,
        }
    }
}

impl Default for Settings {
    fn default() -> Self {
        Self::from(&Config::default())
    }
}
