//! Parallel, seeded generation of a dataset.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;

use crate::dataset::Dataset;
use crate::error::{DatasetError, Result};
use crate::labels::{Labeler, SampleLabels};
use crate::spec::{DatasetSpec, Padding};

/// The random generator of sample `index`: ChaCha8 seeded with the dataset seed, on the
/// sample's own stream, so a sample's draws do not depend on which thread makes it or on
/// how many samples there are.
pub fn sample_rng(seed: u64, index: usize) -> ChaCha8Rng {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(index as u64);
    rng
}

/// Makes a dataset (scenes, images, labels, split) in memory. Samples are made in parallel on
/// rayon's pool; `progress` is called once per finished sample. The result depends only on
/// `spec`. It holds every sample at once ([`DatasetSpec::validate`] refuses a dataset whose
/// estimate exceeds the memory limit); [`crate::generate_to`] writes a dataset of any size to
/// disk with the same bytes, holding a chunk of samples at a time.
///
/// ```
/// use datasets::{generate, Dataset, DatasetSpec};
/// let spec = DatasetSpec::paper(tasks::TaskKind::PickplaceFixed, 6, 1);
/// let dataset = generate(&spec, &|| {}).unwrap();
/// assert_eq!(dataset.images().shape(), [6, 3, 150, 150]);
/// let tmp = tempfile::tempdir().unwrap();
/// let dir = tmp.path().join("data");
/// dataset.save(&dir, &datasets::previews(&dataset, 2).unwrap(), false).unwrap();
/// let loaded = Dataset::load(&dir).unwrap();
/// assert_eq!(loaded.images(), dataset.images());
/// assert_eq!(loaded.manifest().files.previews.len(), 2);
/// ```
pub fn generate(spec: &DatasetSpec, progress: &(dyn Fn() + Sync)) -> Result<Dataset> {
    spec.validate()?;
    let labeler = Labeler::new(&spec.dmps).map_err(|e| DatasetError::Spec(e.to_string()))?;
    let virtual_segments = spec.padding == Padding::Virtual;
    let samples: Vec<(tasks::Image, SampleLabels, tasks::Scene)> = (0..spec.count)
        .into_par_iter()
        .map(|index| {
            let sample = make_sample(spec, &labeler, virtual_segments, index)?;
            progress();
            Ok(sample)
        })
        .collect::<Result<Vec<_>>>()?;
    let mut images = Vec::with_capacity(samples.len());
    let mut labels = Vec::with_capacity(samples.len());
    let mut scenes = Vec::with_capacity(samples.len());
    for (i, l, s) in samples {
        images.push(i);
        labels.push(l);
        scenes.push(s);
    }
    Dataset::assemble(spec, images, labels, scenes)
}

/// Sample `index` of a dataset: its scene, its image and its labels.
pub(crate) fn make_sample(
    spec: &DatasetSpec,
    labeler: &Labeler,
    virtual_segments: bool,
    index: usize,
) -> Result<(tasks::Image, SampleLabels, tasks::Scene)> {
    let mut rng = sample_rng(spec.seed, index);
    let bad = |e: tasks::TaskError| DatasetError::Spec(e.to_string());
    let scene = spec.world.generate(&mut rng, index).map_err(bad)?;
    let image = scene.render().map_err(bad)?;
    let labels = labeler
        .label(&scene, virtual_segments)
        .map_err(|source| DatasetError::Label { index, source })?;
    Ok((image, labels, scene))
}
