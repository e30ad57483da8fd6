//! Leases on ingest work in progress, so that a start-up sweep removes only what is provably
//! abandoned, even with several processes on one data folder (a `cairn ingest` next to a
//! running server, two servers).
//!
//! - A staging folder `media/.staging/<name>/` is in use while its owner holds an exclusive
//!   `flock` on `media/.staging/<name>.lock`. The lock file is created and locked before the
//!   folder exists and removed after the folder is gone, so a folder without a lock file, or
//!   with one nobody holds, is a crash's leftover.
//! - A media folder `media/<key>/` that no episode refers to yet may be one another process
//!   has just moved into place and is about to insert the row for. Such a process holds a
//!   shared lock on `media/.staging/<key>.commit` from before the move until after the insert;
//!   the sweep locks a candidate's file exclusively and re-reads the database before removing.
//!
//! Locks held by a process vanish with it (the kernel releases them), which is what makes a
//! lock a proof: nothing to expire, no clock to trust.

use rustix::fs::FlockOperation;
use rustix::io::Errno;
use std::collections::HashSet;
use std::fs::{File, OpenOptions};
use std::io;
use std::os::unix::fs::MetadataExt;
use std::path::{Path, PathBuf};

/// A staging folder in use. Dropping it removes the folder (if it was not moved into place)
/// and then its lock file.
#[derive(Debug)]
pub struct StagingLease {
    dir: PathBuf,
    lock_path: PathBuf,
    _lock: File,
}

impl StagingLease {
    /// A fresh, empty, leased staging folder under `staging_root`.
    pub fn create(staging_root: &Path) -> io::Result<StagingLease> {
        std::fs::create_dir_all(staging_root)?;
        loop {
            let name = crate::media::fresh_name();
            let lock_path = staging_root.join(format!("{name}.lock"));
            let lock = OpenOptions::new().write(true).create_new(true).open(&lock_path)?;
            // A sweep may hold the lone new lock file for a moment, or have taken and removed
            // it before we locked it: then start again under a new name.
            match rustix::fs::flock(&lock, FlockOperation::NonBlockingLockExclusive) {
                Ok(()) => {}
                Err(Errno::WOULDBLOCK) => continue,
                Err(e) => return Err(e.into()),
            }
            if lock.metadata()?.nlink() == 0 {
                continue;
            }
            let dir = staging_root.join(&name);
            std::fs::create_dir(&dir)?;
            return Ok(StagingLease { dir, lock_path, _lock: lock });
        }
    }

    /// The folder.
    pub fn path(&self) -> &Path {
        &self.dir
    }
}

impl Drop for StagingLease {
    fn drop(&mut self) {
        match std::fs::remove_dir_all(&self.dir) {
            Ok(()) => {}
            Err(e) if e.kind() == io::ErrorKind::NotFound => {}
            // Keep the lock file: without it the folder would look abandoned while it is
            // not empty for a reason worth seeing; the next sweep retries.
            Err(_) => return,
        }
        let _ = std::fs::remove_file(&self.lock_path);
    }
}

/// A shared lease on a media key, held from before its folder is moved into place until its
/// episode row is committed.
#[derive(Debug)]
pub struct KeyLease {
    path: PathBuf,
    file: File,
}

fn key_lock_path(staging_root: &Path, key: &str) -> PathBuf {
    staging_root.join(format!("{key}.commit"))
}

impl KeyLease {
    /// Takes a shared lease on `key`, waiting while a sweep examines it (briefly).
    pub fn hold(staging_root: &Path, key: &str) -> io::Result<KeyLease> {
        let path = key_lock_path(staging_root, key);
        loop {
            let file = OpenOptions::new().write(true).create(true).truncate(false).open(&path)?;
            rustix::fs::flock(&file, FlockOperation::LockShared)?;
            // The file we locked must still be the one at the path (a sweep or the last
            // holder may have removed it meanwhile); else lock the new one.
            match std::fs::metadata(&path) {
                Ok(m) if m.ino() == file.metadata()?.ino() => return Ok(KeyLease { path, file }),
                Ok(_) => {}
                Err(e) if e.kind() == io::ErrorKind::NotFound => {}
                Err(e) => return Err(e),
            }
        }
    }
}

impl Drop for KeyLease {
    fn drop(&mut self) {
        // The last holder removes the file; with others still holding it, it stays.
        if rustix::fs::flock(&self.file, FlockOperation::NonBlockingLockExclusive).is_ok() {
            let _ = std::fs::remove_file(&self.path);
        }
    }
}

/// An exclusive lock on `path` if nobody holds one (`None` when the file is held). With
/// `create`, a missing file is created.
fn try_exclusive(path: &Path, create: bool) -> io::Result<Option<File>> {
    let file = OpenOptions::new().write(true).create(create).truncate(false).open(path)?;
    match rustix::fs::flock(&file, FlockOperation::NonBlockingLockExclusive) {
        Ok(()) => Ok(Some(file)),
        Err(Errno::WOULDBLOCK) => Ok(None),
        Err(e) => Err(e.into()),
    }
}

/// Removes the abandoned entries of `staging_root`: folders whose lock file is missing or
/// held by nobody, and lone lock files nobody holds. Returns how many folders were removed.
pub fn sweep_staging(staging_root: &Path) -> io::Result<usize> {
    let mut removed = 0;
    for entry in std::fs::read_dir(staging_root)?.flatten() {
        let path = entry.path();
        let Ok(kind) = entry.file_type() else { continue };
        let name = entry.file_name().to_string_lossy().into_owned();
        if kind.is_dir() {
            let lock_path = staging_root.join(format!("{name}.lock"));
            let lock = match try_exclusive(&lock_path, false) {
                Ok(Some(lock)) => Some(lock),
                Ok(None) => continue,
                Err(e) if e.kind() == io::ErrorKind::NotFound => None,
                Err(e) => return Err(e),
            };
            std::fs::remove_dir_all(&path)?;
            if lock.is_some() {
                std::fs::remove_file(&lock_path)?;
            }
            removed += 1;
        } else if let Some(stem) = name.strip_suffix(".lock").or_else(|| name.strip_suffix(".commit")) {
            if staging_root.join(stem).is_dir() {
                continue;
            }
            if let Ok(Some(_lock)) = try_exclusive(&path, false) {
                std::fs::remove_file(&path)?;
            }
        }
    }
    Ok(removed)
}

/// Media folders under `media_root` not in `keep`, each locked exclusively so that no
/// ingest can be between moving it into place and inserting its row. Folders another
/// process holds are left out.
pub fn lock_unreferenced(
    media_root: &Path,
    staging_root: &Path,
    keep: &HashSet<String>,
) -> io::Result<Vec<(String, File)>> {
    let mut out = Vec::new();
    for entry in std::fs::read_dir(media_root)?.flatten() {
        let name = entry.file_name().to_string_lossy().into_owned();
        if name.starts_with('.') || keep.contains(&name) || !entry.file_type().is_ok_and(|t| t.is_dir()) {
            continue;
        }
        if let Some(lock) = try_exclusive(&key_lock_path(staging_root, &name), true)? {
            out.push((name, lock));
        }
    }
    Ok(out)
}

/// Locks each of `keys` exclusively, as [`lock_unreferenced`] does the folders (for media
/// keys in a bucket, which has no folders to list here); keys this machine's ingests hold are
/// left out.
pub fn lock_keys(staging_root: &Path, keys: impl IntoIterator<Item = String>) -> io::Result<Vec<(String, File)>> {
    let mut out = Vec::new();
    for key in keys {
        if let Some(lock) = try_exclusive(&key_lock_path(staging_root, &key), true)? {
            out.push((key, lock));
        }
    }
    Ok(out)
}

/// Removes the lock files of keys locked with [`lock_keys`] (the locks go with the files).
pub fn unlock_keys(staging_root: &Path, locked: Vec<(String, File)>) {
    for (key, _lock) in locked {
        let _ = std::fs::remove_file(key_lock_path(staging_root, &key));
    }
}

/// Removes the folders of `locked` that are still not in `keep` (read again after locking),
/// then their lock files. Returns how many folders were removed.
pub fn remove_unreferenced(
    media_root: &Path,
    staging_root: &Path,
    locked: Vec<(String, File)>,
    keep: &HashSet<String>,
) -> io::Result<usize> {
    let mut removed = 0;
    for (key, _lock) in locked {
        if !keep.contains(&key) {
            std::fs::remove_dir_all(media_root.join(&key))?;
            removed += 1;
        }
        let _ = std::fs::remove_file(key_lock_path(staging_root, &key));
    }
    Ok(removed)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_sweep_leaves_leased_folders_and_removes_abandoned_ones() {
        let root = tempfile::tempdir().expect("tmp");
        let staging = root.path().join(".staging");
        let held = StagingLease::create(&staging).expect("lease");
        std::fs::write(held.path().join("cam0.jpg"), b"in progress").expect("write");
        // A crash's leftovers: a folder with no lock file, one whose lock nobody holds.
        std::fs::create_dir_all(staging.join("dead1")).expect("mkdir");
        std::fs::create_dir_all(staging.join("dead2")).expect("mkdir");
        std::fs::write(staging.join("dead2.lock"), b"").expect("write");
        assert_eq!(sweep_staging(&staging).expect("sweep"), 2);
        assert!(held.path().join("cam0.jpg").exists(), "work in progress untouched");
        let mut left: Vec<_> = std::fs::read_dir(&staging)
            .expect("ls")
            .flatten()
            .map(|e| e.file_name().into_string().expect("utf8"))
            .collect();
        left.sort();
        assert_eq!(left.len(), 2, "{left:?}: the leased folder and its lock file");
        drop(held);
        assert_eq!(std::fs::read_dir(&staging).expect("ls").count(), 0, "the lease cleans up after itself");
    }

    #[test]
    fn a_key_being_committed_is_not_swept() {
        let root = tempfile::tempdir().expect("tmp");
        let staging = root.path().join(".staging");
        std::fs::create_dir_all(&staging).expect("mkdir");
        std::fs::create_dir_all(root.path().join("k1")).expect("mkdir");
        std::fs::create_dir_all(root.path().join("k2")).expect("mkdir");
        let lease = KeyLease::hold(&staging, "k1").expect("hold");
        let locked = lock_unreferenced(root.path(), &staging, &HashSet::new()).expect("lock");
        assert_eq!(locked.iter().map(|(k, _)| k.as_str()).collect::<Vec<_>>(), ["k2"]);
        assert_eq!(remove_unreferenced(root.path(), &staging, locked, &HashSet::new()).expect("rm"), 1);
        assert!(root.path().join("k1").exists());
        drop(lease);
        assert_eq!(std::fs::read_dir(&staging).expect("ls").count(), 0, "the last holder removes its file");
    }
}
