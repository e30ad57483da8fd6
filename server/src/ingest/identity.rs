//! What an episode is identified by, and where its media lives: the episode files of a
//! folder, their SHA-256, and what is derived from it.
//!
//! - The **content identity** (the `content_hash` column, unique per project) is the source
//!   file's SHA-256, and for a file that holds several episodes (robomimic's `data/demo_<N>`)
//!   the SHA-256 followed by `#` and the episode's part name: `<sha256>#demo_3`. Re-ingesting
//!   the same file finds every one of its episodes present, whatever the options.
//! - The **media key** (the folder under `<data-dir>/media`) is derived from the content and
//!   every read option that changes what the parser writes ([`super::source::EpisodeSource::media_options`]):
//!   the same ALOHA file read with another row interval or colour order gets another folder,
//!   so what is served always matches what the episode describes. A file read without such
//!   options and without parts keeps its SHA-256 as the key, as before this rule, so folders
//!   of native and flat files written by older versions stay shared.

use sha2::{Digest, Sha256};
use std::io::Read;
use std::path::{Path, PathBuf};

/// SHA-256 and size of a file; of a dataset folder (LeRobot), see [`hash_tree`].
pub fn hash_file(path: &Path) -> std::io::Result<(String, u64)> {
    if std::fs::symlink_metadata(path)?.is_dir() {
        if super::ros_files::is_bag_folder(path) {
            return super::ros_files::hash_bag(path);
        }
        return hash_tree(path);
    }
    let mut h = Sha256::new();
    let n = hash_into(path, &mut h)?;
    Ok((hex::encode(h.finalize()), n))
}

fn hash_into(path: &Path, h: &mut Sha256) -> std::io::Result<u64> {
    let mut f = std::fs::File::open(path)?;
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
    Ok(n)
}

/// The regular files below `dir`, relative and sorted; names starting with `.` (a hub
/// download's `.cache`) and symbolic links are left out.
fn tree_files(dir: &Path) -> std::io::Result<Vec<(PathBuf, u64)>> {
    let mut out = Vec::new();
    let mut stack = vec![PathBuf::new()];
    while let Some(rel) = stack.pop() {
        for entry in std::fs::read_dir(dir.join(&rel))? {
            let entry = entry?;
            if entry.file_name().to_string_lossy().starts_with('.') {
                continue;
            }
            let (ft, p) = (entry.file_type()?, rel.join(entry.file_name()));
            if ft.is_dir() {
                stack.push(p);
            } else if ft.is_file() {
                out.push((p, entry.metadata()?.len()));
            }
        }
    }
    out.sort();
    Ok(out)
}

/// SHA-256 of a dataset folder: every regular file's relative path, size and content, in
/// path order, length-prefixed (so no two trees share a preimage), and the total size.
pub fn hash_tree(dir: &Path) -> std::io::Result<(String, u64)> {
    let mut h = Sha256::new();
    h.update(b"cairn.tree.v1\n");
    let mut total = 0u64;
    for (rel, size) in tree_files(dir)? {
        let name = rel.to_string_lossy();
        h.update(format!("{} {name} {size}\n", name.len()).as_bytes());
        let n = hash_into(&dir.join(&rel), &mut h)?;
        if n != size {
            return Err(std::io::Error::other(format!("{name} changed while it was read")));
        }
        total += n;
    }
    Ok((hex::encode(h.finalize()), total))
}

/// Bytes of an input: a file's size, a dataset folder's files together (0 if unreadable).
pub fn input_bytes(path: &Path) -> u64 {
    match std::fs::symlink_metadata(path) {
        Ok(m) if m.is_dir() => tree_files(path).map(|f| f.iter().map(|(_, n)| n).sum()).unwrap_or(0),
        Ok(m) => m.len(),
        Err(_) => 0,
    }
}

/// Whether a file name is one of an episode file (`*.hdf5`, `*.h5`, `*.mcap`).
pub fn is_episode_file(path: &Path) -> bool {
    path.extension().is_some_and(|e| e == "hdf5" || e == "h5" || e == "mcap")
}

/// The episode files under `path`: the file itself, or every `*.hdf5`/`*.h5`/`*.mcap` below a
/// folder, sorted. A folder holding `meta/info.json` is a LeRobot dataset: one input, not
/// searched further. A rosbag2 folder (`metadata.yaml` and its `.mcap`) is one input: its
/// `.mcap` (self-contained: the YAML repeats what the file holds), or, for a recording split
/// into several `.mcap` files, the folder itself ([`super::ros_files`]). Symbolic links are
/// not followed.
pub fn collect_files(path: &Path) -> std::io::Result<Vec<PathBuf>> {
    let meta = std::fs::symlink_metadata(path)?;
    if meta.is_file() || super::lerobot::layout::is_dataset(path) {
        return Ok(vec![path.to_path_buf()]);
    }
    let mut out = Vec::new();
    let mut stack = vec![path.to_path_buf()];
    while let Some(dir) = stack.pop() {
        let (mut files, mut dirs, mut bag) = (Vec::new(), Vec::new(), false);
        for entry in std::fs::read_dir(&dir)?.flatten() {
            let p = entry.path();
            let Ok(ft) = entry.file_type() else { continue };
            if ft.is_dir() && super::lerobot::layout::is_dataset(&p) {
                files.push(p);
            } else if ft.is_dir() {
                dirs.push(p);
            } else if ft.is_file() && is_episode_file(&p) {
                files.push(p);
            } else if ft.is_file() && p.file_name().is_some_and(|n| n == "metadata.yaml") {
                bag = true;
            }
        }
        let mcaps = files.iter().filter(|p| p.extension().is_some_and(|e| e == "mcap")).count();
        if bag && super::ros_files::is_split(super::ros_files::read_metadata(&dir).ok().as_deref(), mcaps) {
            // One episode of several files: the folder is the input, its folders not searched.
            files.retain(|p| p.extension().is_none_or(|e| e != "mcap"));
            out.push(dir.clone());
            out.extend(files);
            continue;
        }
        out.extend(files);
        stack.extend(dirs);
    }
    out.sort();
    Ok(out)
}

/// The content identity of one episode of a file: `file_sha256`, or `file_sha256#part`.
pub fn content_id(file_sha256: &str, part: Option<&str>) -> String {
    match part {
        Some(p) => format!("{file_sha256}#{p}"),
        None => file_sha256.to_owned(),
    }
}

/// The source file's SHA-256 of a content identity (what exports call `source_sha256`).
pub fn file_sha256(content_id: &str) -> &str {
    content_id.split_once('#').map_or(content_id, |(h, _)| h)
}

/// The media folder of the episode `part` of the file `file_sha256` read with `options`
/// (name, value; only those that change the media). Hex, so it is always a safe folder name,
/// whatever part name the file chose.
pub fn media_key(file_sha256: &str, part: Option<&str>, options: &[(&'static str, String)]) -> String {
    if part.is_none() && options.is_empty() {
        return file_sha256.to_owned();
    }
    let mut h = Sha256::new();
    // A versioned preimage with every variable field length-prefixed: a part name is chosen
    // by the file, and no choice of it may make two different inputs share a key.
    h.update(b"cairn.media-key.v2\n");
    h.update(file_sha256.as_bytes());
    if let Some(p) = part {
        h.update(format!("\npart {} ", p.len()).as_bytes());
        h.update(p.as_bytes());
    }
    let mut sorted: Vec<&(&str, String)> = options.iter().collect();
    sorted.sort();
    for (name, value) in sorted {
        h.update(format!("\n{name} {} ", value.len()).as_bytes());
        h.update(value.as_bytes());
    }
    hex::encode(h.finalize())
}

#[cfg(test)]
mod tests {
    use super::*;

    const H: &str = "ab12";

    #[test]
    fn a_plain_file_keeps_its_hash_and_options_or_parts_change_the_key() {
        assert_eq!(media_key(H, None, &[]), H);
        let dt = |v: &str| vec![("dt_secs", v.to_owned()), ("aloha_jpeg_bgr", "true".to_owned())];
        let a = media_key(H, None, &dt("0.02"));
        assert_eq!(a.len(), 64);
        assert_ne!(a, media_key(H, None, &dt("0.04")), "another row interval is other media");
        assert_eq!(a, media_key(H, None, &[("aloha_jpeg_bgr", "true".into()), ("dt_secs", "0.02".into())]));
        assert_ne!(media_key(H, Some("demo_1"), &[]), media_key(H, Some("demo_2"), &[]));
        assert_ne!(media_key(H, Some("demo_1"), &[]), H);
    }

    #[test]
    fn the_identity_of_a_part_carries_the_file_hash() {
        assert_eq!(content_id(H, None), H);
        assert_eq!(content_id(H, Some("demo_3")), "ab12#demo_3");
        assert_eq!(file_sha256("ab12#demo_3"), H);
        assert_eq!(file_sha256(H), H);
    }
}
