//! Errors and exit codes (CONVENTIONS.md section 8): every failure is one
//! line on stderr, `error: ` and the whole cause chain; usage errors exit
//! 2, other errors 1.

use super::report::discard_warnings;
use std::process::ExitCode;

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
pub fn exit_usage(error: impl Usage) -> ! {
    use clap::error::ErrorKind;
    let error = error.into_clap();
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

/// A usage error: clap's own, or a message the binary wrote for a
/// combination of flags clap cannot express (or a job the library
/// refused).
pub trait Usage {
    /// As a clap error, rendered as clap's are.
    fn into_clap(self) -> clap::Error;
}

impl Usage for clap::Error {
    fn into_clap(self) -> clap::Error {
        self
    }
}

impl Usage for &str {
    fn into_clap(self) -> clap::Error {
        clap::Error::raw(
            clap::error::ErrorKind::ArgumentConflict,
            format!("{self}\n"),
        )
    }
}

impl Usage for String {
    fn into_clap(self) -> clap::Error {
        self.as_str().into_clap()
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
