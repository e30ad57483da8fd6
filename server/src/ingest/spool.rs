//! Temporary copies of incoming episode files (`<data-dir>/uploads/*.upload`): an upload
//! streamed to disk, or a file copied out of an import root. Each is removed when its
//! [`SpoolFile`] is dropped, on every path, a client that disconnects mid-upload included.
//!
//! While a copy is in use its owner holds a shared `flock` on it, so the start-up
//! [`sweep`] of another process (a `cairn ingest` next to a running server, two servers on
//! one data folder) can tell work in progress from a file a crashed process left: it removes
//! only files on which it can take an exclusive lock. The lock is shared, not exclusive,
//! because libhdf5 in the parser takes a shared lock of its own on the file it reads.

use rustix::fs::FlockOperation;
use rustix::io::Errno;
use std::fs::{File, OpenOptions};
use std::io;
use std::os::unix::fs::MetadataExt;
use std::path::{Path, PathBuf};

/// The suffix of spooled files.
pub const SUFFIX: &str = "upload";

/// One spooled file, locked while it exists; dropping it removes the file.
#[derive(Debug)]
pub struct SpoolFile {
    path: PathBuf,
    file: File,
}

impl SpoolFile {
    /// Creates a fresh, empty, locked file in `dir` (created when missing).
    pub fn create(dir: &Path) -> io::Result<SpoolFile> {
        std::fs::create_dir_all(dir)?;
        loop {
            let path = dir.join(format!("{}.{SUFFIX}", crate::media::fresh_name()));
            let file = OpenOptions::new().read(true).write(true).create_new(true).open(&path)?;
            // A sweep may hold the new file for a moment, or have locked and removed it
            // between its creation and our lock (then our lock would protect an unlinked
            // file): either way, start again under a new name.
            match rustix::fs::flock(&file, FlockOperation::NonBlockingLockShared) {
                Ok(()) => {}
                Err(Errno::WOULDBLOCK) => continue,
                Err(e) => return Err(e.into()),
            }
            if file.metadata()?.nlink() > 0 {
                return Ok(SpoolFile { path, file });
            }
        }
    }

    /// Where the file is.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The open file (a descriptor of it keeps the lock).
    pub fn file(&self) -> &File {
        &self.file
    }

    /// A spooled copy of everything `from` holds, read from its current position.
    pub fn copy_from(dir: &Path, mut from: File) -> io::Result<SpoolFile> {
        let spool = SpoolFile::create(dir)?;
        // `io::copy` between files uses copy_file_range (a reflink where the file system can).
        io::copy(&mut from, &mut &spool.file)?;
        Ok(spool)
    }
}

impl Drop for SpoolFile {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.path);
    }
}

/// A spooled folder (a LeRobot dataset copied out of an import root): `<name>.upload.d`
/// beside its locked marker file `<name>.upload`. The sweep removes the folder with an
/// abandoned marker; dropping removes both.
#[derive(Debug)]
pub struct SpoolDir {
    dir: PathBuf,
    _marker: SpoolFile,
}

impl SpoolDir {
    /// Creates a fresh, empty folder in `dir`, held by a locked marker.
    pub fn create(dir: &Path) -> io::Result<SpoolDir> {
        let marker = SpoolFile::create(dir)?;
        let folder = marker.path().with_extension(format!("{SUFFIX}.d"));
        std::fs::create_dir(&folder)?;
        Ok(SpoolDir { dir: folder, _marker: marker })
    }

    /// Where the folder is.
    pub fn path(&self) -> &Path {
        &self.dir
    }
}

impl Drop for SpoolDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.dir);
    }
}

/// Removes spooled files in `dir` that no process holds: those on which an exclusive,
/// non-blocking lock succeeds. Returns how many were removed; a missing `dir` is empty.
pub fn sweep(dir: &Path) -> io::Result<usize> {
    let entries = match std::fs::read_dir(dir) {
        Ok(e) => e,
        Err(e) if e.kind() == io::ErrorKind::NotFound => return Ok(0),
        Err(e) => return Err(e),
    };
    let mut removed = 0;
    for entry in entries.flatten() {
        let path = entry.path();
        if path.extension().is_none_or(|e| e != SUFFIX) {
            continue;
        }
        let Ok(file) = File::open(&path) else { continue };
        match rustix::fs::flock(&file, FlockOperation::NonBlockingLockExclusive) {
            Ok(()) => {
                std::fs::remove_file(&path)?;
                // The folder a spooled dataset was copied into, if this marker held one.
                let _ = std::fs::remove_dir_all(path.with_extension(format!("{SUFFIX}.d")));
                removed += 1;
            }
            Err(Errno::WOULDBLOCK) => {}
            Err(e) => return Err(e.into()),
        }
    }
    Ok(removed)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_sweep_removes_only_files_nobody_holds() {
        let dir = tempfile::tempdir().expect("tmp");
        let held = SpoolFile::create(dir.path()).expect("create");
        let abandoned = dir.path().join("0123.upload");
        std::fs::write(&abandoned, b"left by a crash").expect("write");
        std::fs::write(dir.path().join("other.txt"), b"not ours").expect("write");
        assert_eq!(sweep(dir.path()).expect("sweep"), 1);
        assert!(held.path().exists(), "a file in use is left alone");
        assert!(!abandoned.exists());
        assert!(dir.path().join("other.txt").exists());
        let path = held.path().to_path_buf();
        drop(held);
        assert!(!path.exists(), "dropping removes the file");
    }
}
