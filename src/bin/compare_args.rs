//! `compare`'s command line: its flags, their help and the range checks
//! of their values.

use crate::cli;
use clap::{Args as ClapArgs, Parser, Subcommand};
use lightprobe::compare::Shard;
use lightprobe::pipeline::{LobeKind, Typed};
use lightprobe::prefilter::Method;
use std::path::PathBuf;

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
    args_conflicts_with_subcommands = true,
    subcommand_negates_reqs = true,
    after_help = EXIT_CODES
)]
pub struct Args {
    #[command(subcommand)]
    pub command: Option<Command>,

    /// The reference: a map file, or a prefilter output folder.
    #[arg(required = true)]
    pub reference: Option<PathBuf>,

    /// The candidate: a map file, or a prefilter output folder (the same
    /// kind as REFERENCE).
    #[arg(required = true)]
    pub candidate: Option<PathBuf>,

    #[command(flatten)]
    pub output: OutputArgs,
}

const EXIT_CODES: &str = "Exit status: 0 ok, 1 error (unreadable or missing input, bad \
                          manifest), 2 usage error, 3 a gate (--max-rel-rmse, --max-abs) exceeded.";

/// Most SH bands accepted (10000 coefficients), as in prefilter.
const MAX_SH_BANDS: i64 = 100;

/// Largest output side accepted, as in prefilter.
const MAX_SIZE: usize = 16384;

#[derive(Subcommand, Debug)]
pub enum Command {
    /// Run the accurate method and every --methods on each probe and
    /// shininess (or, with --lobe ggx, roughness), time each (median of
    /// --repeat runs) and write report.md, report.csv, report.json and, in
    /// DIR/errors, a false-colour PNG of each method's relative error
    /// (0.01 % to 100 %, log scale, legend below) and contact_sheet.png
    /// (rows = methods, columns = shininess or roughness, each cell the
    /// tone-mapped map), and report.html, a self-contained page with the
    /// error and time plots (also in DIR/plots as SVG), the crossovers,
    /// the images and the table; the Markdown table is also printed.
    /// --shard K/N runs a K-th of the study for compare study merge.
    #[command(
        after_help = EXIT_CODES,
        args_conflicts_with_subcommands = true,
        subcommand_negates_reqs = true
    )]
    Study(StudyArgs),
}

#[derive(Subcommand, Debug)]
pub enum StudyAction {
    /// Re-draw DIR/report.md, DIR/report.html and DIR/plots from
    /// DIR/report.json (version 1 or 2) without running anything.
    #[command(after_help = EXIT_CODES)]
    Plot {
        /// A study's output folder.
        dir: PathBuf,
    },
    /// Merge the partial reports of a study's shards (compare study
    /// --shard K/N, each in its own folder) into one study in DIR, as one
    /// run would have written it. Refuses shards of different studies,
    /// a shard given twice and a missing shard; warns when the shards ran
    /// on different machines.
    #[command(after_help = EXIT_CODES)]
    Merge {
        /// The shards' output folders, each with its partial report.json.
        #[arg(required = true)]
        dirs: Vec<PathBuf>,

        /// Output folder of the merged study (created if missing).
        #[arg(short = 'o', long = "output", value_name = "DIR")]
        out_dir: PathBuf,

        #[command(flatten)]
        quiet: cli::Quiet,
    },
}

#[derive(ClapArgs, Debug)]
// --threads as in every tool, but its count shows in report.md.
#[command(mut_arg("threads", |a| a.help("Worker threads [default: one per core]; recorded in report.md")))]
pub struct StudyArgs {
    #[command(subcommand)]
    pub action: Option<StudyAction>,

    /// The probes (.hdr, .exr, .png, .jpg; equirect 2:1 or cross 4:3).
    #[arg(required = true)]
    pub inputs: Vec<PathBuf>,

    /// Output folder for report.md, report.csv, report.json and
    /// report.html (created if missing).
    #[arg(short = 'o', long = "output", value_name = "DIR", required = true)]
    pub out_dir: Option<PathBuf>,

    /// Run only the K-th of N shards of the study's (probe, shininess or
    /// roughness) cases, each with accurate and every method, split to
    /// balance expected time; writes a partial report.json (with the
    /// study's hash), errors/ and cells/ for compare study merge.
    #[arg(long, value_name = "K/N", value_parser = parse_shard)]
    pub shard: Option<Shard>,

    /// Methods compared with accurate, comma-separated (accurate adds its
    /// own row: error 0, speed-up 1).
    #[arg(
        long,
        value_enum,
        value_delimiter = ',',
        default_value = "mipmap,sh,accurate"
    )]
    pub methods: Vec<Method>,

    /// With --lobe phong (the default): the Phong shininess of each
    /// reflection map, comma-separated, > 0.
    #[arg(long, value_delimiter = ',', value_parser = parse_shininess, default_value = "1,10,80,320,1000", allow_hyphen_values = true)]
    pub shininess: Vec<f64>,

    /// Lobe of the reflection maps, as in prefilter: phong (normalised
    /// Phong, --shininess) or ggx (split-sum GGX, --roughness).
    #[arg(long, value_enum, default_value_t = LobeKind::Phong)]
    pub lobe: LobeKind,

    /// With --lobe ggx: the perceptual roughness of each reflection map
    /// (alpha = roughness^2), comma-separated, each in [0, 1]. Roughness 0
    /// is a delta: every method returns the input resampled, so its rows
    /// show error 0 and time the resampling. GGX's long tails make the
    /// accurate reference sum nearly the whole sphere at every roughness
    /// (seconds per 128 x 64 output from a 1024 x 512 probe, see the
    /// README): keep --size modest.
    // Hyphen values: see --max-rel-rmse.
    #[arg(long, value_delimiter = ',', value_parser = Typed::roughness, default_value = "0.25,0.5,1", allow_hyphen_values = true)]
    pub roughness: Vec<Typed>,

    /// Output side N (equirect 2N x N). Default: each lobe's default size,
    /// as prefilter chooses it.
    #[arg(long, value_name = "N", value_parser = parse_size)]
    pub size: Option<usize>,

    /// SH bands B (l < B) of the sh method.
    #[arg(long, value_name = "B", default_value_t = 35, value_parser = clap::value_parser!(u16).range(1..=MAX_SH_BANDS))]
    pub sh_bands: u16,

    /// Timed runs per method and output; the median is reported.
    #[arg(long, value_name = "K", default_value_t = 3, value_parser = clap::value_parser!(u16).range(1..))]
    pub repeat: u16,

    #[command(flatten)]
    pub threads: cli::Threads,

    #[command(flatten)]
    pub output: OutputArgs,
}

fn parse_shininess(text: &str) -> Result<f64, String> {
    // `1e400` parses as infinity: saying it is not above 0 would puzzle.
    match text.trim().parse::<f64>() {
        Ok(s) if !s.is_finite() => Err(format!("{text:?} is not a finite shininess")),
        Ok(s) if s > 0.0 => Ok(s),
        _ => Err(format!("{text:?} is not a shininess above 0")),
    }
}

fn parse_shard(text: &str) -> Result<Shard, String> {
    let bad = || format!("{text:?} is not a shard K/N (whole numbers, 1 <= K <= N)");
    let (k, n) = text.split_once('/').ok_or_else(bad)?;
    match (k.trim().parse::<usize>(), n.trim().parse::<usize>()) {
        (Ok(index), Ok(count)) if index >= 1 && index <= count => Ok(Shard { index, count }),
        _ => Err(bad()),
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
// The shared -q, --quiet, with compare's own meaning: the report is what
// it prints, so quiet is no report at all.
#[command(mut_arg("quiet", |a| a
    .help("Print nothing on stdout (gates and errors still go to stderr). Unlike the other \
           tools' --quiet (no progress bars, no summary), this one silences the report itself")
    .conflicts_with_all(["json", "csv"])))]
pub struct OutputArgs {
    /// Print the report as JSON on stdout (instead of a Markdown table):
    /// {"version": 1, "rows": [...], "unmatched": [...]}.
    #[arg(long, conflicts_with = "csv")]
    pub json: bool,

    /// Print the report as CSV on stdout (instead of a Markdown table).
    #[arg(long)]
    pub csv: bool,

    /// Exit with status 3 when any output's pooled relative RMSE exceeds X
    /// (0.01 = 1 %) [default: no gate].
    // Hyphen values let `-1` reach parse_limit and its message instead of
    // clap's "unexpected argument"; clap's own negative-number test would
    // still refuse `-1e-3`. One value per flag, so a flag after it is
    // still a flag.
    #[arg(long, value_name = "X", value_parser = parse_limit, allow_hyphen_values = true)]
    pub max_rel_rmse: Option<f64>,

    /// Exit with status 3 when any output's largest absolute error exceeds
    /// X [default: no gate].
    // Hyphen values: see --max-rel-rmse.
    #[arg(long, value_name = "X", value_parser = parse_limit, allow_hyphen_values = true)]
    pub max_abs: Option<f64>,

    #[command(flatten)]
    pub quiet: cli::Quiet,
}

fn parse_limit(text: &str) -> Result<f64, String> {
    match text.parse::<f64>() {
        Ok(x) if !x.is_finite() => Err(format!("{text:?} is not a finite limit")),
        Ok(x) if x >= 0.0 => Ok(x),
        _ => Err(format!("{text:?} is not a limit of 0 or more")),
    }
}
