//! `dsdnet predict --camera`: a photograph and its camera's calibration in, the same motion
//! as from the drawing out; bad calibrations and cameras that miss the frame refused with one
//! message and no output. `dsdnet sim` without its Python says how to get it.

mod common;

use std::path::Path;
use std::process::Command;

use common::{dsdnet, fails_with, generate, ok, s};
use image::Rgb;

/// A photograph of sample 0's drawing (sand on a grey wall) by a web camera 0.5 m in front
/// of the cutting plane, and its calibration.
fn photograph(data: &Path, dir: &Path) -> (std::path::PathBuf, std::path::PathBuf) {
    let scenes: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(data.join("scenes.json")).unwrap()).unwrap();
    let scene: tasks::Scene = serde_json::from_value(scenes[0].clone()).unwrap();
    let drawing = scene.render().unwrap();
    let frame = camera::Frame::of(tasks::TaskKind::Cutting).unwrap();
    let plane = camera::Plane {
        origin: [0.0; 3],
        x_axis: [0.1, 0.0, 0.0],
        y_axis: [0.0, 0.0, 0.1],
    };
    let calib = camera::Calibration::look_at(
        [480, 640],
        26.0,
        [0.075, -0.5, 0.04],
        [0.075, 0.0, 0.075],
        [0.0, 0.0, 1.0],
        plane,
    );
    let canonical = camera::painted(&drawing, [205, 165, 112], [118, 118, 122]);
    let photo = camera::view_of(&canonical, &calib, &frame, Rgb([118, 118, 122])).unwrap();
    let (p, c) = (dir.join("photo.png"), dir.join("camera.json"));
    photo.save(&p).unwrap();
    std::fs::write(&c, serde_json::to_string_pretty(&calib).unwrap()).unwrap();
    (p, c)
}

fn segments(csv: &Path) -> usize {
    let text = std::fs::read_to_string(csv).unwrap();
    let mut seen: Vec<&str> = text
        .lines()
        .skip(1)
        .filter_map(|l| l.split(',').next())
        .collect();
    seen.dedup();
    seen.len()
}

#[test]
fn a_photograph_predicts_as_its_drawing_and_bad_cameras_are_refused() {
    let tmp = tempfile::tempdir().unwrap();
    let (data, run) = (tmp.path().join("data"), tmp.path().join("run"));
    generate("cutting", 24, &data, 0);
    ok(&dsdnet(&[
        "train",
        "--data",
        s(&data),
        "--epochs",
        "1",
        "--batch-size",
        "8",
        "--out",
        s(&run),
    ]));
    let (photo, calib) = photograph(&data, tmp.path());
    let predict = |camera: &Path, out: &Path| {
        dsdnet(&[
            "predict",
            "--run",
            s(&run),
            "--image",
            s(&photo),
            "--camera",
            s(camera),
            "--out",
            s(out),
        ])
    };
    let from_photo = tmp.path().join("photo.csv");
    ok(&predict(&calib, &from_photo));
    assert!(segments(&from_photo) >= 1);
    served_as_predicted(&run, &photo, &calib, &from_photo);

    // Calibrations that make no sense: one message naming the file (and the field), no output.
    let edited = |change: &dyn Fn(&mut serde_json::Value)| {
        let mut v: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(&calib).unwrap()).unwrap();
        change(&mut v);
        let path = tmp.path().join("bad.json");
        std::fs::write(&path, v.to_string()).unwrap();
        path
    };
    let out = tmp.path().join("never.csv");
    let o = predict(&edited(&|v| v["intrinsics"]["fy"] = 0.0.into()), &out);
    fails_with(&o, "bad.json");
    fails_with(&o, "intrinsics.fx/fy");
    assert!(!out.exists());
    // A camera whose view misses part of the cutting window.
    let narrow = edited(&|v| {
        v["intrinsics"]["fx"] = 6000.0.into();
        v["intrinsics"]["fy"] = 6000.0.into();
    });
    fails_with(&predict(&narrow, &out), "does not see the task's frame");
    assert!(!out.exists());
    // The calibration is an input: never overwritten.
    assert!(!predict(&calib, &calib).status.success());
    assert!(std::fs::read_to_string(&calib)
        .unwrap()
        .contains("intrinsics"));
}

/// `dsdnet serve --camera` answers a photograph with the motion `predict --camera` wrote, and
/// refuses an image of another size than the calibration's.
fn served_as_predicted(run: &Path, photo: &Path, calib: &Path, predicted: &Path) {
    use std::io::{Read, Write};
    let (mut child, addr, _out) = common::serve(run, &["--camera", s(calib)]);
    let post = |body: &[u8]| -> (u16, serde_json::Value) {
        let mut c = std::net::TcpStream::connect(addr).unwrap();
        let head = format!(
            "POST /predict HTTP/1.1\r\nHost: x\r\nConnection: close\r\nContent-Type: image/png\r\nContent-Length: {}\r\n\r\n",
            body.len()
        );
        c.write_all(head.as_bytes()).unwrap();
        c.write_all(body).unwrap();
        let mut raw = String::new();
        c.read_to_string(&mut raw).unwrap();
        let status = raw.split(' ').nth(1).unwrap().parse().unwrap();
        let json = raw.split("\r\n\r\n").nth(1).unwrap();
        (status, serde_json::from_str(json).unwrap())
    };
    let (status, answer) = post(&std::fs::read(photo).unwrap());
    assert_eq!(status, 200, "{answer}");
    assert_eq!(answer["count"], segments(predicted));
    let rows = std::fs::read_to_string(predicted).unwrap().lines().count() - 1;
    assert_eq!(answer["motion"]["steps"], rows);
    let small = tasks::raster::image_png(&tasks::Image {
        channels: 3,
        height: 100,
        width: 100,
        data: vec![0; 30_000],
    })
    .unwrap();
    let (status, answer) = post(&small);
    assert_eq!(status, 422);
    assert!(
        answer["error"]
            .as_str()
            .unwrap()
            .contains("the camera's calibration takes 640x480"),
        "{answer}"
    );
    let _ = Command::new("kill")
        .args(["-TERM", &child.id().to_string()])
        .status();
    assert!(child.wait().unwrap().success());
}

#[test]
fn sim_without_its_python_says_how_to_get_it() {
    let o = Command::new(env!("CARGO_BIN_EXE_dsdnet"))
        .args(["sim", "photo", "--task", "cutting", "--out", "x.png"])
        .env("DSDNET_PYTHON", "/nonexistent/python3")
        .output()
        .unwrap();
    fails_with(&o, "pip install './python[sim]'");
    assert!(!Path::new("x.png").exists());
}
