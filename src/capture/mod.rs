//! Capture: from phone frames, exposure times and an IMU log to a
//! full-sphere HDR map, and a simulator that makes such captures from a
//! known probe (issue 11; thesis: capture after Kan 2015).
//!
//! The stages, one file each:
//! - [`set`]: `capture.json`, `imu.csv`, `response.json`, `exposures.txt`
//!   parsed and checked once, at the boundary.
//! - [`response`]: the inverse response `g = ln f^-1`, its hat weight (zero
//!   at 0 and 255), and Debevec-Malik recovery.
//! - [`calibrate`]: sample selection on a static bracket (masking solid
//!   registration borders), then [`response`]'s solver.
//! - [`camera`]: intrinsics, lens and image circle (CONVENTIONS section
//!   6); [`lens`]: the pinhole, Brown-Conrady and fisheye models;
//!   [`vignetting`]: the darkening divided out after linearisation.
//! - [`orientation`]: the IMU log and slerp to frame times; [`device`]:
//!   phones' logs (Android's rotation vectors, a gyroscope) turned into
//!   CONVENTIONS' world, `R_cam = M R_log C`; [`gravity`]: the
//!   accelerometer's up in each frame's camera axes.
//! - [`merge`]: placement of every frame on the output grid and the
//!   log-domain merge with saturation handling, fill and coverage.
//! - [`recover`]: the response recovered from a capture itself.
//! - [`refine`]: IMU orientations corrected by matching features against
//!   the running merge (Kabsch in RANSAC).
//! - [`simulate`]: captures rendered from a probe through the same model.
//! - [`stats`]: the normal and F distributions the clip margin and the
//!   drift test use.
//!
//! Nothing here reads or writes files: `crate::pipeline` does, and hands
//! over decoded 8-bit [`Frame`]s.

pub mod calibrate;
pub mod camera;
pub mod clip;
pub mod device;
pub mod gravity;
pub mod lens;
pub mod merge;
pub mod noise;
pub mod orientation;
pub mod recover;
pub mod refine;
pub mod response;
pub mod set;
pub mod simulate;
pub mod simulate_exif;
pub mod simulate_phone;
pub mod stats;
pub mod vignetting;

/// An 8-bit RGB frame as the camera wrote it: codes, not radiance.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Frame {
    /// Columns.
    pub width: usize,
    /// Rows.
    pub height: usize,
    /// `3 * width * height` codes, row-major, R G B.
    pub codes: Vec<u8>,
}

impl Frame {
    /// The codes of pixel `(x, y)`.
    pub fn pixel(&self, x: usize, y: usize) -> [u8; 3] {
        let k = 3 * (y * self.width + x);
        [self.codes[k], self.codes[k + 1], self.codes[k + 2]]
    }
}

#[cfg(test)]
impl Frame {
    /// A grey frame for tests: pixel `(x, y)` holds `f(x, y)` in all three
    /// channels, rows top first.
    pub(crate) fn grey(
        width: usize,
        height: usize,
        mut f: impl FnMut(usize, usize) -> u8,
    ) -> Frame {
        let mut codes = Vec::with_capacity(3 * width * height);
        for y in 0..height {
            for x in 0..width {
                codes.extend_from_slice(&[f(x, y); 3]);
            }
        }
        Frame {
            width,
            height,
            codes,
        }
    }
}
