//! Blocking work (file reads) off the async runtime, with its failure mapped once.

use crate::error::Error;

/// Runs `f` on the blocking pool. A failure of `f`, or a panic in it, is an internal error
/// (logged, never shown to the client).
pub async fn blocking<T, E>(f: impl FnOnce() -> Result<T, E> + Send + 'static) -> Result<T, Error>
where
    T: Send + 'static,
    E: Into<anyhow::Error> + Send + 'static,
{
    match tokio::task::spawn_blocking(f).await {
        Ok(Ok(v)) => Ok(v),
        Ok(Err(e)) => Err(Error::Internal(e.into())),
        Err(e) => Err(Error::Internal(e.into())),
    }
}
