//! The renderer's environment lookups, free of the platform's libm (see
//! [`crate::numeric::exact`]).
//!
//! Cube maps are looked up with the library's bilinear, seam-correct cube
//! sampling, which needs no transcendental function (face by the largest
//! component, face coordinates by division). Equirect maps take `(u, v)`
//! from the equirect grid's machine-independent twin
//! ([`crate::sphere::equirect_exact`]) and the library's bilinear part
//! (`EnvMap::sample_equirect_uv`, CONVENTIONS section 2):
//!
//! ```text
//!   x = u W - 0.5, y = v H - 0.5: bilinear between texel centres,
//!   wrapping in u; row -1 is row 0 across the pole (i + W/2), row H is
//!   row H - 1 likewise.
//! ```
//! The texel centre directions and solid angles that the shadow's
//! importance sampling needs come from the same twin.

use crate::envmap::{EnvMap, Grid, Rgb};
use crate::sphere::equirect_exact;
use glam::DVec3;

/// Bilinear lookup of `map` in direction `d` (need not be unit, not zero).
pub fn sample(map: &EnvMap, d: DVec3) -> Rgb {
    let Grid::Equirect { width, height } = map.grid() else {
        return map.sample(d);
    };
    let (u, v) = equirect_exact::equirect_dir_to_uv(d);
    map.sample_equirect_uv(u, v, width, height)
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
        .map(|t| {
            let d = equirect_exact::equirect_texel_dir(t % width, t / width, width, height);
            sample(map, d)
        })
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
            let (s, c) = crate::numeric::exact::sin_cos(k as f64 * 0.731);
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
    }
}
