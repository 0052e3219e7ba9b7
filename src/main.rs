//! The `crease` command line: parse, wire, report. The work, and the
//! command line itself (`crease::cli`), live in the library.

use clap::Parser;
use crease::cli;

/// A refused allocation ends the run with a message and cleanup, not an abort.
#[global_allocator]
static ALLOC: crease::cleanup::OomExit = crease::cleanup::OomExit;

fn main() {
    crease::cleanup::install_signal_handlers();
    let args = cli::Cli::parse();
    if let Err(e) = cli::run(args) {
        eprintln!("crease: error: {e}");
        std::process::exit(e.exit_code());
    }
}
