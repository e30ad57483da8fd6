//! The dashboard's and the agreement report's per-batch path (`workflow/summaries.rs`, the
//! remembered agreement, the submit figures grouped in SQL) against the full recomputation
//! over every annotation and submit of the project, on random projects after random submits,
//! rejections and send-backs, every backend. The reference is the code the dashboard ran
//! before: [`agreement::report`], [`history::compute`] and [`failure_causes::distribution`] on
//! the project's annotations as one read gives them, and [`SubmissionStats::of`] on every
//! submit row.

mod common;

use common::Rng;

use cairn::db::{NewEpisode, Scope, SubmissionStats};
use cairn::domain::batch_agreement::Thresholds;
use cairn::domain::protocol::FAILURE_CAUSES;
use cairn::domain::status::AssignmentStatus;
use cairn::domain::{Role, TaskType};
use cairn::ingest::manifest::Manifest;
use cairn::state::AppState;
use cairn::workflow::{agreement, failure_causes, history, summaries};
use serde_json::json;
use std::collections::HashMap;

const FRAMES: i64 = 40;

/// A record that agrees with others often enough to give defined statistics.
fn record(rng: &mut Rng) -> (bool, String) {
    let success = rng.below(3) > 0;
    let cut = 10 + rng.below(12);
    let cause = if success { serde_json::Value::Null } else { json!(FAILURE_CAUSES[rng.below(5) as usize]) };
    let r = json!({"success": success, "score": if success { 60 + 20 * rng.below(3) } else { 20 },
        "failure_cause": cause, "borderline": false, "confidence": 0.8, "difficulty": 0.4,
        "instruction": format!("pick up the red cube number {} and place it", rng.below(4)),
        "segments": [{"phase": "reach", "start_frame": 0, "end_frame": cut}, {"phase": "grasp", "start_frame": cut, "end_frame": FRAMES}],
        "events": [{"type": "first_contact", "frame": cut + rng.below(9)}], "metadata": {}});
    (success, r.to_string())
}

/// Failed gate verdicts as the submit stores them.
fn gates(rng: &mut Rng) -> String {
    let codes = ["view_coverage", "speed_run", "missing_phase"];
    let verdicts: Vec<serde_json::Value> = (0..rng.below(4))
        .map(|_| json!({"code": codes[rng.below(3) as usize], "passed": rng.below(2) == 0, "detail": ""}))
        .collect();
    serde_json::Value::Array(verdicts).to_string()
}

/// One statement without parameters, on a connection of its own.
async fn exec(db: &common::TestDb, sql: &str) {
    if db.backend == "sqlite" {
        let pool = sqlx::SqlitePool::connect(&db.url).await.expect("sqlite");
        sqlx::query(sql).execute(&pool).await.expect(sql);
        pool.close().await;
    } else {
        let pool = sqlx::PgPool::connect(&db.url).await.expect("postgres");
        sqlx::query(sql).execute(&pool).await.expect(sql);
        pool.close().await;
    }
}

#[tokio::test]
async fn per_batch_summaries_equal_the_full_recomputation() {
    for db in common::backends().await {
        let backend = db.backend;
        let state = AppState::new(db.store().await, db.config()).expect("state");
        let store = &state.store;
        let now = cairn::clock::system_ms();
        let project = store.create_project("S", TaskType::PickPlace, None, now).await.expect("project");
        let m = Manifest::synthetic(FRAMES as u64);
        let mut episodes = Vec::new();
        for i in 0..24 {
            let key = format!("s{i}");
            let batch = format!("b{}", i % 3);
            let id = store
                .insert_episode(&NewEpisode {
                    project_id: project.id,
                    batch: &batch,
                    content_hash: &key,
                    media_key: &key,
                    source_name: &key,
                    source_bytes: 1,
                    created_by: None,
                    manifest: &m,
                    now_ms: now,
                })
                .await
                .expect("episode");
            episodes.push(id);
        }
        // Operators on most episodes (two per batch), none on some.
        for (i, id) in episodes.iter().enumerate() {
            if i % 5 != 0 {
                exec(&db, &format!("update episodes set operator = 'op{}' where id = {id}", i % 4)).await;
            }
        }
        let mut users = Vec::new();
        for i in 0..4 {
            users.push(common::user(store, &format!("s-u{i}"), Role::Annotator).await.id);
        }
        let current = store.current_protocol(project.id, project.task_type, now).await.expect("protocol");
        let t = Thresholds::from(current.protocol.thresholds);
        let mut rng = Rng(11);
        let (mut submits, mut rejects, mut send_backs, mut compared, mut skips) = (0, 0, 0, 0, 0);
        for step in 0..120 {
            let t_ms = now + step * 7;
            let roll = rng.below(8);
            if roll == 0 {
                let ids: Vec<i64> = store
                    .project_annotations(project.id)
                    .await
                    .expect("annotations")
                    .iter()
                    .map(|a| a.annotation_id)
                    .collect();
                if let Some(&id) = ids.get(rng.below(ids.len().max(1) as u64) as usize) {
                    exec(&db, &format!("update assignments set status = 'in_progress' where id = (select assignment_id from annotations where id = {id})")).await;
                    exec(&db, &format!("delete from annotations where id = {id}")).await;
                    send_backs += 1;
                }
            } else {
                let user = users[rng.below(users.len() as u64) as usize];
                let Some(a) = store.next_assignment_with(project.id, user, 2, t_ms).await.expect("next") else {
                    continue;
                };
                if rng.below(2) == 0 {
                    let active = 1000 * rng.below(90);
                    exec(&db, &format!(
                        "insert into assignment_views (assignment_id, displayed, active_ms, speeds, seeks, heartbeats, updated_ms) \
                         values ({}, '{{}}', {active}, '[]', 0, 1, {t_ms}) on conflict (assignment_id) do update set active_ms = {active}",
                        a.id
                    ))
                    .await;
                }
                if roll == 2 && rng.below(2) == 0 {
                    // Skipped: its slot is free again.
                    exec(&db, &format!("update assignments set status = 'skipped' where id = {}", a.id)).await;
                    skips += 1;
                    continue;
                }
                let (success, text) = record(&mut rng);
                if roll == 1 {
                    store.reject(&a, &text, &gates(&mut rng), current.version, t_ms).await.expect("reject");
                    rejects += 1;
                } else {
                    store.submit(&a, &text, success, &gates(&mut rng), current.version, t_ms).await.expect("submit");
                    submits += 1;
                }
            }
            if step % 3 != 0 {
                continue;
            }
            compared += 1;
            let rows = store.project_annotations(project.id).await.expect("rows");
            let holds = store.project_holds(project.id).await.expect("holds");
            let operators: HashMap<i64, String> =
                store.episode_operators(project.id).await.expect("operators").into_iter().collect();
            let full = agreement::report(&rows, t, holds.clone()).expect("full report");
            let full_history = history::compute(&rows, &t).expect("full history");
            let full_causes = failure_causes::distribution(&rows, &operators);

            let batches = summaries::of_project(&state, project.id, &t).await.expect("summaries");
            let text = |r: &agreement::ProjectAgreement| serde_json::to_string(r).expect("json");
            assert_eq!(text(&summaries::report(&batches, t, &holds)), text(&full), "{backend} step {step}: agreement");
            assert_eq!(summaries::history(&batches), full_history, "{backend} step {step}: history");
            assert_eq!(summaries::causes(&batches), full_causes, "{backend} step {step}: causes");
            let api = agreement::compute(&state, &project).await.expect("report");
            assert_eq!(text(&api), text(&full), "{backend} step {step}: the agreement report");

            // Slots still to hand out: overlap 2 on every episode (no routes, exclusions or
            // halts here) less its assignments that were not skipped, counted from the rows.
            let mut open = 0i64;
            for b in store.batches(project.id).await.expect("batches") {
                let rows = store.browse_assignments(project.id, &Scope::Batch(b.id)).await.expect("assignments");
                for e in store.batch_episode_ids(b.id).await.expect("ids") {
                    let n = rows.iter().filter(|a| a.episode_id == e && a.status != AssignmentStatus::Skipped).count();
                    open += (2 - n as i64).max(0);
                }
            }
            let slots = store.open_slots(project.id, 2).await.expect("slots");
            assert_eq!((slots.unassigned, slots.held), (open, 0), "{backend} step {step}: open slots");

            let subs = store.project_submissions(project.id).await.expect("submissions");
            let stats = store.submission_stats(project.id).await.expect("stats");
            assert_eq!(stats, SubmissionStats::of(&subs), "{backend} step {step}: submit figures");
        }
        let causes = summaries::causes(&summaries::of_project(&state, project.id, &t).await.expect("summaries"));
        assert!(
            submits > 40 && rejects > 5 && send_backs > 5 && skips > 3 && compared > 30,
            "{backend}: {submits}/{rejects}/{send_backs}/{skips}"
        );
        assert!(causes.1.len() >= 4, "{backend}: operators and the unknown one: {:?}", causes.1);
        assert!(causes.0.iter().any(|r| r.failures() > 0), "{backend}: some failures");
    }
}

/// The submit figures on a hand-made set: rates per gate count a submit once per gate, the
/// annotators' counts only the rejected submits' failures, each time, and the median is the
/// upper one (over submits: a rejected and then accepted assignment counts its time twice).
#[tokio::test]
async fn submit_figures_by_hand() {
    for db in common::backends().await {
        let backend = db.backend;
        let store = db.store().await;
        let now = cairn::clock::system_ms();
        let project = store.create_project("G", TaskType::PickPlace, None, now).await.expect("project");
        common::insert_episodes(&store, project.id, "b", 4, FRAMES as u64).await;
        let ann = common::user(&store, "g-ann", Role::Annotator).await.id;
        let fail = |c: &str| {
            format!(
                r#"[{{"code": "{c}", "passed": false, "detail": ""}}, {{"code": "{c}", "passed": false, "detail": ""}}]"#
            )
        };
        let view = |id: i64, ms: i64| {
            format!(
                "insert into assignment_views (assignment_id, displayed, active_ms, speeds, seeks, heartbeats, updated_ms) \
                 values ({id}, '{{}}', {ms}, '[]', 0, 1, {now})"
            )
        };
        let mut rng = Rng(3);
        let (success, text) = record(&mut rng);
        let a1 = store.next_assignment_with(project.id, ann, 2, now).await.expect("next").expect("one");
        exec(&db, &view(a1.id, 4000)).await;
        store.reject(&a1, &text, &fail("speed_run"), 1, now).await.expect("reject");
        store.submit(&a1, &text, success, "[]", 1, now + 1).await.expect("submit");
        let a2 = store.next_assignment_with(project.id, ann, 2, now + 2).await.expect("next").expect("two");
        assert_ne!(a1.id, a2.id);
        exec(&db, &view(a2.id, 1000)).await;
        store.submit(&a2, &text, success, &fail("view_coverage"), 1, now + 3).await.expect("submit");
        let s = store.submission_stats(project.id).await.expect("stats");
        assert_eq!((s.total, s.rejected), (3, 1), "{backend}");
        assert_eq!(s.failed_by_gate.get("speed_run"), Some(&1), "{backend}: once per submit");
        assert_eq!(s.failed_by_gate.get("view_coverage"), Some(&1), "{backend}: an accepted submit's failure too");
        let a = &s.annotators[0];
        assert_eq!((a.submits, a.rejected), (3, 1), "{backend}");
        assert_eq!(a.by_gate.get("speed_run"), Some(&2), "{backend}: each failed verdict of a rejection");
        assert_eq!(a.by_gate.get("view_coverage"), None, "{backend}: accepted submits are not rejections");
        assert_eq!(a.median_active_ms, 4000, "{backend}: the middle of 1, 4, 4 s");
    }
}
