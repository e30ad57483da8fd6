//! Sensor streams on disk: int64 ns timestamps and per-channel values in a columnar file, with
//! a precomputed min/max pyramid so that any time window is answered in time proportional to
//! the points returned, not the samples it covers.
//!
//! Layout (all little-endian): a 40-byte header (`CAIRNSTR`, version, value width 4|8,
//! channels, pyramid factor, samples, levels), then `timestamps: i64[M]`, then per channel
//! `values[M]`, then per level l (bucket size `factor^l`, `nb = ceil(M / size)` buckets):
//! `first_t: i64[nb]` and per channel `min[nb]`, `max[nb]`. Values keep the source width
//! (float32 or float64), so a value read back equals the source's exactly.

use super::Source;
use super::blob::Blob;
use std::fs::File;
use std::io::{self, BufWriter, Write};
use std::path::Path;

const MAGIC: &[u8; 8] = b"CAIRNSTR";
const HEADER: u64 = 40;
/// Each pyramid level aggregates this many buckets of the level below.
pub const FACTOR: u64 = 8;

/// Width of the stored values.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Width {
    /// float32.
    F32,
    /// float64.
    F64,
}

impl Width {
    fn bytes(self) -> u64 {
        match self {
            Width::F32 => 4,
            Width::F64 => 8,
        }
    }
}

fn put(out: &mut impl Write, w: Width, v: f64) -> io::Result<()> {
    match w {
        #[expect(clippy::cast_possible_truncation, reason = "the source was float32")]
        Width::F32 => out.write_all(&(v as f32).to_le_bytes()),
        Width::F64 => out.write_all(&v.to_le_bytes()),
    }
}

/// Writes a stream file. `values[c][i]` is channel c at sample i; timestamps must be strictly
/// increasing (checked at ingest). Not synced: the folder's writer syncs it whole
/// ([`super::sync_folder`]).
pub fn write(path: &Path, width: Width, timestamps: &[i64], values: &[Vec<f64>]) -> io::Result<()> {
    let m = timestamps.len() as u64;
    let c = values.len();
    let mut levels = Vec::new();
    let mut size = FACTOR;
    while size < m.max(1) {
        levels.push(size);
        size *= FACTOR;
    }
    let mut out = BufWriter::with_capacity(1 << 20, File::create(path)?);
    out.write_all(MAGIC)?;
    out.write_all(&1u32.to_le_bytes())?;
    out.write_all(&u32::try_from(width.bytes()).unwrap_or(8).to_le_bytes())?;
    out.write_all(&u32::try_from(c).map_err(io::Error::other)?.to_le_bytes())?;
    out.write_all(&u32::try_from(FACTOR).unwrap_or(8).to_le_bytes())?;
    out.write_all(&m.to_le_bytes())?;
    out.write_all(&u32::try_from(levels.len()).unwrap_or(0).to_le_bytes())?;
    out.write_all(&0u32.to_le_bytes())?;
    for t in timestamps {
        out.write_all(&t.to_le_bytes())?;
    }
    for ch in values {
        for v in ch {
            put(&mut out, width, *v)?;
        }
    }
    for size in levels {
        let size = usize::try_from(size).map_err(io::Error::other)?;
        for chunk in timestamps.chunks(size) {
            out.write_all(&chunk[0].to_le_bytes())?;
        }
        for ch in values {
            for chunk in ch.chunks(size) {
                put(&mut out, width, chunk.iter().copied().fold(f64::INFINITY, f64::min))?;
            }
            for chunk in ch.chunks(size) {
                put(&mut out, width, chunk.iter().copied().fold(f64::NEG_INFINITY, f64::max))?;
            }
        }
    }
    out.into_inner().map_err(|e| e.into_error())?;
    Ok(())
}

/// One answer to a window query.
#[derive(Clone, Debug, PartialEq)]
pub enum Window {
    /// Every sample in the window.
    Exact {
        /// Index of the first sample returned.
        first_index: u64,
        /// Sample times, ns.
        t: Vec<i64>,
        /// `values[c][i]`.
        values: Vec<Vec<f64>>,
    },
    /// Min and max per bucket; `t` is the time of each bucket's first sample.
    MinMax {
        /// Samples per bucket (the last may hold fewer).
        bucket_samples: u64,
        /// Time of the first sample of each bucket, ns.
        t: Vec<i64>,
        /// `min[c][b]`.
        min: Vec<Vec<f64>>,
        /// `max[c][b]`.
        max: Vec<Vec<f64>>,
    },
}

/// A stream file opened for reading. Reads are positioned (`pread`, or ranged GETs from a
/// bucket), nothing is loaded whole.
#[derive(Debug)]
pub struct StreamFile {
    data: Blob,
    width: Width,
    channels: usize,
    samples: u64,
    levels: Vec<(u64, u64)>, // (bucket size, byte offset of the level)
}

impl StreamFile {
    /// Opens and checks a stream file of a local folder.
    pub fn open(path: &Path) -> io::Result<Self> {
        let data = Blob::local(File::open(path)?)?;
        Self::from_blob(data, &path.display().to_string())
    }

    /// Opens and checks stream file `name` of `source` (a folder or a bucket key).
    pub fn open_in(source: &Source<'_>, name: &str) -> io::Result<Self> {
        Self::from_blob(source.blob(name)?, &source.display(name))
    }

    fn from_blob(data: Blob, shown: &str) -> io::Result<Self> {
        let bad = |m: &str| io::Error::new(io::ErrorKind::InvalidData, format!("{shown}: {m}"));
        if data.len() < HEADER {
            return Err(bad("shorter than its header"));
        }
        let h = data.read(0, HEADER as usize)?;
        if &h[..8] != MAGIC {
            return Err(bad("not a Cairn stream file"));
        }
        let u32_at = |o: usize| u32::from_le_bytes([h[o], h[o + 1], h[o + 2], h[o + 3]]);
        let width = match u32_at(12) {
            4 => Width::F32,
            8 => Width::F64,
            _ => return Err(bad("unknown value width")),
        };
        let channels = u32_at(16) as usize;
        let factor = u64::from(u32_at(20));
        let samples = u64::from_le_bytes(h[24..32].try_into().map_err(|_| bad("header"))?);
        let nlevels = u32_at(32);
        let w = width.bytes();
        let mut offset = HEADER + samples * 8 + samples * w * channels as u64;
        let mut levels = Vec::new();
        let mut size = factor;
        for _ in 0..nlevels {
            levels.push((size, offset));
            let nb = samples.div_ceil(size);
            offset += nb * 8 + nb * w * 2 * channels as u64;
            size *= factor;
        }
        if data.len() != offset {
            return Err(bad("file length does not match its header"));
        }
        Ok(StreamFile { data, width, channels, samples, levels })
    }

    /// Number of samples.
    pub fn samples(&self) -> u64 {
        self.samples
    }

    /// Number of channels.
    pub fn channels(&self) -> usize {
        self.channels
    }

    fn read_i64s(&self, offset: u64, n: u64) -> io::Result<Vec<i64>> {
        let buf = self.data.read(offset, usize::try_from(n * 8).map_err(io::Error::other)?)?;
        Ok(buf.chunks_exact(8).map(|c| i64::from_le_bytes(c.try_into().unwrap_or([0; 8]))).collect())
    }

    fn read_values(&self, offset: u64, n: u64) -> io::Result<Vec<f64>> {
        let w = self.width.bytes();
        let buf = self.data.read(offset, usize::try_from(n * w).map_err(io::Error::other)?)?;
        Ok(match self.width {
            Width::F32 => {
                buf.chunks_exact(4).map(|c| f64::from(f32::from_le_bytes(c.try_into().unwrap_or([0; 4])))).collect()
            }
            Width::F64 => buf.chunks_exact(8).map(|c| f64::from_le_bytes(c.try_into().unwrap_or([0; 8]))).collect(),
        })
    }

    /// Timestamps of samples `start..start+n`.
    pub fn timestamps(&self, start: u64, n: u64) -> io::Result<Vec<i64>> {
        self.read_i64s(HEADER + start * 8, n)
    }

    /// Channel `c` of samples `start..start+n`.
    pub fn channel(&self, c: usize, start: u64, n: u64) -> io::Result<Vec<f64>> {
        let w = self.width.bytes();
        self.read_values(HEADER + self.samples * 8 + (c as u64 * self.samples + start) * w, n)
    }

    /// Every channel's value at sample `i`.
    pub fn values_at(&self, i: u64) -> io::Result<Vec<f64>> {
        (0..self.channels).map(|c| Ok(self.channel(c, i, 1)?[0])).collect()
    }

    /// The first sample index whose time is `>= t` (binary search by positioned reads).
    pub fn lower_bound(&self, t: i64) -> io::Result<u64> {
        let (mut lo, mut hi) = (0u64, self.samples);
        while lo < hi {
            let mid = lo + (hi - lo) / 2;
            if self.read_i64s(HEADER + mid * 8, 1)?[0] < t {
                lo = mid + 1;
            } else {
                hi = mid;
            }
        }
        Ok(lo)
    }

    /// The samples with `start_ns <= t <= end_ns`: all of them when there are at most
    /// `max_points`, else at most `max_points` min/max buckets built from the pyramid.
    pub fn window(&self, start_ns: i64, end_ns: i64, max_points: u64) -> io::Result<Window> {
        let i0 = self.lower_bound(start_ns)?;
        let i1 = if end_ns == i64::MAX { self.samples } else { self.lower_bound(end_ns.saturating_add(1))? };
        let n = i1.saturating_sub(i0);
        let max_points = max_points.max(4);
        if n <= max_points {
            let t = self.timestamps(i0, n)?;
            let values = (0..self.channels).map(|c| self.channel(c, i0, n)).collect::<io::Result<_>>()?;
            return Ok(Window::Exact { first_index: i0, t, values });
        }
        // Output buckets of `s` samples, aligned to multiples of `s`; `s` is a multiple of the
        // chosen level's bucket size so that interior buckets are whole level buckets.
        let per = n.div_ceil(max_points - 2);
        let (size, level_offset) =
            self.levels.iter().copied().take_while(|(sz, _)| *sz <= per).last().unwrap_or((1, 0));
        let s = per.div_ceil(size) * size;
        let first_bucket = i0 / s;
        let nbuckets = usize::try_from((i1 - 1) / s - first_bucket + 1).map_err(io::Error::other)?;
        let mut t = vec![i64::MAX; nbuckets];
        let mut min = vec![vec![f64::INFINITY; nbuckets]; self.channels];
        let mut max = vec![vec![f64::NEG_INFINITY; nbuckets]; self.channels];
        let mut fold = |index: u64, time: i64, c: usize, lo: f64, hi: f64| {
            let b = usize::try_from(index / s - first_bucket).unwrap_or(0);
            if c == 0 {
                t[b] = t[b].min(time);
            }
            min[c][b] = min[c][b].min(lo);
            max[c][b] = max[c][b].max(hi);
        };
        let raw = |a: u64, b: u64, fold: &mut dyn FnMut(u64, i64, usize, f64, f64)| -> io::Result<()> {
            if b <= a {
                return Ok(());
            }
            let ts = self.timestamps(a, b - a)?;
            for c in 0..self.channels {
                for (k, v) in self.channel(c, a, b - a)?.into_iter().enumerate() {
                    fold(a + k as u64, ts[k], c, v, v);
                }
            }
            Ok(())
        };
        let (lb0, lb1) = (i0.div_ceil(size), i1 / size);
        if size == 1 || lb0 >= lb1 {
            raw(i0, i1, &mut fold)?;
        } else {
            raw(i0, lb0 * size, &mut fold)?;
            raw(lb1 * size, i1, &mut fold)?;
            let nb_total = self.samples.div_ceil(size);
            let w = self.width.bytes();
            let count = lb1 - lb0;
            let first_t = self.read_i64s(level_offset + lb0 * 8, count)?;
            let channel_base = level_offset + nb_total * 8;
            for c in 0..self.channels {
                let base = channel_base + c as u64 * 2 * nb_total * w;
                let mins = self.read_values(base + lb0 * w, count)?;
                let maxs = self.read_values(base + nb_total * w + lb0 * w, count)?;
                for k in 0..usize::try_from(count).unwrap_or(0) {
                    fold((lb0 + k as u64) * size, first_t[k], c, mins[k], maxs[k]);
                }
            }
        }
        Ok(Window::MinMax { bucket_samples: s, t, min, max })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample(n: usize) -> (Vec<i64>, Vec<Vec<f64>>) {
        let t: Vec<i64> = (0..n).map(|i| 1_000 + i as i64 * 1_000_000).collect();
        let a: Vec<f64> = (0..n).map(|i| ((i * 7919) % 1000) as f64 / 10.0).collect();
        let b: Vec<f64> = (0..n).map(|i| -(i as f64)).collect();
        (t, vec![a, b])
    }

    #[test]
    fn exact_windows_return_the_samples() {
        let dir = tempfile::tempdir().expect("tmp");
        let path = dir.path().join("s.bin");
        let (t, v) = sample(1000);
        write(&path, Width::F64, &t, &v).expect("write");
        let f = StreamFile::open(&path).expect("open");
        assert_eq!((f.samples(), f.channels()), (1000, 2));
        let Window::Exact { first_index, t: wt, values } = f.window(t[10], t[19], 100).expect("window") else {
            panic!("exact expected")
        };
        assert_eq!((first_index, wt.as_slice()), (10, &t[10..20]));
        assert_eq!(values[0], v[0][10..20]);
        assert_eq!(f.values_at(500).expect("at"), vec![v[0][500], v[1][500]]);
        assert_eq!(f.lower_bound(t[3] + 1).expect("lb"), 4);
    }

    #[test]
    fn minmax_windows_match_a_brute_force_scan() {
        let dir = tempfile::tempdir().expect("tmp");
        let path = dir.path().join("s.bin");
        let (t, v) = sample(100_003);
        write(&path, Width::F32, &t, &v).expect("write");
        let f = StreamFile::open(&path).expect("open");
        for (a, b, p) in [(0usize, 100_002usize, 2000u64), (17, 99_001, 500), (12_345, 23_456, 100), (5, 4_000, 64)] {
            let Window::MinMax { bucket_samples, t: bt, min, max } = f.window(t[a], t[b], p).expect("window") else {
                panic!("minmax expected")
            };
            assert!(bt.len() as u64 <= p, "{} buckets for max {p}", bt.len());
            let s = bucket_samples as usize;
            // Brute force over the same aligned buckets.
            for (k, start) in (a / s * s..=b).step_by(s).enumerate() {
                let lo = start.max(a);
                let hi = (start + s).min(b + 1);
                assert_eq!(bt[k], t[lo], "bucket {k} time");
                for c in 0..2 {
                    let slice = &v[c][lo..hi];
                    let want_min = slice.iter().map(|x| f64::from(*x as f32)).fold(f64::INFINITY, f64::min);
                    let want_max = slice.iter().map(|x| f64::from(*x as f32)).fold(f64::NEG_INFINITY, f64::max);
                    assert_eq!((min[c][k], max[c][k]), (want_min, want_max), "window {a}..{b} bucket {k} channel {c}");
                }
            }
        }
    }

    #[test]
    fn truncated_files_are_refused() {
        let dir = tempfile::tempdir().expect("tmp");
        let path = dir.path().join("s.bin");
        let (t, v) = sample(100);
        write(&path, Width::F64, &t, &v).expect("write");
        let bytes = std::fs::read(&path).expect("read");
        std::fs::write(&path, &bytes[..bytes.len() - 3]).expect("truncate");
        assert!(StreamFile::open(&path).is_err());
    }
}
