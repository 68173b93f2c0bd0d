//! Perturbations of a view that a real camera or another renderer brings, for training that
//! does not learn one way of drawing (`dsdnet train --augment`): frame lines and borders on
//! any of the edges, JPEG re-encoding, colour and brightness changes, blur and noise. None
//! moves anything in the scene, so the labels stay as they are.
//!
//! Every draw comes from the generator passed in; training seeds one per (run seed, epoch,
//! sample), so a run stays reproducible.

use image::{GrayImage, ImageBuffer, Luma};
use rand::{Rng, RngExt};

use crate::authors_view::jpeg_round_trip;
use crate::light;

names::value_enum! {
    /// How strongly training perturbs its images.
    #[derive(Default, Hash)]
    pub enum Augment : "augmentation" {
        /// The images as drawn (every run stored before augmentation existed).
        #[default]
        None,
        /// Each perturbation on about half of the images, at strengths a camera or another
        /// renderer plausibly brings.
        Default,
        /// More often and stronger.
        Strong,
    }
}

impl Augment {
    /// Every strength, weakest first.
    pub const ALL: [Augment; 3] = [Augment::None, Augment::Default, Augment::Strong];

    /// The strength's name (kebab-case).
    pub fn name(self) -> &'static str {
        self.into()
    }

    /// The ranges of this strength (`None` for [`Augment::None`]).
    fn ranges(self) -> Option<Ranges> {
        match self {
            Augment::None => None,
            Augment::Default => Some(Ranges {
                frame: 0.6,
                others: 0.3,
                frame_width: 3,
                jpeg_quality: (40, 95),
                gain: 0.06,
                shift: 12.0,
                blur_sigma: 0.8,
                noise_sigma: 4.0,
                falloff: 0.3,
                vignette: 0.2,
                shadow: 0.4,
            }),
            Augment::Strong => Some(Ranges {
                frame: 0.8,
                others: 0.5,
                frame_width: 5,
                jpeg_quality: (20, 95),
                gain: 0.15,
                shift: 30.0,
                blur_sigma: 1.4,
                noise_sigma: 10.0,
                falloff: 0.4,
                vignette: 0.3,
                shadow: 0.5,
            }),
        }
    }

    /// Perturbs a `channels x height x width` image in place (1 or 3 channels).
    pub fn apply<R: Rng + ?Sized>(
        self,
        image: &mut [u8],
        [channels, height, width]: [usize; 3],
        rng: &mut R,
    ) {
        let Some(r) = self.ranges() else { return };
        if image.len() != channels * height * width || height < 2 || width < 2 {
            return;
        }
        let shape = [channels, height, width];
        if rng.random::<f64>() < r.frame {
            edges(image, shape, r.frame_width, rng);
        }
        if rng.random::<f64>() < r.others {
            colour(image, shape, r.gain, r.shift, rng);
        }
        if rng.random::<f64>() < r.others {
            let sigma = 0.3 + (r.blur_sigma - 0.3) * rng.random::<f32>();
            blur(image, shape, sigma);
        }
        if rng.random::<f64>() < r.others {
            let quality = rng.random_range(r.jpeg_quality.0..=r.jpeg_quality.1);
            jpeg(image, shape, quality);
        }
        if rng.random::<f64>() < r.others {
            let sigma = r.noise_sigma * rng.random::<f64>();
            noise(image, sigma, rng);
        }
        lighting(image, shape, &r, rng);
    }
}

names::value_enum! {
    /// One perturbation at a fixed strength, on every image: how a model does under it
    /// (`dsdnet evaluate --view`). Its random parts (which edges, which colours) come from the
    /// generator passed in.
    #[derive(Hash)]
    pub enum Perturbation : "perturbation" {
        /// Lines 1 to 3 pixels wide at a random grey level on a random non-empty set of edges.
        Frame,
        /// JPEG at quality 50.
        Jpeg,
        /// A gain of 0.94 or 1.06 per channel and a brightness shift of +-12 grey levels.
        Colour,
        /// Gaussian blur of 0.7 pixels.
        Blur,
        /// Gaussian noise of 4 grey levels.
        Noise,
        /// Light falling off by 30 % from one side to the other, in a random direction.
        Gradient,
        /// Vignetting: 20 % darker at the corners.
        Vignette,
        /// Soft shadows beside the objects: 3 pixels away in a random direction, up to 35 %
        /// darker, blurred by 1.5 pixels.
        Shadow,
        /// A camera pitched by 5 degrees about a random axis in the image plane (keystone, the
        /// centre kept; a 45-degree field of view).
        Pitch,
    }
}

impl Perturbation {
    /// Every perturbation.
    pub const ALL: [Perturbation; 9] = [
        Perturbation::Frame,
        Perturbation::Jpeg,
        Perturbation::Colour,
        Perturbation::Blur,
        Perturbation::Noise,
        Perturbation::Gradient,
        Perturbation::Vignette,
        Perturbation::Shadow,
        Perturbation::Pitch,
    ];

    /// The perturbation's name (kebab-case).
    pub fn name(self) -> &'static str {
        self.into()
    }

    /// Perturbs a `channels x height x width` image in place (1 or 3 channels; an image of
    /// another size than the shape is left alone).
    pub fn apply<R: Rng + ?Sized>(self, image: &mut [u8], shape: [usize; 3], rng: &mut R) {
        let [c, h, w] = shape;
        if image.len() != c * h * w || h < 2 || w < 2 {
            return;
        }
        match self {
            Perturbation::Frame => {
                let edges = rng.random_range(1..16u8);
                frame(image, shape, 3, edges, rng)
            }
            Perturbation::Jpeg => jpeg(image, shape, 50),
            Perturbation::Colour => {
                let offset = if rng.random::<bool>() { 12.0 } else { -12.0 };
                for plane in image.chunks_mut(h * w).take(c) {
                    let g = if rng.random::<bool>() { 1.06 } else { 0.94 };
                    gain_shift(plane, g, offset);
                }
            }
            Perturbation::Blur => blur(image, shape, 0.7),
            Perturbation::Noise => noise(image, 4.0, rng),
            Perturbation::Gradient => {
                let angle = std::f64::consts::TAU * rng.random::<f64>();
                light::gradient(image, shape, 0.3, angle)
            }
            Perturbation::Vignette => light::vignette(image, shape, 0.2),
            Perturbation::Shadow => {
                let angle = std::f64::consts::TAU * rng.random::<f64>();
                let offset = [3.0 * angle.cos(), 3.0 * angle.sin()];
                light::shadows(image, shape, offset, 0.35, 1.5)
            }
            Perturbation::Pitch => {
                let axis = std::f64::consts::TAU * rng.random::<f64>();
                light::pitch(image, shape, 5.0, axis, 45.0)
            }
        }
    }
}

/// The ranges of one strength.
struct Ranges {
    /// Chance of redrawing the edges.
    frame: f64,
    /// Chance of each other perturbation.
    others: f64,
    /// Widest frame line, pixels.
    frame_width: usize,
    jpeg_quality: (u8, u8),
    /// Per-channel gain within 1 +- `gain`.
    gain: f64,
    /// Brightness shift within +- `shift` grey levels.
    shift: f64,
    blur_sigma: f32,
    noise_sigma: f64,
    /// Strongest light fall-off across the image (a fraction).
    falloff: f64,
    /// Strongest vignetting at the corners (a fraction).
    vignette: f64,
    /// Darkest shadow beside an object (a fraction).
    shadow: f64,
}

/// Uneven light, as a camera's photograph brings it: a fall-off across the image in a random
/// direction, vignetting and soft shadows beside the objects, each about as often as the
/// other perturbations, at random strengths up to the ranges'.
fn lighting<R: Rng + ?Sized>(image: &mut [u8], shape: [usize; 3], r: &Ranges, rng: &mut R) {
    use std::f64::consts::TAU;
    if rng.random::<f64>() < r.others {
        let (strength, angle) = (r.falloff * rng.random::<f64>(), TAU * rng.random::<f64>());
        light::gradient(image, shape, strength, angle);
    }
    if rng.random::<f64>() < r.others {
        light::vignette(image, shape, r.vignette * rng.random::<f64>());
    }
    if rng.random::<f64>() < r.others {
        let (angle, distance) = (TAU * rng.random::<f64>(), 1.5 + 3.0 * rng.random::<f64>());
        let darkness = r.shadow * rng.random::<f64>();
        let softness = 0.8 + 1.5 * rng.random::<f32>();
        let offset = [distance * angle.cos(), distance * angle.sin()];
        light::shadows(image, shape, offset, darkness, softness);
    }
}

/// Redraws the edges: a quarter of the time one line of one width and grey level on all four
/// (a frame like ours), otherwise each edge on its own kept, erased to white (1 or 2 pixels)
/// or given a line (a frame like the authors' keeps the top and left spines only).
fn edges<R: Rng + ?Sized>(image: &mut [u8], shape: [usize; 3], widest: usize, rng: &mut R) {
    if rng.random_range(0..4) == 0 {
        let width = rng.random_range(1..=widest);
        let grey = rng.random_range(0..=255u32) as u8;
        for edge in 0..4 {
            line(image, shape, edge, width, grey);
        }
        return;
    }
    for edge in 0..4 {
        match rng.random_range(0..3) {
            0 => {}
            1 => {
                let width = rng.random_range(1..=2);
                line(image, shape, edge, width, 255);
            }
            _ => {
                let width = rng.random_range(1..=widest);
                let grey = rng.random_range(0..=255u32) as u8;
                line(image, shape, edge, width, grey);
            }
        }
    }
}

/// The edges in the bits of `edges` (top, bottom, left, right) get a line of 1 to `widest`
/// pixels at one grey level (from black to white, so a frame can also be erased).
fn frame<R: Rng + ?Sized>(
    image: &mut [u8],
    [c, h, w]: [usize; 3],
    widest: usize,
    edges: u8,
    rng: &mut R,
) {
    for edge in 0..4 {
        if edges & (1 << edge) == 0 {
            continue;
        }
        let width = rng.random_range(1..=widest);
        let grey = rng.random_range(0..=255u32) as u8;
        line(image, [c, h, w], edge, width, grey);
    }
}

/// A line `width` pixels wide (at most a quarter of the image) at one grey level along edge
/// `edge` (top, bottom, left, right).
fn line(image: &mut [u8], [c, h, w]: [usize; 3], edge: usize, width: usize, grey: u8) {
    let width = width.min(h / 4).min(w / 4).max(1);
    for plane in image.chunks_mut(h * w).take(c) {
        for k in 0..width {
            match edge {
                0 => plane[k * w..(k + 1) * w].fill(grey),
                1 => plane[(h - 1 - k) * w..(h - k) * w].fill(grey),
                2 => (0..h).for_each(|r| plane[r * w + k] = grey),
                _ => (0..h).for_each(|r| plane[r * w + w - 1 - k] = grey),
            }
        }
    }
}

/// A gain per channel and one brightness shift.
fn colour<R: Rng + ?Sized>(
    image: &mut [u8],
    [c, h, w]: [usize; 3],
    gain: f64,
    shift: f64,
    rng: &mut R,
) {
    let offset = shift * (2.0 * rng.random::<f64>() - 1.0);
    for plane in image.chunks_mut(h * w).take(c) {
        let g = 1.0 + gain * (2.0 * rng.random::<f64>() - 1.0);
        gain_shift(plane, g, offset);
    }
}

fn gain_shift(plane: &mut [u8], gain: f64, offset: f64) {
    for v in plane {
        *v = (*v as f64 * gain + offset).round().clamp(0.0, 255.0) as u8;
    }
}

/// Gaussian blur of each channel (`image`'s).
fn blur(image: &mut [u8], [c, h, w]: [usize; 3], sigma: f32) {
    for plane in image.chunks_mut(h * w).take(c) {
        let grey: GrayImage =
            ImageBuffer::<Luma<u8>, _>::from_raw(w as u32, h as u32, plane.to_vec())
                .expect("sized plane");
        let out = image::imageops::blur(&grey, sigma);
        plane.copy_from_slice(out.as_raw());
    }
}

/// Saved as JPEG at `quality` and read back (grey images as one channel).
fn jpeg(image: &mut [u8], [c, h, w]: [usize; 3], quality: u8) {
    let plane = h * w;
    let rgb: Vec<u8> = (0..plane)
        .flat_map(|i| {
            let at = |k: usize| image[k.min(c - 1) * plane + i];
            [at(0), at(1), at(2)]
        })
        .collect();
    let back = jpeg_round_trip(&rgb, w as u32, h as u32, quality);
    for (i, p) in back.chunks_exact(3).enumerate() {
        if c == 1 {
            // The mean of the three channels of a grey image saved in colour.
            image[i] = ((p[0] as u32 + p[1] as u32 + p[2] as u32 + 1) / 3) as u8;
        } else {
            for k in 0..c.min(3) {
                image[k * plane + i] = p[k];
            }
        }
    }
}

/// Gaussian noise of standard deviation `sigma` grey levels on every value.
fn noise<R: Rng + ?Sized>(image: &mut [u8], sigma: f64, rng: &mut R) {
    for v in image {
        // Box-Muller: one normal draw per value.
        let (u1, u2) = (
            rng.random::<f64>().max(f64::MIN_POSITIVE),
            rng.random::<f64>(),
        );
        let z = (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos();
        *v = (*v as f64 + sigma * z).round().clamp(0.0, 255.0) as u8;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    fn view() -> Vec<u8> {
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let scene = crate::pickplace::generate(
            &mut rng,
            &crate::PickPlaceConfig::new(crate::Layout::Random),
            3,
        );
        scene.render().data
    }

    #[test]
    fn the_same_seed_gives_the_same_image_and_none_changes_nothing() {
        let shape = [3, 150, 150];
        let draw = |aug: Augment, seed: u64| {
            let mut img = view();
            aug.apply(&mut img, shape, &mut ChaCha8Rng::seed_from_u64(seed));
            img
        };
        assert_eq!(draw(Augment::None, 1), view());
        for aug in [Augment::Default, Augment::Strong] {
            assert_eq!(draw(aug, 5), draw(aug, 5));
            let differ = (0..10).filter(|&s| draw(aug, s) != view()).count();
            assert!(differ >= 7, "{aug:?} changed {differ} of 10 images");
        }
    }

    #[test]
    fn perturbations_keep_the_scene_where_it_is() {
        // The blocks and the target stay where they were: in the map's interior, far from the
        // frame, the perturbed image still correlates with the clean one (uneven light, a
        // colour change and noise lower the correlation; a block moved by its own width
        // takes it near zero for its colour's channels).
        let clean = view();
        let shape = [3, 150, 150];
        let interior = |img: &[u8], k: usize| -> Vec<f64> {
            (10..140)
                .flat_map(|r| (10..140).map(move |c| (r, c)))
                .map(|(r, c)| img[k * 22_500 + r * 150 + c] as f64)
                .collect()
        };
        let correlation = |a: &[f64], b: &[f64]| {
            let n = a.len() as f64;
            let (ma, mb) = (a.iter().sum::<f64>() / n, b.iter().sum::<f64>() / n);
            let cov: f64 = a.iter().zip(b).map(|(x, y)| (x - ma) * (y - mb)).sum();
            let va: f64 = a.iter().map(|x| (x - ma).powi(2)).sum();
            let vb: f64 = b.iter().map(|y| (y - mb).powi(2)).sum();
            cov / (va * vb).sqrt().max(1e-9)
        };
        for seed in 0..20 {
            let mut img = clean.clone();
            Augment::Strong.apply(&mut img, shape, &mut ChaCha8Rng::seed_from_u64(seed));
            for k in 0..3 {
                let r = correlation(&interior(&clean, k), &interior(&img, k));
                assert!(r > 0.5, "seed {seed}, channel {k}: correlation {r:.3}");
            }
        }
    }

    #[test]
    fn every_perturbation_changes_a_view_and_repeats_for_a_seed() {
        for p in Perturbation::ALL {
            let draw = |seed: u64| {
                let mut img = view();
                p.apply(
                    &mut img,
                    [3, 150, 150],
                    &mut ChaCha8Rng::seed_from_u64(seed),
                );
                img
            };
            assert_ne!(draw(1), view(), "{p:?}");
            assert_eq!(draw(1), draw(1), "{p:?}");
            assert_eq!(p.name().parse::<Perturbation>(), Ok(p));
        }
    }

    #[test]
    fn a_grey_image_stays_grey_and_sized() {
        let mut rng = ChaCha8Rng::seed_from_u64(2);
        let mut img: Vec<u8> = (0..100 * 100).map(|i| (i % 251) as u8).collect();
        for _ in 0..10 {
            Augment::Strong.apply(&mut img, [1, 100, 100], &mut rng);
        }
        assert_eq!(img.len(), 10_000);
        // A wrong shape leaves the image alone.
        let before = img.clone();
        Augment::Strong.apply(&mut img, [3, 100, 100], &mut rng);
        assert_eq!(img, before);
    }
}
