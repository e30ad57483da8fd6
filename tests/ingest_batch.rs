//! Ingest of many files at once (`Ingestor::ingest_files`, what `cairn ingest DIR` runs):
//! files side by side through parser children that each serve many files. A bad file among
//! good ones is refused with the message a file of its own gets, by name, leaving nothing
//! behind, while the others are stored exactly as a one-by-one ingest stores them; a file
//! that gets its child killed costs only itself. Runs on every backend.

mod common;

use cairn::ingest::pipeline::{Outcome, Request};
use common::TestApp;
use serde_json::Value;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

fn fixtures() -> PathBuf {
    common::fixtures()
}

fn request(project: i64, path: PathBuf) -> Request {
    common::ingest_request(project, path)
}

/// The good fixtures, and the HDF5 files of the bad corpus with what their refusal says.
fn corpus() -> (Vec<PathBuf>, Vec<(PathBuf, String)>) {
    let good = ["aloha_jpeg", "aloha_raw", "native", "flat", "flat_ns", "robomimic"]
        .iter()
        .map(|n| fixtures().join(format!("{n}.hdf5")))
        .collect();
    let text = std::fs::read_to_string(fixtures().join("bad/expected.json")).expect("read");
    let expected: BTreeMap<String, String> = serde_json::from_str(&text).expect("json");
    let bad = expected
        .into_iter()
        .filter(|(f, _)| f.ends_with(".hdf5"))
        .map(|(f, needle)| (fixtures().join("bad").join(f), needle))
        .collect();
    (good, bad)
}

/// An episode as the API describes it, without what differs between two ingests of it.
async fn described(app: &TestApp, id: i64) -> Value {
    let ep = app.state.store.episode(id).await.expect("episode");
    let mut v = serde_json::to_value(&ep).expect("json");
    for key in ["id", "project_id", "batch", "batch_id", "created_ms"] {
        v.as_object_mut().expect("object").remove(key);
    }
    v
}

fn staging_left(app: &TestApp) -> usize {
    std::fs::read_dir(app.db.dir.path().join("media/.staging")).expect("staging").count()
}

#[tokio::test]
async fn bad_files_among_good_ones_are_refused_by_name_and_the_good_ones_match_a_one_by_one_ingest() {
    let (good, bad) = corpus();
    for db in common::backends().await {
        let app = TestApp::new(db).await;
        let store = &app.state.store;
        let batch = store.create_project("Batch", cairn::domain::TaskType::Cloth, None, 0).await.expect("p");
        // Bad files between good ones, so that every child serves both.
        let mut files: Vec<PathBuf> = Vec::new();
        let mut bad_iter = bad.iter();
        for g in &good {
            files.push(g.clone());
            files.extend(bad_iter.by_ref().take(3).map(|(f, _)| f.clone()));
        }
        files.extend(bad_iter.map(|(f, _)| f.clone()));
        let reqs = files.iter().map(|f| request(batch.id, f.clone())).collect();
        let all = app.state.ingestor.ingest_files(reqs, |_, _| {}).await.expect("store");
        assert_eq!(all.len(), files.len(), "one outcome list per file, in order");
        let needles: BTreeMap<&Path, &str> = bad.iter().map(|(f, n)| (f.as_path(), n.as_str())).collect();
        let mut ingested = Vec::new();
        for (file, outcomes) in files.iter().zip(&all) {
            let name = file.file_name().expect("name").to_string_lossy().into_owned();
            if let Some(needle) = needles.get(file.as_path()) {
                let [Outcome::Failed { error, source }] = outcomes.as_slice() else { panic!("{name}: {outcomes:?}") };
                assert_eq!(source, &name);
                assert!(error.starts_with(&name), "the message names the file: {error}");
                assert!(error.to_lowercase().contains(&needle.to_lowercase()), "{name}: {error:?} lacks {needle:?}");
                // The same refusal as a file of its own gets.
                let alone = app.state.ingestor.ingest(request(batch.id, file.clone()), |_| {}).await.expect("store");
                let Outcome::Failed { error: one, .. } = alone else { panic!("{name} alone: {alone:?}") };
                assert_eq!(error, &one, "{name}: batch and one-shot refusals differ");
            } else {
                assert!(!outcomes.is_empty(), "{name}");
                for o in outcomes {
                    let Outcome::Ingested { episode_id, source, .. } = o else { panic!("{name}: {o:?}") };
                    ingested.push((source.clone(), *episode_id));
                }
            }
        }
        assert_eq!(staging_left(&app), 0, "no staging leftovers");
        // The same files one by one, into a project of their own: the same episodes.
        let one = store.create_project("One", cairn::domain::TaskType::Cloth, None, 0).await.expect("p");
        let mut alone = Vec::new();
        for g in &good {
            for o in app.state.ingestor.ingest_file(request(one.id, g.clone()), |_| {}).await.expect("store") {
                let Outcome::Ingested { episode_id, source, .. } = o else { panic!("{o:?}") };
                alone.push((source, episode_id));
            }
        }
        assert_eq!(ingested.len(), alone.len());
        for ((s1, a), (s2, b)) in ingested.iter().zip(&alone) {
            assert_eq!(s1, s2);
            assert_eq!(described(&app, *a).await, described(&app, *b).await, "{s1}");
        }
        // Only the good files' media exist: one folder per media key.
        let keys: std::collections::BTreeSet<String> = store.media_keys().await.expect("keys").into_iter().collect();
        let folders: std::collections::BTreeSet<String> = std::fs::read_dir(app.db.dir.path().join("media"))
            .expect("media")
            .flatten()
            .map(|e| e.file_name().to_string_lossy().into_owned())
            .filter(|n| n != ".staging")
            .collect();
        assert_eq!(folders, keys);
        // Again: everything present, nothing parsed.
        let again = app
            .state
            .ingestor
            .ingest_files(good.iter().map(|g| request(batch.id, g.clone())).collect(), |_, _| {})
            .await
            .expect("store");
        assert!(again.iter().flatten().all(|o| matches!(o, Outcome::AlreadyPresent { .. })), "{again:?}");
    }
}

#[tokio::test]
async fn a_file_that_gets_its_child_killed_costs_only_itself() {
    // The 97 kB native fixture with 1 KiB zeroed at 4096 makes libhdf5 loop while the
    // structure is audited (tests/fuzz_ingest.rs): its child is killed at the floor.
    let dir = tempfile::tempdir().expect("tmp");
    let mut bytes = std::fs::read(fixtures().join("native.hdf5")).expect("fixture");
    bytes[4096..5120].fill(0);
    let looping = dir.path().join("looping.hdf5");
    std::fs::write(&looping, bytes).expect("write");
    let db = common::sqlite();
    let mut config = db.config();
    config.ingest_limits.min_wall_secs = 2;
    config.ingest_max_parsers = 1;
    let app = TestApp::with_config(db, config).await;
    let p = app.state.store.create_project("K", cairn::domain::TaskType::Cloth, None, 0).await.expect("p");
    let files = [
        fixtures().join("aloha_jpeg.hdf5"),
        looping,
        fixtures().join("bad/qpos_1d.hdf5"),
        fixtures().join("native.hdf5"),
    ];
    let all = app
        .state
        .ingestor
        .ingest_files(files.iter().map(|f| request(p.id, f.clone())).collect(), |_, _| {})
        .await
        .expect("store");
    assert!(matches!(all[0].as_slice(), [Outcome::Ingested { .. }]), "{:?}", all[0]);
    let [Outcome::Failed { error, .. }] = all[1].as_slice() else { panic!("{:?}", all[1]) };
    assert!(
        error.starts_with("looping.hdf5: file-level: opening and auditing the file's structure took longer than 2 s"),
        "{error}"
    );
    let [Outcome::Failed { error, .. }] = all[2].as_slice() else { panic!("{:?}", all[2]) };
    assert!(error.starts_with("qpos_1d.hdf5") && error.contains("/observations/qpos"), "{error}");
    assert!(matches!(all[3].as_slice(), [Outcome::Ingested { .. }]), "a fresh child took the rest: {:?}", all[3]);
    assert_eq!(staging_left(&app), 0);
    assert_eq!(app.state.store.list_episodes(p.id, None, 10, 0).await.expect("list").total, 2);
}
