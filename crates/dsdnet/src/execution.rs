//! The execution flags shared by `dsdnet predict` and `dsdnet evaluate`: whether and how
//! the predicted segments run through the online executor.

use anyhow::{Context, Result};
use clap::Args;

/// How a predicted motion is executed.
#[derive(Args, Clone, Debug)]
pub struct ExecutionArgs {
    /// Run the segments through the online executor: `stop` (each from where the last one is,
    /// at rest, once it has run its steps) or `smooth` (from the current position and
    /// velocity, at the switch point). Without it the segments are rolled out offline, each
    /// from its own predicted start (the paper).
    #[arg(long, value_parser = crate::values::names::<dmp::JoiningKind>())]
    pub joining: Option<dmp::JoiningKind>,
    /// Smooth joining: when a segment hands over. A share of its roll-out in (0, 1], or
    /// `arrive`: once its position is within `--arrive-within` of its goal, or at the end of
    /// its roll-out (default: the task's; arrive for cutting, 0.7 for pick-and-place).
    #[arg(long, requires = "joining")]
    pub switch_at: Option<evaluation::SwitchRequest>,
    /// With `--switch-at arrive`: the arrival distance in the task's units (default: the
    /// cutting judge's depth tolerance, 0.01; one map unit for pick-and-place). Given alone,
    /// every segment arrives within it (no via points).
    #[arg(long, requires = "switch_at")]
    pub arrive_within: Option<f64>,
    /// With `--switch-at arrive`: the via points' distance (drawn cutting: the up-and-over
    /// segments hand over within it of the point above the next cut; default the cutting
    /// judge's position tolerance, 0.1).
    #[arg(long, requires = "switch_at")]
    pub via_within: Option<f64>,
    /// Controller rate of the executor in Hz (default: the DMP's own 1 / dt).
    #[arg(long, requires = "joining")]
    pub rate: Option<f64>,
}

impl ExecutionArgs {
    /// The switch point the flags name (`--arrive-within` only with `--switch-at arrive`).
    pub fn switch_request(&self) -> Result<Option<evaluation::SwitchRequest>> {
        evaluation::SwitchRequest::with_distance(
            self.switch_at,
            self.arrive_within,
            self.via_within,
        )
        .context("--arrive-within / --via-within")
    }

    /// The executor's options, if `--joining` was given; smooth joining switches at the
    /// world's default unless `--switch-at` says otherwise.
    pub fn options(&self, world: &tasks::WorldConfig) -> Result<Option<dmp::ExecutorConfig>> {
        evaluation::executor_options(self.joining, self.switch_request()?, world)
            .context("--joining / --switch-at")
    }
}
