//! A small column-oriented Parquet table writer over the `parquet` crate's column API (no
//! Arrow): the handful of column shapes LeRobot's files need, one row group per call.
//!
//! Lists are required three-level LIST groups (`list` / `element`), as pyarrow reads them
//! back as `list<element: …>`; fixed-shape tensors (`[3]`, `[3,1,1]`) are nested lists, which
//! is how pyarrow stores numpy arrays of lists. Files are uncompressed and carry no time, so
//! the same rows give the same bytes.

use super::super::writer::ExportError;
use parquet::basic::{ConvertedType, LogicalType, Repetition, Type as Physical};
use parquet::data_type::{BoolType, ByteArray, ByteArrayType, DoubleType, FloatType, Int64Type};
use parquet::file::metadata::KeyValue;
use parquet::file::properties::{EnabledStatistics, WriterProperties};
use parquet::file::writer::SerializedFileWriter;
use parquet::schema::types::{Type, TypePtr};
use std::fs::File;
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// The values of one column for the rows of one row group.
#[derive(Clone, Debug)]
pub enum Values {
    /// int64.
    I64(Vec<i64>),
    /// float32.
    F32(Vec<f32>),
    /// float64.
    F64(Vec<f64>),
    /// bool.
    Bool(Vec<bool>),
    /// UTF-8 strings, nullable.
    Str(Vec<Option<String>>),
    /// A list of strings per row (any length).
    StrList(Vec<Vec<String>>),
    /// A fixed-shape float32 tensor per row, flattened row-major, rows back to back.
    F32Tensor(Vec<usize>, Vec<f32>),
    /// A fixed-shape float64 tensor per row.
    F64Tensor(Vec<usize>, Vec<f64>),
    /// A fixed-shape int64 tensor per row.
    I64Tensor(Vec<usize>, Vec<i64>),
    /// An image as HF `datasets` stores it: struct `{bytes: binary, path: string}`.
    Image(Vec<(Vec<u8>, String)>),
}

/// A named column.
#[derive(Clone, Debug)]
pub struct Column {
    /// Column name (LeRobot feature key, `stats/action/mean`, …).
    pub name: String,
    /// Its values.
    pub values: Values,
}

impl Column {
    /// A column.
    pub fn new(name: impl Into<String>, values: Values) -> Column {
        Column { name: name.into(), values }
    }
}

fn pq_err(path: &Path) -> impl Fn(parquet::errors::ParquetError) -> ExportError + '_ {
    move |e| ExportError::Other(format!("{}: parquet: {e}", path.display()))
}

fn prim(name: &str, t: Physical, rep: Repetition, string: bool) -> parquet::errors::Result<TypePtr> {
    let mut b = Type::primitive_type_builder(name, t).with_repetition(rep);
    if string {
        b = b.with_logical_type(Some(LogicalType::String)).with_converted_type(ConvertedType::UTF8);
    }
    Ok(Arc::new(b.build()?))
}

/// `required group name (LIST) { repeated group list { <element> } }`.
fn list_of(name: &str, element: TypePtr) -> parquet::errors::Result<TypePtr> {
    let list =
        Type::group_type_builder("list").with_repetition(Repetition::REPEATED).with_fields(vec![element]).build()?;
    Ok(Arc::new(
        Type::group_type_builder(name)
            .with_repetition(Repetition::REQUIRED)
            .with_logical_type(Some(LogicalType::List))
            .with_converted_type(ConvertedType::LIST)
            .with_fields(vec![Arc::new(list)])
            .build()?,
    ))
}

fn tensor_type(name: &str, dims: usize, t: Physical) -> parquet::errors::Result<TypePtr> {
    let mut inner = prim("element", t, Repetition::REQUIRED, false)?;
    for level in (0..dims).rev() {
        inner = list_of(if level == 0 { name } else { "element" }, inner)?;
    }
    Ok(inner)
}

fn field_type(c: &Column) -> parquet::errors::Result<TypePtr> {
    let n = c.name.as_str();
    match &c.values {
        Values::I64(_) => prim(n, Physical::INT64, Repetition::REQUIRED, false),
        Values::F32(_) => prim(n, Physical::FLOAT, Repetition::REQUIRED, false),
        Values::F64(_) => prim(n, Physical::DOUBLE, Repetition::REQUIRED, false),
        Values::Bool(_) => prim(n, Physical::BOOLEAN, Repetition::REQUIRED, false),
        Values::Str(_) => prim(n, Physical::BYTE_ARRAY, Repetition::OPTIONAL, true),
        Values::StrList(_) => list_of(n, prim("element", Physical::BYTE_ARRAY, Repetition::REQUIRED, true)?),
        Values::F32Tensor(s, _) => tensor_type(n, s.len(), Physical::FLOAT),
        Values::F64Tensor(s, _) => tensor_type(n, s.len(), Physical::DOUBLE),
        Values::I64Tensor(s, _) => tensor_type(n, s.len(), Physical::INT64),
        Values::Image(_) => Ok(Arc::new(
            Type::group_type_builder(n)
                .with_repetition(Repetition::REQUIRED)
                .with_fields(vec![
                    prim("bytes", Physical::BYTE_ARRAY, Repetition::REQUIRED, false)?,
                    prim("path", Physical::BYTE_ARRAY, Repetition::REQUIRED, true)?,
                ])
                .build()?,
        )),
    }
}

/// Repetition levels of `rows` tensors of `shape` flattened row-major: a value's level is one
/// more than the outermost dimension whose index changed, 0 at the start of a row.
fn tensor_rep_levels(shape: &[usize], rows: usize) -> Vec<i16> {
    let per_row: usize = shape.iter().product();
    let mut one = Vec::with_capacity(per_row);
    for i in 0..per_row {
        if i == 0 {
            one.push(0);
            continue;
        }
        // The innermost dimension that does not wrap decides.
        let (mut rest, mut level) = (i, shape.len());
        for d in (0..shape.len()).rev() {
            if rest % shape[d] != 0 {
                break;
            }
            rest /= shape[d];
            level = d;
        }
        one.push(i16::try_from(level).unwrap_or(i16::MAX));
    }
    one.iter().copied().cycle().take(per_row * rows).collect()
}

/// An open Parquet file that takes one row group at a time.
pub struct TableWriter {
    path: PathBuf,
    writer: SerializedFileWriter<File>,
}

impl TableWriter {
    /// Creates `path` with the schema of `columns` (names and kinds; the values are not
    /// written) and the key-value metadata `kv`.
    pub fn create(path: &Path, columns: &[Column], kv: Vec<(String, String)>) -> Result<TableWriter, ExportError> {
        let e = pq_err(path);
        let fields = columns.iter().map(field_type).collect::<Result<Vec<_>, _>>().map_err(&e)?;
        let schema = Arc::new(Type::group_type_builder("schema").with_fields(fields).build().map_err(&e)?);
        let kv: Vec<KeyValue> = kv.into_iter().map(|(k, v)| KeyValue::new(k, v)).collect();
        let props = WriterProperties::builder()
            .set_created_by(format!("cairn {}", env!("CARGO_PKG_VERSION")))
            .set_dictionary_enabled(false)
            .set_statistics_enabled(EnabledStatistics::Chunk)
            .set_key_value_metadata(if kv.is_empty() { None } else { Some(kv) })
            .build();
        if let Some(dir) = path.parent() {
            std::fs::create_dir_all(dir).map_err(|source| ExportError::Io { path: dir.to_path_buf(), source })?;
        }
        let file = File::create(path).map_err(|source| ExportError::Io { path: path.to_path_buf(), source })?;
        let writer = SerializedFileWriter::new(file, schema, Arc::new(props)).map_err(&e)?;
        Ok(TableWriter { path: path.to_path_buf(), writer })
    }

    /// Bytes written so far (for the file-size limit).
    pub fn bytes_written(&self) -> usize {
        self.writer.bytes_written()
    }

    /// Writes one row group; `columns` must be in the schema's order.
    pub fn write(&mut self, columns: &[Column]) -> Result<(), ExportError> {
        let e = pq_err(&self.path);
        let mut rg = self.writer.next_row_group().map_err(&e)?;
        for c in columns {
            match &c.values {
                Values::Image(v) => {
                    let bytes: Vec<ByteArray> = v.iter().map(|(b, _)| ByteArray::from(b.clone())).collect();
                    let paths: Vec<ByteArray> = v.iter().map(|(_, p)| ByteArray::from(p.as_str())).collect();
                    for part in [bytes, paths] {
                        let mut col = rg.next_column().map_err(&e)?.ok_or_else(|| e(missing(&c.name)))?;
                        col.typed::<ByteArrayType>().write_batch(&part, None, None).map_err(&e)?;
                        col.close().map_err(&e)?;
                    }
                }
                values => {
                    let mut col = rg.next_column().map_err(&e)?.ok_or_else(|| e(missing(&c.name)))?;
                    write_leaf(&mut col, values).map_err(&e)?;
                    col.close().map_err(&e)?;
                }
            }
        }
        rg.close().map_err(&e)?;
        Ok(())
    }

    /// Completes the file (footer) and syncs it.
    pub fn close(self) -> Result<(), ExportError> {
        let e = pq_err(&self.path);
        let file = self.writer.into_inner().map_err(&e)?;
        file.sync_all().map_err(|source| ExportError::Io { path: self.path.clone(), source })
    }
}

fn missing(name: &str) -> parquet::errors::ParquetError {
    parquet::errors::ParquetError::General(format!("column {name} is not in the schema"))
}

fn write_leaf(col: &mut parquet::file::writer::SerializedColumnWriter<'_>, v: &Values) -> parquet::errors::Result<()> {
    fn levels(shape: &[usize], n: usize) -> (Vec<i16>, Vec<i16>) {
        let rows = n / shape.iter().product::<usize>().max(1);
        let def = i16::try_from(shape.len()).unwrap_or(i16::MAX);
        (vec![def; n], tensor_rep_levels(shape, rows))
    }
    match v {
        Values::I64(x) => col.typed::<Int64Type>().write_batch(x, None, None).map(drop),
        Values::F32(x) => col.typed::<FloatType>().write_batch(x, None, None).map(drop),
        Values::F64(x) => col.typed::<DoubleType>().write_batch(x, None, None).map(drop),
        Values::Bool(x) => col.typed::<BoolType>().write_batch(x, None, None).map(drop),
        Values::Str(x) => {
            let def: Vec<i16> = x.iter().map(|s| i16::from(s.is_some())).collect();
            let vals: Vec<ByteArray> = x.iter().flatten().map(|s| ByteArray::from(s.as_str())).collect();
            col.typed::<ByteArrayType>().write_batch(&vals, Some(&def), None).map(drop)
        }
        Values::StrList(rows) => {
            let (mut def, mut rep, mut vals) = (Vec::new(), Vec::new(), Vec::new());
            for row in rows {
                if row.is_empty() {
                    // An empty list: one level entry, no value.
                    def.push(0);
                    rep.push(0);
                }
                for (i, s) in row.iter().enumerate() {
                    def.push(1);
                    rep.push(i16::from(i > 0));
                    vals.push(ByteArray::from(s.as_str()));
                }
            }
            col.typed::<ByteArrayType>().write_batch(&vals, Some(&def), Some(&rep)).map(drop)
        }
        Values::F32Tensor(s, x) => {
            let (d, r) = levels(s, x.len());
            col.typed::<FloatType>().write_batch(x, Some(&d), Some(&r)).map(drop)
        }
        Values::F64Tensor(s, x) => {
            let (d, r) = levels(s, x.len());
            col.typed::<DoubleType>().write_batch(x, Some(&d), Some(&r)).map(drop)
        }
        Values::I64Tensor(s, x) => {
            let (d, r) = levels(s, x.len());
            col.typed::<Int64Type>().write_batch(x, Some(&d), Some(&r)).map(drop)
        }
        Values::Image(_) => Err(parquet::errors::ParquetError::General("an image is two leaves".into())),
    }
}

/// Writes a whole table as one file with one row group.
pub fn write_table(path: &Path, columns: &[Column], kv: Vec<(String, String)>) -> Result<(), ExportError> {
    let mut w = TableWriter::create(path, columns, kv)?;
    w.write(columns)?;
    w.close()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn repetition_levels_of_nested_shapes() {
        assert_eq!(tensor_rep_levels(&[3], 2), vec![0, 1, 1, 0, 1, 1]);
        assert_eq!(tensor_rep_levels(&[3, 1, 1], 1), vec![0, 1, 1]);
        assert_eq!(tensor_rep_levels(&[2, 2], 1), vec![0, 2, 1, 2]);
    }
}
