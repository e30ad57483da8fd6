//! Versioned protocols: defaults from the task type, new versions by leads only, validation
//! naming the field, edge-case notes by reviewers, and annotations that record the version
//! they were made under and obey its metadata fields and vocabulary. Every backend.

mod common;

use axum::http::Method;
use cairn::domain::Role;
use cairn::ingest::pipeline::{Outcome, Request};
use common::{TestApp, fixtures};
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
        let req = Request {
            project_id: p.id,
            batch: "b".into(),
            path: fixtures().join("flat.hdf5"),
            source_name: "flat.hdf5".into(),
            created_by: None,
            options: Default::default(),
        };
        assert!(matches!(app.state.ingestor.ingest(req, |_| {}).await.expect("ingest"), Outcome::Ingested { .. }));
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
        app.post(
            &format!("/api/v1/assignments/{id}/heartbeat"),
            &annotator,
            json!({"displayed": {"left": [[0, 19]]}, "active_ms": 20_000}),
        )
        .await;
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
        let failed: Vec<&str> = r["gates"]
            .as_array()
            .expect("gates")
            .iter()
            .filter(|g| g["passed"] == false)
            .filter_map(|g| g["code"].as_str())
            .collect();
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
