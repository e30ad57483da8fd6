//! Authentication: who is making this request. Pure rules and operations; reading credentials
//! from a request (extractors, the CSRF check) lives in `http/`.
//!
//! - [`password`]: Argon2id hashing at the OWASP/ASVS parameters, off the async runtime.
//! - [`secret`]: random session ids and API tokens, and the SHA-256 under which they are stored.
//! - [`session`]: the session cookie and the expiry rules.
//! - [`user`]: who is calling ([`CurrentUser`]) and how they authenticated.
//! - [`login`]: checking credentials with per-account and per-address rate limits.

pub mod login;
pub mod password;
pub mod secret;
pub mod session;
pub mod user;

pub use user::{AuthMethod, CurrentUser};
