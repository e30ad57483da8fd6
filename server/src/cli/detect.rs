//! `cairn detect --project P [--batch B] [--fit] [--evaluate]`: runs the built-in detectors
//! (contact events, phases, success) now, without a server, with a progress bar and a
//! summary; `--fit` first fits the project's phase model (from its human segments, else from
//! its episodes); `--evaluate` then compares the detectors' pre-labels with the human final
//! labels. Re-running replaces the detectors' earlier pre-labels.

use crate::config::Config;
use crate::state::AppState;
use crate::workflow::detect_fit;
use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};

/// Arguments of `cairn detect`.
#[derive(Args, Debug)]
pub struct DetectArgs {
    /// Project name or id.
    #[arg(long)]
    pub project: String,
    /// Only this batch (by name).
    #[arg(long)]
    pub batch: Option<String>,
    /// Fit the phase model first (from accepted and reconciled human segments, else from
    /// the project's episodes).
    #[arg(long)]
    pub fit: bool,
    /// Compare the detectors' output with the human final labels afterwards.
    #[arg(long)]
    pub evaluate: bool,
}

fn bar(n: usize, what: &str) -> ProgressBar {
    let bar = ProgressBar::new(n as u64);
    bar.set_style(
        ProgressStyle::with_template(&format!("{what} [{{bar:40}}] {{pos}}/{{len}} episodes ({{eta}})"))
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    bar
}

fn share(a: usize, b: usize) -> String {
    if b == 0 { "n/a".into() } else { format!("{a}/{b} ({:.1}%)", 100.0 * a as f64 / b as f64) }
}

/// Runs `cairn detect`.
pub async fn run(config: Config, args: DetectArgs) -> anyhow::Result<()> {
    let store = crate::serve::open_store(&config).await?;
    let project = super::admin::find_project(&store, &args.project).await?;
    let state = AppState::open(store, config).await?;
    let ids = detect_fit::episode_ids(&state, &project, args.batch.as_deref()).await?;
    if ids.is_empty() {
        anyhow::bail!(
            "project {:?} has no episodes{}",
            project.name,
            args.batch.map(|b| format!(" in batch {b:?}")).unwrap_or_default()
        );
    }
    if args.fit {
        let all = detect_fit::episode_ids(&state, &project, None).await?;
        let b = bar(all.len(), "fitting");
        let fitted =
            detect_fit::fit(&state, &project, || b.inc(1)).await.map_err(|e| anyhow::anyhow!(e.public_message()))?;
        b.finish_and_clear();
        for f in fitted {
            let lane = if f.lane.is_empty() { String::new() } else { format!(" ({} arm)", f.lane) };
            println!("phase model{lane}: fitted from {} of {} episodes", f.from, f.episodes);
        }
    }
    let setup =
        crate::workflow::detect::setup(&state, &project).await.map_err(|e| anyhow::anyhow!(e.public_message()))?;
    let b = bar(ids.len(), "detecting");
    let (mut with_events, mut successes, mut failed, mut events) = (0, 0, Vec::new(), 0);
    let started = std::time::Instant::now();
    for &id in &ids {
        let result = match state.episode(id).await {
            Ok(detail) => crate::workflow::detect::detect_with(&state, &project, &detail, setup.clone()).await,
            Err(e) => Err(e.into()),
        };
        match result {
            Ok(d) => {
                with_events += usize::from(!d.events.is_empty());
                events += d.events.len();
                successes += usize::from(d.success.success);
            }
            Err(e) => failed.push(format!("episode {id}: {}", e.public_message())),
        }
        b.inc(1);
    }
    b.finish_and_clear();
    println!(
        "detected on {} episodes of {:?} in {:.1} s: {events} contact events on {with_events}, {successes} called successful, {} failed",
        ids.len(),
        project.name,
        started.elapsed().as_secs_f64(),
        failed.len()
    );
    println!("phase model: {}", setup.models.first().map_or("none", |m| m.fitted_from.as_str()));
    for f in &failed {
        println!("  {f}");
    }
    if args.evaluate {
        let s = detect_fit::evaluate(&state, &project).await.map_err(|e| anyhow::anyhow!(e.public_message()))?;
        println!("against the human final labels of {} episodes:", s.episodes);
        println!("  contact events within ±5 frames: {}", share(s.events_within, s.events));
        println!("  phase boundaries within ±3 frames: {}", share(s.boundaries_within, s.boundaries));
        println!("  success right: {}", share(s.success_right, s.success));
    }
    state.store.close().await;
    if failed.is_empty() { Ok(()) } else { anyhow::bail!("{} episodes could not be run", failed.len()) }
}
