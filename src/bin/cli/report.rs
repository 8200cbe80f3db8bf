//! Progress bars and warnings on stderr: the [`JobReport`] every tool
//! hands its job (CONVENTIONS.md section 8).

use indicatif::{ProgressBar, ProgressStyle};
use lightprobe::pipeline::JobReport;
use lightprobe::prefilter::Progress;
use std::io::IsTerminal;
use std::sync::Mutex;

/// Warnings a run has given so far, printed when its [`Reporter`] goes
/// (the run is over) unless the run failed: a failure is the one error
/// line CONVENTIONS asks for, not warnings about a run that produced
/// nothing.
static PENDING: Mutex<Vec<String>> = Mutex::new(Vec::new());

/// Drops the warnings not yet printed (the run failed).
pub(super) fn discard_warnings() {
    if let Ok(mut pending) = PENDING.lock() {
        pending.clear();
    }
}

/// Progress on stderr: one bar per output, only when stderr is a terminal
/// and the user did not ask for quiet; warnings always, once the run is
/// over and only when it did not fail ([`super::fail`], [`super::fail_usage`]).
pub struct Reporter {
    show_bars: bool,
    bar: Mutex<Option<ProgressBar>>,
}

impl Reporter {
    pub fn new(quiet: bool) -> Reporter {
        Reporter {
            show_bars: !quiet && std::io::stderr().is_terminal(),
            bar: Mutex::new(None),
        }
    }

    fn with_bar(&self, f: impl FnOnce(&ProgressBar)) {
        if let Ok(guard) = self.bar.lock() {
            if let Some(bar) = guard.as_ref() {
                f(bar);
            }
        }
    }
}

impl Progress for Reporter {
    fn advance(&self, rows: u64) {
        self.with_bar(|bar| bar.inc(rows));
    }
}

impl Reporter {
    /// Shows a bar of `total` steps counted in `unit`, with the rate.
    fn start_bar(&self, name: &str, total: u64, unit: &str) {
        if !self.show_bars {
            return;
        }
        let bar = ProgressBar::new(total);
        let template = format!(
            "{{prefix:>16}} [{{bar:30}}] {{pos}}/{{len}} {unit}, {{per_sec}}, {{elapsed}} elapsed, {{eta}} left"
        );
        let style = ProgressStyle::with_template(&template)
            .unwrap_or_else(|_| ProgressStyle::default_bar())
            .progress_chars("=> ");
        bar.set_style(style);
        bar.set_prefix(name.to_string());
        if let Ok(mut guard) = self.bar.lock() {
            *guard = Some(bar);
        }
    }
}

impl JobReport for Reporter {
    fn output_started(&self, name: &str, rows: u64) {
        self.start_bar(name, rows, "rows");
    }

    fn stage_started(&self, name: &str, total: u64, unit: &'static str) {
        self.start_bar(name, total, unit);
    }

    fn output_finished(&self) {
        if let Ok(mut guard) = self.bar.lock() {
            if let Some(bar) = guard.take() {
                bar.finish();
            }
        }
    }

    fn warn(&self, message: &str) {
        if let Ok(mut pending) = PENDING.lock() {
            pending.push(message.to_string());
        }
    }
}

impl Drop for Reporter {
    fn drop(&mut self) {
        let pending = match PENDING.lock() {
            Ok(mut pending) => std::mem::take(&mut *pending),
            Err(_) => return,
        };
        let print = || {
            for message in &pending {
                eprintln!("warning: {message}");
            }
        };
        match self.bar.lock() {
            Ok(guard) => match guard.as_ref() {
                Some(bar) => bar.suspend(print),
                None => print(),
            },
            Err(_) => print(),
        }
    }
}
