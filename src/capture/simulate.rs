//! The capture simulator: capture sets rendered from a known HDR probe
//! through the same camera model `capture-merge` inverts, so every claim
//! about a merge can be measured against ground truth.
//!
//! Rules, in the order a pixel meets them:
//! 1. **Geometry.** Frame `k` has the true orientation `q_k` (camera to
//!    world, [`super::orientation`]); pixel `(px, py)` is the mean of
//!    [`SUPERSAMPLE`]` x `[`SUPERSAMPLE`] bilinear probe lookups at evenly
//!    spread points inside it ([`super::camera`]).
//! 2. **Exposure.** The auto exposure of an orientation maps the frame's
//!    mean linear luminance (Rec. 709) to [`MID_GREY`] of the clipping
//!    level: `t_auto = MID_GREY / mean`. A bracket takes each orientation
//!    at several multiples of `t_auto`; the exposure `x = L t` is in units
//!    where 1 is the level the curve clips (or nearly clips) at. The
//!    exposure time written is `t / x_128`, `x_128 = f^-1(128 / 255)`: a
//!    merge through the true response, normalised at code 128, then gives
//!    back the probe's radiance itself, not a multiple of it.
//! 3. **Response.** The signal `s = f(x)` in `[0, 1]` is
//!    - `gamma2.2`: `s = min(x, 1)^(1/2.2)`;
//!    - `scurve`: `s = x^2.4 / (x^2.4 + 0.18^2.4)`, a film-like curve
//!      logistic in log exposure (`0.5 + 0.5 tanh(1.2 ln(x / 0.18))`),
//!      about 7.5 stops from code 1 to code 254;
//!    - a table: the inverse of a `response.json`, read between rows.
//! 4. **Noise and quantisation.** Gaussian noise of standard deviation
//!    `noise` is added to `s`, then `code = round(255 clamp(s, 0, 1))`.
//! 5. **IMU.** Samples at [`IMU_RATE_HZ`] from the true path (each
//!    orientation held while its bracket is taken, slerped between
//!    orientations): sample `i` at time `t_i` is
//!    `exp(t_i / T * drift_deg * a) exp(n_i) q_true(t_i)`, both errors
//!    turning world directions (left factors).
//!    - **Noise** `n_i` is white: a rotation vector of three independent
//!      Gaussian components of standard deviation `imu_noise_deg / sqrt(3)`
//!      for every sample, independent from sample to sample, so the angle
//!      of each sample's error has an RMS of `imu_noise_deg` (a raw,
//!      unfiltered orientation sensor; `capture-merge` smooths the log
//!      around each frame time, see [`super::orientation`]).
//!    - **Drift** is a ramp about one random unit axis `a`, from 0 at
//!      `t = 0` to `imu_drift_deg` at the end of the log `T`: a constant
//!      gyroscope bias integrated from the start of the log.
//!
//!    With neither, the log gives every frame its true orientation
//!    exactly.
//!
//! Paths: `rings` (default) are horizontal rings of yaw steps at
//! elevations chosen for overlap from the field of view, plus the two
//! poles ([`rings_path`]); `spiral` is one continuous spiral from the
//! bottom pole to the top with about the same spacing.

use super::camera::Camera;
use super::response::InverseResponse;
use super::Frame;
use crate::envmap::EnvMap;
use glam::{DQuat, DVec3};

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

/// The vertical field of view in degrees.
pub fn vfov_deg(camera: &Camera) -> f64 {
    (2.0 * (camera.height as f64 / 2.0 / camera.fy).atan()).to_degrees()
}

/// Rings: elevations spaced by `(1 - OVERLAP) vfov` from the horizon up
/// and down until a ring's top edge passes the pole; each ring has enough
/// yaw steps that neighbours overlap by `OVERLAP` of the horizontal field
/// at the ring's edge nearest the horizon; then one frame at each pole.
pub fn rings_path(camera: &Camera) -> Vec<DQuat> {
    let hfov = camera.hfov_deg();
    let vfov = vfov_deg(camera);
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

/// What to simulate.
#[derive(Clone, Debug)]
pub struct SimOptions {
    /// The camera.
    pub camera: Camera,
    /// True orientation of each view.
    pub path: Vec<DQuat>,
    /// Multiples of the auto exposure at each view (`[1.0]`: auto only).
    pub bracket: Vec<f64>,
    /// The response curve.
    pub curve: Curve,
    /// Gaussian noise on the signal.
    pub noise: f64,
    /// IMU noise, degrees (standard deviation per sample).
    pub imu_noise_deg: f64,
    /// IMU drift at the end of the path, degrees.
    pub imu_drift_deg: f64,
    /// Seed.
    pub seed: u64,
}

/// One simulated frame.
#[derive(Clone, Debug)]
pub struct SimFrame {
    /// The codes.
    pub frame: Frame,
    /// Capture time on the IMU clock.
    pub t: f64,
    /// Exposure time.
    pub exposure_s: f64,
    /// True orientation.
    pub q_true: DQuat,
}

/// A simulated capture.
#[derive(Clone, Debug)]
pub struct SimCapture {
    /// Frames in capture order.
    pub frames: Vec<SimFrame>,
    /// IMU samples `(t, q)`.
    pub imu: Vec<(f64, DQuat)>,
    /// The response `capture-merge` should find.
    pub response: InverseResponse,
}

/// The mean Rec. 709 luminance of a pixel grid's radiance.
fn luminance(c: [f64; 3]) -> f64 {
    0.2126 * c[0] + 0.7152 * c[1] + 0.0722 * c[2]
}

/// The supersampled radiance of every pixel of a view.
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

/// The auto exposure of a view.
pub fn auto_exposure(radiance: &[[f64; 3]]) -> f64 {
    let mean = radiance.iter().map(|&p| luminance(p)).sum::<f64>() / radiance.len() as f64;
    MID_GREY / mean.max(1e-12)
}

/// Simulates a capture of `probe` (see the module rules).
pub fn simulate(probe: &EnvMap, opts: &SimOptions) -> SimCapture {
    use rayon::prelude::*;
    let cam = &opts.camera;
    let views: Vec<Vec<[f64; 3]>> = opts
        .path
        .par_iter()
        .map(|&q| render_radiance(probe, cam, q))
        .collect();
    let mut rng = Rng::new(opts.seed);
    let mut frames = Vec::new();
    // Exposure times are written in units where a merge through the true
    // response (g(128) = 0) gives back the probe's own radiance.
    let x128 = opts.curve.inverse(128.0 / 255.0, 1);
    for (k, (radiance, &q)) in views.iter().zip(&opts.path).enumerate() {
        let t_auto = auto_exposure(radiance);
        for (b, &m) in opts.bracket.iter().enumerate() {
            let t = m * t_auto;
            let codes = expose(radiance, t, &opts.curve, opts.noise, &mut rng);
            frames.push(SimFrame {
                frame: Frame {
                    width: cam.width,
                    height: cam.height,
                    codes,
                },
                t: view_time(k) + b as f64 * BRACKET_STEP_S,
                exposure_s: t / x128,
                q_true: q,
            });
        }
    }
    let hold = opts.bracket.len() as f64 * BRACKET_STEP_S;
    let end = view_time(opts.path.len() - 1) + hold + 0.1;
    let samples = (end * IMU_RATE_HZ).ceil() as usize + 1;
    let drift_axis = rng.unit();
    // Per component, so that the angle's RMS is imu_noise_deg.
    let sigma = opts.imu_noise_deg.to_radians() / 3f64.sqrt();
    let imu = (0..samples)
        .map(|i| {
            let t = i as f64 / IMU_RATE_HZ;
            let truth = true_orientation(&opts.path, t, hold);
            let n = rng.normal3() * sigma;
            let noise = DQuat::from_scaled_axis(n);
            let drift =
                DQuat::from_axis_angle(drift_axis, opts.imu_drift_deg.to_radians() * t / end);
            (t, (drift * noise * truth).normalize())
        })
        .collect();
    SimCapture {
        frames,
        imu,
        response: opts.curve.inverse_response(),
    }
}

/// When view `k`'s bracket starts.
pub fn view_time(k: usize) -> f64 {
    0.1 + k as f64 * STEP_S
}

/// The true orientation at time `t`: view `k` from `view_time(k) - 0.05`
/// to `view_time(k) + hold + 0.05`, slerped between views.
fn true_orientation(path: &[DQuat], t: f64, hold: f64) -> DQuat {
    let margin = 0.05;
    for k in 0..path.len() {
        let start = view_time(k) - margin;
        let stop = view_time(k) + hold + margin;
        if t < start {
            if k == 0 {
                return path[0];
            }
            let prev = view_time(k - 1) + hold + margin;
            let f = ((t - prev) / (start - prev)).clamp(0.0, 1.0);
            return path[k - 1].slerp(path[k], f).normalize();
        }
        if t <= stop {
            return path[k];
        }
    }
    path[path.len() - 1]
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
        let hold = 3.0 * BRACKET_STEP_S;
        for (k, &q) in path.iter().enumerate() {
            for b in 0..3 {
                let t = view_time(k) + b as f64 * BRACKET_STEP_S;
                assert_eq!(true_orientation(&path, t, hold), q);
            }
        }
    }

    fn imu_of(noise_deg: f64, drift_deg: f64, views: usize) -> SimCapture {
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
            path: (0..views).map(|k| look(10.0 * k as f64, 0.0)).collect(),
            bracket: vec![1.0],
            curve: Curve::Gamma22,
            noise: 0.0,
            imu_noise_deg: noise_deg,
            imu_drift_deg: drift_deg,
            seed: 3,
        };
        simulate(&probe, &opts)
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
            .imu
            .iter()
            .zip(&exact.imu)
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
        let angle = |k: usize| {
            super::super::orientation::angle_between_deg(drifting.imu[k].1, exact.imu[k].1)
        };
        let last = drifting.imu.len() - 1;
        assert!(angle(0) < 1e-9);
        assert!((angle(last) - 3.0).abs() < 0.01, "{}", angle(last));
        // Linear in time: the middle sample's share of the last one's.
        let mid = last / 2;
        let share = drifting.imu[mid].0 / drifting.imu[last].0;
        assert!((angle(mid) / angle(last) - share).abs() < 1e-6);
    }
}
