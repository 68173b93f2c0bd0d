//! Segmentation of a pick-and-place photograph: the task world's coloured objects (blocks,
//! the target disc) keyed out of a grey table, so that what a real table brings (its
//! texture, shadows, dust) reaches the network as the drawings' plain white.
//!
//! The light is divided out first ([`crate::flat_field`]), each channel is scaled so that the
//! table's level (a high percentile of the channel) is 255, and each pixel keeps its colour by
//! how colourful it is: a colourfulness `max(R,G,B) - min(R,G,B)` below `low` becomes the
//! table's white, above `high` stays as it is, and between the two is blended (the
//! anti-aliased edge of an object). A colourful pixel that is darker than any of the drawn
//! colours (its brightest channel below `shade_low`, blended up to `shade_high`) is a face the
//! light reaches at a slant, the side of a block seen by a camera that is not straight above
//! it, and becomes table too: a drawing shows only the blocks' tops. Grey or black objects are
//! not told from the table this way; such a world needs a key of its own.

use crate::flat::flat_field;

/// How the coloured objects are keyed out of the table.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ColourKey {
    /// Colourfulness (0-255) at and below which a pixel is table.
    pub low: f64,
    /// Colourfulness at and above which a pixel is object.
    pub high: f64,
    /// The quantile of each channel taken as the table's white (most of the picture is
    /// table).
    pub white_quantile: f64,
    /// Brightest channel (0-255, after the light is divided out) at and below which a
    /// colourful pixel is a shaded side face, not an object's top (the drawn colours' dimmest
    /// is 191).
    pub shade_low: f64,
    /// Brightest channel at and above which a colourful pixel is an object's top.
    pub shade_high: f64,
}

impl Default for ColourKey {
    fn default() -> Self {
        ColourKey {
            low: 60.0,
            high: 120.0,
            white_quantile: 0.9,
            shade_low: 140.0,
            shade_high: 170.0,
        }
    }
}

impl ColourKey {
    /// Keys a `3 x height x width` image (channels first) in place; other shapes are left
    /// alone.
    ///
    /// ```
    /// // A grey, speckled table with a red block.
    /// let (h, w) = (40usize, 40usize);
    /// let mut img = vec![0u8; 3 * h * w];
    /// for i in 0..h * w {
    ///     let grey = 150 + (i * 7 % 13) as u8;
    ///     let red = (12..20).contains(&(i / w)) && (12..20).contains(&(i % w));
    ///     for k in 0..3 {
    ///         img[k * h * w + i] = if red { [160, 10, 10][k] } else { grey };
    ///     }
    /// }
    /// camera::ColourKey::default().apply(&mut img, [3, h, w]);
    /// assert_eq!([img[0], img[h * w], img[2 * h * w]], [255, 255, 255]);
    /// let at = 15 * w + 15;
    /// assert!(img[at] > 200 && img[h * w + at] < 40);
    /// ```
    ///
    /// A block's shaded side (dark red) becomes table:
    ///
    /// ```
    /// let (h, w) = (40usize, 40usize);
    /// let mut img = vec![150u8; 3 * h * w];
    /// let side = 15 * w + 15;
    /// img[side] = 80;
    /// img[h * w + side] = 5;
    /// img[2 * h * w + side] = 5;
    /// camera::ColourKey::default().apply(&mut img, [3, h, w]);
    /// assert_eq!([img[side], img[h * w + side], img[2 * h * w + side]], [255, 255, 255]);
    /// ```
    pub fn apply(&self, image: &mut [u8], [channels, height, width]: [usize; 3]) {
        let plane = height * width;
        if channels != 3 || plane == 0 || image.len() != 3 * plane {
            return;
        }
        flat_field(image, [3, height, width]);
        let scale: Vec<f64> = image
            .chunks(plane)
            .map(|p| 255.0 / f64::from(quantile(p, self.white_quantile)).max(1.0))
            .collect();
        let span = (self.high - self.low).max(1e-9);
        let shade_span = (self.shade_high - self.shade_low).max(1e-9);
        for i in 0..plane {
            let v: [f64; 3] =
                std::array::from_fn(|k| (f64::from(image[k * plane + i]) * scale[k]).min(255.0));
            let brightest = v.iter().copied().fold(f64::MIN, f64::max);
            let chroma = brightest - v.iter().copied().fold(f64::MAX, f64::min);
            let alpha = ((chroma - self.low) / span).clamp(0.0, 1.0)
                * ((brightest - self.shade_low) / shade_span).clamp(0.0, 1.0);
            for (k, value) in v.iter().enumerate() {
                image[k * plane + i] = (alpha * value + (1.0 - alpha) * 255.0).round() as u8;
            }
        }
    }
}

/// The `q` quantile of a channel's bytes (from their histogram).
fn quantile(values: &[u8], q: f64) -> u8 {
    let mut counts = [0usize; 256];
    values.iter().for_each(|&v| counts[v as usize] += 1);
    let want = ((values.len() as f64) * q.clamp(0.0, 1.0)).ceil().max(1.0) as usize;
    let mut seen = 0;
    for (v, &n) in counts.iter().enumerate() {
        seen += n;
        if seen >= want {
            return v as u8;
        }
    }
    255
}
