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
pub const MIPMAP_MEASURED_WORST: f64 = 4.4;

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
                "sh ({bands} bands): worst-case error {} <= {}, expected {sh_s:.2} s against {accurate_s:.2} s accurate",
                percent(sh_error),
                percent(max_error)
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
            why: format!("accurate: expected {accurate_s:.2} s, faster than sh's {sh_s:.2} s"),
        }
    }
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
}
