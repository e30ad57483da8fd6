//! Running the built-in detectors (`domain::detect`) on an episode and storing what they
//! found as pre-labels (`cairn.contact`, `cairn.phases`, `cairn.success`), so that tier 1, the
//! pre-label gate and reconciliation use them like imported ones: in the background of every
//! `cairn serve` (a worker that claims episodes without a result at the current detector
//! version, like the episode checks) and on demand (`cairn detect`).

use crate::db::DetectedLabel;
use crate::domain::detect::episode::{self, Detection};
use crate::domain::detect::hmm::PhaseModel;
use crate::domain::detect::{DETECT_VERSION, DetectorParams, SOURCE_CONTACT, SOURCE_PHASES, SOURCE_SUCCESS};
use crate::domain::protocol_spec::Protocol;
use crate::domain::{EpisodeDetail, Project};
use crate::error::{Error, Result};
use crate::media::EpisodeMedia;
use crate::state::AppState;
use serde_json::json;
use std::sync::Arc;
use std::time::Duration;

/// Episodes one claim takes.
const BATCH: i64 = 8;
/// A claim older than this is taken over (its worker died).
const STALE_MS: i64 = 10 * 60_000;
/// How often an idle worker looks for new episodes.
const IDLE: Duration = Duration::from_secs(2);

/// The lanes of a protocol: one unnamed lane, or `left` and `right`.
pub fn lanes(protocol: &Protocol) -> Vec<Option<&'static str>> {
    if protocol.bimanual { vec![Some("left"), Some("right")] } else { vec![None] }
}

/// The detectors' parameters under a protocol (its own, else its task type's defaults).
pub fn params(protocol: &Protocol, project: &Project) -> DetectorParams {
    protocol.detectors.clone().unwrap_or_else(|| DetectorParams::for_task(project.task_type))
}

/// What the detectors need besides the media: parameters, lanes, a phase model per lane.
#[derive(Clone, Debug)]
pub struct Setup {
    pub params: DetectorParams,
    pub lanes: Vec<Option<&'static str>>,
    /// Per lane (same order), its phase model.
    pub models: Vec<PhaseModel>,
}

/// The project's setup: its stored phase models, or the defaults of its phase vocabulary.
pub async fn setup(state: &AppState, project: &Project) -> Result<Setup> {
    let protocol = state.store.current_protocol(project.id, project.task_type, state.clock.now_ms()).await?.protocol;
    let lanes = lanes(&protocol);
    let mut models = Vec::new();
    for lane in &lanes {
        let stored = state.store.phase_model(project.id, lane.unwrap_or("")).await?;
        let model = stored
            .and_then(|s| serde_json::from_str::<PhaseModel>(&s).ok())
            .filter(|m| m.phases == protocol.phases)
            .unwrap_or_else(|| PhaseModel::defaults(&protocol.phases));
        models.push(model);
    }
    Ok(Setup { params: params(&protocol, project), lanes, models })
}

/// Every detector on one episode's media (blocking: reads stream files).
pub fn run(media: &EpisodeMedia, setup: &Setup) -> std::io::Result<Detection> {
    let arms = super::detect_signals::arm_signals(media, &setup.lanes)?;
    let e = media.detail();
    let reference: Vec<i64> = e
        .cameras
        .iter()
        .position(|c| c.name == e.episode.reference_camera)
        .map(|c| media.frame_times(c).to_vec())
        .unwrap_or_default();
    let model = |arm: Option<&str>| setup.lanes.iter().position(|l| *l == arm).map(|i| setup.models[i].clone());
    Ok(episode::detect(&arms, &reference, &setup.params, model))
}

/// The pre-label rows of a detection: contact and phases carry the success detector's call
/// but do not judge it; `cairn.success` is the fused record tier 1 accepts (its segments and
/// events too). A detector that found nothing writes no row.
pub fn labels(d: &Detection, model: &str) -> Vec<(&'static str, f64, bool, serde_json::Value)> {
    let events: Vec<_> = d.events.iter().map(|e| &e.0).collect();
    let segments: Vec<_> = d.segments.iter().map(|s| &s.0).collect();
    let mut out = Vec::new();
    if !events.is_empty() {
        let conf: Vec<f64> = d.events.iter().map(|e| round(e.1)).collect();
        out.push((SOURCE_CONTACT, d.contact_confidence(), false, json!({"events": events, "event_confidences": conf})));
    }
    if !segments.is_empty() {
        let conf: Vec<f64> = d.segments.iter().map(|s| round(s.1)).collect();
        let extra = json!({"segments": segments, "segment_confidences": conf, "model": model});
        out.push((SOURCE_PHASES, d.phase_confidence(), false, extra));
    }
    // The signals' own call stays beside the reason, which the batch's place rule
    // (`detect_place`) may restate.
    let signals = super::detect_place::signals_json(&d.success);
    let extra = json!({"segments": segments, "events": events, "reason": d.success.reason, "signals": signals});
    out.push((SOURCE_SUCCESS, d.success.confidence, d.success.judged, extra));
    out
}

fn round(v: f64) -> f64 {
    (v * 1000.0).round() / 1000.0
}

/// Runs the detectors on episode `id` under its project's current setup, stores the
/// pre-labels, and lets tier 1 route. A failure to read the media is stored as the episode's
/// failed detection.
pub async fn detect_episode(state: &AppState, id: i64) -> Result<Detection> {
    let detail: Arc<EpisodeDetail> = state.episode(id).await?;
    let project = state.store.project(detail.episode.project_id).await?;
    let setup = setup(state, &project).await?;
    detect_with(state, &project, &detail, setup).await
}

/// [`detect_episode`] with a setup the caller loaded once (the CLI's loop).
pub async fn detect_with(
    state: &AppState,
    project: &Project,
    detail: &Arc<EpisodeDetail>,
    setup: Setup,
) -> Result<Detection> {
    let id = detail.episode.id;
    let model = setup.models.first().map_or_else(|| "defaults".to_owned(), |m| m.fitted_from.clone());
    let media = state.episodes.media(detail).await.map_err(|e| Error::internal_msg("episode media", e));
    let result = match media {
        Ok(m) => tokio::task::spawn_blocking(move || run(&m, &setup))
            .await
            .map_err(|e| Error::Internal(e.into()))?
            .map_err(|e| format!("reading the media: {e}")),
        Err(e) => Err(e.public_message()),
    };
    let owned = result.as_ref().map(|d| labels(d, &model)).unwrap_or_default();
    let success = result.as_ref().is_ok_and(|d| d.success.success);
    let stored: Vec<DetectedLabel<'_>> = owned
        .iter()
        .map(|(source, confidence, judges, extra)| DetectedLabel {
            source,
            success,
            confidence: confidence.clamp(0.0, 1.0),
            judges_success: *judges,
            extra: extra.to_string(),
        })
        .collect();
    let r = result.as_ref().map(|_| stored.as_slice()).map_err(String::as_str);
    state.store.store_detection(project.id, id, DETECT_VERSION, r, state.clock.now_ms()).await?;
    match result {
        Ok(mut d) => {
            // The batch's place poses judge where this one (and, as the batch grows, the
            // others) set the object down.
            let pose = d
                .place
                .as_ref()
                .map(|p| (json!(p).to_string(), super::detect_place::signals_json(&d.success).to_string()));
            let pose = pose.as_ref().map(|(a, b)| (a.as_str(), b.as_str()));
            state.store.set_place_pose(project.id, detail.episode.batch_id, id, pose).await?;
            for (episode, call) in super::detect_place::rejudge(state, project.id).await? {
                if episode == id {
                    d.success = call;
                }
            }
            crate::workflow::tier1::route(state, project).await?;
            Ok(d)
        }
        Err(why) => {
            state.store.set_place_pose(project.id, detail.episode.batch_id, id, None).await?;
            Err(Error::Conflict(format!("episode {id}: {why}")))
        }
    }
}

/// One pass of the background worker: claims up to a batch of episodes and runs the
/// detectors on them. Returns how many it took.
pub async fn work_once(state: &AppState, project: Option<i64>) -> Result<usize> {
    let now = state.clock.now_ms();
    let ids = state.store.claim_detections(DETECT_VERSION, BATCH, now, now - STALE_MS, project).await?;
    for &id in &ids {
        match detect_episode(state, id).await {
            Ok(d) => {
                tracing::info!(episode = id, events = d.events.len(), success = d.success.success, "detectors ran")
            }
            Err(e) => tracing::warn!(episode = id, error = %e.detail(), "detectors failed"),
        }
    }
    Ok(ids.len())
}

/// The background worker of `cairn serve`: runs the detectors on new episodes as they
/// arrive, whichever process ingested them.
pub async fn worker(state: AppState) {
    loop {
        match work_once(&state, None).await {
            Ok(0) => tokio::time::sleep(IDLE).await,
            Ok(_) => {}
            Err(e) => {
                tracing::warn!(error = %e.detail(), "detectors: claiming work failed");
                tokio::time::sleep(IDLE).await;
            }
        }
    }
}
