//! Resampling a map onto another grid (equirect <-> cube, any sizes).

use super::{EnvMap, Grid};

/// Most sub-samples per axis and texel when the target is coarser.
const MAX_SUPERSAMPLE: usize = 8;

/// `map` resampled onto `grid`: each target texel is the mean of `k x k`
/// bilinear lookups spread over it, where `k` is how many source texels
/// fit across a target texel (1 when the target is as fine or finer), so a
/// coarser target is box-filtered instead of aliased.
pub fn resample(map: &EnvMap, grid: Grid) -> EnvMap {
    let ratio = grid.texel_angle() / map.grid().texel_angle();
    let k = (ratio.ceil() as usize).clamp(1, MAX_SUPERSAMPLE);
    let inv = 1.0 / (k * k) as f32;
    EnvMap::from_texels_fn(grid, |t| {
        let mut sum = [0.0f32; 3];
        for sy in 0..k {
            for sx in 0..k {
                let ox = (sx as f64 + 0.5) / k as f64;
                let oy = (sy as f64 + 0.5) / k as f64;
                let v = map.sample(grid.texel_point_dir(t, ox, oy));
                for c in 0..3 {
                    sum[c] += v[c];
                }
            }
        }
        sum.map(|v| v * inv)
    })
}

impl EnvMap {
    /// A map whose texel `t` holds `f(t)`, computed in parallel.
    pub(crate) fn from_texels_fn(
        grid: Grid,
        f: impl Fn(usize) -> super::Rgb + Sync + Send,
    ) -> EnvMap {
        use rayon::prelude::*;
        let texels = (0..grid.len()).into_par_iter().map(f).collect();
        EnvMap { grid, texels }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::DVec3;

    #[test]
    fn round_trip_through_a_cube_keeps_a_smooth_field() {
        let field = |d: DVec3| {
            [
                (1.0 + d.x) as f32,
                (2.0 + d.y) as f32,
                (3.0 + d.z * d.x) as f32,
            ]
        };
        let eq = EnvMap::from_fn(Grid::equirect(64), field);
        let cube = resample(&eq, Grid::Cube { size: 48 });
        let back = resample(&cube, Grid::equirect(64));
        for (t, (a, b)) in back.texels().iter().zip(eq.texels()).enumerate() {
            for c in 0..3 {
                assert!((a[c] - b[c]).abs() < 0.01, "texel {t}: {a:?} vs {b:?}");
            }
        }
    }

    #[test]
    fn constant_stays_constant() {
        let eq = EnvMap::constant(Grid::equirect(32), [0.5, 1.0, 2.0]);
        let cube = resample(&eq, Grid::Cube { size: 4 });
        for v in cube.texels() {
            assert_eq!(*v, [0.5, 1.0, 2.0]);
        }
    }
}
