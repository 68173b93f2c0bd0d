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
pub fn network_input(
    photo: &image::RgbImage,
    calib: &Calibration,
    task: TaskKind,
) -> Result<Image> {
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
    let rgb = rectify(photo, calib, &frame)?;
    let mut data = vec![0u8; 3 * h * w];
    for (i, p) in rgb.pixels().enumerate() {
        for k in 0..3 {
            data[k * h * w + i] = p.0[k];
        }
    }
    ColourKey::default().apply(&mut data, [3, h, w]);
    Ok(Image {
        channels: 3,
        height: h,
        width: w,
        data,
    })
}

/// The largest photograph file read, bytes.
pub const MAX_PHOTO_BYTES: u64 = 256 << 20;

/// Reads a photograph (PNG or JPEG) as RGB, refusing files over [`MAX_PHOTO_BYTES`] and
/// images over [`calibration::MAX_SIDE`] pixels a side before decoding them.
pub fn read_photo(path: &std::path::Path) -> Result<image::RgbImage> {
    let bytes = fsio::read_limited(path, MAX_PHOTO_BYTES)?;
    let bad = |problem: String| CameraError::File(fsio::FileError::format(path, problem));
    let mut reader = image::ImageReader::new(std::io::Cursor::new(&bytes))
        .with_guessed_format()
        .map_err(|e| bad(format!("cannot read the image: {e}")))?;
    let mut limits = image::Limits::default();
    limits.max_image_width = Some(calibration::MAX_SIDE as u32);
    limits.max_image_height = Some(calibration::MAX_SIDE as u32);
    limits.max_alloc = Some(1 << 30);
    reader.limits(limits);
    let decoded = reader
        .decode()
        .map_err(|e| bad(format!("not a PNG or JPEG photograph it can read: {e}")))?;
    Ok(decoded.to_rgb8())
}
