//! Each batch's agreement parts ([`crate::domain::batch_stats`]) as last built in this process,
//! with the fingerprint of every episode's annotations they were built from: what lets the
//! re-measure after a submit (`workflow/remeasure.rs`) rebuild only the episodes whose
//! annotations changed, whichever instance changed them.
//!
//! **Why it is never stale.** Before each use the entry is compared, episode by episode, with
//! the fingerprints the database gives at that time ([`crate::db::Store::episode_fingerprints`]);
//! an episode whose fingerprint differs, appeared or went is rebuilt from its rows as read then,
//! and its fingerprint is recorded from those very rows. Annotations are only inserted and
//! deleted, each insert with a new id or a later time (`state/agreement_cache.rs`), so equal
//! fingerprints mean equal rows. Parts built under other thresholds, statistics code or halt-rule
//! window are dropped whole. Re-measures of one batch hold the entry's lock, one at a time.

use crate::db::{BatchAnnotation, Fingerprint};
use crate::domain::annotation::Record;
use crate::domain::batch_agreement::{AGREEMENT_VERSION, Thresholds};
use crate::domain::batch_stats::{BatchStats, EpisodePart};
use std::collections::{BTreeMap, HashMap};
use std::sync::{Arc, Mutex, PoisonError};

/// Episodes whose parts are kept, over all batches; past it the other batches are forgotten
/// (their next re-measure builds them again, as a full measurement would). A part is a few
/// hundred bytes for two annotators (an estimate from its fields, not a measurement).
const MAX_EPISODES: usize = 100_000;

/// One batch's parts.
#[derive(Default)]
pub struct PartsEntry {
    /// The thresholds and statistics version the parts were built under.
    conditions: String,
    /// The halt rule's window: annotations made under this protocol version or later.
    pub from: i64,
    /// The fingerprint of each episode's rows the parts were built from.
    prints: BTreeMap<i64, Fingerprint>,
    /// Every annotation (the reconciliation queue, the agreement reports).
    pub all: BatchStats,
    /// Those in the halt rule's window (kept only when `from > 0`; else `all` is it).
    pub counted: BatchStats,
    /// The batch-level reconcile flag when this process last synced the queue over every
    /// episode of the batch; `None` before that. Unchanged episodes need no new look while it
    /// holds (an episode's item depends on its own records and on this flag).
    pub synced_reconcile: Option<bool>,
}

fn conditions(t: &Thresholds) -> String {
    format!("{AGREEMENT_VERSION}:{}", serde_json::to_string(t).unwrap_or_default())
}

impl PartsEntry {
    /// Drops every part unless they were built under `t` and the window `from`.
    pub fn keep_only_under(&mut self, t: &Thresholds, from: i64) {
        let c = conditions(t);
        if self.conditions != c || self.from != from {
            *self = PartsEntry { conditions: c, from, ..PartsEntry::default() };
        }
    }

    /// The episodes whose parts do not match the database's fingerprints `db` (every episode
    /// with annotations in the batch, as read now).
    pub fn stale(&self, db: &[(i64, Fingerprint)]) -> Vec<i64> {
        let now: BTreeMap<i64, Fingerprint> = db.iter().copied().collect();
        let mut out: Vec<i64> = now.iter().filter(|(e, f)| self.prints.get(e) != Some(f)).map(|(e, _)| *e).collect();
        out.extend(self.prints.keys().filter(|e| !now.contains_key(e)));
        out.sort_unstable();
        out
    }

    /// Whether no part has been built yet.
    pub fn is_empty(&self) -> bool {
        self.prints.is_empty()
    }

    /// Episodes with parts.
    pub fn len(&self) -> usize {
        self.prints.len()
    }

    /// Rebuilds the parts of `episode` from its rows as read now (slot order; none: it has no
    /// annotation any more).
    pub fn rebuild(&mut self, episode: i64, frames: i64, rows: &[&BatchAnnotation], t: &Thresholds) {
        if rows.is_empty() {
            self.prints.remove(&episode);
            self.all.set(episode, None);
            self.counted.set(episode, None);
            return;
        }
        let owned: Vec<BatchAnnotation> = rows.iter().map(|r| (*r).clone()).collect();
        self.prints.insert(episode, Fingerprint::of(&owned));
        let records: Vec<Record> = rows.iter().map(|r| r.record.0.clone()).collect();
        self.all.set(episode, Some(EpisodePart::of(frames, &records, t)));
        if self.from > 0 {
            let counted: Vec<Record> = rows
                .iter()
                .filter(|r| r.protocol_version.unwrap_or(0) >= self.from)
                .map(|r| r.record.0.clone())
                .collect();
            let part = (!counted.is_empty()).then(|| EpisodePart::of(frames, &counted, t));
            self.counted.set(episode, part);
        }
    }

    /// The parts the halt rule measures.
    pub fn counted(&self) -> &BatchStats {
        if self.from > 0 { &self.counted } else { &self.all }
    }

    /// The fingerprint of every row the parts were built from: the batch's, as
    /// [`Fingerprint::of`] gives it for the same rows.
    pub fn fingerprint(&self) -> Fingerprint {
        self.prints.values().fold(Fingerprint::default(), |f, p| Fingerprint {
            count: f.count + p.count,
            id_sum: f.id_sum.wrapping_add(p.id_sum),
            id_max: f.id_max.max(p.id_max),
            created_sum: f.created_sum.wrapping_add(p.created_sum),
        })
    }
}

/// The entries (one per process, in [`crate::state::Shared`]).
#[derive(Default)]
pub struct BatchParts {
    entries: Mutex<HashMap<i64, Arc<tokio::sync::Mutex<PartsEntry>>>>,
}

impl BatchParts {
    /// The batch's entry (empty when new).
    pub fn entry(&self, batch_id: i64) -> Arc<tokio::sync::Mutex<PartsEntry>> {
        let mut map = self.entries.lock().unwrap_or_else(PoisonError::into_inner);
        map.entry(batch_id).or_default().clone()
    }

    /// Forgets the other batches when the kept episodes exceed the bound (entries in use by
    /// a re-measure are skipped: they are counted again at their next use).
    pub fn trim(&self, batch_id: i64) {
        let mut map = self.entries.lock().unwrap_or_else(PoisonError::into_inner);
        let total: usize = map.values().filter_map(|e| e.try_lock().ok().map(|e| e.len())).sum();
        if total > MAX_EPISODES {
            map.retain(|b, _| *b == batch_id);
        }
    }
}
