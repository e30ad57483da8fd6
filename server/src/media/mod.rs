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
//! [`MediaStore`] is where committed folders live: [`LocalMedia`] (the default), or an
//! S3-compatible bucket ([`bucket`], `media_store = "s3"`) that several instances share. Staging
//! is always local. Readers go through [`EpisodeMedia`], whose answers are the plain values of
//! [`views`]; its files are [`blob::Blob`]s, a local file or a bucket object.

pub mod blob;
pub mod bucket;
pub mod cache;
mod episode;
pub mod framepack;
pub mod streamfile;
pub mod timing;
pub mod views;

use crate::config::Config;
use crate::domain::EpisodeDetail;
use blob::Blob;
use bucket::Bucket;
use bytes::Bytes;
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

/// Makes a folder that was just written durable, every file in it and the folder itself, in
/// one step: the files are flushed all at once, each from a thread of its own, so that the
/// file system writes them out together and commits its journal once, instead of once per
/// file as a `fsync` after each would (an episode's folder holds some twenty files).
pub fn sync_folder(dir: &Path) -> io::Result<()> {
    let mut files = Vec::new();
    for entry in std::fs::read_dir(dir)? {
        let entry = entry?;
        if entry.file_type()?.is_file() {
            files.push(std::fs::File::open(entry.path())?);
        }
    }
    let per = files.len().div_ceil(8).max(1);
    std::thread::scope(|s| {
        let handles: Vec<_> = files
            .chunks(per)
            .map(|chunk| s.spawn(move || chunk.iter().try_for_each(std::fs::File::sync_data)))
            .collect();
        handles
            .into_iter()
            .try_for_each(|h| h.join().unwrap_or_else(|_| Err(io::Error::other("a sync thread panicked"))))
    })?;
    std::fs::File::open(dir)?.sync_all()
}

/// Writes a little-endian `i64` array file.
pub fn write_i64_file(path: &Path, v: &[i64]) -> io::Result<()> {
    std::fs::write(path, v.iter().flat_map(|x| x.to_le_bytes()).collect::<Vec<u8>>())
}

/// Writes a little-endian `u32` array file.
pub fn write_u32_file(path: &Path, v: &[u32]) -> io::Result<()> {
    std::fs::write(path, v.iter().flat_map(|x| x.to_le_bytes()).collect::<Vec<u8>>())
}

/// Where one episode's media files are read from: its folder, or its key in the bucket.
#[derive(Clone, Copy, Debug)]
pub enum Source<'a> {
    /// A local media (or staging) folder.
    Folder(&'a Path),
    /// Key `.1` of the bucket.
    Bucket(&'a Bucket, &'a str),
}

impl Source<'_> {
    /// The whole of file `name` (indexes, times, alignments: small). Blocking.
    pub fn read_whole(&self, name: &str) -> io::Result<Bytes> {
        match self {
            Source::Folder(dir) => std::fs::read(dir.join(name)).map(Bytes::from),
            Source::Bucket(b, key) => b.read_whole(key, name),
        }
    }

    /// File `name`, opened for positioned reads. Blocking.
    pub fn blob(&self, name: &str) -> io::Result<Blob> {
        match self {
            Source::Folder(dir) => Blob::local(std::fs::File::open(dir.join(name))?),
            Source::Bucket(b, key) => b.open(key, name).map(Blob::Remote),
        }
    }

    /// File `name` as errors name it.
    pub fn display(&self, name: &str) -> String {
        match self {
            Source::Folder(dir) => dir.join(name).display().to_string(),
            Source::Bucket(b, key) => format!("s3://{}/{}/{key}/{name}", b.settings().bucket, b.settings().prefix),
        }
    }

    /// File `name` as little-endian `i64`s.
    pub fn read_i64s(&self, name: &str) -> io::Result<Vec<i64>> {
        let raw = self.read_whole(name)?;
        Ok(raw.chunks_exact(8).map(|c| i64::from_le_bytes(c.try_into().unwrap_or([0; 8]))).collect())
    }

    /// File `name` as little-endian `u32`s.
    pub fn read_u32s(&self, name: &str) -> io::Result<Vec<u32>> {
        let raw = self.read_whole(name)?;
        Ok(raw.chunks_exact(4).map(|c| u32::from_le_bytes(c.try_into().unwrap_or([0; 4]))).collect())
    }
}

/// The media store of a process: committed media in the local folder or in the bucket;
/// staging folders always local ([`LocalMedia::staging_root`]).
#[derive(Debug)]
pub struct MediaStore {
    local: LocalMedia,
    bucket: Option<Bucket>,
}

impl MediaStore {
    /// The store `config` names: `<data_dir>/media`, or the bucket of `config.s3` (its client
    /// built, nothing asked yet: see [`MediaStore::check`]).
    /// The credentials come from the environment ([`bucket::Credentials::from_env`]).
    pub fn new(config: &Config) -> anyhow::Result<MediaStore> {
        let credentials = config.s3.as_ref().map(|_| bucket::Credentials::from_env()).transpose()?;
        Self::with_credentials(config, credentials)
    }

    /// [`MediaStore::new`] with the bucket's credentials given (the benchmarks' own server).
    pub fn with_credentials(config: &Config, credentials: Option<bucket::Credentials>) -> anyhow::Result<MediaStore> {
        let local = LocalMedia::new(&config.data_dir)?;
        let bucket = match (&config.s3, credentials) {
            (Some(s), Some(c)) => Some(Bucket::connect(s, c, config.media_cache_bytes)?),
            (Some(_), None) => anyhow::bail!("media_store = \"s3\" needs credentials"),
            (None, _) => None,
        };
        Ok(MediaStore { local, bucket })
    }

    /// One request to the bucket, so a wrong `s3_*` key fails at start-up, naming the key.
    pub async fn check(&self) -> anyhow::Result<()> {
        match &self.bucket {
            Some(b) => b.check().await,
            None => Ok(()),
        }
    }

    /// The local store: staging, and committed media unless a bucket holds them.
    pub fn local(&self) -> &LocalMedia {
        &self.local
    }

    /// The bucket, when media live in one.
    pub fn bucket(&self) -> Option<&Bucket> {
        self.bucket.as_ref()
    }

    /// Where staging folders are written (always local).
    pub fn staging_root(&self) -> PathBuf {
        self.local.staging_root()
    }

    /// Opens the media of `detail`. Blocking: file opens or HEAD requests, index reads.
    pub fn open(&self, detail: Arc<EpisodeDetail>) -> io::Result<EpisodeMedia> {
        match &self.bucket {
            None => self.local.open(detail),
            Some(b) => {
                let key = detail.media_key.clone();
                EpisodeMedia::open_in(&Source::Bucket(b, &key), detail)
            }
        }
    }

    /// Whether committed media of `key` are there.
    pub async fn exists(&self, key: &str) -> io::Result<bool> {
        match &self.bucket {
            None => Ok(self.local.dir(key).exists()),
            Some(b) => b.exists(key).await,
        }
    }

    /// Commits a complete staging folder as `key`: renamed into place, or uploaded and then
    /// removed. Media already there (the same file ingested into another project) are kept
    /// and the staged copy dropped.
    pub async fn commit(&self, staging: &Path, key: &str) -> io::Result<()> {
        match &self.bucket {
            None => {
                let (local, staging, key) = (self.local.clone(), staging.to_owned(), key.to_owned());
                tokio::task::spawn_blocking(move || local.commit(&staging, &key).map(|_| ()))
                    .await
                    .map_err(io::Error::other)?
            }
            Some(b) => {
                if !b.exists(key).await?
                    && let Err(e) = b.upload(staging, key).await
                {
                    // A part-uploaded key has no marker, so it never counts as present;
                    // remove what went up rather than wait for a sweep.
                    let _ = b.remove(key).await;
                    return Err(e);
                }
                tokio::fs::remove_dir_all(staging).await
            }
        }
    }

    /// The episodes of `refs` (id, media key) whose committed media are not there: one `stat`
    /// each locally, one listing of the bucket's prefix otherwise.
    pub async fn missing<'a>(&self, refs: impl IntoIterator<Item = (i64, &'a str)>) -> io::Result<Vec<i64>> {
        let Some(b) = &self.bucket else { return Ok(crate::fsck::missing(self.local.root(), refs)) };
        let held = b.inventory().await?;
        Ok(refs.into_iter().filter(|(_, key)| !held.get(*key).is_some_and(|k| k.complete)).map(|(id, _)| id).collect())
    }

    /// Removes the committed media of `key` (an ingest whose row could not be written).
    pub async fn remove(&self, key: &str) -> io::Result<()> {
        match &self.bucket {
            None => tokio::fs::remove_dir_all(self.local.dir(key)).await,
            Some(b) => b.remove(key).await.map(|_| ()),
        }
    }
}

/// The local-folder media store. It opens episodes but keeps none open: the one cache of
/// opened episodes is [`crate::state::Episodes`].
#[derive(Clone, Debug)]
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
