//! `POST /api/v1/projects/{id}/prelabels`: automated labels per episode, with their source;
//! `GET /api/v1/episodes/{id}/prelabels`: every pre-label of an episode (reviewers, leads and
//! admins: tier-2 annotators stay blind to the automation).

use crate::auth::CurrentUser;
use crate::authz::{self, ProjectAction};
use crate::domain::annotation::{Event, Segment};
use crate::domain::prelabel::Prelabel;
use crate::error::Error;
use crate::http::IdPath;
use crate::http::error::ErrorBody;
use crate::http::json::ApiJson;
use crate::state::AppState;
use crate::workflow::prelabels::Caller;
use axum::Json;
use axum::extract::State;
use serde::{Deserialize, Serialize};
use utoipa::ToSchema;

/// A batch of pre-labels from one automation.
#[derive(Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct PrelabelImport {
    /// The automation's name ("vlm-success-v3"), 1–100 characters, not blank, without control
    /// characters.
    #[schema(
        max_length = 100,
        pattern = r"^[^\u0000-\u001f\u007f-\u009f]*[^\u0000-\u0020\u007f-\u00a0\u1680\u2000-\u200a\u2028\u2029\u202f\u205f\u3000][^\u0000-\u001f\u007f-\u009f]*$"
    )]
    pub source: String,
    pub labels: Vec<Prelabel>,
}

/// How many were stored.
#[derive(Serialize, ToSchema)]
pub struct Imported {
    /// Labels stored (replacing this source's earlier label of the same episode).
    pub stored: usize,
    /// Episodes tier 1 routed as a result (0 unless the protocol enables tier 1).
    pub routed: usize,
}

/// Imports pre-labels (leads). The `prelabel_disagreement` gate compares annotators with them.
#[utoipa::path(post, path = "/api/v1/projects/{id}/prelabels", tag = "prelabels", request_body = PrelabelImport,
    params(("id" = i64, Path, description = "Project id")),
    responses((status = 200, body = Imported), (status = 403, body = ErrorBody), (status = 404, body = ErrorBody),
        (status = 422, body = ErrorBody)))]
pub async fn import(
    State(state): State<AppState>,
    user: CurrentUser,
    IdPath(id): IdPath,
    ApiJson(body): ApiJson<PrelabelImport>,
) -> Result<Json<Imported>, Error> {
    let (stored, routed) =
        crate::workflow::prelabels::import_prelabels(&state, Caller::User(&user), id, &body.source, &body.labels)
            .await?;
    Ok(Json(Imported { stored, routed }))
}

/// One stored pre-label of an episode: its source and confidence and the record's own fields
/// (frames on the reference camera's timeline).
#[derive(Serialize, ToSchema)]
pub struct EpisodePrelabel {
    /// The automation (`cairn.contact`, `cairn.phases`, `cairn.success`, or an imported name).
    pub source: String,
    /// Its confidence, 0–1.
    pub confidence: f64,
    /// Its success call (for `cairn.contact` and `cairn.phases`, the success detector's, which
    /// they carry without judging it: `judges_success` is false).
    pub success: bool,
    /// Whether the gate, tier 1 and the pages read this row's success call.
    pub judges_success: bool,
    pub instruction: Option<String>,
    pub segments: Option<Vec<Segment>>,
    pub events: Option<Vec<Event>>,
    /// Per event (same order), the detector's confidence.
    pub event_confidences: Option<Vec<f64>>,
    /// Per segment (same order), the detector's confidence.
    pub segment_confidences: Option<Vec<f64>>,
    /// The success detector's reason, in one sentence.
    pub reason: Option<String>,
    /// When it was stored, unix ms.
    pub created_ms: i64,
}

/// An episode's pre-labels, most confident first.
#[derive(Serialize, ToSchema)]
pub struct EpisodePrelabels {
    pub prelabels: Vec<EpisodePrelabel>,
}

/// The parts a stored row's `extra` may hold.
#[derive(Deserialize, Default)]
struct Extra {
    instruction: Option<String>,
    segments: Option<Vec<Segment>>,
    events: Option<Vec<Event>>,
    event_confidences: Option<Vec<f64>>,
    segment_confidences: Option<Vec<f64>>,
    reason: Option<String>,
}

/// Every pre-label of an episode (reviewers, leads, admins; an annotator gets a 403).
#[utoipa::path(get, path = "/api/v1/episodes/{id}/prelabels", tag = "prelabels",
    params(("id" = i64, Path, description = "Episode id")),
    responses((status = 200, body = EpisodePrelabels), (status = 403, body = ErrorBody), (status = 404, body = ErrorBody)))]
pub async fn episode(
    State(state): State<AppState>,
    user: CurrentUser,
    IdPath(id): IdPath,
) -> Result<Json<EpisodePrelabels>, Error> {
    let e = authz::episode(&state, &user, id, ProjectAction::ViewPrelabels).await?;
    let rows = state.store.episode_prelabels(e.episode.id).await?;
    let prelabels = rows
        .into_iter()
        .map(|r| {
            // Rows are written by this server only; one that does not parse shows its fields empty.
            let x: Extra = serde_json::from_str(&r.extra).unwrap_or_default();
            EpisodePrelabel {
                source: r.source,
                confidence: r.confidence,
                success: r.success,
                judges_success: r.judges_success,
                instruction: x.instruction,
                segments: x.segments,
                events: x.events,
                event_confidences: x.event_confidences,
                segment_confidences: x.segment_confidences,
                reason: x.reason,
                created_ms: r.created_ms,
            }
        })
        .collect();
    Ok(Json(EpisodePrelabels { prelabels }))
}
