//! Per-batch summaries: what the dashboard and the agreement report show of each batch,
//! computed from that batch's annotations alone and remembered under the fingerprint of the
//! rows they came from (`state/batch_summaries.rs`, `state/agreement_cache.rs`). A request
//! reads one aggregate query (every batch's fingerprint, grouped by the database) and reads
//! and measures only the batches that changed since, one at a time, so no request holds a
//! whole project's annotations.
//!
//! **Why the figures equal the full recomputation.** Every figure here is per batch in the
//! full recomputation too: the agreement report and the history group the project's rows by
//! batch and measure each group alone; the failure causes are counts, which add up exactly
//! across batches (per operator, summed in [`causes`]). A summary is computed by the same
//! functions ([`agreement::report`], [`history::compute`], [`failure_causes::distribution`])
//! on the batch's rows, in the same order (episode, slot) as the project read gives them.
//! `tests/summaries.rs` compares both on random projects after random submits.

use super::agreement::{self, BatchAgreement, ProjectAgreement};
use super::failure_causes::{self, CauseRow};
use super::history::{self, BatchHistory};
use crate::db::{BatchHold, Fingerprint};
use crate::domain::batch_agreement::{Thresholds, TypeAgreement};
use crate::error::{Error, Result};
use crate::state::AppState;
use futures_util::{StreamExt, TryStreamExt, stream};
use std::collections::{BTreeMap, HashMap};
use std::sync::Arc;

/// One batch's figures, from its annotations.
#[derive(Clone, Debug, PartialEq)]
pub struct BatchSummary {
    pub batch_id: i64,
    /// Batch name.
    pub batch: String,
    /// Episodes with at least one submitted annotation.
    pub episodes: usize,
    /// Agreement per annotation type.
    pub types: Arc<Vec<TypeAgreement>>,
    /// Agreement over time.
    pub history: BatchHistory,
    /// The batch's failure causes.
    pub causes: CauseRow,
    /// Its failure causes per operator (by name).
    pub by_operator: Vec<CauseRow>,
}

/// The summary of one batch's rows (slot order per episode); `None` when it has none.
pub fn summarize(
    rows: &[crate::db::BatchAnnotation],
    operators: &HashMap<i64, String>,
    t: &Thresholds,
) -> Result<Option<BatchSummary>> {
    let mut report = agreement::report(rows, *t, Vec::new())?;
    let Some(b) = report.batches.pop() else { return Ok(None) };
    let history = history::compute(rows, t)?.pop().unwrap_or(BatchHistory {
        batch_id: b.batch_id,
        batch: b.batch.clone(),
        points: Vec::new(),
    });
    let (mut batches, by_operator) = failure_causes::distribution(rows, operators);
    let causes = batches.pop().unwrap_or(CauseRow { group: b.batch.clone(), annotations: 0, by_cause: [0; 5] });
    Ok(Some(BatchSummary {
        batch_id: b.batch_id,
        batch: b.batch,
        episodes: b.episodes,
        types: Arc::new(b.types),
        history,
        causes,
        by_operator,
    }))
}

/// Batches read and measured at once on a miss: both cores of the small deployment busy,
/// and no more than two batches' rows in memory.
const PARALLEL: usize = 2;

/// Every annotated batch's summary, by name: remembered ones whose fingerprint still holds,
/// the others read and computed now, [`PARALLEL`] batches at a time (the measurement off the
/// async threads).
pub async fn of_project(state: &AppState, project_id: i64, t: &Thresholds) -> Result<Vec<Arc<BatchSummary>>> {
    let mut out = Vec::new();
    let mut missing = Vec::new();
    for (batch_id, fingerprint) in state.store.batch_fingerprints(project_id).await? {
        match state.summaries.get(batch_id, fingerprint, t) {
            Some(s) => out.push(s),
            None => missing.push(batch_id),
        }
    }
    let computed: Vec<Option<Arc<BatchSummary>>> =
        stream::iter(missing).map(|b| compute(state, b, *t)).buffer_unordered(PARALLEL).try_collect().await?;
    out.extend(computed.into_iter().flatten());
    out.sort_by(|a, b| (a.batch.as_str(), a.batch_id).cmp(&(b.batch.as_str(), b.batch_id)));
    Ok(out)
}

/// Reads one batch, computes its summary and remembers it under the fingerprint of the rows
/// read (`None`: the batch has no annotations any more).
async fn compute(state: &AppState, batch_id: i64, t: Thresholds) -> Result<Option<Arc<BatchSummary>>> {
    let rows = state.store.batch_annotations(batch_id).await?;
    let read = Fingerprint::of(&rows);
    let operators: HashMap<i64, String> = state.store.batch_operators(batch_id).await?.into_iter().collect();
    let summary = tokio::task::spawn_blocking(move || summarize(&rows, &operators, &t))
        .await
        .map_err(|e| Error::Internal(e.into()))??;
    Ok(summary.map(|s| {
        let s = Arc::new(s);
        state.summaries.put(batch_id, read, &t, s.clone());
        state.agreement.put(batch_id, read, &t, s.types.clone());
        s
    }))
}

/// The agreement report from the summaries and the project's holds.
pub fn report(summaries: &[Arc<BatchSummary>], thresholds: Thresholds, holds: &[BatchHold]) -> ProjectAgreement {
    let batches = summaries
        .iter()
        .map(|s| {
            let holds: Vec<BatchHold> = holds.iter().filter(|h| h.batch_id == s.batch_id).cloned().collect();
            BatchAgreement {
                batch_id: s.batch_id,
                batch: s.batch.clone(),
                episodes: s.episodes,
                types: s.types.as_ref().clone(),
                halted: holds.iter().any(|h| h.reopened_ms.is_none()),
                holds,
            }
        })
        .collect();
    ProjectAgreement { thresholds, batches }
}

/// Every batch's agreement over time.
pub fn history(summaries: &[Arc<BatchSummary>]) -> Vec<BatchHistory> {
    summaries.iter().map(|s| s.history.clone()).collect()
}

/// Failure causes per batch, then per operator (counts summed over the batches), by name.
pub fn causes(summaries: &[Arc<BatchSummary>]) -> (Vec<CauseRow>, Vec<CauseRow>) {
    let add = |map: &mut BTreeMap<String, CauseRow>, r: &CauseRow| {
        let e = map.entry(r.group.clone()).or_insert_with(|| CauseRow {
            group: r.group.clone(),
            annotations: 0,
            by_cause: [0; 5],
        });
        e.annotations += r.annotations;
        for (n, m) in e.by_cause.iter_mut().zip(r.by_cause) {
            *n += m;
        }
    };
    let (mut batches, mut people) = (BTreeMap::new(), BTreeMap::new());
    for s in summaries {
        add(&mut batches, &s.causes);
        for r in &s.by_operator {
            add(&mut people, r);
        }
    }
    (batches.into_values().collect(), people.into_values().collect())
}
