//! Runs one three-segment motion through the online executor with stop joining, smooth
//! joining and arrival with via points (the lift and the traverse pass their corners within
//! 0.05, the stroke down arrives within 0.001), at a 500 Hz controller rate, and prints what
//! changes at the boundaries.
//!
//!     cargo run --release -p dmp --example executor

use dmp::{execute, fit, DmpBatch, DmpConfig, ExecutorConfig, SwitchAt, ViaPoints};

fn main() -> Result<(), dmp::DmpError> {
    let config = DmpConfig::new(2, 20, 7.0, 0.015)?;
    // Up, over, down: three strokes of a cut, each fitted to its own polyline.
    let strokes: [&[f64]; 3] = [
        &[0.2, 0.0, 0.2, 0.6],
        &[0.2, 0.6, 0.4, 0.6],
        &[0.4, 0.6, 0.4, 0.0],
    ];
    let dmps = strokes
        .iter()
        .map(|path| fit(&config, path))
        .collect::<Result<Vec<_>, _>>()?;
    let segments = DmpBatch::from_dmps(&config, &dmps)?;
    let dt = 1.0 / 500.0;
    for (name, options) in [
        ("stop", ExecutorConfig::stop()),
        ("smooth", ExecutorConfig::smooth(dmp::DEFAULT_SWITCH_AT)),
        (
            "via",
            ExecutorConfig::smooth_at(SwitchAt::Arrive {
                within: 0.001,
                via: Some(ViaPoints {
                    down: 1,
                    within: 0.05,
                }),
            }),
        ),
    ] {
        let run = execute(&segments, segments.len(), &options, dt)?;
        let end = &run.y[run.y.len() - 2..];
        println!(
            "{name:>6}: {:.3} s, ends at ({:.4}, {:.4}), velocity jumps at the boundaries {:?}",
            run.duration(),
            end[0],
            end[1],
            run.boundaries
                .iter()
                .map(|b| format!("{:.3}", b.velocity_jump))
                .collect::<Vec<_>>()
        );
    }
    Ok(())
}
