//! Reading LeRobot's parquet files one column at a time through the `parquet` crate's record
//! reader (no Arrow): scalars, lists (`fixed_size_list` or variable, whatever the child field
//! is called), strings, and HF `Image` structs (`{bytes, path}`). Each column is read row
//! group by row group, so a damaged page is reported with the file, the column, the row
//! group and its rows; row groups without a wanted row are not decoded at all.

use super::super::IngestError;
use parquet::file::reader::{FileReader, SerializedFileReader};
use parquet::record::Field;
use parquet::schema::types::Type;
use std::fs::File;
use std::path::Path;
use std::sync::Arc;

/// One column's values for the rows read.
#[derive(Clone, Debug)]
pub enum Column {
    /// Scalar integers (and booleans).
    Ints(Vec<i64>),
    /// Numbers, `width` per row, row after row.
    Num {
        /// Values per row.
        width: usize,
        /// The values.
        values: Vec<f64>,
        /// Whether the file stores float64 or 64-bit integers (else float32 or narrower).
        f64: bool,
    },
    /// A string, or a list of strings, per row.
    Strings(Vec<Vec<String>>),
    /// Binary values per row (image bytes).
    Bytes(Vec<Vec<u8>>),
}

/// An open parquet file of the dataset.
pub struct ParquetFile {
    rel: String,
    reader: SerializedFileReader<File>,
}

enum Cell {
    Int(i64),
    Nums(Vec<f64>, bool),
    Strs(Vec<String>),
    Bytes(Vec<u8>),
}

fn cell(f: &Field) -> Result<Cell, String> {
    Ok(match f {
        Field::Bool(b) => Cell::Int(i64::from(*b)),
        Field::Byte(v) => Cell::Int(i64::from(*v)),
        Field::Short(v) => Cell::Int(i64::from(*v)),
        Field::Int(v) => Cell::Int(i64::from(*v)),
        Field::Long(v) => Cell::Int(*v),
        Field::UByte(v) => Cell::Int(i64::from(*v)),
        Field::UShort(v) => Cell::Int(i64::from(*v)),
        Field::UInt(v) => Cell::Int(i64::from(*v)),
        Field::ULong(v) => Cell::Int(i64::try_from(*v).map_err(|_| format!("value {v} is too large"))?),
        Field::Float16(v) => Cell::Nums(vec![f64::from(*v)], false),
        Field::Float(v) => Cell::Nums(vec![f64::from(*v)], false),
        Field::Double(v) => Cell::Nums(vec![*v], true),
        Field::Str(s) => Cell::Strs(vec![s.clone()]),
        Field::Bytes(b) => Cell::Bytes(b.data().to_vec()),
        Field::Group(row) => match row.get_column_iter().find(|(n, _)| n.as_str() == "bytes") {
            Some((_, Field::Bytes(b))) => Cell::Bytes(b.data().to_vec()),
            Some((_, Field::Null)) => {
                return Err("an image struct with null bytes (a path-only image is not read)".into());
            }
            _ => return Err("a struct that is not an image ({bytes, path})".into()),
        },
        Field::ListInternal(list) => {
            let (mut nums, mut strs, mut wide) = (Vec::new(), Vec::new(), false);
            for e in list.elements() {
                match cell(e)? {
                    Cell::Int(i) => {
                        wide = true;
                        #[expect(clippy::cast_precision_loss, reason = "list integers are feature values")]
                        nums.push(i as f64);
                    }
                    Cell::Nums(v, w) => {
                        wide |= w;
                        nums.extend(v);
                    }
                    Cell::Strs(s) => strs.extend(s),
                    Cell::Bytes(_) => return Err("a list of binary values".into()),
                }
            }
            if !strs.is_empty() && !nums.is_empty() {
                return Err("a list mixing strings and numbers".into());
            }
            if strs.is_empty() && nums.is_empty() && list.elements().is_empty() {
                Cell::Strs(Vec::new())
            } else if strs.is_empty() {
                Cell::Nums(nums, wide)
            } else {
                Cell::Strs(strs)
            }
        }
        Field::Null => return Err("a null value".into()),
        other => return Err(format!("a value of an unsupported type ({other})")),
    })
}

impl ParquetFile {
    /// Opens `rel` below `root`, refusing a file that is not parquet (or lost its footer).
    pub fn open(root: &Path, rel: &str) -> Result<ParquetFile, IngestError> {
        super::layout::inside(rel, "meta/info.json")?;
        let file = File::open(root.join(rel))
            .map_err(|e| IngestError::invalid(format!("dataset file {rel} is missing or unreadable: {e}")))?;
        let size = file.metadata().map(|m| m.len()).unwrap_or(0);
        let reader = SerializedFileReader::new(file).map_err(|e| {
            IngestError::invalid(format!(
                "dataset file {rel}: not a readable parquet file ({size} bytes; truncated or corrupt, its footer cannot be read: {e})"
            ))
        })?;
        Ok(ParquetFile { rel: rel.to_owned(), reader })
    }

    /// Rows in the file.
    pub fn rows(&self) -> usize {
        usize::try_from(self.reader.metadata().file_metadata().num_rows()).unwrap_or(0)
    }

    fn field(&self, name: &str) -> Option<Arc<Type>> {
        let schema = self.reader.metadata().file_metadata().schema_descr().root_schema();
        schema.get_fields().iter().find(|f| f.name() == name).cloned()
    }

    /// Whether the file has a top-level column `name`.
    pub fn has(&self, name: &str) -> bool {
        self.field(name).is_some()
    }

    /// The columns pandas wrote as the index (the `pandas` schema metadata), if any.
    pub fn pandas_index(&self) -> Vec<String> {
        let kv = self.reader.metadata().file_metadata().key_value_metadata();
        let Some(json) = kv.and_then(|kv| kv.iter().find(|k| k.key == "pandas")).and_then(|k| k.value.as_deref())
        else {
            return Vec::new();
        };
        let v: serde_json::Value = serde_json::from_str(json).unwrap_or_default();
        v["index_columns"]
            .as_array()
            .map(|l| l.iter().filter_map(|c| c.as_str().map(str::to_owned)).collect())
            .unwrap_or_default()
    }

    /// Reads column `name` for the rows `keep` marks (all rows without `keep`), in file order.
    pub fn read(&self, name: &str, keep: Option<&[bool]>) -> Result<Column, IngestError> {
        let rel = &self.rel;
        let field = self
            .field(name)
            .ok_or_else(|| IngestError::invalid(format!("dataset file {rel}: column {name} is missing")))?;
        let root = self.reader.metadata().file_metadata().schema_descr().root_schema();
        let projection = Type::group_type_builder(root.name())
            .with_fields(vec![field])
            .build()
            .map_err(|e| IngestError::invalid(format!("dataset file {rel}: column {name}: {e}")))?;
        let mut out: Option<Column> = None;
        let mut row = 0usize;
        for g in 0..self.reader.num_row_groups() {
            let meta = self.reader.metadata().row_group(g);
            let n = usize::try_from(meta.num_rows()).unwrap_or(0);
            let (first, end) = (row, row + n);
            row = end;
            if keep.is_some_and(|k| !k.get(first..end.min(k.len())).is_some_and(|s| s.iter().any(|b| *b))) {
                continue;
            }
            let offset = meta
                .columns()
                .iter()
                .find(|c| c.column_path().parts().first().map(String::as_str) == Some(name))
                .map_or(0, |c| c.file_offset().max(c.data_page_offset()));
            let at = |r: usize, e: &dyn std::fmt::Display| {
                IngestError::invalid(format!(
                    "dataset file {rel}: column {name}, row {r} (row group {g}, rows {first}–{}, column data at byte {offset}): {e}",
                    end.saturating_sub(1)
                ))
            };
            let group = self.reader.get_row_group(g).map_err(|e| at(first, &e))?;
            let iter = group.get_row_iter(Some(projection.clone())).map_err(|e| at(first, &e))?;
            let mut r = first;
            for item in iter {
                let rec = item.map_err(|e| at(r, &e))?;
                if keep.is_none_or(|k| k.get(r).copied().unwrap_or(false)) {
                    let (_, f) = rec.get_column_iter().next().ok_or_else(|| at(r, &"no value"))?;
                    let c = cell(f).map_err(|e| at(r, &e))?;
                    push(&mut out, c).map_err(|e| at(r, &e))?;
                }
                r += 1;
            }
            if r != end {
                return Err(at(r, &format!("the row group ended after {} of its {n} rows", r - first)));
            }
        }
        Ok(out.unwrap_or(Column::Ints(Vec::new())))
    }
}

fn push(out: &mut Option<Column>, c: Cell) -> Result<(), String> {
    match (out.as_mut(), c) {
        (None, Cell::Int(i)) => *out = Some(Column::Ints(vec![i])),
        (None, Cell::Nums(v, f64)) => *out = Some(Column::Num { width: v.len(), values: v, f64 }),
        (None, Cell::Strs(s)) => *out = Some(Column::Strings(vec![s])),
        (None, Cell::Bytes(b)) => *out = Some(Column::Bytes(vec![b])),
        (Some(Column::Ints(v)), Cell::Int(i)) => v.push(i),
        (Some(Column::Num { width, values, f64 }), Cell::Nums(v, w)) => {
            if v.len() != *width {
                return Err(format!("holds {} values where the rows before hold {width}", v.len()));
            }
            *f64 |= w;
            values.extend(v);
        }
        (Some(Column::Strings(v)), Cell::Strs(s)) => v.push(s),
        (Some(Column::Bytes(v)), Cell::Bytes(b)) => v.push(b),
        _ => return Err("has a type other than the rows before".into()),
    }
    Ok(())
}

impl Column {
    /// Rows held.
    pub fn len(&self) -> usize {
        match self {
            Column::Ints(v) => v.len(),
            Column::Num { width, values, .. } => values.len().checked_div(*width).unwrap_or(0),
            Column::Strings(v) => v.len(),
            Column::Bytes(v) => v.len(),
        }
    }

    /// Whether no row is held.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Scalar integers, or an error naming the file and column.
    pub fn ints(self, rel: &str, name: &str) -> Result<Vec<i64>, IngestError> {
        match self {
            Column::Ints(v) => Ok(v),
            _ => Err(IngestError::invalid(format!("dataset file {rel}: column {name} is not an integer column"))),
        }
    }

    /// Scalar numbers (integers converted), or an error naming the file and column.
    pub fn floats(self, rel: &str, name: &str) -> Result<Vec<f64>, IngestError> {
        match self {
            #[expect(clippy::cast_precision_loss, reason = "times and offsets, far below 2^53")]
            Column::Ints(v) => Ok(v.into_iter().map(|i| i as f64).collect()),
            Column::Num { width: 1, values, .. } => Ok(values),
            _ => Err(IngestError::invalid(format!("dataset file {rel}: column {name} is not a scalar number column"))),
        }
    }
}
