//! Importing a folder that is one input from an import root — a LeRobot dataset, or a ROS 2
//! bag split into several `.mcap` files ([`super::ros_files`]): recognised through descriptors
//! (a `meta/info.json`, or a `metadata.yaml` regular file below it), and copied file by file into a spooled folder
//! with the same rules as a single file ([`super::import`]): every folder and file opened
//! relative to its parent's descriptor, no symbolic link followed, each file checked as
//! opened (regular, one link unless `import_allow_hard_links`). The parser reads the copy.

use super::import::open_beneath;
use rustix::fs::{FileType, OFlags};
use std::ffi::OsStr;
use std::os::fd::{AsFd, BorrowedFd, OwnedFd};
use std::os::unix::ffi::OsStrExt;
use std::os::unix::fs::MetadataExt;
use std::path::{Path, PathBuf};

/// Whether the folder `dir` (a descriptor) is a LeRobot dataset.
pub fn is_dataset(dir: BorrowedFd<'_>) -> bool {
    open_beneath(dir, Path::new("meta/info.json"), OFlags::RDONLY | OFlags::NONBLOCK)
        .ok()
        .and_then(|f| rustix::fs::fstat(&f).ok())
        .is_some_and(|st| FileType::from_raw_mode(st.st_mode) == FileType::RegularFile)
}

/// Whether the folder `dir` (a descriptor) is a rosbag2 folder whose recording is split into
/// several `.mcap` files ([`super::ros_files::is_split`]): one input, like a dataset.
pub fn is_split_bag(dir: BorrowedFd<'_>) -> bool {
    let Ok(f) = open_beneath(dir, Path::new(super::ros_files::METADATA), OFlags::RDONLY | OFlags::NONBLOCK) else {
        return false;
    };
    let file = std::fs::File::from(f);
    if !file.metadata().is_ok_and(|m| m.is_file()) {
        return false;
    }
    let mut text = String::new();
    let read = std::io::Read::read_to_string(&mut std::io::Read::take(&file, 16 << 20), &mut text).is_ok();
    let Ok(entries) = rustix::fs::Dir::read_from(dir) else { return false };
    let mcaps = entries.flatten().filter(|e| e.file_name().to_bytes().ends_with(b".mcap")).count();
    super::ros_files::is_split(read.then_some(text.as_str()), mcaps)
}

/// Whether the folder `dir` is one input: a LeRobot dataset or a split bag.
pub fn is_folder_input(dir: BorrowedFd<'_>) -> bool {
    is_dataset(dir) || is_split_bag(dir)
}

/// Copies the dataset folder `rel` below `root` into `dest` (which exists), skipping names
/// that start with `.` as the dataset's hash does. The error says what is wrong and where.
pub fn copy_dataset(root: BorrowedFd<'_>, rel: &Path, allow_hard_links: bool, dest: &Path) -> Result<u64, String> {
    let dir = OFlags::RDONLY | OFlags::DIRECTORY;
    let start = open_beneath(root, rel, dir).map_err(|e| format!("cannot be opened: {e}"))?;
    let mut stack: Vec<(OwnedFd, PathBuf)> = vec![(start, PathBuf::new())];
    let mut total = 0u64;
    while let Some((fd, sub)) = stack.pop() {
        std::fs::create_dir_all(dest.join(&sub)).map_err(|e| format!("cannot be copied for ingest: {e}"))?;
        let entries =
            rustix::fs::Dir::read_from(&fd).map_err(|e| format!("{}: cannot be listed: {e}", sub.display()))?;
        for entry in entries {
            let entry = entry.map_err(|e| format!("{}: cannot be listed: {e}", sub.display()))?;
            let name = OsStr::from_bytes(entry.file_name().to_bytes());
            if name.as_bytes().starts_with(b".") {
                continue;
            }
            let at = sub.join(name);
            let opened =
                open_beneath(fd.as_fd(), Path::new(name), OFlags::RDONLY | OFlags::NONBLOCK).map_err(|e| match e {
                    rustix::io::Errno::LOOP => {
                        format!("{} is a symbolic link; import does not follow links", at.display())
                    }
                    e => format!("{} cannot be opened: {e}", at.display()),
                })?;
            let file = std::fs::File::from(opened);
            let meta = file.metadata().map_err(|e| format!("{}: {e}", at.display()))?;
            if meta.is_dir() {
                stack.push((file.into(), at));
                continue;
            }
            if !meta.is_file() {
                return Err(format!("{} is not a regular file", at.display()));
            }
            if meta.nlink() > 1 && !allow_hard_links {
                return Err(format!(
                    "{} has {} hard links (it may be a file from outside the import folder); refused unless import_allow_hard_links is set",
                    at.display(),
                    meta.nlink()
                ));
            }
            let mut to =
                std::fs::File::create(dest.join(&at)).map_err(|e| format!("cannot be copied for ingest: {e}"))?;
            total += std::io::copy(&mut &file, &mut to).map_err(|e| format!("cannot be copied for ingest: {e}"))?;
        }
    }
    Ok(total)
}
