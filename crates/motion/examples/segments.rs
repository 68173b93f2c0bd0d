//! A segmented motion: build one from values and boundaries, walk its segments, read it as an
//! ndarray and find the jumps where one segment hands over to the next.
//!
//!     cargo run --release -p motion --example segments

use motion::Motion;

fn main() -> Result<(), motion::MotionError> {
    // A 2-DoF knife path of three strokes: down, up, down again 0.3 to the right, each
    // sampled at 5 steps, each stroke starting from where it was drawn (not where the last
    // one ended), as DSDNet's segments do.
    let stroke = |x: f64, from: f64, to: f64| -> Vec<f64> {
        (0..5)
            .flat_map(|k| [x, from + (to - from) * k as f64 / 4.0])
            .collect()
    };
    let values = [
        stroke(0.0, 1.0, 0.0),
        stroke(0.05, 0.0, 1.0),
        stroke(0.3, 1.0, 0.0),
    ]
    .concat();
    let motion = Motion::segmented(values, 2, vec![0, 5, 10, 15])?;
    println!(
        "{} steps of {} DoFs in {} segments",
        motion.steps(),
        motion.dofs(),
        motion.segment_count()
    );
    for (k, segment) in motion.segments().enumerate() {
        println!(
            "segment {k}: rows {:?}, from {:?} to {:?}",
            motion.segment_rows(k),
            segment.first().unwrap_or_default(),
            segment.last().unwrap_or_default()
        );
    }
    // The hand-overs: how far each segment starts from where the one before it ended.
    for k in 1..motion.segment_count() {
        let (end, start) = (motion.segment(k - 1).last(), motion.segment(k).first());
        if let (Some(end), Some(start)) = (end, start) {
            let jump = end
                .iter()
                .zip(start)
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f64::max);
            println!("boundary {k}: position jump {jump:.2}");
        }
    }
    // The same numbers as a (T, D) ndarray, without a copy: the lowest point of each DoF.
    let view = motion.positions().view();
    for (j, column) in view.columns().into_iter().enumerate() {
        let low = column.iter().copied().fold(f64::INFINITY, f64::min);
        println!("DoF {j}: lowest {low:.2}");
    }
    Ok(())
}
