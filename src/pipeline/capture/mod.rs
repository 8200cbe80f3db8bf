//! `capture-merge` and `capture-simulate`: capture sets in, maps, reports
//! and capture sets out.
//!
//! - `calibrate`: a static bracket to a camera response;
//! - `load`: a capture folder read and checked, every frame placed;
//! - `merge`: a loaded capture to a map, its coverage and its report;
//! - `simulate`: a known probe to a capture folder and its truth;
//! - `staged`: the outputs, staged in each one's folder and committed
//!   together.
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

mod calibrate;
mod load;
mod merge;
mod simulate;
mod staged;

pub use calibrate::{run_calibrate, CalibrateJob};
pub use load::{load_capture, load_capture_with, LoadedCapture};
pub use merge::{
    run_merge, MergeJob, MergeOutcome, Refine, ResponseSource, TimeOffset, COVERAGE_SATURATED,
    COVERAGE_SEEN, COVERAGE_UNSEEN,
};
pub use simulate::{run_simulate, SimulateJob};
// What the parts share: each reads the others' helpers through `super`.
use merge::quat_json;
use staged::StagedOutputs;

use crate::capture::calibrate::{calibrate, Calibration};
use crate::capture::camera::Camera;
use crate::capture::clip::{Clip, ClipMeasure};
use crate::capture::device;
use crate::capture::gravity::Accelerometer;
use crate::capture::merge::{merge, Fill, Merged, Placed, TexelState};
use crate::capture::noise::frame_noise;
use crate::capture::orientation::angle_between_deg;
use crate::capture::orientation::{prior_half_s, ImuLog, LogEnd};
use crate::capture::recover::recover_response;
use crate::capture::refine::{refine, Model, Priors, RefineFrame, Refinement};
use crate::capture::response::{InverseResponse, DEFAULT_LAMBDA};
use crate::capture::set::logs::{
    parse_accelerometer_log, parse_android_log, parse_gyroscope_log, parse_ios_log, AccelFormat,
    ImuFormat, ImuSource,
};
use crate::capture::set::{
    camera_lacks_focal, capture_json_value, parse_capture_value, parse_exposures_txt,
    parse_imu_csv, parse_response_json, resolve_in_folder, response_json, CaptureError,
    Orientation, OutsidePaths, VignettingSpec, CAPTURE_JSON_MAX_BYTES, EXPOSURES_MAX_BYTES,
    IMU_MAX_BYTES, RESPONSE_MAX_BYTES,
};
use crate::capture::simulate::{simulate, Curve, SimOptions};
use crate::capture::vignetting::Vignetting;
use crate::capture::Frame;
use crate::io::{self, IoError, Limits, ReadOptions, WriteOptions};
use crate::pipeline::staging::{refuse_overwrite, Overwrite, Staging};
use crate::pipeline::JobReport;
use glam::{DQuat, DVec3};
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
) -> Result<(Frame, io::FrameExif), CaptureJobError> {
    let file = io::open_frame(path, &Limits::default())?;
    let (w, h) = (file.width(), file.height());
    if expected.is_some_and(|e| e != (w, h)) {
        return Err(frame_err(path, mismatch(w, h)).into());
    }
    let exif = file.exif().clone();
    let f = file.decode()?;
    Ok((
        Frame {
            width: f.width,
            height: f.height,
            codes: f.codes,
        },
        exif,
    ))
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
