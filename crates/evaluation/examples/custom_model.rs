//! Scores models of one's own through the same path as a trained run: implement
//! [`MotionModel`] (a name, and the motion for one sample) and pass it to [`evaluate`].
//!
//!     cargo run --release -p evaluation --example custom_model
//!
//! Two toy models on 20 generated cutting scenes: the label with noise on every position (it
//! keeps the cuts while the noise is small), and a straight line from the label's start to
//! its end (it cuts nothing). The ground truth goes first, as the yardstick.

use datasets::{Dataset, DatasetSpec};
use dmp::Motion;
use evaluation::{evaluate, GroundTruth, ModelMotion, MotionModel, Summary};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// The ground-truth motion with uniform noise of at most `amplitude` on every position.
struct NoisyLabel {
    amplitude: f64,
    seed: u64,
}

impl MotionModel for NoisyLabel {
    fn name(&self) -> String {
        format!("label ± {}", self.amplitude)
    }

    fn motion(&self, dataset: &Dataset, index: usize) -> evaluation::Result<ModelMotion> {
        // One generator per sample: the motion does not depend on the order of the calls.
        let mut rng = ChaCha8Rng::seed_from_u64(self.seed);
        rng.set_stream(index as u64);
        // The label as a (T, D) ndarray view, moved point by point.
        let label = dataset.motion_of(index).view();
        let noisy = label.mapv(|y| y + self.amplitude * (2.0 * rng.random::<f64>() - 1.0));
        Ok(ModelMotion {
            motion: Motion::from_array(noisy)?,
            count: Some(dataset.segments().count[index] as usize),
            timing: None,
        })
    }
}

/// A straight line from the label's first position to its last, in `steps` steps.
struct StraightLine {
    steps: usize,
}

impl MotionModel for StraightLine {
    fn name(&self) -> String {
        "straight line".into()
    }

    fn motion(&self, dataset: &Dataset, index: usize) -> evaluation::Result<ModelMotion> {
        let label = dataset.motion_of(index);
        let d = label.dofs();
        let (start, end) = (label.row(0), label.row(label.steps() - 1));
        let positions = (0..self.steps)
            .flat_map(|k| {
                let s = k as f64 / (self.steps - 1) as f64;
                (0..d).map(move |i| start[i] + s * (end[i] - start[i]))
            })
            .collect();
        Ok(ModelMotion {
            motion: Motion::new(positions, d)?,
            count: None,
            timing: None,
        })
    }
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let spec = DatasetSpec::paper(tasks::TaskKind::Cutting, 20, 7);
    let data = datasets::generate(&spec, &|| {})?;
    let rows: Vec<usize> = (0..data.len()).collect();
    let models: [&dyn MotionModel; 4] = [
        &GroundTruth,
        &NoisyLabel {
            amplitude: 0.002,
            seed: 1,
        },
        &NoisyLabel {
            amplitude: 0.05,
            seed: 1,
        },
        &StraightLine { steps: 100 },
    ];
    println!("{} {} scenes (seed {})\n", data.len(), spec.task, spec.seed);
    println!(
        "{:<16} {:>9} {:>9} {:>12} {:>18} {:>12}",
        "model", "RMSE", "DTW", "DTW / step", "success %", "count right"
    );
    for model in models {
        let (_samples, summary) = evaluate(model, &data, &rows, &|| {})?;
        println!("{}", row(&model.name(), &summary));
    }
    Ok(())
}

/// One line of the table.
fn row(name: &str, s: &Summary) -> String {
    let errors = s.errors.map_or_else(
        || format!("{:>9} {:>9} {:>12}", "–", "–", "–"),
        |e| format!("{:>9.4} {:>9.4} {:>12.5}", e.rmse, e.dtw, e.dtw_normalized),
    );
    let count = s
        .count_accuracy
        .map_or_else(|| "–".into(), |a| format!("{:.0} %", 100.0 * a));
    let success = format!(
        "{:.2} ({}/{})",
        100.0 * s.success_rate,
        s.successes,
        s.total
    );
    format!("{name:<16} {errors} {success:>18} {count:>12}")
}
