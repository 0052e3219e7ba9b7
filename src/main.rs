//! The `crease` command line: parse, wire, report. The work lives in the library.

mod cli;

use clap::Parser;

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
