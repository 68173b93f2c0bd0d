//! `dsdnet simulate-demos`: simulated motion-capture cutting demonstrations, the input of
//! `dsdnet import`.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::Result;
use clap::Args;
use demos::SimConfig;

use crate::progress::bar;

/// The flags of `dsdnet simulate-demos`.
#[derive(Args)]
#[command(args_override_self = true)]
pub struct SimulateArgs {
    /// Demonstrations to write (cut counts 3, 4, 5 in turn).
    #[arg(long, default_value_t = 60)]
    count: usize,
    /// Seed of every random draw (recorded in simulation.json and each sidecar).
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Output folder (must be new or empty).
    #[arg(long)]
    out: PathBuf,
    /// Marker noise per axis, metres.
    #[arg(long, default_value_t = 0.001)]
    noise: f64,
    /// Tracker rate, Hz.
    #[arg(long, default_value_t = 120.0)]
    rate: f64,
    /// Chance that a frame is missing.
    #[arg(long, default_value_t = 0.01)]
    drop_probability: f64,
}

/// `dsdnet simulate-demos`: writes simulated motion-capture demonstrations ([`demos::write_demos`]).
pub fn run(args: SimulateArgs) -> Result<()> {
    let config = SimConfig {
        noise: args.noise,
        rate_hz: args.rate,
        drop_probability: args.drop_probability,
        ..SimConfig::default()
    };
    let start = Instant::now();
    let pb = bar(args.count as u64, "simulate demos");
    demos::write_demos(&args.out, &config, args.count, args.seed, &|| pb.inc(1))?;
    pb.finish_and_clear();
    say!(
        "{}: {} cutting demonstrations (seed {}, {} Hz, noise {} m) in {:.2} s: <name>.csv, <name>.png, <name>.json (cut site, true pauses), camera.json",
        args.out.display(),
        args.count,
        args.seed,
        args.rate,
        args.noise,
        start.elapsed().as_secs_f64()
    );
    Ok(())
}
