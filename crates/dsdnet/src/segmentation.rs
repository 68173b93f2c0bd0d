//! The segmentation flags shared by `dsdnet import` and `dsdnet show --demo`: where a
//! recording pauses.

use clap::Args;
use demos::SegmentConfig;

/// Segmentation flags shared by `import` and `show --demo`.
#[derive(Args, Clone)]
pub struct SegmentArgs {
    /// Speed below which the hand rests, position units per second (default: derived from
    /// each recording: max(10 % of its 95th-percentile speed, 3x its 10th percentile)).
    #[arg(long)]
    pause_speed: Option<f64>,
    /// Shortest pause, seconds.
    #[arg(long, default_value_t = 0.15)]
    min_pause: f64,
    /// Shortest motion piece, seconds.
    #[arg(long, default_value_t = 0.15)]
    min_segment: f64,
    /// Gaussian smoothing of positions before the speed is taken, seconds.
    #[arg(long, default_value_t = 0.04)]
    smoothing: f64,
    /// Keep the threshold crossings as boundaries (no minimum-jerk refinement).
    #[arg(long)]
    no_refine: bool,
}

impl SegmentArgs {
    /// The segmentation settings the flags name.
    pub fn config(&self) -> SegmentConfig {
        SegmentConfig {
            pause_speed: self.pause_speed,
            min_pause: self.min_pause,
            min_segment: self.min_segment,
            smoothing: self.smoothing,
            refine: !self.no_refine,
        }
    }
}
