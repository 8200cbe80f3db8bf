//! The capture simulator: capture sets rendered from a known HDR probe
//! through the same camera model `capture-merge` inverts, so every claim
//! about a merge can be measured against ground truth.
//!
//! **The camera** is the `camera` object the capture's `capture.json`
//! will hold, read by the parser `capture-merge` uses ([`camera_json`],
//! [`camera_of`]), so the two cannot disagree: a pinhole or a
//! Brown-Conrady lens (OpenCV's `k1, k2, p1, p2, k3`) of horizontal field
//! `hfov_deg` (`fx = fy = (W / 2) / tan(hfov / 2)`), or a fisheye (`k1 ..
//! k4`) whose full field `fov_deg` (up to 360) fills an image circle of
//! `circle_radius_px` (default the largest that fits, `min(W, H) / 2`),
//! `fx = fy = radius / theta_d(fov / 2)`; always centred. Coefficients
//! that fold the image, or a vignetting gain that reaches 0 in the frame,
//! are refused there.
//!
//! Rules, in the order a pixel meets them:
//! 1. **Geometry.** Frame `k` has the true orientation `q_k` (camera to
//!    world, [`super::orientation`]); pixel `(px, py)` is the mean of
//!    [`SUPERSAMPLE`]` x `[`SUPERSAMPLE`] bilinear probe lookups at evenly
//!    spread points inside it, each along the direction the camera's lens
//!    bends that point to ([`super::camera::Camera::point_dir`], which
//!    undistorts a Brown-Conrady or fisheye lens, [`super::lens`]).
//! 2. **Image circle.** A camera with an image circle (a fisheye's) forms
//!    no image outside it: a sub-sample at which
//!    [`super::camera::Camera::border_distance`] is 0 or less contributes
//!    zero radiance (it still counts in the mean), so a pixel wholly
//!    outside the circle is black at any exposure, and one on its edge is
//!    darkened by the share of it outside.
//! 3. **Vignetting.** Each pixel's radiance is multiplied by the lens's
//!    gain at the pixel's centre, `exp ln_gain(px + 0.5, py + 0.5)`
//!    ([`super::vignetting`]; Hugin's `1 + v1 r^2 + v2 r^4 + v3 r^6`):
//!    what reaches the sensor.
//! 4. **Exposure.** The auto exposure of an orientation maps the mean
//!    linear luminance (Rec. 709) of what reaches the sensor (vignetted)
//!    over the pixels the camera sees
//!    ([`super::camera::Camera::sees_pixel`]: not the black corners
//!    outside a fisheye's circle) to [`MID_GREY`] of the clipping level:
//!    `t_auto = MID_GREY / mean`. A bracket takes each orientation at
//!    several multiples of `t_auto`; the exposure `x = L t` is in units
//!    where 1 is the level the curve clips (or nearly clips) at. The
//!    exposure time written is `t / x_128`, `x_128 = f^-1(128 / 255)`: a
//!    merge through the true response, normalised at code 128, then gives
//!    back the probe's radiance itself, not a multiple of it.
//! 5. **Response.** The signal `s = f(x)` in `[0, 1]` is
//!    - `gamma2.2`: `s = min(x, 1)^(1/2.2)`;
//!    - `scurve`: `s = x^2.4 / (x^2.4 + 0.18^2.4)`, a film-like curve
//!      logistic in log exposure (`0.5 + 0.5 tanh(1.2 ln(x / 0.18))`),
//!      about 7.5 stops from code 1 to code 254;
//!    - a table: the inverse of a `response.json`, read between rows.
//! 6. **Noise and quantisation.** Gaussian noise of standard deviation
//!    `noise` is added to `s`, then `code = round(255 clamp(s, 0, 1))`.
//!
//! Where the orientations come from ([`Rig`]):
//! - **Sweep** (a hand-held phone): the views of a path, and an IMU log
//!   sampled at [`IMU_RATE_HZ`] from the true path (each orientation held
//!   while its bracket is taken, slerped between orientations): sample `i`
//!   at time `t_i` is `exp(t_i / T * drift_deg * a) exp(n_i) q_true(t_i)`,
//!   both errors turning world directions (left factors).
//!   - **Noise** `n_i` is white: a rotation vector of three independent
//!     Gaussian components of standard deviation `imu_noise_deg / sqrt(3)`
//!     for every sample, independent from sample to sample, so the angle
//!     of each sample's error has an RMS of `imu_noise_deg` (a raw,
//!     unfiltered orientation sensor; `capture-merge` smooths the log
//!     around each frame time, see [`super::orientation`]).
//!   - **Drift** is a ramp about one random unit axis `a`, from 0 at
//!     `t = 0` to `imu_drift_deg` at the end of the log `T`: a constant
//!     gyroscope bias integrated from the start of the log.
//!
//!   With neither, the log gives every frame its true orientation
//!   exactly.
//! - **Panoramic head** (a tripod, no IMU): each view is a head setting
//!   `(yaw, pitch, roll)` in degrees, and its true orientation is exactly
//!   `R_y(yaw) R_x(pitch) R_z(roll)` ([`HeadPose::rotation`]). [`head_rig`]
//!   of `N` gives `N` yaws `360 k / N` at pitch 0, then the zenith (pitch
//!   90) and the nadir (pitch -90), roll 0. The pose each frame *states*
//!   is the truth turned by one random rotation per view (every frame of
//!   its bracket states the same), `exp(n) q_true` with `n` three
//!   independent Gaussian components of standard deviation
//!   `pose_noise_deg / sqrt(3)` (RMS angle `pose_noise_deg`, the IMU
//!   noise's construction), written back as yaw, pitch and roll by the
//!   inverse of `R_y R_x R_z` ([`head_pose_of`], glam's intrinsic
//!   `EulerRot::YXZ`; the yaw is given within 180 degrees of the head's
//!   own). With `pose_noise_deg` 0 the stated pose is the head's setting,
//!   number for number.
//!
//! Paths of a sweep: `rings` (default) are horizontal rings of yaw steps
//! at elevations chosen for overlap from the field of view, plus the two
//! poles ([`rings_path`]); `spiral` is one continuous spiral from the
//! bottom pole to the top with about the same spacing.

use super::camera::Camera;
use super::lens::Lens;
use super::response::InverseResponse;
use super::set::logs::ImuFormat;
use super::set::HeadPose;
use super::simulate_phone::{
    gyroscope_world_yaw_deg, rates_log, sample_times, timeline, ImuLog, Motion, Phone, Timeline,
};
use super::vignetting::Vignetting;
use super::Frame;
use crate::envmap::EnvMap;
use glam::{DQuat, DVec3, EulerRot};

/// Sub-pixels per side.
pub const SUPERSAMPLE: usize = 3;
/// Where the auto exposure puts the frame's mean.
pub const MID_GREY: f64 = 0.18;
/// IMU sample rate.
pub const IMU_RATE_HZ: f64 = 100.0;
/// Seconds from one orientation to the next.
pub const STEP_S: f64 = 0.5;
/// Seconds between the frames of one bracket.
pub const BRACKET_STEP_S: f64 = 0.04;
/// Overlap between neighbouring frames of a path (fraction of the field).
pub const OVERLAP: f64 = 0.2;

const SCURVE_POWER: f64 = 2.4;
const SCURVE_MID: f64 = 0.18;
const GAMMA: f64 = 2.2;

/// A forward response curve: exposure in clip units to signal in `[0, 1]`.
#[derive(Clone, Debug, PartialEq)]
pub enum Curve {
    /// `min(x, 1)^(1/2.2)`.
    Gamma22,
    /// `x^2.4 / (x^2.4 + 0.18^2.4)`.
    SCurve,
    /// The inverse of a known inverse response, `x = exp(g(s 255))`
    /// scaled so that code 255 is `x = 1`.
    Table(InverseResponse),
}

impl Curve {
    /// The signal for exposure `x >= 0` (not yet noisy or quantised).
    pub fn signal(&self, x: f64, channel: usize) -> f64 {
        match self {
            Curve::Gamma22 => x.clamp(0.0, 1.0).powf(1.0 / GAMMA),
            Curve::SCurve => {
                let p = x.max(0.0).powf(SCURVE_POWER);
                p / (p + SCURVE_MID.powf(SCURVE_POWER))
            }
            Curve::Table(r) => {
                if x <= 0.0 {
                    return 0.0;
                }
                let top = r.ln(255, channel);
                let l = x.ln() + top;
                let rows = r.ln_rows();
                if l <= rows[0][channel] {
                    return 0.0;
                }
                if l >= top {
                    return 1.0;
                }
                let k = rows.partition_point(|row| row[channel] <= l);
                let (a, b) = (rows[k - 1][channel], rows[k][channel]);
                ((k - 1) as f64 + (l - a) / (b - a)) / 255.0
            }
        }
    }

    /// The exposure giving signal `s` in `(0, 1)`.
    pub fn inverse(&self, s: f64, channel: usize) -> f64 {
        match self {
            Curve::Gamma22 => s.powf(GAMMA),
            Curve::SCurve => SCURVE_MID * (s / (1.0 - s)).powf(1.0 / SCURVE_POWER),
            Curve::Table(r) => (r.ln_at(s * 255.0, channel) - r.ln(255, channel)).exp(),
        }
    }

    /// The inverse response `capture-merge` should use: `g(z) = ln
    /// f^-1(z / 255)`, normalised at 128 (codes 0 and 255 at the ends of
    /// their bins, where a clipped code says nothing anyway).
    pub fn inverse_response(&self) -> InverseResponse {
        match self {
            Curve::Table(r) => r.clone(),
            _ => {
                let ln = (0..256)
                    .map(|z| {
                        let s = (z as f64 / 255.0).clamp(0.25 / 255.0, 254.75 / 255.0);
                        [self.inverse(s, 0).ln(); 3]
                    })
                    .collect();
                InverseResponse::from_ln_monotone(ln).0
            }
        }
    }
}

/// A small deterministic generator (SplitMix64) with Gaussian draws.
#[derive(Clone, Debug)]
pub struct Rng(u64);

impl Rng {
    /// Seeded.
    pub fn new(seed: u64) -> Rng {
        Rng(seed ^ 0x9e37_79b9_7f4a_7c15)
    }

    /// Uniform in `[0, 1)`.
    pub fn uniform(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^= z >> 31;
        (z >> 11) as f64 / (1u64 << 53) as f64
    }

    /// Standard normal (Box-Muller).
    pub fn normal(&mut self) -> f64 {
        let u1 = 1.0 - self.uniform();
        let u2 = self.uniform();
        (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
    }

    /// Three independent standard normals, drawn x, then y, then z.
    pub fn normal3(&mut self) -> DVec3 {
        DVec3::new(self.normal(), self.normal(), self.normal())
    }

    /// A uniformly random unit vector.
    pub fn unit(&mut self) -> DVec3 {
        let z = 2.0 * self.uniform() - 1.0;
        let phi = std::f64::consts::TAU * self.uniform();
        let r = (1.0 - z * z).max(0.0).sqrt();
        DVec3::new(r * phi.cos(), z, r * phi.sin())
    }
}

/// Orientation looking at yaw (about +Y, 0 looks along -Z) and elevation
/// (positive up), no roll.
pub fn look(yaw_deg: f64, elevation_deg: f64) -> DQuat {
    DQuat::from_rotation_y(yaw_deg.to_radians())
        * DQuat::from_rotation_x(elevation_deg.to_radians())
}

/// The vertical field of view in degrees (of the pinhole model; see
/// [`fields_deg`] for a lens's).
pub fn vfov_deg(camera: &Camera) -> f64 {
    (2.0 * (camera.height as f64 / 2.0 / camera.fy).atan()).to_degrees()
}

/// The horizontal and vertical fields of view in degrees: a pinhole's from
/// its focal lengths ([`Camera::hfov_deg`], [`vfov_deg`]); through a lens,
/// the angles from the view axis of the farthest points seen left and
/// right of the principal point (above and below), within the frame and
/// the image circle, added.
pub fn fields_deg(camera: &Camera) -> (f64, f64) {
    if camera.lens == Lens::Pinhole {
        return (camera.hfov_deg(), vfov_deg(camera));
    }
    let reach = camera.circle.unwrap_or(f64::INFINITY);
    let angle = |x: f64, y: f64| {
        let d = camera.point_dir(x, y);
        d.x.hypot(d.y).atan2(-d.z).to_degrees()
    };
    let (w, h) = (camera.width as f64, camera.height as f64);
    let (cx, cy) = (camera.cx, camera.cy);
    let horizontal = angle((cx - reach).max(0.0), cy) + angle((cx + reach).min(w), cy);
    let vertical = angle(cx, (cy - reach).max(0.0)) + angle(cx, (cy + reach).min(h));
    (horizontal, vertical)
}

/// Rings: elevations spaced by `(1 - OVERLAP) vfov` from the horizon up
/// and down until a ring's top edge passes the pole; each ring has enough
/// yaw steps that neighbours overlap by `OVERLAP` of the horizontal field
/// at the ring's edge nearest the horizon; then one frame at each pole.
/// The fields are [`fields_deg`]'s.
pub fn rings_path(camera: &Camera) -> Vec<DQuat> {
    let (hfov, vfov) = fields_deg(camera);
    let step = (1.0 - OVERLAP) * vfov;
    let mut elevations = vec![0.0];
    let mut e = step;
    while e - vfov / 2.0 < 90.0 - vfov / 2.0 * (1.0 - OVERLAP) {
        elevations.push(e);
        elevations.push(-e);
        if e + vfov / 2.0 >= 90.0 {
            break;
        }
        e += step;
    }
    elevations.sort_by(f64::total_cmp);
    let mut path = Vec::new();
    for (r, &el) in elevations.iter().enumerate() {
        let near = (el.abs() - vfov / 2.0).max(0.0).to_radians();
        let n = ((360.0 * near.cos()) / ((1.0 - OVERLAP) * hfov))
            .ceil()
            .max(1.0) as usize;
        // Stagger alternate rings by half a step.
        let offset = if r % 2 == 1 { 0.5 } else { 0.0 };
        for k in 0..n {
            path.push(look(360.0 * (k as f64 + offset) / n as f64, el));
        }
    }
    path.push(look(0.0, 90.0));
    path.push(look(0.0, -90.0));
    path
}

/// A panoramic head's settings for `n` yaws (module rules): `360 k / n`
/// at pitch 0 for `k = 0..n`, then the zenith and the nadir, roll 0
/// (`sigma_deg` 0: these are the settings, not a statement about them).
pub fn head_rig(n: usize) -> Vec<HeadPose> {
    let setting = |yaw_deg: f64, pitch_deg: f64| HeadPose {
        yaw_deg,
        pitch_deg,
        roll_deg: 0.0,
        sigma_deg: 0.0,
    };
    (0..n)
        .map(|k| setting(360.0 * k as f64 / n as f64, 0.0))
        .chain([setting(0.0, 90.0), setting(0.0, -90.0)])
        .collect()
}

/// The head setting `(yaw, pitch, roll)` in degrees whose
/// `R_y(yaw) R_x(pitch) R_z(roll)` is `q` (glam's intrinsic
/// `EulerRot::YXZ`): pitch in `[-90, 90]`, yaw and roll in `(-180, 180]`.
pub fn head_pose_of(q: DQuat) -> (f64, f64, f64) {
    let (yaw, pitch, roll) = q.to_euler(EulerRot::YXZ);
    (yaw.to_degrees(), pitch.to_degrees(), roll.to_degrees())
}

/// A spiral of `n` orientations from the bottom pole to the top, equal
/// steps along the spiral (a golden-angle sequence in the sine of the
/// elevation, which spreads the views evenly over the sphere).
pub fn spiral_path(n: usize) -> Vec<DQuat> {
    let golden = 180.0 * (3.0 - 5f64.sqrt());
    (0..n)
        .map(|k| {
            let s = -1.0 + (2.0 * k as f64 + 1.0) / n as f64;
            look(golden * k as f64, s.asin().to_degrees())
        })
        .collect()
}

/// A lens as the simulator is asked for it (module rules; OpenCV's
/// coefficient order).
#[derive(Clone, Debug, PartialEq)]
pub enum LensSpec {
    /// An ideal pinhole.
    Pinhole,
    /// Brown-Conrady `[k1, k2, p1, p2, k3]`.
    BrownConrady([f64; 5]),
    /// A fisheye `[k1, k2, k3, k4]` and its image circle's radius in
    /// pixels (`None`: the largest that fits, `min(W, H) / 2`).
    Fisheye {
        /// `k1 .. k4`.
        k: [f64; 4],
        /// The circle's radius, pixels.
        circle_radius_px: Option<f64>,
    },
}

/// The `camera` object of `capture.json` for a `width x height` frame
/// through `lens`, centred (no `cx, cy`): a pinhole or Brown-Conrady
/// lens with `hfov_deg` (its focal length `(W / 2) / tan(hfov / 2)`), a
/// fisheye with `fov_deg` (its full field) and `circle_radius_px`;
/// `vignetting` as `[v1, v2, v3]` when given.
pub fn camera_json(
    width: usize,
    height: usize,
    hfov_deg: f64,
    lens: &LensSpec,
    vignetting: Option<[f64; 3]>,
) -> serde_json::Value {
    use serde_json::json;
    let mut cam = json!({"width": width, "height": height});
    match lens {
        LensSpec::Pinhole => cam["hfov_deg"] = json!(hfov_deg),
        LensSpec::BrownConrady([k1, k2, p1, p2, k3]) => {
            cam["hfov_deg"] = json!(hfov_deg);
            cam["distortion"] = json!({
                "model": "brown-conrady", "k1": k1, "k2": k2, "p1": p1, "p2": p2, "k3": k3,
            });
        }
        LensSpec::Fisheye {
            k: [k1, k2, k3, k4],
            circle_radius_px,
        } => {
            let radius = circle_radius_px.unwrap_or(width.min(height) as f64 / 2.0);
            cam["fov_deg"] = json!(hfov_deg);
            cam["distortion"] = json!({
                "model": "fisheye", "k1": k1, "k2": k2, "k3": k3, "k4": k4,
                "circle_radius_px": radius,
            });
        }
    }
    if let Some(v) = vignetting {
        cam["vignetting"] = json!(v);
    }
    cam
}

/// The camera and vignetting `capture-merge` reads from the `camera`
/// object `json` ([`super::set::camera::parse_camera`], so that the
/// simulator and the merge cannot disagree), or what is wrong with it
/// (coefficients that fold the image, a gain that reaches 0), in one line
/// naming the key.
pub fn camera_of(json: &serde_json::Value) -> Result<(Camera, Vignetting), String> {
    use super::set::{camera::parse_camera, CaptureError, VignettingSpec};
    match parse_camera(std::path::Path::new("capture.json"), json) {
        Ok((camera, VignettingSpec::Polynomial(v))) => Ok((camera, v)),
        Ok((camera, VignettingSpec::None)) => Ok((camera, Vignetting::None)),
        Ok((_, VignettingSpec::FlatField(_))) => {
            Err("camera.flat_field: the simulator darkens by a polynomial only".into())
        }
        Err(CaptureError::Json { detail, .. }) => Err(detail),
        Err(e) => Err(e.to_string()),
    }
}

/// Where a simulated capture's orientations come from (module rules).
#[derive(Clone, Debug)]
pub enum Rig {
    /// A hand-held sweep along a path, with an IMU log.
    Sweep {
        /// True orientation of each view.
        path: Vec<DQuat>,
        /// IMU noise, degrees (RMS angle per sample).
        imu_noise_deg: f64,
        /// IMU drift at the end of the log, degrees.
        imu_drift_deg: f64,
    },
    /// A panoramic head, each view's setting stated in `capture.json`.
    Head {
        /// The head's setting of each view ([`head_rig`]).
        settings: Vec<HeadPose>,
        /// RMS angle of the stated poses' error, degrees.
        pose_noise_deg: f64,
    },
}

impl Rig {
    /// The true orientation of each view.
    pub fn views(&self) -> Vec<DQuat> {
        match self {
            Rig::Sweep { path, .. } => path.clone(),
            Rig::Head { settings, .. } => settings.iter().map(HeadPose::rotation).collect(),
        }
    }

    /// How many views.
    pub fn len(&self) -> usize {
        match self {
            Rig::Sweep { path, .. } => path.len(),
            Rig::Head { settings, .. } => settings.len(),
        }
    }

    /// Whether it has no view.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

/// What to simulate.
#[derive(Clone, Debug)]
pub struct SimOptions {
    /// The camera, lens and image circle included.
    pub camera: Camera,
    /// The lens's vignetting ([`Vignetting::None`] for none).
    pub vignetting: Vignetting,
    /// The views and where their orientations come from.
    pub rig: Rig,
    /// Multiples of the auto exposure at each view (`[1.0]`: auto only).
    pub bracket: Vec<f64>,
    /// The response curve.
    pub curve: Curve,
    /// Gaussian noise on the signal.
    pub noise: f64,
    /// Seed.
    pub seed: u64,
    /// A sweep's phone: its log's format, motion and clocks
    /// ([`Phone::default`]: the lightprobe log of views held still).
    pub phone: Phone,
}

/// One simulated frame.
#[derive(Clone, Debug)]
pub struct SimFrame {
    /// The codes.
    pub frame: Frame,
    /// Capture time (on the IMU clock of a sweep).
    pub t: f64,
    /// Exposure time.
    pub exposure_s: f64,
    /// True orientation.
    pub q_true: DQuat,
    /// The pose a panoramic head states for it (`sigma_deg` is the
    /// simulated `pose_noise_deg`); `None` on a sweep.
    pub pose: Option<HeadPose>,
}

/// A simulated capture.
#[derive(Clone, Debug)]
pub struct SimCapture {
    /// Frames in capture order.
    pub frames: Vec<SimFrame>,
    /// A sweep's IMU log; `None` for a panoramic head.
    pub imu: Option<ImuLog>,
    /// The yaw about +Y by which a merge's world differs from the probe's
    /// for a log that knows no north ([`super::simulate_phone`]).
    pub log_world_yaw_deg: Option<f64>,
    /// The response `capture-merge` should find.
    pub response: InverseResponse,
}

/// The mean Rec. 709 luminance of a pixel grid's radiance.
fn luminance(c: [f64; 3]) -> f64 {
    0.2126 * c[0] + 0.7152 * c[1] + 0.0722 * c[2]
}

/// The supersampled radiance of every pixel of a view (module rules 1
/// and 2: through the lens, zero outside an image circle).
pub fn render_radiance(probe: &EnvMap, camera: &Camera, q: DQuat) -> Vec<[f64; 3]> {
    let n = SUPERSAMPLE as f64;
    let mut out = Vec::with_capacity(camera.width * camera.height);
    for py in 0..camera.height {
        for px in 0..camera.width {
            let mut sum = [0.0; 3];
            for sy in 0..SUPERSAMPLE {
                for sx in 0..SUPERSAMPLE {
                    let x = px as f64 + (sx as f64 + 0.5) / n;
                    let y = py as f64 + (sy as f64 + 0.5) / n;
                    if camera.circle.is_some() && camera.border_distance(x, y) <= 0.0 {
                        continue;
                    }
                    let d = q * camera.point_dir(x, y);
                    let v = probe.sample(d);
                    for c in 0..3 {
                        sum[c] += f64::from(v[c]);
                    }
                }
            }
            out.push(sum.map(|s| s / (n * n)));
        }
    }
    out
}

/// `radiance` (row-major on `camera`'s frame) times the vignetting's gain
/// at each pixel's centre (module rule 3).
pub fn vignetted(radiance: &mut [[f64; 3]], camera: &Camera, vignetting: &Vignetting) {
    if vignetting.is_none() {
        return;
    }
    for (k, p) in radiance.iter_mut().enumerate() {
        let (px, py) = (k % camera.width, k / camera.width);
        let ln = vignetting.ln_gain(px as f64 + 0.5, py as f64 + 0.5);
        for c in 0..3 {
            p[c] *= ln[c].exp();
        }
    }
}

/// Exposes radiance for `t` through the curve, adds noise and quantises.
pub fn expose(radiance: &[[f64; 3]], t: f64, curve: &Curve, noise: f64, rng: &mut Rng) -> Vec<u8> {
    let mut codes = Vec::with_capacity(radiance.len() * 3);
    for p in radiance {
        for (c, &l) in p.iter().enumerate() {
            let s = curve.signal(l * t, c) + noise * rng.normal();
            codes.push((255.0 * s.clamp(0.0, 1.0)).round() as u8);
        }
    }
    codes
}

/// The auto exposure of a view whose every pixel is seen:
/// [`MID_GREY`] over the mean luminance.
pub fn auto_exposure(radiance: &[[f64; 3]]) -> f64 {
    let mean = radiance.iter().map(|&p| luminance(p)).sum::<f64>() / radiance.len() as f64;
    MID_GREY / mean.max(1e-12)
}

/// The auto exposure of a view through `camera` (module rule 4): the
/// mean over the pixels it sees only ([`auto_exposure`] when it sees them
/// all).
pub fn auto_exposure_seen(radiance: &[[f64; 3]], camera: &Camera) -> f64 {
    let (mut sum, mut count) = (0.0, 0usize);
    for (k, &p) in radiance.iter().enumerate() {
        if camera.sees_pixel(k % camera.width, k / camera.width) {
            sum += luminance(p);
            count += 1;
        }
    }
    MID_GREY / (sum / count.max(1) as f64).max(1e-12)
}

/// Simulates a capture of `probe` (see the module rules; a sweep's
/// motion, clocks and phone logs are [`super::simulate_phone`]'s).
pub fn simulate(probe: &EnvMap, opts: &SimOptions) -> SimCapture {
    use rayon::prelude::*;
    let cam = &opts.camera;
    let path = opts.rig.views();
    let phone = match opts.rig {
        Rig::Sweep { .. } => opts.phone,
        Rig::Head { .. } => Phone::default(),
    };
    let tl = timeline(&path, opts.bracket.len(), &phone);
    // Held views are rendered once for their whole bracket; on a sweep
    // every frame has its own orientation and its own render.
    let held = phone.motion == Motion::Hold;
    let orientations: Vec<DQuat> = if held {
        path.clone()
    } else {
        tl.frames
            .iter()
            .map(|&(_, t)| tl.trajectory.at(t))
            .collect()
    };
    let renders: Vec<Vec<[f64; 3]>> = orientations
        .par_iter()
        .map(|&q| {
            let mut radiance = render_radiance(probe, cam, q);
            vignetted(&mut radiance, cam, &opts.vignetting);
            radiance
        })
        .collect();
    let mut rng = Rng::new(opts.seed);
    let mut frames = Vec::new();
    // Exposure times are written in units where a merge through the true
    // response (g(128) = 0) gives back the probe's own radiance.
    let x128 = opts.curve.inverse(128.0 / 255.0, 1);
    let per_view = opts.bracket.len();
    for k in 0..path.len() {
        // A sweep meters at the view's passing, its bracket's first frame.
        let unit = |b: usize| if held { k } else { k * per_view + b };
        let t_auto = auto_exposure_seen(&renders[unit(0)], cam);
        for (b, &m) in opts.bracket.iter().enumerate() {
            let t = m * t_auto;
            let radiance = &renders[unit(b)];
            let codes = expose(radiance, t, &opts.curve, opts.noise, &mut rng);
            let t_imu = tl.frames[k * per_view + b].1;
            frames.push(SimFrame {
                frame: Frame {
                    width: cam.width,
                    height: cam.height,
                    codes,
                },
                t: t_imu - phone.time_offset_s,
                exposure_s: t / x128,
                q_true: orientations[unit(b)],
                pose: None,
            });
        }
    }
    let mut log_world_yaw_deg = None;
    let imu = match &opts.rig {
        Rig::Sweep {
            imu_noise_deg,
            imu_drift_deg,
            ..
        } => Some(match phone.format {
            ImuFormat::Gyroscope => {
                log_world_yaw_deg = Some(gyroscope_world_yaw_deg(
                    tl.trajectory.at(0.0),
                    phone.accelerometer,
                ));
                rates_log(
                    &tl,
                    &phone,
                    *imu_noise_deg,
                    *imu_drift_deg,
                    &mut rng,
                    opts.seed,
                )
            }
            format => {
                if super::simulate_phone::arbitrary_yaw(format) {
                    log_world_yaw_deg = Some(super::simulate_phone::log_world_yaw_deg(opts.seed));
                }
                ImuLog::Orientations(imu_log(&tl, *imu_noise_deg, *imu_drift_deg, &mut rng))
            }
        }),
        Rig::Head {
            settings,
            pose_noise_deg,
        } => {
            for (k, setting) in settings.iter().enumerate() {
                let stated = stated_pose(setting, *pose_noise_deg, &mut rng);
                for f in &mut frames[k * per_view..(k + 1) * per_view] {
                    f.pose = Some(stated);
                }
            }
            None
        }
    };
    SimCapture {
        frames,
        imu,
        log_world_yaw_deg,
        response: opts.curve.inverse_response(),
    }
}

/// The orientation log of a sweep along `tl` (module rules): the camera's
/// orientations, camera to world, with the IMU's noise and drift.
fn imu_log(tl: &Timeline, noise_deg: f64, drift_deg: f64, rng: &mut Rng) -> Vec<(f64, DQuat)> {
    let end = tl.end;
    let drift_axis = rng.unit();
    // Per component, so that the angle's RMS is noise_deg.
    let sigma = noise_deg.to_radians() / 3f64.sqrt();
    sample_times(end)
        .into_iter()
        .map(|t| {
            let truth = tl.trajectory.at(t);
            let n = rng.normal3() * sigma;
            let noise = DQuat::from_scaled_axis(n);
            let drift = DQuat::from_axis_angle(drift_axis, drift_deg.to_radians() * t / end);
            (t, (drift * noise * truth).normalize())
        })
        .collect()
}

/// The pose a head at `setting` states, its error of RMS angle
/// `noise_deg` (module rules): the setting itself when `noise_deg` is 0.
fn stated_pose(setting: &HeadPose, noise_deg: f64, rng: &mut Rng) -> HeadPose {
    let n = rng.normal3() * (noise_deg.to_radians() / 3f64.sqrt());
    if noise_deg == 0.0 {
        return HeadPose {
            sigma_deg: 0.0,
            ..*setting
        };
    }
    let q = (DQuat::from_scaled_axis(n) * setting.rotation()).normalize();
    let (yaw, pitch_deg, roll_deg) = head_pose_of(q);
    // The same rotation, its yaw written near the head's own.
    let yaw_deg = yaw + 360.0 * ((setting.yaw_deg - yaw) / 360.0).round();
    HeadPose {
        yaw_deg,
        pitch_deg,
        roll_deg,
        sigma_deg: noise_deg,
    }
}

/// When view `k`'s bracket starts.
pub fn view_time(k: usize) -> f64 {
    0.1 + k as f64 * STEP_S
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn curves_invert() {
        for curve in [Curve::Gamma22, Curve::SCurve] {
            for s in [0.05, 0.3, 0.5, 0.9] {
                let x = curve.inverse(s, 0);
                assert!((curve.signal(x, 0) - s).abs() < 1e-12);
            }
        }
        // The S-curve's midpoint and logistic form.
        assert!((Curve::SCurve.signal(0.18, 0) - 0.5).abs() < 1e-12);
        let x = 0.18 * 2f64.exp();
        let want = 0.5 + 0.5 * (1.2 * 2.0f64).tanh();
        assert!((Curve::SCurve.signal(x, 0) - want).abs() < 1e-12);
        // A table built from gamma 2.2 gives gamma 2.2 back between rows.
        let table = Curve::Table(Curve::Gamma22.inverse_response());
        for s in [0.1, 0.5, 0.8] {
            let x = Curve::Gamma22.inverse(s, 0);
            // Table exposures are relative to code 255's (x = 1 up to the
            // quarter-code clamp at the top row).
            let top = Curve::Gamma22.inverse(254.75 / 255.0, 0);
            assert!((table.signal(x / top, 0) - s).abs() < 2e-3, "{s}");
        }
    }

    #[test]
    fn gamma_response_is_2_2_ln() {
        let r = Curve::Gamma22.inverse_response();
        for z in [16u8, 64, 200] {
            assert!((r.ln(z, 0) - 2.2 * (f64::from(z) / 128.0).ln()).abs() < 1e-12);
        }
    }

    #[test]
    fn exact_imu_gives_true_orientations() {
        let path = vec![look(0.0, 0.0), look(90.0, 10.0)];
        let tl = timeline(&path, 3, &Phone::default());
        for (k, &q) in path.iter().enumerate() {
            for b in 0..3 {
                let t = view_time(k) + b as f64 * BRACKET_STEP_S;
                assert_eq!(tl.frames[3 * k + b], (k, t));
                assert_eq!(tl.trajectory.at(t), q);
            }
        }
        // Held 0.05 s either side of the bracket (0.1 to 0.27), halfway
        // through the move at the middle of the gap (0.27 to 0.55).
        assert_eq!(tl.trajectory.at(0.05), path[0]);
        assert_eq!(tl.trajectory.at(0.27), path[0]);
        let mid = tl.trajectory.at(0.41);
        let (a, b) = (
            super::super::orientation::angle_between_deg(mid, path[0]),
            super::super::orientation::angle_between_deg(mid, path[1]),
        );
        assert!((a - b).abs() < 1e-6, "{a} {b}");
    }

    fn imu_of(noise_deg: f64, drift_deg: f64, views: usize) -> Vec<(f64, DQuat)> {
        let probe = EnvMap::new(
            crate::envmap::Grid::Equirect {
                width: 8,
                height: 4,
            },
            vec![[1.0; 3]; 32],
        )
        .unwrap();
        let opts = SimOptions {
            camera: Camera::from_hfov(4, 4, 60.0),
            vignetting: Vignetting::None,
            rig: Rig::Sweep {
                path: (0..views).map(|k| look(10.0 * k as f64, 0.0)).collect(),
                imu_noise_deg: noise_deg,
                imu_drift_deg: drift_deg,
            },
            bracket: vec![1.0],
            curve: Curve::Gamma22,
            noise: 0.0,
            seed: 3,
            phone: Phone::default(),
        };
        match simulate(&probe, &opts).imu {
            Some(ImuLog::Orientations(log)) => log,
            other => panic!("a lightprobe sweep logs orientations, not {other:?}"),
        }
    }

    /// The IMU noise is white: each sample's error (against the noiseless
    /// log of the same path) has an RMS angle of `imu_noise_deg`, and the
    /// errors of neighbouring samples are uncorrelated (a smooth noise,
    /// as knots slerped every half second would be, correlates at lag one
    /// by nearly 1). Over ~2000 samples the RMS is within 5 % and the
    /// lag-one correlation within 0.1 of 0 (its spread is 1 / sqrt(6000)).
    #[test]
    fn imu_noise_is_white_with_the_rms_asked() {
        let (noisy, exact) = (imu_of(0.5, 0.0, 50), imu_of(0.0, 0.0, 50));
        let err: Vec<DVec3> = noisy
            .iter()
            .zip(&exact)
            .map(|((_, a), (_, b))| {
                let d = *a * b.inverse();
                let d = if d.w < 0.0 { -d } else { d };
                d.to_scaled_axis() * 180.0 / std::f64::consts::PI
            })
            .collect();
        assert!(err.len() > 2000, "{}", err.len());
        let n = err.len() as f64;
        let rms = (err.iter().map(|e| e.length_squared()).sum::<f64>() / n).sqrt();
        assert!((rms - 0.5).abs() < 0.025, "RMS {rms}");
        let lag1 = err.windows(2).map(|w| w[0].dot(w[1])).sum::<f64>() / (n - 1.0);
        let rho = lag1 / (rms * rms);
        assert!(rho.abs() < 0.1, "lag-one correlation {rho}");
    }

    /// The drift alone is a ramp: 0 at the start, `imu_drift_deg` at the
    /// last sample, half of it at the middle.
    #[test]
    fn imu_drift_ramps_to_the_amount_asked() {
        let (drifting, exact) = (imu_of(0.0, 3.0, 10), imu_of(0.0, 0.0, 10));
        let angle =
            |k: usize| super::super::orientation::angle_between_deg(drifting[k].1, exact[k].1);
        let last = drifting.len() - 1;
        assert!(angle(0) < 1e-9);
        assert!((angle(last) - 3.0).abs() < 0.01, "{}", angle(last));
        // Linear in time: the middle sample's share of the last one's.
        let mid = last / 2;
        let share = drifting[mid].0 / drifting[last].0;
        assert!((angle(mid) / angle(last) - share).abs() < 1e-6);
    }

    fn pose(yaw_deg: f64, pitch_deg: f64, roll_deg: f64) -> HeadPose {
        HeadPose {
            yaw_deg,
            pitch_deg,
            roll_deg,
            sigma_deg: 0.0,
        }
    }

    /// The head's angles on paper (issue 23): yaw 90 turns a camera that
    /// looks along -Z to look along -X (counter-clockwise seen from +Y);
    /// pitch 30 looks up by 30 degrees; roll 90 turns the camera's right
    /// (+x) to world up (counter-clockwise as the camera sees it).
    #[test]
    fn head_angles_on_paper() {
        let r = |p: HeadPose, v: DVec3| p.rotation() * v;
        assert!((r(pose(90.0, 0.0, 0.0), DVec3::NEG_Z) - DVec3::NEG_X).length() < 1e-15);
        let (s, c) = 30f64.to_radians().sin_cos();
        let up = r(pose(0.0, 30.0, 0.0), DVec3::NEG_Z);
        assert!((up - DVec3::new(0.0, s, -c)).length() < 1e-15, "{up}");
        assert!((r(pose(0.0, 0.0, 90.0), DVec3::X) - DVec3::Y).length() < 1e-15);
    }

    /// `head_pose_of` is the inverse of `R_y(yaw) R_x(pitch) R_z(roll)`,
    /// glam's intrinsic YXZ and no other order: a setting comes back number
    /// for number (another order would give other angles for the same
    /// rotation: R_x R_y R_z of the same angles is a rotation 6 degrees
    /// away), and random rotations (near the poles too, where yaw and roll
    /// share an axis) come back as the same rotation through
    /// [`HeadPose::rotation`].
    #[test]
    fn head_poses_round_trip_through_the_rotation() {
        let (yaw, pitch, roll) = head_pose_of(pose(30.0, 20.0, 10.0).rotation());
        assert!(
            (yaw - 30.0).abs() < 1e-12
                && (pitch - 20.0).abs() < 1e-12
                && (roll - 10.0).abs() < 1e-12,
            "{yaw} {pitch} {roll}"
        );
        let other = DQuat::from_rotation_x(20f64.to_radians())
            * DQuat::from_rotation_y(30f64.to_radians())
            * DQuat::from_rotation_z(10f64.to_radians());
        let apart =
            super::super::orientation::angle_between_deg(other, pose(30.0, 20.0, 10.0).rotation());
        assert!(apart > 5.0, "{apart}");
        let mut rng = Rng::new(5);
        let mut cases: Vec<DQuat> = (0..2000)
            .map(|_| DQuat::from_axis_angle(rng.unit(), std::f64::consts::PI * rng.uniform()))
            .collect();
        for near_pole in [89.9, 90.0, -89.99, -90.0] {
            cases.push(pose(40.0, near_pole, -15.0).rotation());
        }
        for q in cases {
            let (yaw_deg, pitch_deg, roll_deg) = head_pose_of(q);
            assert!((-90.0..=90.0).contains(&pitch_deg), "{pitch_deg}");
            // The angle of back q^-1 from its vector part (an arc cosine
            // of the dot product loses half the digits near 0).
            let d = pose(yaw_deg, pitch_deg, roll_deg).rotation() * q.inverse();
            let angle = 2.0 * d.xyz().length().atan2(d.w.abs());
            assert!(angle < 1e-12, "{q}: {angle} radians");
        }
    }

    /// head:6 on paper: yaws 0, 60, ..., 300 at pitch 0, then the zenith
    /// and the nadir; view 1 looks along (-sin 60, 0, -cos 60).
    #[test]
    fn head_rig_on_paper() {
        let rig = head_rig(6);
        let angles: Vec<(f64, f64, f64)> = rig
            .iter()
            .map(|p| (p.yaw_deg, p.pitch_deg, p.roll_deg))
            .collect();
        let mut want: Vec<(f64, f64, f64)> = (0..6).map(|k| (60.0 * k as f64, 0.0, 0.0)).collect();
        want.extend([(0.0, 90.0, 0.0), (0.0, -90.0, 0.0)]);
        assert_eq!(angles, want);
        let (s, c) = 60f64.to_radians().sin_cos();
        let d = rig[1].rotation() * DVec3::NEG_Z;
        assert!((d - DVec3::new(-s, 0.0, -c)).length() < 1e-15, "{d}");
        assert!((rig[6].rotation() * DVec3::NEG_Z - DVec3::Y).length() < 1e-15);
        assert!((rig[7].rotation() * DVec3::NEG_Z + DVec3::Y).length() < 1e-15);
    }

    /// The stated poses: the settings themselves with no noise; with noise
    /// A, the angle from the truth has an RMS of A. Its square is A^2 / 3
    /// times a chi-square of 3 degrees (mean 3, variance 6), so the mean
    /// square over m = 3000 views has a relative spread of sqrt(6 / 9 / m)
    /// = 0.015: within 8 % of A^2 is over 5 spreads.
    #[test]
    fn stated_poses_have_the_rms_error_asked() {
        let mut rng = Rng::new(9);
        let settings: Vec<HeadPose> = (0..3000)
            .map(|k| pose(0.12 * k as f64, 3.0 * (k % 61) as f64 - 90.0, 0.0))
            .collect();
        for s in &settings[..50] {
            let stated = stated_pose(s, 0.0, &mut rng);
            assert_eq!(stated, *s);
        }
        let a = 1.5;
        let mut sum = 0.0;
        for s in &settings {
            let stated = stated_pose(s, a, &mut rng);
            assert_eq!(stated.sigma_deg, a);
            assert!((stated.yaw_deg - s.yaw_deg).abs() <= 180.0, "{stated:?}");
            let angle =
                super::super::orientation::angle_between_deg(stated.rotation(), s.rotation());
            sum += angle * angle;
        }
        let ms = sum / settings.len() as f64;
        assert!((ms / (a * a) - 1.0).abs() < 0.08, "mean square {ms}");
    }

    /// A 180-degree fisheye whose circle (radius 6) fills a 16 x 12 frame's
    /// height: 90 degrees from the axis at the circle's left, right, top
    /// and bottom, so both fields are 180 degrees; a Brown-Conrady lens
    /// with no distortion has the pinhole's fields.
    #[test]
    fn fields_through_a_lens() {
        let fisheye = Camera {
            width: 16,
            height: 12,
            fx: 6.0 / std::f64::consts::FRAC_PI_2,
            fy: 6.0 / std::f64::consts::FRAC_PI_2,
            cx: 8.0,
            cy: 6.0,
            lens: Lens::Fisheye {
                k: [0.0; 4],
                theta_max: std::f64::consts::FRAC_PI_2,
            },
            circle: Some(6.0),
        };
        let (h, v) = fields_deg(&fisheye);
        assert!(
            (h - 180.0).abs() < 1e-9 && (v - 180.0).abs() < 1e-9,
            "{h} {v}"
        );
        let pinhole = Camera::from_hfov(64, 48, 60.0);
        let plain = Camera {
            lens: Lens::BrownConrady {
                k1: 0.0,
                k2: 0.0,
                p1: 0.0,
                p2: 0.0,
                k3: 0.0,
                r_max: 2.0,
            },
            ..pinhole
        };
        let (h, v) = fields_deg(&plain);
        let vfov = 2.0 * (24.0f64 / pinhole.fy).atan().to_degrees();
        assert!(
            (h - 60.0).abs() < 1e-9 && (v - vfov).abs() < 1e-9,
            "{h} {v}"
        );
    }

    /// Outside a fisheye's circle nothing is imaged: a pixel whose every
    /// sub-sample lies outside is 0 under a uniform probe of 1, the centre
    /// pixel is 1; the auto exposure averages only the pixels whose centres
    /// lie inside the circle (those within 6 of (8, 6), counted here).
    #[test]
    fn nothing_is_seen_outside_the_circle() {
        let probe = EnvMap::new(
            crate::envmap::Grid::Equirect {
                width: 8,
                height: 4,
            },
            vec![[1.0; 3]; 32],
        )
        .unwrap();
        let cam = Camera {
            width: 16,
            height: 12,
            fx: 6.0 / std::f64::consts::FRAC_PI_2,
            fy: 6.0 / std::f64::consts::FRAC_PI_2,
            cx: 8.0,
            cy: 6.0,
            lens: Lens::Fisheye {
                k: [0.0; 4],
                theta_max: std::f64::consts::FRAC_PI_2,
            },
            circle: Some(6.0),
        };
        let r = render_radiance(&probe, &cam, DQuat::IDENTITY);
        assert_eq!(r[0], [0.0; 3]);
        assert_eq!(r[15], [0.0; 3]);
        assert!((r[6 * 16 + 8][1] - 1.0).abs() < 1e-6, "{:?}", r[6 * 16 + 8]);
        // Inside the circle luminance 2, outside 100: the mean seen is 2.
        let inside = |k: usize| {
            let (x, y) = ((k % 16) as f64 + 0.5, (k / 16) as f64 + 0.5);
            (x - 8.0).hypot(y - 6.0) < 6.0
        };
        let fake: Vec<[f64; 3]> = (0..16 * 12)
            .map(|k| if inside(k) { [2.0; 3] } else { [100.0; 3] })
            .collect();
        let t = auto_exposure_seen(&fake, &cam);
        assert!((t - MID_GREY / 2.0).abs() < 1e-12, "{t}");
    }
}
