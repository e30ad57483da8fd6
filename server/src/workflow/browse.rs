//! The episode browser's read model: episodes of a project with who holds them, what their
//! annotations say, their reconciliation item, flags, pre-label, tier-1 route and whether an
//! export included them. The list is filtered, sorted and paged by the database
//! (`db/browse_query.rs`); the facts are read for the episodes shown alone ([`facts`] of a
//! [`Scope`]). Reviewers and leads only: it shows every annotator's labels.

use crate::auth::CurrentUser;
use crate::authz::{self, ProjectAction};
use crate::db::{BrowseOptions, Scope};
use crate::domain::Project;
use crate::domain::browse::{EpisodeFacts, Filter};
use crate::domain::status::AssignmentStatus;
use crate::domain::tier1::Route;
use crate::error::Result;
use crate::state::AppState;
use std::collections::{BTreeMap, BTreeSet};

/// One page of the list: its episodes in order, how many matched, and the page shown.
pub struct BrowsePage {
    pub rows: Vec<EpisodeFacts>,
    pub total: usize,
    /// The page shown (from 1; past the last, the last).
    pub page: usize,
    /// The filter form's choices and the project's episode count.
    pub options: BrowseOptions,
}

/// Page `page` (from 1, clamped to the pages there are) of `per_page` of the project's
/// episodes passing `filter`, sorted by `key` (ties by id), descending when `desc`.
pub async fn list(
    state: &AppState,
    user: &CurrentUser,
    project_id: i64,
    filter: &Filter,
    (key, desc): (&str, bool),
    page: usize,
    per_page: usize,
) -> Result<(Project, BrowsePage)> {
    let project = authz::project(state, user, project_id, ProjectAction::Reconcile).await?;
    let store = &state.store;
    let options = store.browse_options(project.id).await?;
    let total = usize::try_from(store.browse_count(project.id, filter).await?).unwrap_or(0);
    let pages = total.div_ceil(per_page).max(1);
    let page = page.clamp(1, pages);
    let (limit, offset) =
        (i64::try_from(per_page).unwrap_or(i64::MAX), i64::try_from((page - 1) * per_page).unwrap_or(0));
    let ids = store.browse_page(project.id, filter, key, desc, limit, offset).await?;
    let mut by_id: BTreeMap<i64, EpisodeFacts> =
        of_scope(state, project.id, &Scope::Episodes(ids.clone())).await?.into_iter().map(|f| (f.id, f)).collect();
    let rows = ids.iter().filter_map(|id| by_id.remove(id)).collect();
    Ok((project, BrowsePage { rows, total, page, options }))
}

/// The facts of the episodes of `scope`, by id, and the project.
pub async fn facts(
    state: &AppState,
    user: &CurrentUser,
    project_id: i64,
    scope: &Scope,
) -> Result<(Project, Vec<EpisodeFacts>)> {
    let project = authz::project(state, user, project_id, ProjectAction::Reconcile).await?;
    let rows = of_scope(state, project.id, scope).await?;
    Ok((project, rows))
}

/// The facts of the episodes of `scope`, by id (the caller is authorized).
pub async fn of_scope(state: &AppState, project_id: i64, scope: &Scope) -> Result<Vec<EpisodeFacts>> {
    let store = &state.store;
    let mut by_id: BTreeMap<i64, EpisodeFacts> = store
        .browse_episodes(project_id, scope)
        .await?
        .into_iter()
        .map(|e| {
            let f = EpisodeFacts {
                id: e.id,
                source_name: e.source_name,
                batch_id: e.batch_id,
                batch: e.batch,
                frame_count: e.frame_count,
                duration_ns: e.duration_ns,
                task: e.task,
                ..EpisodeFacts::default()
            };
            (e.id, f)
        })
        .collect();
    for a in store.browse_assignments(project_id, scope).await? {
        if let Some(f) = by_id.get_mut(&a.episode_id) {
            if !f.annotators.contains(&a.username) {
                f.annotators.push(a.username);
            }
            f.in_progress += usize::from(a.status == AssignmentStatus::InProgress);
        }
    }
    let mut calls: BTreeMap<i64, BTreeSet<bool>> = BTreeMap::new();
    for n in store.browse_annotations(project_id, scope).await? {
        let Some(f) = by_id.get_mut(&n.episode_id) else { continue };
        let r = n.record.into_inner();
        f.annotations += 1;
        calls.entry(n.episode_id).or_default().insert(r.success);
        add_cause(f, r.failure_cause);
    }
    for (id, set) in calls {
        if let (Some(f), [one]) = (by_id.get_mut(&id), set.into_iter().collect::<Vec<_>>().as_slice()) {
            f.outcome = Some(*one);
        }
    }
    for item in store.browse_items(project_id, scope).await? {
        let Some(f) = by_id.get_mut(&item.episode_id) else { continue };
        f.item = Some(item.status);
        // The reviewer's decision is the episode's call, whatever the annotators said.
        if let Some(rec) = item.final_record.as_ref().map(|j| &j.0) {
            f.outcome = rec.get("success").and_then(serde_json::Value::as_bool).or(f.outcome);
            add_cause(f, rec.get("failure_cause").and_then(|c| c.as_str()).map(str::to_owned));
        }
    }
    let marks = store.browse_marks(project_id, scope).await?;
    for (id, username, reason) in marks.skips {
        if let Some(f) = by_id.get_mut(&id) {
            f.skipped = Some(format!("{username}: {reason}"));
        }
    }
    for (id, reason, who) in marks.exclusions {
        if let Some(f) = by_id.get_mut(&id) {
            f.excluded = Some(match who {
                Some(w) => format!("{w}: {reason}"),
                None => reason,
            });
        }
    }
    for p in store.browse_prelabels(project_id, scope).await? {
        if let Some(f) = by_id.get_mut(&p.episode_id) {
            f.prelabel = Some((p.source, p.success, p.confidence));
        }
    }
    for (id, route) in marks.routes {
        if let (Some(f), Ok(route)) = (by_id.get_mut(&id), Route::try_from(route)) {
            f.route = Some(route);
        }
    }
    for (id, code) in marks.flags {
        if let Some(f) = by_id.get_mut(&id) {
            match f.checks.iter_mut().find(|(c, _)| *c == code) {
                Some((_, n)) => *n += 1,
                None => f.checks.push((code, 1)),
            }
        }
    }
    for id in marks.exported {
        if let Some(f) = by_id.get_mut(&id) {
            f.exported = true;
        }
    }
    Ok(by_id.into_values().collect())
}

fn add_cause(f: &mut EpisodeFacts, cause: Option<String>) {
    if let Some(c) = cause.filter(|c| !f.causes.contains(c)) {
        f.causes.push(c);
    }
}
