//! The tiered pipeline around tier 2: tier 1 accepts confident pre-labels automatically
//! except a random 10% spot-check per batch, a disagreeing spot-check escalates its episode to
//! full tier-2 annotation, and a batch whose agreement falls below the reconcile threshold
//! halts (no new assignments) until a lead re-opens it under a protocol revision. All through
//! the HTTP API, on every backend.

mod common;

use axum::http::Method;
use cairn::domain::{Role, TaskType};
use common::{Auth, TestApp, flows};
use serde_json::{Value, json};

const FRAMES: u64 = 30;

/// Takes the caller's next assignment; `None` on 204.
async fn next(app: &TestApp, auth: &Auth, project: i64) -> Option<Value> {
    let r = app.post(&format!("/api/v1/projects/{project}/next"), auth, json!({})).await;
    match r.status.as_u16() {
        204 => None,
        200 => Some(r.json()),
        s => panic!("next: {s} {}", r.text()),
    }
}

/// A record every gate passes (with a full view heartbeat first); `tag` makes the instruction
/// of each episode different, so the copy-paste gate stays quiet.
fn record(success: bool, tag: i64) -> Value {
    flows::record(
        success,
        if success { 90 } else { 20 },
        json!({"confidence": 0.9, "difficulty": 0.3,
        "instruction": format!("pick up the cube number {tag} and place it on the tray"),
        "segments": [{"phase": "reach", "start_frame": 0, "end_frame": 8}, {"phase": "grasp", "start_frame": 8, "end_frame": 15},
                     {"phase": "transport", "start_frame": 15, "end_frame": 22}, {"phase": "place", "start_frame": 22, "end_frame": 30}]}),
    )
}

/// Views the whole episode and submits; returns the submit response body.
async fn label(app: &TestApp, auth: &Auth, assignment: &Value, success: bool) -> Value {
    let id = assignment["assignment"]["id"].as_i64().expect("id");
    let episode = assignment["assignment"]["episode_id"].as_i64().expect("episode");
    flows::watch_unserved(app, auth, id, 40_000).await;
    // A second apart, so the agreement history has one point per submit.
    app.state.clock.advance(1000);
    let r = app.post(&format!("/api/v1/assignments/{id}/submit"), auth, record(success, episode)).await;
    assert!(r.status == 201 || r.status == 200, "{}", r.text());
    r.json()
}

fn episode_of(a: &Value) -> i64 {
    a["assignment"]["episode_id"].as_i64().expect("episode")
}

/// Saves the current protocol with `edit` applied; returns the new version.
async fn revise(app: &TestApp, lead: &Auth, project: i64, edit: impl FnOnce(&mut Value)) -> i64 {
    let url = format!("/api/v1/projects/{project}/protocol");
    let mut body = app.get(&url, lead).await.json()["protocol"].clone();
    edit(&mut body);
    let r = app.call(Method::PUT, &url, lead, Some(body)).await;
    assert_eq!(r.status, 201, "{}", r.text());
    r.json()["version"].as_i64().expect("version")
}

/// A pick-place project led by `lee` with annotators ann, bob and cat; their credentials.
async fn team(app: &TestApp, name: &str) -> (cairn::domain::Project, [Auth; 4]) {
    let store = &app.state.store;
    let lee = app.user("lee", Role::Lead).await;
    let p = store.create_project(name, TaskType::PickPlace, Some(lee.id), 0).await.expect("project");
    for name in ["ann", "bob", "cat"] {
        let u = app.user(name, Role::Annotator).await;
        store.add_member(p.id, u.id, 0).await.expect("member");
    }
    (p, [app.login("lee").await, app.login("ann").await, app.login("bob").await, app.login("cat").await])
}

#[tokio::test]
async fn tier1_accepts_confident_prelabels_and_spot_checks_ten_percent() {
    for db in common::backends().await {
        let backend = db.backend;
        let app = TestApp::new(db).await;
        let store = app.state.store.clone();
        let (p, [lead, ann, bob, cat]) = team(&app, "T1").await;
        let confident = common::insert_episodes(&store, p.id, "t1", 20, FRAMES).await;
        let unsure = common::insert_episodes(&store, p.id, "t1-unsure", 3, FRAMES).await;
        let labels: Vec<Value> = confident
            .iter()
            .map(|e| json!({"episode_id": e, "success": true, "confidence": 0.95}))
            .chain(unsure.iter().map(|e| json!({"episode_id": e, "success": true, "confidence": 0.6})))
            .collect();
        let import = format!("/api/v1/projects/{}/prelabels", p.id);
        let r = app.post(&import, &lead, json!({"source": "clf-v1", "labels": labels})).await;
        assert_eq!(r.json(), json!({"stored": 23, "routed": 0}), "{backend}: tier 1 is off");
        let tier1 = format!("/api/v1/projects/{}/tier1", p.id);
        assert_eq!(app.get(&tier1, &lead).await.json()["episodes"], json!([]), "{backend}: tier 1 is off by default");

        // The lead enables tier 1: the confident episodes are routed, 10% of them (2 of 20) as
        // spot-checks; the unsure ones stay in tier 2.
        revise(&app, &lead, p.id, |b| b["tier1"] = json!({"enabled": true, "min_confidence": 0.9, "spot_check": 0.1}))
            .await;
        let t = app.get(&tier1, &lead).await.json();
        let routes = t["episodes"].as_array().expect("episodes").clone();
        assert_eq!(routes.len(), 20, "{backend}: {t}");
        let spot: Vec<i64> =
            routes.iter().filter(|r| r["route"] == "spot_check").filter_map(|r| r["episode_id"].as_i64()).collect();
        assert_eq!(spot.len(), 2, "{backend}: {t}");
        assert!(
            routes
                .iter()
                .all(|r| r["source"] == "clf-v1" && confident.contains(&r["episode_id"].as_i64().unwrap_or(0)))
        );
        // Importing again does not re-draw.
        let again = app.post(&import, &lead, json!({"source": "clf-v1", "labels": labels})).await.json();
        assert_eq!(again, json!({"stored": 23, "routed": 0}));
        assert_eq!(app.get(&tier1, &lead).await.json()["episodes"], json!(routes));

        // ann is handed the two spot-checks and the three unsure episodes, never an
        // automatically accepted one. She agrees with one pre-label and disputes the other;
        // the gate does not stop the dispute.
        let mut mine = Vec::new();
        while let Some(a) = next(&app, &ann, p.id).await {
            let e = episode_of(&a);
            let disputes = e == spot[1];
            let r = label(&app, &ann, &a, !disputes).await;
            assert_eq!(r["status"], "accepted", "{backend}: {r}");
            if disputes {
                let g = r["gates"]
                    .as_array()
                    .expect("gates")
                    .iter()
                    .find(|g| g["code"] == "prelabel_disagreement")
                    .cloned();
                assert!(g.is_some_and(
                    |g| g["passed"] == true && g["detail"].as_str().is_some_and(|d| d.contains("spot-check"))
                ));
            }
            mine.push(e);
        }
        mine.sort_unstable();
        let mut expected: Vec<i64> = spot.iter().copied().chain(unsure.iter().copied()).collect();
        expected.sort_unstable();
        assert_eq!(mine, expected, "{backend}");

        // The disputed spot-check is escalated: bob gets it along with the unsure ones, but not
        // the spot-check that agreed (one human was all it needed).
        let t = app.get(&tier1, &lead).await.json();
        let route_of = |e: i64| t["episodes"].as_array().and_then(|r| r.iter().find(|x| x["episode_id"] == e).cloned());
        assert_eq!(
            route_of(spot[0]).map(|r| (r["route"].clone(), r["outcome"].clone())),
            Some((json!("spot_check"), json!("agreed")))
        );
        assert_eq!(
            route_of(spot[1]).map(|r| (r["route"].clone(), r["outcome"].clone())),
            Some((json!("escalated"), json!("disagreed")))
        );
        assert_eq!(
            t["batches"][0],
            json!({"batch_id": t["batches"][0]["batch_id"], "batch": "t1", "auto_accepted": 18, "pending": 0, "agreed": 1, "disagreed": 1}),
            "{backend}"
        );
        let mut bobs = Vec::new();
        while let Some(a) = next(&app, &bob, p.id).await {
            bobs.push(episode_of(&a));
            label(&app, &bob, &a, true).await;
        }
        bobs.sort_unstable();
        let mut expected: Vec<i64> = std::iter::once(spot[1]).chain(unsure.iter().copied()).collect();
        expected.sort_unstable();
        assert_eq!(bobs, expected, "{backend}");
        // ann (failure) and bob (success) disagree on the escalated episode: a reconciliation
        // item, whose page tells the reviewer what the automation said and that it was disputed.
        let items = app.get(&format!("/api/v1/reconciliation?project={}", p.id), &lead).await.json();
        let item = items.as_array().and_then(|i| i.iter().find(|x| x["episode_id"] == spot[1]).cloned()).expect("item");
        let html = app.get(&format!("/reconcile/{}", item["id"]), &lead).await.text();
        assert!(
            html.contains("Pre-label: success, confidence 0.95 (clf-v1) — a tier-1 spot-check disputed it"),
            "{backend}: {html}"
        );
        // Everything is full now: 18 untouched episodes, but all accepted on their pre-label.
        assert!(next(&app, &cat, p.id).await.is_none(), "{backend}");

        // A late episode of the batch with a confident pre-label: the batch now has 21, so it
        // needs ⌈2.1⌉ = 3 spot-checks and the new one is the third; the import says so.
        let late = common::insert_episode(&store, p.id, "t1", "late", FRAMES).await;
        let r = app
            .post(
                &import,
                &lead,
                json!({"source": "clf-v1", "labels": [{"episode_id": late, "success": false, "confidence": 0.99}]}),
            )
            .await;
        assert_eq!(r.json(), json!({"stored": 1, "routed": 1}), "{backend}");
        let a = next(&app, &cat, p.id).await.expect("the late spot-check");
        assert_eq!(episode_of(&a), late, "{backend}");

        // An annotator cannot read the routes (they would unblind the pre-label).
        assert_eq!(app.get(&tier1, &ann).await.status, 403);
    }
}

#[tokio::test]
async fn a_halted_batch_gets_no_assignments_until_a_lead_reopens_it_under_a_revision() {
    for db in common::backends().await {
        let backend = db.backend;
        let app = TestApp::new(db).await;
        let store = app.state.store.clone();
        let (p, [lead, ann, bob, cat]) = team(&app, "H").await;
        let lee = store.user_by_name("lee").await.expect("lee");
        let other = store.create_project("Other", TaskType::PickPlace, Some(lee.id), 0).await.expect("project");
        let held = common::insert_episodes(&store, p.id, "h", 6, FRAMES).await;
        let free = common::insert_episodes(&store, p.id, "free", 2, FRAMES).await;
        let v2 = revise(&app, &lead, p.id, |b| b["thresholds"]["min_items"] = json!(4)).await;
        let agreement = format!("/api/v1/projects/{}/agreement", p.id);
        let batch = |body: &Value, name: &str| {
            body["batches"].as_array().and_then(|b| b.iter().find(|x| x["batch"] == name).cloned()).expect("batch")
        };

        // ann labels everything a success.
        while let Some(a) = next(&app, &ann, p.id).await {
            label(&app, &ann, &a, true).await;
        }
        // bob calls the first four episodes of batch h failures: after the fourth double-
        // annotated episode (min_items), success agreement 0 halts the batch, not before.
        for (k, episode) in held.iter().take(4).enumerate() {
            let a = next(&app, &bob, p.id).await.expect("an episode");
            assert_eq!(episode_of(&a), *episode, "{backend}: fewest-first, by id");
            label(&app, &bob, &a, false).await;
            let halted = batch(&app.get(&agreement, &lead).await.json(), "h")["halted"].clone();
            assert_eq!(halted, json!(k == 3), "{backend}: after {} double-annotated episodes", k + 1);
        }
        let report = app.get(&agreement, &lead).await.json();
        let hold = batch(&report, "h")["holds"][0].clone();
        assert_eq!(hold["halted_version"], v2);
        assert!(hold["reason"].as_str().is_some_and(|r| r.starts_with("success")), "{hold}");
        assert_eq!(batch(&report, "free")["halted"], false);

        // No new assignments in h: bob gets only the free batch, cat too, then nothing, though
        // h has two episodes with a free slot.
        let mut got = Vec::new();
        while let Some(a) = next(&app, &bob, p.id).await {
            got.push(episode_of(&a));
            label(&app, &bob, &a, true).await;
        }
        assert_eq!(got, free, "{backend}");
        assert!(next(&app, &cat, p.id).await.is_none(), "{backend}: the held batch hands out nothing");
        let queue = app.get(&format!("/projects/{}/queue", p.id), &cat).await.text();
        assert!(queue.contains("not handed out: <strong>h</strong>."), "{backend}: the annotator is told why: {queue}");

        // Re-opening: leads only, with a note, and only under a later protocol version.
        let batch_id = hold["batch_id"].as_i64().expect("batch id");
        let reopen = format!("/api/v1/projects/{}/batches/{batch_id}/reopen", p.id);
        let note = json!({"note": "a failed grasp that is retried and succeeds counts as success"});
        assert_eq!(app.post(&reopen, &ann, note.clone()).await.status, 403);
        let r = app.post(&reopen, &lead, note.clone()).await;
        assert_eq!(r.status, 409, "{}", r.text());
        assert!(r.text().contains(&format!("v{v2}")), "{}", r.text());
        let v3 = revise(&app, &lead, p.id, |b| b["phases"] = json!(["reach", "grasp", "transport", "place"])).await;
        assert_eq!(app.post(&reopen, &lead, json!({"note": "  "})).await.json()["error"]["field"], "note");
        let wrong = format!("/api/v1/projects/{}/batches/{batch_id}/reopen", other.id);
        assert_eq!(app.post(&wrong, &lead, note.clone()).await.status, 404, "{backend}: the batch is not Other's");
        let r = app.post(&reopen, &lead, note.clone()).await;
        assert_eq!(r.status, 200, "{}", r.text());
        assert_eq!((r.json()["reopened_version"].as_i64(), r.json()["reopened_by"].as_i64()), (Some(v3), Some(lee.id)));
        assert_eq!(app.post(&reopen, &lead, note).await.status, 409, "{backend}: no longer halted");

        // Open again: cat gets the h episodes; the labels made before the revision no longer
        // count for the halt rule, so cat disagreeing once does not halt it again.
        let queue = app.get(&format!("/projects/{}/queue", p.id), &cat).await.text();
        assert!(!queue.contains("halted-batches"), "{backend}");
        let a = next(&app, &cat, p.id).await.expect("h is open");
        assert!(held.contains(&episode_of(&a)), "{backend}");
        label(&app, &cat, &a, false).await;
        let report = app.get(&agreement, &lead).await.json();
        assert_eq!(batch(&report, "h")["halted"], false, "{backend}");
        assert_eq!(batch(&report, "h")["holds"].as_array().map(Vec::len), Some(1));

        // The history shows the batch's agreement after each double-annotated episode.
        let h = app.get(&format!("{agreement}/history"), &lead).await.json();
        let points =
            h.as_array().and_then(|b| b.iter().find(|x| x["batch"] == "h").cloned()).expect("h")["points"].clone();
        assert_eq!(points.as_array().map(Vec::len), Some(5), "{backend}: {points}");
        assert_eq!(points[3]["episodes"], 4);
        let success = points[3]["types"].as_array().and_then(|t| t.iter().find(|x| x["type"] == "success").cloned());
        assert_eq!(success.map(|s| (s["value"].clone(), s["status"].clone())), Some((json!(0.0), json!("halt"))));
    }
}

#[tokio::test]
async fn identical_simultaneous_submits_get_the_same_answer_on_every_backend() {
    for db in common::backends().await {
        let backend = db.backend;
        let app = std::sync::Arc::new(TestApp::new(db).await);
        let (p, [_, ann, ..]) = team(&app, "Twice").await;
        common::insert_episodes(&app.state.store, p.id, "b", 1, FRAMES).await;
        let a = next(&app, &ann, p.id).await.expect("assignment");
        let (id, episode) = (a["assignment"]["id"].as_i64().expect("id"), episode_of(&a));
        flows::watch_unserved(&app, &ann, id, 40_000).await;
        // A client retrying on a flaky network: 16 copies of one submit at once.
        let mut tasks = tokio::task::JoinSet::new();
        for _ in 0..16 {
            let (app, ann) = (app.clone(), ann.clone());
            tasks.spawn(async move {
                let r = app.post(&format!("/api/v1/assignments/{id}/submit"), &ann, record(true, episode)).await;
                (r.status.as_u16(), r.text())
            });
        }
        let mut statuses = Vec::new();
        while let Some(r) = tasks.join_next().await {
            let (status, body) = r.expect("task");
            assert!(status == 200 || status == 201, "{backend}: {status} {body}");
            statuses.push(status);
        }
        statuses.sort_unstable();
        assert_eq!(
            statuses.iter().filter(|s| **s == 201).count(),
            1,
            "{backend}: one created, the rest repeats: {statuses:?}"
        );
        let rows = app.state.store.project_annotations(p.id).await.expect("annotations");
        assert_eq!(rows.len(), 1, "{backend}: one annotation stored");
    }
}

#[tokio::test]
async fn routing_and_concurrent_next_calls_never_overlap() {
    for db in common::backends().await {
        let backend = db.backend;
        let app = TestApp::new(db).await;
        let store = app.state.store.clone();
        let (p, _) = team(&app, "Race").await;
        let mut protocol = cairn::domain::protocol_spec::Protocol::for_task(TaskType::PickPlace);
        protocol.tier1.enabled = true;
        store.save_protocol(p.id, p.task_type, &protocol, 1, 0).await.expect("protocol");
        let mut users = Vec::new();
        for i in 0..8 {
            let u = app.user(&format!("racer{i}"), Role::Annotator).await;
            store.add_member(p.id, u.id, 0).await.expect("member");
            users.push(u.id);
        }
        for round in 0..4 {
            let ids = common::insert_episodes(&store, p.id, &format!("r{round}"), 12, FRAMES).await;
            let extra = "{}".to_owned();
            let labels: Vec<cairn::db::NewPrelabel<'_>> = ids
                .iter()
                .map(|e| cairn::db::NewPrelabel { episode_id: *e, success: true, confidence: 0.97, extra: &extra })
                .collect();
            store.upsert_prelabels(p.id, "clf", &labels, 0).await.expect("prelabels");
            // Eight `next` calls and the routing of the new pre-labels, all at once.
            let mut tasks = tokio::task::JoinSet::new();
            for u in users.clone() {
                let store = store.clone();
                tasks.spawn(
                    async move { store.next_assignment_with(p.id, u, 2, 0).await.map(|a| a.map(|a| a.episode_id)) },
                );
            }
            let (state, project) = (app.state.clone(), p.clone());
            tasks.spawn(async move {
                cairn::workflow::tier1::route(&state, &project)
                    .await
                    .map(|_| None)
                    .map_err(|e| cairn::db::StoreError::Other(anyhow::anyhow!("{e:?}")))
            });
            while let Some(r) = tasks.join_next().await {
                r.expect("task").expect("call");
            }
            // Whatever the interleaving: no automatically accepted episode has an annotator.
            let routes = store.project_routes(p.id).await.expect("routes");
            for u in &users {
                for a in store.user_assignments(*u, Some(p.id)).await.expect("assignments") {
                    let route = routes.iter().find(|r| r.episode_id == a.assignment.episode_id);
                    assert!(
                        route.is_none_or(|r| r.route != cairn::domain::tier1::Route::AutoAccepted),
                        "{backend}: round {round}: episode {} was accepted automatically and handed out",
                        a.assignment.episode_id
                    );
                    // Submitted, so that the next round's `next` hands out a new episode.
                    if a.assignment.status == cairn::domain::status::AssignmentStatus::InProgress {
                        let rec = record(true, a.assignment.episode_id).to_string();
                        store.submit(&a.assignment, &rec, true, "[]", 1, 0).await.expect("submit");
                    }
                }
            }
        }
    }
}

#[tokio::test]
async fn a_protocol_revision_applies_its_thresholds_to_the_batches_at_once() {
    for db in common::backends().await {
        let backend = db.backend;
        let app = TestApp::new(db).await;
        let store = app.state.store.clone();
        let (p, [lead, ..]) = team(&app, "Revised").await;
        common::insert_episodes(&store, p.id, "b", 4, FRAMES).await;
        // Four double-annotated episodes, success agreement 0: below the reconcile threshold,
        // but fewer than the default ten episodes a halt needs.
        for (name, success) in [("ann", true), ("bob", false)] {
            let user = store.user_by_name(name).await.expect("user");
            while let Some(a) = store.next_assignment_with(p.id, user.id, 2, 0).await.expect("next") {
                store
                    .submit(&a, &record(success, a.episode_id).to_string(), success, "[]", 1, 0)
                    .await
                    .expect("submit");
            }
        }
        let agreement = format!("/api/v1/projects/{}/agreement", p.id);
        let halted = |r: Value| r["batches"][0]["halted"].clone();
        assert_eq!(app.get(&agreement, &lead).await.json()["batches"][0]["types"][0]["status"], "halt");
        assert_eq!(halted(app.get(&agreement, &lead).await.json()), json!(false), "{backend}");
        // The lead lowers min_items to 4: the batch halts with the save, not at the next submit.
        let v = revise(&app, &lead, p.id, |b| b["thresholds"]["min_items"] = json!(4)).await;
        let r = app.get(&agreement, &lead).await.json();
        assert_eq!(halted(r.clone()), json!(true), "{backend}");
        assert_eq!(r["batches"][0]["holds"][0]["halted_version"], v);
    }
}
