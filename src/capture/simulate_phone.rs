//! A simulated phone (issue 24): how the device moves, when its frames are
//! taken and stamped, and the sensor logs it writes in a phone's own
//! formats and axes. The readers are [`super::set::logs`] and
//! [`super::device`]; every log here is the inverse of its reader, so a
//! merge of the capture recovers the true orientations.
//!
//! Rules:
//! - **Motion** ([`Motion`]). `Hold` is the simulator's motion since
//!   issue 22: view `k` is held from `view_time(k) - 0.05` to its last
//!   frame plus 0.05 s, and the device slerps from one view to the next in
//!   between. `Sweep { deg_per_s, turn_s }` never stops: it slerps from
//!   view to view at the constant angular speed `deg_per_s` (each segment
//!   lasts its angle over the speed), reaches view 0 at `view_time(0)` and
//!   takes each view's bracket on the move from the moment it reaches the
//!   view, [`super::simulate::BRACKET_STEP_S`] apart, so the frames of one
//!   bracket have different orientations; it stops at the last view. A
//!   hand cannot change its angular velocity at once, so every change (a
//!   turn from one segment's direction to the next, the start from rest
//!   and the stop) takes `turn_s` seconds ([`DEFAULT_TURN_S`]), centred
//!   on the view's key: over `[t_k - h, t_k + h]` (`h = turn_s / 2`, at
//!   most half of either segment beside it) the angular velocity goes
//!   linearly from the incoming segment's to the outgoing one's,
//!   integrated in the tangent space at the view, so the path cuts each
//!   corner by `|w_out - w_in| h / 4` (0.75 degrees at a start from rest
//!   at 30 degrees a second) and meets both segments with their own
//!   orientation and velocity. `turn_s = 0` is the instant turn the
//!   simulator had before: a corner at every view, where any smoothing of
//!   the log, capture-merge's included, is biased (docs/capture.md).
//!   Every frame is rendered at its own true orientation, the one at its
//!   time stamp (mid-exposure): the simulator draws no motion blur.
//! - **Time** ([`Timeline`]). The IMU log starts at `t = 0` and is
//!   sampled at [`super::simulate::IMU_RATE_HZ`] up to 0.1 s past the last
//!   frame. A gyroscope log starts with the device still for
//!   [`STILL_S`] + 0.05 s (the reader's `still_s` is 1 s), the views
//!   coming [`STILL_S`] + [`super::simulate::STEP_S`] later than the
//!   other formats' (hold) or after the still interval (sweep). With a
//!   clock offset `S` (`time_offset_s`), a frame taken at IMU time `t` is
//!   stamped `t - S` in `capture.json`: a frame stamped `t` was taken at
//!   IMU time `t + S`, as issue 24 states it; the views come `S` later
//!   (`S > 0`) or the log runs `|S|` longer (`S < 0`), so that every stamp
//!   stays inside the log. The offset is not written to
//!   `capture.json` (it is what the user does not know), only to
//!   `truth.json`.
//! - **Orientation logs.** The true camera orientation `q` (camera to
//!   our world) is perturbed by the IMU noise and drift exactly as
//!   [`super::simulate`] perturbs the lightprobe log, then written as the
//!   log's `R_log = M^-1 q C^-1` (`M` [`super::device::z_up_to_world`],
//!   `C` the camera in the device, [`CameraToDevice`]), the inverse of the
//!   reader's `R_cam = M R_log C`, its scalar made non-negative as
//!   Android's `getQuaternionFromVector` gives it.
//!   - `android-rotation-vector`: `timestamp_ns,x,y,z,w`, integer
//!     nanoseconds; the world east-north-up with north along our -Z.
//!   - `android-game-rotation-vector` and `ios-attitude` (`t,x,y,z,w`,
//!     seconds; the rotation from device axes to Core Motion's
//!     `xArbitraryZVertical` frame, the same rotation as the game
//!     vector's): a z-up world of arbitrary yaw, so the log's world is
//!     turned by a random yaw `psi` (uniform in `[0, 360)` degrees, drawn
//!     from its own generator of the seed) about its z: `R_log' = R_z(psi)
//!     R_log`. A merge then sees every orientation as `R_y(psi) q` and
//!     its map is the probe turned by `psi` about +Y; `truth.json` records
//!     `psi` as `log_world_yaw_deg` (its frames' `q_wxyz` stay in the
//!     probe's world).
//! - **Gyroscope** (`t,wx,wy,wz`, seconds and rad/s about the device's
//!   axes): each sample is the device's mean body rate over its sample
//!   period centred on it, the rotation vector of `D(t - dt/2)^-1 D(t +
//!   dt/2)` over `dt` (`D = q C^-1`, device to world, from the true path),
//!   what a rate gyroscope averaging over its period reports: exact on a
//!   steady turn, and at a corner of the path its samples' trapezoid sum
//!   still turns by the path's turn, up to turning about the mean of the
//!   two rates at once rather than one after the other (about `|w1 x w2|
//!   dt^2 / 8` per corner: 2e-4 degrees at 30 deg/s and a right angle).
//!   To it are added
//!   - a constant bias, `imu_drift_deg / T` rad/s (in radians) about one
//!     random unit device axis, `T` the log's length: uncorrected, it
//!     drifts by `imu_drift_deg` at the end of the log, as the
//!     orientation formats' ramp does; the reader estimates it over the
//!     still interval and removes it (up to the noise's mean there);
//!   - white noise: three independent Gaussian components of standard
//!     deviation `imu_noise_deg / sqrt(3)` degrees per second per sample
//!     (RMS `imu_noise_deg` deg/s), independent from sample to sample;
//!     integrated, a random walk of about `imu_noise_deg dt sqrt(n)`
//!     degrees after `n` samples, plus the bias estimate's error (the
//!     noise's mean over the still interval) times the time since.
//! - **Start of a gyroscope log.** Without an accelerometer the reader
//!   takes the camera at the log's start as the identity, so the device
//!   starts there: camera upright looking along -Z, still, then turns to
//!   view 0. With `--accelerometer` (`acc.csv`, `t,ax,ay,az` in m/s^2 with
//!   Android's sign, `g = 9.80665` up in device axes, `C q^-1 (0, g, 0)`
//!   at rest; see **Accelerometer** below) it starts still at view 0,
//!   and the reader's start, the tilt from gravity and the yaw that puts
//!   the camera's view over -Z, is the truth turned by minus the view's
//!   yaw: `truth.json`'s `log_world_yaw_deg` (0 for the rings and spiral
//!   paths, whose view 0 has yaw 0).
//! - **Accelerometer** (`acc.csv`, sampled with the gyroscope). It reads
//!   the specific force in device axes, `C q^-1 (g Y + a)`, plus noise:
//!   - `a` is the device's own acceleration. A phone swept by hand turns
//!     about the body holding it, not about its camera: the camera sits
//!     `lever_arm_m` in front of a fixed pivot, along its view, `p(t) =
//!     L q(t) (-Z)` ([`DEFAULT_LEVER_ARM_M`]; 0 turns it about its own
//!     centre). As the gyroscope's rate, each sample is the mean over its
//!     sample period centred on it, `(p'(t + dt/2) - p'(t - dt/2)) / dt`,
//!     the velocities by central differences [`DIFF_S`] wide. A steady
//!     horizontal sweep at `w` then reads the centripetal `L w^2` towards
//!     the pivot (0.08 m/s^2, half a degree of tilt, at 30 degrees a second
//!     and 0.3 m), and a turn's angular acceleration `alpha` adds `L alpha`
//!     across the view (0.79 m/s^2 while a 30 degrees a second sweep
//!     starts or stops over the default 0.2 s, less at a view it passes).
//!     Under `Hold` the turns between views are instant, so the samples at
//!     each corner read the velocity's jump (tens of m/s^2), none of them
//!     at a frame or in the still interval. The images see none of it:
//!     the probe is at infinity.
//!   - White noise: three independent Gaussian components of standard
//!     deviation `accelerometer_noise` m/s^2 per sample
//!     ([`DEFAULT_ACCEL_NOISE`]), from the seed's own generator, so that
//!     the gyroscope's draws stay those of a capture without it.
//!   - No bias: a constant error in device axes is not simulated (a
//!     phone's factory calibration leaves a few hundredths of a m/s^2; the
//!     start's tilt would be off by its horizontal part over g).

use super::device::{z_up_to_world, CameraToDevice};
use super::set::logs::ImuFormat;
use super::simulate::{view_time, Rng, BRACKET_STEP_S, IMU_RATE_HZ, STEP_S};
use glam::{DQuat, DVec3};

/// Seconds of stillness a simulated gyroscope log starts with (the
/// reader's default `still_s`).
pub const STILL_S: f64 = 1.0;
/// Standard gravity, m/s^2.
pub const GRAVITY: f64 = 9.80665;
/// Seconds a view is held beyond its bracket at each end (hold motion).
const MARGIN_S: f64 = 0.05;
/// The accelerometer's noise per sample and axis by default, m/s^2: a
/// phone-class MEMS accelerometer's noise density (about 150 micro-g per
/// root hertz) over the 50 Hz bandwidth of a 100 Hz log.
pub const DEFAULT_ACCEL_NOISE: f64 = 0.01;
/// The camera's distance in front of the pivot a hand turns it about by
/// default, metres (a phone held before the body, module rules).
pub const DEFAULT_LEVER_ARM_M: f64 = 0.3;
/// The width of the central differences that give the device's velocity,
/// seconds (module rules).
pub const DIFF_S: f64 = 1e-4;

/// The name `capture.json` gives a log format ([`ImuFormat::ALL`]).
pub fn format_name(format: ImuFormat) -> &'static str {
    ImuFormat::ALL
        .iter()
        .find(|(_, f)| *f == format)
        .map_or("lightprobe", |(n, _)| n)
}

/// Whether a log format's world has an arbitrary yaw (module rules).
pub fn arbitrary_yaw(format: ImuFormat) -> bool {
    matches!(
        format,
        ImuFormat::AndroidGameRotationVector | ImuFormat::IosAttitude
    )
}

/// How the device moves between views (module rules).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Motion {
    /// Each view held while its bracket is taken.
    Hold,
    /// A continuous sweep at this angular speed, degrees per second, each
    /// change of the angular velocity taking `turn_s` seconds.
    Sweep {
        /// Degrees per second.
        deg_per_s: f64,
        /// Seconds each change of angular velocity takes (0: instantly).
        turn_s: f64,
    },
}

/// Seconds a sweep's change of angular velocity takes by default
/// (`sweep:DEG_PER_S` without `:TURN_S`): a hand turning from one view's
/// direction to the next at 30 degrees a second accelerates at about 200
/// degrees per second squared over it (module rules).
pub const DEFAULT_TURN_S: f64 = 0.2;

/// The phone side of a simulated sweep.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Phone {
    /// The log's format.
    pub format: ImuFormat,
    /// How the camera sits in the device.
    pub camera_to_device: CameraToDevice,
    /// Whether a gyroscope log comes with an accelerometer log.
    pub accelerometer: bool,
    /// The accelerometer's noise per sample and axis, m/s^2.
    pub accelerometer_noise: f64,
    /// The camera's distance in front of the pivot it turns about, metres.
    pub lever_arm_m: f64,
    /// The motion.
    pub motion: Motion,
    /// `time_offset_s`: a frame stamped `t` was taken at IMU time `t + S`.
    pub time_offset_s: f64,
}

impl Default for Phone {
    /// The simulator's capture before issue 24: a lightprobe log, views
    /// held, one clock.
    fn default() -> Phone {
        Phone {
            format: ImuFormat::Lightprobe,
            camera_to_device: CameraToDevice::RearPortrait,
            accelerometer: false,
            accelerometer_noise: 0.0,
            lever_arm_m: 0.0,
            motion: Motion::Hold,
            time_offset_s: 0.0,
        }
    }
}

/// A corner of the true path: at time `t` the orientation `q`; from it to
/// the next key the orientation stays `q` (`hold`) or slerps to the next.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Key {
    t: f64,
    q: DQuat,
    hold: bool,
}

/// The true orientation over time: piecewise slerps between keys, held
/// before the first and after the last, each change of angular velocity
/// at a key spread over `turn_s` around it (module rules).
#[derive(Clone, Debug, PartialEq)]
pub struct Trajectory {
    keys: Vec<Key>,
    turn_s: f64,
}

impl Trajectory {
    /// The camera's true orientation at IMU time `t`.
    pub fn at(&self, t: f64) -> DQuat {
        if self.turn_s > 0.0 {
            if let Some(q) = self.turning_at(t) {
                return q;
            }
        }
        self.piecewise_at(t)
    }

    /// The world angular velocity (rotation vector per second) from key
    /// `i` to key `i + 1`; 0 outside the keys and while held.
    fn velocity(&self, i: Option<usize>) -> DVec3 {
        let Some(i) = i.filter(|&i| i + 1 < self.keys.len()) else {
            return DVec3::ZERO;
        };
        let (a, b) = (self.keys[i], self.keys[i + 1]);
        if a.hold || b.t <= a.t {
            return DVec3::ZERO;
        }
        let d = b.q * a.q.inverse();
        let d = if d.w < 0.0 { -d } else { d };
        d.to_scaled_axis() / (b.t - a.t)
    }

    /// Inside a key's turn: the angular velocity goes linearly from the
    /// incoming segment's `w_in` to the outgoing `w_out` over `[t_k - h,
    /// t_k + h]` (`h` half of `turn_s`, at most half of either adjacent
    /// segment), integrated in the tangent space at the key: `q = exp(r)
    /// q_k` with `r(tau) = w_in tau + (w_out - w_in) (tau + h)^2 / (4 h)`,
    /// which meets both segments with their own orientation and velocity.
    fn turning_at(&self, t: f64) -> Option<DQuat> {
        let k = self.keys.partition_point(|key| key.t < t);
        // The nearest key at or after t, or the one before.
        for k in [k.checked_sub(1), Some(k)].into_iter().flatten() {
            let Some(key) = self.keys.get(k) else {
                continue;
            };
            let mut h = 0.5 * self.turn_s;
            if k > 0 {
                h = h.min(0.5 * (key.t - self.keys[k - 1].t));
            }
            if let Some(next) = self.keys.get(k + 1) {
                h = h.min(0.5 * (next.t - key.t));
            }
            let tau = t - key.t;
            if h <= 0.0 || tau.abs() >= h {
                continue;
            }
            let w_in = self.velocity(k.checked_sub(1));
            let w_out = self.velocity(Some(k));
            let r = w_in * tau + (w_out - w_in) * (tau + h).powi(2) / (4.0 * h);
            return Some((DQuat::from_scaled_axis(r) * key.q).normalize());
        }
        None
    }

    /// The path without its turns: held or slerped between keys.
    fn piecewise_at(&self, t: f64) -> DQuat {
        let first = self.keys[0];
        if t <= first.t {
            return first.q;
        }
        for w in self.keys.windows(2) {
            let (a, b) = (w[0], w[1]);
            if a.hold {
                if t <= b.t {
                    return a.q;
                }
            } else if t < b.t {
                let f = ((t - a.t) / (b.t - a.t)).clamp(0.0, 1.0);
                return a.q.slerp(b.q, f).normalize();
            }
        }
        self.keys[self.keys.len() - 1].q
    }
}

/// When everything happens (module rules).
#[derive(Clone, Debug, PartialEq)]
pub struct Timeline {
    /// The true path.
    pub trajectory: Trajectory,
    /// Every frame's view and IMU time, in capture order (views, then
    /// their brackets).
    pub frames: Vec<(usize, f64)>,
    /// The IMU log's last time, seconds (its samples run from 0).
    pub end: f64,
}

/// The angle of the rotation from `a` to `b`, radians (from the vector
/// part, precise near 0).
pub fn angle_between(a: DQuat, b: DQuat) -> f64 {
    let d = a.inverse() * b;
    2.0 * d.xyz().length().atan2(d.w.abs())
}

/// The timeline of `path` with `bracket` frames per view (module rules).
pub fn timeline(path: &[DQuat], bracket: usize, phone: &Phone) -> Timeline {
    let gyro = phone.format == ImuFormat::Gyroscope;
    let identity_start = gyro && !phone.accelerometer;
    let turn_s = match phone.motion {
        Motion::Hold => 0.0,
        Motion::Sweep { turn_s, .. } => turn_s,
    };
    let mut keys = Vec::new();
    if identity_start {
        keys.push(Key {
            t: 0.0,
            q: DQuat::IDENTITY,
            hold: true,
        });
        // The first turn (from rest) starts after the still interval.
        keys.push(Key {
            t: STILL_S + MARGIN_S + 0.5 * turn_s,
            q: DQuat::IDENTITY,
            hold: false,
        });
    }
    let mut frames = Vec::new();
    // Every frame's stamp stays inside the log: an offset S > 0 stamps
    // frames S early, so the views come S later; S < 0 stamps them late,
    // so the log runs on |S| longer.
    let (late, longer) = (
        phone.time_offset_s.max(0.0),
        (-phone.time_offset_s).max(0.0),
    );
    let end = match phone.motion {
        Motion::Hold => {
            let lead = late + if gyro { STILL_S + STEP_S } else { 0.0 };
            let hold = bracket as f64 * BRACKET_STEP_S;
            for (k, &q) in path.iter().enumerate() {
                let vt = lead + view_time(k);
                keys.push(Key {
                    t: vt - MARGIN_S,
                    q,
                    hold: true,
                });
                keys.push(Key {
                    t: vt + hold + MARGIN_S,
                    q,
                    hold: false,
                });
                frames.extend((0..bracket).map(|b| (k, vt + b as f64 * BRACKET_STEP_S)));
            }
            lead + view_time(path.len() - 1) + hold + 0.1
        }
        Motion::Sweep { deg_per_s, .. } => {
            let speed = deg_per_s.to_radians();
            let mut t = late
                + if gyro {
                    let still = STILL_S + MARGIN_S + 0.5 * turn_s;
                    if identity_start {
                        still + angle_between(DQuat::IDENTITY, path[0]) / speed
                    } else {
                        still
                    }
                } else {
                    view_time(0)
                };
            for (k, &q) in path.iter().enumerate() {
                if k > 0 {
                    t += angle_between(path[k - 1], q) / speed;
                }
                keys.push(Key { t, q, hold: false });
                frames.extend((0..bracket).map(|b| (k, t + b as f64 * BRACKET_STEP_S)));
            }
            let last = frames.last().map_or(t, |f| f.1);
            last.max(t) + 0.1
        }
    } + longer;
    Timeline {
        trajectory: Trajectory { keys, turn_s },
        frames,
        end,
    }
}

/// The IMU sample times from 0 to `end` (the lightprobe log's).
pub fn sample_times(end: f64) -> Vec<f64> {
    let samples = (end * IMU_RATE_HZ).ceil() as usize + 1;
    (0..samples).map(|i| i as f64 / IMU_RATE_HZ).collect()
}

/// What a phone logs.
#[derive(Clone, Debug, PartialEq)]
pub enum ImuLog {
    /// Orientations `(t, q)`, camera to our world, noisy (the lightprobe
    /// log; a device format is written from it, [`orientation_csv`]).
    Orientations(Vec<(f64, DQuat)>),
    /// A gyroscope's rates `(t, w)` in device axes, rad/s, and an
    /// accelerometer's readings `(t, a)` in m/s^2 when asked for.
    Rates {
        /// The gyroscope.
        gyro: Vec<(f64, DVec3)>,
        /// The accelerometer.
        accel: Option<Vec<(f64, DVec3)>>,
    },
}

/// The log world's yaw about its z for a format with an arbitrary yaw
/// (module rules): uniform in `[0, 360)` degrees from its own generator
/// of `seed`, so that the other draws stay those of the lightprobe log.
pub fn log_world_yaw_deg(seed: u64) -> f64 {
    360.0 * Rng::new(seed ^ 0x005e_ed0f_9a3e).uniform()
}

/// A gyroscope log's world yaw as the reader will choose it (module
/// rules): 0 when the device starts at the identity; with an
/// accelerometer, minus the yaw of the starting view's direction (yaw
/// about +Y, 0 along -Z, as [`super::simulate::look`]).
pub fn gyroscope_world_yaw_deg(start: DQuat, accelerometer: bool) -> f64 {
    if !accelerometer {
        return 0.0;
    }
    let v = start * DVec3::NEG_Z;
    -(-v.x).atan2(-v.z).to_degrees()
}

/// The mean body rate of the device over `[t - dt/2, t + dt/2]`, device
/// axes, rad/s (module rules).
pub fn body_rate(trajectory: &Trajectory, c: CameraToDevice, t: f64) -> DVec3 {
    let dt = 1.0 / IMU_RATE_HZ;
    let cr = c.rotation();
    let d = |t: f64| trajectory.at(t) * cr.inverse();
    let mut r = d(t - dt / 2.0).inverse() * d(t + dt / 2.0);
    if r.w < 0.0 {
        r = -r;
    }
    r.to_scaled_axis() / dt
}

/// An accelerometer at rest in device axes for camera orientation `q`:
/// gravity's reaction, `C q^-1 (0, g, 0)` (module rules).
pub fn gravity_reaction(q: DQuat, c: CameraToDevice) -> DVec3 {
    c.rotation() * (q.inverse() * DVec3::Y) * GRAVITY
}

/// The noiseless accelerometer at IMU time `t` in device axes: the
/// specific force `C q^-1 (g Y + a)` with `a` the camera's mean
/// acceleration over the sample period, the camera `lever_arm_m` in front
/// of the pivot (module rules).
pub fn specific_force(
    trajectory: &Trajectory,
    c: CameraToDevice,
    lever_arm_m: f64,
    t: f64,
) -> DVec3 {
    let dt = 1.0 / IMU_RATE_HZ;
    let p = |t: f64| trajectory.at(t) * DVec3::NEG_Z * lever_arm_m;
    let v = |t: f64| (p(t + DIFF_S) - p(t - DIFF_S)) / (2.0 * DIFF_S);
    let a = (v(t + dt / 2.0) - v(t - dt / 2.0)) / dt;
    c.rotation() * (trajectory.at(t).inverse() * (DVec3::Y * GRAVITY + a))
}

/// The seed of the accelerometer's own generator (module rules).
fn accelerometer_seed(seed: u64) -> u64 {
    seed ^ 0x00ac_ce1e_7a7e
}

/// The gyroscope and accelerometer logs of a timeline (module rules):
/// the bias axis drawn first, then each sample's noise; the
/// accelerometer's noise from its own generator of `seed`.
pub fn rates_log(
    tl: &Timeline,
    phone: &Phone,
    noise_deg: f64,
    drift_deg: f64,
    rng: &mut Rng,
    seed: u64,
) -> ImuLog {
    let times = sample_times(tl.end);
    let bias = rng.unit() * (drift_deg.to_radians() / tl.end);
    let sigma = noise_deg.to_radians() / 3f64.sqrt();
    let c = phone.camera_to_device;
    let gyro = times
        .iter()
        .map(|&t| {
            let n = rng.normal3() * sigma;
            (t, body_rate(&tl.trajectory, c, t) + bias + n)
        })
        .collect();
    let accel = phone.accelerometer.then(|| {
        let mut noise = Rng::new(accelerometer_seed(seed));
        times
            .iter()
            .map(|&t| {
                let f = specific_force(&tl.trajectory, c, phone.lever_arm_m, t);
                (t, f + noise.normal3() * phone.accelerometer_noise)
            })
            .collect()
    });
    ImuLog::Rates { gyro, accel }
}

/// The log quaternion `R_log = R_z(yaw) M^-1 q C^-1` of camera orientation
/// `q`, its scalar non-negative (module rules).
pub fn log_quaternion(q: DQuat, c: CameraToDevice, yaw_deg: f64) -> DQuat {
    let r = DQuat::from_rotation_z(yaw_deg.to_radians())
        * z_up_to_world().inverse()
        * q
        * c.rotation().inverse();
    let r = r.normalize();
    if r.w < 0.0 {
        -r
    } else {
        r
    }
}

/// The CSV of an orientation log in `format` (module rules): lightprobe's
/// `t,qw,qx,qy,qz` as the simulator has always written it, Android's
/// `timestamp_ns,x,y,z,w` or Core Motion's `t,x,y,z,w`; `None` for a
/// gyroscope, which logs rates ([`vector_csv`]).
pub fn orientation_csv(
    samples: &[(f64, DQuat)],
    format: ImuFormat,
    c: CameraToDevice,
    yaw_deg: f64,
) -> Option<String> {
    let mut csv = String::from(match format {
        ImuFormat::Lightprobe => "t,qw,qx,qy,qz\n",
        ImuFormat::AndroidRotationVector | ImuFormat::AndroidGameRotationVector => {
            "timestamp_ns,x,y,z,w\n"
        }
        ImuFormat::IosAttitude => "t,x,y,z,w\n",
        ImuFormat::Gyroscope => return None,
    });
    for &(t, q) in samples {
        let line = match format {
            ImuFormat::Lightprobe => {
                format!("{t:.4},{:.9},{:.9},{:.9},{:.9}\n", q.w, q.x, q.y, q.z)
            }
            ImuFormat::AndroidRotationVector | ImuFormat::AndroidGameRotationVector => {
                let r = log_quaternion(q, c, yaw_deg);
                let ns = (t * 1e9).round() as i64;
                format!("{ns},{:.9},{:.9},{:.9},{:.9}\n", r.x, r.y, r.z, r.w)
            }
            _ => {
                let r = log_quaternion(q, c, yaw_deg);
                format!("{t:.6},{:.9},{:.9},{:.9},{:.9}\n", r.x, r.y, r.z, r.w)
            }
        };
        csv.push_str(&line);
    }
    Some(csv)
}

/// The CSV of three-component samples under `header` (`t,wx,wy,wz` or
/// `t,ax,ay,az`).
pub fn vector_csv(header: &str, samples: &[(f64, DVec3)]) -> String {
    let mut csv = format!("{header}\n");
    for (t, v) in samples {
        csv.push_str(&format!("{t:.6},{:.9},{:.9},{:.9}\n", v.x, v.y, v.z));
    }
    csv
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::{FRAC_PI_2, PI};

    fn close(a: DVec3, b: DVec3, tol: f64) -> bool {
        (a - b).length() < tol
    }

    /// Android's quaternion, on paper. The camera upright looking along
    /// -Z (north) with the phone in portrait: the device stands up, a
    /// turn of +90 degrees about east from lying flat, (x, y, z, w) =
    /// (sin 45, 0, 0, cos 45). Looking straight down with the photo's top
    /// north: the device lies flat, top north, the identity. Upright in
    /// landscape-left facing north: the device's x points up, its y (top)
    /// west and its z (screen) south, the matrix with columns (0, 0, 1),
    /// (-1, 0, 0), (0, -1, 0) in east-north-up, whose quaternion
    /// (trace 0: w = 1/2, x = (m21 - m12) / 4w ...) is (1/2, -1/2, 1/2,
    /// 1/2).
    #[test]
    fn android_quaternions_on_paper() {
        let s = 0.5f64.sqrt();
        let up = log_quaternion(DQuat::IDENTITY, CameraToDevice::RearPortrait, 0.0);
        assert!((up.x - s).abs() < 1e-15 && up.y.abs() < 1e-15 && up.z.abs() < 1e-15);
        assert!((up.w - s).abs() < 1e-15);
        let down = DQuat::from_rotation_x(-FRAC_PI_2);
        let flat = log_quaternion(down, CameraToDevice::RearPortrait, 0.0);
        assert!(flat.xyz().length() < 1e-15 && (flat.w - 1.0).abs() < 1e-15);
        let left = log_quaternion(DQuat::IDENTITY, CameraToDevice::RearLandscapeLeft, 0.0);
        let want = [0.5, -0.5, 0.5, 0.5];
        let got = [left.x, left.y, left.z, left.w];
        for (g, w) in got.iter().zip(want) {
            assert!((g - w).abs() < 1e-15, "{got:?}");
        }
        assert!(close(left * DVec3::X, DVec3::Z, 1e-15));
        assert!(close(left * DVec3::Y, DVec3::NEG_X, 1e-15));
        assert!(close(left * DVec3::Z, DVec3::NEG_Y, 1e-15));
        // A log world turned by 90 degrees of yaw: the device's top,
        // north, is then the log's west (R_z(90) takes y to -x).
        let turned = log_quaternion(down, CameraToDevice::RearPortrait, 90.0);
        assert!(close(turned * DVec3::Y, DVec3::NEG_X, 1e-15));
    }

    /// A steady yaw turn on paper: from the identity to 90 degrees about
    /// +Y in one second is pi/2 rad/s about the camera's +y, which is the
    /// device's +y in portrait and its +x in landscape-left (its right
    /// side points up); the sample at the end of the turn averages the
    /// turn's last half period and the stop's first, pi/4. The samples'
    /// trapezoid sum is the turn, pi/2.
    #[test]
    fn gyroscope_rates_of_a_steady_turn_on_paper() {
        let tr = Trajectory {
            turn_s: 0.0,
            keys: vec![
                Key {
                    t: 0.0,
                    q: DQuat::IDENTITY,
                    hold: false,
                },
                Key {
                    t: 1.0,
                    q: DQuat::from_rotation_y(FRAC_PI_2),
                    hold: true,
                },
            ],
        };
        let portrait = body_rate(&tr, CameraToDevice::RearPortrait, 0.5);
        assert!(
            close(portrait, DVec3::new(0.0, FRAC_PI_2, 0.0), 1e-12),
            "{portrait}"
        );
        let left = body_rate(&tr, CameraToDevice::RearLandscapeLeft, 0.5);
        assert!(
            close(left, DVec3::new(FRAC_PI_2, 0.0, 0.0), 1e-12),
            "{left}"
        );
        let end = body_rate(&tr, CameraToDevice::RearPortrait, 1.0);
        assert!(close(end, DVec3::new(0.0, PI / 4.0, 0.0), 1e-9), "{end}");
        assert!(body_rate(&tr, CameraToDevice::RearPortrait, 1.5).length() < 1e-15);
        // Samples every 0.01 s from -0.5 to 1.5, the trapezoid rule.
        let w: Vec<f64> = (-50..=150)
            .map(|i| body_rate(&tr, CameraToDevice::RearPortrait, i as f64 / 100.0).y)
            .collect();
        let sum: f64 = w.windows(2).map(|p| 0.5 * (p[0] + p[1]) * 0.01).sum();
        assert!((sum - FRAC_PI_2).abs() < 1e-9, "{sum}");
    }

    /// An accelerometer at rest, on paper: upright in portrait it reads g
    /// along its +y; lying flat (camera looking down), along its +z
    /// (out of the screen, up); upright in landscape-left, along its +x.
    #[test]
    fn accelerometer_at_rest_on_paper() {
        let g = GRAVITY;
        let portrait = gravity_reaction(DQuat::IDENTITY, CameraToDevice::RearPortrait);
        assert!(close(portrait, DVec3::new(0.0, g, 0.0), 1e-12));
        let down = DQuat::from_rotation_x(-FRAC_PI_2);
        let flat = gravity_reaction(down, CameraToDevice::RearPortrait);
        assert!(close(flat, DVec3::new(0.0, 0.0, g), 1e-12), "{flat}");
        let left = gravity_reaction(DQuat::IDENTITY, CameraToDevice::RearLandscapeLeft);
        assert!(close(left, DVec3::new(g, 0.0, 0.0), 1e-12), "{left}");
    }

    /// The accelerometer of a hand-held sweep, on paper: a camera 0.3 m
    /// in front of the pivot turning steadily about +Y at 30 degrees a
    /// second (its view horizontal) accelerates towards the pivot by `L
    /// w^2` = 0.3 (pi/6)^2 = 0.0822 m/s^2; the specific force `g Y + a`
    /// in camera (here device) axes is then `(0, g, L w^2)`, the pivot
    /// being behind the camera, along its +Z. At rest before the turn
    /// it reads `(0, g, 0)`; the same turn about the camera's own centre
    /// (`L = 0`) reads `(0, g, 0)` throughout.
    #[test]
    fn accelerometer_of_a_swept_phone_on_paper() {
        let w = 30f64.to_radians();
        let tr = Trajectory {
            turn_s: 0.0,
            keys: vec![
                Key {
                    t: 1.0,
                    q: DQuat::IDENTITY,
                    hold: false,
                },
                Key {
                    t: 4.0,
                    q: DQuat::from_rotation_y(3.0 * w),
                    hold: true,
                },
            ],
        };
        let c = CameraToDevice::RearPortrait;
        let g = GRAVITY;
        for t in [1.5, 2.0, 3.3] {
            let f = specific_force(&tr, c, 0.3, t);
            let want = DVec3::new(0.0, g, 0.3 * w * w);
            assert!(close(f, want, 1e-6), "{t}: {f} against {want}");
            assert!(close(
                specific_force(&tr, c, 0.0, t),
                DVec3::new(0.0, g, 0.0),
                1e-9
            ));
        }
        assert!(close(
            specific_force(&tr, c, 0.3, 0.5),
            DVec3::new(0.0, g, 0.0),
            1e-9
        ));
    }

    fn yaw(deg: f64) -> DQuat {
        DQuat::from_rotation_y(deg.to_radians())
    }

    /// A sweep at 30 deg/s through yaws 0, 90 and 150: view 0 passed at
    /// 0.1 s, view 1 three seconds later (90 degrees), view 2 two seconds
    /// after that; the frames of a bracket of three are 0.04 s apart and
    /// 30 x 0.04 = 1.2 degrees apart, the second view's second frame 1.2
    /// degrees past it towards the third; the log ends 0.1 s after the
    /// last frame.
    #[test]
    fn a_sweep_on_paper() {
        let path = [yaw(0.0), yaw(90.0), yaw(150.0)];
        let phone = Phone {
            motion: Motion::Sweep {
                deg_per_s: 30.0,
                turn_s: 0.0,
            },
            ..Phone::default()
        };
        let tl = timeline(&path, 3, &phone);
        let times: Vec<f64> = tl.frames.iter().map(|f| f.1).collect();
        let want = [0.1, 3.1, 5.1].map(|v| [v, v + 0.04, v + 0.08]).concat();
        assert_eq!(times.len(), want.len());
        for (t, w) in times.iter().zip(want) {
            assert!((t - w).abs() < 1e-9, "{times:?}");
        }
        assert!((tl.end - 5.28).abs() < 1e-9);
        let q: Vec<DQuat> = times.iter().map(|&t| tl.trajectory.at(t)).collect();
        for k in [0, 1, 3, 4] {
            let a = angle_between(q[k], q[k + 1]).to_degrees();
            assert!((a - 1.2).abs() < 1e-6, "frames {k}, {}: {a}", k + 1);
        }
        // The sweep ends at the last view: its bracket is taken there.
        for qk in &q[6..] {
            assert!(angle_between(*qk, path[2]) < 1e-12);
        }
        let v = q[4] * DVec3::NEG_Z;
        let (s, c) = 91.2f64.to_radians().sin_cos();
        assert!(close(v, DVec3::new(-s, 0.0, -c), 1e-9), "{v}");
        // Past the last view it holds.
        assert!(angle_between(tl.trajectory.at(9.0), path[2]) < 1e-12);
    }

    /// A reversal on paper: yaw 0 to 90 and back at 30 deg/s with a turn
    /// of 0.2 s. The yaw runs along the segments up to 0.1 s before view
    /// 1 (87 degrees at 3.0 s), decelerates linearly to rest at view 1's
    /// key (3.1 s), 1.5 degrees short of it (30 deg/s over 0.1 s at half
    /// speed on average), and comes back symmetrically (87 degrees again
    /// at 3.2 s); the speed at 3.05 s is 15 deg/s. The start from rest at
    /// view 0 (0.1 s) and the stop at view 2 (6.1 s) take their turns
    /// too: 0.75 degrees past view 0 at its key, 0.75 short of view 2.
    #[test]
    fn a_sweep_turns_in_its_turn_time_on_paper() {
        let path = [yaw(0.0), yaw(90.0), yaw(0.0)];
        let phone = Phone {
            motion: Motion::Sweep {
                deg_per_s: 30.0,
                turn_s: 0.2,
            },
            ..Phone::default()
        };
        let tl = timeline(&path, 1, &phone);
        let yaw_at = |t: f64| {
            let v = tl.trajectory.at(t) * DVec3::NEG_Z;
            (-v.x).atan2(-v.z).to_degrees()
        };
        for (t, want) in [
            (0.0, 0.0),
            (0.1, 0.75),
            (0.2, 3.0),
            (1.6, 45.0),
            (3.0, 87.0),
            (3.05, 87.0 + 1.5 - 0.375),
            (3.1, 88.5),
            (3.15, 88.5 - 0.375),
            (3.2, 87.0),
            (6.0, 3.0),
            (6.1, 0.75),
            (6.2, 0.0),
            (9.0, 0.0),
        ] {
            let got = yaw_at(t);
            assert!((got - want).abs() < 1e-9, "t {t}: {got} (want {want})");
        }
        // Speed 15 deg/s halfway into the turn (a centred difference is
        // exact on a quadratic).
        let d = 1e-4;
        let speed = (yaw_at(3.05 + d) - yaw_at(3.05 - d)) / (2.0 * d);
        assert!((speed - 15.0).abs() < 1e-6, "{speed}");
    }

    /// A gyroscope's timeline starts still for over a second before the
    /// first frame: at the identity without an accelerometer (the reader's
    /// start), at view 0 with one; the rates over the reader's still
    /// interval (t <= 1 s) are 0.
    #[test]
    fn a_gyroscope_log_starts_still() {
        let path = [DQuat::from_rotation_x(-1.0), yaw(40.0)];
        for accelerometer in [false, true] {
            let phone = Phone {
                format: ImuFormat::Gyroscope,
                accelerometer,
                ..Phone::default()
            };
            for motion in [
                Motion::Hold,
                Motion::Sweep {
                    deg_per_s: 30.0,
                    turn_s: DEFAULT_TURN_S,
                },
            ] {
                let phone = Phone { motion, ..phone };
                let tl = timeline(&path, 2, &phone);
                assert!(tl.frames[0].1 > STILL_S + 0.04, "{:?}", tl.frames[0]);
                let start = if accelerometer {
                    path[0]
                } else {
                    DQuat::IDENTITY
                };
                for i in 0..=100 {
                    let t = i as f64 / 100.0;
                    assert_eq!(tl.trajectory.at(t), start, "{t}");
                    let w = body_rate(&tl.trajectory, phone.camera_to_device, t);
                    assert!(w.length() < 1e-15, "{t}: {w}");
                }
                // The first frame sees view 0. On a sweep it is taken mid
                // turn: from rest (with an accelerometer, the start at
                // view 0) 30 deg/s for the second half of the turn's 0.2 s
                // at half that speed on average, 0.75 degrees past the
                // view; from the turn towards it (from the identity) a
                // corner cut by |w_out - w_in| h / 4, at most (30 + 30) x
                // 0.1 / 4 = 1.5 degrees.
                let a = angle_between(tl.trajectory.at(tl.frames[0].1), path[0]).to_degrees();
                match (motion, accelerometer) {
                    (Motion::Hold, _) => assert!(a < 1e-9, "{a}"),
                    (Motion::Sweep { .. }, true) => assert!((a - 0.75).abs() < 1e-9, "{a}"),
                    (Motion::Sweep { .. }, false) => assert!(a > 0.1 && a <= 1.5, "{a}"),
                }
            }
        }
    }

    /// The reader's yaw for a gyroscope with an accelerometer: a start
    /// looking at yaw 30 (view (-sin 30, ., -cos 30)), pitched down 20, is
    /// put at yaw 0, the world turned by -30 degrees; without one the
    /// start is the identity and the world is ours.
    #[test]
    fn a_gyroscopes_world_yaw() {
        let start = yaw(30.0) * DQuat::from_rotation_x(-20f64.to_radians());
        assert!((gyroscope_world_yaw_deg(start, true) + 30.0).abs() < 1e-12);
        assert_eq!(gyroscope_world_yaw_deg(start, false), 0.0);
    }
}
