//! Discrete Dynamic Movement Primitives (DMPs) in f64.
//!
//! Everything in DSDNet is a DMP underneath: labels are DMPs fitted to demonstrations and
//! every predicted motion is a batch of DMP segments rolled out and joined. The default
//! [`Formulation::Pydmps`] reproduces pydmps 0.2 (which made the paper's labels) to
//! floating-point rounding; [`Formulation::Robust`] fixes its numerical weak points.
//!
//! ```
//! use dmp::{fit, DmpConfig, Integrator};
//! let config = DmpConfig::new(2, 20, 7.0, 0.015).unwrap();
//! let path = [0.1, 0.0, 0.1, 1.0, 0.3, 1.0]; // three samples of (x, y)
//! let dmp = fit(&config, &path).unwrap();
//! let motion = Integrator::new(&config).unwrap().rollout(&dmp).unwrap();
//! assert_eq!(motion.steps(), 66);
//! ```
//!
//! This crate has no ML dependency; it is the lowest layer of the workspace.

mod config;
mod error;
mod executor;
mod fastexp;
mod fit;
mod params;
mod rollout;
mod sequence;

pub use config::{linspace, Basis, DmpConfig, Formulation, DEFAULT_AX, RUN_TIME};
pub use error::{DmpError, Result};
pub use executor::{
    execute, Blend, BlendZone, Boundary, Convergence, Execution, Executor, ExecutorConfig, Joining,
    JoiningKind, State, SwitchAt, ViaPoints, DEFAULT_PHASE_STOP_GAIN, DEFAULT_SWITCH_AT,
    MAX_CONVERGENCE_OVERRUN, MAX_EXECUTION_VALUES,
};
pub use fit::{fit, Fitter, PYDMPS_GOAL_OFFSET};
pub use motion::{Motion, MotionError, Positions};
pub use params::{Dmp, DmpBatch, ROBUST_AMPLITUDE_EPS};
pub use rollout::{BatchTrajectory, Integrator, Trajectory};
pub use sequence::{rollout_motions, Motions, SegmentStart};
