//! Export end to end on every backend: gating (an unready batch refused, a halted one never
//! exported, a reconciled episode exported as reconciled, an open item excluded), bad input
//! naming its field, the API's job life cycle, the manifest, the streamed archive, the
//! restart recovery, and determinism (the same state and options give byte-identical data
//! files).

mod common;

use cairn::domain::Role;
use common::TestApp;
use serde_json::{Value, json};

fn record(success: bool, score: i64, cut: i64, instruction: &str) -> Value {
    json!({"success": success, "score": score, "failure_cause": if success { Value::Null } else { json!("grasp") },
        "borderline": false, "confidence": 0.8, "difficulty": 0.4, "instruction": instruction,
        "segments": [{"phase": "reach", "start_frame": 0, "end_frame": cut, "arm": null}], "events": [], "metadata": {}})
}

async fn wait_done(app: &TestApp, id: i64, auth: &common::Auth) -> Value {
    for _ in 0..200 {
        let v = app.get(&format!("/api/v1/exports/{id}"), auth).await.json();
        if v["state"] != "running" {
            return v;
        }
        tokio::time::sleep(std::time::Duration::from_millis(25)).await;
    }
    panic!("export {id} did not finish");
}

#[tokio::test]
async fn gating_final_labels_api_manifest_archive_and_determinism() {
    for db in common::backends().await {
        let backend = db.backend;
        let app = TestApp::new(db).await;
        let store = app.state.store.clone();
        let (ann, bob, lead) = (
            app.user("ann", Role::Annotator).await,
            app.user("bob", Role::Annotator).await,
            app.user("lead", Role::Lead).await,
        );
        app.user("outsider", Role::Lead).await;
        let p = store.create_project("P", cairn::domain::TaskType::PickPlace, None, 0).await.expect("p");
        for u in [ann.id, bob.id, lead.id] {
            store.add_member(p.id, u, 0).await.expect("member");
        }
        let protocol = store.current_protocol(p.id, p.task_type, 0).await.expect("protocol").protocol;
        // "ready": four episodes both annotators label alike (within tolerances).
        let ready = common::insert_episodes(&store, p.id, "ready", 4, 30).await;
        let scores = [(95, 91), (72, 74), (55, 50), (88, 90)];
        for (slot, user) in [ann.id, bob.id].iter().enumerate() {
            for _ in 0..4 {
                let a = store.next_assignment_with(p.id, *user, 2, 0).await.expect("next").expect("one");
                let i = ready.iter().position(|id| *id == a.episode_id).expect("ours");
                let score = if slot == 0 { scores[i].0 } else { scores[i].1 };
                let r = record(true, score, 10 + i as i64 + slot as i64, &format!("pick up the red cube number {i}"));
                store.submit(&a, &r.to_string(), true, "[]", 1, 0).await.expect("submit");
            }
        }
        // Episode 2 has an open queue item; episode 3's item is resolved by a reviewer.
        store.open_reconciliation(p.id, ready[2], "[]", 0).await.expect("open");
        store.open_reconciliation(p.id, ready[3], "[]", 0).await.expect("open");
        let items = store.reconciliations(p.id).await.expect("items");
        let item3 = items.iter().find(|i| i.episode_id == ready[3]).expect("item");
        let final3 = record(true, 85, 12, "place the red cube on the white tray");
        store.resolve_reconciliation(item3.id, &final3.to_string(), "checked", lead.id, 0).await.expect("resolve");
        // "unready": one annotation per episode (agreement not measured); "held": halted.
        let unready = common::insert_episodes(&store, p.id, "unready", 2, 30).await;
        let held = common::insert_episodes(&store, p.id, "held", 1, 30).await;
        let batches = store.batches(p.id).await.expect("batches");
        let held_batch = batches.iter().find(|b| b.name == "held").expect("held").id;
        store.halt_batch(held_batch, 1, "success: cohen_kappa 0.1 < 0.6", 0).await.expect("halt");
        let _ = (&unready, &held, &protocol);

        let lead_auth = app.login("lead").await;
        let url = format!("/api/v1/projects/{}/exports", p.id);
        // Bad input names its field; nothing ready is refused with the reasons.
        for (body, field) in [
            (json!({"format": "xml"}), "format"),
            (json!({"format": "jsonl", "batches": ["ready", "nope"]}), "batches[1]"),
            (json!({"format": "jsonl", "min_weight": 2}), "min_weight"),
            (json!({"format": "lerobot", "images": "gif"}), "images"),
        ] {
            let r = app.post(&url, &lead_auth, body).await;
            assert_eq!(
                (r.status.as_u16(), r.json()["error"]["field"].as_str()),
                (422, Some(field)),
                "{backend}: {}",
                r.text()
            );
        }
        let r = app.post(&url, &lead_auth, json!({"format": "jsonl", "batches": ["unready", "held"]})).await;
        assert_eq!(r.status, 409, "{}", r.text());
        let msg = r.json()["error"]["message"].as_str().expect("message").to_owned();
        assert!(
            msg.contains("batch held: halted: success")
                && msg.contains("batch unready: success: agreement not measured"),
            "{msg}"
        );
        // Leads and admins only: an annotator is refused, an outsider learns nothing.
        assert_eq!(app.post(&url, &app.login("ann").await, json!({"format": "jsonl"})).await.status, 403);
        // An outsider gets what a project that does not exist gets: 404.
        let outsider = app.login("outsider").await;
        for target in [url.clone(), "/api/v1/projects/999999/exports".to_owned()] {
            let r = app.post(&target, &outsider, json!({"format": "jsonl"})).await;
            assert_eq!(r.status, 404, "{target}: {}", r.text());
        }

        // The export: only the ready batch; episode 2 excluded, episode 3 reconciled.
        let r = app.post(&url, &lead_auth, json!({"format": "jsonl", "include_unready": true})).await;
        assert_eq!(r.status, 202, "{backend}: {}", r.text());
        let id = r.json()["id"].as_i64().expect("id");
        let v = wait_done(&app, id, &lead_auth).await;
        assert_eq!(v["state"], "done", "{backend}: {v}");
        let m = &v["manifest"];
        let tiers: Vec<(i64, &str)> = m["episodes"]
            .as_array()
            .expect("episodes")
            .iter()
            .map(|e| (e["episode_id"].as_i64().expect("id"), e["tier"].as_str().expect("tier")))
            .collect();
        assert_eq!(tiers, [(ready[0], "consensus"), (ready[1], "consensus"), (ready[3], "reconciled")], "{backend}");
        let reasons: Vec<(i64, &str)> = m["excluded"]
            .as_array()
            .expect("excluded")
            .iter()
            .map(|e| (e["episode_id"].as_i64().expect("id"), e["reason"].as_str().expect("reason")))
            .collect();
        assert!(reasons.contains(&(ready[2], "unresolved_disagreement")), "{reasons:?}");
        assert!(reasons.contains(&(held[0], "batch_halted")), "a halted batch never ships, include_unready or not");
        assert!(reasons.contains(&(unready[0], "not_annotated")), "{reasons:?}");
        assert_eq!(m["includes_unready"], true);
        // Weights: consensus score of episode 0 is (95 + 91) / 2 = 93 → 1.0; episode 1: 73 → 0.7.
        assert_eq!(m["episodes"][0]["weight"], 1.0);
        assert_eq!(m["episodes"][1]["weight"], 0.7);
        assert_eq!(m["created_by"], "lead");
        assert_eq!(m["protocol"]["current"], 1);

        // The archive streams every file; each matches the manifest's SHA-256.
        let dl = app.get(&format!("/api/v1/exports/{id}/download"), &lead_auth).await;
        assert_eq!((dl.status.as_u16(), dl.header("content-type")), (200, Some("application/x-tar")));
        let tmp = tempfile::tempdir().expect("tmp");
        std::fs::write(tmp.path().join("a.tar"), &dl.body).expect("write");
        let st =
            std::process::Command::new("tar").arg("-xf").arg("a.tar").current_dir(tmp.path()).status().expect("tar");
        assert!(st.success());
        let top = tmp.path().join(format!("cairn-export-{id}-jsonl"));
        for f in m["files"].as_array().expect("files") {
            let bytes = std::fs::read(top.join(f["path"].as_str().expect("path"))).expect("file in archive");
            assert_eq!(hex::encode(<sha2::Sha256 as sha2::Digest>::digest(&bytes)), f["sha256"], "{}", f["path"]);
        }
        assert!(top.join("manifest.json").exists());

        // Determinism: the same state and options give the same data files.
        let again = app.post(&url, &lead_auth, json!({"format": "jsonl", "include_unready": true})).await.json();
        let w = wait_done(&app, again["id"].as_i64().expect("id"), &lead_auth).await;
        assert_eq!(w["manifest"]["files"], m["files"], "{backend}: byte-identical data files");
        // min_weight drops episode 1 (0.7).
        let r = app
            .post(&url, &lead_auth, json!({"format": "jsonl", "batches": ["ready"], "min_weight": 0.8}))
            .await
            .json();
        assert!(r["id"].is_i64(), "{backend}: {r}");
        let w = wait_done(&app, r["id"].as_i64().expect("id"), &lead_auth).await;
        assert_eq!(w["exported"], 2, "{w}");
        assert_eq!(w["excluded_by_reason"]["below_min_weight"], 1, "{w}");
        // A writer failure (here: these test episodes have no media files for HDF5 to read)
        // fails the job with its reason and leaves no folder, staged or final.
        let r = app.post(&url, &lead_auth, json!({"format": "hdf5", "batches": ["ready"]})).await.json();
        let failed_id = r["id"].as_i64().expect("id");
        let w = wait_done(&app, failed_id, &lead_auth).await;
        assert_eq!(w["state"], "failed", "{w}");
        assert!(w["error"].as_str().is_some_and(|e| e.contains("media")), "{w}");
        let root = cairn::export::job::exports_root(&app.state.config.data_dir);
        assert!(!cairn::export::job::folder(&app.state.config.data_dir, failed_id).exists());
        assert!(!root.join(format!(".{failed_id}.partial")).exists());
        let dl = app.get(&format!("/api/v1/exports/{failed_id}/download"), &lead_auth).await;
        assert_eq!(dl.status.as_u16(), 409, "{}", dl.text());
        let list = app.get(&url, &lead_auth).await.json();
        assert_eq!(list.as_array().map(Vec::len), Some(4));
        assert_eq!(app.get(&format!("/api/v1/exports/{id}"), &app.login("ann").await).await.status, 403);
        assert_eq!(app.get(&format!("/api/v1/exports/{id}/download"), &app.login("outsider").await).await.status, 404);
        assert_eq!(app.get("/api/v1/exports/999999", &lead_auth).await.status, 404);
    }
}

#[tokio::test]
async fn a_restart_fails_running_exports_and_removes_their_folders() {
    for db in common::backends().await {
        let app = TestApp::new(db).await;
        let store = app.state.store.clone();
        let p = store.create_project("P", cairn::domain::TaskType::PickPlace, None, 0).await.expect("p");
        let id = store.create_export(p.id, None, "jsonl", "{}", 0).await.expect("row");
        let dir = cairn::export::job::folder(&app.state.config.data_dir, id);
        std::fs::create_dir_all(&dir).expect("dir");
        std::fs::write(dir.join("half.jsonl"), b"{").expect("half");
        let staging = cairn::export::job::exports_root(&app.state.config.data_dir).join(".9.partial");
        std::fs::create_dir_all(&staging).expect("staging");
        assert_eq!(cairn::export::job::recover(&app.state).await, Ok(1));
        let row = store.export(id).await.expect("row");
        assert_eq!(row.state, cairn::domain::status::ExportState::Failed);
        assert!(row.error.as_deref().is_some_and(|e| e.contains("restarted")));
        assert!(!dir.exists() && !staging.exists());
    }
}

/// Many batches through the job's pipeline (more than it reads ahead): every episode comes
/// out once, in batch order and id order within a batch, numbered 0, 1, … across batches,
/// the JSONL lines and the CSV rows in the manifest's order. The expected order is read from
/// the database, not from the export.
#[tokio::test]
async fn batches_come_out_in_order_and_numbered_across_the_pipeline() {
    for db in common::backends().await {
        let backend = db.backend;
        let app = TestApp::new(db).await;
        let store = &app.state.store;
        let (a, b) = (app.user("ann-a", Role::Annotator).await, app.user("ann-b", Role::Annotator).await);
        let p = store.create_project("P", cairn::domain::TaskType::PickPlace, None, 0).await.expect("project");
        // Seven batches of 3–9 episodes (sizes differ, so a numbering off by a batch shows).
        let rec = |i: usize| record(true, 60 + (i % 40) as i64, 10, &format!("put cube {i} away")).to_string();
        for k in 0..7 {
            store.seed_annotated_batch(p.id, &format!("b{k}"), 3 + k, 40, &[a.id, b.id], rec).await.expect("seed");
        }
        let mut want = Vec::new();
        for batch in store.batches(p.id).await.expect("batches") {
            want.extend(store.batch_episode_ids(batch.id).await.expect("ids"));
        }
        assert_eq!(want.len(), (3..10).sum::<usize>(), "{backend}");

        let req = cairn::workflow::export::ExportRequest {
            format: "jsonl".into(),
            include_unready: Some(true),
            ..Default::default()
        };
        let plan = cairn::workflow::export::plan(&app.state, &p, req.check().expect("request")).await.expect("plan");
        let out = tempfile::tempdir().expect("tmp");
        let dest = out.path().join("x");
        let m = cairn::export::job::run_into(&app.state, &plan, &dest, 1, "t", &mut cairn::export::job::Quiet)
            .await
            .expect("export");
        let got: Vec<(usize, i64)> = m.episodes.iter().map(|e| (e.index, e.episode_id)).collect();
        let expected: Vec<(usize, i64)> = want.iter().copied().enumerate().collect();
        assert_eq!(got, expected, "{backend}: manifest order and numbering");
        let lines = std::fs::read_to_string(dest.join("episodes.jsonl")).expect("jsonl");
        let lines: Vec<(usize, i64)> = lines
            .lines()
            .map(|l| serde_json::from_str::<Value>(l).expect("line"))
            .map(|v| (v["index"].as_u64().expect("index") as usize, v["episode_id"].as_i64().expect("id")))
            .collect();
        assert_eq!(lines, expected, "{backend}: JSONL order and numbering");
        let csv = std::fs::read_to_string(dest.join("episodes.csv")).expect("csv");
        let rows: Vec<String> =
            csv.lines().skip(1).map(|l| l.split(',').take(2).collect::<Vec<_>>().join(",")).collect();
        let want_rows: Vec<String> = expected.iter().map(|(i, id)| format!("{i},{id}")).collect();
        assert_eq!(rows, want_rows, "{backend}: CSV order");
    }
}
