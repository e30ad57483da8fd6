//! Authentication: who is making this request.
//!
//! - [`password`]: Argon2id hashing at the OWASP/ASVS parameters, off the async runtime.
//! - [`secret`]: random session ids and API tokens, and the SHA-256 under which they are stored.
//! - [`session`]: the session cookie and the expiry rules.
//! - [`extract`]: the extractors handlers use ([`CurrentUser`] for the API, [`PageUser`] for
//!   pages), which accept a bearer token or a session cookie.
//! - [`login`]: checking credentials with per-account and per-address rate limits.
//! - [`csrf`]: the Origin check on state-changing cookie requests.

pub mod csrf;
pub mod extract;
pub mod login;
pub mod password;
pub mod secret;
pub mod session;

pub use extract::{AuthMethod, CurrentUser, PageUser};
