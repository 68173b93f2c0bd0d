//! `dsdnet bench serve`: the server under load on loopback (`serve::bench_server`).

use std::path::PathBuf;
use std::time::Duration;

use anyhow::{bail, Context, Result};
use clap::Args;

/// The flags of `dsdnet bench serve`.
#[derive(Args)]
pub struct ServeBenchArgs {
    /// Run folder (from `dsdnet train`).
    #[arg(long)]
    run: PathBuf,
    /// The dataset whose images are sent (default: the one the run was trained on, as its
    /// run.json names it).
    #[arg(long)]
    data: Option<PathBuf>,
    /// Concurrent clients of the second phase.
    #[arg(long, default_value_t = 32)]
    clients: usize,
    /// Seconds each phase lasts.
    #[arg(long, default_value_t = 60.0)]
    seconds: f64,
    /// Distinct images sent in turn (the dataset's first ones).
    #[arg(long, default_value_t = 16)]
    images: usize,
    /// The query string of every request, e.g. `joining=stop` (default: the offline
    /// roll-out with the motion's rows).
    #[arg(long, default_value = "")]
    query: String,
    /// The server's batch size.
    #[arg(long, default_value_t = 32)]
    max_batch: usize,
    /// The server's longest wait for requests being read (ms).
    #[arg(long, default_value_t = 2)]
    max_wait_ms: u64,
    /// Write the figures as JSON too.
    #[arg(long)]
    json: Option<PathBuf>,
}

/// Measures a server on the run with the dataset's images.
pub fn run(args: ServeBenchArgs) -> Result<()> {
    if !(1..=serve::load::MAX_CLIENTS).contains(&args.clients)
        || !(0.1..=600.0).contains(&args.seconds)
        || !(1..=1024).contains(&args.images)
    {
        bail!(
            "--clients must be 1 to {}, --seconds 0.1 to 600 and --images 1 to 1024",
            serve::load::MAX_CLIENTS
        );
    }
    limits::keep_freed_memory();
    let predictor = models::Predictor::load(&args.run)?;
    let data = args.data.clone().unwrap_or(predictor.run.data.path.clone());
    let dataset = datasets::Dataset::load(&data).with_context(|| {
        format!(
            "the images to send (give --data if {} has moved)",
            data.display()
        )
    })?;
    let images = (0..args.images.min(dataset.len()))
        .map(|i| tasks::raster::image_png(&dataset.image_of(i)))
        .collect::<Result<Vec<_>, _>>()?;
    let task = predictor.run.data.task.name();
    let config = serve::ServeConfig {
        max_batch: args.max_batch,
        max_wait: Duration::from_millis(args.max_wait_ms),
        ..Default::default()
    };
    let bench = serve::bench_server(
        predictor,
        config,
        images,
        args.clients,
        Duration::from_secs_f64(args.seconds),
        args.query.trim_start_matches('?'),
    )?;
    for r in [&bench.one_client, &bench.concurrent] {
        say!(
            "{task}, {} client(s): {:.1} requests/s, p50 {:.2} ms, p99 {:.2} ms, max {:.1} ms, {} errors ({} requests in {:.1} s){}",
            r.clients,
            r.requests_per_s,
            r.p50_ms,
            r.p99_ms,
            r.max_ms,
            r.errors,
            r.requests,
            r.seconds,
            r.first_error.as_deref().map(|e| format!("; first error: {e}")).unwrap_or_default()
        );
    }
    say!(
        "{task}: {:.2}x the requests/s of one client, {:.1} images per batch under load, {} threads",
        bench.ratio,
        bench.mean_batch,
        rayon::current_num_threads()
    );
    if let Some(path) = &args.json {
        fsio::write_json(path, &bench)?;
    }
    Ok(())
}
