//! HDF5 access for the format readers: typed reads whose errors name the dataset and what is
//! wrong with it. The safety audit of the whole file is [`super::audit`].

use super::IngestError;
use hdf5::types::{FloatSize, TypeDescriptor, VarLenAscii, VarLenUnicode};
use hdf5::{Dataset, File, Location, LocationType};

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

/// `text` cut to at most `max` characters (with `…`), for names an untrusted file chose.
pub fn clip(text: &str, max: usize) -> String {
    if text.chars().count() <= max { text.to_owned() } else { text.chars().take(max).collect::<String>() + "…" }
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

/// The refusal of a non-HDF5 input handed to an HDF5 source (a dispatch error, not the file's).
pub fn not_hdf5() -> IngestError {
    IngestError::invalid("file-level: an HDF5 layout was asked to read a file that is not HDF5")
}
