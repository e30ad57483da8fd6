//! The files of one upload, staged in a spooled folder that mirrors their relative paths:
//! one episode file as before, or a folder sent file by file (a browser's
//! `<input type=file webkitdirectory>` names each part by its path below the chosen folder) —
//! a rosbag2 folder split into several `.mcap` files, a LeRobot dataset, a folder of episode
//! files. The folder is then read as `cairn ingest DIR` reads one ([`collect_files`]).
//!
//! A part's name is a path chosen by the client, so it is checked before anything is
//! created: relative, made of plain names (no `..`, `.`, empty or control-character
//! components), at most [`MAX_PATH_BYTES`], and not taken twice or used as both a file and
//! a folder. The folder is removed when the [`UploadTree`] is dropped, on every path.

use super::identity::collect_files;
use super::spool::SpoolDir;
use std::collections::BTreeSet;
use std::path::{Component, Path, PathBuf};

/// The most files one upload may hold (a LeRobot v2.1 dataset has one parquet file per
/// episode and one video per camera and episode).
pub const MAX_FILES: usize = 10_000;

/// The longest relative path accepted, bytes.
pub const MAX_PATH_BYTES: usize = 1024;

/// Checks a part's file name as a relative path below the upload folder; the error says
/// what is wrong (the caller names the path).
pub fn relative_path(name: &str) -> Result<PathBuf, String> {
    if name.is_empty() {
        return Err("is empty".into());
    }
    if name.len() > MAX_PATH_BYTES {
        return Err(format!("is longer than {MAX_PATH_BYTES} bytes"));
    }
    if name.chars().any(char::is_control) {
        return Err("contains a control character".into());
    }
    // Windows separators and drive letters would mean something else on another system.
    if name.contains('\\') {
        return Err("contains a backslash; paths are separated by /".into());
    }
    if name.starts_with('/') || name.as_bytes().get(1) == Some(&b':') {
        return Err("is absolute; expected a path relative to the uploaded folder".into());
    }
    let mut out = PathBuf::new();
    for part in name.split('/') {
        match part {
            "" => return Err("has an empty path component".into()),
            "." | ".." => return Err(format!("has a {part:?} component")),
            p if p.len() > 255 => return Err("has a path component longer than 255 bytes".into()),
            p => out.push(p),
        }
    }
    debug_assert!(out.components().all(|c| matches!(c, Component::Normal(_))));
    Ok(out)
}

/// The staged files of one upload.
#[derive(Debug)]
pub struct UploadTree {
    dir: SpoolDir,
    files: BTreeSet<PathBuf>,
    folders: BTreeSet<PathBuf>,
}

impl UploadTree {
    /// A fresh, empty upload folder in the spool `spool_dir`.
    pub fn create(spool_dir: &Path) -> std::io::Result<UploadTree> {
        Ok(UploadTree { dir: SpoolDir::create(spool_dir)?, files: BTreeSet::new(), folders: BTreeSet::new() })
    }

    /// Reserves the file `rel` (from [`relative_path`]) and returns where to write it, its
    /// folders created. Refused: a path taken before, a path below a file, a file where a
    /// folder is, and more than [`MAX_FILES`] files.
    pub fn add(&mut self, rel: &Path) -> Result<PathBuf, String> {
        if self.files.len() >= MAX_FILES {
            return Err(format!("one upload holds at most {MAX_FILES} files"));
        }
        if self.files.contains(rel) {
            return Err("is sent twice".into());
        }
        if self.folders.contains(rel) {
            return Err("is a folder of another uploaded file".into());
        }
        let parents: Vec<&Path> = rel.ancestors().skip(1).filter(|p| !p.as_os_str().is_empty()).collect();
        if let Some(file) = parents.iter().find(|p| self.files.contains(**p)) {
            return Err(format!("lies below {}, which is an uploaded file", file.display()));
        }
        self.folders.extend(parents.iter().map(|p| p.to_path_buf()));
        self.files.insert(rel.to_path_buf());
        let path = self.dir.path().join(rel);
        if let Some(parent) = path.parent() {
            std::fs::create_dir_all(parent).map_err(|e| format!("cannot be staged: {e}"))?;
        }
        Ok(path)
    }

    /// How many files were added.
    pub fn len(&self) -> usize {
        self.files.len()
    }

    /// Whether no file was added.
    pub fn is_empty(&self) -> bool {
        self.files.is_empty()
    }

    /// The only file, when the upload is one file.
    pub fn single(&self) -> Option<&Path> {
        if self.files.len() == 1 { self.files.first().map(PathBuf::as_path) } else { None }
    }

    /// The staged folder.
    pub fn path(&self) -> &Path {
        self.dir.path()
    }
}

/// The inputs an upload folder `root` holds, as `cairn ingest` finds them ([`collect_files`]):
/// each with its absolute path and the name to record (its path below the folder; the folder
/// itself, when it is a dataset or a split bag, is `upload`).
pub fn inputs_of(root: &Path) -> std::io::Result<Vec<(PathBuf, String)>> {
    Ok(collect_files(root)?
        .into_iter()
        .map(|p| {
            let name = p.strip_prefix(root).map(|r| r.display().to_string()).unwrap_or_default();
            let name = if name.is_empty() { "upload".to_owned() } else { name };
            (p, name)
        })
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn client_paths_are_plain_relative_names() {
        assert_eq!(relative_path("bag/run_0.mcap").expect("ok"), PathBuf::from("bag/run_0.mcap"));
        assert_eq!(relative_path("episode 1.hdf5").expect("ok"), PathBuf::from("episode 1.hdf5"));
        for (bad, why) in [
            ("", "empty"),
            ("/etc/passwd", "absolute"),
            ("C:/x.hdf5", "absolute"),
            ("a/../../x", "\"..\""),
            ("a/./x", "\".\""),
            ("a//x", "empty path component"),
            ("a/", "empty path component"),
            ("a\\x", "backslash"),
            ("a\nb", "control"),
        ] {
            let e = relative_path(bad).expect_err(bad);
            assert!(e.contains(why), "{bad:?}: {e}");
        }
    }

    #[test]
    fn a_path_is_taken_once_and_is_a_file_or_a_folder() {
        let spool = tempfile::tempdir().expect("tmp");
        let mut t = UploadTree::create(spool.path()).expect("tree");
        let at = t.add(Path::new("d/meta/info.json")).expect("add");
        assert!(at.starts_with(t.path()) && at.parent().expect("parent").is_dir());
        assert!(t.add(Path::new("d/meta/info.json")).expect_err("twice").contains("twice"));
        assert!(t.add(Path::new("d/meta")).expect_err("folder").contains("folder"));
        assert!(t.add(Path::new("d/meta/info.json/x")).expect_err("below a file").contains("below d/meta/info.json"));
        assert_eq!((t.len(), t.single().is_some()), (1, true));
        let dir = t.path().to_path_buf();
        drop(t);
        assert!(!dir.exists(), "dropping removes the staged folder");
    }
}
