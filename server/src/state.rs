//! The state every request handler shares. Nothing in it must be shared between processes:
//! sessions, rate-limit counts and everything else that matters lives in the database, so
//! several `cairn serve` processes can run behind one load balancer. What is cached here is
//! either immutable (episodes) or used for at most a second ([`Access`]: sessions, tokens,
//! memberships), so another instance's revocation takes effect here within that second.

mod access;
mod agreement_cache;
mod batch_parts;
mod batch_summaries;
mod episodes;

pub use access::{Access, SessionEntry, TTL as ACCESS_TTL, TokenEntry, claim_write};
pub use agreement_cache::{AgreementCache, Fingerprint};
pub use batch_parts::{BatchParts, PartsEntry};
pub use batch_summaries::SummaryCache;
pub use episodes::Episodes;

use crate::clock::Clock;
use crate::config::Config;
use crate::db::Store;
use crate::db::StoreError;
use crate::deliveries::Deliveries;
use crate::domain::EpisodeDetail;
use crate::ingest::pipeline::Ingestor;
use crate::media::MediaStore;
use crate::metrics::Metrics;
use std::ops::Deref;
use std::sync::Arc;

/// Shared application state: one reference count to clone (it is cloned by every middleware
/// and extractor of every request), the fields reached through [`Deref`].
#[derive(Clone)]
pub struct AppState(Arc<Shared>);

impl Deref for AppState {
    type Target = Shared;
    fn deref(&self) -> &Shared {
        &self.0
    }
}

/// What [`AppState`] holds.
pub struct Shared {
    pub store: Store,
    /// The resolved configuration.
    pub config: Arc<Config>,
    /// Time source (tests advance it).
    pub clock: Clock,
    /// This process's request metrics (per instance, as Prometheus expects).
    pub metrics: Arc<Metrics>,
    /// The media store (frames, thumbnails, streams).
    pub media: Arc<MediaStore>,
    /// Episode ingest.
    pub ingestor: Ingestor,
    /// Episodes (descriptions and opened media), cached: the one way to read an episode.
    pub episodes: Arc<Episodes>,
    /// Which frames were sent to whom: what the view-coverage gate checks the page against.
    pub deliveries: Arc<Deliveries>,
    /// Sessions, tokens and memberships as read within the last second (see [`Access`]).
    pub access: Arc<Access>,
    /// Each batch's agreement as last measured, with the fingerprint it was measured on.
    pub agreement: AgreementCache,
    /// Each batch's agreement parts, for the re-measure after a submit.
    pub batch_parts: BatchParts,
    /// Each batch's dashboard summary, with the fingerprint it was computed from.
    pub summaries: SummaryCache,
}

impl AppState {
    /// State over an opened, migrated store; creates the media folders when missing. With
    /// `media_store = "s3"` the bucket's client is built but not asked anything: commands that
    /// serve or ingest use [`AppState::open`].
    pub fn new(store: Store, config: Config) -> std::io::Result<AppState> {
        let media = MediaStore::new(&config).map_err(|e| std::io::Error::other(format!("{e:#}")))?;
        Ok(Self::with_media(store, config, media))
    }

    /// State over `store` with the media store given (the benchmarks build their own bucket's).
    pub fn with_media(store: Store, config: Config, media: MediaStore) -> AppState {
        let media = Arc::new(media);
        let ingestor = Ingestor::new(store.clone(), media.clone(), &config);
        let episodes = Arc::new(Episodes::new(store.clone(), media.clone()));
        AppState(Arc::new(Shared {
            store,
            config: Arc::new(config),
            clock: Clock::default(),
            metrics: Arc::new(Metrics::default()),
            episodes,
            media,
            ingestor,
            deliveries: Arc::new(Deliveries::default()),
            access: Arc::new(Access::default()),
            agreement: AgreementCache::default(),
            batch_parts: BatchParts::default(),
            summaries: SummaryCache::default(),
        }))
    }

    /// [`AppState::new`], then one request to the media bucket (when there is one), so that a
    /// wrong `s3_*` setting stops the process at start-up with an error naming the key.
    pub async fn open(store: Store, config: Config) -> anyhow::Result<AppState> {
        let state = AppState::new(store, config)?;
        state.media.check().await?;
        Ok(state)
    }

    /// An episode with its cameras and streams, from the cache or the database (a shorthand
    /// for [`Episodes::detail`]).
    pub async fn episode(&self, id: i64) -> Result<Arc<EpisodeDetail>, StoreError> {
        self.episodes.detail(id).await
    }
}
