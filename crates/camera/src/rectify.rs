//! Rectification: a photograph resampled onto a task's canonical frame through the camera's
//! calibration (the plane's homography, then the lens distortion), area-averaged as the
//! training drawings are.

use fast_image_resize::images::Image as FrImage;
use fast_image_resize::{FilterType, PixelType, ResizeAlg, ResizeOptions, Resizer};
use image::{GrayImage, Rgb, RgbImage};
use imageproc::geometric_transformations::{
    warp_into, warp_into_with, Border, Interpolation, Projection,
};

use crate::calibration::Calibration;
use crate::error::{CameraError, Result};
use crate::frame::Frame;

/// Samples per canonical pixel along each axis: each pixel of the result averages
/// `SUPERSAMPLE²` bilinear samples of the photograph, as an anti-aliased drawing averages
/// the area it covers.
pub const SUPERSAMPLE: u32 = 4;

/// Checks that `photo` is the size `calib` was made for and that the camera sees the whole
/// of `frame`.
pub fn check(photo: &RgbImage, calib: &Calibration, frame: &Frame) -> Result<()> {
    let [h, w] = calib.image_size;
    let (pw, ph) = (photo.width() as usize, photo.height() as usize);
    if (ph, pw) != (h, w) {
        return Err(CameraError::WrongSize {
            got_w: pw,
            got_h: ph,
            want_w: w,
            want_h: h,
        });
    }
    calib.check_view(frame)
}

/// `photo` resampled onto `frame` at `k` samples per canonical pixel along each axis
/// (`frame.size · k` pixels), bilinear; checked by [`check`] first.
pub fn rectify_fine(
    photo: &RgbImage,
    calib: &Calibration,
    frame: &Frame,
    k: u32,
) -> Result<RgbImage> {
    check(photo, calib, frame)?;
    let k = k.max(1);
    let a = calib.plane_to_camera(frame);
    let [fh, fw] = frame.size;
    let mut out = RgbImage::new(fw as u32 * k, fh as u32 * k);
    let kf = k as f64;
    let mapping = |xs: f32, ys: f32| {
        let col = (xs as f64 + 0.5) / kf - 0.5;
        let row = (ys as f64 + 0.5) / kf - 0.5;
        let c: [f64; 3] = std::array::from_fn(|i| a[i][0] * col + a[i][1] * row + a[i][2]);
        match calib.camera_to_pixel(c) {
            Some([x, y]) => (x as f32, y as f32),
            None => (-1e6, -1e6),
        }
    };
    warp_into_with(
        photo,
        mapping,
        Interpolation::Bilinear,
        Border::Constant(Rgb([0, 0, 0])),
        &mut out,
    );
    Ok(out)
}

/// `photo` on `frame` (`frame.size` pixels, RGB), each pixel the mean of
/// [`SUPERSAMPLE`]² samples.
///
/// ```
/// use camera::{Calibration, Frame, Plane};
/// let frame = Frame::of(tasks::TaskKind::PickplaceRandom).unwrap();
/// let plane = Plane { origin: [0.0; 3], x_axis: [1.0, 0.0, 0.0], y_axis: [0.0, 1.0, 0.0] };
/// let calib = Calibration::look_at([240, 320], 60.0, [50.0, 50.0, 100.0], [50.0, 50.0, 0.0],
///     [0.0, 1.0, 0.0], plane);
/// let photo = image::RgbImage::from_pixel(320, 240, image::Rgb([200, 180, 160]));
/// let input = camera::rectify(&photo, &calib, &frame).unwrap();
/// assert_eq!(input.dimensions(), (150, 150));
/// assert_eq!(input.get_pixel(75, 75).0, [200, 180, 160]);
/// ```
pub fn rectify(photo: &RgbImage, calib: &Calibration, frame: &Frame) -> Result<RgbImage> {
    let fine = rectify_fine(photo, calib, frame, SUPERSAMPLE)?;
    Ok(downscale_rgb(fine, frame.size))
}

/// A task image as a colour picture: a grey drawing (a silhouette) painted as an object of
/// colour `object` on a ground of colour `ground`, blended by its grey level; a colour image
/// as it is.
pub fn painted(drawing: &tasks::Image, object: [u8; 3], ground: [u8; 3]) -> RgbImage {
    let (h, w) = (drawing.height, drawing.width);
    RgbImage::from_fn(w as u32, h as u32, |c, r| {
        let (r, c) = (r as usize, c as usize);
        if drawing.channels != 1 {
            return Rgb(drawing.rgb(r, c));
        }
        let t = drawing.data[r * w + c] as f64 / 255.0;
        Rgb(std::array::from_fn(|k| {
            (object[k] as f64 * t + ground[k] as f64 * (1.0 - t)).round() as u8
        }))
    })
}

/// The inverse of [`rectify`]: how the camera of `calib` (without its lens distortion) sees
/// `canonical`, an image of `frame` lying on the plane; `outside` where the plane's frame is
/// not. A photograph of a known picture, for checking a calibration or a pipeline.
pub fn view_of(
    canonical: &RgbImage,
    calib: &Calibration,
    frame: &Frame,
    outside: Rgb<u8>,
) -> Result<RgbImage> {
    let [h, w] = calib.image_size;
    let m = calib.homography(frame);
    let flat: [f32; 9] = std::array::from_fn(|k| m[k / 3][k % 3] as f32);
    let projection = Projection::from_matrix(flat).ok_or_else(|| {
        CameraError::NotInView("the plane is seen edge-on (a singular homography)".into())
    })?;
    let mut out = RgbImage::new(w as u32, h as u32);
    warp_into(
        canonical,
        projection,
        Interpolation::Bilinear,
        Border::Constant(outside),
        &mut out,
    );
    Ok(out)
}

fn downscale(src: FrImage<'_>, [h, w]: [usize; 2], pixel: PixelType) -> Vec<u8> {
    let mut dst = FrImage::new(w as u32, h as u32, pixel);
    // Box filtering by a whole factor averages each block of samples exactly.
    let options = ResizeOptions::new().resize_alg(ResizeAlg::Convolution(FilterType::Box));
    if Resizer::new().resize(&src, &mut dst, &options).is_err() {
        // The same pixel type on both sides: resizing cannot fail.
        return vec![0; w * h * pixel.size()];
    }
    dst.into_vec()
}

/// An RGB image area-averaged down to `[h, w]`.
pub fn downscale_rgb(image: RgbImage, size: [usize; 2]) -> RgbImage {
    let (w, h) = image.dimensions();
    let [oh, ow] = size;
    let data = match FrImage::from_vec_u8(w, h, image.into_raw(), PixelType::U8x3) {
        Ok(src) => downscale(src, size, PixelType::U8x3),
        Err(_) => vec![0; ow * oh * 3],
    };
    RgbImage::from_raw(ow as u32, oh as u32, data)
        .unwrap_or_else(|| RgbImage::new(ow as u32, oh as u32))
}

/// A grey image area-averaged down to `[h, w]`.
pub fn downscale_gray(image: GrayImage, size: [usize; 2]) -> GrayImage {
    let (w, h) = image.dimensions();
    let [oh, ow] = size;
    let data = match FrImage::from_vec_u8(w, h, image.into_raw(), PixelType::U8) {
        Ok(src) => downscale(src, size, PixelType::U8),
        Err(_) => vec![0; ow * oh],
    };
    GrayImage::from_raw(ow as u32, oh as u32, data)
        .unwrap_or_else(|| GrayImage::new(ow as u32, oh as u32))
}
