//! One export folder as a streamed ustar archive (POSIX.1-1988, readable by every `tar`):
//! files in path order, each read in 256 KiB blocks and handed to the response as it is read,
//! so a download's memory is a few blocks whatever the dataset's size. Headers carry no
//! wall-clock time (mtime 0), so the same folder gives the same archive bytes.

use std::io::{self, Read};
use std::path::{Path, PathBuf};

const BLOCK: usize = 512;

/// Every regular file under `dir`, relative, `/`-separated, sorted.
pub fn list(dir: &Path) -> io::Result<Vec<(String, PathBuf, u64)>> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d)? {
            let e = e?;
            let t = e.file_type()?;
            if t.is_dir() {
                stack.push(e.path());
            } else if t.is_file() {
                let rel = e.path().strip_prefix(dir).map_err(io::Error::other)?.to_path_buf();
                let name = rel.components().map(|c| c.as_os_str().to_string_lossy()).collect::<Vec<_>>().join("/");
                out.push((name, e.path(), e.metadata()?.len()));
            }
        }
    }
    out.sort();
    Ok(out)
}

/// The archive's total size for these files (for `Content-Length`).
pub fn size(files: &[(String, PathBuf, u64)]) -> u64 {
    files.iter().map(|(_, _, n)| BLOCK as u64 + n.div_ceil(BLOCK as u64) * BLOCK as u64).sum::<u64>() + 2 * BLOCK as u64
}

fn octal(field: &mut [u8], v: u64) {
    let n = field.len() - 1;
    let s = format!("{v:0n$o}");
    field[..n].copy_from_slice(s.as_bytes());
    field[n] = 0;
}

/// A ustar header; names over 100 bytes are split into prefix/name at a `/`.
fn header(name: &str, size: u64, prefix_root: &str) -> io::Result<[u8; BLOCK]> {
    let full = format!("{prefix_root}/{name}");
    let (prefix, base) = if full.len() <= 100 {
        ("", full.as_str())
    } else {
        let cut = full[..full.len().min(156)].rfind('/').filter(|&i| full.len() - i - 1 <= 100);
        match cut {
            Some(i) => (&full[..i], &full[i + 1..]),
            None => return Err(io::Error::other(format!("{full}: path too long for a tar header"))),
        }
    };
    let mut h = [0u8; BLOCK];
    h[..base.len()].copy_from_slice(base.as_bytes());
    octal(&mut h[100..108], 0o644);
    octal(&mut h[108..116], 0);
    octal(&mut h[116..124], 0);
    octal(&mut h[124..136], size);
    octal(&mut h[136..148], 0);
    h[148..156].fill(b' ');
    h[156] = b'0';
    h[257..263].copy_from_slice(b"ustar\0");
    h[263..265].copy_from_slice(b"00");
    h[345..345 + prefix.len()].copy_from_slice(prefix.as_bytes());
    let sum: u32 = h.iter().map(|&b| u32::from(b)).sum();
    let s = format!("{sum:06o}\0 ");
    h[148..156].copy_from_slice(s.as_bytes());
    Ok(h)
}

/// Writes the archive of `files` (under the top folder `root`) into `send`, one chunk at a
/// time; stops early when `send` returns false (the client went away).
pub fn stream(files: &[(String, PathBuf, u64)], root: &str, mut send: impl FnMut(Vec<u8>) -> bool) -> io::Result<()> {
    for (name, path, size) in files {
        if !send(header(name, *size, root)?.to_vec()) {
            return Ok(());
        }
        let mut f = std::fs::File::open(path)?;
        let mut left = *size;
        while left > 0 {
            let mut buf = vec![0u8; (256 * 1024).min(usize::try_from(left).unwrap_or(usize::MAX))];
            f.read_exact(&mut buf).map_err(|e| io::Error::new(e.kind(), format!("{name}: {e}")))?;
            left -= buf.len() as u64;
            if left == 0 {
                let pad = (BLOCK - buf.len() % BLOCK) % BLOCK;
                buf.resize(buf.len() + pad, 0);
            }
            if !send(buf) {
                return Ok(());
            }
        }
    }
    send(vec![0u8; 2 * BLOCK]);
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_system_tar_reads_the_archive() -> Result<(), Box<dyn std::error::Error>> {
        let dir = tempfile::tempdir()?;
        let src = dir.path().join("src");
        std::fs::create_dir_all(src.join("data/chunk-000"))?;
        std::fs::write(src.join("manifest.json"), b"{}")?;
        let big: Vec<u8> = (0..600_000u32).map(|i| (i % 251) as u8).collect();
        std::fs::write(src.join("data/chunk-000/file-000.parquet"), &big)?;
        let long = format!("{}/x.bin", "d".repeat(120));
        std::fs::create_dir_all(src.join("d".repeat(120)))?;
        std::fs::write(src.join(&long), b"long")?;
        let files = list(&src)?;
        let mut out = Vec::new();
        stream(&files, "export-7", |c| {
            out.extend(c);
            true
        })?;
        assert_eq!(out.len() as u64, size(&files));
        let tar = dir.path().join("a.tar");
        std::fs::write(&tar, &out)?;
        let x = dir.path().join("x");
        std::fs::create_dir_all(&x)?;
        let st = std::process::Command::new("tar").arg("-xf").arg(&tar).arg("-C").arg(&x).status()?;
        assert!(st.success());
        assert_eq!(std::fs::read(x.join("export-7/data/chunk-000/file-000.parquet"))?, big);
        assert_eq!(std::fs::read(x.join("export-7").join(&long))?, b"long");
        Ok(())
    }
}
