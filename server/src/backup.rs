//! `cairn backup` and `cairn restore`: the database and the media folder, with a manifest of
//! every file's size and SHA-256, written so that nothing half-done is ever taken for a backup
//! or a restored data folder.
//!
//! Consistency without stopping the server: the SQLite database is copied first, with
//! `VACUUM INTO` (a transactionally consistent snapshot taken while the server runs), then the
//! media. Media folders are content-addressed and never change once committed, so every folder
//! the snapshot refers to is there to copy; one committed after the snapshot is copied too and
//! is harmless (an unreferenced folder, swept at the next start). PostgreSQL is dumped with its
//! own tools (`pg_dump`, docs/operations.md); `cairn backup` then copies the media and says so.
//!
//! Both write into a `.partial` folder beside the destination and rename it into place at the
//! end; any failure (a full disk, a corrupt file) removes it and names the file.

use crate::export::hashed::HashedFile;
use crate::export::manifest::hash_file;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// The manifest's file name inside a backup folder.
pub const MANIFEST: &str = "backup.json";
/// The SQLite database's file name inside a backup folder and a data folder.
pub const DATABASE: &str = "cairn.db";

/// `backup.json`: what a backup holds.
#[derive(Debug, Serialize, Deserialize, PartialEq)]
pub struct BackupManifest {
    /// The `cairn` version that wrote it.
    pub cairn_version: String,
    /// When, unix ms.
    pub created_ms: i64,
    /// `sqlite` (the database is `cairn.db` in the backup) or `postgres` (dumped separately).
    pub database: String,
    /// Every file of the backup but the manifest, relative paths, sorted.
    pub files: Vec<BackupFile>,
}

/// One file of a backup.
#[derive(Debug, Serialize, Deserialize, PartialEq)]
pub struct BackupFile {
    /// Relative to the backup folder, `/`-separated.
    pub path: String,
    pub bytes: u64,
    pub sha256: String,
}

/// A failure, naming the file or folder it concerns.
#[derive(Debug, thiserror::Error)]
pub enum BackupError {
    #[error("{0}: {1}")]
    Io(PathBuf, std::io::Error),
    #[error("{0}")]
    Refused(String),
}

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> BackupError + '_ {
    move |e| BackupError::Io(path.to_path_buf(), e)
}

/// The `.partial` folder beside `dest` that a backup or restore is written into.
pub fn partial_of(dest: &Path) -> PathBuf {
    let name = dest.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    dest.with_file_name(format!(".{name}.partial"))
}

/// Every regular file below `root/sub` (relative to `root`), sorted; `.staging` is skipped.
fn files_below(root: &Path, sub: &str) -> Result<Vec<String>, BackupError> {
    let mut out = Vec::new();
    let mut stack = vec![root.join(sub)];
    while let Some(dir) = stack.pop() {
        if !dir.exists() {
            continue;
        }
        for entry in std::fs::read_dir(&dir).map_err(io(&dir))? {
            let entry = entry.map_err(io(&dir))?;
            let path = entry.path();
            let kind = entry.file_type().map_err(io(&path))?;
            if entry.file_name() == ".staging" {
                continue;
            }
            if kind.is_dir() {
                stack.push(path);
            } else if kind.is_file() {
                let rel = path.strip_prefix(root).unwrap_or(&path);
                out.push(rel.to_string_lossy().replace('\\', "/"));
            }
        }
    }
    out.sort();
    Ok(out)
}

/// Copies the media of `data_dir` into `into/media`, hashing each file; `progress` gets the
/// bytes of each file copied. Returns the files' entries.
pub fn copy_media(data_dir: &Path, into: &Path, progress: &mut dyn FnMut(u64)) -> Result<Vec<BackupFile>, BackupError> {
    let mut out = Vec::new();
    for rel in files_below(data_dir, "media")? {
        let (from, to) = (data_dir.join(&rel), into.join(&rel));
        if let Some(parent) = to.parent() {
            std::fs::create_dir_all(parent).map_err(io(parent))?;
        }
        // Hashed as it is written (and synced), not read back afterwards.
        let mut src = std::fs::File::open(&from).map_err(io(&from))?;
        let mut dst = HashedFile::create(&to).map_err(io(&to))?;
        std::io::copy(&mut src, &mut dst).map_err(io(&to))?;
        let (bytes, sha256) = dst.finish().map_err(io(&to))?;
        progress(bytes);
        out.push(BackupFile { path: rel, bytes, sha256 });
    }
    Ok(out)
}

/// Total bytes of the media of `data_dir` (for a progress bar).
pub fn media_bytes(data_dir: &Path) -> Result<u64, BackupError> {
    let mut total = 0;
    for rel in files_below(data_dir, "media")? {
        let p = data_dir.join(&rel);
        total += std::fs::metadata(&p).map_err(io(&p))?.len();
    }
    Ok(total)
}

/// Writes the manifest and fsyncs it; then renames `partial` to `dest`.
pub fn seal(partial: &Path, dest: &Path, manifest: &BackupManifest) -> Result<(), BackupError> {
    let path = partial.join(MANIFEST);
    let text = serde_json::to_vec_pretty(manifest).map_err(|e| BackupError::Refused(e.to_string()))?;
    std::fs::write(&path, text).map_err(io(&path))?;
    std::fs::File::open(&path).and_then(|f| f.sync_all()).map_err(io(&path))?;
    std::fs::rename(partial, dest).map_err(io(dest))
}

/// Reads a backup's manifest and checks every file against it: present, same size, same
/// SHA-256, and no file the manifest does not list. The first mismatch is named.
pub fn verify(backup: &Path) -> Result<BackupManifest, BackupError> {
    let path = backup.join(MANIFEST);
    let text = std::fs::read(&path).map_err(io(&path))?;
    let m: BackupManifest = serde_json::from_slice(&text)
        .map_err(|e| BackupError::Refused(format!("{}: not a Cairn backup manifest: {e}", path.display())))?;
    for f in &m.files {
        if f.path.split('/').any(|c| c == ".." || c.is_empty()) {
            return Err(BackupError::Refused(format!("{}: bad path {:?}", path.display(), f.path)));
        }
        let p = backup.join(&f.path);
        let (bytes, sha256) = hash_file(&p).map_err(io(&p))?;
        if (bytes, sha256.as_str()) != (f.bytes, f.sha256.as_str()) {
            return Err(BackupError::Refused(format!(
                "{}: {bytes} bytes with SHA-256 {sha256}, the manifest says {} bytes with {}",
                p.display(),
                f.bytes,
                f.sha256
            )));
        }
    }
    let mut listed: Vec<&str> = m.files.iter().map(|f| f.path.as_str()).collect();
    listed.sort_unstable();
    let mut present = files_below(backup, "media")?;
    if backup.join(DATABASE).exists() {
        present.push(DATABASE.to_owned());
    }
    present.sort();
    if let Some(extra) = present.iter().find(|p| listed.binary_search(&p.as_str()).is_err()) {
        return Err(BackupError::Refused(format!("{}: not in the manifest", backup.join(extra).display())));
    }
    Ok(m)
}

/// Copies a verified backup's files into `partial` (a restore's staging folder).
pub fn copy_back(
    backup: &Path,
    m: &BackupManifest,
    partial: &Path,
    progress: &mut dyn FnMut(u64),
) -> Result<(), BackupError> {
    for f in &m.files {
        let (from, to) = (backup.join(&f.path), partial.join(&f.path));
        if let Some(parent) = to.parent() {
            std::fs::create_dir_all(parent).map_err(io(parent))?;
        }
        let bytes = std::fs::copy(&from, &to).map_err(io(&to))?;
        std::fs::File::open(&to).and_then(|f| f.sync_all()).map_err(io(&to))?;
        progress(bytes);
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn verify_names_a_changed_missing_or_extra_file() {
        let dir = tempfile::tempdir().expect("tmp");
        let (data, dest) = (dir.path().join("data"), dir.path().join("backup"));
        std::fs::create_dir_all(data.join("media/abc")).expect("mkdir");
        std::fs::create_dir_all(data.join("media/.staging/x")).expect("mkdir");
        std::fs::write(data.join("media/abc/frames.pack"), b"frames").expect("write");
        std::fs::write(data.join("media/.staging/x/half"), b"half").expect("write");
        let partial = partial_of(&dest);
        let files = copy_media(&data, &partial, &mut |_| {}).expect("copy");
        assert_eq!(files.iter().map(|f| f.path.as_str()).collect::<Vec<_>>(), ["media/abc/frames.pack"], "no staging");
        let m = BackupManifest { cairn_version: "t".into(), created_ms: 1, database: "postgres".into(), files };
        seal(&partial, &dest, &m).expect("seal");
        assert!(!partial.exists());
        assert_eq!(verify(&dest).expect("verify"), m);

        std::fs::write(dest.join("media/abc/frames.pack"), b"frameZ").expect("tamper");
        let err = verify(&dest).expect_err("changed").to_string();
        assert!(err.contains("media/abc/frames.pack") && err.contains("the manifest says"), "{err}");
        std::fs::remove_file(dest.join("media/abc/frames.pack")).expect("rm");
        let err = verify(&dest).expect_err("missing").to_string();
        assert!(err.contains("media/abc/frames.pack"), "{err}");
        std::fs::write(dest.join("media/abc/frames.pack"), b"frames").expect("restore");
        std::fs::write(dest.join("media/abc/extra"), b"x").expect("extra");
        let err = verify(&dest).expect_err("extra").to_string();
        assert!(err.contains("media/abc/extra") && err.contains("not in the manifest"), "{err}");
    }
}
