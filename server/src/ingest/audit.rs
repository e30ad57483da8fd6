//! The safety audit of a whole HDF5 file, run before any data is read: what the file may
//! contain (no external links or storage, built-in filters only, no absurd or hollow
//! dimensions) and how far the walk over its structure may go, so that a forged file is
//! refused in milliseconds with the object's name (or "file-level").

use super::IngestError;
use super::h5::{fmt_shape, human_bytes};
use hdf5::{Dataset, File, Group, LinkType, LocationType};
use std::collections::HashSet;

/// How far the structure audit may go. Real episodes hold tens of objects; a forged file can
/// link the same groups from many places (a "diamond"), which a naive walk visits once per
/// path: exponentially often.
#[derive(Clone, Copy, Debug)]
pub struct AuditBounds {
    /// Largest uncompressed size a dataset may declare, bytes.
    pub max_bytes: u64,
    /// Distinct objects (groups, datasets) visited, at most.
    pub max_objects: u64,
    /// Links followed, at most (each link of each group counts once).
    pub max_links: u64,
}

/// Groups nested deeper than this are refused.
pub const MAX_DEPTH: usize = 32;

/// A dataset declaring more than this is refused when its stored bytes are fewer than
/// 1/[`MAX_FILL_RATIO`] of its declared size: no built-in filter compresses real frames that
/// far (gzip tops out near 1 000:1), so the rest would be fill values of chunks never written,
/// hours of encoding for nothing.
const FILL_CHECK_FROM: u64 = 64 << 20;
/// See [`FILL_CHECK_FROM`].
const MAX_FILL_RATIO: u64 = 2000;

/// Checks the whole file before any data is read: no external links (they would make the
/// library open other files), no external raw storage (other files again), no filters beyond
/// HDF5's built-in ones (plugins are code), no dataset declaring more than `max_bytes`
/// uncompressed or far more than it stores, and a bounded structure: the walk stops at
/// [`AuditBounds`] (objects counted once per path that reaches them) and [`MAX_DEPTH`].
pub fn audit(file: &File, bounds: AuditBounds) -> Result<(), IngestError> {
    let mut walk = Walk { bounds, seen: HashSet::new(), objects: 0, links: 0 };
    walk.group(file, "", 0)
}

struct Walk {
    bounds: AuditBounds,
    /// Distinct objects reached, by file number and address (for the message).
    seen: HashSet<String>,
    objects: u64,
    links: u64,
}

impl Walk {
    fn group(&mut self, group: &Group, path: &str, depth: usize) -> Result<(), IngestError> {
        if depth > MAX_DEPTH {
            return Err(IngestError::invalid(format!("{path}: groups nested more than {MAX_DEPTH} deep")));
        }
        let mut links = Vec::new();
        let (budget, mut over) = (self.bounds.max_links.saturating_sub(self.links), false);
        let listed = group.iter_visit_default(|name, info| {
            if links.len() as u64 >= budget {
                over = true;
                return Err(hdf5::Error::from("link budget exhausted"));
            }
            links.push((name.to_owned(), info.link_type));
            Ok(())
        });
        if over {
            return Err(self.too_many("links", self.bounds.max_links, "max_links"));
        }
        listed.map_err(|e| IngestError::invalid(format!("{}: cannot list members: {e}", display(path))))?;
        self.links += links.len() as u64;
        for (name, kind) in links {
            let child = format!("{path}/{name}");
            match kind {
                LinkType::External => {
                    return Err(IngestError::invalid(format!(
                        "{child} is an external link to another file; Cairn refuses external links"
                    )));
                }
                LinkType::Soft => continue,
                LinkType::Hard => {}
            }
            let info = group.loc_info_by_name(&name).map_err(|e| IngestError::invalid(format!("{child}: {e}")))?;
            // Every path counts, not every object: a structure that reaches the same objects
            // along many paths is what makes a walk (the audit's, a reader's) explode.
            self.seen.insert(format!("{}:{:?}", info.fileno, info.token));
            self.objects += 1;
            if self.objects > self.bounds.max_objects {
                return Err(self.too_many("objects visited", self.bounds.max_objects, "max_objects"));
            }
            match info.loc_type {
                LocationType::Group => {
                    let g = group.group(&name).map_err(|e| IngestError::invalid(format!("{child}: {e}")))?;
                    self.group(&g, &child, depth + 1)?;
                }
                LocationType::Dataset => {
                    let ds = group.dataset(&name).map_err(|e| IngestError::invalid(format!("{child}: {e}")))?;
                    audit_dataset(&ds, &child, self.bounds.max_bytes)?;
                }
                _ => {}
            }
        }
        Ok(())
    }

    fn too_many(&self, what: &str, limit: u64, key: &str) -> IngestError {
        let why = if (self.seen.len() as u64) < self.objects {
            format!(
                "its groups link the same {} objects along {} paths and more (a \"diamond\" structure)",
                self.seen.len(),
                self.objects
            )
        } else {
            "an episode has tens".to_owned()
        };
        IngestError::invalid(format!(
            "file-level: the audit of the file's structure stopped at {limit} {what} (ingest_{key}): {why}; refused"
        ))
    }
}

fn display(path: &str) -> &str {
    if path.is_empty() { "/" } else { path }
}

fn audit_dataset(ds: &Dataset, path: &str, max_bytes: u64) -> Result<(), IngestError> {
    let dcpl = ds.dcpl().map_err(|e| IngestError::invalid(format!("{path}: {e}")))?;
    if !dcpl.external().is_empty() {
        return Err(IngestError::invalid(format!(
            "{path} keeps its data in an external file; Cairn refuses external storage"
        )));
    }
    for f in dcpl.filters() {
        if let hdf5::filters::Filter::User(id, _) = f {
            let name = match id {
                32000 => " (LZF)",
                32001 => " (Blosc)",
                32004 => " (LZ4)",
                32008 => " (bitshuffle)",
                32015 => " (Zstandard)",
                _ => "",
            };
            return Err(IngestError::invalid(format!(
                "{path} is compressed with HDF5 filter {id}{name}, a plugin; Cairn reads only HDF5's built-in filters (gzip, shuffle, szip, …)"
            )));
        }
    }
    let elem = ds.dtype().map(|t| t.size() as u64).unwrap_or(1).max(1);
    let shape = ds.shape();
    let declared = shape.iter().try_fold(elem, |acc, d| acc.checked_mul(*d as u64)).unwrap_or(u64::MAX);
    if declared > max_bytes {
        return Err(IngestError::invalid(format!(
            "{path} declares shape {} ({} uncompressed), over the limit of {}",
            fmt_shape(&shape),
            human_bytes(declared),
            human_bytes(max_bytes)
        )));
    }
    let stored = ds.storage_size();
    if declared > FILL_CHECK_FROM && stored.saturating_mul(MAX_FILL_RATIO) < declared {
        return Err(IngestError::invalid(format!(
            "{path} declares shape {} ({} uncompressed) but stores only {} in the file, more than {MAX_FILL_RATIO}:1; the rest would be fill values of chunks never written",
            fmt_shape(&shape),
            human_bytes(declared),
            human_bytes(stored)
        )));
    }
    Ok(())
}
