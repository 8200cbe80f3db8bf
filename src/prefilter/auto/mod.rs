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
//!     [`ACCURATE_SERIES_RATE`](cost::ACCURATE_SERIES_RATE) for real ones on cones the narrow-cone
//!     series takes, [`ACCURATE_REAL_RATE`] for the others,
//!     [`ACCURATE_GGX_RATE`]) or, for the lobes the accurate method sums in
//!     `f64` (narrower than a texel, or GGX below roughness ~0.011, ~0.088
//!     without bounds),
//!     [`ACCURATE_F64_RATE`].
//!   - SH: one projection of the input on `P` bands, shared by every SH
//!     output of the run, `P^2` multiply-adds per input texel on an
//!     equirect grid (separable, [`SH_PROJECT_RATE`]) or per quadrature
//!     node on a cube grid (`n^2` nodes per texel, `n` from the rule for
//!     `P` bands, [`SH_CUBE_PROJECT_RATE`], plus [`SH_CUBE_NODE_SECONDS`](cost::SH_CUBE_NODE_SECONDS)
//!     per node whatever the bands); then `B^2` per output texel
//!     on the output's own `B <= P` bands ([`SH_RECONSTRUCT_RATE`]).
//!
//!   All rates were measured with `cargo bench --bench prefilter` on this
//!   project's two-core machine (see the README).
//! - **The bands.** `--sh-bands` is the most auto may use. Each output's
//!   SH would use the fewest bands `B` whose expected error is within the
//!   target (its reconstruction costs `B^2`, and a window keeps the rule
//!   of `--method sh`, see [`fewest_bands`](cost::fewest_bands)); the projection on `P` bands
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
//!   `j` whose prior error, [`REDUCED_PRIOR`](cost::REDUCED_PRIOR) `(4^j - 1)` times the
//!   midpoint term, is within the target, where its check lattice is
//!   coarser than the output; priced as the level's accurate sums onto
//!   the output plus the check (the accurate method and levels 1 to `j +
//!   1` on the lattice, at [`CHECK_COST_FACTOR`](cost::CHECK_COST_FACTOR) times the rate model).
//!   In the split form (GGX's heavy tail, `reduced.rs`) the prior is
//!   [`SPLIT_PRIOR`](cost::SPLIT_PRIOR) times the tail's share times the
//!   level's texel width over the near cone's radius, fitted on a sweep
//!   of 40 chains, and the cost adds the two near-cone sums.
//!   Without SH, each output takes the faster of accurate and reduced.
//!   The method then measures its error before it uses a level, so a
//!   wrong prior costs the check, never accuracy.
//! - **Mipmap** is the fastest by far but its error has no useful bound:
//!   `compare study` on the bundled probes measured 13 % to 437 % relative
//!   RMSE (growing with s, see the README), so auto only takes it when the
//!   target is at least [`MIPMAP_MEASURED_WORST`].
//!
//! The accurate method always qualifies.
//!
//! The files: `cost.rs` the expected errors and times (the measured rates
//! and the models built on them); `plan.rs` the choice over a run's
//! outputs and the `why` line each gets; this file the public entry points.

mod cost;
mod plan;

pub use cost::{
    expected_sh_error, midpoint_error, ACCURATE_F64_RATE, ACCURATE_GGX_RATE, ACCURATE_RATE,
    ACCURATE_REAL_RATE, MIPMAP_MEASURED_WORST, SH_CUBE_PROJECT_RATE, SH_PROJECT_RATE,
    SH_RECONSTRUCT_RATE,
};

use super::{Lobe, Method, Options};
use crate::envmap::Grid;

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
    plan::plan(input, outputs, options, max_error, threads, projection_made)
}

/// The accurate method's expected thread-seconds for one output of `lobe`
/// on `output` from an input on `input` (the expected time above): what
/// `compare study --shard` balances its shards by.
pub fn accurate_expected_seconds(
    input: Grid,
    lobe: Lobe,
    output: Grid,
    bounds: super::Bounds,
) -> f64 {
    cost::accurate_seconds(input, lobe, output, bounds)
}

#[cfg(test)]
mod tests;
