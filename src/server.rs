//! Serving: an accept loop over hyper-util with a header-read timeout against slow clients, and
//! graceful shutdown that lets in-flight requests finish within a grace period.

use crate::api::state::AppState;
use axum::Router;
use hyper_util::rt::{TokioExecutor, TokioIo, TokioTimer};
use hyper_util::server::conn::auto::Builder;
use hyper_util::server::graceful::GracefulShutdown;
use hyper_util::service::TowerToHyperService;
use std::future::Future;
use std::time::Duration;
use tokio::net::TcpListener;

/// How a serve loop ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stopped {
    /// Every in-flight request finished within the grace period.
    Clean,
    /// The grace period ran out with connections still open.
    GraceExpired,
}

/// The timeouts of the serve loop.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ServeOptions {
    /// Time a client may take to send its request head (slow-client protection).
    pub header_timeout: Duration,
    /// Time to keep accepting, with `/readyz` at 503, after the shutdown signal.
    pub drain: Duration,
    /// Time in-flight requests get to finish once accepting has stopped.
    pub grace: Duration,
}

impl From<&crate::config::Config> for ServeOptions {
    fn from(c: &crate::config::Config) -> Self {
        Self {
            header_timeout: Duration::from_secs(c.header_timeout_secs.max(1)),
            drain: Duration::from_secs(c.drain_secs),
            grace: Duration::from_secs(c.shutdown_grace_secs),
        }
    }
}

/// Serves `router` on `listener` until `shutdown` resolves. Then `/readyz` turns 503, the
/// service keeps accepting for `options.drain` (so load balancers see it leave), stops
/// accepting, and waits up to `options.grace` for in-flight requests to finish.
pub async fn serve(
    listener: TcpListener,
    router: Router,
    state: AppState,
    shutdown: impl Future<Output = ()>,
    options: ServeOptions,
) -> Stopped {
    let ServeOptions {
        header_timeout,
        drain,
        grace,
    } = options;
    let mut builder = Builder::new(TokioExecutor::new());
    builder
        .http1()
        .timer(TokioTimer::new())
        .header_read_timeout(header_timeout);
    let graceful = GracefulShutdown::new();
    tokio::pin!(shutdown);
    let mut drain_until: Option<tokio::time::Instant> = None;
    loop {
        let deadline = async {
            match drain_until {
                Some(t) => tokio::time::sleep_until(t).await,
                None => std::future::pending::<()>().await,
            }
        };
        tokio::select! {
            accepted = listener.accept() => {
                let (stream, _peer) = match accepted {
                    Ok(x) => x,
                    Err(e) => {
                        // Out of file descriptors and the like: back off instead of spinning.
                        tracing::warn!(error = %e, "accept failed");
                        tokio::time::sleep(Duration::from_millis(20)).await;
                        continue;
                    }
                };
                let _ = stream.set_nodelay(true);
                let service = TowerToHyperService::new(router.clone());
                let conn = builder.serve_connection_with_upgrades(TokioIo::new(stream), service);
                let conn = graceful.watch(conn.into_owned());
                tokio::spawn(async move {
                    let _ = conn.await;
                });
            }
            () = &mut shutdown, if drain_until.is_none() => {
                state.set_not_ready();
                tracing::info!(drain_secs = drain.as_secs(), "shutdown signal: readiness off, draining");
                drain_until = Some(tokio::time::Instant::now() + drain);
            }
            () = deadline => break,
        }
    }
    drop(listener);
    tracing::info!("stopped accepting; finishing in-flight requests");
    tokio::select! {
        () = graceful.shutdown() => Stopped::Clean,
        () = tokio::time::sleep(grace) => Stopped::GraceExpired,
    }
}

/// Resolves on ctrl-c or SIGTERM.
pub async fn shutdown_signal() {
    let ctrl_c = async {
        let _ = tokio::signal::ctrl_c().await;
    };
    #[cfg(unix)]
    let terminate = async {
        match tokio::signal::unix::signal(tokio::signal::unix::SignalKind::terminate()) {
            Ok(mut s) => {
                s.recv().await;
            }
            Err(_) => std::future::pending::<()>().await,
        }
    };
    #[cfg(not(unix))]
    let terminate = std::future::pending::<()>();
    tokio::select! {
        () = ctrl_c => {},
        () = terminate => {},
    }
}

/// The container health check: `GET /healthz` on the configured port over loopback (when bound
/// to all interfaces) with hyper's client; true on 200 within 3 s.
pub async fn probe_health(bind: std::net::SocketAddr) -> bool {
    use hyper_util::client::legacy::Client;
    let ip = if bind.ip().is_unspecified() {
        match bind {
            std::net::SocketAddr::V4(_) => std::net::IpAddr::from([127, 0, 0, 1]),
            std::net::SocketAddr::V6(_) => std::net::IpAddr::from(std::net::Ipv6Addr::LOCALHOST),
        }
    } else {
        bind.ip()
    };
    let addr = std::net::SocketAddr::new(ip, bind.port());
    let Ok(uri) = format!("http://{addr}/healthz").parse::<hyper::Uri>() else {
        return false;
    };
    let client: Client<_, http_body_util::Empty<bytes::Bytes>> =
        Client::builder(TokioExecutor::new()).build_http();
    matches!(
        tokio::time::timeout(Duration::from_secs(3), client.get(uri)).await,
        Ok(Ok(resp)) if resp.status() == hyper::StatusCode::OK
    )
}
