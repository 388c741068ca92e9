//! The rotation-service binary: configuration, telemetry, bind, serve with graceful shutdown.

use clap::Parser;
use rotation_service::config::Command;
use rotation_service::server::{ServeOptions, Stopped, probe_health, serve, shutdown_signal};
use rotation_service::{AppState, Config, api, telemetry};
use std::process::ExitCode;
use std::time::Duration;

// jemalloc with the service's options (see `rotation_service::allocator::JEMALLOC_CONF`).
rotation_service::use_service_allocator!();

/// How often [`purge_when_idle`] looks at the server.
const IDLE_CHECK: Duration = Duration::from_secs(2);

/// Returns the pages jemalloc keeps to the kernel once no request has started or been in flight
/// for a whole [`IDLE_CHECK`] period after some activity: a burst of large requests reuses its
/// buffers without faulting them in again, and an idle server shrinks back to its baseline.
async fn purge_when_idle(state: AppState) {
    let mut tick = tokio::time::interval(IDLE_CHECK);
    tick.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
    let (mut seen, mut purged) = (0_u64, 0_u64);
    loop {
        tick.tick().await;
        let (in_flight, started) = state.metrics.activity();
        if in_flight == 0 && started == seen && started != purged {
            rotation_service::allocator::release_free_pages();
            purged = started;
        }
        seen = started;
    }
}

#[tokio::main]
async fn main() -> ExitCode {
    let config = Config::parse();
    if let Some(Command::Healthcheck) = config.command {
        return if probe_health(config.bind).await {
            ExitCode::SUCCESS
        } else {
            ExitCode::FAILURE
        };
    }
    telemetry::init(&config);
    let state = match AppState::try_new(&config) {
        Ok(s) => s,
        Err(e) => {
            tracing::error!(error = %e, "cannot read the API key file");
            return ExitCode::FAILURE;
        }
    };
    let listener = match tokio::net::TcpListener::bind(config.bind).await {
        Ok(l) => l,
        Err(e) => {
            tracing::error!(bind = %config.bind, error = %e, "cannot listen");
            return ExitCode::FAILURE;
        }
    };
    if let Some(addr) = config.metrics_bind {
        match tokio::net::TcpListener::bind(addr).await {
            Ok(l) => {
                let router = api::metrics_app(state.clone());
                tokio::spawn(async move {
                    let _ = axum::serve(l, router).await;
                });
                tracing::info!(%addr, "metrics listening");
            }
            Err(e) => {
                tracing::error!(%addr, error = %e, "cannot listen for metrics");
                return ExitCode::FAILURE;
            }
        }
    }
    tracing::info!(
        addr = %config.bind,
        auth = !state.api_keys.is_empty(),
        body_limit = config.body_limit,
        memory_budget = state.settings.memory_budget,
        memory_budget_from = %state.settings.memory_budget_source,
        "listening"
    );
    tokio::spawn(purge_when_idle(state.clone()));
    let router = api::app(state.clone());
    let stopped = serve(
        listener,
        router,
        state,
        shutdown_signal(),
        ServeOptions::from(&config),
    )
    .await;
    match stopped {
        Stopped::Clean => {
            tracing::info!("stopped cleanly");
            ExitCode::SUCCESS
        }
        Stopped::GraceExpired => {
            tracing::warn!("grace period over with requests still in flight");
            ExitCode::FAILURE
        }
    }
}
