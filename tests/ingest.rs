//! Ingest round trips: every h5py-written fixture goes in through the real pipeline (parser
//! child and all) and comes back out through the HTTP API equal to the source, checked
//! against `tests/fixtures/*.expected.json`, which `tests/fixtures/make_fixtures.py` computed
//! independently with numpy. The bad-file corpus fails cleanly with nothing stored. Runs on
//! every backend.

mod common;

use cairn::domain::Role;
use cairn::ingest::pipeline::{Outcome, Request};
use cairn::ingest::source::ReadOptions;
use common::{Auth, TestApp};
use serde_json::Value;
use sha2::{Digest, Sha256};
use std::path::{Path, PathBuf};

fn fixtures() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../tests/fixtures")
}

fn expected(name: &str) -> Value {
    let text = std::fs::read_to_string(fixtures().join(format!("{name}.expected.json"))).expect("expected json");
    serde_json::from_str(&text).expect("json")
}

async fn ingest(app: &TestApp, project: i64, batch: &str, path: PathBuf) -> Outcome {
    let req = Request {
        project_id: project,
        batch: batch.into(),
        source_name: path.file_name().expect("name").to_string_lossy().into_owned(),
        path,
        created_by: None,
        options: ReadOptions::default(),
    };
    app.state.ingestor.ingest(req, |_| {}).await.expect("store ok")
}

/// Reads the burned-in frame code: bit b is the 8×8 block at x = 8b (white = 1).
fn frame_code(rgb: &[u8], width: usize) -> u32 {
    (0..12)
        .map(|b| {
            let mut sum = 0u32;
            for y in 2..6 {
                for x in 8 * b + 2..8 * b + 6 {
                    let p = (y * width + x) * 3;
                    sum += u32::from(rgb[p]) + u32::from(rgb[p + 1]) + u32::from(rgb[p + 2]);
                }
            }
            u32::from(sum / 48 > 128) << b
        })
        .sum()
}

async fn check_round_trip(app: &TestApp, auth: &Auth, id: i64, exp: &Value, backend: &str) {
    let ep = app.get(&format!("/api/v1/episodes/{id}"), auth).await.json();
    assert_eq!(
        ep["format"].as_str().map(|f| f.split('.').next().unwrap_or(f)),
        exp["format"].as_str().map(|f| if f == "native" { "cairn" } else { f })
    );
    assert_eq!(ep["reference_camera"], exp["reference_camera"], "{backend}");
    let start = ep["start_ns"].as_i64().expect("start");
    let align = app.get(&format!("/api/v1/episodes/{id}/alignment"), auth).await.json();
    let cams = exp["cameras"].as_object().expect("cameras");
    assert_eq!(ep["cameras"].as_array().expect("cams").len(), cams.len());
    for (name, c) in cams {
        let got = ep["cameras"]
            .as_array()
            .expect("cams")
            .iter()
            .find(|x| x["name"] == *name)
            .unwrap_or_else(|| panic!("camera {name}"));
        assert_eq!(
            (&got["frame_count"], &got["width"], &got["height"]),
            (&c["frame_count"], &c["width"], &c["height"]),
            "{name}"
        );
        let n = c["frame_count"].as_u64().expect("n") as usize;
        let bgr = got["color_order"] == "bgr";
        for k in 0..n {
            let r = app.get(&format!("/api/v1/episodes/{id}/cameras/{name}/frames/{k}"), auth).await;
            assert_eq!(r.status, 200, "{name} frame {k}");
            assert_eq!(r.header("content-type"), Some("image/jpeg"));
            if let Some(shas) = c["jpeg_sha256"].as_array() {
                assert_eq!(
                    hex::encode(Sha256::digest(&r.body)),
                    shas[k].as_str().expect("sha"),
                    "{name} frame {k}: source JPEG kept byte for byte"
                );
            }
            let d = cairn::ingest::imaging::decode(&r.body).expect("decode");
            let mut rgb = d.rgb;
            if bgr {
                cairn::ingest::imaging::swap_rb(&mut rgb);
            }
            assert_eq!(
                frame_code(&rgb, d.width),
                c["frame_codes"][k].as_u64().expect("code") as u32,
                "{name} frame {k} shows the source's frame"
            );
            let px = (rgb.len() / 3) as f64;
            for ch in 0..3 {
                let mean = rgb.iter().skip(ch).step_by(3).map(|v| f64::from(*v)).sum::<f64>() / px;
                let want = c["mean_rgb"][k][ch].as_f64().expect("mean");
                assert!(
                    (mean - want).abs() < 4.0,
                    "{name} frame {k} channel {ch}: {mean} vs {want} (colours must be the source's)"
                );
            }
        }
        // Frame times, through the alignment of the reference camera.
        if name == exp["reference_camera"].as_str().expect("ref") {
            let times: Vec<i64> =
                align["frame_t_ns"].as_array().expect("t").iter().map(|t| t.as_i64().expect("i") + start).collect();
            let want: Vec<i64> =
                c["timestamps_ns"].as_array().expect("ts").iter().map(|t| t.as_i64().expect("i")).collect();
            assert_eq!(times, want, "{backend}: reference frame times");
        }
        assert!(app.get(&format!("/api/v1/episodes/{id}/cameras/{name}/frames/{n}"), auth).await.status == 404);
    }
    let streams = exp["streams"].as_object().expect("streams");
    assert_eq!(ep["streams"].as_array().expect("streams").len(), streams.len());
    for (name, s) in streams {
        let got = ep["streams"]
            .as_array()
            .expect("s")
            .iter()
            .find(|x| x["name"] == *name)
            .unwrap_or_else(|| panic!("stream {name}"));
        assert_eq!(
            (&got["kind"], &got["channel_names"], &got["sample_count"]),
            (&s["kind"], &s["channel_names"], &s["sample_count"]),
            "{name}"
        );
        let rate = got["rate_hz"].as_f64().expect("rate");
        assert!((rate - s["rate_hz"].as_f64().expect("rate")).abs() / rate < 0.01, "{name}: rate {rate}");
        assert_eq!(got["timing"]["gap_count"], s["gaps"], "{name} gaps");
        let w = app.get(&format!("/api/v1/episodes/{id}/streams/{name}?max_points=20000"), auth).await.json();
        assert_eq!(w["mode"], "exact");
        let t = w["t_ns"].as_array().expect("t");
        assert_eq!(t.first().and_then(Value::as_i64).map(|v| v + start), s["timestamps_ns"][0].as_i64());
        assert_eq!(t.last().and_then(Value::as_i64).map(|v| v + start), s["timestamps_ns"][1].as_i64());
        let values = w["values"].as_array().expect("values");
        // Exact at the source's precision: a float32 stream is printed as float32.
        let f32 = got["value_type"] == "f32";
        let same = |a: Option<&Value>, b: Option<&Value>| {
            let (a, b) = (a.and_then(Value::as_f64).expect("a"), b.and_then(Value::as_f64).expect("b"));
            if f32 { a as f32 == b as f32 } else { a == b }
        };
        // The downsampled window agrees with the exact samples, bucket by bucket.
        let mm = app.get(&format!("/api/v1/episodes/{id}/streams/{name}?max_points=8"), auth).await.json();
        // A stream of at most 8 samples is served exactly (short robomimic demos).
        if mm["mode"] == "exact" {
            assert!(s["sample_count"].as_u64() <= Some(8), "{name}: {}", mm["mode"]);
        } else {
            assert_eq!(mm["mode"], "minmax", "{name}");
            let per = mm["bucket_samples"].as_u64().expect("bucket") as usize;
            assert!(mm["t_ns"].as_array().expect("t").len() <= 8);
            for (c, ch) in values.iter().enumerate() {
                let exact: Vec<f64> = ch.as_array().expect("ch").iter().filter_map(Value::as_f64).collect();
                for (b, chunk) in exact.chunks(per).enumerate() {
                    let lo = chunk.iter().copied().fold(f64::INFINITY, f64::min);
                    let hi = chunk.iter().copied().fold(f64::NEG_INFINITY, f64::max);
                    assert_eq!(mm["min"][c][b].as_f64(), Some(lo), "{name} channel {c} bucket {b} min");
                    assert_eq!(mm["max"][c][b].as_f64(), Some(hi), "{name} channel {c} bucket {b} max");
                    assert_eq!(mm["t_ns"][b], w["t_ns"][b * per], "{name} bucket {b} time");
                }
            }
        }
        for (c, ch) in values.iter().enumerate() {
            let ch = ch.as_array().expect("ch");
            assert!(
                same(ch.first(), s["values_first"].get(c)),
                "{name} channel {c} first value exact: {:?} vs {:?}",
                ch.first(),
                s["values_first"].get(c)
            );
            assert!(same(ch.last(), s["values_last"].get(c)), "{name} channel {c} last value exact");
        }
    }
    // Values at each reference frame are each stream's nearest sample.
    let nearest = exp["nearest"].as_object().expect("nearest");
    let frames = ep["frame_count"].as_u64().expect("frames");
    for k in 0..frames {
        let v = app.get(&format!("/api/v1/episodes/{id}/frames/{k}/values"), auth).await;
        assert_eq!(v.status, 200, "{}", v.text());
        let v = v.json();
        for (name, idx) in nearest {
            let want = idx[k as usize].as_u64().expect("idx");
            assert_eq!(v["streams"][name]["sample_index"].as_u64(), Some(want), "{backend} {name} at frame {k}");
            assert_eq!(align["streams"][name][k as usize].as_u64(), Some(want));
        }
    }
    assert_eq!(app.get(&format!("/api/v1/episodes/{id}/frames/{frames}/values"), auth).await.status, 404);
}

#[tokio::test]
async fn fixtures_round_trip_through_the_api() {
    for db in common::backends().await {
        let backend = db.backend;
        let app = TestApp::new(db).await;
        app.user("lee", Role::Lead).await;
        let auth = app.login("lee").await;
        let project = app
            .post("/api/v1/projects", &auth, serde_json::json!({"name": "P", "task_type": "pick-place"}))
            .await
            .json()["id"]
            .as_i64()
            .expect("id");
        for name in ["aloha_raw", "aloha_jpeg", "native", "flat", "flat_ns"] {
            let out = ingest(&app, project, "b1", fixtures().join(format!("{name}.hdf5"))).await;
            let Outcome::Ingested { episode_id, .. } = out else { panic!("{backend} {name}: {out:?}") };
            check_round_trip(&app, &auth, episode_id, &expected(name), backend).await;
            // The same content again is recognised.
            let again = ingest(&app, project, "b2", fixtures().join(format!("{name}.hdf5"))).await;
            assert!(matches!(again, Outcome::AlreadyPresent { episode_id: e, .. } if e == episode_id), "{again:?}");
        }
        let page =
            app.get(&format!("/api/v1/projects/{project}/episodes?batch=b1&per_page=2&page=2"), &auth).await.json();
        assert_eq!((page["total"].as_i64(), page["episodes"].as_array().map(Vec::len)), (Some(5), Some(2)));
        let batches = app.get(&format!("/api/v1/projects/{project}/batches"), &auth).await.json();
        assert_eq!(batches[0]["name"], "b1");
        assert_eq!(batches[0]["episode_count"], 5);
    }
}

#[tokio::test]
async fn the_bad_file_corpus_fails_cleanly_with_nothing_stored() {
    for db in common::backends().await {
        let app = TestApp::new(db).await;
        let p = app.state.store.create_project("P", cairn::domain::TaskType::Cloth, None, 0).await.expect("p");
        let corpus: Value =
            serde_json::from_str(&std::fs::read_to_string(fixtures().join("bad/expected.json")).expect("read"))
                .expect("json");
        for (file, needle) in corpus.as_object().expect("map") {
            let out = ingest(&app, p.id, "bad", fixtures().join("bad").join(file)).await;
            let Outcome::Failed { error, .. } = out else { panic!("{file} was accepted: {out:?}") };
            let needle = needle.as_str().expect("s").to_lowercase();
            assert!(error.to_lowercase().contains(&needle), "{file}: {error:?} should mention {needle:?}");
            assert!(error.starts_with(file.as_str()), "the message names the file: {error}");
        }
        assert_eq!(app.state.store.list_episodes(p.id, None, 100, 0).await.expect("list").total, 0);
        assert!(app.state.store.batches(p.id).await.expect("batches").is_empty());
        let media = app.db.dir.path().join("media");
        let left: Vec<_> = std::fs::read_dir(&media).expect("media").flatten().map(|e| e.file_name()).collect();
        assert_eq!(left, [std::ffi::OsString::from(".staging")], "no media folder left behind");
        assert_eq!(std::fs::read_dir(media.join(".staging")).expect("staging").count(), 0, "no staging leftovers");
        // The server still serves.
        assert_eq!(app.get("/readyz", &Auth::None).await.status, 200);
    }
}

/// robomimic: one file, one episode per demo (in robomimic's numeric order), each equal to the
/// source; a second ingest finds every demo present; a file without `control_freq` is read at
/// the documented default and says so.
#[tokio::test]
async fn robomimic_demos_round_trip_one_episode_each() {
    for db in common::backends().await {
        let backend = db.backend;
        let app = TestApp::new(db).await;
        app.user("lee", Role::Lead).await;
        let auth = app.login("lee").await;
        let lee = app.state.store.user_by_name("lee").await.expect("lee");
        let p =
            app.state.store.create_project("R", cairn::domain::TaskType::PickPlace, Some(lee.id), 0).await.expect("p");
        for (file, freq_source) in [("robomimic", "env_args"), ("robomimic_nofreq", "default (env_args has no")] {
            let exp = expected(file);
            let req = |batch: &str| Request {
                project_id: p.id,
                batch: batch.into(),
                source_name: format!("{file}.hdf5"),
                path: fixtures().join(format!("{file}.hdf5")),
                created_by: None,
                options: ReadOptions::default(),
            };
            let out = app.state.ingestor.ingest_file(req("b1"), |_| {}).await.expect("store");
            let order: Vec<&str> = exp["order"].as_array().expect("order").iter().filter_map(Value::as_str).collect();
            let names: Vec<String> = order.iter().map(|d| format!("{file}.hdf5#{d}")).collect();
            let got: Vec<&str> = out
                .iter()
                .map(|o| match o {
                    Outcome::Ingested { source, .. } => source.as_str(),
                    other => panic!("{backend}: {other:?}"),
                })
                .collect();
            assert_eq!(got, names, "{backend}: one episode per demo, in robomimic's order");
            for (o, demo) in out.iter().zip(&order) {
                let Outcome::Ingested { episode_id, .. } = o else { unreachable!() };
                check_round_trip(&app, &auth, *episode_id, &exp["demos"][*demo], backend).await;
                let ep = app.get(&format!("/api/v1/episodes/{episode_id}"), &auth).await.json();
                assert_eq!(ep["source_name"], format!("{file}.hdf5#{demo}"), "{backend}");
                assert_eq!(ep["attrs"]["demo"], *demo, "{backend}: {}", ep["attrs"]);
                let source = ep["attrs"]["control_freq_source"].as_str().expect("rate source");
                assert!(source.starts_with(freq_source), "{backend}: {source}");
                assert_eq!(ep["task"], "Lift");
            }
            // Again, into another batch: every demo is found present, nothing parsed twice.
            let again = app.state.ingestor.ingest_file(req("b2"), |_| {}).await.expect("store");
            assert_eq!(again.len(), order.len(), "{backend}: {again:?}");
            for (a, o) in again.iter().zip(&out) {
                let (Outcome::AlreadyPresent { episode_id: e, .. }, Outcome::Ingested { episode_id, .. }) = (a, o)
                else {
                    panic!("{backend}: {a:?}")
                };
                assert_eq!(e, episode_id);
            }
        }
        // demo_0 is in robomimic's mask/train.
        let first = app.state.store.list_episodes(p.id, Some("b1"), 1, 0).await.expect("list").episodes[0].id;
        let ep = app.get(&format!("/api/v1/episodes/{first}"), &auth).await.json();
        assert_eq!(ep["attrs"]["filter_keys"], "train", "{backend}: {}", ep["attrs"]);
    }
}
