//! The assignment API behind the annotate page: next, draft, heartbeat, submit, on every
//! backend: validation names the field, submit is idempotent, drafts come back exactly,
//! heartbeat coverage is the union of displayed frames.

mod common;

use axum::http::Method;
use cairn::domain::Role;
use common::{Auth, TestApp, flows};
use serde_json::{Value, json};

/// A project with two ingested episodes (aloha_raw: 24 frames, flat: 20 frames).
async fn setup(app: &TestApp) -> (i64, Auth, Auth) {
    app.user("ann", Role::Annotator).await;
    app.user("bob", Role::Annotator).await;
    let lee = app.user("lee", Role::Lead).await;
    let p = app.state.store.create_project("P", cairn::domain::TaskType::PickPlace, Some(lee.id), 0).await.expect("p");
    for name in ["ann", "bob"] {
        let u = app.state.store.user_by_name(name).await.expect("u");
        app.state.store.add_member(p.id, u.id, 0).await.expect("member");
    }
    for file in ["aloha_raw.hdf5", "flat.hdf5"] {
        common::ingest_fixture(app, p.id, "b", file).await;
    }
    (p.id, app.login("ann").await, app.login("bob").await)
}

/// What a careful annotator's page does: every reference frame fetched and displayed, 20 s
/// active.
async fn view_all(app: &TestApp, auth: &Auth, assignment: i64) {
    flows::watch(app, auth, assignment, 20_000).await;
}

fn record(frames: i64) -> Value {
    flows::record(
        true,
        85,
        json!({
            "confidence": 0.9, "difficulty": 0.3, "instruction": "pick up the red cube and place it on the tray",
            "segments": [
                {"phase": "reach", "start_frame": 0, "end_frame": 5, "arm": null},
                {"phase": "grasp", "start_frame": 5, "end_frame": 10, "arm": null},
                {"phase": "transport", "start_frame": 10, "end_frame": 15, "arm": null},
                {"phase": "place", "start_frame": 15, "end_frame": frames, "arm": null}
            ],
            "events": [{"type": "first_contact", "frame": 6, "arm": null}, {"type": "release", "frame": 16, "arm": null}]
        }),
    )
}

#[tokio::test]
async fn next_hands_out_each_episode_once_per_annotator_then_204() {
    for db in common::backends().await {
        let app = TestApp::new(db).await;
        let (p, ann, bob) = setup(&app).await;
        let first = app.post(&format!("/api/v1/projects/{p}/next"), &ann, json!({})).await;
        assert_eq!(first.status, 200, "{}", first.text());
        let a1 = first.json()["assignment"].clone();
        // Asking again resumes the same assignment.
        let again = app.post(&format!("/api/v1/projects/{p}/next"), &ann, json!({})).await.json();
        assert_eq!(again["assignment"]["id"], a1["id"]);
        // Bob gets the other episode: the one with the fewest assignments comes first.
        let b1 = app.post(&format!("/api/v1/projects/{p}/next"), &bob, json!({})).await.json();
        assert_ne!(b1["assignment"]["episode_id"], a1["episode_id"]);
        assert_eq!((a1["slot"].as_i64(), b1["assignment"]["slot"].as_i64()), (Some(0), Some(0)));
        // After submitting, ann's next is the other episode, then the queue is empty.
        let id = a1["id"].as_i64().expect("id");
        let frames = app.get(&format!("/api/v1/episodes/{}", a1["episode_id"]), &ann).await.json()["frame_count"]
            .as_i64()
            .expect("frames");
        view_all(&app, &ann, id).await;
        assert_eq!(app.post(&format!("/api/v1/assignments/{id}/submit"), &ann, record(frames)).await.status, 201);
        let a2 = app.post(&format!("/api/v1/projects/{p}/next"), &ann, json!({})).await.json();
        assert_ne!(a2["assignment"]["episode_id"], a1["episode_id"]);
        assert_eq!(a2["assignment"]["slot"], 1, "the second annotator of bob's episode");
        let id2 = a2["assignment"]["id"].as_i64().expect("id");
        let frames2 =
            app.get(&format!("/api/v1/episodes/{}", a2["assignment"]["episode_id"]), &ann).await.json()["frame_count"]
                .as_i64()
                .expect("f");
        view_all(&app, &ann, id2).await;
        let mut other = record(frames2);
        other["instruction"] = json!("pick up the tall green box and put it in the bin");
        let r = app.post(&format!("/api/v1/assignments/{id2}/submit"), &ann, other).await;
        assert_eq!(r.status, 201, "{}", r.text());
        assert_eq!(app.post(&format!("/api/v1/projects/{p}/next"), &ann, json!({})).await.status, 204);
        let mine = app.get(&format!("/api/v1/me/assignments?project={p}"), &ann).await.json();
        assert_eq!(mine.as_array().map(Vec::len), Some(2));
    }
}

#[tokio::test]
async fn drafts_come_back_exactly_and_only_to_their_owner() {
    for db in common::backends().await {
        let app = TestApp::new(db).await;
        let (p, ann, bob) = setup(&app).await;
        let a = app.post(&format!("/api/v1/projects/{p}/next"), &ann, json!({})).await.json();
        let id = a["assignment"]["id"].as_i64().expect("id");
        assert_eq!(a["draft"], Value::Null);
        let draft = json!({"segments": [{"phase": "reach", "start_frame": 0, "end_frame": 3, "arm": null}], "frame": 7,
            "form": {"instruction": "half typed <b>", "score": 42}, "unicode": "näive ✓"});
        let r = app.call(Method::PUT, &format!("/api/v1/assignments/{id}/draft"), &ann, Some(draft.clone())).await;
        assert_eq!(r.status, 200, "{}", r.text());
        assert_eq!(app.get(&format!("/api/v1/assignments/{id}"), &ann).await.json()["draft"], draft);
        // Not bob's: 404 for reading and writing; a lead may read it.
        assert_eq!(app.get(&format!("/api/v1/assignments/{id}"), &bob).await.status, 404);
        assert_eq!(
            app.call(Method::PUT, &format!("/api/v1/assignments/{id}/draft"), &bob, Some(json!({}))).await.status,
            404
        );
        let lead = app.login("lee").await;
        assert_eq!(app.get(&format!("/api/v1/assignments/{id}"), &lead).await.status, 200);
        assert_eq!(
            app.call(Method::PUT, &format!("/api/v1/assignments/{id}/draft"), &lead, Some(json!({}))).await.status,
            404
        );
        // Not an object: 422.
        let r = app.call(Method::PUT, &format!("/api/v1/assignments/{id}/draft"), &ann, Some(json!([1, 2]))).await;
        assert_eq!(r.status, 422);
    }
}

#[tokio::test]
async fn heartbeats_merge_into_coverage() {
    for db in common::backends().await {
        let app = TestApp::new(db).await;
        let (p, ann, _) = setup(&app).await;
        let a = app.post(&format!("/api/v1/projects/{p}/next"), &ann, json!({})).await.json();
        let id = a["assignment"]["id"].as_i64().expect("id");
        let ep = app.get(&format!("/api/v1/episodes/{}", a["assignment"]["episode_id"]), &ann).await.json();
        let (reference, frames) =
            (ep["reference_camera"].as_str().expect("ref").to_owned(), ep["frame_count"].as_i64().expect("n"));
        assert_eq!(frames, 24);
        let url = format!("/api/v1/assignments/{id}/heartbeat");
        let episode = a["assignment"]["episode_id"].as_i64().expect("episode");
        flows::fetch_frames(&app, &ann, episode, &reference, 0, 5).await;
        flows::fetch_frames(&app, &ann, episode, &reference, 10, 11).await;
        app.state.clock.advance(4000);
        // Frames 20–22 are claimed but were never sent: they do not count.
        let r = app.post(&url, &ann, json!({"displayed": {reference.clone(): [[0, 5], [10, 11], [20, 22]]}, "active_ms": 4000, "speeds": [1.0], "first_input_ms": 900})).await;
        assert_eq!(r.status, 200, "{}", r.text());
        // 6 + 2 frames of 24.
        assert!((r.json()["coverage"].as_f64().expect("c") - 8.0 / 24.0).abs() < 1e-12, "{}", r.text());
        // Overlaps are counted once.
        flows::fetch_frames(&app, &ann, episode, &reference, 4, 11).await;
        flows::fetch_frames(&app, &ann, episode, &reference, 23, 23).await;
        app.state.clock.advance(1000);
        let r = app.post(&url, &ann, json!({"displayed": {reference.clone(): [[4, 11], [23, 23]]}, "active_ms": 1000, "seeks": 2, "speeds": [2.0]})).await;
        assert!((r.json()["coverage"].as_f64().expect("c") - 13.0 / 24.0).abs() < 1e-12, "{}", r.text());
        let v = app.get(&format!("/api/v1/assignments/{id}"), &ann).await.json();
        assert_eq!(v["views"]["active_ms"], 5000);
        assert_eq!(v["views"]["seeks"], 2);
        assert_eq!(v["views"]["first_input_ms"], 900);
        assert_eq!(v["views"]["speeds"], json!([1.0, 2.0]));
        assert_eq!(v["views"]["displayed"][&reference], json!([[0, 11], [23, 23]]));
        // Bad heartbeats name the field.
        for (body, field) in [
            (json!({"displayed": {"nope": [[0, 1]]}}), "displayed.nope"),
            (json!({"displayed": {reference.clone(): [[5, 2]]}}), &*format!("displayed.{reference}[0]")),
            (json!({"displayed": {reference.clone(): [[0, 24]]}}), &*format!("displayed.{reference}[0]")),
            (json!({"active_ms": -1}), "active_ms"),
            (json!({"speeds": [100.0]}), "speeds"),
            // Counts are bounded per heartbeat, so totals cannot overflow (two of these used to
            // panic the debug build's request and wrap the release build's total).
            (json!({"seeks": i64::MAX}), "seeks"),
            (json!({"seeks": 10_001}), "seeks"),
            (json!({"first_input_ms": i64::MAX}), "first_input_ms"),
        ] {
            let r = app.post(&url, &ann, body.clone()).await;
            assert_eq!((r.status.as_u16(), r.json()["error"]["field"].as_str()), (422, Some(field)), "{body}");
        }
    }
}

#[tokio::test]
async fn submit_validates_names_the_field_and_is_idempotent() {
    for db in common::backends().await {
        let app = TestApp::new(db).await;
        let (p, ann, bob) = setup(&app).await;
        let a = app.post(&format!("/api/v1/projects/{p}/next"), &ann, json!({})).await.json();
        let id = a["assignment"]["id"].as_i64().expect("id");
        let url = format!("/api/v1/assignments/{id}/submit");
        let mut bad = record(24);
        bad["segments"][3]["end_frame"] = json!(25);
        let r = app.post(&url, &ann, bad).await;
        assert_eq!(
            (r.status.as_u16(), r.json()["error"]["field"].as_str()),
            (422, Some("segments[3].end_frame")),
            "{}",
            r.text()
        );
        let mut bad = record(24);
        bad["success"] = json!(false);
        assert_eq!(app.post(&url, &ann, bad).await.json()["error"]["field"], "failure_cause");
        let mut bad = record(24);
        bad["score"] = json!("high");
        assert_eq!(app.post(&url, &ann, bad).await.json()["error"]["field"], "score");
        assert_eq!(app.post(&url, &bob, record(24)).await.status, 404, "not bob's to submit");

        view_all(&app, &ann, id).await;
        let first = app.post(&url, &ann, record(24)).await;
        assert_eq!(first.status, 201, "{}", first.text());
        assert_eq!(first.json()["status"], "accepted");
        assert_eq!(first.json()["record"]["segments"], record(24)["segments"]);
        let again = app.post(&url, &ann, record(24)).await;
        assert_eq!(again.status, 200, "submitting the same record twice is fine");
        let mut other = record(24);
        other["score"] = json!(10);
        assert_eq!(app.post(&url, &ann, other).await.status, 409);
        assert_eq!(
            app.call(Method::PUT, &format!("/api/v1/assignments/{id}/draft"), &ann, Some(json!({}))).await.status,
            409
        );
        // Exactly one annotation row, stored before the response.
        let stored = app.get(&format!("/api/v1/assignments/{id}"), &ann).await.json();
        assert_eq!(stored["assignment"]["status"], "submitted");
        assert_eq!(stored["annotation"]["events"], record(24)["events"]);
    }
}

#[tokio::test]
async fn the_pages_are_there_for_their_users() {
    let app = TestApp::new(common::sqlite()).await;
    let (p, ann, bob) = setup(&app).await;
    let r = app
        .raw(Method::POST, &format!("/projects/{p}/next"), &ann, Some(Vec::new()), "application/x-www-form-urlencoded")
        .await;
    assert_eq!(r.status, 303);
    let page = r.header("location").expect("location").to_owned();
    assert!(page.starts_with("/annotate/"));
    let html = app.get(&page, &ann).await;
    assert_eq!(html.status, 200);
    assert!(html.text().contains("/static/js/annotate/main.js") && html.text().contains("id=\"timeline\""));
    assert_eq!(app.get(&page, &bob).await.status, 404, "someone else's annotate page");
    let queue = app.get(&format!("/projects/{p}/queue"), &ann).await.text();
    assert!(queue.contains("In progress") && queue.contains(&format!("href=\"{page}\"")), "{queue}");
}

#[tokio::test]
async fn concurrent_next_calls_never_hand_out_a_slot_twice() {
    for db in common::backends().await {
        let backend = db.backend;
        let app = TestApp::new(db).await;
        let store = app.state.store.clone();
        let p = store.create_project("P", cairn::domain::TaskType::PickPlace, None, 0).await.expect("p");
        for file in ["aloha_raw.hdf5", "flat.hdf5", "flat_ns.hdf5"] {
            common::ingest_fixture(&app, p.id, "b", file).await;
        }
        let mut users = Vec::new();
        for i in 0..10 {
            let u =
                store.create_user(&format!("u{i}"), common::password_hash(), Role::Annotator, 0).await.expect("user");
            store.add_member(p.id, u.id, 0).await.expect("member");
            users.push(u.id);
        }
        // Every user asks twice at once (a double click), all users at the same time.
        let mut tasks = Vec::new();
        for &u in users.iter().chain(users.iter()) {
            let store = store.clone();
            tasks.push(tokio::spawn(async move { (u, store.next_assignment_with(p.id, u, 2, 1).await) }));
        }
        let mut calls: Vec<(i64, Option<cairn::db::Assignment>)> = Vec::new();
        for t in tasks {
            let (u, r) = t.await.expect("join");
            calls.push((u, r.unwrap_or_else(|e| panic!("{backend}: {e}"))));
        }
        let got: Vec<(i64, cairn::db::Assignment)> =
            calls.iter().filter_map(|(u, a)| a.clone().map(|a| (*u, a))).collect();
        // Distinct assignments: 3 episodes × 2 slots.
        let mut ids: Vec<i64> = got.iter().map(|(_, a)| a.id).collect();
        ids.sort_unstable();
        ids.dedup();
        assert_eq!(ids.len(), 6, "{backend}: 3 episodes × 2 annotators");
        let mut pairs: Vec<(i64, i64)> = Vec::new();
        for id in ids {
            let a = store.assignment(id).await.expect("a");
            assert!(a.slot == 0 || a.slot == 1, "{backend}: slot {}", a.slot);
            pairs.push((a.episode_id, a.slot));
        }
        pairs.sort_unstable();
        let before = pairs.len();
        pairs.dedup();
        assert_eq!(pairs.len(), before, "{backend}: no (episode, slot) twice");
        // A user's two concurrent calls agree: both returned nothing, or both the same
        // assignment (the second resumes what the first took; it never comes back empty).
        for &u in &users {
            let mine: Vec<Option<i64>> =
                calls.iter().filter(|(x, _)| *x == u).map(|(_, a)| a.as_ref().map(|a| a.id)).collect();
            assert_eq!(mine.len(), 2, "{backend}: user {u} asked twice");
            assert_eq!(mine[0], mine[1], "{backend}: user {u}'s two calls returned {mine:?}");
        }
    }
}

#[tokio::test]
async fn quality_gates_reject_careless_work_and_keep_it() {
    for db in common::backends().await {
        let backend = db.backend;
        let app = TestApp::new(db).await;
        let (p, ann, _) = setup(&app).await;
        let a = app.post(&format!("/api/v1/projects/{p}/next"), &ann, json!({})).await.json();
        let id = a["assignment"]["id"].as_i64().expect("id");
        let url = format!("/api/v1/assignments/{id}/submit");
        let ep = app.get(&format!("/api/v1/episodes/{}", a["assignment"]["episode_id"]), &ann).await.json();
        let (cam, n) =
            (ep["reference_camera"].as_str().expect("ref").to_owned(), ep["frame_count"].as_i64().expect("n"));
        let failed = flows::failed_gates;
        // Nothing watched, no time spent, a phase missing: rejected, and every gate reported.
        let mut rec = record(n);
        rec["segments"].as_array_mut().expect("segments").pop();
        let r = app.post(&url, &ann, rec.clone()).await;
        assert_eq!(
            (r.status.as_u16(), r.json()["status"].as_str()),
            (200, Some("rejected")),
            "{backend}: {}",
            r.text()
        );
        assert_eq!(r.json()["gates"].as_array().map(Vec::len), Some(6));
        assert_eq!(failed(&r.json()), ["view_coverage", "speed_run", "missing_phase"]);
        assert_eq!(r.json()["assignment"]["status"], "in_progress", "the work goes back to the annotator");
        let back = app.get(&format!("/api/v1/assignments/{id}"), &ann).await.json();
        assert_eq!(failed(&json!({"gates": back["rejection"]})), ["view_coverage", "speed_run", "missing_phase"]);
        // Watching 80% exactly passes coverage; 59% of the expected minimum time does not pass speed.
        let seen = (n * 8 + 9) / 10;
        let episode = a["assignment"]["episode_id"].as_i64().expect("episode");
        flows::fetch_frames(&app, &ann, episode, &cam, 0, seen - 1).await;
        app.state.clock.advance(17_700);
        app.post(
            &format!("/api/v1/assignments/{id}/heartbeat"),
            &ann,
            json!({"displayed": {cam.clone(): [[0, seen - 1]]}, "active_ms": 17_700}),
        )
        .await;
        let r = app.post(&url, &ann, record(n)).await.json();
        assert_eq!(failed(&r), ["speed_run"], "{backend}: {r}");
        app.state.clock.advance(400);
        app.post(&format!("/api/v1/assignments/{id}/heartbeat"), &ann, json!({"active_ms": 400})).await;
        let r = app.post(&url, &ann, record(n)).await;
        assert_eq!((r.status.as_u16(), r.json()["status"].as_str()), (201, Some("accepted")), "{}", r.text());
        assert!(failed(&r.json()).is_empty());
        // The same instruction on the annotator's next episode of the batch is copy-paste.
        let a2 = app.post(&format!("/api/v1/projects/{p}/next"), &ann, json!({})).await.json();
        let id2 = a2["assignment"]["id"].as_i64().expect("id");
        view_all(&app, &ann, id2).await;
        let n2 =
            app.get(&format!("/api/v1/episodes/{}", a2["assignment"]["episode_id"]), &ann).await.json()["frame_count"]
                .as_i64()
                .expect("n");
        let r = app.post(&format!("/api/v1/assignments/{id2}/submit"), &ann, record(n2)).await.json();
        assert_eq!(failed(&r), ["instruction_copy_paste"], "{backend}: {r}");
        let mut own = record(n2);
        own["instruction"] = json!("grasp the yellow sponge and drop it in the left bin");
        assert_eq!(
            app.post(&format!("/api/v1/assignments/{id2}/submit"), &ann, own).await.json()["status"],
            "accepted"
        );
    }
}

#[tokio::test]
async fn prelabels_are_imported_and_gate_disagreeing_success_labels() {
    for db in common::backends().await {
        let app = TestApp::new(db).await;
        let (p, ann, _) = setup(&app).await;
        let lead = app.login("lee").await;
        let a = app.post(&format!("/api/v1/projects/{p}/next"), &ann, json!({})).await.json();
        let (id, episode) =
            (a["assignment"]["id"].as_i64().expect("id"), a["assignment"]["episode_id"].as_i64().expect("e"));
        let url = format!("/api/v1/projects/{p}/prelabels");
        let label = json!({"episode_id": episode, "success": false, "confidence": 0.95});
        assert_eq!(app.post(&url, &ann, json!({"source": "vlm", "labels": [label.clone()]})).await.status, 403);
        let r = app.post(&url, &lead, json!({"source": "vlm", "labels": [label.clone(), {"episode": "nope.hdf5", "success": true, "confidence": 0.5}]})).await;
        assert_eq!(
            (r.status.as_u16(), r.json()["error"]["field"].as_str()),
            (422, Some("labels[1].episode")),
            "{}",
            r.text()
        );
        let r = app
            .post(
                &url,
                &lead,
                json!({"source": "vlm", "labels": [{"episode_id": episode, "success": true, "confidence": 1.5}]}),
            )
            .await;
        assert_eq!(r.json()["error"]["field"], "labels[0].confidence");
        let r = app.post(&url, &lead, json!({"source": "vlm", "labels": [label, {"episode": "flat.hdf5", "success": true, "confidence": 0.7}]})).await;
        assert_eq!((r.status.as_u16(), r.json()["stored"].as_u64()), (200, Some(2)), "{}", r.text());

        view_all(&app, &ann, id).await;
        let frames =
            app.get(&format!("/api/v1/episodes/{episode}"), &ann).await.json()["frame_count"].as_i64().expect("n");
        let submit = format!("/api/v1/assignments/{id}/submit");
        let r = app.post(&submit, &ann, record(frames)).await.json();
        let failed = flows::failed_gates(&r);
        assert_eq!(failed, ["prelabel_disagreement"], "{r}");
        let mut sure = record(frames);
        sure["borderline"] = json!(true);
        assert_eq!(
            app.post(&submit, &ann, sure).await.json()["status"],
            "accepted",
            "a borderline flag answers the pre-label"
        );
    }
}

/// Issue 15: the view-coverage and speed-run gates judge what the server saw, not what the page
/// claims. A script that sends one heartbeat claiming 90 s and every frame a moment after
/// `next`, without fetching a frame, fails both; frames fetched before the assignment began do
/// not count; the same work done honestly passes.
#[tokio::test]
async fn a_script_that_neither_fetches_frames_nor_waits_fails_both_gates() {
    for db in common::backends().await {
        let backend = db.backend;
        let app = TestApp::new(db).await;
        let (p, ann, _) = setup(&app).await;
        // Browsing the episodes before any assignment: these frames do not count for it.
        for e in
            app.get(&format!("/api/v1/projects/{p}/episodes"), &ann).await.json()["episodes"].as_array().expect("eps")
        {
            let ep = app.get(&format!("/api/v1/episodes/{}", e["id"]), &ann).await.json();
            let cam = ep["reference_camera"].as_str().expect("ref").to_owned();
            flows::fetch_frames(
                &app,
                &ann,
                e["id"].as_i64().expect("id"),
                &cam,
                0,
                ep["frame_count"].as_i64().expect("n") - 1,
            )
            .await;
        }
        let a = app.post(&format!("/api/v1/projects/{p}/next"), &ann, json!({})).await.json();
        let id = a["assignment"]["id"].as_i64().expect("id");
        let ep = app.get(&format!("/api/v1/episodes/{}", a["assignment"]["episode_id"]), &ann).await.json();
        let (cam, n) =
            (ep["reference_camera"].as_str().expect("ref").to_owned(), ep["frame_count"].as_i64().expect("n"));
        let claim = json!({"displayed": {cam.clone(): [[0, n - 1]]}, "active_ms": 90_000});
        let r = app.post(&format!("/api/v1/assignments/{id}/heartbeat"), &ann, claim.clone()).await;
        assert_eq!(r.status, 200, "{}", r.text());
        assert_eq!(r.json()["coverage"], 0.0, "{backend}: nothing was sent during the assignment");
        let active = r.json()["active_ms"].as_i64().expect("active");
        assert!(active <= cairn::domain::views::ACTIVE_SLACK_MS + 1_000, "{backend}: credited {active} ms");
        // More quick heartbeats do not add up the slack.
        for _ in 0..20 {
            app.post(&format!("/api/v1/assignments/{id}/heartbeat"), &ann, claim.clone()).await;
        }
        let v = app.get(&format!("/api/v1/assignments/{id}"), &ann).await.json();
        let active = v["views"]["active_ms"].as_i64().expect("active");
        assert!(active <= cairn::domain::views::ACTIVE_SLACK_MS + 1_000, "{backend}: credited {active} ms");
        let url = format!("/api/v1/assignments/{id}/submit");
        let r = app.post(&url, &ann, record(n)).await.json();
        assert_eq!(r["status"], "rejected", "{backend}: {r}");
        assert_eq!(flows::failed_gates(&r), ["view_coverage", "speed_run"], "{backend}: {r}");
        // Honest work on the same assignment: the frames fetched, the time spent.
        flows::watch(&app, &ann, id, 20_000).await;
        let r = app.post(&url, &ann, record(n)).await;
        assert_eq!(
            (r.status.as_u16(), r.json()["status"].as_str()),
            (201, Some("accepted")),
            "{backend}: {}",
            r.text()
        );
    }
}

/// Flag and skip: the assignment is released with its reason, the episode goes to nobody until
/// a lead returns it, and then to anyone but the annotator who skipped it. Every backend.
#[tokio::test]
async fn a_flagged_episode_waits_for_a_lead_and_then_goes_to_someone_else() {
    for db in common::backends().await {
        let backend = db.backend;
        let app = TestApp::new(db).await;
        let (p, ann, bob) = setup(&app).await;
        let cat = app.user("cat", Role::Annotator).await;
        app.state.store.add_member(p, cat.id, 0).await.expect("member");
        let cat = app.login("cat").await;
        let lead = app.login("lee").await;
        let next = |who: &Auth| {
            let (app, who) = (&app, who.clone());
            async move {
                let r = app.post(&format!("/api/v1/projects/{p}/next"), &who, json!({})).await;
                (r.status == 200).then(|| r.json()["assignment"].clone())
            }
        };
        let a = next(&ann).await.expect("an assignment");
        let (id, flagged) = (a["id"].as_i64().expect("id"), a["episode_id"].as_i64().expect("episode"));
        let skip = format!("/api/v1/assignments/{id}/skip");
        let r = app.post(&skip, &ann, json!({"reason": "  "})).await;
        assert_eq!((r.status.as_u16(), r.json()["error"]["field"].as_str()), (422, Some("reason")), "{backend}");
        assert_eq!(app.post(&skip, &bob, json!({"reason": "not mine"})).await.status, 404, "{backend}");
        let r = app.post(&skip, &ann, json!({"reason": "the top camera is black\nfrom frame 40"})).await;
        assert_eq!(r.status, 204, "{backend}: {}", r.text());
        assert_eq!(app.post(&skip, &ann, json!({"reason": "again"})).await.status, 409, "{backend}: skipped once");
        let v = app.get(&format!("/api/v1/assignments/{id}"), &ann).await.json();
        assert_eq!(v["assignment"]["status"], "skipped", "{backend}");

        // Nobody gets the flagged episode while it waits: ann and bob get the other one.
        let other = next(&ann).await.expect("the other episode");
        assert_ne!(other["episode_id"], flagged, "{backend}");
        assert_ne!(next(&bob).await.expect("bob's")["episode_id"], flagged, "{backend}");
        // The lead's list names it, who and why.
        let list = app.get(&format!("/api/v1/projects/{p}/skipped"), &lead).await;
        assert_eq!(list.status, 200, "{backend}: {}", list.text());
        let list = list.json();
        assert_eq!(list.as_array().map(Vec::len), Some(1), "{backend}: {list}");
        assert_eq!(
            (&list[0]["episode_id"], &list[0]["username"], &list[0]["reason"]),
            (&json!(flagged), &json!("ann"), &json!("the top camera is black\nfrom frame 40")),
            "{backend}"
        );
        assert_eq!(app.get(&format!("/api/v1/projects/{p}/skipped"), &bob).await.status, 403, "{backend}");
        // Returned to the pool: cat may take it; ann never again; both overlap slots still open.
        let back = format!("/api/v1/projects/{p}/skipped/{flagged}/return");
        assert_eq!(app.post(&back, &lead, json!({})).await.status, 204, "{backend}");
        assert_eq!(app.post(&back, &lead, json!({})).await.status, 404, "{backend}: returned once");
        assert_eq!(app.get(&format!("/api/v1/projects/{p}/skipped"), &lead).await.json(), json!([]), "{backend}");
        let c = next(&cat).await.expect("cat's");
        assert_eq!(c["episode_id"], flagged, "{backend}: the fewest-assigned episode first");
        assert_eq!(c["slot"], 1, "{backend}: the skipped assignment keeps slot 0");
        let store = &app.state.store;
        let d = app.user("dan", Role::Annotator).await;
        store.add_member(p, d.id, 0).await.expect("member");
        let dan = app.login("dan").await;
        assert_eq!(
            next(&dan).await.expect("dan's")["episode_id"],
            flagged,
            "{backend}: a skip does not use up an overlap slot"
        );
    }
}

/// The queue page's progress per batch: done, in progress, left for the annotator (as `next`
/// counts it), and their time per episode against the protocol's expectation. Every backend.
#[tokio::test]
async fn the_queue_shows_progress_per_batch() {
    for db in common::backends().await {
        let backend = db.backend;
        let app = TestApp::new(db).await;
        let (p, ann, _bob) = setup(&app).await;
        let row = |html: &str| {
            html.split("<tr>").find(|r| r.contains("<td>b</td>")).map(|r| {
                r.split("<td class=\"right")
                    .skip(1)
                    .map(|c| c.split_once('>').map_or("", |(_, v)| v).split('<').next().unwrap_or("").trim().to_owned())
                    .collect::<Vec<_>>()
            })
        };
        let queue = format!("/projects/{p}/queue");
        let html = app.get(&queue, &ann).await.text();
        assert_eq!(
            row(&html),
            Some(vec!["2".into(), "0".into(), "0".into(), "2".into(), "–".into()]),
            "{backend}: {html}"
        );
        let a = app.post(&format!("/api/v1/projects/{p}/next"), &ann, json!({})).await.json();
        let id = a["assignment"]["id"].as_i64().expect("id");
        let html = app.get(&queue, &ann).await.text();
        assert_eq!(row(&html), Some(vec!["2".into(), "0".into(), "1".into(), "1".into(), "–".into()]), "{backend}");
        let frames =
            app.get(&format!("/api/v1/episodes/{}", a["assignment"]["episode_id"]), &ann).await.json()["frame_count"]
                .as_i64()
                .expect("frames");
        view_all(&app, &ann, id).await;
        assert_eq!(app.post(&format!("/api/v1/assignments/{id}/submit"), &ann, record(frames)).await.status, 201);
        let html = app.get(&queue, &ann).await.text();
        // 20 s of active time (view_all) against the pick-place expectation of 30–60 s: flagged.
        let r = row(&html).expect("row");
        assert_eq!(&r[..4], ["2", "1", "0", "1"], "{backend}: {html}");
        assert!(r[4].starts_with("20 s"), "{backend}: {r:?}");
        assert!(html.contains("under 80% of the expected 30–60 s"), "{backend}: {html}");
    }
}

/// Time per annotation type: heartbeats' `type_ms` add up per assignment, never past the
/// active time the server credited; an unknown type or an out-of-range value is refused with
/// its field; the dashboard shows each batch's medians and shares. Every backend.
#[tokio::test]
async fn time_per_annotation_type_adds_up_within_the_active_time() {
    for db in common::backends().await {
        let backend = db.backend;
        let app = TestApp::new(db).await;
        let (p, ann, _) = setup(&app).await;
        let a = app.post(&format!("/api/v1/projects/{p}/next"), &ann, json!({})).await.json();
        let id = a["assignment"]["id"].as_i64().expect("id");
        let hb = format!("/api/v1/assignments/{id}/heartbeat");
        for (body, field) in [
            (json!({"type_ms": {"segment": 5}}), "type_ms"),
            (json!({"type_ms": {"events": -1}}), "type_ms.events"),
            (json!({"type_ms": {"review": 600_001}}), "type_ms.review"),
        ] {
            let r = app.post(&hb, &ann, body).await;
            assert_eq!(r.status, 422, "{backend}: {}", r.text());
            let f = r.json()["error"]["field"].as_str().map(str::to_owned);
            assert!(f.as_deref().is_some_and(|f| f.starts_with(field)), "{backend}: {f:?} for {field}");
        }
        app.state.clock.advance(20_000);
        let r =
            app.post(&hb, &ann, json!({"active_ms": 20_000, "type_ms": {"segments": 12_000, "events": 3_000}})).await;
        assert_eq!(r.status, 200, "{backend}: {}", r.text());
        // 9 s claimed, 5 s of credited active time left: the types share what was credited.
        let r = app.post(&hb, &ann, json!({"type_ms": {"language": 4_000, "review": 5_000}})).await;
        assert_eq!(r.status, 200, "{backend}");
        let views = app.state.store.views(id).await.expect("views");
        assert_eq!(views.active_ms, 20_000, "{backend}");
        let t = views.type_ms;
        assert_eq!(
            (t.segments, t.events, t.language, t.review, t.total()),
            (12_000, 3_000, 4_000, 1_000, 20_000),
            "{backend}"
        );
        // Submitted, the dashboard's card has the batch: segments 12 of 20 s (60%).
        app.state
            .store
            .submit(&app.state.store.assignment(id).await.expect("a"), &record(20).to_string(), true, "[]", 1, 0)
            .await
            .expect("submit");
        let lead = app.login("lee").await;
        let page = app.raw(Method::GET, &format!("/projects/{p}/dashboard"), &lead, None, "").await.text();
        let card =
            page.split("id=\"effort\"").nth(1).expect("the card").split("</section>").next().expect("end").to_owned();
        assert!(card.contains("<th scope=\"row\">b</th><td class=\"right\">1</td>"), "{backend}: {card}");
        assert!(
            card.contains("12 s (60%)")
                && card.contains("3 s (15%)")
                && card.contains("4 s (20%)")
                && card.contains("1 s (5%)"),
            "{backend}: {card}"
        );
    }
}
