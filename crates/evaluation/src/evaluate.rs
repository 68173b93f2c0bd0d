//! Per-sample and aggregate metrics of a model (or of the ground truth) on dataset samples.

use datasets::Dataset;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::error::{EvalError, Result};
use crate::motion_model::MotionModel;
use crate::motion_stats::{MotionStats, MotionSummary};

/// One sample's figures.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SampleResult {
    /// Row of the dataset.
    pub index: usize,
    /// The label's segment count.
    pub true_count: usize,
    /// The model's segment count, for models that predict one.
    pub predicted_count: Option<usize>,
    /// The metrics, absent when the predicted motion is empty or not finite (a diverged
    /// roll-out); such a sample fails every cut or block.
    pub errors: Option<Errors>,
    /// Per cut (cutting) or per block (pick-and-place): did the motion achieve it?
    pub passed: Vec<bool>,
    /// Steps of the predicted motion.
    pub steps: usize,
    /// Duration, smoothness and boundary jumps, for motions of DMP segments.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub motion: Option<MotionStats>,
}

/// How far one predicted motion is from its label.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Errors {
    /// RMSE with the authors' heuristic sampling (the paper's figure).
    pub rmse: f64,
    /// RMSE after resampling both motions to [`metrics::RESAMPLE_POINTS`] over normalised time (ours).
    pub rmse_resampled: f64,
    /// DTW as the authors computed it (per DoF, summed).
    pub dtw: f64,
    /// Multi-DoF Euclidean DTW divided by the warping path length (ours).
    pub dtw_normalized: f64,
}

/// Means over the samples, and success over all cuts or blocks.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    /// Samples evaluated.
    pub samples: usize,
    /// Means of the per-sample [`Errors`] over the measurable samples (`None` if none is).
    pub errors: Option<Errors>,
    /// Samples whose motion could not be measured (empty or not finite).
    pub unmeasurable: usize,
    /// Cuts or blocks achieved, of `total`.
    pub successes: usize,
    /// Cuts or blocks over the samples.
    pub total: usize,
    /// `successes / total` (0 without any).
    pub success_rate: f64,
    /// Samples where every cut or block was achieved.
    pub samples_all_passed: usize,
    /// Share of samples with the right segment count (models that predict one).
    pub count_accuracy: Option<f64>,
    /// Where the misses of a model with a count head come from (absent in files written
    /// before it was added).
    #[serde(default)]
    pub count_errors: Option<CountErrors>,
    /// Duration, smoothness and boundary jumps over the samples, for motions of DMP segments.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub motion: Option<crate::MotionSummary>,
}

/// Samples whose predicted count was too small or too large, and the cuts or blocks missed
/// by each group: a count one short skips a cut, one too many adds a cut past the object.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct CountErrors {
    /// Samples whose predicted count was smaller than the label's.
    pub too_few: usize,
    /// Samples whose predicted count was larger than the label's.
    pub too_many: usize,
    /// Cuts or blocks missed on the samples with too few segments.
    pub missed_with_too_few: usize,
    /// Cuts or blocks missed on the samples with too many segments.
    pub missed_with_too_many: usize,
    /// Cuts or blocks missed on the samples with the right count.
    pub missed_with_right_count: usize,
}

/// Evaluates `model` on the samples `rows` of `dataset`; `progress` is called once per
/// finished sample. Predictions run one image at a time (batch 1, as deployed); metrics and
/// judges run in parallel.
///
/// ```
/// use evaluation::{evaluate, GroundTruth};
///
/// let spec = datasets::DatasetSpec::paper(tasks::TaskKind::Cutting, 4, 1);
/// let data = datasets::generate(&spec, &|| {}).unwrap();
/// let (samples, summary) = evaluate(&GroundTruth, &data, &[0, 1, 2, 3], &|| {}).unwrap();
/// assert_eq!(samples.len(), 4);
/// assert_eq!(summary.successes, summary.total);
/// assert_eq!(summary.errors.unwrap().rmse, 0.0);
/// ```
pub fn evaluate(
    model: &dyn MotionModel,
    dataset: &Dataset,
    rows: &[usize],
    progress: &(dyn Fn() + Sync),
) -> Result<(Vec<SampleResult>, Summary)> {
    if rows.is_empty() {
        return Err(EvalError::Config("no samples to evaluate".into()));
    }
    let judges = &dataset.manifest().spec.judges;
    let mut predicted = Vec::with_capacity(rows.len());
    for &i in rows {
        if i >= dataset.len() {
            return Err(EvalError::Config(format!(
                "sample {i} is out of range (the dataset has {})",
                dataset.len()
            )));
        }
        predicted.push(model.motion(dataset, i)?);
    }
    let results = rows
        .par_iter()
        .zip(predicted.par_iter())
        .map(|(&index, predicted)| {
            let (motion, count) = (predicted.motion.positions(), &predicted.count);
            let label = dataset.motion_of(index);
            let metric = |source| EvalError::Metric { index, source };
            // An empty or non-finite prediction cannot be measured; it scores as a failure
            // with infinite errors rather than stopping the whole evaluation.
            let measurable = !motion.is_empty() && motion.first_non_finite().is_none();
            let errors = if measurable {
                let dtw = metrics::dtw(label, motion).map_err(metric)?;
                Some(Errors {
                    rmse: metrics::sampling_rmse(label, motion).map_err(metric)?,
                    rmse_resampled: metrics::resampled_rmse_checked(
                        label,
                        motion,
                        metrics::RESAMPLE_POINTS,
                    )
                    .map_err(metric)?,
                    dtw: dtw.per_dof,
                    dtw_normalized: dtw.normalized,
                })
            } else {
                None
            };
            let scene = &dataset.scenes()[index];
            let passed = if measurable {
                scene
                    .judge(motion, judges)
                    .map_err(|source| EvalError::Judge { index, source })?
                    .passed
            } else {
                vec![false; scene.judge(label, judges).map(|j| j.total()).unwrap_or(0)]
            };
            progress();
            Ok(SampleResult {
                index,
                true_count: dataset.segments().count[index] as usize,
                predicted_count: *count,
                errors,
                passed,
                steps: motion.steps(),
                motion: match (&predicted.timing, measurable) {
                    (Some(t), true) => Some(crate::motion_stats::motion_stats(motion, t)),
                    _ => None,
                },
            })
        })
        .collect::<Result<Vec<_>>>()?;
    let summary = summarize(&results);
    Ok((results, summary))
}

/// Aggregates per-sample results.
pub fn summarize(results: &[SampleResult]) -> Summary {
    let measured: Vec<&Errors> = results.iter().filter_map(|r| r.errors.as_ref()).collect();
    let n = measured.len() as f64;
    let mean = |f: fn(&Errors) -> f64| measured.iter().map(|e| f(e)).sum::<f64>() / n;
    let successes = results
        .iter()
        .map(|r| r.passed.iter().filter(|&&p| p).count())
        .sum();
    let total: usize = results.iter().map(|r| r.passed.len()).sum();
    let counted: Vec<&SampleResult> = results
        .iter()
        .filter(|r| r.predicted_count.is_some())
        .collect();
    Summary {
        samples: results.len(),
        errors: (!measured.is_empty()).then(|| Errors {
            rmse: mean(|e| e.rmse),
            rmse_resampled: mean(|e| e.rmse_resampled),
            dtw: mean(|e| e.dtw),
            dtw_normalized: mean(|e| e.dtw_normalized),
        }),
        unmeasurable: results.len() - measured.len(),
        successes,
        total,
        success_rate: successes as f64 / total.max(1) as f64,
        samples_all_passed: results
            .iter()
            .filter(|r| r.passed.iter().all(|&p| p))
            .count(),
        count_accuracy: (!counted.is_empty()).then(|| {
            counted
                .iter()
                .filter(|r| r.predicted_count == Some(r.true_count))
                .count() as f64
                / counted.len() as f64
        }),
        count_errors: (!counted.is_empty()).then(|| {
            let mut c = CountErrors::default();
            for r in &counted {
                let missed = r.passed.iter().filter(|&&p| !p).count();
                match r.predicted_count.cmp(&Some(r.true_count)) {
                    std::cmp::Ordering::Less => {
                        c.too_few += 1;
                        c.missed_with_too_few += missed;
                    }
                    std::cmp::Ordering::Greater => {
                        c.too_many += 1;
                        c.missed_with_too_many += missed;
                    }
                    std::cmp::Ordering::Equal => c.missed_with_right_count += missed,
                }
            }
            c
        }),
        motion: summarize_motion(results),
    }
}

/// The motion figures of the samples that have them (`None` if none has).
pub fn summarize_motion(results: &[SampleResult]) -> Option<MotionSummary> {
    let stats: Vec<&MotionStats> = results.iter().filter_map(|r| r.motion.as_ref()).collect();
    if stats.is_empty() {
        return None;
    }
    let n = stats.len() as f64;
    let max = |f: fn(&MotionStats) -> f64| stats.iter().map(|s| f(s)).fold(0.0, f64::max);
    Some(MotionSummary {
        duration_mean: stats.iter().map(|s| s.duration).sum::<f64>() / n,
        jerk_rms: (stats.iter().map(|s| s.jerk_rms.powi(2)).sum::<f64>() / n).sqrt(),
        boundary_position_jump_max: max(|s| s.position_jump_max),
        boundary_velocity_jump_max: max(|s| s.velocity_jump_max),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::motion_model::{GroundTruth, ModelMotion};

    #[test]
    fn the_ground_truth_scores_perfectly() {
        for task in [
            tasks::TaskKind::Cutting,
            tasks::TaskKind::PickplaceFixed,
            tasks::TaskKind::PickplaceRandom,
        ] {
            let spec = datasets::DatasetSpec::paper(task, 12, 5);
            let data = datasets::generate(&spec, &|| {}).unwrap();
            let rows: Vec<usize> = (0..data.len()).collect();
            let (per, s) = evaluate(&GroundTruth, &data, &rows, &|| {}).unwrap();
            assert_eq!(per.len(), 12);
            assert_eq!(s.successes, s.total, "{task:?}");
            assert!(s.total >= 12);
            let e = s.errors.unwrap();
            assert_eq!(e.rmse, 0.0);
            assert_eq!(e.rmse_resampled, 0.0);
            assert_eq!(e.dtw, 0.0);
            assert_eq!(e.dtw_normalized, 0.0);
            assert_eq!(s.unmeasurable, 0);
            assert_eq!(s.count_accuracy, Some(1.0));
            assert_eq!(s.count_errors, Some(CountErrors::default()));
            assert_eq!(s.samples_all_passed, 12);
        }
    }

    /// A model that holds still at the first point of the ground truth.
    struct Still;
    impl MotionModel for Still {
        fn name(&self) -> String {
            "still".into()
        }
        fn motion(&self, dataset: &Dataset, index: usize) -> Result<ModelMotion> {
            let d = dataset.manifest().n_dofs;
            let start = dataset.motion_of(index).row(0).to_vec();
            Ok(ModelMotion {
                motion: dmp::Motion::new(start.repeat(50), d).unwrap(),
                count: None,
                timing: None,
            })
        }
    }

    #[test]
    fn a_motion_that_does_nothing_fails_and_has_errors() {
        let spec = datasets::DatasetSpec::paper(tasks::TaskKind::Cutting, 6, 2);
        let data = datasets::generate(&spec, &|| {}).unwrap();
        let (_, s) = evaluate(&Still, &data, &[0, 1, 2], &|| {}).unwrap();
        assert_eq!(s.successes, 0);
        assert!(s.total > 0);
        let e = s.errors.unwrap();
        assert!(
            e.rmse > 0.05 && e.dtw > 0.1 && e.dtw_normalized > 0.05,
            "{e:?}"
        );
        assert_eq!(s.count_accuracy, None);
        assert_eq!(s.count_errors, None);
        assert!(evaluate(&Still, &data, &[], &|| {}).is_err());
        assert!(evaluate(&Still, &data, &[99], &|| {}).is_err());
    }

    #[test]
    fn count_errors_split_the_misses_by_the_count() {
        let sample = |true_count, predicted, passed: &[bool]| SampleResult {
            index: 0,
            true_count,
            predicted_count: Some(predicted),
            errors: None,
            passed: passed.to_vec(),
            steps: 0,
            motion: None,
        };
        let s = summarize(&[
            sample(7, 5, &[true, false, true, false]),
            sample(5, 5, &[true, true, false]),
            sample(5, 7, &[true, true, true]),
            sample(9, 7, &[true, true, false, true, true]),
        ]);
        assert_eq!(
            s.count_errors,
            Some(CountErrors {
                too_few: 2,
                too_many: 1,
                missed_with_too_few: 3,
                missed_with_too_many: 0,
                missed_with_right_count: 1,
            })
        );
        assert_eq!(s.count_accuracy, Some(0.25));
        // Files written before the field existed still load.
        let mut v = serde_json::to_value(&s).unwrap();
        v.as_object_mut().unwrap().remove("count_errors");
        let old: Summary = serde_json::from_value(v).unwrap();
        assert_eq!(old.count_errors, None);
    }
}
