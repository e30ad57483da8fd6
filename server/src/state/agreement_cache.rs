//! Batch agreement, remembered: each batch's agreement per annotation type as last measured in
//! this process, with the fingerprint of the annotations it was measured on, so that an export
//! plan or the dashboard measures again only the batches whose annotations changed.
//!
//! **Why it is never stale.** An entry is used only when the batch's fingerprint, read from
//! the database at the time of use ([`crate::db::Store::batch_fingerprints`]), equals the one
//! computed from the very rows the entry was measured on ([`Fingerprint::of`]), and when it was
//! measured under the same thresholds and the same statistics code
//! ([`crate::domain::batch_agreement::AGREEMENT_VERSION`]). Annotations are only inserted and
//! deleted, never changed in place (a send-back deletes, a submit inserts), and every insert
//! takes a new id and a later time, so any change to a batch's annotations changes its
//! fingerprint, on whichever instance made it. A miss costs one measurement, as without the
//! cache; nothing is invalidated by hand.
//!
//! Who fills it: the re-measure after every accepted submit (which computes the statistics
//! anyway), and every plan or report that measured a batch on a miss.

pub use crate::db::Fingerprint;
use crate::domain::batch_agreement::{AGREEMENT_VERSION, Thresholds, TypeAgreement};
use std::collections::HashMap;
use std::sync::{Arc, Mutex, PoisonError};

/// Batches remembered; past it the map is emptied (a project of that many batches measures
/// again, as without the cache).
const MAX_ENTRIES: usize = 8_192;

/// The measurement conditions an entry is valid under: the thresholds and the code's version.
fn conditions(t: &Thresholds) -> String {
    format!("{AGREEMENT_VERSION}:{}", serde_json::to_string(t).unwrap_or_default())
}

struct Entry {
    fingerprint: Fingerprint,
    conditions: String,
    types: Arc<Vec<TypeAgreement>>,
}

/// The cache (one per process, in [`crate::state::Shared`]).
#[derive(Default)]
pub struct AgreementCache {
    entries: Mutex<HashMap<i64, Entry>>,
}

impl AgreementCache {
    /// The batch's agreement measured on annotations of this fingerprint under `t`, if known.
    pub fn get(&self, batch_id: i64, fingerprint: Fingerprint, t: &Thresholds) -> Option<Arc<Vec<TypeAgreement>>> {
        let map = self.entries.lock().unwrap_or_else(PoisonError::into_inner);
        let e = map.get(&batch_id)?;
        (e.fingerprint == fingerprint && e.conditions == conditions(t)).then(|| e.types.clone())
    }

    /// Remembers a measurement of `batch_id` on annotations of `fingerprint` under `t`.
    pub fn put(&self, batch_id: i64, fingerprint: Fingerprint, t: &Thresholds, types: Arc<Vec<TypeAgreement>>) {
        let mut map = self.entries.lock().unwrap_or_else(PoisonError::into_inner);
        if map.len() >= MAX_ENTRIES && !map.contains_key(&batch_id) {
            map.clear();
        }
        map.insert(batch_id, Entry { fingerprint, conditions: conditions(t), types });
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::db::{BatchAnnotation, Json};
    use crate::domain::annotation::Record;

    fn row(id: i64, created_ms: i64) -> BatchAnnotation {
        BatchAnnotation {
            batch_id: 1,
            batch: "b".into(),
            episode_id: 1,
            frame_count: 10,
            user_id: 1,
            slot: 0,
            annotation_id: id,
            record: Json(Record {
                success: true,
                score: 100,
                failure_cause: None,
                borderline: false,
                confidence: 1.0,
                difficulty: 0.0,
                instruction: String::new(),
                segments: Vec::new(),
                events: Vec::new(),
                metadata: serde_json::Map::new(),
            }),
            protocol_version: None,
            created_ms,
        }
    }

    #[test]
    fn a_deleted_and_resubmitted_annotation_changes_the_fingerprint() {
        let before = Fingerprint::of(&[row(1, 100), row(2, 200)]);
        // A send-back deletes id 2; the new submit may even reuse the id, but never the time.
        let after = Fingerprint::of(&[row(1, 100), row(2, 300)]);
        assert_ne!(before, after);
        assert_ne!(before, Fingerprint::of(&[row(1, 100)]));
        assert_eq!(before, Fingerprint::of(&[row(2, 200), row(1, 100)]), "the order of rows does not matter");
    }

    #[test]
    fn entries_are_used_only_under_the_same_fingerprint_and_thresholds() {
        let cache = AgreementCache::default();
        let t = Thresholds::default();
        let fp = Fingerprint { count: 2, id_sum: 3, id_max: 2, created_sum: 300 };
        cache.put(7, fp, &t, Arc::new(Vec::new()));
        assert!(cache.get(7, fp, &t).is_some());
        assert!(cache.get(8, fp, &t).is_none());
        assert!(cache.get(7, Fingerprint { count: 3, ..fp }, &t).is_none());
        assert!(cache.get(7, fp, &Thresholds { ship: 0.9, ..t }).is_none());
    }
}
