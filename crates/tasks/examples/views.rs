//! One pick-and-place scene drawn both ways, side by side and enlarged 3x, as a PNG:
//! `cargo run --release -p tasks --example views -- docs/figures/pickplace-views.png`.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use tasks::pickplace::{generate, Layout, PickPlaceConfig};
use tasks::raster::{image_png, Image};
use tasks::View;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let out = std::env::args()
        .nth(1)
        .unwrap_or_else(|| "pickplace-views.png".into());
    let mut rng = ChaCha8Rng::seed_from_u64(4);
    let mut scene = generate(&mut rng, &PickPlaceConfig::new(Layout::Random), 3);
    let views: Vec<Image> = View::ALL
        .into_iter()
        .map(|view| {
            scene.view = view;
            scene.render()
        })
        .collect();
    let png = image_png(&side_by_side(&views, 3, 12))?;
    std::fs::write(&out, png)?;
    println!(
        "{out}: {} (left) and {} (right)",
        View::ALL[0].name(),
        View::ALL[1].name()
    );
    Ok(())
}

/// The images next to each other, each pixel `scale` x `scale`, `gap` white pixels apart.
fn side_by_side(images: &[Image], scale: usize, gap: usize) -> Image {
    let (h, w) = (images[0].height * scale, images[0].width * scale);
    let width = images.len() * w + (images.len() - 1) * gap;
    let mut data = vec![255u8; 3 * h * width];
    for (k, img) in images.iter().enumerate() {
        for r in 0..h {
            for c in 0..w {
                let p = img.rgb(r / scale, c / scale);
                for (ch, v) in p.into_iter().enumerate() {
                    data[ch * h * width + r * width + k * (w + gap) + c] = v;
                }
            }
        }
    }
    Image {
        channels: 3,
        height: h,
        width,
        data,
    }
}
