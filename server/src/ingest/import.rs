//! Import from folders on the server: which files may be read, and reading exactly those.
//!
//! Only files inside the configured `import_roots` are read. A check on a path name cannot
//! hold: a symbolic link swapped in between the check and the open, or a hard link inside a
//! root to a file elsewhere, passes any name check. So the root folder is opened once and
//! every folder and file below it is opened relative to that descriptor with `openat2`
//! (`RESOLVE_BENEATH | RESOLVE_NO_SYMLINKS | RESOLVE_NO_MAGICLINKS`; on kernels without
//! `openat2`, a component-by-component `openat(O_NOFOLLOW)` walk), and what was opened is
//! checked, not the path: a regular file with a single link (unless `import_allow_hard_links`).
//! The caller copies from that descriptor, so the parser reads the very file that was checked.

use super::pipeline::{Ingestor, Outcome, Request};
use super::spool::SpoolFile;
use crate::db::StoreError;
use crate::domain::FieldError;
use rustix::fs::{FileType, Mode, OFlags, ResolveFlags};
use rustix::io::Errno;
use std::ffi::OsStr;
use std::os::fd::{AsFd, BorrowedFd, OwnedFd};
use std::os::unix::ffi::OsStrExt;
use std::os::unix::fs::MetadataExt;
use std::path::{Component, Path, PathBuf};

/// Why a server path may not be imported.
#[derive(Debug, thiserror::Error)]
pub enum ImportPathError {
    /// No `import_roots` are configured: import from server folders is off.
    #[error("import from server folders is disabled (no import_roots configured)")]
    Disabled,
    /// The path is malformed or lies outside every allowed root (the error names `path`).
    #[error("{0}")]
    Refused(FieldError),
}

/// Why an import stopped as a whole (a bad file only fails itself).
#[derive(Debug, thiserror::Error)]
pub enum ImportError {
    /// The folder could not be listed (the message says why).
    #[error("{0}")]
    List(String),
    /// The store failed.
    #[error(transparent)]
    Store(#[from] StoreError),
}

/// Ingests every episode file of `target`, one after another. Each file is opened below the
/// root ([`ImportTarget::open`]) and copied from that descriptor into the spool, and the copy
/// is what is hashed and parsed: a file changed or swapped after the check is never read.
/// `template` gives the project, batch, user and read options.
pub async fn ingest_all(
    ingestor: &Ingestor,
    target: ImportTarget,
    allow_hard_links: bool,
    template: Request,
) -> Result<Vec<Outcome>, ImportError> {
    let target = std::sync::Arc::new(target);
    let t = target.clone();
    let files = tokio::task::spawn_blocking(move || t.files())
        .await
        .map_err(|e| ImportError::Store(StoreError::Other(e.into())))?
        .map_err(|e| ImportError::List(format!("cannot list the folder: {e}")))?;
    let mut results = Vec::with_capacity(files.len());
    for rel in files {
        let source = target.source_name(&rel);
        let (t, spool_dir) = (target.clone(), ingestor.spool_dir.clone());
        let copied = tokio::task::spawn_blocking(move || {
            if t.is_dataset(&rel) {
                return t.copy_dataset(&rel, allow_hard_links, &spool_dir).map(Spooled::Dir);
            }
            let file = t.open(&rel, allow_hard_links)?;
            SpoolFile::copy_from(&spool_dir, file)
                .map(Spooled::File)
                .map_err(|e| format!("cannot be copied for ingest: {e}"))
        })
        .await
        .map_err(|e| ImportError::Store(StoreError::Other(e.into())))?;
        let spool = match copied {
            Ok(s) => s,
            Err(why) => {
                results.push(Outcome::Failed { error: format!("{source}: {why}"), source });
                continue;
            }
        };
        let path = match &spool {
            Spooled::File(f) => f.path().to_path_buf(),
            Spooled::Dir(d) => d.path().to_path_buf(),
        };
        let req = Request { path, source_name: source, ..template.clone() };
        results.extend(ingestor.ingest_file(req, |_| {}).await?);
        drop(spool);
    }
    Ok(results)
}

/// A spooled copy: an episode file, or a dataset folder.
enum Spooled {
    File(SpoolFile),
    Dir(super::spool::SpoolDir),
}

/// A file or folder inside an import root, with the root held open.
#[derive(Debug)]
pub struct ImportTarget {
    /// The root folder; every open below it is relative to this descriptor.
    root: OwnedFd,
    /// The root as configured (for messages).
    root_path: PathBuf,
    /// The requested path below the root (empty: the root itself).
    rel: PathBuf,
    /// Whether the requested path is a file (else a folder).
    is_file: bool,
}

/// Finds the root that `path` lies in and opens `path` below it without following links.
/// `..` is refused outright; a path outside every root, or one that does not exist, is
/// refused with the same message, so the answer does not tell which paths exist outside them.
pub fn resolve_import(roots: &[PathBuf], path: &str) -> Result<ImportTarget, ImportPathError> {
    if roots.is_empty() {
        return Err(ImportPathError::Disabled);
    }
    let refuse = |why: String| ImportPathError::Refused(FieldError::new("path", why));
    if path.contains('\0') {
        return Err(refuse("contains a NUL byte".into()));
    }
    let outside = || refuse(format!("{path:?} is not inside an allowed import folder"));
    let p = Path::new(path);
    if !p.is_absolute() {
        return Err(refuse(format!("{path:?} must be an absolute path")));
    }
    if p.components().any(|c| c == Component::ParentDir) {
        return Err(outside());
    }
    for root in roots {
        // The configured root and its resolved form (an operator's root may itself be a link).
        let resolved = std::fs::canonicalize(root).ok();
        let Some(rel) = [Some(root.clone()), resolved.clone()]
            .into_iter()
            .flatten()
            .find_map(|r| p.strip_prefix(&r).ok().map(Path::to_path_buf))
        else {
            continue;
        };
        let dir = resolved.as_deref().unwrap_or(root);
        let Ok(root_fd) = rustix::fs::open(dir, OFlags::RDONLY | OFlags::DIRECTORY | OFlags::CLOEXEC, Mode::empty())
        else {
            return Err(outside());
        };
        let fd = open_beneath(root_fd.as_fd(), &rel, OFlags::RDONLY | OFlags::NONBLOCK).map_err(|e| match e {
            Errno::LOOP => {
                refuse(format!("{path:?} is a symbolic link or passes through one; import does not follow links"))
            }
            Errno::NOENT | Errno::NOTDIR => refuse(format!("{path:?} does not exist")),
            _ => outside(),
        })?;
        let meta = std::fs::File::from(fd).metadata().map_err(|_| outside())?;
        if !(meta.is_file() || meta.is_dir()) {
            return Err(refuse(format!("{path:?} is neither a regular file nor a folder")));
        }
        return Ok(ImportTarget { root: root_fd, root_path: dir.to_path_buf(), rel, is_file: meta.is_file() });
    }
    Err(outside())
}

/// Opens `rel` below `dir` without following any symbolic link and without leaving `dir`.
/// `flags` get `O_NOFOLLOW | O_CLOEXEC` added.
pub(super) fn open_beneath(dir: BorrowedFd<'_>, rel: &Path, flags: OFlags) -> Result<OwnedFd, Errno> {
    let target = if rel.as_os_str().is_empty() { Path::new(".") } else { rel };
    let flags = flags | OFlags::NOFOLLOW | OFlags::CLOEXEC;
    let resolve = ResolveFlags::BENEATH | ResolveFlags::NO_SYMLINKS | ResolveFlags::NO_MAGICLINKS;
    for _ in 0..16 {
        match rustix::fs::openat2(dir, target, flags, Mode::empty(), resolve) {
            // A rename elsewhere raced the lookup; the kernel asks for a retry.
            Err(Errno::AGAIN) => {}
            // Kernels before 5.6 lack openat2; older container seccomp profiles refuse
            // unknown system calls with EPERM instead of ENOSYS. The walk is as strict.
            Err(Errno::NOSYS | Errno::PERM) => return walk_open(dir, target, flags),
            other => return other,
        }
    }
    Err(Errno::AGAIN)
}

/// The `openat2` fallback: one `openat(O_NOFOLLOW)` per component, each relative to the
/// folder opened before it, so no component can be a link and none can be `..`.
fn walk_open(dir: BorrowedFd<'_>, rel: &Path, flags: OFlags) -> Result<OwnedFd, Errno> {
    let names: Vec<&OsStr> = rel
        .components()
        .filter(|c| *c != Component::CurDir)
        .map(|c| match c {
            Component::Normal(n) => Ok(n),
            _ => Err(Errno::XDEV),
        })
        .collect::<Result<_, _>>()?;
    let Some((last, folders)) = names.split_last() else {
        return rustix::fs::openat(dir, ".", flags, Mode::empty());
    };
    let mut cur: Option<OwnedFd> = None;
    for name in folders {
        let base = cur.as_ref().map_or(dir, AsFd::as_fd);
        let folder = OFlags::RDONLY | OFlags::DIRECTORY | OFlags::NOFOLLOW | OFlags::CLOEXEC;
        cur = Some(rustix::fs::openat(base, *name, folder, Mode::empty()).map_err(|e| {
            // O_DIRECTORY | O_NOFOLLOW on a link says "not a folder"; say what it is.
            let link = rustix::fs::statat(base, *name, rustix::fs::AtFlags::SYMLINK_NOFOLLOW)
                .is_ok_and(|st| FileType::from_raw_mode(st.st_mode) == FileType::Symlink);
            if link { Errno::LOOP } else { e }
        })?);
    }
    rustix::fs::openat(cur.as_ref().map_or(dir, AsFd::as_fd), *last, flags, Mode::empty())
}

fn is_episode_name(name: &OsStr) -> bool {
    super::identity::is_episode_file(Path::new(name))
}

impl ImportTarget {
    /// The episode files of the target, relative to the root: the file itself, or every
    /// `*.hdf5`/`*.h5`/`*.mcap` below the folder, sorted. Folders are walked through descriptors;
    /// symbolic links are skipped, never followed.
    pub fn files(&self) -> std::io::Result<Vec<PathBuf>> {
        if self.is_file {
            return Ok(vec![self.rel.clone()]);
        }
        let start = open_beneath(self.root.as_fd(), &self.rel, OFlags::RDONLY | OFlags::DIRECTORY)?;
        if super::import_dataset::is_folder_input(start.as_fd()) {
            return Ok(vec![self.rel.clone()]);
        }
        let mut out = Vec::new();
        let mut stack = vec![(start, self.rel.clone())];
        while let Some((fd, rel)) = stack.pop() {
            for entry in rustix::fs::Dir::read_from(&fd)? {
                let entry = entry?;
                let name = OsStr::from_bytes(entry.file_name().to_bytes());
                if name == "." || name == ".." {
                    continue;
                }
                let kind = match entry.file_type() {
                    FileType::Unknown => match open_beneath(fd.as_fd(), Path::new(name), OFlags::PATH) {
                        Ok(f) => FileType::from_raw_mode(rustix::fs::fstat(&f)?.st_mode),
                        Err(_) => continue,
                    },
                    k => k,
                };
                match kind {
                    FileType::Directory => {
                        // A folder swapped for a link since it was listed fails here (ELOOP).
                        if let Ok(sub) = open_beneath(fd.as_fd(), Path::new(name), OFlags::RDONLY | OFlags::DIRECTORY) {
                            // A LeRobot dataset or a split bag is one input, not searched further.
                            if super::import_dataset::is_folder_input(sub.as_fd()) {
                                out.push(rel.join(name));
                            } else {
                                stack.push((sub, rel.join(name)));
                            }
                        }
                    }
                    FileType::RegularFile if is_episode_name(name) => out.push(rel.join(name)),
                    _ => {}
                }
            }
        }
        out.sort();
        Ok(out)
    }

    /// Opens one file of [`ImportTarget::files`] below the root without following links and
    /// checks the opened file itself: a regular file, with one link unless `allow_hard_links`.
    /// The error says what is wrong (the caller prefixes the file's name).
    pub fn open(&self, rel: &Path, allow_hard_links: bool) -> Result<std::fs::File, String> {
        let fd = open_beneath(self.root.as_fd(), rel, OFlags::RDONLY | OFlags::NONBLOCK).map_err(|e| match e {
            Errno::LOOP => "is a symbolic link or lies below one; import does not follow links".to_owned(),
            Errno::XDEV => "lies outside the import folder".to_owned(),
            e => format!("cannot be opened: {e}"),
        })?;
        let file = std::fs::File::from(fd);
        let meta = file.metadata().map_err(|e| format!("cannot be examined: {e}"))?;
        if !meta.is_file() {
            return Err("is not a regular file".into());
        }
        if meta.nlink() > 1 && !allow_hard_links {
            return Err(format!(
                "has {} hard links (it may be a file from outside the import folder); refused unless import_allow_hard_links is set",
                meta.nlink()
            ));
        }
        Ok(file)
    }

    /// Whether `rel` (from [`ImportTarget::files`]) is a folder input (a LeRobot dataset, a
    /// split bag), copied whole.
    pub fn is_dataset(&self, rel: &Path) -> bool {
        open_beneath(self.root.as_fd(), rel, OFlags::RDONLY | OFlags::DIRECTORY)
            .is_ok_and(|fd| super::import_dataset::is_folder_input(fd.as_fd()))
    }

    /// Copies the dataset folder `rel` into a fresh spooled folder under `spool_dir`.
    fn copy_dataset(
        &self,
        rel: &Path,
        allow_hard_links: bool,
        spool_dir: &Path,
    ) -> Result<super::spool::SpoolDir, String> {
        let spool =
            super::spool::SpoolDir::create(spool_dir).map_err(|e| format!("cannot be copied for ingest: {e}"))?;
        super::import_dataset::copy_dataset(self.root.as_fd(), rel, allow_hard_links, spool.path())?;
        Ok(spool)
    }

    /// The name an imported file is recorded under: its path below the requested folder, or
    /// the full path when a single file (or dataset folder) was requested.
    pub fn source_name(&self, rel: &Path) -> String {
        if self.is_file || rel == self.rel {
            return self.root_path.join(rel).display().to_string();
        }
        rel.strip_prefix(&self.rel).unwrap_or(rel).display().to_string()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn target(roots: &[PathBuf], p: &Path) -> Result<ImportTarget, ImportPathError> {
        resolve_import(roots, p.to_str().expect("utf-8"))
    }

    #[test]
    fn paths_outside_the_roots_and_links_are_refused() {
        let root = tempfile::tempdir().expect("tmp");
        let other = tempfile::tempdir().expect("tmp");
        std::fs::write(root.path().join("a.hdf5"), b"x").expect("write");
        std::fs::write(other.path().join("b.hdf5"), b"x").expect("write");
        let roots = vec![root.path().to_path_buf()];
        let inside = root.path().join("a.hdf5");
        let t = target(&roots, &inside).expect("inside");
        assert_eq!(t.files().expect("files"), [PathBuf::from("a.hdf5")]);
        assert_eq!(t.source_name(Path::new("a.hdf5")), inside.display().to_string());
        let escape = root.path().join("..").join(other.path().file_name().expect("name")).join("b.hdf5");
        assert!(matches!(target(&roots, &escape), Err(ImportPathError::Refused(_))));
        std::os::unix::fs::symlink(other.path(), root.path().join("link")).expect("symlink");
        assert!(matches!(target(&roots, &root.path().join("link/b.hdf5")), Err(ImportPathError::Refused(_))));
        assert!(matches!(resolve_import(&[], "/"), Err(ImportPathError::Disabled)));
        assert!(matches!(target(&roots, Path::new("/etc/passwd")), Err(ImportPathError::Refused(_))));
        // The root itself: the walk skips the link.
        let all = target(&roots, root.path()).expect("root");
        assert_eq!(all.files().expect("files"), [PathBuf::from("a.hdf5")]);
        assert_eq!(all.source_name(Path::new("a.hdf5")), "a.hdf5");
    }

    #[test]
    fn the_opened_file_is_checked_for_hard_links() {
        let root = tempfile::tempdir().expect("tmp");
        let other = tempfile::tempdir().expect("tmp");
        std::fs::write(other.path().join("secret.hdf5"), b"secret").expect("write");
        std::fs::hard_link(other.path().join("secret.hdf5"), root.path().join("copy.hdf5")).expect("link");
        let t = target(&[root.path().to_path_buf()], root.path()).expect("root");
        let err = t.open(Path::new("copy.hdf5"), false).expect_err("hard link refused");
        assert!(err.contains("2 hard links"), "{err}");
        assert!(t.open(Path::new("copy.hdf5"), true).is_ok(), "allowed when configured");
    }

    #[test]
    fn the_fallback_walk_follows_no_link_and_no_dotdot() {
        let root = tempfile::tempdir().expect("tmp");
        let other = tempfile::tempdir().expect("tmp");
        std::fs::create_dir_all(root.path().join("d/e")).expect("mkdir");
        std::fs::write(root.path().join("d/e/f.hdf5"), b"x").expect("write");
        std::fs::write(other.path().join("g.hdf5"), b"x").expect("write");
        std::os::unix::fs::symlink(other.path(), root.path().join("d/out")).expect("symlink");
        std::os::unix::fs::symlink(other.path().join("g.hdf5"), root.path().join("d/g.hdf5")).expect("symlink");
        let dir = std::fs::File::open(root.path()).expect("open");
        let flags = OFlags::RDONLY | OFlags::NOFOLLOW | OFlags::CLOEXEC;
        assert!(walk_open(dir.as_fd(), Path::new("d/e/f.hdf5"), flags).is_ok());
        assert!(walk_open(dir.as_fd(), Path::new("."), flags).is_ok());
        assert_eq!(walk_open(dir.as_fd(), Path::new("d/out/g.hdf5"), flags).err(), Some(Errno::LOOP));
        assert_eq!(walk_open(dir.as_fd(), Path::new("d/g.hdf5"), flags).err(), Some(Errno::LOOP));
        assert_eq!(walk_open(dir.as_fd(), Path::new("d/../d/e/f.hdf5"), flags).err(), Some(Errno::XDEV));
    }
}
