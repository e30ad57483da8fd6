//! The episode browser (`/projects/{id}/episodes`, reviewers and leads): every episode of the
//! project, filtered by the query string (batch, state, outcome, failure cause, flag,
//! annotator, disagreement, text), sortable by column, paged — all three by the database
//! (`db/browse_query.rs`); each row opens the episode read-only.

use super::{Nav, VERSION, encode_component, render};
use crate::domain::browse::{EpisodeFacts, EpisodeState, Filter, SORT_KEYS};
use crate::domain::status::ItemStatus;
use crate::error::Error;
use crate::http::IdPath;
use crate::http::extract::PageUser;
use crate::http::pages::PageError;
use crate::state::AppState;
use crate::workflow::browse::{BrowsePage as BrowseList, list};
use askama::Template;
use axum::extract::{Query, State};
use axum::http::StatusCode;
use axum::response::Response;
use serde::Deserialize;

const PER_PAGE: usize = 50;

/// The query string: every filter, the sort and the page (empty values pass everything, as a
/// form with "any" selected sends them).
#[derive(Deserialize, Default, Clone)]
#[serde(default)]
pub struct BrowseQuery {
    batch: String,
    state: String,
    outcome: String,
    cause: String,
    flag: String,
    annotator: String,
    disagreement: String,
    q: String,
    check: String,
    sort: String,
    dir: String,
    page: Option<usize>,
}

fn some(s: &str) -> Option<String> {
    let t = s.trim();
    (!t.is_empty()).then(|| t.to_owned())
}

/// One of `allowed`, or a 422 naming the parameter and what it takes.
fn one_of(field: &str, value: &str, allowed: &[&str]) -> Result<Option<String>, Error> {
    match some(value) {
        Some(v) if !allowed.contains(&v.as_str()) => {
            Err(Error::invalid(field, format!("{v:?} is not one of {}", allowed.join(", "))))
        }
        other => Ok(other),
    }
}

impl BrowseQuery {
    fn filter(&self) -> Result<Filter, Error> {
        let states: Vec<&str> = EpisodeState::ALL.iter().map(|s| s.as_str()).collect();
        let state = one_of("state", &self.state, &states)?
            .and_then(|s| EpisodeState::ALL.into_iter().find(|x| x.as_str() == s));
        Ok(Filter {
            batch: some(&self.batch),
            state,
            outcome: one_of("outcome", &self.outcome, &["success", "failure"])?.map(|o| o == "success"),
            cause: some(&self.cause),
            flag: one_of("flag", &self.flag, &["skipped", "excluded", "any"])?,
            annotator: some(&self.annotator),
            disagreement: one_of("disagreement", &self.disagreement, &["open", "resolved", "any"])?,
            text: some(&self.q),
            check: some(&self.check),
        })
    }

    /// This query as a URL's query string, with `sort`/`dir`/`page` replaced.
    fn with(&self, sort: &str, dir: &str, page: usize) -> String {
        let pairs = [
            ("batch", self.batch.as_str()),
            ("state", &self.state),
            ("outcome", &self.outcome),
            ("cause", &self.cause),
            ("flag", &self.flag),
            ("annotator", &self.annotator),
            ("disagreement", &self.disagreement),
            ("q", &self.q),
            ("check", &self.check),
            ("sort", sort),
            ("dir", dir),
        ];
        let mut out: Vec<String> =
            pairs.iter().filter(|(_, v)| !v.is_empty()).map(|(k, v)| format!("{k}={}", encode_component(v))).collect();
        if page > 1 {
            out.push(format!("page={page}"));
        }
        out.join("&")
    }
}

/// A column header: its label and the link that sorts by it (the other way when it is the
/// current sort).
struct Column {
    label: &'static str,
    href: String,
    /// `ascending`/`descending` on the current sort column (aria-sort), else empty.
    aria: &'static str,
}

struct Row {
    id: i64,
    source: String,
    batch: String,
    batch_href: String,
    frames: i64,
    length: String,
    state: &'static str,
    state_key: &'static str,
    annotators: String,
    annotations: usize,
    outcome: &'static str,
    causes: String,
    item: &'static str,
    flags: Vec<String>,
    prelabel: String,
}

impl Row {
    fn of(e: &EpisodeFacts) -> Row {
        Row {
            id: e.id,
            source: e.source_name.clone(),
            batch: e.batch.clone(),
            batch_href: format!("?batch={}", encode_component(&e.batch)),
            frames: e.frame_count,
            length: format!("{:.1} s", e.duration_ns as f64 / 1e9),
            state: e.state().label(),
            state_key: e.state().as_str(),
            annotators: e.annotators.join(", "),
            annotations: e.annotations,
            outcome: match e.outcome {
                Some(true) => "success",
                Some(false) => "failure",
                None if e.annotations > 1 => "mixed",
                None => "",
            },
            causes: e.causes.join(", "),
            item: match e.item {
                Some(ItemStatus::Open) => "open",
                Some(ItemStatus::Resolved) => "resolved",
                None => "",
            },
            flags: flags(e),
            prelabel: prelabel_text(e),
        }
    }
}

/// The episode's flags in words ("skipped by ann: camera dead").
pub fn flags(e: &EpisodeFacts) -> Vec<String> {
    let mut out = Vec::new();
    if let Some(s) = &e.skipped {
        out.push(format!("skipped by {s}"));
    }
    if let Some(x) = &e.excluded {
        out.push(format!("excluded by {x}"));
    }
    for (code, n) in &e.checks {
        out.push(if *n == 1 { code.replace('_', " ") } else { format!("{} ×{n}", code.replace('_', " ")) });
    }
    out
}

/// The most confident pre-label in words ("clf: success, 0.93").
pub fn prelabel_text(e: &EpisodeFacts) -> String {
    e.prelabel.as_ref().map_or_else(String::new, |(source, success, confidence)| {
        format!("{source}: {}, {confidence:.2}", if *success { "success" } else { "failure" })
    })
}

#[derive(Template)]
#[template(path = "episodes.html")]
struct BrowsePage {
    nav: Option<Nav>,
    section: &'static str,
    version: &'static str,
    project: crate::domain::Project,
    q: BrowseQuery,
    batches: Vec<(i64, String)>,
    states: Vec<(&'static str, &'static str)>,
    causes: Vec<String>,
    annotators: Vec<String>,
    checks: Vec<String>,
    columns: Vec<Column>,
    rows: Vec<Row>,
    total: usize,
    all: usize,
    first: usize,
    page: usize,
    pages: usize,
    prev_href: Option<String>,
    next_href: Option<String>,
}

/// `GET /projects/{id}/episodes`.
pub async fn show(
    State(state): State<AppState>,
    PageUser(user): PageUser,
    IdPath(id): IdPath,
    Query(q): Query<BrowseQuery>,
) -> Result<Response, PageError> {
    let filter = q.filter()?;
    let sort = one_of("sort", &q.sort, &SORT_KEYS)?.unwrap_or_else(|| "id".to_owned());
    let desc = one_of("dir", &q.dir, &["asc", "desc"])?.as_deref() == Some("desc");
    let (project, found) = list(&state, &user, id, &filter, (&sort, desc), q.page.unwrap_or(1), PER_PAGE).await?;
    let BrowseList { rows: shown, total, page, options } = found;
    let pages = total.div_ceil(PER_PAGE).max(1);
    let dir = if desc { "desc" } else { "asc" };
    let labels = [
        ("id", "#"),
        ("source", "Source"),
        ("batch", "Batch"),
        ("frames", "Frames"),
        ("state", "State"),
        ("annotations", "Annotations"),
        ("confidence", "Pre-label"),
    ];
    let columns = labels
        .iter()
        .map(|&(key, label)| {
            let current = key == sort;
            let next_dir = if current && !desc { "desc" } else { "asc" };
            let aria = match (current, desc) {
                (false, _) => "",
                (true, false) => "ascending",
                (true, true) => "descending",
            };
            Column { label, href: format!("?{}", q.with(key, next_dir, 1)), aria }
        })
        .collect();
    let page_href = |p: usize| format!("?{}", q.with(&sort, dir, p));
    let body = BrowsePage {
        nav: Nav::of(&user),
        section: "projects",
        version: VERSION,
        project,
        states: EpisodeState::ALL.iter().map(|s| (s.as_str(), s.label())).collect(),
        batches: options.batches,
        causes: options.causes,
        annotators: options.annotators,
        checks: options.checks,
        columns,
        rows: shown.iter().map(Row::of).collect(),
        total,
        all: usize::try_from(options.episodes).unwrap_or(0),
        first: (page - 1) * PER_PAGE + 1,
        page,
        pages,
        prev_href: (page > 1).then(|| page_href(page - 1)),
        next_href: (page < pages).then(|| page_href(page + 1)),
        q,
    };
    Ok(render(StatusCode::OK, &body))
}
