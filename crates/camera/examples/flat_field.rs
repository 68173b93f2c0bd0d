//! A colour image with its uneven light divided out (what a pick-and-place network reads).
//!
//! `cargo run --release -p camera --example flat_field -- input.png flat.png`

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let [input, out] = args.as_slice() else {
        return Err("usage: flat_field IN_PNG OUT_PNG".into());
    };
    let rgb = image::open(input)?.to_rgb8();
    let (w, h) = (rgb.width() as usize, rgb.height() as usize);
    // Channels first, as the networks read images.
    let mut planes = vec![0u8; 3 * w * h];
    for (i, p) in rgb.pixels().enumerate() {
        for k in 0..3 {
            planes[k * w * h + i] = p.0[k];
        }
    }
    camera::flat_field(&mut planes, [3, h, w]);
    let flat = image::RgbImage::from_fn(w as u32, h as u32, |x, y| {
        let i = y as usize * w + x as usize;
        image::Rgb([planes[i], planes[w * h + i], planes[2 * w * h + i]])
    });
    flat.save(out)?;
    println!("{out}: {w}x{h}");
    Ok(())
}
