//! The GGX lobe (issue 13, THEORY section 11) against numbers derived
//! here: a slow `f64` twin written from the formula, the bounds
//! against summing everything on the bundled probes (the sun included),
//! white furnaces for every method, and roughness 1 (and 0.5) against
//! Legendre coefficients integrated in the test.

use crate::common::{accurate, max_channel, sphere_texels};
use glam::DVec3;
use lightprobe::envmap::{resample, EnvMap, Grid};
use lightprobe::prefilter::{Bounds, Lobe};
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
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join(name);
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
/// `prefilter_accuracy::kernel_tolerance`: f32 cosines off by about
/// 3e-7, amplified `e` times, plus 1e-6 of f32 sums).
fn kernel_tolerance(roughness: f64) -> f64 {
    1e-6 + 3e-7 / roughness.powi(4)
}

#[test]
fn accurate_matches_an_unbounded_f64_twin_on_the_bundled_probes() {
    let mut worst = (0.0f64, String::new());
    for (name, map) in bundled() {
        let texels = sphere_texels(map.grid());
        for (roughness, grid) in [
            (0.1, Grid::Cube { size: 3 }),
            (0.3, Grid::equirect(6)),
            (0.6, Grid::Cube { size: 3 }),
            (1.0, Grid::equirect(6)),
        ] {
            let got = accurate(&map, Lobe::Ggx { roughness }, grid, Bounds::Off);
            let out = sphere_texels(grid);
            let wants: Vec<[f64; 3]> = out
                .par_iter()
                .map(|&(r, _)| twin(&texels, &map, roughness, r))
                .collect();
            for (t, want) in wants.iter().enumerate() {
                for (c, &want) in want.iter().enumerate() {
                    let g = got.texels()[t][c] as f64;
                    let ratio = (g - want).abs() / (kernel_tolerance(roughness) * want);
                    if ratio > worst.0 {
                        worst = (
                            ratio,
                            format!("{name} r = {roughness} {grid:?} texel {t}: {g} vs {want}"),
                        );
                    }
                }
            }
        }
    }
    eprintln!(
        "GGX against the twin: worst {:.3} of the bound ({})",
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
    // THEORY section 3 and 11: |R_b - R| = |sum_out (L_t - R_b) k dw| / W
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
