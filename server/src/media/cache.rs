//! The read cache of bucket media: fixed-size blocks of objects, kept in memory within a byte
//! budget (`media_cache_bytes`), least recently used out first. A hot frame is then a hash
//! lookup and a reference count, not a round trip to the object store; a cold one fetches its
//! whole block, so the frames after it (playback, scrubbing) come with it.
//!
//! Per process, like every cache here: objects are immutable once written (a media key names
//! its content), so nothing is ever stale, and nothing needs invalidating across instances.

use bytes::Bytes;
use std::collections::{BTreeMap, HashMap};
use std::sync::{Mutex, PoisonError};

/// Bytes per block: a few frames of a 640×480 camera, or 32 768 samples' timestamps.
pub const BLOCK: u64 = 256 * 1024;

/// Which block: the object's number (see [`super::bucket::Object`]) and the block index.
type Key = (u64, u64);

#[derive(Default)]
struct Lru {
    blocks: HashMap<Key, (Bytes, u64)>,
    /// Last use → key; the first entry is the least recently used.
    order: BTreeMap<u64, Key>,
    tick: u64,
    bytes: u64,
}

/// Blocks of objects within a byte budget.
pub struct ReadCache {
    budget: u64,
    lru: Mutex<Lru>,
}

impl std::fmt::Debug for ReadCache {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ReadCache").field("budget", &self.budget).finish_non_exhaustive()
    }
}

impl ReadCache {
    /// A cache of at most `budget` bytes of blocks (0: no cache, every read goes to the store).
    pub fn new(budget: u64) -> ReadCache {
        ReadCache { budget, lru: Mutex::default() }
    }

    /// Whether reads are cached at all.
    pub fn enabled(&self) -> bool {
        self.budget >= BLOCK
    }

    /// Bytes held now.
    pub fn held(&self) -> u64 {
        self.lock().bytes
    }

    fn lock(&self) -> std::sync::MutexGuard<'_, Lru> {
        // A panicking holder leaves at worst a miscounted total; the blocks are still right.
        self.lru.lock().unwrap_or_else(PoisonError::into_inner)
    }

    /// Block `block` of object `object`, now the most recently used, if held.
    pub fn get(&self, object: u64, block: u64) -> Option<Bytes> {
        let mut lru = self.lock();
        lru.tick += 1;
        let tick = lru.tick;
        let (bytes, used) = lru.blocks.get_mut(&(object, block))?;
        let (bytes, old) = (bytes.clone(), std::mem::replace(used, tick));
        lru.order.remove(&old);
        lru.order.insert(tick, (object, block));
        Some(bytes)
    }

    /// Keeps `bytes` as block `block` of `object`, dropping the least recently used blocks
    /// past the budget.
    pub fn put(&self, object: u64, block: u64, bytes: Bytes) {
        let size = bytes.len() as u64;
        if size > self.budget {
            return;
        }
        let mut lru = self.lock();
        lru.tick += 1;
        let tick = lru.tick;
        if let Some((old, used)) = lru.blocks.insert((object, block), (bytes, tick)) {
            lru.order.remove(&used);
            lru.bytes -= old.len() as u64;
        }
        lru.order.insert(tick, (object, block));
        lru.bytes += size;
        while lru.bytes > self.budget {
            let Some((_, key)) = lru.order.pop_first() else { break };
            if let Some((gone, _)) = lru.blocks.remove(&key) {
                lru.bytes -= gone.len() as u64;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn block(fill: u8) -> Bytes {
        Bytes::from(vec![fill; usize::try_from(BLOCK).unwrap_or(0)])
    }

    #[test]
    fn the_budget_holds_and_the_least_recently_used_block_goes_first() {
        let cache = ReadCache::new(3 * BLOCK);
        for b in 0..3 {
            cache.put(1, b, block(u8::try_from(b).unwrap_or(0)));
        }
        assert_eq!(cache.held(), 3 * BLOCK);
        assert!(cache.get(1, 0).is_some(), "block 0 is now the most recently used");
        cache.put(2, 0, block(9));
        assert_eq!(cache.held(), 3 * BLOCK, "a fourth block evicts one");
        assert!(cache.get(1, 1).is_none(), "block 1 was the least recently used");
        assert_eq!(cache.get(1, 0).map(|b| b[0]), Some(0));
        assert_eq!(cache.get(1, 2).map(|b| b[0]), Some(2));
        assert_eq!(cache.get(2, 0).map(|b| b[0]), Some(9));
    }

    #[test]
    fn a_zero_budget_keeps_nothing() {
        let cache = ReadCache::new(0);
        assert!(!cache.enabled());
        cache.put(1, 0, block(1));
        assert!(cache.get(1, 0).is_none());
        assert_eq!(cache.held(), 0);
    }
}
