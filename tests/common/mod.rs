//! Helpers shared by the integration-test modules: a deterministic PRNG,
//! random HDR maps, and the slow, obviously correct `f64` twin of the
//! accurate prefilter (CONVENTIONS section 4) that the fast kernel is
//! measured against.

use glam::DVec3;
use lightprobe::envmap::{EnvMap, Grid, Rgb};
use lightprobe::prefilter::{prefilter, Bounds, Lobe, Method, NoProgress, Options};

/// SplitMix64 (Steele, Lea and Flood, "Fast splittable pseudorandom number
/// generators", OOPSLA 2014): tiny, deterministic and good enough to place
/// suns and pick radiances; the tests need repeatability, not crypto.
pub struct Rng(u64);

impl Rng {
    /// A generator whose whole sequence is fixed by `seed`.
    pub fn new(seed: u64) -> Rng {
        Rng(seed)
    }

    /// The next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }

    /// Uniform in `[0, 1)`, from the top 53 bits.
    pub fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }

    /// Uniform in `[lo, hi)`.
    pub fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.uniform()
    }

    /// Uniform in `0..n` (the modulo bias is irrelevant at these sizes).
    pub fn below(&mut self, n: usize) -> usize {
        (self.next_u64() % n as u64) as usize
    }
}

/// Radiance of an ordinary texel: every channel in `[0.05, 1.05)`, so no
/// channel is zero and relative errors are defined everywhere.
fn ordinary_texel(rng: &mut Rng) -> Rgb {
    [0; 3].map(|_| rng.range(0.05, 1.05) as f32)
}

/// A random HDR map on `grid`: ordinary texels (see [`ordinary_texel`]) and
/// `suns` texels at random places `sun_gain` times brighter.
pub fn hdr_map(grid: Grid, seed: u64, suns: usize, sun_gain: f32) -> EnvMap {
    let mut rng = Rng::new(seed);
    let mut texels: Vec<Rgb> = (0..grid.len()).map(|_| ordinary_texel(&mut rng)).collect();
    for _ in 0..suns {
        let t = rng.below(grid.len());
        texels[t] = texels[t].map(|v| v * sun_gain);
    }
    EnvMap::new(grid, texels).expect("the grid is valid")
}

/// The largest channel value of the map, `max(L)`.
pub fn max_channel(map: &EnvMap) -> f64 {
    map.texels()
        .iter()
        .flatten()
        .fold(0.0f64, |m, &v| m.max(v as f64))
}

/// `prefilter` with the accurate method and the given bounds.
pub fn accurate(input: &EnvMap, lobe: Lobe, grid: Grid, bounds: Bounds) -> EnvMap {
    let options = Options {
        method: Method::Accurate,
        bounds,
        ..Options::default()
    };
    prefilter(input, lobe, grid, &options, &NoProgress).map
}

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

/// The slow twin of the accurate method, straight from CONVENTIONS
/// section 4: a plain loop over *every* input texel `t` with
/// `w_t = grid.texel_dir(t)`, `dw_t = grid.texel_solid_angle(t)` and
/// `k(c) = max(0, c)^e`, in `f64`. With `eps`, a texel is kept only if
/// `c^e >= eps`, i.e. `c >= eps^(1/e)` (both sums, as the bounds
/// optimisation documents).
///
/// Every weight is divided by `c_max^e`, the weight of the texel nearest
/// `r`: the ratio of the two sums is unchanged by a common factor, and it
/// keeps `c^e` from underflowing even in `f64` for lobes narrower than the
/// texels (e.g. `0.9^1e5`).
pub fn twin(map: &EnvMap, exponent: f64, eps: Option<f64>, r: DVec3) -> TwinValue {
    let grid = map.grid();
    let cos: Vec<f64> = (0..grid.len()).map(|t| grid.texel_dir(t).dot(r)).collect();
    let c_max = cos.iter().copied().fold(f64::MIN, f64::max);
    let weight = |t: usize| (cos[t] / c_max).powf(exponent) * grid.texel_solid_angle(t);
    let cut = eps.map_or(0.0, |eps| eps.powf(1.0 / exponent));
    let sums = |keep: &dyn Fn(f64) -> bool| {
        let mut w_sum = 0.0;
        let mut rgb = [0.0f64; 3];
        for (t, &c) in cos.iter().enumerate() {
            if c > 0.0 && keep(c) {
                let w = weight(t);
                w_sum += w;
                for (sum, &l) in rgb.iter_mut().zip(&map.texels()[t]) {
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
                    let l = map.texels()[t][k] as f64;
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

/// The lobes every accuracy test runs: irradiance and a spread of
/// shininess values from a wide lobe to one a few texels across.
pub fn lobes(shininess: &[f64]) -> Vec<Lobe> {
    std::iter::once(Lobe::Irradiance)
        .chain(shininess.iter().map(|&s| Lobe::Phong { shininess: s }))
        .collect()
}

/// Relative RMSE of `candidate` against `reference`, solid-angle weighted
/// with channels pooled, `sqrt(sum dw sum_c (x - y)^2 / sum dw sum_c y^2)`:
/// the library's own metric, whose tests derive it on paper.
pub fn rel_rmse(candidate: &EnvMap, reference: &EnvMap) -> f64 {
    lightprobe::compare::compare_maps(reference, candidate)
        .pooled
        .rel_rmse
}

/// Writes `dir/probe.exr`: a smooth `2h x h` equirect field with a sun of
/// `sun` added inside the cap `cos >= sun_cos` around (0.6, 0.6, 0.5),
/// for the tests that run the real binaries.
pub fn write_small_probe(
    dir: &std::path::Path,
    h: usize,
    sun_cos: f64,
    sun: f64,
) -> std::path::PathBuf {
    let axis = DVec3::new(0.6, 0.6, 0.5).normalize();
    let map = EnvMap::from_fn(Grid::equirect(h), |d| {
        let sun = if d.dot(axis) > sun_cos { sun } else { 0.0 };
        [
            (1.0 + d.x + sun) as f32,
            (1.0 + 0.5 * d.y) as f32,
            (1.5 + 0.2 * d.z) as f32,
        ]
    });
    let path = dir.join("probe.exr");
    lightprobe::io::write_map(&map, &path, &lightprobe::io::WriteOptions::default())
        .expect("writes");
    path
}

/// A usage error: exit 2 and one `error: ` line saying `message` (clap's
/// tips and usage are folded into that line, CONVENTIONS section 7).
pub fn assert_usage_error(out: &std::process::Output, message: &str) -> String {
    let err = String::from_utf8_lossy(&out.stderr).into_owned();
    assert_eq!(out.status.code(), Some(2), "stderr: {err}");
    let lines: Vec<&str> = err.lines().collect();
    assert_eq!(lines.len(), 1, "not one line: {err:?}");
    assert!(lines[0].starts_with("error: "), "{err}");
    assert!(
        lines[0].contains(message),
        "{err:?} does not say {message:?}"
    );
    err
}
