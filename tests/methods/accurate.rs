//! The accurate prefilter against numbers derived independently: the slow
//! `f64` twin of CONVENTIONS section 4 on random HDR maps and on the
//! bundled probes (the HDR and EXR sunsets alike), the bounds optimisation
//! against summing everything, white-furnace constants, `R_1 == I`, and the
//! lobe shape from a single bright texel.

use crate::common::{
    accurate, hdr_map, lobes, max_channel, read_probe, rel_rmse, sphere_texels, Twin, AMBIGUOUS_COS,
};
use lightprobe::envmap::{EnvMap, Grid};
use lightprobe::prefilter::{prefilter, Bounds, Lobe, Method, NoProgress, Options};
use rayon::prelude::*;
use std::f64::consts::PI;

/// Shininess values of the accuracy tests: from the cosine lobe to one a
/// few input texels wide.
const SHININESS: [f64; 6] = [1.0, 2.5, 10.0, 80.0, 320.0, 1000.0];

/// How far the `f32` kernel may be from the `f64` twin, relative, per
/// texel and channel, for cosine power `e`.
///
/// The kernel forms the cosine `c = p a + q b + r` from `f32`-rounded
/// factors with fused multiply-adds: about five roundings of size
/// u = 6e-8 relative to terms of magnitude <= 1, i.e. |dc| <= ~3e-7, and
/// `c^e` turns that into a relative weight error of `e dc / c`. The
/// ratio `sum L w / sum w` moves by at most the largest relative weight
/// error (times `max|L - R| / R`, which is ~1 for the weights that
/// matter), and its `f32` lane sums and `exp2`/`log2` series add ~1e-6.
/// Hence `1e-6 + 3e-7 e`. Measured worst over every case of
/// `accurate_matches_the_f64_twin*`: 4.9e-7 at e = 1 (0.38 of this),
/// 1.6e-6 at e = 10 (0.40), 6.2e-6 at e = 80 (0.25), 2.0e-5 at e = 320
/// (0.21), 6.9e-5 at e = 1000 (0.23).
fn kernel_tolerance(e: f64) -> f64 {
    1e-6 + 3e-7 * e
}

fn eps_of(bounds: Bounds) -> Option<f64> {
    match bounds {
        Bounds::Tolerance(eps) => Some(eps),
        Bounds::Off => None,
    }
}

/// `accurate` against the twin on every texel of every output grid, for
/// every lobe, within [`kernel_tolerance`] (plus the twin's slack for
/// texels at the cut-off). Fails with the worst case, relative to what it
/// is allowed, so that one message shows how far off the kernel is.
///
/// With bounds, the library's count of narrow-lobe fallbacks must be the
/// number of output texels whose cone holds no input texel centre, which
/// the twin finds by looking at every texel. Returns that count.
fn check_against_twin(inputs: &[EnvMap], outputs: &[Grid], lobes: &[Lobe], bounds: Bounds) -> u64 {
    let mut worst = (0.0f64, String::new());
    let mut fallbacks = 0;
    for input in inputs {
        let twin = Twin::new(input);
        for &grid in outputs {
            let out_dirs = sphere_texels(grid);
            for &lobe in lobes {
                let e = lobe.exponent();
                let options = Options {
                    method: Method::Accurate,
                    bounds,
                    ..Options::default()
                };
                let filtered = prefilter(input, lobe, grid, &options, &NoProgress);
                let got = &filtered.map;
                let mut twin_fallbacks = 0;
                for (t, &(r, _)) in out_dirs.iter().enumerate() {
                    let want = twin.value(e, eps_of(bounds), r);
                    twin_fallbacks += want.fallback as u64;
                    for k in 0..3 {
                        let g = got.texels()[t][k] as f64;
                        let err = (g - want.rgb[k]).abs();
                        let allowed = kernel_tolerance(e) * want.rgb[k] + want.slack[k];
                        if err / allowed > worst.0 {
                            worst = (
                                err / allowed,
                                format!(
                                    "{:?} -> {grid:?}, {lobe:?}, {bounds:?}, texel {t} \
                                     channel {k}: {g} vs twin {} (relative {:.3e}, allowed \
                                     {:.3e})",
                                    input.grid(),
                                    want.rgb[k],
                                    err / want.rgb[k],
                                    allowed / want.rgb[k],
                                ),
                            );
                        }
                    }
                }
                if eps_of(bounds).is_some() {
                    assert_eq!(
                        filtered.stats.empty_cones,
                        twin_fallbacks,
                        "{:?} -> {grid:?}, {lobe:?}, {bounds:?}: empty cones",
                        input.grid()
                    );
                }
                fallbacks += twin_fallbacks;
            }
        }
    }
    assert!(worst.0 <= 1.0, "worst case: {}", worst.1);
    fallbacks
}

/// Small random HDR inputs in both layouts: radiance in [0.05, 1.05) and
/// four suns 1e4 times brighter.
fn small_inputs() -> [EnvMap; 2] {
    [
        hdr_map(Grid::equirect(16), 1, 4, 1e4),
        hdr_map(Grid::Cube { size: 8 }, 2, 4, 1e4),
    ]
}

/// Output grids of both layouts, so both inputs are filtered onto their
/// own layout and across (equirect -> cube, cube -> equirect).
const SMALL_OUTPUTS: [Grid; 2] = [
    Grid::Cube { size: 4 },
    Grid::Equirect {
        width: 16,
        height: 8,
    },
];

#[test]
fn accurate_matches_the_f64_twin_without_bounds() {
    check_against_twin(
        &small_inputs(),
        &SMALL_OUTPUTS,
        &lobes(&SHININESS),
        Bounds::Off,
    );
}

#[test]
fn accurate_matches_the_f64_twin_with_bounds() {
    // The twin keeps exactly the texels with c^e >= eps. eps = 1e-5 is the
    // default; eps = 1e-2 cuts hard enough that at s = 1000 (a 5.5 deg
    // cone on 11 deg texels) some directions keep no texel at all, where
    // both fall back to the unbounded narrow-lobe sum.
    let default = check_against_twin(
        &small_inputs(),
        &SMALL_OUTPUTS,
        &lobes(&SHININESS),
        Bounds::Tolerance(1e-5),
    );
    assert_eq!(default, 0, "every cone holds a texel at eps = 1e-5");
    let hard = check_against_twin(
        &small_inputs(),
        &SMALL_OUTPUTS,
        &lobes(&SHININESS),
        Bounds::Tolerance(1e-2),
    );
    assert!(hard > 0, "eps = 1e-2 was meant to empty some cones");
}

/// Lobes narrower than the small inputs' 11 deg texels.
const NARROW: [f64; 2] = [1e4, 1e5];

// s = 1e4 and 1e5 on 11 deg texels: the nearest texel's weight c^s ranges
// from 0.995^1e4 ~ 1e-22 down to 0.99^1e5 ~ 1e-437 (below any f32, and any
// f64 without the twin's c / c_max scaling). The definition (CONVENTIONS
// section 4) is still a well-defined ratio, which tends to the nearest
// texel's radiance as s grows, and the library documents that it computes
// exactly that where f32 weights cannot (`Stats::f64_texels`).

#[test]
fn lobes_narrower_than_a_texel_match_the_f64_twin_with_bounds() {
    let narrow: Vec<Lobe> = NARROW.map(|s| Lobe::Phong { shininess: s }).into();
    let empty_cones = check_against_twin(
        &small_inputs(),
        &SMALL_OUTPUTS,
        &narrow,
        Bounds::Tolerance(1e-5),
    );
    assert!(empty_cones > 0, "the narrow-lobe path was meant to run");
}

#[test]
fn lobes_narrower_than_a_texel_match_the_f64_twin_without_bounds() {
    let narrow: Vec<Lobe> = NARROW.map(|s| Lobe::Phong { shininess: s }).into();
    check_against_twin(&small_inputs(), &SMALL_OUTPUTS, &narrow, Bounds::Off);
}

#[test]
fn accurate_matches_the_f64_twin_on_the_full_size_bundled_probe() {
    // The kernel sums in f32 lanes and folds them into f64 every 2048
    // texels; the random inputs above hold at most a few thousand texels
    // in a cone, too few for f32 sums left unfolded to drift. The bundled
    // 1024 x 512 probe puts up to 262,144 texels (a hemisphere) into one
    // irradiance sum, with a sun 6500 times the sky. The twin runs on a
    // sample of output texels (a prime stride through each grid) so that
    // the test stays a few seconds; the bound is the README's
    // `1e-6 + 3e-7 s` ([`kernel_tolerance`]).
    let path = crate::common::in_repo("samples/venice_sunset_1k.hdr");
    let probe = lightprobe::io::read_map(&path, &lightprobe::io::ReadOptions::default())
        .expect("the bundled probe reads");
    assert_eq!(probe.grid(), Grid::equirect(512));
    let twin = Twin::new(&probe);
    const STRIDE: usize = 7;
    let cases = [
        (Lobe::Irradiance, Bounds::Off, Grid::equirect(16)),
        (
            Lobe::Irradiance,
            Bounds::Tolerance(1e-5),
            Grid::Cube { size: 6 },
        ),
        (
            Lobe::Phong { shininess: 10.0 },
            Bounds::Tolerance(1e-5),
            Grid::equirect(16),
        ),
        (
            Lobe::Phong { shininess: 80.0 },
            Bounds::Tolerance(1e-5),
            Grid::Cube { size: 6 },
        ),
    ];
    let mut worst = (0.0f64, String::new());
    for (lobe, bounds, grid) in cases {
        let e = lobe.exponent();
        let got = accurate(&probe, lobe, grid, bounds);
        let out_dirs = sphere_texels(grid);
        let sample: Vec<usize> = (0..grid.len()).step_by(STRIDE).collect();
        let wants: Vec<_> = sample
            .par_iter()
            .map(|&t| twin.value(e, eps_of(bounds), out_dirs[t].0))
            .collect();
        for (&t, want) in sample.iter().zip(&wants) {
            for k in 0..3 {
                let g = got.texels()[t][k] as f64;
                let allowed = kernel_tolerance(e) * want.rgb[k] + want.slack[k];
                let ratio = (g - want.rgb[k]).abs() / allowed;
                if ratio > worst.0 {
                    worst = (
                        ratio,
                        format!(
                            "{lobe:?}, {bounds:?} -> {grid:?}, texel {t} channel {k}: {g} vs \
                             twin {} (relative {:.2e}, allowed {:.2e})",
                            want.rgb[k],
                            (g - want.rgb[k]).abs() / want.rgb[k],
                            allowed / want.rgb[k]
                        ),
                    );
                }
            }
        }
    }
    eprintln!(
        "full-size probe against the twin: worst {:.2} of the bound ({})",
        worst.0, worst.1
    );
    assert!(worst.0 <= 1.0, "worst case: {}", worst.1);
}

#[test]
fn lobes_narrower_than_a_texel_tend_to_the_nearest_texel() {
    // The narrow-lobe tests above hold the library to the twin, whose
    // c / c_max scaling is the library's own narrow-lobe formula. This
    // one does without it. CONVENTIONS section 4's ratio is
    // R = (L_1 + sum_t q_t L_t) / (1 + sum_t q_t), texel 1 the nearest to
    // r (largest cosine c_1) and q_t = (c_t / c_1)^s dw_t / dw_1 for the
    // others, each at most q = (c_2 / c_1)^s max(dw) / min(dw), c_2 the
    // second largest cosine. So |R - L_1| <= N q max(L) for N texels (all
    // L >= 0): as s grows the value is the nearest texel's radiance.
    // Wherever that bound is below 1e-4 of the nearest texel's dimmest
    // channel, the library must meet it (plus 1e-6 L_1 of f32 rounding),
    // with and without bounds.
    let mut tight = 0;
    for input in small_inputs() {
        let texels = sphere_texels(input.grid());
        let l_max = max_channel(&input);
        let (dw_min, dw_max) = texels
            .iter()
            .fold((f64::MAX, 0.0f64), |(lo, hi), &(_, dw)| {
                (lo.min(dw), hi.max(dw))
            });
        for s in NARROW {
            for grid in SMALL_OUTPUTS {
                for bounds in [Bounds::Off, Bounds::Tolerance(1e-5)] {
                    let got = accurate(&input, Lobe::Phong { shininess: s }, grid, bounds);
                    for (t, &(r, _)) in sphere_texels(grid).iter().enumerate() {
                        let (mut c1, mut c2, mut nearest) = (f64::MIN, f64::MIN, 0);
                        for (k, &(d, _)) in texels.iter().enumerate() {
                            let c = d.dot(r);
                            if c > c1 {
                                (c2, c1, nearest) = (c1, c, k);
                            } else if c > c2 {
                                c2 = c;
                            }
                        }
                        let q = texels.len() as f64 * (c2 / c1).powf(s) * dw_max / dw_min;
                        let near = input.texels()[nearest];
                        let dimmest = near.iter().fold(f32::MAX, |m, &v| m.min(v)) as f64;
                        if q * l_max >= 1e-4 * dimmest {
                            continue;
                        }
                        tight += 1;
                        for (&g, &want) in got.texels()[t].iter().zip(&near) {
                            let (g, want) = (g as f64, want as f64);
                            assert!(
                                (g - want).abs() <= q * l_max + 1e-6 * want,
                                "{:?} -> {grid:?}, s = {s}, {bounds:?}, texel {t}: {g} vs the \
                                 nearest texel's {want} (bound {:.2e})",
                                input.grid(),
                                q * l_max
                            );
                        }
                    }
                }
            }
        }
    }
    eprintln!("narrow lobes: {tight} output texels within reach of the limit");
    assert!(tight > 100, "only {tight} output texels checked");
}

#[test]
fn bounds_are_conservative_end_to_end() {
    // THEORY section 3. With W = sum_t k_t dw_t over every texel and
    // W_out the part of it that the bounds drop (k_t < eps), the bounded
    // and unbounded results differ by
    //   |R_b - R| = |sum_out (L_t - R_b) k_t dw_t| / W <= (W_out / W) max(L),
    // since both L_t and R_b lie in [0, max(L)]. In the continuum
    // W_out / W = eps^((s+1)/s) <= eps (the lobe mass beyond
    // c = eps^(1/s): int_0^c0 c^s dc / int_0^1 c^s dc = c0^(s+1)); so
    // 2 eps max(L) leaves a factor two for the discretisation. A bound
    // that is not conservative drops texels of weight above eps, and with
    // a sun 1e4 times the rest that shows as an error of order
    // k dw L_sun / W, far above eps max(L).
    //
    // A second, sharper check per texel computes W_out / W itself in f64
    // (the texels a correct cut drops, plus those within rounding of the
    // cut) and allows (W_out / W) max(L) plus both runs' kernel rounding.
    //
    // Measured: |R_b - R| reaches 0.30 eps max(L) at worst (s = 1000,
    // 128 x 64 -> 24 x 12; 1.4e-5 to 6.7e-5 of it for irradiance), and at
    // most 0.30 of the sharp allowance (irradiance, where the allowance is
    // almost all rounding).
    const EPS: f64 = 1e-5;
    let shininess = [1.0, 2.0, 5.0, 10.0, 80.0, 320.0, 1000.0];
    let inputs = [
        hdr_map(Grid::equirect(64), 11, 4, 1e4),
        hdr_map(Grid::Cube { size: 48 }, 12, 4, 1e4),
    ];
    // A few hundred output directions each, placed unlike the inputs'.
    let outputs = [Grid::Cube { size: 7 }, Grid::equirect(12)];
    for input in &inputs {
        let l_max = max_channel(input);
        let in_grid = input.grid();
        let texels = sphere_texels(in_grid);
        for &grid in &outputs {
            let out_dirs = sphere_texels(grid);
            for lobe in lobes(&shininess) {
                let e = lobe.exponent();
                let cut = EPS.powf(1.0 / e);
                let bounded = accurate(input, lobe, grid, Bounds::Tolerance(EPS));
                let full = accurate(input, lobe, grid, Bounds::Off);
                // W and W_out per output texel, in parallel: the plain f64
                // loop is most of this test's time.
                let sums: Vec<(f64, f64)> = (0..grid.len())
                    .into_par_iter()
                    .map(|t| {
                        let r = out_dirs[t].0;
                        let (mut w, mut w_out) = (0.0, 0.0);
                        for (d, dw) in &texels {
                            let c = d.dot(r);
                            if c > 0.0 {
                                let k = c.powf(e) * dw;
                                w += k;
                                if c < cut + AMBIGUOUS_COS {
                                    w_out += k;
                                }
                            }
                        }
                        (w, w_out)
                    })
                    .collect();
                for (t, &(w, w_out)) in sums.iter().enumerate() {
                    for ch in 0..3 {
                        let (b, f) = (bounded.texels()[t][ch] as f64, full.texels()[t][ch] as f64);
                        let diff = (b - f).abs();
                        assert!(
                            diff <= 2.0 * EPS * l_max,
                            "{in_grid:?} -> {grid:?}, {lobe:?}, texel {t}: bounded {b} vs {f}: \
                             {:.3} eps max(L)",
                            diff / (EPS * l_max)
                        );
                        let sharp = w_out / w * l_max + 2.0 * kernel_tolerance(e) * f;
                        assert!(
                            diff <= sharp,
                            "{in_grid:?} -> {grid:?}, {lobe:?}, texel {t}: bounded {b} vs {f}, \
                             more than (W_out / W) max(L) = {:.3e} apart",
                            w_out / w * l_max
                        );
                    }
                }
            }
        }
    }
}

#[test]
fn white_furnace_constant_maps_stay_constant() {
    // sum_t c k_t dw_t / sum_t k_t dw_t = c for any weights: a constant map
    // comes back as itself, whatever the lobe, grid or bounds, to f32
    // rounding (the two sums are formed alike; 2e-6 relative is a few
    // roundings of the f32 lanes and the final division). One constant
    // of powers of two (whose products with weights are exact) and one
    // that is not. Measured: exactly the constant for the first, at most
    // 3.0e-7 relative (2.5 ulp) for the second.
    const ROUNDING: f64 = 2e-6;
    for value in [[0.5f32, 1.0, 2.0], [0.3, 1.7, 7.1]] {
        for in_grid in [Grid::equirect(32), Grid::Cube { size: 16 }] {
            let input = EnvMap::constant(in_grid, value);
            for grid in SMALL_OUTPUTS {
                for lobe in lobes(&SHININESS) {
                    for bounds in [Bounds::Off, Bounds::Tolerance(1e-5)] {
                        let got = accurate(&input, lobe, grid, bounds);
                        for (t, texel) in got.texels().iter().enumerate() {
                            for k in 0..3 {
                                let rel = ((texel[k] - value[k]) / value[k]).abs() as f64;
                                assert!(
                                    rel <= ROUNDING,
                                    "{in_grid:?} -> {grid:?}, {lobe:?}, {bounds:?}, texel {t}: \
                                     {texel:?} vs {value:?}"
                                );
                            }
                        }
                    }
                }
            }
        }
    }
}

#[test]
fn phong_of_shininess_one_is_irradiance_bit_for_bit() {
    // R_1(r) = (2 / (2 pi)) int L max(0, r.w) dw = I(r): the same integral
    // with the same constant, and in the discrete normalised form the
    // same weights k(c) = max(0, c). THEORY section 1: a free identity.
    for input in [
        hdr_map(Grid::equirect(32), 21, 4, 1e4),
        hdr_map(Grid::Cube { size: 16 }, 22, 4, 1e4),
    ] {
        for grid in SMALL_OUTPUTS {
            for bounds in [
                Bounds::Off,
                Bounds::Tolerance(1e-5),
                Bounds::Tolerance(1e-2),
            ] {
                let irradiance = accurate(&input, Lobe::Irradiance, grid, bounds);
                let phong = accurate(&input, Lobe::Phong { shininess: 1.0 }, grid, bounds);
                let bits = |m: &EnvMap| -> Vec<u32> {
                    m.texels().iter().flatten().map(|v| v.to_bits()).collect()
                };
                assert_eq!(
                    bits(&irradiance),
                    bits(&phong),
                    "{:?} -> {grid:?}, {bounds:?}",
                    input.grid()
                );
            }
        }
    }
}

/// A map of zeros with one texel of radiance 1 in every channel.
fn single_texel_map(grid: Grid, texel: usize) -> EnvMap {
    let mut map = EnvMap::constant(grid, [0.0; 3]);
    map.texels_mut()[texel] = [1.0; 3];
    map
}

/// The single-texel checks shared by both layouts, for s = 80 without
/// bounds. `sides` lists output texels (of the same grid as the input) on
/// a great circle through the lit texel `lit`, in order away from it, on
/// either side of it.
///
/// `quadrature` is the relative error of the discrete weight sum
/// `D(r) = sum_t k dw_t` as a quadrature of `2 pi / (s + 1)`, derived by
/// the caller for its grid.
fn check_single_texel(grid: Grid, lit: usize, sides: [Vec<usize>; 2], quadrature: f64) {
    const S: f64 = 80.0;
    let input = single_texel_map(grid, lit);
    let lobe = Lobe::Phong { shininess: S };
    let out = accurate(&input, lobe, grid, Bounds::Off);
    let value = |t: usize| out.texels()[t][0] as f64;
    let geometry = sphere_texels(grid);
    let (w0, dw0) = geometry[lit];
    let twin = Twin::new(&input);
    let peak = value(lit);

    // 1. Against the twin, R(r) = (r.w0)^s dw0 / sum_t (r.w_t)^s dw_t
    //    (zero where r.w0 <= 0: the lobe is clamped), on the great circle
    //    and on every 17th texel elsewhere. Where (r.w0)^s is tiny the
    //    f32 weight is relatively less precise (e dc / c grows as c
    //    falls), so values under 1e-6 of the peak get an absolute 1e-12
    //    of the peak instead.
    let checked = sides
        .iter()
        .flatten()
        .copied()
        .chain((0..grid.len()).step_by(17));
    for t in checked {
        let r = geometry[t].0;
        let want = twin.value(S, None, r).rgb[0];
        let got = value(t);
        if r.dot(w0) <= 0.0 {
            assert_eq!(got, 0.0, "{grid:?} texel {t}: light from behind the lobe");
        }
        let allowed = kernel_tolerance(S) * want + 1e-12 * peak;
        assert!(
            (got - want).abs() <= allowed,
            "{grid:?} texel {t}: {got} vs twin {want}"
        );
    }

    // 2. The peak is at r = w0 and equals dw0 / D(w0), where D is the
    //    quadrature of int max(0, c)^s dw = 2 pi / (s + 1) (the hemisphere
    //    integral of cos^s): R(w0) = dw0 (s + 1) / (2 pi), to the
    //    quadrature's error (allowed 1.5 times).
    let max = (0..grid.len()).map(value).fold(0.0, f64::max);
    assert_eq!(max, peak, "{grid:?}: the maximum is at the lit texel");
    let paper = dw0 * (S + 1.0) / (2.0 * PI);
    assert!(
        ((peak - paper) / paper).abs() <= 1.5 * quadrature,
        "{grid:?}: peak {peak} vs dw0 (s + 1) / 2 pi = {paper}"
    );

    // 3. Along the great circle away from w0 the value falls strictly,
    //    down to where cos^80 is far below anything f32 weights resolve
    //    (1e-30 of the peak, about 55 deg); beyond, it stays below that.
    const NEGLIGIBLE: f64 = 1e-30;
    for side in &sides {
        let mut previous = peak;
        for &t in side {
            let v = value(t);
            if previous > NEGLIGIBLE * peak {
                assert!(
                    v < previous,
                    "{grid:?}: texel {t} ({v}) is not below its predecessor ({previous})"
                );
            } else {
                assert!(
                    v <= NEGLIGIBLE * peak,
                    "{grid:?}: texel {t} rises again ({v})"
                );
            }
            previous = v;
        }
    }

    // 4. The shape: R(r) / R(w0) = (r.w0)^80 D(w0) / D(r), and D is the
    //    same quadrature of 2 pi / (s + 1) for every r: so the ratio is
    //    cos(theta)^80 to twice the quadrature error (one per D; allowed
    //    1.5 times that), for theta up to where cos^80 falls to 1e-6
    //    (24 deg), theta the angle between the texel centres.
    for &t in sides.iter().flatten() {
        let cos = geometry[t].0.dot(w0);
        let lobe_shape = cos.max(0.0).powf(S);
        if lobe_shape >= 1e-6 {
            let ratio = value(t) / peak;
            assert!(
                (ratio / lobe_shape - 1.0).abs() <= 3.0 * quadrature,
                "{grid:?} texel {t}, {:.2} deg: R / R(w0) = {ratio:e}, cos^80 = {lobe_shape:e}",
                cos.acos().to_degrees()
            );
        }
    }
}

#[test]
fn a_single_bright_texel_gives_the_lobe_shape_on_an_equirect_map() {
    // 128 x 64 input, texel (i0, j0) = (37, 27) lit; the output is the same
    // grid so r = w0 is an output texel. Column i0 is a meridian: going up
    // (j < j0) and down (j > j0) the angle to w0 grows by pi / 64 a row.
    let grid = Grid::equirect(64);
    let (width, height) = (128, 64);
    let (i0, j0) = (37, 27);
    let up = (0..j0).rev().map(|j| j * width + i0).collect();
    let down = (j0 + 1..height).map(|j| j * width + i0).collect();
    // The quadrature: midpoint values on exact-area cells err at second
    // order by (h^2 / 24) times the relative curvature of the cell
    // density; the band density sin(theta) has sin'' / sin = -1, in theta
    // only, h = pi / 64: 1.0e-4 (measured: peak 1.004e-4, shape <= 4.5e-6).
    let quadrature = (PI / height as f64).powi(2) / 24.0;
    check_single_texel(grid, j0 * width + i0, [up, down], quadrature);
}

#[test]
fn a_single_bright_texel_gives_the_lobe_shape_on_a_cube_map() {
    // Six 32 x 32 faces, texel (i0, j0) = (13, 18) of +Z lit. A face column
    // (fixed s) is a great-circle arc, so moving along it away from the lit
    // texel the angle to w0 grows monotonically.
    let size = 32;
    let grid = Grid::Cube { size };
    let face = 4;
    let (i0, j0) = (13, 18);
    let index = |j: usize| (face * size + j) * size + i0;
    let up = (0..j0).rev().map(index).collect();
    let down = (j0 + 1..size).map(index).collect();
    // The quadrature (see the equirect case): the face density
    // (1 + s^2 + t^2)^(-3/2) has relative curvature -3 per axis at the
    // centre, two axes, h = 2 / 32 in face coordinates: 6 h^2 / 24 =
    // 9.8e-4 (measured: peak 7.6e-4, shape <= 1.2e-3).
    let quadrature = 6.0 * (2.0 / size as f64).powi(2) / 24.0;
    check_single_texel(grid, index(j0), [up, down], quadrature);
}

/// The twin's map of `input` filtered with `lobe` onto `grid`, with the
/// default bounds (eps = 1e-5), every output texel.
fn twin_map(twin: &Twin, lobe: Lobe, grid: Grid) -> EnvMap {
    let texels = sphere_texels(grid)
        .par_iter()
        .map(|&(r, _)| {
            twin.value(lobe.exponent(), Some(1e-5), r)
                .rgb
                .map(|v| v as f32)
        })
        .collect();
    EnvMap::new(grid, texels).expect("one value per texel")
}

#[test]
fn the_hdr_and_exr_sunsets_prefilter_alike() {
    // The same scene in two formats (tests/data/README.md). The EXR's maker
    // decoded RGBE without Radiance's + 0.5, about 0.46 % low (measured in
    // io's tests), and stored half floats: prefiltered maps agree to about
    // that, and an upside-down map does not. One side is the library's
    // prefilter of the HDR file, the other the f64 twin (tests/common, its
    // own geometry) of the EXR file, so that a prefilter bug cannot cancel
    // out (both sides through the library's accurate path, a kernel that
    // dropped the rows' solid angles passed). Measured: 0.48 % for
    // irradiance, 0.50 % at s = 10, 0.61 % at s = 80; allowed 0.8 %.
    let hdr = read_probe("samples/venice_sunset_1k.hdr");
    let exr = read_probe("tests/data/sunset.exr");
    let twin = Twin::new(&exr);
    let options = Options::default();
    for (lobe, grid) in [
        (Lobe::Irradiance, Grid::equirect(8)),
        (Lobe::Phong { shininess: 10.0 }, Grid::Cube { size: 4 }),
        (Lobe::Phong { shininess: 80.0 }, Grid::equirect(8)),
    ] {
        let a = prefilter(&hdr, lobe, grid, &options, &NoProgress).map;
        let b = twin_map(&twin, lobe, grid);
        let err = rel_rmse(&a, &b);
        eprintln!("{lobe:?}: hdr (prefilter) vs exr (twin) relative RMSE {err:.2e}");
        assert!(err < 0.008, "{lobe:?}: relative RMSE {err}");
        // The same map mirrored top to bottom is far off: the test can fail.
        let mirrored = EnvMap::from_fn(grid, |d| a.sample(glam::DVec3::new(d.x, -d.y, d.z)));
        assert!(rel_rmse(&mirrored, &b) > 10.0 * err, "{lobe:?}");
    }
}
