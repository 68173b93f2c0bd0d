//! `dsdnet sim`: the MuJoCo scenes (photographs and physics), which live in the Python
//! package's sim extra (`python -m dsdnet.sim`, docs/sim.md); this command runs it with the
//! same arguments.

use std::ffi::OsString;
use std::process::Command;

use anyhow::{bail, Context, Result};
use clap::Args;

/// The environment variable naming the Python interpreter that has `dsdnet[sim]`.
pub const PYTHON_VAR: &str = "DSDNET_PYTHON";

/// The flags of `dsdnet sim`: everything after `sim` goes to `python -m dsdnet.sim`.
#[derive(Args)]
pub struct SimArgs {
    /// `photo --task T --seed S --index I --out photo.png`, `evaluate --run R --scenes N
    /// [--seed S] --out DIR`, `run --run R --scenes N --joining stop|smooth [--switch-at
    /// X|arrive] [--input drawn] --out sim.json [--video episode.gif]` (physics), `report` or
    /// `run-report --reproduce DIR --out DIR` (`dsdnet sim -- --help` for every flag).
    #[arg(trailing_var_arg = true, allow_hyphen_values = true, num_args = 1..)]
    args: Vec<OsString>,
}

/// The Python interpreter: `$DSDNET_PYTHON`, or `python3`.
pub fn python() -> OsString {
    std::env::var_os(PYTHON_VAR).unwrap_or_else(|| "python3".into())
}

/// Checks that `python` imports the sim extra; the error says how to install it.
fn check_python(python: &OsString) -> Result<()> {
    let probe = Command::new(python)
        .args(["-c", "import dsdnet.sim, mujoco"])
        .output();
    let how = "install the Python package with its sim extra: pip install './python[sim]' \
               (mujoco 3.17.0; headless rendering needs Debian's libosmesa6), and name that \
               Python in DSDNET_PYTHON";
    match probe {
        Err(e) => bail!(
            "dsdnet sim runs the Python package, but {} could not be started ({e}); {how}",
            python.to_string_lossy()
        ),
        Ok(out) if !out.status.success() => {
            let err = String::from_utf8_lossy(&out.stderr);
            let last = err.lines().last().unwrap_or("").trim().to_string();
            bail!(
                "dsdnet sim runs the Python package, but {} cannot import it ({last}); {how}",
                python.to_string_lossy()
            )
        }
        Ok(_) => Ok(()),
    }
}

/// `dsdnet sim ARGS...`: `python -m dsdnet.sim ARGS...`, its exit code passed on.
pub fn run(args: SimArgs) -> Result<()> {
    let python = python();
    check_python(&python)?;
    let status = Command::new(&python)
        .args(["-m", "dsdnet.sim"])
        .args(&args.args)
        .status()
        .with_context(|| format!("running {} -m dsdnet.sim", python.to_string_lossy()))?;
    if !status.success() {
        // The Python side has said what went wrong.
        std::process::exit(status.code().unwrap_or(1));
    }
    Ok(())
}
