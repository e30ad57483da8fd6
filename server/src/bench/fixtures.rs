//! Synthetic benchmark inputs, written with the HDF5 library in the formats' real layouts.

use crate::ingest::imaging;
use hdf5::types::{VarLenArray, VarLenUnicode};
use ndarray::{Array1, Array2, Array4, s};
use std::path::Path;
use std::str::FromStr;

/// A camera image with texture (so JPEG encoding costs what it costs on real footage).
pub(crate) fn image(k: usize, cam: usize, h: usize, w: usize) -> Vec<u8> {
    textured(k, cam, h, w, 31)
}

/// [`image`] with pixel noise below `noise + 1` levels: 31 for camera footage, 3 for the
/// smoother look of a simulator's render.
fn textured(k: usize, cam: usize, h: usize, w: usize, noise: u32) -> Vec<u8> {
    let mut px = Vec::with_capacity(h * w * 3);
    let mut seed = (k as u32).wrapping_mul(2_654_435_761) ^ (cam as u32).wrapping_mul(40503);
    for y in 0..h {
        for x in 0..w {
            seed ^= seed << 13;
            seed ^= seed >> 17;
            seed ^= seed << 5;
            let n = (seed & noise) as usize;
            let moving = ((x + 3 * k) / 40 + y / 40) % 2 * 60;
            px.push(((x * 255 / w + n + moving) % 256) as u8);
            px.push(((y * 255 / h + n) % 256) as u8);
            px.push(((cam * 60 + n + moving / 2) % 256) as u8);
        }
    }
    px
}

/// An ALOHA episode: `t` rows, `cams` cameras of `h × w`, raw or JPEG (padded rows).
pub fn aloha(path: &Path, t: usize, cams: usize, h: usize, w: usize, jpeg: bool) -> anyhow::Result<()> {
    let file = hdf5::File::create(path)?;
    file.new_attr::<bool>().create("sim")?.write_scalar(&false)?;
    file.new_attr::<bool>().create("compress")?.write_scalar(&jpeg)?;
    let q = Array2::<f32>::from_shape_fn((t, 14), |(i, j)| ((i as f32) * 0.01 + j as f32).sin());
    for name in ["observations/qpos", "observations/qvel", "observations/effort", "action"] {
        file.new_dataset_builder().with_data(&q).create(name)?;
    }
    for c in 0..cams {
        let name = format!("observations/images/cam{c}");
        if jpeg {
            let frames: Vec<Vec<u8>> = (0..t)
                .map(|k| imaging::encode_rgb(&image(k, c, h, w), w, h, 50).map_err(anyhow::Error::msg))
                .collect::<anyhow::Result<_>>()?;
            let p = frames.iter().map(Vec::len).max().unwrap_or(0);
            let mut padded = Array2::<u8>::zeros((t, p));
            for (k, f) in frames.iter().enumerate() {
                padded.slice_mut(s![k, ..f.len()]).assign(&Array1::from(f.clone()));
            }
            file.new_dataset_builder().chunk((1, p)).with_data(&padded).create(name.as_str())?;
        } else {
            let ds = file.new_dataset::<u8>().chunk((1, h, w, 3)).shape((t, h, w, 3)).create(name.as_str())?;
            for k in 0..t {
                let frame = Array4::from_shape_vec((1, h, w, 3), image(k, c, h, w))?;
                ds.write_slice(&frame, s![k..k + 1, .., .., ..])?;
            }
        }
    }
    file.close()?;
    Ok(())
}

/// JPEG frames of a simulator's render for [`aloha_sim`]: `t` per camera, quality 50 as
/// ALOHA's recorder writes them (`cv2.imencode`), encoded once and shared by every file.
pub fn sim_frames(t: usize, cams: usize, h: usize, w: usize) -> anyhow::Result<Vec<Vec<Vec<u8>>>> {
    (0..cams)
        .map(|c| {
            (0..t)
                .map(|k| imaging::encode_rgb(&textured(k, c, h, w, 3), w, h, 50).map_err(anyhow::Error::msg))
                .collect()
        })
        .collect()
}

/// A compressed ALOHA sim episode as act-plus-plus writes one: `frames` (from [`sim_frames`],
/// rotated by `seed` so that every file has content of its own) as zero-padded JPEG rows,
/// `/compress_len`, `sim = true`, 14-joint streams.
pub fn aloha_sim(path: &Path, frames: &[Vec<Vec<u8>>], seed: usize) -> anyhow::Result<()> {
    let t = frames.first().map_or(0, Vec::len);
    let file = hdf5::File::create(path)?;
    file.new_attr::<bool>().create("sim")?.write_scalar(&true)?;
    file.new_attr::<bool>().create("compress")?.write_scalar(&true)?;
    let q = Array2::<f32>::from_shape_fn((t, 14), |(i, j)| ((i + seed) as f32 * 0.01 + j as f32).sin());
    for name in ["observations/qpos", "observations/qvel", "observations/effort", "action"] {
        file.new_dataset_builder().with_data(&q).create(name)?;
    }
    let p = frames.iter().flatten().map(Vec::len).max().unwrap_or(0);
    let mut lens = Array2::<f32>::zeros((frames.len(), t));
    for (c, cam) in frames.iter().enumerate() {
        let mut padded = Array2::<u8>::zeros((t, p));
        for k in 0..t {
            let f = &cam[(k + seed) % t];
            padded.slice_mut(s![k, ..f.len()]).assign(&ndarray::ArrayView1::from(f.as_slice()));
            lens[[c, k]] = f.len() as f32;
        }
        let name = format!("observations/images/cam{c}");
        file.new_dataset_builder().chunk((1, p)).with_data(&padded).create(name.as_str())?;
    }
    file.new_dataset_builder().with_data(&lens).create("compress_len")?;
    file.close()?;
    Ok(())
}

/// A native episode with one long stream: `secs` seconds at `rate` Hz of `channels` channels
/// (`/streams/force`), and a small 1 fps camera to anchor the timeline.
pub fn long_stream(path: &Path, secs: usize, rate: usize, channels: usize) -> anyhow::Result<()> {
    let file = hdf5::File::create(path)?;
    file.new_attr::<VarLenUnicode>().create("format")?.write_scalar(&VarLenUnicode::from_str("cairn.episode.v1")?)?;
    let t0: i64 = 1_700_000_000_000_000_000;
    let frame = imaging::encode_rgb(&image(0, 0, 32, 32), 32, 32, 80).map_err(anyhow::Error::msg)?;
    let cam_t: Vec<i64> = (0..secs as i64).map(|i| t0 + i * 1_000_000_000).collect();
    let frames: Vec<VarLenArray<u8>> = (0..secs).map(|_| VarLenArray::from_slice(&frame)).collect();
    file.new_dataset_builder().with_data(&Array1::from(cam_t)).create("cameras/ref/timestamps")?;
    file.new_dataset_builder().with_data(&Array1::from(frames)).create("cameras/ref/jpeg")?;
    let n = secs * rate;
    let step = 1_000_000_000 / rate as i64;
    let t: Vec<i64> = (0..n as i64).map(|i| t0 + i * step).collect();
    let values = Array2::<f32>::from_shape_fn((n, channels), |(i, c)| {
        let x = i as f32 / rate as f32;
        (x * (0.3 + c as f32 * 0.11)).sin() * 10.0 + ((i * 7 + c * 13) % 17) as f32 * 0.05
    });
    let g = file.create_group("streams/force")?;
    g.new_attr::<VarLenUnicode>().create("kind")?.write_scalar(&VarLenUnicode::from_str("wrench")?)?;
    file.new_dataset_builder().with_data(&Array1::from(t)).create("streams/force/timestamps")?;
    file.new_dataset_builder().with_data(&values).create("streams/force/values")?;
    file.close()?;
    Ok(())
}
