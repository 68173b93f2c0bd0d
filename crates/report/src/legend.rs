//! A legend on its own: a strip of coloured line swatches with their labels, to put under
//! figures composed of images (the report's motion panels), as plotted figures have one.

use plotters::prelude::*;

use crate::output::{draw_err, register_fonts};

/// The height of a legend strip, pixels.
pub const LEGEND_HEIGHT: u32 = 34;

/// An RGB8 strip `width x` [`LEGEND_HEIGHT`] pixels, white, with one entry per `(label,
/// colour)`: a thick line in the colour, then the label, left to right.
///
/// ```
/// let strip = report::legend_strip(&[("ground truth", [0, 170, 255]), ("dsdnet", [255, 80, 0])], 400).unwrap();
/// assert_eq!(strip.len(), 400 * report::LEGEND_HEIGHT as usize * 3);
/// assert!(strip.chunks(3).any(|p| p == [255, 80, 0]), "the swatch is drawn");
/// ```
pub fn legend_strip(entries: &[(&str, [u8; 3])], width: u32) -> crate::Result<Vec<u8>> {
    register_fonts();
    let width = width.max(1);
    let mut rgb = vec![255u8; (width * LEGEND_HEIGHT * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut rgb, (width, LEGEND_HEIGHT)).into_drawing_area();
        let font = ("sans-serif", 16).into_font().color(&BLACK);
        let y = (LEGEND_HEIGHT / 2) as i32;
        let mut x = 10i32;
        for (label, [r, g, b]) in entries {
            let colour = RGBColor(*r, *g, *b);
            root.draw(&PathElement::new(
                vec![(x, y), (x + 28, y)],
                colour.stroke_width(4),
            ))
            .map_err(draw_err)?;
            x += 36;
            let (w, _) = root.estimate_text_size(label, &font).map_err(draw_err)?;
            root.draw(&Text::new(label.to_string(), (x, y - 9), font.clone()))
                .map_err(draw_err)?;
            x += w as i32 + 24;
        }
        root.present().map_err(draw_err)?;
    }
    Ok(rgb)
}
