//! The rotation-service binary: configuration, telemetry, bind, serve with graceful shutdown.

use clap::Parser;
use rotation_service::config::Command;
use rotation_service::server::{Stopped, probe_health, serve, shutdown_signal};
use rotation_service::{AppState, Config, api, telemetry};
use std::process::ExitCode;
use std::time::Duration;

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
    let state = match AppState::try_new(config) {
        Ok(s) => s,
        Err(e) => {
            tracing::error!(error = %e, "cannot read the API key file");
            return ExitCode::FAILURE;
        }
    };
    let config = state.config.clone();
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
        "listening"
    );
    let router = api::app(state.clone());
    let stopped = serve(
        listener,
        router,
        state,
        shutdown_signal(),
        Duration::from_secs(config.drain_secs),
        Duration::from_secs(config.shutdown_grace_secs),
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
