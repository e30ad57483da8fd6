//! The annotation loop's combined reads (`db/assignment_state.rs`) against the single reads
//! they replace, on both databases: `assignment_state` is what `draft`, `annotation`, `views`,
//! `latest_submission` and `open_send_back` say, and `gate_reads` what `views`, `prelabel` and
//! `episode_route` say, at every step of an assignment's life (new, drafted, watched,
//! rejected, accepted, sent back, with and without a pre-label and a tier-1 route).

mod common;

use cairn::db::{AssignmentState, GateReads, NewPrelabel, Store};
use cairn::domain::tier1::Route;
use cairn::domain::views::Heartbeat;
use cairn::domain::{Role, TaskType};

async fn single_reads(store: &Store, id: i64) -> AssignmentState {
    AssignmentState {
        draft: store.draft(id).await.expect("draft"),
        annotation: store.annotation(id).await.expect("annotation"),
        views: store.views(id).await.expect("views"),
        latest: store.latest_submission(id).await.expect("latest"),
        send_back: store.open_send_back(id).await.expect("send-back"),
    }
}

async fn single_gate_reads(store: &Store, id: i64, episode: i64) -> GateReads {
    GateReads {
        views: store.views(id).await.expect("views"),
        prelabel_success: store.prelabel(episode).await.expect("prelabel").map(|p| p.success),
        route: store.episode_route(episode).await.expect("route").map(|r| r.route),
    }
}

async fn agree(store: &Store, backend: &str, step: &str, id: i64, episode: i64) {
    let combined = store.assignment_state(id).await.expect("state");
    assert_eq!(combined, single_reads(store, id).await, "{backend}, {step}: assignment_state");
    let gates = store.gate_reads(id, episode).await.expect("gate reads");
    assert_eq!(gates, single_gate_reads(store, id, episode).await, "{backend}, {step}: gate_reads");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn combined_reads_agree_with_the_single_reads() {
    for db in common::backends().await {
        let backend = db.backend;
        let store = db.store().await;
        let p = store.create_project("R", TaskType::PickPlace, None, 0).await.expect("project");
        let episodes = common::insert_episodes(&store, p.id, "b", 3, 30).await;
        let ann = common::user(&store, "ann", Role::Annotator).await;
        let bob = common::user(&store, "bob", Role::Annotator).await;
        let lee = common::user(&store, "lee", Role::Lead).await;

        let a = store.next_assignment_with(p.id, ann.id, 2, 10).await.expect("next").expect("an assignment");
        agree(&store, backend, "new", a.id, a.episode_id).await;
        store.save_draft(a.id, "{\"success\": true, \"note\": \"é\"}", 11).await.expect("draft");
        agree(&store, backend, "drafted", a.id, a.episode_id).await;
        let mut hb = Heartbeat { active_ms: 900, seeks: 2, first_input_ms: Some(40), ..Heartbeat::default() };
        hb.displayed.insert("front".into(), vec![[0, 9], [20, 29]]);
        hb.speeds = vec![1.0, 2.0];
        store.add_heartbeat(&a, &hb, 12).await.expect("heartbeat");
        agree(&store, backend, "watched", a.id, a.episode_id).await;
        let gates = r#"[{"code":"view_coverage","passed":false,"detail":"10%"}]"#;
        store.reject(&a, "{\"n\": 1}", gates, 1, 13).await.expect("reject");
        agree(&store, backend, "rejected", a.id, a.episode_id).await;

        // A pre-label and a tier-1 route on the episode.
        let label = NewPrelabel { episode_id: a.episode_id, success: false, confidence: 0.7, extra: "{}" };
        store.upsert_prelabels(p.id, "import", &[label], 14).await.expect("prelabel");
        agree(&store, backend, "pre-labelled", a.id, a.episode_id).await;
        store
            .route_tier1(p.id, 0.5, 1, 15, |c, _| c.iter().map(|c| (c.episode_id, Route::SpotCheck)).collect())
            .await
            .expect("route");
        agree(&store, backend, "routed", a.id, a.episode_id).await;

        let record = common::flows::record(true, 80, serde_json::json!({})).to_string();
        store.submit(&a, &record, true, "[]", 1, 16).await.expect("submit");
        agree(&store, backend, "accepted", a.id, a.episode_id).await;

        // Sent back by a lead: in progress again with the comment, until submitted again.
        let b = store.next_assignment_with(p.id, bob.id, 2, 17).await.expect("next").expect("an assignment");
        store.submit(&b, &record, true, "[]", 1, 18).await.expect("submit");
        store.open_reconciliation(p.id, b.episode_id, "[]", 19).await.expect("item");
        let item = store.reconciliations(p.id).await.expect("items").into_iter().next().expect("an item");
        store.send_back(item.id, b.episode_id, bob.id, lee.id, "look again", 20).await.expect("send back");
        agree(&store, backend, "sent back", b.id, b.episode_id).await;
        assert!(store.assignment_state(b.id).await.expect("state").send_back.is_some(), "{backend}: the comment");
        for (i, e) in episodes.iter().enumerate() {
            let id = store.next_assignment_with(p.id, lee.id, 2, 21 + i as i64).await.expect("next");
            if let Some(x) = id {
                agree(&store, backend, &format!("another's, episode {e}"), x.id, x.episode_id).await;
            }
        }
    }
}
