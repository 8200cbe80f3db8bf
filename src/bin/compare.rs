//! `compare`: error reports of maps against references, and CI gates (see
//! the README and `compare --help`).

mod cli;
#[path = "cli/lobe.rs"]
mod lobe;

use clap::parser::ValueSource;
use clap::{Args as ClapArgs, CommandFactory, FromArgMatches, Parser, Subcommand, ValueEnum};
use lightprobe::compare::Report;
use lightprobe::pipeline::{
    check_gates, compare_dirs, compare_files, run_study, CompareError, Gates, JobReport, Shininess,
    StudyJob,
};
use lightprobe::prefilter::{Lobe, Method, ShOptions, ShWindow};
use lobe::LobeArg;
use std::path::{Path, PathBuf};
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
/// shininess (Phong) or roughness (GGX; never paired with a Phong output),
/// mip chains level by level; outputs found on one side only are listed on
/// stderr and in the JSON's "unmatched" and do not change the exit status
/// (a folder pair with no output in common is an error). compare study
/// INPUT... -o DIR times and compares every prefilter method against the
/// accurate one (see compare study --help).
#[derive(Parser, Debug)]
#[command(
    version,
    about,
    args_conflicts_with_subcommands = true,
    subcommand_negates_reqs = true,
    after_help = EXIT_CODES
)]
struct Args {
    #[command(subcommand)]
    command: Option<Command>,

    /// The reference: a map file, or a prefilter output folder.
    #[arg(required = true)]
    reference: Option<PathBuf>,

    /// The candidate: a map file, or a prefilter output folder (the same
    /// kind as REFERENCE).
    #[arg(required = true)]
    candidate: Option<PathBuf>,

    #[command(flatten)]
    output: OutputArgs,
}

const EXIT_CODES: &str = "Exit status: 0 ok, 1 error (unreadable or missing input, bad \
                          manifest), 2 usage error, 3 a gate (--max-rel-rmse, --max-abs) exceeded.";

/// Most SH bands accepted (10000 coefficients), as in prefilter.
const MAX_SH_BANDS: i64 = 100;

/// Largest output side accepted, as in prefilter.
const MAX_SIZE: usize = 16384;

#[derive(Subcommand, Debug)]
enum Command {
    /// Run the accurate method and every --methods on each probe and
    /// shininess (or, with --lobe ggx, roughness), time each (median of
    /// --repeat runs) and write report.md, report.csv, report.json and, in
    /// DIR/errors, a false-colour PNG of each method's relative error
    /// (0.01 % to 100 %, log scale, legend below) and contact_sheet.png
    /// (rows = methods, columns = shininess or roughness, each cell the
    /// tone-mapped map); the Markdown table is also printed.
    #[command(after_help = EXIT_CODES)]
    Study(StudyArgs),
}

#[derive(ClapArgs, Debug)]
struct StudyArgs {
    /// The probes (.hdr, .exr, .png, .jpg; equirect 2:1 or cross 4:3).
    #[arg(required = true)]
    inputs: Vec<PathBuf>,

    /// Output folder for report.md, report.csv and report.json (created if
    /// missing).
    #[arg(short = 'o', long = "output", value_name = "DIR")]
    out_dir: PathBuf,

    /// Methods compared with accurate, comma-separated (accurate adds its
    /// own row: error 0, speed-up 1).
    #[arg(
        long,
        value_enum,
        value_delimiter = ',',
        default_value = "mipmap,sh,accurate"
    )]
    methods: Vec<MethodArg>,

    /// With --lobe phong (the default): the Phong shininess of each
    /// reflection map, comma-separated, > 0.
    #[arg(long, value_delimiter = ',', value_parser = parse_shininess, default_value = "1,10,80,320,1000", allow_hyphen_values = true)]
    shininess: Vec<f64>,

    /// Lobe of the reflection maps, as in prefilter: phong (normalised
    /// Phong, --shininess) or ggx (split-sum GGX, --roughness).
    #[arg(long, value_enum, default_value_t = LobeArg::Phong)]
    lobe: LobeArg,

    /// With --lobe ggx: the perceptual roughness of each reflection map
    /// (alpha = roughness^2), comma-separated, each in [0, 1]. Roughness 0
    /// is a delta: every method returns the input resampled, so its rows
    /// show error 0 and time the resampling. GGX's long tails make the
    /// accurate reference sum nearly the whole sphere at every roughness
    /// (seconds per 128 x 64 output from a 1024 x 512 probe, see the
    /// README): keep --size modest.
    // Hyphen values: see --max-rel-rmse.
    #[arg(long, value_delimiter = ',', value_parser = lobe::parse_roughness, default_value = "0.25,0.5,1", allow_hyphen_values = true)]
    roughness: Vec<Shininess>,

    /// Output side N (equirect 2N x N). Default: each lobe's default size,
    /// as prefilter chooses it.
    #[arg(long, value_name = "N", value_parser = parse_size)]
    size: Option<usize>,

    /// SH bands B (l < B) of the sh method.
    #[arg(long, value_name = "B", default_value_t = 35, value_parser = clap::value_parser!(u16).range(1..=MAX_SH_BANDS))]
    sh_bands: u16,

    /// Timed runs per method and output; the median is reported.
    #[arg(long, value_name = "K", default_value_t = 3, value_parser = clap::value_parser!(u16).range(1..))]
    repeat: u16,

    /// Worker threads [default: one per core]; recorded in report.md.
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u16).range(1..))]
    threads: Option<u16>,

    #[command(flatten)]
    output: OutputArgs,
}

#[derive(Clone, Copy, Debug, PartialEq, ValueEnum)]
enum MethodArg {
    Accurate,
    Mipmap,
    Sh,
    Reduced,
    Auto,
}

impl From<MethodArg> for Method {
    fn from(arg: MethodArg) -> Method {
        match arg {
            MethodArg::Accurate => Method::Accurate,
            MethodArg::Mipmap => Method::Mipmap,
            MethodArg::Sh => Method::Sh,
            MethodArg::Reduced => Method::Reduced,
            MethodArg::Auto => Method::Auto,
        }
    }
}

fn parse_shininess(text: &str) -> Result<f64, String> {
    // `1e400` parses as infinity: saying it is not above 0 would puzzle.
    match text.trim().parse::<f64>() {
        Ok(s) if !s.is_finite() => Err(format!("{text:?} is not a finite shininess")),
        Ok(s) if s > 0.0 => Ok(s),
        _ => Err(format!("{text:?} is not a shininess above 0")),
    }
}

fn parse_size(text: &str) -> Result<usize, String> {
    match text.parse::<usize>() {
        Ok(n) if (1..=MAX_SIZE).contains(&n) => Ok(n),
        _ => Err(format!("{text:?} is not a size from 1 to {MAX_SIZE}")),
    }
}

/// How results are shown and gated.
#[derive(ClapArgs, Clone, Copy, Debug)]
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
    // Hyphen values let `-1` reach parse_limit and its message instead of
    // clap's "unexpected argument"; clap's own negative-number test would
    // still refuse `-1e-3`. One value per flag, so a flag after it is
    // still a flag.
    #[arg(long, value_name = "X", value_parser = parse_limit, allow_hyphen_values = true)]
    max_rel_rmse: Option<f64>,

    /// Exit with status 3 when any output's largest absolute error exceeds
    /// X [default: no gate].
    // Hyphen values: see --max-rel-rmse.
    #[arg(long, value_name = "X", value_parser = parse_limit, allow_hyphen_values = true)]
    max_abs: Option<f64>,

    /// Print nothing on stdout (gates and errors still go to stderr).
    #[arg(short, long, conflicts_with_all = ["json", "csv"])]
    quiet: bool,
}

fn parse_limit(text: &str) -> Result<f64, String> {
    match text.parse::<f64>() {
        Ok(x) if !x.is_finite() => Err(format!("{text:?} is not a finite limit")),
        Ok(x) if x >= 0.0 => Ok(x),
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
        LobeArg::Phong => args
            .shininess
            .iter()
            .map(|&shininess| Lobe::Phong { shininess })
            .collect(),
        LobeArg::Ggx => args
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

fn study_job(args: &StudyArgs) -> StudyJob {
    let mut methods: Vec<Method> = Vec::new();
    for m in &args.methods {
        if !methods.contains(&Method::from(*m)) {
            methods.push(Method::from(*m));
        }
    }
    StudyJob {
        inputs: args.inputs.clone(),
        out_dir: args.out_dir.clone(),
        methods,
        lobes: study_lobes(args),
        size: args.size,
        sh: ShOptions {
            bands: args.sh_bands.into(),
            window: ShWindow::None,
        },
        repeat: args.repeat.into(),
        threads: args
            .threads
            .map_or_else(rayon::current_num_threads, usize::from),
        command: std::env::args().collect::<Vec<_>>().join(" "),
    }
}

fn study(args: &StudyArgs) -> ExitCode {
    if let Some(n) = args.threads {
        if let Err(e) = rayon::ThreadPoolBuilder::new()
            .num_threads(n.into())
            .build_global()
        {
            return cli::fail(&e);
        }
    }
    let job = study_job(args);
    let reporter = cli::Reporter::new(args.output.quiet);
    match run_study(&job, &reporter) {
        Ok(report) => {
            if !(args.output.json || args.output.csv || args.output.quiet) {
                print!("{}", report.to_study_markdown());
                return finish(
                    &report,
                    &OutputArgs {
                        quiet: true,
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

/// Prints `report` as asked, the unmatched outputs and the gate's verdict.
fn finish(report: &Report, output: &OutputArgs, reporter: &cli::Reporter) -> ExitCode {
    if output.json {
        print!("{}", report.to_json());
    } else if output.csv {
        print!("{}", report.to_csv());
    } else if !output.quiet {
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
    // Args::parse in two steps, to keep the matches: only they tell a
    // typed --shininess or --roughness from its default.
    let mut matches = Args::command()
        .try_get_matches()
        .unwrap_or_else(|e| cli::exit_usage(e));
    let typed = |id: &str| {
        matches
            .subcommand_matches("study")
            .is_some_and(|m| m.value_source(id) == Some(ValueSource::CommandLine))
    };
    let (shininess_typed, roughness_typed) = (typed("shininess"), typed("roughness"));
    let args = Args::from_arg_matches_mut(&mut matches)
        .unwrap_or_else(|e| cli::exit_usage(e.format(&mut Args::command())));
    let (reference, candidate) = match (&args.command, &args.reference, &args.candidate) {
        (Some(Command::Study(study_args)), _, _) => {
            lobe::check_typed(study_args.lobe, shininess_typed, roughness_typed)
                .unwrap_or_else(|e| cli::exit_usage(e));
            return study(study_args);
        }
        (None, Some(r), Some(c)) => (r, c),
        _ => cli::exit_usage(usage(
            "give REFERENCE and CANDIDATE, or the study subcommand",
        )),
    };
    if reference.is_dir() != candidate.is_dir() && candidate.exists() {
        cli::exit_usage(usage(
            "REFERENCE and CANDIDATE must both be map files or both be prefilter folders",
        ));
    }
    match run_pair(reference, candidate) {
        Ok(report) => finish(
            &report,
            &args.output,
            &cli::Reporter::new(args.output.quiet),
        ),
        Err(e) => cli::fail(&e),
    }
}
