//! The state every request handler shares. Nothing in it must be shared between processes:
//! sessions, rate-limit counts and everything else that matters lives in the database, so
//! several `cairn serve` processes can run behind one load balancer.

use crate::clock::Clock;
use crate::config::Config;
use crate::db::Store;
use crate::http::metrics::Metrics;
use std::sync::Arc;

/// Shared, cheaply cloned application state.
#[derive(Clone)]
pub struct AppState {
    /// The database.
    pub store: Store,
    /// The resolved configuration.
    pub config: Arc<Config>,
    /// Time source (tests advance it).
    pub clock: Clock,
    /// This process's request metrics (per instance, as Prometheus expects).
    pub metrics: Arc<Metrics>,
}

impl AppState {
    /// State over an opened, migrated store.
    pub fn new(store: Store, config: Config) -> AppState {
        AppState {
            store,
            config: Arc::new(config),
            clock: Clock::default(),
            metrics: Arc::new(Metrics::default()),
        }
    }
}
