//! Cairn: a web annotation server for robot demonstration episodes.
//!
//! The crate is a library with a thin binary (`main.rs`). The modules follow the layers of the
//! server from the outside in:
//!
//! - [`cli`]: the `cairn` command line (clap), one function per subcommand.
//! - [`config`]: settings from flags, environment and an optional TOML file.
//! - [`http`]: the axum router: JSON API under `/api/v1`, server-rendered pages, static assets,
//!   middleware (tracing, metrics, security headers, CSRF, body limits) and the one error type
//!   that maps every failure to a response.
//! - [`auth`]: passwords, sessions, API tokens, login rate limiting.
//! - [`authz`]: the one place where access to a project is decided.
//! - [`db`]: the store, one SQL text run on SQLite or PostgreSQL.
//! - [`ops`]: the operations the API, the pages and the CLI share (create a project, add a
//!   member, change a password), each checked by [`authz`] and validated by [`domain`].
//! - [`workflow`]: tier-1 routing, batch halts and agreement history, between handlers and store.
//! - [`domain`]: plain types and rules (roles, task types, validation) with no I/O.

pub mod auth;
pub mod authz;
pub mod bench;
pub mod cli;
pub mod clock;
pub mod config;
pub mod db;
pub mod demo;
pub mod domain;
pub mod export;
pub mod http;
pub mod ingest;
pub mod media;
pub mod ops;
pub mod serve;
pub mod state;
pub mod workflow;
