//! Where the login page may send a user afterwards: `?next=` checked against open redirects.
//!
//! Browsers are lenient with `Location`: they drop tabs and newlines anywhere, strip leading
//! control characters and spaces, treat `\` as `/`, and read `//host` as another site. So a
//! `next` is accepted only when it is plainly a path on this site, both as given and after
//! one more round of percent-decoding (a second decoder, in a proxy or a client library,
//! must not be able to turn it into something else). Everything else becomes the fallback.

/// Where a refused `next` goes instead.
pub const FALLBACK: &str = "/projects";

/// `next` if it is a path on this site, else [`FALLBACK`]: an open redirect would let a
/// phishing link bounce users to another site after they log in.
///
/// Accepted: printable ASCII only (no control characters, no whitespace of any script, no
/// backslash), starting with exactly one `/` (not `//`, not `/\`), no `://`, and the path
/// part the same again after decoding `%XX` escapes once (a malformed escape is refused). The login page
/// itself is refused so a user does not loop back to it.
pub fn safe_next(next: &str) -> &str {
    // The query and fragment are never decoded into the path, so only the path is checked
    // again decoded: `?batch=day%203` stays acceptable.
    let path = next.split(['?', '#']).next().unwrap_or_default();
    let accepted = plain_local_path(next) && percent_decode(path).is_some_and(|decoded| plain_local_path(&decoded));
    if accepted && next != "/login" && !next.starts_with("/login?") { next } else { FALLBACK }
}

fn plain_local_path(path: &str) -> bool {
    path.starts_with('/')
        && !path.starts_with("//")
        && path.bytes().all(|b| b.is_ascii_graphic() && b != b'\\')
        && !path.contains("://")
}

/// `%XX` escapes decoded once; `None` when an escape is malformed or the result is not UTF-8.
fn percent_decode(s: &str) -> Option<String> {
    let bytes = s.as_bytes();
    let mut out = Vec::with_capacity(bytes.len());
    let mut i = 0;
    while i < bytes.len() {
        if bytes[i] == b'%' {
            let hex = bytes.get(i + 1..i + 3)?;
            let value = u8::from_str_radix(std::str::from_utf8(hex).ok()?, 16).ok()?;
            out.push(value);
            i += 3;
        } else {
            out.push(bytes[i]);
            i += 1;
        }
    }
    String::from_utf8(out).ok()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn local_paths_pass() {
        for ok in [
            "/projects/3",
            "/account",
            "/projects/7?x=1",
            "/annotate/4#t=2",
            "/projects/%33",
            "/projects/2/dashboard?batch=day%203",
            "/",
        ] {
            assert_eq!(safe_next(ok), ok);
        }
    }

    #[test]
    fn the_usual_bypasses_fall_back() {
        let bypasses = [
            "",
            "projects",
            "//evil.example",
            "///evil.example",
            "/\\evil.example",
            "\\\\evil.example",
            "/\t/evil.example",
            "/\n/evil.example",
            "/\r\n/evil.example",
            "\t//evil.example",
            " /evil",
            "/%09/evil.example",
            "/%0a/evil.example",
            "/%2F/evil.example",
            "/%2f%2fevil.example",
            "%2F%2Fevil.example",
            "/%5Cevil.example",
            "/%5cevil.example",
            "/foo\\..\\evil",
            "https://evil.example",
            "https:evil.example",
            "javascript:alert(1)",
            "/x?u=javascript://%0aalert(1)",
            "/\u{a0}/evil.example",
            "/\u{3000}/evil.example",
            "/\u{2028}/evil.example",
            "/\u{200b}/evil.example",
            "/\u{7f}/evil.example",
            "/%",
            "/%zz",
            "/%ff",
            "/login",
            "/login?next=/x",
        ];
        for bad in bypasses {
            assert_eq!(safe_next(bad), FALLBACK, "{bad:?} must not be followed");
        }
    }
}
