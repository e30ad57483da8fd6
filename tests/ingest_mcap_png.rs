//! ROS 2 CompressedImage topics coded as PNG (`rgb8; png compressed bgr8`, `mono8; png …`) and
//! as image_transport's compressedDepth (`16UC1` and `32FC1; compressedDepth png`), checked
//! against `tests/fixtures/ros2_png.expected.json`, which `tests/fixtures/make_mcap_png.py`
//! computed from the source arrays it wrote: the decoder gives exactly the source pixels
//! (colour in RGB order, depth to the bit, the 32FC1 inverse-depth quantization undone as
//! compressed_depth_image_transport does) and the depth colour map exactly the generator's;
//! through the real pipeline, every frame at its header.stamp shows the source frame (the red
//! square red), and each depth camera names its range. Runs on every backend.

mod common;

use cairn::domain::Role;
use cairn::ingest::pipeline::{Outcome, Request};
use cairn::ingest::ros_compressed::{Frame, PixelData, read};
use cairn::ingest::source::ReadOptions;
use common::fixtures;
use serde_json::Value;
use sha2::{Digest, Sha256};

fn expected() -> Value {
    let text = std::fs::read_to_string(fixtures().join("ros2_png.expected.json")).expect("expected json");
    serde_json::from_str(&text).expect("json")
}

fn camera(topic: &str) -> &'static str {
    match topic {
        "/camera/front/image_raw/compressed" => "front",
        "/camera/gray/image_raw/compressed" => "gray",
        "/camera/depth/image_raw/compressedDepth" => "depth",
        "/camera/range/image_raw/compressedDepth" => "range",
        other => panic!("unexpected topic {other}"),
    }
}

fn sha(bytes: &[u8]) -> String {
    hex::encode(Sha256::digest(bytes))
}

#[test]
fn png_and_compressed_depth_decode_to_the_source_arrays() {
    let exp = expected();
    let bytes = std::fs::read(fixtures().join("ros2_png/ros2_png.mcap")).expect("bag");
    let mut seen = std::collections::HashMap::<&str, usize>::new();
    for m in mcap::MessageStream::new(&bytes).expect("mcap") {
        let m = m.expect("message");
        let name = camera(&m.channel.topic);
        let c = &exp["cameras"][name];
        let k = *seen.entry(name).and_modify(|k| *k += 1).or_insert(0);
        let schema = m.channel.schema.as_ref().expect("schema");
        let reg = cairn::ingest::ros_msg::parse(&schema.name, std::str::from_utf8(&schema.data).expect("utf-8"))
            .expect("schema parses");
        let v = cairn::ingest::cdr::decode(&reg, &m.data).expect("cdr");
        let Frame::Pixels(p) = read(&v).expect("a frame").expect("read") else { panic!("{name}: not decoded") };
        assert_eq!(
            (p.width as u64, p.height as u64),
            (c["width"].as_u64().expect("w"), c["height"].as_u64().expect("h"))
        );
        let decoded = match &p.data {
            PixelData::Rgb(rgb) if name == "gray" => sha(&rgb.iter().step_by(3).copied().collect::<Vec<u8>>()),
            PixelData::Rgb(rgb) => sha(rgb),
            PixelData::Depth16(d) => sha(&d.iter().flat_map(|v| v.to_le_bytes()).collect::<Vec<u8>>()),
            PixelData::DepthF32(d) => sha(&d.iter().flat_map(|v| v.to_le_bytes()).collect::<Vec<u8>>()),
        };
        assert_eq!(decoded, c["decoded_sha256"][k].as_str().expect("sha"), "{name} frame {k}: the source array");
        let range = c["depth_range"]
            .as_array()
            .map_or((0.0, 1.0), |r| (r[0].as_f64().expect("lo"), r[1].as_f64().expect("hi")));
        assert_eq!(sha(&p.to_rgb(range)), c["rgb_sha256"][k].as_str().expect("sha"), "{name} frame {k}: as shown");
    }
    assert_eq!(seen.values().map(|k| k + 1).sum::<usize>(), 40);
}

#[tokio::test]
async fn png_cameras_round_trip_through_the_pipeline() {
    let exp = expected();
    let path = fixtures().join("ros2_png/ros2_png.mcap");
    for db in common::backends().await {
        let backend = db.backend;
        let app = common::TestApp::new(db).await;
        let lee = app.user("lee", Role::Lead).await;
        let auth = app.login("lee").await;
        let p = app
            .state
            .store
            .create_project("Png", cairn::domain::TaskType::PickPlace, Some(lee.id), 0)
            .await
            .expect("p");
        let req = Request {
            project_id: p.id,
            batch: "png".into(),
            source_name: "ros2_png.mcap".into(),
            path: path.clone(),
            created_by: None,
            options: ReadOptions::default(),
        };
        let out = app.state.ingestor.ingest(req, |_| {}).await.expect("store");
        let Outcome::Ingested { episode_id: id, .. } = out else { panic!("{backend}: {out:?}") };
        let ep = app.get(&format!("/api/v1/episodes/{id}"), &auth).await.json();
        assert!(ep["attrs"]["skipped_topics"].is_null(), "{backend}: nothing skipped: {}", ep["attrs"]);
        let start = ep["start_ns"].as_i64().expect("start");
        assert_eq!(ep["reference_camera"], "depth", "{backend}");
        let align = app.get(&format!("/api/v1/episodes/{id}/alignment"), &auth).await.json();
        let ref_times: Vec<i64> =
            align["frame_t_ns"].as_array().expect("t").iter().map(|v| v.as_i64().expect("t") + start).collect();
        for (name, c) in exp["cameras"].as_object().expect("cameras") {
            let got = ep["cameras"].as_array().expect("c").iter().find(|x| x["name"] == name.as_str());
            let got = got.unwrap_or_else(|| panic!("{backend}: camera {name} in {}", ep["cameras"]));
            assert_eq!(
                (&got["frame_count"], &got["width"], &got["height"]),
                (&c["frame_count"], &c["width"], &c["height"])
            );
            if let Some(r) = c["depth_range"].as_array() {
                let attr = ep["attrs"][format!("depth_range_{name}")].as_str().unwrap_or_default();
                let want = format!("{}..{} ", r[0].as_f64().expect("lo"), r[1].as_f64().expect("hi"));
                assert!(attr.starts_with(&want), "{backend} {name}: {attr:?} should start {want:?}");
            }
            // Every camera has 10 frames: the reference is the alphabetically first, depth.
            let want: Vec<i64> =
                c["timestamps_ns"].as_array().expect("t").iter().map(|v| v.as_i64().expect("t")).collect();
            if name == "depth" {
                assert_eq!(ref_times, want, "{backend}: the reference frames at header.stamp");
            }
            let nearest: Vec<u64> = ref_times
                .iter()
                .map(|t| {
                    let i = want.partition_point(|x| x < t);
                    let k = if i == 0 {
                        0
                    } else if i == want.len() || t - want[i - 1] <= want[i] - t {
                        i - 1
                    } else {
                        i
                    };
                    k as u64
                })
                .collect();
            let got: Vec<u64> =
                align["cameras"][name.as_str()].as_array().expect("a").iter().map(|v| v.as_u64().expect("u")).collect();
            assert_eq!(got, nearest, "{backend} {name}: aligned by header.stamp");
            for k in 0..c["frame_count"].as_u64().expect("n") as usize {
                let r = app.get(&format!("/api/v1/episodes/{id}/cameras/{name}/frames/{k}"), &auth).await;
                assert_eq!(r.status, 200, "{backend} {name} frame {k}");
                let d = cairn::ingest::imaging::decode(&r.body).expect("decode");
                let px = (d.rgb.len() / 3) as f64;
                for ch in 0..3 {
                    let mean = d.rgb.iter().skip(ch).step_by(3).map(|v| f64::from(*v)).sum::<f64>() / px;
                    let want = c["mean_rgb"][k][ch].as_f64().expect("mean");
                    assert!((mean - want).abs() < 4.0, "{backend} {name} frame {k} channel {ch}: {mean} vs {want}");
                }
                // The red square's centre: red stays red (no R/B swap), through the JPEG.
                let (y, x) = (16 + (k % 3) * 4 + 8, (5 * k) % (96 - 16) + 8);
                let at = (y * d.width + x) * 3;
                for ch in 0..3 {
                    let want = c["probe"][k][ch].as_i64().expect("probe");
                    let got = i64::from(d.rgb[at + ch]);
                    assert!((got - want).abs() < 40, "{backend} {name} frame {k} probe channel {ch}: {got} vs {want}");
                }
            }
        }
    }
}
