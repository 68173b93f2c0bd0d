//! DSDNet and the CIMEDNet baselines in burn (`flex` CPU backend; `wgpu` as a feature).
//!
//! An image goes in; DSDNet gives M sets of DMP parameters (y0, goal, tau, and weights
//! through one decoder shared by all segments) and a segment count n, and the first n
//! segments rolled out with [`dmp`] are the motion. CIMEDNet gives one DMP for the whole
//! motion. Networks are f32; everything after them is f64.

pub mod adam;
mod batch;
pub mod bench;
mod config;
pub mod conv;
mod error;
mod net;
mod options;
pub mod pool;
mod predict;
mod run;
mod run_folder;
mod scaler;
mod spectral;
mod strategy;
pub mod tanh;
mod train;

pub use batch::LossKind;
pub use config::{
    ConvLayer, CountHead, ModelConfig, ModelKind, Preset, TrunkConfig, COLOUR_BORDER,
};
pub use error::{ModelError, Result};
pub use net::{Net, Output};
pub use options::TrainOptions;
pub use predict::{
    decode, execution_csv, motion_csv, read_image, Prediction, Predictor, PREDICT_CHUNK,
    PREDICT_PASS,
};
pub use run::{
    checkpoint_files, DataRef, RunConfig, BEST_WEIGHTS, CHECKPOINT_STATE, LAST_WEIGHTS,
    METRICS_FILE, RUN_FILE,
};
pub use run_folder::RunFolder;
pub use scaler::{Background, Scale, Scaler, Targets};
pub use strategy::{EarlyStopping, KeepBest};
pub use train::{
    rng_guard, train, Backend, EpochRow, Observer, Quiet, RunMode, Schedule, TrainConfig,
    TrainState, MAX_MICRO_BATCHES,
};
