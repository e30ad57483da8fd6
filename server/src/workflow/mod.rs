//! The annotation workflow between the handlers and the store: tier-1 routing of confident
//! pre-labels ([`tier1`]), halting batches whose agreement is too low and re-opening them under
//! a protocol revision ([`holds`]), and agreement over time ([`history`]). The rules are pure
//! functions in [`crate::domain`]; this layer loads, decides and writes.

pub mod export;
pub mod export_jobs;
pub mod history;
pub mod holds;
pub mod tier1;

use crate::db::BatchAnnotation;
use crate::domain::annotation::Record;
use crate::http::error::AppError;
use std::collections::BTreeMap;

/// One batch's annotations: episode → (reference frames, records in slot order).
pub type Episodes = BTreeMap<i64, (i64, Vec<Record>)>;

/// Annotations grouped by (batch name, batch id), keeping those `keep` accepts.
pub fn by_batch(
    rows: Vec<BatchAnnotation>,
    keep: impl Fn(&BatchAnnotation) -> bool,
) -> Result<BTreeMap<(String, i64), Episodes>, AppError> {
    let mut out: BTreeMap<(String, i64), Episodes> = BTreeMap::new();
    for r in rows.into_iter().filter(|r| keep(r)) {
        let record: Record =
            serde_json::from_str(&r.record).map_err(|e| AppError::Internal(anyhow::anyhow!("stored record: {e}")))?;
        out.entry((r.batch, r.batch_id))
            .or_default()
            .entry(r.episode_id)
            .or_insert((r.frame_count, Vec::new()))
            .1
            .push(record);
    }
    Ok(out)
}
