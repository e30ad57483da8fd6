//! [`EpisodeMedia`] over a folder written by the real writers (frame packs, stream file,
//! alignment files), each accessor checked against the values that went in.

use super::EpisodeMedia;
use crate::domain::{Camera, EpisodeDetail, EpisodeSummary, Stream};
use crate::media::framepack::FramePackWriter;
use crate::media::streamfile::{self, Width};
use crate::media::timing::{nearest, timing};
use crate::media::views::Columns;
use crate::media::{write_i64_file, write_u32_file};
use std::path::Path;
use std::sync::Arc;

/// An episode description with `cameras` (name, frame times) and one 2-channel float32 stream
/// `force` with `samples` times; the first camera is the reference.
pub(crate) fn detail(id: i64, t0: i64, cameras: &[(&str, &[i64])], samples: &[i64]) -> EpisodeDetail {
    let camera = |(i, (name, ts)): (usize, &(&str, &[i64]))| Camera {
        index: i as i64,
        name: (*name).into(),
        frame_count: ts.len() as i64,
        width: 4,
        height: 4,
        fps: 10.0,
        source: "test".into(),
        color_order: "rgb".into(),
        timing: timing(ts),
        clock_offset_ns: 0,
    };
    EpisodeDetail {
        episode: EpisodeSummary {
            id,
            project_id: 1,
            batch_id: 1,
            batch: "b".into(),
            source_name: "t.hdf5".into(),
            source_bytes: 0,
            content_hash: format!("hash{id}"),
            format: "native".into(),
            task: None,
            robot: None,
            operator: None,
            start_ns: t0,
            duration_ns: 0,
            reference_camera: cameras.first().map(|c| c.0.to_owned()).unwrap_or_default(),
            frame_count: cameras.first().map_or(0, |c| c.1.len() as i64),
            created_ms: 0,
        },
        cameras: cameras.iter().enumerate().map(camera).collect(),
        streams: if samples.is_empty() {
            Vec::new()
        } else {
            vec![Stream {
                index: 0,
                name: "force".into(),
                kind: "force".into(),
                channel_names: vec!["fx".into(), "fy".into()],
                rate_hz: 20.0,
                sample_count: samples.len() as i64,
                value_type: "f32".into(),
                lower: None,
                upper: None,
                timing: timing(samples),
                clock_offset_ns: 0,
            }]
        },
        attrs: serde_json::Value::Null,
        media_key: format!("key{id}"),
    }
}

fn jpeg(c: usize, j: usize, thumb: bool) -> Vec<u8> {
    format!("{}cam{c}-frame{j}", if thumb { "thumb-" } else { "" }).into_bytes()
}

const T0: i64 = 1_000_000;

/// Writes the folder: reference camera `front` (6 frames, 100 ns apart), `wrist` (3 frames,
/// 200 ns apart, 30 ns late), stream `force` (12 samples, 50 ns apart).
fn write_episode(dir: &Path) -> (EpisodeDetail, Vec<i64>, Vec<Vec<f64>>) {
    let front: Vec<i64> = (0..6).map(|j| T0 + j * 100).collect();
    let wrist: Vec<i64> = (0..3).map(|j| T0 + 30 + j * 200).collect();
    let samples: Vec<i64> = (0..12).map(|i| T0 + i * 50).collect();
    let values: Vec<Vec<f64>> = vec![(0..12).map(|i| f64::from(i) * 0.5).collect(), (0..12).map(f64::from).collect()];
    for (c, ts) in [&front, &wrist].into_iter().enumerate() {
        for thumb in [false, true] {
            let name = if thumb { format!("cam{c}.thumb") } else { format!("cam{c}") };
            let mut w = FramePackWriter::create(dir, &name).expect("pack");
            for j in 0..ts.len() {
                w.push(&jpeg(c, j, thumb)).expect("push");
            }
            w.finish().expect("finish");
        }
        write_i64_file(&dir.join(format!("cam{c}.ts")), ts).expect("ts");
        write_u32_file(&dir.join(format!("cam{c}.align")), &nearest(&front, ts)).expect("align");
    }
    streamfile::write(&dir.join("stream0.bin"), Width::F32, &samples, &values).expect("stream");
    write_u32_file(&dir.join("stream0.align"), &nearest(&front, &samples)).expect("align");
    (detail(7, T0, &[("front", &front), ("wrist", &wrist)], &samples), samples, values)
}

#[test]
fn every_accessor_returns_what_was_written() {
    let dir = tempfile::tempdir().expect("tmp");
    let (d, samples, values) = write_episode(dir.path());
    let m = EpisodeMedia::open(dir.path(), Arc::new(d)).expect("open");
    assert_eq!(m.frame_count(0), 6);
    assert_eq!(m.frame_count(1), 3);
    assert_eq!(m.frame(1, 2).expect("read").as_deref(), Some(jpeg(1, 2, false).as_slice()));
    assert_eq!(m.frame(1, 3).expect("read"), None);
    assert_eq!(m.frame(9, 0).expect("read"), None);
    assert_eq!(m.frames(0, 4, 5).expect("read"), vec![jpeg(0, 4, false), jpeg(0, 5, false)]);
    assert_eq!(m.thumbnails(0, 1, 3, 2).expect("read"), vec![jpeg(0, 1, true), jpeg(0, 3, true), jpeg(0, 5, true)]);
    assert_eq!(m.thumbnails(0, 4, 3, 1).expect("read"), vec![jpeg(0, 4, true), jpeg(0, 5, true)]);
    assert_eq!(m.frame_times(1), &[T0 + 30, T0 + 230, T0 + 430]);
    // Reference frame 3 is at +300: wrist's nearest is +230 (frame 1), the stream's is sample 6.
    assert_eq!(m.camera_frame_at(1, 3), Some(1));
    assert_eq!(m.camera_frame_at(0, 3), Some(3));
    assert_eq!(m.stream_sample_at(0, 3), Some(6));
    assert_eq!(m.camera_frame_at(1, 6), None);
    assert_eq!(m.sample_count(0), 12);
    assert_eq!(m.sample_times(0, 10, 2).expect("times"), samples[10..].to_vec());
    assert_eq!(m.sample_values(0, 5).expect("values"), vec![values[0][5], values[1][5]]);
    assert_eq!(m.channel(0, 1, 2, 3).expect("channel"), values[1][2..5].to_vec());
    assert!(m.sample_values(1, 0).is_err(), "no stream 1");
}

#[test]
fn the_views_are_in_episode_time() {
    let dir = tempfile::tempdir().expect("tmp");
    let (d, _, values) = write_episode(dir.path());
    let m = EpisodeMedia::open(dir.path(), Arc::new(d)).expect("open");
    let v = m.values_at(3).expect("values");
    assert_eq!((v.frame, v.t_ns), (3, 300));
    assert_eq!(v.cameras["front"], 3);
    assert_eq!(v.cameras["wrist"], 1);
    let s = &v.streams["force"];
    assert_eq!((s.sample_index, s.t_ns), (6, 300));
    assert_eq!(s.values, vec![values[0][6], values[1][6]]);
    assert!(m.values_at(6).is_err(), "past the last reference frame");
    let a = m.alignment();
    assert_eq!(a.reference_camera, "front");
    assert_eq!(a.frame_t_ns, vec![0, 100, 200, 300, 400, 500]);
    assert_eq!(a.cameras["wrist"], nearest(&[0, 100, 200, 300, 400, 500], &[30, 230, 430]));
    assert_eq!(a.streams["force"].len(), 6);
    let w = m.stream_window(0, T0 + 100, T0 + 200, 2000).expect("window");
    assert_eq!((w.stream.as_str(), w.mode, w.first_index), ("force", "exact", Some(2)));
    assert_eq!(w.t_ns, vec![100, 150, 200]);
    assert_eq!(w.values, Some(Columns::F32(vec![vec![1.0, 1.5, 2.0], vec![2.0, 3.0, 4.0]])));
    let w = m.stream_window(0, i64::MIN, i64::MAX, 4).expect("window");
    assert_eq!(w.mode, "minmax");
    assert_eq!(w.t_ns.first(), Some(&0));
}

#[test]
fn applied_offsets_shift_the_alignment_and_the_stream_times() {
    let dir = tempfile::tempdir().expect("tmp");
    let (mut d, samples, _) = write_episode(dir.path());
    // The stream's stamps are 120 ns late: sample i shows the robot at T0 + 50 i - 120.
    d.streams[0].clock_offset_ns = 120;
    let m = EpisodeMedia::open(dir.path(), Arc::new(d.clone())).expect("open");
    // Reference frame 3 is at +300: the nearest corrected sample is at 50 i - 120 = 300, i = 8.4 → 8.
    assert_eq!(m.stream_sample_at(0, 3), Some(8));
    for k in 0..6i64 {
        let want = (0..12i64).min_by_key(|i| ((50 * i - 120) - 100 * k).abs()).expect("some");
        assert_eq!(m.stream_sample_at(0, k as usize), Some(want as u32), "frame {k}");
    }
    let v = m.values_at(3).expect("values");
    assert_eq!((v.streams["force"].sample_index, v.streams["force"].t_ns), (8, 400 - 120));
    let w = m.stream_window(0, T0 + 100, T0 + 200, 2000).expect("window");
    assert_eq!(w.first_index, Some(5), "corrected times 130, 180: samples 5 and 6");
    assert_eq!(w.t_ns, vec![130, 180]);
    assert_eq!(m.camera_frame_at(1, 3), Some(1), "the wrist keeps its stored alignment");
    assert_eq!(m.sample_times(0, 0, 1).expect("times"), vec![samples[0]], "the plain accessors stay on the file clock");

    // An offset on the reference camera shifts everything else by its opposite: the front's
    // stamps 100 ns late put the wrist's frame stamped +230 at +330, nearest to frame 3.
    d.streams[0].clock_offset_ns = 0;
    d.cameras[0].clock_offset_ns = 100;
    let m = EpisodeMedia::open(dir.path(), Arc::new(d)).expect("open");
    assert_eq!(m.alignment().frame_t_ns, vec![0, 100, 200, 300, 400, 500], "the reference times stay");
    assert_eq!(m.camera_frame_at(1, 4), Some(1), "+430 is nearest to +330");
    assert_eq!(m.camera_frame_at(1, 3), Some(1));
    assert_eq!(m.camera_frame_at(1, 5), Some(2), "+500 is nearest to +530");
    assert_eq!(m.stream_sample_at(0, 3), Some(4), "the stream's +200 shows at +300");
}
