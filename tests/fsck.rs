//! `cairn fsck` (issue 15), run as the operator runs it on a data folder with two ingested
//! episodes: clean, then with an orphaned folder (`--repair` removes it), a truncated frame
//! pack, a damaged JPEG that only `--deep` finds, and a missing media folder, which the server
//! also reports at start. Both databases.

mod common;

use common::TestApp;
use std::path::Path;
use std::process::{Command, Output, Stdio};

fn fsck(db: &common::TestDb, args: &[&str]) -> (bool, String) {
    let out: Output = Command::new(env!("CARGO_BIN_EXE_cairn"))
        .arg("--data-dir")
        .arg(db.dir.path())
        .arg("--database-url")
        .arg(&db.url)
        .arg("fsck")
        .args(args)
        .env("RUST_LOG", "warn")
        .stdin(Stdio::null())
        .output()
        .expect("run cairn fsck");
    let text = format!("{}{}", String::from_utf8_lossy(&out.stdout), String::from_utf8_lossy(&out.stderr));
    (out.status.success(), text)
}

fn media_dir(app: &TestApp, key: &str) -> std::path::PathBuf {
    app.db.dir.path().join("media").join(key)
}

/// The first camera's frame pack of a media folder: its data file.
fn pack(dir: &Path) -> std::path::PathBuf {
    dir.join("cam0.jpg")
}

#[tokio::test]
async fn fsck_finds_orphans_damage_and_missing_media_and_repairs_what_it_can() {
    for db in common::backends().await {
        let backend = db.backend;
        let app = TestApp::new(db).await;
        let lee = app.user("lee", cairn::domain::Role::Lead).await;
        let p =
            app.state.store.create_project("P", cairn::domain::TaskType::PickPlace, Some(lee.id), 0).await.expect("p");
        let first = common::ingest_fixture(&app, p.id, "b", "aloha_jpeg.hdf5").await;
        let second = common::ingest_fixture(&app, p.id, "b", "flat.hdf5").await;
        let refs = app.state.store.media_refs().await.expect("refs");
        let key = |id: i64| refs.iter().find(|r| r.id == id).expect("episode").media_key.clone();
        let (first_dir, second_dir) = (media_dir(&app, &key(first)), media_dir(&app, &key(second)));

        let (ok, text) = fsck(&app.db, &["--deep"]);
        assert!(ok, "{backend}: {text}");
        assert!(text.contains("2 episodes checked (structure and every frame), no problems"), "{backend}: {text}");

        // An orphaned folder: reported, then removed by --repair.
        let orphan = app.db.dir.path().join("media/0123456789abcdef");
        std::fs::create_dir_all(&orphan).expect("mkdir");
        std::fs::write(orphan.join("cam0.jpg"), b"left behind").expect("write");
        let (ok, text) = fsck(&app.db, &[]);
        assert!(!ok && text.contains("0123456789abcdef: no episode refers to this folder"), "{backend}: {text}");
        let (ok, text) = fsck(&app.db, &["--repair"]);
        assert!(ok && text.contains("no problems") && !orphan.exists(), "{backend}: {text}");

        // A damaged JPEG (its first byte): the structure is intact, only --deep finds it.
        let bytes = std::fs::read(pack(&first_dir)).expect("pack");
        let mut damaged = bytes.clone();
        damaged[0] = 0;
        std::fs::write(pack(&first_dir), &damaged).expect("damage");
        assert!(fsck(&app.db, &[]).0, "{backend}: the structure is intact");
        let (ok, text) = fsck(&app.db, &["--deep"]);
        assert!(!ok, "{backend}: {text}");
        assert!(
            text.contains(&format!("episode {first} (aloha_jpeg.hdf5, project \"P\")")) && text.contains("frame 0"),
            "{backend}: {text}"
        );
        assert!(text.contains("re-ingest the source file"), "{backend}: {text}");
        // Truncated: the index no longer matches the data file.
        std::fs::write(pack(&first_dir), &bytes[..bytes.len() / 2]).expect("truncate");
        let (ok, text) = fsck(&app.db, &[]);
        assert!(!ok && text.contains("cam0.idx: index does not match the data file"), "{backend}: {text}");
        std::fs::write(pack(&first_dir), &bytes).expect("put back");

        // A missing media folder: fsck names the episode, and so does the server at start.
        let aside = app.db.dir.path().join("aside");
        std::fs::rename(&second_dir, &aside).expect("move away");
        let (ok, text) = fsck(&app.db, &[]);
        assert!(
            !ok && text.contains(&format!("episode {second} (flat.hdf5")) && text.contains("is missing"),
            "{backend}: {text}"
        );
        assert!(text.contains("1 problem(s)"), "{backend}: only the missing folder now: {text}");
        let log = start_log(&app.db);
        assert!(
            log.contains("media missing for some episodes: run `cairn fsck`")
                && log.contains(&format!("first={second}")),
            "{backend}: {log}"
        );
        std::fs::rename(&aside, &second_dir).expect("move back");
        assert!(fsck(&app.db, &["--deep"]).0, "{backend}: whole again");
    }
}

/// What `cairn serve` logs up to its start-up checks.
fn start_log(db: &common::TestDb) -> String {
    let mut server = common::serve(db);
    let log = server.read_until(&["media missing", "media folders present"]).to_owned();
    let _ = server.child.kill();
    let _ = server.child.wait();
    log
}
