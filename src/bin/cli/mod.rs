//! What every lightprobe binary shares: progress bars, warnings and the
//! mapping from errors to exit codes (CONVENTIONS.md section 8).

use indicatif::{ProgressBar, ProgressStyle};
use lightprobe::pipeline::JobReport;
use lightprobe::prefilter::Progress;
use std::io::IsTerminal;
use std::process::ExitCode;
use std::sync::Mutex;

/// Exit status of a run that failed for a reason other than usage.
pub const EXIT_ERROR: u8 = 1;

/// Prints an error as the one line CONVENTIONS asks for: `error: ` and the
/// whole cause chain joined by `: `.
pub fn fail(error: &dyn std::error::Error) -> ExitCode {
    discard_warnings();
    eprintln!("error: {}", cause_line(error));
    ExitCode::from(EXIT_ERROR)
}

/// Prints a usage error the run found once it knew its inputs (an output
/// that would replace one) as [`fail`] does, with the usage exit status.
pub fn fail_usage(error: &dyn std::error::Error) -> ExitCode {
    discard_warnings();
    eprintln!("error: {}", cause_line(error));
    ExitCode::from(EXIT_USAGE as u8)
}

/// The error and its whole cause chain joined by `: `.
fn cause_line(error: &dyn std::error::Error) -> String {
    let mut line = error.to_string();
    let mut cause = error.source();
    while let Some(c) = cause {
        let text = c.to_string();
        if !line.ends_with(&text) {
            line.push_str(": ");
            line.push_str(&text);
        }
        cause = c.source();
    }
    line
}

/// Exit status of a usage error.
pub const EXIT_USAGE: i32 = 2;

/// Ends the process for a command-line error from clap: `--help` and
/// `--version` print as clap prints them; any other error is one line on
/// stderr, `error: ` and clap's message with its tip folded in, exit 2
/// (CONVENTIONS section 8; clap's own form adds a usage line and a blank
/// line, which breaks scripts that read the first line).
pub fn exit_usage(error: clap::Error) -> ! {
    use clap::error::ErrorKind;
    match error.kind() {
        ErrorKind::DisplayHelp
        | ErrorKind::DisplayVersion
        | ErrorKind::DisplayHelpOnMissingArgumentOrSubcommand => error.exit(),
        _ => {
            eprintln!("{}", one_line(&error.render().to_string()));
            std::process::exit(EXIT_USAGE)
        }
    }
}

/// clap's rendered error as one line: its lines without the usage and the
/// pointer to --help, joined by `; ` (by a space after a colon).
fn one_line(rendered: &str) -> String {
    let mut line = String::new();
    for part in rendered
        .lines()
        .map(str::trim)
        .filter(|l| !l.is_empty() && !l.starts_with("Usage:") && !l.starts_with("For more"))
    {
        if !line.is_empty() {
            line.push_str(if line.ends_with(':') { " " } else { "; " });
        }
        line.push_str(part);
    }
    line + " (see --help)"
}

/// Warnings a run has given so far, printed when its [`Reporter`] goes
/// (the run is over) unless the run failed: a failure is the one error
/// line CONVENTIONS asks for, not warnings about a run that produced
/// nothing.
static PENDING: Mutex<Vec<String>> = Mutex::new(Vec::new());

/// Drops the warnings not yet printed (the run failed).
fn discard_warnings() {
    if let Ok(mut pending) = PENDING.lock() {
        pending.clear();
    }
}

/// Progress on stderr: one bar per output, only when stderr is a terminal
/// and the user did not ask for quiet; warnings always, once the run is
/// over and only when it did not fail ([`fail`], [`fail_usage`]).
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

#[cfg(test)]
mod tests {
    #[test]
    fn clap_errors_fold_into_one_line() {
        let rendered = "error: unexpected argument '--shinines' found\n\n  tip: a similar \
                        argument exists: '--shininess'\n\nUsage: prefilter [OPTIONS] \
                        --output <OUTDIR> <INPUT>\n\nFor more information, try '--help'.\n";
        assert_eq!(
            super::one_line(rendered),
            "error: unexpected argument '--shinines' found; tip: a similar argument \
             exists: '--shininess' (see --help)"
        );
        let rendered = "error: the following required arguments were not provided:\n  \
                        --output <OUTDIR>\n  <INPUT>\n\nUsage: prefilter\n";
        assert_eq!(
            super::one_line(rendered),
            "error: the following required arguments were not provided: --output <OUTDIR>; \
             <INPUT> (see --help)"
        );
    }
}
