//! One episode's rows of `data/…/file-….parquet`: every vector feature's aligned samples,
//! the per-frame phase, the capture time and lerobot's five index columns, with each
//! feature's episode statistics computed from exactly the values written.

use super::super::episode::{ExportContext, ExportEpisode};
use super::super::writer::ExportError;
use super::info::{CAPTURE_KEY, Layout};
use super::parquet::{Column, Values};
use super::source;
use super::stats::FeatureStats;

/// Where the episode goes in the dataset.
pub struct Position {
    /// `episode_index`.
    pub episode_index: i64,
    /// `index` of its first row.
    pub first_index: i64,
    /// `task_index`.
    pub task_index: i64,
}

/// Columns (in schema order, cameras excluded) and the statistics of each feature.
pub struct Frames {
    /// Columns before the camera columns (vector features).
    pub head: Vec<Column>,
    /// Columns after the camera columns (phases, capture time, index columns).
    pub tail: Vec<Column>,
    /// Statistics per feature key, in the same order.
    pub stats: Vec<(String, FeatureStats)>,
}

fn stats_of_scalars(values: &[f64]) -> FeatureStats {
    FeatureStats::of_columns(&[values.to_vec()], values.len() as u64, false)
}

/// The per-frame phase index of one lane: -1 outside segments.
pub fn phase_column(
    ctx: &ExportContext,
    ep: &ExportEpisode,
    arm: Option<&str>,
    rows: usize,
) -> Result<Vec<i64>, ExportError> {
    let mut out = vec![-1i64; rows];
    for s in ep.label.record.segments.iter().filter(|s| s.arm.as_deref() == arm) {
        let Some(p) = ctx.phase_names.iter().position(|n| n == &s.phase) else {
            return Err(ExportError::Media {
                episode: ep.detail.episode.id,
                message: format!(
                    "segment phase {:?} is not one of the protocol's phases ({})",
                    s.phase,
                    ctx.phase_names.join(", ")
                ),
            });
        };
        let (a, b) = (usize::try_from(s.start_frame).unwrap_or(0), usize::try_from(s.end_frame).unwrap_or(0).min(rows));
        for v in out.iter_mut().take(b).skip(a) {
            *v = i64::try_from(p).unwrap_or(-1);
        }
    }
    Ok(out)
}

/// Builds the episode's columns and statistics.
pub fn frames(ctx: &ExportContext, layout: &Layout, ep: &ExportEpisode, pos: &Position) -> Result<Frames, ExportError> {
    let rows = source::rows(ep);
    let mut head = Vec::new();
    let mut stats = Vec::new();
    for v in &layout.vectors {
        let mut dims: Vec<Vec<f64>> = Vec::new();
        for name in &v.streams {
            let stream = ep.detail.streams.iter().find(|s| &s.name == name).ok_or_else(|| ExportError::Media {
                episode: ep.detail.episode.id,
                message: format!("no stream {name:?}"),
            })?;
            dims.extend(source::aligned_channels(ep, stream)?);
        }
        if !v.f64 {
            // The statistics describe the float32 values that are written.
            #[expect(clippy::cast_possible_truncation, reason = "float32 feature from float32 streams")]
            dims.iter_mut().for_each(|d| d.iter_mut().for_each(|x| *x = f64::from(*x as f32)));
        }
        let flat: Vec<f64> = (0..rows).flat_map(|k| dims.iter().map(move |d| d[k])).collect();
        let shape = vec![dims.len()];
        #[expect(clippy::cast_possible_truncation, reason = "exact: the values are float32 already")]
        let values = if v.f64 {
            Values::F64Tensor(shape, flat)
        } else {
            Values::F32Tensor(shape, flat.iter().map(|&x| x as f32).collect())
        };
        stats.push((v.key.clone(), FeatureStats::of_columns(&dims, rows as u64, false)));
        head.push(Column::new(v.key.clone(), values));
    }
    let mut tail = Vec::new();
    let push =
        |key: &str, values: Values, f: Vec<f64>, tail: &mut Vec<Column>, stats: &mut Vec<(String, FeatureStats)>| {
            stats.push((key.to_owned(), stats_of_scalars(&f)));
            tail.push(Column::new(key, values));
        };
    #[expect(clippy::cast_precision_loss, reason = "statistics are floats in lerobot too")]
    let ints = |v: Vec<i64>| (v.iter().map(|&x| x as f64).collect::<Vec<f64>>(), Values::I64(v));
    for (key, arm) in &layout.phase_keys {
        let (f, v) = ints(phase_column(ctx, ep, arm.as_deref(), rows)?);
        push(key, v, f, &mut tail, &mut stats);
    }
    // Seconds since the episode's first recorded sample: float64 keeps nanoseconds for hours,
    // and its statistics stay meaningful (squares of raw 1.7e18 ns overflow).
    let origin = ep.detail.episode.start_ns;
    #[expect(clippy::cast_precision_loss, reason = "differences within one episode")]
    let capture: Vec<f64> = source::capture_times(ep)?.iter().map(|&t| (t - origin) as f64 / 1e9).collect();
    push(CAPTURE_KEY, Values::F64(capture.clone()), capture, &mut tail, &mut stats);
    // lerobot's `add_frame`: timestamp = frame_index / fps, stored as float32.
    #[expect(clippy::cast_possible_truncation, reason = "float32 is lerobot's timestamp type")]
    let ts: Vec<f32> = (0..rows).map(|k| (k as f64 / f64::from(layout.fps)) as f32).collect();
    let tsf = ts.iter().map(|&t| f64::from(t)).collect();
    push("timestamp", Values::F32(ts), tsf, &mut tail, &mut stats);
    let n = i64::try_from(rows).unwrap_or(i64::MAX);
    for (key, v) in [
        ("frame_index", (0..n).collect::<Vec<i64>>()),
        ("episode_index", vec![pos.episode_index; rows]),
        ("index", (0..n).map(|k| pos.first_index + k).collect()),
        ("task_index", vec![pos.task_index; rows]),
    ] {
        let (f, v) = ints(v);
        push(key, v, f, &mut tail, &mut stats);
    }
    Ok(Frames { head, tail, stats })
}
