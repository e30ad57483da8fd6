//! What [`super::EpisodeMedia`] answers with: plain, serialisable values in **episode time**
//! (ns since the episode's `start_ns`, so that they fit a JavaScript number exactly). The API
//! serialises them as they are; nothing here knows about HTTP.

use serde::Serialize;
use std::collections::BTreeMap;
use utoipa::ToSchema;

/// Values per channel, serialised at the stream's own precision (a float32 stream prints
/// shortest float32 digits: half the bytes of float64, and still exact).
#[derive(Clone, Debug, PartialEq, Serialize)]
#[serde(untagged)]
pub enum Columns {
    /// float32 streams.
    F32(Vec<Vec<f32>>),
    /// float64 streams.
    F64(Vec<Vec<f64>>),
}

impl Columns {
    /// `values` as read (float64), narrowed back to float32 when the stream stores float32.
    #[expect(clippy::cast_possible_truncation, reason = "the values were float32 in the source")]
    pub fn of(values: Vec<Vec<f64>>, f32: bool) -> Columns {
        if f32 {
            Columns::F32(values.into_iter().map(|c| c.into_iter().map(|v| v as f32).collect()).collect())
        } else {
            Columns::F64(values)
        }
    }
}

/// A stream window: exact samples or min/max buckets, columnar per channel.
#[derive(Clone, Debug, PartialEq, Serialize, ToSchema)]
pub struct StreamWindow {
    /// Stream name.
    pub stream: String,
    /// Channel names, in the order of `values` / `min` / `max`.
    pub channel_names: Vec<String>,
    /// `exact` or `minmax`.
    pub mode: &'static str,
    /// Episode time of each sample (exact) or of each bucket's first sample (minmax), ns.
    pub t_ns: Vec<i64>,
    /// Exact: the index of the first sample returned (sample i is `first_index + i`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub first_index: Option<u64>,
    /// Exact: `values[channel][i]`.
    #[serde(skip_serializing_if = "Option::is_none")]
    #[schema(value_type = Option<Vec<Vec<f64>>>)]
    pub values: Option<Columns>,
    /// Minmax: samples per bucket.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub bucket_samples: Option<u64>,
    /// Minmax: `min[channel][bucket]`.
    #[serde(skip_serializing_if = "Option::is_none")]
    #[schema(value_type = Option<Vec<Vec<f64>>>)]
    pub min: Option<Columns>,
    /// Minmax: `max[channel][bucket]`.
    #[serde(skip_serializing_if = "Option::is_none")]
    #[schema(value_type = Option<Vec<Vec<f64>>>)]
    pub max: Option<Columns>,
}

/// One stream's sample nearest to a frame.
#[derive(Clone, Debug, PartialEq, Serialize, ToSchema)]
pub struct SampleAt {
    /// Sample index in the stream.
    pub sample_index: u32,
    /// The sample's episode time, ns.
    pub t_ns: i64,
    pub channel_names: Vec<String>,
    /// The sample's values.
    pub values: Vec<f64>,
}

/// Everything at one reference-camera frame.
#[derive(Clone, Debug, PartialEq, Serialize, ToSchema)]
pub struct FrameValues {
    /// Reference-camera frame index.
    pub frame: u64,
    /// The frame's episode time, ns.
    pub t_ns: i64,
    /// Per camera, its frame nearest to this one.
    pub cameras: BTreeMap<String, u32>,
    /// Per stream, its sample nearest to this frame.
    pub streams: BTreeMap<String, SampleAt>,
}

/// The timeline: reference-frame times and, per camera and stream, the index nearest to each
/// reference frame.
#[derive(Clone, Debug, PartialEq, Serialize, ToSchema)]
pub struct Alignment {
    pub reference_camera: String,
    /// Episode time of each reference frame, ns.
    pub frame_t_ns: Vec<i64>,
    /// Per camera: its frame nearest to each reference frame.
    pub cameras: BTreeMap<String, Vec<u32>>,
    /// Per stream: its sample nearest to each reference frame.
    pub streams: BTreeMap<String, Vec<u32>>,
}
