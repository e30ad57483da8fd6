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

/// An integer column that may be NULL, as JSON text (`null` when it is).
pub fn nullable(column: &str) -> String {
    format!("coalesce(cast({column} as text), 'null')")
}

impl Store {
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
        assert_eq!(nullable("n.v"), "coalesce(cast(n.v as text), 'null')");
    }
}
