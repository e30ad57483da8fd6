//! Agreement over time: each batch's agreement recomputed as it stood after successive
//! double-annotated episodes, so a lead sees whether a batch is converging, drifting, or
//! recovering after a protocol revision. Computed from the stored annotations (their submit
//! times), so it needs no snapshots and is the same on every backend.

use crate::auth::CurrentUser;
use crate::authz::{self, ProjectAction};
use crate::db::BatchAnnotation;
use crate::domain::annotation::Record;
use crate::domain::batch_agreement::{self, Thresholds};
use crate::domain::status::{AgreementKind, AgreementStatus};
use crate::error::Error;
use crate::state::AppState;
use serde::Serialize;
use std::collections::BTreeMap;
use utoipa::ToSchema;

/// Agreement over time of a project, for a caller who may see agreement (reviewers, leads).
pub async fn project_history(
    state: &AppState,
    user: &CurrentUser,
    project_id: i64,
) -> Result<Vec<BatchHistory>, Error> {
    let project = authz::project(state, user, project_id, ProjectAction::ViewAgreement).await?;
    let protocol = state.store.current_protocol(project_id, project.task_type, state.clock.now_ms()).await?.protocol;
    let rows = state.store.project_annotations(project_id).await?;
    compute(&rows, &Thresholds::from(protocol.thresholds))
}

/// Points per batch at most: the cut-offs are spread evenly over its completed episodes.
pub const MAX_POINTS: usize = 24;

/// One annotation type's value at a point.
#[derive(Clone, Debug, PartialEq, Serialize, ToSchema)]
pub struct PointValue {
    /// Annotation type (as in the agreement report).
    #[serde(rename = "type")]
    pub kind: AgreementKind,
    /// The statistic's value (null when undefined).
    pub value: Option<f64>,
    /// Its status then.
    pub status: AgreementStatus,
}

/// The batch's agreement as it stood at `at_ms`.
#[derive(Clone, Debug, PartialEq, Serialize, ToSchema)]
pub struct Point {
    /// The submit that completed the `episodes`-th double-annotated episode, unix ms.
    pub at_ms: i64,
    /// Episodes with two or more annotations by then.
    pub episodes: usize,
    /// Per type.
    pub types: Vec<PointValue>,
}

/// One batch's history, oldest point first.
#[derive(Clone, Debug, PartialEq, Serialize, ToSchema)]
pub struct BatchHistory {
    pub batch_id: i64,
    /// Batch name.
    pub batch: String,
    pub points: Vec<Point>,
}

/// Evenly spread indices into `n` items, at most `k`, always the last.
fn spread(n: usize, k: usize) -> Vec<usize> {
    if n <= k {
        return (0..n).collect();
    }
    let mut v: Vec<usize> = (0..k).map(|i| (i * (n - 1) + (k - 1) / 2) / (k - 1)).collect();
    v.dedup();
    v
}

/// The history of every batch of the rows (one project's annotations in slot order).
pub fn compute(rows: &[BatchAnnotation], t: &Thresholds) -> Result<Vec<BatchHistory>, Error> {
    type Timed = BTreeMap<i64, (i64, Vec<(i64, Record)>)>;
    let mut batches: BTreeMap<(String, i64), Timed> = BTreeMap::new();
    for r in rows {
        batches
            .entry((r.batch.clone(), r.batch_id))
            .or_default()
            .entry(r.episode_id)
            .or_insert((r.frame_count, Vec::new()))
            .1
            .push((r.created_ms, r.record.0.clone()));
    }
    let mut out = Vec::new();
    for ((batch, batch_id), episodes) in batches {
        // When each episode got its second annotation.
        let mut done: Vec<i64> = episodes
            .values()
            .filter(|(_, r)| r.len() >= 2)
            .map(|(_, r)| {
                let mut times: Vec<i64> = r.iter().map(|(t, _)| *t).collect();
                times.sort_unstable();
                times[1]
            })
            .collect();
        done.sort_unstable();
        // Episodes completed in the same millisecond make one point.
        done.dedup();
        let mut points = Vec::new();
        for i in spread(done.len(), MAX_POINTS) {
            let cut = done[i];
            let items: Vec<(i64, Vec<Record>)> = episodes
                .values()
                .map(|(frames, r)| (*frames, r.iter().filter(|(t, _)| *t <= cut).map(|(_, x)| x.clone()).collect()))
                .filter(|(_, r): &(i64, Vec<Record>)| !r.is_empty())
                .collect();
            let episodes_done = items.iter().filter(|(_, r)| r.len() >= 2).count();
            let types = batch_agreement::batch(&items, t)
                .into_iter()
                .map(|x| PointValue { kind: x.kind, value: x.value.or(x.raw_agreement), status: x.status })
                .collect();
            points.push(Point { at_ms: cut, episodes: episodes_done, types });
        }
        out.push(BatchHistory { batch_id, batch, points });
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::spread;

    #[test]
    fn spread_keeps_first_and_last() {
        assert_eq!(spread(3, 24), vec![0, 1, 2]);
        let s = spread(100, 24);
        assert_eq!(s.len(), 24);
        assert_eq!((s[0], s[23]), (0, 99));
        assert!(s.windows(2).all(|w| w[0] < w[1]));
        assert!(spread(0, 24).is_empty());
    }
}
