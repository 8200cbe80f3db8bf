//! Orientation of each frame from the phone's IMU log (CONVENTIONS
//! section 6; THEORY section 7).
//!
//! A quaternion `q` rotates camera-space vectors into world space: a
//! camera-space direction `c` is the world direction `q * c`, and a world
//! direction `d` is seen along `q^-1 * d`. The orientation at time `t` is
//! the slerp of the two samples around `t`, taken on the short arc (the
//! second quaternion negated when their dot product is negative; glam's
//! `slerp` does this, and falls back to a normalised lerp when they are
//! nearly equal).
//!
//! The log must be sorted with no repeated time; a frame may not fall
//! outside it, nor in a gap wider than [`MAX_GAP_S`] between samples.

use glam::DQuat;

/// The widest gap between two IMU samples a frame time may fall in.
pub const MAX_GAP_S: f64 = 0.5;

/// A checked IMU log: increasing times, unit quaternions.
#[derive(Clone, Debug, PartialEq)]
pub struct ImuLog {
    times: Vec<f64>,
    quats: Vec<DQuat>,
}

/// Why an orientation could not be found for a time.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum OrientationError {
    /// Before the first or after the last sample.
    #[error("frame time {t} s is outside the log ({first} s to {last} s)")]
    Outside {
        /// The time asked for.
        t: f64,
        /// First sample time.
        first: f64,
        /// Last sample time.
        last: f64,
    },
    /// Between two samples too far apart.
    #[error(
        "frame time {t} s falls in a gap of {gap:.3} s between samples (at most {MAX_GAP_S} s)"
    )]
    Gap {
        /// The time asked for.
        t: f64,
        /// The gap's length.
        gap: f64,
    },
}

impl ImuLog {
    /// A log from samples already checked (times increasing, unit
    /// quaternions); see `capture::set` for the checks on `imu.csv`.
    pub fn new(times: Vec<f64>, quats: Vec<DQuat>) -> ImuLog {
        ImuLog { times, quats }
    }

    /// Sample times.
    pub fn times(&self) -> &[f64] {
        &self.times
    }

    /// Sample orientations.
    pub fn quats(&self) -> &[DQuat] {
        &self.quats
    }

    /// The orientation at time `t`.
    pub fn at(&self, t: f64) -> Result<DQuat, OrientationError> {
        let (first, last) = match (self.times.first(), self.times.last()) {
            (Some(&a), Some(&b)) => (a, b),
            _ => {
                return Err(OrientationError::Outside {
                    t,
                    first: f64::NAN,
                    last: f64::NAN,
                })
            }
        };
        if !(t >= first && t <= last) {
            return Err(OrientationError::Outside { t, first, last });
        }
        // The first sample at or after t.
        let k = self.times.partition_point(|&s| s < t);
        if self.times[k] == t {
            return Ok(self.quats[k]);
        }
        let (t0, t1) = (self.times[k - 1], self.times[k]);
        if t1 - t0 > MAX_GAP_S {
            return Err(OrientationError::Gap { t, gap: t1 - t0 });
        }
        let f = (t - t0) / (t1 - t0);
        Ok(self.quats[k - 1].slerp(self.quats[k], f).normalize())
    }
}

/// The angle in degrees of the rotation taking `a` to `b`.
pub fn angle_between_deg(a: DQuat, b: DQuat) -> f64 {
    let d = a.dot(b).abs().min(1.0);
    (2.0 * d.acos()).to_degrees()
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::DVec3;

    #[test]
    fn slerp_takes_the_short_arc_and_the_middle() {
        let a = DQuat::IDENTITY;
        let b = DQuat::from_axis_angle(DVec3::Y, 90f64.to_radians());
        // -b is the same rotation; the middle must still be 45 degrees.
        let log = ImuLog::new(vec![0.0, 0.2], vec![a, -b]);
        let m = log.at(0.1).unwrap();
        let want = DQuat::from_axis_angle(DVec3::Y, 45f64.to_radians());
        assert!(angle_between_deg(m, want) < 1e-9);
        assert_eq!(log.at(0.2).unwrap(), -b);
    }

    #[test]
    fn outside_and_gaps_are_errors() {
        let q = DQuat::IDENTITY;
        let log = ImuLog::new(vec![0.0, 0.1, 0.7], vec![q; 3]);
        assert!(matches!(
            log.at(-0.01),
            Err(OrientationError::Outside { .. })
        ));
        assert!(matches!(log.at(0.8), Err(OrientationError::Outside { .. })));
        assert!(matches!(log.at(0.3), Err(OrientationError::Gap { .. })));
        assert!(log.at(0.05).is_ok());
    }
}
