//! From a camera's photograph to the image a task's network reads.
//!
//! A user with a real camera calibrates it once (the intrinsics and lens distortion, with
//! OpenCV's model and pixel convention; the camera's pose; where the table or the cutting
//! plane lies), writes that as `camera.json` ([`Calibration`]) and calls
//! [`network_input`] on each photograph:
//! - [`rectify()`]: the plane's homography and the lens distortion take every pixel of the
//!   task's canonical frame ([`Frame`], the frame its drawings are made in) to the
//!   photograph, each pixel the mean of [`SUPERSAMPLE`]² samples;
//! - for cutting, [`Silhouette`]: the object white on black (the paper's "image
//!   segmentation process"), cut out at the fine sampling and then averaged, so that its
//!   edge is anti-aliased as a drawing's;
//! - for pick-and-place, [`ColourKey`]: the light divided out ([`flat_field`], which the
//!   pick-and-place networks also apply to every image they read), and the coloured objects
//!   keyed out of the grey table: its texture and shadows become the drawings' white.
//!
//! `dsdnet predict --image photo.png --camera camera.json` does this; docs/sim.md says how
//! the MuJoCo photographs are made and how to calibrate a real camera.

#![deny(unsafe_code)]

pub mod calibration;
pub mod error;
pub mod flat;
pub mod frame;
pub mod key;
pub mod rectify;
pub mod silhouette;

pub use calibration::{Calibration, Intrinsics, Plane, Pose};
pub use error::{CameraError, Result};
pub use flat::flat_field;
pub use frame::Frame;
pub use key::ColourKey;
pub use rectify::{painted, rectify, rectify_fine, view_of, SUPERSAMPLE};
pub use silhouette::{Feature, Silhouette};

use tasks::{Image, TaskKind};

/// The network input of `task` from `photo`: rectified onto the task's frame, then
/// segmented: for cutting into the object's silhouette (1 channel, [`Silhouette`]), for
/// pick-and-place into its coloured objects on the table's white (3 channels, channels
/// first, [`ColourKey`]).
///
/// Pick-and-place images are stored as the task's default world stores its drawings (see
/// [`network_input_for`]).
pub fn network_input(
    photo: &image::RgbImage,
    calib: &Calibration,
    task: TaskKind,
) -> Result<Image> {
    network_input_for(photo, calib, task, &task.world())
}

/// As [`network_input`], for a network trained on the drawings of `world`: a pick-and-place
/// world drawn in the authors' view stores every drawing as a JPEG of Pillow's default
/// quality (`tasks::authors_view::JPEG_QUALITY`), and the input made from a photograph is
/// stored the same way, so the network reads it with the encoding it learnt from (measured
/// on 100 MuJoCo scenes: the grasp point's error in y from 2.03 to 1.61 map units, standard
/// deviation; the drawings' own 1.54).
pub fn network_input_for(
    photo: &image::RgbImage,
    calib: &Calibration,
    task: TaskKind,
    world: &tasks::WorldConfig,
) -> Result<Image> {
    let mut input = keyed_input(photo, calib, task)?;
    if let tasks::WorldConfig::PickPlace(c) = world {
        if c.view == tasks::View::Authors && input.channels == 3 {
            stored_as_jpeg(&mut input);
        }
    }
    Ok(input)
}

/// The image through a JPEG save and load at the authors' quality, in place.
fn stored_as_jpeg(image: &mut Image) {
    let (h, w) = (image.height, image.width);
    let plane = h * w;
    let rgb: Vec<u8> = (0..plane)
        .flat_map(|i| [0, 1, 2].map(|k| image.data[k * plane + i]))
        .collect();
    let stored = tasks::authors_view::jpeg_round_trip(
        &rgb,
        w as u32,
        h as u32,
        tasks::authors_view::JPEG_QUALITY,
    );
    for (i, p) in stored.chunks_exact(3).enumerate() {
        for (k, &v) in p.iter().enumerate() {
            image.data[k * plane + i] = v;
        }
    }
}

/// The rectified, segmented input before it is stored.
fn keyed_input(photo: &image::RgbImage, calib: &Calibration, task: TaskKind) -> Result<Image> {
    let frame = Frame::of(task)?;
    let [h, w] = frame.size;
    if frame.channels == 1 {
        let fine = rectify_fine(photo, calib, &frame, SUPERSAMPLE)?;
        let mask = Silhouette::default().segment(&fine);
        let grey = rectify::downscale_gray(mask, frame.size);
        return Ok(Image {
            channels: 1,
            height: h,
            width: w,
            data: grey.into_raw(),
        });
    }
    let tops = keyed(photo, calib, &frame)?;
    // The target disc lies on the table, a block's height below the plane of the blocks'
    // tops: it is read from the table's own rectification, where it is in its place (when
    // the camera sees the table's whole window; otherwise from the tops' as it is).
    let mut data = tops;
    let Ok(table) = keyed(
        photo,
        &calib.plane_below(tasks::pickplace::BLOCK_SIZE),
        &frame,
    ) else {
        return Ok(Image {
            channels: 3,
            height: h,
            width: w,
            data,
        });
    };
    let plane = h * w;
    for i in 0..plane {
        let at = |img: &[u8]| [img[i], img[plane + i], img[2 * plane + i]];
        let (top, low) = (at(&data), at(&table));
        // A block stands above the table and hides the disc behind it.
        let block = is_block(top);
        let pick = if block {
            top
        } else if is_target(low) {
            low
        } else if is_target(top) {
            [255; 3]
        } else {
            top
        };
        for (k, v) in pick.into_iter().enumerate() {
            data[k * plane + i] = v;
        }
    }
    Ok(Image {
        channels: 3,
        height: h,
        width: w,
        data,
    })
}

/// The photograph rectified onto `calib`'s plane and keyed ([`ColourKey`]), channels first.
fn keyed(photo: &image::RgbImage, calib: &Calibration, frame: &Frame) -> Result<Vec<u8>> {
    let rgb = rectify(photo, calib, frame)?;
    let [h, w] = frame.size;
    let mut data = vec![0u8; 3 * h * w];
    for (i, p) in rgb.pixels().enumerate() {
        for k in 0..3 {
            data[k * h * w + i] = p.0[k];
        }
    }
    ColourKey::default().apply(&mut data, [3, h, w]);
    Ok(data)
}

/// Whether a keyed pixel is a block's: as colourful as the drawn blocks' colours (the
/// anti-aliased fringe of the disc is not) and not the target's magenta.
fn is_block(p: [u8; 3]) -> bool {
    let (hi, lo) = (p.iter().max(), p.iter().min());
    let chroma = hi.zip(lo).map_or(0, |(h, l)| h - l);
    chroma >= 100 && !is_target(p)
}

/// Whether a keyed pixel is (mostly) the target's magenta: red and blue well above green.
fn is_target([r, g, b]: [u8; 3]) -> bool {
    let (r, g, b) = (f64::from(r), f64::from(g), f64::from(b));
    r - g > 60.0 && b - g > 60.0
}

/// The largest photograph file read, bytes.
pub const MAX_PHOTO_BYTES: u64 = 256 << 20;

/// Reads a photograph (PNG or JPEG) as RGB, refusing files over [`MAX_PHOTO_BYTES`] and
/// images over [`calibration::MAX_SIDE`] pixels a side before decoding them.
pub fn read_photo(path: &std::path::Path) -> Result<image::RgbImage> {
    let bytes = fsio::read_limited(path, MAX_PHOTO_BYTES)?;
    decode_photo(&bytes)
        .map_err(|problem| CameraError::File(fsio::FileError::format(path, problem)))
}

/// Decodes a photograph's PNG or JPEG bytes as RGB, refusing images over
/// [`calibration::MAX_SIDE`] pixels a side before decoding them; the error is the problem in
/// words (a caller adds where the bytes came from).
pub fn decode_photo(bytes: &[u8]) -> std::result::Result<image::RgbImage, String> {
    let mut reader = image::ImageReader::new(std::io::Cursor::new(bytes))
        .with_guessed_format()
        .map_err(|e| format!("cannot read the image: {e}"))?;
    let mut limits = image::Limits::default();
    limits.max_image_width = Some(calibration::MAX_SIDE as u32);
    limits.max_image_height = Some(calibration::MAX_SIDE as u32);
    limits.max_alloc = Some(1 << 30);
    reader.limits(limits);
    let decoded = reader
        .decode()
        .map_err(|e| format!("not a PNG or JPEG photograph it can read: {e}"))?;
    Ok(decoded.to_rgb8())
}
