//! The media store: bulk episode data outside the database.
//!
//! Each episode's media is one folder, named by the content hash of its source file, under
//! `<data-dir>/media/`. It holds per camera a frame pack (`cam<i>.jpg` + `.idx`), a thumbnail
//! pack (`cam<i>.thumb.jpg` + `.idx`), the frame times (`cam<i>.ts`, i64 ns) and the
//! reference-frame → camera-frame alignment (`cam<i>.align`, u32 per reference frame); per
//! stream a stream file (`stream<i>.bin`) and its alignment (`stream<i>.align`).
//!
//! Folders are written under `.staging/` and renamed into place only when complete, and an
//! episode row points at its folder only after that rename, so a crash never leaves a
//! half-written episode visible. The start-up sweep ([`crate::ingest::leases`]) removes
//! leftovers that no running process holds.
//! [`LocalMedia`] is the local-folder implementation; an object store can take its place
//! behind the same methods. Readers go through [`EpisodeMedia`], whose answers are the plain
//! values of [`views`].

mod episode;
pub mod framepack;
pub mod streamfile;
pub mod timing;
pub mod views;

use crate::domain::EpisodeDetail;
pub use episode::EpisodeMedia;
#[cfg(test)]
pub(crate) use episode::tests::detail as test_detail;
use rand::RngCore;
use std::io;
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// Reads a little-endian `i64` array file.
pub fn read_i64_file(path: &Path) -> io::Result<Vec<i64>> {
    let raw = std::fs::read(path)?;
    Ok(raw.chunks_exact(8).map(|c| i64::from_le_bytes(c.try_into().unwrap_or([0; 8]))).collect())
}

/// Reads a little-endian `u32` array file.
pub fn read_u32_file(path: &Path) -> io::Result<Vec<u32>> {
    let raw = std::fs::read(path)?;
    Ok(raw.chunks_exact(4).map(|c| u32::from_le_bytes(c.try_into().unwrap_or([0; 4]))).collect())
}

/// Writes a little-endian `i64` array file.
pub fn write_i64_file(path: &Path, v: &[i64]) -> io::Result<()> {
    std::fs::write(path, v.iter().flat_map(|x| x.to_le_bytes()).collect::<Vec<u8>>())
}

/// Writes a little-endian `u32` array file.
pub fn write_u32_file(path: &Path, v: &[u32]) -> io::Result<()> {
    std::fs::write(path, v.iter().flat_map(|x| x.to_le_bytes()).collect::<Vec<u8>>())
}

/// The local-folder media store. It opens episodes but keeps none open: the one cache of
/// opened episodes is [`crate::state::Episodes`].
#[derive(Debug)]
pub struct LocalMedia {
    root: PathBuf,
}

/// A fresh random name for a staging folder or a temporary file (128 random bits, hex), so
/// concurrent ingests never collide.
pub fn fresh_name() -> String {
    let mut bytes = [0u8; 16];
    rand::rngs::OsRng.fill_bytes(&mut bytes);
    hex::encode(bytes)
}

impl LocalMedia {
    /// A store rooted at `<data_dir>/media`.
    pub fn new(data_dir: &Path) -> io::Result<LocalMedia> {
        let root = data_dir.join("media");
        std::fs::create_dir_all(root.join(".staging"))?;
        Ok(LocalMedia { root })
    }

    /// The folder staging folders are written in (`<data-dir>/media/.staging`).
    pub fn staging_root(&self) -> PathBuf {
        self.root.join(".staging")
    }

    /// The store's folder (`<data-dir>/media`).
    pub fn root(&self) -> &Path {
        &self.root
    }

    /// The final folder of the media with key `key`.
    pub fn dir(&self, key: &str) -> PathBuf {
        self.root.join(key)
    }

    /// Moves a complete staging folder into place as `key`. If `key` already exists (the same
    /// file ingested into another project), the staged copy is dropped.
    pub fn commit(&self, staging: &Path, key: &str) -> io::Result<PathBuf> {
        let dest = self.dir(key);
        if dest.exists() {
            std::fs::remove_dir_all(staging)?;
        } else {
            std::fs::rename(staging, &dest)?;
            // Make the rename durable: sync the parent directory.
            std::fs::File::open(&self.root)?.sync_all()?;
        }
        Ok(dest)
    }

    /// Opens the media of `detail` (from its folder, `detail.media_key`). Blocking: file opens
    /// and index reads.
    pub fn open(&self, detail: Arc<EpisodeDetail>) -> io::Result<EpisodeMedia> {
        let dir = self.dir(&detail.media_key);
        EpisodeMedia::open(&dir, detail)
    }
}
