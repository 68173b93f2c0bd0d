//! Segmentation (the paper's "image segmentation process"): the object's silhouette white on
//! black, as the cutting network reads it. Otsu's threshold on a per-pixel feature, an
//! opening and a closing, the largest connected region with its holes filled (imageproc).

use image::{GrayImage, Luma, RgbImage};
use imageproc::contrast::{otsu_level, threshold, ThresholdType};
use imageproc::distance_transform::Norm;
use imageproc::morphology::{close, open};
use imageproc::region_labelling::{connected_components, Connectivity};
use serde::{Deserialize, Serialize};

/// What sets the object apart from what is around it.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Feature {
    /// Colourfulness, `max(R, G, B) - min(R, G, B)`: a coloured object (sand, food, clay)
    /// against grey surroundings, whatever the light's strength.
    #[default]
    Chroma,
    /// Brightness, `(R + G + B) / 3`: a bright object against darker surroundings.
    Brightness,
}

/// How a silhouette is cut out.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Silhouette {
    /// The per-pixel feature thresholded.
    pub feature: Feature,
    /// Radius of the opening (removes specks), pixels of the image segmented.
    pub open: u8,
    /// Radius of the closing (fills cracks), pixels of the image segmented.
    pub close: u8,
}

impl Default for Silhouette {
    fn default() -> Self {
        Silhouette {
            feature: Feature::Chroma,
            open: 2,
            close: 2,
        }
    }
}

impl Silhouette {
    /// The feature image of `rgb`.
    pub fn feature_image(&self, rgb: &RgbImage) -> GrayImage {
        let (w, h) = rgb.dimensions();
        let mut out = GrayImage::new(w, h);
        for (o, p) in out.pixels_mut().zip(rgb.pixels()) {
            let [r, g, b] = p.0;
            o.0[0] = match self.feature {
                Feature::Chroma => r.max(g).max(b) - r.min(g).min(b),
                Feature::Brightness => ((r as u16 + g as u16 + b as u16) / 3) as u8,
            };
        }
        out
    }

    /// The object of `rgb` white (255) on black (0), at `rgb`'s size.
    ///
    /// ```
    /// use image::{Rgb, RgbImage};
    /// // A sand-coloured square on a grey wall.
    /// let mut photo = RgbImage::from_pixel(64, 64, Rgb([120, 120, 125]));
    /// for y in 20..40 { for x in 10..50 { photo.put_pixel(x, y, Rgb([200, 160, 110])); } }
    /// let mask = camera::Silhouette::default().segment(&photo);
    /// assert_eq!(mask.get_pixel(30, 30).0, [255]);
    /// assert_eq!(mask.get_pixel(5, 5).0, [0]);
    /// ```
    pub fn segment(&self, rgb: &RgbImage) -> GrayImage {
        let feature = self.feature_image(rgb);
        let level = otsu_level(&feature);
        let mut mask = threshold(&feature, level, ThresholdType::Binary);
        if self.open > 0 {
            mask = open(&mask, Norm::LInf, self.open);
        }
        if self.close > 0 {
            mask = close(&mask, Norm::LInf, self.close);
        }
        let mut object = largest_region(&mask);
        fill_holes(&mut object);
        object
    }
}

/// The largest 8-connected white region of `mask` (all black if there is none).
fn largest_region(mask: &GrayImage) -> GrayImage {
    let labels = connected_components(mask, Connectivity::Eight, Luma([0u8]));
    let mut sizes: Vec<usize> = Vec::new();
    for l in labels.pixels() {
        let l = l.0[0] as usize;
        if l > 0 {
            if sizes.len() <= l {
                sizes.resize(l + 1, 0);
            }
            sizes[l] += 1;
        }
    }
    let best = (1..sizes.len()).max_by_key(|&l| (sizes[l], std::cmp::Reverse(l)));
    let (w, h) = mask.dimensions();
    let mut out = GrayImage::new(w, h);
    if let Some(best) = best {
        for (o, l) in out.pixels_mut().zip(labels.pixels()) {
            if l.0[0] as usize == best {
                o.0[0] = 255;
            }
        }
    }
    out
}

/// Sets every black region of `mask` that does not touch the image's edge to white.
fn fill_holes(mask: &mut GrayImage) {
    let (w, h) = mask.dimensions();
    let labels = connected_components(mask, Connectivity::Four, Luma([255u8]));
    let mut outside = vec![false; 1];
    let mut mark = |l: u32| {
        let l = l as usize;
        if outside.len() <= l {
            outside.resize(l + 1, false);
        }
        outside[l] = true;
    };
    for x in 0..w {
        mark(labels.get_pixel(x, 0).0[0]);
        mark(labels.get_pixel(x, h.saturating_sub(1)).0[0]);
    }
    for y in 0..h {
        mark(labels.get_pixel(0, y).0[0]);
        mark(labels.get_pixel(w.saturating_sub(1), y).0[0]);
    }
    for (p, l) in mask.pixels_mut().zip(labels.pixels()) {
        let l = l.0[0] as usize;
        if l > 0 && !outside.get(l).copied().unwrap_or(false) {
            p.0[0] = 255;
        }
    }
}
