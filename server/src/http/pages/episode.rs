//! One episode, read-only (`/episodes/{id}`, reviewers and leads; the episode browser's rows
//! open it): the player with a lane per submitted annotation and the reviewer's final record,
//! the differences between the first two annotations to jump to, and every label side by side.

use super::player::{player_json, prelabel_line};
use super::{Nav, VERSION, encode_component, render};
use crate::authz::{self, ProjectAction};
use crate::domain::adjudicate::{FIELDS, shown};
use crate::domain::annotation::Record;
use crate::domain::differences::{Difference, differences};
use crate::domain::status::{AssignmentStatus, ItemStatus};
use crate::error::Error;
use crate::http::IdPath;
use crate::http::extract::PageUser;
use crate::http::pages::PageError;
use crate::state::AppState;
use askama::Template;
use axum::extract::State;
use axum::http::StatusCode;
use axum::response::Response;

#[derive(Template)]
#[template(path = "episode.html")]
struct EpisodePage {
    nav: Option<Nav>,
    section: &'static str,
    version: &'static str,
    project_id: i64,
    episode_id: i64,
    batch_id: i64,
    batch: String,
    source: String,
    frames: i64,
    operator: Option<String>,
    state: &'static str,
    state_key: &'static str,
    browse_href: String,
    item_id: Option<i64>,
    can_review_batch: bool,
    prelabel: Option<String>,
    flags: Vec<String>,
    player: String,
    diffs: Vec<Difference>,
    /// Column heads: "A ann", "B bob", …, "final".
    columns: Vec<String>,
    /// Per field: its name, key and the value in each column.
    rows: Vec<(&'static str, &'static str, Vec<String>)>,
    decided: Option<String>,
    holders: String,
    /// The clock offsets to show: each camera with a `clock_offset` finding, and every camera
    /// or stream with an applied offset.
    clocks: Vec<ClockRow>,
    /// Whether the viewer may apply and revert them (leads).
    can_align: bool,
}

/// One camera's or stream's clock: the checks' estimate and what is applied.
struct ClockRow {
    /// `camera` or `stream`: the form field that names it.
    field: &'static str,
    name: String,
    /// The `clock_offset` finding's estimate, ms (3 decimals: what the button applies).
    estimate: Option<String>,
    /// The applied offset, ms, in words.
    applied: String,
    /// Whether one is applied (not 0): the page offers to revert it.
    is_applied: bool,
}

/// The clock rows of episode `e` with its `flags`.
fn clock_rows(e: &crate::domain::EpisodeDetail, flags: &[crate::db::StoredFlag]) -> Vec<ClockRow> {
    let estimate = |name: &str| {
        flags
            .iter()
            .find(|f| f.code == "clock_offset" && f.camera.as_deref() == Some(name))
            .map(|f| format!("{:.3}", f.value))
    };
    let row = |field, name: &str, offset_ns: i64| ClockRow {
        field,
        name: name.to_owned(),
        estimate: if field == "camera" { estimate(name) } else { None },
        applied: if offset_ns == 0 { "none".to_owned() } else { format!("{:+.3} ms", offset_ns as f64 / 1e6) },
        is_applied: offset_ns != 0,
    };
    let cameras = e.cameras.iter().map(|c| row("camera", &c.name, c.clock_offset_ns));
    let streams = e.streams.iter().map(|s| row("stream", &s.name, s.clock_offset_ns));
    cameras.chain(streams).filter(|r| r.estimate.is_some() || r.is_applied).collect()
}

/// `GET /episodes/{id}`.
pub async fn show(
    State(state): State<AppState>,
    PageUser(user): PageUser,
    IdPath(id): IdPath,
) -> Result<Response, PageError> {
    let e = authz::episode(&state, &user, id, ProjectAction::Reconcile).await?;
    let project_id = e.episode.project_id;
    let scope = crate::db::Scope::Episodes(vec![id]);
    let (project, all) = crate::workflow::browse::facts(&state, &user, project_id, &scope).await?;
    let facts =
        all.into_iter().find(|f| f.id == id).ok_or_else(|| Error::NotFound(format!("episode {id} not found")))?;
    let parse = |v: &serde_json::Value| serde_json::from_value::<Record>(v.clone()).map_err(Error::internal);
    let annotations = state.store.episode_annotations(id).await?;
    let mut names: Vec<String> = annotations.iter().map(|a| a.username.clone()).collect();
    let mut records: Vec<Record> = annotations.iter().map(|a| parse(&a.record.0)).collect::<Result<_, _>>()?;
    let item = state.store.episode_item(project_id, id).await?;
    let mut decided = None;
    let resolved = item.as_ref().filter(|r| r.status == ItemStatus::Resolved);
    if let Some((r, v)) = resolved.and_then(|r| r.final_record.as_ref().map(|v| (r, v))) {
        records.push(parse(&v.0)?);
        names.push("final".to_owned());
        let by = match r.resolved_by {
            Some(u) => state.store.user_by_id(u).await.map_or_else(|_| format!("user {u}"), |u| u.username),
            None => "a reviewer".to_owned(),
        };
        let when = r.resolved_ms.map(super::fmt_ms).unwrap_or_default();
        decided = Some(format!("Final record by {by} on {when}: {}", r.rationale.clone().unwrap_or_default()));
    }
    let protocol = state.store.current_protocol(project_id, project.task_type, state.clock.now_ms()).await?.protocol;
    let frames = e.episode.frame_count;
    let t = protocol.thresholds;
    let diffs = match records.as_slice() {
        [a, b, ..] if annotations.len() >= 2 => differences(a, b, frames, t.boundary_frames, t.event_frames),
        _ => Vec::new(),
    };
    let columns: Vec<String> = names
        .iter()
        .enumerate()
        .map(|(i, n)| format!("{} {n}", char::from(b'A' + u8::try_from(i % 26).unwrap_or(0))))
        .collect();
    let rows = FIELDS.iter().map(|f| (f.name, f.key, records.iter().map(|r| shown(r, f.key)).collect())).collect();
    let holders: Vec<String> = state
        .store
        .browse_assignments(project_id, &scope)
        .await?
        .into_iter()
        .filter(|a| a.episode_id == id && a.status == AssignmentStatus::InProgress)
        .map(|a| a.username)
        .collect();
    let name_refs: Vec<&str> = names.iter().map(String::as_str).collect();
    let record_refs: Vec<&Record> = records.iter().collect();
    let page = EpisodePage {
        nav: Nav::of(&user),
        section: "projects",
        version: VERSION,
        project_id,
        episode_id: id,
        batch_id: e.episode.batch_id,
        batch: e.episode.batch.clone(),
        source: e.episode.source_name.clone(),
        frames,
        operator: e.episode.operator.clone(),
        state: facts.state().label(),
        state_key: facts.state().as_str(),
        browse_href: format!("/projects/{project_id}/episodes?batch={}", encode_component(&e.episode.batch)),
        item_id: item.map(|r| r.id),
        can_review_batch: authz::may(&user, ProjectAction::Triage),
        prelabel: prelabel_line(&state, id).await?,
        flags: super::episodes::flags(&facts),
        player: player_json(id, &name_refs, &record_refs, &protocol, &diffs),
        diffs,
        columns,
        rows,
        decided,
        holders: holders.join(", "),
        clocks: clock_rows(&e, &state.store.episode_flags(id).await?),
        can_align: authz::may(&user, ProjectAction::AlignClocks),
    };
    Ok(render(StatusCode::OK, &page))
}

/// The apply / revert form of a clock offset.
#[derive(serde::Deserialize)]
pub struct ClockForm {
    camera: Option<String>,
    stream: Option<String>,
    offset_ms: f64,
}

/// `POST /episodes/{id}/clock-offsets` (leads): applies the form's offset (0 reverts) and
/// returns to the episode.
pub async fn set_clock_offset(
    State(state): State<AppState>,
    PageUser(user): PageUser,
    IdPath(id): IdPath,
    crate::http::json::ApiForm(f): crate::http::json::ApiForm<ClockForm>,
) -> Result<Response, PageError> {
    let req =
        crate::workflow::timing::ClockOffsetRequest { camera: f.camera, stream: f.stream, offset_ms: f.offset_ms };
    crate::workflow::timing::set_clock_offset(&state, &user, id, &req).await?;
    Ok(super::see_other(&format!("/episodes/{id}#clock-offsets")))
}
