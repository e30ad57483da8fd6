//! The messages of a bag, in one sequence: of a bare `.mcap` in file order; of a bag split
//! into several files ([`super::ros_files`]) merged by log time, each file's own order kept,
//! a tie going to the file listed first. A file is opened only once the merge reaches its
//! first message, so a bag of many consecutive files holds one or two open at a time.
//! Each file is read with the same limits (the `mcap` crate's streaming reader: memory
//! bounded by the largest chunk, chunk CRCs checked, records of at most 1 GiB). The files'
//! channels are reconciled by topic: a topic must have the same message encoding, type and
//! schema text in every file (and on every channel), else the bag is refused naming both.

use super::IngestError;
use super::ros_bag::position;
use super::ros_files::bag_files;
use std::cmp::Reverse;
use std::collections::{BinaryHeap, HashMap};
use std::path::{Path, PathBuf};

/// The largest record (or decompressed chunk) read, bytes.
const RECORD_LIMIT: usize = 1 << 30;

/// The most files whose time ranges may overlap (open at once).
const MAX_OPEN: usize = 64;

type Reader = mcap::io::MessageReader<std::io::BufReader<std::fs::File>>;

/// One file of the bag, as the merge reads it.
struct File {
    name: String,
    path: PathBuf,
    reader: Option<Reader>,
    head: Option<mcap::Message<'static>>,
    /// Messages read from it, and where the last one was (for messages).
    read: usize,
    last: Option<String>,
}

impl File {
    fn open(&mut self, several: bool) -> Result<(), IngestError> {
        let mut magic = [0u8; 8];
        let mut f = std::fs::File::open(&self.path)?;
        let n = std::io::Read::read(&mut f, &mut magic)?;
        if several && (n < 8 || &magic != super::child::MCAP_MAGIC) {
            return Err(IngestError::invalid(format!(
                "file-level: bag file {} is not an MCAP file (no MCAP signature at its start)",
                self.name
            )));
        }
        let file = std::fs::File::open(&self.path)?;
        let options = mcap::sans_io::LinearReaderOptions::default()
            .with_validate_chunk_crcs(true)
            .with_record_length_limit(RECORD_LIMIT);
        let buf = std::io::BufReader::with_capacity(1 << 20, file);
        self.reader = Some(mcap::io::MessageReader::new_with_options(buf, options));
        self.advance(several)
    }

    /// Reads the next message into `head` (none at the end, and the file is closed).
    fn advance(&mut self, several: bool) -> Result<(), IngestError> {
        let Some(reader) = self.reader.as_mut() else { return Ok(()) };
        match reader.next() {
            Some(Ok(m)) => self.head = Some(m),
            Some(Err(e)) => {
                let after = self
                    .last
                    .as_deref()
                    .map_or_else(|| "before its first message".to_owned(), |l| format!("after {l}"));
                let of = if several { format!(" of bag file {}", self.name) } else { String::new() };
                return Err(IngestError::invalid(format!(
                    "file-level: the MCAP data{of} is corrupt or truncated {after} ({} messages read): {e}",
                    self.read
                )));
            }
            None => {
                self.head = None;
                self.reader = None;
            }
        }
        Ok(())
    }
}

/// What a topic's messages are, from the first channel that carried it.
struct TopicKind {
    file: usize,
    encoding: String,
    schema: Option<(String, String, Vec<u8>)>,
}

/// Checks a channel seen for the first time against the topic's earlier channels.
fn reconcile(
    kinds: &mut HashMap<String, TopicKind>,
    files: &[File],
    file: usize,
    ch: &mcap::Channel<'_>,
) -> Result<(), IngestError> {
    let schema = ch.schema.as_ref().map(|s| (s.name.clone(), s.encoding.clone(), s.data.to_vec()));
    let Some(first) = kinds.get(&ch.topic) else {
        kinds.insert(ch.topic.clone(), TopicKind { file, encoding: ch.message_encoding.clone(), schema });
        return Ok(());
    };
    let several = files.len() > 1;
    let here = |f: usize| if several { format!("bag file {}", files[f].name) } else { format!("channel {}", ch.id) };
    let there = if several { format!("bag file {}", files[first.file].name) } else { "another channel".into() };
    let name = |s: &Option<(String, String, Vec<u8>)>| s.as_ref().map_or_else(|| "none".into(), |s| s.0.clone());
    let fail = |what: String| Err(IngestError::invalid(format!("file-level: topic {}: {what}", ch.topic)));
    if name(&schema) != name(&first.schema) {
        return fail(format!(
            "{} gives it the type {}, {there} {}; a topic must keep one type over the whole bag",
            here(file),
            name(&schema),
            name(&first.schema)
        ));
    }
    if ch.message_encoding != first.encoding || schema != first.schema {
        return fail(format!(
            "{} defines {} otherwise than {there} (another message encoding or schema text); a topic must keep one definition over the whole bag",
            here(file),
            name(&schema)
        ));
    }
    Ok(())
}

/// Calls `f` on every message of the bag at `path` (a `.mcap`, or a split bag's folder), in
/// the order of the module header, with its index in its topic over the whole bag. An error
/// of `f` in a split bag is prefixed with the file the message came from.
pub fn each_message(
    path: &Path,
    mut f: impl FnMut(&mcap::Message<'static>, usize) -> Result<(), IngestError>,
) -> Result<(), IngestError> {
    let list = bag_files(path).map_err(|e| IngestError::invalid(format!("file-level: {e}")))?;
    let several = list.len() > 1;
    let mut files: Vec<File> = list
        .into_iter()
        .map(|(name, path)| File { name, path, reader: None, head: None, read: 0, last: None })
        .collect();
    // Each file's first log time: when the merge must have it open.
    let mut pending: Vec<(u64, usize)> = Vec::new();
    for (i, file) in files.iter_mut().enumerate() {
        file.open(several)?;
        if let Some(m) = file.head.take() {
            pending.push((m.log_time, i));
        }
        file.reader = None;
    }
    pending.sort_unstable_by(|a, b| b.cmp(a));
    let mut heap: BinaryHeap<Reverse<(u64, usize)>> = BinaryHeap::new();
    let (mut counts, mut kinds, mut seen) = (HashMap::new(), HashMap::new(), std::collections::HashSet::new());
    loop {
        let min = heap.peek().map(|Reverse((t, _))| *t);
        while let Some(&(t, i)) = pending.last() {
            if min.is_some_and(|m| t > m) {
                break;
            }
            pending.pop();
            files[i].open(several)?;
            if let Some(m) = &files[i].head {
                heap.push(Reverse((m.log_time, i)));
            }
            if heap.len() > MAX_OPEN {
                return Err(IngestError::invalid(format!(
                    "file-level: more than {MAX_OPEN} of the bag's files overlap in time (bag file {} among them)",
                    files[i].name
                )));
            }
        }
        let Some(Reverse((_, i))) = heap.pop() else { break };
        let Some(message) = files[i].head.take() else { continue };
        if seen.insert((i, message.channel.id)) {
            reconcile(&mut kinds, &files, i, &message.channel)?;
        }
        let count = counts.entry(message.channel.topic.clone()).or_insert(0usize);
        let index = *count;
        *count += 1;
        f(&message, index).map_err(|e| match e {
            IngestError::Invalid(m) if several => IngestError::Invalid(format!("bag file {}: {m}", files[i].name)),
            e => e,
        })?;
        let file = &mut files[i];
        file.read += 1;
        file.last = Some(position(&message.channel.topic, index, message.log_time));
        file.advance(several)?;
        if let Some(m) = &file.head {
            heap.push(Reverse((m.log_time, i)));
        }
    }
    Ok(())
}
