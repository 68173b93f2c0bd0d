//! Learning curves drawn to a PNG, as `dsdnet train` draws `curves.png`.
//!
//! `cargo run --release -p report --example curves -- curves.png`

use report::{learning_curves, Series};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let out = std::env::args()
        .nth(1)
        .unwrap_or_else(|| "curves.png".into());
    let curve = |label: &str, start: f64, floor: f64| Series {
        label: label.into(),
        points: (1..=40)
            .map(|e| (e as f64, floor + start * (-(e as f64) / 8.0).exp()))
            .collect(),
    };
    let losses = [curve("train", 3.0, 0.2), curve("validation", 3.2, 0.35)];
    let rmse = curve("validation motion RMSE", 0.2, 0.02);
    let png = learning_curves("an example run", &losses, &rmse, Some(40.0))?;
    std::fs::write(&out, &png)?;
    println!("{out}: {} bytes", png.len());
    Ok(())
}
