//! The layer rule of `docs/architecture.md`, checked mechanically over the source tree:
//!
//! - nothing below `http/` imports `crate::http` (only the entry points above it may: `cli/`,
//!   `serve.rs`, `bench/`, which build the router);
//! - pages call `workflow/`, never `http::api`;
//! - nothing outside `db/` writes SQL.

use std::path::{Path, PathBuf};

fn sources(dir: &Path, out: &mut Vec<PathBuf>) {
    for e in std::fs::read_dir(dir).expect("read source dir").flatten() {
        let p = e.path();
        if p.is_dir() {
            sources(&p, out);
        } else if p.extension().is_some_and(|x| x == "rs") {
            out.push(p);
        }
    }
}

/// `(file relative to server/src, line number, line)` for every code line (comments skipped).
fn code_lines() -> Vec<(String, usize, String)> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let mut files = Vec::new();
    sources(&root, &mut files);
    assert!(files.len() > 50, "found only {} source files under {}", files.len(), root.display());
    let mut out = Vec::new();
    for f in files {
        let rel = f.strip_prefix(&root).expect("under src").to_string_lossy().replace('\\', "/");
        let text = std::fs::read_to_string(&f).expect("read source");
        for (i, line) in text.lines().enumerate() {
            let t = line.trim_start();
            if !t.starts_with("//") {
                out.push((rel.clone(), i + 1, line.to_owned()));
            }
        }
    }
    out
}

fn above_http(file: &str) -> bool {
    ["http/", "cli/", "bench/"].iter().any(|p| file.starts_with(p)) || ["serve.rs", "main.rs", "lib.rs"].contains(&file)
}

#[test]
fn nothing_below_http_imports_http() {
    let bad: Vec<String> = code_lines()
        .into_iter()
        .filter(|(f, _, l)| !above_http(f) && (l.contains("crate::http") || l.contains("cairn::http")))
        .map(|(f, n, l)| format!("{f}:{n}: {}", l.trim()))
        .collect();
    assert!(bad.is_empty(), "modules below http/ import it:\n{}", bad.join("\n"));
}

#[test]
fn pages_do_not_import_the_api() {
    let bad: Vec<String> = code_lines()
        .into_iter()
        .filter(|(f, _, l)| {
            f.starts_with("http/pages/") && (l.contains("http::api") || l.contains("super::super::api"))
        })
        .map(|(f, n, l)| format!("{f}:{n}: {}", l.trim()))
        .collect();
    assert!(bad.is_empty(), "pages import http::api (call workflow/ instead):\n{}", bad.join("\n"));
}

#[test]
fn sql_lives_in_db() {
    let verbs = ["\"select ", "\"insert ", "\"update ", "\"delete ", "\"with "];
    let bad: Vec<String> = code_lines()
        .into_iter()
        .filter(|(f, _, l)| !f.starts_with("db/") && verbs.iter().any(|v| l.to_lowercase().contains(v)))
        .map(|(f, n, l)| format!("{f}:{n}: {}", l.trim()))
        .collect();
    assert!(bad.is_empty(), "SQL outside db/:\n{}", bad.join("\n"));
}

#[test]
fn the_check_sees_a_violation() {
    // The filters above must be able to fail: a page line importing the API is caught.
    let line = "use crate::http::api::agreement;";
    assert!(line.contains("http::api") && !above_http("workflow/submit.rs") && above_http("http/pages/x.rs"));
}
