//! The episode list filtered, sorted and paged by the database (`db/browse_query.rs`) against
//! the in-memory rules it replaced (`domain/browse.rs`: [`Filter::matches`], [`browse::sort`],
//! [`browse::page`] over every episode's facts), on a random project with every kind of fact
//! (assignments in progress and submitted, agreeing and disagreeing calls, failure causes,
//! reconciliation items open and resolved with and without a final record, open and returned
//! skips, exclusions, check findings, pre-labels with tied confidences, tier-1 routes and an
//! export), for random filters, sorts and pages, every backend.

mod common;

use common::Rng;

use cairn::db::Scope;
use cairn::domain::browse::{self, EpisodeFacts, EpisodeState, Filter, SORT_KEYS};
use cairn::domain::{Role, TaskType};
use cairn::state::AppState;
use cairn::workflow::browse::of_scope;
use serde_json::json;

const CAUSES: [&str; 3] = ["grasp", "timeout", "perception"];
const CODES: [&str; 2] = ["frozen_frames", "dropped_frames"];

fn record(rng: &mut Rng) -> (bool, String) {
    let success = rng.below(2) == 0;
    let cause = if success && rng.below(4) > 0 { serde_json::Value::Null } else { json!(rng.pick(&CAUSES)) };
    let r = json!({"success": success, "score": if success { 80 } else { 20 }, "failure_cause": cause,
        "borderline": false, "confidence": 0.8, "difficulty": 0.4, "instruction": "pick it up",
        "segments": [], "events": [], "metadata": {}});
    (success, r.to_string())
}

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

fn some<T: Clone>(rng: &mut Rng, xs: &[T]) -> Option<T> {
    (rng.below(3) == 0).then(|| rng.pick(xs).clone())
}

fn random_filter(rng: &mut Rng, users: &[String]) -> Filter {
    let s = |x: &[&str]| x.iter().map(|v| (*v).to_owned()).collect::<Vec<String>>();
    Filter {
        batch: some(rng, &s(&["b0", "b1", "b2", "none"])),
        state: some(rng, &EpisodeState::ALL),
        outcome: some(rng, &[true, false]),
        cause: some(rng, &s(&CAUSES)),
        flag: some(rng, &s(&["skipped", "excluded", "any"])),
        annotator: some(rng, users),
        disagreement: some(rng, &s(&["open", "resolved", "any"])),
        text: some(rng, &s(&["ep-1", "RED", "cup", "Ep-2", "zz"])),
        check: some(rng, &s(&["any", CODES[0], CODES[1]])),
    }
}

#[tokio::test]
async fn the_database_lists_what_the_in_memory_rules_list() {
    for db in common::backends().await {
        let backend = db.backend;
        let state = AppState::new(db.store().await, db.config()).expect("state");
        let store = &state.store;
        let now = cairn::clock::system_ms();
        let project = store.create_project("B", TaskType::PickPlace, None, now).await.expect("project");
        let pid = project.id;
        let mut rng = Rng(5);
        let mut episodes = Vec::new();
        for i in 0..36 {
            let batch = format!("b{}", rng.below(3));
            let key = format!("{}-{}-{i}", if i % 2 == 0 { "Ep" } else { "ep" }, rng.below(3));
            episodes.push(common::insert_episode(store, pid, &batch, &key, 10 + rng.below(4) as u64).await);
        }
        for id in &episodes {
            let task = ["'Pick the RED cup'", "'place cup'", "null"][rng.below(3) as usize];
            exec(&db, &format!("update episodes set task = {task} where id = {id}")).await;
        }
        let mut users = Vec::new();
        let mut names = Vec::new();
        for i in 0..3 {
            let name = format!("b-u{i}");
            users.push(common::user(store, &name, Role::Annotator).await.id);
            names.push(name);
        }
        names.push("nobody".to_owned());
        let mut skips = 0;
        for step in 0..70 {
            let user = *rng.pick(&users);
            let Some(a) = store.next_assignment_with(pid, user, 2, now + step).await.expect("next") else { continue };
            match rng.below(5) {
                0 => {}
                1 if skips < 4 => {
                    exec(&db, &format!("insert into episode_skips (assignment_id, project_id, episode_id, user_id, reason, created_ms, returned_ms) \
                        values ({}, {pid}, {}, {user}, 'camera dead', {now}, {})", a.id, a.episode_id, if skips % 2 == 0 { "null".to_owned() } else { now.to_string() })).await;
                    exec(&db, &format!("update assignments set status = 'skipped' where id = {}", a.id)).await;
                    skips += 1;
                }
                _ => {
                    let (success, text) = record(&mut rng);
                    store.submit(&a, &text, success, "[]", 1, now + step).await.expect("submit");
                }
            }
        }
        exec(&db, &format!("insert into exports (project_id, created_ms, format, options, state) values ({pid}, {now}, 'jsonl', '{{}}', 'done')")).await;
        for (i, id) in episodes.iter().enumerate() {
            let roll = rng.below(10);
            if roll < 3 {
                let (status, rec) = match rng.below(3) {
                    0 => ("open", "null".to_owned()),
                    1 => ("resolved", format!("'{}'", record(&mut rng).1)),
                    _ => ("resolved", "null".to_owned()),
                };
                exec(&db, &format!("insert into reconciliations (project_id, episode_id, reasons, status, final_record, created_ms) \
                    values ({pid}, {id}, '[]', '{status}', {rec}, {now})")).await;
            }
            if rng.below(6) == 0 {
                let by = if rng.below(2) == 0 { users[0].to_string() } else { "null".to_owned() };
                exec(&db, &format!("insert into episode_exclusions (episode_id, project_id, reason, excluded_by, created_ms) values ({id}, {pid}, 'blurry', {by}, {now})")).await;
            }
            for _ in 0..rng.below(3) {
                let code = rng.pick(&CODES);
                exec(&db, &format!("insert into episode_flags (episode_id, code, severity, start_frame, end_frame, value, threshold, detail) \
                    values ({id}, '{code}', 'warn', {}, 5, 1.0, 0.5, 'x')", rng.below(5))).await;
            }
            for source in ["clf", "other"] {
                if rng.below(2) == 0 {
                    let conf = [0.5, 0.75, 0.9][rng.below(3) as usize];
                    let judges = if rng.below(4) == 0 { "false" } else { "true" };
                    exec(&db, &format!("insert into prelabels (project_id, episode_id, source, success, confidence, extra, created_ms, judges_success) \
                        values ({pid}, {id}, '{source}', {}, {conf}, '{{}}', {now}, {judges})", if rng.below(2) == 0 { "true" } else { "false" })).await;
                }
            }
            if rng.below(5) == 0 {
                let route = rng.pick(&["auto_accepted", "spot_check", "escalated"]);
                exec(&db, &format!("insert into episode_routes (episode_id, project_id, route, source, success, confidence, protocol_version, decided_ms) \
                    values ({id}, {pid}, '{route}', 'clf', true, 0.9, 1, {now})")).await;
            }
            if i % 7 == 3 {
                exec(
                    &db,
                    &format!("insert into export_episodes (export_id, episode_id) select max(id), {id} from exports"),
                )
                .await;
            }
        }

        // The reference: every episode's facts, through the in-memory rules.
        let mut all: Vec<EpisodeFacts> = Vec::new();
        for b in store.batches(pid).await.expect("batches") {
            all.extend(of_scope(&state, pid, &Scope::Batch(b.id)).await.expect("facts"));
        }
        all.sort_by_key(|f| f.id);
        assert_eq!(all.len(), episodes.len(), "{backend}");
        let states: std::collections::BTreeSet<_> = all.iter().map(EpisodeFacts::state).collect();
        assert!(states.len() >= 4, "{backend}: the data reaches most states: {states:?}");
        assert!(all.iter().any(|f| f.outcome.is_none() && f.annotations > 1), "{backend}: a mixed call");

        // The filter form's choices.
        let options = store.browse_options(pid).await.expect("options");
        let mut causes: Vec<String> = all.iter().flat_map(|e| e.causes.clone()).collect();
        causes.sort();
        causes.dedup();
        let mut annotators: Vec<String> = all.iter().flat_map(|e| e.annotators.clone()).collect();
        annotators.sort();
        annotators.dedup();
        let mut checks: Vec<String> = all.iter().flat_map(|e| e.checks.iter().map(|(c, _)| c.clone())).collect();
        checks.sort();
        checks.dedup();
        let mut batches: Vec<(i64, String)> = all.iter().map(|e| (e.batch_id, e.batch.clone())).collect();
        batches.sort();
        batches.dedup();
        assert_eq!(
            (options.causes, options.annotators, options.checks, options.batches, options.episodes),
            (causes, annotators, checks, batches, all.len() as i64),
            "{backend}: options"
        );

        let mut nonempty = 0;
        for round in 0..300 {
            let filter = if round < 20 { Filter::default() } else { random_filter(&mut rng, &names) };
            let key = *rng.pick(&SORT_KEYS);
            let desc = rng.below(2) == 0;
            let per_page = 1 + rng.below(8) as usize;
            let page = if rng.below(2) == 0 { 1 } else { 1 + rng.below(5) as usize };
            let mut rows: Vec<EpisodeFacts> = all.iter().filter(|e| filter.matches(e)).cloned().collect();
            browse::sort(&mut rows, key, desc);
            let (expected, total) = browse::page(rows, page, per_page);
            let count = store.browse_count(pid, &filter).await.expect("count");
            let ids = store
                .browse_page(pid, &filter, key, desc, per_page as i64, ((page - 1) * per_page) as i64)
                .await
                .expect("page");
            let want: Vec<i64> = expected.iter().map(|e| e.id).collect();
            assert_eq!(
                (count as usize, &ids),
                (total, &want),
                "{backend} round {round}: {filter:?} by {key} desc {desc}"
            );
            nonempty += usize::from(!ids.is_empty());
            // The page's facts, read for its ids alone, are the reference's.
            let shown = of_scope(&state, pid, &Scope::Episodes(ids.clone())).await.expect("page facts");
            let mut want_facts = expected.clone();
            want_facts.sort_by_key(|f| f.id);
            assert_eq!(format!("{shown:?}"), format!("{want_facts:?}"), "{backend} round {round}: facts");
        }
        assert!(nonempty > 80, "{backend}: {nonempty} rounds found something");
    }
}
