//! The one cache of episodes: each entry holds an episode's description and, once something
//! asked for its frames or streams, its opened media ([`EpisodeMedia`]: file handles and
//! indexes, not frame data).
//!
//! Episodes are immutable once ingested, so entries never go stale; the cache is per process
//! (every process fills its own from the database and the media folder). **Eviction is least
//! recently used**, with two bounds over the one recency order: at most [`EPISODES`] entries
//! (descriptions are small), and at most [`OPEN_MEDIA`] of them with media open (those hold
//! file descriptors and alignment arrays); past a bound, the least recently used entry loses
//! its media, or is dropped.

use crate::db::{Store, StoreError};
use crate::domain::EpisodeDetail;
use crate::media::{EpisodeMedia, LocalMedia};
use std::collections::HashMap;
use std::io;
use std::sync::{Arc, Mutex, PoisonError};

/// Episodes whose description is kept.
pub const EPISODES: usize = 512;
/// Episodes whose media are kept open.
pub const OPEN_MEDIA: usize = 64;

struct Entry {
    detail: Arc<EpisodeDetail>,
    media: Option<Arc<EpisodeMedia>>,
    /// The tick of the last use: the smallest is the least recently used.
    used: u64,
}

#[derive(Default)]
struct Lru {
    entries: HashMap<i64, Entry>,
    tick: u64,
    open: usize,
}

impl Lru {
    fn touch(&mut self, id: i64) -> Option<&mut Entry> {
        self.tick += 1;
        let tick = self.tick;
        let e = self.entries.get_mut(&id)?;
        e.used = tick;
        Some(e)
    }

    /// Inserts `detail` unless present; returns the entry, now the most recently used.
    fn insert(&mut self, id: i64, detail: Arc<EpisodeDetail>) -> &mut Entry {
        self.tick += 1;
        if !self.entries.contains_key(&id) && self.entries.len() >= EPISODES {
            self.evict(|_| true, true);
        }
        let tick = self.tick;
        let e = self.entries.entry(id).or_insert(Entry { detail, media: None, used: tick });
        e.used = tick;
        e
    }

    /// Drops the least recently used entry among those `pick` selects: the whole entry
    /// (`whole`), or only its media.
    fn evict(&mut self, pick: impl Fn(&Entry) -> bool, whole: bool) {
        let Some(id) = self.entries.iter().filter(|(_, e)| pick(e)).min_by_key(|(_, e)| e.used).map(|(id, _)| *id)
        else {
            return;
        };
        let media = if whole { self.entries.remove(&id).and_then(|e| e.media) } else { None };
        let media = media.or_else(|| self.entries.get_mut(&id).and_then(|e| e.media.take()));
        if media.is_some() {
            self.open -= 1;
        }
    }
}

/// Episode descriptions and opened media, cached (see the module doc for the policy).
pub struct Episodes {
    store: Store,
    media: Arc<LocalMedia>,
    cache: Mutex<Lru>,
}

impl std::fmt::Debug for Episodes {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Episodes").finish_non_exhaustive()
    }
}

impl Episodes {
    /// An empty cache over `store` and `media`.
    pub fn new(store: Store, media: Arc<LocalMedia>) -> Episodes {
        Episodes { store, media, cache: Mutex::default() }
    }

    fn lock(&self) -> std::sync::MutexGuard<'_, Lru> {
        // The cache holds no invariant a panicking holder could break halfway that matters
        // beyond a miscount of open media, so a poisoned lock is used as it is.
        self.cache.lock().unwrap_or_else(PoisonError::into_inner)
    }

    /// Episode `id` with its cameras and streams, from the cache or the database.
    pub async fn detail(&self, id: i64) -> Result<Arc<EpisodeDetail>, StoreError> {
        if let Some(e) = self.lock().touch(id) {
            return Ok(e.detail.clone());
        }
        let detail = Arc::new(self.store.episode(id).await?);
        Ok(self.lock().insert(id, detail).detail.clone())
    }

    /// The opened media of `detail`'s episode, from the cache or opened now (on the blocking
    /// pool: file opens and index reads).
    pub async fn media(&self, detail: &Arc<EpisodeDetail>) -> io::Result<Arc<EpisodeMedia>> {
        let id = detail.episode.id;
        if let Some(m) = self.lock().touch(id).and_then(|e| e.media.clone()) {
            return Ok(m);
        }
        let (media, d) = (self.media.clone(), detail.clone());
        let opened = tokio::task::spawn_blocking(move || media.open(d)).await.map_err(io::Error::other)??;
        let mut lru = self.lock();
        let entry = lru.insert(id, detail.clone());
        if let Some(m) = &entry.media {
            // Another request opened it meanwhile: keep theirs, drop ours.
            return Ok(m.clone());
        }
        let m = Arc::new(opened);
        entry.media = Some(m.clone());
        lru.open += 1;
        if lru.open > OPEN_MEDIA {
            lru.evict(|e| e.media.is_some() && e.detail.episode.id != id, false);
        }
        Ok(m)
    }

    /// Episode `id`'s description and opened media together, for readers that checked access
    /// already (exporters, the command line). A media folder that cannot be opened is a store
    /// failure naming the episode.
    pub async fn open(&self, id: i64) -> Result<(Arc<EpisodeDetail>, Arc<EpisodeMedia>), StoreError> {
        let detail = self.detail(id).await?;
        let media =
            self.media(&detail).await.map_err(|e| StoreError::Other(anyhow::anyhow!("media of episode {id}: {e}")))?;
        Ok((detail, media))
    }
}
