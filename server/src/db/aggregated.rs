//! Reads of many small rows as one: a batch's annotations come back as a single JSON array
//! built by the database, decoded in one `serde_json` pass.
//!
//! Why: the reads that take a whole batch (agreement after every accepted submit, export
//! readiness and final labels) are dominated by per-row costs in the driver, not by the
//! database: for 100 000 annotations (`cairn bench export-jsonl`, 2-core VM) the nine-column row
//! read took 0.8–1.0 s before any JSON was decoded, the same records aggregated into one row
//! 0.13 s. The aggregate is plain text concatenation, so the stored records (JSON written by
//! Cairn) are embedded as they are and parsed once, and numbers are written by the database.
//! Integers, NULL and stored JSON go in as they are; text columns go in through
//! [`Store::quoted`], which has the database write them as JSON strings.

use super::{Backend, Store, StoreError, with_pool};
use serde::de::DeserializeOwned;

/// One element of an aggregated row: `[a, b, …]` from integer and JSON expressions. A NULL
/// integer must be wrapped in [`nullable`].
pub fn element(parts: &[&str]) -> String {
    format!("'[' || {} || ']'", parts.join(" || ',' || "))
}

impl Store {
    /// One element of an aggregated row built by the database's JSON array function:
    /// `scalars` are integer or text columns or expressions (NULL becomes `null`, text is
    /// escaped by the database), then `json`, a column holding JSON text, embedded as stored.
    ///
    /// Why not [`element`]: every `||` copies the element built so far, so a row of 18 parts
    /// costs 35 copies; `json_array` writes it once. Measured on 50 000 episode rows (2-core
    /// VM, `docs/benchmarks.md`): 0.12–0.25 s against 0.5–0.7 s. The stored document is spliced
    /// in after the array's closing bracket is dropped: embedding it with `json()` would parse
    /// it again, which cost more than the rest of the row.
    pub fn json_row(&self, scalars: &[&str], json: Option<&str>) -> String {
        debug_assert!(!scalars.is_empty(), "a JSON row needs a scalar before its document");
        let array = match self.backend {
            Backend::Sqlite(_) => format!("json_array({})", scalars.join(", ")),
            Backend::Postgres(_) => format!("json_build_array({})::text", scalars.join(", ")),
        };
        match json {
            Some(column) => format!("rtrim({array}, ']') || ',' || {column} || ']'"),
            None => array,
        }
    }

    /// A text column (possibly NULL) as a JSON string (`null` when it is), escaped by the
    /// database: SQLite's `json_quote`, PostgreSQL's `to_json`.
    pub fn quoted(&self, column: &str) -> String {
        match self.backend {
            Backend::Sqlite(_) => format!("json_quote({column})"),
            Backend::Postgres(_) => format!("coalesce(to_json({column})::text, 'null')"),
        }
    }

    /// Runs `select <aggregate of element> <from_where>` with `$1 = id` and decodes the JSON
    /// array into `T`s (tuples decode from arrays). No rows: an empty list. The order of the
    /// elements is the database's: callers sort.
    pub(crate) async fn aggregated<T: DeserializeOwned>(
        &self,
        element: &str,
        from_where: &str,
        id: i64,
        what: &str,
    ) -> Result<Vec<T>, StoreError> {
        let agg = match self.backend {
            Backend::Sqlite(_) => format!("group_concat({element}, ',')"),
            Backend::Postgres(_) => format!("string_agg({element}, ',')"),
        };
        let sql = format!("select '[' || {agg} || ']' {from_where}");
        let text: Option<String> = with_pool!(self, |pool| sqlx::query_scalar(&sql).bind(id).fetch_one(pool).await?);
        match text {
            None => Ok(Vec::new()),
            Some(t) => serde_json::from_str(&t).map_err(|e| StoreError::Corrupt(format!("{what} {id}: {e}"))),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn elements_are_bracketed_comma_separated_parts() {
        assert_eq!(element(&["e.id", "n.record"]), "'[' || e.id || ',' || n.record || ']'");
    }
}
