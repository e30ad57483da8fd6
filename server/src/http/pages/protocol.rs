//! The protocol page: every member reads the protocol they work under; leads edit it (each
//! save is a new version, earlier annotations keep theirs); reviewers and leads attach
//! edge-case notes to a version. The form round-trips through [`super::protocol_form`].

use super::protocol_form::{self, BLANK_ROWS, NUMBERS, TYPES};
use super::{Nav, VERSION, fmt_ms, render, see_other};
use crate::auth::CurrentUser;
use crate::authz::{self, ProjectAction};
use crate::db::CurrentProtocol;
use crate::domain::Project;
use crate::domain::protocol::EVENT_TYPES;
use crate::error::Error;
use crate::http::IdPath;
use crate::http::extract::PageUser;
use crate::http::json::ApiForm;
use crate::http::pages::PageError;
use crate::state::AppState;
use askama::Template;
use axum::extract::State;
use axum::http::StatusCode;
use axum::response::Response;
use std::collections::HashMap;

struct Check {
    name: String,
    label: String,
    checked: bool,
}

struct Number {
    name: &'static str,
    label: &'static str,
    step: &'static str,
    hint: &'static str,
    value: String,
}

/// A check threshold's input (`checks.<field>`).
struct CheckNumber {
    name: String,
    label: &'static str,
    hint: &'static str,
    value: String,
}

struct MetaRow {
    index: usize,
    name: String,
    kind: String,
    required: bool,
    allowed: String,
}

struct VersionRow {
    version: i64,
    by: String,
    at: String,
    notes: Vec<(String, String, String)>,
}

#[derive(Template)]
#[template(path = "protocol.html")]
struct ProtocolPage {
    nav: Option<Nav>,
    section: &'static str,
    version: &'static str,
    project: Project,
    current: i64,
    editable: bool,
    can_note: bool,
    f: HashMap<String, String>,
    required: Vec<Check>,
    events: Vec<Check>,
    numbers: Vec<Number>,
    checks: Vec<CheckNumber>,
    metadata: Vec<MetaRow>,
    versions: Vec<VersionRow>,
    /// The field a refused save is about, and why.
    invalid: Option<(String, String)>,
    notice: Option<String>,
}

impl ProtocolPage {
    /// A form value.
    fn v(&self, k: &str) -> &str {
        self.f.get(k).map(String::as_str).unwrap_or("")
    }

    /// Whether a checkbox is on.
    fn on(&self, k: &str) -> bool {
        self.f.get(k).is_some_and(|v| !v.is_empty())
    }

    /// Whether the refused save was about this input (or the group it belongs to).
    fn bad(&self, k: &str) -> bool {
        self.invalid.as_ref().is_some_and(|(f, _)| {
            k == f
                || k.starts_with(&format!("{f}."))
                || k.starts_with(&format!("{f}["))
                || f.starts_with(&format!("{k}["))
        })
    }
}

async fn page(
    state: &AppState,
    user: &CurrentUser,
    id: i64,
    status: StatusCode,
    form: Option<HashMap<String, String>>,
    invalid: Option<(String, String)>,
    notice: Option<String>,
) -> Result<Response, PageError> {
    let project = authz::project(state, user, id, ProjectAction::View).await?;
    let CurrentProtocol { version: current, protocol } =
        state.store.current_protocol(id, project.task_type, state.clock.now_ms()).await?;
    let f = form.unwrap_or_else(|| protocol_form::to_pairs(&protocol));
    let on = |k: &str| f.get(k).is_some_and(|v| !v.is_empty());
    let text = |k: &str| f.get(k).cloned().unwrap_or_default();
    let rows = protocol_form::metadata_rows(&f);
    let members = state.store.members(id).await?;
    let who = |u: Option<i64>| match u {
        None => "defaults".to_owned(),
        Some(u) => {
            members.iter().find(|m| m.user_id == u).map(|m| m.username.clone()).unwrap_or_else(|| format!("user {u}"))
        }
    };
    let notes = state.store.protocol_notes(id).await?;
    let versions = state
        .store
        .protocol_versions(id)
        .await?
        .into_iter()
        .map(|v| VersionRow {
            version: v.version,
            by: who(v.created_by),
            at: fmt_ms(v.created_ms),
            notes: notes
                .iter()
                .filter(|n| n.version == v.version)
                .map(|n| (n.text.clone(), who(n.created_by), fmt_ms(n.created_ms)))
                .collect(),
        })
        .collect();
    let page = ProtocolPage {
        nav: Nav::of(user),
        section: "projects",
        version: VERSION,
        current,
        editable: authz::may(user, ProjectAction::ManageProtocol),
        can_note: authz::may(user, ProjectAction::NoteProtocol),
        required: TYPES
            .iter()
            .map(|(t, l)| Check {
                name: format!("required.{t}"),
                label: (*l).to_owned(),
                checked: on(&format!("required.{t}")),
            })
            .collect(),
        events: EVENT_TYPES
            .iter()
            .map(|e| Check {
                name: format!("events.{e}"),
                label: e.replace('_', " "),
                checked: on(&format!("events.{e}")),
            })
            .collect(),
        numbers: NUMBERS
            .iter()
            .map(|(name, label, step, hint)| Number { name, label, step, hint, value: text(name) })
            .collect(),
        checks: crate::domain::check_thresholds::FIELDS
            .iter()
            .map(|(k, label, hint)| {
                let name = format!("checks.{k}");
                CheckNumber { value: text(&name), name, label, hint }
            })
            .collect(),
        metadata: rows
            .into_iter()
            .map(|m| (m.name, m.kind, m.required, m.allowed.join(", ")))
            .chain(std::iter::repeat_n((String::new(), "text".to_owned(), false, String::new()), BLANK_ROWS))
            .enumerate()
            .map(|(index, (name, kind, required, allowed))| MetaRow { index, name, kind, required, allowed })
            .collect(),
        versions,
        invalid,
        notice,
        project,
        f,
    };
    Ok(render(status, &page))
}

/// `GET /projects/{id}/protocol` (members).
pub async fn show(
    State(state): State<AppState>,
    PageUser(user): PageUser,
    IdPath(id): IdPath,
) -> Result<Response, PageError> {
    page(&state, &user, id, StatusCode::OK, None, None, None).await
}

/// `POST /projects/{id}/protocol` (leads): saves the form as a new version; a refusal keeps
/// what was typed and marks the field.
pub async fn save(
    State(state): State<AppState>,
    PageUser(user): PageUser,
    IdPath(id): IdPath,
    ApiForm(form): ApiForm<HashMap<String, String>>,
) -> Result<Response, PageError> {
    let result = match protocol_form::parse(&form) {
        Ok(mut p) => {
            // The checks' thresholds the form leaves out keep their current values; of the
            // detectors' parameters the form has only whether annotators see suggestions (the
            // API sets the numbers): the others are kept too.
            let project = state.store.project(id).await?;
            let current = state.store.current_protocol(id, project.task_type, state.clock.now_ms()).await?.protocol;
            let base = crate::workflow::detect::params(&current, &project);
            p.detectors = Some(protocol_form::detectors(&form, base));
            match protocol_form::checks(&form, current.checks) {
                Ok(checks) => {
                    p.checks = checks;
                    crate::workflow::protocols::save_protocol(&state, &user, id, &p).await
                }
                Err(e) => Err(e.into()),
            }
        }
        Err(e) => Err(e.into()),
    };
    match result {
        Ok(v) => {
            let notice = format!("Saved as version {v}. New annotations are made under it.");
            page(&state, &user, id, StatusCode::OK, None, None, Some(notice)).await
        }
        Err(Error::Invalid { field, message }) => {
            let invalid = Some((field.to_string(), message));
            page(&state, &user, id, StatusCode::UNPROCESSABLE_ENTITY, Some(form), invalid, None).await
        }
        Err(e) => Err(e.into()),
    }
}

/// `POST /projects/{id}/protocol/notes` (reviewers, leads).
pub async fn note(
    State(state): State<AppState>,
    PageUser(user): PageUser,
    IdPath(id): IdPath,
    ApiForm(form): ApiForm<HashMap<String, String>>,
) -> Result<Response, PageError> {
    let version = form.get("version").and_then(|v| v.parse().ok());
    match crate::workflow::protocols::add_protocol_note(
        &state,
        &user,
        id,
        version,
        form.get("text").map(String::as_str).unwrap_or(""),
    )
    .await
    {
        Ok(_) => Ok(see_other(&format!("/projects/{id}/protocol#versions"))),
        Err(Error::Invalid { field, message }) => {
            page(&state, &user, id, StatusCode::UNPROCESSABLE_ENTITY, None, Some((field.to_string(), message)), None)
                .await
        }
        Err(e) => Err(e.into()),
    }
}
