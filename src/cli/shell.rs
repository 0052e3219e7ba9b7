//! `crease completions SHELL` and `crease man [--out DIR]`: shell completion
//! scripts (clap_complete) and roff man pages (clap_mangen), both generated
//! from the same clap definitions as `--help`, so they never drift from it.

use super::Cli;
use crate::output::AtomicFile;
use crate::{Error, Result};
use clap::{Args, CommandFactory};
use std::io::Write;
use std::path::{Path, PathBuf};

/// Options of `crease completions`.
#[derive(Args, Debug)]
pub struct CompletionsArgs {
    /// The shell to write the completion script for.
    #[arg(value_enum)]
    pub shell: clap_complete::Shell,
}

/// Options of `crease man`.
#[derive(Args, Debug)]
pub struct ManArgs {
    /// Write crease.1 and one page per subcommand (crease-extract.1, ...) into this
    /// directory (created if missing) instead of printing crease.1 on stdout.
    #[arg(long)]
    pub out: Option<PathBuf>,
}

/// Runs `crease completions`: the script on stdout.
pub fn completions(args: CompletionsArgs) -> Result<()> {
    let mut cmd = Cli::command();
    let mut buf = Vec::new();
    clap_complete::generate(args.shell, &mut cmd, "crease", &mut buf);
    to_stdout(&buf)
}

/// Runs `crease man`: crease.1 on stdout, or every page into `--out`.
pub fn man(args: ManArgs) -> Result<()> {
    let mut cmd = Cli::command();
    cmd.build();
    match &args.out {
        None => to_stdout(&render(&cmd)?),
        Some(dir) => {
            std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
            write_page(dir, "crease", &render(&cmd)?)?;
            for sub in cmd.get_subcommands().filter(|s| s.get_name() != "help") {
                let name = format!("crease-{}", sub.get_name());
                let page = sub
                    .clone()
                    .name(name.clone())
                    .bin_name(name.clone())
                    .version(env!("CARGO_PKG_VERSION"));
                write_page(dir, &name, &render(&page)?)?;
            }
            Ok(())
        }
    }
}

/// The roff page of `cmd`.
fn render(cmd: &clap::Command) -> Result<Vec<u8>> {
    let mut buf = Vec::new();
    clap_mangen::Man::new(cmd.clone())
        .render(&mut buf)
        .map_err(|e| Error::Other(format!("rendering the man page: {e}")))?;
    Ok(buf)
}

/// Writes `DIR/NAME.1` whole or not at all.
fn write_page(dir: &Path, name: &str, page: &[u8]) -> Result<()> {
    let path = dir.join(format!("{name}.1"));
    let mut f = AtomicFile::create(&path)?;
    f.write_all(page).map_err(|e| Error::io(&path, e))?;
    f.commit()
}

fn to_stdout(bytes: &[u8]) -> Result<()> {
    let mut out = std::io::stdout().lock();
    out.write_all(bytes)
        .and_then(|()| out.flush())
        .map_err(|e| Error::io("-", e))
}
