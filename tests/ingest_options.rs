//! Re-ingest and identity: media is keyed by the file's content and every read option that
//! changes it (`--dt`, `--aloha-rgb`), so the same ALOHA file read with other options into
//! another project gets media of its own, and what is served (frame times, thumbnails)
//! matches what each episode describes. One test per option, plus `cairn fsck` catching the
//! old mismatch (a folder made with other options under an episode's description). Both
//! databases.

mod common;

use cairn::domain::Role;
use cairn::ingest::pipeline::Outcome;
use cairn::ingest::source::ReadOptions;
use common::{Auth, TestApp};
use serde_json::Value;
use std::process::{Command, Stdio};

async fn ingest(app: &TestApp, project: i64, file: &str, options: ReadOptions) -> Outcome {
    let req =
        cairn::ingest::pipeline::Request { options, ..common::ingest_request(project, common::fixtures().join(file)) };
    app.state.ingestor.ingest(req, |_| {}).await.expect("store ok")
}

fn id_of(out: &Outcome) -> i64 {
    match out {
        Outcome::Ingested { episode_id, .. } => *episode_id,
        other => panic!("not ingested: {other:?}"),
    }
}

async fn media_key(app: &TestApp, id: i64) -> String {
    let refs = app.state.store.media_refs().await.expect("refs");
    refs.into_iter().find(|r| r.id == id).expect("episode").media_key
}

fn fsck(db: &common::TestDb) -> (bool, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_cairn"))
        .arg("--data-dir")
        .arg(db.dir.path())
        .arg("--database-url")
        .arg(&db.url)
        .arg("fsck")
        .env("RUST_LOG", "warn")
        .stdin(Stdio::null())
        .output()
        .expect("run cairn fsck");
    (out.status.success(), format!("{}{}", String::from_utf8_lossy(&out.stdout), String::from_utf8_lossy(&out.stderr)))
}

/// Two projects owned by a lead, and the lead's session.
async fn setup(app: &TestApp) -> (i64, i64, Auth) {
    let lee = app.user("lee", Role::Lead).await;
    let store = &app.state.store;
    let a = store.create_project("A", cairn::domain::TaskType::PickPlace, Some(lee.id), 0).await.expect("a");
    let b = store.create_project("B", cairn::domain::TaskType::PickPlace, Some(lee.id), 0).await.expect("b");
    (a.id, b.id, app.login("lee").await)
}

/// The served frame times of an episode's reference camera, from its start.
async fn frame_times(app: &TestApp, auth: &Auth, id: i64) -> Vec<i64> {
    let align = app.get(&format!("/api/v1/episodes/{id}/alignment"), auth).await.json();
    align["frame_t_ns"].as_array().expect("times").iter().map(|t| t.as_i64().expect("ns")).collect()
}

#[tokio::test]
async fn another_row_interval_is_other_media_and_served_as_described() {
    for db in common::backends().await {
        let backend = db.backend;
        let app = TestApp::new(db).await;
        let (a, b, auth) = setup(&app).await;
        let first = id_of(&ingest(&app, a, "aloha_raw.hdf5", ReadOptions::default()).await);
        let slow = ReadOptions { dt_secs: 0.04, ..ReadOptions::default() };
        let second = id_of(&ingest(&app, b, "aloha_raw.hdf5", slow.clone()).await);
        assert_ne!(media_key(&app, first).await, media_key(&app, second).await, "{backend}: one folder per dt");
        for (id, dt_ns, fps) in [(first, 20_000_000, 50.0), (second, 40_000_000, 25.0)] {
            let ep = app.get(&format!("/api/v1/episodes/{id}"), &auth).await.json();
            for cam in ep["cameras"].as_array().expect("cameras") {
                assert_eq!(cam["fps"].as_f64(), Some(fps), "{backend} episode {id}: {cam}");
            }
            let times = frame_times(&app, &auth, id).await;
            assert_eq!(times, (0..24).map(|k| k * dt_ns).collect::<Vec<_>>(), "{backend}: served frame times");
            assert_eq!(ep["duration_ns"].as_i64(), Some(23 * dt_ns), "{backend}");
        }
        // The same project again with the other interval: the content is there, unchanged.
        let again = ingest(&app, a, "aloha_raw.hdf5", slow).await;
        assert!(matches!(again, Outcome::AlreadyPresent { episode_id, .. } if episode_id == first), "{again:?}");
        assert_eq!(frame_times(&app, &auth, first).await[1], 20_000_000, "{backend}");
        let (ok, text) = fsck(&app.db);
        assert!(ok, "{backend}: {text}");
        assert!(text.contains("2 episodes checked"), "{backend}: {text}");
    }
}

/// The mean colour of thumbnail 0 of `camera`, as served.
async fn thumbnail_mean(app: &TestApp, auth: &Auth, id: i64, camera: &str) -> [f64; 3] {
    let r = app.get(&format!("/api/v1/episodes/{id}/cameras/{camera}/thumbnails?start=0&count=1"), auth).await;
    assert_eq!(r.status, 200, "{}", r.text());
    let len = u32::from_le_bytes(r.body[..4].try_into().expect("length")) as usize;
    let d = cairn::ingest::imaging::decode(&r.body[4..4 + len]).expect("thumbnail decodes");
    let px = (d.rgb.len() / 3) as f64;
    let mean = |ch: usize| d.rgb.iter().skip(ch).step_by(3).map(|v| f64::from(*v)).sum::<f64>() / px;
    [mean(0), mean(1), mean(2)]
}

#[tokio::test]
async fn another_colour_order_is_other_media_with_its_own_thumbnails() {
    let exp: Value = serde_json::from_str(
        &std::fs::read_to_string(common::fixtures().join("aloha_jpeg.expected.json")).expect("expected"),
    )
    .expect("json");
    for db in common::backends().await {
        let backend = db.backend;
        let app = TestApp::new(db).await;
        let (a, b, auth) = setup(&app).await;
        let bgr = id_of(&ingest(&app, a, "aloha_jpeg.hdf5", ReadOptions::default()).await);
        let rgb_opts = ReadOptions { aloha_jpeg_bgr: false, ..ReadOptions::default() };
        let rgb = id_of(&ingest(&app, b, "aloha_jpeg.hdf5", rgb_opts).await);
        assert_ne!(media_key(&app, bgr).await, media_key(&app, rgb).await, "{backend}: one folder per colour order");
        let truth = &exp["cameras"]["cam_high"]["mean_rgb"][0];
        let want = [0, 1, 2].map(|c| truth[c].as_f64().expect("mean"));
        let (swapped_ep, plain_ep) = (
            app.get(&format!("/api/v1/episodes/{bgr}"), &auth).await.json(),
            app.get(&format!("/api/v1/episodes/{rgb}"), &auth).await.json(),
        );
        assert_eq!(swapped_ep["cameras"][0]["color_order"], "bgr", "{backend}");
        assert_eq!(plain_ep["cameras"][0]["color_order"], "rgb", "{backend}");
        // Corrected thumbnails show the true colours; taken as RGB, red and blue trade places.
        let corrected = thumbnail_mean(&app, &auth, bgr, "cam_high").await;
        let as_rgb = thumbnail_mean(&app, &auth, rgb, "cam_high").await;
        for ch in 0..3 {
            assert!((corrected[ch] - want[ch]).abs() < 6.0, "{backend}: {corrected:?} vs {want:?}");
            assert!((as_rgb[2 - ch] - want[ch]).abs() < 6.0, "{backend}: {as_rgb:?} is {want:?} swapped");
        }
        let (ok, text) = fsck(&app.db);
        assert!(ok, "{backend}: {text}");
    }
}

#[tokio::test]
async fn fsck_finds_media_that_differs_from_its_description() {
    for db in common::backends().await {
        let backend = db.backend;
        let app = TestApp::new(db).await;
        let (a, b, _) = setup(&app).await;
        let first = id_of(&ingest(&app, a, "aloha_raw.hdf5", ReadOptions::default()).await);
        let slow = ReadOptions { dt_secs: 0.04, ..ReadOptions::default() };
        let second = id_of(&ingest(&app, b, "aloha_raw.hdf5", slow).await);
        // What the old key (the file's hash alone) did: the second episode's folder holds
        // the first ingest's media.
        let media = app.db.dir.path().join("media");
        let (from, to) = (media.join(media_key(&app, first).await), media.join(media_key(&app, second).await));
        std::fs::remove_dir_all(&to).expect("remove");
        let status = Command::new("cp").arg("-r").arg(&from).arg(&to).status().expect("cp");
        assert!(status.success());
        let (ok, text) = fsck(&app.db);
        assert!(!ok, "{backend}: {text}");
        assert!(
            text.contains(&format!("episode {second} (aloha_raw.hdf5, project \"B\")"))
                && text.contains("camera cam_high runs at 50 fps on disk, 25 fps in the database")
                && text.contains("re-ingest the source file"),
            "{backend}: {text}"
        );
    }
}
