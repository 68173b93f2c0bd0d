//! Two motions compared as the paper scores them: a corner path against a prediction that
//! cuts the corner and one that runs the same path at another speed.
//!
//! `cargo run --release -p metrics --example compare`

use metrics::{dtw, resampled_rmse, sampling_rmse, Positions};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    // A label: along x, then up y, 100 steps of 2 DoFs.
    let label: Vec<f64> = (0..100)
        .flat_map(|k| {
            let t = k as f64 / 99.0;
            if t < 0.5 {
                [2.0 * t, 0.0]
            } else {
                [1.0, 2.0 * t - 1.0]
            }
        })
        .collect();
    // A prediction that cuts the corner (the straight diagonal), 80 steps.
    let diagonal: Vec<f64> = (0..80)
        .flat_map(|k| {
            let t = k as f64 / 79.0;
            [t, t]
        })
        .collect();
    // The label's own path, twice as slow (200 steps).
    let slow: Vec<f64> = (0..200)
        .flat_map(|k| {
            let i = (k as f64 / 199.0 * 99.0).round() as usize;
            [label[2 * i], label[2 * i + 1]]
        })
        .collect();
    let label = Positions::new(&label, 2)?;
    for (name, pred) in [("cuts the corner", &diagonal), ("twice as slow", &slow)] {
        let pred = Positions::new(pred, 2)?;
        let figures = dtw(label, pred)?;
        println!(
            "{name:>16}: RMSE {:.4} (authors' sampling), {:.4} (resampled); DTW {:.3} (per DoF), {:.4} (per path step)",
            sampling_rmse(label, pred)?,
            resampled_rmse(label, pred, 100),
            figures.per_dof,
            figures.normalized
        );
    }
    Ok(())
}
