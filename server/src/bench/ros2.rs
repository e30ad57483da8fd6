//! The ROS 2 bag of `cairn bench ingest`: written with the `mcap` crate's writer the way
//! rosbag2 records (ros2 profile, ros2msg schemas with their dependencies, plain CDR,
//! uncompressed chunks, log time = header.stamp + a transport delay), and the Python floor:
//! `rosbags` reading and deserialising every message of the same bag.

use super::fixtures::image;
use crate::ingest::imaging;
use std::collections::BTreeMap;
use std::path::Path;

const DEPS: &str = "================================================================================\n\
MSG: std_msgs/Header\nbuiltin_interfaces/Time stamp\nstring frame_id\n\
================================================================================\n\
MSG: builtin_interfaces/Time\nint32 sec\nuint32 nanosec\n";

const IMAGE: &str = "std_msgs/Header header\nuint32 height\nuint32 width\nstring encoding\nuint8 is_bigendian\nuint32 step\nuint8[] data\n";
const COMPRESSED: &str = "std_msgs/Header header\nstring format\nuint8[] data\n";
const JOINTS: &str =
    "std_msgs/Header header\nstring[] name\nfloat64[] position\nfloat64[] velocity\nfloat64[] effort\n";
const WRENCH: &str = "std_msgs/Header header\ngeometry_msgs/Wrench wrench\n\
================================================================================\n\
MSG: geometry_msgs/Wrench\nVector3 force\nVector3 torque\n\
================================================================================\n\
MSG: geometry_msgs/Vector3\nfloat64 x\nfloat64 y\nfloat64 z\n";

/// A little-endian CDR message being written.
struct Cdr(Vec<u8>);

impl Cdr {
    fn new(t_ns: i64, frame: &str) -> Cdr {
        let mut c = Cdr(vec![0, 1, 0, 0]);
        c.u32(u32::try_from(t_ns / 1_000_000_000).unwrap_or(0));
        c.u32(u32::try_from(t_ns % 1_000_000_000).unwrap_or(0));
        c.string(frame);
        c
    }
    fn align(&mut self, n: usize) {
        while !(self.0.len() - 4).is_multiple_of(n) {
            self.0.push(0);
        }
    }
    fn u32(&mut self, v: u32) {
        self.align(4);
        self.0.extend(v.to_le_bytes());
    }
    fn f64(&mut self, v: f64) {
        self.align(8);
        self.0.extend(v.to_le_bytes());
    }
    fn string(&mut self, s: &str) {
        self.u32(u32::try_from(s.len() + 1).unwrap_or(0));
        self.0.extend(s.as_bytes());
        self.0.push(0);
    }
    fn bytes(&mut self, b: &[u8]) {
        self.u32(u32::try_from(b.len()).unwrap_or(0));
        self.0.extend(b);
    }
    fn f64s(&mut self, v: &[f64]) {
        self.u32(u32::try_from(v.len()).unwrap_or(0));
        v.iter().for_each(|x| self.f64(*x));
    }
}

/// A bag of `steps` frames per camera at 30 Hz, `cams` cameras of `h × w` (the first half raw
/// rgb8, the rest JPEG CompressedImage), a 14-joint JointState at 100 Hz and a wrench at 500 Hz.
pub fn bag(path: &Path, steps: usize, cams: usize, h: usize, w: usize) -> anyhow::Result<()> {
    let file = std::io::BufWriter::new(std::fs::File::create(path)?);
    let opts = mcap::WriteOptions::new().compression(None).profile("ros2").library("cairn bench");
    let mut out = opts.create(file)?;
    let qos = BTreeMap::from([("offered_qos_profiles".to_owned(), "[]".to_owned())]);
    let mut channel = |ty: &str, text: &str, topic: &str| -> anyhow::Result<u16> {
        let schema = out.add_schema(ty, "ros2msg", format!("{text}{DEPS}").as_bytes())?;
        Ok(out.add_channel(schema, topic, "cdr", &qos)?)
    };
    let raw_cams = cams.div_ceil(2);
    let mut cam_ch = Vec::new();
    for c in 0..cams {
        cam_ch.push(if c < raw_cams {
            channel("sensor_msgs/msg/Image", IMAGE, &format!("/camera/cam{c}/image_raw"))?
        } else {
            channel("sensor_msgs/msg/CompressedImage", COMPRESSED, &format!("/camera/cam{c}/image_raw/compressed"))?
        });
    }
    let joints = channel("sensor_msgs/msg/JointState", JOINTS, "/joint_states")?;
    let wrench = channel("geometry_msgs/msg/WrenchStamped", WRENCH, "/ft_sensor/wrench")?;
    let t0: i64 = 1_700_000_000_000_000_000;
    let frame_ns = 33_333_333;
    let span = frame_ns * steps as i64;
    // (log time, channel, payload), written in receive order.
    let mut msgs: Vec<(i64, u16, Vec<u8>)> = Vec::new();
    let names: Vec<String> = (0..14).map(|j| format!("joint{j}")).collect();
    let mut t = t0;
    while t < t0 + span {
        let mut m = Cdr::new(t, "base");
        m.u32(14);
        names.iter().for_each(|n| m.string(n));
        let q: Vec<f64> = (0..14).map(|j| ((t - t0) as f64 * 1e-9 + f64::from(j)).sin()).collect();
        m.f64s(&q);
        m.f64s(&q);
        m.f64s(&q);
        msgs.push((t + 30_000_000, joints, m.0));
        t += 10_000_000;
    }
    let mut t = t0;
    while t < t0 + span {
        let mut m = Cdr::new(t, "ft");
        (0..6).for_each(|i| m.f64(f64::from(i) + (t - t0) as f64 * 1e-9));
        msgs.push((t + 5_000_000, wrench, m.0));
        t += 2_000_000;
    }
    let write_frames = |c: usize, msgs: &mut Vec<(i64, u16, Vec<u8>)>| -> anyhow::Result<()> {
        for k in 0..steps {
            let t = t0 + k as i64 * frame_ns;
            let px = image(k, c, h, w);
            let mut m = Cdr::new(t, "cam");
            if c < raw_cams {
                m.u32(u32::try_from(h)?);
                m.u32(u32::try_from(w)?);
                m.string("rgb8");
                m.0.push(0);
                m.u32(u32::try_from(3 * w)?);
                m.bytes(&px);
            } else {
                m.string("jpeg");
                m.bytes(&imaging::encode_rgb(&px, w, h, 80).map_err(anyhow::Error::msg)?);
            }
            msgs.push((t + 40_000_000 + c as i64 * 3_000_000, cam_ch[c], m.0));
        }
        Ok(())
    };
    for c in 0..cams {
        write_frames(c, &mut msgs)?;
    }
    msgs.sort_by_key(|m| m.0);
    for (i, (log, ch, data)) in msgs.iter().enumerate() {
        let log = u64::try_from(*log)?;
        let header = mcap::records::MessageHeader {
            channel_id: *ch,
            sequence: u32::try_from(i)?,
            log_time: log,
            publish_time: log,
        };
        out.write_to_known_channel(&header, data)?;
    }
    out.finish()?;
    Ok(())
}

/// The Python floor: rosbags (`CAIRN_BENCH_PYTHON`, else `python3`) reading and deserialising
/// every message of `path`. Returns (messages, seconds), or why it could not run.
pub fn python_floor(path: &Path) -> Result<(u64, f64), String> {
    // A raw string: a `\` line continuation would strip the loop body's indentation.
    const SCRIPT: &str = r"import sys, time
from rosbags.rosbag2 import Reader
from rosbags.typesys import Stores, get_typestore
ts = get_typestore(Stores.ROS2_HUMBLE)
t = time.perf_counter(); n = 0
with Reader(sys.argv[1]) as r:
    for conn, lt, raw in r.messages():
        ts.deserialize_cdr(raw, conn.msgtype); n += 1
print(n, time.perf_counter() - t)
";
    let python = std::env::var("CAIRN_BENCH_PYTHON").unwrap_or_else(|_| "python3".into());
    let out = std::process::Command::new(&python)
        .args(["-c", SCRIPT])
        .arg(path)
        .output()
        .map_err(|e| format!("{python}: {e}"))?;
    if !out.status.success() {
        let err = String::from_utf8_lossy(&out.stderr);
        return Err(format!("{python}: {}", err.lines().last().unwrap_or("failed")));
    }
    let text = String::from_utf8_lossy(&out.stdout);
    let mut words = text.split_whitespace();
    match (words.next().and_then(|n| n.parse().ok()), words.next().and_then(|s| s.parse().ok())) {
        (Some(n), Some(s)) => Ok((n, s)),
        _ => Err(format!("{python} printed {text:?}")),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The bench's bag is one Cairn reads: its cameras, frames and streams.
    #[test]
    fn the_bench_bag_reads_back() {
        let dir = tempfile::tempdir().expect("tmp");
        let path = dir.path().join("b.mcap");
        bag(&path, 3, 2, 16, 24).expect("write");
        let plan = crate::ingest::ros_episode::plan(&path, &Default::default()).expect("plan");
        let cams: Vec<(&str, usize)> = plan.cameras.iter().map(|c| (c.name.as_str(), c.times.len())).collect();
        assert_eq!(cams, [("cam0", 3), ("cam1", 3)]);
        let mut streams: Vec<(&str, usize)> =
            plan.streams.iter().map(|s| (s.name.as_str(), s.timestamps.len())).collect();
        streams.sort_unstable();
        let want = [
            ("ft_sensor_wrench", 50),
            ("joint_states_effort", 10),
            ("joint_states_position", 10),
            ("joint_states_velocity", 10),
        ];
        assert_eq!(streams, want);
    }
}
