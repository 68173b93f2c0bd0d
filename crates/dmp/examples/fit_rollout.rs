//! Fits DMPs to a polyline with a corner, rolls them out and plots the path against the
//! roll-outs:
//!
//!     cargo run --release -p dmp --example fit_rollout -- fit_rollout.png
//!
//! One DMP over the whole path (20 basis functions) rounds the corner off; two segment DMPs,
//! one per stroke and joined with [`rollout_motions`], keep it (the point of the paper's
//! Fig. 2).

use dmp::{fit, rollout_motions, DmpBatch, DmpConfig, Integrator, SegmentStart, Trajectory};
use plotters::prelude::*;

type Points = Vec<(f64, f64)>;

const WIDTH: u32 = 900;
const HEIGHT: u32 = 800;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let Some(out) = std::env::args_os().nth(1) else {
        eprintln!("usage: fit_rollout OUT.png");
        std::process::exit(2);
    };
    // Right, then up: five samples of (x, y), equally spaced in time.
    let path = [0.0, 0.0, 0.5, 0.0, 1.0, 0.0, 1.0, 0.5, 1.0, 1.0];
    let config = DmpConfig::new(2, 20, 7.0, 0.015)?;

    let single = fit(&config, &path)?;
    let whole = Integrator::new(&config)?.rollout(&single)?;
    let whole = with_start(&single.y0, &whole);

    // The same path as two strokes that meet at the corner (1, 0).
    let strokes = [fit(&config, &path[..6])?, fit(&config, &path[4..])?];
    let segments = DmpBatch::from_dmps(&config, &strokes)?;
    let mut integrator = Integrator::new(&config)?;
    let motions = rollout_motions(&mut integrator, &segments, 2, &[2], SegmentStart::OwnStart)?;
    let joined: Points = pairs(motions.positions.item(0));

    let corner = |points: &Points| {
        points
            .iter()
            .map(|&(x, y)| ((x - 1.0).powi(2) + y.powi(2)).sqrt())
            .fold(f64::INFINITY, f64::min)
    };
    println!(
        "closest approach to the corner (1, 0): one DMP {:.4}, two segments {:.4}",
        corner(&whole),
        corner(&joined)
    );

    let png = plot(&pairs(&path), &whole, &joined)?;
    image::save_buffer(&out, &png, WIDTH, HEIGHT, image::ExtendedColorType::Rgb8)?;
    println!("wrote {}", std::path::Path::new(&out).display());
    Ok(())
}

/// `(x, y)` points of row-major 2-DoF positions.
fn pairs(rows: &[f64]) -> Points {
    rows.chunks_exact(2).map(|p| (p[0], p[1])).collect()
}

/// The roll-out's positions with its start in front (a [`Trajectory`] has a row per step,
/// the start is not one).
fn with_start(y0: &[f64], trajectory: &Trajectory) -> Points {
    let mut points = vec![(y0[0], y0[1])];
    points.extend(pairs(&trajectory.y));
    points
}

/// Draws the demonstrated path and both roll-outs into an RGB buffer.
fn plot(
    path: &Points,
    whole: &Points,
    joined: &Points,
) -> Result<Vec<u8>, Box<dyn std::error::Error>> {
    // plotters draws text with a registered font; DejaVu Sans is embedded, so no system
    // fonts are needed.
    plotters::style::register_font("sans-serif", FontStyle::Normal, dejavu::sans::regular())
        .map_err(|_| "the embedded font did not load")?;
    let mut rgb = vec![255u8; (WIDTH * HEIGHT * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut rgb, (WIDTH, HEIGHT)).into_drawing_area();
        root.fill(&WHITE)?;
        let mut chart = ChartBuilder::on(&root)
            .caption(
                "DMP fit and roll-out of a path with a corner",
                ("sans-serif", 24),
            )
            .margin(16)
            .x_label_area_size(40)
            .y_label_area_size(50)
            .build_cartesian_2d(-0.1..1.2, -0.15..1.15)?;
        chart
            .configure_mesh()
            .x_desc("x")
            .y_desc("y")
            .label_style(("sans-serif", 16))
            .draw()?;
        let styles = [
            ("demonstrated path", RGBColor(175, 175, 175).stroke_width(8)),
            (
                "one DMP, 20 basis functions",
                RGBColor(200, 40, 40).stroke_width(2),
            ),
            (
                "two segment DMPs, joined",
                RGBColor(30, 90, 200).stroke_width(2),
            ),
        ];
        for ((label, style), points) in styles.into_iter().zip([path, whole, joined]) {
            chart
                .draw_series(LineSeries::new(points.iter().copied(), style))?
                .label(label)
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], style));
        }
        chart.draw_series(
            path.iter()
                .map(|&p| Circle::new(p, 6, RGBColor(120, 120, 120).filled())),
        )?;
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperLeft)
            .background_style(WHITE.mix(0.9))
            .border_style(BLACK)
            .label_font(("sans-serif", 18))
            .draw()?;
        root.present()?;
    }
    Ok(rgb)
}
