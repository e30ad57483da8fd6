//! The one cache of episodes: each entry holds an episode's description and, once something
//! asked for its frames or streams, its opened media ([`EpisodeMedia`]: file handles and
//! indexes, not frame data).
//!
//! Episodes are immutable once ingested but for their **timing**: a lead can apply a clock
//! offset to a camera or a stream (`workflow::timing`), which changes the description and the
//! alignment the opened media computed. Each change counts up the episode's `timing_rev`; an
//! entry older than [`REVALIDATE`] re-reads that one number before it is used again and is
//! dropped when it changed, so another process's change is seen within a second (as the access
//! cache sees revocations), and this process's own at once ([`Episodes::forget`]). The cache is
//! per process (every process fills its own from the database and the media folder). **Eviction is least
//! recently used**, with two bounds over the one recency order: at most [`EPISODES`] entries
//! (descriptions are small), and at most [`OPEN_MEDIA`] of them with media open (those hold
//! file descriptors and alignment arrays); past a bound, the least recently used entry loses
//! its media, or is dropped.

use crate::db::{Store, StoreError};
use crate::domain::EpisodeDetail;
use crate::media::{EpisodeMedia, MediaStore};
use std::collections::HashMap;
use std::io;
use std::sync::{Arc, Mutex, PoisonError};
use std::time::{Duration, Instant};

/// Episodes whose description is kept.
pub const EPISODES: usize = 512;
/// Episodes whose media are kept open.
pub const OPEN_MEDIA: usize = 64;
/// How long an entry is used without asking whether the episode's timing changed.
pub const REVALIDATE: Duration = Duration::from_secs(1);

struct Entry {
    detail: Arc<EpisodeDetail>,
    media: Option<Arc<EpisodeMedia>>,
    /// The tick of the last use: the smallest is the least recently used.
    used: u64,
    /// The episode's `timing_rev` when `detail` was read (`None`: not known, revalidate).
    rev: Option<i64>,
    /// When `rev` was last confirmed.
    checked: Instant,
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

    /// Inserts `detail` (read at timing revision `rev`) unless present; returns the entry, now
    /// the most recently used.
    fn insert(&mut self, id: i64, detail: Arc<EpisodeDetail>, rev: Option<i64>) -> &mut Entry {
        self.tick += 1;
        if !self.entries.contains_key(&id) && self.entries.len() >= EPISODES {
            self.evict(|_| true, true);
        }
        let tick = self.tick;
        let e =
            self.entries.entry(id).or_insert(Entry { detail, media: None, used: tick, rev, checked: Instant::now() });
        e.used = tick;
        e
    }

    /// Keeps `opened` as the media of `detail`'s episode, now the most recently used, and
    /// returns the media to use: an earlier one when another request opened it meanwhile.
    fn put_media(&mut self, detail: &Arc<EpisodeDetail>, opened: EpisodeMedia) -> Arc<EpisodeMedia> {
        let id = detail.episode.id;
        // A description handed in from outside has no known revision: revalidated on next use.
        let entry = self.insert(id, detail.clone(), None);
        if let Some(m) = &entry.media {
            return m.clone();
        }
        let m = Arc::new(opened);
        entry.media = Some(m.clone());
        self.open += 1;
        if self.open > OPEN_MEDIA {
            self.evict(|e| e.media.is_some() && e.detail.episode.id != id, false);
        }
        m
    }

    /// Drops episode `id`'s entry, media and all.
    fn remove(&mut self, id: i64) {
        if self.entries.remove(&id).is_some_and(|e| e.media.is_some()) {
            self.open -= 1;
        }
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
    media: Arc<MediaStore>,
    cache: Mutex<Lru>,
}

impl std::fmt::Debug for Episodes {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Episodes").finish_non_exhaustive()
    }
}

impl Episodes {
    /// An empty cache over `store` and `media`.
    pub fn new(store: Store, media: Arc<MediaStore>) -> Episodes {
        Episodes { store, media, cache: Mutex::default() }
    }

    fn lock(&self) -> std::sync::MutexGuard<'_, Lru> {
        // The cache holds no invariant a panicking holder could break halfway that matters
        // beyond a miscount of open media, so a poisoned lock is used as it is.
        self.cache.lock().unwrap_or_else(PoisonError::into_inner)
    }

    /// Episode `id` with its cameras and streams, from the cache or the database (an entry
    /// older than [`REVALIDATE`] first checks the episode's timing revision).
    pub async fn detail(&self, id: i64) -> Result<Arc<EpisodeDetail>, StoreError> {
        let cached = self.lock().touch(id).map(|e| (e.detail.clone(), e.rev, e.checked.elapsed() < REVALIDATE));
        if let Some((detail, rev, fresh)) = cached {
            if fresh && rev.is_some() {
                return Ok(detail);
            }
            let now = self.store.timing_rev(id).await?;
            let mut cache = self.lock();
            if rev == Some(now) {
                if let Some(e) = cache.entries.get_mut(&id) {
                    e.checked = Instant::now();
                }
                return Ok(detail);
            }
            cache.remove(id);
        }
        // The revision first: a change between the two reads is caught at the next check.
        let rev = self.store.timing_rev(id).await?;
        let detail = Arc::new(self.store.episode(id).await?);
        Ok(self.lock().insert(id, detail, Some(rev)).detail.clone())
    }

    /// Forgets episode `id` (its timing changed in this process): the next use reads it anew.
    pub fn forget(&self, id: i64) {
        self.lock().remove(id);
    }

    /// The opened media of `detail`'s episode, from the cache or opened now (on the blocking
    /// pool: file opens and index reads, or their requests to the bucket).
    pub async fn media(&self, detail: &Arc<EpisodeDetail>) -> io::Result<Arc<EpisodeMedia>> {
        let id = detail.episode.id;
        if let Some(m) = self.lock().touch(id).and_then(|e| e.media.clone()) {
            return Ok(m);
        }
        let (media, d) = (self.media.clone(), detail.clone());
        let opened = tokio::task::spawn_blocking(move || media.open(d)).await.map_err(io::Error::other)??;
        Ok(self.lock().put_media(detail, opened))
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::media::test_detail;

    fn detail(id: i64) -> Arc<EpisodeDetail> {
        Arc::new(test_detail(id, 0, &[], &[]))
    }

    #[test]
    fn the_least_recently_used_description_goes_first() {
        let mut lru = Lru::default();
        for id in 0..EPISODES as i64 {
            lru.insert(id, detail(id), Some(0));
        }
        assert!(lru.touch(0).is_some(), "0 is used again: 1 is now the oldest");
        lru.insert(10_000, detail(10_000), Some(0));
        assert_eq!(lru.entries.len(), EPISODES);
        assert!(lru.entries.contains_key(&0));
        assert!(!lru.entries.contains_key(&1));
        assert!(lru.touch(1).is_none());
    }

    #[test]
    fn at_most_open_media_entries_keep_their_media() {
        let dir = tempfile::tempdir().expect("tmp");
        let open = |d: &Arc<EpisodeDetail>| EpisodeMedia::open(dir.path(), d.clone()).expect("open");
        let mut lru = Lru::default();
        let details: Vec<_> = (0..=OPEN_MEDIA as i64).map(detail).collect();
        for d in &details[..OPEN_MEDIA] {
            lru.put_media(d, open(d));
        }
        assert_eq!(lru.open, OPEN_MEDIA);
        lru.touch(0);
        let first = lru.entries[&0].media.clone().expect("open");
        // A second open of the same episode keeps the first.
        assert!(Arc::ptr_eq(&lru.put_media(&details[0], open(&details[0])), &first));
        lru.put_media(&details[OPEN_MEDIA], open(&details[OPEN_MEDIA]));
        assert_eq!(lru.open, OPEN_MEDIA);
        assert!(lru.entries[&1].media.is_none(), "the least recently used media are closed");
        assert!(lru.entries.contains_key(&1), "its description stays");
        assert!(lru.entries[&0].media.is_some());
        assert_eq!(lru.entries.values().filter(|e| e.media.is_some()).count(), OPEN_MEDIA);
    }
}
