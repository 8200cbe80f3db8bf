//! How the kernel forms a lobe's weight `k(c)` from a texel's cosine `c`:
//! the [`WeightRule`] of a run (its cut-off and [`Power`]), the narrow-cone
//! series ([`Narrow`]) and the `f32` `exp2` / `log2` behind real powers.
//!
//! Rules:
//!
//! - Every function here is written with the kernel's `madd`, so at every
//!   instruction-set level it is the same fused multiply-adds (`kernel.rs`).
//! - `c^e` is `exp2(e log2 c)` with both functions written out in plain
//!   arithmetic so that the compiler vectorises them; their error is about
//!   1e-7 relative (fits derived by `scripts/fit_pow.py`, checked in the
//!   tests against the standard library).
//! - On a cone of `cmin >= 1/4` short enough for it, a real power is `c^n
//!   c^f` instead, by repeated squaring and one binomial series about the
//!   cone's middle whose truncation is bounded below `2^-27` (see
//!   [`Narrow`]): about half the CPU time of `exp2(e log2 c)` on the cmft
//!   ladder's real exponents (`cargo bench --bench prefilter -- "chain
//!   cmft accurate"`).
//! - GGX sharper than `f32` cosines resolve takes its weight from the
//!   distance to the axis ([`Power::GgxNear`]).

use super::kernel::madd;

/// How the kernel weighs a texel: the cut-off cosine (`c < cmin` is
/// skipped) and the lobe's power, with the narrow-cone plan for a real
/// power made once ([`WeightRule::new`]), not on every call. (The run's
/// cut-off cone, which also says which spans to read, is
/// `accurate::RunCutoff`.)
#[derive(Clone, Copy, Debug)]
pub(crate) struct WeightRule {
    pub cmin: f32,
    pub power: Power,
    pub(super) narrow: Option<Narrow>,
    /// [`Power::GgxNear`]'s cut-off, `2 (1 - cmin)` rounded once from `f64`.
    pub(super) d2max: f32,
}

impl WeightRule {
    /// Whether a real power takes the narrow-cone series ([`Narrow`])
    /// rather than `exp2(e log2 c)`.
    pub(crate) fn takes_series(&self) -> bool {
        self.narrow.is_some()
    }

    pub(crate) fn new(cmin: f32, power: Power) -> WeightRule {
        let narrow = match power {
            Power::Real(e) => Narrow::plan(cmin, e),
            _ => None,
        };
        WeightRule {
            cmin,
            power,
            narrow,
            d2max: 2.0 * (1.0 - cmin),
        }
    }

    /// The cut of [`Power::GgxNear`] for GGX's `h` at the cut-off cosine
    /// `cmin` (in `f64`, so that `1 - cmin` keeps its digits).
    pub(crate) fn ggx_near(cmin: f64, h: f32) -> WeightRule {
        WeightRule {
            cmin: cmin as f32,
            power: Power::GgxNear(h),
            narrow: None,
            d2max: (2.0 * (1.0 - cmin)) as f32,
        }
    }
}

/// The lobe's cosine power, by how the kernel evaluates it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) enum Power {
    /// `k(c) = c`: irradiance and `s = 1`, no transcendental work.
    Linear,
    /// `k(c) = c^n` for a whole `n` in `2..=`[`MAX_INTEGER_POWER`], by
    /// repeated squaring: at most 24 multiplies instead of a logarithm and
    /// an exponential (about 30 operations), and as accurate (the rounding
    /// of `c` itself, amplified `n` times, dominates both).
    Integer(u32),
    /// `k(c) = c^e` for any real `e > 0`, as `exp2(e log2 c)`.
    Real(f32),
    /// The GGX lobe relative to its peak, `k(c) = c / (1 + h (1 - c))^2`
    /// (`lobe.rs`, `ggx.rs`): a multiply-add, a multiply and a division,
    /// cheaper than a real power.
    Ggx(f32),
    /// The same lobe from the distance to the axis, `1 - c = d2 / 2` with
    /// `d2 = |w - r|^2` from the gathered directions (the span's `p, q, r`
    /// are the axis, and [`Texels::z`] must be given): `k = (1 - d2 / 2) /
    /// (1 + h d2 / 2)^2`, kept where `d2 <= 2 (1 - cmin)`. Near `c = 1`
    /// the distance keeps its relative precision where `1 - c` from an
    /// `f32` cosine has none left (`Lobe::f32_distances_suffice`).
    GgxNear(f32),
}

/// Largest exponent evaluated by repeated squaring.
pub(crate) const MAX_INTEGER_POWER: u32 = 4096;

impl Power {
    /// How the kernel evaluates `c^e`.
    pub(crate) fn of(e: f64) -> Power {
        if e == 1.0 {
            Power::Linear
        } else if e.fract() == 0.0 && (2.0..=MAX_INTEGER_POWER as f64).contains(&e) {
            Power::Integer(e as u32)
        } else {
            Power::Real(e as f32)
        }
    }
}

/// `c^e` on a cone `[cmin, 1]`, `cmin >= 1/4`, for a real `e` with whole
/// part `n >= 1` and fraction `f` in `(0, 1)`: `c^e = c^n c^f`, with `c^n`
/// by repeated squaring and `c^f` by its binomial series about the middle
/// of the cone, `c0 = (1 + cmin) / 2`: with `v = c / c0 - 1` (one
/// multiply-add), `c^f = c0^f (1 + v)^f = sum_k c0^f a_k v^k`, `a_0 = 1`,
/// `a_k = a_(k-1) (f - k + 1) / k`, cut after `K` terms (Horner: `K`
/// multiply-adds). Cheaper than `exp2(e log2 c)` where few terms suffice:
/// the `log2` and `exp2` fits need 9 and 7 terms plus range reductions on
/// any `c`.
///
/// Truncation bound (`|v| <= vmax = (1 - cmin) / (1 + cmin) < 1`): `|a_k| =
/// f (1 - f) (2 - f) ... (k - 1 - f) / k! <= f / k`, so the terms past `K`
/// sum to at most `c0^f f vmax^(K+1) / ((K+1) (1 - vmax))`, relative to
/// `c^f >= c0^f (1 - vmax)` at most `f vmax^(K+1) / ((K+1) (1 - vmax)^2)`,
/// held below [`SERIES_ERROR`]: under the `f32` rounding of the result's
/// factors, so the power is as accurate as the general path's (the
/// rounding of `c`, amplified `e` times, stays the floor; `v`'s own
/// rounding, `2^-24` absolute, moves `c^f` by `f 2^-24` relative).
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) struct Narrow {
    pub(super) n: u32,
    pub(super) f: f32,
    /// The expansion point `c0` and `1 / c0`.
    pub(super) c0: f64,
    pub(super) inv_c0: f32,
    /// `c0^f a_K` first, `c0^f a_0` last (`terms + 1` coefficients used).
    pub(super) series: [f32; MAX_SERIES_TERMS + 1],
    pub(super) terms: usize,
}

/// Bound on the series' relative truncation error (`2^-27`).
const SERIES_ERROR: f64 = 1.0 / (1u64 << 27) as f64;

/// Most vector operations per chunk for the narrow path, four fifths of
/// the general path's 30 or so: `log2` (five on the bits, nine
/// multiply-adds), the product with `e`, and `exp2` (eight on the range,
/// six multiply-adds, the scaling). At about equal counts its longer
/// dependency chain (the squarings) lost: s = 106 from a 256 cube (then by
/// two series, 8 log and 6 exp terms) ran slower than the general path
/// (`cargo bench --bench prefilter -- "chain cmft accurate"`).
const NARROW_MAX_OPS: usize = 24;

/// Most terms of the series before the general path is cheaper.
pub(super) const MAX_SERIES_TERMS: usize = 12;

impl Narrow {
    /// The plan for `c^e` on `[cmin, 1]`, or `None` where the series
    /// would need more than [`MAX_SERIES_TERMS`] terms, or the whole plan
    /// more than [`NARROW_MAX_OPS`] operations (or `e < 1`).
    pub(super) fn plan(cmin: f32, e: f32) -> Option<Narrow> {
        let (cmin, e64) = (cmin as f64, e as f64);
        if !((1.0..=MAX_INTEGER_POWER as f64).contains(&e64) && (0.25..1.0).contains(&cmin)) {
            return None;
        }
        let n = e64.floor();
        let f = e64 - n;
        let c0 = (1.0 + cmin) / 2.0;
        let vmax = (1.0 - cmin) / (1.0 + cmin);
        let terms = (1..=MAX_SERIES_TERMS).find(|&k| {
            f * vmax.powi(k as i32 + 1) / ((k + 1) as f64 * (1.0 - vmax).powi(2)) <= SERIES_ERROR
        })?;
        let whole = n as u32;
        // Vector operations per chunk: the squarings and multiplies of c^n
        // (the lowest set bit starts the product), v, the series'
        // multiply-adds and the final product.
        let squarings = 31 - whole.leading_zeros();
        let ops = (squarings + whole.count_ones() - 1) as usize + terms + 2;
        if ops > NARROW_MAX_OPS {
            return None;
        }
        let mut coefficients = [0.0f64; MAX_SERIES_TERMS + 1];
        coefficients[0] = c0.powf(f);
        for k in 1..=terms {
            coefficients[k] = coefficients[k - 1] * (f - k as f64 + 1.0) / k as f64;
        }
        let mut series = [0.0f32; MAX_SERIES_TERMS + 1];
        for (i, a) in coefficients[..=terms].iter().rev().enumerate() {
            series[i] = *a as f32;
        }
        Some(Narrow {
            n: whole,
            f: f as f32,
            c0,
            inv_c0: (1.0 / c0) as f32,
            series,
            terms,
        })
    }
}

/// What the power modes need besides `c`: the real exponent (or GGX's
/// `h`), the whole exponent, and the narrow plan.
#[derive(Clone, Copy)]
pub(super) struct PowerArgs {
    pub(super) e: f32,
    pub(super) n: u32,
    pub(super) narrow: Narrow,
}

impl PowerArgs {
    pub(super) fn new(e: f32, n: u32) -> PowerArgs {
        PowerArgs {
            e,
            n,
            narrow: Narrow {
                n: 0,
                f: 0.0,
                c0: 1.0,
                inv_c0: 1.0,
                series: [0.0; MAX_SERIES_TERMS + 1],
                terms: 0,
            },
        }
    }
}

/// `x^e` for `x` in `(0, 1]` (a little above 1 is fine) and `e > 0`.
#[inline(always)]
pub(crate) fn pow<const FMA: bool>(x: f32, e: f32) -> f32 {
    exp2::<FMA>(e * log2::<FMA>(x))
}

/// Bits of `sqrt(1/2)`: subtracting them splits `x = 2^k m` with
/// `m` in `[sqrt(1/2), sqrt(2))` using integer arithmetic only.
const SQRT_HALF_BITS: i32 = 0x3f35_04f3;

/// `log2(1 + x) / x` on `1 + x` in `[sqrt(1/2), sqrt(2))`, highest power
/// first: a near-minimax fit of relative error (`scripts/fit_pow.py`
/// derives it), worst 1.0e-7 in `f32` arithmetic.
const LOG2_POLY: [f32; 9] = [
    0.125_837_01,
    -0.207_269_74,
    0.215_715_6,
    -0.238_944_83,
    0.287_916_24,
    -0.360_703_68,
    0.480_910_63,
    -0.721_347_33,
    // The fit's constant term rounds to log2(e) in f32, as it must.
    std::f32::consts::LOG2_E,
];

/// `2^f` on `f` in `[-1/2, 1/2]`, highest power first; derived like
/// [`LOG2_POLY`], worst 7.6e-8 relative, and exactly 1 at `f = 0`.
const EXP2_POLY: [f32; 7] = [
    1.534_581_2e-4,
    1.339_993_1e-3,
    9.618_489e-3,
    5.550_328_6e-2,
    0.240_226_46,
    // Rounds to ln 2 in f32, the Taylor coefficient.
    std::f32::consts::LN_2,
    1.0,
];

#[inline(always)]
fn horner<const FMA: bool, const N: usize>(poly: &[f32; N], x: f32) -> f32 {
    let mut acc = poly[0];
    for &c in &poly[1..] {
        acc = madd::<FMA>(acc, x, c);
    }
    acc
}

/// `log2 x` for positive normal `x`: with `x = 2^k (1 + m)`,
/// `log2 x = k + m P(m)`. No division, so it leaves the multiply ports free.
#[inline(always)]
pub(crate) fn log2<const FMA: bool>(x: f32) -> f32 {
    let bits = x.to_bits() as i32;
    let k = bits.wrapping_sub(SQRT_HALF_BITS) >> 23;
    let m = f32::from_bits(bits.wrapping_sub(k << 23) as u32) - 1.0;
    madd::<FMA>(m, horner::<FMA, 9>(&LOG2_POLY, m), k as f32)
}

/// `1.5 * 2^23`: adding and subtracting it rounds an `f32` of magnitude
/// below `2^22` to the nearest integer, and leaves that integer in the low
/// mantissa bits of the sum.
const ROUNDER: f32 = 12_582_912.0;

/// `2^y` for `y <= 126`, and exactly 0 below `-126` (no subnormals): with
/// `y = n + f`, `n` the nearest integer, `2^f` from [`EXP2_POLY`] and `2^n`
/// built in the exponent bits. The caller makes sure a flushed weight is
/// negligible next to the lobe's peak (see `accurate/mod.rs`).
#[inline(always)]
pub(crate) fn exp2<const FMA: bool>(y: f32) -> f32 {
    let flushed = y < -126.0;
    let y = y.max(-126.0);
    let shifted = y + ROUNDER;
    let n = shifted - ROUNDER;
    let n_bits = (shifted.to_bits() as i32).wrapping_sub(ROUNDER.to_bits() as i32);
    let value = horner::<FMA, 7>(&EXP2_POLY, y - n) * f32::from_bits(((n_bits + 127) << 23) as u32);
    if flushed {
        0.0
    } else {
        value
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn log2_and_exp2_match_the_library_to_1e7() {
        let mut x = 1e-30f32;
        while x < 1.5 {
            let want = (x as f64).log2();
            // Relative, also near x = 1 where m - 1 is exact (Sterbenz).
            for got in [log2::<false>(x) as f64, log2::<true>(x) as f64] {
                assert!(
                    (got - want).abs() <= 2e-7 * want.abs() + 1e-12,
                    "log2({x}) = {got}, want {want}"
                );
            }
            x *= 1.0173;
        }
        assert_eq!((exp2::<false>(-126.5), exp2::<true>(-1000.0)), (0.0, 0.0));
        let mut y = -126.0f32;
        while y < 2.0 {
            let want = (y as f64).exp2();
            for got in [exp2::<false>(y) as f64, exp2::<true>(y) as f64] {
                assert!(
                    ((got - want) / want).abs() < 2e-7,
                    "exp2({y}) = {got}, want {want}"
                );
            }
            y += 0.01234;
        }
    }

    #[test]
    fn pow_is_accurate_where_the_lobes_live() {
        // Relative error of c^e over the bounded cone (c^e >= 1e-7): the
        // f32 rounding of e log2 c dominates, about 1e-7 * |log2 c^e| <= 3e-6.
        for e in [1.0f32, 2.5, 10.0, 80.0, 320.0, 1000.0, 5000.0] {
            let cmin = 1e-7f64.powf(1.0 / e as f64) as f32;
            for k in 0..=1000 {
                let c = cmin + (1.0 - cmin) * k as f32 / 1000.0;
                let want = (c as f64).powf(e as f64);
                let got = pow::<false>(c, e) as f64;
                assert!(((pow::<true>(c, e) as f64 - want) / want).abs() < 3e-6);
                assert!(
                    ((got - want) / want).abs() < 3e-6,
                    "{c}^{e}: {got} vs {want}"
                );
            }
        }
        assert_eq!(pow::<false>(1.0, 80.0), 1.0);
    }

    #[test]
    fn narrow_plans_truncate_their_series_below_the_bound() {
        // In f64, so that only the truncation counts: c^f against the
        // plan's K + 1 terms of the binomial series about its c0, with the
        // coefficients binom(f, k) = f (f - 1) ... (f - k + 1) / k! formed
        // here, over the whole cone; within SERIES_ERROR relative. A term
        // count or an expansion point that the bound does not justify
        // fails here, below the f32 rounding the kernel test sees.
        let mut planned = 0;
        for e in [1.5f32, 10.8, 20.2, 22.53, 48.6, 106.03, 232.9, 1000.25] {
            for cmin in [0.25f32, 0.4, 0.58, 0.61, 0.8, 0.897, 0.9518, 0.999] {
                let Some(plan) = Narrow::plan(cmin, e) else {
                    continue;
                };
                planned += 1;
                let f = e as f64 - (e as f64).floor();
                let binomial =
                    |k: usize| -> f64 { (0..k).map(|j| (f - j as f64) / (j + 1) as f64).product() };
                for i in 0..=1000 {
                    let c = cmin as f64 + (1.0 - cmin as f64) * i as f64 / 1000.0;
                    let v = c / plan.c0 - 1.0;
                    let series: f64 = (0..=plan.terms)
                        .map(|k| binomial(k) * v.powi(k as i32))
                        .sum();
                    let got = plan.c0.powf(f) * series;
                    let want = c.powf(f);
                    assert!(
                        ((got - want) / want).abs() <= SERIES_ERROR,
                        "{c}^{f} (e = {e}, cmin = {cmin}, {} terms): {got} vs {want}",
                        plan.terms
                    );
                }
            }
        }
        assert!(planned >= 20, "{planned} plans");
    }
}
