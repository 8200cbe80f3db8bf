//! The pinhole camera of CONVENTIONS section 7.
//!
//! ```text
//!   forward = normalize(target - eye)
//!   right   = normalize(forward x up)
//!   up'     = right x forward
//!   f       = (H / 2) / tan(fov / 2)             (pixels)
//!
//!   pixel (px, py), row py downward, looks along
//!   forward + ((px + 0.5 - W/2) / f) right - ((py + 0.5 - H/2) / f) up'
//! ```
//! Image coordinates here are continuous: `(x, y)` with pixel `(px, py)`
//! covering `[px, px + 1) x [py, py + 1)`, its centre at `+0.5`. A point at
//! camera-space `(xc, yc, zc)` (`zc` the distance along `forward`) lands
//! at `x = W/2 + f xc / zc`, `y = H/2 - f yc / zc`.

use glam::DVec3;

/// Why a camera cannot be built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CameraError {
    /// Eye and target coincide.
    #[error("the eye is at the target: no view direction")]
    EyeAtTarget,
    /// `up` is zero or parallel to the view direction.
    #[error("the up vector is parallel to the view direction")]
    UpParallel,
    /// The field of view is not in (0, 180) degrees.
    #[error("field of view {0} degrees is not between 0 and 180")]
    Fov(f64),
    /// A zero-sized image.
    #[error("the image has no pixels")]
    Empty,
}

/// A camera looking from `eye` towards a target, for a `width x height`
/// image.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Camera {
    /// Position.
    pub eye: DVec3,
    /// Unit view direction.
    pub forward: DVec3,
    /// Unit right vector.
    pub right: DVec3,
    /// Unit up vector, orthogonal to `forward`.
    pub up: DVec3,
    /// Focal length in pixels.
    pub focal: f64,
    /// Image width in pixels.
    pub width: usize,
    /// Image height in pixels.
    pub height: usize,
}

/// Below this sine of the angle between `up` and the view, the frame is
/// refused as degenerate.
const MIN_UP_SINE: f64 = 1e-6;

impl Camera {
    /// The camera of CONVENTIONS section 7.
    pub fn look_at(
        eye: DVec3,
        target: DVec3,
        up: DVec3,
        fov_deg: f64,
        width: usize,
        height: usize,
    ) -> Result<Camera, CameraError> {
        if !(fov_deg > 0.0 && fov_deg < 180.0) {
            return Err(CameraError::Fov(fov_deg));
        }
        if width == 0 || height == 0 {
            return Err(CameraError::Empty);
        }
        let forward = (target - eye)
            .try_normalize()
            .ok_or(CameraError::EyeAtTarget)?;
        let side = forward.cross(up);
        if up.length() == 0.0
            || side.length().is_nan()
            || side.length() <= MIN_UP_SINE * up.length()
        {
            return Err(CameraError::UpParallel);
        }
        let right = side.normalize();
        let up = right.cross(forward);
        let focal = (height as f64 / 2.0) / crate::numeric::exact::tan(fov_deg.to_radians() / 2.0);
        Ok(Camera {
            eye,
            forward,
            right,
            up,
            focal,
            width,
            height,
        })
    }

    /// The (unnormalised) direction through the image point `(x, y)`.
    pub fn direction(&self, x: f64, y: f64) -> DVec3 {
        let (w, h) = (self.width as f64, self.height as f64);
        self.forward + ((x - w / 2.0) / self.focal) * self.right
            - ((y - h / 2.0) / self.focal) * self.up
    }

    /// Camera-space coordinates `(xc, yc, zc)` of a world point.
    pub fn to_camera(&self, p: DVec3) -> DVec3 {
        let d = p - self.eye;
        DVec3::new(d.dot(self.right), d.dot(self.up), d.dot(self.forward))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pixel_centres_follow_the_convention() {
        // Eye at (0,0,5) looking at the origin: forward -Z, right +X, up +Y.
        // 90 degrees over 4 rows: f = 2 / tan(45) = 2.
        let c =
            Camera::look_at(DVec3::new(0.0, 0.0, 5.0), DVec3::ZERO, DVec3::Y, 90.0, 8, 4).unwrap();
        assert!((c.forward - DVec3::NEG_Z).length() < 1e-12);
        assert!((c.right - DVec3::X).length() < 1e-12);
        assert!((c.up - DVec3::Y).length() < 1e-12);
        assert!((c.focal - 2.0).abs() < 1e-12);
        // Pixel (0, 0): x = 0.5 - 4 = -3.5, y = 0.5 - 2 = -1.5 -> up +0.75.
        let d = c.direction(0.5, 0.5);
        assert!((d - DVec3::new(-1.75, 0.75, -1.0)).length() < 1e-12);
    }

    #[test]
    fn degenerate_frames_are_refused() {
        let e = DVec3::new(0.0, 1.0, 3.0);
        assert_eq!(
            Camera::look_at(e, e, DVec3::Y, 40.0, 4, 4),
            Err(CameraError::EyeAtTarget)
        );
        assert_eq!(
            Camera::look_at(DVec3::Y, DVec3::ZERO, DVec3::Y, 40.0, 4, 4),
            Err(CameraError::UpParallel)
        );
        for fov in [0.0, 180.0, -5.0, f64::NAN] {
            assert!(Camera::look_at(e, DVec3::ZERO, DVec3::Y, fov, 4, 4).is_err());
        }
    }
}
