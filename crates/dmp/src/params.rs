use serde::{Deserialize, Serialize};

use crate::config::{DmpConfig, Formulation};
use crate::error::{check_finite, check_len, DmpError, Result};

/// Below this |g - y0| a robust DMP is retargeted by translation only: there is no
/// amplitude to take a ratio of.
pub const ROBUST_AMPLITUDE_EPS: f64 = 1e-9;

/// One multi-DoF discrete DMP: its configuration and its parameters.
///
/// `w` holds one row of `n_bfs` weights per DoF, the layout of pydmps' `w` and of
/// `PARAMS.json`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Dmp {
    /// Dimensions, gains and time step.
    #[serde(flatten)]
    pub config: DmpConfig,
    /// Start position, one value per DoF.
    pub y0: Vec<f64>,
    /// Goal position, one value per DoF (pydmps' offset goal where the fit applied it).
    pub goal: Vec<f64>,
    /// Basis weights, `[n_dofs][n_bfs]`.
    pub w: Vec<Vec<f64>>,
    /// Temporal scaling; τ > 1 runs faster (`int(T / τ)` steps).
    pub tau: f64,
}

impl Dmp {
    /// A DMP from parts, checked for shape and finiteness.
    pub fn new(
        config: DmpConfig,
        y0: Vec<f64>,
        goal: Vec<f64>,
        w: Vec<Vec<f64>>,
        tau: f64,
    ) -> Result<Self> {
        let dmp = Dmp {
            config,
            y0,
            goal,
            w,
            tau,
        };
        dmp.validate()?;
        Ok(dmp)
    }

    /// Checks shapes, finiteness and τ (used after deserialising untrusted files).
    pub fn validate(&self) -> Result<()> {
        let c = &self.config;
        c.validate()?;
        check_len("y0", &self.y0, c.n_dofs)?;
        check_len("goal", &self.goal, c.n_dofs)?;
        check_finite("y0", &self.y0)?;
        check_finite("goal", &self.goal)?;
        if self.w.len() != c.n_dofs {
            return Err(DmpError::ShapeMismatch {
                what: "w (rows)",
                expected: c.n_dofs,
                found: self.w.len(),
            });
        }
        for row in &self.w {
            check_len("w (row)", row, c.n_bfs)?;
            check_finite("w", row)?;
        }
        c.steps_for_tau(self.tau)?;
        Ok(())
    }

    /// Number of roll-out steps at this DMP's τ.
    pub fn steps(&self) -> Result<usize> {
        self.config.steps_for_tau(self.tau)
    }

    /// Moves start and/or goal (spatial scaling).
    ///
    /// Under `Pydmps` the forcing term scales with the new `g - y0` by itself. Under `Robust`
    /// the weights are absolute, so they are multiplied per DoF by `(g' - y0') / (g - y0)`;
    /// a DoF whose old amplitude is below [`ROBUST_AMPLITUDE_EPS`] keeps its weights (its shape
    /// is translated, not stretched).
    pub fn retarget(&mut self, y0: Option<&[f64]>, goal: Option<&[f64]>) -> Result<()> {
        let n = self.config.n_dofs;
        let new_y0 = y0.unwrap_or(&self.y0).to_vec();
        let new_goal = goal.unwrap_or(&self.goal).to_vec();
        check_len("y0", &new_y0, n)?;
        check_len("goal", &new_goal, n)?;
        check_finite("y0", &new_y0)?;
        check_finite("goal", &new_goal)?;
        if self.config.formulation == Formulation::Robust {
            for d in 0..n {
                let old = self.goal[d] - self.y0[d];
                if old.abs() > ROBUST_AMPLITUDE_EPS {
                    let ratio = (new_goal[d] - new_y0[d]) / old;
                    self.w[d].iter_mut().for_each(|w| *w *= ratio);
                }
            }
        }
        self.y0 = new_y0;
        self.goal = new_goal;
        Ok(())
    }
}

/// B DMPs of one configuration in flat, row-major arrays: the layout a network emits.
///
/// `y0` and `goal` are `[B][D]`, `w` is `[B][D][N]`, `tau` is `[B]`. The M segments of one
/// motion, or the segments of a whole mini-batch of motions, are one `DmpBatch`.
#[derive(Clone, Debug, PartialEq)]
pub struct DmpBatch {
    /// The configuration of every DMP of the batch.
    pub config: DmpConfig,
    /// Start positions, `[B][D]`.
    pub y0: Vec<f64>,
    /// Goal positions, `[B][D]`.
    pub goal: Vec<f64>,
    /// Basis weights, `[B][D][N]`.
    pub w: Vec<f64>,
    /// Temporal scaling of each DMP, `[B]`.
    pub tau: Vec<f64>,
}

impl DmpBatch {
    /// A batch from flat arrays, checked for shape, finiteness and τ.
    pub fn new(
        config: DmpConfig,
        y0: Vec<f64>,
        goal: Vec<f64>,
        w: Vec<f64>,
        tau: Vec<f64>,
    ) -> Result<Self> {
        config.validate()?;
        let b = tau.len();
        if b == 0 {
            return Err(DmpError::EmptyBatch);
        }
        let (d, n) = (config.n_dofs, config.n_bfs);
        check_len("y0", &y0, b * d)?;
        check_len("goal", &goal, b * d)?;
        check_len("w", &w, b * d * n)?;
        check_finite("y0", &y0)?;
        check_finite("goal", &goal)?;
        check_finite("w", &w)?;
        for &t in &tau {
            config.steps_for_tau(t)?;
        }
        Ok(DmpBatch {
            config,
            y0,
            goal,
            w,
            tau,
        })
    }

    /// The DMPs of `dmps` (all of `config`) as one batch.
    pub fn from_dmps(config: &DmpConfig, dmps: &[Dmp]) -> Result<Self> {
        let mut y0 = Vec::with_capacity(dmps.len() * config.n_dofs);
        let mut goal = Vec::with_capacity(dmps.len() * config.n_dofs);
        let mut w = Vec::with_capacity(dmps.len() * config.n_dofs * config.n_bfs);
        let mut tau = Vec::with_capacity(dmps.len());
        for (index, dmp) in dmps.iter().enumerate() {
            dmp.validate()?;
            if dmp.config != *config {
                return Err(DmpError::ConfigMismatch { index });
            }
            y0.extend_from_slice(&dmp.y0);
            goal.extend_from_slice(&dmp.goal);
            dmp.w.iter().for_each(|row| w.extend_from_slice(row));
            tau.push(dmp.tau);
        }
        DmpBatch::new(config.clone(), y0, goal, w, tau)
    }

    /// Number of DMPs (B).
    pub fn len(&self) -> usize {
        self.tau.len()
    }

    /// Whether the batch is empty (never true for a constructed batch).
    pub fn is_empty(&self) -> bool {
        self.tau.is_empty()
    }

    /// DMP `b` as a standalone [`Dmp`], if `b < len()`.
    pub fn get(&self, b: usize) -> Option<Dmp> {
        if b >= self.len() {
            return None;
        }
        let (d, n) = (self.config.n_dofs, self.config.n_bfs);
        Some(Dmp {
            config: self.config.clone(),
            y0: self.y0[b * d..(b + 1) * d].to_vec(),
            goal: self.goal[b * d..(b + 1) * d].to_vec(),
            w: (0..d)
                .map(|k| self.w[(b * d + k) * n..(b * d + k + 1) * n].to_vec())
                .collect(),
            tau: self.tau[b],
        })
    }
}
