//! `dsdnet`: learn discontinuous robot motions from images with segmented DMPs.

mod commands;
mod io;

use clap::{Parser, Subcommand};

#[derive(Parser)]
#[command(
    name = "dsdnet",
    version,
    about = "Deep Segmented DMP Networks: DMPs, task worlds, training, evaluation"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Dynamic Movement Primitives: fit a path, roll out parameters, the Fig. 2 demo.
    #[command(subcommand)]
    Dmp(commands::dmp::DmpCommand),
}

fn main() {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Dmp(cmd) => commands::dmp::run(cmd),
    };
    if let Err(err) = result {
        // One line: the file, then the problem (anyhow's alternate form joins the causes).
        eprintln!("error: {err:#}");
        std::process::exit(1);
    }
}
