//! Writing a demo episode as a `cairn.episode.v1` HDF5 file: the reference writer of the
//! native layout described in `docs/formats.md`.

use super::signals::{Plan, Rng};
use super::{FPS, scene};
use crate::ingest::imaging;
use hdf5::types::{VarLenArray, VarLenUnicode};
use ndarray::{Array1, Array2};
use std::path::Path;
use std::str::FromStr;

fn str_attr(loc: &hdf5::Location, name: &str, value: &str) -> hdf5::Result<()> {
    let v = VarLenUnicode::from_str(value).map_err(|e| hdf5::Error::from(e.to_string()))?;
    loc.new_attr::<VarLenUnicode>().create(name)?.write_scalar(&v)
}

fn names_attr(loc: &hdf5::Location, name: &str, values: &[&str]) -> hdf5::Result<()> {
    let v: Vec<VarLenUnicode> = values.iter().filter_map(|s| VarLenUnicode::from_str(s).ok()).collect();
    loc.new_attr::<VarLenUnicode>().shape(v.len()).create(name)?.write(&Array1::from(v))
}

/// Times of a series at `rate` Hz over `seconds`, starting at `t0`, with ±`jitter_ns` of
/// deterministic jitter (never reordering samples).
fn times(t0: i64, rate: f64, seconds: f64, jitter_ns: f64, rng: &mut Rng) -> Vec<i64> {
    let n = (seconds * rate).round() as usize;
    let step = 1e9 / rate;
    (0..n).map(|i| t0 + (i as f64 * step + rng.sym(jitter_ns.min(step * 0.3))).round() as i64).collect()
}

fn stream(
    file: &hdf5::File,
    name: &str,
    kind: &str,
    channels: &[&str],
    t: &[i64],
    values: &Array2<f32>,
    limits: Option<(&[f64], &[f64])>,
) -> hdf5::Result<()> {
    let g = file.create_group(&format!("streams/{name}"))?;
    str_attr(&g, "kind", kind)?;
    names_attr(&g, "channel_names", channels)?;
    if let Some((lo, hi)) = limits {
        g.new_attr::<f64>().shape(lo.len()).create("lower")?.write(&Array1::from(lo.to_vec()))?;
        g.new_attr::<f64>().shape(hi.len()).create("upper")?.write(&Array1::from(hi.to_vec()))?;
    }
    g.new_dataset_builder().with_data(&Array1::from(t.to_vec())).create("timestamps")?;
    g.new_dataset_builder().with_data(values).create("values")?;
    Ok(())
}

/// Writes one demo episode (two or three JPEG cameras, four streams) to `path`.
pub fn write_episode(path: &Path, plan: &Plan, width: usize, height: usize, cameras: usize) -> anyhow::Result<()> {
    let mut rng = Rng::new(plan.seed);
    let t0: i64 = 1_767_225_600_000_000_000 + i64::try_from(plan.seed).unwrap_or(0) * 60_000_000_000;
    let file = hdf5::File::create(path)?;
    str_attr(&file, "format", "cairn.episode.v1")?;
    let task = format!("pick up the {} cube and place it on the white tray", plan.colour.0);
    str_attr(&file, "task", &task)?;
    str_attr(&file, "robot", "franka-sim")?;
    str_attr(&file, "operator", &format!("operator-{}", plan.seed % 3 + 1))?;
    str_attr(&file, "outcome", plan.outcome.as_str())?;

    for (cam, offset) in
        [("front", 0i64), ("wrist", 4_000_000), ("side", 2_000_000)].into_iter().take(cameras.clamp(1, 3))
    {
        let ts = times(t0 + offset, FPS, plan.seconds, 1_000_000.0, &mut rng);
        let mut frames = Vec::with_capacity(ts.len());
        for (k, t) in ts.iter().enumerate() {
            let s = plan.state((t - t0) as f64 / 1e9);
            let (rgb, w, h) = match cam {
                "front" => (scene::front(plan, &s, k, width, height), width, height),
                "side" => (scene::side(plan, &s, k, width, height), width, height),
                _ => (scene::wrist(plan, &s, k, width / 2, height / 2), width / 2, height / 2),
            };
            let jpeg = imaging::encode_rgb(&rgb, w, h, 85).map_err(anyhow::Error::msg)?;
            frames.push(VarLenArray::from_slice(&jpeg));
        }
        let g = file.create_group(&format!("cameras/{cam}"))?;
        g.new_dataset_builder().with_data(&Array1::from(ts)).create("timestamps")?;
        g.new_dataset_builder().with_data(&Array1::from(frames)).create("jpeg")?;
    }

    let joint_t = times(t0, 250.0, plan.seconds, 300_000.0, &mut rng);
    let joints: Vec<[f64; 7]> = joint_t.iter().map(|t| plan.joints(&plan.state((t - t0) as f64 / 1e9))).collect();
    let mut q = Array2::<f32>::zeros((joint_t.len(), 7));
    let mut dq = Array2::<f32>::zeros((joint_t.len(), 7));
    for (i, j) in joints.iter().enumerate() {
        for c in 0..7 {
            q[[i, c]] = (j[c] + rng.sym(0.002)) as f32;
            let (a, b) = (i.saturating_sub(1), (i + 1).min(joints.len() - 1));
            let dt = (joint_t[b] - joint_t[a]).max(1) as f64 / 1e9;
            dq[[i, c]] = ((joints[b][c] - joints[a][c]) / dt) as f32;
        }
    }
    let names = ["joint1", "joint2", "joint3", "joint4", "joint5", "joint6", "joint7"];
    let lower = [-2.9, -1.76, -2.9, -3.07, -2.9, -0.02, -2.9];
    let upper = [2.9, 1.76, 2.9, -0.07, 2.9, 3.75, 2.9];
    stream(&file, "joint_positions", "joint_position", &names, &joint_t, &q, Some((&lower, &upper)))?;
    stream(&file, "joint_velocities", "joint_velocity", &names, &joint_t, &dq, None)?;

    let ft_t = times(t0, 500.0, plan.seconds, 200_000.0, &mut rng);
    let mut ft = Array2::<f32>::zeros((ft_t.len(), 6));
    for (i, t) in ft_t.iter().enumerate() {
        let s = plan.state((t - t0) as f64 / 1e9);
        let f = s.force;
        let row = [
            0.08 * f + rng.sym(0.15),
            -0.05 * f + rng.sym(0.15),
            -f + rng.sym(0.2),
            0.01 * f + rng.sym(0.01),
            0.02 * f + rng.sym(0.01),
            rng.sym(0.005),
        ];
        for (c, v) in row.iter().enumerate() {
            ft[[i, c]] = *v as f32;
        }
    }
    stream(&file, "wrench", "wrench", &["fx", "fy", "fz", "tx", "ty", "tz"], &ft_t, &ft, None)?;

    let grip_t = times(t0, 100.0, plan.seconds, 500_000.0, &mut rng);
    let mut grip = Array2::<f32>::zeros((grip_t.len(), 1));
    for (i, t) in grip_t.iter().enumerate() {
        grip[[i, 0]] = plan.state((t - t0) as f64 / 1e9).width as f32;
    }
    stream(&file, "gripper", "gripper", &["width"], &grip_t, &grip, None)?;
    file.close()?;
    Ok(())
}
