//! Pick-and-place top views drawn the way the authors' generator draws them (reference §5.2,
//! `Map.plot(hide_borders=True)`): a 12x12-inch matplotlib figure at 100 dpi, the axes at
//! matplotlib's default subplot box with limits [0, 100] on both axes and the ticks hidden,
//! saved with a tight bounding box as JPEG, reloaded, resized to 150x150 with Pillow's
//! default (bicubic) filter and saved as JPEG again.
//!
//! The figure is 1200x1200 pixels and the axes box spans columns 150..1080 and rows
//! 144..1068 (left 0.125, right 0.9, bottom 0.11, top 0.88): 9.3 pixels per map unit across
//! and 9.24 down, 1.5 in both directions once resized. The tight box crops to the axes with
//! their spines (0.8 pt, 1.11 px, black); the top and left spines stay in the saved image as
//! a light grey line after the resize, the bottom and right ones fall outside it. The
//! target and the blocks are matplotlib patches drawn with `color=`: filled and outlined in
//! their colour with the patch's 1 pt line.

use fast_image_resize::images::Image as FrImage;
use fast_image_resize::{FilterType, PixelType, ResizeAlg, ResizeOptions, Resizer};
use image::ImageFormat;
use jpeg_encoder::{ColorType, Encoder, SamplingFactor};
use tiny_skia::{PathBuilder, Pixmap, Rect, Stroke, Transform};

use crate::pickplace::{
    PickPlaceScene, BLOCK_SIZE, IMAGE_SIZE, MAP_SIZE, TARGET_RADIUS, TARGET_RGB,
};
use crate::raster::{paint, Image, Rgb};

/// Pixels per inch of the figure.
const DPI: f64 = 100.0;
/// The axes box in figure pixels, left/right columns and top/bottom rows.
const AXES: [f64; 4] = [150.0, 1080.0, 144.0, 1068.0];
/// matplotlib's spine width, 0.8 pt.
const SPINE: f64 = 0.8 * DPI / 72.0;
/// A patch's edge width, 1 pt.
const PATCH_EDGE: f64 = DPI / 72.0;
/// Pillow's default JPEG quality, which both saves use.
pub const JPEG_QUALITY: u8 = 75;

/// The saved figure's size: the axes box, the top and left spines' outer halves included.
fn saved_size() -> (u32, u32) {
    (
        (AXES[1] - AXES[0]).round() as u32,
        (AXES[3] - AXES[2]).round() as u32,
    )
}

/// Map `(x, y)` to saved-figure `(col, row)` pixels.
fn to_figure(x: f64, y: f64) -> [f32; 2] {
    let half = SPINE / 2.0;
    let sx = (AXES[1] - AXES[0]) / MAP_SIZE;
    let sy = (AXES[3] - AXES[2]) / MAP_SIZE;
    [(half + x * sx) as f32, (half + (MAP_SIZE - y) * sy) as f32]
}

/// The scene as the authors' generator draws it, `3 x 150 x 150`.
pub fn render(scene: &PickPlaceScene) -> Image {
    let (w, h) = saved_size();
    let figure = draw_figure(scene);
    let saved = jpeg_round_trip(&figure, w, h, JPEG_QUALITY);
    let small = resize(saved, w, h, IMAGE_SIZE as u32);
    let n = IMAGE_SIZE as u32;
    let stored = jpeg_round_trip(&small, n, n, JPEG_QUALITY);
    channels_first(&stored, IMAGE_SIZE, IMAGE_SIZE)
}

/// Pillow's `resize` with its default filter for RGB images: bicubic (a = -0.5), its support
/// widened by the scale when shrinking.
fn resize(rgb: Vec<u8>, w: u32, h: u32, side: u32) -> Vec<u8> {
    let src = FrImage::from_vec_u8(w, h, rgb, PixelType::U8x3).expect("sized buffer");
    let mut dst = FrImage::new(side, side, PixelType::U8x3);
    Resizer::new()
        .resize(
            &src,
            &mut dst,
            &ResizeOptions::new().resize_alg(ResizeAlg::Convolution(FilterType::CatmullRom)),
        )
        .expect("same pixel type");
    dst.into_vec()
}

/// The saved figure before its JPEG encoding: white axes, the target, the blocks, the top and
/// left spines.
fn draw_figure(scene: &PickPlaceScene) -> Vec<u8> {
    let (w, h) = saved_size();
    let mut pixmap = Pixmap::new(w, h).expect("non-empty");
    pixmap.fill(tiny_skia::Color::WHITE);
    let edge = Stroke {
        width: PATCH_EDGE as f32,
        ..Stroke::default()
    };
    let mut patch = |path: tiny_skia::Path, color: Rgb| {
        let p = paint(color);
        pixmap.fill_path(
            &path,
            &p,
            tiny_skia::FillRule::Winding,
            Transform::identity(),
            None,
        );
        pixmap.stroke_path(&path, &p, &edge, Transform::identity(), None);
    };
    let sx = ((AXES[1] - AXES[0]) / MAP_SIZE) as f32;
    let sy = ((AXES[3] - AXES[2]) / MAP_SIZE) as f32;
    let [cx, cy] = to_figure(scene.target[0], scene.target[1]);
    let r = TARGET_RADIUS as f32;
    // The axes stretch x and y a little differently: the disc is an ellipse, as in theirs.
    if let Some(disc) = Rect::from_ltrb(cx - r * sx, cy - r * sy, cx + r * sx, cy + r * sy)
        .and_then(PathBuilder::from_oval)
    {
        patch(disc, TARGET_RGB);
    }
    for b in &scene.blocks {
        let [left, top] = to_figure(b.corner[0], b.corner[1] + BLOCK_SIZE);
        let rect = Rect::from_xywh(left, top, BLOCK_SIZE as f32 * sx, BLOCK_SIZE as f32 * sy);
        if let Some(rect) = rect {
            patch(PathBuilder::from_rect(rect), b.color.rgb());
        }
    }
    let spine = SPINE as f32;
    let black = paint([0, 0, 0]);
    for rect in [
        Rect::from_xywh(0.0, 0.0, w as f32, spine),
        Rect::from_xywh(0.0, 0.0, spine, h as f32),
    ]
    .into_iter()
    .flatten()
    {
        pixmap.fill_rect(rect, &black, Transform::identity(), None);
    }
    pixmap
        .data()
        .chunks_exact(4)
        .flat_map(|p| [p[0], p[1], p[2]])
        .collect()
}

/// Saves interleaved RGB as JPEG (4:2:0 chroma, as Pillow does at this quality) and reads
/// it back, as the generator's save and reload do.
pub fn jpeg_round_trip(rgb: &[u8], w: u32, h: u32, quality: u8) -> Vec<u8> {
    let mut bytes = Vec::new();
    let mut encoder = Encoder::new(&mut bytes, quality);
    encoder.set_sampling_factor(SamplingFactor::R_4_2_0);
    encoder
        .encode(rgb, w as u16, h as u16, ColorType::Rgb)
        .expect("an in-memory RGB image of this size encodes");
    image::load_from_memory_with_format(&bytes, ImageFormat::Jpeg)
        .expect("our own JPEG decodes")
        .to_rgb8()
        .into_raw()
}

/// Interleaved RGB as a channels-first [`Image`].
fn channels_first(rgb: &[u8], h: usize, w: usize) -> Image {
    let mut data = vec![0u8; 3 * h * w];
    for (i, p) in rgb.chunks_exact(3).enumerate() {
        for c in 0..3 {
            data[c * h * w + i] = p[c];
        }
    }
    Image {
        channels: 3,
        height: h,
        width: w,
        data,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::pickplace::{generate, Layout, PickPlaceConfig};
    use rand::SeedableRng;

    fn scene(seed: u64) -> PickPlaceScene {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        generate(&mut rng, &PickPlaceConfig::new(Layout::Random), 3)
    }

    /// Pixel `(row, col)` of a channels-first RGB image.
    fn at(img: &Image, row: usize, col: usize) -> [i32; 3] {
        let p = img.rgb(row, col);
        [p[0] as i32, p[1] as i32, p[2] as i32]
    }

    fn near(a: [i32; 3], b: Rgb, tol: i32) -> bool {
        a.iter().zip(b).all(|(&x, y)| (x - y as i32).abs() <= tol)
    }

    #[test]
    fn target_and_blocks_are_drawn_where_the_scene_says_in_their_colours() {
        for seed in 0..5 {
            let s = scene(seed);
            let img = render(&s);
            assert_eq!((img.channels, img.height, img.width), (3, 150, 150));
            let px = |x: f64, y: f64| {
                let [c, r] = crate::pickplace::world_to_pixel(x, y);
                (r.round() as usize, c.round() as usize)
            };
            let (r, c) = px(s.target[0], s.target[1]);
            let target_shows = s.blocks.iter().all(|b| {
                let [bx, by] = b.centre();
                (bx - s.target[0]).abs() > 4.0 || (by - s.target[1]).abs() > 4.0
            });
            if target_shows {
                assert!(
                    near(at(&img, r, c), TARGET_RGB, 40),
                    "seed {seed}: target {:?}",
                    at(&img, r, c)
                );
            }
            for b in &s.blocks {
                let [bx, by] = b.centre();
                let (r, c) = px(bx, by);
                assert!(
                    near(at(&img, r, c), b.color.rgb(), 40),
                    "seed {seed}: {:?} block {:?}",
                    b.color,
                    at(&img, r, c)
                );
                // Five units away from every block edge and the target, the map is white.
            }
            let empty = (0..100)
                .flat_map(|i| (0..100).map(move |j| (i as f64, j as f64)))
                .find(|&(x, y)| {
                    (5.0..95.0).contains(&x)
                        && (5.0..95.0).contains(&y)
                        && s.blocks.iter().all(|b| {
                            let [bx, by] = b.centre();
                            (bx - x).abs() > 8.0 || (by - y).abs() > 8.0
                        })
                        && (s.target[0] - x).hypot(s.target[1] - y) > 8.0
                })
                .unwrap();
            let (r, c) = px(empty.0, empty.1);
            assert!(
                near(at(&img, r, c), [255, 255, 255], 12),
                "seed {seed}: background {:?}",
                at(&img, r, c)
            );
        }
    }

    #[test]
    fn the_top_and_left_edges_are_light_grey_and_the_others_white() {
        let img = render(&scene(7));
        let mean = |pixels: &mut dyn Iterator<Item = (usize, usize)>| {
            let v: Vec<i32> = pixels
                .map(|(r, c)| at(&img, r, c).iter().sum::<i32>() / 3)
                .collect();
            v.iter().sum::<i32>() as f64 / v.len() as f64
        };
        let top = mean(&mut (20..130).map(|c| (0, c)));
        let left = mean(&mut (20..130).map(|r| (r, 0)));
        let bottom = mean(&mut (20..130).map(|c| (149, c)));
        let right = mean(&mut (20..130).map(|r| (r, 149)));
        assert!((150.0..245.0).contains(&top), "top edge {top}");
        assert!((150.0..245.0).contains(&left), "left edge {left}");
        assert!(
            bottom > 248.0 && right > 248.0,
            "bottom {bottom}, right {right}"
        );
    }

    #[test]
    fn the_same_scene_gives_the_same_bytes() {
        assert_eq!(render(&scene(3)), render(&scene(3)));
        assert_ne!(render(&scene(3)), render(&scene(4)));
    }
}
