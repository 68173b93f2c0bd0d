//! The padding of the segment slots past each sample's n (the paper, §III-A-3): the padding
//! DMP of a slot is the mean of that slot over the training samples with a real segment
//! there, else over all samples with one, else a rest segment at the slot before's goal (no
//! sample reaches the slot).
//!
//! The means are taken from running sums ([`PaddingSums`]), which the in-memory path
//! ([`Dataset::assemble`](crate::Dataset::assemble)) fills from all its samples at once and
//! the streamed one ([`crate::generate_to`]) a sample at a time, in the same order, so both
//! pad with the same bits.

use dmp::{Dmp, DmpConfig};

use crate::error::{DatasetError, Result};
use crate::labels::SampleLabels;

/// Running sums of one segment slot's labels, in sample order, for its padding mean.
#[derive(Clone)]
struct Sums {
    samples: usize,
    y0: Vec<f64>,
    goal: Vec<f64>,
    /// `[D][bf]`.
    w: Vec<Vec<f64>>,
    tau: f64,
}

impl Sums {
    /// Empty sums of DMPs with `d` DoFs and `nb` basis functions.
    fn new(d: usize, nb: usize) -> Self {
        // The start of `Iterator::sum` for f64, so each sum is bit for bit the one
        // `Iterator::sum` takes over the same values in the same order (how the padding of
        // the datasets already written was taken).
        let zero: f64 = std::iter::empty::<f64>().sum();
        Sums {
            samples: 0,
            y0: vec![zero; d],
            goal: vec![zero; d],
            w: vec![vec![zero; nb]; d],
            tau: zero,
        }
    }

    /// Adds the values of `dmp` (of the DoFs and basis functions of the sums) to the sums.
    fn add(&mut self, dmp: &Dmp) {
        for (j, (y0, goal)) in self.y0.iter_mut().zip(&mut self.goal).enumerate() {
            *y0 += dmp.y0[j];
            *goal += dmp.goal[j];
        }
        for (j, row) in self.w.iter_mut().enumerate() {
            for (b, w) in row.iter_mut().enumerate() {
                *w += dmp.w[j][b];
            }
        }
        self.tau += dmp.tau;
        self.samples += 1;
    }

    /// The mean of the added DMPs (at least one), a DMP of `config`.
    fn mean(&self, config: &DmpConfig) -> dmp::Result<Dmp> {
        let k = self.samples as f64;
        let mean = |sums: &Vec<f64>| sums.iter().map(|v| v / k).collect();
        Dmp::new(
            config.clone(),
            mean(&self.y0),
            mean(&self.goal),
            self.w.iter().map(mean).collect(),
            self.tau / k,
        )
    }
}

/// The padding sums of one slot: over the training samples that have a real segment there,
/// and over all samples that have one.
#[derive(Clone)]
struct SlotSums {
    train: Sums,
    all: Sums,
}

/// The padding sums of every segment slot, filled a sample at a time in index order.
pub(crate) struct PaddingSums {
    slots: Vec<SlotSums>,
}

impl PaddingSums {
    /// Empty sums of `m` slots of DMPs of `config`.
    pub(crate) fn new(m: usize, config: &DmpConfig) -> Self {
        let (d, nb) = (config.n_dofs, config.n_bfs);
        let slot = SlotSums {
            train: Sums::new(d, nb),
            all: Sums::new(d, nb),
        };
        PaddingSums {
            slots: vec![slot; m],
        }
    }

    /// The sums of `m` slots of DMPs of `config` over the samples `labels` (in index order)
    /// whose training part is `train`: the training sums add those samples in `train`
    /// order, the sums over all samples add every sample in index order.
    pub(crate) fn of_samples(
        labels: &[SampleLabels],
        train: &[usize],
        m: usize,
        config: &DmpConfig,
    ) -> Self {
        let mut sums = PaddingSums::new(m, config);
        for &i in train {
            sums.add_train(real_segments(&labels[i], m));
        }
        for l in labels {
            sums.add_all(real_segments(l, m));
        }
        sums
    }

    /// Adds the real segments of a training sample (one per slot, from the first) to the
    /// sums over the training samples.
    pub(crate) fn add_train(&mut self, segments: &[Dmp]) {
        for (sums, dmp) in self.slots.iter_mut().zip(segments) {
            sums.train.add(dmp);
        }
    }

    /// Adds the real segments of a sample (one per slot, from the first) to the sums over
    /// all samples.
    pub(crate) fn add_all(&mut self, segments: &[Dmp]) {
        for (sums, dmp) in self.slots.iter_mut().zip(segments) {
            sums.all.add(dmp);
        }
    }

    /// The padding DMP (of `config`) of every slot: the mean over the training samples with
    /// a real segment there, else over all samples with one, else a rest segment at the
    /// slot before's goal (at zero for the first slot).
    pub(crate) fn padding(&self, config: &DmpConfig) -> Result<Vec<Dmp>> {
        let (d, nb) = (config.n_dofs, config.n_bfs);
        let mut out: Vec<Dmp> = Vec::with_capacity(self.slots.len());
        for (s, sums) in self.slots.iter().enumerate() {
            let pool = if sums.train.samples > 0 {
                &sums.train
            } else {
                &sums.all
            };
            let dmp = if pool.samples == 0 {
                let at = out
                    .last()
                    .map(|p: &Dmp| p.goal.clone())
                    .unwrap_or_else(|| vec![0.0; d]);
                Dmp::new(config.clone(), at.clone(), at, vec![vec![0.0; nb]; d], 1.0)
            } else {
                pool.mean(config)
            }
            .map_err(|e| DatasetError::Spec(format!("padding of segment slot {s}: {e}")))?;
            out.push(dmp);
        }
        Ok(out)
    }
}

/// The real segments of sample `labels` that fit the `m` slots (its first n, at most m).
fn real_segments(labels: &SampleLabels, m: usize) -> &[Dmp] {
    &labels.segments[..labels.count.min(m)]
}
