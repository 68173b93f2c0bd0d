use serde::{Deserialize, Serialize};
use wide::f64x4;

use crate::fastexp::{exp_nonpositive, FAST_EXP_MIN};

use crate::error::{DmpError, Result};

/// Duration of the discrete canonical system (pydmps `run_time`).
pub const RUN_TIME: f64 = 1.0;

/// Default canonical-system gain (pydmps `ax`).
pub const DEFAULT_AX: f64 = 1.0;

names::value_enum! {
    /// How the forcing term is scaled and how a path is fitted.
    ///
    /// * `Pydmps` reproduces pydmps 0.2 exactly (the labels of the paper were made with it):
    ///   forcing term `x (g - y0) Σψw / Σψ`, goal offset `+1e-4` on a DoF that starts where it
    ///   ends, the fitting phase one step ahead of the roll-out, a resampled path that stops one
    ///   step short of the goal, one-sided finite differences and no guard on `g - y0`.
    /// * `Robust` keeps the same integrator but stores the weights in absolute units (forcing
    ///   term `x Σψw / Σψ`), so nothing is divided by `g - y0`. The path is resampled over the
    ///   full run time (it ends on the goal), the acceleration is the central second difference,
    ///   the velocity is the one the semi-implicit integrator itself uses, and the regression uses
    ///   the phase at which the roll-out evaluates the forcing term. With enough basis functions
    ///   the roll-out then retraces the resampled path. Spatial scaling multiplies the weights by
    ///   the ratio of the new to the old `g - y0` (see [`crate::Dmp::retarget`]).
    #[derive(Default, Hash, strum::Display)]
    pub enum Formulation : "formulation" {
        /// pydmps 0.2 exactly (the default).
        #[default]
        Pydmps,
        /// Weights in absolute units, no division by `g - y0`.
        Robust,
    }
}

impl Formulation {
    /// The name used on the command line and in files.
    pub fn name(self) -> &'static str {
        self.into()
    }
}

/// The settings shared by every DMP of a batch: dimensions, gains and time step.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct DmpConfig {
    /// Degrees of freedom (D).
    pub n_dofs: usize,
    /// Gaussian basis functions per DoF (N).
    pub n_bfs: usize,
    /// Attractor gain α_y (pydmps `ay`).
    pub ay: f64,
    /// Damping gain β_y; pydmps and the paper use `ay / 4` (critical damping).
    pub by: f64,
    /// Canonical-system gain α_x.
    pub ax: f64,
    /// Integration step; a roll-out at τ = 1 has `int(1 / dt)` steps.
    pub dt: f64,
    /// Fitting and forcing-term convention.
    pub formulation: Formulation,
}

impl DmpConfig {
    /// A validated configuration with `by = ay / 4` and `ax = 1`, the conventions of the paper.
    pub fn new(n_dofs: usize, n_bfs: usize, ay: f64, dt: f64) -> Result<Self> {
        let config = DmpConfig {
            n_dofs,
            n_bfs,
            ay,
            by: ay / 4.0,
            ax: DEFAULT_AX,
            dt,
            formulation: Formulation::Pydmps,
        };
        config.validate()?;
        Ok(config)
    }

    /// The same configuration with another formulation.
    pub fn with_formulation(mut self, formulation: Formulation) -> Self {
        self.formulation = formulation;
        self
    }

    /// Checks every field; called by every constructor that takes a configuration.
    pub fn validate(&self) -> Result<()> {
        if self.n_dofs == 0 {
            return Err(DmpError::NoDofs);
        }
        if self.n_bfs == 0 {
            return Err(DmpError::ZeroBasis);
        }
        for (name, value) in [("ay", self.ay), ("by", self.by), ("ax", self.ax)] {
            if !(value.is_finite() && value > 0.0) {
                return Err(DmpError::InvalidGain { name, value });
            }
        }
        if !(self.dt.is_finite() && self.dt > 0.0 && self.dt < RUN_TIME) {
            return Err(DmpError::InvalidDt {
                dt: self.dt,
                run_time: RUN_TIME,
            });
        }
        Ok(())
    }

    /// Checks that a fit or a roll-out of this configuration fits the memory limit
    /// ([`limits`]): a fit holds a phase x basis table, a roll-out three states per step and
    /// DoF. The fitter and the integrator call it before they allocate.
    pub fn check_size(&self) -> Result<()> {
        let steps = self.timesteps().saturating_add(1);
        let width = self.n_bfs.saturating_add(self.n_dofs.saturating_mul(3));
        limits::check(limits::bytes_of::<f64>(&[steps, width]), || {
            format!(
                "a DMP of {} DoF x {} basis functions at dt = {} ({} steps)",
                self.n_dofs,
                self.n_bfs,
                self.dt,
                steps - 1
            )
        })?;
        Ok(())
    }

    /// Steps of a roll-out at τ = 1: `int(run_time / dt)`, truncated as Python's `int`.
    pub fn timesteps(&self) -> usize {
        (RUN_TIME / self.dt) as usize
    }

    /// Steps of a roll-out at `tau` (τ > 1 is faster): `int(int(1 / dt) / tau)`.
    pub fn steps_for_tau(&self, tau: f64) -> Result<usize> {
        if !(tau.is_finite() && tau > 0.0) {
            return Err(DmpError::InvalidTau { tau });
        }
        let timesteps = self.timesteps();
        let steps = (timesteps as f64 / tau) as usize;
        if steps == 0 {
            return Err(DmpError::TauTooLarge { tau, timesteps });
        }
        limits::check(limits::bytes_of::<f64>(&[steps, self.n_dofs, 3]), || {
            format!("a roll-out at tau = {tau} ({steps} steps)")
        })?;
        Ok(steps)
    }

    /// The Gaussian basis of this configuration.
    pub fn basis(&self) -> Basis {
        Basis::new(self.n_bfs, self.ax)
    }

    /// One explicit-Euler step of the canonical system, in pydmps' operation order.
    #[inline(always)]
    pub fn canonical_step(&self, x: f64, tau: f64) -> f64 {
        x + (-self.ax * x) * tau * self.dt
    }
}

/// Gaussian basis functions `ψ_i(x) = exp(-h_i (x - c_i)²)` of pydmps 0.2.
///
/// Centres are spaced evenly in time (`c_i = exp(-ax t_i)`, `t_i = linspace(0, 1, N)`) and
/// the widths are `h_i = N^1.5 / c_i / ax`.
#[derive(Clone, Debug, PartialEq)]
pub struct Basis {
    /// Centres `c_i` in phase, from 1 down to `exp(-ax)`.
    pub centers: Vec<f64>,
    /// Widths `h_i`.
    pub widths: Vec<f64>,
}

impl Basis {
    /// The basis of `n_bfs` functions for canonical gain `ax`.
    pub fn new(n_bfs: usize, ax: f64) -> Self {
        let times = linspace(0.0, RUN_TIME, n_bfs);
        let centers: Vec<f64> = times.iter().map(|t| (-ax * t).exp()).collect();
        let scale = (n_bfs as f64).powf(1.5);
        let widths = centers.iter().map(|c| scale / c / ax).collect();
        Basis { centers, widths }
    }

    /// Number of basis functions.
    pub fn len(&self) -> usize {
        self.centers.len()
    }

    /// Whether the basis has no function (never true for a validated configuration).
    pub fn is_empty(&self) -> bool {
        self.centers.is_empty()
    }

    /// Writes `ψ_i(x)` into `out` and returns `Σ ψ_i(x)`.
    ///
    /// # Panics
    /// If `out` holds fewer than `n_bfs` values.
    pub fn activations(&self, x: f64, out: &mut [f64]) -> f64 {
        self.activation_table(std::slice::from_ref(&x), out);
        out[..self.len()].iter().sum()
    }

    /// Writes `ψ_i(x_t)` for every phase into `out`, `[phases][n_bfs]` row-major.
    ///
    /// The activations are most of the cost of fitting and of roll-outs whose τ differ, so
    /// the whole table goes through a vectorised exp (within 2 ulp of libm) in one flat pass:
    /// its four-wide chunks are independent, which keeps the FMA units busy.
    ///
    /// # Panics
    /// If `out` holds fewer than `phases.len() * n_bfs` values (as `copy_from_slice` would).
    pub fn activation_table(&self, phases: &[f64], out: &mut [f64]) {
        let n = self.centers.len();
        let out = &mut out[..phases.len() * n];
        for (row, &x) in out.chunks_exact_mut(n).zip(phases) {
            for ((o, c), h) in row.iter_mut().zip(&self.centers).zip(&self.widths) {
                let d = x - c;
                *o = -h * (d * d);
            }
        }
        let floor = f64x4::splat(FAST_EXP_MIN);
        let mut chunks = out.chunks_exact_mut(4);
        for chunk in &mut chunks {
            let arg = f64x4::from([chunk[0], chunk[1], chunk[2], chunk[3]]);
            if arg.simd_lt(floor).any() {
                chunk.iter_mut().for_each(|v| *v = exp_or_zero(*v));
            } else {
                chunk.copy_from_slice(&exp_nonpositive(arg).to_array());
            }
        }
        chunks
            .into_remainder()
            .iter_mut()
            .for_each(|v| *v = exp_or_zero(*v));
    }
}

impl Basis {
    /// Writes `ψ_i(x)` into `out` with every activation below `exp(-708)` (3e-308) set to 0:
    /// the whole row through the vectorised exp, no libm call. For one phase at a time (the
    /// online executor), where a few ulp do not matter but a steady cost does.
    ///
    /// # Panics
    /// If `out` holds fewer than `n_bfs` values.
    pub fn activations_flushed(&self, x: f64, out: &mut [f64]) {
        let n = self.centers.len();
        let out = &mut out[..n];
        let floor = f64x4::splat(FAST_EXP_MIN);
        let x4 = f64x4::splat(x);
        let mut chunks = out.chunks_exact_mut(4);
        let mut centers = self.centers.chunks_exact(4);
        let mut widths = self.widths.chunks_exact(4);
        for ((chunk, c), h) in (&mut chunks).zip(&mut centers).zip(&mut widths) {
            let c = f64x4::from([c[0], c[1], c[2], c[3]]);
            let h = f64x4::from([h[0], h[1], h[2], h[3]]);
            let d = x4 - c;
            let arg = -h * (d * d);
            let low = arg.simd_lt(floor);
            let e = exp_nonpositive(arg.max(floor));
            chunk.copy_from_slice(&low.bitselect(f64x4::ZERO, e).to_array());
        }
        let tail = chunks.into_remainder();
        for ((o, c), h) in tail
            .iter_mut()
            .zip(centers.remainder())
            .zip(widths.remainder())
        {
            let d = x - c;
            let v = -h * (d * d);
            *o = if v < FAST_EXP_MIN { 0.0 } else { v.exp() };
        }
    }
}

/// `exp` is exactly +0 below ln(2^-1075) ≈ -745.13; answering those without libm skips its
/// underflow path (errno and all), which dominated roll-outs of many narrow basis functions.
#[inline]
fn exp_or_zero(v: f64) -> f64 {
    if v < -746.0 {
        0.0
    } else {
        v.exp()
    }
}

/// `numpy.linspace(start, stop, num)` with its exact arithmetic (`k * step + start`, last
/// point set to `stop`).
pub fn linspace(start: f64, stop: f64, num: usize) -> Vec<f64> {
    match num {
        0 => Vec::new(),
        1 => vec![start],
        _ => {
            let step = (stop - start) / (num - 1) as f64;
            let mut v: Vec<f64> = (0..num).map(|k| k as f64 * step + start).collect();
            v[num - 1] = stop;
            v
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn formulation_names() {
        assert_eq!(Formulation::Robust.name(), "robust");
        assert_eq!(Formulation::Pydmps.to_string(), "pydmps");
        assert_eq!("robust".parse(), Ok(Formulation::Robust));
        assert_eq!(
            "x".parse::<Formulation>().unwrap_err().to_string(),
            "unknown formulation 'x' (expected pydmps or robust)"
        );
    }

    #[test]
    fn exp_or_zero_is_libm_exp_bit_for_bit() {
        for k in 0..=200_000 {
            let v = -800.0 + k as f64 * 0.0005;
            assert_eq!(exp_or_zero(v).to_bits(), v.exp().to_bits(), "{v}");
        }
        assert_eq!(exp_or_zero(-1e300), 0.0);
    }

    #[test]
    fn timesteps_truncate_like_python_int() {
        let steps = |dt| DmpConfig::new(1, 1, 1.0, dt).unwrap().timesteps();
        assert_eq!(steps(0.015), 66);
        assert_eq!(steps(0.024), 41);
        assert_eq!(steps(0.003), 333);
        assert_eq!(steps(0.005), 200);
        assert_eq!(steps(0.001), 1000);
        assert_eq!(steps(0.04), 25);
        assert_eq!(steps(0.05000000260770321), 19);
    }

    #[test]
    fn tau_changes_the_number_of_steps() {
        let c = DmpConfig::new(2, 20, 7.0, 0.015).unwrap();
        assert_eq!(c.steps_for_tau(1.0).unwrap(), 66);
        assert_eq!(c.steps_for_tau(0.9).unwrap(), 73);
        assert_eq!(c.steps_for_tau(1.1).unwrap(), 59);
        assert!(matches!(
            c.steps_for_tau(0.0),
            Err(DmpError::InvalidTau { .. })
        ));
        assert!(matches!(
            c.steps_for_tau(f64::NAN),
            Err(DmpError::InvalidTau { .. })
        ));
        assert!(matches!(
            c.steps_for_tau(-1.0),
            Err(DmpError::InvalidTau { .. })
        ));
        assert!(matches!(
            c.steps_for_tau(100.0),
            Err(DmpError::TauTooLarge { .. })
        ));
    }

    #[test]
    fn golden_basis_two_functions() {
        let b = Basis::new(2, 1.0);
        assert!((b.centers[0] - 1.0).abs() < 1e-12);
        assert!((b.centers[1] - 0.367879).abs() < 1e-6);
        assert!((b.widths[0] - 2.828427).abs() < 1e-6);
        assert!((b.widths[1] - 7.688462).abs() < 1e-6);
    }

    #[test]
    fn activations_match_the_formula_and_ignore_extra_room() {
        let b = Basis::new(7, 1.0);
        let mut out = vec![5.0; 10];
        let sum = b.activations(0.6, &mut out);
        let expect: Vec<f64> = (0..7)
            .map(|i| (-b.widths[i] * (0.6 - b.centers[i]).powi(2)).exp())
            .collect();
        for (o, e) in out.iter().zip(&expect) {
            assert!((o - e).abs() <= 4.0 * f64::EPSILON * e);
        }
        assert_eq!(out[7..], [5.0; 3]);
        assert!((sum - expect.iter().sum::<f64>()).abs() < 1e-14);
    }

    #[test]
    fn invalid_configurations_are_errors() {
        assert_eq!(DmpConfig::new(0, 2, 1.0, 0.01), Err(DmpError::NoDofs));
        assert_eq!(DmpConfig::new(1, 0, 1.0, 0.01), Err(DmpError::ZeroBasis));
        for dt in [0.0, -0.1, 1.0, 2.0, f64::NAN, f64::INFINITY] {
            assert!(matches!(
                DmpConfig::new(1, 2, 1.0, dt),
                Err(DmpError::InvalidDt { .. })
            ));
        }
        assert!(matches!(
            DmpConfig::new(1, 2, 0.0, 0.01),
            Err(DmpError::InvalidGain { name: "ay", .. })
        ));
    }

    #[test]
    fn linspace_matches_numpy_endpoints() {
        assert_eq!(linspace(0.0, 1.0, 5), vec![0.0, 0.25, 0.5, 0.75, 1.0]);
        assert_eq!(linspace(0.0, 1.0, 1), vec![0.0]);
        assert_eq!(*linspace(0.0, 1.0, 7).last().unwrap(), 1.0);
    }
}
