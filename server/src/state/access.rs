//! The access cache: whom a session or an API token belongs to, and whether a user is a member
//! of a project, kept in this process for at most [`TTL`], so that an authenticated request
//! (above all a frame) normally costs no database round trip.
//!
//! **The bound.** An entry is used for at most [`TTL`] (1 s) after it was read from the
//! database, measured on the monotonic clock and on the [`crate::clock::Clock`] both (so a
//! test that moves the clock forward sees entries expire, and a wall-clock jump cannot stretch
//! the bound). A revocation made by another instance, or directly in the database (a deleted
//! session or token, a disabled user, a role change, a removed membership, a password change
//! ending sessions), therefore takes effect on every instance within 1 s. One made through this
//! instance takes effect at once: every store write that can change access bumps the store's
//! access epoch ([`Store::access_epoch`]), and an entry read under an older epoch is not used
//! (also when the read raced the write).
//!
//! Not cached: refusals (an unknown or revoked credential always asks the database), and the
//! session lifetimes: idle and absolute expiry are checked on every request against the cached
//! times (`http/extract.rs`), and last-seen is still written at most once per
//! [`crate::auth::session::TOUCH_AFTER_MS`], the write recorded in the entry as well.

use crate::db::{ProjectAccess, Store, StoreError};
use crate::domain::User;
use sha2::{Digest, Sha256};
use std::collections::HashMap;
use std::hash::Hash;
use std::sync::atomic::{AtomicI64, Ordering};
use std::sync::{Arc, Mutex, PoisonError};
use std::time::{Duration, Instant};

/// How long a cached answer may be used: the longest a revocation made elsewhere waits.
pub const TTL: Duration = Duration::from_secs(1);
const TTL_MS: i64 = 1000;
/// Entries per map; past it, expired entries are dropped (all of them, if none had expired).
const MAX_ENTRIES: usize = 16_384;

/// A live API token, as last read.
#[derive(Debug)]
pub struct TokenEntry {
    /// The token's owner (not disabled when read).
    pub user: User,
    /// The token's id.
    pub token_id: i64,
    /// Last use written to the database, unix ms (`i64::MIN`: never).
    pub last_used_ms: AtomicI64,
}

/// A session, as last read (its expiry is the caller's to check).
#[derive(Debug)]
pub struct SessionEntry {
    /// The session's owner.
    pub user: User,
    /// The stored hash of the session id (hex SHA-256).
    pub id_hash: String,
    /// Login time, unix ms.
    pub created_ms: i64,
    /// Last-seen written to the database, unix ms.
    pub last_seen_ms: AtomicI64,
}

struct Stamped<V> {
    value: V,
    epoch: u64,
    at: Instant,
    at_ms: i64,
}

struct Map<K, V>(Mutex<HashMap<K, Stamped<V>>>);

impl<K: Eq + Hash, V: Clone> Map<K, V> {
    fn get(&self, key: &K, epoch: u64, now_ms: i64) -> Option<V> {
        let map = self.0.lock().unwrap_or_else(PoisonError::into_inner);
        let e = map.get(key)?;
        let fresh = e.epoch == epoch && e.at.elapsed() < TTL && (e.at_ms..e.at_ms + TTL_MS).contains(&now_ms);
        fresh.then(|| e.value.clone())
    }

    /// Keeps `value`, read from the database under `epoch` at `at`/`at_ms`.
    fn put(&self, key: K, value: V, epoch: u64, at: Instant, at_ms: i64) {
        let mut map = self.0.lock().unwrap_or_else(PoisonError::into_inner);
        if map.len() >= MAX_ENTRIES && !map.contains_key(&key) {
            map.retain(|_, e| e.at.elapsed() < TTL);
            if map.len() >= MAX_ENTRIES {
                map.clear();
            }
        }
        map.insert(key, Stamped { value, epoch, at, at_ms });
    }
}

impl<K, V> Default for Map<K, V> {
    fn default() -> Self {
        Map(Mutex::new(HashMap::new()))
    }
}

/// The access cache of one process (see the module doc for its bound).
#[derive(Default)]
pub struct Access {
    tokens: Map<[u8; 32], Arc<TokenEntry>>,
    sessions: Map<[u8; 32], Arc<SessionEntry>>,
    members: Map<(i64, i64), Arc<ProjectAccess>>,
}

impl std::fmt::Debug for Access {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Access").finish_non_exhaustive()
    }
}

fn digest(secret: &str) -> [u8; 32] {
    Sha256::digest(secret.as_bytes()).into()
}

impl Access {
    /// The live token `token` (the secret as presented) and its enabled owner, or `None`.
    pub async fn token(&self, store: &Store, token: &str, now_ms: i64) -> Result<Option<Arc<TokenEntry>>, StoreError> {
        let key = digest(token);
        let epoch = store.access_epoch();
        if let Some(hit) = self.tokens.get(&key, epoch, now_ms) {
            return Ok(Some(hit));
        }
        let at = Instant::now();
        let found = store.token_user(&hex::encode(key)).await?.filter(|o| !o.user.disabled);
        Ok(found.map(|o| {
            let entry = Arc::new(TokenEntry {
                user: o.user,
                token_id: o.token.id,
                last_used_ms: AtomicI64::new(o.token.last_used_ms.unwrap_or(i64::MIN)),
            });
            self.tokens.put(key, entry.clone(), epoch, at, now_ms);
            entry
        }))
    }

    /// The stored session of id `id` (as the cookie carries it), or `None`. Whether it is
    /// still live, and whether its user is disabled, is the caller's to check on every use.
    pub async fn session(&self, store: &Store, id: &str, now_ms: i64) -> Result<Option<Arc<SessionEntry>>, StoreError> {
        let key = digest(id);
        let epoch = store.access_epoch();
        if let Some(hit) = self.sessions.get(&key, epoch, now_ms) {
            return Ok(Some(hit));
        }
        let at = Instant::now();
        let id_hash = hex::encode(key);
        let Some(rec) = store.session(&id_hash).await? else { return Ok(None) };
        let entry = Arc::new(SessionEntry {
            user: rec.user,
            id_hash,
            created_ms: rec.created_ms,
            last_seen_ms: AtomicI64::new(rec.last_seen_ms),
        });
        if !entry.user.disabled {
            self.sessions.put(key, entry.clone(), epoch, at, now_ms);
        }
        Ok(Some(entry))
    }

    /// Project `project_id` and whether `user_id` is a member of it (`NotFound` when there is
    /// no such project: not cached).
    pub async fn project(
        &self,
        store: &Store,
        project_id: i64,
        user_id: i64,
        now_ms: i64,
    ) -> Result<Arc<ProjectAccess>, StoreError> {
        let key = (user_id, project_id);
        let epoch = store.access_epoch();
        if let Some(hit) = self.members.get(&key, epoch, now_ms) {
            return Ok(hit);
        }
        let at = Instant::now();
        let access = Arc::new(store.project_for(project_id, user_id).await?);
        self.members.put(key, access.clone(), epoch, at, now_ms);
        Ok(access)
    }
}

/// Whether this request should write `now_ms` as a session's last-seen (or a token's last
/// use), `cell` holding the last such write: true at most once per `every_ms`, and for one of
/// several concurrent requests only; the write is then recorded in the entry, so that the
/// cached entry does not ask for the same write again.
pub fn claim_write(cell: &AtomicI64, now_ms: i64, every_ms: i64) -> bool {
    let prev = cell.load(Ordering::Relaxed);
    now_ms.saturating_sub(prev) > every_ms
        && cell.compare_exchange(prev, now_ms, Ordering::Relaxed, Ordering::Relaxed).is_ok()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn entries_expire_with_the_epoch_and_the_clock() {
        let m: Map<u8, u8> = Map::default();
        let now = Instant::now();
        m.put(1, 7, 3, now, 10_000);
        assert_eq!(m.get(&1, 3, 10_500), Some(7));
        assert_eq!(m.get(&1, 4, 10_500), None, "a newer epoch drops it");
        assert_eq!(m.get(&1, 3, 11_000), None, "1 s on the clock");
        assert_eq!(m.get(&1, 3, 9_999), None, "a clock that went back");
        m.put(2, 8, 3, now.checked_sub(TTL).unwrap_or(now), 10_000);
        assert_eq!(m.get(&2, 3, 10_001), None, "1 s on the monotonic clock");
    }

    #[test]
    fn one_write_per_interval() {
        let cell = AtomicI64::new(i64::MIN);
        assert!(claim_write(&cell, 5, 60_000), "never written");
        assert!(!claim_write(&cell, 60_005, 60_000));
        assert!(claim_write(&cell, 60_006, 60_000));
        assert_eq!(cell.load(Ordering::Relaxed), 60_006);
    }

    #[test]
    fn the_maps_stay_bounded() {
        let m: Map<usize, u8> = Map::default();
        let now = Instant::now();
        for k in 0..=MAX_ENTRIES {
            m.put(k, 0, 0, now, 0);
        }
        assert!(m.0.lock().map(|g| g.len()).unwrap_or(usize::MAX) <= MAX_ENTRIES);
    }
}
