//! Episodes, their batches, cameras and streams, as the store returns them.

use crate::media::timing::Timing;
use serde::Serialize;
use utoipa::ToSchema;

/// A batch: a set of episodes of one project that agreement is computed over.
#[derive(Clone, Debug, PartialEq, Serialize, ToSchema)]
pub struct Batch {
    pub id: i64,
    pub project_id: i64,
    /// Name, unique in the project.
    pub name: String,
    /// Creation time, unix ms.
    pub created_ms: i64,
    /// Episodes in the batch.
    pub episode_count: i64,
}

/// An episode without its cameras and streams (list views).
#[derive(Clone, Debug, PartialEq, Serialize, ToSchema)]
pub struct EpisodeSummary {
    pub id: i64,
    pub project_id: i64,
    pub batch_id: i64,
    /// Batch name.
    pub batch: String,
    /// The source file's name (`<file>#<part>` for one episode of a file of several).
    pub source_name: String,
    /// The source file's size, bytes.
    pub source_bytes: i64,
    /// The content identity: SHA-256 of the source file, followed by `#<part>` for one
    /// episode of a file of several (`crate::ingest::identity`).
    pub content_hash: String,
    /// `aloha`, `cairn.episode.v1`, `flat` or `robomimic`.
    pub format: String,
    /// Task text from the file, if any.
    pub task: Option<String>,
    /// Robot, if the file says.
    pub robot: Option<String>,
    /// Operator, if the file says.
    pub operator: Option<String>,
    /// Earliest sample or frame time, ns (the file's own clock).
    pub start_ns: i64,
    /// Length, ns.
    pub duration_ns: i64,
    /// The camera whose frames are the annotation timeline.
    pub reference_camera: String,
    /// Frames of the reference camera.
    pub frame_count: i64,
    /// Ingest time, unix ms.
    pub created_ms: i64,
}

/// A camera of an episode.
#[derive(Clone, Debug, PartialEq, Serialize, ToSchema)]
pub struct Camera {
    /// Position in the episode (media files `cam<index>`).
    #[serde(skip)]
    pub index: i64,
    pub name: String,
    /// Frames.
    pub frame_count: i64,
    /// Pixels.
    pub width: i64,
    /// Pixels.
    pub height: i64,
    /// Frames per second (from the median frame interval).
    pub fps: f64,
    /// `jpeg` (served as recorded) or `raw` (encoded at ingest).
    pub source: String,
    /// `rgb`, or `bgr` when the served JPEG bytes carry OpenCV's red/blue swap (display with R
    /// and B exchanged; thumbnails are already corrected).
    pub color_order: String,
    /// Frame timing.
    pub timing: Timing,
    /// The clock offset a lead applied, ns: how late this camera's stamps are (its frame
    /// stamped t is shown at t − offset on the episode's timeline; 0 as recorded).
    pub clock_offset_ns: i64,
}

/// A sensor stream of an episode.
#[derive(Clone, Debug, PartialEq, Serialize, ToSchema)]
pub struct Stream {
    /// Position in the episode (media files `stream<index>`).
    #[serde(skip)]
    pub index: i64,
    pub name: String,
    /// `joint_position`, `joint_velocity`, `wrench`, `gripper`, `ee_pose`, `action` or `other`.
    pub kind: String,
    /// One name per channel.
    pub channel_names: Vec<String>,
    /// Sample rate, Hz (from the median interval).
    pub rate_hz: f64,
    /// Samples.
    pub sample_count: i64,
    /// `f32` or `f64`.
    pub value_type: String,
    /// Joint lower limits, when the source gives them.
    pub lower: Option<Vec<f64>>,
    /// Joint upper limits, when the source gives them.
    pub upper: Option<Vec<f64>>,
    /// Sample timing: rate, jitter, gaps.
    pub timing: Timing,
    /// The clock offset a lead applied, ns: how late this stream's stamps are (0 as recorded).
    pub clock_offset_ns: i64,
}

/// An episode with everything the viewer needs.
#[derive(Clone, Debug, PartialEq, Serialize, ToSchema)]
pub struct EpisodeDetail {
    #[serde(flatten)]
    pub episode: EpisodeSummary,
    pub cameras: Vec<Camera>,
    pub streams: Vec<Stream>,
    /// Format-specific attributes from the file.
    pub attrs: serde_json::Value,
    /// Folder of the media (internal).
    #[serde(skip)]
    pub media_key: String,
}
