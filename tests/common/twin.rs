//! The slow, obviously correct `f64` twin of the accurate prefilter
//! (CONVENTIONS section 4) that the fast kernel is measured against, and
//! the geometry it stands on, written here from CONVENTIONS sections 2 and
//! 3 rather than taken from `lightprobe::sphere`, so that the yardstick
//! does not move with the library.

use glam::DVec3;
use lightprobe::envmap::{EnvMap, Grid};

/// How close to the cut-off cosine a texel's cosine must be for the `f32`
/// kernel and the `f64` twin to possibly disagree on keeping it. The
/// kernel's cosine is `p a + q b + r` from `f32`-rounded factors, a few
/// units in the last place of 1 (about 2.4e-7 for four roundings), and its
/// cut-off is `eps^(1/e)` rounded to `f32`; 1e-6 is four times that.
pub const AMBIGUOUS_COS: f64 = 1e-6;

/// The twin's answer for one output direction.
pub struct TwinValue {
    /// `sum_t L_t k(r.w_t) dw_t / sum_t k(r.w_t) dw_t`, per channel.
    pub rgb: [f64; 3],
    /// Per channel, the most the value can move if the texels whose cosine
    /// lies within [`AMBIGUOUS_COS`] of the cut-off are kept or dropped
    /// (zero in practice; it keeps the comparison from depending on which
    /// side of a rounding a texel exactly at the cut-off falls).
    pub slack: [f64; 3],
    /// True when the bounds kept no texel and the value is the unbounded
    /// one (the documented narrow-lobe fallback, `Stats::empty_cones`).
    pub fallback: bool,
}

/// The direction and exact solid angle of every texel of `grid`, in the
/// library's texel order (equirect row-major; cube face by face in the
/// order +X, -X, +Y, -Y, +Z, -Z, each face row-major), written here from
/// CONVENTIONS sections 2 and 3 and not taken from `lightprobe::sphere`:
/// a twin built on the library's own helpers would move with them.
///
/// - Equirect `W x H`: `theta = pi (j + 0.5) / H`,
///   `phi = 2 pi ((i + 0.5) / W - 0.5)`,
///   `d = (sin theta cos phi, cos theta, sin theta sin phi)`;
///   `dOmega = (2 pi / W) (cos(pi j / H) - cos(pi (j + 1) / H))`.
/// - Cube face of side `N`: `s = 2 (i + 0.5) / N - 1`,
///   `t = 2 (j + 0.5) / N - 1` and the face table of section 3 (the plain
///   table `d`, which is what the in-memory grid uses);
///   `dOmega = A(x0, y0) - A(x0, y1) - A(x1, y0) + A(x1, y1)` with
///   `A(x, y) = atan2(x y, sqrt(x^2 + y^2 + 1))` over the texel's corners.
pub fn sphere_texels(grid: Grid) -> Vec<(DVec3, f64)> {
    use std::f64::consts::PI;
    match grid {
        Grid::Equirect { width, height } => {
            let (w, h) = (width as f64, height as f64);
            let mut out = Vec::with_capacity(width * height);
            for j in 0..height {
                let theta = PI * (j as f64 + 0.5) / h;
                let band =
                    (2.0 * PI / w) * ((PI * j as f64 / h).cos() - (PI * (j + 1) as f64 / h).cos());
                for i in 0..width {
                    let phi = 2.0 * PI * ((i as f64 + 0.5) / w - 0.5);
                    let d = DVec3::new(
                        theta.sin() * phi.cos(),
                        theta.cos(),
                        theta.sin() * phi.sin(),
                    );
                    out.push((d, band));
                }
            }
            out
        }
        Grid::Cube { size } => {
            let n = size as f64;
            let area = |x: f64, y: f64| (x * y).atan2((x * x + y * y + 1.0).sqrt());
            let mut out = Vec::with_capacity(6 * size * size);
            for face in 0..6 {
                for j in 0..size {
                    for i in 0..size {
                        let s = 2.0 * (i as f64 + 0.5) / n - 1.0;
                        let t = 2.0 * (j as f64 + 0.5) / n - 1.0;
                        let d = cube_table_dir(face, s, t);
                        let (x0, x1) = (2.0 * i as f64 / n - 1.0, 2.0 * (i + 1) as f64 / n - 1.0);
                        let (y0, y1) = (2.0 * j as f64 / n - 1.0, 2.0 * (j + 1) as f64 / n - 1.0);
                        let dw = area(x0, y0) - area(x0, y1) - area(x1, y0) + area(x1, y1);
                        out.push((d.normalize(), dw));
                    }
                }
            }
            out
        }
    }
}

/// CONVENTIONS section 3's face table, written out: the unnormalised `d`
/// of face `k` (order +X, -X, +Y, -Y, +Z, -Z) at face point `(s, t)`. The
/// in-memory grid's direction.
pub fn cube_table_dir(k: usize, s: f64, t: f64) -> DVec3 {
    match k {
        0 => DVec3::new(1.0, -t, -s),
        1 => DVec3::new(-1.0, -t, s),
        2 => DVec3::new(s, 1.0, t),
        3 => DVec3::new(s, -1.0, -t),
        4 => DVec3::new(s, -t, 1.0),
        _ => DVec3::new(-s, -t, -1.0),
    }
}

/// The world direction that texel `(i, j)` of face `k` of a cube *file*
/// (side `n`) holds under the left-handed rule of CONVENTIONS section 3:
/// the table's `d` mirrored in x, `(-d_x, d_y, d_z)`; with `mirror`
/// false, the plain table (the rule before it).
pub fn cube_disk_dir(k: usize, i: usize, j: usize, n: usize, mirror: bool) -> DVec3 {
    let centre = |i: usize| 2.0 * (i as f64 + 0.5) / n as f64 - 1.0;
    let d = cube_table_dir(k, centre(i), centre(j)).normalize();
    if mirror {
        DVec3::new(-d.x, d.y, d.z)
    } else {
        d
    }
}

/// The slow twin of the accurate method, straight from CONVENTIONS
/// section 4, on the test's own geometry ([`sphere_texels`]): a plain loop
/// over *every* input texel `t` with its direction `w_t`, exact solid
/// angle `dw_t` and `k(c) = max(0, c)^e`, in `f64`. With `eps`, a texel
/// is kept only if `c^e >= eps`, i.e. `c >= eps^(1/e)` (both sums, as the
/// bounds optimisation documents).
///
/// Every weight is divided by `c_max^e`, the weight of the texel nearest
/// `r`: the ratio of the two sums is unchanged by a common factor, and it
/// keeps `c^e` from underflowing even in `f64` for lobes narrower than the
/// texels (e.g. `0.9^1e5`).
pub struct Twin<'a> {
    map: &'a EnvMap,
    texels: Vec<(DVec3, f64)>,
}

impl<'a> Twin<'a> {
    /// The twin of `map`, its geometry computed once.
    pub fn new(map: &'a EnvMap) -> Twin<'a> {
        Twin {
            map,
            texels: sphere_texels(map.grid()),
        }
    }

    /// The twin's answer for the output direction `r` (unit).
    pub fn value(&self, exponent: f64, eps: Option<f64>, r: DVec3) -> TwinValue {
        let cos: Vec<f64> = self.texels.iter().map(|(d, _)| d.dot(r)).collect();
        let c_max = cos.iter().copied().fold(f64::MIN, f64::max);
        let weight = |t: usize| (cos[t] / c_max).powf(exponent) * self.texels[t].1;
        let cut = eps.map_or(0.0, |eps| eps.powf(1.0 / exponent));
        let sums = |keep: &dyn Fn(f64) -> bool| {
            let mut w_sum = 0.0;
            let mut rgb = [0.0f64; 3];
            for (t, &c) in cos.iter().enumerate() {
                if c > 0.0 && keep(c) {
                    let w = weight(t);
                    w_sum += w;
                    for (sum, &l) in rgb.iter_mut().zip(&self.map.texels()[t]) {
                        *sum += w * l as f64;
                    }
                }
            }
            (w_sum, rgb)
        };
        let (mut w_sum, mut rgb) = sums(&|c| c >= cut);
        let fallback = w_sum == 0.0;
        if fallback {
            (w_sum, rgb) = sums(&|_| true);
        }
        let value = rgb.map(|v| v / w_sum);
        // Adding or removing texel t moves the ratio by at most
        // w_t |L_t - R| / W <= w_t max(L_t, R) / W (all values are >= 0).
        let mut slack = [0.0f64; 3];
        if !fallback {
            for (t, &c) in cos.iter().enumerate() {
                if c > 0.0 && (c - cut).abs() <= AMBIGUOUS_COS {
                    let w = weight(t);
                    for k in 0..3 {
                        let l = self.map.texels()[t][k] as f64;
                        slack[k] += w * l.max(value[k]) / w_sum;
                    }
                }
            }
        }
        TwinValue {
            rgb: value,
            slack,
            fallback,
        }
    }
}

/// Relative RMSE of `candidate` against `reference`, solid-angle weighted
/// with channels pooled, `sqrt(sum dw sum_c (x - y)^2 / sum dw sum_c y^2)`
/// (THEORY section 8), written here rather than taken from
/// `lightprobe::compare`, so that a test's yardstick does not move with
/// the library: the solid angles are [`sphere_texels`]'s, and a candidate
/// on another grid is looked up with `EnvMap::sample` at the reference's
/// texel centres (the lookup has tests of its own).
pub fn rel_rmse(candidate: &EnvMap, reference: &EnvMap) -> f64 {
    let texels = sphere_texels(reference.grid());
    let (mut err, mut norm) = (0.0f64, 0.0f64);
    for (t, &(d, dw)) in texels.iter().enumerate() {
        let y = reference.texels()[t];
        let x = if candidate.grid() == reference.grid() {
            candidate.texels()[t]
        } else {
            candidate.sample(d)
        };
        for c in 0..3 {
            err += dw * (x[c] as f64 - y[c] as f64).powi(2);
            norm += dw * (y[c] as f64).powi(2);
        }
    }
    (err / norm).sqrt()
}
