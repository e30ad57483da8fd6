//! `cairn backup` and `cairn restore` (issue 15), run as the operator runs them: a data folder
//! with an ingested episode, an annotation, a rejected submit and a session is backed up while
//! its store is open, restored into a fresh folder, and compared table by table and file by
//! file. A changed byte in the backup is refused naming the file, and leaves nothing behind.

mod common;

use common::{TestApp, flows};
use serde_json::json;
use sha2::{Digest, Sha256};
use sqlx::Row;
use std::collections::BTreeMap;
use std::path::Path;
use std::process::{Command, Output, Stdio};

fn cairn(data_dir: &Path, url: Option<&str>, args: &[&str]) -> Output {
    let mut c = Command::new(env!("CARGO_BIN_EXE_cairn"));
    c.arg("--data-dir").arg(data_dir);
    if let Some(url) = url {
        c.arg("--database-url").arg(url);
    }
    c.args(args).env("RUST_LOG", "warn").stdin(Stdio::null()).output().expect("run cairn")
}

/// Every table of a SQLite file as text, row by row (`quote()` of every column), by table.
async fn dump(file: &Path) -> BTreeMap<String, Vec<String>> {
    let url = format!("sqlite://{}?mode=ro", file.display());
    let pool = sqlx::SqlitePool::connect(&url).await.expect("open copy");
    let tables: Vec<String> = sqlx::query_scalar(
        "select name from sqlite_master where type = 'table' and name not like 'sqlite_%' order by name",
    )
    .fetch_all(&pool)
    .await
    .expect("tables");
    let mut out = BTreeMap::new();
    for t in tables {
        let cols: Vec<String> = sqlx::query(&format!("pragma table_info({t})"))
            .fetch_all(&pool)
            .await
            .expect("columns")
            .iter()
            .map(|r| r.get("name"))
            .collect();
        let expr = cols.iter().map(|c| format!("quote({c})")).collect::<Vec<_>>().join(" || ',' || ");
        let rows: Vec<String> =
            sqlx::query_scalar(&format!("select {expr} from {t} order by rowid")).fetch_all(&pool).await.expect("rows");
        out.insert(t, rows);
    }
    pool.close().await;
    out
}

/// Every file below `dir/media` (staging aside) with its SHA-256.
fn media(dir: &Path) -> BTreeMap<String, String> {
    let mut out = BTreeMap::new();
    let mut stack = vec![dir.join("media")];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).expect("read media").flatten() {
            let p = e.path();
            if e.file_name() == ".staging" {
                continue;
            }
            if p.is_dir() {
                stack.push(p);
            } else {
                let rel = p.strip_prefix(dir).expect("below").display().to_string();
                out.insert(rel, hex::encode(Sha256::digest(std::fs::read(&p).expect("read"))));
            }
        }
    }
    out
}

#[tokio::test]
async fn backup_restores_every_table_and_media_file_and_refuses_a_changed_byte() {
    let app = TestApp::new(common::sqlite()).await;
    app.user("ann", cairn::domain::Role::Annotator).await;
    let lee = app.user("lee", cairn::domain::Role::Lead).await;
    let p = app.state.store.create_project("P", cairn::domain::TaskType::PickPlace, Some(lee.id), 0).await.expect("p");
    let ann_id = app.state.store.user_by_name("ann").await.expect("ann").id;
    app.state.store.add_member(p.id, ann_id, 0).await.expect("member");
    common::ingest_fixture(&app, p.id, "b", "aloha_raw.hdf5").await;
    let ann = app.login("ann").await;
    let a = app.post(&format!("/api/v1/projects/{}/next", p.id), &ann, json!({})).await.json();
    let id = a["assignment"]["id"].as_i64().expect("id");
    // A rejected submit (nothing watched), then the watched, accepted one.
    let submit = format!("/api/v1/assignments/{id}/submit");
    let frames =
        app.get(&format!("/api/v1/episodes/{}", a["assignment"]["episode_id"]), &ann).await.json()["frame_count"]
            .as_i64()
            .expect("n");
    let rec = flows::record(
        true,
        80,
        json!({"instruction": "pick up the red cube and place it on the tray",
        "segments": [{"phase": "reach", "start_frame": 0, "end_frame": 5}, {"phase": "grasp", "start_frame": 5, "end_frame": 10},
                     {"phase": "transport", "start_frame": 10, "end_frame": 15}, {"phase": "place", "start_frame": 15, "end_frame": frames}]}),
    );
    assert_eq!(app.post(&submit, &ann, rec.clone()).await.json()["status"], "rejected");
    flows::watch(&app, &ann, id, 20_000).await;
    assert_eq!(app.post(&submit, &ann, rec).await.json()["status"], "accepted");

    let (data, url) = (app.db.dir.path().to_path_buf(), app.db.url.clone());
    let scratch = tempfile::tempdir().expect("tmp");
    let backup = scratch.path().join("backup");
    // Taken while the test's own store (a running server's) has the database open.
    let out = cairn(&data, Some(&url), &["backup", &backup.display().to_string()]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert!(!scratch.path().join(".backup.partial").exists(), "no staging folder left");
    let again = cairn(&data, Some(&url), &["backup", &backup.display().to_string()]);
    assert!(!again.status.success() && String::from_utf8_lossy(&again.stderr).contains("exists already"));

    let restored = scratch.path().join("restored");
    let out = cairn(&restored, None, &["restore", &backup.display().to_string()]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let source_db = cairn::db::Store::sqlite_file(&url).expect("sqlite file");
    let (before, after) = (dump(&source_db).await, dump(&restored.join("cairn.db")).await);
    for t in ["annotations", "assignment_views", "episodes", "sessions", "submissions", "users"] {
        assert!(!before.get(t).expect(t).is_empty(), "{t} has rows to compare");
    }
    assert_eq!(before, after, "every table, row for row");
    let source_media = media(&data);
    assert!(source_media.len() > 3, "{source_media:?}");
    assert_eq!(source_media, media(&restored), "every media file, hash for hash");
    // The restored folder serves: a store over it reads the episode back.
    let store =
        cairn::db::Store::connect(&format!("sqlite://{}", restored.join("cairn.db").display()), 2).await.expect("open");
    assert_eq!(store.list_episodes(p.id, None, 10, 0).await.expect("episodes").total, 1);

    // Restoring over a folder that has a database is refused.
    let out = cairn(&restored, None, &["restore", &backup.display().to_string()]);
    assert!(!out.status.success() && String::from_utf8_lossy(&out.stderr).contains("fresh data folder"));
    // One changed byte in a media file: refused, naming it, and nothing written.
    let victim = source_media
        .keys()
        .find(|k| k.ends_with(".pack") || k.contains("frames"))
        .unwrap_or_else(|| source_media.keys().next().expect("a file"));
    let path = backup.join(victim);
    let mut bytes = std::fs::read(&path).expect("read");
    let middle = bytes.len() / 2;
    bytes[middle] ^= 1;
    std::fs::write(&path, bytes).expect("tamper");
    let fresh = scratch.path().join("fresh");
    let out = cairn(&fresh, None, &["restore", &backup.display().to_string()]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        !out.status.success() && stderr.contains(victim.as_str()) && stderr.contains("the manifest says"),
        "{stderr}"
    );
    assert!(!fresh.join("cairn.db").exists() && !fresh.join("media").exists(), "nothing restored from a bad backup");
}

#[tokio::test]
async fn on_postgresql_backup_copies_the_media_and_points_to_pg_dump() {
    let Some(db) = common::postgres().await else { return };
    let app = TestApp::new(db).await;
    let lee = app.user("lee", cairn::domain::Role::Lead).await;
    let p = app.state.store.create_project("P", cairn::domain::TaskType::PickPlace, Some(lee.id), 0).await.expect("p");
    common::ingest_fixture(&app, p.id, "b", "flat.hdf5").await;
    let scratch = tempfile::tempdir().expect("tmp");
    let backup = scratch.path().join("backup");
    let out = cairn(app.db.dir.path(), Some(&app.db.url), &["backup", &backup.display().to_string()]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert!(String::from_utf8_lossy(&out.stdout).contains("pg_dump"));
    let m: serde_json::Value =
        serde_json::from_slice(&std::fs::read(backup.join("backup.json")).expect("manifest")).expect("json");
    assert_eq!(m["database"], "postgres");
    assert!(!backup.join("cairn.db").exists());
    assert_eq!(media(app.db.dir.path()).len(), m["files"].as_array().expect("files").len());
}
