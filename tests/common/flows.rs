//! Shared flows of the workflow tests: annotation records and double annotation straight
//! through the store, so each test file states only what differs.

use cairn::db::Store;
use serde_json::{Value, json};

/// An annotation record: `success` and `score`, a failure cause exactly when it failed, no
/// segments or events, then `overrides` (an object) on top.
pub fn record(success: bool, score: i64, overrides: Value) -> Value {
    let mut r = json!({"success": success, "score": score,
        "failure_cause": if success { Value::Null } else { json!("grasp") },
        "borderline": false, "confidence": 0.8, "difficulty": 0.4, "instruction": "pick up the red cube",
        "segments": [], "events": [], "metadata": {}});
    if let (Some(base), Value::Object(extra)) = (r.as_object_mut(), overrides) {
        base.extend(extra);
    }
    r
}

/// Two annotators label the episodes `ids` through the store (`labels[i][slot]` is the
/// `(success, score)` of episode `ids[i]` by `users[slot]`), each record made by `make`, under
/// protocol version `version`. Returns nothing: what the test checks comes after.
pub async fn double_annotate(
    store: &Store,
    project: i64,
    ids: &[i64],
    users: [i64; 2],
    labels: &[[(bool, i64); 2]],
    make: impl Fn(bool, i64) -> Value,
    version: i64,
) {
    for (slot, user) in users.iter().enumerate() {
        for _ in 0..labels.len() {
            let a = store.next_assignment_with(project, *user, 2, 0).await.expect("next").expect("an assignment");
            let i = ids.iter().position(|id| *id == a.episode_id).expect("one of ours");
            let (s, score) = labels[i][slot];
            store.submit(&a, &make(s, score).to_string(), s, "[]", version, 0).await.expect("submit");
        }
    }
}

/// Fetches frames `first..=last` of `camera` of `episode` in runs of 64, as the annotate page
/// does, so that the server counts them delivered to `auth`'s user (the view-coverage gate
/// counts only delivered frames).
pub async fn fetch_frames(app: &super::TestApp, auth: &super::Auth, episode: i64, camera: &str, first: i64, last: i64) {
    let mut start = first;
    while start <= last {
        let count = (last - start + 1).min(64);
        let url = format!("/api/v1/episodes/{episode}/cameras/{camera}/frames?start={start}&count={count}");
        let r = app.get(&url, auth).await;
        assert_eq!(r.status, 200, "{url}: {}", r.text());
        start += count;
    }
}

/// What a careful annotator's page does on `assignment`: fetches every frame of the episode's
/// reference camera, spends `active_ms` (the server's clock moves on by as much), then reports
/// them displayed and the time active. Returns the heartbeat's answer.
pub async fn watch(app: &super::TestApp, auth: &super::Auth, assignment: i64, active_ms: i64) -> Value {
    let a = app.get(&format!("/api/v1/assignments/{assignment}"), auth).await.json();
    let episode = a["assignment"]["episode_id"].as_i64().expect("episode");
    let ep = app.get(&format!("/api/v1/episodes/{episode}"), auth).await.json();
    let (cam, n) = (ep["reference_camera"].as_str().expect("ref").to_owned(), ep["frame_count"].as_i64().expect("n"));
    fetch_frames(app, auth, episode, &cam, 0, n - 1).await;
    app.state.clock.advance(active_ms);
    let hb = json!({"displayed": {cam: [[0, n - 1]]}, "active_ms": active_ms});
    let r = app.post(&format!("/api/v1/assignments/{assignment}/heartbeat"), auth, hb).await;
    assert_eq!(r.status, 200, "{}", r.text());
    r.json()
}

/// [`watch`] for a media-less episode (`insert_episodes`): there are no frames to fetch, so the
/// delivery the frame endpoints would log is written into the log directly, then the time is
/// spent and the heartbeat sent as in `watch`. For tests of what comes after the gates; the
/// gates' own evidence is tested with real frames (`tests/assignments.rs`).
pub async fn watch_unserved(app: &super::TestApp, auth: &super::Auth, assignment: i64, active_ms: i64) {
    let a = app.get(&format!("/api/v1/assignments/{assignment}"), auth).await.json();
    let (episode, user) =
        (a["assignment"]["episode_id"].as_i64().expect("episode"), a["assignment"]["user_id"].as_i64().expect("user"));
    let ep = app.get(&format!("/api/v1/episodes/{episode}"), auth).await.json();
    let (cam, n) = (ep["reference_camera"].as_str().expect("ref").to_owned(), ep["frame_count"].as_i64().expect("n"));
    app.state.deliveries.record(user, episode, &cam, 0, n - 1);
    app.state.clock.advance(active_ms);
    let hb = json!({"displayed": {cam: [[0, n - 1]]}, "active_ms": active_ms});
    let r = app.post(&format!("/api/v1/assignments/{assignment}/heartbeat"), auth, hb).await;
    assert_eq!(r.status, 200, "{}", r.text());
}

/// The codes of the gates a submit answer (or a stored rejection, as `{"gates": …}`) failed.
pub fn failed_gates(answer: &Value) -> Vec<String> {
    answer["gates"]
        .as_array()
        .expect("gates")
        .iter()
        .filter(|g| g["passed"] == false)
        .map(|g| g["code"].as_str().expect("code").to_owned())
        .collect()
}

/// An app on `db` with `config` applied, a lead `lee` signed in, and a bimanual project `P`
/// they created through the API: (app, lee's credentials, project id).
pub async fn lead_app(
    db: super::TestDb,
    config: impl FnOnce(&mut cairn::config::Config),
) -> (super::TestApp, super::Auth, i64) {
    let mut c = db.config();
    config(&mut c);
    let app = super::TestApp::with_config(db, c).await;
    app.user("lee", cairn::domain::Role::Lead).await;
    let auth = app.login("lee").await;
    let p = app.post("/api/v1/projects", &auth, json!({"name": "P", "task_type": "bimanual"})).await.json()["id"]
        .as_i64()
        .expect("id");
    (app, auth, p)
}

/// Waits until export `id` is no longer running (5 s at most); returns its view.
pub async fn wait_export(app: &super::TestApp, auth: &super::Auth, id: i64) -> Value {
    for _ in 0..200 {
        let v = app.get(&format!("/api/v1/exports/{id}"), auth).await.json();
        if v["state"] != "running" {
            return v;
        }
        tokio::time::sleep(std::time::Duration::from_millis(25)).await;
    }
    panic!("export {id} did not finish");
}

/// A project `P` (pick-place) led by a new lead `lee`, with `files` (committed fixtures)
/// ingested into batch `b`: (project id, episode ids in the order given).
pub async fn project_with(app: &super::TestApp, files: &[&str]) -> (i64, Vec<i64>) {
    let lee = app.user("lee", cairn::domain::Role::Lead).await;
    let p = app.state.store.create_project("P", cairn::domain::TaskType::PickPlace, Some(lee.id), 0).await.expect("p");
    let mut ids = Vec::new();
    for f in files {
        ids.push(super::ingest_fixture(app, p.id, "b", f).await);
    }
    (p.id, ids)
}
