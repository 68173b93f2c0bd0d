//! Rectification against photographs made by projecting a task's own drawing through a
//! known camera: the rectified image must give the drawing back where the scene is.

use camera::{Calibration, CameraError, Frame, Plane};
use image::{Rgb, RgbImage};
use rand::SeedableRng;
use tasks::{Scene, TaskKind};

fn invert(m: [[f64; 3]; 3]) -> [[f64; 3]; 3] {
    let c = |i: usize, j: usize| {
        let (a, b) = ((i + 1) % 3, (i + 2) % 3);
        let (d, e) = ((j + 1) % 3, (j + 2) % 3);
        m[a][d] * m[b][e] - m[a][e] * m[b][d]
    };
    let det: f64 = (0..3).map(|j| m[0][j] * c(0, j)).sum();
    std::array::from_fn(|i| std::array::from_fn(|j| c(j, i) / det))
}

/// A photograph of `drawing` (CHW) lying on the plane, seen by `calib`; a grey drawing is
/// coloured as sand on a grey wall, as a cutting photograph shows it.
fn photograph(
    drawing: &tasks::Image,
    calib: &Calibration,
    frame: &Frame,
    outside: [u8; 3],
) -> RgbImage {
    let canonical = camera::painted(drawing, [200, 160, 110], [120, 120, 124]);
    camera::view_of(&canonical, calib, frame, Rgb(outside)).unwrap()
}

fn scene(task: TaskKind, seed: u64) -> Scene {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    task.world().generate(&mut rng, 0).unwrap()
}

fn pickplace_camera() -> Calibration {
    // 1 map unit = 1 cm; the camera 1.4 m up, tilted 4 degrees, a 640x480 photograph.
    let plane = Plane {
        origin: [0.0, 0.0, 0.06],
        x_axis: [0.01, 0.0, 0.0],
        y_axis: [0.0, 0.01, 0.0],
    };
    let t = 4f64.to_radians();
    Calibration::look_at(
        [480, 640],
        45.0,
        [0.5, 0.5 - 1.4 * t.sin(), 1.4 * t.cos()],
        [0.5, 0.5, 0.0],
        [0.0, 1.0, 0.0],
        plane,
    )
}

#[test]
fn pickplace_blocks_land_where_the_scene_puts_them() {
    let task = TaskKind::PickplaceRandom;
    let frame = Frame::of(task).unwrap();
    let calib = pickplace_camera();
    for seed in 1..4 {
        let Scene::PickPlace(s) = scene(task, seed) else {
            panic!("a pick-and-place scene")
        };
        let drawing = Scene::PickPlace(s.clone()).render().unwrap();
        let photo = photograph(&drawing, &calib, &frame, [0, 0, 0]);
        // The geometry, without the JPEG that an authors'-view run's input is stored as.
        let mut ours = task.world();
        ours.set_view(tasks::View::Ours).unwrap();
        let input = camera::network_input_for(&photo, &calib, task, &ours).unwrap();
        assert_eq!([input.channels, input.height, input.width], [3, 150, 150]);
        // The default world's input is the same image stored as the authors' JPEG.
        let stored = camera::network_input(&photo, &calib, task).unwrap();
        let diff = stored
            .data
            .iter()
            .zip(&input.data)
            .filter(|(a, b)| a != b)
            .count();
        assert!(
            diff > 0 && diff < input.data.len() / 4,
            "{diff} values differ"
        );
        for block in &s.blocks {
            let want = frame.pixel(block.centre());
            let colour = block.color.rgb();
            // The centroid of the pixels of the block's colour.
            let (mut n, mut sc, mut sr) = (0.0, 0.0, 0.0);
            for r in 0..150 {
                for c in 0..150 {
                    let p = input.rgb(r, c);
                    let d: i32 = (0..3).map(|k| (p[k] as i32 - colour[k] as i32).abs()).sum();
                    if d < 90 {
                        n += 1.0;
                        sc += c as f64;
                        sr += r as f64;
                    }
                }
            }
            assert!(
                n > 20.0,
                "seed {seed}: the {:?} block is not in the input",
                block.color
            );
            let (gc, gr) = (sc / n, sr / n);
            assert!((gc - want[0]).abs() < 1.0 && (gr - want[1]).abs() < 1.0,
                "seed {seed}: {:?} block at ({gc:.2}, {gr:.2}), the scene puts it at ({:.2}, {:.2})",
                block.color, want[0], want[1]);
        }
    }
}

#[test]
fn cutting_silhouette_matches_the_outline() {
    let task = TaskKind::Cutting;
    let frame = Frame::of(task).unwrap();
    let plane = Plane {
        origin: [0.0; 3],
        x_axis: [0.1, 0.0, 0.0],
        y_axis: [0.0, 0.0, 0.1],
    };
    let calib = Calibration::look_at(
        [480, 640],
        26.0,
        [0.075, -0.5, 0.04],
        [0.075, 0.0, 0.075],
        [0.0, 0.0, 1.0],
        plane,
    );
    for seed in 1..6 {
        let drawing = scene(task, seed).render().unwrap();
        let photo = photograph(&drawing, &calib, &frame, [120, 120, 124]);
        let input = camera::network_input(&photo, &calib, task).unwrap();
        assert_eq!([input.channels, input.height, input.width], [1, 100, 100]);
        let (mut inter, mut union) = (0usize, 0usize);
        for (a, b) in input.data.iter().zip(&drawing.data) {
            let (a, b) = (*a >= 128, *b >= 128);
            inter += (a && b) as usize;
            union += (a || b) as usize;
        }
        let iou = inter as f64 / union as f64;
        assert!(iou > 0.97, "seed {seed}: silhouette IoU {iou:.3}");
    }
}

#[test]
fn lens_distortion_is_undone() {
    let task = TaskKind::PickplaceRandom;
    let frame = Frame::of(task).unwrap();
    let mut calib = pickplace_camera();
    calib.distortion = [-0.12, 0.03, 0.001, -0.001, 0.0];
    // A photograph of the plane through the distorted lens: each pixel's ray found by
    // inverting the distortion numerically, its colour a checkerboard of 10-unit squares.
    let check = |x: f64, y: f64| ((x / 10.0).floor() + (y / 10.0).floor()).rem_euclid(2.0) == 0.0;
    let inv = invert(calib.homography(&frame));
    let k = calib.intrinsics;
    let photo = RgbImage::from_fn(640, 480, |px, py| {
        // Undistort by fixed-point iteration.
        let (xd, yd) = ((px as f64 - k.cx) / k.fx, (py as f64 - k.cy) / k.fy);
        let (mut x, mut y) = (xd, yd);
        for _ in 0..30 {
            let c = calib.camera_to_pixel([x, y, 1.0]).unwrap();
            x -= (c[0] - px as f64) / k.fx;
            y -= (c[1] - py as f64) / k.fy;
        }
        let p = [k.fx * x + k.cx, k.fy * y + k.cy, 1.0];
        let q: [f64; 3] = std::array::from_fn(|i| (0..3).map(|j| inv[i][j] * p[j]).sum());
        let t = frame.task_point([q[0] / q[2], q[1] / q[2]]);
        if check(t[0], t[1]) {
            Rgb([255, 255, 255])
        } else {
            Rgb([0, 0, 0])
        }
    });
    let out = camera::rectify(&photo, &calib, &frame).unwrap();
    let mut wrong = 0;
    for r in 0..150 {
        for c in 0..150 {
            let t = frame.task_point([c as f64, r as f64]);
            // Pixels a full pixel away from a square's edge must be the square's colour.
            let near_edge = [t[0], t[1]].iter().any(|v| {
                let m = v.rem_euclid(10.0);
                !(0.8..=9.2).contains(&m)
            });
            if !near_edge && ((out.get_pixel(c, r).0[0] > 127) != check(t[0], t[1])) {
                wrong += 1;
            }
        }
    }
    assert_eq!(wrong, 0, "{wrong} pixels off the checkerboard");
}

#[test]
fn a_camera_that_does_not_see_the_table_is_refused() {
    let frame = Frame::of(TaskKind::PickplaceRandom).unwrap();
    // Looking away: the table behind the camera.
    let up = Calibration::look_at(
        [480, 640],
        45.0,
        [0.5, 0.5, 1.4],
        [0.5, 0.5, 3.0],
        [0.0, 1.0, 0.0],
        pickplace_camera().plane,
    );
    let photo = RgbImage::new(640, 480);
    let err = camera::rectify(&photo, &up, &frame).unwrap_err();
    assert!(matches!(err, CameraError::NotInView(_)), "{err}");
    assert!(err.to_string().contains("behind the camera"), "{err}");
    // Too close: the table's corners fall outside the photograph.
    let mut near = pickplace_camera();
    near.intrinsics.fx *= 3.0;
    near.intrinsics.fy *= 3.0;
    let err = camera::rectify(&photo, &near, &frame).unwrap_err();
    assert!(err.to_string().contains("of a 640x480 photograph"), "{err}");
    // A photograph of another size than the calibration's.
    let err = camera::rectify(&RgbImage::new(320, 240), &pickplace_camera(), &frame).unwrap_err();
    assert!(matches!(err, CameraError::WrongSize { .. }), "{err}");
}

#[test]
fn bad_calibration_files_name_the_file_and_the_field() {
    let dir = tempfile::tempdir().unwrap();
    let good = serde_json::to_value(pickplace_camera()).unwrap();
    type Change = Box<dyn Fn(&mut serde_json::Value)>;
    let cases: Vec<(&str, Change)> = vec![
        (
            "intrinsics.fx/fy",
            Box::new(|v| v["intrinsics"]["fx"] = (-3.0).into()),
        ),
        (
            "pose.rotation",
            Box::new(|v| v["pose"]["rotation"][0][0] = 2.0.into()),
        ),
        (
            "image_size",
            Box::new(|v| v["image_size"] = serde_json::json!([0, 640])),
        ),
        (
            "plane.x_axis/y_axis",
            Box::new(|v| v["plane"]["x_axis"] = serde_json::json!([0.0, 0.0, 0.0])),
        ),
        (
            "missing field `intrinsics`",
            Box::new(|v| {
                v.as_object_mut().unwrap().remove("intrinsics");
            }),
        ),
        (
            "unknown field `fovy`",
            Box::new(|v| v["fovy"] = 45.0.into()),
        ),
    ];
    for (i, (needle, change)) in cases.iter().enumerate() {
        let mut v = good.clone();
        change(&mut v);
        let path = dir.path().join(format!("camera-{i}.json"));
        std::fs::write(&path, serde_json::to_string(&v).unwrap()).unwrap();
        let err = Calibration::load(&path).unwrap_err().to_string();
        assert!(err.contains(needle), "{err}");
        assert!(err.contains(&format!("camera-{i}.json")), "{err}");
    }
    let mirrored = {
        let mut c = pickplace_camera();
        c.pose.rotation[2] = c.pose.rotation[2].map(|v| -v);
        c
    };
    assert!(mirrored
        .validate()
        .unwrap_err()
        .to_string()
        .contains("reflection"));
    let err = Calibration::load(&dir.path().join("missing.json"))
        .unwrap_err()
        .to_string();
    assert!(err.contains("missing.json"), "{err}");
}
