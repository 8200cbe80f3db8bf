//! The equirectangular (latitude-longitude) grid, CONVENTIONS.md section 2.
//!
//! ```text
//!   u = 0        0.25        0.5        0.75        1
//!   +-----------+-----------+-----------+-----------+  v = 0   (+Y, theta = 0)
//!   |   -X      |    -Z     |    +X     |    +Z     |
//!   +-----------+-----------+-----------+-----------+  v = 1   (-Y, theta = pi)
//! ```
//! A `W x H` map has `W = 2H`. Texel `(i, j)` (column `i`, row `j` from the
//! top) has its centre at `u = (i + 0.5) / W`, `v = (j + 0.5) / H`, with
//! `theta = pi v` (angle from +Y) and `phi = 2 pi (u - 0.5)`:
//! `d = (sin theta cos phi, cos theta, sin theta sin phi)`.

use glam::DVec3;
use std::f64::consts::PI;

/// Direction through the point `(u, v)` of the unit square.
pub fn equirect_uv_to_dir(u: f64, v: f64) -> DVec3 {
    let theta = PI * v;
    let phi = 2.0 * PI * (u - 0.5);
    let (st, ct) = theta.sin_cos();
    let (sp, cp) = phi.sin_cos();
    DVec3::new(st * cp, ct, st * sp)
}

/// Inverse of [`equirect_uv_to_dir`]: `u` in `[0, 1]`, `v` in `[0, 1]`.
/// The direction need not be normalised but must not be zero.
pub fn equirect_dir_to_uv(d: DVec3) -> (f64, f64) {
    let d = d.normalize();
    let u = 0.5 + d.z.atan2(d.x) / (2.0 * PI);
    let v = d.y.clamp(-1.0, 1.0).acos() / PI;
    (u, v)
}

/// Direction through the centre of texel `(i, j)` of a `width x height` map.
pub fn equirect_texel_dir(i: usize, j: usize, width: usize, height: usize) -> DVec3 {
    equirect_uv_to_dir(
        (i as f64 + 0.5) / width as f64,
        (j as f64 + 0.5) / height as f64,
    )
}

/// Exact solid angle of every texel in row `j`:
/// `(2 pi / W) (cos(pi j / H) - cos(pi (j + 1) / H))`, the area of the
/// spherical band between the row's edges divided among its `W` texels.
pub fn equirect_row_solid_angle(j: usize, width: usize, height: usize) -> f64 {
    let h = height as f64;
    let top = (PI * j as f64 / h).cos();
    let bottom = (PI * (j as f64 + 1.0) / h).cos();
    2.0 * PI / width as f64 * (top - bottom)
}

/// The same grid with the trigonometry of [`crate::numeric::exact`], whose
/// bits do not depend on the machine: what the renderer computes with, so
/// that its images are byte-identical everywhere.
///
/// The formulas are the convention above; their forms are the renderer's
/// own (`theta = pi (j + 0.5) / H` in one step; `v` from `atan2` of the
/// unnormalised direction, not `acos` of the normalised one), so they
/// differ from the functions above in the last bits only
/// (`the_exact_grid_is_the_grid` bounds it).
pub mod exact {
    use crate::numeric::exact as math;
    use glam::DVec3;
    use std::f64::consts::PI;

    /// `(u, v)` of a direction `d` (need not be unit, not zero):
    /// `u = 0.5 + atan2(d.z, d.x) / (2 pi)`, `v = atan2(sqrt(x^2 + z^2), y)
    /// / pi`.
    pub fn equirect_dir_to_uv(d: DVec3) -> (f64, f64) {
        let u = 0.5 + math::atan2(d.z, d.x) / (2.0 * PI);
        let v = math::atan2((d.x * d.x + d.z * d.z).sqrt(), d.y) / PI;
        (u, v)
    }

    /// The unit direction of the centre of texel `(i, j)` of a `W x H`
    /// map: `theta = pi (j + 0.5) / H`, `phi = 2 pi ((i + 0.5) / W -
    /// 0.5)`.
    pub fn equirect_texel_dir(i: usize, j: usize, width: usize, height: usize) -> DVec3 {
        let theta = PI * (j as f64 + 0.5) / height as f64;
        let phi = 2.0 * PI * ((i as f64 + 0.5) / width as f64 - 0.5);
        let (st, ct) = math::sin_cos(theta);
        let (sp, cp) = math::sin_cos(phi);
        DVec3::new(st * cp, ct, st * sp)
    }

    /// The exact solid angle of a texel of row `j`:
    /// `(2 pi / W) (cos(pi j / H) - cos(pi (j + 1) / H))`.
    pub fn equirect_row_solid_angle(j: usize, width: usize, height: usize) -> f64 {
        let h = height as f64;
        2.0 * PI / width as f64
            * (math::cos(PI * j as f64 / h) - math::cos(PI * (j as f64 + 1.0) / h))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn solid_angles_sum_to_4pi() {
        for h in [1usize, 2, 8, 64, 256] {
            let w = 2 * h;
            let total: f64 = (0..h)
                .map(|j| equirect_row_solid_angle(j, w, h) * w as f64)
                .sum();
            assert!((total - 4.0 * PI).abs() < 1e-12, "H={h}: {total}");
        }
    }

    #[test]
    fn axes_match_conventions() {
        // CONVENTIONS section 2: centre of the image looks along +X,
        // u = 0.75 along +Z, u = 0.25 along -Z, v = 0 is +Y.
        let close = |a: DVec3, b: DVec3| (a - b).length() < 1e-12;
        assert!(close(equirect_uv_to_dir(0.5, 0.5), DVec3::X));
        assert!(close(equirect_uv_to_dir(0.75, 0.5), DVec3::Z));
        assert!(close(equirect_uv_to_dir(0.25, 0.5), -DVec3::Z));
        assert!(close(equirect_uv_to_dir(0.0, 0.5), -DVec3::X));
        assert!(close(equirect_uv_to_dir(0.3, 0.0), DVec3::Y));
        assert!(close(equirect_uv_to_dir(0.3, 1.0), -DVec3::Y));
    }

    #[test]
    fn the_exact_grid_is_the_grid() {
        // Texel centres, solid angles and (u, v) as the libm functions
        // have them, to rounding, poles and seam included.
        for (w, h) in [(16, 8), (6, 3), (512, 256)] {
            for j in 0..h {
                let dw = exact::equirect_row_solid_angle(j, w, h);
                assert!((dw - equirect_row_solid_angle(j, w, h)).abs() < 1e-15);
                for i in 0..w {
                    let d = exact::equirect_texel_dir(i, j, w, h);
                    assert!((d - equirect_texel_dir(i, j, w, h)).length() < 1e-15);
                    let (u, v) = exact::equirect_dir_to_uv(3.0 * d);
                    let (u0, v0) = equirect_dir_to_uv(d);
                    // `acos` of the normalised `y` loses digits near the
                    // poles (its slope is `1 / sin theta`); atan2 does not.
                    let sin_theta = (d.x * d.x + d.z * d.z).sqrt();
                    assert!((u - u0).abs() < 1e-15, "{d:?}: u {u} vs {u0}");
                    assert!((v - v0).abs() < 1e-15 / sin_theta, "{d:?}: v {v} vs {v0}");
                }
            }
        }
        assert_eq!(exact::equirect_dir_to_uv(DVec3::Y), (0.5, 0.0));
        assert_eq!(exact::equirect_dir_to_uv(DVec3::NEG_Y).1, 1.0);
    }

    #[test]
    fn midpoint_rule_is_not_what_we_use() {
        // At H = 2 the midpoint rule sin(theta) dtheta dphi gives each row
        // pi^2 / 2 * sin(pi/4) * 2 = 6.98 instead of the exact 2 pi = 6.28.
        let exact = equirect_row_solid_angle(0, 4, 2) * 4.0;
        assert!((exact - 2.0 * PI).abs() < 1e-12);
    }
}
