//! Evaluation of trained runs and one-command reproduction of the paper's tables.
//!
//! [`evaluate`] scores any [`MotionModel`] (a trained run, or the ground truth through the
//! same path) on dataset samples: the authors' RMSE and DTW, our length-independent
//! versions, the task judges' success, the segment-count accuracy. [`reproduce`] runs one
//! experiment end to end (dataset, fresh scenes, three models, evaluation, figures,
//! `report.md` / `report.json`), reusing every finished step. [`zigzag_study`] is the
//! paper's Fig. 2 (`dsdnet dmp demo`). `examples/custom_model.rs` scores a model of one's
//! own.

mod error;
mod evaluate;
mod execution;
mod experiment;
mod experiment_report;
mod figures;
mod files;
pub mod markdown;
mod motion_model;
mod motion_stats;
mod photographs;
mod reproduce;
mod resources;
mod runs;
mod views;
mod zigzag;

pub use error::{EvalError, Result};
pub use evaluate::{
    evaluate, summarize, summarize_motion, CountErrors, Errors, SampleResult, Summary,
};
pub use execution::{controller_step, Executed};
pub use experiment::{
    Experiment, PaperFigures, QuickBudget, ReproducePreset, QUICK_CUTTING, QUICK_PICKPLACE_FIXED,
    QUICK_PICKPLACE_RANDOM,
};
pub use experiment_report::{ExperimentReport, ModelOutcome, TrainingSummary, ViewOutcome};
pub use figures::{curves_png, motions_png, MODEL_COLORS};
pub use files::{write_file, write_json, EvalFile, EvalPart, ExecutionRecord};
pub use metrics::RESAMPLE_POINTS;
pub use motion_model::{own_start_boundaries, GroundTruth, ModelMotion, MotionModel, Timing};
pub use motion_stats::{motion_stats, MotionStats, MotionSummary};
pub use photographs::{fresh_dataset, fresh_dataset_of, score_images};
pub use reproduce::{check_output_folder, planned_run, reproduce, Hooks, Plan, MODELS, PLAN_FILE};
pub use resources::{peak_rss_bytes, Meter, Resources};
pub use runs::{
    evaluate_run, evaluate_to, executor_options, train_with_curves, with_blend, write_curves,
    EvalRequest, ExecutionRequest, Progress, Silent, SwitchRequest,
};
pub use views::{fresh_scenes, fresh_spec, perturb, EvalView};
pub use zigzag::{zigzag_study, ZigzagRow, ZigzagStudy, SINGLE_BFS, ZIGZAG};
