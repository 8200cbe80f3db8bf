//! The capture-merge measurement suite of issue 20 (run it through
//! `scripts/capture_suite.sh`).
//!
//! For every probe, seed and case it simulates a capture with
//! `capture-simulate`, merges it with `capture-merge` (timed) and scores
//! the merge against the truth: the orientation errors of the IMU and of
//! the refined orientations, how far refinement moved the frames, and the
//! map error of issue 20 (log-luminance RMSE at 256 x 128 after one
//! global scale, over texels the merge saw). Each case is also merged
//! ideally, with the true orientations and response and no refinement
//! (see [`ideal_merge`]): its map error is the floor the frames themselves
//! set. One Markdown row per case on
//! stdout as it finishes, a summary at the end; `OUT/suite.md` and
//! `OUT/suite.json` hold the same. Exit status: 0 every row passed, 1 some
//! row failed, 2 usage error.
#![warn(missing_docs)]

use clap::Parser;
use glam::DQuat;
use lightprobe::envmap::{EnvMap, Grid};
use lightprobe::io::{read_frame, read_map, Limits, ReadOptions};
use lightprobe::sphere::equirect_row_solid_angle;
use serde_json::{json, Value};
use std::collections::BTreeMap;
use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::process::{Command, ExitCode};
use std::time::Instant;

/// Exit status of a usage error.
const EXIT_USAGE: u8 = 2;
/// The bracket of the issue: 4x, 1/8x and 1/256x the auto exposure.
const WIDE_BRACKET: &str = "bracket:4,0.125,0.00390625";
/// Width of the low-resolution grid of the map error (height half of it).
const LOW_W: usize = 256;
/// The probe folder left out: its large negative pixels make it no
/// reference.
const SKIPPED_FOLDER: &str = "pmndrs_512";
/// GNU time, for the merge's user and system CPU seconds.
const GNU_TIME: &str = "/usr/bin/time";

/// Run the capture-merge measurement suite of issue 20: simulate captures
/// of known probes, merge them and score the merges against the truth.
#[derive(Parser, Debug)]
#[command(
    about = "Run the capture-merge measurement suite of issue 20: simulate captures of known probes, merge them, score the merges against the truth",
    after_help = "Cases: noisy-{auto,bracket}-n{0,0.003,0.01} (IMU noise 0.5 deg, drift 3 deg, response recovered), exact-bracket-n{0,0.004} (exact IMU, merged with response_truth.json); issue 23: lens-brown-conrady (k1 0.1, k2 -0.2) and lens-vignetting (-0.3, 0, 0) on noisy-bracket-n0.003, each within 0.01 of its map error, and head6-fisheye180[-pose1] (a 180-degree fisheye on a panoramic head, 6 yaws, zenith and nadir, the wide bracket, poses exact or 1 degree off); issue 24 (on noisy-bracket-n0.003): phone-android-rotation-vector, phone-android-game-rotation-vector, phone-ios-attitude, phone-gyroscope (with an accelerometer; its IMU noise 0.5 taken as deg/s per sample), phone-gyroscope-mems (0.07 deg/s, a phone's), phone-rear-landscape-left, phone-exif6, sweep30-offset{0,30,60,200}ms (a 30 deg/s sweep whose frames are stamped that much early, the offset estimated with --time-offset auto, within 5 ms), sweep30-gyroscope-offset{0,30,60,200}ms (the same logged as gyroscope rates with an accelerometer) and sweep30-offset60ms-unestimated (the same left wrong: figures, no targets).\nExit status: 0 every row passed, 1 some row failed, 2 usage error."
)]
struct Args {
    /// Keep only the probes whose path contains one of these substrings.
    #[arg(long, value_name = "SUBSTR,...", value_delimiter = ',')]
    probes: Vec<String>,

    /// Seeds passed to capture-simulate.
    #[arg(
        long,
        value_name = "S,...",
        value_delimiter = ',',
        default_value = "1,2"
    )]
    seeds: Vec<u64>,

    /// Keep only these cases (by name, as in the table).
    #[arg(long, value_name = "NAME,...", value_delimiter = ',')]
    cases: Vec<String>,

    /// Frame size passed to capture-simulate [default: the simulator's,
    /// 640x480].
    #[arg(long, value_name = "WxH", value_parser = parse_size)]
    frame_size: Option<String>,

    /// Width of the merged map (a multiple of 256).
    #[arg(long, value_name = "W", default_value_t = 1024, value_parser = parse_width)]
    width: usize,

    /// Output folder, one folder per case inside it [default: a fresh
    /// folder under /tmp].
    #[arg(long, value_name = "DIR")]
    out: Option<PathBuf>,

    /// Keep each case's capture folder (by default it is deleted once the
    /// case is scored).
    #[arg(long)]
    keep: bool,

    /// Extra arguments appended to every capture-merge, split at
    /// whitespace (for experiments), e.g. --merge-args "--refine none";
    /// `{cap}` stands for the case's capture folder, e.g. --merge-args
    /// "--response {cap}/response_truth.json".
    #[arg(long, value_name = "ARGS", allow_hyphen_values = true)]
    merge_args: Option<String>,

    /// Folder holding capture-simulate and capture-merge [default: the
    /// target/release folder this driver was built into].
    #[arg(long, value_name = "DIR")]
    bin_dir: Option<PathBuf>,
}

fn parse_size(text: &str) -> Result<String, String> {
    let bad = || format!("{text:?} is not WxH with positive sides");
    let (w, h) = text.split_once(['x', 'X']).ok_or_else(bad)?;
    match (w.parse::<usize>(), h.parse::<usize>()) {
        (Ok(w), Ok(h)) if w > 0 && h > 0 => Ok(format!("{w}x{h}")),
        _ => Err(bad()),
    }
}

fn parse_width(text: &str) -> Result<usize, String> {
    match text.parse::<usize>() {
        Ok(w) if w > 0 && w % LOW_W == 0 => Ok(w),
        _ => Err(format!("{text:?} is not a positive multiple of {LOW_W}")),
    }
}

/// One configuration of simulator and merge.
#[derive(Clone, Debug)]
struct Case {
    /// Name in the table, e.g. `noisy-bracket-n0.003`.
    name: String,
    /// What it measures, and so its targets.
    kind: Kind,
    /// capture-simulate arguments (besides probe, output, seed, size).
    simulate: Vec<String>,
    /// capture-merge arguments of the case's own (before `--merge-args`).
    merge: Vec<String>,
}

/// The kinds of case and their targets ([`missed_targets`]).
#[derive(Clone, Debug, PartialEq)]
enum Kind {
    /// Noisy IMU, response recovered (issue 20).
    Noisy,
    /// Exact IMU, merged with the true response (issue 20).
    Exact,
    /// A lens effect on top of case `base` (issue 23): the map error must
    /// be within [`LENS_GAP`] of `base`'s on the same probe and seed.
    Lens {
        /// The same capture without the lens effect.
        base: String,
    },
    /// A panoramic head, no IMU (issue 23).
    Head,
    /// A phone's capture (issue 24): its log format, its orientation in
    /// the hand, its EXIF-turned frames, frames taken on the move.
    Phone {
        /// Whether its world's yaw is the log's own (a game rotation
        /// vector, Core Motion's arbitrary x, a gyroscope's start), so
        /// that only the aligned figures have targets.
        aligned: bool,
        /// The sweep's speed, degrees a second, when the merge estimates
        /// the clock offset, which must then come within
        /// [`CLOCK_TARGET_MS`] of the truth.
        clock: Option<f64>,
    },
    /// Figures without targets: what a case becomes without the step it
    /// needs (a clock offset left wrong).
    Reference,
}

/// How close an estimated clock offset must come to the truth, ms.
const CLOCK_TARGET_MS: f64 = 5.0;
/// The sweep rows' speed, degrees a second.
const SWEEP_DEG_S: f64 = 30.0;

/// How much worse a lens row's map error may be than its base's.
const LENS_GAP: f64 = 0.01;
/// Coverage every lens and head row must reach, percent.
const MIN_COVERAGE_PCT: f64 = 99.0;

/// Every case of issue 20, in table order.
fn all_cases() -> Vec<Case> {
    let strings = |v: &[&str]| v.iter().map(|s| s.to_string()).collect::<Vec<_>>();
    let mut cases = Vec::new();
    for noise in ["0", "0.003", "0.01"] {
        for (label, exposure) in [("auto", "auto"), ("bracket", WIDE_BRACKET)] {
            cases.push(Case {
                name: format!("noisy-{label}-n{noise}"),
                kind: Kind::Noisy,
                simulate: strings(&[
                    "--imu-noise-deg",
                    "0.5",
                    "--imu-drift-deg",
                    "3",
                    "--exposure",
                    exposure,
                    "--noise",
                    noise,
                ]),
                merge: Vec::new(),
            });
        }
    }
    for noise in ["0", "0.004"] {
        cases.push(Case {
            name: format!("exact-bracket-n{noise}"),
            kind: Kind::Exact,
            simulate: strings(&[
                "--imu-noise-deg",
                "0",
                "--imu-drift-deg",
                "0",
                "--exposure",
                WIDE_BRACKET,
                "--noise",
                noise,
            ]),
            merge: Vec::new(),
        });
    }
    // Issue 23: lens effects on the noisy bracketed capture at noise 0.003,
    // each against that capture without them.
    let base = "noisy-bracket-n0.003";
    let base_args = cases
        .iter()
        .find(|c| c.name == base)
        .map(|c| c.simulate.clone())
        .unwrap_or_default();
    for (name, extra) in [
        (
            "lens-brown-conrady",
            ["--lens", "brown-conrady:0.1,-0.2,0,0,0"],
        ),
        ("lens-vignetting", ["--vignetting", "-0.3,0,0"]),
    ] {
        let mut simulate = base_args.clone();
        simulate.extend(strings(&extra));
        cases.push(Case {
            name: name.to_string(),
            kind: Kind::Lens {
                base: base.to_string(),
            },
            simulate,
            merge: Vec::new(),
        });
    }
    for (name, pose_noise) in [("head6-fisheye180", "0"), ("head6-fisheye180-pose1", "1")] {
        cases.push(Case {
            name: name.to_string(),
            kind: Kind::Head,
            simulate: strings(&[
                "--rig",
                "head:6",
                "--lens",
                "fisheye:0,0,0,0",
                "--hfov-deg",
                "180",
                "--pose-noise-deg",
                pose_noise,
                "--exposure",
                WIDE_BRACKET,
                "--noise",
                "0.003",
            ]),
            merge: Vec::new(),
        });
    }
    // Issue 24: a phone's capture, each on the noisy bracketed capture at
    // noise 0.003.
    let phone = |name: &str, kind: Kind, extra: &[&str], merge: &[&str]| {
        let mut simulate = base_args.clone();
        simulate.extend(strings(extra));
        Case {
            name: name.to_string(),
            kind,
            simulate,
            merge: strings(merge),
        }
    };
    let plain = Kind::Phone {
        aligned: false,
        clock: None,
    };
    let yawed = Kind::Phone {
        aligned: true,
        clock: None,
    };
    cases.extend([
        phone(
            "phone-android-rotation-vector",
            plain.clone(),
            &["--imu-format", "android-rotation-vector"],
            &[],
        ),
        phone(
            "phone-android-game-rotation-vector",
            yawed.clone(),
            &["--imu-format", "android-game-rotation-vector"],
            &[],
        ),
        phone(
            "phone-ios-attitude",
            yawed,
            &["--imu-format", "ios-attitude"],
            &[],
        ),
        phone(
            "phone-gyroscope",
            plain.clone(),
            &["--imu-format", "gyroscope", "--accelerometer"],
            &[],
        ),
        // A phone's MEMS gyroscope: 0.07 degrees a second of white noise
        // per 100 Hz sample (a noise density of 0.007 deg/s/sqrt(Hz), as
        // Bosch's BMI160 datasheet gives it), where the row above takes
        // the orientation logs' 0.5 as degrees a second, seven times that.
        {
            let mut c = phone(
                "phone-gyroscope-mems",
                plain.clone(),
                &["--imu-format", "gyroscope", "--accelerometer"],
                &[],
            );
            if let Some(k) = c.simulate.iter().position(|a| a == "--imu-noise-deg") {
                c.simulate[k + 1] = "0.07".to_string();
            }
            c
        },
        phone(
            "phone-rear-landscape-left",
            plain.clone(),
            &[
                "--imu-format",
                "android-rotation-vector",
                "--camera-to-device",
                "rear-landscape-left",
            ],
            &[],
        ),
        phone("phone-exif6", plain, &["--exif-orientation", "6"], &[]),
    ]);
    let sweep = format!("sweep:{SWEEP_DEG_S}");
    for ms in [0, 30, 60, 200] {
        let s = format!("{}", ms as f64 / 1000.0);
        cases.push(phone(
            &format!("sweep30-offset{ms}ms"),
            Kind::Phone {
                aligned: false,
                clock: Some(SWEEP_DEG_S),
            },
            &["--motion", &sweep, "--time-offset", &s],
            &["--time-offset", "auto"],
        ));
        // The same sweep logged as a phone's gyroscope rates (with an
        // accelerometer), the log a phone app records raw.
        cases.push(phone(
            &format!("sweep30-gyroscope-offset{ms}ms"),
            Kind::Phone {
                aligned: false,
                clock: Some(SWEEP_DEG_S),
            },
            &[
                "--motion",
                &sweep,
                "--time-offset",
                &s,
                "--imu-format",
                "gyroscope",
                "--accelerometer",
            ],
            &["--time-offset", "auto"],
        ));
    }
    cases.push(phone(
        "sweep30-offset60ms-unestimated",
        Kind::Reference,
        &["--motion", &sweep, "--time-offset", "0.06"],
        &[],
    ));
    cases
}

/// A probe: its path (relative to the repository root) and its label in
/// the table (the file stem, with its folder when two stems collide).
#[derive(Clone, Debug)]
struct Probe {
    path: PathBuf,
    label: String,
}

fn is_map(path: &Path) -> bool {
    path.is_file()
        && path
            .extension()
            .and_then(|e| e.to_str())
            .is_some_and(|e| e.eq_ignore_ascii_case("hdr") || e.eq_ignore_ascii_case("exr"))
}

/// The `.hdr` and `.exr` files directly in `dir`, sorted.
fn maps_in(dir: &Path) -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(dir)
        .map(|rd| rd.filter_map(|e| e.ok().map(|e| e.path())).collect())
        .unwrap_or_default();
    v.retain(|p| is_map(p));
    v.sort();
    v
}

/// `samples/` and `../shared/data/probes/*/` (less [`SKIPPED_FOLDER`]),
/// relative to the current folder (the repository root). Notes a missing
/// shared folder in `notes`.
fn find_probes(notes: &mut Vec<String>) -> Vec<Probe> {
    let mut paths = maps_in(Path::new("samples"));
    let shared = Path::new("../shared/data/probes");
    if shared.is_dir() {
        let mut dirs: Vec<PathBuf> = std::fs::read_dir(shared)
            .map(|rd| rd.filter_map(|e| e.ok().map(|e| e.path())).collect())
            .unwrap_or_default();
        dirs.retain(|d| d.is_dir() && d.file_name().is_some_and(|n| n != SKIPPED_FOLDER));
        dirs.sort();
        for d in dirs {
            paths.extend(maps_in(&d));
        }
    } else {
        notes.push(format!(
            "{} is absent: probes from samples/ only.",
            shared.display()
        ));
    }
    // A byte-identical copy (samples/venice_sunset_1k.hdr is polyhaven's)
    // adds rows, not information.
    let mut unique: Vec<(PathBuf, Vec<u8>)> = Vec::new();
    for p in paths {
        let bytes = std::fs::read(&p).unwrap_or_default();
        match unique.iter().find(|(_, b)| *b == bytes) {
            Some((first, _)) => notes.push(format!(
                "{} is a copy of {}: left out.",
                p.display(),
                first.display()
            )),
            None => unique.push((p, bytes)),
        }
    }
    let paths: Vec<PathBuf> = unique.into_iter().map(|(p, _)| p).collect();
    let stem = |p: &Path| {
        p.file_stem()
            .unwrap_or_default()
            .to_string_lossy()
            .into_owned()
    };
    let mut count: BTreeMap<String, usize> = BTreeMap::new();
    for p in &paths {
        *count.entry(stem(p)).or_default() += 1;
    }
    paths
        .into_iter()
        .map(|p| {
            let s = stem(&p);
            let label = if count[&s] > 1 {
                let folder = p.parent().and_then(|d| d.file_name()).unwrap_or_default();
                format!("{}/{s}", folder.to_string_lossy())
            } else {
                s
            };
            Probe { path: p, label }
        })
        .collect()
}

/// A command line as a shell would take it.
fn shell_line(program: &Path, args: &[String]) -> String {
    let quote = |s: &str| {
        let plain = !s.is_empty()
            && s.chars()
                .all(|c| c.is_ascii_alphanumeric() || "_./:,=+-@%".contains(c));
        if plain {
            s.to_string()
        } else {
            format!("'{}'", s.replace('\'', r"'\''"))
        }
    };
    std::iter::once(program.to_string_lossy().as_ref())
        .chain(args.iter().map(String::as_str))
        .map(quote)
        .collect::<Vec<_>>()
        .join(" ")
}

/// What a child process did.
struct Run {
    /// Exit status 0.
    ok: bool,
    /// Why not, when not: the tool, its exit status and its stderr's first
    /// non-empty line.
    failure: String,
    /// Its stderr.
    stderr: String,
    /// Wall seconds.
    wall_s: f64,
    /// User plus system CPU seconds, under GNU time.
    cpu_s: Option<f64>,
}

/// Runs `program args`, under GNU time writing to `time_file` when given.
fn run_tool(program: &Path, args: &[String], time_file: Option<&Path>) -> Run {
    let name = program
        .file_name()
        .unwrap_or_default()
        .to_string_lossy()
        .into_owned();
    let mut cmd = match time_file {
        Some(f) => {
            let mut c = Command::new(GNU_TIME);
            c.args(["-f", "%U %S", "-o"]).arg(f).arg(program);
            c
        }
        None => Command::new(program),
    };
    cmd.args(args);
    let start = Instant::now();
    let out = cmd.output();
    let wall_s = start.elapsed().as_secs_f64();
    match out {
        Err(e) => Run {
            ok: false,
            failure: format!("{name} did not start: {e}"),
            stderr: String::new(),
            wall_s,
            cpu_s: None,
        },
        Ok(out) => {
            let stderr = String::from_utf8_lossy(&out.stderr).into_owned();
            let cpu_s = time_file.and_then(|f| {
                let text = std::fs::read_to_string(f).ok()?;
                let last = text.lines().rev().find(|l| !l.trim().is_empty())?;
                let v: Vec<f64> = last
                    .split_whitespace()
                    .map(str::parse)
                    .collect::<Result<_, _>>()
                    .ok()?;
                (v.len() == 2).then(|| v[0] + v[1])
            });
            let first = stderr
                .lines()
                .map(str::trim)
                .find(|l| !l.is_empty())
                .unwrap_or("(no stderr)");
            let status = match out.status.code() {
                Some(c) => format!("exit {c}"),
                None => "killed by a signal".to_string(),
            };
            Run {
                ok: out.status.success(),
                failure: format!("{name} {status}: {first}"),
                stderr,
                wall_s,
                cpu_s,
            }
        }
    }
}

/// True when GNU time runs here with `-f` and `-o`.
fn gnu_time_works() -> bool {
    Path::new(GNU_TIME).is_file()
        && Command::new(GNU_TIME)
            .args(["-f", "%U %S", "-o", "/dev/null", "true"])
            .output()
            .is_ok_and(|o| o.status.success())
}

// ---------------------------------------------------------------- scoring

fn read_json(path: &Path) -> Result<Value, String> {
    let text =
        std::fs::read_to_string(path).map_err(|e| format!("reading {}: {e}", path.display()))?;
    serde_json::from_str(&text).map_err(|e| format!("parsing {}: {e}", path.display()))
}

/// A unit quaternion `[w, x, y, z]` from JSON.
fn quat(v: &Value, what: &str) -> Result<[f64; 4], String> {
    let a = v
        .as_array()
        .filter(|a| a.len() == 4)
        .ok_or_else(|| format!("{what} is not [w, x, y, z]"))?;
    let mut q = [0.0; 4];
    for (o, x) in q.iter_mut().zip(a) {
        *o = x.as_f64().ok_or_else(|| format!("{what} is not numeric"))?;
    }
    let n = q.iter().map(|x| x * x).sum::<f64>().sqrt();
    if !(n.is_finite() && n > 0.0) {
        return Err(format!("{what} has no length"));
    }
    Ok(q.map(|x| x / n))
}

/// Degrees of the rotation `a b^-1`: `2 acos(|a . b|)`.
fn angle_deg(a: [f64; 4], b: [f64; 4]) -> f64 {
    let d: f64 = a.iter().zip(&b).map(|(x, y)| x * y).sum();
    (2.0 * d.abs().min(1.0).acos()).to_degrees()
}

/// Median (mean of the middle two for an even count); NaN when empty.
fn median(v: &[f64]) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    let mut s = v.to_vec();
    s.sort_by(f64::total_cmp);
    let n = s.len();
    if n % 2 == 1 {
        s[n / 2]
    } else {
        0.5 * (s[n / 2 - 1] + s[n / 2])
    }
}

fn max(v: &[f64]) -> f64 {
    v.iter().copied().fold(f64::NAN, f64::max)
}

/// The probe on an equirect grid whose width is a multiple of [`LOW_W`]:
/// itself, or else its bilinear lookups on 1024 x 512.
fn reference(probe: EnvMap) -> EnvMap {
    match probe.grid() {
        Grid::Equirect { width, .. } if width % LOW_W == 0 => probe,
        _ => EnvMap::from_fn(Grid::equirect(512), |d| probe.sample(d)),
    }
}

/// Box-downsamples an equirect map whose width is a multiple of `w` to `w
/// x w/2`, each texel's solid angle weighting its high-resolution texels.
fn box_down(map: &EnvMap, w: usize) -> Result<Vec<[f64; 3]>, String> {
    let Grid::Equirect {
        width: mw,
        height: mh,
    } = map.grid()
    else {
        return Err("the map is not equirect".to_string());
    };
    if mw % w != 0 {
        return Err(format!("map width {mw} is not a multiple of {w}"));
    }
    let (f, h) = (mw / w, w / 2);
    let mut out = vec![[0.0; 3]; w * h];
    let mut wsum = vec![0.0; w * h];
    for j in 0..mh {
        let dw = equirect_row_solid_angle(j, mw, mh);
        for i in 0..mw {
            let k = (j / f) * w + i / f;
            let t = map.texels()[j * mw + i];
            for c in 0..3 {
                out[k][c] += dw * f64::from(t[c]);
            }
            wsum[k] += dw;
        }
    }
    for (o, s) in out.iter_mut().zip(wsum) {
        *o = o.map(|v| v / s);
    }
    Ok(out)
}

/// Rec. 709 luminance.
fn lum(c: [f64; 3]) -> f64 {
    0.2126 * c[0] + 0.7152 * c[1] + 0.0722 * c[2]
}

/// `ln` of the luminance, clamped below at 1e-30.
fn ln_lum(c: [f64; 3]) -> f64 {
    lum(c).max(1e-30).ln()
}

/// The issue's map error (as `map_error` in tests/accuracy/capture/mod.rs): merged
/// map and probe (`probe_low`, already box-downsampled) at 256 x 128; over
/// the texels whose every full-resolution texel the coverage PNG shows
/// seen (red channel non-zero) and whose probe luminance is positive, one
/// global scale `s` is fitted as the
/// solid-angle weighted median of `ln Y_probe - ln Y_merged`, and the error
/// is the solid-angle weighted RMSE of `ln Y_merged + s - ln Y_probe`.
/// Returns (RMSE, scale).
fn map_error(merged: &Path, coverage: &Path, probe_low: &[[f64; 3]]) -> Result<(f64, f64), String> {
    let (m, cov) = read_merge(merged, coverage)?;
    map_error_of(&m, &cov, probe_low)
}

/// The merged map and its coverage image.
fn read_merge(merged: &Path, coverage: &Path) -> Result<(EnvMap, lightprobe::io::Frame8), String> {
    let m = read_map(merged, &ReadOptions::default())
        .map_err(|e| format!("reading {}: {e}", merged.display()))?;
    let cov = read_frame(coverage, &Limits::default())
        .map_err(|e| format!("reading {}: {e}", coverage.display()))?;
    Ok((m, cov))
}

/// [`map_error`] of a map and coverage in memory.
fn map_error_of(
    m: &EnvMap,
    cov: &lightprobe::io::Frame8,
    probe_low: &[[f64; 3]],
) -> Result<(f64, f64), String> {
    let (w, h) = (LOW_W, LOW_W / 2);
    let a = box_down(m, w)?;
    let (mw, mh) = (m.grid().row_len(), m.grid().rows());
    if (cov.width, cov.height) != (mw, mh) {
        return Err(format!(
            "coverage is {}x{}, the map {mw}x{mh}",
            cov.width, cov.height
        ));
    }
    let f = cov.width / w;
    let mut seen = vec![true; w * h];
    for y in 0..cov.height {
        for x in 0..cov.width {
            if cov.codes[3 * (y * cov.width + x)] == 0 {
                seen[(y / f) * w + x / f] = false;
            }
        }
    }
    let mut diffs: Vec<(f64, f64)> = Vec::new();
    for j in 0..h {
        let dw = equirect_row_solid_angle(j, w, h);
        for i in 0..w {
            let k = j * w + i;
            // A probe texel that is black (or negative) has no log
            // luminance to compare: the probulator probes are black
            // outside their mirror ball's circle.
            if seen[k] && lum(probe_low[k]) > 0.0 {
                diffs.push((ln_lum(probe_low[k]) - ln_lum(a[k]), dw));
            }
        }
    }
    if diffs.is_empty() {
        return Err("no 256 x 128 texel is wholly seen".to_string());
    }
    let mut sorted = diffs.clone();
    sorted.sort_by(|x, y| x.0.total_cmp(&y.0));
    let total: f64 = sorted.iter().map(|d| d.1).sum();
    let mut acc = 0.0;
    let mut scale = sorted[0].0;
    for d in &sorted {
        acc += d.1;
        if acc >= total / 2.0 {
            scale = d.0;
            break;
        }
    }
    let se: f64 = diffs.iter().map(|d| d.1 * (d.0 - scale).powi(2)).sum();
    Ok(((se / total).sqrt(), scale))
}

/// What one case measured.
#[derive(Clone, Debug, Default)]
struct Metrics {
    frames: usize,
    refined: usize,
    imu_median_deg: f64,
    imu_max_deg: f64,
    refined_median_deg: f64,
    refined_max_deg: f64,
    worse_deg: f64,
    moved_deg: f64,
    moved_px: f64,
    map_error: f64,
    map_scale: f64,
    /// The map error of the ideal merge ([`ideal_merge`]); `None` when it
    /// failed.
    ideal_map_error: Option<f64>,
    saturated_pct: f64,
    coverage_pct: f64,
    /// The refined orientations' median error after the one rotation that
    /// best aligns them with the truth ([`aligning_rotation`]).
    aligned_median_deg: f64,
    /// A head row's map error when its frames are merged at their refined
    /// orientations turned by that rotation ([`aligned_merge`]): a head
    /// capture's world is the mean of its stated poses, which images
    /// cannot correct. NaN for the other rows.
    aligned_map_error: f64,
    /// The clock offset the merge placed the frames at less the truth's,
    /// ms (NaN when the truth has none).
    clock_error_ms: f64,
}

/// The rotation `g` that best turns the refined orientations onto the true
/// ones (`g q_refined ~ q_true`): the chordal mean of `q_true
/// q_refined^-1`, signs made to agree with the first.
fn aligning_rotation(pairs: &[(DQuat, DQuat)]) -> DQuat {
    let first = glam::DVec4::from(pairs[0].1 * pairs[0].0.inverse());
    let mut sum = glam::DVec4::ZERO;
    for &(r, t) in pairs {
        let v = glam::DVec4::from(t * r.inverse());
        sum += if v.dot(first) < 0.0 { -v } else { v };
    }
    DQuat::from_vec4(sum).normalize()
}

/// Scores the merge in `case_dir` (capture in `case_dir/cap`).
fn score(case_dir: &Path, probe_low: &[[f64; 3]]) -> Result<Metrics, String> {
    let cap = case_dir.join("cap");
    let truth = read_json(&cap.join("truth.json"))?;
    let report = read_json(&case_dir.join("report.json"))?;
    let capture = read_json(&cap.join("capture.json"))?;
    let t_frames = truth["frames"]
        .as_array()
        .ok_or("truth.json has no frames")?;
    let r_frames = report["frames"]
        .as_array()
        .ok_or("report.json has no frames")?;
    if t_frames.len() != r_frames.len() || t_frames.is_empty() {
        return Err(format!(
            "truth.json has {} frames, report.json {}",
            t_frames.len(),
            r_frames.len()
        ));
    }
    let camera = &capture["camera"];
    let width = camera["width"]
        .as_f64()
        .ok_or("capture.json has no camera.width")?;
    let circle = camera["distortion"]["circle_radius_px"].as_f64();
    let deg_per_px = match (camera["hfov_deg"].as_f64(), camera["fx"].as_f64()) {
        (Some(hfov), _) => hfov / width,
        (None, Some(fx)) => (1.0 / fx).to_degrees(),
        // A fisheye: its field over the circle's diameter (exact for an
        // equidistant lens, the centre's scale otherwise).
        (None, None) => match (camera["fov_deg"].as_f64(), circle) {
            (Some(fov), Some(r)) => fov / (2.0 * r),
            _ => return Err("capture.json has no camera.hfov_deg, fx or fov_deg".to_string()),
        },
    };
    let (mut imu, mut refd, mut worse, mut moved) = (vec![], vec![], vec![], vec![]);
    let mut pairs = Vec::new();
    let mut refined = 0;
    for (k, (t, r)) in t_frames.iter().zip(r_frames).enumerate() {
        let qt = quat(&t["q_wxyz"], &format!("truth frame {k} q_wxyz"))?;
        let qi = quat(&r["q_imu"], &format!("report frame {k} q_imu"))?;
        let qr = quat(&r["q_refined"], &format!("report frame {k} q_refined"))?;
        let (ei, er) = (angle_deg(qi, qt), angle_deg(qr, qt));
        let q = |v: [f64; 4]| DQuat::from_xyzw(v[1], v[2], v[3], v[0]);
        pairs.push((q(qr), q(qt)));
        imu.push(ei);
        refd.push(er);
        worse.push(er - ei);
        moved.push(angle_deg(qr, qi));
        if r["refined"].as_bool() == Some(true) {
            refined += 1;
        }
    }
    let (merged, cov) = read_merge(&case_dir.join("env.exr"), &case_dir.join("coverage.png"))?;
    let (map_error, map_scale) = map_error_of(&merged, &cov, probe_low)?;
    let g = aligning_rotation(&pairs);
    let aligned: Vec<f64> = pairs
        .iter()
        .map(|&(r, t)| (2.0 * (g * r).dot(t).abs().min(1.0).acos()).to_degrees())
        .collect();
    let moved_deg = max(&moved);
    Ok(Metrics {
        frames: t_frames.len(),
        refined,
        imu_median_deg: median(&imu),
        imu_max_deg: max(&imu),
        refined_median_deg: median(&refd),
        refined_max_deg: max(&refd),
        worse_deg: max(&worse),
        moved_deg,
        moved_px: moved_deg / deg_per_px,
        map_error,
        map_scale,
        ideal_map_error: None,
        saturated_pct: 100.0 * report["saturated"].as_f64().unwrap_or(f64::NAN),
        coverage_pct: 100.0 * report["coverage"].as_f64().unwrap_or(f64::NAN),
        aligned_median_deg: median(&aligned),
        aligned_map_error: f64::NAN,
        clock_error_ms: match (
            report["time_offset_s"].as_f64(),
            truth["time_offset_s"].as_f64(),
        ) {
            (Some(used), Some(truth)) => 1000.0 * (used - truth),
            _ => f64::NAN,
        },
    })
}

/// A target missed.
#[derive(Clone, Debug)]
struct Miss {
    /// What was missed, as a phrase.
    text: String,
    /// The map-error target, which the ideal merge misses too.
    ideal_misses_too: bool,
}

/// The map-error target: 0.06 for the exact and head cases, 0.1 for the
/// noisy and lens ones.
fn map_error_target(kind: &Kind) -> f64 {
    match kind {
        Kind::Exact | Kind::Head => 0.06,
        Kind::Noisy | Kind::Lens { .. } | Kind::Phone { .. } | Kind::Reference => 0.1,
    }
}

/// The issue's targets the metrics miss. A missed map-error target says
/// so when the ideal merge misses it too. (A lens row's gap to its base is
/// checked once both have run: [`lens_gap_miss`].)
fn missed_targets(m: &Metrics, kind: &Kind) -> Vec<Miss> {
    let target = map_error_target(kind);
    // NaN misses too.
    let misses = |e: f64| e >= target || e.is_nan();
    let map_miss = misses(m.map_error).then(|| {
        let ideal_too = m.ideal_map_error.filter(|&e| misses(e));
        let mut text = format!("map error {:.4} >= {target}", m.map_error);
        if let Some(e) = ideal_too {
            text.push_str(&format!(" (the ideal merge misses it too: {e:.4})"));
        }
        Miss {
            text,
            ideal_misses_too: ideal_too.is_some(),
        }
    });
    let check = |ok: bool, text: String| {
        (!ok).then_some(Miss {
            text,
            ideal_misses_too: false,
        })
    };
    // On a sweep whose clock was estimated, a miss says how far the
    // estimate's error turns the whole capture (a steady turn's frames
    // placed `e` seconds off all shift along the turn by its speed times
    // `e`, which the images cannot see), beside the aligned median.
    let refined = |sweep_deg_s: Option<f64>| {
        let mut text = format!("refined median {:.3} deg >= 0.15", m.refined_median_deg);
        if let Some(speed) = sweep_deg_s.filter(|_| !m.clock_error_ms.is_nan()) {
            text.push_str(&format!(
                " (aligned median {:.3}: the clock estimate, {:+.1} ms off, turns the sweep by about {:.3} deg)",
                m.aligned_median_deg,
                m.clock_error_ms,
                speed * m.clock_error_ms.abs() / 1000.0
            ));
        }
        check(m.refined_median_deg < 0.15, text)
    };
    let coverage = || {
        check(
            m.coverage_pct >= MIN_COVERAGE_PCT,
            format!("coverage {:.2} % < {MIN_COVERAGE_PCT}", m.coverage_pct),
        )
    };
    // The aligned map error and median (a world the images cannot fix).
    let aligned_misses = || {
        vec![
            misses(m.aligned_map_error).then(|| {
                let ideal_too = m.ideal_map_error.filter(|&e| misses(e));
                let mut text = format!("aligned map error {:.4} >= {target}", m.aligned_map_error);
                if let Some(e) = ideal_too {
                    text.push_str(&format!(" (the ideal merge misses it too: {e:.4})"));
                }
                Miss {
                    text,
                    ideal_misses_too: ideal_too.is_some(),
                }
            }),
            check(
                m.aligned_median_deg < 0.15,
                format!("aligned median {:.3} deg >= 0.15", m.aligned_median_deg),
            ),
        ]
    };
    let misses = match kind {
        Kind::Exact => vec![
            map_miss,
            check(
                m.moved_px <= 0.2,
                format!("moved {:.2} px > 0.2", m.moved_px),
            ),
        ],
        Kind::Noisy => vec![
            refined(None),
            check(
                m.worse_deg <= 0.5,
                format!("worse {:.3} deg > 0.5", m.worse_deg),
            ),
            map_miss,
        ],
        Kind::Lens { .. } => vec![
            refined(None),
            check(
                m.worse_deg <= 0.5,
                format!("worse {:.3} deg > 0.5", m.worse_deg),
            ),
            map_miss,
            coverage(),
        ],
        Kind::Phone { aligned, clock } => {
            let mut v = if *aligned {
                aligned_misses()
            } else {
                vec![refined(*clock), map_miss]
            };
            if clock.is_some() {
                v.push(check(
                    m.clock_error_ms.abs() <= CLOCK_TARGET_MS,
                    format!(
                        "clock offset {:.1} ms from the truth (target {CLOCK_TARGET_MS})",
                        m.clock_error_ms
                    ),
                ));
            }
            v.push(coverage());
            v
        }
        Kind::Reference => Vec::new(),
        // A head's world is the mean of its stated poses: images fix the
        // frames only relative to each other, so there is no orientation
        // target (the table shows the errors).
        Kind::Head => {
            let mut v = aligned_misses();
            v.push(coverage());
            v
        }
    };
    misses.into_iter().flatten().collect()
}

/// A lens row's miss when its map error is more than [`LENS_GAP`] above
/// its base row's (same probe and seed), or when the base has no map error.
fn lens_gap_miss(row: &Row, base: Option<&Row>) -> Option<Miss> {
    let m = row.metrics.as_ref()?;
    let base_error = base.and_then(|b| b.metrics.as_ref()).map(|b| b.map_error);
    let text = match base_error {
        None => "no base row to compare the map error with".to_string(),
        Some(e) if m.map_error - e > LENS_GAP || m.map_error.is_nan() => format!(
            "map error {:.4} is {:.4} above its base's {e:.4} (> {LENS_GAP})",
            m.map_error,
            m.map_error - e
        ),
        Some(_) => return None,
    };
    Some(Miss {
        text,
        ideal_misses_too: false,
    })
}

// ----------------------------------------------------------------- output

/// One row of the table.
#[derive(Clone, Debug)]
struct Row {
    probe: String,
    probe_path: String,
    case: String,
    seed: u64,
    metrics: Option<Metrics>,
    simulate_s: Option<f64>,
    merge_s: Option<f64>,
    merge_cpu_s: Option<f64>,
    /// Targets missed.
    failures: Vec<Miss>,
    /// A tool or the scoring failed.
    error: Option<String>,
    /// Why the ideal merge gave no map error, when it did not (the row is
    /// not failed for it).
    ideal_error: Option<String>,
    case_dir: String,
    simulate_cmd: String,
    merge_cmd: String,
    ideal_merge_cmd: String,
}

impl Row {
    fn passed(&self) -> bool {
        self.error.is_none() && self.failures.is_empty()
    }

    /// Failed, but only targets that the ideal merge misses too.
    fn fails_only_where_ideal_does(&self) -> bool {
        self.error.is_none()
            && !self.failures.is_empty()
            && self.failures.iter().all(|f| f.ideal_misses_too)
    }

    fn failure_texts(&self) -> Vec<String> {
        self.failures.iter().map(|f| f.text.clone()).collect()
    }

    fn to_json(&self) -> Value {
        let m = self.metrics.as_ref();
        let f = |g: fn(&Metrics) -> f64| m.map(g);
        json!({
            "probe": self.probe,
            "probe_path": self.probe_path,
            "case": self.case,
            "seed": self.seed,
            "frames": m.map(|m| m.frames),
            "refined": m.map(|m| m.refined),
            "imu_median_deg": f(|m| m.imu_median_deg),
            "imu_max_deg": f(|m| m.imu_max_deg),
            "refined_median_deg": f(|m| m.refined_median_deg),
            "refined_max_deg": f(|m| m.refined_max_deg),
            "worse_deg": f(|m| m.worse_deg),
            "moved_deg": f(|m| m.moved_deg),
            "moved_px": f(|m| m.moved_px),
            "map_error": f(|m| m.map_error),
            "map_scale": f(|m| m.map_scale),
            "ideal_map_error": m.and_then(|m| m.ideal_map_error),
            "aligned_median_deg": f(|m| m.aligned_median_deg),
            "aligned_map_error": m.map(|m| m.aligned_map_error).filter(|e| !e.is_nan()),
            "clock_error_ms": m.map(|m| m.clock_error_ms).filter(|e| !e.is_nan()),
            "saturated_pct": f(|m| m.saturated_pct),
            "coverage_pct": f(|m| m.coverage_pct),
            "simulate_s": self.simulate_s,
            "merge_s": self.merge_s,
            "merge_cpu_s": self.merge_cpu_s,
            "passed": self.passed(),
            "failed_targets": self.failure_texts(),
            "error": self.error,
            "ideal_error": self.ideal_error,
            "case_dir": self.case_dir,
            "simulate_cmd": self.simulate_cmd,
            "merge_cmd": self.merge_cmd,
            "ideal_merge_cmd": self.ideal_merge_cmd,
        })
    }

    fn markdown(&self) -> String {
        let opt = |v: Option<f64>, p: usize| v.map_or("-".to_string(), |x| format!("{x:.p$}"));
        let mut result = match (&self.error, self.failures.is_empty()) {
            (Some(e), _) => format!("FAIL: {e}"),
            (None, true) => "pass".to_string(),
            (None, false) => format!("FAIL: {}", self.failure_texts().join("; ")),
        };
        if let Some(e) = &self.ideal_error {
            result.push_str(&format!(" (no ideal merge: {e})"));
        }
        let mut cells = vec![self.probe.clone(), self.case.clone(), self.seed.to_string()];
        match &self.metrics {
            Some(m) => cells.extend([
                m.frames.to_string(),
                m.refined.to_string(),
                format!("{:.3}", m.imu_median_deg),
                format!("{:.3}", m.imu_max_deg),
                format!("{:.3}", m.refined_median_deg),
                format!("{:.3}", m.refined_max_deg),
                format!("{:.3}", m.worse_deg),
                format!("{:.3}", m.moved_deg),
                format!("{:.2}", m.moved_px),
                format!("{:.4}", m.map_error),
                opt(m.ideal_map_error, 4),
                format!("{:.3}", m.aligned_median_deg),
                if m.aligned_map_error.is_nan() {
                    "-".to_string()
                } else {
                    format!("{:.4}", m.aligned_map_error)
                },
                if m.clock_error_ms.is_nan() {
                    "-".to_string()
                } else {
                    format!("{:.1}", m.clock_error_ms)
                },
                format!("{:.3}", m.saturated_pct),
            ]),
            None => cells.extend(std::iter::repeat_n("-".to_string(), 15)),
        }
        cells.extend([opt(self.merge_s, 1), opt(self.merge_cpu_s, 1), result]);
        let cells: Vec<String> = cells
            .into_iter()
            .map(|c| c.replace('|', r"\|").replace('\n', " "))
            .collect();
        format!("| {} |", cells.join(" | "))
    }
}

const TABLE_HEAD: &str = "| probe | case | seed | frames | refined | IMU median (deg) | IMU max (deg) | refined median (deg) | refined max (deg) | worse (deg) | moved (deg) | moved (px) | map error | ideal map error | aligned median (deg) | aligned map error | clock error (ms) | saturated (%) | merge (s) | merge CPU (s) | result |\n|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|";

/// The summary: counts, and per case the median and max over its rows of
/// the refined median error, of the map error and of the ideal merge's
/// map error.
fn summary(rows: &[Row], cases: &[Case]) -> String {
    let passed = rows.iter().filter(|r| r.passed()).count();
    let floor_only = rows
        .iter()
        .filter(|r| r.fails_only_where_ideal_does())
        .count();
    let mut s = format!(
        "\n## Summary\n\nrows: {}, passed: {passed}, failed: {}\n\nrows failing only targets that the ideal merge misses too: {floor_only}\n\n",
        rows.len(),
        rows.len() - passed
    );
    s.push_str("| case | rows | passed | refined median: median (deg) | refined median: max (deg) | map error: median | map error: max | ideal map error: median | ideal map error: max |\n|---|---|---|---|---|---|---|---|---|\n");
    let fmt = |x: f64, p: usize| {
        if x.is_nan() {
            "-".to_string()
        } else {
            format!("{x:.p$}")
        }
    };
    for c in cases {
        let of: Vec<&Row> = rows.iter().filter(|r| r.case == c.name).collect();
        if of.is_empty() {
            continue;
        }
        let ms: Vec<&Metrics> = of.iter().filter_map(|r| r.metrics.as_ref()).collect();
        let rm: Vec<f64> = ms.iter().map(|m| m.refined_median_deg).collect();
        let me: Vec<f64> = ms.iter().map(|m| m.map_error).collect();
        let ie: Vec<f64> = ms.iter().filter_map(|m| m.ideal_map_error).collect();
        s.push_str(&format!(
            "| {} | {} | {} | {} | {} | {} | {} | {} | {} |\n",
            c.name,
            of.len(),
            of.iter().filter(|r| r.passed()).count(),
            fmt(median(&rm), 3),
            fmt(max(&rm), 3),
            fmt(median(&me), 4),
            fmt(max(&me), 4),
            fmt(median(&ie), 4),
            fmt(max(&ie), 4),
        ));
    }
    s
}

/// Prints `text` on stdout, flushed, and appends it to `log`.
fn emit(log: &mut String, text: &str) {
    let mut out = std::io::stdout().lock();
    let _ = writeln!(out, "{text}");
    let _ = out.flush();
    log.push_str(text);
    log.push('\n');
}

fn usage(message: &str) -> ExitCode {
    eprintln!("error: {message}");
    ExitCode::from(EXIT_USAGE)
}

/// The folder of the binaries: that of `target/release/examples/`'s parent
/// when this driver runs from there, else the repository's target/release.
fn default_bin_dir() -> PathBuf {
    let exe = std::env::current_exe().ok();
    let dir = exe.as_deref().and_then(Path::parent);
    match dir {
        Some(d) if d.file_name().is_some_and(|n| n == "examples") => {
            d.parent().unwrap_or(d).to_path_buf()
        }
        _ => Path::new(env!("CARGO_MANIFEST_DIR")).join("target/release"),
    }
}

/// A fresh folder under /tmp.
fn fresh_out_dir() -> std::io::Result<PathBuf> {
    let nanos = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.subsec_nanos());
    for k in 0..100u32 {
        let p = PathBuf::from(format!(
            "/tmp/capture_suite.{}.{nanos:09}.{k}",
            std::process::id()
        ));
        match std::fs::create_dir(&p) {
            Ok(()) => return Ok(p),
            Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => continue,
            Err(e) => return Err(e),
        }
    }
    Err(std::io::Error::other("no fresh folder name under /tmp"))
}

fn main() -> ExitCode {
    let args = Args::parse();

    // Paths the user gave are relative to where the suite was started; the
    // probes' to the repository root, where everything then runs: the
    // current folder when it is one (scripts/capture_suite.sh goes there),
    // else the one this driver was built from.
    let absolute = |p: &Path| std::path::absolute(p).unwrap_or_else(|_| p.to_path_buf());
    let bin_dir = absolute(&args.bin_dir.clone().unwrap_or_else(default_bin_dir));
    let out_arg = args.out.as_deref().map(absolute);
    let here_is_root = Path::new("Cargo.toml").is_file() && Path::new("samples").is_dir();
    if !here_is_root {
        let root = env!("CARGO_MANIFEST_DIR");
        if let Err(e) = std::env::set_current_dir(root) {
            return usage(&format!("cannot enter the repository {root}: {e}"));
        }
    }

    let simulate_bin = bin_dir.join("capture-simulate");
    let merge_bin = bin_dir.join("capture-merge");
    for b in [&simulate_bin, &merge_bin] {
        if !b.is_file() {
            return usage(&format!(
                "{} is missing (build with cargo build --release --bins, or give --bin-dir)",
                b.display()
            ));
        }
    }

    let known = all_cases();
    let cases: Vec<Case> = if args.cases.is_empty() {
        known.clone()
    } else {
        if let Some(bad) = args
            .cases
            .iter()
            .find(|c| !known.iter().any(|k| &k.name == *c))
        {
            let names: Vec<&str> = known.iter().map(|k| k.name.as_str()).collect();
            return usage(&format!(
                "no case {bad:?}; the cases are {}",
                names.join(", ")
            ));
        }
        // A lens case needs its base on the same probe and seed.
        let wanted = |k: &Case| {
            args.cases.contains(&k.name)
                || known.iter().any(|l| {
                    args.cases.contains(&l.name)
                        && l.kind
                            == Kind::Lens {
                                base: k.name.clone(),
                            }
                })
        };
        known.iter().filter(|k| wanted(k)).cloned().collect()
    };
    if args.seeds.is_empty() {
        return usage("--seeds lists no seed");
    }
    let merge_extra: Vec<String> = args
        .merge_args
        .as_deref()
        .unwrap_or("")
        .split_whitespace()
        .map(str::to_string)
        .collect();

    let mut notes = Vec::new();
    let mut probes = find_probes(&mut notes);
    if !args.probes.is_empty() {
        probes.retain(|p| {
            let s = p.path.to_string_lossy();
            args.probes.iter().any(|sub| s.contains(sub.as_str()))
        });
    }
    if probes.is_empty() {
        for n in &notes {
            eprintln!("{n}");
        }
        return usage("no probe matches (samples/ and ../shared/data/probes/*/)");
    }

    let out = match out_arg {
        Some(p) => match std::fs::create_dir_all(&p) {
            Ok(()) => p,
            Err(e) => return usage(&format!("cannot create {}: {e}", p.display())),
        },
        None => match fresh_out_dir() {
            Ok(p) => p,
            Err(e) => return usage(&format!("cannot create a folder under /tmp: {e}")),
        },
    };
    let timed = gnu_time_works();

    let total = probes.len() * args.seeds.len() * cases.len();
    let mut log = String::new();
    emit(&mut log, "# capture-merge suite (issue 20)\n");
    for n in &notes {
        emit(&mut log, &format!("Note: {n}\n"));
    }
    emit(
        &mut log,
        &format!(
            "{} probes x {} seeds x {} cases = {total} rows; map width {}, frames {}; output in {}{}{}.\n",
            probes.len(),
            args.seeds.len(),
            cases.len(),
            args.width,
            args.frame_size.as_deref().unwrap_or("640x480 (the simulator's default)"),
            out.display(),
            if merge_extra.is_empty() {
                String::new()
            } else {
                format!("; extra merge arguments: {}", merge_extra.join(" "))
            },
            if timed { "" } else { "; no GNU time, so no CPU seconds" },
        ),
    );
    emit(&mut log, TABLE_HEAD);

    let mut rows: Vec<Row> = Vec::new();
    let mut index = 0;
    for probe in &probes {
        // The probe, box-downsampled once for all its cases.
        let probe_low: Result<Vec<[f64; 3]>, String> =
            read_map(&probe.path, &ReadOptions::default())
                .map_err(|e| format!("reading the probe {}: {e}", probe.path.display()))
                .and_then(|m| box_down(&reference(m), LOW_W));
        for &seed in &args.seeds {
            for case in &cases {
                index += 1;
                eprintln!(
                    "[{index}/{total}] {} {} seed {seed}",
                    probe.label, case.name
                );
                let dir_name = format!("{}-s{seed}-{}", probe.label.replace('/', "-"), case.name);
                let case_dir = out.join(dir_name);
                let row = run_case(&RunCase {
                    probe,
                    probe_low: &probe_low,
                    case,
                    seed,
                    case_dir: &case_dir,
                    args: &args,
                    simulate_bin: &simulate_bin,
                    merge_bin: &merge_bin,
                    merge_extra: &merge_extra,
                    timed,
                });
                let mut row = row;
                if let Kind::Lens { base } = &case.kind {
                    let base_row = rows
                        .iter()
                        .find(|r| r.probe == row.probe && r.seed == seed && &r.case == base);
                    if let Some(miss) = lens_gap_miss(&row, base_row) {
                        row.failures.push(miss);
                    }
                }
                emit(&mut log, &row.markdown());
                rows.push(row);
                let doc: Vec<Value> = rows.iter().map(Row::to_json).collect();
                let text = serde_json::to_string_pretty(&doc).unwrap_or_default();
                if let Err(e) = std::fs::write(out.join("suite.json"), text + "\n") {
                    eprintln!("warning: writing suite.json: {e}");
                }
            }
        }
    }

    let s = summary(&rows, &cases);
    emit(&mut log, &s);
    if let Err(e) = std::fs::write(out.join("suite.md"), &log) {
        eprintln!("warning: writing suite.md: {e}");
    }
    eprintln!(
        "wrote {} and {}",
        out.join("suite.md").display(),
        out.join("suite.json").display()
    );
    if rows.iter().all(Row::passed) {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(1)
    }
}

/// Everything one case needs.
struct RunCase<'a> {
    probe: &'a Probe,
    probe_low: &'a Result<Vec<[f64; 3]>, String>,
    case: &'a Case,
    seed: u64,
    case_dir: &'a Path,
    args: &'a Args,
    simulate_bin: &'a Path,
    merge_bin: &'a Path,
    merge_extra: &'a [String],
    timed: bool,
}

/// Simulates, merges and scores one case; saves the tools' stderr beside
/// the merge and deletes the capture unless `--keep`.
fn run_case(rc: &RunCase) -> Row {
    let dir = rc.case_dir;
    let cap = dir.join("cap");
    let p = |name: &str| dir.join(name).to_string_lossy().into_owned();
    let mut sim_args: Vec<String> = vec![
        rc.probe.path.to_string_lossy().into_owned(),
        "-o".into(),
        cap.to_string_lossy().into_owned(),
    ];
    sim_args.extend(rc.case.simulate.iter().cloned());
    sim_args.extend(["--seed".to_string(), rc.seed.to_string()]);
    if let Some(size) = &rc.args.frame_size {
        sim_args.extend(["--frame-size".to_string(), size.clone()]);
    }
    sim_args.push("--quiet".into());
    let mut merge_args: Vec<String> = vec![
        cap.to_string_lossy().into_owned(),
        "-o".into(),
        p("env.exr"),
        "--width".into(),
        rc.args.width.to_string(),
        "--fill".into(),
        "none".into(),
        "--report".into(),
        p("report.json"),
        "--coverage".into(),
        p("coverage.png"),
        "--quiet".into(),
    ];
    if rc.case.kind == Kind::Exact {
        merge_args.extend([
            "--response".to_string(),
            cap.join("response_truth.json")
                .to_string_lossy()
                .into_owned(),
        ]);
    }
    merge_args.extend(rc.case.merge.iter().cloned());
    let cap_text = cap.to_string_lossy().into_owned();
    merge_args.extend(rc.merge_extra.iter().map(|a| a.replace("{cap}", &cap_text)));
    let ideal = dir.join("ideal");
    let ip = |name: &str| ideal.join(name).to_string_lossy().into_owned();
    let ideal_args: Vec<String> = vec![
        ideal.to_string_lossy().into_owned(),
        "-o".into(),
        ip("env.exr"),
        "--width".into(),
        rc.args.width.to_string(),
        "--fill".into(),
        "none".into(),
        "--refine".into(),
        "none".into(),
        "--response".into(),
        cap.join("response_truth.json")
            .to_string_lossy()
            .into_owned(),
        "--coverage".into(),
        ip("coverage.png"),
        // Its frames are a symlink to the capture's (write_ideal_capture).
        "--allow-outside-paths".into(),
        "--quiet".into(),
    ];

    let mut row = Row {
        probe: rc.probe.label.clone(),
        probe_path: rc.probe.path.to_string_lossy().into_owned(),
        case: rc.case.name.clone(),
        seed: rc.seed,
        metrics: None,
        simulate_s: None,
        merge_s: None,
        merge_cpu_s: None,
        failures: Vec::new(),
        error: None,
        ideal_error: None,
        case_dir: dir.to_string_lossy().into_owned(),
        simulate_cmd: shell_line(rc.simulate_bin, &sim_args),
        merge_cmd: shell_line(rc.merge_bin, &merge_args),
        ideal_merge_cmd: shell_line(rc.merge_bin, &ideal_args),
    };

    // A fresh case folder: nothing of an earlier run is scored.
    if dir.exists() {
        if let Err(e) = std::fs::remove_dir_all(dir) {
            row.error = Some(format!("cannot clear {}: {e}", dir.display()));
            return row;
        }
    }
    if let Err(e) = std::fs::create_dir_all(dir) {
        row.error = Some(format!("cannot create {}: {e}", dir.display()));
        return row;
    }
    let save = |name: &str, text: &str| {
        if !text.is_empty() {
            let _ = std::fs::write(dir.join(name), text);
        }
    };

    let sim = run_tool(rc.simulate_bin, &sim_args, None);
    save("simulate.stderr", &sim.stderr);
    row.simulate_s = Some(sim.wall_s);
    if sim.ok {
        let time_file = dir.join("merge.time");
        let merge = run_tool(
            rc.merge_bin,
            &merge_args,
            rc.timed.then_some(time_file.as_path()),
        );
        let _ = std::fs::remove_file(&time_file);
        save("merge.stderr", &merge.stderr);
        row.merge_s = Some(merge.wall_s);
        row.merge_cpu_s = merge.cpu_s;
        if merge.ok {
            let scored = match rc.probe_low {
                Ok(low) => score(dir, low),
                Err(e) => Err(e.clone()),
            };
            match (scored, rc.probe_low) {
                (Ok(mut m), Ok(low)) => {
                    let (ideal, stderr) = ideal_merge(dir, rc.merge_bin, &ideal_args, low);
                    save("ideal_merge.stderr", &stderr);
                    match ideal {
                        Ok(e) => m.ideal_map_error = Some(e),
                        Err(e) => row.ideal_error = Some(e),
                    }
                    if matches!(rc.case.kind, Kind::Head | Kind::Phone { aligned: true, .. }) {
                        match aligned_merge(dir, rc.merge_bin, rc.args.width, low) {
                            Ok(e) => m.aligned_map_error = e,
                            Err(e) => row.error = Some(format!("aligned merge: {e}")),
                        }
                    }
                    row.failures = missed_targets(&m, &rc.case.kind);
                    row.metrics = Some(m);
                }
                (Ok(_), Err(e)) => row.error = Some(format!("scoring: {e}")),
                (Err(e), _) => row.error = Some(format!("scoring: {e}")),
            }
        } else {
            row.error = Some(merge.failure);
        }
    } else {
        row.error = Some(sim.failure);
    }
    if !rc.args.keep {
        for d in [&ideal, &cap] {
            if d.exists() {
                if let Err(e) = std::fs::remove_dir_all(d) {
                    eprintln!("warning: cannot delete {}: {e}", d.display());
                }
            }
        }
    }
    row
}

/// Writes `CASE/ideal/`, the capture `CASE/cap/` with its IMU log replaced
/// by the true orientations (truth.json) and no response: `frames` a
/// symlink to `../cap/frames`, `capture.json` with `"imu": "imu.csv"` and
/// `"response": null`, and `imu.csv` sampling the truth 0.01 s before the
/// first frame, at every frame (its true orientation), midway between
/// consecutive frames (their slerp) and 0.01 s after the last frame.
fn write_ideal_capture(case_dir: &Path) -> Result<(), String> {
    let truth = read_json(&case_dir.join("cap").join("truth.json"))?;
    let t_frames = truth["frames"]
        .as_array()
        .ok_or("truth.json has no frames")?;
    let mut q = Vec::with_capacity(t_frames.len());
    for (k, t) in t_frames.iter().enumerate() {
        let [w, x, y, z] = quat(&t["q_wxyz"], &format!("truth frame {k} q_wxyz"))?;
        q.push(DQuat::from_xyzw(x, y, z, w));
    }
    write_placed_capture(case_dir, "ideal", &truth, &q)
}

/// Writes `CASE/NAME/`, the capture `CASE/cap/` placed by orientations `q`
/// (one per frame; `truth` names the frames, to check they match) as
/// [`write_ideal_capture`] describes.
fn write_placed_capture(
    case_dir: &Path,
    name: &str,
    truth: &Value,
    q: &[DQuat],
) -> Result<(), String> {
    let cap = case_dir.join("cap");
    let ideal = case_dir.join(name);
    let mut capture = read_json(&cap.join("capture.json"))?;
    let c_frames = capture["frames"]
        .as_array()
        .ok_or("capture.json has no frames")?;
    let t_frames = truth["frames"]
        .as_array()
        .ok_or("truth.json has no frames")?;
    if c_frames.len() != t_frames.len() || c_frames.is_empty() || q.len() != c_frames.len() {
        return Err(format!(
            "capture.json has {} frames, truth.json {}",
            c_frames.len(),
            t_frames.len()
        ));
    }
    let mut samples: Vec<(f64, DQuat)> = Vec::with_capacity(c_frames.len());
    for (k, (c, t)) in c_frames.iter().zip(t_frames).enumerate() {
        if c["file"] != t["file"] {
            return Err(format!(
                "frame {k} is {} in capture.json, {} in truth.json",
                c["file"], t["file"]
            ));
        }
        // A head capture's frames may have no time: give them one.
        let time = match c.get("t") {
            None => 0.1 * (k + 1) as f64,
            Some(t) => t
                .as_f64()
                .filter(|x| x.is_finite())
                .ok_or_else(|| format!("capture.json frames[{k}].t is not a number"))?,
        };
        if let Some(&(prev, _)) = samples.last() {
            if time <= prev {
                return Err(format!(
                    "capture.json's frame times do not increase: frames[{k}].t = {time} after {prev}"
                ));
            }
        }
        samples.push((time, q[k]));
    }
    let mut log = vec![(samples[0].0 - 0.01, samples[0].1)];
    for (k, &(t, q)) in samples.iter().enumerate() {
        if k > 0 {
            // Midway, or every quarter second where frames are further
            // apart (a sweep's views): no gap over capture-merge's 0.5 s.
            let (t0, q0) = samples[k - 1];
            let pieces = ((t - t0) / 0.25).ceil().max(2.0) as usize;
            if pieces == 2 {
                log.push((0.5 * (t0 + t), q0.slerp(q, 0.5).normalize()));
            } else {
                for i in 1..pieces {
                    let f = i as f64 / pieces as f64;
                    log.push((t0 + f * (t - t0), q0.slerp(q, f).normalize()));
                }
            }
        }
        log.push((t, q));
    }
    let &(t_last, q_last) = samples.last().ok_or("no frame")?;
    log.push((t_last + 0.01, q_last));
    let mut csv = String::from("t,qw,qx,qy,qz\n");
    let mut prev: Option<f64> = None;
    for (t, q) in log {
        let time = format!("{t:.6}");
        // As capture-merge reads it back: the times printed must increase.
        let printed: f64 = time.parse().map_err(|e| format!("time {time}: {e}"))?;
        if prev.is_some_and(|p| printed <= p) {
            return Err(format!(
                "frame times too close for 6 decimals: {time} after {}",
                prev.unwrap_or_default()
            ));
        }
        prev = Some(printed);
        csv.push_str(&format!(
            "{time},{:.12},{:.12},{:.12},{:.12}\n",
            q.w, q.x, q.y, q.z
        ));
    }
    capture["imu"] = json!("imu.csv");
    capture["response"] = Value::Null;
    // A phone's log becomes ours: the truth, on the frames' own stamps.
    if let Some(o) = capture.as_object_mut() {
        for key in [
            "imu_format",
            "camera_to_device",
            "accelerometer",
            "accelerometer_format",
            "still_s",
            "time_offset_s",
        ] {
            o.remove(key);
        }
    }
    // A head capture becomes an IMU capture of the true orientations.
    if let Some(frames) = capture["frames"].as_array_mut() {
        for (f, &(t, _)) in frames.iter_mut().zip(&samples) {
            if let Some(o) = f.as_object_mut() {
                for key in ["yaw_deg", "pitch_deg", "roll_deg", "pose_sigma_deg"] {
                    o.remove(key);
                }
                o.insert("t".to_string(), json!(t));
            }
        }
    }
    std::fs::create_dir_all(&ideal).map_err(|e| format!("creating {}: {e}", ideal.display()))?;
    let link = ideal.join("frames");
    std::os::unix::fs::symlink("../cap/frames", &link)
        .map_err(|e| format!("linking {}: {e}", link.display()))?;
    let write = |name: &str, text: String| {
        let path = ideal.join(name);
        std::fs::write(&path, text).map_err(|e| format!("writing {}: {e}", path.display()))
    };
    let text = serde_json::to_string_pretty(&capture).map_err(|e| e.to_string())?;
    write("capture.json", text + "\n")?;
    write("imu.csv", csv)
}

/// The aligned merge of a head row: the frames of `CASE/cap` merged at
/// their refined orientations (`CASE/report.json`) turned by the one
/// rotation that best aligns them with the truth ([`aligning_rotation`]),
/// through the response the merge used, unrefined, into `CASE/aligned/`,
/// and scored with [`map_error`]: how good the merge is once the world's
/// orientation, which images cannot fix, is given.
fn aligned_merge(
    case_dir: &Path,
    merge_bin: &Path,
    width: usize,
    probe_low: &[[f64; 3]],
) -> Result<f64, String> {
    let truth = read_json(&case_dir.join("cap").join("truth.json"))?;
    let report = read_json(&case_dir.join("report.json"))?;
    let (t_frames, r_frames) = (
        truth["frames"]
            .as_array()
            .ok_or("truth.json has no frames")?,
        report["frames"]
            .as_array()
            .ok_or("report.json has no frames")?,
    );
    let q = |v: [f64; 4]| DQuat::from_xyzw(v[1], v[2], v[3], v[0]);
    let mut pairs = Vec::with_capacity(t_frames.len());
    for (k, (t, r)) in t_frames.iter().zip(r_frames).enumerate() {
        pairs.push((
            q(quat(
                &r["q_refined"],
                &format!("report frame {k} q_refined"),
            )?),
            q(quat(&t["q_wxyz"], &format!("truth frame {k} q_wxyz"))?),
        ));
    }
    let g = aligning_rotation(&pairs);
    let turned: Vec<DQuat> = pairs.iter().map(|&(r, _)| (g * r).normalize()).collect();
    write_placed_capture(case_dir, "aligned", &truth, &turned)?;
    let dir = case_dir.join("aligned");
    let response = dir.join("response.json");
    let text = serde_json::to_string(&report["response"]).map_err(|e| e.to_string())?;
    std::fs::write(&response, text).map_err(|e| format!("writing {}: {e}", response.display()))?;
    let s = |p: &Path| p.to_string_lossy().into_owned();
    let args: Vec<String> = vec![
        s(&dir),
        "-o".into(),
        s(&dir.join("env.exr")),
        "--width".into(),
        width.to_string(),
        "--fill".into(),
        "none".into(),
        "--refine".into(),
        "none".into(),
        "--response".into(),
        s(&response),
        "--coverage".into(),
        s(&dir.join("coverage.png")),
        "--allow-outside-paths".into(),
        "--quiet".into(),
    ];
    let run = run_tool(merge_bin, &args, None);
    if !run.ok {
        return Err(run.failure);
    }
    map_error(&dir.join("env.exr"), &dir.join("coverage.png"), probe_low).map(|(e, _)| e)
}

/// The ideal merge of the case in `case_dir`: the frames of `CASE/cap`
/// merged (`ideal_args`, see [`run_case`]) with the true orientations
/// ([`write_ideal_capture`]), the true response and no refinement, scored
/// with [`map_error`] on its own coverage. Returns its map error, or why
/// there is none (capture-merge's stderr's first line when it failed), and
/// capture-merge's stderr.
fn ideal_merge(
    case_dir: &Path,
    merge_bin: &Path,
    ideal_args: &[String],
    probe_low: &[[f64; 3]],
) -> (Result<f64, String>, String) {
    if let Err(e) = write_ideal_capture(case_dir) {
        return (Err(format!("ideal capture: {e}")), String::new());
    }
    let run = run_tool(merge_bin, ideal_args, None);
    if !run.ok {
        return (Err(run.failure), run.stderr);
    }
    let ideal = case_dir.join("ideal");
    let scored = map_error(
        &ideal.join("env.exr"),
        &ideal.join("coverage.png"),
        probe_low,
    )
    .map(|(e, _)| e)
    .map_err(|e| format!("scoring the ideal merge: {e}"));
    (scored, run.stderr)
}
