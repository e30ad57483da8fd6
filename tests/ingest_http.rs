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

    // Two file fields are a folder of two files: each is an input of its own (by name), here
    // both refused (not HDF5), and the spool holds nothing afterwards.
    let (two, ct) = common::multipart_files(&[], &[("a.hdf5", b"first"), ("b.hdf5", b"second")]);
    let r = app.raw(Method::POST, &format!("/api/v1/projects/{p}/episodes"), &auth, Some(two), &ct).await;
    assert_eq!((r.status.as_u16(), r.json()["error"]["field"].as_str()), (422, Some("file")), "{}", r.text());
    let msg = r.json()["error"]["message"].as_str().expect("msg").to_owned();
    assert!(msg.contains("a.hdf5: ") && msg.contains("b.hdf5: ") && msg.contains("not an HDF5 file"), "{msg}");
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

/// The upload URL of project `p`.
fn upload_url(p: i64) -> String {
    format!("/api/v1/projects/{p}/episodes")
}

/// Whether the spool is empty (no staged file or folder left).
fn spool_is_empty(app: &TestApp) -> bool {
    std::fs::read_dir(app.db.dir.path().join("uploads")).map_or(true, |d| d.count() == 0)
}

/// A rosbag2 folder split into three `.mcap` files, uploaded as a browser sends a folder (one
/// part per file, named `ros2_split/<file>`), is one episode: the very bag `cairn ingest` reads
/// from the fixture folder (the same content identity, so the pipeline finds it present),
/// with the frame and sample counts of make_mcap.py's ground truth. On every backend.
#[tokio::test]
async fn a_split_bag_uploaded_as_a_folder_is_one_episode() {
    let text = std::fs::read_to_string(fixtures().join("ros2_bag.expected.json")).expect("expected");
    let exp: serde_json::Value = serde_json::from_str(&text).expect("json");
    let parts = common::tree_parts(&fixtures().join("ros2_split"), "ros2_split");
    assert_eq!(parts.len(), 4, "metadata.yaml and three .mcap files");
    let files: Vec<(&str, &[u8])> = parts.iter().map(|(n, d)| (n.as_str(), d.as_slice())).collect();
    for db in common::backends().await {
        let backend = db.backend;
        let (app, auth, p) = common::flows::lead_app(db, |_| {}).await;
        let (body, ct) = common::multipart_files(&[("batch", "bags")], &files);
        let r = app.raw(Method::POST, &upload_url(p), &auth, Some(body.clone()), &ct).await;
        assert_eq!(r.status, 201, "{backend}: {}", r.text());
        assert_eq!((r.json()["status"].as_str(), r.json()["source"].as_str()), (Some("ingested"), Some("ros2_split")));
        let id = r.json()["episode_id"].as_i64().expect("id");
        let ep = app.get(&format!("/api/v1/episodes/{id}"), &auth).await.json();
        assert_eq!((ep["format"].as_str(), ep["source_name"].as_str()), (Some("ros2_mcap"), Some("ros2_split")));
        for (name, cam) in exp["cameras"].as_object().expect("cameras") {
            let n = cam["timestamps_ns"].as_array().expect("stamps").len() as u64;
            assert_eq!(cam["frame_count"].as_u64(), Some(n));
            let got = ep["cameras"].as_array().expect("c").iter().find(|c| c["name"] == name.as_str());
            assert_eq!(got.and_then(|c| c["frame_count"].as_u64()), Some(n), "{backend}: camera {name}");
        }
        assert!(spool_is_empty(&app), "{backend}: the staged folder is removed");
        let again = app.raw(Method::POST, &upload_url(p), &auth, Some(body), &ct).await;
        assert_eq!((again.status.as_u16(), again.json()["episode_id"].as_i64()), (200, Some(id)), "{backend}");
        let mut req = common::ingest_request(p, fixtures().join("ros2_split"));
        req.source_name = "cli".into();
        let out = app.state.ingestor.ingest(req, |_| {}).await.expect("store");
        assert!(
            matches!(out, Outcome::AlreadyPresent { episode_id, .. } if episode_id == id),
            "{backend}: the upload is the bag the command line reads: {out:?}"
        );
    }
}

/// A LeRobot v3.0 dataset uploaded as its many files is one episode per dataset episode, each
/// as long as lerobot wrote it (make_lerobot.py's ground truth), and the same episodes the
/// pipeline reads from the fixture folder. On every backend.
#[tokio::test]
async fn a_lerobot_dataset_uploaded_as_files_is_one_episode_each() {
    let text = std::fs::read_to_string(fixtures().join("lerobot_v30.expected.json")).expect("expected");
    let exp: serde_json::Value = serde_json::from_str(&text).expect("json");
    let episodes = exp["episodes"].as_array().expect("episodes");
    let parts = common::tree_parts(&fixtures().join("lerobot_v30"), "pick_cube");
    let files: Vec<(&str, &[u8])> = parts.iter().map(|(n, d)| (n.as_str(), d.as_slice())).collect();
    for db in common::backends().await {
        let backend = db.backend;
        let (app, auth, p) = common::flows::lead_app(db, |_| {}).await;
        let (body, ct) = common::multipart_files(&[], &files);
        let r = app.raw(Method::POST, &upload_url(p), &auth, Some(body), &ct).await;
        assert_eq!(r.status, 201, "{backend}: {}", r.text());
        let report = r.json();
        assert_eq!(report["ingested"].as_u64(), Some(episodes.len() as u64), "{backend}: {report}");
        let results = report["results"].as_array().expect("results");
        for (res, e) in results.iter().zip(episodes) {
            let index = e["episode_index"].as_i64().expect("index");
            assert_eq!(res["source"].as_str(), Some(format!("pick_cube#episode_{index}").as_str()), "{backend}");
            let ep = app.get(&format!("/api/v1/episodes/{}", res["episode_id"]), &auth).await.json();
            assert_eq!(ep["frame_count"].as_u64(), e["length"].as_u64(), "{backend}: episode {index}");
        }
        assert!(spool_is_empty(&app), "{backend}");
        let out = app
            .state
            .ingestor
            .ingest_file(common::ingest_request(p, fixtures().join("lerobot_v30")), |_| {})
            .await
            .expect("store");
        assert!(
            out.iter().all(|o| matches!(o, Outcome::AlreadyPresent { .. })) && out.len() == episodes.len(),
            "{backend}: the upload is the dataset the command line reads: {out:?}"
        );
    }
}

/// A folder upload's parts: (path, content).
type Parts<'a> = Vec<(&'a str, &'a [u8])>;

/// Paths a client must not choose, a folder of no episode and a damaged dataset are refused
/// naming the path (or the file at fault), and nothing is kept: no episode, no staged file.
#[tokio::test]
async fn bad_folder_uploads_are_refused_and_leave_nothing() {
    let (app, auth, p) = lead_app(|_| {}).await;
    let ok: &[u8] = b"x";
    let cases: Vec<(Parts, &str)> = vec![
        (vec![("d/a.hdf5", ok), ("/etc/b.hdf5", ok)], "path \"/etc/b.hdf5\" is absolute"),
        (vec![("d/a.hdf5", ok), ("d/../../b.hdf5", ok)], "path \"d/../../b.hdf5\" has a \"..\" component"),
        (vec![("d/a.hdf5", ok), ("", ok)], "path \"\" is empty"),
        (vec![("d/a.hdf5", ok), ("d//b.hdf5", ok)], "path \"d//b.hdf5\" has an empty path component"),
        (vec![("d/a.hdf5", ok), ("d/a.hdf5", ok)], "path \"d/a.hdf5\" is sent twice"),
        (vec![("d/a", ok), ("d/a/b.hdf5", ok)], "path \"d/a/b.hdf5\" lies below d/a, which is an uploaded file"),
        (vec![("d/notes.txt", ok), ("d/more.txt", ok)], "the 2 uploaded files hold no episode"),
    ];
    for (files, want) in cases {
        let (body, ct) = common::multipart_files(&[], &files);
        let r = app.raw(Method::POST, &upload_url(p), &auth, Some(body), &ct).await;
        assert_eq!((r.status.as_u16(), r.json()["error"]["field"].as_str()), (422, Some("file")), "{want}");
        let msg = r.json()["error"]["message"].as_str().expect("msg").to_owned();
        assert!(msg.contains(want), "{want}: {msg}");
        assert!(spool_is_empty(&app), "{want}: nothing staged is left");
    }
    // A dataset missing a video is refused whole, naming the file.
    let mut parts = common::tree_parts(&fixtures().join("lerobot_v30"), "ds");
    parts.retain(|(n, _)| !n.contains("observation.images.wrist"));
    let files: Vec<(&str, &[u8])> = parts.iter().map(|(n, d)| (n.as_str(), d.as_slice())).collect();
    let (body, ct) = common::multipart_files(&[], &files);
    let r = app.raw(Method::POST, &upload_url(p), &auth, Some(body), &ct).await;
    assert_eq!(r.status, 422, "{}", r.text());
    let msg = r.json()["error"]["message"].as_str().expect("msg").to_owned();
    assert!(msg.contains("videos/observation.images.wrist/chunk-000/file-000.mp4: is missing"), "{msg}");
    // Over the file count cap.
    let many: Vec<String> = (0..=cairn::ingest::upload_tree::MAX_FILES).map(|i| format!("d/{i}.txt")).collect();
    let files: Vec<(&str, &[u8])> = many.iter().map(|n| (n.as_str(), ok)).collect();
    let (body, ct) = common::multipart_files(&[], &files);
    let r = app.raw(Method::POST, &upload_url(p), &auth, Some(body), &ct).await;
    let msg = r.json()["error"]["message"].as_str().unwrap_or_default().to_owned();
    assert!(r.status == 422 && msg.contains("at most 10000 files"), "{}: {msg}", r.status);
    assert!(spool_is_empty(&app));
    assert_eq!(app.state.store.list_episodes(p, None, 10, 0).await.expect("list").total, 0, "no episode");
}

/// A folder's files count together against `max_upload_bytes`: each below the limit, all
/// above it, is 413 and leaves nothing.
#[tokio::test]
async fn a_folder_over_the_limit_in_total_is_413() {
    let (app, auth, p) = lead_app(|c| c.max_upload_bytes = 30_000).await;
    let part = vec![7u8; 12_000];
    let files: Vec<(&str, &[u8])> = vec![("d/a.mcap", &part), ("d/b.mcap", &part), ("d/c.mcap", &part)];
    let (body, ct) = common::multipart_files(&[], &files);
    let r = app.raw(Method::POST, &upload_url(p), &auth, Some(body), &ct).await;
    assert_eq!(r.status, 413, "{}", r.text());
    assert!(spool_is_empty(&app));
}
