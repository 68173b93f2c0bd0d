//! A photograph and its camera's calibration to the network's input, written as a PNG.
//!
//! `cargo run --release -p camera --example rectify -- photo.png camera.json pickplace-random input.png`

use std::path::PathBuf;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let [photo, calib, task, out] = args.as_slice() else {
        return Err("usage: rectify PHOTO CAMERA_JSON TASK OUT_PNG".into());
    };
    let photo = image::open(photo)?.to_rgb8();
    let calib = camera::Calibration::load(&PathBuf::from(calib))?;
    let task = tasks::TaskKind::parse_synthetic(task)?;
    let input = camera::network_input(&photo, &calib, task)?;
    std::fs::write(out, tasks::raster::image_png(&input)?)?;
    println!("{out}: {}x{}x{}", input.channels, input.height, input.width);
    Ok(())
}
