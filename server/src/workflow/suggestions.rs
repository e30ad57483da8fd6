//! The detectors' output as suggestions on the annotate page (issue 11): the contact events
//! (`cairn.contact`), phase segments (`cairn.phases`) and success call of an episode, for the
//! annotator working an assignment of it, only when the project's protocol lets tier-2
//! annotators see them (`detectors.suggestions_for_annotators`; off by default, so that two
//! annotators' agreement measures their own judgement and not the detector's). Reviewers and
//! leads read every pre-label through `GET /api/v1/episodes/{id}/prelabels` instead.

use crate::auth::CurrentUser;
use crate::authz::{self, AssignmentAction};
use crate::domain::annotation::{Event, Segment};
use crate::domain::detect::{SOURCE_CONTACT, SOURCE_PHASES};
use crate::error::{Error, Result};
use crate::state::AppState;
use crate::workflow::detect::params;
use serde::{Deserialize, Serialize};
use utoipa::ToSchema;

/// A suggested contact event (frames on the reference camera's timeline).
#[derive(Clone, Debug, PartialEq, Serialize, ToSchema)]
pub struct SuggestedEvent {
    #[serde(flatten)]
    pub event: Event,
    /// The detector's confidence, 0–1.
    pub confidence: f64,
}

/// A suggested phase segment; its start is the boundary the annotator accepts.
#[derive(Clone, Debug, PartialEq, Serialize, ToSchema)]
pub struct SuggestedSegment {
    #[serde(flatten)]
    pub segment: Segment,
    /// The detector's confidence, 0–1.
    pub confidence: f64,
}

/// The episode's success pre-label (the one the quality gate compares with), as a hint.
#[derive(Clone, Debug, PartialEq, Serialize, ToSchema)]
pub struct SuggestedSuccess {
    pub success: bool,
    /// 0–1.
    pub confidence: f64,
    /// The automation that made it (`cairn.success` or an imported source).
    pub source: String,
    /// Why, in one sentence (the success detector's reason), if given.
    pub reason: Option<String>,
}

/// What the annotate page may suggest for an assignment's episode. Empty lists (and no
/// success) while the detectors have not run on it yet, or found nothing.
#[derive(Clone, Debug, Default, PartialEq, Serialize, ToSchema)]
pub struct Suggestions {
    /// In frame order; only the event types the protocol asks for.
    pub events: Vec<SuggestedEvent>,
    /// Per lane in order; only the protocol's phases.
    pub segments: Vec<SuggestedSegment>,
    pub success: Option<SuggestedSuccess>,
}

/// The parts of a stored row's `extra` the suggestions use.
#[derive(Deserialize, Default)]
struct Extra {
    segments: Option<Vec<Segment>>,
    events: Option<Vec<Event>>,
    event_confidences: Option<Vec<f64>>,
    segment_confidences: Option<Vec<f64>>,
    reason: Option<String>,
}

/// The suggestions for assignment `id`, for its assignee only (anyone else: 404, as for every
/// assignment), and only under a protocol that enables them (otherwise 403: blind).
pub async fn for_assignment(state: &AppState, user: &CurrentUser, id: i64) -> Result<Suggestions> {
    let (_, episode, project) = authz::assignment(state, user, id, AssignmentAction::Work).await?;
    let protocol = state.store.current_protocol(project.id, project.task_type, state.clock.now_ms()).await?.protocol;
    if !params(&protocol, &project).suggestions_for_annotators {
        return Err(Error::Forbidden(
            "the protocol keeps annotators blind to the detectors (detectors.suggestions_for_annotators is off)".into(),
        ));
    }
    let mut out = Suggestions::default();
    // Most confident first: the first row that judges success is the episode's success pre-label.
    for row in state.store.episode_prelabels(episode.episode.id).await? {
        // Rows are written by this server or validated at import; one that does not parse
        // suggests nothing.
        let x: Extra = serde_json::from_str(&row.extra).unwrap_or_default();
        match row.source.as_str() {
            SOURCE_CONTACT => {
                let conf = x.event_confidences.unwrap_or_default();
                for (i, e) in x.events.unwrap_or_default().into_iter().enumerate() {
                    if protocol.events.contains(&e.kind) {
                        let confidence = conf.get(i).copied().unwrap_or(row.confidence);
                        out.events.push(SuggestedEvent { event: e, confidence });
                    }
                }
            }
            SOURCE_PHASES => {
                let conf = x.segment_confidences.unwrap_or_default();
                for (i, s) in x.segments.unwrap_or_default().into_iter().enumerate() {
                    if protocol.phases.contains(&s.phase) {
                        let confidence = conf.get(i).copied().unwrap_or(row.confidence);
                        out.segments.push(SuggestedSegment { segment: s, confidence });
                    }
                }
            }
            _ => {}
        }
        if row.judges_success && out.success.is_none() {
            out.success = Some(SuggestedSuccess {
                success: row.success,
                confidence: row.confidence,
                source: row.source.clone(),
                reason: x.reason,
            });
        }
    }
    out.events.sort_by_key(|e| (e.event.frame, e.event.arm.clone()));
    Ok(out)
}
