//! What the parser process hands back: a manifest of the media it wrote into the staging
//! folder. It is JSON so that the boundary between the untrusted-input process and the server
//! is plain data the server validates.

use super::IngestError;
use crate::media::Source;
use crate::media::framepack::FramePack;
use crate::media::streamfile::StreamFile;
use crate::media::timing::Timing;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::Path;

/// Format version of the manifest, checked by the server.
pub const MANIFEST_VERSION: u32 = 1;

/// One parsed episode.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Manifest {
    /// [`MANIFEST_VERSION`].
    pub version: u32,
    /// Source format (`aloha`, `cairn.episode.v1`, `flat`).
    pub format: String,
    /// Task description, when the file has one.
    pub task: Option<String>,
    /// Robot, when the file says.
    pub robot: Option<String>,
    /// Operator, when the file says.
    pub operator: Option<String>,
    /// Other scalar root attributes, as text.
    pub attrs: BTreeMap<String, String>,
    /// Earliest time of any camera frame or sample, ns.
    pub start_ns: i64,
    /// Latest minus earliest time, ns.
    pub duration_ns: i64,
    /// Index into `cameras` of the reference camera (its frames are the annotation timeline).
    pub reference_camera: usize,
    /// Cameras, in the order of their media files (`cam<i>`).
    pub cameras: Vec<CameraManifest>,
    /// Streams, in the order of their media files (`stream<i>`).
    pub streams: Vec<StreamManifest>,
}

impl Manifest {
    /// The manifest of an episode with one 30 fps camera (`front`, 64×48) of `frames` frames
    /// and no streams: for tests and benchmarks that store episodes whose media they never read.
    pub fn synthetic(frames: u64) -> Manifest {
        let ts: Vec<i64> = (0..frames as i64).map(|i| i * 33_333_333).collect();
        Manifest {
            version: MANIFEST_VERSION,
            format: "synthetic".into(),
            task: None,
            robot: None,
            operator: None,
            attrs: BTreeMap::new(),
            start_ns: 0,
            duration_ns: ts.last().copied().unwrap_or(0),
            reference_camera: 0,
            cameras: vec![CameraManifest {
                name: "front".into(),
                frame_count: frames,
                width: 64,
                height: 48,
                source: "raw".into(),
                color_order: "rgb".into(),
                timing: crate::media::timing::timing(&ts),
            }],
            streams: vec![],
        }
    }
}

/// One camera.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct CameraManifest {
    /// Name (`cam_high`, `front`, …).
    pub name: String,
    /// Frames.
    pub frame_count: u64,
    /// Pixels.
    pub width: u32,
    /// Pixels.
    pub height: u32,
    /// `jpeg` (kept as recorded) or `raw` (encoded at ingest).
    pub source: String,
    /// `rgb` or `bgr` (R and B swapped in the stored JPEG bytes).
    pub color_order: String,
    /// Frame timing.
    pub timing: Timing,
}

/// One sensor stream.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct StreamManifest {
    /// Name (`qpos`, `wrench`, …).
    pub name: String,
    /// `joint_position`, `joint_velocity`, `wrench`, `gripper`, `ee_pose`, `action` or `other`.
    pub kind: String,
    /// One name per channel.
    pub channel_names: Vec<String>,
    /// Samples.
    pub sample_count: u64,
    /// `f32` or `f64`, as in the source.
    pub value_type: String,
    /// Joint lower limits, when given.
    pub lower: Option<Vec<f64>>,
    /// Joint upper limits, when given.
    pub upper: Option<Vec<f64>>,
    /// Sample timing.
    pub timing: Timing,
}

/// The stream kinds the native format names.
pub const STREAM_KINDS: [&str; 7] =
    ["joint_position", "joint_velocity", "wrench", "gripper", "ee_pose", "action", "other"];

/// Checks the parser's manifest against the files it claims to have written: the server
/// trusts no number it has not seen on disk.
pub(crate) fn verify(dir: &Path, m: &Manifest) -> Result<(), IngestError> {
    verify_in(&Source::Folder(dir), m)
}

/// [`verify`] against any media source: `cairn fsck` runs it again on committed media, in the
/// local folder or in the bucket.
pub(crate) fn verify_in(source: &Source<'_>, m: &Manifest) -> Result<(), IngestError> {
    let bad = |msg: String| IngestError::Io(format!("parser output rejected: {msg}"));
    if m.version != MANIFEST_VERSION {
        return Err(bad(format!("manifest version {}", m.version)));
    }
    if m.cameras.is_empty() || m.reference_camera >= m.cameras.len() {
        return Err(bad("no reference camera".into()));
    }
    let ref_frames = m.cameras[m.reference_camera].frame_count;
    for (i, c) in m.cameras.iter().enumerate() {
        let pack = FramePack::open_in(source, &format!("cam{i}")).map_err(|e| bad(e.to_string()))?;
        let thumbs = FramePack::open_in(source, &format!("cam{i}.thumb")).map_err(|e| bad(e.to_string()))?;
        if pack.len() as u64 != c.frame_count || thumbs.len() as u64 != c.frame_count {
            return Err(bad(format!("camera {} frame count", c.name)));
        }
        let align = source.read_u32s(&format!("cam{i}.align")).map_err(|e| bad(e.to_string()))?;
        if align.len() as u64 != ref_frames || align.iter().any(|a| u64::from(*a) >= c.frame_count) {
            return Err(bad(format!("camera {} alignment", c.name)));
        }
    }
    for (i, s) in m.streams.iter().enumerate() {
        let f = StreamFile::open_in(source, &format!("stream{i}.bin")).map_err(|e| bad(e.to_string()))?;
        if f.samples() != s.sample_count || f.channels() != s.channel_names.len() {
            return Err(bad(format!("stream {} shape", s.name)));
        }
        let align = source.read_u32s(&format!("stream{i}.align")).map_err(|e| bad(e.to_string()))?;
        if align.len() as u64 != ref_frames || align.iter().any(|a| u64::from(*a) >= s.sample_count) {
            return Err(bad(format!("stream {} alignment", s.name)));
        }
    }
    Ok(())
}
