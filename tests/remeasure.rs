//! The incremental re-measure after a submit (`workflow/remeasure.rs`) against the full one, on
//! random submits and send-backs spread over two instances sharing one database (each keeps its
//! own parts), every backend. After every submit's re-measure, a third instance re-measures
//! the batch in full: it must find nothing left to do (no reconciliation item to open, no halt
//! to make), and the measurement the re-measuring instance remembered for the batch must be
//! the full measurement of the batch's annotations as stored.

mod common;

use common::Rng;

use cairn::db::{NewEpisode, Store};
use cairn::domain::batch_agreement::{self, Thresholds};
use cairn::domain::{Role, TaskType};
use cairn::ingest::manifest::Manifest;
use cairn::state::AppState;
use serde_json::json;

const FRAMES: i64 = 40;

/// A record that mostly agrees with the others (so that batches measure for a while before a
/// halt), with segment boundaries and events that sometimes fall outside the tolerances.
fn record(rng: &mut Rng) -> (bool, String) {
    let success = rng.below(10) > 0;
    let cut = 10 + rng.below(12);
    let r = json!({"success": success, "score": if success { 60 + 20 * rng.below(3) } else { 20 },
        "failure_cause": if success { serde_json::Value::Null } else { json!("grasp") },
        "borderline": false, "confidence": 0.8, "difficulty": 0.4,
        "instruction": format!("pick up the red cube number {} and place it", rng.below(6)),
        "segments": [{"phase": "reach", "start_frame": 0, "end_frame": cut}, {"phase": "grasp", "start_frame": cut, "end_frame": FRAMES}],
        "events": [{"type": "first_contact", "frame": cut + rng.below(9)}], "metadata": {}});
    (success, r.to_string())
}

/// One statement with one id, on a connection of its own.
async fn exec(db: &common::TestDb, sql: &str, id: i64) {
    if db.backend == "sqlite" {
        let pool = sqlx::SqlitePool::connect(&db.url).await.expect("sqlite");
        sqlx::query(sql).bind(id).execute(&pool).await.expect(sql);
        pool.close().await;
    } else {
        let pool = sqlx::PgPool::connect(&db.url).await.expect("postgres");
        sqlx::query(sql).bind(id).execute(&pool).await.expect(sql);
        pool.close().await;
    }
}

async fn items_and_holds(store: &Store, batch: i64) -> (Vec<i64>, usize) {
    let mut items = store.reconciliation_episodes(batch).await.expect("items");
    items.sort_unstable();
    (items, store.batch_holds(batch).await.expect("holds").len())
}

#[tokio::test]
async fn the_incremental_re_measure_leaves_nothing_for_a_full_one() {
    for db in common::backends().await {
        let backend = db.backend;
        let instances = [
            AppState::new(db.store().await, db.config()).expect("a"),
            AppState::new(db.store().await, db.config()).expect("b"),
        ];
        let full = AppState::new(db.store().await, db.config()).expect("c");
        let store = &instances[0].store;
        let now = cairn::clock::system_ms();
        let project = store.create_project("R", TaskType::PickPlace, None, now).await.expect("project");
        let m = Manifest::synthetic(FRAMES as u64);
        for i in 0..16 {
            let key = format!("r{i}");
            let batch = format!("b{}", i % 2);
            store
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
        }
        let mut users = Vec::new();
        for i in 0..4 {
            users.push(common::user(store, &format!("r-u{i}"), Role::Annotator).await.id);
        }
        let current = store.current_protocol(project.id, project.task_type, now).await.expect("protocol");
        let t = Thresholds::from(current.protocol.thresholds);
        let mut rng = Rng(7);
        let (mut submits, mut send_backs) = (0, 0);
        for step in 0..90 {
            let t_ms = now + step;
            if rng.below(6) == 0 {
                // A send-back, as the reviewer's does it: the annotation goes, the assignment is
                // back in progress, an open item of the episode closes. No re-measure follows.
                let ids: Vec<(i64, i64)> = store
                    .project_annotations(project.id)
                    .await
                    .expect("annotations")
                    .iter()
                    .map(|a| (a.annotation_id, a.episode_id))
                    .collect();
                if ids.is_empty() {
                    continue;
                }
                let (id, episode) = ids[rng.below(ids.len() as u64) as usize];
                exec(&db, "delete from reconciliations where episode_id = $1 and status = 'open'", episode).await;
                exec(&db, "update assignments set status = 'in_progress' where id = (select assignment_id from annotations where id = $1)", id).await;
                exec(&db, "delete from annotations where id = $1", id).await;
                send_backs += 1;
                continue;
            }
            let user = users[rng.below(users.len() as u64) as usize];
            let overlap = if rng.below(5) == 0 { 3 } else { 2 };
            let Some(a) = store.next_assignment_with(project.id, user, overlap, t_ms).await.expect("next") else {
                continue;
            };
            let (success, text) = record(&mut rng);
            store.submit(&a, &text, success, "[]", current.version, t_ms).await.expect("submit");
            submits += 1;
            let at = &instances[rng.below(2) as usize];
            let batch = store.episode(a.episode_id).await.expect("episode").episode.batch_id;
            cairn::workflow::remeasure::after_submit(at, project.id, batch, current.version, &current.protocol)
                .await
                .expect("incremental re-measure");
            let before = items_and_holds(store, batch).await;
            // What the instance remembered is the full measurement of the stored annotations.
            let prints = store.batch_fingerprints(project.id).await.expect("prints");
            let print = prints.iter().find(|(b, _)| *b == batch).map(|(_, f)| *f).expect("a print");
            let rows = store.batch_annotations(batch).await.expect("rows");
            let grouped = cairn::workflow::group(&rows, |_| true);
            let items: Vec<_> = grouped.into_values().next().expect("rows").into_values().collect();
            if before.1 == 0 {
                let kept =
                    at.agreement.get(batch, print, &t).unwrap_or_else(|| panic!("{backend} step {step}: nothing kept"));
                assert_eq!(*kept, batch_agreement::batch(&items, &t), "{backend} step {step}: kept measurement");
            }
            cairn::workflow::submit::remeasure(&full, project.id, batch, current.version, &current.protocol)
                .await
                .expect("full re-measure");
            assert_eq!(
                items_and_holds(store, batch).await,
                before,
                "{backend} step {step}: the full re-measure found work"
            );
        }
        assert!(submits > 40 && send_backs > 5, "{backend}: {submits} submits, {send_backs} send-backs");
        let items = store.reconciliations(project.id).await.expect("items").len();
        assert!(items > 0, "{backend}: the random labels disagree somewhere");
    }
}
