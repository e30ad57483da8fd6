//! Settings: command-line flags and environment variables over an optional TOML file over
//! defaults. `cairn.example.toml` at the repository root documents every key.

use anyhow::{Context, bail};
use serde::Deserialize;
use std::net::SocketAddr;
use std::path::{Path, PathBuf};
use std::time::Duration;

/// The resolved configuration of one `cairn` process.
#[derive(Clone)]
pub struct Config {
    /// Folder for the SQLite database and (later) the media store.
    pub data_dir: PathBuf,
    /// `sqlite://…` or `postgres://…`.
    pub database_url: String,
    /// Address `cairn serve` listens on.
    pub listen: SocketAddr,
    /// Set when clients reach Cairn over HTTPS (directly or through a TLS proxy): cookies get
    /// `Secure` and the `__Host-` prefix.
    pub secure_cookies: bool,
    /// The origin browsers use (`https://cairn.example.org`). When set, state-changing cookie
    /// requests must carry exactly this `Origin`; when unset, the request's own `Host` is used.
    pub public_origin: Option<String>,
    /// Take the client address from `X-Forwarded-For` (only behind a proxy that sets it).
    pub trust_forwarded_for: bool,
    /// A session unused this long expires.
    pub session_idle: Duration,
    /// A session expires this long after login, however active.
    pub session_absolute: Duration,
    /// Failed logins allowed per account within `login_window`.
    pub login_failures_per_account: u32,
    /// Failed logins allowed per client address within `login_window`.
    pub login_failures_per_address: u32,
    /// The sliding window for login rate limiting.
    pub login_window: Duration,
    /// Largest request body accepted by JSON and form routes.
    pub max_body_bytes: usize,
    /// Time a client has to send a request's complete headers, counted from the connection's
    /// start or the end of the previous response (so it also ends idle keep-alive connections).
    pub http_header_read_timeout: Duration,
    /// A request body that sends nothing, or a response the client does not read, for this
    /// long ends the connection.
    pub http_idle_timeout: Duration,
    /// Connections served at once; further clients wait in the listen backlog.
    pub http_max_connections: usize,
    /// Connections in the database pool.
    pub db_max_connections: u32,
    /// Emit logs as JSON lines instead of text.
    pub log_json: bool,
    /// Server-side folders that `POST /api/v1/projects/{id}/import` may read from. Empty:
    /// import is disabled.
    pub import_roots: Vec<PathBuf>,
    /// Largest episode upload accepted, bytes.
    pub max_upload_bytes: u64,
    /// Limits of each parser process.
    pub ingest_limits: crate::ingest::child::Limits,
    /// The `cairn` binary the parser runs as (default: this process's executable).
    pub ingest_exe: Option<PathBuf>,
    /// Whether ALOHA JPEGs carry OpenCV's red/blue swap (true for ALOHA's own recorders).
    pub aloha_jpeg_bgr: bool,
    // --- Ingest limits and import roots (issue 15) ---
    /// Import files with more than one hard link (off: such a file may be a link to a file
    /// outside the import root).
    pub import_allow_hard_links: bool,
    /// Parser processes running at once in this process; further ingests queue.
    pub ingest_max_parsers: usize,
    /// How long submits the quality gates rejected are kept (`None`: forever). Only those of
    /// finished assignments are removed: the annotator still sees the reasons of the latest.
    pub rejected_submissions_retention: Option<Duration>,
    // --- Media beyond one disk (issue 14) ---
    /// Where committed media live: `None` for this machine's `<data-dir>/media` (the default),
    /// else an S3-compatible bucket that every instance reads.
    pub s3: Option<S3Settings>,
    /// Bytes of bucket media this process keeps in memory (0: every read goes to the bucket).
    pub media_cache_bytes: u64,
}

/// The bucket of `media_store = "s3"`. Credentials are not here: they come from the
/// environment (`AWS_ACCESS_KEY_ID`, `AWS_SECRET_ACCESS_KEY`, optionally `AWS_SESSION_TOKEN`)
/// when the store connects, and are never logged.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct S3Settings {
    /// `s3_endpoint`: the service's URL (`None`: AWS's own for the region).
    pub endpoint: Option<String>,
    /// `s3_bucket`.
    pub bucket: String,
    /// `s3_region`.
    pub region: String,
    /// `s3_prefix`: the folder of the bucket the media keys live under.
    pub prefix: String,
    /// `s3_allow_http`: plain HTTP to the endpoint (a loopback test server); HTTPS otherwise.
    pub allow_http: bool,
    /// `s3_sweep_grace_secs`: the start-up sweep leaves unreferenced objects younger than this
    /// alone (another instance may be between its upload and its row insert).
    pub sweep_grace: Duration,
}

impl std::fmt::Debug for Config {
    // Written by hand so a password inside the database URL never reaches a log.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Config")
            .field("data_dir", &self.data_dir)
            .field("database_url", &redact_url(&self.database_url))
            .field("listen", &self.listen)
            .field("secure_cookies", &self.secure_cookies)
            .field("public_origin", &self.public_origin)
            .field("trust_forwarded_for", &self.trust_forwarded_for)
            .field("session_idle", &self.session_idle)
            .field("session_absolute", &self.session_absolute)
            .field("max_body_bytes", &self.max_body_bytes)
            .field("http_header_read_timeout", &self.http_header_read_timeout)
            .field("http_idle_timeout", &self.http_idle_timeout)
            .field("http_max_connections", &self.http_max_connections)
            .field("import_roots", &self.import_roots)
            .field("max_upload_bytes", &self.max_upload_bytes)
            .field("ingest_limits", &self.ingest_limits)
            .field("aloha_jpeg_bgr", &self.aloha_jpeg_bgr)
            .field("import_allow_hard_links", &self.import_allow_hard_links)
            .field("ingest_max_parsers", &self.ingest_max_parsers)
            .field("rejected_submissions_retention", &self.rejected_submissions_retention)
            .field("s3", &self.s3)
            .field("media_cache_bytes", &self.media_cache_bytes)
            .finish_non_exhaustive()
    }
}

/// Replaces the password of `scheme://user:password@host` with `***`.
pub fn redact_url(url: &str) -> String {
    let Some((scheme, rest)) = url.split_once("://") else {
        return url.to_owned();
    };
    let Some((creds, host)) = rest.split_once('@') else {
        return url.to_owned();
    };
    match creds.split_once(':') {
        Some((user, _)) => format!("{scheme}://{user}:***@{host}"),
        None => url.to_owned(),
    }
}

/// The keys a TOML config file may hold; all optional, unknown keys refused.
#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FileConfig {
    /// See [`Config::data_dir`].
    pub data_dir: Option<PathBuf>,
    /// See [`Config::database_url`].
    pub database_url: Option<String>,
    /// See [`Config::listen`].
    pub listen: Option<SocketAddr>,
    /// See [`Config::secure_cookies`].
    pub secure_cookies: Option<bool>,
    /// See [`Config::public_origin`].
    pub public_origin: Option<String>,
    /// See [`Config::trust_forwarded_for`].
    pub trust_forwarded_for: Option<bool>,
    /// Seconds; see [`Config::session_idle`].
    pub session_idle_secs: Option<u64>,
    /// Seconds; see [`Config::session_absolute`].
    pub session_absolute_secs: Option<u64>,
    /// See [`Config::login_failures_per_account`].
    pub login_failures_per_account: Option<u32>,
    /// See [`Config::login_failures_per_address`].
    pub login_failures_per_address: Option<u32>,
    /// Seconds; see [`Config::login_window`].
    pub login_window_secs: Option<u64>,
    /// See [`Config::max_body_bytes`].
    pub max_body_bytes: Option<usize>,
    /// Seconds; see [`Config::http_header_read_timeout`].
    pub http_header_read_timeout_secs: Option<u64>,
    /// Seconds; see [`Config::http_idle_timeout`].
    pub http_idle_timeout_secs: Option<u64>,
    /// See [`Config::http_max_connections`].
    pub http_max_connections: Option<usize>,
    /// See [`Config::db_max_connections`].
    pub db_max_connections: Option<u32>,
    /// See [`Config::log_json`].
    pub log_json: Option<bool>,
    /// See [`Config::import_roots`].
    pub import_roots: Option<Vec<PathBuf>>,
    /// See [`Config::max_upload_bytes`].
    pub max_upload_bytes: Option<u64>,
    /// Address-space limit of a parser process, MiB.
    pub ingest_memory_mb: Option<u64>,
    /// CPU-time limit of a parser process, seconds.
    pub ingest_cpu_secs: Option<u64>,
    /// Wall-clock limit of a parser process, seconds.
    pub ingest_timeout_secs: Option<u64>,
    /// See [`Config::ingest_exe`].
    pub ingest_exe: Option<PathBuf>,
    /// See [`Config::aloha_jpeg_bgr`].
    pub aloha_jpeg_bgr: Option<bool>,
    // --- Ingest limits and import roots (issue 15) ---
    /// See [`Config::import_allow_hard_links`].
    pub import_allow_hard_links: Option<bool>,
    /// See [`Config::ingest_max_parsers`] (default: the number of cores).
    pub ingest_max_parsers: Option<usize>,
    /// Days rejected submits are kept (0: forever; default 365).
    pub rejected_submissions_keep_days: Option<u64>,
    /// The shortest time limit of a parse, seconds, whatever the file's size.
    pub ingest_min_timeout_secs: Option<u64>,
    /// Seconds of parse time allowed per GB of file, on top of the minimum (capped by
    /// `ingest_timeout_secs`).
    pub ingest_timeout_secs_per_gb: Option<u64>,
    /// Objects (groups and datasets) the audit of one file may visit.
    pub ingest_max_objects: Option<u64>,
    /// Links the audit of one file may follow.
    pub ingest_max_links: Option<u64>,
    // --- Media beyond one disk (issue 14) ---
    /// `"local"` (default) or `"s3"`.
    pub media_store: Option<String>,
    /// See [`Config::media_cache_bytes`].
    pub media_cache_bytes: Option<u64>,
    /// See [`S3Settings::endpoint`].
    pub s3_endpoint: Option<String>,
    /// See [`S3Settings::bucket`].
    pub s3_bucket: Option<String>,
    /// See [`S3Settings::region`] (default `us-east-1`).
    pub s3_region: Option<String>,
    /// See [`S3Settings::prefix`] (default `media`).
    pub s3_prefix: Option<String>,
    /// See [`S3Settings::allow_http`].
    pub s3_allow_http: Option<bool>,
    /// See [`S3Settings::sweep_grace`] (default 3600).
    pub s3_sweep_grace_secs: Option<u64>,
}

impl FileConfig {
    /// Reads and parses a TOML file; errors name the file and the offending key.
    pub fn load(path: &Path) -> anyhow::Result<Self> {
        let text = std::fs::read_to_string(path).with_context(|| format!("reading config file {}", path.display()))?;
        toml::from_str(&text).with_context(|| format!("parsing config file {}", path.display()))
    }
}

/// The bucket settings of `file`, `None` for the local media folder; errors name the key.
fn s3_settings(file: &FileConfig) -> anyhow::Result<Option<S3Settings>> {
    match file.media_store.as_deref().unwrap_or("local") {
        "local" => return Ok(None),
        "s3" => {}
        other => bail!("media_store must be \"local\" or \"s3\", got {other:?}"),
    }
    let bucket = file.s3_bucket.clone().filter(|b| !b.is_empty());
    let Some(bucket) = bucket else { bail!("media_store = \"s3\" needs s3_bucket") };
    let endpoint = file.s3_endpoint.clone().filter(|e| !e.is_empty());
    if let Some(e) = &endpoint
        && !(e.starts_with("https://") || e.starts_with("http://"))
    {
        bail!("s3_endpoint must be an http:// or https:// URL, got {e:?}");
    }
    let allow_http = file.s3_allow_http.unwrap_or(false);
    if endpoint.as_deref().is_some_and(|e| e.starts_with("http://")) && !allow_http {
        bail!("s3_endpoint is plain http://: set s3_allow_http = true (a loopback test server only)");
    }
    Ok(Some(S3Settings {
        endpoint,
        bucket,
        region: file.s3_region.clone().unwrap_or_else(|| "us-east-1".to_owned()),
        prefix: file.s3_prefix.clone().unwrap_or_else(|| "media".to_owned()).trim_matches('/').to_owned(),
        allow_http,
        sweep_grace: Duration::from_secs(file.s3_sweep_grace_secs.unwrap_or(3600)),
    }))
}

/// Values given on the command line or in the environment (they win over the file).
#[derive(Debug, Default, Clone)]
pub struct Overrides {
    /// `--data-dir` / `CAIRN_DATA_DIR`.
    pub data_dir: Option<PathBuf>,
    /// `--database-url` / `CAIRN_DATABASE_URL`.
    pub database_url: Option<String>,
    /// `--listen` / `CAIRN_LISTEN`.
    pub listen: Option<SocketAddr>,
    /// `--log-json` / `CAIRN_LOG_JSON`.
    pub log_json: Option<bool>,
}

impl Config {
    /// Merges overrides, file and defaults, then checks the result.
    pub fn resolve(over: Overrides, file: FileConfig) -> anyhow::Result<Config> {
        let s3 = s3_settings(&file)?;
        let data_dir = over.data_dir.or(file.data_dir).unwrap_or_else(|| PathBuf::from("./cairn-data"));
        let database_url = over
            .database_url
            .or(file.database_url)
            .unwrap_or_else(|| format!("sqlite://{}", data_dir.join("cairn.db").display()));
        if !(database_url.starts_with("sqlite:")
            || database_url.starts_with("postgres://")
            || database_url.starts_with("postgresql://"))
        {
            bail!("database URL {:?} must start with sqlite: or postgres://", redact_url(&database_url));
        }
        let secs = |v: Option<u64>, d: u64| Duration::from_secs(v.unwrap_or(d));
        let config = Config {
            s3,
            media_cache_bytes: file.media_cache_bytes.unwrap_or(256 << 20),
            listen: over.listen.or(file.listen).unwrap_or_else(|| SocketAddr::from(([127, 0, 0, 1], 8080))),
            secure_cookies: file.secure_cookies.unwrap_or(false),
            public_origin: file.public_origin.map(|o| o.trim_end_matches('/').to_owned()),
            trust_forwarded_for: file.trust_forwarded_for.unwrap_or(false),
            session_idle: secs(file.session_idle_secs, 60 * 60),
            session_absolute: secs(file.session_absolute_secs, 12 * 60 * 60),
            login_failures_per_account: file.login_failures_per_account.unwrap_or(10),
            login_failures_per_address: file.login_failures_per_address.unwrap_or(50),
            login_window: secs(file.login_window_secs, 15 * 60),
            max_body_bytes: file.max_body_bytes.unwrap_or(1024 * 1024),
            http_header_read_timeout: secs(file.http_header_read_timeout_secs, 10),
            http_idle_timeout: secs(file.http_idle_timeout_secs, 60),
            http_max_connections: file.http_max_connections.unwrap_or(4096),
            db_max_connections: file.db_max_connections.unwrap_or(16),
            log_json: over.log_json.or(file.log_json).unwrap_or(false),
            import_roots: file.import_roots.unwrap_or_default(),
            max_upload_bytes: file.max_upload_bytes.unwrap_or(16 << 30),
            ingest_limits: {
                let d = crate::ingest::child::Limits::default();
                crate::ingest::child::Limits {
                    memory_bytes: file.ingest_memory_mb.map_or(d.memory_bytes, |m| m << 20),
                    cpu_secs: file.ingest_cpu_secs.unwrap_or(d.cpu_secs),
                    wall_secs: file.ingest_timeout_secs.unwrap_or(d.wall_secs),
                    min_wall_secs: file.ingest_min_timeout_secs.unwrap_or(d.min_wall_secs),
                    wall_secs_per_gb: file.ingest_timeout_secs_per_gb.unwrap_or(d.wall_secs_per_gb),
                    max_objects: file.ingest_max_objects.unwrap_or(d.max_objects),
                    max_links: file.ingest_max_links.unwrap_or(d.max_links),
                    parent_pid: None,
                }
            },
            import_allow_hard_links: file.import_allow_hard_links.unwrap_or(false),
            ingest_max_parsers: file
                .ingest_max_parsers
                .filter(|n| *n > 0)
                .unwrap_or_else(|| std::thread::available_parallelism().map_or(2, |n| n.get())),
            rejected_submissions_retention: match file.rejected_submissions_keep_days.unwrap_or(365) {
                0 => None,
                days => Some(Duration::from_secs(days.saturating_mul(86_400))),
            },
            ingest_exe: file.ingest_exe,
            aloha_jpeg_bgr: file.aloha_jpeg_bgr.unwrap_or(true),
            data_dir,
            database_url,
        };
        if config.session_idle > config.session_absolute {
            bail!("session_idle_secs must not exceed session_absolute_secs");
        }
        if config.http_header_read_timeout.is_zero() || config.http_idle_timeout.is_zero() {
            bail!("http_header_read_timeout_secs and http_idle_timeout_secs must be at least 1");
        }
        if !(1..=1 << 20).contains(&config.http_max_connections) {
            bail!("http_max_connections must be from 1 to 1048576, got {}", config.http_max_connections);
        }
        Ok(config)
    }

    /// Defaults with the given data dir and database; used by tests and tools.
    pub fn for_database(data_dir: PathBuf, database_url: String) -> Config {
        let over = Overrides { data_dir: Some(data_dir), database_url: Some(database_url), ..Default::default() };
        // Defaults always resolve; the URL is checked by the caller's connect.
        Config::resolve(over, FileConfig::default()).unwrap_or_else(|e| panic!("{e}"))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_put_sqlite_in_the_data_dir() {
        let over = Overrides { data_dir: Some("/tmp/x".into()), ..Default::default() };
        let c = Config::resolve(over, FileConfig::default()).expect("resolve");
        assert_eq!(c.database_url, "sqlite:///tmp/x/cairn.db");
        assert_eq!(c.listen.to_string(), "127.0.0.1:8080");
    }

    #[test]
    fn flags_win_over_file() {
        let file: FileConfig = toml::from_str("listen = \"127.0.0.1:9000\"\nsecure_cookies = true").expect("toml");
        let over = Overrides { listen: Some("127.0.0.1:9100".parse().expect("addr")), ..Default::default() };
        let c = Config::resolve(over, file).expect("resolve");
        assert_eq!(c.listen.port(), 9100);
        assert!(c.secure_cookies);
    }

    #[test]
    fn unknown_file_keys_and_bad_urls_are_refused() {
        assert!(toml::from_str::<FileConfig>("listne = \"x\"").is_err());
        let over = Overrides { database_url: Some("mysql://x".into()), ..Default::default() };
        assert!(Config::resolve(over, FileConfig::default()).is_err());
    }

    #[test]
    fn http_limits_have_defaults_and_refuse_zero() {
        let c = Config::resolve(Overrides::default(), FileConfig::default()).expect("resolve");
        assert_eq!(c.http_header_read_timeout, Duration::from_secs(10));
        assert_eq!(c.http_idle_timeout, Duration::from_secs(60));
        assert_eq!(c.http_max_connections, 4096);
        for bad in ["http_header_read_timeout_secs = 0", "http_idle_timeout_secs = 0", "http_max_connections = 0"] {
            let file: FileConfig = toml::from_str(bad).expect("toml");
            let err = Config::resolve(Overrides::default(), file).expect_err(bad).to_string();
            assert!(err.contains(bad.split(' ').next().unwrap_or_default()), "{bad}: {err}");
        }
    }

    #[test]
    fn redacts_passwords() {
        assert_eq!(redact_url("postgres://u:secret@h/db"), "postgres://u:***@h/db");
        assert_eq!(redact_url("sqlite:///x.db"), "sqlite:///x.db");
    }
}

#[cfg(test)]
mod example_file {
    use super::*;

    #[test]
    fn the_example_config_parses_and_matches_the_defaults() {
        let text = include_str!("../../cairn.example.toml");
        let file: FileConfig = toml::from_str(text).expect("cairn.example.toml parses");
        let from_file = Config::resolve(Overrides::default(), file).expect("resolve");
        let defaults = Config::resolve(Overrides::default(), FileConfig::default()).expect("resolve");
        assert_eq!(format!("{from_file:?}"), format!("{defaults:?}"));
        assert_eq!(from_file.login_failures_per_account, defaults.login_failures_per_account);
        assert_eq!(from_file.max_body_bytes, defaults.max_body_bytes);
    }
}
