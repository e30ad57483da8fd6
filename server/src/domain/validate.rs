//! Field validation shared by the API and the command line. Each failure names its field.

use std::fmt;

/// A field that failed validation, with a message a user can act on.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct FieldError {
    /// The field's name as it appears in the request (`username`, `segments[2].end_frame`, …).
    pub field: std::borrow::Cow<'static, str>,
    /// What is wrong with it.
    pub message: String,
}

impl FieldError {
    /// A new error for `field`.
    pub fn new(field: &'static str, message: impl Into<String>) -> Self {
        FieldError { field: field.into(), message: message.into() }
    }
}

impl fmt::Display for FieldError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}: {}", self.field, self.message)
    }
}

impl std::error::Error for FieldError {}

/// Usernames: 1–64 characters of ASCII letters, digits, `.`, `_`, `-`, starting with a letter
/// or digit. Kept narrow so a name is safe in URLs, logs and shell commands.
pub fn validate_username(name: &str) -> Result<(), FieldError> {
    let ok_char = |c: char| c.is_ascii_alphanumeric() || matches!(c, '.' | '_' | '-');
    if name.is_empty() || name.len() > 64 {
        return Err(FieldError::new("username", "must be 1 to 64 characters"));
    }
    if !name.chars().all(ok_char) || !name.starts_with(|c: char| c.is_ascii_alphanumeric()) {
        return Err(FieldError::new(
            "username",
            "may contain only letters, digits, '.', '_' and '-', and must start with a letter or digit",
        ));
    }
    Ok(())
}

/// Passwords: at least 12 characters (ASVS 2.1.1), at most 1024 so hashing stays bounded
/// (characters, as the OpenAPI document's `maxLength` counts them).
pub fn validate_password(password: &str) -> Result<(), FieldError> {
    let n = password.chars().count();
    if n < 12 {
        return Err(FieldError::new("password", "must be at least 12 characters"));
    }
    if n > 1024 {
        return Err(FieldError::new("password", "must be at most 1024 characters"));
    }
    Ok(())
}

/// Project names ([`super::text::PROJECT_NAME`]): 1–100 characters, not blank, no control
/// characters.
pub fn validate_project_name(name: &str) -> Result<(), FieldError> {
    super::text::PROJECT_NAME.check(name).map(drop)
}

/// Batch names ([`super::text::BATCH_NAME`]): 1–100 characters, not blank, no control
/// characters. Stored trimmed.
pub fn validate_batch_name(batch: &str) -> Result<(), FieldError> {
    super::text::BATCH_NAME.check(batch).map(drop)
}

/// A batch name as given by the API or `cairn ingest --batch`, checked and trimmed: the form
/// it is stored in.
pub fn batch_name(batch: &str) -> Result<String, FieldError> {
    validate_batch_name(batch)?;
    Ok(batch.trim().to_owned())
}

/// Bounds of an ALOHA file's row interval (`dt`), seconds. The lower bound keeps the interval
/// at least a whole nanosecond (timelines are integer nanoseconds); the upper bound is far
/// beyond any recorder and keeps `rows × dt` well inside `i64` nanoseconds.
pub const ROW_INTERVAL_SECS: std::ops::Range<f64> = 1e-6..10.0;

/// The row interval of an ALOHA file (`dt`, seconds between rows), from the API's upload
/// form, its import body or `cairn ingest --dt`: finite, at least 1 µs, below 10 s.
pub fn validate_row_interval(dt_secs: f64) -> Result<(), FieldError> {
    if ROW_INTERVAL_SECS.contains(&dt_secs) {
        Ok(())
    } else {
        Err(FieldError::new(
            "dt",
            format!("must be a number of seconds from 0.000001 up to (not including) 10, got {dt_secs:?}"),
        ))
    }
}

/// [`validate_row_interval`] of a text value (a form field, a command-line argument).
pub fn parse_row_interval(text: &str) -> Result<f64, FieldError> {
    let dt_secs = text.trim().parse::<f64>().map_err(|_| FieldError::new("dt", format!("{text:?} is not a number")))?;
    validate_row_interval(dt_secs)?;
    Ok(dt_secs)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn batch_names() {
        assert!(validate_batch_name("day 3").is_ok());
        assert!(validate_batch_name(&"b".repeat(100)).is_ok());
        assert!(validate_batch_name("   ").is_err());
        assert!(validate_batch_name(&"b".repeat(101)).is_err());
        let err = validate_batch_name("a\nb").expect_err("control character");
        assert_eq!(err.field, "batch");
    }

    #[test]
    fn trimmed_batch_names() {
        assert_eq!(batch_name("  day 3 ").as_deref(), Ok("day 3"));
        assert!(batch_name("").is_err());
    }

    #[test]
    fn row_intervals() {
        assert_eq!(parse_row_interval(" 0.02 "), Ok(0.02));
        assert!(parse_row_interval("0.000001").is_ok());
        for bad in ["0", "-0.02", "1e-7", "10", "1e300", "nan", "NaN", "inf", "-inf", "", "fast"] {
            let err = parse_row_interval(bad).expect_err(bad);
            assert_eq!(err.field, "dt", "{bad}");
        }
        assert!(parse_row_interval("nan").expect_err("nan").message.contains("got NaN"));
        assert!(parse_row_interval("fast").expect_err("text").message.contains("is not a number"));
    }

    #[test]
    fn usernames() {
        assert!(validate_username("ann.lee-2").is_ok());
        assert!(validate_username("").is_err());
        assert!(validate_username("-x").is_err());
        assert!(validate_username("a b").is_err());
        assert!(validate_username("<script>").is_err());
        assert!(validate_username(&"a".repeat(65)).is_err());
    }

    #[test]
    fn passwords() {
        assert!(validate_password("correct horse").is_ok());
        assert_eq!(validate_password("short").map_err(|e| e.field), Err("password".into()));
        assert!(validate_password(&"x".repeat(1025)).is_err());
        assert!(validate_password(&"é".repeat(1024)).is_ok());
    }

    #[test]
    fn project_names() {
        assert!(validate_project_name("Kitchen pick-place").is_ok());
        assert!(validate_project_name("   ").is_err());
        assert!(validate_project_name("a\u{7}b").is_err());
    }
}
