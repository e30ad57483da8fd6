//! Who is making a request, once authenticated: the user and how they proved it. The HTTP
//! extractors that produce it are in `http/extract.rs`.

use crate::domain::User;

/// How the request proved who it is.
#[derive(Clone, Debug)]
pub enum AuthMethod {
    /// A browser session; holds the stored hash of its id.
    Session {
        /// SHA-256 of the session id.
        id_hash: String,
    },
    /// An API token (`Authorization: Bearer cairn_…`).
    Token {
        /// The token's database id.
        id: i64,
    },
}

/// The authenticated user of an API request; a request without valid credentials is refused
/// with 401 before the handler runs.
#[derive(Clone, Debug)]
pub struct CurrentUser {
    pub user: User,
    /// How they authenticated.
    pub method: AuthMethod,
}
