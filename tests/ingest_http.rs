//! Ingest over HTTP (multipart upload, server-folder import with its path rules) and the
//! failure modes: parser limits, leftovers after a crash.

mod common;

use axum::http::Method;
use cairn::ingest::pipeline::{Outcome, Request};
use common::{Auth, TestApp, fixtures, multipart};
use serde_json::json;

async fn lead_app(config: impl FnOnce(&mut cairn::config::Config)) -> (TestApp, Auth, i64) {
    common::flows::lead_app(common::sqlite(), config).await
}

#[tokio::test]
async fn upload_creates_then_recognises_then_refuses_bad_files() {
    let (app, auth, p) = lead_app(|_| {}).await;
    let file = std::fs::read(fixtures().join("native.hdf5")).expect("fixture");
    let (body, ct) = multipart(&[("batch", "day 1")], "native.hdf5", &file);
    let r = app.raw(Method::POST, &format!("/api/v1/projects/{p}/episodes"), &auth, Some(body.clone()), &ct).await;
    assert_eq!(r.status, 201, "{}", r.text());
    assert_eq!(r.json()["status"], "ingested");
    let id = r.json()["episode_id"].as_i64().expect("id");
    let ep = app.get(&format!("/api/v1/episodes/{id}"), &auth).await.json();
    assert_eq!((ep["batch"].as_str(), ep["source_name"].as_str()), (Some("day 1"), Some("native.hdf5")));
    let again = app.raw(Method::POST, &format!("/api/v1/projects/{p}/episodes"), &auth, Some(body), &ct).await;
    assert_eq!((again.status.as_u16(), again.json()["status"].as_str()), (200, Some("already_present")));

    let bad = std::fs::read(fixtures().join("bad/qpos_1d.hdf5")).expect("fixture");
    let (body, ct) = multipart(&[], "qpos_1d.hdf5", &bad);
    let r = app.raw(Method::POST, &format!("/api/v1/projects/{p}/episodes"), &auth, Some(body), &ct).await;
    assert_eq!(r.status, 422);
    let msg = r.json()["error"]["message"].as_str().expect("msg").to_owned();
    assert!(
        msg.contains("qpos_1d.hdf5") && msg.contains("/observations/qpos has shape (24,), expected (T, J)"),
        "{msg}"
    );
    assert_eq!(
        app.state.store.list_episodes(p, None, 10, 0).await.expect("list").total,
        1,
        "nothing stored for the bad file"
    );
    let uploads: Vec<_> = std::fs::read_dir(app.db.dir.path().join("uploads")).expect("uploads").collect();
    assert!(uploads.is_empty(), "temporary uploads are removed");

    // Two file fields: refused, and the spool holds nothing afterwards.
    let (one, ct) = multipart(&[], "a.hdf5", b"first");
    let boundary = ct.rsplit_once('=').map(|(_, b)| b.to_owned()).expect("boundary");
    let part =
        format!("--{boundary}\r\nContent-Disposition: form-data; name=\"file\"; filename=\"b.hdf5\"\r\n\r\nsecond\r\n");
    let mut two = one.clone();
    let end = format!("--{boundary}--");
    let at = String::from_utf8_lossy(&two).rfind(&end).expect("closing boundary");
    two.splice(at..at, part.into_bytes());
    let r = app.raw(Method::POST, &format!("/api/v1/projects/{p}/episodes"), &auth, Some(two), &ct).await;
    assert_eq!((r.status.as_u16(), r.json()["error"]["field"].as_str()), (422, Some("file")), "{}", r.text());
    assert!(r.text().contains("only one file per upload"), "{}", r.text());
    assert_eq!(std::fs::read_dir(app.db.dir.path().join("uploads")).expect("uploads").count(), 0);

    let (body, ct) = multipart(&[("colour", "red")], "x.hdf5", b"x");
    let r = app.raw(Method::POST, &format!("/api/v1/projects/{p}/episodes"), &auth, Some(body), &ct).await;
    assert_eq!((r.status.as_u16(), r.json()["error"]["field"].as_str()), (422, Some("colour")));
    let r = app
        .raw(
            Method::POST,
            &format!("/api/v1/projects/{p}/episodes"),
            &auth,
            Some(b"--nope".to_vec()),
            "multipart/form-data; boundary=zz",
        )
        .await;
    assert_eq!(r.status, 400, "{}", r.text());
}

/// A robomimic upload holds several episodes: the answer is a report with one result per
/// demo, 201 when new, 200 when the project has them all; a bad one is refused whole.
#[tokio::test]
async fn a_robomimic_upload_reports_each_demo() {
    let (app, auth, p) = lead_app(|_| {}).await;
    let file = std::fs::read(fixtures().join("robomimic.hdf5")).expect("fixture");
    let (body, ct) = multipart(&[], "lift.hdf5", &file);
    let r = app.raw(Method::POST, &format!("/api/v1/projects/{p}/episodes"), &auth, Some(body.clone()), &ct).await;
    assert_eq!(r.status, 201, "{}", r.text());
    let report = r.json();
    assert_eq!((report["ingested"].as_u64(), report["failed"].as_u64()), (Some(3), Some(0)), "{report}");
    let sources: Vec<&str> =
        report["results"].as_array().expect("results").iter().filter_map(|o| o["source"].as_str()).collect();
    assert_eq!(sources, ["lift.hdf5#demo_0", "lift.hdf5#demo_2", "lift.hdf5#demo_10"]);
    let again = app.raw(Method::POST, &format!("/api/v1/projects/{p}/episodes"), &auth, Some(body), &ct).await;
    assert_eq!((again.status.as_u16(), again.json()["already_present"].as_u64()), (200, Some(3)), "{}", again.text());

    let bad = std::fs::read(fixtures().join("bad/robomimic_mismatched.hdf5")).expect("fixture");
    let (body, ct) = multipart(&[], "bad.hdf5", &bad);
    let r = app.raw(Method::POST, &format!("/api/v1/projects/{p}/episodes"), &auth, Some(body), &ct).await;
    assert_eq!(r.status, 422, "{}", r.text());
    assert!(r.text().contains("bad.hdf5: /data/demo_1/obs/robot0_eef_pos has 4 rows, expected 5"), "{}", r.text());
    let list = app.state.store.list_episodes(p, None, 100, 0).await.expect("list");
    assert_eq!(list.total, 3, "nothing of the bad file stored");
}

#[tokio::test]
async fn uploads_over_the_limit_are_413_and_leave_nothing() {
    let (app, auth, p) = lead_app(|c| c.max_upload_bytes = 10_000).await;
    let file = std::fs::read(fixtures().join("native.hdf5")).expect("fixture");
    let (body, ct) = multipart(&[], "native.hdf5", &file);
    let r = app.raw(Method::POST, &format!("/api/v1/projects/{p}/episodes"), &auth, Some(body), &ct).await;
    assert_eq!((r.status.as_u16(), r.json()["error"]["code"].as_str()), (413, Some("payload_too_large")));
    assert_eq!(app.state.store.list_episodes(p, None, 10, 0).await.expect("list").total, 0);
}

#[tokio::test]
async fn import_reads_only_inside_the_allowed_roots() {
    let outside = tempfile::tempdir().expect("tmp");
    let root = tempfile::tempdir().expect("tmp");
    std::fs::create_dir_all(root.path().join("day1/sub")).expect("mkdir");
    std::fs::copy(fixtures().join("aloha_raw.hdf5"), root.path().join("day1/ep0.hdf5")).expect("copy");
    std::fs::copy(fixtures().join("flat.hdf5"), root.path().join("day1/sub/ep1.h5")).expect("copy");
    std::fs::copy(fixtures().join("bad/nan_values.hdf5"), root.path().join("day1/sub/broken.hdf5")).expect("copy");
    std::fs::write(root.path().join("day1/notes.txt"), "not an episode").expect("write");
    std::fs::copy(fixtures().join("native.hdf5"), outside.path().join("secret.hdf5")).expect("copy");
    std::os::unix::fs::symlink(outside.path(), root.path().join("day1/escape")).expect("symlink");
    std::os::unix::fs::symlink(outside.path().join("secret.hdf5"), root.path().join("day1/linked.hdf5"))
        .expect("symlink");
    let roots = vec![root.path().to_path_buf()];
    let (app, auth, p) = lead_app(move |c| c.import_roots = roots).await;
    let url = format!("/api/v1/projects/{p}/import");

    let r =
        app.post(&url, &auth, json!({"path": root.path().join("day1").display().to_string(), "batch": "day1"})).await;
    assert_eq!(r.status, 200, "{}", r.text());
    let report = r.json();
    assert_eq!(
        (report["ingested"].as_u64(), report["already_present"].as_u64(), report["failed"].as_u64()),
        (Some(2), Some(0), Some(1))
    );
    let names: Vec<&str> =
        report["results"].as_array().expect("results").iter().filter_map(|o| o["source"].as_str()).collect();
    assert_eq!(names, ["ep0.hdf5", "sub/broken.hdf5", "sub/ep1.h5"], "symbolic links inside the root are not followed");
    assert!(report["results"][1]["error"].as_str().is_some_and(|e| e.contains("/streams/joints/values contains NaN")));

    for escape in [
        outside.path().join("secret.hdf5").display().to_string(),
        format!("{}/day1/../../{}", root.path().display(), outside.path().file_name().expect("n").to_string_lossy()),
        root.path().join("day1/escape").display().to_string(),
        root.path().join("day1/linked.hdf5").display().to_string(),
        "/etc/passwd".to_owned(),
    ] {
        let r = app.post(&url, &auth, json!({"path": escape})).await;
        assert_eq!(
            (r.status.as_u16(), r.json()["error"]["field"].as_str()),
            (422, Some("path")),
            "{escape}: {}",
            r.text()
        );
    }
    assert_eq!(
        app.state.store.list_episodes(p, None, 10, 0).await.expect("list").total,
        2,
        "nothing from outside the root"
    );

    // Without configured roots the import route is closed.
    let (closed, auth2, p2) = lead_app(|_| {}).await;
    let r = closed.post(&format!("/api/v1/projects/{p2}/import"), &auth2, json!({"path": "/tmp"})).await;
    assert_eq!(r.status, 403);
}

#[tokio::test]
async fn parser_limits_stop_a_runaway_parse_and_keep_nothing() {
    let (app, _auth, p) = lead_app(|_| {}).await;
    let mut ingestor = app.state.ingestor.clone();
    let req = |file: &str| Request {
        project_id: p,
        batch: "b".into(),
        path: fixtures().join(file),
        source_name: file.into(),
        created_by: None,
        options: Default::default(),
    };
    ingestor.limits.wall_secs = 0;
    let out = ingestor.ingest(req("native.hdf5"), |_| {}).await.expect("store");
    assert!(matches!(&out, Outcome::Failed { error, .. } if error.contains("longer than 0 s")), "{out:?}");
    ingestor.limits.wall_secs = 60;
    ingestor.limits.memory_bytes = 8 << 20;
    let out = ingestor.ingest(req("native.hdf5"), |_| {}).await.expect("store");
    assert!(
        matches!(&out, Outcome::Failed { error, .. } if error.contains("memory limit of 8 MiB (ingest_memory_mb)")),
        "{out:?}"
    );
    assert_eq!(app.state.store.list_episodes(p, None, 10, 0).await.expect("list").total, 0);
    assert_eq!(std::fs::read_dir(app.db.dir.path().join("media/.staging")).expect("staging").count(), 0);
    // With sane limits the same file goes in.
    ingestor.limits = Default::default();
    assert!(matches!(ingestor.ingest(req("native.hdf5"), |_| {}).await.expect("store"), Outcome::Ingested { .. }));
}

#[tokio::test]
async fn a_crash_mid_ingest_leaves_nothing_visible_after_restart() {
    let (app, auth, p) = lead_app(|_| {}).await;
    let media = app.db.dir.path().join("media");
    // What a crash can leave: a half-written staging folder, and a complete media folder whose
    // database row was never committed.
    std::fs::create_dir_all(media.join(".staging/deadbeef")).expect("mkdir");
    std::fs::write(media.join(".staging/deadbeef/cam0.jpg"), b"partial").expect("write");
    std::fs::create_dir_all(media.join("0123abcd")).expect("mkdir");
    let out = app
        .state
        .ingestor
        .ingest(
            Request {
                project_id: p,
                batch: "b".into(),
                path: fixtures().join("flat.hdf5"),
                source_name: "flat.hdf5".into(),
                created_by: None,
                options: Default::default(),
            },
            |_| {},
        )
        .await
        .expect("store");
    let Outcome::Ingested { episode_id, .. } = out else { panic!("{out:?}") };
    // "Restart": the start-up sweep.
    assert_eq!(app.state.ingestor.sweep().await.expect("sweep"), 2);
    let left: Vec<String> = std::fs::read_dir(&media)
        .expect("media")
        .flatten()
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .collect();
    assert_eq!(left.len(), 2, "{left:?}: .staging and the committed episode");
    assert_eq!(app.get(&format!("/api/v1/episodes/{episode_id}/cameras/left/frames/0"), &auth).await.status, 200);
    assert_eq!(app.state.store.list_episodes(p, None, 10, 0).await.expect("list").total, 1);
}
