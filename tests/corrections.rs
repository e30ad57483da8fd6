//! Correction rates (issue 11, part 3) through `GET /api/v1/projects/{id}/corrections` and
//! the dashboard, on human records whose differences from the pre-labels are constructed
//! here (the expected counts are worked out beside each record); and the uncertainty-ordered
//! queue of `next`. Every backend.

mod common;

use axum::http::Method;
use cairn::db::DetectedLabel;
use cairn::domain::Role;
use common::{Auth, TestApp};
use serde_json::{Value, json};

fn ev(kind: &str, frame: i64) -> Value {
    json!({"type": kind, "frame": frame})
}

fn seg(phase: &str, a: i64, b: i64) -> Value {
    json!({"phase": phase, "start_frame": a, "end_frame": b})
}

/// The detectors' proposal on every episode: first contact at 10, release at 50; reach,
/// grasp from 10, place from 30; success.
fn detected_events() -> Value {
    json!([ev("first_contact", 10), ev("release", 50)])
}

fn detected_segments() -> Value {
    json!([seg("reach", 0, 10), seg("grasp", 10, 30), seg("place", 30, 60)])
}

/// A human record equal to the detectors' proposal, with `edit` applied.
fn human(edit: impl FnOnce(&mut Value)) -> Value {
    let mut r = common::flows::record(true, 90, json!({"segments": detected_segments(), "events": detected_events()}));
    edit(&mut r);
    r
}

async fn store_detectors(app: &TestApp, project: i64, episode: i64, confidence: f64) {
    store_detectors_calling(app, project, episode, confidence, true, true).await;
}

/// [`store_detectors`] with the success detector's call and whether it judges it.
async fn store_detectors_calling(
    app: &TestApp,
    project: i64,
    episode: i64,
    confidence: f64,
    success: bool,
    judges_success: bool,
) {
    let events = json!({"events": detected_events()}).to_string();
    let segments = json!({"segments": detected_segments()}).to_string();
    let fused = json!({"segments": detected_segments(), "events": detected_events(), "reason": "test"}).to_string();
    let rows = [
        DetectedLabel { source: "cairn.contact", success, confidence, judges_success: false, extra: events },
        DetectedLabel { source: "cairn.phases", success, confidence: 0.99, judges_success: false, extra: segments },
        DetectedLabel { source: "cairn.success", success, confidence: 0.98, judges_success, extra: fused },
    ];
    app.state.store.store_detection(project, episode, 1, Ok(&rows), 0).await.expect("detection");
}

fn find<'a>(rows: &'a Value, source: &str, batch: Option<&str>) -> &'a Value {
    rows.as_array()
        .expect("rows")
        .iter()
        .find(|r| r["source"] == source && r["batch"].as_str() == batch)
        .unwrap_or_else(|| panic!("{source} {batch:?} in {rows}"))
}

/// (compared, corrected, reading) of a row.
fn figures(r: &Value) -> (i64, i64, String) {
    (
        r["compared"].as_i64().expect("compared"),
        r["corrected"].as_i64().expect("corrected"),
        r["reading"].as_str().expect("reading").to_owned(),
    )
}

#[tokio::test]
async fn correction_rates_count_what_the_humans_changed_per_source_and_batch() {
    for db in common::backends().await {
        let backend = db.backend;
        let app = TestApp::new(db).await;
        let store = &app.state.store;
        let lee = app.user("lee", Role::Lead).await;
        let p = store.create_project("P", cairn::domain::TaskType::PickPlace, Some(lee.id), 0).await.expect("p").id;
        let b1 = common::insert_episodes(store, p, "b1", 3, 60).await;
        let b2 = common::insert_episodes(store, p, "b2", 2, 60).await;
        let all: Vec<i64> = b1.iter().chain(&b2).copied().collect();
        for &e in &all {
            store_detectors(&app, p, e, 0.9).await;
        }
        // An imported source: success on every episode, events (release at 60) on b2's first.
        let lead = app.login("lee").await;
        let mut labels: Vec<Value> =
            all.iter().map(|e| json!({"episode_id": e, "success": true, "confidence": 0.8})).collect();
        labels[3]["events"] = json!([ev("first_contact", 10), ev("release", 60)]);
        let r = app
            .post(&format!("/api/v1/projects/{p}/prelabels"), &lead, json!({"source": "vlm", "labels": labels}))
            .await;
        assert_eq!(r.status, 200, "{backend}: {}", r.text());

        // The human records, per episode (slot 0, slot 1). Events are not required by the
        // pick-place protocol: a record without events does not compare the contact detector.
        let records: [[Value; 2]; 5] = [
            // b1 e1: the same; first contact at 16 (6 > 5: moved).
            [human(|_| {}), human(|r| r["events"][0]["frame"] = json!(16))],
            // b1 e2: release at 45 (5: within); a stable grasp added.
            [
                human(|r| r["events"][1]["frame"] = json!(45)),
                human(|r| r["events"].as_array_mut().expect("events").push(ev("stable_grasp", 20))),
            ],
            // b1 e3: success flipped; grasp starts at 14 (4 > 3: a boundary moved).
            [
                human(|r| {
                    r["success"] = json!(false);
                    r["score"] = json!(10);
                    r["failure_cause"] = json!("grasp");
                }),
                human(|r| r["segments"] = json!([seg("reach", 0, 14), seg("grasp", 14, 30), seg("place", 30, 60)])),
            ],
            // b2 e4: the same twice (vlm's release at 60 is 10 from 50: moved, twice).
            [human(|_| {}), human(|_| {})],
            // b2 e5: no events (contact not compared); the same.
            [human(|r| r["events"] = json!([])), human(|_| {})],
        ];
        let (u1, u2) = (app.user("a1", Role::Annotator).await, app.user("a2", Role::Annotator).await);
        for (slot, u) in [&u1, &u2].into_iter().enumerate() {
            store.add_member(p, u.id, 0).await.expect("member");
            for _ in 0..all.len() {
                let a = store.next_assignment_with(p, u.id, 2, 0).await.expect("next").expect("assignment");
                let i = all.iter().position(|e| *e == a.episode_id).expect("ours");
                let rec = &records[i][slot];
                store.submit(&a, &rec.to_string(), rec["success"] == true, "[]", 1, 0).await.expect("submit");
            }
        }
        // b1 e3 reconciled: success, place from 40 (10 > 3: a boundary moved).
        store.open_reconciliation(p, b1[2], "[]", 0).await.expect("open");
        let item = store.reconciliations(p).await.expect("items").into_iter().find(|r| r.episode_id == b1[2]);
        let reconciled =
            human(|r| r["segments"] = json!([seg("reach", 0, 10), seg("grasp", 10, 40), seg("place", 40, 60)]));
        store
            .resolve_reconciliation(item.expect("item").id, &reconciled.to_string(), "checked", lee.id, 0)
            .await
            .expect("resolve");
        // Neither an episode with a pre-label and no human record nor one with a record and no
        // pre-label counts.
        let lone = common::insert_episode(store, p, "b2", "lone", 60).await;
        store_detectors(&app, p, lone, 0.9).await;

        let r = app.get(&format!("/api/v1/projects/{p}/corrections"), &lead).await;
        assert_eq!(r.status, 200, "{backend}: {}", r.text());
        let body = r.json();
        let (sources, batches) = (&body["sources"], &body["batches"]);
        // cairn.contact, b1: e1 2 + e2 2 + e3 3 (with the reconciled record) compared; e1's
        // second and e2's second corrected. b2: e4 2 + e5 1. Over the project 2 of 10 = 20%,
        // which is not above 20%.
        assert_eq!(figures(find(batches, "cairn.contact", Some("b1"))), (7, 2, "needs_work".into()), "{backend}");
        assert_eq!(figures(find(batches, "cairn.contact", Some("b2"))), (3, 0, "sample_review".into()), "{backend}");
        let contact = find(sources, "cairn.contact", None);
        assert_eq!(figures(contact), (10, 2, "full_review".into()), "{backend}");
        assert_eq!(contact["version"], 1, "{backend}: the detector version the rows were stored at");
        assert_eq!(contact["rate"].as_f64(), Some(0.2), "{backend}");
        assert_eq!(
            contact["counts"],
            json!({"events_moved": 1, "events_added": 1, "events_removed": 0, "boundaries_moved": 0,
                   "boundaries_added": 0, "boundaries_removed": 0, "success_flipped": 0}),
            "{backend}"
        );
        // cairn.phases: segments are required, so all 7 + 4 compare; e3's second annotation
        // and its reconciled record moved a boundary each: 2 of 11.
        assert_eq!(figures(find(batches, "cairn.phases", Some("b1"))), (7, 2, "needs_work".into()), "{backend}");
        let phases = find(sources, "cairn.phases", None);
        assert_eq!(figures(phases), (11, 2, "full_review".into()), "{backend}");
        assert_eq!(phases["counts"]["boundaries_moved"], 2, "{backend}");
        // cairn.success: only e3's first flipped it: 1 of 11 is below 10%.
        assert_eq!(figures(find(sources, "cairn.success", None)), (11, 1, "sample_review".into()), "{backend}");
        assert_eq!(figures(find(batches, "cairn.success", Some("b1"))), (7, 1, "full_review".into()), "{backend}");
        // vlm: the same flip in b1; in b2 both of e4's annotations moved its release.
        assert_eq!(figures(find(batches, "vlm", Some("b2"))), (4, 2, "needs_work".into()), "{backend}");
        let vlm = find(sources, "vlm", None);
        assert_eq!(figures(vlm), (11, 3, "needs_work".into()), "{backend}");
        assert_eq!(vlm["version"], Value::Null, "{backend}: an imported source has no detector version");
        assert_eq!(
            (vlm["counts"]["events_moved"].as_i64(), vlm["counts"]["success_flipped"].as_i64()),
            (Some(2), Some(1))
        );

        // The evaluation: final labels are e3's reconciled record and e4's consensus (e1, e2
        // and e5 disagree beyond the tolerances). Events 4 of 4; boundaries: e3's place (40
        // vs 30) is out, 3 of 4; success 2 of 2.
        let e = &body["evaluation"];
        assert_eq!(
            (&e["episodes"], &e["events_within"], &e["events"], &e["boundaries_within"], &e["boundaries"]),
            (&json!(2), &json!(4), &json!(4), &json!(3), &json!(4)),
            "{backend}: {e}"
        );
        assert_eq!((&e["success_right"], &e["success"], &e["boundaries_share"]), (&json!(2), &json!(2), &json!(0.75)));

        // The dashboard shows the same figures with their reading.
        let page = app.get(&format!("/projects/{p}/dashboard"), &lead).await.text();
        assert!(page.contains("id=\"corrections\""), "{backend}");
        let row = page.split("data-source=\"vlm\" data-batch=\"all batches\"").nth(1).expect("vlm row");
        let row = row.split("</tr>").next().expect("row");
        assert!(row.contains(">27%<") && row.contains("the automation needs work"), "{backend}: {row}");
        assert!(page.contains("3 of 4 (75%)"), "{backend}: the evaluation card");

        // Annotators see neither.
        let ann = app.login("a1").await;
        assert_eq!(app.get(&format!("/api/v1/projects/{p}/corrections"), &ann).await.status, 403, "{backend}");
    }
}

/// The detectors' rows at `version`: contact `events`, the usual segments, a judged success.
async fn store_version(app: &TestApp, project: i64, episode: i64, version: i64, events: Value) {
    let fused = json!({"segments": detected_segments(), "events": events, "reason": "test"}).to_string();
    let rows = [
        DetectedLabel {
            source: "cairn.contact",
            success: true,
            confidence: 0.9,
            judges_success: false,
            extra: json!({ "events": events }).to_string(),
        },
        DetectedLabel {
            source: "cairn.phases",
            success: true,
            confidence: 0.9,
            judges_success: false,
            extra: json!({"segments": detected_segments()}).to_string(),
        },
        DetectedLabel { source: "cairn.success", success: true, confidence: 0.9, judges_success: true, extra: fused },
    ];
    app.state.store.store_detection(project, episode, version, Ok(&rows), 0).await.expect("detection");
}

/// A re-run of the detectors at a new version replaces the rows the gate, tier 1 and the
/// evaluation read, but the correction rates keep the old version's figures beside the new
/// one's: per source and version. A re-run at the same version replaces that version's.
#[tokio::test]
async fn a_new_detector_version_keeps_the_old_versions_correction_rate() {
    for db in common::backends().await {
        let backend = db.backend;
        let app = TestApp::new(db).await;
        let store = &app.state.store;
        let lee = app.user("lee", Role::Lead).await;
        let p = store.create_project("P", cairn::domain::TaskType::PickPlace, Some(lee.id), 0).await.expect("p").id;
        let e = common::insert_episodes(store, p, "b1", 2, 60).await;
        // Version 1 puts first contact at 10 on both episodes; every human record says 16
        // (6 frames: beyond ±5, a move) and keeps the release at 50 and the segments.
        for &x in &e {
            store_version(&app, p, x, 1, detected_events()).await;
        }
        let (u1, u2) = (app.user("a1", Role::Annotator).await, app.user("a2", Role::Annotator).await);
        for u in [&u1, &u2] {
            store.add_member(p, u.id, 0).await.expect("member");
            for _ in 0..e.len() {
                let a = store.next_assignment_with(p, u.id, 2, 0).await.expect("next").expect("assignment");
                let rec = human(|r| r["events"][0]["frame"] = json!(16));
                store.submit(&a, &rec.to_string(), true, "[]", 1, 0).await.expect("submit");
            }
        }
        let lead = app.login("lee").await;
        let url = format!("/api/v1/projects/{p}/corrections");
        let version = |rows: &Value, source: &str, v: i64| -> Option<(i64, i64, String)> {
            let found = rows.as_array().expect("rows").iter().find(|r| r["source"] == source && r["version"] == v);
            found.map(figures)
        };
        let body = app.get(&url, &lead).await.json();
        assert_eq!(version(&body["sources"], "cairn.contact", 1), Some((4, 4, "needs_work".into())), "{backend}");
        assert_eq!(version(&body["sources"], "cairn.contact", 2), None, "{backend}: no version 2 yet");

        // Version 2 fixes first contact on e0 (16) and fails on e1 (no rows of its own).
        store_version(&app, p, e[0], 2, json!([ev("first_contact", 16), ev("release", 50)])).await;
        store.store_detection(p, e[1], 2, Err("reading the media: test"), 0).await.expect("failed");
        let body = app.get(&url, &lead).await.json();
        let (sources, batches) = (&body["sources"], &body["batches"]);
        // Version 1 is as it was: both episodes' rows of version 1 are kept, e1's too.
        assert_eq!(version(sources, "cairn.contact", 1), Some((4, 4, "needs_work".into())), "{backend}");
        assert_eq!(version(batches, "cairn.contact", 1), Some((4, 4, "needs_work".into())), "{backend}");
        // Version 2: e0's two records, neither corrected.
        assert_eq!(version(sources, "cairn.contact", 2), Some((2, 0, "sample_review".into())), "{backend}");
        assert_eq!(version(sources, "cairn.phases", 1), Some((4, 0, "sample_review".into())), "{backend}");
        assert_eq!(version(sources, "cairn.phases", 2), Some((2, 0, "sample_review".into())), "{backend}");
        assert_eq!(version(sources, "cairn.success", 2), Some((2, 0, "sample_review".into())), "{backend}");
        // The current rows are version 2's only: the evaluation sees e0 (e1 has none now).
        assert_eq!(body["evaluation"]["episodes"], 1, "{backend}");
        assert_eq!((&body["evaluation"]["events_within"], &body["evaluation"]["events"]), (&json!(2), &json!(2)));
        assert!(store.episode_prelabels(e[1]).await.expect("rows").is_empty(), "{backend}");

        // The dashboard lists both versions, each with its own rate.
        let page = app.get(&format!("/projects/{p}/dashboard"), &lead).await.text();
        let row = |v: &str| -> String {
            let marker = format!(r#"data-source="cairn.contact" data-batch="all batches" data-version="{v}""#);
            let after = page.split(marker.as_str()).nth(1).unwrap_or_else(|| panic!("{v} row"));
            after.split("</tr>").next().expect("row").to_owned()
        };
        assert!(row("v1").contains(">100%<") && row("v1").contains("needs work"), "{backend}: {}", row("v1"));
        assert!(row("v2").contains(">0%<") && row("v2").contains("can be sampled"), "{backend}: {}", row("v2"));

        // A re-run at version 2 replaces version 2's rows: first contact at 30 is a move.
        store_version(&app, p, e[0], 2, json!([ev("first_contact", 30), ev("release", 50)])).await;
        let body = app.get(&url, &lead).await.json();
        assert_eq!(version(&body["sources"], "cairn.contact", 2), Some((2, 2, "needs_work".into())), "{backend}");
        assert_eq!(version(&body["sources"], "cairn.contact", 1), Some((4, 4, "needs_work".into())), "{backend}");
    }
}

/// `--evaluate` (and the dashboard's card) counts success accuracy only over calls that judge
/// success: a success detector that could not tell (no gripper command, `judges_success`
/// false) made no call to be right or wrong about, as the correction rates already read it.
#[tokio::test]
async fn evaluation_counts_only_success_calls_that_judge_success() {
    for db in common::backends().await {
        let backend = db.backend;
        let app = TestApp::new(db).await;
        let store = &app.state.store;
        let lee = app.user("lee", Role::Lead).await;
        let p = store.create_project("P", cairn::domain::TaskType::PickPlace, Some(lee.id), 0).await.expect("p").id;
        let e = common::insert_episodes(store, p, "b1", 3, 60).await;
        // e0: judged success (right); e1: judged failure (wrong); e2: an unjudged "failure"
        // (the detector could not tell), which must not count as a wrong call.
        store_detectors_calling(&app, p, e[0], 0.9, true, true).await;
        store_detectors_calling(&app, p, e[1], 0.9, false, true).await;
        store_detectors_calling(&app, p, e[2], 0.9, false, false).await;
        let (u1, u2) = (app.user("a1", Role::Annotator).await, app.user("a2", Role::Annotator).await);
        for u in [&u1, &u2] {
            store.add_member(p, u.id, 0).await.expect("member");
            for _ in 0..e.len() {
                let a = store.next_assignment_with(p, u.id, 2, 0).await.expect("next").expect("assignment");
                let rec = human(|_| {});
                store.submit(&a, &rec.to_string(), true, "[]", 1, 0).await.expect("submit");
            }
        }
        let project = store.project(p).await.expect("project");
        let s = cairn::workflow::detect_fit::evaluate(&app.state, &project).await.expect("eval");
        // Three consensus final labels (all successes); events and boundaries as detected.
        assert_eq!((s.episodes, s.events_within, s.events), (3, 6, 6), "{backend}: {s:?}");
        assert_eq!((s.success_right, s.success), (1, 2), "{backend}: e0 right, e1 wrong, e2 not judged");
        let lead = app.login("lee").await;
        let body = app.get(&format!("/api/v1/projects/{p}/corrections"), &lead).await.json();
        assert_eq!((&body["evaluation"]["success_right"], &body["evaluation"]["success"]), (&json!(1), &json!(2)));
        // The rows themselves are all still there for whoever reads them.
        let rows = store.project_detections(p).await.expect("rows");
        assert_eq!(rows.iter().filter(|r| r.1 == "cairn.success").count(), 3, "{backend}");
    }
}

async fn set_queue(app: &TestApp, lead: &Auth, p: i64, by_uncertainty: bool) {
    let url = format!("/api/v1/projects/{p}/protocol");
    let mut body = app.get(&url, lead).await.json()["protocol"].clone();
    body["queue"] = json!({"by_uncertainty": by_uncertainty});
    let r = app.call(Method::PUT, &url, lead, Some(body)).await;
    assert_eq!(r.status, 201, "{}", r.text());
}

/// The episodes `next` hands `who` one after another (each submitted before the next), up
/// to `n`; fewer when the queue empties (204).
async fn queue(app: &TestApp, who: &Auth, p: i64, n: usize) -> Vec<i64> {
    let mut out = Vec::new();
    for _ in 0..n {
        let r = app.post(&format!("/api/v1/projects/{p}/next"), who, json!({})).await;
        if r.status == 204 {
            break;
        }
        assert_eq!(r.status, 200, "{}", r.text());
        let a = r.json()["assignment"].clone();
        let assignment = app.state.store.assignment(a["id"].as_i64().expect("id")).await.expect("assignment");
        let rec = common::flows::record(true, 90, json!({}));
        app.state.store.submit(&assignment, &rec.to_string(), true, "[]", 1, 0).await.expect("submit");
        out.push(assignment.episode_id);
    }
    out
}

#[tokio::test]
async fn next_hands_out_the_least_confident_episodes_first_when_the_protocol_says_so() {
    for db in common::backends().await {
        let backend = db.backend;
        let app = TestApp::new(db).await;
        let store = &app.state.store;
        let lee = app.user("lee", Role::Lead).await;
        let lead = app.login("lee").await;
        let mut teams = Vec::new();
        for (name, on) in [("Off", false), ("On", true)] {
            let p =
                store.create_project(name, cairn::domain::TaskType::PickPlace, Some(lee.id), 0).await.expect("p").id;
            // e0 0.9 (the detectors' lowest), e1 0.3 (an imported 0.3 beside the detectors'
            // 0.9), e2 without a pre-label, e3 0.6.
            let e = common::insert_episodes(store, p, "b", 4, 60).await;
            store_detectors(&app, p, e[0], 0.9).await;
            store_detectors(&app, p, e[1], 0.9).await;
            let labels = json!([{"episode_id": e[1], "success": true, "confidence": 0.3},
                                {"episode_id": e[3], "success": true, "confidence": 0.6}]);
            let r = app
                .post(&format!("/api/v1/projects/{p}/prelabels"), &lead, json!({"source": "vlm", "labels": labels}))
                .await;
            assert_eq!(r.status, 200, "{}", r.text());
            set_queue(&app, &lead, p, on).await;
            teams.push((p, e));
        }
        for name in ["a1", "a2"] {
            let u = app.user(name, Role::Annotator).await;
            for (p, _) in &teams {
                store.add_member(*p, u.id, 0).await.expect("member");
            }
        }
        let (a1, a2) = (app.login("a1").await, app.login("a2").await);
        let (off, e) = &teams[0];
        assert_eq!(queue(&app, &a1, *off, 4).await, e.clone(), "{backend}: off, ingest order");
        let (on, e) = &teams[1];
        // A second annotator after the first's first: the least confident episode still comes
        // first (confidence before the fewest-assignments order).
        assert_eq!(queue(&app, &a1, *on, 1).await, [e[1]], "{backend}");
        assert_eq!(queue(&app, &a2, *on, 1).await, [e[1]], "{backend}");
        // A re-import lowers e0 below e3: the kept confidence follows the write.
        let labels = json!([{"episode_id": e[0], "success": true, "confidence": 0.1}]);
        let r = app
            .post(&format!("/api/v1/projects/{on}/prelabels"), &lead, json!({"source": "vlm", "labels": labels}))
            .await;
        assert_eq!(r.status, 200, "{}", r.text());
        assert_eq!(queue(&app, &a1, *on, 3).await, [e[0], e[3], e[2]], "{backend}: 0.1, 0.6, then none");
        // The detectors' re-run replaces their rows and keeps the column in step too: e2 at
        // 0.2 now comes before e3 (0.6) for a2, who has had e1.
        store_detectors(&app, *on, e[2], 0.2).await;
        assert_eq!(queue(&app, &a2, *on, 3).await, [e[0], e[2], e[3]], "{backend}");
    }
}
