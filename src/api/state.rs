//! Shared state of the handlers.

use super::budget::MemoryBudget;
use super::ops::Metrics;
use super::settings::Settings;
use crate::config::Config;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use tokio::sync::Semaphore;

/// What every handler can see: the settings, the readiness flag, the metrics, the API keys and
/// the concurrency limiter. One shared allocation: cloning it (every layer and extractor does,
/// on every request) is one reference-count increment.
#[derive(Debug, Clone)]
pub struct AppState(Arc<Shared>);

/// The contents of [`AppState`] (reached through `Deref`: `state.settings`, `state.metrics`, …).
#[derive(Debug)]
pub struct Shared {
    /// The limits and switches of the HTTP layer.
    pub settings: Arc<Settings>,
    /// The Prometheus metrics.
    pub metrics: Arc<Metrics>,
    /// Accepted API keys (empty: no authentication).
    pub api_keys: Arc<Vec<String>>,
    /// Permits for concurrent `/v1` requests, shared by every route's load guard.
    pub limiter: Arc<Semaphore>,
    /// The memory budget of in-flight `/v1` requests.
    pub budget: MemoryBudget,
    ready: AtomicBool,
}

impl AppState {
    /// State for a service that is ready for traffic, with the keys of `config` (also those of
    /// its key file).
    ///
    /// # Errors
    /// The API key file cannot be read.
    pub fn try_new(config: &Config) -> std::io::Result<Self> {
        let keys = config.load_api_keys()?;
        Ok(Self::with_keys(Settings::from(config), keys))
    }

    /// State with the keys given on the command line or in the environment only (the key file,
    /// if any, is ignored: use [`AppState::try_new`] to read it).
    pub fn new(config: &Config) -> Self {
        let keys = config
            .api_keys
            .iter()
            .map(|k| k.trim().to_owned())
            .filter(|k| !k.is_empty())
            .collect();
        Self::with_keys(Settings::from(config), keys)
    }

    /// State with these settings and keys.
    pub fn with_keys(settings: Settings, keys: Vec<String>) -> Self {
        let permits = settings.concurrency_limit.max(1);
        let budget = MemoryBudget::new(settings.memory_budget, settings.memory_wait);
        Self(Arc::new(Shared {
            metrics: Arc::new(Metrics::new(&budget)),
            budget,
            settings: Arc::new(settings),
            api_keys: Arc::new(keys),
            limiter: Arc::new(Semaphore::new(permits)),
            ready: AtomicBool::new(true),
        }))
    }
}

impl std::ops::Deref for AppState {
    type Target = Shared;

    fn deref(&self) -> &Shared {
        &self.0
    }
}

impl AppState {
    /// Whether `/readyz` reports ready.
    pub fn is_ready(&self) -> bool {
        self.ready.load(Ordering::SeqCst)
    }

    /// Marks the service as not ready (shutting down): `/readyz` answers 503 from now on.
    pub fn set_not_ready(&self) {
        self.ready.store(false, Ordering::SeqCst);
    }
}
