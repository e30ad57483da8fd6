//! Free-text fields (names, labels, notes): one rule per field, checked here and stated in the
//! OpenAPI document by the same numbers and patterns, so that a value the document allows is
//! one the server accepts and the other way round (`docs/api.md`, schemathesis in CI).
//!
//! Lengths count characters (Unicode scalar values, as JSON Schema's `maxLength` does) of the
//! value as sent; the value is stored trimmed. "Blank" means only the whitespace of Rust's
//! [`char::is_whitespace`], and "control characters" are [`char::is_control`] (C0, DEL, C1):
//! the patterns below spell out those exact sets rather than `\s`, which means different
//! things in the ECMAScript regular expressions of JSON Schema and in Python's.

use super::FieldError;

/// A single-line text field's pattern: no control character, and (when required) at least one
/// character that is not whitespace. `\u0085` is both a control and whitespace, so the second
/// class leaves it out by excluding the controls.
pub const LINE_PATTERN: &str = r"^[^\u0000-\u001f\u007f-\u009f]*$";
/// [`LINE_PATTERN`] for a required field: also one character that is not whitespace.
pub const REQUIRED_LINE_PATTERN: &str = r"^[^\u0000-\u001f\u007f-\u009f]*[^\u0000-\u0020\u007f-\u00a0\u1680\u2000-\u200a\u2028\u2029\u202f\u205f\u3000][^\u0000-\u001f\u007f-\u009f]*$";
/// A required multi-line text (a note): one character that is not whitespace; anything else.
pub const REQUIRED_TEXT_PATTERN: &str =
    r"[^\u0009-\u000d\u0020\u0085\u00a0\u1680\u2000-\u200a\u2028\u2029\u202f\u205f\u3000]";

/// The rule of one text field.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct TextRule {
    /// The field's name in requests.
    pub field: &'static str,
    /// At most this many characters.
    pub max_chars: usize,
    /// It must not be blank.
    pub required: bool,
    /// One line: no control characters (tabs and line breaks included).
    pub single_line: bool,
    /// Said to the user when the value breaks the rule.
    pub message: &'static str,
}

/// Project names.
pub const PROJECT_NAME: TextRule = TextRule {
    field: "name",
    max_chars: 100,
    required: true,
    single_line: true,
    message: "must be 1 to 100 characters, not blank, without control characters",
};
/// Batch names.
pub const BATCH_NAME: TextRule = TextRule {
    field: "batch",
    max_chars: 100,
    required: true,
    single_line: true,
    message: "must be 1 to 100 characters, not blank, without control characters",
};
/// API token labels (may be empty).
pub const TOKEN_LABEL: TextRule = TextRule {
    field: "label",
    max_chars: 100,
    required: false,
    single_line: true,
    message: "must be at most 100 characters, without control characters",
};
/// The name of an automation that imports pre-labels.
pub const PRELABEL_SOURCE: TextRule = TextRule {
    field: "source",
    max_chars: 100,
    required: true,
    single_line: true,
    message: "name the automation: 1 to 100 characters, not blank, without control characters",
};
/// An edge-case note on a protocol version.
pub const PROTOCOL_NOTE: TextRule = TextRule {
    field: "text",
    max_chars: 4000,
    required: true,
    single_line: false,
    message: "must be 1 to 4000 characters, not blank",
};
/// What a protocol revision changed, when a halted batch is re-opened.
pub const REOPEN_NOTE: TextRule = TextRule {
    field: "note",
    max_chars: 4000,
    required: true,
    single_line: false,
    message: "say what the protocol revision changed: 1 to 4000 characters, not blank",
};

/// What a reviewer asks of the annotator they send an annotation back to.
pub const SEND_BACK_COMMENT: TextRule = TextRule {
    field: "comment",
    max_chars: 2000,
    required: true,
    single_line: false,
    message: "say what to look at again: 1 to 2000 characters, not blank",
};

/// Why an annotator skips an episode.
pub const SKIP_REASON: TextRule = TextRule {
    field: "reason",
    max_chars: 1000,
    required: true,
    single_line: false,
    message: "say why the episode cannot be labelled: 1 to 1000 characters, not blank",
};

/// Why a lead excludes episodes (batch review).
pub const EXCLUDE_REASON: TextRule = TextRule {
    field: "reason",
    max_chars: 1000,
    required: true,
    single_line: false,
    message: "say why the episodes are excluded: 1 to 1000 characters, not blank",
};

impl TextRule {
    /// Checks `value` as sent; returns it trimmed (the form it is stored in).
    pub fn check<'a>(&self, value: &'a str) -> Result<&'a str, FieldError> {
        let trimmed = value.trim();
        let ok = value.chars().count() <= self.max_chars
            && !(self.required && trimmed.is_empty())
            && !(self.single_line && value.chars().any(char::is_control));
        if ok { Ok(trimmed) } else { Err(FieldError::new(self.field, self.message)) }
    }

    /// The OpenAPI pattern that states the same rule (lengths are stated apart).
    pub fn pattern(&self) -> &'static str {
        match (self.single_line, self.required) {
            (true, true) => REQUIRED_LINE_PATTERN,
            (true, false) => LINE_PATTERN,
            (false, _) => REQUIRED_TEXT_PATTERN,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The server's check and the document's pattern agree on every character class that
    /// matters: each whitespace and control character alone, between letters, and beside
    /// ordinary text, for every rule.
    #[test]
    fn patterns_state_exactly_what_the_check_accepts() {
        let mut samples: Vec<String> =
            vec![String::new(), "a".into(), "day 3".into(), " padded ".into(), "é✓漢".into()];
        for c in (0u32..0x3001).chain([0xfeff, 0x180e, 0x200b]).filter_map(char::from_u32) {
            if c.is_whitespace() || c.is_control() || c == '\u{feff}' || c == '\u{180e}' || c == '\u{200b}' {
                samples.extend([c.to_string(), format!("a{c}b"), format!("{c}{c}"), format!("x{c}")]);
            }
        }
        for rule in [PROJECT_NAME, TOKEN_LABEL, PROTOCOL_NOTE] {
            let re = regex::Regex::new(rule.pattern()).expect("pattern compiles");
            for s in &samples {
                assert_eq!(rule.check(s).is_ok(), re.is_match(s), "{} on {s:?}", rule.field);
            }
        }
    }

    #[test]
    fn lengths_count_characters_as_sent_and_values_come_back_trimmed() {
        assert_eq!(PROJECT_NAME.check("  Kitchen  "), Ok("Kitchen"));
        assert!(PROJECT_NAME.check(&"é".repeat(100)).is_ok());
        assert!(PROJECT_NAME.check(&"é".repeat(101)).is_err());
        assert!(PROJECT_NAME.check(&format!(" {}", "a".repeat(100))).is_err());
        assert_eq!(TOKEN_LABEL.check("  "), Ok(""));
        assert_eq!(PROTOCOL_NOTE.check("line one\nline two").map(str::len), Ok(17));
        assert_eq!(REOPEN_NOTE.check(" \n\t ").map_err(|e| e.field), Err("note".into()));
    }
}
