//! `GET /api/v1/projects/{id}/agreement` on real stored annotations: three batches whose
//! labels are reference cases of `tests/fixtures/agreement/reference.json`, so the values the
//! API reports must equal scikit-learn's and krippendorff's, and their statuses follow the
//! thresholds (ship > 0.8, reconcile 0.6–0.8, halt < 0.6). Every backend.

mod common;

use cairn::db::Store;
use cairn::domain::Role;
use common::{TestApp, flows};
use serde_json::{Value, json};

/// Inserts `labels.len()` episodes into `batch` and two annotators' submitted records.
async fn batch(store: &Store, project: i64, batch: &str, users: [i64; 2], labels: &[[(bool, i64); 2]]) {
    let ids = common::insert_episodes(store, project, batch, labels.len(), 30).await;
    let make = |s, score| flows::record(s, score, json!({}));
    flows::double_annotate(store, project, &ids, users, labels, make, 1).await;
}

fn case(r: &Value, kind: &str, name: &str) -> Value {
    r[kind].as_array().expect("cases").iter().find(|c| c["name"] == name).unwrap_or_else(|| panic!("{name}")).clone()
}

#[tokio::test]
async fn batch_agreement_equals_the_reference_values() {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../tests/fixtures/agreement/reference.json");
    let r: Value = serde_json::from_str(&std::fs::read_to_string(path).expect("read")).expect("json");
    for db in common::backends().await {
        let backend = db.backend;
        let app = TestApp::new(db).await;
        let store = app.state.store.clone();
        let ann = app.user("ann", Role::Annotator).await;
        let bob = app.user("bob", Role::Annotator).await;
        let rev = app.user("rev", Role::Reviewer).await;
        let p = store.create_project("P", cairn::domain::TaskType::PickPlace, None, 0).await.expect("p");
        for u in [ann.id, bob.id, rev.id] {
            store.add_member(p.id, u, 0).await.expect("member");
        }
        // b-reconcile: success labels of `random_binary_20` (kappa 0.7), identical scores.
        let c = case(&r, "cohen", "random_binary_20");
        let labels: Vec<[(bool, i64); 2]> =
            (0..20).map(|i| [(c["a"][i] == "true", 50), (c["b"][i] == "true", 50)]).collect();
        batch(&store, p.id, "b-reconcile", [ann.id, bob.id], &labels).await;
        // b-ship: everyone says success (kappa undefined, raw agreement 1); scores of
        // `scores_2_raters_30` (alpha 0.95).
        let k = case(&r, "krippendorff_interval", "scores_2_raters_30");
        let score = |rater: usize, i: usize| k["ratings"][rater][i].as_i64().expect("score");
        let labels: Vec<[(bool, i64); 2]> = (0..30).map(|i| [(true, score(0, i)), (true, score(1, i))]).collect();
        batch(&store, p.id, "b-ship", [ann.id, bob.id], &labels).await;
        // b-halt: total disagreement (kappa −1).
        let c2 = case(&r, "cohen", "total_disagreement_balanced");
        let labels: Vec<[(bool, i64); 2]> =
            (0..10).map(|i| [(c2["a"][i] == "true", 40), (c2["b"][i] == "true", 60)]).collect();
        batch(&store, p.id, "b-halt", [ann.id, bob.id], &labels).await;

        let auth = app.login("rev").await;
        let resp = app.get(&format!("/api/v1/projects/{}/agreement", p.id), &auth).await;
        assert_eq!(resp.status, 200, "{}", resp.text());
        let body = resp.json();
        let get = |batch: &str, kind: &str| -> Value {
            let b = body["batches"]
                .as_array()
                .expect("batches")
                .iter()
                .find(|b| b["batch"] == batch)
                .expect("batch")
                .clone();
            b["types"].as_array().expect("types").iter().find(|t| t["type"] == kind).expect("type").clone()
        };
        let s = get("b-reconcile", "success");
        assert_eq!(
            (s["statistic"].as_str(), s["items"].as_u64(), s["raters"].as_u64()),
            (Some("cohen_kappa"), Some(20), Some(2))
        );
        assert!((s["value"].as_f64().expect("v") - c["kappa"].as_f64().expect("k")).abs() < 1e-9, "{backend}: {s}");
        assert_eq!(s["status"], "reconcile");
        let s = get("b-ship", "success");
        assert_eq!(
            (s["value"].clone(), s["raw_agreement"].as_f64(), s["status"].as_str()),
            (Value::Null, Some(1.0), Some("ship")),
            "{s}"
        );
        assert!(s["note"].as_str().is_some_and(|n| n.contains("undefined")));
        let pc = get("b-ship", "partial_credit");
        assert_eq!(pc["statistic"], "krippendorff_alpha_interval");
        assert!((pc["value"].as_f64().expect("v") - k["alpha"].as_f64().expect("a")).abs() < 1e-9, "{backend}: {pc}");
        assert_eq!(pc["status"], "ship");
        // Every record of the batches says "pick up the red cube": one distinct instruction.
        let u = get("b-ship", "instruction_uniqueness");
        assert_eq!(
            (u["value"].as_f64(), u["items"].as_u64(), u["status"].as_str()),
            (Some(1.0 / 60.0), Some(60), Some("halt")),
            "{u}"
        );
        let h = get("b-halt", "success");
        assert_eq!((h["value"].as_f64(), h["status"].as_str()), (Some(-1.0), Some("halt")));
        // Annotators do not read agreement.
        let ann_auth = app.login("ann").await;
        assert_eq!(app.get(&format!("/api/v1/projects/{}/agreement", p.id), &ann_auth).await.status, 403);
    }
}
