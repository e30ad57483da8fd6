//! The built-in detectors on the simulated scenes beyond pick-and-place (tests/fixtures/
//! make_sim_insert.py, make_sim.py): a peg-in-hole insertion under the insertion task type's
//! parameters (0.5 N onset, 20-sample stable window) against the physics' contact times, and
//! the bimanual ALOHA file's phases per arm lane against the physics' per-arm phases. The
//! truth files come from the simulation's contacts, never from the detectors. Every backend.

mod common;

use cairn::domain::TaskType;
use common::TestApp;
use serde_json::Value;

const INSERTIONS: [&str; 6] = ["insert_00", "insert_01", "insert_02", "insert_03", "insert_04", "insert_05"];

fn truth(name: &str) -> Value {
    let text = std::fs::read_to_string(common::fixtures().join(format!("sim/{name}.truth.json"))).expect("truth");
    serde_json::from_str(&text).expect("json")
}

/// A project of `task` with `files` ingested and the detectors run: the episode ids.
async fn detected(app: &TestApp, task: TaskType, files: &[&str]) -> (i64, Vec<i64>) {
    let lee = app.user("lee", cairn::domain::Role::Lead).await;
    let p = app.state.store.create_project("Sim", task, Some(lee.id), 0).await.expect("project").id;
    let mut ids = Vec::new();
    for f in files {
        ids.push(common::ingest_fixture(app, p, "b", &format!("sim/{f}.hdf5")).await);
    }
    let mut claimed = 0;
    loop {
        let n = cairn::workflow::detect::work_once(&app.state, Some(p)).await.expect("work");
        if n == 0 {
            break;
        }
        claimed += n;
    }
    assert_eq!(claimed, files.len(), "every episode claimed once");
    (p, ids)
}

/// The stored `source` row's `extra` JSON of an episode.
async fn row(app: &TestApp, episode: i64, source: &str) -> Option<Value> {
    let rows = app.state.store.episode_prelabels(episode).await.expect("prelabels");
    rows.into_iter().find(|r| r.source == source).map(|r| serde_json::from_str(&r.extra).expect("extra"))
}

#[tokio::test]
async fn insertion_contacts_match_the_physics_with_the_insertion_parameters() {
    for db in common::backends().await {
        let backend = db.backend;
        let app = TestApp::new(db).await;
        let (p, ids) = detected(&app, TaskType::Insertion, &INSERTIONS).await;
        // The parameters are the insertion task type's, not the pick-place defaults.
        let project = app.state.store.project(p).await.expect("project");
        let setup = cairn::workflow::detect::setup(&app.state, &project).await.expect("setup");
        assert_eq!((setup.params.force_onset_n, setup.params.force_stable_samples), (0.5, 20), "{backend}");
        let (mut events, mut within) = (0, 0);
        let mut report = Vec::new();
        for (name, id) in INSERTIONS.iter().zip(&ids) {
            let t = truth(name);
            let found: Vec<Value> =
                row(&app, *id, "cairn.contact").await.and_then(|c| c["events"].as_array().cloned()).unwrap_or_default();
            let mut extra = found.len();
            for e in t["events"].as_array().expect("events") {
                events += 1;
                let want = e["frame"].as_i64().expect("frame");
                let got = found.iter().find(|f| f["type"] == e["type"]).and_then(|f| f["frame"].as_i64());
                extra -= usize::from(got.is_some());
                within += usize::from(got.is_some_and(|g| (g - want).abs() <= 5));
                report.push(format!("{name} {}: physics {want}, detector {got:?}", e["type"]));
            }
            // A detector event the physics does not have counts as a miss.
            events += extra;
            if extra > 0 {
                report.push(format!("{name}: events the physics does not have: {found:?}"));
            }
        }
        let share = within as f64 / events as f64;
        println!("{backend}: insertion events {within}/{events} = {share:.3}\n{}", report.join("\n"));
        assert_eq!(events, 18, "{backend}: three events per episode\n{}", report.join("\n"));
        assert!(share >= 0.95, "{backend}: insertion events within ±5 frames: {share:.3}\n{}", report.join("\n"));

        // The same episodes under the pick-place defaults (2.0 N, 10 samples): the pressed
        // peg holds 0.75–1.5 N, so only the landing's spike crosses 2 N and the stable contact
        // and release go unfound. The insertion parameters are what make the figure above.
        let mut pick = setup.clone();
        pick.params = cairn::domain::detect::DetectorParams::default();
        let mut default_within = 0;
        for (name, id) in INSERTIONS.iter().zip(&ids) {
            let detail = app.state.episode(*id).await.expect("episode");
            let media = app.state.episodes.media(&detail).await.expect("media");
            let d = cairn::workflow::detect::run(&media, &pick).expect("run");
            for e in truth(name)["events"].as_array().expect("events") {
                let want = e["frame"].as_i64().expect("frame");
                let got = d.events.iter().find(|(x, _)| x.kind == e["type"].as_str().expect("type")).map(|x| x.0.frame);
                default_within += usize::from(got.is_some_and(|g| (g - want).abs() <= 5));
            }
        }
        println!("{backend}: under the pick-place defaults {default_within}/18");
        assert!(default_within <= 6, "{backend}: the defaults find at most the first contacts: {default_within}");
    }
}
