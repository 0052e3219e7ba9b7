//! `extract --follow` on the command line: read a reconstruction while it is
//! written ([`crate::volume::follow`]).

use super::InputArgs;
use crate::volume::follow::{open_follow, FollowParams};
use crate::volume::SliceSource;
use crate::{Error, Result};
use clap::Args;
use std::time::Duration;

/// The `--follow` options of `extract`.
#[derive(Args, Debug, Clone)]
pub struct FollowArgs {
    /// Follow a reconstruction as it writes: a folder (or glob) of TIFF or DICOM
    /// slices named in slice order, or a raw file that grows. Each slice is read as
    /// soon as it is complete (a later file exists, or its size has settled); needs
    /// --iso V and the slice count (--slices N, or --dims' Z).
    #[arg(long)]
    pub follow: bool,
    /// With --follow: the number of slices to wait for.
    #[arg(long, value_name = "N", requires = "follow")]
    pub slices: Option<usize>,
    /// With --follow: seconds to wait for the next slice before giving up (no mesh
    /// is written then).
    #[arg(long, value_name = "SECS", default_value_t = 60.0, requires = "follow")]
    pub follow_timeout: f64,
}

/// Refuses what --follow cannot do before anything runs: ISO50 and the
/// --close background need the whole volume first.
pub fn check(f: &FollowArgs, iso: Option<&str>, close: Option<Option<f32>>) -> Result<()> {
    if !f.follow {
        return Ok(());
    }
    if iso.is_none_or(|t| t.eq_ignore_ascii_case("auto")) {
        return Err(Error::Usage(
            "--follow needs --iso VALUE: ISO50 comes from the histogram of the whole volume, \
             which is not written yet"
                .into(),
        ));
    }
    if close == Some(None) {
        return Err(Error::Usage(
            "--follow with --close needs the background value, --close=VALUE: finding it \
             takes the whole volume"
                .into(),
        ));
    }
    if !(f.follow_timeout.is_finite() && f.follow_timeout > 0.0) {
        return Err(Error::Usage(format!(
            "--follow-timeout must be a positive number of seconds, got {}",
            f.follow_timeout
        )));
    }
    if f.slices == Some(0) {
        return Err(Error::Usage("--slices must be at least 1".into()));
    }
    Ok(())
}

/// The input: followed as it is written with --follow, else opened as usual.
pub fn open(input: &InputArgs, f: &FollowArgs) -> Result<Box<dyn SliceSource>> {
    if !f.follow {
        return input.open();
    }
    let params = FollowParams {
        slices: f.slices,
        timeout: Duration::from_secs_f64(f.follow_timeout),
        ..FollowParams::default()
    };
    open_follow(&input.input, &input.layout(), &params)
}
