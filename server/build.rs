//! Embeds `static/` into the binary (a generated table of `include_bytes!`) and makes cargo
//! rebuild when a migration or an asset changes.

use std::fmt::Write;
use std::path::{Path, PathBuf};

fn walk(dir: &Path, base: &Path, out: &mut Vec<(String, PathBuf)>) {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    for entry in entries.flatten() {
        let path = entry.path();
        if path.is_dir() {
            walk(&path, base, out);
        } else if let Ok(rel) = path.strip_prefix(base) {
            out.push((rel.to_string_lossy().replace('\\', "/"), path.clone()));
        }
    }
}

fn main() {
    let root = PathBuf::from(std::env::var("CARGO_MANIFEST_DIR").expect("manifest dir")).join("..");
    for dir in ["migrations/sqlite", "migrations/postgres", "static", "web"] {
        println!("cargo:rerun-if-changed={}", root.join(dir).display());
    }
    let static_dir = root.join("static").canonicalize().expect("static/ exists");
    let mut files = Vec::new();
    walk(&static_dir, &static_dir, &mut files);
    files.sort();
    let mut code = String::from(
        "/// Embedded static files: (path under static/, contents).\npub static FILES: &[(&str, &[u8])] = &[\n",
    );
    for (rel, path) in files {
        writeln!(code, "    ({rel:?}, include_bytes!({:?})),", path.display().to_string()).expect("write");
    }
    code.push_str("];\n");
    let out = PathBuf::from(std::env::var("OUT_DIR").expect("out dir")).join("static_files.rs");
    std::fs::write(out, code).expect("write static_files.rs");
}
