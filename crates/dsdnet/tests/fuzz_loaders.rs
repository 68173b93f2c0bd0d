//! 10 000 random and mutated inputs to each file loader: the dataset's manifest, scenes and
//! arrays (npz), a run's run.json and weights (safetensors), input images (PNG, JPEG) and
//! recordings (CSV). None may panic or hang; each bad one is refused with a message. The
//! command line's own CSV path and DMP parameter loaders are fuzzed by the binary's unit
//! tests (`cargo test --release -p dsdnet --lib never_panic`).

mod fuzz;

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use datasets::{generate, Dataset, DatasetSpec};
use fuzz::fuzz;
use models::{CountHead, ModelConfig, ModelKind, Predictor, Preset, RunMode, TrainConfig};

const CASES: usize = 10_000;

/// A 4-sample cutting dataset and a 1-epoch run on it, made once per test binary under
/// cargo's temporary folder for tests.
fn fixtures() -> &'static (PathBuf, PathBuf) {
    static FIXTURES: OnceLock<(PathBuf, PathBuf)> = OnceLock::new();
    FIXTURES.get_or_init(|| {
        let root = Path::new(env!("CARGO_TARGET_TMPDIR")).join("fuzz-loaders");
        let _ = std::fs::remove_dir_all(&root);
        let data_dir = root.join("data");
        let spec = DatasetSpec::paper(tasks::TaskKind::Cutting, 4, 7);
        let data = generate(&spec, &|| {}).unwrap();
        data.save(&data_dir, &[], false).unwrap();
        let model = ModelConfig::for_dataset(
            data.manifest(),
            ModelKind::Dsdnet,
            Preset::Compact,
            CountHead::Classify,
        )
        .unwrap();
        let config = TrainConfig {
            epochs: 1,
            ..TrainConfig::for_preset(Preset::Compact)
        };
        let run = root.join("run");
        training::train(
            &data,
            &data_dir,
            &model,
            &config,
            &run,
            RunMode::New,
            &training::Quiet,
        )
        .unwrap();
        (data_dir, run)
    })
}

/// A private copy of `dir` in which the test mutates `file`.
fn copy_of(dir: &Path, tag: &str) -> (tempfile::TempDir, PathBuf) {
    let tmp = tempfile::tempdir().unwrap();
    let to = tmp.path().join(tag);
    copy_dir(dir, &to);
    (tmp, to)
}

fn copy_dir(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for e in std::fs::read_dir(from).unwrap() {
        let e = e.unwrap();
        let target = to.join(e.file_name());
        if e.file_type().unwrap().is_dir() {
            copy_dir(&e.path(), &target);
        } else {
            std::fs::copy(e.path(), target).unwrap();
        }
    }
}

/// Fuzzes `file` of a copy of `dir` through `load(dir)`.
fn fuzz_file<E: std::fmt::Display + 'static>(
    dir: &Path,
    file: &str,
    hot: usize,
    load: fn(&Path) -> Result<(), E>,
) {
    let (tmp, dir) = copy_of(dir, file);
    let path = dir.join(file);
    let valid = std::fs::read(&path).unwrap();
    let refused = fuzz(file, valid, CASES, hot, move |bytes| {
        std::fs::write(&path, bytes).unwrap();
        load(&dir)
    });
    drop(tmp);
    assert!(
        refused > CASES / 2,
        "{file}: only {refused} of {CASES} refused"
    );
}

fn load_dataset(dir: &Path) -> datasets::Result<()> {
    Dataset::load(dir).map(|_| ())
}

#[test]
fn dataset_manifests_never_panic() {
    fuzz_file(&fixtures().0, "manifest.json", 512, load_dataset);
}

#[test]
fn dataset_scenes_never_panic() {
    fuzz_file(&fixtures().0, "scenes.json", 512, load_dataset);
}

#[test]
fn dataset_arrays_never_panic() {
    fuzz_file(&fixtures().0, "data.npz", 4096, load_dataset);
}

#[test]
fn run_files_never_panic() {
    fuzz_file(&fixtures().1, "run.json", 512, |dir| {
        models::RunConfig::load(dir).map(|_| ())
    });
}

#[test]
fn weights_never_panic() {
    fuzz_file(&fixtures().1, "best.safetensors", 4096, |dir| {
        Predictor::load(dir).map(|_| ())
    });
}

#[test]
fn images_never_panic() {
    let (data, _) = fixtures();
    let dataset = Dataset::load(data).unwrap();
    let image = dataset.image_of(0);
    let png = tasks::raster::image_png(&image).unwrap();
    let grey =
        image::GrayImage::from_raw(image.width as u32, image.height as u32, image.data.clone())
            .unwrap();
    let mut jpeg = Vec::new();
    image::DynamicImage::ImageLuma8(grey)
        .write_to(
            &mut std::io::Cursor::new(&mut jpeg),
            image::ImageFormat::Jpeg,
        )
        .unwrap();
    let tmp = tempfile::tempdir().unwrap();
    for (name, valid) in [("image.png", png), ("image.jpg", jpeg)] {
        let path = tmp.path().join(name);
        let shape = [1, 100, 100];
        fuzz(name, valid, CASES / 2, 256, move |bytes| {
            std::fs::write(&path, bytes).unwrap();
            models::read_image(&path, shape).map(|_| ())
        });
    }
}

#[test]
fn recordings_never_panic() {
    let tmp = tempfile::tempdir().unwrap();
    let demos = tmp.path().join("demos");
    demos::write_demos(&demos, &demos::SimConfig::default(), 1, 3, &|| {}).unwrap();
    let path = demos.join("demo-000.csv");
    let text = std::fs::read(&path).unwrap();
    // The header and the first rows matter most; a shorter valid recording keeps it fast.
    let short: Vec<u8> = text
        .split(|&b| b == b'\n')
        .take(400)
        .flat_map(|l| l.iter().copied().chain([b'\n']))
        .collect();
    let refused = fuzz("recording", short, CASES, 256, move |bytes| {
        std::fs::write(&path, bytes).unwrap();
        demos::read_recording(&path).map(|_| ())
    });
    assert!(refused > 0);
}
