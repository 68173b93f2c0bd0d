//! Checks a request against the memory limit before allocating it.
//!
//! `cargo run --release -p limits --example limits`, or with another limit:
//! `DSDNET_MEMORY_LIMIT=1M cargo run --release -p limits --example limits`.

fn main() {
    let limit = match limits::memory_limit() {
        Ok(limit) => limit,
        Err(e) => {
            eprintln!("error: {e}");
            std::process::exit(2);
        }
    };
    println!("memory limit: {}", limits::human(limit));
    for side in [100usize, 10_000, 1_000_000] {
        let bytes = limits::bytes_of::<f32>(&[3, side, side]);
        match limits::check(bytes, || format!("a 3 x {side} x {side} image")) {
            Ok(()) => println!("{side} x {side}: {} fits", limits::human(bytes)),
            Err(e) => println!("{side} x {side}: refused: {e}"),
        }
    }
}
