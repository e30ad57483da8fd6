//! Each batch's dashboard summary as last computed in this process (agreement per type, its
//! course over time, failure causes per batch and operator), with the fingerprint of the
//! annotations it was computed from, so that the dashboard reads one aggregate query per
//! request and recomputes only the batches whose annotations changed
//! (`workflow/summaries.rs`).
//!
//! **Why it is never stale.** The same argument as [`super::AgreementCache`]: an entry is used
//! only when the batch's fingerprint read from the database at the time of use equals the
//! fingerprint of the very rows the summary was computed from, under the same thresholds and
//! statistics version. Everything in a summary is a function of the batch's annotation rows
//! (and of its episodes' operators, which are fixed at ingest), so equal fingerprints mean an
//! equal summary. Nothing is invalidated by hand; a miss costs one read of the batch.

use crate::db::Fingerprint;
use crate::domain::batch_agreement::{AGREEMENT_VERSION, Thresholds};
use crate::workflow::summaries::BatchSummary;
use std::collections::HashMap;
use std::sync::{Arc, Mutex, PoisonError};

/// Batches remembered; past it the map is emptied (they are computed again, as without it).
const MAX_ENTRIES: usize = 8_192;

fn conditions(t: &Thresholds) -> String {
    format!("{AGREEMENT_VERSION}:{}", serde_json::to_string(t).unwrap_or_default())
}

struct Entry {
    fingerprint: Fingerprint,
    conditions: String,
    summary: Arc<BatchSummary>,
}

/// The cache (one per process, in [`crate::state::Shared`]).
#[derive(Default)]
pub struct SummaryCache {
    entries: Mutex<HashMap<i64, Entry>>,
}

impl SummaryCache {
    /// The batch's summary computed from annotations of this fingerprint under `t`, if known.
    pub fn get(&self, batch_id: i64, fingerprint: Fingerprint, t: &Thresholds) -> Option<Arc<BatchSummary>> {
        let map = self.entries.lock().unwrap_or_else(PoisonError::into_inner);
        let e = map.get(&batch_id)?;
        (e.fingerprint == fingerprint && e.conditions == conditions(t)).then(|| e.summary.clone())
    }

    /// Remembers the summary of `batch_id` computed from annotations of `fingerprint` under `t`.
    pub fn put(&self, batch_id: i64, fingerprint: Fingerprint, t: &Thresholds, summary: Arc<BatchSummary>) {
        let mut map = self.entries.lock().unwrap_or_else(PoisonError::into_inner);
        if map.len() >= MAX_ENTRIES && !map.contains_key(&batch_id) {
            map.clear();
        }
        map.insert(batch_id, Entry { fingerprint, conditions: conditions(t), summary });
    }
}
