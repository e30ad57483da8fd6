//! Versioned protocols: defaults from the task type, new versions by leads only, validation
//! naming the field, edge-case notes by reviewers, and annotations that record the version
//! they were made under and obey its metadata fields and vocabulary. Every backend.

mod common;

use axum::http::Method;
use cairn::domain::Role;
use common::TestApp;
use serde_json::{Value, json};

#[tokio::test]
async fn protocols_are_versioned_validated_and_recorded_on_annotations() {
    for db in common::backends().await {
        let backend = db.backend;
        let app = TestApp::new(db).await;
        let store = app.state.store.clone();
        let lee = app.user("lee", Role::Lead).await;
        let rev = app.user("rev", Role::Reviewer).await;
        let ann = app.user("ann", Role::Annotator).await;
        let p = store.create_project("P", cairn::domain::TaskType::PickPlace, Some(lee.id), 0).await.expect("p");
        for u in [rev.id, ann.id] {
            store.add_member(p.id, u, 0).await.expect("member");
        }
        common::ingest_fixture(&app, p.id, "b", "flat.hdf5").await;
        let (lead, reviewer, annotator) = (app.login("lee").await, app.login("rev").await, app.login("ann").await);
        let url = format!("/api/v1/projects/{}/protocol", p.id);

        // Version 1: the pick-place defaults of shared/domain.md.
        let v1 = app.get(&url, &annotator).await.json();
        assert_eq!(v1["version"], 1);
        assert_eq!(v1["protocol"]["phases"], json!(["reach", "grasp", "transport", "place"]));
        assert_eq!(v1["protocol"]["expected_secs"], json!({"min": 30, "max": 60}));
        assert_eq!(v1["protocol"]["thresholds"]["coverage"], 0.8);

        // Leads save version 2; others may not; bad protocols name the field.
        let mut body = v1["protocol"].clone();
        body["metadata_fields"] =
            json!([{"name": "lighting", "type": "choice", "required": true, "allowed": ["good", "dim"]}]);
        body["vocabulary"] = json!({"objects": [{"name": "cube", "aliases": ["block"]}], "colours": ["red"], "shapes": ["small"],
            "verbs": {"pick": ["grasp"], "place": ["put"]}, "spatial": ["on", "up"], "other": ["the", "and", "it", "tray"]});
        assert_eq!(app.call(Method::PUT, &url, &annotator, Some(body.clone())).await.status, 403);
        assert_eq!(app.call(Method::PUT, &url, &reviewer, Some(body.clone())).await.status, 403);
        let mut bad = body.clone();
        bad["thresholds"]["reconcile"] = json!(0.9);
        let r = app.call(Method::PUT, &url, &lead, Some(bad)).await;
        assert_eq!((r.status.as_u16(), r.json()["error"]["field"].as_str()), (422, Some("thresholds.reconcile")));
        let mut bad = body.clone();
        bad["events"] = json!(["sneeze"]);
        assert_eq!(app.call(Method::PUT, &url, &lead, Some(bad)).await.json()["error"]["field"], "events");
        let r = app.call(Method::PUT, &url, &lead, Some(body)).await;
        assert_eq!(r.status, 201, "{}", r.text());
        assert_eq!(r.json()["version"], 2);
        assert_eq!(r.json()["versions"].as_array().map(Vec::len), Some(2));

        // Reviewers note edge cases on a version.
        let note = json!({"text": "a cup knocked over but upright at the end counts as success", "version": 1});
        assert_eq!(app.post(&format!("{url}/notes"), &annotator, note.clone()).await.status, 403);
        let r = app.post(&format!("{url}/notes"), &reviewer, note).await;
        assert_eq!((r.status.as_u16(), r.json()["version"].as_i64()), (201, Some(1)), "{}", r.text());
        assert_eq!(app.post(&format!("{url}/notes"), &reviewer, json!({"text": "x", "version": 9})).await.status, 422);
        assert_eq!(app.get(&url, &annotator).await.json()["notes"].as_array().map(Vec::len), Some(1));

        // An annotation under version 2: the required metadata field and the vocabulary apply.
        let a = app.post(&format!("/api/v1/projects/{}/next", p.id), &annotator, json!({})).await.json();
        let id = a["assignment"]["id"].as_i64().expect("id");
        assert_eq!(a["protocol_version"], 2);
        assert_eq!(a["protocol"]["metadata_fields"][0]["name"], "lighting");
        common::flows::watch(&app, &annotator, id, 20_000).await;
        let mut rec = json!({"success": true, "score": 90, "confidence": 0.9, "difficulty": 0.2,
            "instruction": "pick up the small red cube and put it on the tray",
            "segments": [{"phase": "reach", "start_frame": 0, "end_frame": 5}, {"phase": "grasp", "start_frame": 5, "end_frame": 10},
                         {"phase": "transport", "start_frame": 10, "end_frame": 15}, {"phase": "place", "start_frame": 15, "end_frame": 20}],
            "events": [], "metadata": {}});
        let submit = format!("/api/v1/assignments/{id}/submit");
        assert_eq!(app.post(&submit, &annotator, rec.clone()).await.json()["error"]["field"], "metadata.lighting");
        rec["metadata"] = json!({"lighting": "neon"});
        assert_eq!(app.post(&submit, &annotator, rec.clone()).await.json()["error"]["field"], "metadata.lighting");
        rec["metadata"] = json!({"lighting": "dim"});
        rec["instruction"] = json!("pick up the small red block and put it on the tray");
        let r = app.post(&submit, &annotator, rec.clone()).await.json();
        let failed = common::flows::failed_gates(&r);
        assert_eq!(failed, ["instruction_vocabulary"], "{backend}: an alias of cube: {r}");
        rec["instruction"] = json!("pick up the small red cube and put it on the tray");
        let r = app.post(&submit, &annotator, rec).await;
        assert_eq!((r.status.as_u16(), r.json()["status"].as_str()), (201, Some("accepted")), "{}", r.text());
        let version: Option<i64> = sqlx_version(&app, id).await;
        assert_eq!(version, Some(2), "{backend}: the annotation records its protocol version");
    }
}

async fn sqlx_version(app: &TestApp, assignment: i64) -> Option<i64> {
    let v: Value = app.get(&format!("/api/v1/assignments/{assignment}"), &app.login("lee").await).await.json();
    assert_eq!(v["assignment"]["status"], "submitted");
    app.state.store.annotation_protocol_version(assignment).await.expect("query")
}

/// Posts a form.
async fn form(app: &TestApp, path: &str, auth: &common::Auth, body: &str) -> common::Resp {
    app.raw(Method::POST, path, auth, Some(body.as_bytes().to_vec()), "application/x-www-form-urlencoded").await
}

/// The pick-place defaults as the protocol form posts them, with `extra` pairs appended
/// (a later pair of the same name wins).
fn form_body(extra: &[(&str, &str)]) -> String {
    let mut pairs: Vec<(String, String)> = vec![
        ("required.success", "on"),
        ("required.language", "on"),
        ("required.segments", "on"),
        ("phases", "reach\ngrasp\ntransport\nplace"),
        ("segment_count.min", "4"),
        ("segment_count.max", "6"),
        ("events.first_contact", "on"),
        ("events.release", "on"),
        ("language", "on"),
        ("episodes_differ", "on"),
        ("expected_secs.min", "30"),
        ("expected_secs.max", "60"),
        ("thresholds.coverage", "0.8"),
        ("thresholds.speed", "0.6"),
        ("thresholds.ship", "0.8"),
        ("thresholds.reconcile", "0.6"),
        ("thresholds.boundary_frames", "3"),
        ("thresholds.event_frames", "5"),
        ("thresholds.min_items", "10"),
        ("overlap", "2"),
        ("tier1.min_confidence", "0.9"),
        ("tier1.spot_check", "0.1"),
    ]
    .into_iter()
    .map(|(k, v)| (k.to_owned(), v.to_owned()))
    .collect();
    for (k, v) in extra {
        pairs.retain(|(x, _)| x != k);
        pairs.push(((*k).to_owned(), (*v).to_owned()));
    }
    pairs.iter().map(|(k, v)| format!("{}={}", enc(k), enc(v))).collect::<Vec<_>>().join("&")
}

fn enc(s: &str) -> String {
    s.bytes()
        .map(|b| match b {
            b'A'..=b'Z' | b'a'..=b'z' | b'0'..=b'9' | b'-' | b'.' | b'_' => (b as char).to_string(),
            _ => format!("%{b:02X}"),
        })
        .collect()
}

#[tokio::test]
async fn the_protocol_page_edits_versions_and_notes() {
    for db in common::backends().await {
        let backend = db.backend;
        let app = TestApp::new(db).await;
        let store = app.state.store.clone();
        let lee = app.user("lee", Role::Lead).await;
        let p = store.create_project("P", cairn::domain::TaskType::PickPlace, Some(lee.id), 0).await.expect("p");
        for (name, role) in [("rev", Role::Reviewer), ("ann", Role::Annotator)] {
            let u = app.user(name, role).await;
            store.add_member(p.id, u.id, 0).await.expect("member");
        }
        let (lead, reviewer, annotator) = (app.login("lee").await, app.login("rev").await, app.login("ann").await);
        let url = format!("/projects/{}/protocol", p.id);

        // Everyone in the project reads it; only a lead gets an enabled form.
        let html = app.get(&url, &annotator).await.text();
        assert!(
            html.contains("<fieldset disabled>") && html.contains(">reach\ngrasp\ntransport\nplace</textarea>"),
            "{html}"
        );
        assert!(!html.contains("save-protocol") && !html.contains("Add note"));
        let html = app.get(&url, &lead).await.text();
        assert!(html.contains("<fieldset>") && html.contains("Save as version 2"), "{backend}");
        assert_eq!(form(&app, &url, &annotator, &form_body(&[])).await.status, 403);
        assert_eq!(form(&app, &url, &reviewer, &form_body(&[])).await.status, 403);

        // A refused save keeps what was typed and marks the field.
        let bad = form_body(&[("thresholds.reconcile", "0.9"), ("phases", "reach\ngrasp\nlift")]);
        let r = form(&app, &url, &lead, &bad).await;
        assert_eq!(r.status, 422);
        let html = r.text();
        assert!(html.contains("<code>thresholds.reconcile</code>: must not be above thresholds.ship"), "{html}");
        assert!(
            html.contains(r#"name="thresholds.reconcile" type="number" step="0.01" value="0.9" aria-invalid="true""#),
            "{html}"
        );
        assert!(html.contains(">reach\ngrasp\nlift</textarea>"), "the typed phases are kept");
        // The form posted three blank metadata rows; the page shows three blank rows again.
        let blank = form_body(&[
            ("metadata_fields[0].name", ""),
            ("metadata_fields[1].name", ""),
            ("metadata_fields[2].name", ""),
            ("thresholds.ship", "0.5"),
        ]);
        let html = form(&app, &url, &lead, &blank).await.text();
        assert_eq!(html.matches("].name\" value=\"\"").count(), 3, "{html}");
        let r = form(&app, &url, &lead, &form_body(&[("overlap", "two")])).await;
        assert!(r.text().contains("<code>overlap</code>: &#34;two&#34; is not a valid number"), "{}", r.text());
        assert_eq!(app.get(&format!("/api/v1/projects/{}/protocol", p.id), &lead).await.json()["version"], 1);

        // A good save is version 2, exactly as the form said, and its vocabulary and custom
        // field are what the API returns.
        let good = form_body(&[
            ("phases", "reach\ngrasp\ntransport\nplace\nretreat"),
            ("segment_count.max", "7"),
            ("vocabulary.objects", "cup: mug, beaker\ntray"),
            ("vocabulary.colours", "red, blue"),
            ("vocabulary.verbs", "pick: grasp, grab"),
            ("metadata_fields[0].name", "lighting"),
            ("metadata_fields[0].type", "choice"),
            ("metadata_fields[0].required", "on"),
            ("metadata_fields[0].allowed", "good, dim"),
            ("tier1.enabled", "on"),
        ]);
        let r = form(&app, &url, &lead, &good).await;
        assert_eq!(r.status, 200, "{}", r.text());
        assert!(r.text().contains("Saved as version 2"));
        let v = app.get(&format!("/api/v1/projects/{}/protocol", p.id), &annotator).await.json();
        assert_eq!(v["version"], 2);
        let body = &v["protocol"];
        assert_eq!(body["phases"], json!(["reach", "grasp", "transport", "place", "retreat"]));
        assert_eq!(body["segment_count"], json!([4, 7]));
        assert_eq!(body["events"], json!(["first_contact", "release"]));
        assert_eq!(
            body["vocabulary"]["objects"],
            json!([{"name": "cup", "aliases": ["mug", "beaker"]}, {"name": "tray", "aliases": []}])
        );
        assert_eq!(body["vocabulary"]["verbs"], json!({"pick": ["grasp", "grab"]}));
        assert_eq!(
            body["metadata_fields"],
            json!([{"name": "lighting", "type": "choice", "required": true, "allowed": ["good", "dim"]}])
        );
        assert_eq!(body["tier1"], json!({"enabled": true, "min_confidence": 0.9, "spot_check": 0.1}));
        assert_eq!(body["required"], json!(["success", "language", "segments"]));

        // Reviewers add edge-case notes from the page; they are listed under their version.
        let notes = format!("{url}/notes");
        assert_eq!(form(&app, &notes, &annotator, "version=1&text=no").await.status, 403);
        let r = form(&app, &notes, &reviewer, "version=1&text=a+cup+upright+at+the+end+counts").await;
        assert_eq!(r.status, 303, "{}", r.text());
        assert_eq!(form(&app, &notes, &reviewer, "version=1&text=+").await.status, 422);
        let html = app.get(&url, &annotator).await.text();
        assert!(html.contains("a cup upright at the end counts <span class=\"muted\">— rev,"), "{html}");
        assert!(html.contains("<strong>v2</strong> <span class=\"muted\">by lee,"), "{html}");
    }
}

/// The protocol page's one detector field: whether annotators see the detectors' suggestions.
/// Ticking it saves a version with the flag on and the detectors' other parameters (set
/// through the API) kept; the page shows it ticked; unticking turns it off again.
#[tokio::test]
async fn the_protocol_page_sets_the_suggestions_flag_and_keeps_the_detector_numbers() {
    for db in common::backends().await {
        let backend = db.backend;
        let app = TestApp::new(db).await;
        let lee = app.user("lee", Role::Lead).await;
        let p =
            app.state.store.create_project("P", cairn::domain::TaskType::PickPlace, Some(lee.id), 0).await.expect("p");
        let lead = app.login("lee").await;
        let api = format!("/api/v1/projects/{}/protocol", p.id);
        let mut v1 = app.get(&api, &lead).await.json()["protocol"].clone();
        assert_eq!(v1["detectors"]["suggestions_for_annotators"], false, "{backend}: blind by default");
        v1["detectors"]["force_onset_n"] = serde_json::json!(3.5);
        assert_eq!(app.call(axum::http::Method::PUT, &api, &lead, Some(v1)).await.status.as_u16(), 201);
        let url = format!("/projects/{}/protocol", p.id);
        let html = app.get(&url, &lead).await.text();
        assert!(
            html.contains(r#"name="detectors.suggestions_for_annotators" id="suggestions-flag">"#),
            "{backend}: unticked"
        );
        for (ticked, on) in [(true, true), (false, false)] {
            let extra: &[(&str, &str)] = if ticked { &[("detectors.suggestions_for_annotators", "on")] } else { &[] };
            let r = form(&app, &url, &lead, &form_body(extra)).await;
            assert_eq!(r.status, 200, "{backend}: {}", r.text());
            assert_eq!(
                r.text().contains(r#"id="suggestions-flag" checked>"#),
                on,
                "{backend}: the saved version's page shows the flag"
            );
            let d = app.get(&api, &lead).await.json()["protocol"]["detectors"].clone();
            assert_eq!(d["suggestions_for_annotators"], on, "{backend}");
            assert_eq!(d["force_onset_n"].as_f64(), Some(3.5), "{backend}: the API's numbers are kept");
        }
    }
}
