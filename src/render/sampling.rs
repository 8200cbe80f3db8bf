//! Deterministic sample sequences and the warps that use them.
//!
//! Every estimator of the renderer draws its `k`-th point of `n` from the
//! Hammersley set `(k + 1/2) / n, radical_inverse_2(k)`, shifted modulo 1
//! by an offset hashed from the pixel or vertex it serves (a Cranley-
//! Patterson rotation): low discrepancy within one estimate, no visible
//! pattern between neighbours, and the same numbers whatever thread
//! computes them.
//!
//! Measures: [`square_to_cosine_hemisphere`] returns directions with pdf
//! `cos(theta) / pi` with respect to solid angle; [`EnvSampler`] picks
//! equirect texels with probability proportional to `Y(L_t) max(0, d_t.y)
//! dOmega_t` (luminance times the cosine to +Y, times the exact solid
//! angle: the ground plane's irradiance integrand).

use crate::envmap::{EnvMap, Grid, Rgb};
use crate::numeric::exact as math;
use crate::sphere::equirect_exact;
use glam::DVec3;

/// Van der Corput's radical inverse in base 2, in `[0, 1)`.
pub fn radical_inverse_2(k: u32) -> f64 {
    f64::from(k.reverse_bits()) / 4_294_967_296.0
}

/// A 64-bit mix (splitmix64's finaliser): decorrelates neighbouring keys.
pub fn hash(mut x: u64) -> u64 {
    x = x.wrapping_add(0x9e37_79b9_7f4a_7c15);
    x = (x ^ (x >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    x = (x ^ (x >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    x ^ (x >> 31)
}

/// Two offsets in `[0, 1)` from a key.
pub fn offsets(key: u64) -> (f64, f64) {
    let h = hash(key);
    let to_unit = |bits: u64| (bits >> 11) as f64 / (1u64 << 53) as f64;
    (to_unit(h), to_unit(hash(h)))
}

/// The `k`-th of `n` points, rotated by `offset`, in `[0, 1)^2`.
pub fn point(k: u32, n: u32, offset: (f64, f64)) -> (f64, f64) {
    let u = (f64::from(k) + 0.5) / f64::from(n) + offset.0;
    let v = radical_inverse_2(k) + offset.1;
    (u.fract(), v.fract())
}

/// Malley's method: a uniform disc point lifted to the hemisphere around
/// +Z. pdf `cos(theta) / pi` per steradian.
pub fn square_to_cosine_hemisphere(u: f64, v: f64) -> DVec3 {
    let r = u.sqrt();
    let (s, c) = math::sin_cos(2.0 * std::f64::consts::PI * v);
    DVec3::new(r * c, r * s, (1.0 - u).max(0.0).sqrt())
}

/// `local` (around +Z) expressed around the unit normal `n` (Duff et al.
/// 2017, a branchless orthonormal basis).
pub fn around(n: DVec3, local: DVec3) -> DVec3 {
    let sign = 1.0_f64.copysign(n.z);
    let a = -1.0 / (sign + n.z);
    let b = n.x * n.y * a;
    let t = DVec3::new(1.0 + sign * n.x * n.x * a, sign * b, -sign * n.x);
    let s = DVec3::new(b, sign + n.y * n.y * a, -n.y);
    local.x * t + local.y * s + local.z * n
}

/// Rec. 709 luminance.
pub fn luminance(c: Rgb) -> f64 {
    0.2126 * f64::from(c[0]) + 0.7152 * f64::from(c[1]) + 0.0722 * f64::from(c[2])
}

/// Importance sampling of an equirect environment for a surface facing +Y
/// (see the module documentation): a 2D table, rows by their summed
/// weight, then texels within the row.
#[derive(Clone, Debug)]
pub struct EnvSampler {
    width: usize,
    /// Cumulative row weights, `height + 1` entries from 0.
    rows: Vec<f64>,
    /// Cumulative texel weights within each row, `width + 1` per row.
    cols: Vec<f64>,
    /// Each texel's `L cos dOmega / p`, the estimator's contribution.
    contribution: Vec<[f64; 3]>,
    /// Unit direction of each texel centre (in the map's frame).
    dirs: Vec<DVec3>,
}

/// One sampled direction and what it contributes to `E = integral L cos`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EnvSample {
    /// Unit direction in the world.
    pub dir: DVec3,
    /// `L(l) cos / pdf(l)`, RGB.
    pub contribution: [f64; 3],
}

impl EnvSampler {
    /// The sampler of `map` (an equirect map; anything else is resampled
    /// by the caller). `None` when the upper hemisphere is black.
    pub fn new(map: &EnvMap) -> Option<EnvSampler> {
        let Grid::Equirect { width, height } = map.grid() else {
            return None;
        };
        let texels = map.texels();
        let mut weights = vec![0.0; texels.len()];
        let mut dirs = Vec::with_capacity(texels.len());
        for (t, w) in weights.iter_mut().enumerate() {
            let (i, j) = (t % width, t / width);
            let d = equirect_exact::equirect_texel_dir(i, j, width, height);
            dirs.push(d);
            let lum = luminance(texels[t]);
            if lum.is_finite() && lum > 0.0 && d.y > 0.0 {
                *w = lum * d.y * equirect_exact::equirect_row_solid_angle(j, width, height);
            }
        }
        let mut rows = vec![0.0; height + 1];
        let mut cols = vec![0.0; (width + 1) * height];
        for j in 0..height {
            let c = &mut cols[j * (width + 1)..(j + 1) * (width + 1)];
            for i in 0..width {
                c[i + 1] = c[i] + weights[j * width + i];
            }
            rows[j + 1] = rows[j] + c[width];
        }
        let total = rows[height];
        if !(total > 0.0 && total.is_finite()) {
            return None;
        }
        // p_t = w_t / total, so L cos dOmega / p_t = L total / lum.
        let contribution = texels
            .iter()
            .zip(&weights)
            .map(|(l, &w)| {
                if w > 0.0 {
                    let k = total / luminance(*l);
                    l.map(|c| f64::from(c) * k)
                } else {
                    [0.0; 3]
                }
            })
            .collect();
        Some(EnvSampler {
            width,
            rows,
            cols,
            contribution,
            dirs,
        })
    }

    /// The texel that `(u, v)` in `[0, 1)^2` picks: rows by `u`, then the
    /// texel within the row by `v`.
    pub fn texel(&self, u: f64, v: f64) -> usize {
        let height = self.rows.len() - 1;
        let total = self.rows[height];
        let j = pick(&self.rows, u * total).min(height - 1);
        let row = &self.cols[j * (self.width + 1)..(j + 1) * (self.width + 1)];
        let i = pick(row, v * row[self.width]).min(self.width - 1);
        j * self.width + i
    }

    /// The sample `(u, v)` picks, its direction turned by `rotation`.
    pub fn sample(&self, u: f64, v: f64, rotation: &glam::DMat3) -> EnvSample {
        let t = self.texel(u, v);
        EnvSample {
            dir: *rotation * self.dirs[t],
            contribution: self.contribution[t],
        }
    }
}

/// The interval `k` of the cumulative table with `cdf[k] <= x < cdf[k+1]`,
/// skipping empty intervals.
fn pick(cdf: &[f64], x: f64) -> usize {
    // The first entry greater than x ends the interval.
    cdf.partition_point(|&c| c <= x).saturating_sub(1)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn radical_inverse_and_points_are_the_known_ones() {
        assert_eq!(radical_inverse_2(0), 0.0);
        assert_eq!(radical_inverse_2(1), 0.5);
        assert_eq!(radical_inverse_2(2), 0.25);
        assert_eq!(radical_inverse_2(3), 0.75);
        assert_eq!(point(1, 4, (0.0, 0.0)), (0.375, 0.5));
        assert_eq!(point(3, 4, (0.5, 0.5)), (0.375, 0.25));
    }

    #[test]
    fn cosine_directions_are_unit_and_their_mean_cosine_is_two_thirds() {
        // E[cos] under pdf cos/pi is (1/pi) integral cos^2 dw = 2/3.
        let n = 4096;
        let mut mean = 0.0;
        for k in 0..n {
            let (u, v) = point(k, n, (0.0, 0.0));
            let d = around(DVec3::new(0.6, 0.0, 0.8), square_to_cosine_hemisphere(u, v));
            assert!((d.length() - 1.0).abs() < 1e-12);
            mean += d.dot(DVec3::new(0.6, 0.0, 0.8)) / f64::from(n);
        }
        assert!((mean - 2.0 / 3.0).abs() < 1e-3, "{mean}");
    }

    #[test]
    fn env_sampling_estimates_the_plane_irradiance_of_a_constant_sky() {
        // L = c above: E = integral c cos dw = pi c over the hemisphere;
        // the discrete value is sum_t c cos(theta_t) dOmega_t over the
        // upper rows (CONVENTIONS 2: dOmega of row j is (2 pi / W)
        // (cos(pi j / H) - cos(pi (j + 1) / H))), and every sample
        // contributes exactly that total (p_t is proportional to the
        // integrand), so one sample already gives it.
        let (w, h) = (32.0, 16usize);
        let pi = std::f64::consts::PI;
        let discrete: f64 = (0..h / 2)
            .map(|j| {
                let cos = (pi * (j as f64 + 0.5) / h as f64).cos();
                let row = (2.0 * pi / w)
                    * ((pi * j as f64 / h as f64).cos() - (pi * (j + 1) as f64 / h as f64).cos());
                2.0 * cos * row * w
            })
            .sum();
        assert!((discrete - 2.0 * pi).abs() < 0.01 * 2.0 * pi);
        let map = EnvMap::constant(Grid::equirect(h), [2.0, 2.0, 2.0]);
        let s = EnvSampler::new(&map).unwrap();
        for (u, v) in [(0.3, 0.7), (0.01, 0.99)] {
            let e = s.sample(u, v, &glam::DMat3::IDENTITY).contribution[0];
            assert!((e - discrete).abs() < 1e-9 * discrete, "{e} vs {discrete}");
        }
        // A single bright texel is the only one ever picked.
        let mut sun = EnvMap::constant(Grid::equirect(16), [0.0; 3]);
        sun.texels_mut()[3 * 32 + 5] = [10.0, 10.0, 10.0];
        let s = EnvSampler::new(&sun).unwrap();
        for k in 0..50 {
            let (u, v) = point(k, 50, (0.1, 0.9));
            assert_eq!(s.texel(u, v), 3 * 32 + 5);
        }
        assert!(EnvSampler::new(&EnvMap::constant(Grid::equirect(8), [0.0; 3])).is_none());
    }
}
