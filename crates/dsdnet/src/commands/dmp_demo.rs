//! `dsdnet dmp demo`: the paper's Fig. 2 on the zig-zag of its `generate_jagged_reconstruction.py`.
//!
//! A discontinuous 6-point zig-zag is reproduced by single DMPs with 10-500 basis functions
//! (ay 18, dt 0.01) and by 5 segment DMPs with 2 basis functions each (ay 3.4, dt 0.05). The
//! single DMP needs many basis functions and very large weights and still misses the corners;
//! the segments need 20 weights in a narrow range.

use std::path::PathBuf;

use anyhow::Result;
use clap::Args;
use dmp::{fit, rollout_motions, DmpBatch, DmpConfig, Integrator, SegmentStart};
use report::{basis_study_figure, BasisStudy, Series};

use crate::io::write_file;

/// The zig-zag of the paper's Fig. 2.
const ZIGZAG: [(f64, f64); 6] = [
    (0.0, 0.0),
    (0.5, 0.7),
    (0.9, 0.1),
    (1.2, 0.9),
    (1.6, 0.2),
    (2.0, 0.8),
];
const SINGLE_BFS: [usize; 8] = [10, 25, 50, 100, 200, 300, 400, 500];

#[derive(Args)]
pub struct DemoArgs {
    /// Output folder for fig2.png and fig2.csv.
    #[arg(long, default_value = "results/dmp-demo")]
    out: PathBuf,
}

/// One row of the table.
struct Row {
    label: String,
    n_bfs: usize,
    rmse_segmented: f64,
    rmse_demo: f64,
    weight_range: f64,
    points: Vec<(f64, f64)>,
}

/// Pooled RMSE over all DoFs of two equally long row-major trajectories.
fn rmse(a: &[f64], b: &[f64]) -> f64 {
    let sum: f64 = a.iter().zip(b).map(|(x, y)| (x - y) * (x - y)).sum();
    (sum / a.len() as f64).sqrt()
}

/// The zig-zag at normalised time s ∈ [0, 1], every edge taking the same time.
fn zigzag_at(s: f64) -> (f64, f64) {
    let edges = (ZIGZAG.len() - 1) as f64;
    let u = (s * edges).clamp(0.0, edges);
    let i = (u.floor() as usize).min(ZIGZAG.len() - 2);
    let f = u - i as f64;
    let (a, b) = (ZIGZAG[i], ZIGZAG[i + 1]);
    (a.0 + f * (b.0 - a.0), a.1 + f * (b.1 - a.1))
}

fn weight_range(w: impl Iterator<Item = f64>) -> f64 {
    let (lo, hi) = w.fold((f64::MAX, f64::MIN), |(l, h), v| (l.min(v), h.max(v)));
    hi - lo
}

fn to_points(y: &[f64]) -> Vec<(f64, f64)> {
    y.chunks_exact(2).map(|p| (p[0], p[1])).collect()
}

pub fn run(args: &DemoArgs) -> Result<()> {
    let path: Vec<f64> = ZIGZAG.iter().flat_map(|&(x, y)| [x, y]).collect();

    // Reference: one 2-basis DMP per edge, each starting at its own y0.
    let seg_config = DmpConfig::new(2, 2, 3.4, 0.05)?;
    let segments = ZIGZAG
        .windows(2)
        .map(|e| fit(&seg_config, &[e[0].0, e[0].1, e[1].0, e[1].1]))
        .collect::<Result<Vec<_>, _>>()?;
    let batch = DmpBatch::from_dmps(&seg_config, &segments)?;
    let mut integ = Integrator::new(&seg_config)?;
    let motions = rollout_motions(
        &mut integ,
        &batch,
        segments.len(),
        &[segments.len()],
        SegmentStart::OwnStart,
    )?;
    let reference = motions.positions.item(0).to_vec();
    let steps = reference.len() / 2;
    let demo: Vec<f64> = (0..steps)
        .flat_map(|t| {
            let (x, y) = zigzag_at((t + 1) as f64 / steps as f64);
            [x, y]
        })
        .collect();

    let mut rows = vec![Row {
        label: format!("{} segments x 2 bf", segments.len()),
        n_bfs: 2 * segments.len(),
        rmse_segmented: 0.0,
        rmse_demo: rmse(&reference, &demo),
        weight_range: weight_range(batch.w.iter().copied()),
        points: to_points(&reference),
    }];
    for n_bfs in SINGLE_BFS {
        let config = DmpConfig::new(2, n_bfs, 18.0, 0.01)?;
        let dmp = fit(&config, &path)?;
        let y = Integrator::new(&config)?.rollout(&dmp)?.y;
        anyhow::ensure!(y.len() == reference.len(), "roll-out lengths differ");
        rows.push(Row {
            label: format!("single DMP ({n_bfs} bf)"),
            n_bfs,
            rmse_segmented: rmse(&y, &reference),
            rmse_demo: rmse(&y, &demo),
            weight_range: weight_range(dmp.w.iter().flatten().copied()),
            points: to_points(&y),
        });
    }

    say!("Fig. 2: the zig-zag reproduced by single DMPs (ay 18, dt 0.01) and 5 segment DMPs (2 bf, ay 3.4, dt 0.05)");
    say!(
        "{:<26} {:>8} {:>18} {:>18} {:>14}",
        "motion",
        "weights",
        "RMSE vs segmented",
        "RMSE vs zig-zag",
        "w range"
    );
    for r in &rows {
        say!(
            "{:<26} {:>8} {:>18.5} {:>18.5} {:>14.2}",
            r.label,
            r.n_bfs * 2,
            r.rmse_segmented,
            r.rmse_demo,
            r.weight_range
        );
    }

    let header: Vec<String> = [
        "motion",
        "n_weights",
        "rmse_vs_segmented",
        "rmse_vs_zigzag",
        "weight_range",
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    let mut csv = csv::Writer::from_writer(Vec::new());
    csv.write_record(&header)?;
    for r in &rows {
        csv.write_record([
            r.label.clone(),
            (r.n_bfs * 2).to_string(),
            r.rmse_segmented.to_string(),
            r.rmse_demo.to_string(),
            r.weight_range.to_string(),
        ])?;
    }
    let table = csv.into_inner()?;

    let singles = &rows[1..];
    let study = BasisStudy {
        demonstration: ZIGZAG.to_vec(),
        segmented: Series {
            label: rows[0].label.clone(),
            points: rows[0].points.clone(),
        },
        singles: singles
            .iter()
            .map(|r| Series {
                label: format!("{} bf", r.n_bfs),
                points: r.points.clone(),
            })
            .collect(),
        rmse: singles
            .iter()
            .map(|r| (r.n_bfs as f64, r.rmse_segmented))
            .collect(),
        weight_range: singles
            .iter()
            .map(|r| (r.n_bfs as f64, r.weight_range))
            .collect(),
        segmented_weight_range: rows[0].weight_range,
    };
    let png = basis_study_figure(&study)?;
    write_file(&args.out.join("fig2.csv"), &table)?;
    write_file(&args.out.join("fig2.png"), &png)?;
    eprintln!(
        "wrote {} and {}",
        args.out.join("fig2.png").display(),
        args.out.join("fig2.csv").display()
    );
    Ok(())
}
