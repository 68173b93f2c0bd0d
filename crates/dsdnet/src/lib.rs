//! `dsdnet`: learn discontinuous robot motions from images with segmented DMPs.
//!
//! The command line as a library: [`Cli`] is the parsed command line, [`run`] carries out one
//! command, so every command is testable without a process (and from another program):
//!
//! ```
//! use clap::Parser;
//! let dir = tempfile::tempdir().unwrap();
//! let path = dir.path().join("path.csv");
//! std::fs::write(&path, "x,y\n0,0\n1,0\n1,1\n").unwrap();
//! let out = dir.path().join("params.json");
//! let (p, o) = (path.to_str().unwrap(), out.to_str().unwrap());
//! let cli = dsdnet::Cli::try_parse_from([
//!     "dsdnet", "dmp", "fit", "--path", p, "--n-bfs", "10", "--ay", "25", "--dt", "0.01",
//!     "--out", o,
//! ])
//! .unwrap();
//! dsdnet::run(cli).unwrap();
//! assert!(out.is_file());
//! ```
//!
//! Each command's work is a call into the library crates (`dmp`, `datasets`, `demos`,
//! `models`, `evaluation`); this crate parses flags, shows progress and prints.

/// `println!` that stops quietly when stdout is closed (`dsdnet ... | head`).
macro_rules! say {
    ($($arg:tt)*) => {{
        use std::io::Write as _;
        let _ = writeln!(std::io::stdout(), $($arg)*);
    }};
}

/// One module per command: its flags and its `run` function.
pub mod commands;
mod execution;
mod interrupt;
pub mod io;
mod progress;
mod segmentation;
mod values;

use clap::{Parser, Subcommand};

/// The parsed command line.
#[derive(Parser)]
#[command(
    name = "dsdnet",
    version,
    about = "Deep Segmented DMP Networks: DMPs, task worlds, training, evaluation"
)]
pub struct Cli {
    /// The command to run.
    #[command(subcommand)]
    pub command: Command,
}

/// The commands of `dsdnet`.
#[derive(Subcommand)]
pub enum Command {
    /// Dynamic Movement Primitives: fit a path, roll out parameters, the Fig. 2 demo.
    #[command(subcommand)]
    Dmp(commands::dmp::DmpCommand),
    /// Make a task dataset: scenes, images, DMP labels, split (cutting, pickplace-fixed,
    /// pickplace-random).
    Generate(commands::generate::GenerateArgs),
    /// Draw one sample of a dataset with its ground-truth motion, or (--demo) a recording's
    /// speed profile with its detected pauses.
    Show(commands::show::ShowArgs),
    /// Write simulated motion-capture cutting demonstrations (3 DoF, metres, 120 Hz, images,
    /// true pause times).
    SimulateDemos(commands::simulate_demos::SimulateArgs),
    /// Import recorded demonstrations (image + CSV per demo) into a dataset: segmentation at
    /// pauses, DMP labels, padding, split.
    Import(commands::import::ImportArgs),
    /// Train DSDNet or a CIMEDNet baseline on a dataset (early stopping, checkpoints,
    /// --resume).
    Train(commands::train::TrainArgs),
    /// Predict the motion of an image with a trained run.
    Predict(commands::predict::PredictArgs),
    /// Serve a trained run over HTTP to a robot controller: POST /predict with an image,
    /// concurrent requests batched (docs/serve.md).
    Serve(commands::serve::ServeArgs),
    /// Score a run (or the ground truth) on a dataset split or fresh scenes: RMSE, DTW,
    /// success rate, segment-count accuracy.
    Evaluate(commands::evaluate::EvaluateArgs),
    /// Reproduce the paper's tables: dataset, DSDNet and both CIMEDNet baselines, evaluation,
    /// figures and report.md (default: the cutting experiment, quick preset).
    Reproduce(commands::reproduce::ReproduceArgs),
    /// Measure the models: training images/s and batch-1 latency per model and preset.
    #[command(subcommand)]
    Bench(commands::bench::BenchCommand),
    /// Scenes photographed in MuJoCo (`photo`) and a run scored on the photographs
    /// (`evaluate`): runs `python -m dsdnet.sim` of the Python package's sim extra
    /// (docs/sim.md).
    Sim(commands::sim::SimArgs),
}

/// Carries out one command.
pub fn run(cli: Cli) -> anyhow::Result<()> {
    match cli.command {
        Command::Dmp(cmd) => commands::dmp::run(cmd),
        Command::Generate(args) => commands::generate::run(args),
        Command::Show(args) => commands::show::run(args),
        Command::SimulateDemos(args) => commands::simulate_demos::run(args),
        Command::Import(args) => commands::import::run(args),
        Command::Train(args) => commands::train::run(args),
        Command::Predict(args) => commands::predict::run(args),
        Command::Serve(args) => commands::serve::run(args),
        Command::Evaluate(args) => commands::evaluate::run(args),
        Command::Reproduce(args) => commands::reproduce::run(args),
        Command::Bench(cmd) => commands::bench::run(cmd),
        Command::Sim(args) => commands::sim::run(args),
    }
}

/// Whether the last training command was stopped by Ctrl-C (it ended cleanly and can be
/// resumed; the process should exit with 130, as one killed by SIGINT would).
pub fn interrupted() -> bool {
    interrupt::interrupted()
}

/// One line: the context, then each cause, leaving out a cause whose text an outer message
/// already quotes (library errors name their file and say the operating system's reason).
pub fn one_line(err: &anyhow::Error) -> String {
    let mut line = err.to_string();
    for cause in err.chain().skip(1) {
        let text = cause.to_string();
        if !line.contains(&text) {
            line.push_str(": ");
            line.push_str(&text);
        }
    }
    line
}

/// The seeded mutation fuzzer of the integration tests, for the loaders of this binary.
#[cfg(test)]
#[path = "../tests/fuzz/mod.rs"]
mod fuzz;
