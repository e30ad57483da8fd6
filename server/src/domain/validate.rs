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

/// Passwords: at least 12 characters (ASVS 2.1.1), at most 1024 bytes so hashing stays bounded.
pub fn validate_password(password: &str) -> Result<(), FieldError> {
    if password.chars().count() < 12 {
        return Err(FieldError::new("password", "must be at least 12 characters"));
    }
    if password.len() > 1024 {
        return Err(FieldError::new("password", "must be at most 1024 bytes"));
    }
    Ok(())
}

/// Project names: 1–100 characters after trimming, no control characters.
pub fn validate_project_name(name: &str) -> Result<(), FieldError> {
    let trimmed = name.trim();
    if trimmed.is_empty() || trimmed.chars().count() > 100 {
        return Err(FieldError::new("name", "must be 1 to 100 characters"));
    }
    if trimmed.chars().any(char::is_control) {
        return Err(FieldError::new("name", "must not contain control characters"));
    }
    Ok(())
}

/// Batch names: 1–100 characters, not only whitespace, no control characters. Stored trimmed.
pub fn validate_batch_name(batch: &str) -> Result<(), FieldError> {
    if batch.trim().is_empty() || batch.chars().count() > 100 || batch.chars().any(char::is_control) {
        return Err(FieldError::new("batch", "must be 1 to 100 characters without control characters"));
    }
    Ok(())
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
    }

    #[test]
    fn project_names() {
        assert!(validate_project_name("Kitchen pick-place").is_ok());
        assert!(validate_project_name("   ").is_err());
        assert!(validate_project_name("a\u{7}b").is_err());
    }
}
