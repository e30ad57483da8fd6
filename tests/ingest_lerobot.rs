//! LeRobot datasets in, through the real pipeline (parser child, ffprobe/ffmpeg children,
//! staging, one transaction per episode), checked against ground truth that
//! `tests/fixtures/make_lerobot.py` computed in Python from the files: the v3.0 dataset was
//! written by lerobot 0.4.4 itself (AV1 videos, PNG `image` feature), the v2.1 one by pyarrow
//! and PyAV following the v2.1 layout (H.264, one zstd parquet file). Frames are compared
//! with frames PyAV decoded from the same MP4s at the episode's timestamps, as 8×8-pixel
//! block means within [`TOLERANCE`] (Cairn stores the decoded frame as a quality-90 JPEG,
//! and ffmpeg's and PyAV's RGB conversions differ by a level or two); stream values exactly.
//! Bad datasets fail naming the file, column and position, with nothing stored. Every test
//! runs on every backend.

mod common;

use cairn::ingest::pipeline::{Outcome, Request};
use common::{Auth, TestApp, fixtures};
use serde_json::Value;
use std::path::{Path, PathBuf};

/// Largest difference of an 8×8 block's mean, per channel, between Cairn's frame and PyAV's
/// (measured: at most 2.0 on these fixtures).
const TOLERANCE: f64 = 3.0;
/// Block size of the ground truth's grids.
const BLOCK: usize = 8;

fn expected(name: &str) -> Value {
    let text = std::fs::read_to_string(fixtures().join(format!("{name}.expected.json"))).expect("expected json");
    serde_json::from_str(&text).expect("json")
}

async fn ingest(app: &TestApp, project: i64, path: &Path, name: &str) -> Vec<Outcome> {
    let req = Request {
        project_id: project,
        batch: "b".into(),
        path: path.to_path_buf(),
        source_name: name.into(),
        created_by: None,
        options: Default::default(),
    };
    app.state.ingestor.ingest_file(req, |_| {}).await.expect("store ok")
}

/// Block means per channel of an RGB frame, as make_lerobot.py computes them.
fn grid(rgb: &[u8], width: usize, height: usize) -> Vec<f64> {
    let mut out = Vec::new();
    for by in (0..height / BLOCK * BLOCK).step_by(BLOCK) {
        for bx in (0..width / BLOCK * BLOCK).step_by(BLOCK) {
            let mut sum = [0f64; 3];
            for y in by..by + BLOCK {
                for x in bx..bx + BLOCK {
                    for (c, s) in sum.iter_mut().enumerate() {
                        *s += f64::from(rgb[(y * width + x) * 3 + c]);
                    }
                }
            }
            out.extend(sum.iter().map(|s| s / (BLOCK * BLOCK) as f64));
        }
    }
    out
}

fn distance(a: &[f64], b: &Value) -> f64 {
    let b = b.as_array().expect("grid");
    assert_eq!(a.len(), b.len());
    a.iter().zip(b).map(|(x, y)| (x - y.as_f64().expect("f")).abs()).fold(0.0, f64::max)
}

fn camera_name(key: &str) -> &str {
    key.strip_prefix("observation.images.").unwrap_or(key)
}

/// One ingested episode against its ground truth: frames, frame times, streams, nearest
/// samples, task.
async fn check_episode(app: &TestApp, auth: &Auth, id: i64, exp: &Value, label: &str) {
    let ep = app.get(&format!("/api/v1/episodes/{id}"), auth).await.json();
    assert_eq!(ep["format"], "lerobot", "{label}");
    let tasks: Vec<&str> = exp["tasks"].as_array().expect("tasks").iter().filter_map(Value::as_str).collect();
    assert_eq!(ep["task"].as_str(), Some(tasks.join("; ").as_str()), "{label}: the task is kept");
    let n = exp["length"].as_u64().expect("length") as usize;
    assert_eq!(ep["frame_count"].as_u64(), Some(n as u64), "{label}");
    let start = ep["start_ns"].as_i64().expect("start");
    let cams = exp["cameras"].as_object().expect("cameras");
    assert_eq!(ep["cameras"].as_array().expect("cams").len(), cams.len(), "{label}");
    for (key, c) in cams {
        let name = camera_name(key);
        let got = ep["cameras"].as_array().expect("c").iter().find(|x| x["name"] == name).expect("camera");
        assert_eq!((&got["width"], &got["height"]), (&c["width"], &c["height"]), "{label} {name}");
        assert_eq!(got["frame_count"].as_u64(), Some(n as u64), "{label} {name}");
        let grids = c["grid"].as_array().expect("grids");
        for k in 0..n {
            let r = app.get(&format!("/api/v1/episodes/{id}/cameras/{name}/frames/{k}"), auth).await;
            assert_eq!(r.status, 200, "{label} {name} frame {k}");
            let d = cairn::ingest::imaging::decode(&r.body).expect("jpeg");
            let g = grid(&d.rgb, d.width, d.height);
            let here = distance(&g, &grids[k]);
            assert!(here <= TOLERANCE, "{label} {name} frame {k}: block means differ by {here:.1} from PyAV's frame");
            // Frame-accurate: the neighbours in the source are farther away than this one.
            for j in [k.wrapping_sub(1), k + 1].into_iter().filter(|j| *j < n) {
                assert!(distance(&g, &grids[j]) > here, "{label} {name} frame {k} looks more like source frame {j}");
            }
        }
    }
    let align = app.get(&format!("/api/v1/episodes/{id}/alignment"), auth).await.json();
    let times: Vec<i64> =
        align["frame_t_ns"].as_array().expect("t").iter().map(|t| t.as_i64().expect("i") + start).collect();
    let want: Vec<i64> = exp["timestamps_ns"].as_array().expect("ts").iter().map(|t| t.as_i64().expect("i")).collect();
    assert_eq!(times, want, "{label}: frame times are the parquet timestamps");
    let streams = exp["streams"].as_object().expect("streams");
    assert_eq!(ep["streams"].as_array().expect("s").len(), streams.len(), "{label}");
    for (key, s) in streams {
        let got = ep["streams"].as_array().expect("s").iter().find(|x| x["name"] == *key).expect("stream");
        let f64 = s["dtype"] == "float64";
        assert_eq!(got["value_type"], if f64 { "f64" } else { "f32" }, "{label} {key}");
        let w = app.get(&format!("/api/v1/episodes/{id}/streams/{key}?max_points=20000"), auth).await.json();
        assert_eq!(w["mode"], "exact", "{label} {key}");
        let t: Vec<i64> = w["t_ns"].as_array().expect("t").iter().map(|t| t.as_i64().expect("i") + start).collect();
        assert_eq!(t, want, "{label} {key}: sample times");
        let values = s["values"].as_array().expect("values");
        assert_eq!(w["values"].as_array().map(Vec::len), Some(values.len()), "{label} {key} channels");
        for (c, ch) in values.iter().enumerate() {
            let exp_ch: Vec<f64> = ch.as_array().expect("ch").iter().map(|v| v.as_f64().expect("v")).collect();
            let got_ch: Vec<f64> =
                w["values"][c].as_array().expect("ch").iter().map(|v| v.as_f64().expect("v")).collect();
            if f64 {
                assert_eq!(got_ch, exp_ch, "{label} {key} channel {c}: exact");
            } else {
                let narrow = |v: &[f64]| v.iter().map(|x| *x as f32).collect::<Vec<_>>();
                assert_eq!(narrow(&got_ch), narrow(&exp_ch), "{label} {key} channel {c}: exact at float32");
            }
        }
    }
    // Values at frame k are each stream's nearest sample: the same row.
    for k in 0..n {
        let v = app.get(&format!("/api/v1/episodes/{id}/frames/{k}/values"), auth).await.json();
        for key in streams.keys() {
            assert_eq!(v["streams"][key]["sample_index"].as_u64(), Some(k as u64), "{label} {key} at frame {k}");
        }
    }
}

async fn lead(app: &TestApp) -> (Auth, i64) {
    app.user("lee", cairn::domain::Role::Lead).await;
    let auth = app.login("lee").await;
    let body = serde_json::json!({"name": "P", "task_type": "pick-place"});
    let project = app.post("/api/v1/projects", &auth, body).await.json()["id"].as_i64().expect("id");
    (auth, project)
}

#[tokio::test]
async fn datasets_round_trip_one_episode_each() {
    for db in common::backends().await {
        let backend = db.backend;
        let app = TestApp::new(db).await;
        let (auth, project) = lead(&app).await;
        for name in ["lerobot_v30", "lerobot_v21"] {
            let exp = expected(name);
            let eps = exp["episodes"].as_array().expect("episodes");
            let out = ingest(&app, project, &fixtures().join(name), name).await;
            assert_eq!(out.len(), eps.len(), "{backend} {name}: {out:?}");
            for (o, e) in out.iter().zip(eps) {
                let index = e["episode_index"].as_i64().expect("index");
                let Outcome::Ingested { episode_id, source, .. } = o else { panic!("{backend} {name}: {o:?}") };
                assert_eq!(source, &format!("{name}#episode_{index}"));
                check_episode(&app, &auth, *episode_id, e, &format!("{backend} {name} episode {index}")).await;
            }
            let again = ingest(&app, project, &fixtures().join(name), name).await;
            assert!(again.iter().all(|o| matches!(o, Outcome::AlreadyPresent { .. })), "{again:?}");
        }
    }
}

/// A copy of a fixture dataset to damage.
fn copy(name: &str) -> (tempfile::TempDir, PathBuf) {
    let tmp = tempfile::tempdir().expect("tmp");
    let dest = tmp.path().join(name);
    let status = std::process::Command::new("cp").arg("-r").arg(fixtures().join(name)).arg(&dest).status().expect("cp");
    assert!(status.success());
    (tmp, dest)
}

/// Ingests a damaged dataset: refused, the message contains every `needle`, nothing stored.
async fn refused(app: &TestApp, project: i64, dir: &Path, needles: &[&str]) {
    let out = ingest(app, project, dir, "broken").await;
    let [Outcome::Failed { error, .. }] = out.as_slice() else { panic!("{needles:?}: {out:?}") };
    for n in needles {
        assert!(error.contains(n), "{error:?} should mention {n:?}");
    }
    assert!(error.starts_with("broken"), "names the dataset: {error}");
    eprintln!("refused: {error}");
    assert_eq!(app.state.store.list_episodes(project, None, 100, 0).await.expect("list").total, 0, "{error}");
    let media = app.db.dir.path().join("media");
    let left: Vec<_> = std::fs::read_dir(&media).expect("media").flatten().map(|e| e.file_name()).collect();
    assert_eq!(left, [std::ffi::OsString::from(".staging")], "no media left behind: {error}");
}

#[tokio::test]
async fn damaged_datasets_are_refused_naming_file_column_and_position() {
    for db in common::backends().await {
        let app = TestApp::new(db).await;
        let (_, project) = lead(&app).await;
        // A missing video file.
        let (_t, d) = copy("lerobot_v30");
        let wrist = "videos/observation.images.wrist/chunk-000/file-000.mp4";
        std::fs::remove_file(d.join(wrist)).expect("rm");
        refused(&app, project, &d, &[wrist, "missing"]).await;
        // A truncated parquet file (its footer gone).
        let (_t, d) = copy("lerobot_v30");
        let data = d.join("data/chunk-000/file-000.parquet");
        let bytes = std::fs::read(&data).expect("read");
        std::fs::write(&data, &bytes[..bytes.len() / 2]).expect("write");
        refused(&app, project, &d, &["data/chunk-000/file-000.parquet", "truncated"]).await;
        // A damaged column chunk: the file, the column and the row group are named.
        for name in ["lerobot_v30", "lerobot_v21"] {
            let damage = &expected(name)["damage"];
            let (_t, d) = copy(name);
            let rel = damage["file"].as_str().expect("file");
            let mut bytes = std::fs::read(d.join(rel)).expect("read");
            let (at, len) =
                (damage["bytes"][0].as_u64().expect("at") as usize, damage["bytes"][1].as_u64().expect("len") as usize);
            for b in &mut bytes[at + 2..at + len - 2] {
                *b = 0xA5;
            }
            std::fs::write(d.join(rel), &bytes).expect("write");
            refused(&app, project, &d, &[rel, "column observation.state", "row group 0"]).await;
        }
        // A bad info.json.
        let (_t, d) = copy("lerobot_v21");
        std::fs::write(d.join("meta/info.json"), "{\"codebase_version\": \"v2.1\", \"fps\": ").expect("write");
        refused(&app, project, &d, &["meta/info.json", "not JSON"]).await;
        let (_t, d) = copy("lerobot_v21");
        let info =
            std::fs::read_to_string(d.join("meta/info.json")).expect("read").replace("\"fps\": 15", "\"fps\": 0");
        std::fs::write(d.join("meta/info.json"), info).expect("write");
        refused(&app, project, &d, &["meta/info.json", "fps"]).await;
        // A path template that leaves the dataset.
        let (_t, d) = copy("lerobot_v21");
        let info =
            std::fs::read_to_string(d.join("meta/info.json")).expect("read").replace("\"data/chunk-", "\"../chunk-");
        std::fs::write(d.join("meta/info.json"), info).expect("write");
        refused(&app, project, &d, &["leaves the dataset folder"]).await;
    }
}

#[tokio::test]
async fn a_video_with_another_frame_count_than_the_rows_is_refused() {
    for db in common::backends().await {
        let app = TestApp::new(db).await;
        let (_, project) = lead(&app).await;
        // Episode 0 has 20 rows; give it episode 1's 25-frame video.
        let (_t, d) = copy("lerobot_v21");
        let v = "videos/chunk-000/observation.images.front";
        std::fs::copy(d.join(v).join("episode_000001.mp4"), d.join(v).join("episode_000000.mp4")).expect("cp");
        refused(&app, project, &d, &[&format!("{v}/episode_000000.mp4"), "holds 25 frames", "20 rows", "frame count"])
            .await;
        // v3.0: the shared video cut after 80 of its 90 frames (a stream copy, no re-encode):
        // episode 2 (rows 54–89, 5.4 s to 9 s) finds 26 frames for its 36 rows.
        let (_t, d) = copy("lerobot_v30");
        let wrist = "videos/observation.images.wrist/chunk-000/file-000.mp4";
        let cut = d.join("cut.mp4");
        let status = std::process::Command::new("ffmpeg")
            .args(["-nostdin", "-loglevel", "error", "-i"])
            .arg(d.join(wrist))
            .args(["-frames:v", "80", "-c", "copy"])
            .arg(&cut)
            .status()
            .expect("ffmpeg");
        assert!(status.success());
        std::fs::rename(&cut, d.join(wrist)).expect("mv");
        refused(&app, project, &d, &[wrist, "holds 26 frames for episode 2", "36 rows"]).await;
    }
}

#[tokio::test]
async fn folders_hold_datasets_as_single_inputs_and_refusals_name_the_format() {
    let files = cairn::ingest::pipeline::collect_files(&fixtures()).expect("collect");
    for name in ["lerobot_v30", "lerobot_v21"] {
        assert!(files.contains(&fixtures().join(name)), "{name} is one input: {files:?}");
        assert!(!files.iter().any(|f| f.starts_with(fixtures().join(name)) && f != &fixtures().join(name)));
    }
    assert!(files.contains(&fixtures().join("native.hdf5")));
    let app = TestApp::new(common::sqlite()).await;
    let (_, project) = lead(&app).await;
    let tmp = tempfile::tempdir().expect("tmp");
    let txt = tmp.path().join("notes.txt");
    std::fs::write(&txt, "not an episode").expect("write");
    let out = ingest(&app, project, &txt, "notes.txt").await;
    let [Outcome::Failed { error, .. }] = out.as_slice() else { panic!("{out:?}") };
    assert!(error.contains("LeRobot v2.1/v3.0 dataset"), "{error}");
}

/// Cairn's own LeRobot export of an ingested fixture, read back: a final label is all the
/// writer needs besides the episode.
fn export_episode(
    detail: std::sync::Arc<cairn::domain::EpisodeDetail>,
    media: std::sync::Arc<cairn::media::EpisodeMedia>,
) -> cairn::export::episode::ExportEpisode {
    use cairn::domain::annotation::{Record, Segment};
    use cairn::export::episode::{ExportEpisode, FinalLabel, Tier};
    let n = detail.episode.frame_count;
    ExportEpisode {
        index: 0,
        detail,
        media,
        label: FinalLabel {
            record: Record {
                success: true,
                score: 90,
                failure_cause: None,
                borderline: false,
                confidence: 0.9,
                difficulty: 0.2,
                instruction: "pick up the red cube".into(),
                segments: vec![Segment { phase: "reach".into(), start_frame: 0, end_frame: n - 1, arm: None }],
                events: vec![],
                metadata: serde_json::Map::new(),
            },
            tier: Tier::Consensus,
            annotators: vec!["a".into()],
            annotation_ms: 1000,
            instructions: vec!["pick up the red cube".into()],
            protocol_version: 1,
        },
        weight: 1.0,
        batch: "b".into(),
        agreement: Vec::new().into(),
    }
}

/// The exported vector features and the source streams each concatenates, as
/// docs/export-lerobot.md specifies: `observation.state` = joint positions then grippers,
/// `action` = the stream named action, every other stream `observation.<name>`.
fn exported_features(ep: &Value) -> Vec<(String, Vec<String>)> {
    let streams = ep["streams"].as_array().expect("streams");
    let of = |k: &str| {
        streams.iter().filter(|s| s["kind"] == k).map(|s| s["name"].as_str().expect("n").to_owned()).collect::<Vec<_>>()
    };
    let state = [of("joint_position"), of("gripper")].concat();
    let action = streams
        .iter()
        .find(|s| s["kind"] == "action" && s["name"] == "action")
        .or_else(|| streams.iter().find(|s| s["kind"] == "action"))
        .map(|s| s["name"].as_str().expect("n").to_owned());
    let mut out = vec![("observation.state".to_owned(), state.clone())];
    out.extend(action.clone().map(|a| ("action".to_owned(), vec![a])));
    for s in streams {
        let name = s["name"].as_str().expect("n").to_owned();
        if !state.contains(&name) && action.as_ref() != Some(&name) {
            out.push((format!("observation.{name}"), vec![name]));
        }
    }
    out.retain(|(_, s)| !s.is_empty());
    out
}

#[tokio::test]
async fn cairn_lerobot_exports_ingest_back_to_the_same_frames_and_streams() {
    use cairn::export::episode::ExportContext;
    use cairn::export::lerobot::{EncoderConfig, Images, LeRobotOptions, LeRobotWriter};
    use cairn::export::writer::FormatWriter;
    for db in common::backends().await {
        let backend = db.backend;
        let app = TestApp::new(db).await;
        let (auth, project) = lead(&app).await;
        let tmp = tempfile::tempdir().expect("tmp");
        for fixture in ["aloha_raw.hdf5", "native.hdf5"] {
            let id = common::ingest_fixture(&app, project, "src", fixture).await;
            let src = app.get(&format!("/api/v1/episodes/{id}"), &auth).await.json();
            let n = src["frame_count"].as_u64().expect("n") as usize;
            let detail = app.state.episode(id).await.expect("episode");
            let media = app.state.episodes.media(&detail).await.expect("media");
            let ctx = ExportContext { phase_names: vec!["reach".into()], arms: vec![] };
            for (mode, images) in [("video", Images::Video), ("inline", Images::Inline)] {
                let root = tmp.path().join(format!("{fixture}-{mode}"));
                let mut w: Box<dyn FormatWriter> =
                    Box::new(LeRobotWriter::new(&root, LeRobotOptions { images, encoder: EncoderConfig::default() }));
                w.episode(&ctx, &export_episode(detail.clone(), media.clone())).expect("export");
                w.finish(&ctx).expect("finish");
                let label = format!("{backend} {fixture} {mode}");
                let out = ingest(&app, project, &root, &format!("{fixture}-{mode}")).await;
                let [Outcome::Ingested { episode_id: back, .. }] = out.as_slice() else { panic!("{label}: {out:?}") };
                let got = app.get(&format!("/api/v1/episodes/{back}"), &auth).await.json();
                assert_eq!(got["frame_count"].as_u64(), Some(n as u64), "{label}");
                assert_eq!(got["task"], "pick up the red cube", "{label}: the exported task is the task");
                // Frames: row k of the export is the reference camera's frame k, and each other
                // camera's frame aligned to it.
                let align = app.get(&format!("/api/v1/episodes/{id}/alignment"), &auth).await.json();
                for cam in src["cameras"].as_array().expect("cams") {
                    let name = cam["name"].as_str().expect("name");
                    let count = cam["frame_count"].as_u64().expect("n");
                    let mut source = Vec::new();
                    for j in 0..count {
                        source.push(
                            app.get(&format!("/api/v1/episodes/{id}/cameras/{name}/frames/{j}"), &auth).await.body,
                        );
                    }
                    let grids: Vec<Vec<f64>> = source
                        .iter()
                        .map(|b| {
                            cairn::ingest::imaging::decode(b).map(|d| grid(&d.rgb, d.width, d.height)).expect("jpeg")
                        })
                        .collect();
                    for k in 0..n {
                        let j = align["cameras"][name].get(k).and_then(Value::as_u64).unwrap_or(k as u64) as usize;
                        let b = app.get(&format!("/api/v1/episodes/{back}/cameras/{name}/frames/{k}"), &auth).await;
                        assert_eq!(b.status, 200, "{label} {name} frame {k}");
                        if mode == "inline" {
                            assert!(source[j] == b.body, "{label} {name} frame {k}: inline JPEG kept byte for byte");
                            continue;
                        }
                        let db = cairn::ingest::imaging::decode(&b.body).expect("b");
                        let g = grid(&db.rgb, db.width, db.height);
                        let blocks = g.len() / 3;
                        let mean = |g: &[f64], c: usize| g.iter().skip(c).step_by(3).sum::<f64>() / blocks as f64;
                        for c in 0..3 {
                            let d = (mean(&g, c) - mean(&grids[j], c)).abs();
                            assert!(d <= 3.0, "{label} {name} frame {k} channel {c}: mean differs by {d:.1}");
                        }
                        // H.264 at lerobot's CRF 30 over two JPEG generations: single blocks at
                        // sharp edges move by up to ~13 levels; the frame is still the source's
                        // frame j, closer to it than to its neighbours.
                        let here = distance(&g, &Value::from(grids[j].clone()));
                        assert!(here <= 24.0, "{label} {name} frame {k}: block means differ by {here:.1}");
                        for i in [j.wrapping_sub(1), j + 1].into_iter().filter(|i| *i < grids.len()) {
                            let other = distance(&g, &Value::from(grids[i].clone()));
                            assert!(
                                other > here || grids[i] == grids[j],
                                "{label} {name} frame {k} is closer to source frame {i} than {j}"
                            );
                        }
                    }
                }
                // Streams: each exported feature holds, at row k, its source streams' samples
                // aligned to frame k, exactly.
                for (feature, parts) in exported_features(&src) {
                    let w = app
                        .get(&format!("/api/v1/episodes/{back}/streams/{feature}?max_points=20000"), &auth)
                        .await
                        .json();
                    assert_eq!(w["mode"], "exact", "{label} {feature}: {w}");
                    let mut c = 0;
                    for part in &parts {
                        let s = app
                            .get(&format!("/api/v1/episodes/{id}/streams/{part}?max_points=20000"), &auth)
                            .await
                            .json();
                        let idx = align["streams"][part].as_array().expect("align");
                        for ch in s["values"].as_array().expect("values") {
                            for k in 0..n {
                                let i = idx[k].as_u64().expect("i") as usize;
                                let (want, have) = (ch[i].as_f64().expect("v"), w["values"][c][k].as_f64().expect("v"));
                                assert_eq!(
                                    have as f32, want as f32,
                                    "{label} {feature} channel {c} row {k} (source {part} sample {i})"
                                );
                            }
                            c += 1;
                        }
                    }
                    assert_eq!(w["values"].as_array().map(Vec::len), Some(c), "{label} {feature} channels");
                }
            }
        }
    }
}

/// Import from a server folder: a dataset folder below it is one input (copied through
/// descriptors into the spool, hashed like the original), a link inside it is refused.
#[tokio::test]
async fn import_from_a_server_folder_takes_dataset_folders() {
    for db in common::backends().await {
        let root = tempfile::tempdir().expect("tmp");
        std::fs::create_dir(root.path().join("day")).expect("mkdir");
        let status = std::process::Command::new("cp")
            .arg("-r")
            .arg(fixtures().join("lerobot_v21"))
            .arg(root.path().join("day/koch"))
            .status()
            .expect("cp");
        assert!(status.success());
        std::fs::copy(fixtures().join("flat.hdf5"), root.path().join("day/flat.hdf5")).expect("copy");
        let (app, auth, p) = common::flows::lead_app(db, |c| c.import_roots = vec![root.path().to_path_buf()]).await;
        let url = format!("/api/v1/projects/{p}/import");
        let r = app.post(&url, &auth, serde_json::json!({"path": root.path().join("day").display().to_string()})).await;
        assert_eq!(r.status, 200, "{}", r.text());
        let report = r.json();
        assert_eq!((report["ingested"].as_u64(), report["failed"].as_u64()), (Some(3), Some(0)), "{report}");
        let sources: Vec<&str> =
            report["results"].as_array().expect("r").iter().filter_map(|o| o["source"].as_str()).collect();
        assert_eq!(sources, ["flat.hdf5", "koch#episode_0", "koch#episode_1"]);
        // The copy is identified as the fixture itself is.
        let (hash, _) = cairn::ingest::identity::hash_tree(&fixtures().join("lerobot_v21")).expect("hash");
        let id = app.state.store.episode_by_hash(p, &format!("{hash}#episode_1")).await.expect("lookup");
        assert!(id.is_some(), "content identity of the dataset is its files'");
        assert_eq!(std::fs::read_dir(app.db.dir.path().join("uploads")).expect("uploads").count(), 0, "no copies left");
        // A symbolic link inside a dataset is refused, not followed.
        let outside = tempfile::tempdir().expect("tmp");
        std::fs::write(outside.path().join("secret.jsonl"), "{}").expect("write");
        std::fs::remove_file(root.path().join("day/koch/meta/tasks.jsonl")).expect("rm");
        std::os::unix::fs::symlink(outside.path().join("secret.jsonl"), root.path().join("day/koch/meta/tasks.jsonl"))
            .expect("symlink");
        let r = app
            .post(&url, &auth, serde_json::json!({"path": root.path().join("day/koch").display().to_string()}))
            .await;
        let report = r.json();
        assert_eq!(report["failed"].as_u64(), Some(1), "{report}");
        let error = report["results"][0]["error"].as_str().unwrap_or_default();
        assert!(error.contains("meta/tasks.jsonl is a symbolic link"), "{error}");
        assert_eq!(std::fs::read_dir(app.db.dir.path().join("uploads")).expect("uploads").count(), 0, "no copies left");
    }
}

/// Fuzzed datasets: a fixed-seed sample of mutated copies (one file of the dataset — parquet,
/// MP4, JSON — with 256 bytes zeroed, truncated, or bits flipped) goes through the pipeline:
/// no panic, each parse within its time limit, every refusal names a dataset file or says
/// file-level, and a dataset refused whole leaves no episode and no media behind. Larger:
/// `CAIRN_FUZZ_N=200`.
#[tokio::test]
async fn mutated_datasets_fail_cleanly() {
    use rand::{Rng, SeedableRng};
    let n: usize = std::env::var("CAIRN_FUZZ_N").ok().and_then(|v| v.parse().ok()).unwrap_or(10);
    let mut rng = rand::rngs::StdRng::seed_from_u64(20261222);
    let app = TestApp::new(common::sqlite()).await;
    for i in 0..n {
        let name = ["lerobot_v30", "lerobot_v21"][rng.gen_range(0..2)];
        let (_t, d) = copy(name);
        let mut files = Vec::new();
        let mut stack = vec![d.clone()];
        while let Some(dir) = stack.pop() {
            for e in std::fs::read_dir(&dir).expect("dir").flatten() {
                if e.file_type().expect("type").is_dir() { stack.push(e.path()) } else { files.push(e.path()) }
            }
        }
        files.sort();
        let file = files[rng.gen_range(0..files.len())].clone();
        let mut bytes = std::fs::read(&file).expect("read");
        let len = bytes.len();
        let what = match rng.gen_range(0..3) {
            0 => {
                let at = rng.gen_range(0..len.saturating_sub(256).max(1));
                bytes[at..(at + 256).min(len)].fill(0);
                format!("zero256@{at}")
            }
            1 => {
                let to = rng.gen_range(0..len);
                bytes.truncate(to);
                format!("truncate@{to}")
            }
            _ => {
                for _ in 0..rng.gen_range(1..16) {
                    let at = rng.gen_range(0..len);
                    bytes[at] ^= 1 << rng.gen_range(0..8);
                }
                "flips".to_owned()
            }
        };
        std::fs::write(&file, bytes).expect("write");
        let label = format!("{i}: {} {what}", file.strip_prefix(&d).expect("rel").display());
        let p =
            app.state.store.create_project(&format!("F{i}"), cairn::domain::TaskType::Cloth, None, 0).await.expect("p");
        let started = std::time::Instant::now();
        let out = ingest(&app, p.id, &d, "fuzzed").await;
        assert!(started.elapsed() < std::time::Duration::from_secs(300), "{label}: took {:?}", started.elapsed());
        for o in &out {
            if let Outcome::Failed { error, .. } = o {
                let why = error.split_once(": ").map_or("", |x| x.1);
                assert!(cairn::ingest::pipeline::names_dataset(why), "{label}: {error}");
            }
        }
        if let [Outcome::Failed { .. }] = out.as_slice() {
            assert_eq!(app.state.store.list_episodes(p.id, None, 100, 0).await.expect("list").total, 0, "{label}");
        }
        eprintln!(
            "{label}: {}",
            out.iter()
                .map(|o| match o {
                    Outcome::Failed { error, .. } => error.clone(),
                    _ => "ok".into(),
                })
                .collect::<Vec<_>>()
                .join(" | ")
        );
    }
    assert_eq!(app.get("/readyz", &Auth::None).await.status, 200, "the server still serves");
}
