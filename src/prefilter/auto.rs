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
//!     kernel's measured rate for the lobe's power ([`ACCURATE_RATE`] for
//!     whole exponents, [`ACCURATE_REAL_RATE`] for real ones,
//!     [`ACCURATE_GGX_RATE`]) or, for the lobes the accurate method sums in
//!     `f64` (narrower than a texel, or GGX below roughness ~0.088),
//!     [`ACCURATE_F64_RATE`].
//!   - SH: one projection of the input, shared by every SH output of the
//!     run, `B^2` multiply-adds per input texel on an equirect grid
//!     (separable, [`SH_PROJECT_RATE`]) or per quadrature node on a cube
//!     grid (`n^2` nodes per texel, [`SH_CUBE_PROJECT_RATE`]); then `B^2`
//!     per output texel ([`SH_RECONSTRUCT_RATE`]).
//!
//!   All rates were measured with `cargo bench --bench prefilter` on this
//!   project's two-core machine (see the README).
//! - **The shared projection.** Among the outputs SH may take (within the
//!   target, reconstruction faster than accurate), SH takes them all when
//!   the time they save together exceeds the projection's, and none
//!   otherwise; a projection the run makes anyway (`--sh-coefficients`)
//!   costs nothing.
//! - **Mipmap** is the fastest by far but its error has no useful bound:
//!   `compare study` on the bundled probes measured 13 % to 437 % relative
//!   RMSE (growing with s, see the README), so auto only takes it when the
//!   target is at least [`MIPMAP_MEASURED_WORST`].
//!
//! The accurate method always qualifies.

use super::accurate::sums_in_f64;
use super::kernel::Power;
use super::sh::{cube_nodes, sh_truncation_error};
use super::{Bounds, Lobe, Method, Options};
use crate::envmap::Grid;
use std::f64::consts::PI;

/// Accurate-method lobe evaluations (in the cone) per second and thread
/// for a whole exponent (bench: cmft's chain, s = 513 at 256 from a 256
/// cube, 1.3 G/s; the default chain's s = 2048 and 64 from the 1024 x 512
/// probe, 0.7 and 0.9 G/s).
pub const ACCURATE_RATE: f64 = 1.0e9;
/// The same for a real exponent, `exp2(e log2 c)` (bench: s = 232.9, 106,
/// 48.6 of cmft's chain 0.70 to 0.75 G/s, the default chain's s = 645 and
/// 203 0.55 to 0.58 G/s).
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
/// second and thread on a cube input (bench: a 256 cube at 35 bands, 2 x 2
/// nodes per texel, 1.9e9, in 0.70 s on two threads).
pub const SH_CUBE_PROJECT_RATE: f64 = 1.2e9;
/// SH reconstruction multiply-adds per second and thread (bench: a 256
/// cube at 35 bands, 4.8e8, in about 0.24 s).
pub const SH_RECONSTRUCT_RATE: f64 = 1.0e9;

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

/// The methods for `outputs` (lobe and grid each) from an input on `input`
/// within `max_error`, with `threads` threads; `projection_made` says the
/// run computes the input's SH projection anyway. One choice per output,
/// in order.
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
            })
            .collect();
    }
    let threads = threads.max(1) as f64;
    let bands = options.sh.bands;
    let coefficients = (bands * bands) as f64;
    let projection_s = if projection_made {
        0.0
    } else {
        let nodes = cube_nodes(input, bands).pow(2) as f64;
        let rate = match input {
            Grid::Equirect { .. } => SH_PROJECT_RATE,
            Grid::Cube { .. } => SH_CUBE_PROJECT_RATE,
        };
        input.len() as f64 * nodes * coefficients / (rate * threads)
    };
    struct Estimate {
        accurate_s: f64,
        reconstruct_s: f64,
        sh_error: f64,
        sh_may: bool,
    }
    let estimates: Vec<Estimate> = outputs
        .iter()
        .map(|&(lobe, output)| {
            let accurate_s = accurate_seconds(input, lobe, output, options.bounds) / threads;
            let reconstruct_s =
                output.len() as f64 * coefficients / (SH_RECONSTRUCT_RATE * threads);
            let sh_error = expected_sh_error(lobe, input, bands);
            Estimate {
                accurate_s,
                reconstruct_s,
                sh_error,
                sh_may: sh_error <= max_error && reconstruct_s < accurate_s,
            }
        })
        .collect();
    let (taken, saved) = estimates
        .iter()
        .filter(|e| e.sh_may)
        .fold((0, 0.0), |(n, s), e| {
            (n + 1, s + e.accurate_s - e.reconstruct_s)
        });
    let sh_pays = saved > projection_s;
    let projection_text = if projection_made {
        "the run's own projection".to_string()
    } else if taken > 1 {
        format!(
            "a projection of {} shared by {taken} outputs",
            expected_time(projection_s)
        )
    } else {
        format!("a projection of {}", expected_time(projection_s))
    };
    estimates
        .iter()
        .map(|e| {
            if e.sh_may && sh_pays {
                Choice {
                    method: Method::Sh,
                    why: format!(
                        "sh ({bands} bands): worst-case error {} <= {}, expected {} and {projection_text} against {} accurate",
                        percent(e.sh_error),
                        percent(max_error),
                        expected_time(e.reconstruct_s),
                        expected_time(e.accurate_s)
                    ),
                }
            } else if e.sh_error > max_error {
                Choice {
                    method: Method::Accurate,
                    why: format!(
                        "accurate: sh ({bands} bands) could be off by {} > {}",
                        percent(e.sh_error),
                        percent(max_error)
                    ),
                }
            } else if e.sh_may {
                Choice {
                    method: Method::Accurate,
                    why: format!(
                        "accurate: expected {}; sh would save {} on {taken} output(s), less than {projection_text}",
                        expected_time(e.accurate_s),
                        expected_time(saved)
                    ),
                }
            } else {
                Choice {
                    method: Method::Accurate,
                    why: format!(
                        "accurate: expected {}, faster than sh's {}",
                        expected_time(e.accurate_s),
                        // The projection counts unless other outputs pay it.
                        expected_time(e.reconstruct_s + if sh_pays { 0.0 } else { projection_s })
                    ),
                }
            }
        })
        .collect()
}

/// The accurate method's expected thread-seconds for one output.
fn accurate_seconds(input: Grid, lobe: Lobe, output: Grid, bounds: Bounds) -> f64 {
    let eps = match bounds {
        Bounds::Tolerance(eps) => eps,
        Bounds::Off => 0.0,
    };
    let cone_share = (1.0 - lobe.cutoff_cos(eps)) / 2.0;
    let rate = if sums_in_f64(input, lobe) {
        ACCURATE_F64_RATE
    } else if lobe.ggx_h().is_some() {
        ACCURATE_GGX_RATE
    } else {
        match Power::of(lobe.exponent()) {
            Power::Real(_) => ACCURATE_REAL_RATE,
            _ => ACCURATE_RATE,
        }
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
    fn sh_for_broad_lobes_accurate_for_sharp_ones() {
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
        assert_eq!(
            pick(Lobe::Phong { shininess: 320.0 }, Grid::Cube { size: 256 }),
            Method::Accurate
        );
        let loose = choose(
            input,
            Lobe::Phong { shininess: 320.0 },
            Grid::Cube { size: 256 },
            &options,
            0.2,
            2,
        );
        assert_eq!(loose.method, Method::Sh, "{}", loose.why);
        assert!(loose.why.contains("14."), "{}", loose.why);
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
        let lobe = Lobe::Phong { shininess: 20.0 };
        let output = Grid::Cube { size: 16 };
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
