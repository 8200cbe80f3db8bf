//! `capture-merge` and `capture-simulate`: capture sets in, maps, reports
//! and capture sets out.
//!
//! Every input is read and checked before anything is written (the
//! frames, their sizes and exposures, the IMU log and each frame's place
//! in it, the response), so a bad input writes nothing. The outputs are
//! all or nothing, as `prefilter`'s are ([`super::staging`]):
//! - `capture-simulate` stages the whole capture folder (frames,
//!   `imu.csv`, `capture.json`, `truth.json`, `response_truth.json`) and
//!   moves it into place only once every file is written, `capture.json`
//!   and `truth.json` last;
//! - `capture-merge` stages the map, the coverage PNG and the report in
//!   a staging folder inside each output's own folder (usually one), checks
//!   that no folder is in the way of any of them, and then commits them,
//!   the report last. A failure while writing (a full disk, an output
//!   path that is a folder) leaves every earlier output as it was.
//!   Between folders the commits are one after another: only a rename
//!   failing after the checks, in a second folder, could leave the first
//!   folder's files new.

use super::staging::{refuse_overwrite, Overwrite, Staging};
use super::JobReport;
use crate::capture::calibrate::{calibrate, Calibration};
use crate::capture::camera::Camera;
use crate::capture::clip::{Clip, ClipMeasure};
use crate::capture::merge::{merge, Fill, Merged, Placed, TexelState};
use crate::capture::noise::frame_noise;
use crate::capture::orientation::angle_between_deg;
use crate::capture::orientation::{ImuLog, LogEnd, SMOOTH_HALF_S};
use crate::capture::recover::recover_response;
use crate::capture::refine::{refine, Model, RefineFrame, Refinement};
use crate::capture::response::{InverseResponse, DEFAULT_LAMBDA};
use crate::capture::set::{
    parse_capture_json, parse_exposures_txt, parse_imu_csv, parse_response_json, resolve_in_folder,
    response_json, CaptureError, OutsidePaths, CAPTURE_JSON_MAX_BYTES, EXPOSURES_MAX_BYTES,
    IMU_MAX_BYTES, RESPONSE_MAX_BYTES,
};
use crate::capture::simulate::{simulate, Curve, SimOptions};
use crate::capture::Frame;
use crate::io::{self, IoError, Limits, ReadOptions, WriteOptions};
use glam::DQuat;
use serde_json::{json, Value};
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Why a capture job failed: one line naming the file.
#[derive(Debug, thiserror::Error)]
pub enum CaptureJobError {
    /// Reading or writing a file.
    #[error(transparent)]
    Io(#[from] IoError),
    /// A capture set or side file is malformed.
    #[error(transparent)]
    Capture(#[from] CaptureError),
    /// An output would replace an input (a usage error).
    #[error(transparent)]
    Overwrite(#[from] Overwrite),
}

/// A side file read whole, refused past `limit` bytes (what it should
/// hold; the figures are in [`crate::capture::set`]) and when it is not
/// a regular file, before it is read.
fn read_text(path: &Path, limit: u64, what: &'static str) -> Result<String, IoError> {
    io::read_text_bounded(path, limit, what)
}

/// Reads a response file (`response.json`, as calibrate writes it),
/// bounded by [`RESPONSE_MAX_BYTES`]; warnings are returned.
pub fn read_response_file(path: &Path) -> Result<(InverseResponse, Vec<String>), CaptureJobError> {
    let text = read_text(path, RESPONSE_MAX_BYTES, RESPONSE_WHAT)?;
    Ok(parse_response_json(path, &text)?)
}

const RESPONSE_WHAT: &str = "a response of 256 rows";

fn frame_err(path: &Path, detail: impl Into<String>) -> CaptureError {
    CaptureError::Frame {
        path: path.to_path_buf(),
        detail: detail.into(),
    }
}

/// Reads a frame that must be `expected` (width, height), when given:
/// another size is refused from the header, before decoding, with
/// `mismatch`'s words (the size found, then the expected one).
fn read_frame(
    path: &Path,
    expected: Option<(usize, usize)>,
    mismatch: impl FnOnce(usize, usize) -> String,
) -> Result<Frame, CaptureJobError> {
    let file = io::open_frame(path, &Limits::default())?;
    let (w, h) = (file.width(), file.height());
    if expected.is_some_and(|e| e != (w, h)) {
        return Err(frame_err(path, mismatch(w, h)).into());
    }
    let f = file.decode()?;
    Ok(Frame {
        width: f.width,
        height: f.height,
        codes: f.codes,
    })
}

/// Refuses an output whose folder does not exist, before any work.
fn check_output(path: &Path) -> Result<(), IoError> {
    let parent = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    };
    if !parent.is_dir() {
        return Err(IoError::Write {
            path: path.to_path_buf(),
            source: std::io::Error::new(
                std::io::ErrorKind::NotFound,
                format!("the folder {} does not exist", parent.display()),
            ),
        });
    }
    Ok(())
}

fn write_json(path: &Path, value: &Value) -> Result<(), IoError> {
    let text = serde_json::to_string_pretty(value).unwrap_or_default() + "\n";
    io::write_atomic(path, |w| {
        use std::io::Write;
        w.write_all(text.as_bytes())
            .map_err(|e| IoError::write(path, e))
    })
}

/// The outputs of one run, each staged in a [`Staging`] of its own folder
/// (module rules).
struct StagedOutputs {
    /// (folder as given, its staging).
    folders: Vec<(PathBuf, Staging)>,
}

/// The folder of an output path (`.` for a bare name).
fn folder_of(path: &Path) -> PathBuf {
    match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    }
}

impl StagedOutputs {
    /// Stages for every target's folder (which must exist).
    fn new(targets: &[&Path], tool: &str) -> Result<StagedOutputs, IoError> {
        let mut folders: Vec<(PathBuf, Staging)> = Vec::new();
        for target in targets {
            let folder = folder_of(target);
            if folders.iter().any(|(f, _)| *f == folder) {
                continue;
            }
            let staging = Staging::new(&folder, tool).map_err(|source| IoError::Write {
                path: target.to_path_buf(),
                source,
            })?;
            folders.push((folder, staging));
        }
        Ok(StagedOutputs { folders })
    }

    fn staging(&self, target: &Path) -> &Staging {
        let folder = folder_of(target);
        &self
            .folders
            .iter()
            .find(|(f, _)| *f == folder)
            .expect("every target's folder is staged")
            .1
    }

    /// Where `target` is written until the commit.
    fn path(&self, target: &Path) -> PathBuf {
        self.staging(target)
            .path(target.file_name().unwrap_or(target.as_os_str()))
    }

    /// A write error about the staged `target`, naming the target.
    fn rename_error(&self, target: &Path, e: IoError) -> IoError {
        self.staging(target).rename_error(e)
    }

    /// Refuses targets that are folders, then commits each folder, the
    /// files named in `last` after the others in theirs.
    fn commit(self, targets: &[&Path], last: &[&str]) -> Result<(), IoError> {
        for target in targets {
            if std::fs::symlink_metadata(target).is_ok_and(|m| m.file_type().is_dir()) {
                return Err(IoError::Write {
                    path: target.to_path_buf(),
                    source: std::io::Error::other("a folder of that name is in the way"),
                });
            }
        }
        for (_, staging) in self.folders {
            staging.commit(last)?;
        }
        Ok(())
    }
}

// ---------------------------------------------------------------- calibrate

/// `capture-merge calibrate`.
#[derive(Clone, Debug)]
pub struct CalibrateJob {
    /// The bracket folder: frames and `exposures.txt`, or frames with EXIF
    /// (`ExposureTime`, and ISO as a gain when every frame has one).
    pub bracket: PathBuf,
    /// Where `response.json` goes.
    pub output: PathBuf,
    /// Smoothness.
    pub lambda: f64,
    /// Pixels cropped from every side before sampling.
    pub crop: usize,
}

/// The frames of a bracket folder and their exposure times.
fn bracket_frames(dir: &Path) -> Result<Vec<(PathBuf, f64)>, CaptureJobError> {
    let list = dir.join("exposures.txt");
    // exists(), not is_file(): a device or a pipe of that name is refused
    // by the bounded read, not skipped for the EXIF.
    if list.exists() {
        let text = read_text(&list, EXPOSURES_MAX_BYTES, "an exposures.txt")?;
        let entries = parse_exposures_txt(&list, &text)?;
        return Ok(entries.into_iter().map(|(f, t)| (dir.join(f), t)).collect());
    }
    let read_dir = std::fs::read_dir(dir).map_err(|source| CaptureError::Read {
        path: dir.to_path_buf(),
        source,
    })?;
    let mut files: Vec<PathBuf> = read_dir
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| {
            matches!(
                p.extension()
                    .and_then(|e| e.to_str())
                    .map(str::to_ascii_lowercase)
                    .as_deref(),
                Some("png" | "jpg" | "jpeg")
            )
        })
        .collect();
    files.sort();
    if files.is_empty() {
        return Err(frame_err(dir, "no exposures.txt and no .png or .jpg frames").into());
    }
    let exif: Vec<(PathBuf, io::ExifExposure)> = files
        .into_iter()
        .map(|p| {
            let e = io::read_exif_exposure(&p);
            (p, e)
        })
        .collect();
    // ISO is a gain relative to the first frame's, when every frame has one.
    let isos: Option<Vec<f64>> = exif.iter().map(|(_, e)| e.iso).collect();
    exif.iter()
        .enumerate()
        .map(|(k, (p, e))| match e.exposure_s {
            Some(t) => Ok((p.clone(), t * isos.as_ref().map_or(1.0, |v| v[k] / v[0]))),
            None => Err(frame_err(
                p,
                "no exposure time: not in exposures.txt (absent) nor in the EXIF",
            )
            .into()),
        })
        .collect()
}

fn crop(frame: &Frame, c: usize) -> Frame {
    let (w, h) = (frame.width - 2 * c, frame.height - 2 * c);
    let mut codes = Vec::with_capacity(3 * w * h);
    for y in c..c + h {
        let start = 3 * (y * frame.width + c);
        codes.extend_from_slice(&frame.codes[start..start + 3 * w]);
    }
    Frame {
        width: w,
        height: h,
        codes,
    }
}

/// Reads a bracket, recovers its response and writes `response.json`.
pub fn run_calibrate(
    job: &CalibrateJob,
    report: &dyn JobReport,
) -> Result<(Calibration, Value), CaptureJobError> {
    check_output(&job.output)?;
    let entries = bracket_frames(&job.bracket)?;
    let inputs: Vec<PathBuf> = entries
        .iter()
        .map(|(p, _)| p.clone())
        .chain(Some(job.bracket.join("exposures.txt")).filter(|p| p.exists()))
        .collect();
    refuse_overwrite([job.output.as_path()], &inputs)?;
    if entries.len() < 2 {
        return Err(frame_err(&job.bracket, "a bracket needs at least 2 frames").into());
    }
    let mut frames = Vec::with_capacity(entries.len());
    let mut ln_t = Vec::with_capacity(entries.len());
    for (path, t) in &entries {
        let first = frames
            .first()
            .map(|f: &Frame| (f.width + 2 * job.crop, f.height + 2 * job.crop));
        let f = read_frame(path, first, |w, h| {
            let (fw, fh) = first.unwrap_or_default();
            format!("{w}x{h} differs from the first frame's {fw}x{fh}")
        })?;
        if 2 * job.crop >= f.width.min(f.height) {
            return Err(frame_err(path, format!("--crop {} leaves no pixels", job.crop)).into());
        }
        frames.push(crop(&f, job.crop));
        ln_t.push(t.ln());
    }
    let cal = calibrate(&frames, &ln_t, job.lambda);
    for (c, n) in ["R", "G", "B"].iter().zip(cal.monotone_fixes) {
        if n > 0 {
            report.warn(&format!(
                "{}: {n} rows of channel {c} were not increasing and were made monotone",
                job.output.display()
            ));
        }
    }
    let mut doc = response_json(&cal.response);
    doc["samples"] = json!(cal.samples);
    doc["frames"] = json!(entries.len());
    doc["lambda"] = json!(job.lambda);
    doc["masked_pixels"] = json!(cal.masked_pixels);
    write_json(&job.output, &doc)?;
    Ok((cal, doc))
}

// -------------------------------------------------------------------- merge

/// Where a merge's response comes from.
#[derive(Clone, Debug, PartialEq)]
pub enum ResponseSource {
    /// A file (`--response` or `capture.json`'s `response`).
    File(PathBuf),
    /// Recovered from the capture.
    Capture,
}

/// `capture-merge CAPTURE_DIR -o OUT`.
#[derive(Clone, Debug)]
pub struct MergeJob {
    /// The capture folder.
    pub capture: PathBuf,
    /// The map (`.exr` or `.hdr`).
    pub output: PathBuf,
    /// Output width (height is half).
    pub width: usize,
    /// `--response`, overriding `capture.json`.
    pub response: Option<PathBuf>,
    /// How unseen texels are filled.
    pub fill: Fill,
    /// Coverage PNG.
    pub coverage: Option<PathBuf>,
    /// Report JSON.
    pub report: Option<PathBuf>,
    /// Whether to refine the IMU orientations by feature matching.
    pub refine: Refine,
    /// Whether `capture.json` may name files outside the capture's folder.
    pub outside_paths: OutsidePaths,
}

/// Orientation refinement.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Refine {
    /// Features matched against the running merge, Kabsch in RANSAC.
    Features,
    /// The IMU orientations as they are.
    None,
}

/// A capture set read and checked.
pub struct LoadedCapture {
    /// The camera.
    pub camera: Camera,
    /// Frame paths as listed (relative).
    pub files: Vec<String>,
    /// Frames.
    pub frames: Vec<Frame>,
    /// `ln` of exposure x gain.
    pub ln_t: Vec<f64>,
    /// IMU orientation at each frame: the slerp of the two samples around
    /// its time, as CONVENTIONS section 6 defines it. Placement without
    /// refinement uses it, a frame refinement cannot match keeps it, and
    /// the report gives it as `q_imu`.
    pub q_imu: Vec<DQuat>,
    /// The same, smoothed around the frame's time
    /// ([`ImuLog::smoothed_at`]): refinement's IMU terms, where the raw
    /// log's white noise would otherwise pass into the world frame of every
    /// matched set.
    pub q_prior: Vec<DQuat>,
    /// The log samples each `q_prior` averages, with their weights
    /// ([`ImuLog::smoothed_weights`]).
    pub prior_weights: Vec<Vec<(usize, f64)>>,
    /// Each frame's time in seconds since the IMU log's first sample: the
    /// origin of refinement's drift model, where the IMU's world is the
    /// log's, so that a clock that starts at a phone's uptime or the Unix
    /// epoch changes nothing.
    pub times: Vec<f64>,
    /// The response named by the capture, if any.
    pub response: Option<PathBuf>,
    /// Every file the capture set names, as joined to its folder:
    /// `capture.json`, the log, the frames and the response.
    pub files_read: Vec<PathBuf>,
    /// Which codes are clipped, measured from the frames.
    pub clip: ClipMeasure,
    /// Per frame and channel, the sensor noise in codes, measured on the
    /// frame when first asked for ([`LoadedCapture::noise`]).
    noise: std::sync::OnceLock<Vec<[f64; 3]>>,
}

impl LoadedCapture {
    /// Per frame and channel, the sensor noise in codes
    /// ([`crate::capture::noise`]): measured on first use, since a merge
    /// with a known response and no refinement never needs it.
    pub fn noise(&self) -> &[[f64; 3]] {
        self.noise.get_or_init(|| {
            use rayon::prelude::*;
            self.frames
                .par_iter()
                .map(|f| frame_noise(f, &self.clip.clip))
                .collect()
        })
    }
}

/// Reads and checks a capture set (CONVENTIONS section 6), its files
/// inside its folder ([`OutsidePaths::Refuse`]); warnings go to `report`.
pub fn load_capture(dir: &Path, report: &dyn JobReport) -> Result<LoadedCapture, CaptureJobError> {
    load_capture_with(dir, OutsidePaths::Refuse, report)
}

/// [`load_capture`] with files outside the folder refused or allowed as
/// `outside` says. Every step is linear in the frames (each frame is
/// read, checked and placed once, by a binary search in the log), with
/// a progress stage counting them.
pub fn load_capture_with(
    dir: &Path,
    outside: OutsidePaths,
    report: &dyn JobReport,
) -> Result<LoadedCapture, CaptureJobError> {
    let json_path = dir.join("capture.json");
    let text = read_text(
        &json_path,
        CAPTURE_JSON_MAX_BYTES,
        "a capture.json of up to 100,000 frames",
    )?;
    let spec = parse_capture_json(&json_path, &text)?;
    drop(text);
    let inside = |key: &str, file: &str| resolve_in_folder(dir, &json_path, key, file, outside);
    let imu_path = inside("imu", &spec.imu)?;
    let frame_paths: Vec<PathBuf> = spec
        .frames
        .iter()
        .enumerate()
        .map(|(k, f)| inside(&format!("frames[{k}].file"), &f.file))
        .collect::<Result<_, _>>()?;
    let response = spec
        .response
        .as_deref()
        .map(|r| inside("response", r))
        .transpose()?;
    let imu_text = read_text(&imu_path, IMU_MAX_BYTES, "an IMU log of an hour at 1 kHz")?;
    let (log, warnings): (ImuLog, _) = parse_imu_csv(&imu_path, &imu_text)?;
    drop(imu_text);
    for w in warnings {
        report.warn(&w);
    }
    let mut frames = Vec::with_capacity(spec.frames.len());
    let mut times = Vec::new();
    let mut isos = Vec::new();
    let mut q_imu = Vec::new();
    let mut q_prior = Vec::new();
    let mut prior_weights = Vec::new();
    report.stage_started("load", spec.frames.len() as u64, "frames");
    let camera_size = (spec.camera.width, spec.camera.height);
    for (fs, path) in spec.frames.iter().zip(&frame_paths) {
        let path = path.clone();
        // The size from the header, before decoding: a frame that claims
        // 16384 x 16384 costs nothing.
        let frame = read_frame(&path, Some(camera_size), |w, h| {
            format!(
                "{w}x{h} differs from the camera's {}x{} in {}",
                camera_size.0,
                camera_size.1,
                json_path.display()
            )
        })?;
        let exif = if fs.exposure_s.is_none() || fs.iso.is_none() {
            Some(io::read_exif_exposure(&path))
        } else {
            None
        };
        let t = fs
            .exposure_s
            .or(exif.and_then(|e| e.exposure_s))
            .ok_or_else(|| {
                frame_err(
                    &path,
                    format!(
                        "no exposure time: no exposure_s in {} and no ExposureTime in the EXIF",
                        json_path.display()
                    ),
                )
            })?;
        let in_log = |e| frame_err(&path, format!("{e} in {}", imu_path.display()));
        let (q, snapped) = log.at_frame(fs.t).map_err(in_log)?;
        if let Some(s) = snapped {
            report.warn(&format!(
                "{}: frame time {} s is {:.4} s {} IMU sample in {} (within one sample interval, {:.4} s): it takes that sample's orientation",
                path.display(),
                short_seconds(fs.t),
                s.by,
                match s.end {
                    LogEnd::First => "before the first",
                    LogEnd::Last => "after the last",
                },
                imu_path.display(),
                s.interval
            ));
        }
        let at = snapped.map_or(fs.t, |s| s.time);
        q_prior.push(log.smoothed_at(at, SMOOTH_HALF_S).map_err(in_log)?);
        prior_weights.push(log.smoothed_weights(at, SMOOTH_HALF_S).map_err(in_log)?);
        times.push(t);
        isos.push(fs.iso.or(exif.and_then(|e| e.iso)));
        q_imu.push(q);
        frames.push(frame);
        report.advance(1);
    }
    report.output_finished();
    // ISO is a gain relative to the first frame's, when every frame has one.
    let gains: Vec<f64> = match isos.iter().copied().collect::<Option<Vec<f64>>>() {
        Some(v) => v.iter().map(|iso| iso / v[0]).collect(),
        None => {
            if isos.iter().any(Option::is_some) {
                report.warn(&format!(
                    "{}: only some frames have an ISO; ISO is ignored",
                    json_path.display()
                ));
            }
            vec![1.0; frames.len()]
        }
    };
    let ln_t = times
        .iter()
        .zip(&gains)
        .map(|(t, g)| (t * g).ln())
        .collect();
    let clip = Clip::measure(&frames.iter().collect::<Vec<_>>());
    let files_read = [json_path.clone(), imu_path.clone()]
        .into_iter()
        .chain(frame_paths)
        .chain(response.clone())
        .collect();
    Ok(LoadedCapture {
        camera: spec.camera,
        files: spec.frames.iter().map(|f| f.file.clone()).collect(),
        frames,
        ln_t,
        q_imu,
        q_prior,
        prior_weights,
        times: spec.frames.iter().map(|f| f.t - log.times()[0]).collect(),
        response,
        files_read,
        clip,
        noise: std::sync::OnceLock::new(),
    })
}

/// A time for a message: to the microsecond, trailing zeros dropped
/// (`-0.005`, never 300 digits of `-1e-300`).
fn short_seconds(t: f64) -> String {
    let s = format!("{t:.6}");
    let s = s.trim_end_matches('0').trim_end_matches('.');
    if s == "-0" {
        "0".to_string()
    } else {
        s.to_string()
    }
}

/// What a merge produced.
pub struct MergeOutcome {
    /// The merged map and texel states.
    pub merged: Merged,
    /// The report (as written with `--report`).
    pub report: Value,
}

fn quat_json(q: DQuat) -> Value {
    json!([q.w, q.x, q.y, q.z])
}

/// Reads a capture, merges it and writes the map, coverage and report.
pub fn run_merge(job: &MergeJob, report: &dyn JobReport) -> Result<MergeOutcome, CaptureJobError> {
    let started = Instant::now();
    io::Format::from_path(&job.output)?;
    check_output(&job.output)?;
    for p in job.coverage.iter().chain(&job.report) {
        check_output(p)?;
    }
    let targets: Vec<&Path> = std::iter::once(job.output.as_path())
        .chain(job.coverage.as_deref())
        .chain(job.report.as_deref())
        .collect();
    for (k, a) in targets.iter().enumerate() {
        if targets[..k].contains(a) {
            return Err(IoError::Write {
                path: a.to_path_buf(),
                source: std::io::Error::other("named for two outputs of the same run"),
            }
            .into());
        }
    }
    let cap = load_capture_with(&job.capture, job.outside_paths, report)?;
    let inputs: Vec<PathBuf> = cap
        .files_read
        .iter()
        .cloned()
        .chain(job.response.clone())
        .collect();
    refuse_overwrite(targets.iter().copied(), &inputs)?;
    // Staged once the inputs are known good: a bad input leaves not even
    // a staging folder behind.
    let staged = StagedOutputs::new(&targets, "capture-merge")?;
    let named = job.response.clone().or(cap.response.clone());
    let clip = cap.clip.clip;
    // Frames start where the IMU puts them (CONVENTIONS section 6).
    let placed: Vec<Placed> = cap
        .frames
        .iter()
        .zip(&cap.q_imu)
        .zip(&cap.ln_t)
        .map(|((frame, &q), &ln_t)| Placed { frame, q, ln_t })
        .collect();
    let (response, source, samples): (InverseResponse, ResponseSource, Option<usize>) = match named
    {
        Some(path) => {
            let (r, warnings) = read_response_file(&path)?;
            for w in warnings {
                report.warn(&w);
            }
            (r, ResponseSource::File(path), None)
        }
        None => {
            let rec = recover_response(&placed, &cap.camera, DEFAULT_LAMBDA, &clip, cap.noise()).ok_or_else(|| {
                frame_err(
                    &job.capture,
                    "no response given and no scene point is seen at two exposures to recover one; pass --response FILE",
                )
            })?;
            (rec.response, ResponseSource::Capture, Some(rec.samples))
        }
    };
    let refined: Option<Refinement> = match job.refine {
        Refine::None => None,
        Refine::Features => {
            report.output_started("refine", 1);
            let input: Vec<RefineFrame> = placed
                .iter()
                .zip(&cap.q_prior)
                .zip(&cap.times)
                .zip(cap.noise())
                .zip(&cap.prior_weights)
                .map(|((((p, &prior), &t), noise), weights)| RefineFrame {
                    frame: p.frame,
                    imu: p.q,
                    prior,
                    t,
                    noise: noise[1],
                    weights,
                })
                .collect();
            let r = refine(&input, &cap.camera, &response, &clip);
            report.advance(1);
            report.output_finished();
            Some(r)
        }
    };
    let placed: Vec<Placed> = match &refined {
        None => placed,
        Some(r) => placed
            .iter()
            .zip(&r.frames)
            .map(|(p, r)| Placed { q: r.q, ..*p })
            .collect(),
    };
    // A response recovered from the capture is recovered again once the
    // frames are refined: recovery pairs the pixels that land on the same
    // direction, and the IMU's placement pairs pixels degrees apart (16
    // pixels of a 640 x 480 frame at 1.5 degrees), which bends the curve
    // away from code 128 and casts the map (blue -3 % in
    // scripts/pipeline.sh's capture before this pass).
    let (response, samples) = match (&source, &refined) {
        (ResponseSource::Capture, Some(_)) => {
            match recover_response(&placed, &cap.camera, DEFAULT_LAMBDA, &clip, cap.noise()) {
                Some(rec) => (rec.response, Some(rec.samples)),
                None => (response, samples),
            }
        }
        _ => (response, samples),
    };
    let height = job.width / 2;
    report.output_started("merge", height as u64);
    let merged = merge(
        &placed,
        &cap.camera,
        &response,
        &clip,
        job.width,
        job.fill,
        &|n| report.advance(n),
    );
    report.output_finished();
    let frames_json: Vec<Value> = cap
        .files
        .iter()
        .zip(&cap.q_imu)
        .enumerate()
        .map(|(k, (f, &q))| match &refined {
            None => json!({"file": f, "q_imu": quat_json(q), "q_refined": quat_json(q),
                           "correction_deg": 0.0, "inliers": Value::Null, "refined": false}),
            Some(r) => {
                let r = &r.frames[k];
                json!({"file": f, "q_imu": quat_json(q), "q_refined": quat_json(r.q),
                       "correction_deg": angle_between_deg(q, r.q),
                       "inliers": r.inliers, "edges": r.edges, "refined": r.linked,
                       "rejected": r.unlinked.map(|u| u.describe())})
            }
        })
        .collect();
    if let Some(r) = &refined {
        let alone = r.frames.iter().filter(|x| !x.linked).count();
        if alone > 0 {
            report.warn(&format!(
                "{}: {alone} of {} frames matched no other frame and keep their IMU orientation{}, or follow the bracket mates they share IMU samples with (see the report's refinement)",
                job.capture.display(),
                r.frames.len(),
                match r.model {
                    Model::Drift { .. } => ", less the IMU's drift",
                    _ => "",
                }
            ));
        }
    }
    let mut response_doc = response_json(&response);
    match &source {
        ResponseSource::File(p) => response_doc["source"] = json!(p.display().to_string()),
        ResponseSource::Capture => {
            response_doc["source"] = json!("capture");
            response_doc["samples"] = json!(samples);
        }
    }
    let doc = json!({
        "tool": "capture-merge",
        "version": env!("CARGO_PKG_VERSION"),
        "capture": job.capture.display().to_string(),
        "output": job.output.display().to_string(),
        "width": job.width,
        "height": height,
        "refine": match job.refine { Refine::Features => "features", Refine::None => "none" },
        "refinement": refined.as_ref().map(refinement_json),
        "clip": {"margin": cap.clip.clip.margin, "samples": cap.clip.samples},
        "frames": frames_json,
        "response": response_doc,
        "coverage": merged.coverage,
        "saturated": merged.saturated,
        "seconds": started.elapsed().as_secs_f64(),
    });
    let out = &job.output;
    io::write_map(&merged.map, &staged.path(out), &WriteOptions::default())
        .map_err(|e| staged.rename_error(out, e))?;
    if let Some(p) = &job.coverage {
        io::write_frame(
            &staged.path(p),
            &coverage_image(&merged, job.width, job.fill),
        )
        .map_err(|e| staged.rename_error(p, e))?;
    }
    if let Some(p) = &job.report {
        write_json(&staged.path(p), &doc).map_err(|e| staged.rename_error(p, e))?;
    }
    let last: Vec<&str> = job
        .report
        .iter()
        .filter_map(|p| p.file_name().and_then(|n| n.to_str()))
        .collect();
    staged.commit(&targets, &last)?;
    Ok(MergeOutcome {
        merged,
        report: doc,
    })
}

/// The report's account of a refinement: what was done with the IMU and
/// why, and the measured noise levels.
fn refinement_json(r: &Refinement) -> Value {
    let confidence = 100.0 * crate::capture::refine::solve::DRIFT_CONFIDENCE;
    let test = |chi2: f64, redundancy: f64| {
        format!(
            "chi-square {chi2:.1}, against {:.1} for 3 and {redundancy:.0} degrees of freedom (3 times F's quantile, the IMU's noise being measured)",
            crate::capture::refine::solve::drift_threshold(redundancy.max(1.0))
        )
    };
    let (model, why, drift) = match r.model {
        Model::Drift {
            rate,
            standard_error,
            chi2,
            redundancy,
        } => (
            "drift",
            format!(
                "the IMU's drift differs from zero at {confidence} % confidence ({}): removed",
                test(chi2, redundancy)
            ),
            json!({"deg_per_s": [rate.x.to_degrees(), rate.y.to_degrees(), rate.z.to_degrees()],
                   "standard_error_deg_per_s": standard_error.to_degrees(), "chi2": chi2,
                   "redundancy": redundancy}),
        ),
        Model::Offset { chi2, redundancy } => (
            "offset",
            format!(
                "the drift the matched frames show ({}) does not differ from zero at {confidence} % confidence: each matched set keeps the IMU's mean orientation",
                test(chi2, redundancy)
            ),
            json!({"chi2": chi2, "redundancy": redundancy}),
        ),
        Model::None if r.edges > 0 => (
            "none",
            format!(
                "{} pairs matched, but none agreed with the IMU and the other pairs: every frame keeps its IMU orientation",
                r.edges
            ),
            Value::Null,
        ),
        Model::None => (
            "none",
            "no pair of frames matched: every frame keeps its IMU orientation".to_string(),
            Value::Null,
        ),
    };
    let finite = |v: f64| if v.is_finite() { json!(v) } else { Value::Null };
    json!({
        "model": model,
        "why": why,
        "drift": drift,
        "pairs": r.pairs,
        "edges": r.edges,
        "edges_kept": r.kept,
        "sets": r.sets,
        "rounds": r.rounds,
        "match_noise_px": finite(r.match_noise_px),
        "imu_noise_deg": finite(r.imu_noise_deg),
    })
}

/// Coverage colour of a texel seen by at least one frame, unclipped.
pub const COVERAGE_SEEN: [u8; 3] = [255, 255, 255];
/// A texel clipped in every frame that saw it: a lower bound.
pub const COVERAGE_SATURATED: [u8; 3] = [255, 0, 0];
/// A texel no frame saw, filled by `--fill nearest` or `blur`.
pub const COVERAGE_FILLED: [u8; 3] = [0, 0, 255];
/// A texel no frame saw, left 0 (`--fill none`).
pub const COVERAGE_UNSEEN: [u8; 3] = [0, 0, 0];

/// The coverage PNG: one pixel per texel, coloured by what became of it.
/// Unseen texels are black when left 0 and blue when filled (red 0 in
/// both, so "seen" is "red channel non-zero").
fn coverage_image(m: &Merged, width: usize, fill: Fill) -> io::Frame8 {
    let codes = m
        .state
        .iter()
        .flat_map(|s| match (s, fill) {
            (TexelState::Seen, _) => COVERAGE_SEEN,
            (TexelState::Saturated, _) => COVERAGE_SATURATED,
            (TexelState::Unseen, Fill::None) => COVERAGE_UNSEEN,
            (TexelState::Unseen, Fill::Nearest | Fill::Blur) => COVERAGE_FILLED,
        })
        .collect();
    io::Frame8 {
        width,
        height: width / 2,
        codes,
    }
}

// ----------------------------------------------------------------- simulate

/// `capture-simulate PROBE -o DIR`.
#[derive(Clone, Debug)]
pub struct SimulateJob {
    /// The probe.
    pub probe: PathBuf,
    /// The capture folder (created if missing).
    pub out_dir: PathBuf,
    /// Everything about the capture.
    pub options: SimOptions,
    /// Frame format: `png` or `jpg`.
    pub format: String,
    /// The `response.json` the curve was read from, when it was one (an
    /// input the capture may not replace).
    pub response_file: Option<PathBuf>,
}

/// Simulates a capture and writes `capture.json`, `imu.csv`, the frames,
/// `truth.json` and `response_truth.json` (the curve's inverse response).
pub fn run_simulate(job: &SimulateJob, report: &dyn JobReport) -> Result<Value, CaptureJobError> {
    let written: Vec<PathBuf> = [
        "capture.json",
        "imu.csv",
        "truth.json",
        "response_truth.json",
    ]
    .iter()
    .map(|n| job.out_dir.join(n))
    .chain(
        (0..job.options.path.len() * job.options.bracket.len())
            .map(|k| job.out_dir.join(format!("frames/{k:04}.{}", job.format))),
    )
    .collect();
    let inputs: Vec<PathBuf> = std::iter::once(job.probe.clone())
        .chain(job.response_file.clone())
        .collect();
    refuse_overwrite(written.iter().map(PathBuf::as_path), &inputs)?;
    let probe = io::read_map(&job.probe, &ReadOptions::default())?;
    if let Some((count, first)) = super::non_finite(&probe) {
        return Err(frame_err(
            &job.probe,
            format!(
                "{} NaN or infinite (the first at {first})",
                super::texels(count, ["is", "are"])
            ),
        )
        .into());
    }
    // Staged before the long part, so an unusable folder fails at once;
    // nothing in the folder changes until every file is written.
    let staging =
        Staging::new(&job.out_dir, "capture-simulate").map_err(|source| IoError::Write {
            path: job.out_dir.clone(),
            source,
        })?;
    report.output_started("simulate", job.options.path.len() as u64);
    let sim = simulate(&probe, &job.options);
    report.output_finished();
    staging.folder("frames")?;
    let cam = &job.options.camera;
    let mut frames_json = Vec::new();
    let mut truth_frames = Vec::new();
    for (k, f) in sim.frames.iter().enumerate() {
        let file = format!("frames/{k:04}.{}", job.format);
        io::write_frame(
            &staging.path(&file),
            &io::Frame8 {
                width: f.frame.width,
                height: f.frame.height,
                codes: f.frame.codes.clone(),
            },
        )
        .map_err(|e| staging.rename_error(e))?;
        frames_json.push(json!({"file": file, "t": f.t, "exposure_s": f.exposure_s}));
        truth_frames.push(json!({"file": file, "q_wxyz": quat_json(f.q_true)}));
    }
    let mut csv = String::from("t,qw,qx,qy,qz\n");
    for (t, q) in &sim.imu {
        csv.push_str(&format!(
            "{t:.4},{:.9},{:.9},{:.9},{:.9}\n",
            q.w, q.x, q.y, q.z
        ));
    }
    let imu_path = staging.path("imu.csv");
    io::write_atomic(&imu_path, |w| {
        use std::io::Write;
        w.write_all(csv.as_bytes())
            .map_err(|e| IoError::write(&imu_path, e))
    })
    .map_err(|e| staging.rename_error(e))?;
    let capture = json!({
        // Rounded: the field of view is printed as typed, not as fx gives it back.
        "camera": {"width": cam.width, "height": cam.height, "hfov_deg": (cam.hfov_deg() * 1e9).round() / 1e9},
        "frames": frames_json,
        "imu": "imu.csv",
        "response": Value::Null,
    });
    write_json(&staging.path("capture.json"), &capture).map_err(|e| staging.rename_error(e))?;
    let mut response = response_json(&sim.response);
    response["curve"] = json!(match &job.options.curve {
        Curve::Gamma22 => "gamma2.2",
        Curve::SCurve => "scurve",
        Curve::Table(_) => "table",
    });
    write_json(&staging.path("response_truth.json"), &response)
        .map_err(|e| staging.rename_error(e))?;
    let truth = json!({
        "probe": job.probe.display().to_string(),
        "frames": truth_frames,
        "response": "response_truth.json",
        "orientations": job.options.path.len(),
        "bracket": job.options.bracket,
        "noise": job.options.noise,
        "imu_noise_deg": job.options.imu_noise_deg,
        "imu_drift_deg": job.options.imu_drift_deg,
        "seed": job.options.seed,
    });
    write_json(&staging.path("truth.json"), &truth).map_err(|e| staging.rename_error(e))?;
    staging.commit(&["capture.json", "truth.json"])?;
    Ok(truth)
}
