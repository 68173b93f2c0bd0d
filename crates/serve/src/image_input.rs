//! A request's image: its format and size read from its header before anything is decoded,
//! so a small file that claims a huge image (a decompression bomb) costs nothing.

use std::io::Cursor;

use image::{ImageFormat, ImageReader};

use crate::error::RequestError;

/// Decodes PNG or JPEG `bytes` into a network input of `[C, H, W]`. The image must be
/// exactly `W x H` (any colour type: it is converted to grey or RGB as the run reads);
/// anything else is refused from the header alone, before its pixels are decoded.
///
/// ```
/// let img = tasks::Image { channels: 1, height: 4, width: 6, data: vec![7; 24] };
/// let png = tasks::raster::image_png(&img).unwrap();
/// assert_eq!(serve::decode_image(&png, [1, 4, 6]).unwrap(), img);
/// let err = serve::decode_image(&png, [1, 8, 8]).unwrap_err();
/// assert_eq!(err.message, "the image is 6x4 pixels, the run reads 8x8 (width x height)");
/// assert_eq!(err.status.as_u16(), 422);
/// ```
pub fn decode_image(bytes: &[u8], [c, h, w]: [usize; 3]) -> Result<tasks::Image, RequestError> {
    let (iw, ih) = checked_header(bytes)?;
    if (iw as usize, ih as usize) != (w, h) {
        return Err(RequestError::unprocessable(format!(
            "the image is {iw}x{ih} pixels, the run reads {w}x{h} (width x height)"
        )));
    }
    let (image, _) = tasks::raster::decode_image(bytes, [c, h, w])
        .map_err(|e| RequestError::bad_request(e.to_string()))?;
    Ok(image)
}

/// The width and height a PNG or JPEG's header declares; any other format, or no header, is
/// refused.
fn checked_header(bytes: &[u8]) -> Result<(u32, u32), RequestError> {
    let reader = || {
        ImageReader::new(Cursor::new(bytes))
            .with_guessed_format()
            .map_err(|e| RequestError::bad_request(format!("the image cannot be read: {e}")))
    };
    match reader()?.format() {
        Some(ImageFormat::Png | ImageFormat::Jpeg) => {}
        Some(other) => {
            return Err(RequestError::unsupported(format!(
                "the image is {}: send a PNG or JPEG",
                other.extensions_str().first().unwrap_or(&"?").to_uppercase()
            )))
        }
        None if bytes.is_empty() => {
            return Err(RequestError::bad_request(
                "the body is empty: send a PNG or JPEG image, or JSON with Content-Type: application/json",
            ))
        }
        None => {
            return Err(RequestError::unsupported(
                "the body is not a PNG or JPEG image (JSON needs Content-Type: application/json)",
            ))
        }
    }
    reader()?
        .into_dimensions()
        .map_err(|e| RequestError::bad_request(format!("the image's header cannot be read: {e}")))
}

/// Decodes a PNG or JPEG photograph of exactly `[height, width]` pixels (the calibration's
/// `image_size`) into RGB, its format and size read from its header first.
pub fn decode_photo(bytes: &[u8], [h, w]: [usize; 2]) -> Result<image::RgbImage, RequestError> {
    let (iw, ih) = checked_header(bytes)?;
    if (iw as usize, ih as usize) != (w, h) {
        return Err(RequestError::unprocessable(format!(
            "the photograph is {iw}x{ih} pixels, the camera's calibration takes {w}x{h} (width x height)"
        )));
    }
    camera::decode_photo(bytes)
        .map_err(|e| RequestError::bad_request(format!("the photograph: {e}")))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_bomb_is_refused_from_its_header() {
        // A valid PNG header claiming 60000 x 60000 pixels, and no pixel data.
        let mut png = b"\x89PNG\r\n\x1a\n\0\0\0\x0dIHDR".to_vec();
        png.extend_from_slice(&60_000u32.to_be_bytes());
        png.extend_from_slice(&60_000u32.to_be_bytes());
        png.extend_from_slice(&[8, 2, 0, 0, 0]);
        let crc = crc(&png[12..]);
        png.extend_from_slice(&crc.to_be_bytes());
        // The first of its pixel rows, zlib-stored (a real bomb compresses gigabytes of them).
        let mut zlib = vec![0x78, 0x01, 0x01, 16, 0, !16, 0xff];
        zlib.extend_from_slice(&[0; 16]);
        zlib.extend_from_slice(&(16u32 << 16 | 1).to_be_bytes());
        chunk(&mut png, b"IDAT", &zlib);
        chunk(&mut png, b"IEND", &[]);
        let err = decode_image(&png, [3, 64, 64]).unwrap_err();
        assert!(err.message.contains("60000x60000"), "{}", err.message);
    }

    fn chunk(png: &mut Vec<u8>, kind: &[u8; 4], data: &[u8]) {
        png.extend_from_slice(&(data.len() as u32).to_be_bytes());
        let start = png.len();
        png.extend_from_slice(kind);
        png.extend_from_slice(data);
        let crc = crc(&png[start..]);
        png.extend_from_slice(&crc.to_be_bytes());
    }

    /// PNG's CRC-32 of a chunk's type and data.
    fn crc(data: &[u8]) -> u32 {
        let mut c = 0xffff_ffffu32;
        for &b in data {
            c ^= u32::from(b);
            for _ in 0..8 {
                c = if c & 1 == 1 {
                    0xedb8_8320 ^ (c >> 1)
                } else {
                    c >> 1
                };
            }
        }
        !c
    }

    #[test]
    fn other_formats_and_truncated_files_are_refused() {
        let gif = b"GIF89a\x01\x00\x01\x00\x00\x00\x00;";
        assert_eq!(
            decode_image(gif, [1, 1, 1]).unwrap_err().status.as_u16(),
            415
        );
        assert_eq!(
            decode_image(b"hello", [1, 1, 1])
                .unwrap_err()
                .status
                .as_u16(),
            415
        );
        assert_eq!(
            decode_image(b"", [1, 1, 1]).unwrap_err().status.as_u16(),
            400
        );
        let img = tasks::Image {
            channels: 3,
            height: 8,
            width: 8,
            data: (0..192).map(|i| i as u8).collect(),
        };
        let png = tasks::raster::image_png(&img).unwrap();
        let cut = &png[..png.len() - 30];
        assert!(decode_image(cut, [3, 8, 8])
            .unwrap_err()
            .status
            .is_client_error());
        assert_eq!(decode_image(&png, [3, 8, 8]).unwrap(), img);
    }
}
