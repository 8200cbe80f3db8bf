//! The renderer's environment lookups, free of the platform's libm (see
//! [`super::math`]).
//!
//! Cube maps are looked up with the library's bilinear, seam-correct cube
//! sampling, which needs no transcendental function (face by the largest
//! component, face coordinates by division). Equirect maps take `(u, v)`
//! from [`math::atan2`] here and the library's bilinear part
//! (`EnvMap::sample_equirect_uv`, CONVENTIONS section 2):
//!
//! ```text
//!   u = 0.5 + atan2(d.z, d.x) / (2 pi)        v = atan2(sqrt(x^2 + z^2), y) / pi
//!   x = u W - 0.5, y = v H - 0.5: bilinear between texel centres,
//!   wrapping in u; row -1 is row 0 across the pole (i + W/2), row H is
//!   row H - 1 likewise.
//! ```
//! and the texel centre directions and solid angles that the shadow's
//! importance sampling needs come from [`math::sin_cos`].

use super::math;
use crate::envmap::{EnvMap, Grid, Rgb};
use glam::DVec3;
use std::f64::consts::PI;

/// Bilinear lookup of `map` in direction `d` (need not be unit, not zero).
pub fn sample(map: &EnvMap, d: DVec3) -> Rgb {
    let Grid::Equirect { width, height } = map.grid() else {
        return map.sample(d);
    };
    let u = 0.5 + math::atan2(d.z, d.x) / (2.0 * PI);
    let v = math::atan2((d.x * d.x + d.z * d.z).sqrt(), d.y) / PI;
    map.sample_equirect_uv(u, v, width, height)
}

/// The unit direction of the centre of texel `(i, j)` of a `W x H`
/// equirect map: `theta = pi (j + 0.5) / H`, `phi = 2 pi ((i + 0.5) / W -
/// 0.5)`, `d = (sin theta cos phi, cos theta, sin theta sin phi)`.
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
    2.0 * PI / width as f64 * (math::cos(PI * j as f64 / h) - math::cos(PI * (j as f64 + 1.0) / h))
}

/// `map` as an equirect map of height `height`, each texel the bilinear
/// cube lookup at its centre direction (the equirect grid's own texels
/// come back unchanged when the map already is one).
pub fn to_equirect(map: &EnvMap, height: usize) -> EnvMap {
    if let Grid::Equirect { .. } = map.grid() {
        return map.clone();
    }
    let width = 2 * height;
    let texels = (0..width * height)
        .map(|t| sample(map, equirect_texel_dir(t % width, t / width, width, height)))
        .collect();
    EnvMap::new(Grid::equirect(height), texels).expect("width x height texels")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lookups_agree_with_the_library_to_rounding() {
        // The same rules as `EnvMap::sample` (only the trigonometry's last
        // bits differ), on an equirect map and on a cube map, over
        // directions everywhere, the poles and the seam included.
        let field = |d: DVec3| {
            [
                (d.x + 2.0 * d.y) as f32,
                (d.z * d.z) as f32,
                (d.y * d.x) as f32,
            ]
        };
        let eq = EnvMap::from_fn(Grid::equirect(16), field);
        let cube = EnvMap::from_fn(Grid::Cube { size: 8 }, field);
        let mut dirs = vec![
            DVec3::Y,
            DVec3::NEG_Y,
            DVec3::NEG_X,
            DVec3::new(-1.0, 0.0, -1e-9),
        ];
        for k in 0..500 {
            let (s, c) = math::sin_cos(k as f64 * 0.731);
            let z = 1.0 - 2.0 * (k as f64 + 0.5) / 500.0;
            let r = (1.0 - z * z).sqrt();
            dirs.push(DVec3::new(r * c, z, r * s));
        }
        for d in dirs {
            for map in [&eq, &cube] {
                let (a, b) = (sample(map, d), map.sample(d));
                for k in 0..3 {
                    assert!((a[k] - b[k]).abs() < 1e-5, "{d:?}: {a:?} vs {b:?}");
                }
            }
        }
        // Texel centres and solid angles as the grid has them.
        let g = Grid::equirect(8);
        for t in 0..128 {
            let (i, j) = (t % 16, t / 16);
            assert!((equirect_texel_dir(i, j, 16, 8) - g.texel_dir(t)).length() < 1e-15);
            assert!((equirect_row_solid_angle(j, 16, 8) - g.texel_solid_angle(t)).abs() < 1e-15);
        }
    }
}
