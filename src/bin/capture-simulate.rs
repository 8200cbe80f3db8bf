//! `capture-simulate`: capture sets rendered from a known HDR probe, with
//! truth.json beside them, so every merge can be scored (see the README).

mod cli;

use clap::{Parser, ValueEnum};
use lightprobe::capture::camera::Camera;
use lightprobe::capture::simulate::{rings_path, spiral_path, Curve, SimOptions};
use lightprobe::pipeline::{read_response_file, run_simulate, CaptureJobError, SimulateJob};
use std::path::PathBuf;
use std::process::ExitCode;

/// Render a capture set (capture.json, frames/, imu.csv) from a known HDR
/// probe through a pinhole camera: supersampled pixels, an auto exposure
/// per orientation (the frame's mean luminance to 0.18 of the clip level)
/// or a bracket of multiples of it, a response curve, Gaussian noise,
/// 8-bit quantisation and clipping, and a noisy, drifting IMU log at 100
/// Hz. Writes truth.json ({"probe", "frames": [{"file", "q_wxyz"}]}) and
/// response_truth.json (the curve's inverse response) beside it.
#[derive(Parser, Debug)]
#[command(
    about = "Render a realistic capture set (frames, exposures, a noisy IMU log) from a known HDR probe, with its ground truth, for capture-merge",
    after_help = "Exit status: 0 ok, 1 error, 2 usage error."
)]
struct Args {
    /// The probe (.hdr, .exr; equirect 2:1 or cross 4:3).
    probe: PathBuf,

    /// The capture folder (created if missing).
    #[arg(short = 'o', long = "output", value_name = "DIR")]
    out_dir: PathBuf,

    /// rings: horizontal rings at elevations spaced for 20 % overlap plus
    /// both poles (36 orientations at the default camera); spiral: a
    /// golden-angle spiral from pole to pole.
    #[arg(long, value_enum, default_value = "rings")]
    path: PathArg,

    /// Orientations: for spiral, how many [default: as many as rings];
    /// for rings, only the first N of the path (a partial capture).
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u32).range(1..=10000))]
    orientations: Option<u32>,

    /// Horizontal field of view in degrees.
    #[arg(long, value_name = "DEG", default_value_t = 60.0, value_parser = parse_hfov)]
    hfov_deg: f64,

    /// Frame size WxH.
    #[arg(long, value_name = "WxH", default_value = "640x480", value_parser = parse_size)]
    frame_size: (usize, usize),

    /// auto (one frame per orientation) or bracket:M1,M2,... (one frame
    /// per multiple of the auto exposure at every orientation).
    #[arg(long, value_name = "auto|bracket:M,...", default_value = "auto", value_parser = parse_exposure)]
    exposure: Bracket,

    /// gamma2.2 (s = x^(1/2.2)), scurve (s = x^2.4 / (x^2.4 + 0.18^2.4)),
    /// or a response.json file whose curve is inverted.
    #[arg(long, value_name = "gamma2.2|scurve|FILE", default_value = "gamma2.2")]
    response: String,

    /// Standard deviation of Gaussian noise on the [0, 1] signal before
    /// 8-bit quantisation.
    #[arg(long, value_name = "SIGMA", default_value_t = 0.0, value_parser = parse_nonneg)]
    noise: f64,

    /// White IMU noise, degrees: every 100 Hz sample is turned by its own
    /// random rotation (three independent Gaussian components of standard
    /// deviation A / sqrt(3), so the angle's RMS is A), independent from
    /// sample to sample, as a raw orientation sensor's.
    #[arg(long, value_name = "A", default_value_t = 0.0, value_parser = parse_nonneg)]
    imu_noise_deg: f64,

    /// IMU drift at the end of the log, degrees: a ramp about one random
    /// axis from 0 at the start (a constant gyroscope bias integrated).
    #[arg(long, value_name = "B", default_value_t = 0.0, value_parser = parse_nonneg)]
    imu_drift_deg: f64,

    /// Frame format.
    #[arg(long, value_enum, default_value = "png")]
    format: FormatArg,

    /// Seed of the noise and IMU errors.
    #[arg(long, value_name = "S", default_value_t = 1)]
    seed: u64,

    #[command(flatten)]
    threads: cli::Threads,

    #[command(flatten)]
    quiet: cli::Quiet,

    /// Print truth.json on stdout.
    #[arg(long)]
    json: bool,
}

#[derive(Clone, Copy, Debug, PartialEq, ValueEnum)]
enum PathArg {
    Rings,
    Spiral,
}

#[derive(Clone, Copy, Debug, PartialEq, ValueEnum)]
enum FormatArg {
    Png,
    Jpg,
}

fn parse_hfov(text: &str) -> Result<f64, String> {
    match text.parse::<f64>() {
        Ok(h) if h > 1.0 && h < 170.0 => Ok(h),
        _ => Err(format!(
            "{text:?} is not a field of view between 1 and 170 degrees"
        )),
    }
}

fn parse_size(text: &str) -> Result<(usize, usize), String> {
    let bad = || format!("{text:?} is not WxH with sides from 8 to 8192");
    let (w, h) = text.split_once(['x', 'X']).ok_or_else(bad)?;
    let (w, h) = (
        w.parse::<usize>().map_err(|_| bad())?,
        h.parse::<usize>().map_err(|_| bad())?,
    );
    if (8..=8192).contains(&w) && (8..=8192).contains(&h) {
        Ok((w, h))
    } else {
        Err(bad())
    }
}

/// Multiples of the auto exposure.
#[derive(Clone, Debug)]
struct Bracket(Vec<f64>);

fn parse_exposure(text: &str) -> Result<Bracket, String> {
    if text == "auto" {
        return Ok(Bracket(vec![1.0]));
    }
    let list = text
        .strip_prefix("bracket:")
        .ok_or_else(|| format!("{text:?} is not auto or bracket:M1,M2,..."))?;
    let v: Vec<f64> = list
        .split(',')
        .map(|m| match m.trim().parse::<f64>() {
            Ok(x) if x.is_finite() && x > 0.0 => Ok(x),
            _ => Err(format!("{m:?} in {text:?} is not a positive multiple")),
        })
        .collect::<Result<_, _>>()?;
    Ok(Bracket(v))
}

fn parse_nonneg(text: &str) -> Result<f64, String> {
    match text.parse::<f64>() {
        Ok(x) if x.is_finite() && x >= 0.0 => Ok(x),
        _ => Err(format!("{text:?} is not a finite number of 0 or more")),
    }
}

fn main() -> ExitCode {
    let (args, _) = cli::parse::<Args>();
    if let Err(code) = args.threads.install() {
        return code;
    }
    let (w, h) = args.frame_size;
    let camera = Camera::from_hfov(w, h, args.hfov_deg);
    let curve = match args.response.as_str() {
        "gamma2.2" => Curve::Gamma22,
        "scurve" => Curve::SCurve,
        file => {
            let path = PathBuf::from(file);
            match read_response_file(&path) {
                Ok((r, _)) => Curve::Table(r),
                Err(e) => return cli::fail(&e),
            }
        }
    };
    let rings = rings_path(&camera);
    let path = match (args.path, args.orientations) {
        (PathArg::Rings, None) => rings,
        (PathArg::Rings, Some(n)) => rings.into_iter().take(n as usize).collect(),
        (PathArg::Spiral, n) => spiral_path(n.map_or(rings.len(), |n| n as usize)),
    };
    let job = SimulateJob {
        probe: args.probe.clone(),
        out_dir: args.out_dir.clone(),
        options: SimOptions {
            camera,
            path,
            bracket: args.exposure.0.clone(),
            curve,
            noise: args.noise,
            imu_noise_deg: args.imu_noise_deg,
            imu_drift_deg: args.imu_drift_deg,
            seed: args.seed,
        },
        format: match args.format {
            FormatArg::Png => "png".into(),
            FormatArg::Jpg => "jpg".into(),
        },
        response_file: (!matches!(args.response.as_str(), "gamma2.2" | "scurve"))
            .then(|| PathBuf::from(&args.response)),
    };
    let reporter = cli::Reporter::new(args.quiet.quiet);
    match run_simulate(&job, &reporter) {
        Ok(truth) => {
            if args.json {
                println!("{truth}");
            } else if !args.quiet.quiet {
                eprintln!(
                    "{}: {} frames from {} orientations",
                    args.out_dir.display(),
                    job.options.path.len() * job.options.bracket.len(),
                    job.options.path.len()
                );
            }
            ExitCode::SUCCESS
        }
        Err(CaptureJobError::Overwrite(o)) => cli::fail_usage(&o),
        Err(e) => cli::fail(&e),
    }
}
