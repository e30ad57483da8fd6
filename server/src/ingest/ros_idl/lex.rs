//! The tokens of a `ros2idl` schema, each with its line: names, integers, string literals and
//! punctuation. Comments, preprocessor lines (`#include`) and rosbag2's delimiter lines (a line
//! of `=`, an `IDL: pkg/msg/Type` line) are not tokens.

/// One token.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Tok {
    /// An identifier or keyword.
    Word(String),
    /// A non-negative integer literal (decimal, hex or octal).
    Int(u64),
    /// Any other literal (a string, a character, a floating-point number): never needed.
    Lit,
    /// Punctuation: `::` or one character.
    Punct(&'static str),
}

impl std::fmt::Display for Tok {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Tok::Word(w) => write!(f, "`{w}`"),
            Tok::Int(n) => write!(f, "{n}"),
            Tok::Lit => f.write_str("a literal"),
            Tok::Punct(p) => write!(f, "`{p}`"),
        }
    }
}

const PUNCT: [&str; 22] =
    ["{", "}", "(", ")", "[", "]", "<", ">", ",", ";", ":", "@", "=", "-", "+", "*", "/", "|", "&", "^", "~", "%"];

/// Whether a whole line is not IDL: a delimiter, an `IDL:` header or a preprocessor line.
fn skipped_line(line: &str) -> bool {
    let t = line.trim();
    (t.len() >= 3 && t.bytes().all(|b| b == b'=')) || t.starts_with("IDL:") || t.starts_with('#')
}

/// The tokens of `text`, or where it cannot be read.
pub fn lex(text: &str) -> Result<Vec<(Tok, usize)>, String> {
    let mut out = Vec::new();
    let mut in_comment = false;
    for (i, line) in text.lines().enumerate() {
        let n = i + 1;
        if !in_comment && skipped_line(line) {
            continue;
        }
        let b = line.as_bytes();
        let mut k = 0;
        while k < b.len() {
            if in_comment {
                match line[k..].find("*/") {
                    Some(e) => {
                        k += e + 2;
                        in_comment = false;
                        continue;
                    }
                    None => break,
                }
            }
            let c = b[k];
            match c {
                _ if c.is_ascii_whitespace() => k += 1,
                b'/' if b.get(k + 1) == Some(&b'/') => break,
                b'/' if b.get(k + 1) == Some(&b'*') => {
                    in_comment = true;
                    k += 2;
                }
                b'"' | b'\'' => {
                    k += 1;
                    loop {
                        match b.get(k) {
                            None => return Err(format!("line {n}: a literal is not closed on its line")),
                            Some(b'\\') => k += 2,
                            Some(q) if *q == c => {
                                k += 1;
                                break;
                            }
                            Some(_) => k += 1,
                        }
                    }
                    out.push((Tok::Lit, n));
                }
                b'0'..=b'9' => {
                    let start = k;
                    while k < b.len() && (b[k].is_ascii_alphanumeric() || b[k] == b'.' || b[k] == b'_') {
                        // An exponent's sign belongs to the number (`1e-3`).
                        if matches!(b[k], b'e' | b'E') && matches!(b.get(k + 1), Some(b'-' | b'+')) {
                            k += 1;
                        }
                        k += 1;
                    }
                    let s = &line[start..k];
                    let int = if let Some(h) = s.strip_prefix("0x").or_else(|| s.strip_prefix("0X")) {
                        u64::from_str_radix(h, 16).ok()
                    } else if s.len() > 1 && s.starts_with('0') && s.bytes().all(|d| d.is_ascii_digit()) {
                        u64::from_str_radix(&s[1..], 8).ok()
                    } else {
                        s.parse().ok()
                    };
                    out.push((int.map_or(Tok::Lit, Tok::Int), n));
                }
                _ if c.is_ascii_alphabetic() || c == b'_' => {
                    let start = k;
                    while k < b.len() && (b[k].is_ascii_alphanumeric() || b[k] == b'_') {
                        k += 1;
                    }
                    out.push((Tok::Word(line[start..k].to_owned()), n));
                }
                b':' if b.get(k + 1) == Some(&b':') => {
                    out.push((Tok::Punct("::"), n));
                    k += 2;
                }
                _ => {
                    let Some(p) = PUNCT.iter().find(|p| p.as_bytes()[0] == c) else {
                        let ch = line[k..].chars().next().unwrap_or('?');
                        return Err(format!("line {n} ({:?}): the character {ch:?} is not IDL", line.trim()));
                    };
                    out.push((Tok::Punct(p), n));
                    k += 1;
                }
            }
        }
    }
    if in_comment {
        return Err("a /* comment is not closed".into());
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tokens_skip_comments_includes_and_delimiters() {
        let text = "====\nIDL: a/msg/B\n#include \"x.idl\"\n/* c\n c */ module a { // x\n  const double K = 1.5e-3;\n  sequence<float, 0x10> v; @verbatim (text=\"a;b\") };";
        let toks: Vec<Tok> = lex(text).expect("lex").into_iter().map(|t| t.0).collect();
        let w = |s: &str| Tok::Word(s.into());
        assert_eq!(toks[..4], [w("module"), w("a"), Tok::Punct("{"), w("const")]);
        assert!(toks.contains(&Tok::Int(16)) && toks.contains(&Tok::Lit));
        assert_eq!(lex("a\n  b").expect("lex")[1], (w("b"), 2), "tokens know their line");
        assert!(lex("struct $").expect_err("bad").contains("line 1"));
        assert!(lex("/* open").is_err());
    }
}
