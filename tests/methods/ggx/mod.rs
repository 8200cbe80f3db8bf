//! The GGX lobe (issue 13, docs/GGX.md) against numbers derived
//! here: a slow `f64` twin written from the formula, the bounds
//! against summing everything on the bundled probes (the sun included),
//! white furnaces for every method, and roughness 1 (and 0.5) against
//! Legendre coefficients integrated in the test.

pub(crate) mod brdf_lut;

use crate::common::{accurate, max_channel, rel_rmse, sphere_texels};
use glam::DVec3;
use lightprobe::envmap::{resample, EnvMap, Grid};
use lightprobe::prefilter::{
    prefilter, sh_truncation_error, Bounds, Lobe, Method, NoProgress, Options, DEFAULT_SH_BANDS,
};
use rayon::prelude::*;
use std::f64::consts::PI;

/// The lobe, written out: `k(c) = D(sqrt((1 + c) / 2)) max(c, 0)`,
/// `D(mu) = alpha^2 / (pi (mu^2 (alpha^2 - 1) + 1)^2)`, `alpha = r^2`.
fn k(roughness: f64, c: f64) -> f64 {
    if c <= 0.0 {
        return 0.0;
    }
    let a2 = roughness.powi(4);
    let mu2 = (1.0 + c) / 2.0;
    a2 / (PI * (mu2 * (a2 - 1.0) + 1.0).powi(2)) * c
}

/// `integral_lo^hi f(c) dc` by the midpoint rule on a logarithmic grid in
/// `t = 1 - c` (dense near the peak), with `n` points: a plain rule, not
/// the library's graded Gauss-Legendre.
fn integrate(f: impl Fn(f64) -> f64, lo: f64, hi: f64, n: usize) -> f64 {
    let (t_lo, t_hi) = ((1.0 - hi).max(1e-15), 1.0 - lo);
    let (a, b) = (t_lo.ln(), t_hi.ln());
    let mut sum = 0.0;
    for i in 0..n {
        let t = (a + (b - a) * (i as f64 + 0.5) / n as f64).exp();
        sum += f(1.0 - t) * t * (b - a) / n as f64;
    }
    // [1 - t_lo, 1]: f is flat there to first order.
    if hi >= 1.0 {
        sum += f(1.0) * t_lo;
    }
    sum
}

fn probe(name: &str) -> EnvMap {
    let path = crate::common::in_repo(name);
    lightprobe::io::read_map(&path, &lightprobe::io::ReadOptions::default())
        .expect("the bundled probe reads")
}

/// The bundled probes: the sunset with its sun (6500 times the sky) and
/// the studio.
fn bundled() -> Vec<(&'static str, EnvMap)> {
    ["tests/data/sunset.exr", "tests/data/studio.exr"]
        .into_iter()
        .map(|p| (p, probe(p)))
        .collect()
}

/// The twin: `sum_t L_t k(r.w_t) dw_t / sum_t k(r.w_t) dw_t` over every
/// texel, in `f64`, from the test's own geometry.
fn twin(texels: &[(DVec3, f64)], map: &EnvMap, roughness: f64, r: DVec3) -> [f64; 3] {
    let mut w_sum = 0.0;
    let mut rgb = [0.0f64; 3];
    for (t, (d, dw)) in texels.iter().enumerate() {
        let w = k(roughness, d.dot(r)) * dw;
        if w > 0.0 {
            w_sum += w;
            for (s, &l) in rgb.iter_mut().zip(&map.texels()[t]) {
                *s += w * l as f64;
            }
        }
    }
    rgb.map(|v| v / w_sum)
}

/// The kernel's relative error against the twin for a lobe of peak
/// sharpness `e = d ln k / dc = 1 / alpha^2` (the derivation of
/// `methods::accurate::kernel_tolerance`: f32 cosines off by about
/// 3e-7, amplified `e` times, plus 1e-6 of f32 sums).
fn kernel_tolerance(roughness: f64) -> f64 {
    1e-6 + 3e-7 / roughness.powi(4)
}

/// The worst ratio, over `grid`'s texels and channels, of the accurate
/// method's distance from the twin to `allowed(want)` for `roughness` with
/// `bounds`, kept in `worst` with where it was.
fn against_twin(
    (name, map): (&str, &EnvMap),
    roughness: f64,
    grid: Grid,
    bounds: Bounds,
    allowed: impl Fn(f64) -> f64,
    worst: &mut (f64, String),
) {
    let texels = sphere_texels(map.grid());
    let got = accurate(map, Lobe::Ggx { roughness }, grid, bounds);
    let wants: Vec<[f64; 3]> = sphere_texels(grid)
        .par_iter()
        .map(|&(r, _)| twin(&texels, map, roughness, r))
        .collect();
    for (t, want) in wants.iter().enumerate() {
        for (c, &want) in want.iter().enumerate() {
            let g = got.texels()[t][c] as f64;
            let ratio = (g - want).abs() / allowed(want);
            if ratio > worst.0 {
                *worst = (
                    ratio,
                    format!("{name} r = {roughness} {grid:?} texel {t}: {g} vs {want}"),
                );
            }
        }
    }
}

#[test]
fn accurate_matches_an_unbounded_f64_twin_on_the_bundled_probes() {
    let mut worst = (0.0f64, String::new());
    for (name, map) in bundled() {
        for (roughness, grid) in [
            (0.1, Grid::Cube { size: 3 }),
            (0.3, Grid::equirect(6)),
            (0.6, Grid::Cube { size: 3 }),
            (1.0, Grid::equirect(6)),
        ] {
            let allowed = |want: f64| kernel_tolerance(roughness) * want;
            against_twin(
                (name, &map),
                roughness,
                grid,
                Bounds::Off,
                allowed,
                &mut worst,
            );
        }
    }
    eprintln!(
        "GGX against the twin: worst {:.3} of the bound ({})",
        worst.0, worst.1
    );
    assert!(worst.0 <= 1.0, "{}", worst.1);
}

/// The distance form's relative weight error, derived again from
/// `lobe.rs`'s argument: stored directions put `|w - r|` off by about
/// `sqrt(3) 2^-24`, and `d ln k / d(1 - c)` is at most `2h / (1 + h d)`,
/// which with `|w - r| = sqrt(2d)` peaks at `sqrt(6 h) 2^-24`, `h = (1 -
/// alpha^2) / (2 alpha^2)`; plus 1e-6 of f32 sums.
fn distance_tolerance(roughness: f64) -> f64 {
    let a2 = roughness.powi(4);
    let h = (1.0 - a2) / (2.0 * a2);
    1e-6 + 1.1 * (6.0 * h).sqrt() * 2f64.powi(-24)
}

#[test]
fn sharp_lobes_from_f32_distances_match_the_f64_twin() {
    // Below roughness ~0.088 an f32 cosine cannot resolve GGX (1 - c off
    // by about 3e-7, amplified 1 / alpha^2 times past 1e-3); with bounds
    // the accurate method forms 1 - c as |w - r|^2 / 2 from the gathered
    // directions instead. Against the unbounded f64 twin, within the
    // distance form's error and the bound's 2 eps max(L) (eps = 1e-9, so
    // that the sun's share stays below the kernel's). The cosine form,
    // forced on the same lobes, measured 17 times the allowance.
    let eps = 1e-9;
    let mut worst = (0.0f64, String::new());
    for (name, map) in bundled() {
        let l_max = max_channel(&map);
        for roughness in [0.03, 0.06, 0.085] {
            let allowed = |want: f64| distance_tolerance(roughness) * want + 2.0 * eps * l_max;
            let (grid, bounds) = (Grid::Cube { size: 3 }, Bounds::Tolerance(eps));
            against_twin((name, &map), roughness, grid, bounds, allowed, &mut worst);
        }
    }
    eprintln!(
        "GGX from distances against the twin: worst {:.3} of the allowance ({})",
        worst.0, worst.1
    );
    assert!(worst.0 <= 1.0, "{}", worst.1);
}

#[test]
fn the_cone_is_the_one_the_twin_integrates() {
    // The share of the lobe's integral below c0, by the test's own
    // quadrature of the k, at the library's cone: eps, and just
    // above it more than eps (the cone is the smallest).
    for roughness in [0.02, 0.1, 0.3, 0.6, 1.0] {
        let lobe = Lobe::Ggx { roughness };
        let total = integrate(|c| k(roughness, c), 0.0, 1.0, 400_000);
        // Over the sphere: 2 pi integral k dc, the library's normalisation.
        let integral = lightprobe::prefilter::ggx_lobe_integral(roughness);
        assert!(
            ((2.0 * PI * total - integral) / integral).abs() < 1e-7,
            "r = {roughness}: {} vs {integral}",
            2.0 * PI * total
        );
        for eps in [1e-3, 1e-5] {
            let c0 = lobe.cutoff_cos(eps);
            let share = |c: f64| integrate(|c| k(roughness, c), 0.0, c, 400_000) / total;
            let (at, above) = (share(c0), share(c0 + 1e-4 * (1.0 - c0)));
            assert!(
                (at - eps).abs() < 1e-6 * eps,
                "r = {roughness}: {at} at the cone"
            );
            assert!(above > eps, "r = {roughness}: the cone is not the smallest");
        }
    }
}

#[test]
fn bounds_hold_over_a_grid_of_roughness_on_the_bundled_probes() {
    // THEORY section 3 and docs/GGX.md: |R_b - R| = |sum_out (L_t - R_b) k dw| / W
    // <= (W_out / W) max(L), and the cone holds W_out / W to about eps (of
    // the continuous integral; 2 eps leaves room for the discretisation).
    // With the sun 6500 times the sky, a cone cut where the weight falls
    // under eps (not the mass) drops up to 3e2 times more at roughness
    // 0.05 and shows far above the bound.
    let mut worst = (0.0f64, String::new());
    for (name, full) in bundled() {
        // Half size keeps the unbounded sums at a few seconds.
        let map = resample(&full, Grid::equirect(256));
        let l_max = max_channel(&map);
        for roughness in [0.02, 0.05, 0.1, 0.2, 0.35, 0.5, 0.75, 1.0] {
            for eps in [1e-3, 1e-5] {
                let lobe = Lobe::Ggx { roughness };
                let grid = Grid::Cube { size: 4 };
                let bounded = accurate(&map, lobe, grid, Bounds::Tolerance(eps));
                let unbounded = accurate(&map, lobe, grid, Bounds::Off);
                for (t, (b, u)) in bounded.texels().iter().zip(unbounded.texels()).enumerate() {
                    for c in 0..3 {
                        let diff = (b[c] as f64 - u[c] as f64).abs() / (eps * l_max);
                        if diff > worst.0 {
                            worst = (
                                diff,
                                format!("{name} r = {roughness} eps = {eps} texel {t}"),
                            );
                        }
                    }
                }
            }
        }
    }
    eprintln!("GGX bounds: worst {:.3} eps max(L) ({})", worst.0, worst.1);
    assert!(worst.0 <= 2.0, "{}", worst.1);
}

fn options(method: Method) -> Options {
    Options {
        method,
        ..Options::default()
    }
}

#[test]
fn white_furnace_for_every_method_and_roughness() {
    // A constant map comes back as itself from every method, to 1e-5: the
    // accurate sums are normalised by their weight, SH's rho_0 = 1
    // multiplies an exact projection (each basis function integrated over
    // each texel, so a constant has no higher degrees; rho_0's quadrature
    // is checked to 1e-10 in ggx.rs), a pyramid of a constant is constant,
    // and roughness 0 resamples.
    let value = [0.7f32, 1.3, 2.0];
    for input in [
        EnvMap::constant(Grid::equirect(128), value),
        EnvMap::constant(Grid::Cube { size: 32 }, value),
    ] {
        for method in [Method::Accurate, Method::Sh, Method::Mipmap, Method::Auto] {
            for roughness in [0.0, 0.02, 0.1, 0.25, 0.5, 0.75, 1.0] {
                for grid in [Grid::Cube { size: 4 }, Grid::equirect(6)] {
                    let lobe = Lobe::Ggx { roughness };
                    let mut opts = options(method);
                    opts.sh.bands = 9;
                    let out = prefilter(&input, lobe, grid, &opts, &NoProgress);
                    for (t, texel) in out.map.texels().iter().enumerate() {
                        for (g, v) in texel.iter().zip(value) {
                            let tolerance = 1e-5;
                            assert!(
                                ((g - v) / v).abs() < tolerance,
                                "{:?} {method:?} r = {roughness} -> {grid:?} texel {t}: {g}",
                                input.grid()
                            );
                        }
                    }
                }
            }
        }
    }
}

/// `P_l(x)` by the explicit formulas (the test's own, not a recurrence).
fn legendre(l: usize, x: f64) -> f64 {
    match l {
        0 => 1.0,
        1 => x,
        2 => (3.0 * x * x - 1.0) / 2.0,
        3 => (5.0 * x * x * x - 3.0 * x) / 2.0,
        _ => unreachable!("bands 0 to 3 only"),
    }
}

#[test]
fn a_band_limited_field_is_convolved_by_the_lobes_legendre_coefficients() {
    // Funk-Hecke: filtering the zonal harmonic P_l(d.v) with a lobe k(r.d)
    // gives rho_l P_l(r.v), rho_l = integral k P_l dc / integral k dc.
    // The field 1 + 0.5 P_1(d.u) + 0.3 P_2(d.v) + 0.2 P_3(d.w) therefore
    // filters to 1 + 0.5 rho_1 P_1(r.u) + 0.3 rho_2 P_2(r.v) + 0.2 rho_3
    // P_3(r.w), with rho_l integrated here from the k. At
    // roughness 1, k = c / pi on the hemisphere: rho = 1, 2/3, 1/4, 0
    // (checked first, on paper).
    let (u, v, w) = (
        DVec3::new(0.3, 0.8, -0.5).normalize(),
        DVec3::new(-0.6, 0.2, 0.7).normalize(),
        DVec3::new(0.1, -0.4, 0.9).normalize(),
    );
    let terms = [(1usize, 0.5, u), (2, 0.3, v), (3, 0.2, w)];
    let field = |d: DVec3| {
        let f = 1.0
            + terms
                .iter()
                .map(|&(l, a, x)| a * legendre(l, d.dot(x)))
                .sum::<f64>();
        [f as f32, (0.5 * f) as f32, (2.0 * f) as f32]
    };
    let input = EnvMap::from_fn(Grid::equirect(256), field);
    for roughness in [1.0, 0.5] {
        let total = integrate(|c| k(roughness, c), 0.0, 1.0, 200_000);
        let rho: Vec<f64> = (0..4)
            .map(|l| integrate(|c| k(roughness, c) * legendre(l, c), 0.0, 1.0, 200_000) / total)
            .collect();
        if roughness == 1.0 {
            for (got, want) in rho.iter().zip([1.0, 2.0 / 3.0, 0.25, 0.0]) {
                // The midpoint rule's own error is about 2e-9.
                assert!((got - want).abs() < 1e-8, "{rho:?}");
            }
        }
        let grid = Grid::Cube { size: 6 };
        let dirs = sphere_texels(grid);
        for method in [Method::Accurate, Method::Sh] {
            let out = prefilter(
                &input,
                Lobe::Ggx { roughness },
                grid,
                &options(method),
                &NoProgress,
            );
            let mut worst = 0.0f64;
            for (t, &(r, _)) in dirs.iter().enumerate() {
                let want = 1.0
                    + terms
                        .iter()
                        .map(|&(l, a, x)| a * rho[l] * legendre(l, r.dot(x)))
                        .sum::<f64>();
                let got = out.map.texels()[t][0] as f64;
                worst = worst.max((got - want).abs());
                assert!(
                    (got - want).abs() < 2e-4,
                    "{method:?} r = {roughness} texel {t}: {got} vs {want}"
                );
            }
            eprintln!("band-limited field, {method:?} r = {roughness}: worst {worst:.2e}");
        }
    }
}

#[test]
fn sh_matches_accurate_where_it_is_expected_within_one_percent() {
    // The truncation error of the lobe's series for a point light bounds
    // a non-negative map's relative error (prefilter::auto's rule): where
    // it is under 1 %, SH must be within 1 % of accurate on the probes.
    let mut checked = 0;
    for (name, full) in bundled() {
        let map = resample(&full, Grid::equirect(128));
        for roughness in [0.15, 0.2, 0.3, 0.4, 0.6, 0.8, 1.0] {
            let lobe = Lobe::Ggx { roughness };
            let predicted = sh_truncation_error(lobe, DEFAULT_SH_BANDS);
            if predicted > 0.01 {
                continue;
            }
            let grid = Grid::Cube { size: 16 };
            let sh = prefilter(&map, lobe, grid, &options(Method::Sh), &NoProgress).map;
            let reference = accurate(&map, lobe, grid, Bounds::Tolerance(1e-5));
            let err = rel_rmse(&sh, &reference);
            eprintln!("{name} r = {roughness}: sh {err:.2e}, predicted at most {predicted:.2e}");
            assert!(err <= 0.01, "{name} r = {roughness}: sh off by {err}");
            checked += 1;
        }
    }
    assert!(checked >= 8, "only {checked} cases within 1 %");
}

/// The mipmap method's worst relative RMSE against accurate on the
/// bundled probes (256 x 128, 16-cube outputs) over the roughness values
/// of [`mipmap_error_is_what_the_readme_says`], as the README states it
/// (measured 15 % to 93 %, worst at roughness 1 on the studio).
const MIPMAP_WORST: f64 = 1.0;

#[test]
fn mipmap_error_is_what_the_readme_says() {
    // An approximation, not a bound: a box of the lobe's core width
    // without the GGX tails. Printed per case for the README; fails if it
    // drifts above the stated worst.
    let mut worst = 0.0f64;
    for (name, full) in bundled() {
        let map = resample(&full, Grid::equirect(128));
        for roughness in [0.1, 0.25, 0.5, 0.75, 1.0] {
            let lobe = Lobe::Ggx { roughness };
            let grid = Grid::Cube { size: 16 };
            let mip = prefilter(&map, lobe, grid, &options(Method::Mipmap), &NoProgress).map;
            let reference = accurate(&map, lobe, grid, Bounds::Tolerance(1e-5));
            let err = rel_rmse(&mip, &reference);
            eprintln!("mipmap {name} r = {roughness}: {:.1} %", 100.0 * err);
            worst = worst.max(err);
        }
    }
    assert!(worst <= MIPMAP_WORST, "mipmap worst {worst}");
}

#[test]
fn auto_chooses_per_output_from_the_measured_bounds() {
    // SH's expected error for GGX is its series' truncation error (24 % at
    // roughness 0.2, 0.02 % at 0.4 on 35 bands), and a wide GGX lobe's cone
    // is a hemisphere: auto sends roughness 0.2 off SH (to the reduced
    // method, whose check lattice is coarser than the 64 cube) and 0.8 to
    // SH.
    let input = Grid::equirect(512);
    let options = options(Method::Auto);
    let pick = |roughness: f64| {
        let lobe = Lobe::Ggx { roughness };
        let output = Grid::Cube { size: 64 };
        lightprobe::prefilter::choose(input, lobe, output, &options, 0.01, 2)
    };
    let (narrow, wide) = (pick(0.2), pick(0.8));
    assert_eq!(narrow.method, Method::Reduced, "{}", narrow.why);
    assert!(narrow.why.contains("could be off by 24."), "{}", narrow.why);
    assert_eq!(wide.method, Method::Sh, "{}", wide.why);
}
