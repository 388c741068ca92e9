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
    /// What to do (default: serve).
    #[command(subcommand)]
    pub command: Option<Command>,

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

    /// Milliseconds a `/v1` request may take before it is answered with 503 (2 minutes: a
    /// million-pair request takes about a second).
    #[arg(long, env = "ROTSVC_REQUEST_TIMEOUT_MS", default_value_t = 120_000)]
    pub request_timeout_ms: u64,

    /// Requests processed at once; excess requests are shed with 503 and `Retry-After`.
    #[arg(long, env = "ROTSVC_CONCURRENCY_LIMIT", default_value_t = 256)]
    pub concurrency_limit: usize,

    /// Seconds that in-flight requests get to finish after SIGTERM or ctrl-c.
    #[arg(long, env = "ROTSVC_SHUTDOWN_GRACE", default_value_t = 30)]
    pub shutdown_grace_secs: u64,

    /// Seconds a client may take to send the request head (slow-client protection).
    #[arg(long, env = "ROTSVC_HEADER_TIMEOUT", default_value_t = 10)]
    pub header_timeout_secs: u64,

    /// Seconds to keep serving (with `/readyz` at 503) after the shutdown signal before new
    /// connections are refused, so load balancers can drain the instance.
    #[arg(long, env = "ROTSVC_DRAIN", default_value_t = 0)]
    pub drain_secs: u64,

    /// API keys, comma-separated. When any key is configured (here or in `api_keys_file`),
    /// every `/v1` route requires `Authorization: Bearer <key>`.
    #[arg(
        long,
        env = "ROTSVC_API_KEYS",
        value_delimiter = ',',
        hide_env_values = true
    )]
    pub api_keys: Vec<String>,

    /// A file with one API key per line (blank lines and `#` comments ignored).
    #[arg(long, env = "ROTSVC_API_KEYS_FILE")]
    pub api_keys_file: Option<std::path::PathBuf>,

    /// Allowed CORS origins, comma-separated (`*` for any). None by default: no CORS headers.
    #[arg(long, env = "ROTSVC_CORS_ORIGINS", value_delimiter = ',')]
    pub cors_origins: Vec<String>,

    /// Serve `/metrics` on this separate address instead of the main one.
    #[arg(long, env = "ROTSVC_METRICS_BIND")]
    pub metrics_bind: Option<SocketAddr>,

    /// Requests whose body is at least this many bytes are parsed and computed on the blocking
    /// pool, so the async workers stay free for health checks and small requests.
    #[arg(long, env = "ROTSVC_BLOCKING_THRESHOLD", default_value_t = 64 * 1024)]
    pub blocking_threshold: usize,

    /// Bytes that in-flight `/v1` requests may hold at once (bodies, decoded arrays, answers),
    /// e.g. `1610612736`, `1.5GiB`, `800MB`. Default: `memory_budget_fraction` of the
    /// container's memory limit (the cgroup's `memory.max` or `memory.limit_in_bytes`), else of
    /// the machine's memory.
    #[arg(long, env = "ROTSVC_MEMORY_BUDGET", value_parser = crate::api::budget::parse_bytes)]
    pub memory_budget: Option<usize>,

    /// The fraction of the memory limit that the default memory budget takes; the rest is the
    /// process's baseline, allocator slack and the kernel's buffers.
    #[arg(long, env = "ROTSVC_MEMORY_BUDGET_FRACTION", default_value_t = 0.6)]
    pub memory_budget_fraction: f64,

    /// Milliseconds a request waits for room in the memory budget before it is answered 503
    /// with `Retry-After`.
    #[arg(long, env = "ROTSVC_MEMORY_WAIT_MS", default_value_t = 1000)]
    pub memory_wait_ms: u64,

    /// Answers of at least this many bytes are compressed (zstd or gzip, fastest level) when the
    /// request's `Accept-Encoding` asks for it.
    #[arg(long, env = "ROTSVC_COMPRESS_MIN_BYTES", default_value_t = 8192)]
    pub compress_min_bytes: u64,

    /// Seconds a client may take to send the whole request body (408 after): a slow sender holds
    /// its memory reservation only this long.
    #[arg(long, env = "ROTSVC_BODY_READ_TIMEOUT", default_value_t = 60)]
    pub body_read_timeout_secs: u64,
}

/// Commands other than serving.
#[derive(Debug, Clone, clap::Subcommand)]
pub enum Command {
    /// Probe `GET /healthz` of a running instance on the configured bind port (127.0.0.1 when
    /// bound to all interfaces) and exit 0 when it answers 200, 1 otherwise: the container
    /// health check, which needs no shell or curl in the image.
    Healthcheck,
}

impl Config {
    /// All API keys: from `api_keys` and from `api_keys_file`.
    ///
    /// # Errors
    /// The file cannot be read.
    pub fn load_api_keys(&self) -> std::io::Result<Vec<String>> {
        let mut keys: Vec<String> = self
            .api_keys
            .iter()
            .map(|k| k.trim().to_owned())
            .filter(|k| !k.is_empty())
            .collect();
        if let Some(path) = &self.api_keys_file {
            let text = std::fs::read_to_string(path)?;
            keys.extend(
                text.lines()
                    .map(str::trim)
                    .filter(|l| !l.is_empty() && !l.starts_with('#'))
                    .map(str::to_owned),
            );
        }
        Ok(keys)
    }
}

impl Default for Config {
    fn default() -> Self {
        // The defaults of the flags, without reading the process arguments or environment.
        Self::parse_from(["rotation-service"])
    }
}
