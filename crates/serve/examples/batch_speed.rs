//! What batching buys on this machine: the batched predictor's time per image at batch sizes
//! 1 to 32 (the same image repeated, 20 timed calls each after 5 untimed ones), the bound on
//! what a server's batches can gain (docs/serve.md, "Load"):
//!
//! ```sh
//! cargo run --release -p serve --example batch_speed -- RUN DATA
//! ```

use std::time::Instant;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let (Some(run), Some(data)) = (args.next(), args.next()) else {
        return Err("usage: batch_speed RUN DATA (a run folder and a dataset of its task)".into());
    };
    limits::keep_freed_memory();
    let predictor = models::Predictor::load(run.as_ref())?;
    let image = datasets::Dataset::load(data.as_ref())?.image_of(0);
    println!(
        "{} {:?}, {} rayon thread(s)",
        predictor.run.data.task.name(),
        predictor.image_shape(),
        rayon::current_num_threads()
    );
    for batch in [1usize, 4, 8, 16, 32] {
        let images = vec![image.clone(); batch];
        for _ in 0..5 {
            predictor.predict_batch(&images)?;
        }
        let start = Instant::now();
        let calls = 20;
        for _ in 0..calls {
            predictor.predict_batch(&images)?;
        }
        let ms = start.elapsed().as_secs_f64() * 1e3 / calls as f64;
        println!(
            "batch {batch:2}: {ms:6.2} ms, {:.3} ms per image",
            ms / batch as f64
        );
    }
    Ok(())
}
