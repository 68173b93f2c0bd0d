//! What `POST /predict` answers: the used segments' DMP parameters, the motion they make (rolled
//! out offline, or executed online with stop or smooth joining) and the timing.

use serde::Serialize;

use crate::batcher::Batched;

/// The answer to `POST /predict` (serialised as JSON; docs/serve.md shows an example).
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct Answer {
    /// n: the segments the motion is made of (1 for CIMEDNet).
    pub count: usize,
    /// The first `count` segments' DMPs, in natural units.
    pub segments: Vec<Segment>,
    /// The motion.
    pub motion: MotionRows,
    /// Where the time went.
    pub timing: Timing,
}

/// One segment's DMP: start, goal, time constant and basis weights.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct Segment {
    /// Start position, one value per DoF.
    pub y0: Vec<f64>,
    /// Goal position, one value per DoF.
    pub goal: Vec<f64>,
    /// Temporal scaling.
    pub tau: f64,
    /// Basis weights, `[dof][basis]`.
    pub w: Vec<Vec<f64>>,
}

/// The motion's rows: positions and, when executed, velocities and accelerations
/// (`[step][dof]`). Row `k` is the command at time `(k + 1) * dt`; segment `s` holds the rows
/// `boundaries[s]..boundaries[s + 1]`.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct MotionRows {
    /// `offline` (each segment from its own predicted start), `stop` or `smooth`.
    pub joining: &'static str,
    /// The step (seconds).
    pub dt: f64,
    /// Steps.
    pub steps: usize,
    /// Duration (seconds).
    pub duration: f64,
    /// DoF names, the columns of the rows.
    pub dofs: Vec<String>,
    /// The row at which each segment starts, plus the row count.
    pub boundaries: Vec<usize>,
    /// Positions (absent with `motion=false`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub position: Option<Rows>,
    /// Commanded velocities (executed motions only).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub velocity: Option<Rows>,
    /// Commanded accelerations (executed motions only).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub acceleration: Option<Rows>,
}

/// `[step][dof]` values stored flat, written as a JSON array of rows without a vector per
/// row.
#[derive(Clone, Debug, PartialEq)]
pub struct Rows {
    /// Row-major values.
    pub values: Vec<f64>,
    /// Values per row (at least 1).
    pub dofs: usize,
}

impl Serialize for Rows {
    fn serialize<S: serde::Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        use serde::ser::SerializeSeq;
        let mut seq = serializer.serialize_seq(Some(self.values.len() / self.dofs))?;
        for row in self.values.chunks_exact(self.dofs) {
            seq.serialize_element(row)?;
        }
        seq.end()
    }
}

/// Where a request's time went, in milliseconds.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct Timing {
    /// Images in the batch the request ran in.
    pub batch: usize,
    /// Waiting for its batch.
    pub queued_ms: f64,
    /// The batch's forward pass and offline roll-outs.
    pub predict_ms: f64,
    /// The online execution (0 without joining).
    pub execute_ms: f64,
    /// From the end of the request's body to the answer, all of the above included.
    pub total_ms: f64,
}

/// The used segments of a prediction.
pub fn segments(pred: &models::Prediction) -> Vec<Segment> {
    let b = &pred.segments;
    let (d, n) = (b.config.n_dofs, b.config.n_bfs);
    (0..pred.count.min(b.len()))
        .map(|k| Segment {
            y0: b.y0[k * d..(k + 1) * d].to_vec(),
            goal: b.goal[k * d..(k + 1) * d].to_vec(),
            tau: b.tau[k],
            w: (0..d)
                .map(|j| b.w[(k * d + j) * n..(k * d + j + 1) * n].to_vec())
                .collect(),
        })
        .collect()
}

fn rows(values: &[f64], d: usize) -> Rows {
    Rows {
        values: values.to_vec(),
        dofs: d.max(1),
    }
}

/// The offline roll-out of a prediction (rows only if `with_rows`).
pub fn offline(pred: &models::Prediction, dofs: &[String], dt: f64, with_rows: bool) -> MotionRows {
    let m = &pred.motion;
    let bounds = m.boundaries().to_vec();
    MotionRows {
        joining: "offline",
        dt,
        steps: m.steps(),
        duration: m.steps() as f64 * dt,
        dofs: dofs.to_vec(),
        boundaries: bounds,
        position: with_rows.then(|| rows(m.values(), m.dofs())),
        velocity: None,
        acceleration: None,
    }
}

/// An online execution (rows only if `with_rows`).
pub fn executed(
    run: &dmp::Execution,
    joining: &'static str,
    dofs: &[String],
    with_rows: bool,
) -> MotionRows {
    let d = run.n_dofs;
    MotionRows {
        joining,
        dt: run.dt,
        steps: run.steps(),
        duration: run.duration(),
        dofs: dofs.to_vec(),
        boundaries: run.segment_offsets(),
        position: with_rows.then(|| rows(&run.y, d)),
        velocity: with_rows.then(|| rows(&run.dy, d)),
        acceleration: with_rows.then(|| rows(&run.ddy, d)),
    }
}

/// Milliseconds of a duration.
pub fn ms(d: std::time::Duration) -> f64 {
    d.as_secs_f64() * 1e3
}

/// The timing of a batched prediction.
pub fn timing(
    batched: &Batched,
    execute: std::time::Duration,
    total: std::time::Duration,
) -> Timing {
    Timing {
        batch: batched.batch,
        queued_ms: ms(batched.queued),
        predict_ms: ms(batched.predict),
        execute_ms: ms(execute),
        total_ms: ms(total),
    }
}
