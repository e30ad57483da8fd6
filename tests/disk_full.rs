//! A full disk (issue 15), on a real small tmpfs: an ingest, an export and a backup that run
//! out of space fail saying so, and leave nothing half-written behind: no episode row, no
//! staging or spool files, no export or backup folder, partial or not.
//!
//! Mounting needs root (CAP_SYS_ADMIN), which the test machines have; elsewhere the test says
//! why it did not run, and under `CI=true` that is a failure.

mod common;

use cairn::ingest::pipeline::Outcome;
use common::{TestApp, flows};
use serde_json::json;
use std::path::{Path, PathBuf};
use std::process::Command;

/// A tmpfs of `kib` KiB mounted on a fresh folder, unmounted when dropped.
struct Tmpfs {
    dir: tempfile::TempDir,
}

impl Tmpfs {
    fn mount(kib: u64) -> Option<Tmpfs> {
        let dir = tempfile::tempdir().expect("tmp");
        let ok = Command::new("mount")
            .args(["-t", "tmpfs", "-o", &format!("size={kib}k"), "tmpfs"])
            .arg(dir.path())
            .status()
            .is_ok_and(|s| s.success());
        if ok {
            Some(Tmpfs { dir })
        } else {
            assert!(std::env::var("CI").as_deref() != Ok("true"), "CI=true but a tmpfs could not be mounted");
            eprintln!("skipped: mounting a tmpfs needs root");
            None
        }
    }

    fn path(&self) -> &Path {
        self.dir.path()
    }

    /// Every file and folder left on it.
    fn contents(&self) -> Vec<PathBuf> {
        let mut out = Vec::new();
        let mut stack = vec![self.path().to_path_buf()];
        while let Some(d) = stack.pop() {
            for e in std::fs::read_dir(&d).expect("read").flatten() {
                if e.path().is_dir() {
                    stack.push(e.path());
                }
                out.push(e.path());
            }
        }
        out
    }
}

impl Drop for Tmpfs {
    fn drop(&mut self) {
        let _ = Command::new("umount").arg(self.dir.path()).status();
    }
}

#[tokio::test]
async fn ingest_export_and_backup_on_a_full_disk_leave_nothing_half_written() {
    // Ingest: the data folder (media, staging, spool) on a 128 KiB disk; the database beside.
    let Some(small) = Tmpfs::mount(128) else { return };
    let db = common::sqlite();
    let store = db.store().await;
    let mut config = cairn::config::Config::for_database(small.path().to_path_buf(), db.url.clone());
    config.ingest_exe = Some(env!("CARGO_BIN_EXE_cairn").into());
    let state = cairn::state::AppState::new(store, config).expect("state");
    let lee = state.store.create_user("lee", "h", cairn::domain::Role::Lead, 0).await.expect("lee");
    let p = state.store.create_project("P", cairn::domain::TaskType::PickPlace, Some(lee.id), 0).await.expect("p");
    let req = common::ingest_request(p.id, common::fixtures().join("native.hdf5"));
    let out = state.ingestor.ingest(req, |_| {}).await.expect("the store itself works");
    let Outcome::Failed { error, .. } = &out else { panic!("ingest on a full disk: {out:?}") };
    assert!(error.contains("ran out of space") && error.contains("No space left on device"), "says so: {error}");
    assert!(!error.contains("file-level"), "a full disk is not the file's fault: {error}");
    eprintln!("ingest on a full disk: {error}");
    assert_eq!(state.store.list_episodes(p.id, None, 10, 0).await.expect("list").total, 0, "no episode row");
    let left: Vec<PathBuf> = small.contents().into_iter().filter(|p| p.is_file()).collect();
    assert!(left.is_empty(), "no media, staging or spool files left: {left:?}");
    drop(state);
    drop(small);

    // Export and backup: a project with a labelled episode on a normal disk, written to a
    // 64 KiB one.
    let app = TestApp::new(common::sqlite()).await;
    let lee = app.user("lee", cairn::domain::Role::Lead).await;
    let p = app.state.store.create_project("P", cairn::domain::TaskType::PickPlace, Some(lee.id), 0).await.expect("p");
    common::ingest_fixture(&app, p.id, "b", "native.hdf5").await;
    // Two annotators who agree: the episode has a final label.
    for name in ["ann", "bob"] {
        let u = app.user(name, cairn::domain::Role::Annotator).await;
        app.state.store.add_member(p.id, u.id, 0).await.expect("member");
        let auth = app.login(name).await;
        let a = app.post(&format!("/api/v1/projects/{}/next", p.id), &auth, json!({})).await.json();
        let id = a["assignment"]["id"].as_i64().expect("id");
        let frames =
            app.get(&format!("/api/v1/episodes/{}", a["assignment"]["episode_id"]), &auth).await.json()["frame_count"]
                .as_i64()
                .expect("n");
        flows::watch(&app, &auth, id, 20_000).await;
        let rec = flows::record(
            true,
            90,
            json!({"instruction": "pick up the red cube and place it on the tray",
            "segments": [{"phase": "reach", "start_frame": 0, "end_frame": 2}, {"phase": "grasp", "start_frame": 2, "end_frame": 4},
                         {"phase": "transport", "start_frame": 4, "end_frame": 6}, {"phase": "place", "start_frame": 6, "end_frame": frames}]}),
        );
        let r = app.post(&format!("/api/v1/assignments/{id}/submit"), &auth, rec).await;
        assert_eq!(r.json()["status"], "accepted", "{}", r.text());
    }

    let small = Tmpfs::mount(64).expect("mounted above");
    let req = cairn::workflow::export::ExportRequest {
        format: "hdf5".into(),
        include_unready: Some(true),
        ..Default::default()
    };
    let plan = cairn::workflow::export::plan(&app.state, &p, req.check().expect("options")).await.expect("plan");
    let dest = small.path().join("export");
    let err = cairn::export::job::run_into(&app.state, &plan, &dest, 0, "lee", &mut cairn::export::job::Quiet)
        .await
        .expect_err("an export larger than the disk");
    assert!(err.contains("No space left on device") || err.contains("no space"), "says so: {err}");
    eprintln!("export on a full disk: {err}");
    assert_eq!(small.contents(), Vec::<PathBuf>::new(), "no export folder, partial or not");

    let backup = small.path().join("backup");
    let out = Command::new(env!("CARGO_BIN_EXE_cairn"))
        .arg("--data-dir")
        .arg(app.db.dir.path())
        .arg("--database-url")
        .arg(&app.db.url)
        .arg("backup")
        .arg(&backup)
        .env("RUST_LOG", "warn")
        .output()
        .expect("cairn backup");
    let stderr = String::from_utf8_lossy(&out.stderr);
    // SQLite's own words for it when the snapshot is what fills the disk.
    let full = stderr.contains("No space left on device") || stderr.contains("database or disk is full");
    assert!(!out.status.success() && full, "says so: {stderr}");
    assert!(stderr.contains(&small.path().display().to_string()), "names the file: {stderr}");
    assert_eq!(small.contents(), Vec::<PathBuf>::new(), "no backup folder, partial or not");
}
