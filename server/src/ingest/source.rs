//! The episode-source interface: one module per file format reads its layout and hands
//! cameras and streams to an [`EpisodeSink`]. Adding a format (LeRobot, ROS 2 MCAP) means one
//! more [`EpisodeSource`] in [`sources`]; nothing downstream changes.

use super::IngestError;
use std::path::Path;

/// Options that change how a file is read.
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
pub struct ReadOptions {
    /// Seconds between rows for formats with an implicit timeline (ALOHA). Default 0.02.
    pub dt_secs: f64,
    /// Whether ALOHA JPEGs carry OpenCV's red/blue swap (true for every ALOHA recorder;
    /// false for files whose JPEGs were written from BGR arrays or by another tool).
    pub aloha_jpeg_bgr: bool,
    /// Largest uncompressed size a dataset may declare, in bytes.
    pub max_dataset_bytes: u64,
    /// ROS 2 bags: the topic mapping (`cairn ingest --topics FILE`), when given.
    #[serde(default)]
    pub topics: Option<super::ros_topics::TopicMap>,
}

impl Default for ReadOptions {
    fn default() -> Self {
        ReadOptions { dt_secs: 0.02, aloha_jpeg_bgr: true, max_dataset_bytes: 64 << 30, topics: None }
    }
}

/// How a camera's frames arrive.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FrameCoding {
    /// Raw RGB arrays, `height × width × 3`.
    Raw,
    /// JPEG bytes, kept as they are.
    Jpeg,
}

/// A camera as a source announces it, before its frames.
#[derive(Clone, Debug)]
pub struct CameraHeader {
    /// Camera name.
    pub name: String,
    /// Frame times, ns, strictly increasing; one per frame.
    pub timestamps: Vec<i64>,
    /// Raw or JPEG.
    pub coding: FrameCoding,
    /// Whether stored JPEG bytes have R and B swapped (OpenCV on RGB arrays).
    pub bgr: bool,
    /// Width and height, when known up front (raw frames).
    pub size: Option<(usize, usize)>,
}

/// A whole sensor stream.
#[derive(Clone, Debug)]
pub struct StreamData {
    /// Stream name.
    pub name: String,
    /// One of [`super::manifest::STREAM_KINDS`].
    pub kind: String,
    /// One name per channel.
    pub channel_names: Vec<String>,
    /// Sample times, ns, strictly increasing.
    pub timestamps: Vec<i64>,
    /// `values[c][i]`.
    pub values: Vec<Vec<f64>>,
    /// Whether the source stored float64 (else float32 or integers).
    pub f64: bool,
    /// Joint limits, when the source gives them.
    pub lower: Option<Vec<f64>>,
    /// Joint limits, when the source gives them.
    pub upper: Option<Vec<f64>>,
}

/// Episode-level facts a source reports.
#[derive(Clone, Debug, Default)]
pub struct EpisodeFacts {
    /// Format name.
    pub format: String,
    /// Task text.
    pub task: Option<String>,
    pub robot: Option<String>,
    pub operator: Option<String>,
    /// Other scalar root attributes.
    pub attrs: std::collections::BTreeMap<String, String>,
    /// The name of the reference camera.
    pub reference_camera: String,
}

/// Receives an episode, piece by piece, so that frames never all sit in memory at once.
pub trait EpisodeSink {
    /// A camera starts; its frames follow in order.
    fn begin_camera(&mut self, header: CameraHeader) -> Result<(), IngestError>;
    /// The next frame of the current camera (raw RGB or JPEG, as announced).
    fn frame(&mut self, data: Vec<u8>) -> Result<(), IngestError>;
    /// The current camera is complete.
    fn end_camera(&mut self) -> Result<(), IngestError>;
    /// A whole stream.
    fn stream(&mut self, stream: StreamData) -> Result<(), IngestError>;
}

/// An opened input file, by container.
pub enum Input<'a> {
    /// An HDF5 file (opened once, shared by every HDF5 source's detection).
    Hdf5 {
        /// Where it is.
        path: &'a Path,
        /// The open file.
        file: &'a hdf5::File,
        /// The episode to read, for a file that holds several ([`EpisodeSource::parts`]).
        part: Option<&'a str>,
    },
    /// A LeRobot dataset folder (it holds `meta/info.json`; [`super::lerobot`]).
    LeRobot {
        /// The dataset folder.
        dir: &'a Path,
        /// The episode to read (`episode_<N>`); `None` lists them.
        part: Option<&'a str>,
    },
    /// An MCAP file (a ROS 2 bag), read by its source in passes of its own.
    Mcap {
        /// Where it is.
        path: &'a Path,
        /// The episode to read, for a bag split into several ([`EpisodeSource::parts`]).
        part: Option<&'a str>,
        /// The topic mapping, when given.
        topics: Option<&'a super::ros_topics::TopicMap>,
    },
}

/// One episode file format.
pub trait EpisodeSource: Sync {
    /// The format's name, stored with each episode.
    fn format(&self) -> &'static str;
    /// The format's name for people (`ALOHA`), in the list of what Cairn reads.
    fn label(&self) -> &'static str;
    /// What [`EpisodeSource::accepts`] looks for, for the message of a file no source accepts
    /// (`an /observations group`).
    fn looks_for(&self) -> &'static str;
    /// Whether this source reads HDF5 files (named under "HDF5 (…)" in the list of formats).
    fn hdf5(&self) -> bool {
        true
    }
    /// Whether this source reads `input` (cheap: a root attribute, a dataset's presence).
    fn accepts(&self, input: &Input<'_>) -> bool;
    /// The episodes of a file that holds several (robomimic's `demo_<N>` groups), each checked
    /// as far as it can be without reading its frames, so that a bad file is refused before
    /// any of its episodes is stored; `None` for a file of one episode (the default).
    fn parts(&self, _input: &Input<'_>) -> Result<Option<Vec<String>>, IngestError> {
        Ok(None)
    }
    /// The options that change what this source writes, as (name, value): part of the media
    /// key ([`super::identity::media_key`]). None by default.
    fn media_options(&self, _opts: &ReadOptions) -> Vec<(&'static str, String)> {
        Vec::new()
    }
    /// Reads the episode (the part named in `input`, for a file of several) into `sink`.
    fn read(
        &self,
        input: &Input<'_>,
        opts: &ReadOptions,
        sink: &mut dyn EpisodeSink,
    ) -> Result<EpisodeFacts, IngestError>;
}

/// The formats Cairn reads, for people: `HDF5 (ALOHA, native cairn.episode.v1, …)`. Built
/// from [`sources`], so a new source is named in every refusal without another edit.
pub fn readable_formats() -> String {
    let hdf5: Vec<&str> = sources().iter().filter(|s| s.hdf5()).map(|s| s.label()).collect();
    let others: Vec<&str> =
        container_sources().iter().chain(sources().iter().filter(|s| !s.hdf5())).map(|s| s.label()).collect();
    format!("HDF5 ({}), {}", hdf5.join(", "), others.join(", "))
}

/// What each HDF5 layout is recognised by: `ALOHA: an /observations group; …`.
pub fn hdf5_signatures() -> String {
    let hdf5 = sources().into_iter().filter(|s| s.hdf5());
    hdf5.map(|s| format!("{}: {}", s.label(), s.looks_for())).collect::<Vec<_>>().join("; ")
}

/// The source whose [`EpisodeSource::format`] is `format` (the parser's manifest names it).
pub fn by_format(format: &str) -> Option<&'static dyn EpisodeSource> {
    sources().into_iter().chain(container_sources()).find(|s| s.format() == format)
}

/// The sources of containers other than HDF5, each recognised by its container's signature
/// in [`super::child::parse`].
pub fn container_sources() -> [&'static dyn EpisodeSource; 1] {
    [&super::mcap::Mcap]
}

/// Every known source, most specific first.
pub fn sources() -> [&'static dyn EpisodeSource; 5] {
    [
        &super::native::Native,
        &super::aloha::Aloha,
        &super::robomimic::Robomimic,
        &super::flat::Flat,
        &super::lerobot::LeRobot,
    ]
}
