//! Service configuration from command-line flags and environment variables.

use clap::{Parser, ValueEnum};
use std::net::SocketAddr;

/// Log line format.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum LogFormat {
    /// Human-readable lines.
    Text,
    /// One JSON object per line.
    Json,
}

/// Configuration of the rotation service. Every flag can also be set by the environment variable
/// named in its help.
#[derive(Debug, Clone, Parser)]
#[command(name = "rotation-service", version, about)]
pub struct Config {
    /// Address to listen on.
    #[arg(long, env = "ROTSVC_BIND", default_value = "0.0.0.0:8080")]
    pub bind: SocketAddr,

    /// Largest accepted request body in bytes (413 above). The default, 256 MiB, holds a
    /// million quaternion pairs with room to spare.
    #[arg(long, env = "ROTSVC_BODY_LIMIT", default_value_t = 256 * 1024 * 1024)]
    pub body_limit: usize,

    /// Largest number of items in one request: rotations per side, distances produced (cross
    /// pairing), fitting problems, points, matrices or frames (422 above).
    #[arg(long, env = "ROTSVC_MAX_ITEMS", default_value_t = 4_000_000)]
    pub max_items: usize,

    /// Log format.
    #[arg(long, env = "ROTSVC_LOG_FORMAT", value_enum, default_value = "text")]
    pub log_format: LogFormat,

    /// Log filter in `tracing` syntax, e.g. `info` or `rotation_service=debug`.
    #[arg(long, env = "ROTSVC_LOG", default_value = "info")]
    pub log_filter: String,

    /// Seconds a request may take before it is answered with 503.
    #[arg(long, env = "ROTSVC_REQUEST_TIMEOUT", default_value_t = 120)]
    pub request_timeout_secs: u64,

    /// Requests processed at once; excess requests are shed with 503 and `Retry-After`.
    #[arg(long, env = "ROTSVC_CONCURRENCY_LIMIT", default_value_t = 256)]
    pub concurrency_limit: usize,

    /// Seconds that in-flight requests get to finish after SIGTERM or ctrl-c.
    #[arg(long, env = "ROTSVC_SHUTDOWN_GRACE", default_value_t = 30)]
    pub shutdown_grace_secs: u64,

    /// Requests whose body is at least this many bytes are parsed and computed on the blocking
    /// pool, so the async workers stay free for health checks and small requests.
    #[arg(long, env = "ROTSVC_BLOCKING_THRESHOLD", default_value_t = 64 * 1024)]
    pub blocking_threshold: usize,
}

impl Default for Config {
    fn default() -> Self {
        // The defaults of the flags, without reading the process arguments or environment.
        Self::parse_from(["rotation-service"])
    }
}
