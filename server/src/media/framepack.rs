//! Frame packs: every JPEG of one camera concatenated in one file, plus an index of offsets,
//! so frame k is a single positioned read and a run of frames is one contiguous read.
//!
//! Layout: `<name>.jpg` holds the JPEG bytes back to back; `<name>.idx` holds `count + 1`
//! little-endian `u64` offsets (the last is the data length). Source JPEGs are stored exactly
//! as they came; nothing is re-encoded here.

use super::Source;
use super::blob::Blob;
use bytes::Bytes;
use std::fs::File;
use std::io::{self, BufWriter, Write};
use std::path::{Path, PathBuf};

/// Writes a frame pack, frame by frame, in order.
pub struct FramePackWriter {
    data: BufWriter<File>,
    idx_path: PathBuf,
    offsets: Vec<u64>,
}

fn paths(dir: &Path, name: &str) -> (PathBuf, PathBuf) {
    (dir.join(format!("{name}.jpg")), dir.join(format!("{name}.idx")))
}

impl FramePackWriter {
    /// Starts `<dir>/<name>.jpg` and `<dir>/<name>.idx`.
    pub fn create(dir: &Path, name: &str) -> io::Result<Self> {
        let (data_path, idx_path) = paths(dir, name);
        let data = BufWriter::with_capacity(1 << 20, File::create(&data_path)?);
        Ok(FramePackWriter { data, idx_path, offsets: vec![0] })
    }

    /// Appends the next frame.
    pub fn push(&mut self, jpeg: &[u8]) -> io::Result<()> {
        self.data.write_all(jpeg)?;
        let end = self.offsets.last().copied().unwrap_or(0) + jpeg.len() as u64;
        self.offsets.push(end);
        Ok(())
    }

    /// Frames written so far.
    pub fn len(&self) -> usize {
        self.offsets.len() - 1
    }

    /// Whether no frame was written.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Writes the index; returns the number of frames. Nothing is synced: the writer of
    /// the folder syncs it as a whole once it is complete ([`super::sync_folder`]).
    pub fn finish(self) -> io::Result<usize> {
        let n = self.len();
        self.data.into_inner().map_err(|e| e.into_error())?;
        let mut idx = BufWriter::new(File::create(&self.idx_path)?);
        for o in &self.offsets {
            idx.write_all(&o.to_le_bytes())?;
        }
        idx.into_inner().map_err(|e| e.into_error())?;
        Ok(n)
    }
}

/// A frame pack opened for reading. Holds the index in memory (8 bytes a frame).
#[derive(Debug)]
pub struct FramePack {
    data: Blob,
    offsets: Vec<u64>,
}

impl FramePack {
    /// Opens a pack of a local folder and checks that its index is consistent with its data.
    pub fn open(dir: &Path, name: &str) -> io::Result<Self> {
        Self::open_in(&Source::Folder(dir), name)
    }

    /// Opens pack `name` of `source` (a folder or a bucket key) and checks its index.
    pub fn open_in(source: &Source<'_>, name: &str) -> io::Result<Self> {
        let (data_name, idx_name) = (format!("{name}.jpg"), format!("{name}.idx"));
        let raw = source.read_whole(&idx_name)?;
        let bad = |m: &str| io::Error::new(io::ErrorKind::InvalidData, format!("{}: {m}", source.display(&idx_name)));
        if raw.len() < 8 || raw.len() % 8 != 0 {
            return Err(bad("index length is not a multiple of 8"));
        }
        let offsets: Vec<u64> =
            raw.chunks_exact(8).map(|c| u64::from_le_bytes(c.try_into().unwrap_or([0; 8]))).collect();
        let data = source.blob(&data_name)?;
        if offsets.windows(2).any(|w| w[1] < w[0]) || offsets.last() != Some(&data.len()) {
            return Err(bad("index does not match the data file"));
        }
        Ok(FramePack { data, offsets })
    }

    /// Number of frames.
    pub fn len(&self) -> usize {
        self.offsets.len() - 1
    }

    /// Whether the pack has no frame.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Total bytes of frame data.
    pub fn data_len(&self) -> u64 {
        self.offsets.last().copied().unwrap_or(0)
    }

    /// The bytes of frame `k`, or `None` past the end: one positioned read into a buffer of
    /// exactly the frame's size, handed out as it is (no further copy on the way to a socket).
    pub fn read(&self, k: usize) -> io::Result<Option<Bytes>> {
        if k >= self.len() {
            return Ok(None);
        }
        Ok(Some(self.read_span(self.offsets[k], self.offsets[k + 1])?))
    }

    /// Frames `start..start+count` (clipped to the pack) with one read: each frame is a slice
    /// of the one buffer read (shared, not copied).
    pub fn read_range(&self, start: usize, count: usize) -> io::Result<Vec<Bytes>> {
        let end = start.saturating_add(count).min(self.len());
        if start >= end {
            return Ok(Vec::new());
        }
        let lo = self.offsets[start];
        let buf = self.read_span(lo, self.offsets[end])?;
        Ok((start..end)
            .map(|k| {
                let a = usize::try_from(self.offsets[k] - lo).unwrap_or(0);
                let b = usize::try_from(self.offsets[k + 1] - lo).unwrap_or(0);
                buf.slice(a..b)
            })
            .collect())
    }

    /// Bytes `lo..hi` of the data file (see [`Blob::read`]).
    fn read_span(&self, lo: u64, hi: u64) -> io::Result<Bytes> {
        self.data.read(lo, usize::try_from(hi - lo).map_err(io::Error::other)?)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trip_and_ranges() {
        let dir = tempfile::tempdir().expect("tmp");
        let mut w = FramePackWriter::create(dir.path(), "cam").expect("create");
        let frames: Vec<Vec<u8>> = (0..10u8).map(|i| vec![i; usize::from(i) * 3 + 1]).collect();
        for f in &frames {
            w.push(f).expect("push");
        }
        assert_eq!(w.finish().expect("finish"), 10);
        let p = FramePack::open(dir.path(), "cam").expect("open");
        assert_eq!(p.len(), 10);
        for (k, f) in frames.iter().enumerate() {
            assert_eq!(p.read(k).expect("read").as_deref(), Some(f.as_slice()));
        }
        assert_eq!(p.read(10).expect("read"), None);
        assert_eq!(p.read_range(8, 5).expect("range"), frames[8..].to_vec());
        let run = p.read_range(2, 3).expect("range");
        assert_eq!(run[1].as_ptr(), run[0][run[0].len()..].as_ptr(), "slices of one buffer");
        assert!(p.read_range(11, 2).expect("range").is_empty());
    }

    #[test]
    fn a_corrupt_index_is_refused() {
        let dir = tempfile::tempdir().expect("tmp");
        let mut w = FramePackWriter::create(dir.path(), "cam").expect("create");
        w.push(b"abc").expect("push");
        w.finish().expect("finish");
        std::fs::write(dir.path().join("cam.idx"), 99u64.to_le_bytes()).expect("write");
        assert!(FramePack::open(dir.path(), "cam").is_err());
    }
}
