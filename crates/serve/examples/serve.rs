//! A run behind HTTP, measured for a second from this process:
//!
//! ```sh
//! dsdnet generate --task cutting --count 80 --out /tmp/cut80
//! dsdnet train --data /tmp/cut80 --out /tmp/cut80-run --epochs 2
//! cargo run --release -p serve --example serve -- /tmp/cut80-run /tmp/cut80
//! ```
//!
//! It starts a server on a free loopback port, sends the run's own dataset images from one
//! client and then from 8 at once, and prints requests/s, latency and the batch size.

use std::time::Duration;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let run = args
        .next()
        .ok_or("usage: serve RUN [DATA] (a run folder from dsdnet train, its dataset)")?;
    let predictor = models::Predictor::load(run.as_ref())?;
    // The dataset as run.json names it (relative to where `dsdnet train` ran), unless given.
    let data = args
        .next()
        .map_or(predictor.run.data.path.clone(), std::path::PathBuf::from);
    let data = datasets::Dataset::load(&data)?;
    let images = (0..data.len().min(8))
        .map(|i| tasks::raster::image_png(&data.image_of(i)))
        .collect::<Result<Vec<_>, _>>()?;
    let bench = serve::bench_server(
        predictor,
        serve::ServeConfig::default(),
        images,
        8,
        Duration::from_secs(1),
        "joining=stop",
    )?;
    for r in [&bench.one_client, &bench.concurrent] {
        println!(
            "{} client(s): {:.0} requests/s, p50 {:.2} ms, p99 {:.2} ms, {} errors",
            r.clients, r.requests_per_s, r.p50_ms, r.p99_ms, r.errors
        );
    }
    println!(
        "{:.2}x with 8 clients, {:.1} images per batch",
        bench.ratio, bench.mean_batch
    );
    Ok(())
}
