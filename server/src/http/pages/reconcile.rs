//! The reviewer's pages: the reconciliation queue and one item, with both annotators' segments
//! and events as parallel lanes on one timeline (differences beyond the tolerance in red) and
//! both forms side by side; the reviewer takes A or B field by field, or edits, and says why.

use super::reconcile_view::{FieldView, LaneView, fields, lanes};
use super::{Nav, NoticeQuery, VERSION, render, see_other};
use crate::auth::CurrentUser;
use crate::authz::{self, ProjectAction};
use crate::domain::adjudicate::{self, Choice, FIELDS};
use crate::domain::annotation::Record;
use crate::domain::differences::{Difference, differences};
use crate::domain::status::ItemStatus;
use crate::error::Error;
use crate::http::IdPath;
use crate::http::extract::PageUser;
use crate::http::json::ApiForm;
use crate::http::pages::PageError;
use crate::state::AppState;
use crate::workflow::reconcile::{self, Resolution};
use askama::Template;
use axum::extract::{Query, State};
use axum::http::StatusCode;
use axum::response::Response;
use serde::Deserialize;
use std::collections::{BTreeMap, HashMap};

struct Row {
    id: i64,
    source: String,
    batch: String,
    reasons: String,
    status: String,
}

#[derive(Template)]
#[template(path = "reconcile_list.html")]
struct ListPage {
    nav: Option<Nav>,
    section: &'static str,
    version: &'static str,
    project: crate::domain::Project,
    items: Vec<Row>,
    /// Episodes with two or more annotations: what "empty" means depends on it.
    compared: i64,
    /// Batches whose agreement is in the reconcile band but that have no open item, and why.
    quiet: Vec<String>,
    notice: Option<&'static str>,
}

/// The reasons' codes in words, each once ("events" for two event types, not "events, events").
fn reasons_text(r: &[crate::domain::reconcile::Reason]) -> String {
    let mut words: Vec<String> = Vec::new();
    for w in r.iter().map(|x| x.code.replace('_', " ")) {
        if !words.contains(&w) {
            words.push(w);
        }
    }
    words.join(", ")
}

/// `GET /projects/{id}/reconcile`.
pub async fn list(
    State(state): State<AppState>,
    PageUser(user): PageUser,
    IdPath(id): IdPath,
    Query(q): Query<NoticeQuery>,
) -> Result<Response, PageError> {
    let project = authz::project(&state, &user, id, ProjectAction::Reconcile).await?;
    let mut items = Vec::new();
    for r in state.store.reconciliations(id).await? {
        let e = state.episode(r.episode_id).await?;
        items.push(Row {
            id: r.id,
            source: e.episode.source_name.clone(),
            batch: e.episode.batch.clone(),
            reasons: reasons_text(&r.reasons),
            status: r.status.as_str().to_owned(),
        });
    }
    let notice = match q.notice.as_str() {
        "resolved" => Some("Saved: the final record is kept with your rationale."),
        "sent_back" => Some("Sent back: the annotator sees your comment on their queue and page."),
        _ => None,
    };
    let compared = state.store.compared_episodes(id).await?;
    let quiet = quiet_batches(&state, &project, &items).await?;
    Ok(render(
        StatusCode::OK,
        &ListPage {
            nav: Nav::of(&user),
            section: "projects",
            version: VERSION,
            project,
            items,
            compared,
            quiet,
            notice,
        },
    ))
}

/// The batches in the reconcile band with no open item, each with why the queue holds none
/// for it: the band is a batch-level figure, and the queue holds only episodes whose two
/// annotations differ beyond the protocol's tolerances.
async fn quiet_batches(
    state: &AppState,
    project: &crate::domain::Project,
    items: &[Row],
) -> Result<Vec<String>, Error> {
    let report = crate::workflow::agreement::compute(state, project).await?;
    let protocol = state.store.current_protocol(project.id, project.task_type, state.clock.now_ms()).await?.protocol;
    let t = protocol.thresholds;
    let mut out = Vec::new();
    for b in &report.batches {
        let band: Vec<String> = b
            .types
            .iter()
            .filter(|x| x.status == crate::domain::status::AgreementStatus::Reconcile)
            .map(|x| {
                let v = x.value.or(x.raw_agreement).map_or_else(|| "undefined".to_owned(), |v| format!("{v:.2}"));
                format!("{} {} {v}", x.kind.as_str().replace('_', " "), x.statistic.replace('_', " "))
            })
            .collect();
        if band.is_empty() || items.iter().any(|i| i.batch == b.batch && i.status == "open") {
            continue;
        }
        out.push(format!(
            "{}: {} {} in the reconcile band, but no episode's two annotations differ beyond the tolerances (success, \
             one partial-credit band, ±{} frames for boundaries, ±{} for events): the disagreement \
             is spread thin, nothing to adjudicate one by one. Clarify the protocol where the figures point.",
            b.batch,
            band.join(", "),
            if band.len() == 1 { "is" } else { "are" },
            t.boundary_frames,
            t.event_frames
        ));
    }
    Ok(out)
}

/// A resolved item's decision, shown read-only.
struct Decision {
    by: String,
    when: String,
    rationale: String,
    /// (field name, final value), in the page's order.
    fields: Vec<(&'static str, String)>,
}

#[derive(Template)]
#[template(path = "reconcile_item.html")]
struct ItemPage {
    nav: Option<Nav>,
    section: &'static str,
    version: &'static str,
    id: i64,
    project_id: i64,
    episode_id: i64,
    source: String,
    batch: String,
    reasons: String,
    frames: i64,
    svg_height: i64,
    lanes: Vec<LaneView>,
    /// Every difference of marks, in frame order (the player's markers, and a list without it).
    diffs: Vec<Difference>,
    /// The player's data (`data-player`), JSON.
    player: String,
    name_a: String,
    name_b: String,
    fields: Vec<FieldView>,
    /// Set once the item is resolved: the page is then read-only.
    decision: Option<Decision>,
    /// Fields that differ (the form needs a choice for each).
    differing: usize,
    notice: Option<&'static str>,
    /// The rationale of a refused save, kept for the re-render.
    rationale: String,
    error: Option<String>,
    /// The automation's success call and, for a tier-1 escalation, that the spot-check disputed it.
    prelabel: Option<String>,
}

/// The choices of a submitted form: `take_<key>` = `a`, `b` or `edit` (with `edit_<key>`).
fn choices(form: &HashMap<String, String>) -> BTreeMap<String, Choice> {
    FIELDS
        .iter()
        .filter_map(|f| {
            let choice = match form.get(&format!("take_{}", f.key)).map(String::as_str) {
                Some("a") => Choice::A,
                Some("b") => Choice::B,
                Some("edit") => Choice::Edit(form.get(&format!("edit_{}", f.key)).cloned().unwrap_or_default()),
                _ => return None,
            };
            Some((f.key.to_owned(), choice))
        })
        .collect()
}

async fn item_page(
    state: &AppState,
    user: &CurrentUser,
    id: i64,
    status: StatusCode,
    error: Option<String>,
    form: Option<&HashMap<String, String>>,
    notice: Option<&'static str>,
) -> Result<Response, PageError> {
    let (r, project) = reconcile::load(state, user, id).await?;
    let item = reconcile::item(state, r).await?;
    if item.annotations.len() < 2 {
        return Err(Error::Conflict("this item has fewer than two annotations".into()).into());
    }
    let parse = |v: &serde_json::Value| serde_json::from_value::<Record>(v.clone()).map_err(Error::internal);
    let (a, b) = (parse(&item.annotations[0].record)?, parse(&item.annotations[1].record)?);
    let e = state.episode(item.item.episode_id).await?;
    let protocol = state.store.current_protocol(project.id, project.task_type, state.clock.now_ms()).await?.protocol;
    let names = [item.annotations[0].username.as_str(), item.annotations[1].username.as_str()];
    let t = protocol.thresholds;
    let decision = match (&item.final_record, item.item.status) {
        (Some(v), ItemStatus::Resolved) => {
            let r = parse(v)?;
            let by = match item.item.resolved_by {
                Some(u) => state.store.user_by_id(u).await.map_or_else(|_| format!("user {u}"), |u| u.username),
                None => "unknown".into(),
            };
            Some(Decision {
                by,
                when: item.item.resolved_ms.map(super::fmt_ms).unwrap_or_default(),
                rationale: item.item.rationale.clone().unwrap_or_default(),
                fields: FIELDS.iter().map(|f| (f.name, adjudicate::shown(&r, f.key))).collect(),
            })
        }
        _ => None,
    };
    let fields = fields(&a, &b, form);
    let frames = e.episode.frame_count;
    let diffs = differences(&a, &b, frames, t.boundary_frames, t.event_frames);
    let page = ItemPage {
        nav: Nav::of(user),
        section: "projects",
        version: VERSION,
        id,
        project_id: project.id,
        episode_id: e.episode.id,
        source: e.episode.source_name.clone(),
        batch: e.episode.batch.clone(),
        reasons: reasons_text(&item.reasons),
        frames,
        svg_height: 140,
        lanes: lanes([&a, &b], names, frames, &protocol.phases, &diffs),
        player: super::player::player_json(e.episode.id, &names, &[&a, &b], &protocol, &diffs),
        diffs,
        name_a: names[0].to_owned(),
        name_b: names[1].to_owned(),
        differing: fields.iter().filter(|f| f.differs).count(),
        fields,
        decision,
        notice,
        rationale: form.and_then(|f| f.get("rationale")).cloned().unwrap_or_default(),
        error,
        prelabel: super::player::prelabel_line(state, item.item.episode_id).await?,
    };
    Ok(render(status, &page))
}

/// `GET /reconcile/{item}`: the comparison and the form, or, once resolved, the decision.
pub async fn show(
    State(state): State<AppState>,
    PageUser(user): PageUser,
    IdPath(id): IdPath,
    Query(q): Query<NoticeQuery>,
) -> Result<Response, PageError> {
    let notice = (q.notice == "resolved")
        .then_some("Saved: the final record is kept with your rationale. This is the next open item.");
    item_page(&state, &user, id, StatusCode::OK, None, None, notice).await
}

/// `POST /reconcile/{item}`: builds the final record from the choices and resolves.
pub async fn resolve(
    State(state): State<AppState>,
    PageUser(user): PageUser,
    IdPath(id): IdPath,
    ApiForm(form): ApiForm<HashMap<String, String>>,
) -> Result<Response, PageError> {
    let (r, project) = reconcile::load(&state, &user, id).await?;
    let item = reconcile::item(&state, r).await?;
    if item.annotations.len() < 2 {
        return Err(Error::Conflict("this item has fewer than two annotations".into()).into());
    }
    let parse = |v: &serde_json::Value| serde_json::from_value::<Record>(v.clone()).map_err(Error::internal);
    let (a, b) = (parse(&item.annotations[0].record)?, parse(&item.annotations[1].record)?);
    let refused = |status, message: String| item_page(&state, &user, id, status, Some(message), Some(&form), None);
    if item.item.status == ItemStatus::Resolved {
        return refused(StatusCode::CONFLICT, "this item is already resolved; its decision is below".into()).await;
    }
    let record = match adjudicate::final_record(&a, &b, &choices(&form)) {
        Ok(r) => r,
        Err(e) => return refused(StatusCode::UNPROCESSABLE_ENTITY, e.message).await,
    };
    let res = Resolution {
        record,
        rationale: form.get("rationale").cloned().unwrap_or_default(),
        protocol_note: form.get("protocol_note").cloned(),
    };
    match reconcile::resolve(&state, &user, id, res).await {
        // On to the next open item of the project, or back to the queue when none is left.
        Ok(_) => onwards(&state, project.id, "resolved").await,
        Err(e @ (Error::Invalid { .. } | Error::Conflict(_))) => {
            let (status, _) = e.status_and_code();
            refused(status, e.public_message()).await
        }
        Err(e) => Err(e.into()),
    }
}

/// The send-back form.
#[derive(Deserialize)]
pub struct SendBackForm {
    annotator: String,
    comment: String,
}

/// `POST /reconcile/{item}/send-back`: returns one annotation to its annotator; on to the
/// next open item, or the queue.
pub async fn send_back(
    State(state): State<AppState>,
    PageUser(user): PageUser,
    IdPath(id): IdPath,
    ApiForm(f): ApiForm<SendBackForm>,
) -> Result<Response, PageError> {
    let req = reconcile::SendBackRequest { annotator: f.annotator, comment: f.comment };
    match reconcile::send_back(&state, &user, id, &req).await {
        Ok(project) => onwards(&state, project, "sent_back").await,
        Err(e @ (Error::Invalid { .. } | Error::Conflict(_))) => {
            let (status, _) = e.status_and_code();
            item_page(&state, &user, id, status, Some(e.public_message()), None, None).await
        }
        Err(e) => Err(e.into()),
    }
}

/// After a decision: on to the project's next open item, or back to the queue when none is
/// left, with `notice` saying what was done.
async fn onwards(state: &AppState, project: i64, notice: &str) -> Result<Response, PageError> {
    Ok(match state.store.reconciliations(project).await?.iter().find(|r| r.status == ItemStatus::Open) {
        Some(next) => see_other(&format!("/reconcile/{}?notice={notice}", next.id)),
        None => see_other(&format!("/projects/{project}/reconcile?notice={notice}")),
    })
}
