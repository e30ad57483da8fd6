//! The state every request handler shares. Nothing in it must be shared between processes:
//! sessions, rate-limit counts and everything else that matters lives in the database, so
//! several `cairn serve` processes can run behind one load balancer.

use crate::clock::Clock;
use crate::config::Config;
use crate::db::Store;
use crate::db::StoreError;
use crate::domain::EpisodeDetail;
use crate::ingest::pipeline::Ingestor;
use crate::media::LocalMedia;
use crate::metrics::Metrics;
use std::collections::HashMap;
use std::sync::{Arc, Mutex};

/// Shared, cheaply cloned application state.
#[derive(Clone)]
pub struct AppState {
    pub store: Store,
    /// The resolved configuration.
    pub config: Arc<Config>,
    /// Time source (tests advance it).
    pub clock: Clock,
    /// This process's request metrics (per instance, as Prometheus expects).
    pub metrics: Arc<Metrics>,
    /// The media store (frames, thumbnails, streams).
    pub media: Arc<LocalMedia>,
    /// Episode ingest.
    pub ingestor: Ingestor,
    /// Episodes are immutable once ingested, so their descriptions are cached here (a cache
    /// only: every process fills its own from the database).
    episodes: Arc<Mutex<HashMap<i64, Arc<EpisodeDetail>>>>,
}

/// Episode descriptions kept in memory per process.
const EPISODE_CACHE: usize = 512;

impl AppState {
    /// State over an opened, migrated store; creates the media folders when missing.
    pub fn new(store: Store, config: Config) -> std::io::Result<AppState> {
        let media = Arc::new(LocalMedia::new(&config.data_dir)?);
        let ingestor = Ingestor {
            store: store.clone(),
            media: media.clone(),
            exe: crate::ingest::child::exe_path(config.ingest_exe.as_ref()),
            limits: config.ingest_limits.clone(),
        };
        Ok(AppState {
            store,
            config: Arc::new(config),
            clock: Clock::default(),
            metrics: Arc::new(Metrics::default()),
            media,
            ingestor,
            episodes: Arc::default(),
        })
    }

    /// An episode with its cameras and streams, from the cache or the database.
    pub async fn episode(&self, id: i64) -> Result<Arc<EpisodeDetail>, StoreError> {
        if let Some(e) = self.episodes.lock().ok().and_then(|c| c.get(&id).cloned()) {
            return Ok(e);
        }
        let detail = Arc::new(self.store.episode(id).await?);
        if let Ok(mut cache) = self.episodes.lock() {
            if cache.len() >= EPISODE_CACHE {
                cache.clear();
            }
            cache.insert(id, detail.clone());
        }
        Ok(detail)
    }
}
