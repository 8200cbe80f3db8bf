//! `Method::Auto`: per output, the fastest method expected to stay within
//! an error target (relative RMSE against the accurate method).
//!
//! The rule, and where its numbers come from:
//!
//! - **Expected error.** Accurate: 0 (it is the reference; its bounds cost
//!   at most about `2 eps max(L)`). SH with `B` bands: the truncation error
//!   of the lobe's series for a point light,
//!   [`sh_truncation_error`], `sqrt(sum_{l >= B} (2l+1) rho_l^2 / sum_l
//!   (2l+1) rho_l^2)`. A non-negative map's band powers never exceed a point
//!   light's of the same total (`sum_m |L_lm|^2 <= (2l+1) L_00^2`), and the
//!   hard-sun probe `rooitou_park` comes closest: measured 0.191 % at
//!   s = 100 and 14.1 % at s = 320 against the prediction's 0.20 % and
//!   14.8 %, while probes without a sun stay 10 to 100 times below it. So
//!   the prediction is the error of the worst case, not a guess.
//! - **Expected time.** Accurate: the texels in the lobe's cone, output
//!   texels x input texels x the cone's share of the sphere
//!   `(1 - cmin) / 2`, at [`ACCURATE_RATE`] evaluations per second and
//!   thread. SH: projection and reconstruction, `B^2` multiply-adds per
//!   input and per output texel, at [`SH_PROJECT_RATE`] and
//!   [`SH_RECONSTRUCT_RATE`] per second and thread. All three rates were
//!   measured with `cargo bench --bench prefilter` on this project's
//!   two-core machine (see the README).
//!
//! - **Mipmap** is the fastest by far but its error has no useful bound:
//!   `compare study` on the bundled probes measured 13 % to 437 % relative
//!   RMSE (growing with s, see the README), so auto only takes it when the
//!   target is at least [`MIPMAP_MEASURED_WORST`].
//!
//! Among the methods expected to meet the target the fastest is chosen;
//! the accurate method always qualifies.

use super::sh::sh_truncation_error;
use super::{Bounds, Lobe, Method, Options};
use crate::envmap::Grid;

/// Accurate-method lobe evaluations per second and thread (bench: 2.0 to
/// 4.1 G/s on two threads).
pub const ACCURATE_RATE: f64 = 1.2e9;
/// SH projection multiply-adds (texels x coefficients) per second and
/// thread (bench: a 1024 x 512 map at 35 bands, 6.4e8, in about 0.02 s).
pub const SH_PROJECT_RATE: f64 = 1.0e10;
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

/// The method for `lobe` on `output` from an input on `input`, within
/// `max_error` relative RMSE, with `threads` worker threads.
pub fn choose(
    input: Grid,
    lobe: Lobe,
    output: Grid,
    options: &Options,
    max_error: f64,
    threads: usize,
) -> Choice {
    let threads = threads.max(1) as f64;
    let eps = match options.bounds {
        Bounds::Tolerance(eps) => eps,
        Bounds::Off => 0.0,
    };
    let cone_share = (1.0 - lobe.cutoff_cos(eps)) / 2.0;
    let accurate_s =
        output.len() as f64 * input.len() as f64 * cone_share / (ACCURATE_RATE * threads);
    let bands = options.sh.bands;
    let coefficients = (bands * bands) as f64;
    let sh_s = (input.len() as f64 * coefficients / SH_PROJECT_RATE
        + output.len() as f64 * coefficients / SH_RECONSTRUCT_RATE)
        / threads;
    let sh_error = sh_truncation_error(lobe, bands);
    let percent = |x: f64| format!("{:.3} %", 100.0 * x);
    if max_error >= MIPMAP_MEASURED_WORST {
        return Choice {
            method: Method::Mipmap,
            why: format!(
                "mipmap: the target {} allows its worst measured error {}",
                percent(max_error),
                percent(MIPMAP_MEASURED_WORST)
            ),
        };
    }
    if sh_error <= max_error && sh_s < accurate_s {
        Choice {
            method: Method::Sh,
            why: format!(
                "sh ({bands} bands): worst-case error {} <= {}, expected {} against {} accurate",
                percent(sh_error),
                percent(max_error),
                expected_time(sh_s),
                expected_time(accurate_s)
            ),
        }
    } else if sh_error > max_error {
        Choice {
            method: Method::Accurate,
            why: format!(
                "accurate: sh ({bands} bands) could be off by {} > {}",
                percent(sh_error),
                percent(max_error)
            ),
        }
    } else {
        Choice {
            method: Method::Accurate,
            why: format!(
                "accurate: expected {}, faster than sh's {}",
                expected_time(accurate_s),
                expected_time(sh_s)
            ),
        }
    }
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
