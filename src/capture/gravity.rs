//! The accelerometer as a measurement of each frame's tilt (issue 24):
//! where gravity points in the camera's axes when the frame was taken.
//!
//! A gyroscope's log is integrated from its start, so its tilt walks away
//! from the truth as the capture goes on (docs/capture.md: a 640 x 480
//! sweep's matched sets came out 0.19 degrees tilted seconds after the
//! still interval). An accelerometer reads gravity throughout, and gravity
//! is the world's +Y at any time; the solve weighs it against the images
//! and the gyroscope ([`super::refine::solve`]).
//!
//! Rules:
//! - A reading `a` (device axes, m/s^2, Android's sign: +g along the up
//!   axis at rest) is the specific force: gravity's reaction plus the
//!   device's own acceleration. Its direction in camera axes is `u = C^-1
//!   a / |a|` (`C` the camera in the device); for orientation `R`
//!   (camera to world) the world's up is `R u`, +Y when the device does not
//!   accelerate.
//! - A frame's measurement is the log interpolated linearly at its IMU
//!   time (the two samples around it), as the orientation log's slerp: no
//!   window, so a frame held still beside a turn does not take in the
//!   turn's acceleration.
//! - **Only a still device's reading counts.** A phone swept by hand turns
//!   about the body holding it, so while it turns the accelerometer also
//!   reads the turn's centripetal and angular accelerations (`w^2 L` and
//!   `alpha L` for a camera `L` in front of the pivot: at 30 degrees a
//!   second and 0.3 m, half a degree of tilt, the same way in every
//!   frame's axes, and several degrees in a turn). That error is
//!   systematic, not noise: over a sweep's matched sets it did not
//!   average out (a 640 x 480 sweep of `courtyard`: the readings' mean
//!   error 0.36 degrees, and the refined median 0.019 degrees without
//!   gravity terms, 0.226 with them). So a frame has a reading only when
//!   the gyroscope's mean rate (its bias removed) over [`STILL_HALF_S`]
//!   either side of it is under [`STILL_RATE`]: a camera 0.5 m from the
//!   pivot turning at that rate accelerates by 1.5e-4 m/s^2, a
//!   thousandth of a degree of tilt. The rate alone does not bound the
//!   angular acceleration, whose `alpha L` is the larger error, so the
//!   threshold is kept low: a 30 degrees a second sweep stopping at its
//!   last view over the simulator's 0.2 s (150 degrees a second squared)
//!   still turns at about 3 degrees a second on average over the window
//!   of a frame taken 0.08 s after the view, where `alpha L` at 0.3 m is
//!   0.79 m/s^2, 4.6 degrees. A frame taken on the
//!   move keeps its gyroscope prior alone, as before there was a gravity
//!   term.
//! - A frame outside the log, in a gap wider than
//!   [`super::orientation::MAX_GAP_S`], or whose reading is further than
//!   [`MAX_DEVIATION`] of g from g in length has none.
//! - What is left (the sensor's noise, a still hand's tremor) the solve
//!   measures, as the readings' spread about up, and weighs them by it,
//!   with Huber's weight for the odd bad frame.

use super::device::CameraToDevice;
use super::orientation::MAX_GAP_S;
use super::set::logs::STANDARD_GRAVITY as G;
use glam::DVec3;

/// How far a reading's length may stray from g, as a fraction of g, for
/// its direction to count as a measurement of up.
pub const MAX_DEVIATION: f64 = 0.1;
/// Seconds either side of a frame over which the device must be still.
pub const STILL_HALF_S: f64 = 0.03;
/// The gyroscope's mean rate under which the device counts as still,
/// radians per second (1 degree a second).
pub const STILL_RATE: f64 = std::f64::consts::PI / 180.0;

/// A log sorted by time.
fn sorted(times: &[f64]) -> bool {
    times.windows(2).all(|w| w[0] < w[1]) && times.iter().all(|t| t.is_finite())
}

/// An accelerometer log in Android's units and sign, sorted by time, with
/// the gyroscope's rates that say when the device was still.
#[derive(Clone, Debug, PartialEq)]
pub struct Accelerometer {
    times: Vec<f64>,
    readings: Vec<DVec3>,
    camera_to_device: CameraToDevice,
    gyro_times: Vec<f64>,
    /// The gyroscope's rates, its bias removed.
    rates: Vec<DVec3>,
}

impl Accelerometer {
    /// The log `(times, readings)` of a device holding its camera as `c`,
    /// and its gyroscope's log `(gyro_times, rates)` with its `bias`.
    /// `None` unless the times increase strictly and every number is
    /// finite (the parsers have checked both).
    pub fn new(
        (times, readings): (Vec<f64>, Vec<DVec3>),
        c: CameraToDevice,
        (gyro_times, rates): (&[f64], &[DVec3]),
        bias: DVec3,
    ) -> Option<Accelerometer> {
        let finite = readings.iter().chain(rates).all(|a| a.is_finite());
        let ok = sorted(&times)
            && sorted(gyro_times)
            && finite
            && times.len() == readings.len()
            && gyro_times.len() == rates.len();
        ok.then(|| Accelerometer {
            times,
            readings,
            camera_to_device: c,
            gyro_times: gyro_times.to_vec(),
            rates: rates.iter().map(|w| *w - bias).collect(),
        })
    }

    /// Whether the device was still at IMU time `t` (module rules): the
    /// mean of the gyroscope's rates within [`STILL_HALF_S`] of `t` under
    /// [`STILL_RATE`]; not without a rate there.
    pub fn still_at(&self, t: f64) -> bool {
        let lo = self.gyro_times.partition_point(|&s| s < t - STILL_HALF_S);
        let hi = self.gyro_times.partition_point(|&s| s <= t + STILL_HALF_S);
        if hi <= lo {
            return false;
        }
        let mean = self.rates[lo..hi].iter().sum::<DVec3>() / (hi - lo) as f64;
        mean.length() < STILL_RATE
    }

    /// The up direction in camera axes at IMU time `t` (module rules), or
    /// `None`.
    pub fn up_at(&self, t: f64) -> Option<DVec3> {
        if !self.still_at(t) {
            return None;
        }
        let k = self.times.partition_point(|&s| s <= t);
        let n = self.times.len();
        let a = if k == 0 {
            return None;
        } else if k == n {
            // At or after the last sample: only exactly on it.
            if self.times[n - 1] != t {
                return None;
            }
            self.readings[n - 1]
        } else {
            let (t0, t1) = (self.times[k - 1], self.times[k]);
            if t1 - t0 > MAX_GAP_S {
                return None;
            }
            let f = (t - t0) / (t1 - t0);
            self.readings[k - 1] * (1.0 - f) + self.readings[k] * f
        };
        if (a.length() - G).abs() > MAX_DEVIATION * G {
            return None;
        }
        Some((self.camera_to_device.rotation().inverse() * a).normalize())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// By hand: upright in portrait the camera's up is its +y; a reading
    /// halfway between two samples is their mean; landscape-left (`C =
    /// R_z(-90)`) turns the device's +x into the camera's +y; a reading of
    /// half g, or outside the log, or across a 1 s gap, gives nothing.
    #[test]
    fn up_in_camera_axes_by_hand() {
        let g = G;
        let still = |t: &[f64]| (t.to_vec(), vec![DVec3::ZERO; t.len()]);
        let gyro = still(&[-1.0, 0.0, 0.01, 0.02, 1.5, 2.0]);
        let log = Accelerometer::new(
            (
                vec![0.0, 0.01, 0.02, 1.5],
                vec![
                    DVec3::new(0.0, g, 0.0),
                    DVec3::new(0.0, 0.0, g),
                    DVec3::new(0.0, 0.5 * g, 0.0),
                    DVec3::new(0.0, g, 0.0),
                ],
            ),
            CameraToDevice::RearPortrait,
            (&gyro.0, &gyro.1),
            DVec3::ZERO,
        )
        .unwrap();
        assert!((log.up_at(0.0).unwrap() - DVec3::Y).length() < 1e-15);
        // A tenth of the way: (0, 0.9 g, 0.1 g), 0.906 g long.
        let near = log.up_at(0.001).unwrap();
        assert!((near - DVec3::new(0.0, 0.9, 0.1).normalize()).length() < 1e-12);
        // Halfway, (0, g/2, g/2) is g / sqrt 2 long: too short.
        assert!(log.up_at(0.005).is_none());
        assert!(log.up_at(0.02).is_none(), "half g");
        assert!(log.up_at(-0.001).is_none() && log.up_at(1.6).is_none());
        assert!(log.up_at(1.0).is_none(), "across a 1.48 s gap");
        assert!((log.up_at(1.5).unwrap() - DVec3::Y).length() < 1e-15);
        let gyro = still(&[0.0, 0.2, 0.4]);
        let left = Accelerometer::new(
            (vec![0.0, 0.4], vec![DVec3::new(g, 0.0, 0.0); 2]),
            CameraToDevice::RearLandscapeLeft,
            (&gyro.0, &gyro.1),
            DVec3::ZERO,
        )
        .unwrap();
        assert!((left.up_at(0.2).unwrap() - DVec3::Y).length() < 1e-12);
        let twice = (vec![1.0, 1.0], vec![DVec3::Y; 2]);
        let c = CameraToDevice::RearPortrait;
        assert!(Accelerometer::new(twice, c, (&gyro.0, &gyro.1), DVec3::ZERO).is_none());
    }

    /// Still, by hand: rates of 0.8 and 1.4 degrees a second (each plus a
    /// bias of 5 degrees a second, removed) at samples 0.01 s apart, 0.8
    /// up to sample 9. Within 0.03 s of 0.04 and of 0.065 there are only
    /// 0.8 samples: still. Around 0.075 (samples 5 to 10) five of 0.8
    /// and one of 1.4 have the mean 0.9: still, as a mean, though one
    /// sample is over. Around 0.095 (samples 7 to 12) three of each have
    /// the mean 1.1: moving, as is 0.15 (only 1.4): no reading.
    #[test]
    fn only_a_still_device_reads_up() {
        let deg = |d: f64| DVec3::new(0.0, 0.0, d.to_radians());
        let bias = deg(5.0);
        let times: Vec<f64> = (0..20).map(|k| k as f64 * 0.01).collect();
        let rates: Vec<DVec3> = (0..20)
            .map(|k| bias + if k < 10 { deg(0.8) } else { deg(1.4) })
            .collect();
        let acc = (times.clone(), vec![DVec3::Y * G; 20]);
        let log =
            Accelerometer::new(acc, CameraToDevice::RearPortrait, (&times, &rates), bias).unwrap();
        assert!(log.still_at(0.04) && log.up_at(0.04).is_some());
        assert!(log.still_at(0.065));
        assert!(log.still_at(0.075));
        assert!(!log.still_at(0.095));
        assert!(!log.still_at(0.15) && log.up_at(0.15).is_none());
    }
}
