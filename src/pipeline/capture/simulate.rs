//! `capture-simulate`: capture sets rendered from a known probe, with
//! `truth.json` beside them.
//!
//! What `capture.json` says is what was simulated: its `camera` object is
//! the job's [`SimulateJob::camera_json`], the one the simulated camera
//! was read from ([`crate::capture::simulate::camera_of`], through the
//! parser `capture-merge` uses); a sweep's frames carry `t` and the
//! capture names `imu.csv`; a panoramic head's frames carry `yaw_deg`,
//! `pitch_deg`, `roll_deg` (and `pose_sigma_deg` when the stated poses
//! were perturbed), with no `t`, no `imu` key and no `imu.csv`.
//!
//! A phone's sweep (issue 24, [`crate::capture::simulate_phone`]) names
//! its log's `imu_format`, `camera_to_device` and `accelerometer`
//! (`acc.csv`) in `capture.json`; its log is `imu.csv` in every format.
//! Frames stored with an EXIF orientation
//! ([`crate::capture::simulate_exif`]) are written rotated with the tag.
//! `truth.json` records the phone's options (`imu_format`,
//! `camera_to_device`, `accelerometer`, `motion`, `time_offset_s`,
//! `exif_orientation`) and the log world's yaw (`log_world_yaw_deg`,
//! for the logs that know no north) when any is not the default; the
//! clock offset is never in `capture.json`.

use super::*;
use crate::capture::device::CameraToDevice;
use crate::capture::set::logs::ImuFormat;
use crate::capture::simulate::Rig;
use crate::capture::simulate_exif::{encode_with_orientation, stored_frame};
use crate::capture::simulate_phone::{
    format_name, orientation_csv, vector_csv, ImuLog, Motion, Phone,
};

/// `capture-simulate PROBE -o DIR`.
#[derive(Clone, Debug)]
pub struct SimulateJob {
    /// The probe.
    pub probe: PathBuf,
    /// The capture folder (created if missing).
    pub out_dir: PathBuf,
    /// `capture.json`'s `camera` object; `options.camera` and
    /// `options.vignetting` are what it reads as
    /// ([`crate::capture::simulate::camera_of`]).
    pub camera_json: Value,
    /// Everything about the capture.
    pub options: SimOptions,
    /// Frame format: `png` or `jpg`.
    pub format: String,
    /// The `response.json` the curve was read from, when it was one (an
    /// input the capture may not replace).
    pub response_file: Option<PathBuf>,
    /// The EXIF orientation the frames are stored with (1 to 8), or
    /// `None` for upright frames with no EXIF.
    pub exif_orientation: Option<u8>,
}

/// `camera_to_device` as `capture.json` names it.
fn camera_to_device_json(c: CameraToDevice) -> Value {
    match c {
        CameraToDevice::RearPortrait => json!("rear-portrait"),
        CameraToDevice::RearLandscapeLeft => json!("rear-landscape-left"),
        CameraToDevice::RearLandscapeRight => json!("rear-landscape-right"),
        CameraToDevice::FrontPortrait => json!("front-portrait"),
        CameraToDevice::Rotation(q) => json!([q.w, q.x, q.y, q.z]),
    }
}

/// Writes `bytes` to `path` atomically.
fn write_bytes(path: &Path, bytes: &[u8]) -> Result<(), IoError> {
    io::write_atomic(path, |w| {
        use std::io::Write;
        w.write_all(bytes).map_err(|e| IoError::write(path, e))
    })
}

/// Simulates a capture and writes `capture.json`, `imu.csv` (a sweep's),
/// the frames, `truth.json` and `response_truth.json` (the curve's
/// inverse response).
pub fn run_simulate(job: &SimulateJob, report: &dyn JobReport) -> Result<Value, CaptureJobError> {
    let sweep = matches!(job.options.rig, Rig::Sweep { .. });
    let phone = job.options.phone;
    let accelerometer = sweep && phone.format == ImuFormat::Gyroscope && phone.accelerometer;
    let views = job.options.rig.len();
    let written: Vec<PathBuf> = [
        "capture.json",
        "imu.csv",
        "acc.csv",
        "truth.json",
        "response_truth.json",
    ]
    .iter()
    .filter(|n| (sweep || **n != "imu.csv") && (accelerometer || **n != "acc.csv"))
    .map(|n| job.out_dir.join(n))
    .chain(
        (0..views * job.options.bracket.len())
            .map(|k| job.out_dir.join(format!("frames/{k:04}.{}", job.format))),
    )
    .collect();
    let inputs: Vec<PathBuf> = std::iter::once(job.probe.clone())
        .chain(job.response_file.clone())
        .collect();
    refuse_overwrite(written.iter().map(PathBuf::as_path), &inputs)?;
    let probe = io::read_map(&job.probe, &ReadOptions::default())?;
    if let Some((count, first)) = crate::pipeline::non_finite(&probe) {
        return Err(frame_err(
            &job.probe,
            format!(
                "{} NaN or infinite (the first at {first})",
                crate::pipeline::texels(count, ["is", "are"])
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
    report.output_started("simulate", views as u64);
    let sim = simulate(&probe, &job.options);
    report.output_finished();
    staging.folder("frames")?;
    let mut frames_json = Vec::new();
    let mut truth_frames = Vec::new();
    for (k, f) in sim.frames.iter().enumerate() {
        let file = format!("frames/{k:04}.{}", job.format);
        let frame_path = staging.path(&file);
        match job.exif_orientation {
            None => io::write_frame(
                &frame_path,
                &io::Frame8 {
                    width: f.frame.width,
                    height: f.frame.height,
                    codes: f.frame.codes.clone(),
                },
            ),
            Some(tag) => {
                let stored = stored_frame(&f.frame, tag).ok_or_else(|| {
                    frame_err(&frame_path, format!("EXIF orientation {tag} is not 1 to 8"))
                })?;
                let bytes = encode_with_orientation(&stored, tag, job.format == "jpg")
                    .map_err(|e| frame_err(&frame_path, e))?;
                write_bytes(&frame_path, &bytes)
            }
        }
        .map_err(|e| staging.rename_error(e))?;
        frames_json.push(match f.pose {
            None => json!({"file": file, "t": f.t, "exposure_s": f.exposure_s}),
            Some(p) => {
                let mut frame = json!({
                    "file": file,
                    "exposure_s": f.exposure_s,
                    "yaw_deg": p.yaw_deg,
                    "pitch_deg": p.pitch_deg,
                    "roll_deg": p.roll_deg,
                });
                if p.sigma_deg > 0.0 {
                    frame["pose_sigma_deg"] = json!(p.sigma_deg);
                }
                frame
            }
        });
        truth_frames.push(json!({"file": file, "q_wxyz": quat_json(f.q_true)}));
    }
    let yaw = sim.log_world_yaw_deg.unwrap_or(0.0);
    let mut logs: Vec<(&str, String)> = Vec::new();
    match &sim.imu {
        None => {}
        Some(ImuLog::Orientations(samples)) => {
            if let Some(csv) = orientation_csv(samples, phone.format, phone.camera_to_device, yaw) {
                logs.push(("imu.csv", csv));
            }
        }
        Some(ImuLog::Rates { gyro, accel }) => {
            logs.push(("imu.csv", vector_csv("t,wx,wy,wz", gyro)));
            if let Some(a) = accel {
                logs.push(("acc.csv", vector_csv("t,ax,ay,az", a)));
            }
        }
    }
    for (name, csv) in &logs {
        write_bytes(&staging.path(name), csv.as_bytes()).map_err(|e| staging.rename_error(e))?;
    }
    let mut capture = json!({
        "camera": job.camera_json,
        "frames": frames_json,
        "response": Value::Null,
    });
    if sim.imu.is_some() {
        capture["imu"] = json!("imu.csv");
        if phone.format != ImuFormat::Lightprobe {
            capture["imu_format"] = json!(format_name(phone.format));
            capture["camera_to_device"] = camera_to_device_json(phone.camera_to_device);
        }
        if accelerometer {
            capture["accelerometer"] = json!("acc.csv");
        }
    }
    write_json(&staging.path("capture.json"), &capture).map_err(|e| staging.rename_error(e))?;
    let mut response = response_json(&sim.response);
    response["curve"] = json!(match &job.options.curve {
        Curve::Gamma22 => "gamma2.2",
        Curve::SCurve => "scurve",
        Curve::Table(_) => "table",
    });
    write_json(&staging.path("response_truth.json"), &response)
        .map_err(|e| staging.rename_error(e))?;
    let mut truth = json!({
        "probe": job.probe.display().to_string(),
        "frames": truth_frames,
        "response": "response_truth.json",
        "orientations": views,
        "bracket": job.options.bracket,
        "noise": job.options.noise,
        "seed": job.options.seed,
    });
    match &job.options.rig {
        Rig::Sweep {
            imu_noise_deg,
            imu_drift_deg,
            ..
        } => {
            truth["rig"] = json!("sweep");
            truth["imu_noise_deg"] = json!(imu_noise_deg);
            truth["imu_drift_deg"] = json!(imu_drift_deg);
        }
        Rig::Head { pose_noise_deg, .. } => {
            truth["rig"] = json!("head");
            truth["pose_noise_deg"] = json!(pose_noise_deg);
        }
    }
    if (sweep && phone != Phone::default()) || job.exif_orientation.is_some() {
        truth["imu_format"] = json!(format_name(phone.format));
        truth["camera_to_device"] = camera_to_device_json(phone.camera_to_device);
        truth["accelerometer"] = json!(accelerometer);
        if accelerometer {
            truth["accelerometer_noise"] = json!(phone.accelerometer_noise);
            truth["lever_arm_m"] = json!(phone.lever_arm_m);
        }
        truth["motion"] = match phone.motion {
            Motion::Hold => json!("hold"),
            Motion::Sweep { deg_per_s, turn_s } => json!(format!("sweep:{deg_per_s}:{turn_s}")),
        };
        truth["time_offset_s"] = json!(phone.time_offset_s);
        truth["exif_orientation"] = json!(job.exif_orientation.unwrap_or(1));
        if let Some(yaw) = sim.log_world_yaw_deg {
            truth["log_world_yaw_deg"] = json!(yaw);
        }
    }
    write_json(&staging.path("truth.json"), &truth).map_err(|e| staging.rename_error(e))?;
    staging.commit(&["capture.json", "truth.json"])?;
    Ok(truth)
}
