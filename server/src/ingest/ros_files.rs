//! The files of a ROS 2 bag: a bare `.mcap`, or a rosbag2 folder whose recording rosbag2
//! split into several `.mcap` files (`--max-bag-size`, `--max-bag-duration`), listed in its
//! `metadata.yaml` under `relative_file_paths`. Such a folder is one episode: its files in
//! the listed order, each a plain name inside the folder, present, a regular file and listed
//! once; an `.mcap` in the folder that the list leaves out refuses the bag (it would be data
//! silently dropped). Its content identity ([`hash_bag`]) covers every listed file in that
//! order. Only the part of `metadata.yaml` Cairn needs is read ([`parse_metadata`]): the
//! `.mcap` files themselves carry the schemas, channels and messages.

use std::collections::HashSet;
use std::io::Read;
use std::path::{Component, Path, PathBuf};

/// The rosbag2 metadata file of a bag folder.
pub const METADATA: &str = "metadata.yaml";

/// The most files a split bag may list.
pub const MAX_FILES: usize = 10_000;

/// The largest `metadata.yaml` read, bytes (a bag of thousands of topics stays far below).
const MAX_METADATA_BYTES: u64 = 16 << 20;

/// What Cairn reads of `metadata.yaml` (`rosbag2_bagfile_information`).
#[derive(Debug, Default, PartialEq, Eq)]
pub struct BagMetadata {
    pub storage_identifier: Option<String>,
    pub compression_mode: Option<String>,
    /// `relative_file_paths`, in order.
    pub files: Vec<String>,
}

/// A YAML scalar as rosbag2 (yaml-cpp) and Python writers emit them: plain, `'single'`
/// (`''` for a quote) or `"double"` (backslash escapes of `"` and `\`).
fn scalar(text: &str) -> String {
    let t = text.trim();
    if let Some(inner) = t.strip_prefix('\'').and_then(|s| s.strip_suffix('\'')) {
        return inner.replace("''", "'");
    }
    if let Some(inner) = t.strip_prefix('"').and_then(|s| s.strip_suffix('"')) {
        return inner.replace("\\\"", "\"").replace("\\\\", "\\");
    }
    t.to_owned()
}

/// Reads the keys Cairn needs from the `rosbag2_bagfile_information` mapping: block style
/// with indented (yaml-cpp) or indentless (PyYAML, ruamel) sequences, or a flow list
/// `[a.mcap, b.mcap]`. Anything else under the mapping is skipped.
pub fn parse_metadata(text: &str) -> Result<BagMetadata, String> {
    let lines: Vec<(usize, &str)> = text
        .lines()
        .map(|l| (l.len() - l.trim_start().len(), l.trim()))
        .filter(|(_, l)| !l.is_empty() && !l.starts_with('#') && *l != "---")
        .collect();
    let root = lines
        .iter()
        .position(|(i, l)| *i == 0 && *l == "rosbag2_bagfile_information:")
        .ok_or("has no rosbag2_bagfile_information mapping")?;
    let Some(&(indent, _)) = lines.get(root + 1).filter(|(i, _)| *i > 0) else {
        return Err("rosbag2_bagfile_information is empty".into());
    };
    let mut meta = BagMetadata::default();
    let mut listed = false;
    let mut k = root + 1;
    while k < lines.len() && lines[k].0 >= indent {
        let (i, line) = lines[k];
        k += 1;
        if i != indent || line.starts_with("- ") || line == "-" {
            continue;
        }
        let Some((key, value)) = line.split_once(':') else { continue };
        match key.trim() {
            "storage_identifier" => meta.storage_identifier = Some(scalar(value)),
            "compression_mode" => meta.compression_mode = Some(scalar(value)),
            "relative_file_paths" => {
                listed = true;
                let value = value.trim();
                if let Some(flow) = value.strip_prefix('[').and_then(|v| v.strip_suffix(']')) {
                    meta.files = flow.split(',').map(scalar).filter(|s| !s.is_empty()).collect();
                    continue;
                }
                if !value.is_empty() {
                    return Err(format!("relative_file_paths is {value:?}, not a list of file names"));
                }
                while k < lines.len() && lines[k].0 >= indent && lines[k].1.starts_with("- ") {
                    let item = &lines[k].1[2..];
                    if item.contains(": ") || item.ends_with(':') {
                        return Err(format!("relative_file_paths holds {item:?}, not a file name"));
                    }
                    meta.files.push(scalar(item));
                    k += 1;
                }
            }
            _ => {}
        }
    }
    if !listed {
        return Err("rosbag2_bagfile_information has no relative_file_paths".into());
    }
    Ok(meta)
}

/// Whether a folder holding `metadata.yaml` (its text, if readable) and `mcaps` `.mcap`
/// files is one split bag, read as one input: more than one `.mcap`, or a list of more than
/// one file. A folder of one `.mcap` listing at most that one stays the input it was (its
/// `.mcap`, and so the content identity it had).
pub fn is_split(metadata: Option<&str>, mcaps: usize) -> bool {
    mcaps > 1 || metadata.and_then(|t| parse_metadata(t).ok()).is_some_and(|m| m.files.len() > 1)
}

/// Reads `metadata.yaml` of `dir`, at most [`MAX_METADATA_BYTES`].
pub fn read_metadata(dir: &Path) -> Result<String, String> {
    let path = dir.join(METADATA);
    let file = std::fs::File::open(&path).map_err(|e| format!("{METADATA}: {e}"))?;
    let mut text = String::new();
    file.take(MAX_METADATA_BYTES + 1)
        .read_to_string(&mut text)
        .map_err(|e| format!("{METADATA}: not UTF-8 text ({e})"))?;
    if text.len() as u64 > MAX_METADATA_BYTES {
        return Err(format!("{METADATA}: larger than {MAX_METADATA_BYTES} bytes"));
    }
    Ok(text)
}

/// Whether `path` is a folder holding a regular `metadata.yaml` (a rosbag2 folder).
pub fn is_bag_folder(path: &Path) -> bool {
    std::fs::symlink_metadata(path).is_ok_and(|m| m.is_dir())
        && std::fs::symlink_metadata(path.join(METADATA)).is_ok_and(|m| m.is_file())
}

/// The files of a bag: a bare `.mcap` is its own one file; a rosbag2 folder its listed files,
/// checked (see the module header). Names are relative to the folder. The error says what is
/// wrong, naming `metadata.yaml` or the file.
pub fn bag_files(path: &Path) -> Result<Vec<(String, PathBuf)>, String> {
    if !std::fs::symlink_metadata(path).map_err(|e| e.to_string())?.is_dir() {
        let name = path.file_name().map_or_else(String::new, |n| n.to_string_lossy().into_owned());
        return Ok(vec![(name, path.to_path_buf())]);
    }
    let meta = parse_metadata(&read_metadata(path)?).map_err(|e| format!("{METADATA}: {e}"))?;
    if let Some(s) = meta.storage_identifier.as_deref().filter(|s| !s.is_empty() && *s != "mcap") {
        return Err(format!("{METADATA}: storage_identifier is {s:?}; Cairn reads MCAP bags (storage mcap)"));
    }
    if let Some(m) = meta.compression_mode.as_deref().filter(|m| m.eq_ignore_ascii_case("file")) {
        return Err(format!(
            "{METADATA}: compression_mode is {m:?} (each file compressed whole); decompress the bag first (ros2 bag convert) or record with storage compression"
        ));
    }
    if meta.files.is_empty() || meta.files.len() > MAX_FILES {
        return Err(format!("{METADATA}: relative_file_paths lists {} files (1 to {MAX_FILES})", meta.files.len()));
    }
    let mut seen = HashSet::new();
    let mut out = Vec::with_capacity(meta.files.len());
    for name in meta.files {
        let plain = !name.is_empty()
            && !name.contains('\0')
            && Path::new(&name).components().all(|c| matches!(c, Component::Normal(_)));
        if !plain {
            return Err(format!(
                "{METADATA}: relative_file_paths lists {name:?}, which is not a file name inside the bag folder"
            ));
        }
        if !seen.insert(name.clone()) {
            return Err(format!("{METADATA}: relative_file_paths lists {name:?} twice"));
        }
        let file = path.join(&name);
        match std::fs::symlink_metadata(&file) {
            Ok(m) if m.is_file() => {}
            Ok(_) => return Err(format!("{METADATA} lists {name:?}, which is not a regular file")),
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
                return Err(format!("{METADATA} lists {name:?}, which is missing from the bag folder"));
            }
            Err(e) => return Err(format!("{METADATA} lists {name:?}, which cannot be read: {e}")),
        }
        out.push((name, file));
    }
    for entry in std::fs::read_dir(path).map_err(|e| e.to_string())?.flatten() {
        let name = entry.file_name().to_string_lossy().into_owned();
        if name.ends_with(".mcap") && !seen.contains(&name) {
            return Err(format!("{name} is in the bag folder but {METADATA}'s relative_file_paths does not list it"));
        }
    }
    Ok(out)
}

/// The content identity of a split bag: SHA-256 over every listed file's name, size and
/// content, in the order `relative_file_paths` lists them, length-prefixed (no two bags share a
/// preimage); and the total size. `metadata.yaml` itself is not part of it (what is read is
/// the files'), nor is anything else in the folder.
pub fn hash_bag(dir: &Path) -> std::io::Result<(String, u64)> {
    use sha2::{Digest, Sha256};
    let files = bag_files(dir).map_err(std::io::Error::other)?;
    let mut h = Sha256::new();
    h.update(b"cairn.rosbag2.v1\n");
    let mut total = 0u64;
    for (name, path) in files {
        let size = std::fs::metadata(&path)?.len();
        h.update(format!("{} {name} {size}\n", name.len()).as_bytes());
        let mut f = std::fs::File::open(&path)?;
        let n = std::io::copy(&mut f, &mut h)?;
        if n != size {
            return Err(std::io::Error::other(format!("{name} changed while it was read")));
        }
        total += n;
    }
    Ok((hex::encode(h.finalize()), total))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_file_list_in_each_yaml_style() {
        let cpp = "rosbag2_bagfile_information:\n  version: 9\n  storage_identifier: mcap\n  topics_with_message_count:\n    - topic_metadata:\n        name: /a\n      message_count: 1\n  compression_mode: \"\"\n  relative_file_paths:\n    - bag_0.mcap\n    - \"bag_1.mcap\"\n  files:\n    - path: bag_0.mcap\n";
        let m = parse_metadata(cpp).expect("yaml-cpp");
        assert_eq!(m.files, ["bag_0.mcap", "bag_1.mcap"]);
        assert_eq!((m.storage_identifier.as_deref(), m.compression_mode.as_deref()), (Some("mcap"), Some("")));
        let py = "rosbag2_bagfile_information:\n  compression_mode: ''\n  files:\n  - path: a.mcap\n  relative_file_paths:\n  - a.mcap\n  - 'it''s.mcap'\n  storage_identifier: mcap\n";
        assert_eq!(parse_metadata(py).expect("pyyaml").files, ["a.mcap", "it's.mcap"]);
        let flow = "rosbag2_bagfile_information:\n  relative_file_paths: [a.mcap, b.mcap]\n";
        assert_eq!(parse_metadata(flow).expect("flow").files, ["a.mcap", "b.mcap"]);
        assert!(parse_metadata("other: 1\n").expect_err("no root").contains("rosbag2_bagfile_information"));
        assert!(parse_metadata("rosbag2_bagfile_information:\n  version: 9\n").is_err());
        assert!(is_split(Some(flow), 1));
        assert!(!is_split(Some("rosbag2_bagfile_information:\n  relative_file_paths:\n  - a.mcap\n"), 1));
        assert!(is_split(None, 2));
    }

    #[test]
    fn listed_files_are_checked() {
        let dir = tempfile::tempdir().expect("tmp");
        let write = |list: &str| {
            std::fs::write(
                dir.path().join(METADATA),
                format!("rosbag2_bagfile_information:\n  relative_file_paths: [{list}]\n"),
            )
            .expect("write");
        };
        std::fs::write(dir.path().join("a.mcap"), b"x").expect("write");
        std::fs::write(dir.path().join("b.mcap"), b"y").expect("write");
        write("a.mcap, b.mcap");
        let names: Vec<String> = bag_files(dir.path()).expect("files").into_iter().map(|(n, _)| n).collect();
        assert_eq!(names, ["a.mcap", "b.mcap"]);
        let ab = hash_bag(dir.path()).expect("hash");
        write("b.mcap, a.mcap");
        assert_ne!(hash_bag(dir.path()).expect("hash").0, ab.0, "the order is part of the identity");
        write("a.mcap, c.mcap");
        assert!(bag_files(dir.path()).expect_err("missing").contains("\"c.mcap\", which is missing"));
        write("a.mcap, ../b.mcap");
        assert!(bag_files(dir.path()).expect_err("escape").contains("not a file name inside"));
        write("a.mcap, a.mcap");
        assert!(bag_files(dir.path()).expect_err("twice").contains("twice"));
        write("a.mcap");
        assert!(bag_files(dir.path()).expect_err("unlisted").starts_with("b.mcap is in the bag folder"));
    }
}
