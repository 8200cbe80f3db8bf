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
//!
//! **Smoothing.** Refinement's IMU terms use [`ImuLog::smoothed_at`]
//! (placement without refinement, the report's `q_imu`, and every frame
//! when refinement links none keep the slerp), and
//! [`ImuLog::smoothed_weights`] says how the priors of nearby frames share
//! its error: the orientation
//! a local straight-line fit of the samples within [`SMOOTH_HALF_S`] of
//! `t` gives at `t` (a first-order Savitzky-Golay filter on the rotation
//! vectors `r_i = log(q_i s^-1)` of the samples relative to the slerp `s`
//! at `t`; the result is `exp(a) s` for the fitted `r(t_i) = a + b (t_i -
//! t)`). A phone's fused orientation is smooth, but a raw log at 100 Hz
//! carries white sensor noise that a slerp of two samples passes on in
//! full: two frames of a bracket 40 ms apart would disagree by the whole
//! noise. The fit averages the ~11 samples of a 100 ms window (noise
//! divided by about `sqrt(11)`), and a straight line is reproduced
//! exactly, so a turn at constant rate is not blurred; only the turn's
//! acceleration within the window biases it (by at most `alpha h^2 / 6`
//! for angular acceleration `alpha` and half-window `h`). With fewer than
//! three samples in the window the slerp is used as it is.
//!
//! **The ends of the log.** A frame time up to one sample interval
//! before the first sample or after the last (the interval between the
//! two samples at that end, and never more than [`MAX_GAP_S`], the widest
//! gap a frame may fall in inside the log) takes the end sample's orientation
//! ([`ImuLog::at_frame`], which says so); further out it is an error. A
//! camera and a sensor started together may stamp the first frame a
//! fraction of a sample before the first reading; a frame a whole interval
//! away was taken when the sensor was not logging.

use glam::{DQuat, DVec3};

/// The widest gap between two IMU samples a frame time may fall in.
pub const MAX_GAP_S: f64 = 0.5;

/// Half-width of the window [`ImuLog::smoothed_at`] fits, seconds.
pub const SMOOTH_HALF_S: f64 = 0.05;

/// The half-width refinement's priors are smoothed over: [`SMOOTH_HALF_S`]
/// for a log of orientations, whose samples carry white noise; 0 (the
/// slerp) for a log `integrated` from a gyroscope's rates, which has none
/// to average, and where a window across a change of motion would bias the
/// priors by the corner it cuts while its walk trusts neighbouring frames
/// to a few steps.
pub fn prior_half_s(integrated: bool) -> f64 {
    if integrated {
        0.0
    } else {
        SMOOTH_HALF_S
    }
}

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

    /// The orientation at `t` from a straight-line fit of the samples
    /// within `half_s` of it (module rules); the same errors as
    /// [`ImuLog::at`].
    pub fn smoothed_at(&self, t: f64, half_s: f64) -> Result<DQuat, OrientationError> {
        let s = self.at(t)?;
        // A sample exactly half_s away counts, whatever the rounding of
        // the times as printed and as stored: a clock that counts from the
        // Unix epoch holds times to 2.4e-7 s only.
        let h = half_s + 1e-9 + 16.0 * f64::EPSILON * t.abs();
        let lo = self.times.partition_point(|&x| x < t - h);
        let hi = self.times.partition_point(|&x| x <= t + h);
        if hi - lo < 3 {
            return Ok(s);
        }
        let s_inv = s.inverse();
        let samples: Vec<(f64, DVec3)> = (lo..hi)
            .map(|i| {
                let d = self.quats[i] * s_inv;
                let d = if d.w < 0.0 { -d } else { d };
                (self.times[i] - t, d.to_scaled_axis())
            })
            .collect();
        let n = samples.len() as f64;
        let mt = samples.iter().map(|p| p.0).sum::<f64>() / n;
        let mr = samples.iter().map(|p| p.1).sum::<DVec3>() / n;
        let stt: f64 = samples.iter().map(|p| (p.0 - mt).powi(2)).sum();
        let b = if stt > 0.0 {
            samples
                .iter()
                .map(|p| (p.1 - mr) * (p.0 - mt))
                .sum::<DVec3>()
                / stt
        } else {
            DVec3::ZERO
        };
        // The line at dt = 0.
        let a = mr - b * mt;
        Ok((DQuat::from_scaled_axis(a) * s).normalize())
    }

    /// How the error of [`ImuLog::smoothed_at`]`(t, half_s)` is made of the
    /// samples' own errors, to first order: pairs `(sample index, weight)`
    /// with `error = sum weight_i n_i` for white sample errors `n_i`, the
    /// weights summing to 1. For the straight-line fit, `w_i = 1 / n -
    /// m (d_i - m) / S` with `d_i = t_i - t`, `m` their mean and
    /// `S = sum (d_i - m)^2`; for the slerp, `1 - f` and `f` on the two samples around `t`
    /// (1 on a sample at `t`). Two frames whose windows share samples have
    /// correlated errors, `cov = sigma^2 sum_i w_i w'_i`: the frames of a
    /// bracket, 40 ms apart, share most of a 100 ms window. The same errors
    /// as [`ImuLog::at`].
    pub fn smoothed_weights(
        &self,
        t: f64,
        half_s: f64,
    ) -> Result<Vec<(usize, f64)>, OrientationError> {
        self.at(t)?;
        let h = half_s + 1e-9 + 16.0 * f64::EPSILON * t.abs();
        let lo = self.times.partition_point(|&x| x < t - h);
        let hi = self.times.partition_point(|&x| x <= t + h);
        if hi - lo < 3 {
            let k = self.times.partition_point(|&s| s < t);
            if self.times[k] == t {
                return Ok(vec![(k, 1.0)]);
            }
            let f = (t - self.times[k - 1]) / (self.times[k] - self.times[k - 1]);
            return Ok(vec![(k - 1, 1.0 - f), (k, f)]);
        }
        let n = (hi - lo) as f64;
        let mt = (lo..hi).map(|i| self.times[i] - t).sum::<f64>() / n;
        let stt: f64 = (lo..hi).map(|i| (self.times[i] - t - mt).powi(2)).sum();
        Ok((lo..hi)
            .map(|i| {
                let slope = if stt > 0.0 {
                    mt * (self.times[i] - t - mt) / stt
                } else {
                    0.0
                };
                (i, 1.0 / n - slope)
            })
            .collect())
    }

    /// The orientation at frame time `t` (module rules): as
    /// [`ImuLog::at`], but a time within one sample interval outside the
    /// log takes the end sample, and the second value says which end and
    /// by how much.
    pub fn at_frame(&self, t: f64) -> Result<(DQuat, Option<Snapped>), OrientationError> {
        let n = self.times.len();
        if n >= 2 {
            let (first, last) = (self.times[0], self.times[n - 1]);
            let (head, tail) = (self.times[1] - first, last - self.times[n - 2]);
            if t < first && first - t <= head.min(MAX_GAP_S) {
                return Ok((
                    self.quats[0],
                    Some(Snapped {
                        end: LogEnd::First,
                        time: first,
                        by: first - t,
                        interval: head,
                    }),
                ));
            }
            if t > last && t - last <= tail.min(MAX_GAP_S) {
                return Ok((
                    self.quats[n - 1],
                    Some(Snapped {
                        end: LogEnd::Last,
                        time: last,
                        by: t - last,
                        interval: tail,
                    }),
                ));
            }
        }
        self.at(t).map(|q| (q, None))
    }
}

/// Which end of the log a frame time was moved to.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LogEnd {
    /// Before the first sample.
    First,
    /// After the last.
    Last,
}

/// A frame time just outside the log, given the end sample.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Snapped {
    /// The end.
    pub end: LogEnd,
    /// The end sample's time, seconds.
    pub time: f64,
    /// How far outside, seconds.
    pub by: f64,
    /// The sample interval at that end, seconds.
    pub interval: f64,
}

/// The angle in degrees of the rotation taking `a` to `b`.
pub fn angle_between_deg(a: DQuat, b: DQuat) -> f64 {
    let d = a.dot(b).abs().min(1.0);
    (2.0 * d.acos()).to_degrees()
}

#[cfg(test)]
mod tests {
    use super::*;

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

    /// A turn at constant rate about a fixed axis is a straight line in
    /// the rotation vector: the fit gives it back exactly, even where the
    /// window is cut off by the end of the log (the line is extrapolated).
    #[test]
    fn smoothing_keeps_a_constant_rate_turn() {
        let axis = DVec3::new(0.2, 1.0, -0.3).normalize();
        let rate = 30f64.to_radians(); // per second
        let base = DQuat::from_axis_angle(DVec3::X, 0.4);
        let times: Vec<f64> = (0..100).map(|i| i as f64 / 100.0).collect();
        let quats = times
            .iter()
            .map(|&t| DQuat::from_axis_angle(axis, rate * t) * base)
            .collect();
        let log = ImuLog::new(times, quats);
        for t in [0.0, 0.013, 0.5, 0.987, 0.99] {
            let want = DQuat::from_axis_angle(axis, rate * t) * base;
            let got = log.smoothed_at(t, SMOOTH_HALF_S).unwrap();
            assert!(angle_between_deg(got, want) < 1e-9, "{t}");
        }
    }

    /// White noise of RMS angle A on each sample: at a sample's own time
    /// the slerp returns its full error, the fit the mean of the 11
    /// samples of the window, whose RMS is A / sqrt(11) (independent
    /// errors; small angles add as vectors). Over 400 windows the measured
    /// RMS must fall within 15 % of that (the RMS of 400 draws has a
    /// relative spread of about 1 / sqrt(2 * 400 * 3)).
    #[test]
    fn smoothing_divides_white_noise_by_the_root_of_the_window() {
        let a = 0.5f64.to_radians();
        let sigma = a / 3f64.sqrt();
        let mut rng = crate::capture::simulate::Rng::new(7);
        let n = 4400;
        let times: Vec<f64> = (0..n).map(|i| i as f64 / 100.0).collect();
        let quats: Vec<DQuat> = (0..n)
            .map(|_| DQuat::from_scaled_axis(rng.normal3() * sigma))
            .collect();
        let log = ImuLog::new(times.clone(), quats);
        let (mut raw, mut smooth) = (0.0, 0.0);
        let mut count = 0.0;
        for k in 0..400 {
            let t = times[50 + 10 * k];
            raw += angle_between_deg(log.at(t).unwrap(), DQuat::IDENTITY).powi(2);
            smooth +=
                angle_between_deg(log.smoothed_at(t, SMOOTH_HALF_S).unwrap(), DQuat::IDENTITY)
                    .powi(2);
            count += 1.0;
        }
        let (raw, smooth) = ((raw / count).sqrt(), (smooth / count).sqrt());
        let want = 0.5 / 11f64.sqrt();
        assert!((raw - 0.5).abs() < 0.05, "raw RMS {raw}");
        assert!(
            (smooth - want).abs() < 0.15 * want,
            "smoothed RMS {smooth}, want {want}"
        );
    }

    /// The end tolerance is one sample interval, on paper: samples at 0,
    /// 0.01, ..., 0.05 s and one more at 0.08 s; a frame at -0.01 s (one
    /// interval before) takes the first sample, -0.0101 s is outside; at
    /// the end the interval is 0.03 s, so 0.109 s takes the last sample
    /// and 0.1101 s is outside.
    #[test]
    fn frames_just_outside_the_log_take_the_end_sample() {
        let times = vec![0.0, 0.01, 0.02, 0.03, 0.04, 0.05, 0.08];
        let quats: Vec<DQuat> = (0..7)
            .map(|k| DQuat::from_rotation_y(0.1 * k as f64))
            .collect();
        let log = ImuLog::new(times, quats.clone());
        let (q, s) = log.at_frame(-0.01).unwrap();
        assert_eq!(q, quats[0]);
        let s = s.unwrap();
        assert_eq!(s.end, LogEnd::First);
        assert!((s.by - 0.01).abs() < 1e-12 && (s.interval - 0.01).abs() < 1e-12);
        assert!(matches!(
            log.at_frame(-0.0101),
            Err(OrientationError::Outside { .. })
        ));
        let (q, s) = log.at_frame(0.109).unwrap();
        assert_eq!((q, s.unwrap().end), (quats[6], LogEnd::Last));
        assert!(log.at_frame(0.1101).is_err());
        // Inside, it is the slerp and no note.
        let (q, s) = log.at_frame(0.015).unwrap();
        assert!(s.is_none() && angle_between_deg(q, DQuat::from_rotation_y(0.15)) < 1e-9);
    }

    /// On paper: samples every 10 ms, a frame on a sample's time has the 11
    /// samples of its window at weight 1/11 each (their mean time is the
    /// frame's, so the slope's term is 0); a frame 40 ms later shares 7 of
    /// them, so the two priors' covariance is 7/121 of a sample's variance
    /// and each one's variance 11/121: correlation 7/11. Off a sample's
    /// time the weights still sum to 1 and reproduce the fit: a noise that
    /// is a straight line in time passes through them exactly.
    #[test]
    fn smoothing_weights_give_the_priors_covariance() {
        let times: Vec<f64> = (0..200).map(|i| i as f64 / 100.0).collect();
        let log = ImuLog::new(times.clone(), vec![DQuat::IDENTITY; 200]);
        let a = log.smoothed_weights(0.5, SMOOTH_HALF_S).unwrap();
        let b = log.smoothed_weights(0.54, SMOOTH_HALF_S).unwrap();
        assert_eq!(a.len(), 11);
        assert!(a.iter().all(|&(_, w)| (w - 1.0 / 11.0).abs() < 1e-12));
        let cov: f64 = a
            .iter()
            .filter_map(|&(i, wa)| b.iter().find(|p| p.0 == i).map(|p| wa * p.1))
            .sum();
        assert!((cov - 7.0 / 121.0).abs() < 1e-12, "{cov}");
        let off = log.smoothed_weights(0.5037, SMOOTH_HALF_S).unwrap();
        let sum: f64 = off.iter().map(|p| p.1).sum();
        let line: f64 = off.iter().map(|&(i, w)| w * (3.0 + 2.0 * times[i])).sum();
        assert!((sum - 1.0).abs() < 1e-12);
        assert!((line - (3.0 + 2.0 * 0.5037)).abs() < 1e-12, "{line}");
        // Fewer than three samples in the window: the slerp's weights.
        let sparse = ImuLog::new(vec![0.0, 0.4], vec![DQuat::IDENTITY; 2]);
        let w = sparse.smoothed_weights(0.1, SMOOTH_HALF_S).unwrap();
        assert_eq!(w.len(), 2);
        assert!((w[0].1 - 0.75).abs() < 1e-12 && (w[1].1 - 0.25).abs() < 1e-12);
    }

    /// An end interval wider than a gap a frame may fall in does not widen
    /// the tolerance: with samples at 0 and 2 s the tolerance is
    /// `MAX_GAP_S` = 0.5 s, not 2 s, at both ends.
    #[test]
    fn the_end_tolerance_is_at_most_the_widest_gap() {
        let q = DQuat::IDENTITY;
        let log = ImuLog::new(vec![0.0, 2.0], vec![q; 2]);
        assert!(log.at_frame(-0.5).unwrap().1.is_some());
        assert!(log.at_frame(-0.51).is_err());
        assert!(log.at_frame(2.5).unwrap().1.is_some());
        assert!(log.at_frame(2.51).is_err());
    }
}
