//! The `dsdnet` command line: parses, runs one command ([`dsdnet::run`]), and prints an error
//! as one line with a non-zero exit.

use clap::Parser;

fn main() {
    let cli = dsdnet::Cli::parse();
    match dsdnet::run(cli) {
        Err(err) => {
            eprintln!("error: {}", dsdnet::one_line(&err));
            std::process::exit(1);
        }
        // A run stopped by Ctrl-C ends cleanly (resumable) but tells the shell it was
        // interrupted, as a program killed by SIGINT would.
        Ok(()) if dsdnet::interrupted() => std::process::exit(130),
        Ok(()) => {}
    }
}
