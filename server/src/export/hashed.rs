//! A file hashed as it is written, on a thread of its own.
//!
//! Every export file's SHA-256 goes into the manifest. Hashing a finished file reads it back
//! and hashes it on the exporting thread after everything else is done (for a 90 MB JSONL
//! export that was a third of a second of its second; `docs/benchmarks.md`). A [`HashedFile`]
//! instead hands each full buffer to a worker thread that hashes it and writes it, so the
//! serializing thread never waits for the disk or the hash, and the second core does both.

use sha2::{Digest, Sha256};
use std::fs::File;
use std::io::{self, Write};
use std::path::Path;
use std::sync::mpsc::{Receiver, SyncSender, sync_channel};
use std::thread::JoinHandle;

/// Bytes handed to the worker at a time.
const CHUNK: usize = 1 << 20;

/// A file being written and hashed. [`HashedFile::finish`] flushes it, syncs it to disk and
/// returns its size and SHA-256 (lowercase hex).
pub struct HashedFile {
    buf: Vec<u8>,
    to_worker: Option<SyncSender<Vec<u8>>>,
    spare: Receiver<Vec<u8>>,
    worker: Option<JoinHandle<io::Result<(u64, String)>>>,
}

impl HashedFile {
    /// Creates (truncates) `path`.
    pub fn create(path: &Path) -> io::Result<HashedFile> {
        let mut file = File::create(path)?;
        let (to_worker, chunks) = sync_channel::<Vec<u8>>(2);
        let (give_back, spare) = sync_channel::<Vec<u8>>(3);
        let worker = std::thread::Builder::new().name("export-hash".into()).spawn(move || {
            let (mut hash, mut bytes) = (Sha256::new(), 0u64);
            for chunk in chunks {
                hash.update(&chunk);
                file.write_all(&chunk)?;
                bytes += chunk.len() as u64;
                let _ = give_back.try_send(chunk);
            }
            file.sync_all()?;
            Ok((bytes, hex::encode(hash.finalize())))
        })?;
        Ok(HashedFile { buf: Vec::with_capacity(CHUNK), to_worker: Some(to_worker), spare, worker: Some(worker) })
    }

    fn hand_over(&mut self) -> io::Result<()> {
        if self.buf.is_empty() {
            return Ok(());
        }
        let mut next = self.spare.try_recv().unwrap_or_else(|_| Vec::with_capacity(CHUNK));
        next.clear();
        let full = std::mem::replace(&mut self.buf, next);
        let sent = self.to_worker.as_ref().map(|tx| tx.send(full));
        match sent {
            Some(Ok(())) => Ok(()),
            // The worker stopped: its error says why.
            _ => Err(self.stop().err().unwrap_or_else(|| io::Error::other("the hashing thread stopped"))),
        }
    }

    fn stop(&mut self) -> io::Result<(u64, String)> {
        self.to_worker = None;
        match self.worker.take() {
            Some(w) => w.join().map_err(|_| io::Error::other("the hashing thread panicked"))?,
            None => Err(io::Error::other("already finished")),
        }
    }

    /// Writes what is buffered, waits for the worker, syncs the file; its size and SHA-256.
    pub fn finish(mut self) -> io::Result<(u64, String)> {
        self.hand_over()?;
        self.stop()
    }
}

impl Write for HashedFile {
    fn write(&mut self, data: &[u8]) -> io::Result<usize> {
        self.buf.extend_from_slice(data);
        if self.buf.len() >= CHUNK {
            self.hand_over()?;
        }
        Ok(data.len())
    }

    fn flush(&mut self) -> io::Result<()> {
        self.hand_over()
    }
}

impl Drop for HashedFile {
    fn drop(&mut self) {
        // An abandoned file (an export that failed): stop the worker, ignore its result.
        self.to_worker = None;
        if let Some(w) = self.worker.take() {
            let _ = w.join();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::HashedFile;
    use std::io::Write;

    #[test]
    fn size_and_hash_equal_those_of_the_written_bytes() {
        let dir = tempfile::tempdir().expect("dir");
        let path = dir.path().join("f.jsonl");
        let mut f = HashedFile::create(&path).expect("create");
        let mut expected = Vec::new();
        for i in 0..40_000u32 {
            let line = format!("{{\"index\": {i}, \"text\": \"{}\"}}\n", "x".repeat((i % 97) as usize));
            f.write_all(line.as_bytes()).expect("write");
            expected.extend_from_slice(line.as_bytes());
        }
        let (bytes, sha) = f.finish().expect("finish");
        assert!(bytes > 2 * super::CHUNK as u64, "several chunks: {bytes}");
        assert_eq!(std::fs::read(&path).expect("read"), expected);
        // The ingest pipeline's hashing of the file as written (read back from disk).
        let (again, n) = crate::ingest::pipeline::hash_file(&path).expect("hash");
        assert_eq!((bytes, sha), (n, again));
    }

    #[test]
    fn an_empty_file_has_the_empty_hash() {
        let dir = tempfile::tempdir().expect("dir");
        let (bytes, sha) = HashedFile::create(&dir.path().join("e")).expect("create").finish().expect("finish");
        assert_eq!(bytes, 0);
        assert_eq!(sha, "e3b0c44298fc1c149afbf4c8996fb92427ae41e4649b934ca495991b7852b855");
    }
}
