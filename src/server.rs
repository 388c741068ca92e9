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

/// Serves `router` on `listener` until `shutdown` resolves. Then `/readyz` turns 503, the
/// service keeps accepting for `drain` (so load balancers see it leave), stops accepting, and
/// waits up to `grace` for in-flight requests to finish.
pub async fn serve(
    listener: TcpListener,
    router: Router,
    state: AppState,
    shutdown: impl Future<Output = ()>,
    drain: Duration,
    grace: Duration,
) -> Stopped {
    let mut builder = Builder::new(TokioExecutor::new());
    builder
        .http1()
        .timer(TokioTimer::new())
        .header_read_timeout(Duration::from_secs(state.config.header_timeout_secs.max(1)));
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

/// The container health check: `GET /healthz` on the configured port over loopback; true on 200.
pub async fn probe_health(bind: std::net::SocketAddr) -> bool {
    use tokio::io::{AsyncReadExt, AsyncWriteExt};
    let ip = if bind.ip().is_unspecified() {
        match bind {
            std::net::SocketAddr::V4(_) => std::net::IpAddr::from([127, 0, 0, 1]),
            std::net::SocketAddr::V6(_) => std::net::IpAddr::from(std::net::Ipv6Addr::LOCALHOST),
        }
    } else {
        bind.ip()
    };
    let addr = std::net::SocketAddr::new(ip, bind.port());
    let attempt = async {
        let mut s = tokio::net::TcpStream::connect(addr).await.ok()?;
        s.write_all(b"GET /healthz HTTP/1.1\r\nHost: localhost\r\nConnection: close\r\n\r\n")
            .await
            .ok()?;
        let mut buf = Vec::new();
        s.read_to_end(&mut buf).await.ok()?;
        Some(buf.starts_with(b"HTTP/1.1 200"))
    };
    matches!(
        tokio::time::timeout(Duration::from_secs(3), attempt).await,
        Ok(Some(true))
    )
}

/// jemalloc's options for the service binary, installed by [`use_service_allocator!`] (the
/// `_RJEM_MALLOC_CONF` environment variable adds to them at run time): freed pages are kept for
/// reuse (`dirty_decay_ms:-1`; the binary returns them to the kernel once the server is idle),
/// also for blocks of 8 MiB and more (`oversize_threshold:0`: by default they get an arena that
/// unmaps them on `free`), in one arena, so that a request on any worker thread reuses what the
/// previous one freed (small blocks still come from per-thread caches). Without this a
/// million-pair request faults in its ~400 MiB of buffers afresh every time.
pub const JEMALLOC_CONF: &std::ffi::CStr =
    c"dirty_decay_ms:-1,muzzy_decay_ms:-1,oversize_threshold:0,narenas:1";

#[doc(hidden)]
pub use tikv_jemallocator as __jemallocator;

/// Makes jemalloc with [`JEMALLOC_CONF`] the global allocator of the binary that invokes it (the
/// service, and the parse-floor benchmark that must allocate as the service does).
#[macro_export]
macro_rules! use_service_allocator {
    () => {
        #[global_allocator]
        static ALLOCATOR: $crate::server::__jemallocator::Jemalloc =
            $crate::server::__jemallocator::Jemalloc;

        /// jemalloc reads its options from this symbol (`const char *malloc_conf`).
        #[unsafe(export_name = "_rjem_malloc_conf")]
        pub static MALLOC_CONF: Option<&'static std::ffi::c_char> = Some(
            // SAFETY: a pointer to the first byte of a NUL-terminated static string, which is
            // what jemalloc reads this symbol as.
            unsafe { &*$crate::server::JEMALLOC_CONF.as_ptr() },
        );
    };
}
