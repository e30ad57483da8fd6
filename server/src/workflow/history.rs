//! Agreement over time: each batch's agreement recomputed as it stood after successive
//! double-annotated episodes, so a lead sees whether a batch is converging, drifting, or
//! recovering after a protocol revision. Computed from the stored annotations (their submit
//! times), so it needs no snapshots and is the same on every backend.

use crate::auth::CurrentUser;
use crate::authz::{self, ProjectAction};
use crate::db::BatchAnnotation;
use crate::domain::annotation::Record;
use crate::domain::batch_agreement::{self, Thresholds};
use crate::domain::batch_stats::{BatchStats, EpisodePart};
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
    let batches = super::summaries::of_project(state, project_id, &Thresholds::from(protocol.thresholds)).await?;
    Ok(super::summaries::history(&batches))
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
        // The parts of the episodes as they stood at the previous cut: at each cut only the
        // episodes that gained an annotation since are rebuilt (cuts only grow). Measuring the
        // parts is what `batch_agreement::batch` does over the same records, in the same
        // episode order (`domain/batch_stats.rs`), so the figures are those of a measurement
        // from scratch at every cut.
        let mut stats = BatchStats::default();
        let mut previous: Option<i64> = None;
        for i in spread(done.len(), MAX_POINTS) {
            let cut = done[i];
            for (episode, (frames, r)) in &episodes {
                if r.iter().any(|(at, _)| *at <= cut && previous.is_none_or(|p| *at > p)) {
                    let records: Vec<Record> = r.iter().filter(|(at, _)| *at <= cut).map(|(_, x)| x.clone()).collect();
                    stats.set(*episode, Some(EpisodePart::of(*frames, &records, t)));
                }
            }
            previous = Some(cut);
            let episodes_done = stats.double();
            let types = batch_agreement::measure(&stats, t)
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
    use super::*;
    use crate::db::Json;
    use crate::domain::annotation::{Event, Segment};

    /// The history measured from scratch at every cut: the implementation before the parts were
    /// kept between cuts, the oracle of the incremental one.
    fn from_scratch(rows: &[BatchAnnotation], t: &Thresholds) -> Vec<Vec<(i64, usize, Vec<PointValue>)>> {
        let mut by_episode: BTreeMap<i64, (i64, Vec<(i64, Record)>)> = BTreeMap::new();
        for r in rows {
            by_episode
                .entry(r.episode_id)
                .or_insert((r.frame_count, Vec::new()))
                .1
                .push((r.created_ms, r.record.0.clone()));
        }
        let mut done: Vec<i64> = by_episode
            .values()
            .filter(|(_, r)| r.len() >= 2)
            .map(|(_, r)| {
                let mut times: Vec<i64> = r.iter().map(|(t, _)| *t).collect();
                times.sort_unstable();
                times[1]
            })
            .collect();
        done.sort_unstable();
        done.dedup();
        let points = spread(done.len(), MAX_POINTS)
            .into_iter()
            .map(|i| {
                let cut = done[i];
                let items: Vec<(i64, Vec<Record>)> = by_episode
                    .values()
                    .map(|(f, r)| (*f, r.iter().filter(|(at, _)| *at <= cut).map(|(_, x)| x.clone()).collect()))
                    .filter(|(_, r): &(i64, Vec<Record>)| !r.is_empty())
                    .collect();
                let n = items.iter().filter(|(_, r)| r.len() >= 2).count();
                let types = batch_agreement::batch(&items, t)
                    .into_iter()
                    .map(|x| PointValue { kind: x.kind, value: x.value.or(x.raw_agreement), status: x.status })
                    .collect();
                (cut, n, types)
            })
            .collect();
        vec![points]
    }

    #[test]
    fn the_incremental_history_equals_one_measured_from_scratch() {
        let mut seed = 17u64;
        let mut below = |n: u64| {
            seed = seed.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(1_442_695_040_888_963_407);
            i64::try_from((seed >> 33) % n).unwrap_or(0)
        };
        for round in 0..6 {
            let mut rows = Vec::new();
            for episode in 0..(20 + 15 * round) {
                for slot in 0..below(4) {
                    let success = below(4) > 0;
                    let cut = 5 + below(20);
                    let record = Record {
                        success,
                        score: if success { 100 } else { 20 * below(3) },
                        failure_cause: (!success).then(|| ["grasp", "timeout"][below(2) as usize].to_owned()),
                        borderline: false,
                        confidence: 1.0,
                        difficulty: 0.0,
                        instruction: format!("pick cube {}", below(3)),
                        segments: vec![
                            Segment { phase: "reach".into(), start_frame: 0, end_frame: cut, arm: None },
                            Segment { phase: "grasp".into(), start_frame: cut, end_frame: 30, arm: None },
                        ],
                        events: vec![Event { kind: "first_contact".into(), frame: cut + below(5), arm: None }],
                        metadata: serde_json::Map::new(),
                    };
                    rows.push(BatchAnnotation {
                        batch_id: 1,
                        batch: "b".into(),
                        episode_id: episode,
                        frame_count: 30,
                        user_id: slot,
                        slot,
                        annotation_id: episode * 10 + slot,
                        record: Json(record),
                        protocol_version: Some(1),
                        // Few distinct times: episodes completed in the same millisecond.
                        created_ms: below(40),
                    });
                }
            }
            let t = Thresholds { boundary_frames: below(4), event_frames: below(4), ..Thresholds::default() };
            let got: Vec<Vec<(i64, usize, Vec<PointValue>)>> = compute(&rows, &t)
                .expect("history")
                .into_iter()
                .map(|h| h.points.into_iter().map(|p| (p.at_ms, p.episodes, p.types)).collect())
                .collect();
            let want = from_scratch(&rows, &t);
            assert!(want[0].len() > 5, "round {round}: enough points to compare");
            assert_eq!(format!("{got:?}"), format!("{want:?}"), "round {round}");
        }
    }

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
