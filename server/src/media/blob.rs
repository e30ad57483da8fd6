//! Where a media file's bytes come from: a local file (positioned reads) or an object in the
//! bucket (ranged GETs through the read cache). An enum rather than a trait object, so the
//! local path stays one `match` arm away from the `pread` it always was.

use super::bucket::Object;
use bytes::Bytes;
use std::fs::File;
use std::io;

/// One media file opened for reading.
#[derive(Debug)]
pub enum Blob {
    /// A file of a media folder on this machine.
    Local {
        /// The open file.
        file: File,
        /// Its length, read at open.
        len: u64,
    },
    /// An object of the media bucket.
    Remote(Object),
}

impl Blob {
    /// A local file, with its length.
    pub fn local(file: File) -> io::Result<Blob> {
        let len = file.metadata()?.len();
        Ok(Blob::Local { file, len })
    }

    /// The file's length, bytes.
    pub fn len(&self) -> u64 {
        match self {
            Blob::Local { len, .. } => *len,
            Blob::Remote(o) => o.len(),
        }
    }

    /// Whether the file is empty.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Bytes `lo..lo + n`: one positioned read into a buffer of exactly that size (local), or
    /// the cache's blocks / one ranged GET (remote). The buffer is handed out as it is.
    pub fn read(&self, lo: u64, n: usize) -> io::Result<Bytes> {
        match self {
            Blob::Local { file, .. } => pread(file, lo, n),
            Blob::Remote(o) => o.read(lo, n),
        }
    }
}

/// Bytes `lo..lo + n` of `file`, read into a buffer's spare capacity (not zero-filled first:
/// the read overwrites it all).
fn pread(file: &File, lo: u64, n: usize) -> io::Result<Bytes> {
    let mut buf = Vec::with_capacity(n);
    while buf.len() < n {
        let at = lo + buf.len() as u64;
        match rustix::io::pread(file, rustix::buffer::spare_capacity(&mut buf), at) {
            Ok(0) => return Err(io::Error::new(io::ErrorKind::UnexpectedEof, "media file ends early")),
            Ok(_) | Err(rustix::io::Errno::INTR) => {}
            Err(e) => return Err(e.into()),
        }
    }
    buf.truncate(n);
    Ok(Bytes::from(buf))
}
