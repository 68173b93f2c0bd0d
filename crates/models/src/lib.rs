//! DSDNet and the CIMEDNet baselines in burn (`flex` CPU backend; `wgpu` as a feature): the
//! networks, their targets' scaling, a run folder's settings and prediction. Training them
//! is the `training` crate's; the CPU kernels they call are the `kernels` crate's.
//!
//! An image goes in; DSDNet gives M sets of DMP parameters (y0, goal, tau, and weights
//! through one decoder shared by all segments) and a segment count n, and the first n
//! segments rolled out with [`dmp`] are the motion. CIMEDNet gives one DMP for the whole
//! motion. Networks are f32; everything after them is f64.

mod backend;
mod background;
pub mod batch;
mod config;
mod epoch_row;
mod error;
mod net;
mod predict;
mod rng_guard;
mod run;
mod scaler;
mod train_config;
mod train_state;

pub use backend::Backend;
pub use background::Background;
pub use batch::LossKind;
pub use config::{
    ConvLayer, CountHead, ModelConfig, ModelKind, Preset, TrunkConfig, COLOUR_BORDER,
};
pub use epoch_row::{metrics_csv, EpochRow};
pub use error::{file_problem, ModelError, Result};
pub use net::{Net, Output};
pub use predict::{
    decode, execution_csv, motion_csv, read_image, Prediction, Predictor, PREDICT_CHUNK,
    PREDICT_PASS,
};
pub use rng_guard::rng_guard;
pub use run::{
    checkpoint_files, read_json_text, write_atomic, write_json, DataRef, RunChange, RunConfig,
    BEST_WEIGHTS, CHECKPOINT_DIR, CHECKPOINT_STATE, LAST_WEIGHTS, METRICS_FILE, RUN_FILE,
    RUN_FORMAT, RUN_VERSION,
};
pub use scaler::{Scale, Scaler, Targets};
pub use train_config::{Schedule, TrainConfig, MAX_MICRO_BATCHES};
pub use train_state::{RunMode, TrainState};
