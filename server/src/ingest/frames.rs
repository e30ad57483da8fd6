//! Reading camera frames out of HDF5 datasets, one frame at a time, in the three layouts the
//! formats use: raw `uint8 (N, H, W, 3)`, zero-padded JPEG rows `uint8 (N, P)` (ALOHA), and
//! variable-length JPEG `vlen uint8 (N,)` (native).

use super::IngestError;
use super::h5::fmt_shape;
use super::source::{CameraHeader, EpisodeSink, FrameCoding};
use hdf5::Dataset;
use hdf5::types::{IntSize, TypeDescriptor, VarLenArray};
use ndarray::s;

/// Bytes of padded JPEG rows read at once.
const BLOCK_BYTES: usize = 4 << 20;

/// How a camera dataset stores its frames.
pub enum Layout {
    /// `uint8 (N, H, W, 3)`.
    Raw {
        /// Height.
        height: usize,
        /// Width.
        width: usize,
    },
    /// `uint8 (N, P)`, JPEG bytes zero-padded to P.
    PaddedJpeg,
    /// `vlen uint8 (N,)`.
    VarLenJpeg,
}

/// Works out the layout of a camera dataset and its frame count, or says what is wrong.
pub fn layout(ds: &Dataset, path: &str) -> Result<(Layout, usize), IngestError> {
    let desc = ds.dtype().and_then(|t| t.to_descriptor()).map_err(|e| IngestError::invalid(format!("{path}: {e}")))?;
    let shape = ds.shape();
    match (&desc, shape.as_slice()) {
        (TypeDescriptor::Unsigned(IntSize::U1), [n, h, w, 3]) => Ok((Layout::Raw { height: *h, width: *w }, *n)),
        (TypeDescriptor::Unsigned(IntSize::U1), [n, _p]) => Ok((Layout::PaddedJpeg, *n)),
        (TypeDescriptor::VarLenArray(inner), [n]) if matches!(**inner, TypeDescriptor::Unsigned(IntSize::U1)) => {
            Ok((Layout::VarLenJpeg, *n))
        }
        (TypeDescriptor::Unsigned(IntSize::U1), _) => Err(IngestError::invalid(format!(
            "{path} has shape {}, expected (N, H, W, 3) RGB frames or (N, P) JPEG rows",
            fmt_shape(&shape)
        ))),
        _ => Err(IngestError::invalid(format!("{path} has type {desc}, expected uint8 images"))),
    }
}

/// Strips the zero padding after a JPEG's end-of-image marker and checks the markers.
pub fn trim_jpeg<'a>(row: &'a [u8], path: &str, k: usize) -> Result<&'a [u8], IngestError> {
    let end = row.iter().rposition(|b| *b != 0).map_or(0, |i| i + 1);
    let jpeg = &row[..end];
    if jpeg.len() < 4 || jpeg[..2] != [0xFF, 0xD8] {
        return Err(IngestError::invalid(format!("{path} row {k} is not a JPEG (no start-of-image marker)")));
    }
    if jpeg[jpeg.len() - 2..] != [0xFF, 0xD9] {
        return Err(IngestError::invalid(format!("{path} row {k} is not a complete JPEG (no end-of-image marker)")));
    }
    Ok(jpeg)
}

/// Announces a camera and streams all its frames into `sink`. A refusal from the sink (a
/// frame that does not decode, a size that changes) is prefixed with the dataset's path.
pub fn send_camera(
    ds: &Dataset,
    path: &str,
    name: &str,
    timestamps: Vec<i64>,
    bgr: bool,
    sink: &mut dyn EpisodeSink,
) -> Result<(), IngestError> {
    send_frames(ds, path, name, timestamps, bgr, sink).map_err(|e| match e {
        IngestError::Invalid(m) if !super::pipeline::names_dataset(&m) => IngestError::Invalid(format!("{path}: {m}")),
        e => e,
    })
}

fn send_frames(
    ds: &Dataset,
    path: &str,
    name: &str,
    timestamps: Vec<i64>,
    bgr: bool,
    sink: &mut dyn EpisodeSink,
) -> Result<(), IngestError> {
    let (layout, n) = layout(ds, path)?;
    if n != timestamps.len() {
        return Err(IngestError::invalid(format!("{path} has {n} frames, expected {}", timestamps.len())));
    }
    let read_err = |k: usize, e: hdf5::Error| IngestError::invalid(format!("{path}: cannot read frame {k}: {e}"));
    match layout {
        Layout::Raw { height, width } => {
            if height == 0 || width == 0 {
                return Err(IngestError::invalid(format!("{path} has empty frames ({height}×{width})")));
            }
            sink.begin_camera(CameraHeader {
                name: name.to_owned(),
                timestamps,
                coding: FrameCoding::Raw,
                bgr: false,
                size: Some((width, height)),
            })?;
            for k in 0..n {
                let frame = ds.read_slice::<u8, _, ndarray::Ix3>(s![k, .., .., ..]).map_err(|e| read_err(k, e))?;
                // Standard layout from a fresh read: the raw vector is the frame, no copy.
                let (raw, _) = frame.into_raw_vec_and_offset();
                sink.frame(raw)?;
            }
        }
        Layout::PaddedJpeg => {
            sink.begin_camera(CameraHeader {
                name: name.to_owned(),
                timestamps,
                coding: FrameCoding::Jpeg,
                bgr,
                size: None,
            })?;
            // Rows in blocks of about 4 MiB: one HDF5 read per block rather than per frame
            // (each read costs a selection and a chunk lookup, as much as a small frame).
            let width = ds.shape().get(1).copied().unwrap_or(1).max(1);
            let step = (BLOCK_BYTES / width).clamp(1, 64);
            for first in (0..n).step_by(step) {
                let last = (first + step).min(n);
                let rows = ds.read_slice_2d::<u8, _>(s![first..last, ..]).map_err(|e| read_err(first, e))?;
                for (j, row) in rows.outer_iter().enumerate() {
                    let copied;
                    let bytes = match row.as_slice() {
                        Some(b) => b,
                        None => {
                            copied = row.to_vec();
                            &copied
                        }
                    };
                    sink.frame(trim_jpeg(bytes, path, first + j)?.to_vec())?;
                }
            }
        }
        Layout::VarLenJpeg => {
            sink.begin_camera(CameraHeader {
                name: name.to_owned(),
                timestamps,
                coding: FrameCoding::Jpeg,
                bgr,
                size: None,
            })?;
            for k in 0..n {
                let one = ds.read_slice_1d::<VarLenArray<u8>, _>(s![k..k + 1]).map_err(|e| read_err(k, e))?;
                let bytes = one.first().map(|v| v.as_slice().to_vec()).unwrap_or_default();
                sink.frame(trim_jpeg(&bytes, path, k)?.to_vec())?;
            }
        }
    }
    sink.end_camera()
}
