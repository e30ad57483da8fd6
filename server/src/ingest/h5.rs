//! HDF5 access for the format readers: a safety audit of the whole file, and typed reads
//! whose errors name the dataset and what is wrong with it.

use super::IngestError;
use hdf5::types::{FloatSize, TypeDescriptor, VarLenAscii, VarLenUnicode};
use hdf5::{Dataset, File, Group, LinkType, Location, LocationType};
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

/// `(400, 14)`.
pub fn fmt_shape(shape: &[usize]) -> String {
    if shape.len() == 1 {
        return format!("({},)", shape[0]);
    }
    format!("({})", shape.iter().map(ToString::to_string).collect::<Vec<_>>().join(", "))
}

/// `1.5 GB`.
pub fn human_bytes(n: u64) -> String {
    let units = ["B", "kB", "MB", "GB", "TB", "PB", "EB"];
    let mut v = n as f64;
    let mut u = 0;
    while v >= 1000.0 && u + 1 < units.len() {
        v /= 1000.0;
        u += 1;
    }
    if u == 0 { format!("{n} B") } else { format!("{v:.1} {}", units[u]) }
}

/// Whether `path` names a dataset.
pub fn has_dataset(file: &File, path: &str) -> bool {
    file.link_exists(path.trim_start_matches('/')) && matches!(file.loc_type_by_name(path), Ok(LocationType::Dataset))
}

/// Whether `path` names a group.
pub fn has_group(file: &File, path: &str) -> bool {
    file.link_exists(path.trim_start_matches('/')) && matches!(file.loc_type_by_name(path), Ok(LocationType::Group))
}

/// Opens a dataset that must exist.
pub fn dataset(file: &File, path: &str) -> Result<Dataset, IngestError> {
    if !has_dataset(file, path) {
        return Err(IngestError::invalid(format!("{path} is missing")));
    }
    super::child::phase(&format!("reading {path}"));
    file.dataset(path).map_err(|e| IngestError::invalid(format!("{path}: {e}")))
}

/// A numeric dataset read as `(rows, columns)` with every value finite: 1-D datasets are one
/// column. Returns the columns and whether the source was float64.
pub fn read_matrix(ds: &Dataset, path: &str, expected: &str) -> Result<(Vec<Vec<f64>>, bool), IngestError> {
    let desc = ds.dtype().and_then(|t| t.to_descriptor()).map_err(|e| IngestError::invalid(format!("{path}: {e}")))?;
    let is_f64 = match desc {
        TypeDescriptor::Float(FloatSize::U8) => true,
        TypeDescriptor::Float(_) | TypeDescriptor::Integer(_) | TypeDescriptor::Unsigned(_) => false,
        other => {
            return Err(IngestError::invalid(format!("{path} has type {other}, expected numbers")));
        }
    };
    let shape = ds.shape();
    let (rows, cols) = match shape.as_slice() {
        [r] => (*r, 1),
        [r, c] => (*r, *c),
        _ => {
            return Err(IngestError::invalid(format!("{path} has shape {}, expected {expected}", fmt_shape(&shape))));
        }
    };
    if rows == 0 {
        return Err(IngestError::invalid(format!("{path} is empty (shape {})", fmt_shape(&shape))));
    }
    let flat: Vec<f64> = ds.read_raw::<f64>().map_err(|e| IngestError::invalid(format!("{path}: cannot read: {e}")))?;
    if let Some(i) = flat.iter().position(|v| !v.is_finite()) {
        return Err(IngestError::invalid(format!(
            "{path} contains {} at row {}, column {}",
            flat[i],
            i / cols,
            i % cols
        )));
    }
    let columns = (0..cols).map(|c| (0..rows).map(|r| flat[r * cols + c]).collect()).collect();
    Ok((columns, is_f64))
}

/// A 1-D timestamp dataset in ns: int64 ns, or float seconds (rounded to ns). Must be strictly
/// increasing.
pub fn read_timestamps(ds: &Dataset, path: &str) -> Result<Vec<i64>, IngestError> {
    let desc = ds.dtype().and_then(|t| t.to_descriptor()).map_err(|e| IngestError::invalid(format!("{path}: {e}")))?;
    let shape = ds.shape();
    if shape.len() != 1 {
        return Err(IngestError::invalid(format!("{path} has shape {}, expected (N,)", fmt_shape(&shape))));
    }
    if shape[0] == 0 {
        return Err(IngestError::invalid(format!("{path} is empty")));
    }
    let t: Vec<i64> = match desc {
        TypeDescriptor::Integer(_) | TypeDescriptor::Unsigned(_) => {
            ds.read_raw::<i64>().map_err(|e| IngestError::invalid(format!("{path}: cannot read: {e}")))?
        }
        TypeDescriptor::Float(_) => {
            let secs = ds.read_raw::<f64>().map_err(|e| IngestError::invalid(format!("{path}: cannot read: {e}")))?;
            if let Some(i) = secs.iter().position(|v| !v.is_finite()) {
                return Err(IngestError::invalid(format!("{path} contains {} at index {i}", secs[i])));
            }
            #[expect(clippy::cast_possible_truncation, reason = "seconds since an epoch fit i64 ns until 2262")]
            secs.iter().map(|s| (s * 1e9).round() as i64).collect()
        }
        other => {
            return Err(IngestError::invalid(format!("{path} has type {other}, expected int64 ns or float seconds")));
        }
    };
    check_increasing(&t, path)?;
    Ok(t)
}

/// Refuses timestamps that repeat or go backwards.
pub fn check_increasing(t: &[i64], path: &str) -> Result<(), IngestError> {
    for (i, w) in t.windows(2).enumerate() {
        if w[1] == w[0] {
            return Err(IngestError::invalid(format!("{path} repeats the timestamp {} at index {}", w[1], i + 1)));
        }
        if w[1] < w[0] {
            return Err(IngestError::invalid(format!(
                "{path} goes backwards at index {} ({} after {})",
                i + 1,
                w[1],
                w[0]
            )));
        }
    }
    Ok(())
}

/// A string attribute (variable- or fixed-length), if present and textual.
pub fn str_attr(loc: &Location, name: &str) -> Option<String> {
    let a = loc.attr(name).ok()?;
    let desc = a.dtype().ok()?.to_descriptor().ok()?;
    match desc {
        TypeDescriptor::VarLenUnicode => a.read_scalar::<VarLenUnicode>().ok().map(|s| s.as_str().to_owned()),
        TypeDescriptor::VarLenAscii => a.read_scalar::<VarLenAscii>().ok().map(|s| s.as_str().to_owned()),
        TypeDescriptor::FixedAscii(_) | TypeDescriptor::FixedUnicode(_) => {
            a.read_raw::<u8>().ok().map(|b| String::from_utf8_lossy(&b).trim_end_matches('\0').to_owned())
        }
        _ => None,
    }
}

/// A list-of-strings attribute (`channel_names`).
pub fn str_list_attr(loc: &Location, name: &str) -> Option<Vec<String>> {
    let a = loc.attr(name).ok()?;
    match a.dtype().ok()?.to_descriptor().ok()? {
        TypeDescriptor::VarLenUnicode => {
            a.read_raw::<VarLenUnicode>().ok().map(|v| v.iter().map(|s| s.as_str().to_owned()).collect())
        }
        TypeDescriptor::VarLenAscii => {
            a.read_raw::<VarLenAscii>().ok().map(|v| v.iter().map(|s| s.as_str().to_owned()).collect())
        }
        TypeDescriptor::FixedAscii(n) | TypeDescriptor::FixedUnicode(n) => {
            let raw = a.read_raw::<u8>().ok()?;
            Some(raw.chunks(n.max(1)).map(|c| String::from_utf8_lossy(c).trim_end_matches('\0').to_owned()).collect())
        }
        _ => None,
    }
}

/// A numeric list attribute (`lower`, `upper`).
pub fn f64_list_attr(loc: &Location, name: &str) -> Option<Vec<f64>> {
    loc.attr(name).ok()?.read_raw::<f64>().ok()
}

/// A boolean attribute (h5py writes bools as an enum over int8), if present.
pub fn bool_attr(loc: &Location, name: &str) -> Option<bool> {
    let a = loc.attr(name).ok()?;
    a.read_scalar::<bool>().ok().or_else(|| a.read_scalar::<i64>().ok().map(|v| v != 0))
}

/// Every scalar attribute of `loc` rendered as text (for the episode's details).
pub fn scalar_attrs(loc: &Location) -> std::collections::BTreeMap<String, String> {
    let mut out = std::collections::BTreeMap::new();
    for name in loc.attr_names().unwrap_or_default() {
        let Ok(a) = loc.attr(&name) else { continue };
        if !a.is_scalar() {
            continue;
        }
        let value = str_attr(loc, &name)
            .or_else(|| {
                bool_attr(loc, &name)
                    .filter(|_| {
                        matches!(
                            a.dtype().and_then(|t| t.to_descriptor()),
                            Ok(TypeDescriptor::Boolean | TypeDescriptor::Enum(_))
                        )
                    })
                    .map(|b| b.to_string())
            })
            .or_else(|| a.read_scalar::<f64>().ok().map(|v| v.to_string()));
        if let Some(v) = value {
            out.insert(name, v);
        }
    }
    out
}
