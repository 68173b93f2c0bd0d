//! `dsdnet dmp fit | rollout | demo`.

use std::path::{Path, PathBuf};

use anyhow::{bail, Context, Result};
use clap::{Args, Subcommand};
use dmp::{fit, Dmp, DmpConfig, Formulation, Integrator};
use serde::{Deserialize, Serialize};

use crate::io::{check_output_file, csv_bytes, read_path_csv, write_file};

/// `dsdnet dmp` subcommands.
#[derive(Subcommand)]
pub enum DmpCommand {
    /// Fit one DMP to a demonstrated path (CSV: header row, one column per DoF).
    Fit(FitArgs),
    /// Roll out a fitted DMP, optionally with another tau, start or goal.
    Rollout(RolloutArgs),
    /// The paper's Fig. 2: single DMPs with 10-500 basis functions vs 5 segment DMPs.
    Demo(super::dmp_demo::DemoArgs),
}

/// The flags of `dsdnet dmp fit`.
#[derive(Args)]
#[command(args_override_self = true)]
pub struct FitArgs {
    /// Demonstrated path: CSV with a header row and one row per sample.
    #[arg(long)]
    path: PathBuf,
    /// Basis functions per DoF.
    #[arg(long)]
    n_bfs: usize,
    /// Attractor gain alpha_y (beta_y = alpha_y / 4 unless --by is given).
    #[arg(long)]
    ay: f64,
    /// Damping gain beta_y.
    #[arg(long)]
    by: Option<f64>,
    /// Integration step; a roll-out has int(1 / dt) steps.
    #[arg(long)]
    dt: f64,
    /// pydmps (matches pydmps 0.2 to 1e-9) or robust (see docs/dmp.md).
    #[arg(long, value_parser = crate::values::names::<Formulation>(), default_value = "pydmps")]
    formulation: Formulation,
    /// Output parameters (JSON).
    #[arg(long)]
    out: PathBuf,
}

/// The flags of `dsdnet dmp rollout`.
#[derive(Args)]
#[command(args_override_self = true)]
pub struct RolloutArgs {
    /// Parameters written by `dsdnet dmp fit`.
    #[arg(long)]
    params: PathBuf,
    /// Temporal scaling (tau > 1 is faster: int(T / tau) steps).
    #[arg(long)]
    tau: Option<f64>,
    /// New start, one value per DoF, comma-separated.
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
    y0: Option<Vec<f64>>,
    /// New goal, one value per DoF, comma-separated.
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
    goal: Option<Vec<f64>>,
    /// Leave out the time column.
    #[arg(long)]
    no_time: bool,
    /// Output trajectory (CSV: time, then one column per DoF; the state after each step).
    #[arg(long)]
    out: PathBuf,
}

/// PARAMS.json: the DMP plus the column names of the path it was fitted to.
#[derive(Serialize, Deserialize)]
struct ParamsFile {
    #[serde(flatten)]
    dmp: Dmp,
    /// Steps of a roll-out at tau = 1, int(1 / dt): checked against dt on load.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    timesteps: Option<usize>,
    #[serde(default)]
    dof_names: Vec<String>,
}

/// Runs a `dsdnet dmp` subcommand.
pub fn run(cmd: DmpCommand) -> Result<()> {
    match cmd {
        DmpCommand::Fit(args) => run_fit(&args),
        DmpCommand::Rollout(args) => run_rollout(&args),
        DmpCommand::Demo(args) => super::dmp_demo::run(&args),
    }
}

fn run_fit(args: &FitArgs) -> Result<()> {
    check_output_file(&args.out, "--out")?;
    fsio::check_not_an_input(&args.out, &[&args.path])?;
    let file = || args.path.display().to_string();
    let table = read_path_csv(&args.path).with_context(file)?;
    let mut config = DmpConfig::new(table.names.len(), args.n_bfs, args.ay, args.dt)
        .context("invalid --n-bfs, --ay, --by or --dt")?;
    if let Some(by) = args.by {
        config.by = by;
        config
            .validate()
            .context("invalid --n-bfs, --ay, --by or --dt")?;
    }
    let config = config.with_formulation(args.formulation);
    let dmp = fit(&config, &table.values).with_context(file)?;
    let params = ParamsFile {
        timesteps: Some(config.timesteps()),
        dof_names: table.names,
        dmp,
    };
    let json = serde_json::to_vec_pretty(&params)?;
    write_file(&args.out, &json)?;
    eprintln!(
        "fitted {} DoF x {} basis functions ({} formulation, {} steps) -> {}",
        config.n_dofs,
        config.n_bfs,
        config.formulation,
        config.timesteps(),
        args.out.display()
    );
    Ok(())
}

fn load_params(path: &Path) -> Result<ParamsFile> {
    let text = std::fs::read(path).context("cannot read file")?;
    let params: ParamsFile = serde_json::from_slice(&text).context("not a DMP parameter file")?;
    params.dmp.validate()?;
    let steps = params.dmp.config.timesteps();
    if let Some(t) = params.timesteps.filter(|&t| t != steps) {
        bail!(
            "timesteps is {t}, but dt = {} gives int(1 / dt) = {steps} steps (fix or remove the field)",
            params.dmp.config.dt
        );
    }
    if !params.dof_names.is_empty() && params.dof_names.len() != params.dmp.config.n_dofs {
        bail!(
            "dof_names has {} names for {} DoFs",
            params.dof_names.len(),
            params.dmp.config.n_dofs
        );
    }
    Ok(params)
}

fn run_rollout(args: &RolloutArgs) -> Result<()> {
    check_output_file(&args.out, "--out")?;
    fsio::check_not_an_input(&args.out, &[&args.params])?;
    let params = load_params(&args.params).with_context(|| args.params.display().to_string())?;
    let mut dmp = params.dmp;
    if let Some(tau) = args.tau {
        dmp.config.steps_for_tau(tau).context("invalid --tau")?;
        dmp.tau = tau;
    }
    dmp.retarget(args.y0.as_deref(), args.goal.as_deref())
        .context("invalid --y0/--goal")?;
    let trajectory = Integrator::new(&dmp.config)?.rollout(&dmp)?;
    let d = dmp.config.n_dofs;
    let names: Vec<String> = if params.dof_names.is_empty() {
        (0..d).map(|k| format!("y{k}")).collect()
    } else {
        params.dof_names
    };
    let mut header = Vec::with_capacity(d + 1);
    if !args.no_time {
        header.push("t".to_string());
    }
    header.extend(names);
    let dt = dmp.config.dt;
    let with_time = !args.no_time;
    let rows = (0..trajectory.steps()).map(|t| {
        let mut row = Vec::with_capacity(d + 1);
        if with_time {
            row.push((t + 1) as f64 * dt);
        }
        row.extend_from_slice(trajectory.position(t));
        row
    });
    write_file(&args.out, &csv_bytes(&header, rows)?)?;
    eprintln!(
        "rolled out {} steps (tau {}) -> {}",
        trajectory.steps(),
        dmp.tau,
        args.out.display()
    );
    Ok(())
}

#[cfg(test)]
mod tests {
    #[test]
    fn parameter_files_never_panic_on_10000_mutated_inputs() {
        let config = dmp::DmpConfig::new(2, 8, 25.0, 0.01).unwrap();
        let path: Vec<f64> = (0..50)
            .flat_map(|i| [i as f64 / 49.0, (i as f64 / 8.0).cos()])
            .collect();
        let params = super::ParamsFile {
            dmp: dmp::fit(&config, &path).unwrap(),
            timesteps: Some(config.timesteps()),
            dof_names: vec!["x".into(), "y".into()],
        };
        let valid = serde_json::to_vec_pretty(&params).unwrap();
        let tmp = tempfile::tempdir().unwrap();
        let file = tmp.path().join("params.json");
        let refused = crate::fuzz::fuzz("params json", valid, 10_000, 256, move |b| {
            std::fs::write(&file, b).unwrap();
            let p = super::load_params(&file)?;
            // What `rollout` does next with it.
            dmp::Integrator::new(&p.dmp.config)?.rollout(&p.dmp)?;
            anyhow::Ok(())
        });
        assert!(refused > 1000, "{refused}");
    }
}
