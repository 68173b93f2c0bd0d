//! `dsdnet dmp demo`: the paper's Fig. 2 on the zig-zag of its `generate_jagged_reconstruction.py`
//! ([`evaluation::zigzag_study`]), printed as a table and written as `fig2.png` and `fig2.csv`.

use std::path::PathBuf;

use anyhow::Result;
use clap::Args;
use evaluation::ZigzagStudy;

use crate::io::write_file;

#[derive(Args)]
pub struct DemoArgs {
    /// Output folder for fig2.png and fig2.csv.
    #[arg(long, default_value = "results/dmp-demo")]
    out: PathBuf,
}

pub fn run(args: &DemoArgs) -> Result<()> {
    let study = evaluation::zigzag_study()?;
    print_table(&study);
    let table = study.table_csv()?;
    let png = study.figure_png()?;
    write_file(&args.out.join("fig2.csv"), &table)?;
    write_file(&args.out.join("fig2.png"), &png)?;
    eprintln!(
        "wrote {} and {}",
        args.out.join("fig2.png").display(),
        args.out.join("fig2.csv").display()
    );
    Ok(())
}

/// The study's table on the terminal.
fn print_table(study: &ZigzagStudy) {
    say!("Fig. 2: the zig-zag reproduced by single DMPs (ay 18, dt 0.01) and 5 segment DMPs (2 bf, ay 3.4, dt 0.05)");
    say!(
        "{:<26} {:>8} {:>18} {:>18} {:>14}",
        "motion",
        "weights",
        "RMSE vs segmented",
        "RMSE vs zig-zag",
        "w range"
    );
    for r in &study.rows {
        say!(
            "{:<26} {:>8} {:>18.5} {:>18.5} {:>14.2}",
            r.label,
            r.n_weights(),
            r.rmse_segmented,
            r.rmse_demo,
            r.weight_range
        );
    }
}
