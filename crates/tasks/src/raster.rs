//! Images of the task worlds (channels first, as networks read them) and overlays that draw
//! motions on them.

use serde::{Deserialize, Serialize};
use tiny_skia::{
    Color, FillRule, LineCap, LineJoin, Paint, PathBuilder, Pixmap, Stroke, Transform,
};

use crate::TaskError;

/// An 8-bit image stored channels first (`C x H x W`), the layout of `data.npz` and of the
/// networks' input.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Image {
    /// 1 (grey) or 3 (RGB).
    pub channels: usize,
    /// Rows of pixels.
    pub height: usize,
    /// Columns of pixels.
    pub width: usize,
    /// `C * H * W` values, channels first, rows top to bottom.
    pub data: Vec<u8>,
}

impl Image {
    /// Copies the channels of an opaque pixmap into a channels-first image by a real
    /// transpose (HWC to CHW); `channels` is 1 (the red channel) or 3 (RGB).
    pub fn from_pixmap(pixmap: &Pixmap, channels: usize) -> Self {
        let (w, h) = (pixmap.width() as usize, pixmap.height() as usize);
        let rgba = pixmap.data();
        let mut data = vec![0u8; channels * h * w];
        for c in 0..channels {
            let plane = &mut data[c * h * w..(c + 1) * h * w];
            for (i, v) in plane.iter_mut().enumerate() {
                *v = rgba[i * 4 + c];
            }
        }
        Image {
            channels,
            height: h,
            width: w,
            data,
        }
    }

    /// Pixel `(row, col)` as RGB; a grey image repeats its one channel.
    pub fn rgb(&self, row: usize, col: usize) -> [u8; 3] {
        let plane = self.height * self.width;
        let i = row * self.width + col;
        if self.channels >= 3 {
            [self.data[i], self.data[plane + i], self.data[2 * plane + i]]
        } else {
            let v = self.data[i];
            [v, v, v]
        }
    }
}

/// An RGB colour.
pub type Rgb = [u8; 3];

/// A drawing surface over an image, enlarged `scale` times (nearest neighbour, so the pixels
/// the network sees stay visible), on which motions are drawn in image pixel units.
pub struct Canvas {
    pixmap: Pixmap,
    scale: f32,
}

impl Canvas {
    /// A canvas showing `image` enlarged `scale` times (at least 1).
    pub fn new(image: &Image, scale: u32) -> Result<Self, TaskError> {
        let s = scale.max(1) as usize;
        let (w, h) = (image.width * s, image.height * s);
        let mut pixmap = Pixmap::new(w as u32, h as u32).ok_or(TaskError::EmptyImage)?;
        let data = pixmap.data_mut();
        for row in 0..h {
            for col in 0..w {
                let [r, g, b] = image.rgb(row / s, col / s);
                let i = (row * w + col) * 4;
                data[i..i + 4].copy_from_slice(&[r, g, b, 255]);
            }
        }
        Ok(Canvas {
            pixmap,
            scale: s as f32,
        })
    }

    /// `[W, H]` of the image under the canvas, in image pixels.
    pub fn base_size(&self) -> [usize; 2] {
        [
            (self.pixmap.width() as f32 / self.scale) as usize,
            (self.pixmap.height() as f32 / self.scale) as usize,
        ]
    }

    /// Draws a polyline through points given in image pixel coordinates `(col, row)`.
    pub fn polyline(&mut self, points: &[[f64; 2]], color: Rgb, width: f32, dashed: bool) {
        let mut pb = PathBuilder::new();
        let mut started = false;
        for p in points
            .iter()
            .filter(|p| p[0].is_finite() && p[1].is_finite())
        {
            let (x, y) = (p[0] as f32 * self.scale, p[1] as f32 * self.scale);
            if started {
                pb.line_to(x, y);
            } else {
                pb.move_to(x, y);
                started = true;
            }
        }
        let Some(path) = pb.finish() else { return };
        let mut stroke = Stroke {
            width,
            line_cap: LineCap::Round,
            line_join: LineJoin::Round,
            ..Stroke::default()
        };
        if dashed {
            stroke.dash = tiny_skia::StrokeDash::new(vec![3.0 * width, 2.0 * width], 0.0);
        }
        self.pixmap
            .stroke_path(&path, &paint(color), &stroke, Transform::identity(), None);
    }

    /// Draws a filled dot at `(col, row)` image pixels with a radius in canvas pixels.
    pub fn dot(&mut self, p: [f64; 2], radius: f32, color: Rgb) {
        if !(p[0].is_finite() && p[1].is_finite()) {
            return;
        }
        if let Some(path) =
            PathBuilder::from_circle(p[0] as f32 * self.scale, p[1] as f32 * self.scale, radius)
        {
            self.pixmap.fill_path(
                &path,
                &paint(color),
                FillRule::Winding,
                Transform::identity(),
                None,
            );
        }
    }

    /// The canvas as PNG bytes.
    pub fn png(&self) -> Result<Vec<u8>, TaskError> {
        let (w, h) = (self.pixmap.width(), self.pixmap.height());
        let rgb: Vec<u8> = self
            .pixmap
            .data()
            .chunks_exact(4)
            .flat_map(|p| [p[0], p[1], p[2]])
            .collect();
        encode_png(&rgb, w, h, image::ColorType::Rgb8)
    }
}

/// PNG bytes of an image (grey or RGB), at its own size.
pub fn image_png(image: &Image) -> Result<Vec<u8>, TaskError> {
    let (h, w) = (image.height, image.width);
    if image.channels == 1 {
        return encode_png(&image.data, w as u32, h as u32, image::ColorType::L8);
    }
    let rgb: Vec<u8> = (0..h * w).flat_map(|i| image.rgb(i / w, i % w)).collect();
    encode_png(&rgb, w as u32, h as u32, image::ColorType::Rgb8)
}

fn encode_png(data: &[u8], w: u32, h: u32, color: image::ColorType) -> Result<Vec<u8>, TaskError> {
    let mut out = std::io::Cursor::new(Vec::new());
    image::write_buffer_with_format(&mut out, data, w, h, color, image::ImageFormat::Png)
        .map_err(|e| TaskError::Png(format!("cannot encode PNG: {e}")))?;
    Ok(out.into_inner())
}

/// An opaque anti-aliased paint.
pub(crate) fn paint(color: Rgb) -> Paint<'static> {
    let mut paint = Paint::default();
    paint.set_color(Color::from_rgba8(color[0], color[1], color[2], 255));
    paint.anti_alias = true;
    paint
}

/// Fills a closed polygon given in pixel coordinates `(col, row)`, anti-aliased.
pub fn fill_polygon(
    pixmap: &mut Pixmap,
    points: impl IntoIterator<Item = [f64; 2]>,
    color: Rgb,
    rule: FillRule,
) {
    let mut pb = PathBuilder::new();
    for (i, [col, row]) in points.into_iter().enumerate() {
        if i == 0 {
            pb.move_to(col as f32, row as f32);
        } else {
            pb.line_to(col as f32, row as f32);
        }
    }
    pb.close();
    if let Some(path) = pb.finish() {
        pixmap.fill_path(&path, &paint(color), rule, Transform::identity(), None);
    }
}

/// Decodes a PNG or JPEG into `[C, H, W]` (grey or RGB, resized with a triangle filter when
/// its size differs). Returns the image and whether it was resized. An undecodable file is
/// [`TaskError::Png`].
pub fn decode_image(bytes: &[u8], [c, h, w]: [usize; 3]) -> Result<(Image, bool), TaskError> {
    if c != 1 && c != 3 {
        return Err(TaskError::Channels(c));
    }
    let img = image::load_from_memory(bytes)
        .map_err(|e| TaskError::Png(format!("not a readable PNG or JPEG image: {e}")))?;
    let resized = img.width() as usize != w || img.height() as usize != h;
    let img = if resized {
        img.resize_exact(w as u32, h as u32, image::imageops::FilterType::Triangle)
    } else {
        img
    };
    let data = if c == 1 {
        img.to_luma8().into_raw()
    } else {
        let rgb = img.to_rgb8();
        let plane = h * w;
        let mut out = vec![0u8; 3 * plane];
        for (i, p) in rgb.pixels().enumerate() {
            for k in 0..3 {
                out[k * plane + i] = p[k];
            }
        }
        out
    };
    Ok((
        Image {
            channels: c,
            height: h,
            width: w,
            data,
        },
        resized,
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn transpose_is_channels_first() {
        let mut pm = Pixmap::new(2, 1).unwrap();
        pm.data_mut()
            .copy_from_slice(&[10, 20, 30, 255, 40, 50, 60, 255]);
        let img = Image::from_pixmap(&pm, 3);
        assert_eq!(img.data, vec![10, 40, 20, 50, 30, 60]);
        assert_eq!(img.rgb(0, 1), [40, 50, 60]);
    }

    #[test]
    fn canvas_draws_and_encodes() {
        let img = Image {
            channels: 1,
            height: 10,
            width: 10,
            data: vec![0; 100],
        };
        let mut c = Canvas::new(&img, 3).unwrap();
        c.polyline(&[[1.0, 1.0], [9.0, 9.0]], [255, 0, 0], 2.0, false);
        let png = c.png().unwrap();
        let back = image::load_from_memory(&png).unwrap().to_rgb8();
        assert_eq!(back.dimensions(), (30, 30));
        assert!(
            back.get_pixel(15, 15)[0] > 200,
            "the line crosses the centre"
        );
        assert_eq!(
            back.get_pixel(27, 3)[0],
            0,
            "away from the line stays black"
        );
    }
}
