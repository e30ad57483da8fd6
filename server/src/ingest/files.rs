//! Files around ingest: which files of a folder are episodes, their SHA-256, and how a
//! refusal names the file and the dataset at fault.

use super::IngestError;
use sha2::{Digest, Sha256};
use std::io::Read;
use std::path::{Path, PathBuf};

/// SHA-256 and size of a file.
pub fn hash_file(path: &Path) -> std::io::Result<(String, u64)> {
    let mut f = std::fs::File::open(path)?;
    let mut h = Sha256::new();
    let mut buf = vec![0u8; 1 << 20];
    let mut n = 0u64;
    loop {
        let k = f.read(&mut buf)?;
        if k == 0 {
            break;
        }
        h.update(&buf[..k]);
        n += k as u64;
    }
    Ok((hex::encode(h.finalize()), n))
}

/// The message of a refused file: `<file>: <why>`, where the reason names the dataset at
/// fault or says `file-level`.
pub(crate) fn refusal(source: &str, e: &IngestError) -> String {
    let why = e.to_string();
    // A full disk is the server's problem, not the file's: say so instead of "file-level".
    if why.contains("os error 28") || why.contains("No space left on device") {
        return format!(
            "{source}: not stored: the data folder ran out of space ({why}); free some and ingest it again"
        );
    }
    if names_dataset(&why) { format!("{source}: {why}") } else { format!("{source}: file-level: {why}") }
}

/// Whether a refusal names an HDF5 object (a word starting with `/`) or says `file-level`.
pub fn names_dataset(msg: &str) -> bool {
    msg.contains("file-level")
        || msg.split_whitespace().any(|w| w.trim_start_matches(['(', '"', '\'']).starts_with('/'))
}

/// The episode files under `path`: the file itself, or every `*.hdf5`/`*.h5` below a folder,
/// sorted. Symbolic links are not followed.
pub fn collect_files(path: &Path) -> std::io::Result<Vec<PathBuf>> {
    let meta = std::fs::symlink_metadata(path)?;
    if meta.is_file() {
        return Ok(vec![path.to_path_buf()]);
    }
    let mut out = Vec::new();
    let mut stack = vec![path.to_path_buf()];
    while let Some(dir) = stack.pop() {
        for entry in std::fs::read_dir(&dir)?.flatten() {
            let p = entry.path();
            let Ok(ft) = entry.file_type() else { continue };
            if ft.is_dir() {
                stack.push(p);
            } else if ft.is_file() && p.extension().is_some_and(|e| e == "hdf5" || e == "h5") {
                out.push(p);
            }
        }
    }
    out.sort();
    Ok(out)
}
