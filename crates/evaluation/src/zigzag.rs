//! The paper's Fig. 2 (`dsdnet dmp demo`), on the zig-zag of its
//! `generate_jagged_reconstruction.py`.
//!
//! A discontinuous 6-point zig-zag is reproduced by single DMPs with 10-500 basis functions
//! (ay 18, dt 0.01) and by 5 segment DMPs with 2 basis functions each (ay 3.4, dt 0.05). The
//! single DMP needs many basis functions and very large weights and still misses the corners;
//! the segments need 20 weights in a narrow range.

use dmp::{fit, rollout_motions, DmpBatch, DmpConfig, Integrator, SegmentStart};
use report::{basis_study_figure, BasisStudy, Series};

use crate::error::{EvalError, Result};

/// The zig-zag of the paper's Fig. 2: six corners, one DoF per coordinate.
pub const ZIGZAG: [(f64, f64); 6] = [
    (0.0, 0.0),
    (0.5, 0.7),
    (0.9, 0.1),
    (1.2, 0.9),
    (1.6, 0.2),
    (2.0, 0.8),
];

/// The basis-function counts of the single DMPs.
pub const SINGLE_BFS: [usize; 8] = [10, 25, 50, 100, 200, 300, 400, 500];

/// One reproduction of the zig-zag: a row of the table and a curve of the figure.
#[derive(Clone, Debug, PartialEq)]
pub struct ZigzagRow {
    /// `5 segments x 2 bf` or `single DMP (N bf)`.
    pub label: String,
    /// Basis functions per DoF, over all segments.
    pub n_bfs: usize,
    /// RMSE against the segmented reproduction (0 for the segmented one itself).
    pub rmse_segmented: f64,
    /// RMSE against the zig-zag sampled at the reproduction's steps.
    pub rmse_demo: f64,
    /// `max(w) - min(w)` over every weight.
    pub weight_range: f64,
    /// The reproduced path.
    pub points: Vec<(f64, f64)>,
}

impl ZigzagRow {
    /// Weights over both DoFs.
    pub fn n_weights(&self) -> usize {
        self.n_bfs * 2
    }
}

/// The study of Fig. 2: the segmented reproduction first, then one single DMP per entry of
/// [`SINGLE_BFS`].
#[derive(Clone, Debug, PartialEq)]
pub struct ZigzagStudy {
    /// The segmented reproduction, then the single DMPs in [`SINGLE_BFS`] order.
    pub rows: Vec<ZigzagRow>,
}

/// The header of [`ZigzagStudy::table_csv`].
const CSV_HEADER: [&str; 5] = [
    "motion",
    "n_weights",
    "rmse_vs_segmented",
    "rmse_vs_zigzag",
    "weight_range",
];

/// Runs the study of Fig. 2: fits and rolls out the segmented reference and every single
/// DMP, and measures each against the reference and the zig-zag.
///
/// ```
/// let study = evaluation::zigzag_study().unwrap();
/// assert_eq!(study.rows.len(), 1 + evaluation::SINGLE_BFS.len());
/// // The segments need far smaller weights than even the smallest single DMP.
/// assert!(study.segmented().weight_range < study.singles()[0].weight_range / 10.0);
/// ```
pub fn zigzag_study() -> Result<ZigzagStudy> {
    let (segmented, reference) = segmented_reference()?;
    let demo = demonstration(reference.len() / 2);
    let mut rows = vec![ZigzagRow {
        rmse_demo: rmse(&reference, &demo),
        ..segmented
    }];
    for n_bfs in SINGLE_BFS {
        rows.push(single_dmp(n_bfs, &reference, &demo)?);
    }
    Ok(ZigzagStudy { rows })
}

impl ZigzagStudy {
    /// The segmented reproduction (the reference).
    pub fn segmented(&self) -> &ZigzagRow {
        &self.rows[0]
    }

    /// The single-DMP reproductions.
    pub fn singles(&self) -> &[ZigzagRow] {
        &self.rows[1..]
    }

    /// `fig2.csv`: one row per reproduction (motion, n_weights, rmse_vs_segmented,
    /// rmse_vs_zigzag, weight_range).
    pub fn table_csv(&self) -> Result<Vec<u8>> {
        let csv_err = |e: &dyn std::fmt::Display| EvalError::Config(format!("fig2.csv: {e}"));
        let mut csv = csv::Writer::from_writer(Vec::new());
        csv.write_record(CSV_HEADER).map_err(|e| csv_err(&e))?;
        for r in &self.rows {
            csv.write_record([
                r.label.clone(),
                r.n_weights().to_string(),
                r.rmse_segmented.to_string(),
                r.rmse_demo.to_string(),
                r.weight_range.to_string(),
            ])
            .map_err(|e| csv_err(&e))?;
        }
        csv.into_inner().map_err(|e| csv_err(&e))
    }

    /// The figure's input: the zig-zag, every reproduction, RMSE and weight range against
    /// the basis count.
    pub fn figure(&self) -> BasisStudy {
        let (segmented, singles) = (self.segmented(), self.singles());
        BasisStudy {
            demonstration: ZIGZAG.to_vec(),
            segmented: Series {
                label: segmented.label.clone(),
                points: segmented.points.clone(),
            },
            singles: singles
                .iter()
                .map(|r| Series {
                    label: format!("{} bf", r.n_bfs),
                    points: r.points.clone(),
                })
                .collect(),
            rmse: singles
                .iter()
                .map(|r| (r.n_bfs as f64, r.rmse_segmented))
                .collect(),
            weight_range: singles
                .iter()
                .map(|r| (r.n_bfs as f64, r.weight_range))
                .collect(),
            segmented_weight_range: segmented.weight_range,
        }
    }

    /// `fig2.png` ([`report::basis_study_figure`] of [`ZigzagStudy::figure`]).
    pub fn figure_png(&self) -> Result<Vec<u8>> {
        Ok(basis_study_figure(&self.figure())?)
    }
}

/// The reference: one 2-basis DMP per edge (ay 3.4, dt 0.05), each starting at its own y0,
/// and its rolled-out positions (row-major, 2 DoFs). The row's `rmse_demo` is left at 0.
fn segmented_reference() -> Result<(ZigzagRow, Vec<f64>)> {
    let config = DmpConfig::new(2, 2, 3.4, 0.05)?;
    let segments = ZIGZAG
        .windows(2)
        .map(|e| fit(&config, &[e[0].0, e[0].1, e[1].0, e[1].1]))
        .collect::<std::result::Result<Vec<_>, _>>()?;
    let batch = DmpBatch::from_dmps(&config, &segments)?;
    let mut integ = Integrator::new(&config)?;
    let motions = rollout_motions(
        &mut integ,
        &batch,
        segments.len(),
        &[segments.len()],
        SegmentStart::OwnStart,
    )?;
    let reference = motions.positions.item(0).to_vec();
    let row = ZigzagRow {
        label: format!("{} segments x 2 bf", segments.len()),
        n_bfs: 2 * segments.len(),
        rmse_segmented: 0.0,
        rmse_demo: 0.0,
        weight_range: weight_range(batch.w.iter().copied()),
        points: to_points(&reference),
    };
    Ok((row, reference))
}

/// The zig-zag sampled at `steps` equal steps of normalised time, the first one step in
/// (row-major, 2 DoFs).
fn demonstration(steps: usize) -> Vec<f64> {
    (0..steps)
        .flat_map(|t| {
            let (x, y) = zigzag_at((t + 1) as f64 / steps as f64);
            [x, y]
        })
        .collect()
}

/// One DMP of `n_bfs` basis functions (ay 18, dt 0.01) fitted to the zig-zag's corners and
/// rolled out, measured against the segmented `reference` and the sampled `demo`.
fn single_dmp(n_bfs: usize, reference: &[f64], demo: &[f64]) -> Result<ZigzagRow> {
    let path: Vec<f64> = ZIGZAG.iter().flat_map(|&(x, y)| [x, y]).collect();
    let config = DmpConfig::new(2, n_bfs, 18.0, 0.01)?;
    let dmp = fit(&config, &path)?;
    let y = Integrator::new(&config)?.rollout(&dmp)?.y;
    if y.len() != reference.len() {
        return Err(EvalError::Config("roll-out lengths differ".into()));
    }
    Ok(ZigzagRow {
        label: format!("single DMP ({n_bfs} bf)"),
        n_bfs,
        rmse_segmented: rmse(&y, reference),
        rmse_demo: rmse(&y, demo),
        weight_range: weight_range(dmp.w.iter().flatten().copied()),
        points: to_points(&y),
    })
}

/// Pooled RMSE over all DoFs of two equally long row-major trajectories.
fn rmse(a: &[f64], b: &[f64]) -> f64 {
    let sum: f64 = a.iter().zip(b).map(|(x, y)| (x - y) * (x - y)).sum();
    (sum / a.len() as f64).sqrt()
}

/// The zig-zag at normalised time s ∈ [0, 1], every edge taking the same time.
fn zigzag_at(s: f64) -> (f64, f64) {
    let edges = (ZIGZAG.len() - 1) as f64;
    let u = (s * edges).clamp(0.0, edges);
    let i = (u.floor() as usize).min(ZIGZAG.len() - 2);
    let f = u - i as f64;
    let (a, b) = (ZIGZAG[i], ZIGZAG[i + 1]);
    (a.0 + f * (b.0 - a.0), a.1 + f * (b.1 - a.1))
}

/// `max - min` of the weights.
fn weight_range(w: impl Iterator<Item = f64>) -> f64 {
    let (lo, hi) = w.fold((f64::MAX, f64::MIN), |(l, h), v| (l.min(v), h.max(v)));
    hi - lo
}

/// Row-major 2-DoF positions as points.
fn to_points(y: &[f64]) -> Vec<(f64, f64)> {
    y.chunks_exact(2).map(|p| (p[0], p[1])).collect()
}
