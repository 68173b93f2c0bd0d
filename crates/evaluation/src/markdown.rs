//! `report.md`: the paper's table layout with our figures beside the paper's.

use crate::evaluate::Summary;
use crate::experiment_report::{ExperimentReport, ModelOutcome};

/// A figure in a width a table can hold.
pub fn num(v: f64) -> String {
    let a = v.abs();
    if !v.is_finite() {
        "–".into()
    } else if a == 0.0 {
        "0".into()
    } else if a >= 1e5 {
        format!("{v:.3e}")
    } else if a >= 100.0 {
        format!("{v:.1}")
    } else if a >= 1.0 {
        format!("{v:.3}")
    } else {
        format!("{v:.4}")
    }
}

fn success(s: &Summary) -> String {
    format!(
        "{:.2} ({}/{})",
        100.0 * s.success_rate,
        s.successes,
        s.total
    )
}

fn errors_or_dash(s: &Summary, f: fn(&crate::evaluate::Errors) -> f64) -> String {
    match &s.errors {
        Some(e) if s.unmeasurable == 0 => num(f(e)),
        Some(e) => format!("{} ({} diverged)", num(f(e)), s.unmeasurable),
        None => "diverged".into(),
    }
}

fn table(r: &ExperimentReport, fresh: bool) -> String {
    let pick = |s: &ModelOutcome| {
        if fresh {
            s.fresh.clone()
        } else {
            s.test.clone()
        }
    };
    let gt = if fresh {
        &r.ground_truth_fresh
    } else {
        &r.ground_truth_test
    };
    let mut out = String::from("| Metric |");
    for m in &r.models {
        out.push_str(&format!(" {} (ours) | paper |", display_name(m.model)));
    }
    out.push_str(" ground truth |\n|---|");
    for _ in &r.models {
        out.push_str("---:|---:|");
    }
    out.push_str("---:|\n");
    type Row<'a> = (
        &'a str,
        Box<dyn Fn(&Summary) -> String + 'a>,
        Option<fn(&crate::experiment::PaperFigures) -> f64>,
    );
    let rows: Vec<Row> = vec![
        (
            "RMSE",
            Box::new(|s| errors_or_dash(s, |e| e.rmse)),
            Some(|p| p.rmse),
        ),
        (
            "DTW",
            Box::new(|s| errors_or_dash(s, |e| e.dtw)),
            Some(|p| p.dtw),
        ),
        (
            "Success rate (%)",
            Box::new(success),
            Some(|p| p.success_percent),
        ),
        (
            "RMSE, resampled (ours)",
            Box::new(|s| errors_or_dash(s, |e| e.rmse_resampled)),
            None,
        ),
        (
            "DTW / path length (ours)",
            Box::new(|s| errors_or_dash(s, |e| e.dtw_normalized)),
            None,
        ),
        (
            "Segment count right (%)",
            Box::new(|s| {
                s.count_accuracy
                    .map(|a| format!("{:.1}", 100.0 * a))
                    .unwrap_or_else(|| "–".into())
            }),
            None,
        ),
    ];
    for (name, ours, paper) in &rows {
        out.push_str(&format!("| {name} |"));
        for m in &r.models {
            let p = paper
                .map(|f| num(f(&m.paper)))
                .unwrap_or_else(|| "–".into());
            out.push_str(&format!(" {} | {} |", ours(&pick(m)), p));
        }
        out.push_str(&format!(" {} |\n", ours(gt)));
    }
    out
}

fn display_name(kind: models::ModelKind) -> &'static str {
    match kind {
        models::ModelKind::Dsdnet => "DSDNet",
        models::ModelKind::CimednetEq => "CIMEDNet(=)",
        models::ModelKind::CimednetPlus => "CIMEDNet(+)",
    }
}

/// One experiment's section; `level` is the heading depth, `prefix` goes before the
/// experiment's own file paths (empty inside the experiment folder).
pub fn experiment_section_at(r: &ExperimentReport, level: usize, prefix: &str) -> String {
    let h = "#".repeat(level);
    let mut out = format!("{h} {}\n\n", r.title);
    out.push_str(&provenance(r));
    out.push_str(&results(r, &h));
    out.push_str(&robustness_table(r, &h));
    out.push_str(&training_table(r, &h));
    out.push_str(&figures(r, &h, prefix));
    out
}

/// The paragraphs under the title: the command, the seeds, the dataset and its split, what
/// success counts, and (recordings) how well the segmentation found the pauses.
fn provenance(r: &ExperimentReport) -> String {
    let mut out = format!(
        "Produced by `{}` (preset `{}`; dataset seed {}, training seed {}, fresh-scene seed {}; {}).\n\n",
        r.command,
        r.preset.name(),
        r.seed,
        r.seed,
        r.fresh_seed,
        r.generator
    );
    out.push_str(&format!(
        "{} samples, split {}/{}/{} (train/val/test). Success counts {}; the paper's figures are from its Table {}.\n\n",
        r.samples,
        r.split[0],
        r.split[1],
        r.split[2],
        match r.task {
            tasks::TaskKind::Cutting => "cuts (the knife rises above the object before each cut and reaches the bottom at the cut's x)",
            tasks::TaskKind::Recorded => "cuts (3-D: the knife rises above the block before each cut and gets within 3 mm of the table within half a spacing of the cut)",
            _ => "blocks placed on the target in the order red, yellow, blue (the simulator replays the motion)",
        },
        match r.experiment {
            crate::Experiment::Cutting | crate::Experiment::CuttingLimited => "I",
            crate::Experiment::RealCutting => "III",
            _ => "II",
        }
    ));
    if let Some([[e, n], [fe, fnum]]) = r.segmentation {
        out.push_str(&format!(
            "Segmentation of the recordings at pauses: every true boundary found within 50 ms, and none extra, on {e}/{n} demonstrations of the dataset and {fe}/{fnum} of the fresh set.\n\n"
        ));
    }
    out
}

/// The tables of the test split and of the fresh scenes, and whether DSDNet met its target.
fn results(r: &ExperimentReport, h: &str) -> String {
    let mut out = format!(
        "{h}# Held-out test split ({} samples)\n\n{}\n",
        r.split[2],
        table(r, false)
    );
    out.push_str(&format!(
        "{h}# Freshly generated scenes ({} samples, {})\n\n{}\n",
        r.fresh_samples,
        if r.task == tasks::TaskKind::Recorded {
            "more simulated demonstrations, imported with the same settings"
        } else {
            "the authors' protocol"
        },
        table(r, true)
    ));
    let dsd = r
        .models
        .iter()
        .find(|m| m.model == models::ModelKind::Dsdnet);
    if let Some(d) = dsd {
        let (t, f) = (100.0 * d.test.success_rate, 100.0 * d.fresh.success_rate);
        let met = t >= r.target_percent && f >= r.target_percent;
        out.push_str(&format!(
            "DSDNet's target: ≥ {} % success on both sets: **{}** ({:.2} % test, {:.2} % fresh).\n\n",
            r.target_percent,
            if met { "met" } else { "not met" },
            t,
            f
        ));
    }
    out
}

/// How each model trained, and what this run of the experiment cost.
fn training_table(r: &ExperimentReport, h: &str) -> String {
    let mut out = format!(
        "{h}# Training\n\n| Model | Parameters | Epochs | Best epoch | Best val. motion RMSE | Time (s) | Stopped |\n|---|---:|---:|---:|---:|---:|---|\n"
    );
    for m in &r.models {
        let t = &m.training;
        out.push_str(&format!(
            "| {} | {} | {} | {} | {} | {:.0} | {} |\n",
            display_name(m.model),
            t.parameters,
            t.epochs,
            t.best_epoch,
            num(t.best_val_motion_rmse),
            t.seconds,
            t.stopped
        ));
    }
    if let Some(res) = &r.resources {
        out.push_str(&format!(
            "\nThis run of the experiment took {:.0} s wall{}.\n",
            res.wall_seconds,
            res.peak_rss_bytes
                .map(|b| format!(", peak memory (max RSS) {:.2} GB", b as f64 / 1e9))
                .unwrap_or_default()
        ));
    }
    out
}

/// Links to the motion figures, the learning curves, the per-sample files and the runs.
fn figures(r: &ExperimentReport, h: &str, prefix: &str) -> String {
    let mut out = format!(
        "\n{h}# Figures\n\nPredicted motions over test images (blue: ground truth, orange: DSDNet, green: CIMEDNet(=), magenta: CIMEDNet(+)):\n\n![test motions]({prefix}figures/motions-test.png)\n\n![fresh motions]({prefix}figures/motions-fresh.png)\n\nLearning curves: "
    );
    let curves: Vec<String> = r
        .models
        .iter()
        .map(|m| {
            format!(
                "[{}]({prefix}figures/curves-{}.png)",
                display_name(m.model),
                m.model
            )
        })
        .collect();
    out.push_str(&curves.join(", "));
    out.push_str(&format!(
        ". Per-sample figures: `{prefix}eval/*.json`; runs: `{prefix}runs/`.\n\n"
    ));
    out
}

/// DSDNet's success on the fresh scenes shown other ways, beside the clean figure.
fn robustness_table(r: &ExperimentReport, h: &str) -> String {
    let Some(d) = r
        .models
        .iter()
        .find(|m| m.model == models::ModelKind::Dsdnet)
    else {
        return String::new();
    };
    if r.robustness.is_empty() {
        return String::new();
    }
    let clean = 100.0 * d.fresh.success_rate;
    let mut out = format!(
        "{h}# Robustness (DSDNet, the same fresh scenes shown other ways)\n\n| View | Success % | Change (points) | Segment count right % |\n|---|---:|---:|---:|\n| as trained (clean) | {clean:.2} | | {} |\n",
        percent(d.fresh.count_accuracy)
    );
    for v in &r.robustness {
        let s = 100.0 * v.summary.success_rate;
        out.push_str(&format!(
            "| {} | {s:.2} | {:+.2} | {} |\n",
            view_label(v.view),
            s - clean,
            percent(v.summary.count_accuracy)
        ));
    }
    let worst = r
        .robustness
        .iter()
        .map(|v| 100.0 * v.summary.success_rate - clean)
        .fold(0.0f64, f64::min);
    out.push_str(&format!(
        "\nLargest drop: {:.2} points (target: at most 2).\n\n",
        (0.0 - worst).max(0.0)
    ));
    out
}

fn percent(share: Option<f64>) -> String {
    share.map_or_else(|| "–".into(), |a| format!("{:.1}", 100.0 * a))
}

fn view_label(v: crate::EvalView) -> &'static str {
    use tasks::{Perturbation as P, View};
    match v {
        crate::EvalView::Drawn(View::Authors) => "drawn as the authors' generator draws it",
        crate::EvalView::Drawn(View::Ours) => "drawn our way (150 px, black frame)",
        crate::EvalView::Perturbed(P::Frame) => "frame lines (1-3 px, random grey, random edges)",
        crate::EvalView::Perturbed(P::Jpeg) => "JPEG, quality 50",
        crate::EvalView::Perturbed(P::Colour) => "colour gain 0.94/1.06, brightness ±12",
        crate::EvalView::Perturbed(P::Blur) => "Gaussian blur, 0.7 px",
        crate::EvalView::Perturbed(P::Noise) => "Gaussian noise, 4 grey levels",
        crate::EvalView::Perturbed(P::Gradient) => "light falling off 30 % across, any direction",
        crate::EvalView::Perturbed(P::Vignette) => "vignetting, 20 % at the corners",
        crate::EvalView::Perturbed(P::Shadow) => "soft shadows beside the objects (35 %, 3 px)",
        crate::EvalView::Perturbed(P::Pitch) => "camera pitched 5° (keystone)",
    }
}

/// One experiment's section for its own folder.
pub fn experiment_section(r: &ExperimentReport, level: usize) -> String {
    experiment_section_at(r, level, "")
}

/// The report over several experiments (`OUT/report.md`).
pub fn full_report(reports: &[ExperimentReport]) -> String {
    let mut out = String::from(
        "# DSDNet reproduction report\n\nOur figures beside the paper's (Anarossi et al., CASE 2023, Tables I and II). RMSE and DTW follow the authors' definitions (heuristic-sampling RMSE; per-DoF DTW summed, which grows with the motion's length); the rows marked (ours) are length-independent versions. Success rates are judged automatically by the task worlds (docs/tasks.md).\n\n",
    );
    if reports.iter().any(|r| r.resources.is_some()) {
        out.push_str("| Experiment | DSDNet success % test / fresh | Wall time (s) | Peak memory (GB) |\n|---|---:|---:|---:|\n");
        let mut total = 0.0;
        for r in reports {
            let dsd = r
                .models
                .iter()
                .find(|m| m.model == models::ModelKind::Dsdnet)
                .map(|d| {
                    format!(
                        "{:.2} / {:.2}",
                        100.0 * d.test.success_rate,
                        100.0 * d.fresh.success_rate
                    )
                })
                .unwrap_or_else(|| "–".into());
            let (wall, rss) = match &r.resources {
                Some(res) => {
                    total += res.wall_seconds;
                    (
                        format!("{:.0}", res.wall_seconds),
                        res.peak_rss_bytes
                            .map(|b| format!("{:.2}", b as f64 / 1e9))
                            .unwrap_or_else(|| "–".into()),
                    )
                }
                None => ("–".into(), "–".into()),
            };
            out.push_str(&format!("| {} | {dsd} | {wall} | {rss} |\n", r.experiment));
        }
        out.push_str(&format!("| all | | {total:.0} | |\n\n"));
    }
    for r in reports {
        out.push_str(&experiment_section_at(r, 2, &format!("{}/", r.experiment)));
    }
    out
}
