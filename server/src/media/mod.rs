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
//! half-written episode visible. [`LocalMedia::sweep`] removes leftovers at start-up.
//! [`LocalMedia`] is the local-folder implementation; an object store can take its place
//! behind the same methods.

pub mod framepack;
pub mod streamfile;
pub mod timing;

use framepack::FramePack;
use std::collections::{HashMap, HashSet, VecDeque};
use std::io;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};
use streamfile::StreamFile;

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

/// Opened media of one episode, cached so hot paths do no `open` or index parsing.
#[derive(Debug)]
pub struct EpisodeMedia {
    /// Folder.
    pub dir: PathBuf,
    /// Frame packs by camera index.
    pub frames: Vec<FramePack>,
    /// Thumbnail packs by camera index.
    pub thumbs: Vec<FramePack>,
    /// Reference frame → camera frame, by camera index.
    pub camera_align: Vec<Vec<u32>>,
    /// Frame times (ns, the file's clock), by camera index.
    pub frame_times: Vec<Vec<i64>>,
    /// Stream files by stream index.
    pub streams: Vec<StreamFile>,
    /// Reference frame → sample index, by stream index.
    pub stream_align: Vec<Vec<u32>>,
}

/// Opened episodes by media key, and their keys in insertion order (oldest evicted first).
type Cache = (HashMap<String, Arc<EpisodeMedia>>, VecDeque<String>);

/// The local-folder media store with a small cache of opened episodes.
#[derive(Debug)]
pub struct LocalMedia {
    root: PathBuf,
    cache: Mutex<Cache>,
}

/// Opened episodes kept in memory (file handles and indexes, not frame data).
const CACHE_EPISODES: usize = 64;

impl LocalMedia {
    /// A store rooted at `<data_dir>/media`.
    pub fn new(data_dir: &Path) -> io::Result<LocalMedia> {
        let root = data_dir.join("media");
        std::fs::create_dir_all(root.join(".staging"))?;
        Ok(LocalMedia { root, cache: Mutex::new((HashMap::new(), VecDeque::new())) })
    }

    /// A fresh, empty staging folder.
    pub fn staging_dir(&self) -> io::Result<PathBuf> {
        let dir = self.root.join(".staging").join(crate::auth::secret::new_session_id());
        std::fs::create_dir_all(&dir)?;
        Ok(dir)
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

    /// Deletes staging leftovers and media folders no episode refers to (a crash between the
    /// rename and the database commit). `keep` is the set of keys the database knows.
    pub fn sweep(&self, keep: &HashSet<String>) -> io::Result<usize> {
        let mut removed = 0;
        let staging = self.root.join(".staging");
        for e in std::fs::read_dir(&staging)?.flatten() {
            std::fs::remove_dir_all(e.path())?;
            removed += 1;
        }
        for e in std::fs::read_dir(&self.root)?.flatten() {
            let name = e.file_name().to_string_lossy().into_owned();
            if name != ".staging" && !keep.contains(&name) {
                std::fs::remove_dir_all(e.path())?;
                removed += 1;
            }
        }
        Ok(removed)
    }

    /// The media of an episode if it is already open.
    pub fn cached(&self, key: &str) -> Option<Arc<EpisodeMedia>> {
        self.cache.lock().ok().and_then(|c| c.0.get(key).cloned())
    }

    /// Opens (or returns the cached) media of an episode with `cameras` cameras and `streams`
    /// streams.
    pub fn open(&self, key: &str, cameras: usize, streams: usize) -> io::Result<Arc<EpisodeMedia>> {
        if let Ok(cache) = self.cache.lock()
            && let Some(m) = cache.0.get(key)
        {
            return Ok(m.clone());
        }
        let dir = self.dir(key);
        let mut m = EpisodeMedia {
            dir: dir.clone(),
            frames: Vec::new(),
            thumbs: Vec::new(),
            camera_align: Vec::new(),
            frame_times: Vec::new(),
            streams: Vec::new(),
            stream_align: Vec::new(),
        };
        for i in 0..cameras {
            m.frames.push(FramePack::open(&dir, &format!("cam{i}"))?);
            m.thumbs.push(FramePack::open(&dir, &format!("cam{i}.thumb"))?);
            m.camera_align.push(read_u32_file(&dir.join(format!("cam{i}.align")))?);
            m.frame_times.push(read_i64_file(&dir.join(format!("cam{i}.ts")))?);
        }
        for i in 0..streams {
            m.streams.push(StreamFile::open(&dir.join(format!("stream{i}.bin")))?);
            m.stream_align.push(read_u32_file(&dir.join(format!("stream{i}.align")))?);
        }
        let m = Arc::new(m);
        if let Ok(mut cache) = self.cache.lock() {
            let (map, order) = &mut *cache;
            if map.insert(key.to_owned(), m.clone()).is_none() {
                order.push_back(key.to_owned());
            }
            while order.len() > CACHE_EPISODES {
                if let Some(old) = order.pop_front() {
                    map.remove(&old);
                }
            }
        }
        Ok(m)
    }
}
