//! Import from folders on the server: which paths may be read. Only paths inside the
//! configured `import_roots` are; `..` and symbolic links cannot escape them, because the
//! check is made on the fully resolved path.

use crate::domain::FieldError;
use std::path::{Path, PathBuf};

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

/// Resolves `path` and checks that it lies inside one of `roots`, after resolving `..` and
/// symbolic links. A path that does not exist is refused like one outside the roots, so the
/// answer does not tell which paths exist outside them.
pub fn resolve_import(roots: &[PathBuf], path: &str) -> Result<PathBuf, ImportPathError> {
    if roots.is_empty() {
        return Err(ImportPathError::Disabled);
    }
    if path.contains('\0') {
        return Err(ImportPathError::Refused(FieldError::new("path", "contains a NUL byte")));
    }
    let outside = || {
        ImportPathError::Refused(FieldError::new("path", format!("{path:?} is not inside an allowed import folder")))
    };
    let resolved = std::fs::canonicalize(path).map_err(|_| outside())?;
    let inside = roots.iter().filter_map(|r| std::fs::canonicalize(r).ok()).any(|r| resolved.starts_with(&r));
    if inside { Ok(resolved) } else { Err(outside()) }
}

/// The name an imported file is recorded under: its path below the import root (the file's
/// own path when the root is the file itself).
pub fn source_name(root: &Path, file: &Path) -> String {
    file.strip_prefix(root).ok().filter(|p| !p.as_os_str().is_empty()).unwrap_or(file).display().to_string()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paths_outside_the_roots_are_refused() {
        let root = tempfile::tempdir().expect("tmp");
        let other = tempfile::tempdir().expect("tmp");
        std::fs::write(root.path().join("a.hdf5"), b"x").expect("write");
        std::fs::write(other.path().join("b.hdf5"), b"x").expect("write");
        let roots = vec![root.path().to_path_buf()];
        let inside = root.path().join("a.hdf5");
        assert!(resolve_import(&roots, inside.to_str().expect("utf-8")).is_ok());
        let escape = root.path().join("..").join(other.path().file_name().expect("name")).join("b.hdf5");
        assert!(matches!(resolve_import(&roots, escape.to_str().expect("utf-8")), Err(ImportPathError::Refused(_))));
        std::os::unix::fs::symlink(other.path(), root.path().join("link")).expect("symlink");
        let linked = root.path().join("link").join("b.hdf5");
        assert!(matches!(resolve_import(&roots, linked.to_str().expect("utf-8")), Err(ImportPathError::Refused(_))));
        assert!(matches!(resolve_import(&[], "/"), Err(ImportPathError::Disabled)));
        assert_eq!(source_name(root.path(), &inside), "a.hdf5");
        assert_eq!(source_name(&inside, &inside), inside.display().to_string());
    }
}
