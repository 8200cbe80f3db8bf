//! Auto's expected errors and times: the rates measured on the kernels
//! and the models that turn them into seconds per output.
//!
//! Rules:
//!
//! - Every rate is per thread and per second of CPU time, measured with
//!   `cargo bench --bench prefilter` (the case each comes from is named in
//!   its doc); a run's seconds are thread-seconds over its threads.
//! - The accurate method's rate follows the path its weights take
//!   (`accurate::weight_path`), decided as the method decides it.
//! - Errors are relative RMSE against accurate, for a point light (the
//!   worst case of a non-negative map; see the module doc of `auto`).

use crate::envmap::{Grid, Pyramid};
use crate::prefilter::accurate::{weight_path, WeightPath};
use crate::prefilter::reduced::{check_grid, check_is_coarser, Form};
use crate::prefilter::sh::{
    cube_nodes, sh_truncation_error, sh_truncation_errors, WINDOW_MIN_TRUNCATION,
};
use crate::prefilter::{Bounds, Lobe, ShOptions, ShWindow};
use std::f64::consts::PI;

/// Accurate-method lobe evaluations (in the cone) per second and thread
/// for a whole exponent (bench, in-cone evaluations per CPU second:
/// cmft's chain, s = 513 at 256 from a 256 cube, 1.65 G/s; the default
/// chain's s = 2048, 64 and 2 from the 1024 x 512 probe, 1.15, 1.58 and
/// 1.93 G/s).
pub const ACCURATE_RATE: f64 = 1.4e9;
/// The same for a real exponent on a cone the kernel's series takes
/// (bench: s = 232.9, 106, 48.6 and 22.5 of cmft's chain 1.47, 1.29, 1.09
/// and 0.90 G/s; the default chain's s = 645, 203 and 20.2 1.15 to 1.19
/// G/s).
pub const ACCURATE_SERIES_RATE: f64 = 1.1e9;
/// The same for a real exponent by `exp2(e log2 c)`, on wider cones
/// (bench: cmft's s = 10.8 and 5.4 0.54 and 0.41 G/s at 8 and 4 texels a
/// side, the default chain's s = 6.3 at 8 0.84 G/s).
pub const ACCURATE_REAL_RATE: f64 = 0.6e9;
/// The same for GGX in `f32` (bench, the GGX chain from the 1024 x 512
/// probe: 2.3 to 2.65 G/s per CPU second at roughness 1/6 to 2/3, whose
/// cones are hemispheres of long spans).
pub const ACCURATE_GGX_RATE: f64 = 2.0e9;
/// Texels per second and thread of the `f64` narrow-lobe path (`--roughness
/// 0.05 --size 16`: 512 outputs of 7.7e4 texels in about 0.55 s).
pub const ACCURATE_F64_RATE: f64 = 7e7;
/// SH projection multiply-adds (texels x coefficients) per second and
/// thread on an equirect input (bench: a 1024 x 512 map at 35 bands,
/// 6.4e8, in about 0.02 s on two threads).
pub const SH_PROJECT_RATE: f64 = 1.0e10;
/// SH projection multiply-adds (quadrature nodes x coefficients) per
/// second and thread on a cube input, beside [`SH_CUBE_NODE_SECONDS`]
/// (a 256 cube, 2 x 2 nodes per texel, one thread: 0.058 s on 1 band,
/// 0.125 s on 10, 0.274 s on 20, 0.613 s on 32).
pub const SH_CUBE_PROJECT_RATE: f64 = 2.9e9;
/// Thread-seconds per quadrature node of a cube projection whatever the
/// bands (its direction, angles and weight): 1.57e6 nodes of a 256 cube in
/// 0.058 s on one band.
pub const SH_CUBE_NODE_SECONDS: f64 = 4.0e-8;
/// SH reconstruction multiply-adds per second and thread (bench: a 256
/// cube at 35 bands, 4.8e8, in about 0.24 s).
pub const SH_RECONSTRUCT_RATE: f64 = 1.0e9;

/// The reduced method's expected error at pyramid level `j`, for planning
/// only, is this times `(4^j - 1)` times the accurate method's midpoint
/// error ([`midpoint_error`]): the measured ratio on the bundled probes'
/// 256 cubes was 0.3 to 2.9 at levels 1 and 2 (README), but 4.9 to 5.6
/// from the bundled 1024 x 512 equirect (a sharper sun) and 3.4 for GGX
/// at roughness 1/6. The method measures its real error before it uses a
/// level (`reduced.rs`), so a prior that is too low costs the check, never
/// accuracy; one of 2 would have kept cmft's s = 513 (0.55 % by the
/// model, 0.76 % measured) off the method.
pub const REDUCED_PRIOR: f64 = 1.0;

/// The split form's prior error at pyramid level `j` is this times the
/// tail's share times the level's widest texel over the near cone's
/// radius (the tail's light moved by up to half a texel where the lobe
/// falls as `theta^-4`, pooled over the map). Fitted on the sweep of
/// every probe in samples/ and ../shared/data/probes/ (GGX chains at
/// 256 and 128, level 1, roughness 1/6 and 1/5, inputs 1024 x 512 to
/// 256 x 128): the whole output's error at the level taken was 0.06 to
/// 0.75 times the model (24 chains split; the 0.75 rooitou_park's hard
/// sun at level 2, 0.31 the two sunsets at level 3), so the prior is the
/// largest ratio seen. The GGX prior of the plain form had been
/// optimistic (0.62 % expected, 2.1 % measured at roughness 1/6).
pub const SPLIT_PRIOR: f64 = 0.75;

/// The accurate method on a check lattice takes this many times what
/// [`ACCURATE_RATE`] and its kin predict: its texels are about a lobe
/// width apart, so tiles share little and a cone's spans are many and
/// short (one thread, cmft's s = 513 to 22.5 from a 256 cube on lattices
/// of 36 to 8 a side: 0.066 to 0.076 s each against 0.024 to 0.028 s
/// predicted, 2.4 to 2.9 times).
pub const CHECK_COST_FACTOR: f64 = 2.7;

/// The worst relative RMSE the mipmap method showed against accurate in
/// `compare study` on the bundled probes (`tests/data/sunset.exr` at
/// s = 320, 32 x 64 outputs): 437 %.
pub const MIPMAP_MEASURED_WORST: f64 = 4.37;

/// SH's expected relative RMSE against accurate for `lobe` from an input
/// on `input` with `bands` bands: the series' truncation error plus the
/// accurate method's midpoint term (see the module doc).
pub fn expected_sh_error(lobe: Lobe, input: Grid, bands: usize) -> f64 {
    sh_truncation_error(lobe, bands) + midpoint_error(lobe, input)
}

/// The accurate method's midpoint-rule error for a point light, relative:
/// `h^2 / 24 sqrt(integral (Lap k)^2 / integral k^2)` with `h` the input's
/// widest texel.
pub fn midpoint_error(lobe: Lobe, input: Grid) -> f64 {
    let h = widest_texel(input);
    h * h / 24.0 * lobe.laplacian_ratio().sqrt()
}

/// The fewest bands, 1 to `sh.bands`, at which SH's expected error for
/// `lobe` from `input` is within `max_error`, and SH's expected error
/// there (at `sh.bands` if there are none).
///
/// A window keeps its rule ([`ShOptions::window_applies`], decided at
/// `sh.bands`): for a lobe it applies to, only `sh.bands` qualifies (the
/// windowed series of `sh.bands` is the one that rule makes); for the
/// others, only counts at which the rule would still leave the lobe
/// unwindowed (truncation within [`WINDOW_MIN_TRUNCATION`]). So auto's
/// SH map is windowed exactly when `--method sh`'s is, and unwindowed
/// maps are the plain series the error estimate is for.
pub(super) fn fewest_bands(
    lobe: Lobe,
    input: Grid,
    sh: &ShOptions,
    max_error: f64,
) -> (Option<usize>, f64) {
    let most = sh.bands;
    let truncation = sh_truncation_errors(lobe, most);
    let midpoint = midpoint_error(lobe, input);
    let windowed = sh.window_applies(lobe);
    let allowed = |b: usize| {
        if sh.window == ShWindow::None {
            true
        } else if windowed {
            b == most
        } else {
            truncation[b] <= WINDOW_MIN_TRUNCATION
        }
    };
    match (1..=most).find(|&b| allowed(b) && truncation[b] + midpoint <= max_error) {
        Some(b) => (Some(b), truncation[b] + midpoint),
        None => (None, truncation[most] + midpoint),
    }
}

/// The reduced method's plan for one output: the pyramid level expected
/// to pass its check, that level's expected error, and the expected time
/// (thread-seconds until divided by the threads).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ReducedEstimate {
    /// The pyramid level expected to pass.
    pub level: usize,
    /// Its prior error, relative RMSE.
    pub error: f64,
    /// Expected seconds, the check included.
    pub seconds: f64,
}

/// The reduced method's expected level and thread-seconds for `lobe` on
/// `output` from `input`: the coarsest level `j` whose prior error
/// `REDUCED_PRIOR (4^j - 1) midpoint` is within `max_error`, costed as
/// its own accurate sums plus the check (the accurate method and levels
/// 1 to `j + 1` on the check lattice); `None` where no level is expected
/// within the target or the lattice is not coarser than the output.
pub fn reduced_estimate(
    input: Grid,
    lobe: Lobe,
    output: Grid,
    bounds: Bounds,
    max_error: f64,
) -> Option<ReducedEstimate> {
    if !check_is_coarser(lobe, bounds, output) {
        return None;
    }
    let grids = Pyramid::level_grids(input);
    let form = Form::of(lobe, bounds);
    let prior = |j: usize| reduced_prior(input, lobe, form, j);
    let level = (1..grids.len())
        .take_while(|&j| prior(j) <= max_error)
        .last()?;
    let check = check_grid(lobe, bounds);
    // One level's map on `grid`, the full input's near cone included.
    let level_seconds = |grid: Grid, level: Grid| {
        let far = accurate_seconds(level, lobe, grid, bounds);
        match form {
            Form::Plain => far,
            Form::Split { share, .. } => {
                let near =
                    |from: Grid| accurate_seconds(from, lobe, grid, Bounds::Tolerance(share));
                far + near(level) + near(input)
            }
        }
    };
    let tried = (level + 1).min(grids.len() - 1);
    let checks: f64 = CHECK_COST_FACTOR
        * (accurate_seconds(input, lobe, check, bounds)
            + (1..=tried)
                .map(|j| level_seconds(check, grids[j]))
                .sum::<f64>());
    Some(ReducedEstimate {
        level,
        error: prior(level),
        seconds: level_seconds(output, grids[level]) + checks,
    })
}

/// The reduced method's prior error at pyramid level `j` of `input` in
/// `form`: [`REDUCED_PRIOR`] `(4^j - 1)` times the midpoint term for the
/// plain form, [`SPLIT_PRIOR`] times the tail's share times the level's
/// texel width over the near cone's radius for the split form.
pub(super) fn reduced_prior(input: Grid, lobe: Lobe, form: Form, j: usize) -> f64 {
    match form {
        Form::Plain => REDUCED_PRIOR * (4f64.powi(j as i32) - 1.0) * midpoint_error(lobe, input),
        Form::Split { share, radius, .. } => {
            SPLIT_PRIOR * share * widest_texel(input) * 2f64.powi(j as i32) / radius
        }
    }
}

/// The widest texel of a grid, radians: `pi / H` (or `2 pi / W`) on an
/// equirect grid, `2 / N` at a cube face's centre.
fn widest_texel(input: Grid) -> f64 {
    match input {
        Grid::Equirect { width, height } => (PI / height as f64).max(2.0 * PI / width as f64),
        Grid::Cube { size } => 2.0 / size as f64,
    }
}

/// The accurate method's expected thread-seconds for one output.
pub(super) fn accurate_seconds(input: Grid, lobe: Lobe, output: Grid, bounds: Bounds) -> f64 {
    let eps = match bounds {
        Bounds::Tolerance(eps) => eps,
        Bounds::Off => 0.0,
    };
    let cone_share = (1.0 - lobe.cutoff_cos(eps)) / 2.0;
    let rate = match weight_path(input, lobe, bounds) {
        WeightPath::Whole => ACCURATE_RATE,
        WeightPath::Series => ACCURATE_SERIES_RATE,
        WeightPath::Real => ACCURATE_REAL_RATE,
        WeightPath::Ggx => ACCURATE_GGX_RATE,
        WeightPath::F64 => ACCURATE_F64_RATE,
    };
    output.len() as f64 * input.len() as f64 * cone_share / rate
}

/// The thread-seconds of a projection of an input on `input` on `bands`
/// bands: `P^2` multiply-adds per texel of an equirect input, per
/// quadrature node of a cube one (plus [`SH_CUBE_NODE_SECONDS`] per node).
pub(super) fn projection_thread_seconds(input: Grid, bands: usize) -> f64 {
    let nodes = input.len() as f64 * cube_nodes(input, bands).pow(2) as f64;
    let coefficients = (bands * bands) as f64;
    match input {
        Grid::Equirect { .. } => nodes * coefficients / SH_PROJECT_RATE,
        Grid::Cube { .. } => nodes * (SH_CUBE_NODE_SECONDS + coefficients / SH_CUBE_PROJECT_RATE),
    }
}
