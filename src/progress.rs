//! Progress reporting for long passes: an indicatif bar on a terminal, one JSON
//! line per update for pipelines and GUIs (`--progress json`), or nothing.

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use std::io::{IsTerminal, Write};
use std::sync::Mutex;
use std::time::{Duration, Instant};

/// How progress is shown.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum ProgressMode {
    /// A bar on stderr when stderr is a terminal, else nothing.
    #[default]
    Auto,
    /// One JSON object per line on stderr, at most a few per second.
    Json,
    /// Nothing.
    Quiet,
}

/// One pass being tracked (e.g. "pass 1: slabs").
pub(crate) struct Progress {
    bar: Option<ProgressBar>,
    json: Option<Mutex<JsonState>>,
}

struct JsonState {
    pass: String,
    total: u64,
    done: u64,
    start: Instant,
    last: Instant,
}

impl Progress {
    /// Starts tracking a pass of `total` units (`unit` e.g. "slices").
    pub fn new(mode: ProgressMode, pass: &str, total: u64, unit: &str) -> Self {
        match mode {
            ProgressMode::Auto if std::io::stderr().is_terminal() => {
                let bar = ProgressBar::with_draw_target(Some(total), ProgressDrawTarget::stderr());
                let style = ProgressStyle::with_template(&format!(
                    "{{prefix:>10}} [{{bar:40}}] {{pos}}/{{len}} {unit} {{per_sec}} eta {{eta}}"
                ))
                .unwrap_or_else(|_| ProgressStyle::default_bar())
                .progress_chars("=> ");
                bar.set_style(style);
                bar.set_prefix(pass.to_string());
                Progress {
                    bar: Some(bar),
                    json: None,
                }
            }
            ProgressMode::Json => {
                let now = Instant::now();
                Progress {
                    bar: None,
                    json: Some(Mutex::new(JsonState {
                        pass: pass.to_string(),
                        total,
                        done: 0,
                        start: now,
                        last: now - Duration::from_secs(1),
                    })),
                }
            }
            _ => Progress::hidden(),
        }
    }

    /// A progress tracker that shows nothing.
    pub fn hidden() -> Self {
        Progress {
            bar: None,
            json: None,
        }
    }

    /// Advances by `n` units.
    pub fn inc(&self, n: u64) {
        if let Some(b) = &self.bar {
            b.inc(n);
        }
        if let Some(j) = &self.json {
            if let Ok(mut s) = j.lock() {
                s.done += n;
                let now = Instant::now();
                if now.duration_since(s.last) >= Duration::from_millis(250) || s.done >= s.total {
                    s.last = now;
                    emit_json(&s, now);
                }
            }
        }
    }

    /// Ends the pass.
    pub fn finish(&self) {
        if let Some(b) = &self.bar {
            b.finish_and_clear();
        }
    }
}

fn emit_json(s: &JsonState, now: Instant) {
    let elapsed = now.duration_since(s.start).as_secs_f64();
    let rate = if elapsed > 0.0 {
        s.done as f64 / elapsed
    } else {
        0.0
    };
    let eta = if rate > 0.0 {
        (s.total.saturating_sub(s.done)) as f64 / rate
    } else {
        0.0
    };
    let line = serde_json::json!({
        "pass": s.pass, "done": s.done, "total": s.total,
        "elapsed_s": (elapsed * 1000.0).round() / 1000.0,
        "per_s": rate.round(), "eta_s": (eta * 10.0).round() / 10.0,
    });
    let _ = writeln!(std::io::stderr(), "{line}");
}

impl Drop for Progress {
    fn drop(&mut self) {
        self.finish();
    }
}
