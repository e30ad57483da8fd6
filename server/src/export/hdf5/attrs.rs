//! Small HDF5 writing helpers for the ALOHA writer: attributes and groups the way h5py
//! writes them (variable-length UTF-8 strings, bools as the FALSE/TRUE enum over int8), with
//! modification times off so the same input gives the same bytes, and errors that name the
//! file and the object.

use crate::export::writer::ExportError;
use hdf5::types::VarLenUnicode;
use hdf5::{Group, H5Type, Location};
use ndarray::Array1;
use std::path::Path;
use std::str::FromStr;

/// Where in which file an HDF5 call failed, turned into an [`ExportError`].
pub fn h5err(file: &Path, what: &str, e: impl std::fmt::Display) -> ExportError {
    ExportError::Other(format!("{}: {what}: {e}", file.display()))
}

/// A string as HDF5 variable-length UTF-8 (a NUL byte cannot be stored and is refused).
pub fn vlen(file: &Path, what: &str, s: &str) -> Result<VarLenUnicode, ExportError> {
    VarLenUnicode::from_str(s).map_err(|e| h5err(file, what, format!("{s:?} cannot be stored: {e}")))
}

/// A group without modification times (HDF5 records them by default, which would make two
/// exports of the same data differ).
pub fn group(file: &Path, parent: &Group, name: &str) -> Result<Group, ExportError> {
    parent.create_group_builder().obj_track_times(false).create(name).map_err(|e| h5err(file, name, e))
}

/// A scalar attribute of any HDF5 type (`bool`, `i64`, `f64`).
pub fn scalar<T: H5Type>(file: &Path, loc: &Location, name: &str, value: T) -> Result<(), ExportError> {
    loc.new_attr::<T>()
        .create(name)
        .and_then(|a| a.write_scalar(&value))
        .map_err(|e| h5err(file, &format!("{}@{name}", loc.name()), e))
}

/// A scalar string attribute.
pub fn string(file: &Path, loc: &Location, name: &str, value: &str) -> Result<(), ExportError> {
    let what = format!("{}@{name}", loc.name());
    let v = vlen(file, &what, value)?;
    loc.new_attr::<VarLenUnicode>().create(name).and_then(|a| a.write_scalar(&v)).map_err(|e| h5err(file, &what, e))
}

/// A 1-D string-array attribute (`channel_names`, `phase_names`), as h5py's
/// `string_dtype("utf-8")` arrays.
pub fn strings<S: AsRef<str>>(file: &Path, loc: &Location, name: &str, values: &[S]) -> Result<(), ExportError> {
    let what = format!("{}@{name}", loc.name());
    let v: Vec<VarLenUnicode> = values.iter().map(|s| vlen(file, &what, s.as_ref())).collect::<Result<_, _>>()?;
    loc.new_attr::<VarLenUnicode>()
        .shape(v.len())
        .create(name)
        .and_then(|a| a.write(&Array1::from(v)))
        .map_err(|e| h5err(file, &what, e))
}
