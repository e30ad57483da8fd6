//! ROS 2 bags whose schemas are OMG IDL (`ros2idl`), in plain CDR and in XCDR2, through the
//! real pipeline, checked against `tests/fixtures/ros2_idl.expected.json`, which
//! `tests/fixtures/make_mcap_idl.py` wrote from its own source arrays (the bags written with the
//! `mcap` package, the messages serialised by rosbags (CDR) and pycdr2 (XCDR2) from the same
//! IDL): every frame shows its source frame, every stream value and time is the source's, and
//! bad bags (a malformed schema, an XCDR2 message cut inside its DHEADER's span) are refused
//! naming the topic and the position, with nothing stored. Runs on every backend.

mod common;

use cairn::domain::Role;
use cairn::ingest::pipeline::{Outcome, Request};
use common::{Auth, TestApp, fixtures};
use serde_json::Value;

fn expected() -> Value {
    let text = std::fs::read_to_string(fixtures().join("ros2_idl.expected.json")).expect("expected json");
    serde_json::from_str(&text).expect("json")
}

fn request(project: i64, file: &str) -> Request {
    let path = fixtures().join(file);
    Request {
        project_id: project,
        batch: "idl".into(),
        source_name: path.file_name().expect("name").to_string_lossy().into_owned(),
        path,
        created_by: None,
        options: Default::default(),
    }
}

/// The frame number burned into the top band: bit b is the 8×8 block at x = 8b (white = 1).
fn frame_code(rgb: &[u8], width: usize) -> u64 {
    (0..8)
        .map(|b| {
            let mut sum = 0u32;
            for y in 2..6 {
                for x in 8 * b + 2..8 * b + 6 {
                    let p = (y * width + x) * 3;
                    sum += u32::from(rgb[p]) + u32::from(rgb[p + 1]) + u32::from(rgb[p + 2]);
                }
            }
            u64::from(sum / 48 > 128) << b
        })
        .sum()
}

fn ints(v: &Value) -> Vec<i64> {
    v.as_array().expect("array").iter().map(|x| x.as_i64().expect("int")).collect()
}

async fn lead(db: common::TestDb) -> (TestApp, Auth, i64) {
    let app = TestApp::new(db).await;
    let lee = app.user("lee", Role::Lead).await;
    let auth = app.login("lee").await;
    let p =
        app.state.store.create_project("IDL", cairn::domain::TaskType::PickPlace, Some(lee.id), 0).await.expect("p");
    (app, auth, p.id)
}

async fn check(app: &TestApp, auth: &Auth, id: i64, exp: &Value, who: &str) {
    let ep = app.get(&format!("/api/v1/episodes/{id}"), auth).await.json();
    assert_eq!(
        (ep["format"].as_str(), &ep["reference_camera"]),
        (Some("ros2_mcap"), &exp["reference_camera"]),
        "{who}"
    );
    assert_eq!(ep["attrs"]["skipped_topics"], Value::Null, "{who}: nothing skipped: {}", ep["attrs"]);
    let start = ep["start_ns"].as_i64().expect("start");
    for (name, c) in exp["cameras"].as_object().expect("cameras") {
        let got = ep["cameras"].as_array().expect("c").iter().find(|x| x["name"] == name.as_str()).expect("camera");
        assert_eq!(
            (&got["frame_count"], &got["width"], &got["height"]),
            (&c["frame_count"], &c["width"], &c["height"])
        );
        let align = app.get(&format!("/api/v1/episodes/{id}/alignment"), auth).await.json();
        let times: Vec<i64> = ints(&align["frame_t_ns"]).iter().map(|t| t + start).collect();
        assert_eq!(times, ints(&c["timestamps_ns"]), "{who} {name}: frame times are header.stamp");
        for k in 0..c["frame_count"].as_u64().expect("n") {
            let r = app.get(&format!("/api/v1/episodes/{id}/cameras/{name}/frames/{k}"), auth).await;
            assert_eq!(r.status, 200, "{who} {name} frame {k}");
            let d = cairn::ingest::imaging::decode(&r.body).expect("decode");
            assert_eq!(frame_code(&d.rgb, d.width), c["frame_codes"][k as usize].as_u64().expect("code"), "{who} {k}");
            let px = (d.rgb.len() / 3) as f64;
            for ch in 0..3 {
                let mean = d.rgb.iter().skip(ch).step_by(3).map(|v| f64::from(*v)).sum::<f64>() / px;
                let want = c["mean_rgb"][k as usize][ch].as_f64().expect("mean");
                assert!((mean - want).abs() < 4.0, "{who} {name} frame {k} channel {ch}: {mean} vs {want}");
            }
        }
    }
    let streams = exp["streams"].as_object().expect("streams");
    assert_eq!(ep["streams"].as_array().expect("s").len(), streams.len(), "{who}: {}", ep["streams"]);
    for (name, s) in streams {
        let got = ep["streams"].as_array().expect("s").iter().find(|x| x["name"] == name.as_str());
        let got = got.unwrap_or_else(|| panic!("{who}: stream {name} in {}", ep["streams"]));
        assert_eq!((&got["channel_names"], &got["kind"]), (&s["channel_names"], &s["kind"]), "{who} {name}");
        let w = app.get(&format!("/api/v1/episodes/{id}/streams/{name}?max_points=20000"), auth).await.json();
        assert_eq!(w["mode"], "exact", "{who} {name}");
        let times: Vec<i64> = ints(&w["t_ns"]).iter().map(|t| t + start).collect();
        assert_eq!(times, ints(&s["timestamps_ns"]), "{who} {name}: every sample at its header.stamp");
        let values = w["values"].as_array().expect("v");
        assert_eq!(values.len(), s["values"].as_array().expect("v").len(), "{who} {name}");
        for (c, ch) in values.iter().enumerate() {
            assert_eq!(ch, &s["values"][c], "{who} {name} channel {}: every value exact", s["channel_names"][c]);
        }
    }
}

/// The same episode in CDR (rosbags) and XCDR2 (pycdr2): every frame and value the source's.
/// The two bags' bytes differ, so they are two episodes with equal content.
#[tokio::test]
async fn ros2idl_bags_in_cdr_and_xcdr2_round_trip() {
    let exp = expected();
    for db in common::backends().await {
        let backend = db.backend;
        let (app, auth, p) = lead(db).await;
        for bag in ["ros2_idl/ros2_idl_cdr1.mcap", "ros2_idl/ros2_idl_xcdr2.mcap"] {
            let who = format!("{backend} {bag}");
            let out = app.state.ingestor.ingest(request(p, bag), |_| {}).await.expect("store");
            let Outcome::Ingested { episode_id, .. } = out else { panic!("{who}: {out:?}") };
            check(&app, &auth, episode_id, &exp, &who).await;
        }
    }
}

/// A malformed IDL schema and an XCDR2 message cut inside its DHEADER's span are refused
/// naming the file, the topic and the IDL line or the message and byte, and nothing is stored.
#[tokio::test]
async fn bad_ros2idl_bags_are_refused_naming_topic_and_position() {
    let corpus: Value =
        serde_json::from_str(&std::fs::read_to_string(fixtures().join("bad/expected.json")).expect("read")).expect("j");
    for db in common::backends().await {
        let backend = db.backend;
        let (app, _auth, p) = lead(db).await;
        for file in ["ros2idl_malformed.mcap", "ros2idl_xcdr2_truncated.mcap"] {
            let out = app.state.ingestor.ingest(request(p, &format!("bad/{file}")), |_| {}).await.expect("store");
            let Outcome::Failed { error, .. } = out else { panic!("{backend} {file}: {out:?}") };
            let want = corpus[file].as_str().expect("needle");
            assert_eq!(error, format!("{file}: {want}"), "{backend}");
        }
        assert_eq!(app.state.store.list_episodes(p, None, 10, 0).await.expect("list").total, 0, "{backend}");
    }
}
