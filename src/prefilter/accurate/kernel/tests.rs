//! The kernel against its plain `f64` twin, every instruction-set path
//! against the others bit for bit, and the fixed folding schedule.

use super::*;
use crate::prefilter::accurate::power::{Narrow, MAX_SERIES_TERMS};

#[test]
fn narrow_cone_powers_are_as_accurate_as_the_general_path() {
    // c^e = c^n c0^f (1 + v)^f by the short series, against f64 powf
    // over each plan's whole cone, for the cmft ladder's real exponents
    // and cones narrow enough for the plan: within the general path's
    // 3e-6 plus the repeated squaring's rounding, n 2^-24 (the error
    // that c's own rounding already has).
    let mut planned = 0;
    for e in [1.5f32, 10.8, 22.5, 48.6, 106.5, 232.9, 1000.25, 4000.5] {
        for cmin in [0.25f32, 0.5, 0.6, 0.8, 0.9, 0.95, 0.99, 0.999, 0.99999] {
            // The kernel's cut-off is never below the flush, c^e >= 2^-80.
            let cmin = cmin.max(2f32.powf(-80.0 / e));
            let Some(plan) = Narrow::plan(cmin, e) else {
                continue;
            };
            planned += 1;
            assert!(plan.terms <= MAX_SERIES_TERMS);
            assert_eq!(plan.n as f32 + plan.f, e);
            let n = plan.n as f64;
            let tol = 3e-6 + n * f64::from(f32::EPSILON) / 2.0;
            let args = PowerArgs {
                narrow: plan,
                ..PowerArgs::new(e, 0)
            };
            for k in 0..=2000 {
                let c = cmin + (1.0 - cmin) * k as f32 / 2000.0;
                let want = (c as f64).powf(e as f64);
                let got = narrow_pow_one(c, &args) as f64;
                assert!(
                    ((got - want) / want).abs() < tol,
                    "{c}^{e} (plan {plan:?}): {got} vs {want}"
                );
            }
        }
    }
    // Too wide a cone or too small an exponent takes the general path.
    assert!(planned >= 20, "{planned} plans");
    assert_eq!(Narrow::plan(0.5, 232.9), None);
    assert_eq!(Narrow::plan(0.99, 0.5), None);
    // s = 2000.5 on c >= 0.6 (vmax = 0.25): 16 multiplies and 11 terms
    // (0.5 0.25^12 / (12 0.5625) = 4.4e-9), 29 operations in all.
    assert_eq!(Narrow::plan(0.6, 2000.5), None);
    // The series lengths follow the bound f vmax^(K+1) / ((K+1) (1 -
    // vmax)^2) <= 2^-27 = 7.45e-9, vmax = (1 - cmin) / (1 + cmin): for
    // s = 232.9 (f = 0.9) on cmin = 0.999, K = 1 leaves 1.1e-7 and
    // K = 2 3.8e-11; on cmin = 0.9518 (cmft's level 1), K = 3 leaves
    // 8.8e-8 and K = 4 1.7e-9.
    let terms = |cmin: f32, e: f32| Narrow::plan(cmin, e).map(|p| p.terms);
    assert_eq!(terms(0.999, 232.9), Some(2));
    assert_eq!(terms(0.9518, 232.9), Some(4));
    // s = 106 from a 256 cube (cmin 0.897, f = 0.03): K = 3 leaves
    // 7.3e-8 and K = 4 3.2e-9; with nine multiplies, 15 operations.
    assert_eq!(terms(0.897, 106.03), Some(4));
    // A wide cone: s = 22.53 on cmin = 0.61 (cmft's level 4), K = 10
    // leaves 1.4e-8 and K = 11 3.1e-9: 19 operations, under the general
    // path's 30.
    assert_eq!(terms(0.61, 22.53), Some(11));
}

/// One lane of the kernel's narrow-cone power (the kernel's code, on a
/// chunk whose lanes all hold `c`).
fn narrow_pow_one(c: f32, args: &PowerArgs) -> f32 {
    let texels_of = vec![c; 2 * LANES];
    let ones = vec![1.0f32; 2 * LANES];
    let zeros = vec![0.0f32; 2 * LANES];
    let texels = Texels {
        a: &ones,
        b: &zeros,
        z: None,
        dw: None,
        red: &texels_of,
        green: &texels_of,
        blue: &texels_of,
    };
    // c = 1 * a: p = c, a = 1; the weight is c^e times scale 1.
    let span = Span {
        p: c,
        q: 0.0,
        r: 0.0,
        scale: 1.0,
        ab: 0,
        first: 0,
        len: 1,
    };
    let mut acc = Accumulator::new();
    spans_loop::<false, NARROW, false, false, false>(
        &mut acc,
        0.0,
        args,
        &texels,
        &[],
        &[],
        &[span],
    );
    acc.flush();
    acc.weight as f32
}

/// The plain `f64` sums over one span, for the pseudo-random arrays.
fn plain_sums(cut: &WeightRule, texels: &Texels, span: &Span) -> (f64, [f64; 3], u64) {
    let mut w = 0.0;
    let mut rgb = [0.0; 3];
    let mut n = 0;
    for t in 0..span.len {
        let (i, k) = (span.ab + t, span.first + t);
        let z = texels.z.map_or(1.0, |z| z[i]);
        let mut c = (span.p * texels.a[i] + span.q * texels.b[i] + span.r * z) as f64;
        let mut kept = c >= cut.cmin as f64;
        if let Power::GgxNear(_) = cut.power {
            // For unit vectors r . w = 1 - |w - r|^2 / 2: the cosine
            // from the distance, in f64.
            let d = [
                texels.a[i] as f64 - span.p as f64,
                texels.b[i] as f64 - span.q as f64,
                z as f64 - span.r as f64,
            ];
            let d2: f64 = d.iter().map(|x| x * x).sum();
            (c, kept) = (1.0 - d2 / 2.0, d2 <= cut.d2max as f64);
        }
        if kept {
            let lobe = match cut.power {
                Power::Linear => c,
                Power::Integer(n) => c.powf(n as f64),
                Power::Real(e) => c.powf(e as f64),
                Power::Ggx(h) | Power::GgxNear(h) => {
                    let u = 1.0 + h as f64 * (1.0 - c);
                    c / (u * u)
                }
            };
            // With per-texel solid angles the channels hold L dw.
            let (weight, per_radiance) = match texels.dw {
                Some(d) => (lobe * d[k] as f64, lobe),
                None => (lobe * span.scale as f64, lobe * span.scale as f64),
            };
            w += weight;
            rgb[0] += per_radiance * texels.red[k] as f64;
            rgb[1] += per_radiance * texels.green[k] as f64;
            rgb[2] += per_radiance * texels.blue[k] as f64;
            n += 1;
        }
    }
    (w, rgb, n)
}

type AddSpans = fn(&mut Accumulator, &WeightRule, &Texels, &[Span]);

fn run(add: AddSpans, cut: &WeightRule, texels: &Texels, spans: &[Span]) -> Accumulator {
    let mut acc = Accumulator::new();
    add(&mut acc, cut, texels, spans);
    acc.flush();
    acc
}

#[test]
fn every_path_agrees_bit_for_bit_and_with_the_plain_sum() {
    // Pseudo-random arrays, spans of every length round a lane
    // multiple, and the same spans twice so that lanes carry over.
    let mut seed = 12345u32;
    let mut next = move || {
        seed = seed.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
        (seed >> 8) as f32 / (1u32 << 24) as f32
    };
    let n = 3000;
    let v: Vec<Vec<f32>> = (0..7)
        .map(|_| (0..n + LANES).map(|_| next()).collect())
        .collect();
    // Lengths round the chunk (32) and the pair (64): a pair alone, a
    // pair cut short, a short chunk alone, and each after whole pairs.
    for len in [0usize, 1, 5, 15, 16, 17, 33, 64, 96, 100, 129, 1000] {
        // Per-texel solid angles without and with the third factor z.
        for (power, cmin, per_texel, third) in [
            (Power::Linear, 0.1, false, false),
            (Power::Linear, 0.1, true, true),
            (Power::Real(7.5), 0.3, true, false),
            (Power::Real(7.5), 0.2, true, true),
            (Power::Real(300.0), 0.9, false, false),
            // The narrow-cone series (Narrow::plan takes these).
            (Power::Real(232.9), 0.96, true, true),
            (Power::Real(40.5), 0.9, false, false),
            (Power::Integer(80), 0.5, true, false),
            (Power::Integer(80), 0.4, true, true),
            (Power::Integer(1000), 0.95, false, false),
            (Power::Ggx(0.0), 0.1, true, false),
            (Power::Ggx(40.0), 0.3, false, false),
            (Power::Ggx(40.0), 0.3, true, true),
            (Power::Ggx(5000.0), 0.9, true, false),
            // The distance form (d2 <= 0.6 and 0.2 of the arrays'
            // d2 in [0, 1.3)).
            (Power::GgxNear(40.0), 0.7, true, true),
            (Power::GgxNear(5000.0), 0.9, true, true),
        ] {
            let cut = match power {
                Power::GgxNear(h) => WeightRule::ggx_near(cmin as f64, h),
                _ => WeightRule::new(cmin, power),
            };
            let texels = Texels {
                a: &v[0],
                b: &v[1],
                z: third.then_some(&v[6][..]),
                dw: per_texel.then_some(&v[2][..]),
                red: &v[3],
                green: &v[4],
                blue: &v[5],
            };
            // Cosines in [0.1, 1), as on the sphere.
            let span = |ab, first| Span {
                p: 0.5,
                q: 0.4,
                r: 0.1,
                scale: 0.25,
                ab,
                first,
                len,
            };
            let spans = [span(3, 1000), span(0, 7)];
            // Every path this CPU has, the library's dispatch included, and
            // the AVX2 kernel paired as on AVX-512: all bit for bit the
            // portable one's (the same fused multiply-adds everywhere).
            let portable = run(add_spans_portable, &cut, &texels, &spans);
            let mut paths = vec![(
                "dispatch",
                run(Accumulator::add_spans, &cut, &texels, &spans),
            )];
            #[cfg(target_arch = "x86_64")]
            if simd::available().contains(&Level::Avx2) {
                // SAFETY: `available` lists AVX2 only where the CPU has
                // AVX2 and FMA.
                #[allow(unsafe_code)]
                paths.extend(unsafe {
                    [
                        (
                            "avx2",
                            run(
                                |a, c, t, s| add_spans_avx2(a, c, t, s),
                                &cut,
                                &texels,
                                &spans,
                            ),
                        ),
                        (
                            "avx2 paired",
                            run(
                                |a, c, t, s| add_spans_avx2_paired(a, c, t, s),
                                &cut,
                                &texels,
                                &spans,
                            ),
                        ),
                    ]
                });
            }
            #[cfg(target_arch = "x86_64")]
            if simd::available().contains(&Level::Avx512) {
                // SAFETY: `available` lists AVX-512 only where the CPU has
                // AVX-512F and FMA.
                #[allow(unsafe_code)]
                paths.push((
                    "avx512",
                    run(
                        |a, c, t, s| unsafe { add_spans_avx512(a, c, t, s) },
                        &cut,
                        &texels,
                        &spans,
                    ),
                ));
            }
            for (name, acc) in &paths {
                assert_eq!(
                    (acc.weight.to_bits(), acc.rgb.map(f64::to_bits), acc.in_cone),
                    (
                        portable.weight.to_bits(),
                        portable.rgb.map(f64::to_bits),
                        portable.in_cone
                    ),
                    "{name} against portable, {power:?}, len = {len}"
                );
            }
            let fast = &paths[0].1;
            let (mut w, mut rgb, mut cnt) = (0.0, [0.0; 3], 0);
            for s in &spans {
                let (sw, srgb, scnt) = plain_sums(&cut, &texels, s);
                w += sw;
                cnt += scnt;
                for c in 0..3 {
                    rgb[c] += srgb[c];
                }
            }
            // A cosine differs from the plain sum's by a rounding or two
            // (fused or not), which the power e amplifies: allow
            // 1e-6 + e * 2.4e-7 relative.
            let e = match power {
                Power::Linear => 1.0,
                Power::Integer(n) => n as f64,
                Power::Real(e) => e as f64,
                // d ln k / dc at c = 1: 1 + 2 h.
                Power::Ggx(h) | Power::GgxNear(h) => 1.0 + 2.0 * h as f64,
            };
            let tol = 1e-6 + e * 2.4e-7;
            for acc in [fast, &portable] {
                assert_eq!(acc.in_cone, cnt);
                assert_eq!(acc.evaluated, 2 * len as u64);
                assert!(
                    (acc.weight - w).abs() <= tol * w + 1e-30,
                    "{} vs {w}",
                    acc.weight
                );
                for (got, want) in acc.rgb.iter().zip(rgb) {
                    assert!((got - want).abs() <= tol * want + 1e-30);
                }
            }
        }
    }
}

#[test]
fn lanes_fold_into_f64_on_a_fixed_schedule() {
    // The f32 lanes are folded into the f64 totals once FLUSH_TEXELS
    // texels have been added since the last fold: a schedule fixed by
    // the spans alone (so the bits depend on nothing else) that bounds
    // the f32 rounding. Folding more often passes every accuracy test,
    // so the schedule is pinned here: spans of 1000 texels fold after
    // the third (3000 >= 2048), not before, and start counting again.
    let values = vec![0.5f32; 1000 + LANES];
    let texels = Texels {
        a: &values,
        b: &values,
        z: None,
        dw: None,
        red: &values,
        green: &values,
        blue: &values,
    };
    let cut = WeightRule::new(0.0, Power::Linear);
    let span = Span {
        p: 0.5,
        q: 0.4,
        r: 0.1,
        scale: 0.25,
        ab: 0,
        first: 0,
        len: 1000,
    };
    let mut acc = Accumulator::new();
    let mut folded = 0.0;
    for (spans, pending, folds) in [
        (1, 1000, false),
        (2, 2000, false),
        (3, 0, true),
        (4, 1000, false),
    ] {
        acc.add_spans(&cut, &texels, &[span]);
        assert_eq!(acc.pending, pending, "after {spans} spans");
        if folds {
            assert!(acc.weight > folded, "after {spans} spans: not folded");
            folded = acc.weight;
        } else {
            assert_eq!(acc.weight, folded, "after {spans} spans: folded too early");
        }
    }
    assert_eq!(FLUSH_TEXELS, 2048);
}
