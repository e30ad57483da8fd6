//! The `cairn` command line: global options, subcommands, and the process entry point.

mod admin;
mod backup;
mod check;
pub mod demo;
mod detect;
mod export;
mod fsck;
mod ingest;
mod prelabel;

use crate::config::{Config, FileConfig, Overrides};
use clap::{Parser, Subcommand};
use std::net::SocketAddr;
use std::path::PathBuf;
use std::process::ExitCode;

/// Cairn: annotation server for robot demonstration episodes.
#[derive(Parser, Debug)]
#[command(name = "cairn", version, about)]
pub struct Cli {
    /// TOML config file (see cairn.example.toml); flags and environment win over it.
    #[arg(long, global = true, env = "CAIRN_CONFIG")]
    pub config: Option<PathBuf>,
    /// Folder for the SQLite database and media [default: ./cairn-data].
    #[arg(long, global = true, env = "CAIRN_DATA_DIR")]
    pub data_dir: Option<PathBuf>,
    /// Database URL: sqlite://FILE or postgres://… [default: sqlite://<data-dir>/cairn.db].
    #[arg(long, global = true, env = "CAIRN_DATABASE_URL")]
    pub database_url: Option<String>,
    /// Log JSON lines instead of text.
    #[arg(long, global = true, env = "CAIRN_LOG_JSON")]
    pub log_json: bool,
    /// What to do.
    #[command(subcommand)]
    pub command: Command,
}

/// Subcommands.
#[derive(Subcommand, Debug)]
pub enum Command {
    /// Run the web server (migrations run first).
    Serve {
        /// Address to listen on [default: 127.0.0.1:8080].
        #[arg(long, env = "CAIRN_LISTEN")]
        listen: Option<SocketAddr>,
    },
    /// Apply pending database migrations and exit.
    Migrate,
    /// Create demo users (one per role) and a demo project, then serve.
    Demo {
        /// Address to listen on [default: 127.0.0.1:8080].
        #[arg(long, env = "CAIRN_LISTEN")]
        listen: Option<SocketAddr>,
        /// Set everything up, then exit instead of serving.
        #[arg(long)]
        no_serve: bool,
        /// Demo episodes to generate (over three batches).
        #[arg(long, default_value_t = 12)]
        episodes: usize,
        /// Length of each demo episode, seconds.
        #[arg(long, default_value_t = 8.0)]
        seconds: f64,
        /// Cameras per demo episode: front, wrist, and a side view (1 to 3).
        #[arg(long, default_value_t = 2)]
        cameras: usize,
    },
    /// Manage users.
    #[command(subcommand)]
    User(admin::UserCommand),
    /// Manage API tokens.
    #[command(subcommand)]
    Token(admin::TokenCommand),
    /// Manage projects.
    #[command(subcommand)]
    Project(admin::ProjectCommand),
    /// Ingest episode files (or folders of them, recursively) into a project.
    Ingest(ingest::IngestArgs),
    /// Run the episode checks (dropped and frozen frames, joint limits, force/torque) now.
    Check(check::CheckArgs),
    /// Run the built-in detectors (contact events, phases, success) as pre-labels now;
    /// `--fit` fits the phase model first, `--evaluate` compares with the human labels.
    Detect(detect::DetectArgs),
    /// Export a training dataset (LeRobot v3.0, ALOHA HDF5 or JSONL) of the ready batches.
    Export(export::ExportArgs),
    /// Import automated pre-labels.
    #[command(subcommand)]
    Prelabel(prelabel::PrelabelCommand),
    /// Back up the database (SQLite: a consistent snapshot while the server runs) and the media
    /// into a new folder, with a manifest of every file's SHA-256.
    Backup {
        /// The folder to create.
        dir: PathBuf,
    },
    /// Restore a backup into a fresh data folder (no database or media yet), after checking
    /// every file against the backup's manifest.
    Restore {
        /// The backup folder.
        dir: PathBuf,
    },
    /// Check the media folder against the database: every episode's frame packs, thumbnails,
    /// alignment and stream files, and folders no episode refers to. Exits non-zero on problems.
    Fsck {
        /// Also read every frame and check it is a whole JPEG.
        #[arg(long)]
        deep: bool,
        /// Remove what can be removed safely: folders no episode refers to, abandoned uploads.
        #[arg(long)]
        repair: bool,
    },
    /// Measure ingest, frame fetch, stream windows and the annotation loop (see docs/benchmarks.md).
    Bench {
        /// Which figures.
        #[arg(value_enum, default_value = "all")]
        which: crate::bench::Which,
        /// Requests per load run.
        #[arg(long, default_value_t = 20_000)]
        requests: usize,
        /// Scratch folder for the generated inputs (a few GB for `ingest`).
        #[arg(long, default_value = "./cairn-bench")]
        work: PathBuf,
        /// With `frames`: compare with Debian's nginx serving the same JPEG bytes as files,
        /// both driven by `wrk` at 1, 8 and 32 connections.
        #[arg(long)]
        against_nginx: bool,
        /// With `frames` or `streams`: `s3` measures them from a bucket (a loopback s3s-fs),
        /// with and without the read cache, next to the local folder.
        #[arg(long, default_value = "local", value_parser = ["local", "s3"])]
        store: String,
        /// With `--against-nginx`: seconds per measured run.
        #[arg(long, default_value_t = 5)]
        seconds: u64,
        /// With `--against-nginx`: the `cairn` binary to run `serve` with [default: this one].
        #[arg(long)]
        server_bin: Option<PathBuf>,
        /// With `workflow`: the numbers of concurrent annotators to run the loop with, one
        /// fresh project each (`--annotators 1,8,32`).
        #[arg(long, value_delimiter = ',', default_value = "1,8")]
        annotators: Vec<usize>,
        /// With `workflow`: the annotators call the server over loopback TCP (HTTP/1.1,
        /// keep-alive) instead of through the router in process.
        #[arg(long)]
        http: bool,
        /// With `checks`: the folder of episodes and their `.expected.json` truth
        /// (`tests/fixtures/make_checks.py --bench DIR` writes a set).
        #[arg(long, default_value = "tests/fixtures")]
        fixtures: PathBuf,
    },
    /// Internal commands the server runs itself.
    #[command(subcommand, hide = true)]
    Internal(InternalCommand),
}

/// `cairn internal …`: not for people.
#[derive(Subcommand, Debug)]
pub enum InternalCommand {
    /// Parse one untrusted episode file into a staging folder (run by the server as a child).
    ParseEpisode {
        /// The episode file.
        #[arg(long)]
        input: PathBuf,
        /// The staging folder to write.
        #[arg(long)]
        output: PathBuf,
        /// The episode to read, for a file that holds several (robomimic's `demo_<N>`).
        #[arg(long)]
        part: Option<String>,
        /// Read options, JSON.
        #[arg(long)]
        options: String,
        /// Limits, JSON.
        #[arg(long)]
        limits: String,
    },
    /// Parse untrusted episode files, one JSON job per line of stdin, until it ends (run by
    /// `cairn ingest` as a child that serves many files).
    ParseEpisodes {
        /// Limits for each file, JSON.
        #[arg(long)]
        limits: String,
    },
}

/// Sets up logging: `RUST_LOG` (default `info`) to stderr, as text or JSON lines.
pub fn init_logging(json: bool) {
    use tracing_subscriber::EnvFilter;
    let filter = EnvFilter::try_from_default_env().unwrap_or_else(|_| EnvFilter::new("info,sqlx=warn"));
    let builder = tracing_subscriber::fmt().with_env_filter(filter).with_writer(std::io::stderr);
    let _ = if json { builder.json().try_init() } else { builder.try_init() };
}

/// The process entry point: parse, run, turn an error into a message and exit code 1.
pub fn main() -> ExitCode {
    let cli = Cli::parse();
    // The parser child runs without a tokio runtime or logging of its own.
    if let Command::Internal(InternalCommand::ParseEpisode { input, output, part, options, limits }) = &cli.command {
        let (Ok(opts), Ok(lim)) = (serde_json::from_str(options), serde_json::from_str(limits)) else {
            eprintln!("error: bad --options or --limits");
            return ExitCode::from(2);
        };
        return crate::ingest::child::child_main(input, output, part.as_deref(), &opts, &lim);
    }
    if let Command::Internal(InternalCommand::ParseEpisodes { limits }) = &cli.command {
        let Ok(lim) = serde_json::from_str(limits) else {
            eprintln!("error: bad --limits");
            return ExitCode::from(2);
        };
        return crate::ingest::session::session_main(&lim);
    }
    init_logging(cli.log_json);
    let runtime = match tokio::runtime::Builder::new_multi_thread().enable_all().build() {
        Ok(rt) => rt,
        Err(e) => {
            eprintln!("error: starting the runtime: {e}");
            return ExitCode::FAILURE;
        }
    };
    match runtime.block_on(run(cli)) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}

/// Runs a parsed command line.
pub async fn run(cli: Cli) -> anyhow::Result<()> {
    let file = match &cli.config {
        Some(path) => FileConfig::load(path)?,
        None => FileConfig::default(),
    };
    let listen = match &cli.command {
        Command::Serve { listen } | Command::Demo { listen, .. } => *listen,
        _ => None,
    };
    let over = Overrides {
        data_dir: cli.data_dir,
        database_url: cli.database_url,
        listen,
        log_json: cli.log_json.then_some(true),
    };
    let config = Config::resolve(over, file)?;
    match cli.command {
        Command::Serve { .. } => crate::serve::run(config).await,
        Command::Migrate => {
            crate::serve::open_store(&config).await?;
            println!("migrations applied");
            Ok(())
        }
        Command::Demo { no_serve, episodes, seconds, cameras, .. } => {
            if !(seconds.is_finite() && (1.0..=600.0).contains(&seconds)) {
                anyhow::bail!("--seconds must be between 1 and 600");
            }
            demo::run(
                config,
                !no_serve,
                demo::DemoSize { episodes: episodes.min(300), seconds, cameras: cameras.clamp(1, 3) },
            )
            .await
        }
        Command::User(cmd) => admin::user(&config, cmd).await,
        Command::Token(cmd) => admin::token(&config, cmd).await,
        Command::Project(cmd) => admin::project(&config, cmd).await,
        Command::Ingest(args) => ingest::run(config, args).await,
        Command::Check(args) => check::run(config, args).await,
        Command::Detect(args) => detect::run(config, args).await,
        Command::Prelabel(cmd) => prelabel::run(config, cmd).await,
        Command::Export(args) => export::run(config, args).await,
        Command::Backup { dir } => backup::backup(&config, &dir).await,
        Command::Restore { dir } => backup::restore(&config, &dir).await,
        Command::Fsck { deep, repair } => fsck::run(config, deep, repair).await,
        Command::Bench {
            which,
            requests,
            work,
            against_nginx,
            seconds,
            server_bin,
            fixtures,
            store,
            annotators,
            http,
        } => {
            if store == "s3" {
                use crate::bench::{Which, s3::Part};
                let part = match which {
                    Which::Frames => Part::Frames,
                    Which::Streams => Part::Streams,
                    Which::All => Part::Both,
                    _ => anyhow::bail!("--store s3 goes with `cairn bench frames`, `streams` or `all`"),
                };
                return crate::bench::s3::run(&work, part, requests).await;
            }
            if which == crate::bench::Which::Checks {
                return crate::bench::checks::run(&work, &fixtures).await;
            }
            if against_nginx {
                anyhow::ensure!(which == crate::bench::Which::Frames, "--against-nginx goes with `cairn bench frames`");
                return crate::bench::frames_against_nginx(&work, crate::bench::NginxOptions { seconds, server_bin })
                    .await;
            }
            anyhow::ensure!(annotators.iter().all(|n| (1..=256).contains(n)), "--annotators: 1 to 256 each");
            crate::bench::run(&work, which, requests, &annotators, http).await
        }
        Command::Internal(_) => Ok(()),
    }
}
