//! Round trip: an exported ALOHA file, ingested with Cairn's own ALOHA reader, gives back the
//! episode's frames (within JPEG tolerance: Cairn stores frames as JPEG) and its streams
//! (exactly) at every reference frame.

use crate::common::{Auth, TestApp};
use crate::support::{self, SOURCES};
use cairn::domain::Role;
use cairn::ingest::pipeline::{Outcome, Request};
use cairn::ingest::source::ReadOptions;
use serde_json::Value;

/// The streams Cairn's ALOHA reader reads, by export dataset.
const READ_BACK: [(&str, &str); 5] = [
    ("/observations/qpos", "qpos"),
    ("/observations/qvel", "qvel"),
    ("/observations/effort", "effort"),
    ("/action", "action"),
    ("/base_action", "base_action"),
];

/// The frame code burned into the fixtures' frames (tests/fixtures/README.md).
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

async fn rgb(app: &TestApp, auth: &Auth, id: i64, cam: &Value, k: u64) -> (Vec<u8>, usize) {
    let name = cam["name"].as_str().expect("name");
    let r = app.get(&format!("/api/v1/episodes/{id}/cameras/{name}/frames/{k}"), auth).await;
    assert_eq!(r.status, 200, "episode {id} {name} frame {k}");
    let mut d = cairn::ingest::imaging::decode(&r.body).expect("decode");
    if cam["color_order"] == "bgr" {
        cairn::ingest::imaging::swap_rb(&mut d.rgb);
    }
    (d.rgb, d.width)
}

async fn values(app: &TestApp, auth: &Auth, id: i64, stream: &str) -> Vec<Vec<f64>> {
    let w = app.get(&format!("/api/v1/episodes/{id}/streams/{stream}?max_points=20000"), auth).await.json();
    assert_eq!(w["mode"], "exact", "{stream}");
    w["values"]
        .as_array()
        .expect("values")
        .iter()
        .map(|c| c.as_array().expect("ch").iter().map(|v| v.as_f64().expect("f")).collect())
        .collect()
}

#[tokio::test]
async fn an_exported_file_ingests_back_to_the_same_frames_and_streams() {
    let (app, project) = super::app().await;
    app.user("ada", Role::Admin).await;
    let auth = app.login("ada").await;
    for (i, source) in SOURCES.iter().enumerate() {
        let ep = support::episode(&app, project, i, source, false).await;
        let out = tempfile::tempdir().expect("tmp");
        let (files, _, _) = super::write_hdf5(out.path(), std::slice::from_ref(&ep), false);
        let reference = ep.detail.cameras.iter().find(|c| c.name == ep.detail.episode.reference_camera).expect("ref");
        let dt = reference.timing.median_interval_ns as f64 / 1e9;
        let path = out.path().join(&files[0]);
        let req = Request {
            project_id: project,
            batch: "round-trip".into(),
            source_name: format!("{}-{}", source.file, files[0].display()),
            path,
            created_by: None,
            options: ReadOptions { dt_secs: dt, ..ReadOptions::default() },
        };
        let back = match app.state.ingestor.ingest(req, |_| {}).await.expect("ingest") {
            Outcome::Ingested { episode_id, .. } => episode_id,
            other => panic!("{}: {other:?}", source.file),
        };
        let orig = ep.detail.episode.id;
        let (o, b) = (
            app.get(&format!("/api/v1/episodes/{orig}"), &auth).await.json(),
            app.get(&format!("/api/v1/episodes/{back}"), &auth).await.json(),
        );
        let align = app.get(&format!("/api/v1/episodes/{orig}/alignment"), &auth).await.json();
        let rows = o["frame_count"].as_u64().expect("rows");
        assert_eq!((b["format"].as_str(), b["frame_count"].as_u64()), (Some("aloha"), Some(rows)), "{}", source.file);
        assert_eq!(b["reference_camera"], o["reference_camera"], "{}", source.file);
        if source.file.starts_with("aloha") {
            let (ta, tb) = (
                &align["frame_t_ns"],
                &app.get(&format!("/api/v1/episodes/{back}/alignment"), &auth).await.json()["frame_t_ns"],
            );
            assert_eq!(ta, tb, "{}: the same 50 Hz timeline", source.file);
        }
        let ocams = o["cameras"].as_array().expect("cams");
        assert_eq!(b["cameras"].as_array().expect("cams").len(), ocams.len());
        for oc in ocams {
            let name = oc["name"].as_str().expect("name");
            let bc = b["cameras"].as_array().expect("c").iter().find(|c| c["name"] == name).expect("camera back");
            assert_eq!(
                (&bc["width"], &bc["height"], bc["frame_count"].as_u64()),
                (&oc["width"], &oc["height"], Some(rows))
            );
            for k in 0..rows {
                let j = align["cameras"][name][k as usize].as_u64().expect("j");
                let ((x, w), (y, _)) = (rgb(&app, &auth, orig, oc, j).await, rgb(&app, &auth, back, bc, k).await);
                assert_eq!(frame_code(&x, w), frame_code(&y, w), "{} {name} row {k}", source.file);
                let diff = x.iter().zip(&y).map(|(p, q)| f64::from(p.abs_diff(*q))).sum::<f64>() / x.len() as f64;
                assert!(diff < 2.0, "{} {name} row {k}: mean |diff| {diff}", source.file);
            }
        }
        let mut expected_streams = 0;
        for (name, _, dst) in source.streams {
            let Some((_, back_name)) = READ_BACK.iter().find(|(d, _)| d == dst) else { continue };
            expected_streams += 1;
            let os = o["streams"].as_array().expect("s").iter().find(|s| s["name"] == *name).expect("orig stream");
            let bs = b["streams"].as_array().expect("s").iter().find(|s| s["name"] == *back_name).expect("stream back");
            assert_eq!(
                (&bs["value_type"], &bs["channel_names"].as_array().map(Vec::len)),
                (&os["value_type"], &os["channel_names"].as_array().map(Vec::len))
            );
            let (ov, bv) = (values(&app, &auth, orig, name).await, values(&app, &auth, back, back_name).await);
            for (c, (och, bch)) in ov.iter().zip(&bv).enumerate() {
                assert_eq!(bch.len() as u64, rows);
                for k in 0..rows as usize {
                    let i = align["streams"][*name][k].as_u64().expect("i") as usize;
                    assert_eq!(bch[k], och[i], "{} {name} channel {c} row {k}", source.file);
                }
            }
        }
        assert_eq!(b["streams"].as_array().expect("s").len(), expected_streams, "{}", source.file);
    }
}
