//! Import from server folders cannot escape its roots: a hard link to a file elsewhere is
//! refused by name, symbolic links are refused, and swapping a link in while imports run
//! never gets a file from outside the root ingested. Runs on every backend.

mod common;

use common::{Auth, TestApp, TestDb, fixtures};
use serde_json::{Value, json};
use sha2::{Digest, Sha256};
use std::path::Path;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

async fn lead_app(db: TestDb, roots: Vec<std::path::PathBuf>) -> (TestApp, Auth, i64) {
    common::flows::lead_app(db, |c| c.import_roots = roots).await
}

fn sha256(path: &Path) -> String {
    hex::encode(Sha256::digest(std::fs::read(path).expect("read")))
}

fn copy(fixture: &str, to: &Path) {
    std::fs::copy(fixtures().join(fixture), to).expect("copy");
}

#[tokio::test]
async fn a_hard_link_to_a_file_outside_the_root_is_refused_by_name() {
    for db in common::backends().await {
        let (root, outside) = (tempfile::tempdir().expect("tmp"), tempfile::tempdir().expect("tmp"));
        std::fs::create_dir(root.path().join("day")).expect("mkdir");
        copy("flat.hdf5", &root.path().join("day/ok.hdf5"));
        copy("native.hdf5", &outside.path().join("secret.hdf5"));
        std::fs::hard_link(outside.path().join("secret.hdf5"), root.path().join("day/linked.hdf5")).expect("link");
        let (app, auth, p) = lead_app(db, vec![root.path().to_path_buf()]).await;
        let url = format!("/api/v1/projects/{p}/import");
        let r = app.post(&url, &auth, json!({"path": root.path().join("day").display().to_string()})).await;
        assert_eq!(r.status, 200, "{}", r.text());
        let report = r.json();
        assert_eq!((report["ingested"].as_u64(), report["failed"].as_u64()), (Some(1), Some(1)), "{report}");
        let failed = report["results"].as_array().expect("results").iter().find(|o| o["status"] == "failed");
        let error = failed.and_then(|o| o["error"].as_str()).unwrap_or_default();
        assert!(error.starts_with("linked.hdf5: has 2 hard links"), "{error}");
        // Asked for by its own path, the same.
        let r = app.post(&url, &auth, json!({"path": root.path().join("day/linked.hdf5").display().to_string()})).await;
        assert_eq!(r.json()["failed"].as_u64(), Some(1), "{}", r.text());
        let secret = sha256(&outside.path().join("secret.hdf5"));
        assert_eq!(app.state.store.episode_by_hash(p, &secret).await.expect("lookup"), None, "nothing from outside");
        assert_eq!(std::fs::read_dir(app.db.dir.path().join("uploads")).expect("uploads").count(), 0, "no copies left");
    }
}

#[tokio::test]
async fn symbolic_links_are_refused_not_followed() {
    let (root, outside) = (tempfile::tempdir().expect("tmp"), tempfile::tempdir().expect("tmp"));
    copy("native.hdf5", &outside.path().join("secret.hdf5"));
    std::os::unix::fs::symlink(outside.path(), root.path().join("dir")).expect("symlink");
    std::os::unix::fs::symlink(outside.path().join("secret.hdf5"), root.path().join("file.hdf5")).expect("symlink");
    let (app, auth, p) = lead_app(common::sqlite(), vec![root.path().to_path_buf()]).await;
    let url = format!("/api/v1/projects/{p}/import");
    for link in ["dir", "file.hdf5", "dir/secret.hdf5"] {
        let r = app.post(&url, &auth, json!({"path": root.path().join(link).display().to_string()})).await;
        let body = r.json();
        assert_eq!((r.status.as_u16(), body["error"]["field"].as_str()), (422, Some("path")), "{link}: {body}");
        assert!(body["error"]["message"].as_str().is_some_and(|m| m.contains("symbolic link")), "{link}: {body}");
    }
    let r = app.post(&url, &auth, json!({"path": root.path().display().to_string()})).await;
    assert_eq!(r.json()["results"], json!([]), "the walk skips links: {}", r.text());
}

/// Swaps `at` between a real entry (`real`) and a symbolic link (`link`), atomically each
/// time, until `stop`.
fn swapper(at: std::path::PathBuf, real: std::path::PathBuf, link: std::path::PathBuf, stop: Arc<AtomicBool>) {
    std::thread::spawn(move || {
        while !stop.load(Ordering::Relaxed) {
            let _ = std::fs::rename(&at, &real);
            let _ = std::fs::rename(&link, &at);
            std::thread::yield_now();
            let _ = std::fs::rename(&at, &link);
            let _ = std::fs::rename(&real, &at);
            std::thread::yield_now();
        }
    });
}

#[tokio::test]
async fn swapping_links_during_imports_never_ingests_a_file_from_outside() {
    for db in common::backends().await {
        let (root, outside) = (tempfile::tempdir().expect("tmp"), tempfile::tempdir().expect("tmp"));
        let r = root.path();
        // Inside: `sub/ep.hdf5` and `ep.hdf5`. Outside, under the same names, other content.
        std::fs::create_dir_all(r.join("sub")).expect("mkdir");
        copy("flat.hdf5", &r.join("sub/ep.hdf5"));
        copy("flat_ns.hdf5", &r.join("ep.hdf5"));
        copy("native.hdf5", &outside.path().join("ep.hdf5"));
        let secret = sha256(&outside.path().join("ep.hdf5"));
        // The links that are swapped in: `sub` -> the outside folder, `ep.hdf5` -> its file.
        std::os::unix::fs::symlink(outside.path(), r.join(".sub-link")).expect("symlink");
        std::os::unix::fs::symlink(outside.path().join("ep.hdf5"), r.join(".ep-link")).expect("symlink");
        let (app, auth, p) = lead_app(db, vec![r.to_path_buf()]).await;
        let stop = Arc::new(AtomicBool::new(false));
        swapper(r.join("sub"), r.join(".sub-real"), r.join(".sub-link"), stop.clone());
        swapper(r.join("ep.hdf5"), r.join(".ep-real"), r.join(".ep-link"), stop.clone());
        let url = format!("/api/v1/projects/{p}/import");
        let mut statuses = std::collections::BTreeMap::<String, usize>::new();
        for i in 0..150 {
            let target = match i % 3 {
                0 => r.join("sub/ep.hdf5"),
                1 => r.join("ep.hdf5"),
                _ => r.to_path_buf(),
            };
            let resp = app.post(&url, &auth, json!({"path": target.display().to_string()})).await;
            let key = match resp.status.as_u16() {
                200 => resp.json()["results"]
                    .as_array()
                    .map(|o| o.iter().filter_map(|x| x["status"].as_str()).collect::<Vec<_>>().join(","))
                    .unwrap_or_default(),
                s => format!("{s}"),
            };
            *statuses.entry(key).or_default() += 1;
            let found = app.state.store.episode_by_hash(p, &secret).await.expect("lookup");
            assert_eq!(found, None, "iteration {i}: the outside file was ingested ({statuses:?})");
        }
        stop.store(true, Ordering::Relaxed);
        // The imports did run (the swap does not simply make every request fail).
        let total = app.state.store.list_episodes(p, None, 10, 0).await.expect("list").total;
        assert!(total >= 1, "{statuses:?}");
        let all: Value = json!(statuses);
        eprintln!("outcomes: {all}");
    }
}
