//! `compare`: error reports of maps against references, and CI gates (see
//! the README and `compare --help`).

mod cli;

use clap::{Args as ClapArgs, Parser};
use lightprobe::compare::Report;
use lightprobe::pipeline::{
    check_gates, compare_dirs, compare_files, CompareError, Gates, JobReport,
};
use std::path::PathBuf;
use std::process::ExitCode;

/// Exit status when a gate (--max-rel-rmse, --max-abs) is exceeded.
const EXIT_OVER_THRESHOLD: u8 = 3;

/// Solid-angle weighted errors of a candidate map against a reference:
/// RMSE, relative RMSE, bias, max absolute and relative error, PSNR, per
/// channel, pooled and on luminance.
///
/// compare REFERENCE CANDIDATE compares two map files (.hdr, .exr, .png,
/// .jpg; equirect 2:1 or cross 4:3, any sizes: the candidate is looked up
/// bilinearly at the reference's texels). compare REF_DIR CAND_DIR compares
/// two prefilter output folders, pairing outputs by the manifests' kind and
/// shininess.
#[derive(Parser, Debug)]
#[command(
    version,
    about,
    after_help = "Exit status: 0 ok, 1 error (unreadable or missing input, bad manifest), \
                  2 usage error, 3 a gate (--max-rel-rmse, --max-abs) exceeded."
)]
struct Args {
    /// The reference: a map file, or a prefilter output folder.
    reference: PathBuf,

    /// The candidate: a map file, or a prefilter output folder (the same
    /// kind as REFERENCE).
    candidate: PathBuf,

    #[command(flatten)]
    output: OutputArgs,
}

/// How results are shown and gated.
#[derive(ClapArgs, Debug)]
struct OutputArgs {
    /// Print the report as JSON on stdout (instead of a Markdown table):
    /// {"version": 1, "rows": [...], "unmatched": [...]}.
    #[arg(long, conflicts_with = "csv")]
    json: bool,

    /// Print the report as CSV on stdout (instead of a Markdown table).
    #[arg(long)]
    csv: bool,

    /// Exit with status 3 when any output's pooled relative RMSE exceeds X
    /// (0.01 = 1 %) [default: no gate].
    #[arg(long, value_name = "X", value_parser = parse_limit)]
    max_rel_rmse: Option<f64>,

    /// Exit with status 3 when any output's largest absolute error exceeds
    /// X [default: no gate].
    #[arg(long, value_name = "X", value_parser = parse_limit)]
    max_abs: Option<f64>,

    /// Print nothing on stdout (gates and errors still go to stderr).
    #[arg(short, long, conflicts_with_all = ["json", "csv"])]
    quiet: bool,
}

fn parse_limit(text: &str) -> Result<f64, String> {
    match text.parse::<f64>() {
        Ok(x) if x >= 0.0 && x.is_finite() => Ok(x),
        _ => Err(format!("{text:?} is not a limit of 0 or more")),
    }
}

fn usage(message: &str) -> clap::Error {
    clap::Error::raw(
        clap::error::ErrorKind::ArgumentConflict,
        format!("{message}\n"),
    )
}

/// Compares two files or two folders.
fn run_pair(args: &Args) -> Result<Report, CompareError> {
    if args.reference.is_dir() {
        compare_dirs(&args.reference, &args.candidate)
    } else {
        Ok(Report::new(
            vec![compare_files(&args.reference, &args.candidate)?],
            Vec::new(),
        ))
    }
}

/// Prints `report` as asked, the unmatched outputs and the gate's verdict.
fn finish(report: &Report, output: &OutputArgs, reporter: &cli::Reporter) -> ExitCode {
    if output.json {
        print!("{}", report.to_json());
    } else if output.csv {
        print!("{}", report.to_csv());
    } else if !output.quiet {
        print!("{}", report.to_markdown());
    }
    for u in &report.unmatched {
        let what = match u.shininess {
            Some(s) => format!("{} s={s}", u.kind),
            None => u.kind.clone(),
        };
        reporter.warn(&format!(
            "unmatched: {what} only in the {}: {}",
            u.side, u.path
        ));
    }
    let gates = Gates {
        max_rel_rmse: output.max_rel_rmse,
        max_abs: output.max_abs,
    };
    match check_gates(&report.rows, &gates) {
        Some(exceeded) => {
            eprintln!("{exceeded}");
            ExitCode::from(EXIT_OVER_THRESHOLD)
        }
        None => ExitCode::SUCCESS,
    }
}

fn main() -> ExitCode {
    let args = Args::try_parse().unwrap_or_else(|e| e.exit());
    if args.reference.is_dir() != args.candidate.is_dir() && args.candidate.exists() {
        usage("REFERENCE and CANDIDATE must both be map files or both be prefilter folders").exit();
    }
    match run_pair(&args) {
        Ok(report) => finish(
            &report,
            &args.output,
            &cli::Reporter::new(args.output.quiet),
        ),
        Err(e) => cli::fail(&e),
    }
}
