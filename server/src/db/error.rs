//! The store's one error type.

/// What can go wrong in the store. The HTTP layer maps these to statuses in one place.
#[derive(Debug, thiserror::Error)]
pub enum StoreError {
    /// The row asked for does not exist.
    #[error("not found")]
    NotFound,
    /// A uniqueness rule was broken; the message says which value clashed (callers name it
    /// with [`ConflictExt::on_conflict`]; the database's own wording is never passed on).
    #[error("conflict: {0}")]
    Conflict(String),
    /// A stored value that the code cannot read (a corrupt or foreign row).
    #[error("corrupt row: {0}")]
    Corrupt(String),
    /// Anything else: connection loss, I/O, a migration failure.
    #[error(transparent)]
    Other(anyhow::Error),
}

impl From<sqlx::Error> for StoreError {
    fn from(e: sqlx::Error) -> Self {
        match e {
            sqlx::Error::RowNotFound => StoreError::NotFound,
            // The database's wording names constraints and columns: logged, never shown.
            sqlx::Error::Database(ref db) if db.is_unique_violation() => {
                tracing::debug!(constraint = db.constraint(), message = db.message(), "unique violation");
                StoreError::Conflict("a conflicting record exists already".into())
            }
            other => StoreError::Other(other.into()),
        }
    }
}

impl From<sqlx::migrate::MigrateError> for StoreError {
    fn from(e: sqlx::migrate::MigrateError) -> Self {
        StoreError::Other(e.into())
    }
}

/// Maps a unique violation to a conflict with a message of the caller's choosing.
pub(crate) trait ConflictExt<T> {
    /// Replaces the database's wording of a unique violation with `msg`.
    fn on_conflict(self, msg: impl FnOnce() -> String) -> Result<T, StoreError>;
}

impl<T> ConflictExt<T> for Result<T, sqlx::Error> {
    fn on_conflict(self, msg: impl FnOnce() -> String) -> Result<T, StoreError> {
        self.map_err(|e| match StoreError::from(e) {
            StoreError::Conflict(_) => StoreError::Conflict(msg()),
            other => other,
        })
    }
}
