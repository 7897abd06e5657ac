//! Command definitions (clap). Each command parses its arguments, calls the library and writes
//! results; nothing here plans or simulates by itself.

mod bench;
mod dataset;
mod loadtest;
mod maps;
mod predict;
mod run;
mod serve;

use anyhow::{Context, Result, bail};
use clap::{Parser, Subcommand};
use cogniplan::map::Pos;

#[derive(Parser)]
#[command(
    name = "cogniplan",
    version,
    about = "Uncertainty-guided exploration and navigation planning (CogniPlan)"
)]
struct Cli {
    #[command(subcommand)]
    cmd: Cmd,
}

#[derive(Subcommand)]
enum Cmd {
    /// Procedural maps.
    Maps {
        #[command(subcommand)]
        cmd: maps::MapsCmd,
    },
    /// Run one simulated exploration episode; writes run.json and run.png (and run.gif).
    Explore(run::RunArgs),
    /// Run one simulated point-goal navigation episode; writes run.json and run.png (and run.gif).
    Navigate(run::RunArgs),
    /// Run maps x planners in parallel and write episodes.json/.csv, table.md, paired.md and progress.png.
    Bench(bench::BenchArgs),
    /// Merge saved bench runs (episodes.json) and write the table, CSV and progress plot again.
    Report(bench::ReportArgs),
    /// Predicted layouts and uncertainty of one belief image, as PNGs.
    Predict(predict::PredictArgs),
    /// Model evaluations.
    Eval {
        #[command(subcommand)]
        cmd: predict::EvalCmd,
    },
    /// The planning service: gRPC (default :50051) and HTTP/JSON (default :8080).
    Serve(serve::ServeArgs),
    /// Probe a running server's health endpoint (exit 0 when healthy).
    Health(serve::HealthArgs),
    /// Load benchmark against a running server: requests/s and latency percentiles.
    Loadtest(loadtest::LoadtestArgs),
    /// Training data sets.
    Dataset {
        #[command(subcommand)]
        cmd: dataset::DatasetCmd,
    },
}

/// Parses "X,Y" into a cell position.
pub(crate) fn parse_pos(s: &str) -> Result<Pos> {
    let (a, b) = s
        .split_once(',')
        .with_context(|| format!("'{s}' is not X,Y (two integers separated by a comma)"))?;
    let x: i32 = a
        .trim()
        .parse()
        .with_context(|| format!("'{a}' in '{s}' is not an integer"))?;
    let y: i32 = b
        .trim()
        .parse()
        .with_context(|| format!("'{b}' in '{s}' is not an integer"))?;
    Ok(Pos::new(x, y))
}

pub(crate) fn ensure_dir(dir: &std::path::Path) -> Result<()> {
    if dir.exists() && !dir.is_dir() {
        bail!("{} exists and is not a folder", dir.display());
    }
    std::fs::create_dir_all(dir).with_context(|| format!("cannot create folder {}", dir.display()))
}

pub fn main() -> Result<()> {
    let cli = Cli::parse();
    if !matches!(cli.cmd, Cmd::Serve(_) | Cmd::Loadtest(_) | Cmd::Health(_)) {
        default_sigpipe();
    }
    match cli.cmd {
        Cmd::Maps { cmd } => maps::run(cmd),
        Cmd::Explore(a) => run::run(a, cogniplan::plan::Task::Explore),
        Cmd::Navigate(a) => run::run(a, cogniplan::plan::Task::Navigate),
        Cmd::Bench(a) => bench::run(a),
        Cmd::Report(a) => bench::report(a),
        Cmd::Dataset { cmd } => dataset::run(cmd),
        Cmd::Serve(a) => serve::run(a),
        Cmd::Loadtest(a) => loadtest::run(a),
        Cmd::Health(a) => serve::health(a),
        Cmd::Predict(a) => predict::predict(a),
        Cmd::Eval { cmd } => predict::eval(cmd),
    }
}

/// Commands that only print end quietly when their reader goes away (`cogniplan bench ... | head`),
/// as other Unix tools do, instead of panicking on a failed print: Rust ignores SIGPIPE by
/// default. The network commands keep ignoring it, so a closed socket is an error, not a kill.
fn default_sigpipe() {
    #[cfg(unix)]
    // SAFETY: called once at start-up, before any thread is spawned; it only resets the
    // disposition of SIGPIPE to the default.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
}

/// An error and its causes, joined by ": ", leaving out a cause whose text the message already
/// holds (library errors such as "cannot read P: {io error}" print their source and also expose
/// it, so `{e:#}` would say it twice).
pub(crate) fn error_chain(e: &(dyn std::error::Error + 'static)) -> String {
    let mut out = String::new();
    let mut next = Some(e);
    while let Some(cause) = next {
        next = cause.source();
        let text = cause.to_string();
        if out.contains(&text) {
            continue;
        }
        // "loading map P" then "P: no free cell": the cause repeats the end of the message.
        let text = overlap(&out, &text)
            .map_or(text.as_str(), |n| &text[n..])
            .trim_start_matches(": ");
        if !out.is_empty() {
            out.push_str(": ");
        }
        out.push_str(text);
    }
    out
}

/// The length of the longest start of `next` that ends `prev` at a word boundary and is
/// followed by ": " in `next` (so "P: reason" after "... P" drops its "P").
fn overlap(prev: &str, next: &str) -> Option<usize> {
    next.match_indices(": ")
        .map(|(i, _)| i)
        .filter(|&i| {
            let head = &next[..i];
            !head.is_empty()
                && prev.ends_with(head)
                && prev[..prev.len() - head.len()]
                    .chars()
                    .last()
                    .is_none_or(|c| c == ' ')
        })
        .max()
}

/// `--models DIR` other than the default `models` must exist: a mistyped folder would otherwise
/// fall back to the embedded models without a word.
pub(crate) fn check_models_dir(dir: &std::path::Path) -> Result<()> {
    if dir != std::path::Path::new("models") && !dir.is_dir() {
        anyhow::bail!(
            "--models {} is not a folder (leave it out for the embedded models)",
            dir.display()
        );
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::error_chain;

    fn message(e: &anyhow::Error) -> String {
        error_chain(e.as_ref())
    }

    #[test]
    fn a_cause_already_in_the_message_is_not_repeated() {
        let io = std::io::Error::new(std::io::ErrorKind::NotFound, "No such file");
        let e = anyhow::Error::new(cogniplan::map::MapError::Io {
            path: "a.png".into(),
            source: io,
        })
        .context("loading belief a.png");
        assert_eq!(
            message(&e),
            "loading belief a.png: cannot read a.png: No such file"
        );
        let plain = anyhow::anyhow!("inner").context("outer");
        assert_eq!(message(&plain), "outer: inner");
        let path =
            anyhow::anyhow!("m/a.png: the map has no free cell").context("loading map m/a.png");
        assert_eq!(
            message(&path),
            "loading map m/a.png: the map has no free cell"
        );
        // Only a whole word at the end counts.
        let part = anyhow::anyhow!("a.png: bad").context("loading map m/a.png");
        assert_eq!(message(&part), "loading map m/a.png: a.png: bad");
    }
}
