//! Integrating DMPs: one at a time or a whole batch in one pass.

use crate::config::{Basis, DmpConfig, Formulation};
use crate::error::{DmpError, Result};
use crate::params::{Dmp, DmpBatch};
use wide::f64x4;

/// The roll-out of one DMP: the state after each step, as pydmps' `y_track`, `dy_track` and
/// `ddy_track` (the start y0 itself is not a row).
#[derive(Clone, Debug, PartialEq)]
pub struct Trajectory {
    /// Degrees of freedom: values per row.
    pub n_dofs: usize,
    /// Duration of one step.
    pub dt: f64,
    /// Positions, `[steps][n_dofs]` row-major.
    pub y: Vec<f64>,
    /// Velocities, same layout.
    pub dy: Vec<f64>,
    /// Accelerations, same layout.
    pub ddy: Vec<f64>,
}

impl Trajectory {
    /// Number of rows.
    pub fn steps(&self) -> usize {
        self.y.len() / self.n_dofs
    }

    /// Position after step `t`.
    pub fn position(&self, t: usize) -> &[f64] {
        &self.y[t * self.n_dofs..(t + 1) * self.n_dofs]
    }

    /// The positions as a `(T, D)` view (empty where `n_dofs` is 0, which no roll-out makes).
    pub fn positions(&self) -> motion::Positions<'_> {
        motion::Positions::new(&self.y, self.n_dofs).unwrap_or_default()
    }
}

/// Positions of many roll-outs in one buffer: item `i` is rows `offsets[i]..offsets[i + 1]`.
///
/// Reusing one `BatchTrajectory` across calls keeps the roll-out free of allocation once its
/// buffers have grown to size.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct BatchTrajectory {
    /// Degrees of freedom: values per row.
    pub n_dofs: usize,
    /// Positions, `[total rows][n_dofs]` row-major.
    pub y: Vec<f64>,
    /// Row offsets, one more than the number of items.
    pub offsets: Vec<usize>,
}

impl BatchTrajectory {
    /// Number of items.
    pub fn len(&self) -> usize {
        self.offsets.len().saturating_sub(1)
    }

    /// Whether there are no items.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Rows of item `i`.
    pub fn steps(&self, i: usize) -> usize {
        self.offsets[i + 1] - self.offsets[i]
    }

    /// Positions of item `i`, `[steps][n_dofs]` row-major.
    pub fn item(&self, i: usize) -> &[f64] {
        &self.y[self.offsets[i] * self.n_dofs..self.offsets[i + 1] * self.n_dofs]
    }

    /// Total rows of all items.
    pub fn total_steps(&self) -> usize {
        self.offsets.last().copied().unwrap_or(0)
    }
}

/// A reusable integrator for one [`DmpConfig`].
///
/// The basis activations depend only on the phase, and the phase only on τ and the step, so
/// the normalised activations `x ψ_i(x) / Σψ(x)` are computed once per distinct τ of a batch
/// and shared by all its DMPs and DoFs; the inner loop is then a dot product and the
/// spring-damper update. All scratch space lives here and is reused between calls.
#[derive(Clone, Debug)]
pub struct Integrator {
    config: DmpConfig,
    basis: Basis,
    features: Vec<f64>,
    phases: Vec<f64>,
    order: Vec<usize>,
    steps: Vec<usize>,
    lanes: Vec<Lane>,
    block: Vec<f64x4>,
    all: Vec<usize>,
    /// `(τ bits, steps)` of the table in `features`: a run of calls with the same τ (one
    /// CIMEDNet roll-out per image, all at τ = 1) computes its table once.
    features_for: Option<(u64, usize)>,
}

impl Integrator {
    /// An integrator for `config`.
    pub fn new(config: &DmpConfig) -> Result<Self> {
        config.validate()?;
        config.check_size()?;
        Ok(Integrator {
            config: config.clone(),
            basis: config.basis(),
            features: Vec::new(),
            phases: Vec::new(),
            order: Vec::new(),
            steps: Vec::new(),
            lanes: Vec::new(),
            block: Vec::new(),
            all: Vec::new(),
            features_for: None,
        })
    }

    /// The configuration this integrator runs.
    pub fn config(&self) -> &DmpConfig {
        &self.config
    }

    /// Rolls out one DMP and keeps velocities and accelerations too.
    ///
    /// ```
    /// use dmp::{fit, DmpConfig, Integrator};
    /// let config = DmpConfig::new(2, 20, 7.0, 0.015).unwrap();
    /// let dmp = fit(&config, &[0.1, 0.0, 0.1, 1.0, 0.3, 1.0]).unwrap();
    /// let mut integrator = Integrator::new(&config).unwrap();
    /// let motion = integrator.rollout(&dmp).unwrap();
    /// assert_eq!(motion.steps(), 66); // int(1 / dt) at τ = 1
    /// let end = motion.position(motion.steps() - 1);
    /// assert!((end[0] - 0.3).abs() < 0.01 && (end[1] - 1.0).abs() < 0.01);
    /// ```
    pub fn rollout(&mut self, dmp: &Dmp) -> Result<Trajectory> {
        let batch = DmpBatch::from_dmps(&self.config, std::slice::from_ref(dmp))?;
        let steps = dmp.steps()?;
        let d = self.config.n_dofs;
        let mut out = BatchTrajectory::default();
        let mut dy = vec![0.0; steps * d];
        let mut ddy = vec![0.0; steps * d];
        self.integrate(&batch, &[0], &mut out, Some((&mut dy, &mut ddy)))?;
        if [&out.y, &dy, &ddy]
            .iter()
            .any(|v| v.iter().any(|x| !x.is_finite()))
        {
            return Err(DmpError::NonFiniteResult {
                what: "the roll-out",
                reason: "its state overflowed f64 (a gain, the start, the goal or the weights are too large)",
            });
        }
        Ok(Trajectory {
            n_dofs: d,
            dt: self.config.dt,
            y: out.y,
            dy,
            ddy,
        })
    }

    /// Rolls out every DMP of `batch` into `out` (positions only).
    ///
    /// ```
    /// use dmp::{fit, BatchTrajectory, DmpBatch, DmpConfig, Integrator};
    /// let config = DmpConfig::new(2, 20, 7.0, 0.015).unwrap();
    /// let up = fit(&config, &[0.1, 0.0, 0.1, 1.0]).unwrap();
    /// let mut faster = up.clone();
    /// faster.tau = 2.0;
    /// let batch = DmpBatch::from_dmps(&config, &[up, faster]).unwrap();
    /// let mut out = BatchTrajectory::default();
    /// Integrator::new(&config).unwrap().rollout_batch(&batch, &mut out).unwrap();
    /// assert_eq!((out.steps(0), out.steps(1)), (66, 33));
    /// ```
    pub fn rollout_batch(&mut self, batch: &DmpBatch, out: &mut BatchTrajectory) -> Result<()> {
        let mut all = std::mem::take(&mut self.all);
        all.clear();
        all.extend(0..batch.len());
        let result = self.integrate(batch, &all, out, None);
        self.all = all;
        result
    }

    /// Rolls out the DMPs `select` of `batch`, in that order, into `out`.
    pub fn rollout_selected(
        &mut self,
        batch: &DmpBatch,
        select: &[usize],
        out: &mut BatchTrajectory,
    ) -> Result<()> {
        self.integrate(batch, select, out, None)
    }

    /// Rolls out the DMPs `select` of `batch` into `out`, with velocities and accelerations
    /// into `derivatives` when given (sized for the selection's rows).
    ///
    /// Phases: [`Self::plan_rows`] sizes the output, [`Self::order_by_tau`] groups the
    /// selection by τ, and each group of equal τ is integrated by [`Self::integrate_group`].
    fn integrate(
        &mut self,
        batch: &DmpBatch,
        select: &[usize],
        out: &mut BatchTrajectory,
        mut derivatives: Option<(&mut Vec<f64>, &mut Vec<f64>)>,
    ) -> Result<()> {
        if batch.config != self.config {
            return Err(DmpError::IntegratorMismatch);
        }
        self.plan_rows(batch, select, out)?;
        self.order_by_tau(batch, select);
        // Integrate each τ group in lock-step: its DoF lanes are independent, so the inner
        // loop over lanes keeps the floating-point units busy instead of waiting on one lane's
        // update chain.
        let mut g0 = 0;
        while g0 < self.order.len() {
            let g1 = self.tau_group_end(batch, select, g0);
            let derivs = derivatives.as_mut().map(|(a, b)| (&mut a[..], &mut b[..]));
            self.integrate_group(batch, select, g0..g1, out, derivs);
            g0 = g1;
        }
        Ok(())
    }

    /// Checks the selection, records each item's step count in `self.steps` and sizes `out`:
    /// its row offsets and a position buffer for all rows.
    #[inline]
    fn plan_rows(
        &mut self,
        batch: &DmpBatch,
        select: &[usize],
        out: &mut BatchTrajectory,
    ) -> Result<()> {
        let c = &self.config;
        self.steps.clear();
        out.n_dofs = c.n_dofs;
        out.offsets.clear();
        out.offsets.push(0);
        for &b in select {
            if b >= batch.len() {
                return Err(DmpError::ShapeMismatch {
                    what: "selection index (batch size)",
                    expected: batch.len(),
                    found: b,
                });
            }
            let steps = c.steps_for_tau(batch.tau[b])?;
            self.steps.push(steps);
            let last = *out.offsets.last().unwrap_or(&0);
            out.offsets.push(last + steps);
        }
        out.y.resize(out.total_steps() * c.n_dofs, 0.0);
        Ok(())
    }

    /// Sorts the positions of the selection by τ into `self.order`, so each distinct τ gets
    /// its activation table once.
    #[inline]
    fn order_by_tau(&mut self, batch: &DmpBatch, select: &[usize]) {
        self.order.clear();
        self.order.extend(0..select.len());
        let taus = &batch.tau;
        self.order
            .sort_by(|&i, &j| taus[select[i]].total_cmp(&taus[select[j]]));
    }

    /// The end of the run of `self.order` that starts at `g0` and shares its τ (bit for bit).
    #[inline]
    fn tau_group_end(&self, batch: &DmpBatch, select: &[usize], g0: usize) -> usize {
        let tau = batch.tau[select[self.order[g0]]];
        let mut g1 = g0 + 1;
        while g1 < self.order.len() && batch.tau[select[self.order[g1]]].to_bits() == tau.to_bits()
        {
            g1 += 1;
        }
        g1
    }

    /// Integrates the items `self.order[group]`, which share one τ: makes sure the activation
    /// table is the one for that τ, sets up one lane per DoF of each item, and steps them.
    #[inline]
    fn integrate_group(
        &mut self,
        batch: &DmpBatch,
        select: &[usize],
        group: std::ops::Range<usize>,
        out: &mut BatchTrajectory,
        derivatives: Option<(&mut [f64], &mut [f64])>,
    ) {
        let tau = batch.tau[select[self.order[group.start]]];
        let steps = self.steps[self.order[group.start]];
        if self.features_for != Some((tau.to_bits(), steps)) {
            fill_features(
                &self.config,
                &self.basis,
                tau,
                steps,
                &mut self.phases,
                &mut self.features,
            );
            self.features_for = Some((tau.to_bits(), steps));
        }
        self.load_lanes(batch, select, group, &out.offsets);
        integrate_lanes(
            &self.config,
            tau,
            &self.features[..steps * self.config.n_bfs],
            &batch.w,
            &self.lanes,
            &mut self.block,
            Sink {
                y: &mut out.y,
                derivatives,
            },
        );
    }

    /// Fills `self.lanes` with the start state of every DoF of the items `self.order[group]`,
    /// where their weights are in the batch and where their rows go (`offsets` of the output).
    #[inline]
    fn load_lanes(
        &mut self,
        batch: &DmpBatch,
        select: &[usize],
        group: std::ops::Range<usize>,
        offsets: &[usize],
    ) {
        let c = &self.config;
        let (d, n) = (c.n_dofs, c.n_bfs);
        self.lanes.clear();
        for &pos in &self.order[group] {
            let b = select[pos];
            for k in 0..d {
                let y0 = batch.y0[b * d + k];
                let goal = batch.goal[b * d + k];
                self.lanes.push(Lane {
                    y: y0,
                    dy: 0.0,
                    goal,
                    scale: match c.formulation {
                        Formulation::Pydmps => goal - y0,
                        Formulation::Robust => 1.0,
                    },
                    w: (b * d + k) * n,
                    out: offsets[pos] * d + k,
                });
            }
        }
    }
}

impl Lane {
    /// Padding for the last block of four: no weights, no output.
    const IDLE: Lane = Lane {
        y: 0.0,
        dy: 0.0,
        goal: 0.0,
        scale: 0.0,
        w: 0,
        out: 0,
    };
}

/// The state of one DoF of one DMP during a roll-out.
#[derive(Clone, Copy, Debug)]
struct Lane {
    y: f64,
    dy: f64,
    goal: f64,
    /// Forcing-term amplitude: `g - y0` (pydmps) or 1 (robust).
    scale: f64,
    /// Offset of this lane's weights in the batch's `w`.
    w: usize,
    /// Offset of this lane's first output value; later rows follow every `n_dofs` values.
    out: usize,
}

/// Where a roll-out writes: positions, and velocities and accelerations when asked for.
struct Sink<'a> {
    y: &'a mut [f64],
    derivatives: Option<(&'a mut [f64], &'a mut [f64])>,
}

/// Semi-implicit Euler integration of lanes that share τ, in pydmps' update order.
///
/// Lanes go four at a time through `f64x4`: their weights are gathered into a `[N][4]` block
/// once, so each step is N fused multiply-adds for the forcing terms of four lanes and one
/// vector spring-damper update.
fn integrate_lanes(
    c: &DmpConfig,
    tau: f64,
    features: &[f64],
    w: &[f64],
    lanes: &[Lane],
    block: &mut Vec<f64x4>,
    mut sink: Sink<'_>,
) {
    let (d, n) = (c.n_dofs, c.n_bfs);
    let tau4 = f64x4::splat(tau);
    let inv_tau = f64x4::splat(1.0 / tau);
    let step_gain = f64x4::splat(tau * c.dt);
    let (ay, by, dt) = (f64x4::splat(c.ay), f64x4::splat(c.by), f64x4::splat(c.dt));
    for group in lanes.chunks(4) {
        let lane = |j: usize| group.get(j).copied().unwrap_or(Lane::IDLE);
        let field = |get: fn(&Lane) -> f64| {
            f64x4::from([get(&lane(0)), get(&lane(1)), get(&lane(2)), get(&lane(3))])
        };
        block.clear();
        block.extend((0..n).map(|i| {
            let wi = |j: usize| group.get(j).map_or(0.0, |l| w[l.w + i]);
            f64x4::from([wi(0), wi(1), wi(2), wi(3)])
        }));
        let mut y = field(|l| l.y);
        let mut dy = field(|l| l.dy);
        let goal = field(|l| l.goal);
        let scale = field(|l| l.scale);
        for (t, phi) in features.chunks_exact(n).enumerate() {
            let mut acc = [f64x4::ZERO; 2];
            let pairs = phi.chunks_exact(2).zip(block.chunks_exact(2));
            for (p, wb) in pairs {
                acc[0] = f64x4::splat(p[0]).mul_add(wb[0], acc[0]);
                acc[1] = f64x4::splat(p[1]).mul_add(wb[1], acc[1]);
            }
            if n % 2 == 1 {
                acc[0] = f64x4::splat(phi[n - 1]).mul_add(block[n - 1], acc[0]);
            }
            let f = scale * (acc[0] + acc[1]);
            let ddy = (ay * (by * (goal - y) - dy * inv_tau) + f) * tau4;
            dy += ddy * step_gain;
            y += dy * dt;
            let (ys, dys, ddys) = (y.to_array(), dy.to_array(), ddy.to_array());
            for (j, l) in group.iter().enumerate() {
                let at = l.out + t * d;
                sink.y[at] = ys[j];
                if let Some((dy_out, ddy_out)) = sink.derivatives.as_mut() {
                    dy_out[at] = dys[j];
                    ddy_out[at] = ddys[j];
                }
            }
        }
    }
}

/// Normalised activations `x ψ_i(x) / Σψ(x)` for each step, at the phase after the
/// canonical update (pydmps evaluates the forcing term at the new phase).
pub(crate) fn fill_features(
    c: &DmpConfig,
    basis: &Basis,
    tau: f64,
    steps: usize,
    phases: &mut Vec<f64>,
    features: &mut Vec<f64>,
) {
    let n = c.n_bfs;
    phases.clear();
    let mut x = 1.0;
    for _ in 0..steps {
        x = c.canonical_step(x, tau);
        phases.push(x);
    }
    features.resize(steps * n, 0.0);
    basis.activation_table(phases, features);
    for (row, &x) in features.chunks_exact_mut(n).zip(phases.iter()) {
        let sum: f64 = row.iter().sum();
        let scale = x / sum;
        row.iter_mut().for_each(|f| *f *= scale);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn zero_weights_converge_to_the_goal_from_rest() {
        let c = DmpConfig::new(1, 3, 25.0, 0.001).unwrap();
        let dmp = Dmp::new(c.clone(), vec![0.0], vec![1.0], vec![vec![0.0; 3]], 1.0).unwrap();
        let tr = Integrator::new(&c).unwrap().rollout(&dmp).unwrap();
        assert_eq!(tr.steps(), 1000);
        assert!((tr.y[999] - 1.0).abs() < 1e-3);
        // first step: ddy = ay*by*1, dy = ddy*dt, y = dy*dt
        assert!((tr.ddy[0] - 25.0 * 6.25).abs() < 1e-12);
        assert!((tr.y[0] - 25.0 * 6.25 * 1e-6).abs() < 1e-15);
    }

    #[test]
    fn a_reused_integrator_gives_what_a_fresh_one_gives() {
        // The cached feature table must follow τ (and the step count) from call to call.
        let c = DmpConfig::new(2, 6, 25.0, 0.01).unwrap();
        let dmp = |tau: f64| {
            Dmp::new(
                c.clone(),
                vec![0.0, 1.0],
                vec![1.0, -1.0],
                vec![vec![3.0, -2.0, 1.0, 0.0, 5.0, -1.0]; 2],
                tau,
            )
            .unwrap()
        };
        let mut reused = Integrator::new(&c).unwrap();
        for tau in [1.0, 1.0, 0.5, 2.0, 1.0, 0.5] {
            let fresh = Integrator::new(&c).unwrap().rollout(&dmp(tau)).unwrap();
            assert_eq!(reused.rollout(&dmp(tau)).unwrap(), fresh, "tau {tau}");
        }
    }

    #[test]
    fn batch_equals_single_rollouts_in_selection_order() {
        let c = DmpConfig::new(2, 4, 10.0, 0.02).unwrap();
        let dmps: Vec<Dmp> = (0..5)
            .map(|i| {
                let f = i as f64;
                Dmp::new(
                    c.clone(),
                    vec![f, -f],
                    vec![f + 1.0, 2.0],
                    vec![vec![f, 1.0, -2.0, 0.5], vec![-f, 3.0, 0.0, 1.0]],
                    [1.0, 0.7, 1.3, 1.0, 0.7][i],
                )
                .unwrap()
            })
            .collect();
        let batch = DmpBatch::from_dmps(&c, &dmps).unwrap();
        let mut integ = Integrator::new(&c).unwrap();
        let mut out = BatchTrajectory::default();
        integ
            .rollout_selected(&batch, &[3, 0, 4, 1], &mut out)
            .unwrap();
        assert_eq!(out.len(), 4);
        for (pos, &b) in [3usize, 0, 4, 1].iter().enumerate() {
            let single = integ.rollout(&dmps[b]).unwrap();
            assert_eq!(out.item(pos), &single.y[..], "item {pos} (dmp {b})");
        }
        assert!(integ.rollout_selected(&batch, &[7], &mut out).is_err());
        let other = Integrator::new(&DmpConfig::new(2, 4, 11.0, 0.02).unwrap()).unwrap();
        assert_eq!(
            other.clone().rollout_batch(&batch, &mut out),
            Err(DmpError::IntegratorMismatch)
        );
    }
}
