//! `capture-simulate`'s command line: its flags, their help and the range
//! checks of their values (the first level of checking; the combinations
//! of flags, and the camera through `capture-merge`'s own parser, are the
//! second, in `capture-simulate.rs`).

use crate::cli;
use clap::{Parser, ValueEnum};
use lightprobe::capture::device::CameraToDevice;
use lightprobe::capture::set::logs::ImuFormat;
use lightprobe::capture::simulate::LensSpec;
use lightprobe::capture::simulate_phone::{Motion, DEFAULT_TURN_S};
use std::path::PathBuf;

/// Most views a path or a head may have.
pub const MAX_VIEWS: usize = 10000;
/// The widest field a pinhole or Brown-Conrady lens is simulated at,
/// degrees (the frame's corners run off to infinity at 180).
pub const MAX_PINHOLE_FOV_DEG: f64 = 170.0;
/// The widest field a fisheye has, degrees: every direction.
pub const MAX_FISHEYE_FOV_DEG: f64 = 360.0;

/// Render a capture set (capture.json, frames/, and an imu.csv or a
/// panoramic head's poses) from a known HDR probe through a pinhole,
/// Brown-Conrady or fisheye lens: supersampled pixels (black outside a
/// fisheye's image circle), Hugin's vignetting, an auto exposure per
/// orientation (the mean luminance of the pixels seen to 0.18 of the clip
/// level) or a bracket of multiples of it, a response curve, Gaussian
/// noise, 8-bit quantisation and clipping; then a noisy, drifting IMU
/// log at 100 Hz (--rig sweep) or each frame's stated head pose (--rig
/// head:N). Writes truth.json ({"probe", "frames": [{"file", "q_wxyz"}]})
/// and response_truth.json (the curve's inverse response) beside it.
#[derive(Parser, Debug)]
#[command(
    about = "Render a realistic capture set (frames through a lens, exposures, a noisy IMU log or the poses of a panoramic head) from a known HDR probe, with its ground truth, for capture-merge",
    after_help = "Exit status: 0 ok, 1 error, 2 usage error."
)]
pub struct Args {
    /// The probe (.hdr, .exr; equirect 2:1 or cross 4:3).
    pub probe: PathBuf,

    /// The capture folder (created if missing).
    #[arg(short = 'o', long = "output", value_name = "DIR")]
    pub out_dir: PathBuf,

    /// How the camera is turned: sweep, hand-held along --path with an
    /// IMU log (imu.csv); head:N, a panoramic head on a tripod with no
    /// IMU: N yaws 360 k / N at pitch 0 (k = 0 .. N-1), then the zenith
    /// (pitch 90) and the nadir (pitch -90), each with the whole
    /// --exposure bracket, and every frame's yaw_deg, pitch_deg and
    /// roll_deg in capture.json (--path, --orientations, --imu-noise-deg
    /// and --imu-drift-deg are a sweep's).
    #[arg(long, value_name = "sweep|head:N", default_value = "sweep", value_parser = parse_rig)]
    pub rig: RigArg,

    /// A sweep's path: rings, horizontal rings at elevations spaced for 20
    /// % overlap plus both poles (36 orientations at the default camera);
    /// spiral, a golden-angle spiral from pole to pole.
    #[arg(long, value_enum, default_value = "rings")]
    pub path: PathArg,

    /// A sweep's orientations: for spiral, how many [default: as many as
    /// rings]; for rings, only the first N of the path (a partial
    /// capture).
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u32).range(1..=MAX_VIEWS as i64))]
    pub orientations: Option<u32>,

    /// The lens, with OpenCV's coefficients in OpenCV's order: pinhole;
    /// brown-conrady:K1,K2,P1,P2,K3 (calibrateCamera's radial-tangential
    /// model, its focal length from --hfov-deg as a pinhole's); or
    /// fisheye:K1,K2,K3,K4[,RADIUS_PX] (cv::fisheye's polynomial in the
    /// angle from the axis, theta_d = theta (1 + K1 theta^2 + ... + K4
    /// theta^8), its image circle of RADIUS_PX pixels [default: the
    /// largest that fits, min(W, H) / 2] filled by the --hfov-deg field).
    /// Centred on the frame. Coefficients that fold the image are a usage
    /// error.
    #[arg(long, value_name = "pinhole|brown-conrady:K1,K2,P1,P2,K3|fisheye:K1,K2,K3,K4[,RADIUS_PX]", default_value = "pinhole", value_parser = parse_lens)]
    pub lens: LensArg,

    /// Field of view in degrees: horizontal for pinhole and brown-conrady
    /// (above 1, below 170; fx = fy = (W / 2) / tan(hfov / 2)); for a
    /// fisheye, the full field of its image circle (above 1, up to 360).
    #[arg(long, value_name = "DEG", default_value_t = 60.0, value_parser = parse_fov)]
    pub hfov_deg: f64,

    /// Vignetting: every pixel's radiance times Hugin's gain 1 + V1 r^2 +
    /// V2 r^4 + V3 r^6 at its centre, r its distance from the frame's
    /// centre over the half-diagonal, before exposure (written to
    /// capture.json as camera.vignetting) [default: none]. A gain that
    /// reaches 0 within the frame is a usage error.
    #[arg(long, value_name = "V1,V2,V3", allow_hyphen_values = true, value_parser = parse_vignetting)]
    pub vignetting: Option<[f64; 3]>,

    /// Frame size WxH.
    #[arg(long, value_name = "WxH", default_value = "640x480", value_parser = parse_size)]
    pub frame_size: (usize, usize),

    /// auto (one frame per orientation) or bracket:M1,M2,... (one frame
    /// per multiple of the auto exposure at every orientation).
    #[arg(long, value_name = "auto|bracket:M,...", default_value = "auto", value_parser = parse_exposure)]
    pub exposure: Bracket,

    /// gamma2.2 (s = x^(1/2.2)), scurve (s = x^2.4 / (x^2.4 + 0.18^2.4)),
    /// or a response.json file whose curve is inverted.
    #[arg(long, value_name = "gamma2.2|scurve|FILE", default_value = "gamma2.2")]
    pub response: String,

    /// Standard deviation of Gaussian noise on the [0, 1] signal before
    /// 8-bit quantisation.
    #[arg(long, value_name = "SIGMA", default_value_t = 0.0, value_parser = parse_nonneg)]
    pub noise: f64,

    /// A sweep's white IMU noise, degrees: every 100 Hz sample is turned
    /// by its own random rotation (three independent Gaussian components
    /// of standard deviation A / sqrt(3), so the angle's RMS is A),
    /// independent from sample to sample, as a raw orientation sensor's.
    #[arg(long, value_name = "A", default_value_t = 0.0, value_parser = parse_nonneg)]
    pub imu_noise_deg: f64,

    /// A sweep's IMU drift at the end of the log, degrees: a ramp about
    /// one random axis from 0 at the start (a constant gyroscope bias
    /// integrated).
    #[arg(long, value_name = "B", default_value_t = 0.0, value_parser = parse_nonneg)]
    pub imu_drift_deg: f64,

    /// A head's pose error, degrees (--rig head:N only): the orientation
    /// is exactly the head's setting, and the pose each view's frames
    /// state is it turned by one random rotation (three independent
    /// Gaussian components of standard deviation A / sqrt(3), RMS angle
    /// A), written as yaw, pitch and roll with pose_sigma_deg A (when A >
    /// 0; 0 states the settings exactly, and capture-merge assumes 1
    /// degree).
    #[arg(long, value_name = "A", default_value_t = 0.0, value_parser = parse_nonneg)]
    pub pose_noise_deg: f64,

    /// A sweep's log format (issue 24; written to imu.csv and named in
    /// capture.json's imu_format): lightprobe, t,qw,qx,qy,qz camera to
    /// world; android-rotation-vector, timestamp_ns,x,y,z,w from device
    /// axes to east-north-up (north along -Z); android-game-rotation-vector
    /// and ios-attitude (t,x,y,z,w in seconds, to Core Motion's
    /// xArbitraryZVertical), the same to a z-up world turned by a random
    /// yaw (truth.json's log_world_yaw_deg: a merge's map is the probe
    /// turned by it about +Y); gyroscope, t,wx,wy,wz rad/s in device axes,
    /// starting with the device still for 1 s (--imu-drift-deg is then a
    /// constant bias of B / T about a random device axis, T the log's
    /// length; --imu-noise-deg white rate noise of RMS A deg/s per sample),
    /// at the identity (camera upright, looking along -Z) unless
    /// --accelerometer.
    #[arg(long, value_enum, default_value = "lightprobe")]
    pub imu_format: ImuFormatArg,

    /// Also write acc.csv (t,ax,ay,az, m/s^2, Android's sign: +9.80665
    /// along the device's up axis at rest) and name it in capture.json
    /// (--imu-format gyroscope only): the device then starts still at the
    /// first view, and the merge finds its tilt from gravity (over the
    /// still interval, and at every frame taken still).
    #[arg(long)]
    pub accelerometer: bool,

    /// The accelerometer's white noise, m/s^2 per sample and axis
    /// (--accelerometer; a phone-class sensor at 100 Hz by default).
    #[arg(long, value_name = "M_S2", default_value_t = lightprobe::capture::simulate_phone::DEFAULT_ACCEL_NOISE, value_parser = parse_nonneg)]
    pub accelerometer_noise: f64,

    /// How far in front of the pivot the camera is turned, metres
    /// (--accelerometer): a hand sweeps a phone about the body holding
    /// it, so the accelerometer reads the turn's centripetal and angular
    /// accelerations as well as gravity; 0 turns it about its own centre.
    #[arg(long, value_name = "M", default_value_t = lightprobe::capture::simulate_phone::DEFAULT_LEVER_ARM_M, value_parser = parse_nonneg)]
    pub lever_arm: f64,

    /// How the camera sits in the device (a phone's --imu-format, not
    /// lightprobe's), written to capture.json's camera_to_device: the log
    /// is in the device's axes. rear-portrait (the identity),
    /// rear-landscape-left (the device turned counter-clockwise, its top
    /// to the photo's left), rear-landscape-right, front-portrait.
    #[arg(long, value_enum, default_value = "rear-portrait")]
    pub camera_to_device: CameraToDeviceArg,

    /// Store the frames rotated or mirrored with EXIF orientation N (1 to
    /// 8, EXIF 2.3's tag: 3 rotated 180, 6 "rotate 90 CW to display", 8
    /// "rotate 90 CCW to display", 2, 4, 5, 7 mirrored), so that turning
    /// them by the tag gives the upright frames capture.json's camera
    /// describes [default: upright, no EXIF].
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u8).range(1..=8))]
    pub exif_orientation: Option<u8>,

    /// A sweep's motion: hold (each view held still while its bracket is
    /// taken) or sweep:DEG_PER_S[:TURN_S] (a continuous sweep along the
    /// path at that angular speed, above 0 and up to 1000, each bracket
    /// taken on the move from the view's passing, every frame rendered at
    /// its own orientation, no motion blur; each change of angular
    /// velocity takes TURN_S seconds, 0 to 2, default 0.2; 0 turns
    /// instantly).
    #[arg(long, value_name = "hold|sweep:DEG_PER_S[:TURN_S]", default_value = "hold", value_parser = parse_motion)]
    pub motion: Motion,

    /// A sweep's clock offset, seconds (-60 to 60): a frame stamped
    /// t in capture.json was taken at IMU time t + S. Recorded in
    /// truth.json's time_offset_s only: capture.json does not know it.
    #[arg(long, value_name = "S", default_value_t = 0.0, allow_hyphen_values = true, value_parser = parse_offset)]
    pub time_offset: f64,

    /// Frame format.
    #[arg(long, value_enum, default_value = "png")]
    pub format: FormatArg,

    /// Seed of the noise, IMU and pose errors.
    #[arg(long, value_name = "S", default_value_t = 1)]
    pub seed: u64,

    #[command(flatten)]
    pub threads: cli::Threads,

    #[command(flatten)]
    pub quiet: cli::Quiet,

    /// Print truth.json on stdout.
    #[arg(long)]
    pub json: bool,
}

/// `--path`.
#[derive(Clone, Copy, Debug, PartialEq, ValueEnum)]
pub enum PathArg {
    /// Rings and poles.
    Rings,
    /// A golden-angle spiral.
    Spiral,
}

/// `--format`.
#[derive(Clone, Copy, Debug, PartialEq, ValueEnum)]
pub enum FormatArg {
    /// PNG.
    Png,
    /// JPEG.
    Jpg,
}

/// `--imu-format`.
#[derive(Clone, Copy, Debug, PartialEq, ValueEnum)]
pub enum ImuFormatArg {
    /// t,qw,qx,qy,qz, camera to world.
    Lightprobe,
    /// Android's TYPE_ROTATION_VECTOR.
    AndroidRotationVector,
    /// Android's TYPE_GAME_ROTATION_VECTOR.
    AndroidGameRotationVector,
    /// Core Motion's CMAttitude quaternion.
    IosAttitude,
    /// Raw angular rates.
    Gyroscope,
}

impl ImuFormatArg {
    /// The simulator's format.
    pub fn format(self) -> ImuFormat {
        match self {
            ImuFormatArg::Lightprobe => ImuFormat::Lightprobe,
            ImuFormatArg::AndroidRotationVector => ImuFormat::AndroidRotationVector,
            ImuFormatArg::AndroidGameRotationVector => ImuFormat::AndroidGameRotationVector,
            ImuFormatArg::IosAttitude => ImuFormat::IosAttitude,
            ImuFormatArg::Gyroscope => ImuFormat::Gyroscope,
        }
    }
}

/// `--camera-to-device`.
#[derive(Clone, Copy, Debug, PartialEq, ValueEnum)]
pub enum CameraToDeviceArg {
    /// The identity.
    RearPortrait,
    /// The device turned counter-clockwise.
    RearLandscapeLeft,
    /// The device turned clockwise.
    RearLandscapeRight,
    /// The front camera, unmirrored.
    FrontPortrait,
}

impl CameraToDeviceArg {
    /// The reader's camera-to-device rotation.
    pub fn rotation(self) -> CameraToDevice {
        match self {
            CameraToDeviceArg::RearPortrait => CameraToDevice::RearPortrait,
            CameraToDeviceArg::RearLandscapeLeft => CameraToDevice::RearLandscapeLeft,
            CameraToDeviceArg::RearLandscapeRight => CameraToDevice::RearLandscapeRight,
            CameraToDeviceArg::FrontPortrait => CameraToDevice::FrontPortrait,
        }
    }
}

/// The fastest `--motion sweep:DEG_PER_S`, degrees per second.
pub const MAX_SWEEP_DEG_PER_S: f64 = 1000.0;
/// The longest `--motion sweep:DEG_PER_S:TURN_S` turn, seconds.
pub const MAX_TURN_S: f64 = 2.0;

fn parse_motion(text: &str) -> Result<Motion, String> {
    if text == "hold" {
        return Ok(Motion::Hold);
    }
    let bad = || {
        format!("{text:?} is not hold or sweep:DEG_PER_S[:TURN_S] with a speed above 0 and up to {MAX_SWEEP_DEG_PER_S} and a turn of 0 to {MAX_TURN_S} s")
    };
    let rest = text.strip_prefix("sweep:").ok_or_else(bad)?;
    let (speed, turn) = rest.split_once(':').unwrap_or((rest, ""));
    let speed: f64 = speed.parse().map_err(|_| bad())?;
    let turn_s: f64 = if turn.is_empty() && !rest.contains(':') {
        DEFAULT_TURN_S
    } else {
        turn.parse().map_err(|_| bad())?
    };
    if speed > 0.0 && speed <= MAX_SWEEP_DEG_PER_S && (0.0..=MAX_TURN_S).contains(&turn_s) {
        Ok(Motion::Sweep {
            deg_per_s: speed,
            turn_s,
        })
    } else {
        Err(bad())
    }
}

fn parse_offset(text: &str) -> Result<f64, String> {
    match text.parse::<f64>() {
        Ok(x) if x.is_finite() && x.abs() <= 60.0 => Ok(x),
        _ => Err(format!(
            "{text:?} is not a clock offset in seconds from -60 to 60"
        )),
    }
}

/// `--rig`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum RigArg {
    /// A sweep with an IMU log.
    Sweep,
    /// A panoramic head with this many yaws.
    Head(usize),
}

/// `--lens`: the model and the text as typed (for messages).
#[derive(Clone, Debug, PartialEq)]
pub struct LensArg {
    /// As typed.
    pub text: String,
    /// The model.
    pub spec: LensSpec,
}

/// Multiples of the auto exposure.
#[derive(Clone, Debug)]
pub struct Bracket(pub Vec<f64>);

fn parse_rig(text: &str) -> Result<RigArg, String> {
    if text == "sweep" {
        return Ok(RigArg::Sweep);
    }
    let bad = || format!("{text:?} is not sweep or head:N with N from 1 to {MAX_VIEWS}");
    let n: usize = text
        .strip_prefix("head:")
        .ok_or_else(bad)?
        .parse()
        .map_err(|_| bad())?;
    if (1..=MAX_VIEWS).contains(&n) {
        Ok(RigArg::Head(n))
    } else {
        Err(bad())
    }
}

/// A comma-separated list of finite numbers, `what` naming it in errors.
fn numbers(list: &str, text: &str) -> Result<Vec<f64>, String> {
    list.split(',')
        .map(|m| match m.trim().parse::<f64>() {
            Ok(x) if x.is_finite() => Ok(x),
            _ => Err(format!("{m:?} in {text:?} is not a finite number")),
        })
        .collect()
}

fn parse_lens(text: &str) -> Result<LensArg, String> {
    let spec = if text == "pinhole" {
        LensSpec::Pinhole
    } else if let Some(list) = text.strip_prefix("brown-conrady:") {
        let v = numbers(list, text)?;
        let coef: [f64; 5] = v.try_into().map_err(|v: Vec<f64>| {
            format!(
                "{text:?} gives {} coefficients; brown-conrady takes five, K1,K2,P1,P2,K3",
                v.len()
            )
        })?;
        LensSpec::BrownConrady(coef)
    } else if let Some(list) = text.strip_prefix("fisheye:") {
        let v = numbers(list, text)?;
        if !(4..=5).contains(&v.len()) {
            return Err(format!(
                "{text:?} gives {} numbers; fisheye takes K1,K2,K3,K4 and optionally RADIUS_PX",
                v.len()
            ));
        }
        let circle_radius_px = v.get(4).copied();
        if circle_radius_px.is_some_and(|r| r <= 0.0) {
            return Err(format!(
                "{text:?}: the circle's radius {} is not a positive number of pixels",
                v[4]
            ));
        }
        LensSpec::Fisheye {
            k: [v[0], v[1], v[2], v[3]],
            circle_radius_px,
        }
    } else {
        return Err(format!(
            "{text:?} is not pinhole, brown-conrady:K1,K2,P1,P2,K3 or fisheye:K1,K2,K3,K4[,RADIUS_PX]"
        ));
    };
    Ok(LensArg {
        text: text.to_string(),
        spec,
    })
}

fn parse_vignetting(text: &str) -> Result<[f64; 3], String> {
    numbers(text, text)?
        .try_into()
        .map_err(|v: Vec<f64>| format!("{text:?} gives {} numbers, not three, V1,V2,V3", v.len()))
}

fn parse_fov(text: &str) -> Result<f64, String> {
    match text.parse::<f64>() {
        Ok(h) if h > 1.0 && h <= MAX_FISHEYE_FOV_DEG => Ok(h),
        _ => Err(format!(
            "{text:?} is not a field of view above 1 and up to {MAX_FISHEYE_FOV_DEG} degrees"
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
