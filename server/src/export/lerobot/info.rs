//! The dataset's features, fixed by the first episode and required of every later one, and
//! `meta/info.json` as lerobot 0.4.4 writes it (`codebase_version` "v3.0", features with
//! dtype / shape / names, path templates, size limits).

use super::super::episode::{ExportContext, ExportEpisode};
use super::super::writer::ExportError;
use super::source;
use serde_json::{Value, json};

/// Where a vector feature's values come from: streams by name, their channels concatenated.
#[derive(Clone, Debug, PartialEq)]
pub struct VectorFeature {
    /// Feature key (`observation.state`, `action`, `observation.wrench`).
    pub key: String,
    /// Source streams, by name, in order.
    pub streams: Vec<String>,
    /// One name per dimension.
    pub names: Vec<String>,
    /// float64 when any source stream is float64 (values are then kept exactly), else float32.
    pub f64: bool,
}

/// A camera feature.
#[derive(Clone, Debug, PartialEq)]
pub struct CameraFeature {
    /// `observation.images.<camera>`.
    pub key: String,
    /// The camera's name.
    pub camera: String,
    /// Pixels.
    pub width: i64,
    /// Pixels.
    pub height: i64,
    /// `rgb` or `bgr` (the stored JPEGs' channel order).
    pub color_order: String,
}

/// Everything that must be the same for every episode of one dataset.
#[derive(Clone, Debug, PartialEq)]
pub struct Layout {
    /// Frames per second (the reference camera's rate, rounded).
    pub fps: u32,
    /// Vector features in column order.
    pub vectors: Vec<VectorFeature>,
    /// Camera features.
    pub cameras: Vec<CameraFeature>,
    /// `annotation.phase`, or `annotation.phase.<arm>` per arm.
    pub phase_keys: Vec<(String, Option<String>)>,
}

/// The per-frame column holding the reference camera's recorded capture time, seconds since
/// the episode's first recorded sample (`source/start_ns` in `meta/episodes`).
pub const CAPTURE_KEY: &str = "capture_time";

fn media_err(ep: &ExportEpisode, message: String) -> ExportError {
    ExportError::Media { episode: ep.detail.episode.id, message }
}

impl Layout {
    /// The layout an episode implies.
    pub fn of(ctx: &ExportContext, ep: &ExportEpisode) -> Result<Layout, ExportError> {
        let reference = source::reference_camera(ep)?;
        let fps = reference.fps.round();
        if !(1.0..=1000.0).contains(&fps) {
            return Err(media_err(
                ep,
                format!("reference camera {} has no usable frame rate ({})", reference.name, reference.fps),
            ));
        }
        let s = &ep.detail.streams;
        let group = |key: &str, chosen: Vec<&crate::domain::Stream>| -> Option<VectorFeature> {
            if chosen.is_empty() {
                return None;
            }
            let mut names: Vec<String> = chosen.iter().flat_map(|x| x.channel_names.clone()).collect();
            let unique = names.iter().collect::<std::collections::HashSet<_>>().len() == names.len();
            if !unique {
                names = chosen
                    .iter()
                    .flat_map(|x| x.channel_names.iter().map(move |c| format!("{}.{c}", x.name)))
                    .collect();
            }
            Some(VectorFeature {
                key: key.into(),
                streams: chosen.iter().map(|x| x.name.clone()).collect(),
                names,
                f64: chosen.iter().any(|x| x.value_type == "f64"),
            })
        };
        let of_kind = |k: &str| s.iter().filter(|x| x.kind == k).collect::<Vec<_>>();
        // The state: joint positions, then the gripper.
        let state = [of_kind("joint_position"), of_kind("gripper")].concat();
        // The action: the stream called `action`, else the first of kind action.
        let action = s
            .iter()
            .find(|x| x.kind == "action" && x.name == "action")
            .or_else(|| s.iter().find(|x| x.kind == "action"));
        let mut vectors: Vec<VectorFeature> = Vec::new();
        vectors.extend(group("observation.state", state.clone()));
        vectors.extend(group("action", action.into_iter().collect()));
        for x in s {
            let used = state.iter().any(|y| y.name == x.name) || action.is_some_and(|a| a.name == x.name);
            if !used {
                vectors.extend(group(&format!("observation.{}", x.name), vec![x]));
            }
        }
        let cameras = ep
            .detail
            .cameras
            .iter()
            .map(|c| CameraFeature {
                key: format!("observation.images.{}", c.name),
                camera: c.name.clone(),
                width: c.width,
                height: c.height,
                color_order: c.color_order.clone(),
            })
            .collect();
        let phase_keys = if ctx.arms.is_empty() {
            vec![("annotation.phase".to_owned(), None)]
        } else {
            ctx.arms.iter().map(|a| (format!("annotation.phase.{a}"), Some(a.clone()))).collect()
        };
        #[expect(clippy::cast_possible_truncation, clippy::cast_sign_loss, reason = "checked to be in 1..=1000")]
        Ok(Layout { fps: fps as u32, vectors, cameras, phase_keys })
    }

    /// Checks that a later episode fits the dataset's layout, naming what differs.
    pub fn check(&self, ctx: &ExportContext, ep: &ExportEpisode) -> Result<(), ExportError> {
        let other = Layout::of(ctx, ep)?;
        if other.fps != self.fps {
            return Err(media_err(
                ep,
                format!(
                    "runs at {} fps; this dataset is at {} fps (LeRobot has one rate per dataset)",
                    other.fps, self.fps
                ),
            ));
        }
        if other.cameras != self.cameras {
            let names = |l: &Layout| {
                l.cameras
                    .iter()
                    .map(|c| format!("{} {}x{}", c.camera, c.width, c.height))
                    .collect::<Vec<_>>()
                    .join(", ")
            };
            return Err(media_err(ep, format!("has cameras [{}]; this dataset has [{}]", names(&other), names(self))));
        }
        if other.vectors != self.vectors {
            let names = |l: &Layout| {
                l.vectors.iter().map(|v| format!("{} ({})", v.key, v.names.len())).collect::<Vec<_>>().join(", ")
            };
            return Err(media_err(
                ep,
                format!("has streams giving [{}]; this dataset has [{}]", names(&other), names(self)),
            ));
        }
        Ok(())
    }
}

/// Options of the dataset that `info.json` records.
pub struct InfoOptions<'a> {
    /// Cameras as videos (else inline images).
    pub videos: bool,
    /// Robot type, if the episodes say.
    pub robot_type: Option<&'a str>,
    /// Frames and episodes written.
    pub total_frames: usize,
    /// Episodes written.
    pub total_episodes: usize,
    /// Distinct tasks.
    pub total_tasks: usize,
    /// Data and video file size limits, MB.
    pub file_mb: (u64, u64),
}

/// The features in lerobot's order: the dataset's own, then its five default columns.
pub fn features(layout: &Layout, ctx: &ExportContext, opts: &InfoOptions<'_>) -> Vec<(String, Value)> {
    let mut f = Vec::new();
    for v in &layout.vectors {
        let dtype = if v.f64 { "float64" } else { "float32" };
        f.push((v.key.clone(), json!({"dtype": dtype, "shape": [v.names.len()], "names": v.names})));
    }
    for c in &layout.cameras {
        let mut ft = json!({"dtype": if opts.videos { "video" } else { "image" }, "shape": [c.height, c.width, 3],
            "names": ["height", "width", "channels"]});
        ft["info"] = if opts.videos {
            json!({"video.height": c.height, "video.width": c.width, "video.codec": super::video::CODEC,
                "video.pix_fmt": "yuv420p", "video.is_depth_map": false, "video.fps": layout.fps,
                "video.channels": 3, "has_audio": false})
        } else {
            // Inline images are the stored JPEG bytes unchanged, so their channel order is the
            // stored one: "bgr" decodes with red and blue exchanged.
            json!({"image.format": "jpeg", "image.color_order": c.color_order})
        };
        f.push((c.key.clone(), ft));
    }
    for (key, arm) in &layout.phase_keys {
        f.push((
            key.clone(),
            json!({"dtype": "int64", "shape": [1], "names": null,
            "info": {"phase_names": ctx.phase_names, "arm": arm, "outside_segments": -1}}),
        ));
    }
    f.push((
        CAPTURE_KEY.into(),
        json!({"dtype": "float64", "shape": [1], "names": null,
        "info": {"unit": "s", "origin": "source/start_ns of the episode (its file's own clock)",
            "what": "recorded capture time of the reference camera's frame"}}),
    ));
    f.push(("timestamp".into(), json!({"dtype": "float32", "shape": [1], "names": null})));
    for k in ["frame_index", "episode_index", "index", "task_index"] {
        f.push((k.into(), json!({"dtype": "int64", "shape": [1], "names": null})));
    }
    f
}

/// JSON text of an object whose keys keep the given order (serde_json sorts map keys).
pub fn ordered_json(pairs: &[(String, Value)]) -> String {
    let body: Vec<String> = pairs
        .iter()
        .map(|(k, v)| {
            let v = serde_json::to_string_pretty(v).unwrap_or_else(|_| "null".into()).replace('\n', "\n    ");
            format!("    {}: {v}", Value::String(k.clone()))
        })
        .collect();
    format!("{{\n{}\n}}\n", body.join(",\n"))
}

/// `meta/info.json`.
pub fn info_json(layout: &Layout, ctx: &ExportContext, opts: &InfoOptions<'_>) -> String {
    let features = ordered_json(&features(layout, ctx, opts)).trim_end().replace('\n', "\n    ");
    let top: Vec<(String, Value)> = vec![
        ("codebase_version".into(), json!("v3.0")),
        ("robot_type".into(), json!(opts.robot_type)),
        ("total_episodes".into(), json!(opts.total_episodes)),
        ("total_frames".into(), json!(opts.total_frames)),
        ("total_tasks".into(), json!(opts.total_tasks)),
        ("chunks_size".into(), json!(super::CHUNKS_SIZE)),
        ("data_files_size_in_mb".into(), json!(opts.file_mb.0)),
        ("video_files_size_in_mb".into(), json!(opts.file_mb.1)),
        ("fps".into(), json!(layout.fps)),
        ("splits".into(), json!({"train": format!("0:{}", opts.total_episodes)})),
        ("data_path".into(), json!(super::DATA_PATH)),
        (
            "video_path".into(),
            if opts.videos && !layout.cameras.is_empty() { json!(super::VIDEO_PATH) } else { Value::Null },
        ),
        ("phase_names".into(), json!(ctx.phase_names)),
    ];
    let head = ordered_json(&top);
    // Append "features" (ordered) as the last key.
    format!("{},\n    \"features\": {features}\n}}\n", head.trim_end().trim_end_matches('}').trim_end())
}
