//! Batched prediction against one image at a time, on a trained run.
//!
//! `cargo run --release -p models --example predict_batch -- RUN DATA [BATCH]`: loads the
//! run folder RUN (from `dsdnet train`) and the dataset folder DATA, then times
//! [`models::Predictor::predict_batch`] on BATCH images (default 64) against BATCH calls of
//! [`models::Predictor::predict`].

use std::time::Instant;

use datasets::Dataset;
use models::Predictor;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let (Some(run), Some(data)) = (args.next(), args.next()) else {
        return Err("usage: predict_batch RUN DATA [BATCH]".into());
    };
    let batch: usize = args.next().as_deref().unwrap_or("64").parse()?;
    // As `dsdnet predict --images` and Python's `Run` do (`KEEP_FREED=0` leaves it out).
    if std::env::var("KEEP_FREED").as_deref() != Ok("0") {
        println!("keep freed memory: {}", limits::keep_freed_memory());
    }
    let predictor = Predictor::load(run.as_ref())?;
    let dataset = Dataset::load(data.as_ref())?;
    let images: Vec<tasks::Image> = (0..batch)
        .map(|i| dataset.image_of(i % dataset.len()))
        .collect();
    predictor.predict_batch(&images)?;
    let repeats: usize = match std::env::var("REPEATS") {
        Ok(v) => v.parse()?,
        Err(_) => 5,
    };
    let start = Instant::now();
    for _ in 0..repeats {
        predictor.predict_batch(&images)?;
    }
    let t_batch = start.elapsed().as_secs_f64() / repeats as f64;
    let start = Instant::now();
    for _ in 0..repeats {
        for image in &images {
            predictor.predict(image)?;
        }
    }
    let t_single = start.elapsed().as_secs_f64() / repeats as f64;
    println!(
        "{batch} images: one batch {:.1} ms ({:.3} ms an image), one at a time {:.1} ms: {:.2}x",
        t_batch * 1e3,
        t_batch * 1e3 / batch as f64,
        t_single * 1e3,
        t_single / t_batch
    );
    Ok(())
}
