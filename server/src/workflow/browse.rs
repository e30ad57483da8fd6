//! The episode browser's read model: every episode of a project with who holds it, what its
//! annotations say, its reconciliation item, flags, pre-label, tier-1 route and whether an
//! export included it (`domain::browse` filters, sorts and pages it). Reviewers and leads only:
//! it shows every annotator's labels.

use crate::auth::CurrentUser;
use crate::authz::{self, ProjectAction};
use crate::domain::Project;
use crate::domain::browse::EpisodeFacts;
use crate::domain::status::AssignmentStatus;
use crate::error::Result;
use crate::state::AppState;
use std::collections::{BTreeMap, BTreeSet};

/// Every episode of the project with its facts, by id, and the project.
pub async fn facts(state: &AppState, user: &CurrentUser, project_id: i64) -> Result<(Project, Vec<EpisodeFacts>)> {
    let project = authz::project(state, user, project_id, ProjectAction::Reconcile).await?;
    let store = &state.store;
    let mut by_id: BTreeMap<i64, EpisodeFacts> = store
        .browse_episodes(project.id)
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
    for a in store.browse_assignments(project.id).await? {
        if let Some(f) = by_id.get_mut(&a.episode_id) {
            if !f.annotators.contains(&a.username) {
                f.annotators.push(a.username);
            }
            f.in_progress += usize::from(a.status == AssignmentStatus::InProgress);
        }
    }
    let mut calls: BTreeMap<i64, BTreeSet<bool>> = BTreeMap::new();
    for n in store.browse_annotations(project.id).await? {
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
    for item in store.reconciliations(project.id).await? {
        let Some(f) = by_id.get_mut(&item.episode_id) else { continue };
        f.item = Some(item.status);
        // The reviewer's decision is the episode's call, whatever the annotators said.
        if let Some(rec) = item.final_record.as_ref().map(|j| &j.0) {
            f.outcome = rec.get("success").and_then(serde_json::Value::as_bool).or(f.outcome);
            add_cause(f, rec.get("failure_cause").and_then(|c| c.as_str()).map(str::to_owned));
        }
    }
    for s in store.open_skips(project.id).await? {
        if let Some(f) = by_id.get_mut(&s.episode_id) {
            f.skipped = Some(format!("{}: {}", s.username, s.reason));
        }
    }
    for (id, reason, who) in store.exclusions(project.id).await? {
        if let Some(f) = by_id.get_mut(&id) {
            f.excluded = Some(match who {
                Some(w) => format!("{w}: {reason}"),
                None => reason,
            });
        }
    }
    for p in store.browse_prelabels(project.id).await? {
        if let Some(f) = by_id.get_mut(&p.episode_id) {
            f.prelabel = Some((p.source, p.success, p.confidence));
        }
    }
    for r in store.project_routes(project.id).await? {
        if let Some(f) = by_id.get_mut(&r.episode_id) {
            f.route = Some(r.route);
        }
    }
    for flag in store.project_flags(project.id, None, None, None).await? {
        if let Some(f) = by_id.get_mut(&flag.episode_id) {
            match f.checks.iter_mut().find(|(c, _)| *c == flag.code) {
                Some((_, n)) => *n += 1,
                None => f.checks.push((flag.code, 1)),
            }
        }
    }
    for id in store.exported_episodes(project.id).await? {
        if let Some(f) = by_id.get_mut(&id) {
            f.exported = true;
        }
    }
    Ok((project, by_id.into_values().collect()))
}

fn add_cause(f: &mut EpisodeFacts, cause: Option<String>) {
    if let Some(c) = cause.filter(|c| !f.causes.contains(c)) {
        f.causes.push(c);
    }
}
