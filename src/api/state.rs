//! Shared state of the handlers.

use crate::config::Config;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

/// What every handler can see: the configuration and the readiness flag.
#[derive(Debug, Clone)]
pub struct AppState {
    /// The configuration the service was started with.
    pub config: Arc<Config>,
    ready: Arc<AtomicBool>,
}

impl AppState {
    /// State for a service that is ready for traffic.
    pub fn new(config: Config) -> Self {
        Self {
            config: Arc::new(config),
            ready: Arc::new(AtomicBool::new(true)),
        }
    }

    /// Whether `/readyz` reports ready.
    pub fn is_ready(&self) -> bool {
        self.ready.load(Ordering::SeqCst)
    }

    /// Marks the service as not ready (shutting down): `/readyz` answers 503 from now on.
    pub fn set_not_ready(&self) {
        self.ready.store(false, Ordering::SeqCst);
    }
}
