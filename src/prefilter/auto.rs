//! `Method::Auto`: per output, the fastest method expected to stay within
//! an error target (relative RMSE against the accurate method), chosen for
//! all the outputs of a run together ([`plan`]) because they share one SH
//! projection.
//!
//! The rule, and where its numbers come from:
//!
//! - **Expected error.** Accurate: 0 (it is the reference; its bounds cost
//!   at most about `2 eps max(L)`). SH with `B` bands against accurate, the
//!   sum of two terms ([`expected_sh_error`]):
//!   - the truncation error of the lobe's series for a point light,
//!     [`sh_truncation_error`], `sqrt(sum_{l >= B} (2l+1) rho_l^2 / sum_l
//!     (2l+1) rho_l^2)`. A non-negative map's band powers never exceed a
//!     point light's of the same total (`sum_m |L_lm|^2 <= (2l+1)
//!     L_00^2`);
//!   - the accurate method's own midpoint rule ([`midpoint_error`]): SH
//!     projects each texel exactly, accurate samples the lobe at texel
//!     centres, and a texel of width `h` is off by `h^2 / 24` times the
//!     lobe's Laplacian there. For a point light that is `h^2 / 24
//!     sqrt(integral (Lap k)^2 / integral k^2)` relative
//!     ([`Lobe::laplacian_ratio`]), `sqrt(2) s h^2 / 24` for Phong, with `h`
//!     the input's widest texel (`pi / H` on equirect maps, `2 / N` at a
//!     cube face's centre).
//!
//!   Measured SH against accurate (35 bands, 256 x 128 inputs, 64 x 32
//!   outputs, `tests/sh_method`) beside the two terms: the hard-sun probe
//!   rooitou_park 0.036 % at s = 10 (midpoint term 0.037 %, truncation 0),
//!   0.170 % at s = 50 (0.18 %, 0), 0.386 % at s = 100 (0.36 % + 0.20 %);
//!   the bundled studio 0.300 % at s = 100. Without the midpoint term the
//!   prediction (0.20 %) fell below both at s = 100; the sum stays above
//!   every case measured, probes without a sun 10 to 100 times below it.
//! - **Expected time**, seconds on `threads` threads:
//!   - Accurate: the texels in the lobe's cone, output texels x input
//!     texels x the cone's share of the sphere `(1 - cmin) / 2`, at the
//!     kernel's measured rate for the path its weights take
//!     (`accurate::weight_path`: [`ACCURATE_RATE`] for whole exponents,
//!     [`ACCURATE_SERIES_RATE`] for real ones on cones the narrow-cone
//!     series takes, [`ACCURATE_REAL_RATE`] for the others,
//!     [`ACCURATE_GGX_RATE`]) or, for the lobes the accurate method sums in
//!     `f64` (narrower than a texel, or GGX below roughness ~0.011, ~0.088
//!     without bounds),
//!     [`ACCURATE_F64_RATE`].
//!   - SH: one projection of the input on `P` bands, shared by every SH
//!     output of the run, `P^2` multiply-adds per input texel on an
//!     equirect grid (separable, [`SH_PROJECT_RATE`]) or per quadrature
//!     node on a cube grid (`n^2` nodes per texel, `n` from the rule for
//!     `P` bands, [`SH_CUBE_PROJECT_RATE`], plus [`SH_CUBE_NODE_SECONDS`]
//!     per node whatever the bands); then `B^2` per output texel
//!     on the output's own `B <= P` bands ([`SH_RECONSTRUCT_RATE`]).
//!
//!   All rates were measured with `cargo bench --bench prefilter` on this
//!   project's two-core machine (see the README).
//! - **The bands.** `--sh-bands` is the most auto may use. Each output's
//!   SH would use the fewest bands `B` whose expected error is within the
//!   target (its reconstruction costs `B^2`, and a window keeps the rule
//!   of `--method sh`, see [`fewest_bands`]); the projection on `P` bands
//!   holds every `B <= P` as its first `B^2` coefficients
//!   ([`super::ShCoefficients::prefix`]).
//! - **The shared projection.** Auto tries every `P` from 1 to
//!   `--sh-bands`, and no projection at all: with a projection on `P`,
//!   each output takes the faster of accurate and (when `P` holds its
//!   `B`) SH's reconstruction, and the run costs the projection plus
//!   those; the least expected total wins, ties to fewer bands (no
//!   projection the fewest). A projection the run makes anyway
//!   (`--sh-coefficients`) is on `--sh-bands` and costs nothing; the
//!   outputs still reconstruct on their own `B`.
//! - **Reduced** (`reduced.rs`): planned at the coarsest pyramid level
//!   `j` whose prior error, [`REDUCED_PRIOR`] `(4^j - 1)` times the
//!   midpoint term, is within the target, where its check lattice is
//!   coarser than the output; priced as the level's accurate sums onto
//!   the output plus the check (the accurate method and levels 1 to `j +
//!   1` on the lattice, at [`CHECK_COST_FACTOR`] times the rate model).
//!   Without SH, each output takes the faster of accurate and reduced.
//!   The method then measures its error before it uses a level, so a
//!   wrong prior costs the check, never accuracy.
//! - **Mipmap** is the fastest by far but its error has no useful bound:
//!   `compare study` on the bundled probes measured 13 % to 437 % relative
//!   RMSE (growing with s, see the README), so auto only takes it when the
//!   target is at least [`MIPMAP_MEASURED_WORST`].
//!
//! The accurate method always qualifies.

use super::accurate::{weight_path, WeightPath};
use super::reduced::{check_grid, check_is_coarser};
use super::sh::{cube_nodes, sh_truncation_error, sh_truncation_errors, WINDOW_MIN_TRUNCATION};
use super::{Bounds, Lobe, Method, Options, ShOptions, ShWindow};
use crate::envmap::{Grid, Pyramid};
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

/// What auto chose for one output, and why.
#[derive(Clone, Debug, PartialEq)]
pub struct Choice {
    /// The method to run.
    pub method: Method,
    /// One line for the manifest: the expected errors and times compared.
    pub why: String,
    /// Under [`Method::Sh`], the band counts it uses; `None` otherwise.
    pub sh: Option<ShBands>,
}

/// The band counts of an SH choice.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ShBands {
    /// The bands the output is reconstructed on: the fewest within the
    /// target.
    pub bands: usize,
    /// The bands of the run's one projection, `>= bands`: the output uses
    /// its first `bands^2` coefficients ([`super::ShCoefficients::prefix`]).
    pub projection: usize,
}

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
    let h = match input {
        Grid::Equirect { width, height } => (PI / height as f64).max(2.0 * PI / width as f64),
        Grid::Cube { size } => 2.0 / size as f64,
    };
    h * h / 24.0 * lobe.laplacian_ratio().sqrt()
}

/// The method for `lobe` on `output` from an input on `input`, within
/// `max_error` relative RMSE, with `threads` worker threads: [`plan`] for
/// one output, whose projection is its own.
pub fn choose(
    input: Grid,
    lobe: Lobe,
    output: Grid,
    options: &Options,
    max_error: f64,
    threads: usize,
) -> Choice {
    plan(input, &[(lobe, output)], options, max_error, threads, false)
        .pop()
        .expect("one output, one choice")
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
fn fewest_bands(lobe: Lobe, input: Grid, sh: &ShOptions, max_error: f64) -> (Option<usize>, f64) {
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

/// The methods for `outputs` (lobe and grid each) from an input on `input`
/// within `max_error`, with `threads` threads; `projection_made` says the
/// run computes the input's SH projection on `options.sh.bands` anyway.
/// One choice per output, in order.
///
/// Each output's SH would use the fewest bands within the target (under
/// a window, among the counts that keep its rule); the run's projection
/// is made on some `P` of at most `options.sh.bands` bands and serves
/// every SH output of `P` bands or fewer. Over every `P` (and no projection at all), auto takes the least
/// expected total time: the projection's, plus per output the faster of
/// accurate and (if `P` holds its bands) SH's reconstruction. Ties go to
/// fewer bands. A projection the run makes anyway is on
/// `options.sh.bands` and free.
pub fn plan(
    input: Grid,
    outputs: &[(Lobe, Grid)],
    options: &Options,
    max_error: f64,
    threads: usize,
    projection_made: bool,
) -> Vec<Choice> {
    let percent = |x: f64| format!("{:.3} %", 100.0 * x);
    if max_error >= MIPMAP_MEASURED_WORST {
        let why = format!(
            "mipmap: the target {} allows its worst measured error {}",
            percent(max_error),
            percent(MIPMAP_MEASURED_WORST)
        );
        return outputs
            .iter()
            .map(|_| Choice {
                method: Method::Mipmap,
                why: why.clone(),
                sh: None,
            })
            .collect();
    }
    let threads = threads.max(1) as f64;
    let most = options.sh.bands;
    let projection_s = |bands: usize| {
        if projection_made {
            return 0.0;
        }
        let nodes = input.len() as f64 * cube_nodes(input, bands).pow(2) as f64;
        let coefficients = (bands * bands) as f64;
        let thread_seconds = match input {
            Grid::Equirect { .. } => nodes * coefficients / SH_PROJECT_RATE,
            Grid::Cube { .. } => {
                nodes * (SH_CUBE_NODE_SECONDS + coefficients / SH_CUBE_PROJECT_RATE)
            }
        };
        thread_seconds / threads
    };
    let estimates: Vec<Estimate> = outputs
        .iter()
        .map(|&(lobe, output)| {
            let (bands, sh_error) = fewest_bands(lobe, input, &options.sh, max_error);
            let coefficients = bands.map_or(0, |b| b * b) as f64;
            let accurate_s = accurate_seconds(input, lobe, output, options.bounds) / threads;
            let reduced = reduced_estimate(input, lobe, output, options.bounds, max_error)
                .map(|r| ReducedEstimate {
                    seconds: r.seconds / threads,
                    ..r
                })
                .filter(|r| r.seconds < accurate_s);
            Estimate {
                accurate_s,
                reduced,
                bands,
                sh_error,
                reconstruct_s: output.len() as f64 * coefficients / (SH_RECONSTRUCT_RATE * threads),
            }
        })
        .collect();
    // The run with a projection on `bands` bands.
    let assign = |bands: usize| {
        let mut run = Assignment {
            bands,
            projection_s: projection_s(bands),
            total_s: 0.0,
            taken: 0,
            saved_s: 0.0,
        };
        for e in &estimates {
            if e.takes_sh(bands) {
                run.taken += 1;
                run.saved_s += e.direct_s() - e.reconstruct_s;
                run.total_s += e.reconstruct_s;
            } else {
                run.total_s += e.direct_s();
            }
        }
        run.total_s += run.projection_s;
        run
    };
    let candidates: Vec<usize> = if projection_made {
        vec![most]
    } else {
        (1..=most).collect()
    };
    // The fastest run whose projection has at least `least` bands and
    // serves some output (ascending, so ties keep the fewer bands).
    let best_from = |least: usize| {
        candidates
            .iter()
            .filter(|&&bands| bands >= least)
            .map(|&bands| assign(bands))
            .filter(|run| run.taken > 0)
            .fold(None, |best: Option<Assignment>, run| match best {
                Some(b) if b.total_s <= run.total_s => Some(b),
                _ => Some(run),
            })
    };
    let all_direct_s: f64 = estimates.iter().map(|e| e.direct_s()).sum();
    let chosen = best_from(1).filter(|run| run.total_s < all_direct_s);
    let projection_text = |run: &Assignment| {
        if projection_made {
            format!("the run's own projection ({most} bands)")
        } else if run.taken > 1 {
            format!(
                "a projection on {} bands of {} shared by {} outputs",
                run.bands,
                expected_time(run.projection_s),
                run.taken
            )
        } else {
            format!(
                "a projection on {} bands of {}",
                run.bands,
                expected_time(run.projection_s)
            )
        }
    };
    estimates
        .iter()
        .map(|e| {
            // Not SH: the faster of accurate and reduced, `why` saying why
            // not SH after the method's name.
            let accurate = |why: String| match e.reduced {
                Some(r) => Choice {
                    method: Method::Reduced,
                    why: format!(
                        "reduced: expected {} against accurate's {} (level {} predicted {} <= {}); {why}",
                        expected_time(r.seconds),
                        expected_time(e.accurate_s),
                        r.level,
                        percent(r.error),
                        percent(max_error)
                    ),
                    sh: None,
                },
                None => Choice {
                    method: Method::Accurate,
                    why: format!("accurate: {why}"),
                    sh: None,
                },
            };
            let Some(bands) = e.bands else {
                return accurate(format!(
                    "sh ({most} bands) could be off by {} > {}",
                    percent(e.sh_error),
                    percent(max_error)
                ));
            };
            match chosen {
                Some(run) if e.takes_sh(run.bands) => Choice {
                    method: Method::Sh,
                    why: format!(
                        "sh ({bands} bands): worst-case error {} <= {}, expected {} and {} against {} {}",
                        percent(e.sh_error),
                        percent(max_error),
                        expected_time(e.reconstruct_s),
                        projection_text(&run),
                        expected_time(e.direct_s()),
                        e.direct_name()
                    ),
                    sh: Some(ShBands {
                        bands,
                        projection: run.bands,
                    }),
                },
                _ if e.reconstruct_s >= e.direct_s() => {
                    // The projection counts unless the plan's serves it.
                    let projection = match chosen {
                        Some(run) if run.bands >= bands => 0.0,
                        _ => projection_s(bands),
                    };
                    accurate(format!(
                        "expected {}, faster than sh's {} on {bands} bands",
                        expected_time(e.direct_s()),
                        expected_time(e.reconstruct_s + projection)
                    ))
                }
                _ => {
                    // SH would serve this output with a projection on
                    // `bands` or more; the best such run is slower.
                    let alternative = best_from(bands).expect("this output takes sh there");
                    match chosen {
                        None => accurate(format!(
                            "expected {}; sh ({bands} bands) would save {} on {} output(s), less than {}",
                            expected_time(e.direct_s()),
                            expected_time(alternative.saved_s),
                            alternative.taken,
                            projection_text(&alternative)
                        )),
                        Some(run) => accurate(format!(
                            "expected {}; sh needs {bands} bands, and projecting {} instead of {} would add {} to the run",
                            expected_time(e.direct_s()),
                            alternative.bands,
                            run.bands,
                            expected_time(alternative.total_s - run.total_s)
                        )),
                    }
                }
            }
        })
        .collect()
}

/// One output's expected seconds (on the run's threads) and SH's bands.
struct Estimate {
    accurate_s: f64,
    /// The reduced method, where it is expected faster than accurate.
    reduced: Option<ReducedEstimate>,
    /// The fewest bands within the target ([`fewest_bands`]).
    bands: Option<usize>,
    /// SH's expected error on those bands (on `options.sh.bands` if none).
    sh_error: f64,
    /// SH's reconstruction on those bands.
    reconstruct_s: f64,
}

impl Estimate {
    /// The expected seconds without SH: the faster of accurate and
    /// reduced.
    fn direct_s(&self) -> f64 {
        self.reduced.map_or(self.accurate_s, |r| r.seconds)
    }

    /// The method [`Estimate::direct_s`] is of.
    fn direct_name(&self) -> &'static str {
        if self.reduced.is_some() {
            "reduced"
        } else {
            "accurate"
        }
    }

    /// Whether the output goes to SH when the projection has `bands`
    /// bands: they hold it within the target and its reconstruction is
    /// faster than accurate (or reduced).
    fn takes_sh(&self, bands: usize) -> bool {
        self.bands.is_some_and(|b| b <= bands) && self.reconstruct_s < self.direct_s()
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
    if !check_is_coarser(lobe, output) {
        return None;
    }
    let grids = Pyramid::level_grids(input);
    let midpoint = midpoint_error(lobe, input);
    let prior = |j: usize| REDUCED_PRIOR * (4f64.powi(j as i32) - 1.0) * midpoint;
    let level = (1..grids.len())
        .take_while(|&j| prior(j) <= max_error)
        .last()?;
    let check = check_grid(lobe);
    let tried = (level + 1).min(grids.len() - 1);
    let checks: f64 = std::iter::once(input)
        .chain((1..=tried).map(|j| grids[j]))
        .map(|grid| CHECK_COST_FACTOR * accurate_seconds(grid, lobe, check, bounds))
        .sum();
    Some(ReducedEstimate {
        level,
        error: prior(level),
        seconds: accurate_seconds(grids[level], lobe, output, bounds) + checks,
    })
}

/// A run with its projection on `bands` bands, every output on the faster
/// of accurate and SH.
#[derive(Clone, Copy)]
struct Assignment {
    bands: usize,
    projection_s: f64,
    /// Expected seconds of the whole run.
    total_s: f64,
    /// Outputs on SH.
    taken: usize,
    /// What they save against accurate, the projection not counted.
    saved_s: f64,
}

/// The accurate method's expected thread-seconds for one output.
fn accurate_seconds(input: Grid, lobe: Lobe, output: Grid, bounds: Bounds) -> f64 {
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

/// An expected time for a `why`: two significant digits, in ms below
/// 0.1 s. Two times then print alike only when they agree to two digits;
/// a fixed two decimals showed 31 ms and 34 ms both as "0.03 s".
fn expected_time(seconds: f64) -> String {
    if two_digits(seconds) < 0.1 {
        format!("{} ms", two_digits_text(seconds * 1e3))
    } else {
        format!("{} s", two_digits_text(seconds))
    }
}

/// `x` rounded to two significant digits.
fn two_digits(x: f64) -> f64 {
    if !(x.is_finite() && x > 0.0) {
        return x;
    }
    let scale = 10f64.powi(1 - x.log10().floor() as i32);
    (x * scale).round() / scale
}

/// `x` to two significant digits, with the decimals that takes (`0.031`,
/// `3.1`, `31`, `310`).
fn two_digits_text(x: f64) -> String {
    let rounded = two_digits(x);
    if !(rounded.is_finite() && rounded > 0.0) {
        return format!("{rounded}");
    }
    // From the rounded value: 99.6 rounds to 100, which needs no decimal.
    let decimals = (1 - rounded.log10().floor() as i32).max(0) as usize;
    format!("{rounded:.decimals$}")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sh_for_broad_lobes_reduced_or_accurate_for_sharp_ones() {
        let input = Grid::equirect(512);
        let options = Options::default();
        let pick = |lobe, out| choose(input, lobe, out, &options, 0.01, 2).method;
        // THEORY: 35 bands are within 1 % up to about s = 150 and 4.7 % off
        // at s = 200.
        assert_eq!(pick(Lobe::Irradiance, Grid::equirect(32)), Method::Sh);
        assert_eq!(
            pick(Lobe::Phong { shininess: 10.0 }, Grid::Cube { size: 128 }),
            Method::Sh
        );
        assert_eq!(
            pick(Lobe::Phong { shininess: 100.0 }, Grid::Cube { size: 256 }),
            Method::Sh
        );
        // SH cannot hold s = 320; the reduced method is expected to, for
        // less than accurate, on a 256 cube (its check lattice is 29 a
        // side); on a 16 cube the lattice would be finer than the output.
        let sharp = choose(
            input,
            Lobe::Phong { shininess: 320.0 },
            Grid::Cube { size: 256 },
            &options,
            0.01,
            2,
        );
        assert_eq!(sharp.method, Method::Reduced, "{}", sharp.why);
        assert!(sharp.why.contains("sh (35 bands) could be off by 14.851 %"));
        assert_eq!(
            pick(Lobe::Phong { shininess: 320.0 }, Grid::Cube { size: 16 }),
            Method::Accurate
        );
        // SH on its own output takes the fewest bands within the target,
        // and projects on no more: s = 100 within 1 % on a 256 cube.
        let lobe = Lobe::Phong { shininess: 100.0 };
        let loose = choose(input, lobe, Grid::Cube { size: 256 }, &options, 0.01, 2);
        assert_eq!(loose.method, Method::Sh, "{}", loose.why);
        let fewest = (1..=35)
            .find(|&b| expected_sh_error(lobe, input, b) <= 0.01)
            .unwrap();
        assert!(fewest < 35, "{fewest}");
        assert_eq!(
            loose.sh,
            Some(ShBands {
                bands: fewest,
                projection: fewest
            })
        );
        let error = expected_sh_error(lobe, input, fewest);
        assert!(error > expected_sh_error(lobe, input, 35), "{error}");
        let named = format!(
            "sh ({fewest} bands): worst-case error {:.3} %",
            100.0 * error
        );
        assert!(loose.why.starts_with(&named), "{}", loose.why);
        let anything = choose(
            input,
            Lobe::Phong { shininess: 80.0 },
            Grid::equirect(64),
            &options,
            5.0,
            2,
        );
        assert_eq!(anything.method, Method::Mipmap);
    }

    #[test]
    fn the_midpoint_term_is_the_papers_leading_term() {
        // On paper, for c^s near its peak (a 2D Gaussian of variance 1 / s):
        // Lap k = (s^2 r^2 - 2 s) k, and integral (x - 2)^2 e^-x dx = 2
        // gives sqrt(2) s h^2 / 24; 256 x 128 texels are h = pi / 128 wide.
        let h = PI / 128.0;
        for s in [100.0, 1000.0] {
            let want = 2f64.sqrt() * s * h * h / 24.0;
            let got = midpoint_error(Lobe::Phong { shininess: s }, Grid::equirect(128));
            assert!((got / want - 1.0).abs() < 0.01, "s = {s}: {got} vs {want}");
        }
        // A cube face's centre texel is 2 / N wide.
        let cube = midpoint_error(Lobe::Phong { shininess: 100.0 }, Grid::Cube { size: 64 });
        let want = 2f64.sqrt() * 100.0 * (2.0f64 / 64.0).powi(2) / 24.0;
        assert!((cube / want - 1.0).abs() < 0.01, "{cube} vs {want}");
        // It adds to the truncation: at s = 100 from 256 x 128 the sum is
        // 0.20 % + 0.36 %.
        let lobe = Lobe::Phong { shininess: 100.0 };
        let sum = expected_sh_error(lobe, Grid::equirect(128), 35);
        assert!((sum - 0.0020 - 0.00357).abs() < 1e-4, "{sum}");
    }

    #[test]
    fn sh_outputs_share_one_projection() {
        // A 256 cube's 35-band projection is the dearest part of SH (2 x 2
        // nodes per texel). For a lobe whose accurate run costs less than
        // the projection but more than its reconstruction, one output
        // alone goes to accurate, and enough of them together go to SH,
        // as does one whose run makes the projection anyway.
        let input = Grid::Cube { size: 256 };
        let options = Options::default();
        // On an 8 cube, finer than none of its check lattices, the reduced
        // method does not compete.
        let lobe = Lobe::Phong { shininess: 20.0 };
        let output = Grid::Cube { size: 8 };
        let alone = choose(input, lobe, output, &options, 0.01, 2);
        assert_eq!(alone.method, Method::Accurate, "{}", alone.why);
        assert!(
            alone.why.contains("less than a projection"),
            "{}",
            alone.why
        );
        let free = plan(input, &[(lobe, output)], &options, 0.01, 2, true);
        assert_eq!(free[0].method, Method::Sh, "{}", free[0].why);
        // The smallest number of such outputs that pays for the projection.
        let many = (1..200)
            .find(|&n| {
                let outputs = vec![(lobe, output); n];
                let choices = plan(input, &outputs, &options, 0.01, 2, false);
                let methods: Vec<Method> = choices.iter().map(|c| c.method).collect();
                // All or none: they share the projection.
                assert!(methods.iter().all(|&m| m == methods[0]), "{n}: {methods:?}");
                methods[0] == Method::Sh
            })
            .expect("some number of outputs pays for the projection");
        assert!(many > 1, "{many}");
        // An output SH cannot hold stays accurate in the same plan.
        let sharp = (Lobe::Phong { shininess: 500.0 }, output);
        let mut outputs = vec![(lobe, output); many];
        outputs.push(sharp);
        let choices = plan(input, &outputs, &options, 0.01, 2, false);
        assert_eq!(choices[0].method, Method::Sh);
        assert_eq!(choices[many].method, Method::Accurate);
    }

    /// cmft's chain job (issue 12, the bench's): a 256 cube in, level `m`
    /// of 8 at side `256 >> m` with Phong `s + 1` of the gloss ladder,
    /// `s = 2^(8 (1 - m / 7) + 1)`: 513, 232.9, 106.0, 48.6, 22.5, 10.8,
    /// 5.4, 3 (real exponents but the first and last, which the accurate
    /// kernel runs at different rates).
    fn cmft_chain() -> Vec<(Lobe, Grid)> {
        (0..8)
            .map(|m| {
                let s = (8.0 * (1.0 - m as f64 / 7.0) + 1.0).exp2();
                (
                    Lobe::Phong { shininess: s + 1.0 },
                    Grid::Cube { size: 256 >> m },
                )
            })
            .collect()
    }

    /// One output's expected thread-seconds by each method, from the
    /// module's rates but by the test's own arithmetic, and SH's fewest
    /// bands within `target` up to `most` by a direct loop over
    /// [`expected_sh_error`].
    struct Costs {
        /// Without SH: the faster of accurate and the reduced method's
        /// estimate.
        accurate: f64,
        fewest: Option<usize>,
        output_texels: f64,
    }

    fn costs(input: Grid, outputs: &[(Lobe, Grid)], most: usize, target: f64) -> Vec<Costs> {
        outputs
            .iter()
            .map(|&(lobe, output)| Costs {
                accurate: {
                    let bounds = Options::default().bounds;
                    let accurate = accurate_seconds(input, lobe, output, bounds);
                    reduced_estimate(input, lobe, output, bounds, target)
                        .map_or(accurate, |r| r.seconds.min(accurate))
                },
                fewest: (1..=most).find(|&b| expected_sh_error(lobe, input, b) <= target),
                output_texels: output.len() as f64,
            })
            .collect()
    }

    fn reconstruction(c: &Costs, bands: usize) -> f64 {
        c.output_texels * (bands * bands) as f64 / SH_RECONSTRUCT_RATE
    }

    /// A 256 cube's projection on `bands` bands, in thread-seconds.
    fn cube_projection(bands: usize) -> f64 {
        let input = Grid::Cube { size: 256 };
        let nodes = (input.len() * cube_nodes(input, bands).pow(2)) as f64;
        nodes * (SH_CUBE_NODE_SECONDS + (bands * bands) as f64 / SH_CUBE_PROJECT_RATE)
    }

    /// The run's expected thread-seconds: SH on `on_sh` outputs (with
    /// each one's fewest bands) from a projection on `projection` bands,
    /// accurate for the rest.
    fn run_seconds(costs: &[Costs], on_sh: &[bool], projection: usize) -> f64 {
        let mut total = 0.0;
        for (c, &sh) in costs.iter().zip(on_sh) {
            total += if sh {
                let bands = c.fewest.expect("sh holds it");
                assert!(bands <= projection);
                reconstruction(c, bands)
            } else {
                c.accurate
            };
        }
        if on_sh.iter().any(|&sh| sh) {
            total += cube_projection(projection);
        }
        total
    }

    #[test]
    fn cmft_chain_projects_fewer_bands_for_its_broad_levels() {
        let input = Grid::Cube { size: 256 };
        let outputs = cmft_chain();
        let options = Options::default();
        let target = 0.01;
        let choices = plan(input, &outputs, &options, target, 2, false);
        let whys: Vec<&str> = choices.iter().map(|c| c.why.as_str()).collect();
        let costs = costs(input, &outputs, 35, target);
        // The sharp levels stay off SH (it is off by 30 % and 7 %) and go
        // to the reduced method, the broadest go to SH; which of the
        // levels between go where follows the rates, and the search below
        // checks that no other split does better.
        let methods: Vec<Method> = choices.iter().map(|c| c.method).collect();
        assert_eq!(methods[..2], [Method::Reduced; 2], "{whys:#?}");
        assert_eq!(methods[7], Method::Sh, "{whys:#?}");
        let first_sh = methods.iter().position(|&m| m == Method::Sh).unwrap();
        assert!(
            methods[first_sh..].iter().all(|&m| m == Method::Sh),
            "{whys:#?}"
        );
        // One projection, on fewer than 35 bands and no more than the SH
        // levels need; each of them on its fewest bands within 1 %.
        let projection = choices[first_sh].sh.unwrap().projection;
        assert!(projection < 35, "{whys:#?}");
        let mut most_needed = 0;
        for ((choice, c), (lobe, _)) in choices.iter().zip(&costs).zip(&outputs) {
            let Some(sh) = choice.sh else {
                assert_ne!(choice.method, Method::Sh);
                continue;
            };
            assert_eq!(choice.method, Method::Sh);
            assert_eq!(sh.projection, projection);
            assert_eq!(Some(sh.bands), c.fewest, "{lobe:?}: {}", choice.why);
            assert!(choice.why.starts_with(&format!("sh ({} bands)", sh.bands)));
            most_needed = most_needed.max(sh.bands);
        }
        assert_eq!(projection, most_needed);
        let taken = methods.iter().filter(|&&m| m == Method::Sh).count();
        assert!(
            choices[first_sh].why.contains(&format!(
                "a projection on {projection} bands of {} shared by {taken} outputs",
                expected_time(cube_projection(projection) / 2.0)
            )),
            "{}",
            choices[first_sh].why
        );
        // The plan's expected time against the old rule's: a projection on
        // all 35 bands, taken by every output within the target whose
        // reconstruction beats accurate if they save more than it costs,
        // by none otherwise.
        let on_sh: Vec<bool> = choices.iter().map(|c| c.method == Method::Sh).collect();
        let planned = run_seconds(&costs, &on_sh, projection);
        let old_takers: Vec<bool> = costs
            .iter()
            // Within the target on 35 bands: some count up to 35 is.
            .map(|c| c.fewest.is_some() && reconstruction(c, 35) < c.accurate)
            .collect();
        let saved: f64 = costs
            .iter()
            .zip(&old_takers)
            .filter(|(_, &t)| t)
            .map(|(c, _)| c.accurate - reconstruction(c, 35))
            .sum();
        let all_accurate: f64 = costs.iter().map(|c| c.accurate).sum();
        let old = if saved > cube_projection(35) {
            // At 35 bands every taker reconstructs on all of them.
            all_accurate - saved + cube_projection(35)
        } else {
            all_accurate
        };
        eprintln!("cmft chain: planned {planned:.3} thread-s, fixed 35 bands {old:.3}, all accurate {all_accurate:.3}");
        assert!(planned < old, "{planned} vs {old}");
        // And no assignment does better: every subset of the levels on SH
        // with every projection that holds them.
        let n = outputs.len();
        for subset in 0u32..1 << n {
            let on: Vec<bool> = (0..n).map(|i| subset & (1 << i) != 0).collect();
            let fits = |i: usize| costs[i].fewest.is_some();
            if (0..n).any(|i| on[i] && !fits(i)) {
                continue;
            }
            let least = (0..n)
                .filter(|&i| on[i])
                .map(|i| costs[i].fewest.unwrap())
                .max()
                .unwrap_or(1);
            for p in least..=35 {
                let other = run_seconds(&costs, &on, p);
                assert!(
                    planned <= other * (1.0 + 1e-12),
                    "{on:?} on {p} bands: {other} < {planned}"
                );
            }
        }
    }

    #[test]
    fn a_window_keeps_its_rule_on_fewer_bands() {
        // A window applies where the series of `--sh-bands` misses more
        // than 1 % of the lobe (s = 320 at 35 bands misses 14.8 %): such a
        // lobe keeps all 35 bands and the window, as under --method sh.
        // The others take no fewer bands than keep the window off (the
        // estimate is the plain series'); without a window, fewer still.
        let input = Grid::equirect(512);
        let none = Options::default();
        let hann = Options {
            sh: ShOptions {
                window: ShWindow::Hann,
                ..ShOptions::default()
            },
            ..Options::default()
        };
        // The bands SH would take (whether SH or the reduced method is the
        // faster here: the reduced method is for s = 320 at 20 %).
        let bands = |options: &Options, lobe: Lobe, target: f64| {
            fewest_bands(lobe, input, &options.sh, target)
                .0
                .expect("within the target")
        };
        let sharp = Lobe::Phong { shininess: 320.0 };
        assert!(hann.sh.window_applies(sharp));
        assert_eq!(bands(&hann, sharp, 0.2), 35);
        assert!(bands(&none, sharp, 0.2) < 35);
        // s = 48.6 within 5 %: the window's rule needs truncation <= 1 %.
        let broad = Lobe::Phong { shininess: 48.6 };
        assert!(!hann.sh.window_applies(broad));
        let windowed = bands(&hann, broad, 0.05);
        let kept_off = (1..=35)
            .find(|&b| sh_truncation_error(broad, b) <= WINDOW_MIN_TRUNCATION)
            .unwrap();
        assert_eq!(windowed, kept_off);
        let at = ShOptions {
            bands: windowed,
            ..hann.sh
        };
        assert!(!at.window_applies(broad));
        let plain = bands(&none, broad, 0.05);
        assert!(plain < windowed, "{plain} {windowed}");
        assert!(ShOptions {
            bands: plain,
            ..hann.sh
        }
        .window_applies(broad));
    }

    #[test]
    fn expected_times_print_to_two_significant_digits() {
        let cases = [
            (0.0314, "31 ms"),
            (0.0336, "34 ms"),
            (0.00126, "1.3 ms"),
            (3.1e-6, "0.0031 ms"),
            (0.0994, "99 ms"),
            // Rounds to 0.10 s: seconds, not "100 ms".
            (0.0996, "0.10 s"),
            (0.314, "0.31 s"),
            (1.49, "1.5 s"),
            (12.3, "12 s"),
            (1234.0, "1200 s"),
            (0.0, "0 ms"),
        ];
        for (seconds, text) in cases {
            assert_eq!(expected_time(seconds), text, "{seconds} s");
        }
    }
}
