//! One cutting motion executed with stop joining and with smooth joining: the paths, and the
//! speed profiles below (docs/figures/joining-cutting.png).
//!
//!     cargo run --release -p evaluation --example joining -- [RUN] [OUT.png]
//!
//! With a run folder (`reproduce/cutting/runs/dsdnet` of `dsdnet reproduce`) the motion is the
//! run's prediction for a fresh cutting scene; without one it is that scene's label.

use std::path::PathBuf;

use dmp::{execute, ExecutorConfig};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let run = args.next().map(PathBuf::from);
    let out = args
        .next()
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from("joining-cutting.png"));
    let spec = datasets::DatasetSpec::paper(tasks::TaskKind::Cutting, 1, 7);
    let data = datasets::generate(&spec, &|| {})?;
    let (segments, count, what) = match &run {
        Some(dir) => {
            let predictor = models::Predictor::load(dir)?;
            let p = predictor.predict(&data.image_of(0))?;
            (p.segments, p.count, "predicted")
        }
        None => {
            let batch = data.segment_batch(0)?;
            let n = data.segments().count[0] as usize;
            (batch, n, "label")
        }
    };
    let dt = segments.config.dt;
    let mut motions = Vec::new();
    for (label, options) in [
        ("stop", ExecutorConfig::stop()),
        ("smooth, switch at 1.0", ExecutorConfig::smooth(1.0)),
        ("smooth, switch at 0.7", ExecutorConfig::smooth(0.7)),
    ] {
        let e = execute(&segments, count, &options, dt)?;
        let d = e.n_dofs;
        let speed = (0..e.steps())
            .map(|k| {
                let v = &e.dy[k * d..(k + 1) * d];
                (
                    (k + 1) as f64 * dt,
                    v.iter().map(|x| x * x).sum::<f64>().sqrt(),
                )
            })
            .collect();
        println!("{label}: {:.2} s", e.duration());
        motions.push(report::ExecutedMotion {
            label: format!("{label} ({:.2} s)", e.duration()),
            path: e.y.chunks_exact(d).map(|p| (p[0], p[1])).collect(),
            speed,
            boundaries: e.boundaries.iter().map(|b| b.step as f64 * dt).collect(),
        });
    }
    let title = format!("one {what} cutting motion, {count} segments, three joinings");
    std::fs::write(&out, report::executed_motions(&title, &motions)?)?;
    println!("{}", out.display());
    Ok(())
}
