//! Learning DMP weights from a demonstrated path by locally weighted regression.

use crate::config::{DmpConfig, Formulation, RUN_TIME};
use crate::error::{check_finite, DmpError, Result};
use crate::params::Dmp;

/// pydmps' `check_offset`: a DoF whose goal equals its start gets this added to its goal, so
/// that the forcing term `x (g - y0)` is not identically zero.
pub const PYDMPS_GOAL_OFFSET: f64 = 1e-4;

/// Fits one DMP (τ = 1) to `path`, `L` samples of `n_dofs` values in row-major order.
///
/// Sample `k` is placed at time `k / (L - 1)` of the run, so every edge of a polyline gets
/// the same time, as in pydmps. See [`Formulation`] for what each convention does.
/// To fit many paths with one configuration, build a [`Fitter`] once.
///
/// ```
/// use dmp::{fit, DmpConfig};
/// let config = DmpConfig::new(2, 20, 7.0, 0.015).unwrap();
/// // Up, then right: three samples of (x, y).
/// let dmp = fit(&config, &[0.1, 0.0, 0.1, 1.0, 0.3, 1.0]).unwrap();
/// assert_eq!(dmp.y0, vec![0.1, 0.0]);
/// assert_eq!(dmp.goal, vec![0.3, 1.0]);
/// assert_eq!((dmp.w.len(), dmp.w[0].len()), (2, 20)); // [n_dofs][n_bfs]
/// ```
pub fn fit(config: &DmpConfig, path: &[f64]) -> Result<Dmp> {
    Fitter::new(config)?.fit(path)
}

/// A configuration's fitting tables (phases, basis activations and the regression
/// denominators), computed once and shared by every path it fits.
///
/// The table is `T x N` activations, which for a CIMEDNet(+) label (1000 steps x 1000 basis
/// functions) costs far more than the regression itself; datasets fit thousands of paths with
/// the same few configurations. `Fitter` is `Sync`: threads can share one.
#[derive(Clone, Debug)]
pub struct Fitter {
    config: DmpConfig,
    phases: Vec<f64>,
    times: Vec<f64>,
    /// `x_t psi_b(x_t)` for forcing sample `t`, stored row by row over the row's support
    /// only: narrow bases of a large N underflow to 0 (or to subnormals) far from their
    /// centre, and such terms add nothing to the sums.
    xpsi: Vec<f64>,
    /// Per row `t`: the first basis with a non-zero activation, and where the row starts in
    /// `xpsi` (its length is the next row's start minus this one's).
    rows: Vec<(usize, usize)>,
    /// `sum_t x_t^2 psi_b(x_t)`, the same for every DoF and path.
    denom: Vec<f64>,
}

impl Fitter {
    /// Precomputes the tables of a validated configuration.
    pub fn new(config: &DmpConfig) -> Result<Self> {
        config.validate()?;
        config.check_size()?;
        let timesteps = config.timesteps();
        let robust = config.formulation == Formulation::Robust;
        // Phase at which each forcing sample is regressed. pydmps records it before the
        // canonical step (one step ahead of the roll-out); robust uses the roll-out's own phase.
        let mut phases = Vec::with_capacity(timesteps);
        let mut x = 1.0;
        for _ in 0..timesteps {
            if robust {
                x = config.canonical_step(x, 1.0);
                phases.push(x);
            } else {
                phases.push(x);
                x = config.canonical_step(x, 1.0);
            }
        }
        // Sample times: pydmps stops at (T - 1) dt, one step short of the goal; robust takes
        // T + 1 samples over the whole run, so the last one is the goal.
        let times: Vec<f64> = if robust {
            (0..=timesteps)
                .map(|t| t as f64 / timesteps as f64 * RUN_TIME)
                .collect()
        } else {
            (0..timesteps).map(|t| t as f64 * config.dt).collect()
        };
        let n = config.n_bfs;
        let mut psi = vec![0.0; timesteps * n];
        config.basis().activation_table(&phases, &mut psi);
        // Accumulated over t in increasing order for every basis, as pydmps sums.
        let mut denom = vec![0.0; n];
        for (t, &x) in phases.iter().enumerate() {
            let row = &psi[t * n..(t + 1) * n];
            for (d, &p) in denom.iter_mut().zip(row) {
                *d += x * x * p;
            }
        }
        let mut xpsi = Vec::new();
        let mut rows = Vec::with_capacity(timesteps + 1);
        // Subnormal products are left out too: they cannot move a sum that any normal term
        // reaches, and subnormal arithmetic is two orders of magnitude slower.
        let kept = |p: f64, x: f64| (x * p).abs() >= f64::MIN_POSITIVE;
        for (row, &x) in psi.chunks_exact(n).zip(&phases) {
            let lo = row.iter().position(|&p| kept(p, x)).unwrap_or(n);
            let hi = n - row.iter().rev().position(|&p| kept(p, x)).unwrap_or(n - lo);
            rows.push((lo, xpsi.len()));
            // (x * p) * f below is the order pydmps multiplies in.
            xpsi.extend(row[lo..hi].iter().map(|&p| x * p));
        }
        rows.push((n, xpsi.len()));
        Ok(Fitter {
            config: config.clone(),
            phases,
            times,
            xpsi,
            rows,
            denom,
        })
    }

    /// The configuration every fitted DMP gets.
    pub fn config(&self) -> &DmpConfig {
        &self.config
    }

    /// Fits one DMP (τ = 1) to `path`, as [`fit`] does.
    pub fn fit(&self, path: &[f64]) -> Result<Dmp> {
        let config = &self.config;
        let d = config.n_dofs;
        if !path.len().is_multiple_of(d) {
            return Err(DmpError::ShapeMismatch {
                what: "path (values per sample)",
                expected: d,
                found: path.len() % d,
            });
        }
        let samples = path.len() / d;
        if samples < 2 {
            return Err(DmpError::TooFewSamples { found: samples });
        }
        check_finite("path", path)?;
        let y0: Vec<f64> = path[..d].to_vec();
        let mut goal: Vec<f64> = path[(samples - 1) * d..].to_vec();
        let robust = config.formulation == Formulation::Robust;
        if !robust {
            for k in 0..d {
                if y0[k] == goal[k] {
                    goal[k] += PYDMPS_GOAL_OFFSET;
                }
            }
        }
        let timesteps = self.phases.len();
        let n = config.n_bfs;
        let mut forcing = vec![0.0; d * timesteps];
        for k in 0..d {
            let y = resample(path, d, k, &self.times);
            let (dy, ddy) = if robust {
                integrator_derivatives(&y, config.dt)
            } else {
                one_sided_derivatives(&y, config.dt)
            };
            for t in 0..timesteps {
                forcing[k * timesteps + t] =
                    ddy[t] - config.ay * (config.by * (goal[k] - y[t]) - dy[t]);
            }
        }
        if forcing.iter().any(|f| !f.is_finite())
            || goal.iter().zip(&y0).any(|(g, y)| !(g - y).is_finite())
        {
            return Err(DmpError::NonFiniteResult {
                what: "the fitted forcing term",
                reason: "the path's values are too large or too far apart for f64 (its velocities or accelerations overflow)",
            });
        }
        // One pass over the table for all DoFs, row by row and only over each row's non-zero
        // activations (exact zeros add nothing), so the table is read once per path; every
        // basis still sums t in increasing order.
        let mut numer = vec![0.0; d * n];
        for t in 0..timesteps {
            let ((lo, start), (_, end)) = (self.rows[t], self.rows[t + 1]);
            let row = &self.xpsi[start..end];
            for k in 0..d {
                let f = forcing[k * timesteps + t];
                let acc = &mut numer[k * n + lo..k * n + lo + row.len()];
                for (a, &xp) in acc.iter_mut().zip(row) {
                    *a += xp * f;
                }
            }
        }
        let mut w = vec![vec![0.0; n]; d];
        for k in 0..d {
            for (b, wb) in w[k].iter_mut().enumerate() {
                let (numer, denom) = (numer[k * n + b], self.denom[b]);
                *wb = if robust {
                    if denom > 0.0 {
                        numer / denom
                    } else {
                        0.0
                    }
                } else {
                    nan_to_num(numer / ((goal[k] - y0[k]) * denom))
                };
            }
        }
        Dmp::new(config.clone(), y0, goal, w, 1.0)
    }
}

/// Linear interpolation of DoF `k` of a row-major path whose samples sit at
/// `linspace(0, 1, L)`, with scipy's `interp1d` arithmetic (`slope * (t - t_lo) + y_lo`).
fn resample(path: &[f64], d: usize, k: usize, times: &[f64]) -> Vec<f64> {
    let samples = path.len() / d;
    let knots = crate::config::linspace(0.0, RUN_TIME, samples);
    let value = |i: usize| path[i * d + k];
    times
        .iter()
        .map(|&t| {
            // searchsorted(side='left'), clipped to 1..=L-1
            let hi = knots.partition_point(|&kn| kn < t).clamp(1, samples - 1);
            let lo = hi - 1;
            let slope = (value(hi) - value(lo)) / (knots[hi] - knots[lo]);
            slope * (t - knots[lo]) + value(lo)
        })
        .collect()
}

/// pydmps' derivatives: `[0, diff(y) / dt]`, applied twice.
fn one_sided_derivatives(y: &[f64], dt: f64) -> (Vec<f64>, Vec<f64>) {
    let diff = |v: &[f64]| -> Vec<f64> {
        std::iter::once(0.0)
            .chain(v.windows(2).map(|p| (p[1] - p[0]) / dt))
            .collect()
    };
    let dy = diff(y);
    let ddy = diff(&dy);
    (dy, ddy)
}

/// The velocity and acceleration that make the semi-implicit Euler integrator retrace `y`
/// (T + 1 samples) exactly: `dy[t] = (y[t] - y[t-1]) / dt` with `dy[0] = 0` (start at rest),
/// `ddy[t] = (y[t+1] - 2 y[t] + y[t-1]) / dt²`, the central second difference.
fn integrator_derivatives(y: &[f64], dt: f64) -> (Vec<f64>, Vec<f64>) {
    let steps = y.len() - 1;
    let mut dy = Vec::with_capacity(steps);
    let mut ddy = Vec::with_capacity(steps);
    let mut v = 0.0;
    for t in 0..steps {
        let v_next = (y[t + 1] - y[t]) / dt;
        dy.push(v);
        ddy.push((v_next - v) / dt);
        v = v_next;
    }
    (dy, ddy)
}

/// `numpy.nan_to_num`: NaN becomes 0 and infinities the largest finite values.
fn nan_to_num(v: f64) -> f64 {
    if v.is_nan() {
        0.0
    } else if v == f64::INFINITY {
        f64::MAX
    } else if v == f64::NEG_INFINITY {
        f64::MIN
    } else {
        v
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn resample_hits_knots_and_midpoints() {
        let path = [0.0, 10.0, 1.0, 20.0, 3.0, 0.0];
        let y = resample(&path, 2, 0, &[0.0, 0.25, 0.5, 0.75, 1.0]);
        assert_eq!(y, vec![0.0, 0.5, 1.0, 2.0, 3.0]);
        let y = resample(&path, 2, 1, &[0.0, 0.25, 1.0]);
        assert_eq!(y, vec![10.0, 15.0, 0.0]);
    }

    #[test]
    fn derivatives_prepend_zero() {
        let (dy, ddy) = one_sided_derivatives(&[0.0, 1.0, 3.0], 0.5);
        assert_eq!(dy, vec![0.0, 2.0, 4.0]);
        assert_eq!(ddy, vec![0.0, 4.0, 4.0]);
    }

    #[test]
    fn bad_paths_are_errors() {
        let c = DmpConfig::new(2, 5, 10.0, 0.01).unwrap();
        assert_eq!(
            fit(&c, &[0.0, 1.0]),
            Err(DmpError::TooFewSamples { found: 1 })
        );
        assert!(matches!(
            fit(&c, &[0.0, 1.0, 2.0]),
            Err(DmpError::ShapeMismatch { .. })
        ));
        assert!(matches!(
            fit(&c, &[0.0, 1.0, f64::NAN, 2.0]),
            Err(DmpError::NonFinite { index: 2, .. })
        ));
        assert!(matches!(
            fit(&c, &[0.0, 1.0, f64::INFINITY, 2.0]),
            Err(DmpError::NonFinite { .. })
        ));
    }

    #[test]
    fn pydmps_offsets_a_stationary_goal_and_robust_does_not() {
        let c = DmpConfig::new(2, 5, 10.0, 0.01).unwrap();
        let path = [0.0, 2.0, 1.0, 5.0, 0.0, 3.0];
        let p = fit(&c, &path).unwrap();
        assert_eq!(p.goal, vec![1e-4, 3.0]);
        let r = fit(&c.clone().with_formulation(Formulation::Robust), &path).unwrap();
        assert_eq!(r.goal, vec![0.0, 3.0]);
        assert!(r.w.iter().flatten().all(|w| w.is_finite()));
    }
}
