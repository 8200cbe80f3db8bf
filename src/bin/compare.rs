//! `compare`: error reports of maps against references, and CI gates (see
//! the README and `compare --help`).

mod cli;
mod compare_args;

use compare_args::{Args, Command, OutputArgs, StudyAction, StudyArgs};
use lightprobe::compare::Report;
use lightprobe::pipeline::{
    check_gates, check_lobe_lists, compare_dirs, compare_files, merge_study, replot, run_study,
    CompareError, Gates, InvalidJob, JobReport, LobeKind, MergeError, StudyJob,
};
use lightprobe::prefilter::{Lobe, Method, ShOptions, ShWindow};
use std::path::Path;
use std::process::ExitCode;

/// Exit status when a gate (--max-rel-rmse, --max-abs) is exceeded.
const EXIT_OVER_THRESHOLD: u8 = 3;

/// Compares two files or two folders.
fn run_pair(reference: &Path, candidate: &Path) -> Result<Report, CompareError> {
    if reference.is_dir() {
        compare_dirs(reference, candidate)
    } else {
        Ok(Report::new(
            vec![compare_files(reference, candidate)?],
            Vec::new(),
        ))
    }
}

/// The study's lobes, each value once (the same number typed twice is
/// one column).
fn study_lobes(args: &StudyArgs) -> Vec<Lobe> {
    let lobes: Vec<Lobe> = match args.lobe {
        LobeKind::Phong => args
            .shininess
            .iter()
            .map(|&shininess| Lobe::Phong { shininess })
            .collect(),
        LobeKind::Ggx => args
            .roughness
            .iter()
            .map(|r| Lobe::Ggx { roughness: r.value })
            .collect(),
    };
    let mut unique: Vec<Lobe> = Vec::new();
    for lobe in lobes {
        if !unique.contains(&lobe) {
            unique.push(lobe);
        }
    }
    unique
}

fn study_job(args: &StudyArgs, out_dir: &Path, threads: usize) -> StudyJob {
    let mut methods: Vec<Method> = Vec::new();
    for m in &args.methods {
        if !methods.contains(m) {
            methods.push(*m);
        }
    }
    StudyJob {
        inputs: args.inputs.clone(),
        out_dir: out_dir.to_path_buf(),
        methods,
        lobes: study_lobes(args),
        size: args.size,
        sh: ShOptions {
            bands: args.sh_bands.into(),
            window: ShWindow::None,
        },
        repeat: args.repeat.into(),
        threads,
        command: std::env::args().collect::<Vec<_>>().join(" "),
        shard: args.shard,
    }
}

fn study(args: &StudyArgs) -> ExitCode {
    match &args.action {
        Some(StudyAction::Plot { dir }) => {
            return match replot(dir) {
                Ok(_) => ExitCode::SUCCESS,
                Err(e) => cli::fail(&e),
            }
        }
        Some(StudyAction::Merge {
            dirs,
            out_dir,
            quiet,
        }) => return merge(dirs, out_dir, quiet.quiet),
        None => {}
    }
    let Some(out_dir) = &args.out_dir else {
        cli::exit_usage("compare study needs -o DIR")
    };
    let threads = match args.threads.install() {
        Ok(n) => n,
        Err(code) => return code,
    };
    let job = study_job(args, out_dir, threads);
    let reporter = cli::Reporter::new(args.output.quiet.quiet);
    match run_study(&job, &reporter) {
        Ok(report) => {
            if !(args.output.json || args.output.csv || args.output.quiet.quiet) {
                print!("{}", report.to_study_markdown());
                return finish(
                    &report,
                    &OutputArgs {
                        quiet: cli::Quiet { quiet: true },
                        ..args.output
                    },
                    &reporter,
                );
            }
            finish(&report, &args.output, &reporter)
        }
        Err(CompareError::Overwrite(o)) => cli::fail_usage(&o),
        Err(e) => cli::fail(&e),
    }
}

/// `compare study merge`: the study's table on stdout unless `quiet`, the
/// warnings on stderr.
fn merge(dirs: &[std::path::PathBuf], out_dir: &Path, quiet: bool) -> ExitCode {
    let reporter = cli::Reporter::new(quiet);
    match merge_study(dirs, out_dir) {
        Ok(merged) => {
            for w in &merged.report.warnings {
                reporter.warn(w);
            }
            if !quiet {
                print!("{}", merged.report.to_study_markdown());
            }
            ExitCode::SUCCESS
        }
        Err(e @ (MergeError::Overwrite(_) | MergeError::NoShards)) => cli::fail_usage(&e),
        Err(e) => cli::fail(&e),
    }
}

/// Prints `report` as asked, the unmatched outputs and the gate's verdict.
fn finish(report: &Report, output: &OutputArgs, reporter: &cli::Reporter) -> ExitCode {
    if output.json {
        print!("{}", report.to_json());
    } else if output.csv {
        print!("{}", report.to_csv());
    } else if !output.quiet.quiet {
        print!("{}", report.to_markdown());
    }
    for w in &report.warnings {
        reporter.warn(w);
    }
    for u in &report.unmatched {
        reporter.warn(&format!(
            "unmatched: {} only in the {}: {}",
            u.label(),
            u.side,
            u.path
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
    let (args, given) = cli::parse::<Args>();
    let (reference, candidate) = match (&args.command, &args.reference, &args.candidate) {
        (Some(Command::Study(study_args)), _, _) => {
            let lists = check_lobe_lists(study_args.lobe, given("shininess"), given("roughness"));
            if let Err(e) = lists {
                cli::exit_usage(match e {
                    InvalidJob::ShininessForGgx => {
                        "--shininess applies to --lobe phong; --lobe ggx takes --roughness"
                    }
                    _ => "--roughness applies to --lobe ggx",
                })
            }
            return study(study_args);
        }
        (None, Some(r), Some(c)) => (r, c),
        _ => cli::exit_usage("give REFERENCE and CANDIDATE, or the study subcommand"),
    };
    if reference.is_dir() != candidate.is_dir() && candidate.exists() {
        cli::exit_usage(
            "REFERENCE and CANDIDATE must both be map files or both be prefilter folders",
        );
    }
    match run_pair(reference, candidate) {
        Ok(report) => finish(
            &report,
            &args.output,
            &cli::Reporter::new(args.output.quiet.quiet),
        ),
        Err(e) => cli::fail(&e),
    }
}
