//! The pinhole camera of a capture (CONVENTIONS sections 1 and 6).
//!
//! Camera space: x right, y up, the camera looks along -Z. Pixel `(px,
//! py)`, row `py` downward, looks along
//! `((px + 0.5 - cx) / fx, -(py + 0.5 - cy) / fy, -1)`:
//!
//! ```text
//!   (0,0) +------------> px          y
//!         |                          ^
//!         |     (cx, cy)             |
//!         |        +                 +---> x   (looking along -z)
//!         v py
//! ```
//! From `hfov_deg`: `fx = fy = (W / 2) / tan(hfov / 2)`, `cx = W / 2`,
//! `cy = H / 2`. Projection is the exact inverse: [`Camera::project`] of
//! [`Camera::pixel_dir`] gives back the pixel centre.

use glam::DVec3;

/// Intrinsics and size of a pinhole camera.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Camera {
    /// Columns.
    pub width: usize,
    /// Rows.
    pub height: usize,
    /// Focal length in pixels, horizontal.
    pub fx: f64,
    /// Focal length in pixels, vertical.
    pub fy: f64,
    /// Principal point, pixels from the left edge.
    pub cx: f64,
    /// Principal point, pixels from the top edge.
    pub cy: f64,
}

impl Camera {
    /// A centred camera of horizontal field of view `hfov_deg`.
    pub fn from_hfov(width: usize, height: usize, hfov_deg: f64) -> Camera {
        let f = (width as f64 / 2.0) / (hfov_deg.to_radians() / 2.0).tan();
        Camera {
            width,
            height,
            fx: f,
            fy: f,
            cx: width as f64 / 2.0,
            cy: height as f64 / 2.0,
        }
    }

    /// Camera-space direction (not normalised) through image point `(x,
    /// y)` in pixel units (pixel `(px, py)` has its centre at `(px + 0.5,
    /// py + 0.5)`).
    pub fn point_dir(&self, x: f64, y: f64) -> DVec3 {
        DVec3::new((x - self.cx) / self.fx, -(y - self.cy) / self.fy, -1.0)
    }

    /// Camera-space direction through the centre of pixel `(px, py)`.
    pub fn pixel_dir(&self, px: usize, py: usize) -> DVec3 {
        self.point_dir(px as f64 + 0.5, py as f64 + 0.5)
    }

    /// The image point `(x, y)` (pixel units, see [`Camera::point_dir`])
    /// that camera-space direction `c` projects to, or `None` behind the
    /// camera.
    pub fn project(&self, c: DVec3) -> Option<(f64, f64)> {
        if c.z >= 0.0 {
            return None;
        }
        let (xn, yn) = (c.x / -c.z, c.y / -c.z);
        Some((self.cx + self.fx * xn, self.cy - self.fy * yn))
    }

    /// Distance in pixels from image point `(x, y)` to the nearest border
    /// (negative outside).
    pub fn border_distance(&self, x: f64, y: f64) -> f64 {
        x.min(self.width as f64 - x)
            .min(y)
            .min(self.height as f64 - y)
    }

    /// Horizontal field of view in degrees.
    pub fn hfov_deg(&self) -> f64 {
        (2.0 * (self.width as f64 / 2.0 / self.fx).atan()).to_degrees()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn edges_of_the_field_of_view() {
        // With hfov 90, the left edge x = 0 looks along (-1, 0, -1): 45
        // degrees left of -Z; the centre looks along -Z; row 0 is up.
        let cam = Camera::from_hfov(200, 100, 90.0);
        let left = cam.point_dir(0.0, 50.0);
        assert!((left - DVec3::new(-1.0, 0.0, -1.0)).length() < 1e-12);
        let top = cam.point_dir(100.0, 0.0);
        assert!((top - DVec3::new(0.0, 0.5, -1.0)).length() < 1e-12);
        assert!((cam.hfov_deg() - 90.0).abs() < 1e-9);
    }

    #[test]
    fn project_inverts_pixel_dir() {
        let cam = Camera::from_hfov(64, 48, 60.0);
        for (px, py) in [(0, 0), (63, 47), (10, 30)] {
            let (x, y) = cam.project(cam.pixel_dir(px, py) * 3.0).unwrap();
            assert!((x - px as f64 - 0.5).abs() < 1e-9 && (y - py as f64 - 0.5).abs() < 1e-9);
        }
        assert!(cam.project(DVec3::Z).is_none());
    }
}
