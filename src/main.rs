//! The `crease` command line: parse, wire, report. The work lives in the library.

mod cli;

use clap::Parser;

fn main() {
    crease::cleanup::install_signal_handlers();
    let args = cli::Cli::parse();
    if let Err(e) = cli::run(args) {
        eprintln!("crease: error: {e}");
        std::process::exit(e.exit_code());
    }
}
