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
//! - [`backup`]: `cairn backup` / `cairn restore` (database snapshot, media, a hashed manifest);
//!   [`fsck`]: the media folder checked against the database.
//! - [`workflow`]: the one service layer. Every state-changing operation (submit, next,
//!   reconcile, save a protocol, import pre-labels, manage projects and accounts) and every
//!   cross-table read (the agreement report, the reconciliation queue) is a function here that
//!   checks [`authz`] itself; the API, the pages and the CLI call it.
//! - [`error`]: the application's one error type; `http/error.rs` maps it to responses.
//! - [`metrics`]: this process's request metrics; [`deliveries`]: which frames it sent to whom
//!   (the evidence behind the view-coverage gate).
//! - [`domain`]: plain types and rules (roles, task types, validation) with no I/O.

pub mod auth;
pub mod authz;
pub mod backup;
pub mod bench;
pub mod cli;
pub mod clock;
pub mod config;
pub mod db;
pub mod deliveries;
pub mod demo;
pub mod domain;
pub mod error;
pub mod export;
pub mod fsck;
pub mod http;
pub mod ingest;
pub mod media;
pub mod metrics;
pub mod serve;
pub mod state;
pub mod workflow;
