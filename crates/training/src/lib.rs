//! Training DSDNet and the CIMEDNet baselines of the `models` crate.
//!
//! - [`train_run`]: a run as one call, from a dataset folder to a trained run folder, as
//!   `dsdnet train` and the Python package's `train` do it; a resume may extend the epoch
//!   limit and refuses any other setting that differs from the stored run's ([`TrainRequest`]);
//! - [`train()`]: the epoch loop on a loaded dataset: a seeded batch order, validation every
//!   epoch, early stopping on the validation motion error ([`EarlyStopping`]), the best and the
//!   last weights, a checkpoint every epoch ([`RunFolder`]) and exact resumption;
//! - [`mod@bench`]: training images per second and batch-1 latency (`dsdnet bench models`).
//!
//! A setting travels down the layers only: the command line's flags become
//! [`TrainOptions`], which become the stored [`models::TrainConfig`] the loop reads.

mod optimizer;
mod options;
mod resume;
mod run_folder;
mod strategy;
mod train;
mod train_request;
mod train_run;

pub mod bench;

pub use optimizer::adam;
pub use options::TrainOptions;
pub use run_folder::RunFolder;
pub use strategy::{EarlyStopping, KeepBest};
pub use train::{train, Observer, Quiet};
pub use train_request::{TrainRequest, Trained};
pub use train_run::{train_run, train_run_holding};
