//! Figures for dsdnet: plots rendered with plotters into PNG files.
//!
//! Plots are drawn into an in-memory RGB buffer, encoded as PNG and written through a
//! temporary file that is renamed into place, so an interrupted run never leaves a partial
//! image. Text uses DejaVu Sans embedded in the binary, so rendering needs no system fonts.

mod figures;
mod legend;
mod output;

pub use figures::{
    basis_study_figure, executed_motions, learning_curves, speed_profile, BasisStudy,
    ExecutedMotion, Series, SpeedProfile,
};
pub use legend::{legend_strip, LEGEND_HEIGHT};
pub use output::{encode_png, ReportError};

/// Result type of this crate.
pub type Result<T> = std::result::Result<T, ReportError>;
