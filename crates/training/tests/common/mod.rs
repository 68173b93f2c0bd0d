//! What the training tests share: a tiny dataset on disk, the compact model and an
//! interrupting observer.

use std::cell::Cell;
use std::path::Path;

use datasets::{generate, Dataset, DatasetSpec};
use models::{CountHead, ModelConfig, ModelKind, Preset};
use tasks::TaskKind;
use training::Observer;

/// `count` scenes of `task` (paper settings, seed 4), saved to `dir`.
pub fn dataset(task: TaskKind, count: usize, dir: &Path) -> Dataset {
    let data = generate(&DatasetSpec::paper(task, count, 4), &|| {}).unwrap();
    data.save(dir, &[], true).unwrap();
    data
}

/// The compact preset of `kind` for `data`, with a classified count.
pub fn compact(data: &Dataset, kind: ModelKind) -> ModelConfig {
    ModelConfig::for_dataset(data.manifest(), kind, Preset::Compact, CountHead::Classify).unwrap()
}

/// Stops after `after` epochs, as Ctrl-C between epochs would.
pub struct StopAfter {
    after: usize,
    seen: Cell<usize>,
}

impl StopAfter {
    /// An observer that interrupts training after `after` epochs.
    pub fn new(after: usize) -> Self {
        StopAfter {
            after,
            seen: Cell::new(0),
        }
    }
}

impl Observer for StopAfter {
    fn epoch(&self, _row: &models::EpochRow) {
        self.seen.set(self.seen.get() + 1);
    }
    fn interrupt(&self) -> bool {
        self.seen.get() >= self.after
    }
}
