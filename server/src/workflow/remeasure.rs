//! The re-measure after an accepted submit, incremental: the batch's halt rule and its
//! reconciliation items from the agreement parts this process keeps per batch
//! ([`crate::state::BatchParts`]), rebuilt only for the episodes whose annotations changed since
//! they were built (the submit's own episode, those of concurrent submits, a send-back's, another
//! instance's). Per submit that is one aggregate query over the batch's annotation rows (no
//! record read), the changed episodes' records, and a measurement linear in the batch's
//! episodes with a few operations each — instead of reading and decoding the whole batch and
//! measuring it twice. The figures are those of a full measurement (`domain/batch_stats.rs`).
//!
//! A protocol save still re-measures in full ([`super::submit::remeasure`]): new thresholds
//! change every part, new tolerances every episode's reasons.

use super::{holds, reconcile};
use crate::db::BatchAnnotation;
use crate::domain::batch_agreement::{self, Thresholds};
use crate::domain::protocol_spec::Protocol;
use crate::domain::status::{AgreementKind, AgreementStatus};
use crate::error::Result;
use crate::state::{AppState, PartsEntry};
use std::sync::Arc;

/// Above this many changed episodes the batch is read in one query rather than per episode.
const PER_EPISODE_READS: usize = 16;

/// Re-measures the batch after an accepted submit (halt rule, reconciliation items), from
/// parts kept in process and rebuilt where the annotations changed.
pub async fn after_submit(
    state: &AppState,
    project_id: i64,
    batch_id: i64,
    version: i64,
    protocol: &Protocol,
) -> Result<()> {
    let t = Thresholds::from(protocol.thresholds);
    let past = state.store.batch_holds(batch_id).await?;
    let held = past.iter().any(|h| h.reopened_ms.is_none());
    let from = holds::counting_from(&past);
    let entry = state.batch_parts.entry(batch_id);
    let mut entry = entry.lock().await;
    entry.keep_only_under(&t, from);
    let done = measure(state, &mut entry, project_id, batch_id, version, protocol, held).await;
    if done.is_err() {
        // Parts rebuilt for episodes whose reconciliation items were not looked at: start over
        // next time rather than take them for done.
        *entry = PartsEntry::default();
    }
    drop(entry);
    state.batch_parts.trim(batch_id);
    done
}

async fn measure(
    state: &AppState,
    entry: &mut PartsEntry,
    project_id: i64,
    batch_id: i64,
    version: i64,
    protocol: &Protocol,
    held: bool,
) -> Result<()> {
    let t = Thresholds::from(protocol.thresholds);
    let from = entry.from;
    // Read under the entry's lock, so that the parts and their fingerprints move forward only.
    let prints = state.store.episode_fingerprints(batch_id).await?;
    let stale = entry.stale(&prints);
    let whole = entry.is_empty() || stale.len() > PER_EPISODE_READS;
    let mut rows: Vec<BatchAnnotation> = Vec::new();
    if whole {
        rows = state.store.batch_annotations(batch_id).await?;
    } else {
        for e in &stale {
            rows.extend(state.store.batch_episode_annotations(batch_id, *e).await?);
        }
    }
    for e in &stale {
        let of: Vec<&BatchAnnotation> = rows.iter().filter(|r| r.episode_id == *e).collect();
        let frames = of.first().map_or(0, |r| r.frame_count);
        entry.rebuild(*e, frames, &of, &t);
    }
    let name = rows.first().map(|r| r.batch.clone()).unwrap_or_default();

    // The halt rule, on the annotations in its window (none while the batch is halted).
    let counted = entry.counted();
    let counted_types = (!held && counted.parts().next().is_some()).then(|| batch_agreement::measure(counted, &t));
    let all_types = if from == 0 { counted_types.clone() } else { None };
    let all_types = all_types.unwrap_or_else(|| batch_agreement::measure(&entry.all, &t));
    if from == 0 && counted_types.is_some() {
        // As the full re-measure does: remembered for the export plan and the reports.
        state.agreement.put(batch_id, entry.fingerprint(), &t, Arc::new(all_types.clone()));
    }
    if let Some(types) = &counted_types {
        holds::decide(state, batch_id, &name, version, protocol, types, counted.double()).await?;
    }

    // The reconciliation queue: the changed episodes, or every episode when the batch-level
    // flag turned on (or this process has not looked at the batch as a whole yet).
    let batch_reconcile =
        all_types.iter().any(|a| a.kind == AgreementKind::Success && a.status == AgreementStatus::Reconcile);
    let everything = entry.synced_reconcile.is_none() || (batch_reconcile && entry.synced_reconcile == Some(false));
    if everything && !whole {
        rows = state.store.batch_annotations(batch_id).await?;
    }
    let grouped = super::group(&rows, |r| everything || stale.binary_search(&r.episode_id).is_ok());
    if let Some(episodes) = grouped.into_values().next() {
        let episodes = episodes.iter().map(|(e, (frames, recs))| (*e, *frames, recs.as_slice()));
        reconcile::open_items(state, project_id, batch_id, episodes, batch_reconcile, protocol).await?;
    }
    entry.synced_reconcile = Some(batch_reconcile);
    Ok(())
}
