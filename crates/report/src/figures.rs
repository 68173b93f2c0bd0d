use plotters::coord::types::RangedCoordf64;
use plotters::coord::Shift;
use plotters::prelude::*;

use crate::output::{draw_err, encode_png, register_fonts};

/// A named 2-D polyline.
#[derive(Clone, Debug)]
pub struct Series {
    /// The legend entry.
    pub label: String,
    /// The `(x, y)` points, in drawing order.
    pub points: Vec<(f64, f64)>,
}

/// The data of the paper's Fig. 2: one discontinuous motion reproduced by single DMPs with
/// growing basis counts, and by segment DMPs.
#[derive(Clone, Debug)]
pub struct BasisStudy {
    /// The demonstrated polyline.
    pub demonstration: Vec<(f64, f64)>,
    /// The segmented reproduction (the reference).
    pub segmented: Series,
    /// Single-DMP reproductions, one per basis count.
    pub singles: Vec<Series>,
    /// (basis count, RMSE against the segmented reproduction).
    pub rmse: Vec<(f64, f64)>,
    /// (basis count, max(w) - min(w)).
    pub weight_range: Vec<(f64, f64)>,
    /// Weight range of the segment DMPs, drawn as a horizontal reference line.
    pub segmented_weight_range: f64,
}

const W: u32 = 1200;
const H: u32 = 1000;

/// Whether a point can be drawn: finite, and small enough that a range between two such
/// points is finite too. Others (a diverged run's infinite loss, a recording scaled by 1e300)
/// are left out of every figure: plotters would spin forever laying out an infinite axis.
pub fn plottable(&(x, y): &(f64, f64)) -> bool {
    const LARGEST: f64 = 1e100;
    x.abs() < LARGEST && y.abs() < LARGEST
}

/// The plottable points of a series.
fn drawable(points: &[(f64, f64)]) -> impl Iterator<Item = (f64, f64)> + Clone + '_ {
    points.iter().copied().filter(plottable)
}

/// The padded range of the plottable points; a unit frame when there are none.
fn bounds(points: impl Iterator<Item = (f64, f64)>) -> (f64, f64, f64, f64) {
    let (mut x0, mut x1, mut y0, mut y1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
    for (x, y) in points.filter(plottable) {
        x0 = x0.min(x);
        x1 = x1.max(x);
        y0 = y0.min(y);
        y1 = y1.max(y);
    }
    if x0 > x1 {
        return (0.0, 1.0, 0.0, 1.0);
    }
    let pad = |a: f64, b: f64| ((b - a).abs() * 0.05).max(1e-9 * a.abs().max(b.abs()).max(1.0));
    (
        x0 - pad(x0, x1),
        x1 + pad(x0, x1),
        y0 - pad(y0, y1),
        y1 + pad(y0, y1),
    )
}

/// Renders [`BasisStudy`] as a PNG: (a) the motions, (b) RMSE and (c) weight range against
/// the number of basis functions, laid out as in the paper.
pub fn basis_study_figure(study: &BasisStudy) -> crate::Result<Vec<u8>> {
    register_fonts();
    let mut rgb = vec![255u8; (W * H * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut rgb, (W, H)).into_drawing_area();
        root.fill(&WHITE).map_err(draw_err)?;
        let (top, bottom) = root.split_vertically(H * 55 / 100);
        let (left, right) = bottom.split_horizontally(W / 2);
        draw_motions(&top, study)?;
        draw_curve(
            &left,
            "(b) RMSE vs segmented DMPs",
            "RMSE",
            &study.rmse,
            None,
        )?;
        draw_curve(
            &right,
            "(c) weight range max(w) - min(w)",
            "weight range",
            &study.weight_range,
            Some(study.segmented_weight_range),
        )?;
        root.present().map_err(draw_err)?;
    }
    encode_png(&rgb, W, H)
}

type Chart<'a, 'b> =
    ChartContext<'a, BitMapBackend<'b>, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

/// How a chart's frame is laid out and labelled.
struct Frame<'t> {
    /// The caption and its font size, if any.
    caption: Option<(&'t str, u32)>,
    margin: u32,
    /// The x and y label areas.
    labels: (u32, u32),
    x_desc: &'t str,
    y_desc: &'t str,
}

/// A chart on `area` over `x` by `y`, its mesh drawn.
fn framed<'a, 'b>(
    area: &'a DrawingArea<BitMapBackend<'b>, Shift>,
    frame: &Frame<'_>,
    x: std::ops::Range<f64>,
    y: std::ops::Range<f64>,
) -> crate::Result<Chart<'a, 'b>>
where
    'b: 'a,
{
    let mut builder = ChartBuilder::on(area);
    if let Some((text, size)) = frame.caption {
        builder.caption(text, ("sans-serif", size));
    }
    let mut chart = builder
        .margin(frame.margin)
        .x_label_area_size(frame.labels.0)
        .y_label_area_size(frame.labels.1)
        .build_cartesian_2d(x, y)
        .map_err(draw_err)?;
    chart
        .configure_mesh()
        .x_desc(frame.x_desc)
        .y_desc(frame.y_desc)
        .draw()
        .map_err(draw_err)?;
    Ok(chart)
}

fn draw_legend<'a, 'b>(chart: &mut Chart<'a, 'b>) -> crate::Result<()>
where
    'b: 'a,
{
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font(("sans-serif", 14))
        .draw()
        .map_err(draw_err)
}

fn draw_motions(
    area: &DrawingArea<BitMapBackend<'_>, Shift>,
    study: &BasisStudy,
) -> crate::Result<()> {
    let all = study
        .demonstration
        .iter()
        .chain(study.segmented.points.iter())
        .chain(study.singles.iter().flat_map(|s| s.points.iter()))
        .copied();
    let (x0, x1, y0, y1) = bounds(all);
    let frame = Frame {
        caption: Some((
            "(a) discontinuous motion: single DMPs vs segmented DMPs",
            22,
        )),
        margin: 12,
        labels: (36, 48),
        x_desc: "x",
        y_desc: "y",
    };
    let mut chart = framed(area, &frame, x0..x1, y0..y1)?;
    chart
        .draw_series(LineSeries::new(
            drawable(&study.demonstration),
            BLACK.stroke_width(1),
        ))
        .map_err(draw_err)?
        .label("demonstration")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], BLACK));
    for (i, s) in study.singles.iter().enumerate() {
        let color = Palette99::pick(i).mix(0.8);
        chart
            .draw_series(LineSeries::new(drawable(&s.points), color.stroke_width(1)))
            .map_err(draw_err)?
            .label(s.label.clone())
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], color));
    }
    chart
        .draw_series(LineSeries::new(
            drawable(&study.segmented.points),
            RED.stroke_width(3),
        ))
        .map_err(draw_err)?
        .label(study.segmented.label.clone())
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], RED.stroke_width(3)));
    draw_legend(&mut chart)
}

fn draw_curve(
    area: &DrawingArea<BitMapBackend<'_>, Shift>,
    title: &str,
    y_desc: &str,
    points: &[(f64, f64)],
    reference: Option<f64>,
) -> crate::Result<()> {
    let extra = reference.map(|r| (points.first().map_or(0.0, |p| p.0), r));
    let (x0, x1, y0, y1) = bounds(points.iter().copied().chain(extra));
    let frame = Frame {
        caption: Some((title, 20)),
        margin: 12,
        labels: (36, 64),
        x_desc: "number of basis functions",
        y_desc,
    };
    let mut chart = framed(area, &frame, x0..x1, y0.min(0.0)..y1)?;
    chart
        .draw_series(LineSeries::new(drawable(points), BLUE.stroke_width(2)))
        .map_err(draw_err)?
        .label("single DMP")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], BLUE));
    chart
        .draw_series(drawable(points).map(|p| Circle::new(p, 4, BLUE.filled())))
        .map_err(draw_err)?;
    if let Some(r) = reference.filter(|r| plottable(&(0.0, *r))) {
        chart
            .draw_series(LineSeries::new(vec![(x0, r), (x1, r)], RED.stroke_width(2)))
            .map_err(draw_err)?
            .label("segmented DMPs")
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], RED));
    }
    draw_legend(&mut chart)
}

/// Learning curves of a training run: (a) train and validation loss (log10) per epoch,
/// (b) the validation motion error per epoch, with the best epoch marked.
///
/// ```
/// use report::{learning_curves, Series};
/// let curve = |label: &str, start: f64| Series {
///     label: label.into(),
///     points: (1..=5).map(|e| (e as f64, start / e as f64)).collect(),
/// };
/// let losses = [curve("train", 1.0), curve("validation", 1.2)];
/// let png = learning_curves("a run", &losses, &curve("RMSE", 0.1), Some(5.0)).unwrap();
/// assert!(png.starts_with(b"\x89PNG"));
/// ```
pub fn learning_curves(
    title: &str,
    losses: &[Series],
    motion_error: &Series,
    best_epoch: Option<f64>,
) -> crate::Result<Vec<u8>> {
    register_fonts();
    let (w, h) = (1200u32, 520u32);
    let mut rgb = vec![255u8; (w * h * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut rgb, (w, h)).into_drawing_area();
        root.fill(&WHITE).map_err(draw_err)?;
        let root = root.titled(title, ("sans-serif", 22)).map_err(draw_err)?;
        let (left, right) = root.split_horizontally(w / 2);
        let logged: Vec<Series> = losses
            .iter()
            .map(|s| Series {
                label: s.label.clone(),
                points: s
                    .points
                    .iter()
                    .filter(|p| p.1 > 0.0 && p.1.is_finite())
                    .map(|&(x, y)| (x, y.log10()))
                    .collect(),
            })
            .collect();
        draw_epochs(&left, "(a) loss", "log10 loss", &logged, best_epoch)?;
        draw_epochs(
            &right,
            "(b) validation motion error",
            "RMSE",
            std::slice::from_ref(motion_error),
            best_epoch,
        )?;
        root.present().map_err(draw_err)?;
    }
    encode_png(&rgb, w, h)
}

fn draw_epochs(
    area: &DrawingArea<BitMapBackend<'_>, Shift>,
    title: &str,
    y_desc: &str,
    series: &[Series],
    best_epoch: Option<f64>,
) -> crate::Result<()> {
    let all = series.iter().flat_map(|s| s.points.iter().copied());
    let (x0, x1, y0, y1) = bounds(all);
    // No points yet: an empty unit frame.
    let (x0, x1, y0, y1) = if x0 <= x1 && y0 <= y1 {
        (x0, x1, y0, y1)
    } else {
        (0.0, 1.0, 0.0, 1.0)
    };
    let frame = Frame {
        caption: Some((title, 20)),
        margin: 12,
        labels: (36, 64),
        x_desc: "epoch",
        y_desc,
    };
    let mut chart = framed(area, &frame, x0..x1, y0..y1)?;
    for (i, s) in series.iter().enumerate() {
        let color = [BLUE, RED, GREEN][i % 3];
        chart
            .draw_series(LineSeries::new(drawable(&s.points), color.stroke_width(2)))
            .map_err(draw_err)?
            .label(s.label.clone())
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], color));
    }
    if let Some(b) = best_epoch.filter(|b| plottable(&(*b, 0.0))) {
        chart
            .draw_series(LineSeries::new(
                vec![(b, y0), (b, y1)],
                BLACK.mix(0.5).stroke_width(1),
            ))
            .map_err(draw_err)?
            .label("best checkpoint")
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], BLACK.mix(0.5)));
    }
    draw_legend(&mut chart)
}

/// A recording's speed over time with its pauses, for `dsdnet show --demo`.
#[derive(Clone, Debug)]
pub struct SpeedProfile {
    /// The figure's caption.
    pub title: String,
    /// `(time s, speed)` of every sample.
    pub speed: Vec<(f64, f64)>,
    /// The pause threshold.
    pub threshold: f64,
    /// Detected pauses `[start, end]`, seconds.
    pub pauses: Vec<[f64; 2]>,
    /// True pauses, when known (simulated recordings).
    pub true_pauses: Option<Vec<[f64; 2]>>,
    /// Unit of the speed axis (`m/s`).
    pub unit: String,
}

/// Renders a [`SpeedProfile`]: detected pauses shaded, true pause boundaries as dashed-style
/// thin red lines, the threshold as a grey line.
pub fn speed_profile(profile: &SpeedProfile) -> crate::Result<Vec<u8>> {
    register_fonts();
    let (w, h) = (1400u32, 500u32);
    let mut rgb = vec![255u8; (w * h * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut rgb, (w, h)).into_drawing_area();
        root.fill(&WHITE).map_err(draw_err)?;
        let (x0, x1, _, y1) = bounds(profile.speed.iter().copied());
        let y1 = y1.max(profile.threshold * 1.2);
        let y_desc = format!("smoothed speed ({})", profile.unit);
        let frame = Frame {
            caption: Some((&profile.title, 22)),
            margin: 14,
            labels: (40, 70),
            x_desc: "time (s)",
            y_desc: &y_desc,
        };
        let mut chart = framed(&root, &frame, x0..x1, 0.0..y1)?;
        let shade = RGBColor(120, 170, 255).mix(0.3);
        chart
            .draw_series(
                profile
                    .pauses
                    .iter()
                    .map(|p| Rectangle::new([(p[0], 0.0), (p[1], y1)], shade.filled())),
            )
            .map_err(draw_err)?
            .label("detected pause")
            .legend(move |(x, y)| Rectangle::new([(x, y - 6), (x + 18, y + 6)], shade.filled()));
        chart
            .draw_series(LineSeries::new(
                drawable(&profile.speed),
                BLUE.stroke_width(2),
            ))
            .map_err(draw_err)?
            .label("speed")
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], BLUE));
        let t = profile.threshold;
        chart
            .draw_series(LineSeries::new(
                vec![(x0, t), (x1, t)],
                BLACK.mix(0.5).stroke_width(1),
            ))
            .map_err(draw_err)?
            .label("pause threshold")
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], BLACK.mix(0.5)));
        if let Some(truth) = &profile.true_pauses {
            let lines = truth
                .iter()
                .flat_map(|p| [p[0], p[1]])
                .map(|b| PathElement::new(vec![(b, 0.0), (b, y1)], RED.stroke_width(1)));
            chart
                .draw_series(lines)
                .map_err(draw_err)?
                .label("true pause boundary")
                .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], RED));
        }
        draw_legend(&mut chart)?;
        root.present().map_err(draw_err)?;
    }
    encode_png(&rgb, w, h)
}

/// One motion as executed: its path and its speed over time.
#[derive(Clone, Debug)]
pub struct ExecutedMotion {
    /// The legend entry (how the motion was executed).
    pub label: String,
    /// `(x, y)` of every step (the first two DoFs).
    pub path: Vec<(f64, f64)>,
    /// `(time s, speed)` of every step.
    pub speed: Vec<(f64, f64)>,
    /// Times of the segment boundaries (s).
    pub boundaries: Vec<f64>,
}

/// Renders motions executed in different ways: their paths above, their speed profiles below
/// (boundaries as thin vertical lines in each motion's colour).
pub fn executed_motions(title: &str, motions: &[ExecutedMotion]) -> crate::Result<Vec<u8>> {
    register_fonts();
    let (w, h) = (1400u32, 1000u32);
    let colors = [
        RGBColor(200, 40, 40),
        RGBColor(30, 90, 200),
        RGBColor(40, 150, 60),
    ];
    let mut rgb = vec![255u8; (w * h * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut rgb, (w, h)).into_drawing_area();
        root.fill(&WHITE).map_err(draw_err)?;
        let (top, bottom) = root.split_vertically(h * 50 / 100);
        let (x0, x1, y0, y1) = bounds(motions.iter().flat_map(|m| m.path.iter().copied()));
        let frame = Frame {
            caption: Some((title, 22)),
            margin: 14,
            labels: (36, 60),
            x_desc: "x",
            y_desc: "y",
        };
        let mut chart = framed(&top, &frame, x0..x1, y0..y1)?;
        for (m, &c) in motions.iter().zip(colors.iter().cycle()) {
            chart
                .draw_series(LineSeries::new(drawable(&m.path), c.stroke_width(2)))
                .map_err(draw_err)?
                .label(m.label.clone())
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], c));
        }
        draw_legend(&mut chart)?;
        let (t0, t1, _, v1) = bounds(motions.iter().flat_map(|m| m.speed.iter().copied()));
        let frame = Frame {
            caption: None,
            margin: 14,
            labels: (40, 60),
            x_desc: "time (s)",
            y_desc: "speed (units/s)",
        };
        let mut chart = framed(&bottom, &frame, t0..t1, 0.0..v1)?;
        for (m, &c) in motions.iter().zip(colors.iter().cycle()) {
            chart
                .draw_series(m.boundaries.iter().map(|&b| {
                    PathElement::new(vec![(b, 0.0), (b, v1)], c.mix(0.35).stroke_width(1))
                }))
                .map_err(draw_err)?;
            chart
                .draw_series(LineSeries::new(drawable(&m.speed), c.stroke_width(2)))
                .map_err(draw_err)?;
        }
        root.present().map_err(draw_err)?;
    }
    encode_png(&rgb, w, h)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn non_finite_and_huge_points_are_left_out_of_a_figure_that_still_draws() {
        let bad = |label: &str| Series {
            label: label.into(),
            points: vec![
                (1.0, 2.0),
                (2.0, f64::INFINITY),
                (3.0, f64::NAN),
                (4.0, 1e300),
                (5.0, -1e300),
                (6.0, 1.5),
            ],
        };
        let start = std::time::Instant::now();
        let png =
            learning_curves("t", &[bad("train"), bad("val")], &bad("rmse"), Some(2.0)).unwrap();
        assert!(png.starts_with(b"\x89PNG"));
        // Only infinities left: an empty frame.
        let inf = Series {
            label: "x".into(),
            points: vec![(1.0, f64::INFINITY), (f64::NAN, 1.0)],
        };
        learning_curves("t", std::slice::from_ref(&inf), &inf, Some(f64::INFINITY)).unwrap();
        assert!(
            start.elapsed().as_secs() < 20,
            "drawing took {:?}",
            start.elapsed()
        );
        assert!(bounds([(0.0, 1e300), (1.0, 2.0)].into_iter()).3 < 3.0);
    }
}
