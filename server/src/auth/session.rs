//! The session cookie and the rules for when a session has expired.

use crate::config::Config;
use axum::http::HeaderMap;
use axum::http::header::COOKIE;

/// Cookie name over plain HTTP (development, loopback).
pub const COOKIE_PLAIN: &str = "cairn_session";
/// Cookie name over HTTPS: the `__Host-` prefix makes the browser insist on `Secure`,
/// `Path=/` and no `Domain`, so a sibling subdomain cannot plant or shadow it.
pub const COOKIE_SECURE: &str = "__Host-cairn_session";

/// The cookie name in force for this configuration.
pub fn cookie_name(config: &Config) -> &'static str {
    if config.secure_cookies { COOKIE_SECURE } else { COOKIE_PLAIN }
}

/// The `Set-Cookie` value that hands a new session id to the browser.
pub fn set_cookie(config: &Config, session_id: &str) -> String {
    let secure = if config.secure_cookies { "; Secure" } else { "" };
    format!(
        "{}={session_id}; Path=/; HttpOnly; SameSite=Lax; Max-Age={}{secure}",
        cookie_name(config),
        config.session_absolute.as_secs()
    )
}

/// The `Set-Cookie` value that removes the session cookie.
pub fn clear_cookie(config: &Config) -> String {
    let secure = if config.secure_cookies { "; Secure" } else { "" };
    format!("{}=; Path=/; HttpOnly; SameSite=Lax; Max-Age=0{secure}", cookie_name(config))
}

/// The session id carried by the request's `Cookie` headers, if any.
pub fn session_id_from(headers: &HeaderMap, config: &Config) -> Option<String> {
    let name = cookie_name(config);
    headers
        .get_all(COOKIE)
        .iter()
        .filter_map(|v| v.to_str().ok())
        .flat_map(|v| v.split(';'))
        .filter_map(|pair| pair.trim().split_once('='))
        .find(|(k, _)| *k == name)
        .map(|(_, v)| v.to_owned())
        .filter(|v| v.len() == 32 && v.chars().all(|c| c.is_ascii_hexdigit()))
}

/// Whether a session created at `created_ms` and last used at `last_seen_ms` is still valid
/// at `now_ms` under the configured idle and absolute lifetimes.
pub fn is_live(config: &Config, created_ms: i64, last_seen_ms: i64, now_ms: i64) -> bool {
    let idle = i64::try_from(config.session_idle.as_millis()).unwrap_or(i64::MAX);
    let absolute = i64::try_from(config.session_absolute.as_millis()).unwrap_or(i64::MAX);
    now_ms - last_seen_ms < idle && now_ms - created_ms < absolute
}

/// How stale `last_seen_ms` may get before a request writes a fresh one. Saves a database
/// write on every request at the cost of a minute of idle-timeout precision.
pub const TOUCH_AFTER_MS: i64 = 60_000;

#[cfg(test)]
mod tests {
    use super::*;
    use axum::http::HeaderValue;

    fn config() -> Config {
        Config::for_database("/tmp".into(), "sqlite:///tmp/x.db".into())
    }

    #[test]
    fn expiry_idle_and_absolute() {
        let c = config();
        let hour = 3_600_000;
        assert!(is_live(&c, 0, 0, hour - 1));
        assert!(!is_live(&c, 0, 0, hour)); // idle 1 h
        assert!(is_live(&c, 0, 11 * hour, 11 * hour + 10));
        assert!(!is_live(&c, 0, 12 * hour - 5, 12 * hour)); // absolute 12 h
    }

    #[test]
    fn cookie_attributes() {
        let mut c = config();
        let v = set_cookie(&c, "ab");
        assert!(v.starts_with("cairn_session=ab; Path=/; HttpOnly; SameSite=Lax"));
        assert!(!v.contains("Secure"));
        c.secure_cookies = true;
        let v = set_cookie(&c, "ab");
        assert!(v.starts_with("__Host-cairn_session=ab;") && v.ends_with("; Secure"));
    }

    #[test]
    fn parses_only_well_formed_ids() {
        let c = config();
        let id = "0123456789abcdef0123456789abcdef";
        let mut h = HeaderMap::new();
        h.insert(COOKIE, HeaderValue::from_str(&format!("other=1; cairn_session={id}")).expect("hv"));
        assert_eq!(session_id_from(&h, &c).as_deref(), Some(id));
        h.insert(COOKIE, HeaderValue::from_static("cairn_session=' or 1=1"));
        assert_eq!(session_id_from(&h, &c), None);
    }
}
