//! The remembered batch agreement (`state/agreement_cache.rs`) on every backend: an export
//! plan's readiness equals the full recomputation (the agreement report's path, which reads
//! the whole project and never consults the cache) on random annotations, before and after
//! each kind of change to a batch: new submits, a send-back that deletes an annotation and its
//! resubmission. A planted entry proves the cache is consulted while nothing changed, and
//! that any change makes the plan measure again.

mod common;

use cairn::domain::Role;
use cairn::domain::batch_agreement::Thresholds;
use cairn::state::AppState;
use cairn::workflow::export::{BatchPlan, readiness};
use common::TestApp;
use rand::{Rng, SeedableRng};
use serde_json::{Value, json};
use std::sync::Arc;

fn record(rng: &mut impl Rng) -> Value {
    let success = rng.gen_bool(0.7);
    let cut = rng.gen_range(5..25);
    json!({"success": success, "score": if success { rng.gen_range(60..=100) } else { rng.gen_range(0..40) },
        "failure_cause": if success { Value::Null } else { json!("grasp") }, "borderline": false,
        "confidence": 0.8, "difficulty": 0.4, "instruction": format!("pick up cube {}", rng.gen_range(0..4)),
        "segments": [{"phase": "reach", "start_frame": 0, "end_frame": cut, "arm": null},
                     {"phase": "grasp", "start_frame": cut, "end_frame": 30, "arm": null}],
        "events": [{"type": "first_contact", "frame": cut + rng.gen_range(0..4), "arm": null}], "metadata": {}})
}

/// The next assignment of `user`, submitted with a random record a second later; returns
/// its episode.
async fn submit(store: &cairn::db::Store, project: i64, user: i64, rng: &mut impl Rng, now: &mut i64) -> i64 {
    let a = store.next_assignment_with(project, user, 2, *now).await.expect("next").expect("work");
    *now += 1_000;
    store.submit(&a, &record(rng).to_string(), true, "[]", 1, *now).await.expect("submit");
    a.episode_id
}

/// Readiness as the plan computes it (through the cache) and as the full report gives it.
async fn both(state: &AppState, project: &cairn::domain::Project) -> (Vec<BatchPlan>, Vec<BatchPlan>) {
    let protocol = state.store.current_protocol(project.id, project.task_type, 0).await.expect("protocol").protocol;
    let cached = readiness(state, project, &protocol, None).await.expect("plan readiness");
    let report = cairn::workflow::agreement::compute(state, project).await.expect("report");
    let full = readiness(state, project, &protocol, Some(&report)).await.expect("full readiness");
    (cached, full)
}

fn same(a: &[BatchPlan], b: &[BatchPlan], when: &str) {
    let a = serde_json::to_value(a).expect("json");
    let b = serde_json::to_value(b).expect("json");
    assert_eq!(a, b, "{when}: the remembered agreement differs from the full recomputation");
}

#[tokio::test]
async fn remembered_agreement_equals_the_full_recomputation_after_every_change() {
    for db in common::backends().await {
        let app = TestApp::new(db).await;
        let (state, store) = (app.state.clone(), app.state.store.clone());
        let (ann, bob, rev) = (
            app.user("ann", Role::Annotator).await,
            app.user("bob", Role::Annotator).await,
            app.user("rev", Role::Reviewer).await,
        );
        let p = store.create_project("P", cairn::domain::TaskType::PickPlace, None, 0).await.expect("p");
        for u in [ann.id, bob.id, rev.id] {
            store.add_member(p.id, u, 0).await.expect("member");
        }
        let mut rng = rand::rngs::StdRng::seed_from_u64(17);
        let mut now = 1_000;
        for batch in ["b1", "b2"] {
            common::insert_episodes(&store, p.id, batch, 12, 30).await;
        }
        // Both annotators label 20 of the 24 episodes each: most get two labels.
        for _ in 0..20 {
            submit(&store, p.id, ann.id, &mut rng, &mut now).await;
            submit(&store, p.id, bob.id, &mut rng, &mut now).await;
        }
        let (cached, full) = both(&state, &p).await;
        same(&cached, &full, "first plan");
        assert!(
            cached.iter().any(|b| b.agreement.iter().any(|t| t.value.is_some())),
            "agreement was measured on doubly labelled episodes"
        );

        // While nothing changes the plan reads the cache: a planted (empty) entry is what it
        // returns. After each change, the changed batch is measured again and equals the full
        // recomputation, while the unchanged one still returns its planted entry.
        let protocol = store.current_protocol(p.id, p.task_type, 0).await.expect("protocol").protocol;
        let thresholds = Thresholds::from(protocol.thresholds);
        let plant = async || {
            let fingerprints = store.batch_fingerprints(p.id).await.expect("fingerprints");
            assert_eq!(fingerprints.len(), 2, "both batches have annotations");
            for (batch, fp) in &fingerprints {
                state.agreement.put(*batch, *fp, &thresholds, Arc::new(Vec::new()));
            }
        };
        let check = async |changed: i64, when: &str| {
            let (cached, full) = both(&state, &p).await;
            for (c, f) in cached.iter().zip(&full) {
                if c.id == changed {
                    same(std::slice::from_ref(c), std::slice::from_ref(f), when);
                    assert!(!c.agreement.is_empty(), "{when}: the changed batch was measured again");
                } else {
                    assert!(c.agreement.is_empty(), "{when}: the unchanged batch {} came from the cache", c.name);
                }
            }
        };
        plant().await;
        let planted = readiness(&state, &p, &protocol, None).await.expect("readiness");
        assert!(planted.iter().all(|b| b.agreement.is_empty()), "unchanged batches are read from the cache");

        // New submits.
        plant().await;
        let episode = submit(&store, p.id, ann.id, &mut rng, &mut now).await;
        let batch_of = |episode: i64| {
            let store = store.clone();
            async move { store.episode(episode).await.expect("episode").episode.batch_id }
        };
        check(batch_of(episode).await, "after a submit").await;

        // A send-back deletes bob's annotation of a doubly labelled episode; then he submits
        // a new record for it.
        let episode = doubly_labelled(&store, p.id, &[ann.id, bob.id]).await;
        store.open_reconciliation(p.id, episode, "[]", now).await.expect("open");
        let item = store.reconciliations(p.id).await.expect("items").into_iter().find(|i| i.episode_id == episode);
        let item = item.expect("the item");
        plant().await;
        now += 1_000;
        store.send_back(item.id, episode, bob.id, rev.id, "look again", now).await.expect("send back");
        check(batch_of(episode).await, "after a send-back").await;
        plant().await;
        let again = store.next_assignment_with(p.id, bob.id, 2, now).await.expect("next").expect("the sent-back one");
        assert_eq!(again.episode_id, episode);
        now += 1_000;
        store.submit(&again, &record(&mut rng).to_string(), true, "[]", 1, now).await.expect("resubmit");
        check(batch_of(episode).await, "after the resubmission").await;
    }
}

/// An episode of the project that every one of `users` has annotated.
async fn doubly_labelled(store: &cairn::db::Store, project: i64, users: &[i64]) -> i64 {
    for b in store.batches(project).await.expect("batches") {
        for id in store.batch_episode_ids(b.id).await.expect("ids") {
            let by: Vec<i64> =
                store.episode_annotations(id).await.expect("annotations").iter().map(|a| a.user_id).collect();
            if users.iter().all(|u| by.contains(u)) {
                return id;
            }
        }
    }
    panic!("no episode annotated by {users:?}");
}
