//! ROS 2 bags (MCAP) through the real pipeline (parser child and all), checked against
//! `tests/fixtures/ros2_bag.expected.json`, which `tests/fixtures/make_mcap.py` computed by
//! reading the rosbags-written bag back with rosbags' own reader and numpy: every frame of
//! every camera shows the source's frame (JPEG byte for byte), every stream value and time is
//! the source's, values at each frame are the nearest sample by header.stamp (the bag's log
//! times are delayed per topic, and would pick other samples), a bag split by time ranges,
//! and bad bags refused naming the file, the topic and the position, with nothing stored.
//! Runs on every backend.

mod common;

use cairn::domain::Role;
use cairn::ingest::pipeline::{Outcome, Request, collect_files};
use cairn::ingest::ros_topics::TopicMap;
use cairn::ingest::source::ReadOptions;
use common::{Auth, TestApp, fixtures};
use serde_json::Value;
use sha2::{Digest, Sha256};
use std::path::PathBuf;

fn expected() -> Value {
    let text = std::fs::read_to_string(fixtures().join("ros2_bag.expected.json")).expect("expected json");
    serde_json::from_str(&text).expect("json")
}

fn request(project: i64, path: PathBuf, options: ReadOptions) -> Request {
    Request {
        project_id: project,
        batch: "bags".into(),
        source_name: path.file_name().expect("name").to_string_lossy().into_owned(),
        path,
        created_by: None,
        options,
    }
}

/// Reads the burned-in frame code: bit b is the 8×8 block at x = 8b (white = 1).
fn frame_code(rgb: &[u8], width: usize) -> u64 {
    (0..12)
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

/// The index of the sample nearest to `t` (ties to the earlier), as the ground truth does.
fn nearest(ts: &[i64], t: i64) -> u64 {
    let i = ts.partition_point(|x| *x < t);
    let k = if i == 0 {
        0
    } else if i == ts.len() || t - ts[i - 1] <= ts[i] - t {
        i - 1
    } else {
        i
    };
    k as u64
}

/// Checks episode `id` against the ground truth restricted to `sel` (per camera and stream:
/// the source indices the episode holds; `None` = all), with `rename` for mapped names.
async fn check(
    app: &TestApp,
    auth: &Auth,
    id: i64,
    exp: &Value,
    sel: Option<&Value>,
    rename: &[(&str, &str)],
    who: &str,
) {
    let named = |n: &str| rename.iter().find(|(a, _)| *a == n).map_or_else(|| n.to_owned(), |(_, b)| (*b).to_owned());
    let pick = |kind: &str, name: &str, all: usize| -> Vec<usize> {
        sel.map_or_else(
            || (0..all).collect(),
            |s| s[kind][name].as_array().expect("sel").iter().map(|i| i.as_u64().expect("i") as usize).collect(),
        )
    };
    let ep = app.get(&format!("/api/v1/episodes/{id}"), auth).await.json();
    assert_eq!(ep["format"], "ros2_mcap", "{who}");
    assert_eq!(ep["reference_camera"], "top", "{who}");
    let start = ep["start_ns"].as_i64().expect("start");
    let align = app.get(&format!("/api/v1/episodes/{id}/alignment"), auth).await.json();
    let ref_times: Vec<i64> = ints(&align["frame_t_ns"]).iter().map(|t| t + start).collect();
    let cams = exp["cameras"].as_object().expect("cameras");
    assert_eq!(ep["cameras"].as_array().expect("cams").len(), cams.len(), "{who}: {}", ep["cameras"]);
    for (src, c) in cams {
        let name = named(src);
        let keep = pick("cameras", src, c["frame_count"].as_u64().expect("n") as usize);
        let got = ep["cameras"]
            .as_array()
            .expect("c")
            .iter()
            .find(|x| x["name"] == name.as_str())
            .unwrap_or_else(|| panic!("{who}: camera {name}"));
        assert_eq!(
            (got["frame_count"].as_u64(), &got["width"], &got["height"]),
            (Some(keep.len() as u64), &c["width"], &c["height"]),
            "{who} {name}"
        );
        let times: Vec<i64> = keep.iter().map(|i| c["timestamps_ns"][*i].as_i64().expect("t")).collect();
        if name == "top" {
            assert_eq!(ref_times, times, "{who}: reference frame times are header.stamp");
        }
        let want: Vec<u64> = ref_times.iter().map(|t| nearest(&times, *t)).collect();
        let got_align: Vec<u64> =
            align["cameras"][&name].as_array().expect("a").iter().map(|v| v.as_u64().expect("u")).collect();
        assert_eq!(got_align, want, "{who} {name}: frames aligned by header.stamp");
        for (k, src_k) in keep.iter().enumerate() {
            let r = app.get(&format!("/api/v1/episodes/{id}/cameras/{name}/frames/{k}"), auth).await;
            assert_eq!(r.status, 200, "{who} {name} frame {k}");
            if let Some(shas) = c["jpeg_sha256"].as_array() {
                assert_eq!(
                    hex::encode(Sha256::digest(&r.body)),
                    shas[*src_k].as_str().expect("sha"),
                    "{who} {name} frame {k}: the JPEG byte for byte"
                );
            }
            let d = cairn::ingest::imaging::decode(&r.body).expect("decode");
            if let Some(code) = c["frame_codes"][*src_k].as_u64() {
                assert_eq!(frame_code(&d.rgb, d.width), code, "{who} {name} frame {k} shows source frame {src_k}");
            }
            let px = (d.rgb.len() / 3) as f64;
            for ch in 0..3 {
                let mean = d.rgb.iter().skip(ch).step_by(3).map(|v| f64::from(*v)).sum::<f64>() / px;
                let want = c["mean_rgb"][*src_k][ch].as_f64().expect("mean");
                assert!((mean - want).abs() < 4.0, "{who} {name} frame {k} channel {ch}: {mean} vs {want}");
            }
        }
    }
    let streams = exp["streams"].as_object().expect("streams");
    assert_eq!(ep["streams"].as_array().expect("s").len(), streams.len(), "{who}: {}", ep["streams"]);
    let mut by_log_time_differs = false;
    for (src, s) in streams {
        let name = named(src);
        let keep = pick("streams", src, s["timestamps_ns"].as_array().expect("t").len());
        let got = ep["streams"]
            .as_array()
            .expect("s")
            .iter()
            .find(|x| x["name"] == name.as_str())
            .unwrap_or_else(|| panic!("{who}: stream {name}"));
        assert_eq!(&got["channel_names"], &s["channel_names"], "{who} {name}");
        assert_eq!(got["sample_count"].as_u64(), Some(keep.len() as u64), "{who} {name}");
        if sel.is_none() {
            assert_eq!(got["kind"], s["kind"], "{who} {name}");
        }
        let w = app.get(&format!("/api/v1/episodes/{id}/streams/{name}?max_points=20000"), auth).await.json();
        assert_eq!(w["mode"], "exact");
        let times: Vec<i64> = ints(&w["t_ns"]).iter().map(|t| t + start).collect();
        let want_t: Vec<i64> = keep.iter().map(|i| s["timestamps_ns"][*i].as_i64().expect("t")).collect();
        assert_eq!(
            times, want_t,
            "{who} {name}: every sample at its header.stamp (log time for {})",
            exp["log_time_topics"]
        );
        for (c, ch) in w["values"].as_array().expect("v").iter().enumerate() {
            let got: Vec<f64> = ch.as_array().expect("ch").iter().map(|v| v.as_f64().expect("f")).collect();
            let want: Vec<f64> = keep.iter().map(|i| s["values"][c][*i].as_f64().expect("f")).collect();
            assert_eq!(got, want, "{who} {name} channel {c}: every value exact");
        }
        let want: Vec<u64> = ref_times.iter().map(|t| nearest(&want_t, *t)).collect();
        let got_align: Vec<u64> =
            align["streams"][&name].as_array().expect("a").iter().map(|v| v.as_u64().expect("u")).collect();
        assert_eq!(got_align, want, "{who} {name}: the nearest sample by header.stamp at each frame");
        if sel.is_none() {
            assert_eq!(
                ints(&exp["nearest"][src]).iter().map(|i| *i as u64).collect::<Vec<_>>(),
                want,
                "{who}: ground truth"
            );
            by_log_time_differs |= exp["nearest"][src] != exp["nearest_by_log_time"][src];
        }
    }
    assert!(sel.is_some() || by_log_time_differs, "the fixture's log times would misalign some stream");
    // Values at each frame, through the values endpoint, for one stream.
    let v = app.get(&format!("/api/v1/episodes/{id}/frames/1/values"), auth).await.json();
    assert_eq!(
        v["streams"][named("ft_sensor_wrench")]["sample_index"],
        align["streams"][named("ft_sensor_wrench")][1],
        "{who}"
    );
}

async fn lead(db: common::TestDb) -> (TestApp, Auth, i64) {
    let app = TestApp::new(db).await;
    let lee = app.user("lee", Role::Lead).await;
    let auth = app.login("lee").await;
    let p =
        app.state.store.create_project("Bags", cairn::domain::TaskType::PickPlace, Some(lee.id), 0).await.expect("p");
    (app, auth, p.id)
}

#[tokio::test]
async fn ros2_bags_round_trip_through_the_api() {
    let exp = expected();
    // A rosbag2 folder is one input: its .mcap.
    let dir = fixtures().join("ros2_bag");
    assert_eq!(collect_files(&dir).expect("collect"), [dir.join("ros2_bag.mcap")]);
    for db in common::backends().await {
        let backend = db.backend;
        let (app, auth, p) = lead(db).await;
        for bag in ["ros2_bag/ros2_bag.mcap", "ros2_zstd/ros2_zstd.mcap"] {
            let who = format!("{backend} {bag}");
            let out = app
                .state
                .ingestor
                .ingest(request(p, fixtures().join(bag), ReadOptions::default()), |_| {})
                .await
                .expect("store");
            let Outcome::Ingested { episode_id, .. } = out else { panic!("{who}: {out:?}") };
            check(&app, &auth, episode_id, &exp, None, &[], &who).await;
            let ep = app.get(&format!("/api/v1/episodes/{episode_id}"), &auth).await.json();
            let attrs = &ep["attrs"];
            assert!(attrs["log_time_topics"].as_str().is_some_and(|s| s.starts_with("/cmd/target ")), "{who}: {attrs}");
            let skipped = attrs["skipped_topics"].as_str().expect("skipped");
            assert!(skipped.contains("/status (std_msgs/String): has no numeric field"), "{who}: {skipped}");
            let range = exp["cameras"]["depth"]["depth_range"].as_array().expect("range");
            assert!(
                attrs["depth_range_depth"]
                    .as_str()
                    .is_some_and(|s| s.starts_with(&format!("{}..{} ", range[0], range[1]))),
                "{who}: {attrs}"
            );
            let again = app
                .state
                .ingestor
                .ingest(request(p, fixtures().join(bag), ReadOptions::default()), |_| {})
                .await
                .expect("store");
            assert!(
                matches!(again, Outcome::AlreadyPresent { episode_id: e, .. } if e == episode_id),
                "{who}: {again:?}"
            );
        }
    }
}

#[tokio::test]
async fn a_bag_split_by_time_ranges_is_one_episode_per_range() {
    let exp = expected();
    let map = TopicMap::load(&fixtures().join("ros2_bag.topics.toml")).expect("mapping");
    let rename = [("side", "left"), ("gripper_state", "gripper")];
    for db in common::backends().await {
        let backend = db.backend;
        let (app, auth, p) = lead(db).await;
        let options = ReadOptions { topics: Some(map.clone()), ..ReadOptions::default() };
        let out = app
            .state
            .ingestor
            .ingest_file(request(p, fixtures().join("ros2_bag/ros2_bag.mcap"), options), |_| {})
            .await
            .expect("store");
        assert_eq!(out.len(), 2, "{backend}: {out:?}");
        for (o, part) in out.iter().zip(["first", "second"]) {
            let Outcome::Ingested { episode_id, source, .. } = o else { panic!("{backend}: {o:?}") };
            assert_eq!(source, &format!("ros2_bag.mcap#{part}"));
            check(&app, &auth, *episode_id, &exp, Some(&exp["parts"][part]), &rename, &format!("{backend} {part}"))
                .await;
            let ep = app.get(&format!("/api/v1/episodes/{episode_id}"), &auth).await.json();
            let gripper =
                ep["streams"].as_array().expect("s").iter().find(|s| s["name"] == "gripper").expect("gripper");
            assert_eq!(gripper["kind"], "gripper", "{backend}: the mapping's kind");
            assert!(
                ep["attrs"]["skipped_topics"]
                    .as_str()
                    .is_some_and(|s| s.contains("/status (std_msgs/String): skipped by the topic mapping"))
            );
            assert_eq!(ep["attrs"]["part"], part);
        }
    }
}

/// Bad bags: each refusal names the file, the topic (or says file-level) and the position;
/// nothing is stored. Made here from the good fixtures, as well as the committed corpus.
#[tokio::test]
async fn bad_bags_fail_naming_the_file_topic_and_position_with_nothing_stored() {
    let tmp = tempfile::tempdir().expect("tmp");
    let good = std::fs::read(fixtures().join("ros2_bag/ros2_bag.mcap")).expect("bag");
    let zstd = std::fs::read(fixtures().join("ros2_zstd/ros2_zstd.mcap")).expect("bag");
    std::fs::write(tmp.path().join("cut.mcap"), &good[..good.len() / 2]).expect("write");
    let mut corrupt = zstd.clone();
    let at = corrupt.windows(4).position(|w| w == b"zstd").expect("a zstd chunk") + 40;
    for b in &mut corrupt[at..at + 64] {
        *b ^= 0x5a;
    }
    std::fs::write(tmp.path().join("corrupt.mcap"), &corrupt).expect("write");
    std::fs::write(tmp.path().join("magic_only.mcap"), b"\x89MCAP0\r\n").expect("write");
    let cases: Vec<(PathBuf, &[&str])> = vec![
        (
            tmp.path().join("cut.mcap"),
            &["cut.mcap: file-level: the MCAP data is corrupt or truncated after topic /", "log time"],
        ),
        (tmp.path().join("corrupt.mcap"), &["corrupt.mcap: file-level: the MCAP data is corrupt or truncated"]),
        (
            tmp.path().join("magic_only.mcap"),
            &["magic_only.mcap: file-level: the MCAP data is corrupt or truncated before its first message"],
        ),
        (
            fixtures().join("bad/ros2_bad_cdr.mcap"),
            &[
                "ros2_bad_cdr.mcap: topic /joint_states, message 6 (log time 1700000000.",
                "the sensor_msgs/JointState message does not decode: field name: claims 1073741824 elements",
            ],
        ),
    ];
    for db in common::backends().await {
        let backend = db.backend;
        let (app, _auth, p) = lead(db).await;
        for (path, needles) in &cases {
            let out = app
                .state
                .ingestor
                .ingest(request(p, path.clone(), ReadOptions::default()), |_| {})
                .await
                .expect("store");
            let Outcome::Failed { error, .. } = out else { panic!("{backend} {}: accepted: {out:?}", path.display()) };
            for n in *needles {
                assert!(error.contains(n), "{backend}: {error:?} should say {n:?}");
            }
        }
        assert_eq!(app.state.store.list_episodes(p, None, 100, 0).await.expect("list").total, 0, "{backend}");
        let media = app.db.dir.path().join("media");
        let left: Vec<_> = std::fs::read_dir(&media).expect("media").flatten().map(|e| e.file_name()).collect();
        assert_eq!(left, [std::ffi::OsString::from(".staging")], "{backend}: no media left behind");
        assert_eq!(std::fs::read_dir(media.join(".staging")).expect("staging").count(), 0);
    }
}

/// A bare .mcap uploads like an HDF5 file; a file of neither kind names both formats.
#[tokio::test]
async fn a_bare_mcap_uploads() {
    let (app, auth, p) = common::flows::lead_app(common::sqlite(), |_| {}).await;
    let file = std::fs::read(fixtures().join("ros2_zstd/ros2_zstd.mcap")).expect("bag");
    let (body, ct) = common::multipart(&[("batch", "bags")], "run1.mcap", &file);
    let r = app.raw(axum::http::Method::POST, &format!("/api/v1/projects/{p}/episodes"), &auth, Some(body), &ct).await;
    assert_eq!(r.status, 201, "{}", r.text());
    let id = r.json()["episode_id"].as_i64().expect("id");
    let ep = app.get(&format!("/api/v1/episodes/{id}"), &auth).await.json();
    assert_eq!(
        (ep["format"].as_str(), ep["source_name"].as_str(), ep["frame_count"].as_u64()),
        (Some("ros2_mcap"), Some("run1.mcap"), Some(20))
    );
    let (body, ct) = common::multipart(&[], "notes.mcap", b"not a bag at all");
    let r = app.raw(axum::http::Method::POST, &format!("/api/v1/projects/{p}/episodes"), &auth, Some(body), &ct).await;
    assert_eq!(r.status, 422);
    assert!(r.text().contains("ROS 2 bag (MCAP)"), "{}", r.text());
}

/// `split_topic`: each message of the topic (here `/status`, timed by log time: it has no
/// header) starts an episode that runs to the next; what comes before the first is not read.
#[tokio::test]
async fn a_bag_split_at_a_topics_messages() {
    let exp = expected();
    let marks = ints(&exp["split_marks_ns"]);
    let top = ints(&exp["cameras"]["top"]["timestamps_ns"]);
    let joints = ints(&exp["streams"]["joint_states_position"]["timestamps_ns"]);
    let map = TopicMap { split_topic: Some("/status".into()), ..TopicMap::default() };
    for db in common::backends().await {
        let backend = db.backend;
        let (app, auth, p) = lead(db).await;
        let options = ReadOptions { topics: Some(map.clone()), ..ReadOptions::default() };
        let out = app
            .state
            .ingestor
            .ingest_file(request(p, fixtures().join("ros2_zstd/ros2_zstd.mcap"), options), |_| {})
            .await
            .expect("store");
        assert_eq!(out.len(), marks.len(), "{backend}: {out:?}");
        for (i, o) in out.iter().enumerate() {
            let Outcome::Ingested { episode_id, source, .. } = o else { panic!("{backend}: {o:?}") };
            assert_eq!(source, &format!("ros2_zstd.mcap#episode_{i}"));
            let (lo, hi) = (marks[i], marks.get(i + 1).copied().unwrap_or(i64::MAX));
            let inside = |ts: &[i64]| ts.iter().filter(|t| (lo..hi).contains(*t)).count() as u64;
            let ep = app.get(&format!("/api/v1/episodes/{episode_id}"), &auth).await.json();
            let count = |list: &str, name: &str, field: &str| {
                ep[list].as_array().expect("l").iter().find(|c| c["name"] == name).and_then(|c| c[field].as_u64())
            };
            assert_eq!(count("cameras", "top", "frame_count"), Some(inside(&top)), "{backend} part {i}");
            assert_eq!(
                count("streams", "joint_states_position", "sample_count"),
                Some(inside(&joints)),
                "{backend} part {i}"
            );
            assert!(ep["start_ns"].as_i64().expect("start") >= lo, "{backend} part {i}: nothing before its mark");
        }
    }
}

/// A server-folder import takes a rosbag2 folder's `.mcap` like an `.hdf5`, and a bag split into
/// several files as one episode.
#[tokio::test]
async fn an_import_of_a_folder_reads_its_bag() {
    let root = tempfile::tempdir().expect("tmp");
    let bag = root.path().join("day/run1");
    std::fs::create_dir_all(&bag).expect("mkdir");
    for f in ["metadata.yaml", "ros2_zstd.mcap"] {
        std::fs::copy(fixtures().join("ros2_zstd").join(f), bag.join(f)).expect("copy");
    }
    let split = root.path().join("day/run2");
    std::fs::create_dir_all(&split).expect("mkdir");
    for e in std::fs::read_dir(fixtures().join("ros2_split")).expect("dir").flatten() {
        std::fs::copy(e.path(), split.join(e.file_name())).expect("copy");
    }
    let roots = vec![root.path().to_path_buf()];
    let (app, auth, p) = common::flows::lead_app(common::sqlite(), |c| c.import_roots = roots).await;
    let url = format!("/api/v1/projects/{p}/import");
    let r = app.post(&url, &auth, serde_json::json!({"path": root.path().join("day").display().to_string()})).await;
    assert_eq!(r.status, 200, "{}", r.text());
    let report = r.json();
    assert_eq!((report["ingested"].as_u64(), report["failed"].as_u64()), (Some(2), Some(0)), "{report}");
    let mut sources = Vec::new();
    for r in report["results"].as_array().expect("results") {
        let id = r["episode_id"].as_i64().expect("id");
        let ep = app.get(&format!("/api/v1/episodes/{id}"), &auth).await.json();
        assert_eq!((ep["format"].as_str(), ep["frame_count"].as_u64()), (Some("ros2_mcap"), Some(20)), "{ep}");
        sources.push(ep["source_name"].as_str().expect("name").to_owned());
    }
    sources.sort();
    assert_eq!(sources, ["run1/ros2_zstd.mcap", "run2"]);
}

/// A rosbag2 folder whose recording is split into three `.mcap` files (zstd, uncompressed,
/// zstd; channels added in another order in each) is one episode: every frame and sample
/// equals the one-file bag's ground truth, across both file boundaries; the mapping's time
/// ranges cut across the boundaries too. Its identity covers the listed files (not the rest of
/// the folder).
#[tokio::test]
async fn a_bag_split_into_several_files_is_one_episode() {
    let exp = expected();
    let dir = fixtures().join("ros2_split");
    assert_eq!(collect_files(&dir).expect("collect"), std::slice::from_ref(&dir), "the folder is one input");
    let tmp = tempfile::tempdir().expect("tmp");
    let copy = tmp.path().join("ros2_split");
    std::fs::create_dir(&copy).expect("mkdir");
    for e in std::fs::read_dir(&dir).expect("dir").flatten() {
        std::fs::copy(e.path(), copy.join(e.file_name())).expect("copy");
    }
    std::fs::write(copy.join("README.txt"), "notes beside the bag").expect("write");
    let map = TopicMap::load(&fixtures().join("ros2_bag.topics.toml")).expect("mapping");
    let rename = [("side", "left"), ("gripper_state", "gripper")];
    for db in common::backends().await {
        let backend = db.backend;
        let (app, auth, p) = lead(db).await;
        let out =
            app.state.ingestor.ingest(request(p, dir.clone(), ReadOptions::default()), |_| {}).await.expect("store");
        let Outcome::Ingested { episode_id, .. } = out else { panic!("{backend}: {out:?}") };
        check(&app, &auth, episode_id, &exp, None, &[], &format!("{backend} split")).await;
        let again = app.state.ingestor.ingest(request(p, copy.clone(), ReadOptions::default()), |_| {}).await;
        assert!(
            matches!(again, Ok(Outcome::AlreadyPresent { episode_id: e, .. }) if e == episode_id),
            "{backend}: the same listed files are the same bag: {again:?}"
        );
        // In another project (this one has the whole bag), split by the mapping's time ranges.
        let lee = app.get("/api/v1/me", &auth).await.json()["user"]["id"].as_i64().expect("id");
        let q =
            app.state.store.create_project("Parts", cairn::domain::TaskType::PickPlace, Some(lee), 0).await.expect("p");
        let options = ReadOptions { topics: Some(map.clone()), ..ReadOptions::default() };
        let out = app.state.ingestor.ingest_file(request(q.id, dir.clone(), options), |_| {}).await.expect("store");
        assert_eq!(out.len(), 2, "{backend}: {out:?}");
        for (o, part) in out.iter().zip(["first", "second"]) {
            let Outcome::Ingested { episode_id, source, .. } = o else { panic!("{backend}: {o:?}") };
            assert_eq!(source, &format!("ros2_split#{part}"));
            check(
                &app,
                &auth,
                *episode_id,
                &exp,
                Some(&exp["parts"][part]),
                &rename,
                &format!("{backend} split {part}"),
            )
            .await;
        }
    }
}

/// A split bag with a file missing, damaged or cut is refused naming the file (and the
/// position), with nothing stored; so is one whose metadata.yaml lists a path outside it.
#[tokio::test]
async fn a_damaged_split_bag_names_the_file() {
    let tmp = tempfile::tempdir().expect("tmp");
    let make = |name: &str, edit: &dyn Fn(&std::path::Path)| {
        let copy = tmp.path().join(name);
        std::fs::create_dir(&copy).expect("mkdir");
        for e in std::fs::read_dir(fixtures().join("ros2_split")).expect("dir").flatten() {
            std::fs::copy(e.path(), copy.join(e.file_name())).expect("copy");
        }
        edit(&copy);
        copy
    };
    let cases: Vec<(PathBuf, Vec<&str>)> = vec![
        (
            make("missing", &|d| std::fs::remove_file(d.join("ros2_split_1.mcap")).expect("rm")),
            vec!["missing: file-level: cannot read: metadata.yaml lists \"ros2_split_1.mcap\", which is missing"],
        ),
        (
            make("corrupt", &|d| {
                let p = d.join("ros2_split_2.mcap");
                let mut b = std::fs::read(&p).expect("read");
                let at = b.windows(4).position(|w| w == b"zstd").expect("a zstd chunk") + 40;
                for x in &mut b[at..at + 64] {
                    *x ^= 0x5a;
                }
                std::fs::write(&p, b).expect("write");
            }),
            vec!["corrupt: file-level: the MCAP data of bag file ros2_split_2.mcap is corrupt or truncated"],
        ),
        (
            make("cut", &|d| {
                let p = d.join("ros2_split_1.mcap");
                let b = std::fs::read(&p).expect("read");
                std::fs::write(&p, &b[..b.len() / 2]).expect("write");
            }),
            vec!["cut: file-level: the MCAP data of bag file ros2_split_1.mcap is corrupt or truncated after topic /"],
        ),
        (
            make("escape", &|d| {
                let p = d.join("metadata.yaml");
                let text =
                    std::fs::read_to_string(&p).expect("read").replace("- ros2_split_2.mcap", "- ../ros2_split_2.mcap");
                std::fs::write(&p, text).expect("write");
            }),
            vec!["relative_file_paths lists \"../ros2_split_2.mcap\", which is not a file name inside the bag folder"],
        ),
    ];
    for db in common::backends().await {
        let backend = db.backend;
        let (app, _auth, p) = lead(db).await;
        for (path, needles) in &cases {
            let out = app
                .state
                .ingestor
                .ingest(request(p, path.clone(), ReadOptions::default()), |_| {})
                .await
                .expect("store");
            let Outcome::Failed { error, .. } = out else { panic!("{backend} {}: accepted: {out:?}", path.display()) };
            for n in needles {
                assert!(error.contains(n), "{backend}: {error:?} should say {n:?}");
            }
        }
        assert_eq!(app.state.store.list_episodes(p, None, 100, 0).await.expect("list").total, 0, "{backend}");
    }
}

/// A multipart body of text fields, then a `topics` file part (when given), then the file.
fn upload_body(fields: &[(&str, &str)], topics: Option<(&str, &str)>, name: &str, file: &[u8]) -> (Vec<u8>, String) {
    let (mut body, ct) = common::multipart(fields, name, file);
    if let Some((file_name, text)) = topics {
        let boundary = ct.split("boundary=").nth(1).expect("boundary");
        let part = format!(
            "--{boundary}\r\nContent-Disposition: form-data; name=\"topics\"; filename=\"{file_name}\"\r\nContent-Type: application/octet-stream\r\n\r\n{text}\r\n"
        );
        body.splice(0..0, part.into_bytes());
    }
    (body, ct)
}

/// The topic mapping over HTTP: an upload's `topics` field (TOML text, or a `*.json` file
/// part) and an import's `topics` text split and rename as `cairn ingest --topics` does, and a
/// bad mapping is refused naming the field with the command line's message, nothing stored.
#[tokio::test]
async fn the_topic_mapping_over_http() {
    let exp = expected();
    let toml_text = std::fs::read_to_string(fixtures().join("ros2_bag.topics.toml")).expect("mapping");
    let bag = std::fs::read(fixtures().join("ros2_zstd/ros2_zstd.mcap")).expect("bag");
    let rename = [("side", "left"), ("gripper_state", "gripper")];
    let root = tempfile::tempdir().expect("tmp");
    let split = root.path().join("run2");
    std::fs::create_dir_all(&split).expect("mkdir");
    for e in std::fs::read_dir(fixtures().join("ros2_split")).expect("dir").flatten() {
        std::fs::copy(e.path(), split.join(e.file_name())).expect("copy");
    }
    let cli = TopicMap::parse("[topics.\"/a\"]\nkind = \"video\"\n", None).expect_err("the command line's message");
    for db in common::backends().await {
        let backend = db.backend;
        let roots = vec![root.path().to_path_buf()];
        let (app, auth, p) = common::flows::lead_app(db, |c| c.import_roots = roots).await;
        let url = format!("/api/v1/projects/{p}/episodes");
        let post = |body: Vec<u8>, ct: String| {
            let (app, auth, url) = (&app, &auth, url.clone());
            async move { app.raw(axum::http::Method::POST, &url, auth, Some(body), &ct).await }
        };
        // A bad mapping: 422 naming the field, the message the command line gives.
        let (body, ct) = common::multipart(&[("topics", "[topics.\"/a\"]\nkind = \"video\"\n")], "run.mcap", &bag);
        let r = post(body, ct).await;
        assert_eq!(r.status, 422, "{backend}: {}", r.text());
        let err = &r.json()["error"];
        assert_eq!(err["field"], "topics", "{backend}: {err}");
        assert!(err["message"].as_str().is_some_and(|m| m.contains(&cli)), "{backend}: {err} should say {cli:?}");
        let (body, ct) = upload_body(&[], Some(("map.json", "{\"topicz\": {}}")), "run.mcap", &bag);
        let r = post(body, ct).await;
        assert_eq!(r.status, 422, "{backend}: {}", r.text());
        assert!(r.text().contains("unknown field `topicz`"), "{backend}: {}", r.text());
        assert_eq!(app.state.store.list_episodes(p, None, 100, 0).await.expect("list").total, 0, "{backend}");
        // TOML text: two episodes by time range, renamed.
        let (body, ct) = common::multipart(&[("batch", "bags"), ("topics", &toml_text)], "run.mcap", &bag);
        let r = post(body, ct).await;
        assert_eq!(r.status, 201, "{backend}: {}", r.text());
        let report = r.json();
        assert_eq!(report["ingested"], 2, "{backend}: {report}");
        for (o, part) in report["results"].as_array().expect("results").iter().zip(["first", "second"]) {
            assert_eq!(o["source"], format!("run.mcap#{part}"), "{backend}");
            let id = o["episode_id"].as_i64().expect("id");
            check(&app, &auth, id, &exp, Some(&exp["parts"][part]), &rename, &format!("{backend} http {part}")).await;
        }
        // A JSON file part: split at /status.
        let (body, ct) = upload_body(&[], Some(("map.json", "{\"split_topic\": \"/status\"}")), "run.mcap", &bag);
        let r = post(body, ct).await;
        assert_eq!(r.status, 201, "{backend}: {}", r.text());
        let sources: Vec<String> = r.json()["results"]
            .as_array()
            .expect("results")
            .iter()
            .map(|o| o["source"].as_str().expect("source").to_owned())
            .collect();
        let marks = exp["split_marks_ns"].as_array().expect("marks").len();
        assert_eq!(sources, (0..marks).map(|i| format!("run.mcap#episode_{i}")).collect::<Vec<_>>(), "{backend}");
        // An import takes the mapping's text: the split bag as two episodes.
        let r = app
            .post(
                &format!("/api/v1/projects/{p}/import"),
                &auth,
                serde_json::json!({"path": split.display().to_string(), "topics": toml_text}),
            )
            .await;
        assert_eq!(r.status, 200, "{backend}: {}", r.text());
        let report = r.json();
        assert_eq!((report["ingested"].as_u64(), report["failed"].as_u64()), (Some(2), Some(0)), "{backend}: {report}");
        for (o, part) in report["results"].as_array().expect("results").iter().zip(["first", "second"]) {
            let id = o["episode_id"].as_i64().expect("id");
            check(&app, &auth, id, &exp, Some(&exp["parts"][part]), &rename, &format!("{backend} import {part}")).await;
        }
        let r = app
            .post(
                &format!("/api/v1/projects/{p}/import"),
                &auth,
                serde_json::json!({"path": split.display().to_string(), "topics": "split_topic = 3"}),
            )
            .await;
        assert_eq!((r.status.as_u16(), r.json()["error"]["field"].as_str()), (422, Some("topics")), "{backend}");
    }
}
