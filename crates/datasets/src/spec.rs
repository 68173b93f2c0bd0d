//! What a dataset is made of: the task, its size and seed, the world's generator settings and
//! the DMP settings of every label (reference §1.6).

use dmp::DmpConfig;
use serde::{Deserialize, Serialize};
use tasks::{Judges, TaskKind, WorldConfig};

use crate::error::{DatasetError, Result};

/// The DMP configurations of a dataset's labels.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct LabelDmps {
    /// One DMP per segment: DSDNet's targets.
    pub segment: DmpConfig,
    /// One DMP for the whole motion with M·N basis functions: CIMEDNet(=).
    pub cimednet_eq: DmpConfig,
    /// One DMP for the whole motion with many more basis functions: CIMEDNet(+).
    pub cimednet_plus: DmpConfig,
    /// The per-segment fit whose roll-out is the dense ground-truth motion of evaluation
    /// (the authors' `task_tester.py` settings).
    pub evaluation: DmpConfig,
}

impl LabelDmps {
    /// The paper's settings for a task (reference §1.6 and §5.1).
    pub fn paper(task: TaskKind) -> Self {
        let c = |d, n, ay, dt| DmpConfig::new(d, n, ay, dt).expect("valid paper setting");
        match task {
            TaskKind::Cutting => LabelDmps {
                segment: c(2, 20, 7.0, 0.015),
                cimednet_eq: c(2, 300, 100.0, 0.001),
                cimednet_plus: c(2, 1000, 200.0, 0.001),
                evaluation: c(2, 50, 15.0, 0.003),
            },
            TaskKind::PickplaceFixed | TaskKind::PickplaceRandom => LabelDmps {
                segment: c(4, 2, 3.4, 0.024),
                cimednet_eq: c(4, 48, 25.0, 0.001),
                cimednet_plus: c(4, 1000, 200.0, 0.001),
                evaluation: c(4, 2, 3.4, 0.024),
            },
            // The real cutting data (reference §1.6 and §5.3): 50 bf, ay 15, dt 0.005 per
            // segment; CIMEDNet(=) has M·N basis functions (the paper's M = 5); CIMEDNet(+)
            // the 800 / 250 of the paper-era runs. Recorded labels are compared with the
            // recording itself, so `evaluation` only needs to be valid.
            TaskKind::Recorded => LabelDmps {
                segment: c(3, 50, 15.0, 0.005),
                cimednet_eq: c(3, 250, 25.0, 0.001),
                cimednet_plus: c(3, 800, 250.0, 0.001),
                evaluation: c(3, 50, 15.0, 0.005),
            },
        }
    }

    fn all(&self) -> [(&'static str, &DmpConfig); 4] {
        [
            ("segment", &self.segment),
            ("cimednet_eq", &self.cimednet_eq),
            ("cimednet_plus", &self.cimednet_plus),
            ("evaluation", &self.evaluation),
        ]
    }
}

names::value_enum! {
    /// How the label slots past a sample's segment count n are filled.
    #[derive(Default)]
    pub enum Padding : "padding" {
        /// The paper (§III-A-3): slot m gets the mean of slot m over the training samples that
        /// have a real segment m.
        #[default]
        Mean,
        /// The authors' cutting data: the cutting pattern continued past the object.
        Virtual,
    }
}

/// Fractions of the train / validation / test split (the authors' 7:2:1).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct SplitFractions {
    /// Share of the samples for training.
    pub train: f64,
    /// Share for validation.
    pub val: f64,
    /// Share for testing.
    pub test: f64,
}

impl Default for SplitFractions {
    fn default() -> Self {
        SplitFractions {
            train: 0.7,
            val: 0.2,
            test: 0.1,
        }
    }
}

/// Everything that determines a dataset's bytes.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct DatasetSpec {
    /// The task.
    pub task: TaskKind,
    /// N, the samples.
    pub count: usize,
    /// The seed of every random draw.
    pub seed: u64,
    /// The world's generator settings.
    pub world: WorldConfig,
    /// The DMP settings of every label.
    pub dmps: LabelDmps,
    /// How label slots past n are filled.
    pub padding: Padding,
    /// The split's fractions.
    pub split: SplitFractions,
    /// The success judges and their tolerances, kept so any split is judged the same later.
    pub judges: Judges,
}

impl DatasetSpec {
    /// The paper's dataset for `task` with `count` samples.
    pub fn paper(task: TaskKind, count: usize, seed: u64) -> Self {
        DatasetSpec {
            task,
            count,
            seed,
            world: task.world(),
            dmps: LabelDmps::paper(task),
            padding: Padding::Mean,
            split: SplitFractions::default(),
            judges: Judges::default(),
        }
    }

    /// Checks that the parts fit together and that [`crate::generate`], which holds the
    /// whole dataset in memory, stays within the memory limit ([`Self::estimate_bytes`]).
    pub fn validate(&self) -> Result<()> {
        self.check_settings()?;
        limits::check(self.estimate_bytes(), || {
            format!("a dataset of {} {} samples", self.count, self.task)
        })?;
        Ok(())
    }

    /// Checks that the parts fit together and that [`crate::generate_to`], which holds
    /// `chunk` samples and `previews` preview samples at a time, stays within the memory
    /// limit ([`Self::estimate_streamed_bytes`]). The disk space it needs is
    /// [`Self::estimate_disk_bytes`].
    pub fn validate_streamed(&self, chunk: usize, previews: usize) -> Result<()> {
        self.check_settings()?;
        limits::check(self.estimate_streamed_bytes(chunk, previews), || {
            format!(
                "a dataset of {} {} samples ({} at a time)",
                self.count,
                self.task,
                chunk.clamp(1, self.count.max(1))
            )
        })?;
        Ok(())
    }

    /// Checks that the parts fit together.
    fn check_settings(&self) -> Result<()> {
        let bad = |m: String| Err(DatasetError::Spec(m));
        if self.count == 0 {
            return bad("a dataset needs at least one sample (count = 0)".into());
        }
        let d = self.world.n_dofs();
        for (name, c) in self.dmps.all() {
            c.validate()
                .map_err(|e| DatasetError::Spec(format!("{name} DMP: {e}")))?;
            if c.n_dofs != d {
                return bad(format!(
                    "{name} DMP has {} DoFs, the {} world has {d}",
                    c.n_dofs, self.task
                ));
            }
        }
        let s = self.split;
        let parts = [s.train, s.val, s.test];
        if parts.iter().any(|f| !f.is_finite() || *f < 0.0)
            || (s.train + s.val + s.test - 1.0).abs() > 1e-9
        {
            return bad(format!(
                "split fractions must be >= 0 and sum to 1, got {} / {} / {}",
                s.train, s.val, s.test
            ));
        }
        if self.padding == Padding::Virtual && !matches!(self.world, WorldConfig::Cutting(_)) {
            return bad("virtual padding exists only for the cutting task".into());
        }
        Ok(())
    }

    /// The memory [`crate::generate`] needs: per sample its image, its labels for all three
    /// models and its dense motion (each held twice while the arrays are assembled), plus
    /// about 2 KB of scene.
    pub fn estimate_bytes(&self) -> u64 {
        self.sample_bytes()
            .saturating_mul(2)
            .saturating_mul(self.count as u64)
    }

    /// The memory [`crate::generate_to`] needs when it makes `chunk` samples at a time: four
    /// chunks of samples (the one being made, held twice while it is collected, one waiting
    /// and one being written), the `previews` samples it keeps for the preview pictures, and
    /// [`STREAMED_BYTES_PER_SAMPLE`] per sample of the whole dataset (its split, segment
    /// count and motion offset).
    pub fn estimate_streamed_bytes(&self, chunk: usize, previews: usize) -> u64 {
        let held = chunk.clamp(1, self.count.max(1)) as u64;
        let kept = previews.min(self.count) as u64;
        limits::total(&[
            self.sample_bytes().saturating_mul(held.saturating_mul(4)),
            self.sample_bytes().saturating_mul(kept),
            STREAMED_BYTES_PER_SAMPLE.saturating_mul(self.count as u64),
            STREAMED_BUFFER_BYTES,
        ])
    }

    /// The disk space [`crate::generate_to`] needs at its peak, an upper bound: `data.npz`
    /// with every sample's dense motion as long as it can be (M segments), `scenes.json`,
    /// and the largest array's temporary part while `data.npz` is assembled from the parts.
    pub fn estimate_disk_bytes(&self) -> u64 {
        let d = self.world.n_dofs();
        let m = self.world.max_segments();
        let f64s = |dims: &[usize]| limits::bytes_of::<f64>(dims);
        let single = |nb: usize| limits::total(&[f64s(&[d, nb]), f64s(&[2 * d + 1])]);
        let parts = [
            limits::bytes_of::<u8>(&self.world.image_shape()),
            f64s(&[m, d, self.dmps.segment.n_bfs]),
            single(self.dmps.cimednet_eq.n_bfs),
            single(self.dmps.cimednet_plus.n_bfs),
            f64s(&[m, self.dmps.evaluation.timesteps(), d]),
        ];
        let per_sample = limits::total(&[
            limits::total(&parts),
            f64s(&[m, 2 * d + 1]),
            limits::bytes_of::<u8>(&[m]),
            16,
            SCENE_DISK_BYTES,
        ]);
        let n = self.count as u64;
        let largest = parts.iter().copied().max().unwrap_or(0);
        limits::total(&[
            per_sample.saturating_mul(n),
            largest.saturating_mul(n),
            1 << 20,
        ])
    }

    /// One sample in memory: its image, its labels for all three models and its dense
    /// motion, plus about 2 KB of scene.
    fn sample_bytes(&self) -> u64 {
        let d = self.world.n_dofs();
        let m = self.world.max_segments();
        let e = &self.dmps.evaluation;
        let labels = [
            m.saturating_mul(d.saturating_mul(self.dmps.segment.n_bfs.saturating_add(2))),
            d.saturating_mul(self.dmps.cimednet_eq.n_bfs.saturating_add(2)),
            d.saturating_mul(self.dmps.cimednet_plus.n_bfs.saturating_add(2)),
            m.saturating_mul(e.timesteps()).saturating_mul(d),
        ]
        .iter()
        .fold(0usize, |a, &b| a.saturating_add(b));
        limits::total(&[
            limits::bytes_of::<u8>(&self.world.image_shape()),
            limits::bytes_of::<f64>(&[labels]),
            2048,
        ])
    }
}

/// What [`crate::generate_to`] keeps in memory for every sample of the dataset: its place in
/// the split (8 bytes, 16 while the split is drawn), its segment counts and its motion offset.
pub const STREAMED_BYTES_PER_SAMPLE: u64 = 32;

/// The write buffers of [`crate::generate_to`].
const STREAMED_BUFFER_BYTES: u64 = 4 << 20;

/// A scene in `scenes.json`, at most (a cutting scene takes about 5 KB on average, a
/// pick-and-place scene about 2 KB).
const SCENE_DISK_BYTES: u64 = 8192;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn padding_names() {
        assert_eq!("virtual".parse(), Ok(Padding::Virtual));
        assert_eq!(
            "x".parse::<Padding>().unwrap_err().to_string(),
            "unknown padding 'x' (expected mean or virtual)"
        );
    }
}
