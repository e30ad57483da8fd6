//! Fitting the phase model of a project (`cairn detect --fit`) and evaluating the detectors
//! against human final labels (`cairn detect --evaluate`). The human labels are the final
//! labels an export would write, reconciled or tier-2 consensus (never tier 1's accepted
//! pre-labels, which are the detectors' own output).

use super::detect::{Setup, run, setup};
use super::export::{ExportOptions, Plan, readiness};
use super::export_labels;
use crate::domain::Project;
use crate::domain::annotation::{Event, Record, Segment};
use crate::domain::detect::evaluate::{Detected, Score, compare};
use crate::domain::detect::features::Frame;
use crate::domain::detect::hmm::PhaseModel;
use crate::domain::detect::{SOURCE_CONTACT, SOURCE_PHASES};
use crate::error::{Error, Result};
use crate::export::episode::Tier;
use crate::state::AppState;
use std::collections::BTreeMap;

/// A project's episodes, by batch order (optionally of one batch, by name).
pub async fn episode_ids(state: &AppState, project: &Project, batch: Option<&str>) -> Result<Vec<i64>> {
    let mut ids = Vec::new();
    for b in state.store.batches(project.id).await? {
        if batch.is_none_or(|name| name == b.name) {
            ids.extend(state.store.batch_episode_ids(b.id).await?);
        }
    }
    Ok(ids)
}

/// The human final labels of a project's episodes (reconciled or tier-2 consensus); with
/// `only`, of those episodes alone (batches without any of them are not read: the dashboard's
/// evaluation asks only where a detector labelled).
pub async fn human_labels(
    state: &AppState,
    project: &Project,
    only: Option<&std::collections::BTreeSet<i64>>,
) -> Result<BTreeMap<i64, Record>> {
    let current = state.store.current_protocol(project.id, project.task_type, state.clock.now_ms()).await?;
    let batches = readiness(state, project, &current.protocol, None).await?;
    let options = ExportOptions {
        format: "jsonl".into(),
        batches: Vec::new(),
        include_unready: true,
        min_weight: 0.0,
        images: "video".into(),
    };
    let plan = Plan {
        project: project.clone(),
        protocol_version: current.version,
        protocol: current.protocol,
        options,
        batches,
    };
    let mut out = BTreeMap::new();
    for b in &plan.batches {
        let ids = state.store.batch_episode_ids(b.id).await?;
        if only.is_some_and(|only| !ids.iter().any(|id| only.contains(id))) {
            continue;
        }
        let read = export_labels::read(state, b.id).await?;
        for (id, outcome) in export_labels::decide(&plan, read, &ids) {
            if let Ok((label, _)) = outcome
                && label.tier != Tier::Tier1
            {
                out.insert(id, label.record);
            }
        }
    }
    Ok(out)
}

/// One lane of one episode: its frames' features and, if a human labelled it, its states.
type LaneFrames = (Vec<Frame>, Option<Vec<usize>>);

/// What the detectors' stored rows say about one episode: events, segments, success.
type Found = (Vec<Event>, Vec<Segment>, Option<bool>);

/// How a lane's model was fitted.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Fitted {
    /// '' for one lane, `left`, `right`.
    pub lane: String,
    /// `labels` or `episodes`.
    pub from: String,
    pub episodes: usize,
}

/// Per frame, the index of the phase a lane's segments put it in (frames before the first
/// segment take its phase, gaps the one before): none when a segment's phase is unknown or
/// the lane has no segments.
fn states(segments: &[Segment], lane: Option<&str>, phases: &[String], frames: usize) -> Option<Vec<usize>> {
    let mut mine: Vec<&Segment> = segments.iter().filter(|s| s.arm.as_deref() == lane).collect();
    mine.sort_by_key(|s| s.start_frame);
    let first = mine.first()?;
    let mut out = vec![phases.iter().position(|p| *p == first.phase)?; frames];
    for s in &mine {
        let k = phases.iter().position(|p| *p == s.phase)?;
        let (a, b) = (usize::try_from(s.start_frame).ok()?, usize::try_from(s.end_frame).ok()?);
        for x in out.iter_mut().take(b.min(frames)).skip(a) {
            *x = k;
        }
        for x in out.iter_mut().skip(b.min(frames)) {
            *x = k;
        }
    }
    Some(out)
}

/// Fits the project's phase model per lane, from the defaults: from the human segments
/// where there are any, else from the project's episodes without labels; stores it.
pub async fn fit(state: &AppState, project: &Project, mut progress: impl FnMut()) -> Result<Vec<Fitted>> {
    let mut base: Setup = setup(state, project).await?;
    let phases = base.models.first().map(|m| m.phases.clone()).unwrap_or_default();
    base.models = base.lanes.iter().map(|_| PhaseModel::defaults(&phases)).collect();
    let labels = human_labels(state, project, None).await?;
    let mut per_lane: Vec<Vec<LaneFrames>> = vec![Vec::new(); base.lanes.len()];
    for id in episode_ids(state, project, None).await? {
        let detail = state.episode(id).await?;
        let media = state.episodes.media(&detail).await.map_err(|e| Error::internal_msg("episode media", e))?;
        let s = base.clone();
        let d = tokio::task::spawn_blocking(move || run(&media, &s))
            .await
            .map_err(|e| Error::Internal(e.into()))?
            .map_err(|e| Error::Conflict(format!("episode {id}: reading the media: {e}")))?;
        for (i, lane) in base.lanes.iter().enumerate() {
            let Some((_, frames)) = d.features.iter().find(|f| f.0.as_deref() == *lane) else { continue };
            let st = labels.get(&id).and_then(|r| states(&r.segments, *lane, &phases, frames.len()));
            per_lane[i].push((frames.clone(), st));
        }
        progress();
    }
    let mut out = Vec::new();
    for (i, lane) in base.lanes.iter().enumerate() {
        let labelled: Vec<(Vec<Frame>, Vec<usize>)> =
            per_lane[i].iter().filter_map(|(f, s)| s.clone().map(|s| (f.clone(), s))).collect();
        let model = if labelled.is_empty() {
            let all: Vec<Vec<Frame>> = per_lane[i].iter().map(|(f, _)| f.clone()).collect();
            base.models[i].fit_unlabelled(&all, 10)
        } else {
            PhaseModel::estimate(&base.models[i], &labelled, "labels")
        };
        let json = serde_json::to_string(&model).map_err(|e| Error::Internal(e.into()))?;
        state.store.put_phase_model(project.id, lane.unwrap_or(""), &json, state.clock.now_ms()).await?;
        out.push(Fitted {
            lane: lane.unwrap_or("").to_owned(),
            from: model.fitted_from.clone(),
            episodes: model.episodes,
        });
    }
    Ok(out)
}

/// The detectors' stored pre-labels against the human final labels of the same episodes.
pub async fn evaluate(state: &AppState, project: &Project) -> Result<Score> {
    let protocol = state.store.current_protocol(project.id, project.task_type, state.clock.now_ms()).await?.protocol;
    let detections = state.store.project_detections(project.id).await?;
    let detected: std::collections::BTreeSet<i64> = detections.iter().map(|d| d.0).collect();
    let labels =
        if detected.is_empty() { BTreeMap::new() } else { human_labels(state, project, Some(&detected)).await? };
    let mut found: BTreeMap<i64, Found> = BTreeMap::new();
    for (id, source, extra, success, judges) in detections {
        let x: serde_json::Value = serde_json::from_str(&extra).unwrap_or_default();
        let entry = found.entry(id).or_default();
        match source.as_str() {
            SOURCE_CONTACT => entry.0 = serde_json::from_value(x["events"].clone()).unwrap_or_default(),
            SOURCE_PHASES => entry.1 = serde_json::from_value(x["segments"].clone()).unwrap_or_default(),
            // Every row carries the success detector's call; only a row that judges success
            // made one (an unjudged "failure" is "could not tell", neither right nor wrong),
            // as the gate, tier 1 and the correction rates read it.
            _ if judges => entry.2 = Some(success),
            _ => {}
        }
    }
    let t = &protocol.thresholds;
    let mut score = Score::default();
    for (id, human) in &labels {
        let Some((events, segments, success)) = found.get(id) else { continue };
        let d = Detected { events, segments, success: *success };
        score.add(compare(&human.events, &human.segments, human.success, &d, t.event_frames, t.boundary_frames));
    }
    Ok(score)
}
