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

/// Runs the `prefilter` binary with `args` and asserts it succeeded.
pub fn run_prefilter_ok(args: &[&str]) {
    let run = std::process::Command::new(env!("CARGO_BIN_EXE_prefilter"))
        .args(args)
        .output()
        .expect("the binary runs");
    assert!(
        run.status.success(),
        "{args:?}: {}",
        String::from_utf8_lossy(&run.stderr)
    );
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

/// The lobes every accuracy test runs: irradiance and a spread of
/// shininess values from a wide lobe to one a few texels across.
pub fn lobes(shininess: &[f64]) -> Vec<Lobe> {
    std::iter::once(Lobe::Irradiance)
        .chain(shininess.iter().map(|&s| Lobe::Phong { shininess: s }))
        .collect()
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
