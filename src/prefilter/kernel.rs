//! The inner loop of the accurate method: the lobe-weighted sums over one
//! contiguous run ("span") of input texels.
//!
//! Input texels are stored as structure-of-arrays. A texel's cosine to the
//! lobe axis is written as `c = p a + q b + r` with per-texel `a`, `b` and
//! per-span constants `p`, `q`, `r` (see `accurate.rs` for what they are on
//! each layout), or as `c = p a + q b + r z` with a third per-texel factor
//! `z` (a tile's gathered texels, whose `(a, b, z)` is the direction), so a
//! span streams five to seven `f32` arrays and nothing else.
//!
//! The loop runs over [`LANES`] independent accumulators and the span's tail
//! goes through the same per-lane arithmetic, so the result depends only on
//! the span and the instruction set, never on threads or scheduling. On
//! AVX-512 whole chunks form their powers two at a time ([`PAIR`]); on
//! AVX2, with half the registers, one at a time. Whole chunks skip the
//! test for lanes past the span's end; only the last chunk or pair is
//! masked. With
//! per-texel solid angles the radiance comes already multiplied by them, so
//! a texel's weight `k` goes into the four sums by four multiply-adds. The
//! AVX2 and AVX-512 builds (chosen at run time, both with fused
//! multiply-adds) give identical bits; the portable build, without fused
//! multiply-adds, differs from them in the last bits only.
//!
//! `c^e` is `exp2(e log2 c)` with both functions written out in plain
//! arithmetic so that the compiler vectorises them; their error is about
//! 1e-7 relative (fits derived by `scripts/fit_pow.py`, checked in the
//! tests against the standard library). On a cone of `cmin >= 1/4` short
//! enough for it, a real power is `c^n c^f` instead, by repeated squaring
//! and one binomial series about the cone's middle whose truncation is
//! bounded below `2^-27` (see [`Narrow`]): the cmft ladder's s = 232.9 at
//! 128 took about half the CPU time of `exp2(e log2 c)`. GGX sharper than
//! `f32` cosines resolve takes its weight from the distance to the axis
//! ([`Power::GgxNear`]).

/// Independent accumulators per span, and texels per chunk: two AVX-512
/// registers, four AVX2 ones. Two registers' worth, not one, because a
/// chunk is a long chain of dependent multiplies (`c^80` is seven
/// squarings deep), and two independent chains fill the pipeline: with
/// `cargo bench --bench prefilter -- Tolerance`, 32 lanes took 0.68-0.98
/// of the time of 16 over all 15 bounded cases (the cube -> cube job 4.58
/// and 5.09 s against 5.23 s), and 64 lanes were slower than 32 in all
/// but one.
pub(crate) const LANES: usize = 32;

/// The whole input as the kernel reads it: the per-texel factors of the
/// cosine (two or three), optionally each texel's solid angle, and the
/// radiance channels.
///
/// A span's last chunk is loaded whole and its lanes past the span's end
/// are masked off, so every array carries [`LANES`] texels of padding at
/// its end.
#[derive(Clone, Copy)]
pub(crate) struct Texels<'a> {
    pub a: &'a [f32],
    pub b: &'a [f32],
    /// The third per-texel factor, multiplying [`Span::r`]; with `None`
    /// `r` is a constant. Only given with per-texel solid angles.
    pub z: Option<&'a [f32]>,
    /// Per-texel solid angles, or `None` when every span has one
    /// ([`Span::scale`], an equirect row).
    pub dw: Option<&'a [f32]>,
    /// The radiance channels, each texel's already multiplied by its solid
    /// angle when [`Texels::dw`] is given (`L dw`: a weight is then one
    /// multiply-add into each sum, `k dw` and `k L dw`), and plain when the
    /// span's [`Span::scale`] is the solid angle.
    pub red: &'a [f32],
    pub green: &'a [f32],
    pub blue: &'a [f32],
}

/// One run of `len` texels: the cosine `c = p a + q b + r` (or `+ r z`,
/// see [`Texels::z`]) with `a`, `b`, `z` read from index `ab` on, radiance
/// and solid angles from index `first` on, every weight multiplied by
/// `scale`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Span {
    pub p: f32,
    pub q: f32,
    pub r: f32,
    pub scale: f32,
    pub ab: usize,
    pub first: usize,
    pub len: usize,
}

/// The cut-off cosine (`c < cmin` is skipped) and the lobe's power, with
/// the narrow-cone plan for a real power made once ([`Cut::new`]), not on
/// every call.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Cut {
    pub cmin: f32,
    pub power: Power,
    narrow: Option<Narrow>,
    /// [`Power::GgxNear`]'s cut-off, `2 (1 - cmin)` rounded once from `f64`.
    d2max: f32,
}

impl Cut {
    /// Whether a real power takes the narrow-cone series ([`Narrow`])
    /// rather than `exp2(e log2 c)`.
    pub(crate) fn takes_series(&self) -> bool {
        self.narrow.is_some()
    }

    pub(crate) fn new(cmin: f32, power: Power) -> Cut {
        let narrow = match power {
            Power::Real(e) => Narrow::plan(cmin, e),
            _ => None,
        };
        Cut {
            cmin,
            power,
            narrow,
            d2max: 2.0 * (1.0 - cmin),
        }
    }

    /// The cut of [`Power::GgxNear`] for GGX's `h` at the cut-off cosine
    /// `cmin` (in `f64`, so that `1 - cmin` keeps its digits).
    pub(crate) fn ggx_near(cmin: f64, h: f32) -> Cut {
        Cut {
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

/// The kernel's power evaluation modes, as const generic parameters.
const LINEAR: u8 = 0;
const INTEGER: u8 = 1;
const REAL: u8 = 2;
const GGX: u8 = 3;
/// A real power on a narrow cone (see [`Narrow`]).
const NARROW: u8 = 4;
/// GGX from the distance to the axis ([`Power::GgxNear`]).
const GGX_NEAR: u8 = 5;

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
struct Narrow {
    n: u32,
    f: f32,
    /// The expansion point `c0` and `1 / c0`.
    c0: f64,
    inv_c0: f32,
    /// `c0^f a_K` first, `c0^f a_0` last (`terms + 1` coefficients used).
    series: [f32; MAX_SERIES_TERMS + 1],
    terms: usize,
}

/// Bound on the series' relative truncation error (`2^-27`).
const SERIES_ERROR: f64 = 1.0 / (1u64 << 27) as f64;

/// Most vector operations per chunk for the narrow path, four fifths of
/// the general path's 30 or so: `log2` (five on the bits, nine
/// multiply-adds), the product with `e`, and `exp2` (eight on the range,
/// six multiply-adds, the scaling). At about equal counts its longer
/// dependency chain (the squarings) lost: s = 106 from a 256 cube (then by
/// two series, 8 log and 6 exp terms) ran 10-20 % slower than the general
/// path.
const NARROW_MAX_OPS: usize = 24;

/// Most terms of the series before the general path is cheaper.
const MAX_SERIES_TERMS: usize = 12;

impl Narrow {
    /// The plan for `c^e` on `[cmin, 1]`, or `None` where the series
    /// would need more than [`MAX_SERIES_TERMS`] terms, or the whole plan
    /// more than [`NARROW_MAX_OPS`] operations (or `e < 1`).
    fn plan(cmin: f32, e: f32) -> Option<Narrow> {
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
struct PowerArgs {
    e: f32,
    n: u32,
    narrow: Narrow,
}

impl PowerArgs {
    fn new(e: f32, n: u32) -> PowerArgs {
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

/// Sums of many spans: [`LANES`] `f32` accumulators per quantity, folded
/// into `f64` totals every [`FLUSH_TEXELS`] texels (a fixed schedule that
/// depends only on the spans, so the result stays deterministic), which
/// bounds the `f32` rounding to about 1e-6 relative whatever the map size.
pub(crate) struct Accumulator {
    lanes: Lanes,
    pending: usize,
    /// Weight sum, weighted radiance sums.
    pub weight: f64,
    pub rgb: [f64; 3],
    /// Texels looked at and texels inside the cone.
    pub evaluated: u64,
    pub in_cone: u64,
}

/// Texels summed in `f32` lanes before they are folded into `f64`.
pub(crate) const FLUSH_TEXELS: usize = 2048;

impl Accumulator {
    pub(crate) fn new() -> Accumulator {
        Accumulator {
            lanes: Lanes::ZERO,
            pending: 0,
            weight: 0.0,
            rgb: [0.0; 3],
            evaluated: 0,
            in_cone: 0,
        }
    }

    /// Adds the lobe-weighted sums over every span, in order.
    pub(crate) fn add_spans(&mut self, cut: &Cut, texels: &Texels, spans: &[Span]) {
        #[cfg(target_arch = "x86_64")]
        {
            let fma = std::arch::is_x86_feature_detected!("fma");
            if fma && std::arch::is_x86_feature_detected!("avx512f") {
                // SAFETY: the CPU has just been checked for the features the
                // function is compiled for.
                #[allow(unsafe_code)]
                return unsafe { add_spans_avx512(self, cut, texels, spans) };
            }
            if fma && std::arch::is_x86_feature_detected!("avx2") {
                // SAFETY: as above.
                #[allow(unsafe_code)]
                return unsafe { add_spans_avx2(self, cut, texels, spans) };
            }
        }
        add_spans_portable(self, cut, texels, spans)
    }

    /// Folds the lanes into the `f64` totals; call before reading them.
    pub(crate) fn flush(&mut self) {
        let l = &self.lanes;
        self.weight += reduce(&l.weight) as f64;
        self.rgb[0] += reduce(&l.red) as f64;
        self.rgb[1] += reduce(&l.green) as f64;
        self.rgb[2] += reduce(&l.blue) as f64;
        self.in_cone += l.in_cone.iter().map(|&n| u64::from(n)).sum::<u64>();
        self.lanes = Lanes::ZERO;
        self.pending = 0;
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,fma")]
fn add_spans_avx512(acc: &mut Accumulator, cut: &Cut, texels: &Texels, spans: &[Span]) {
    add_spans_with::<true, true>(acc, cut, texels, spans)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
fn add_spans_avx2(acc: &mut Accumulator, cut: &Cut, texels: &Texels, spans: &[Span]) {
    add_spans_with::<true, false>(acc, cut, texels, spans)
}

/// The AVX2 kernel with chunks paired as on AVX-512: the tests' check, on
/// any AVX2 machine, that pairing changes no bit.
#[cfg(all(test, target_arch = "x86_64"))]
#[target_feature(enable = "avx2,fma")]
fn add_spans_avx2_paired(acc: &mut Accumulator, cut: &Cut, texels: &Texels, spans: &[Span]) {
    add_spans_with::<true, true>(acc, cut, texels, spans)
}

/// The same loop for any CPU, with separate multiplies and adds (a
/// software fused multiply-add would be slower than either).
fn add_spans_portable(acc: &mut Accumulator, cut: &Cut, texels: &Texels, spans: &[Span]) {
    add_spans_with::<false, false>(acc, cut, texels, spans)
}

/// The kernel for one instruction set: `PAIRED` forms the powers of whole
/// chunks two at a time ([`PAIR`]).
#[inline(always)]
fn add_spans_with<const FMA: bool, const PAIRED: bool>(
    acc: &mut Accumulator,
    cut: &Cut,
    texels: &Texels,
    spans: &[Span],
) {
    let (cmin, t) = (cut.cmin, texels);
    debug_assert!(t.z.is_none() || t.dw.is_some(), "z comes with solid angles");
    let (mode, args) = match cut.power {
        Power::Linear => (LINEAR, PowerArgs::new(0.0, 0)),
        Power::Integer(n) => (INTEGER, PowerArgs::new(0.0, n)),
        Power::Real(e) => match cut.narrow {
            Some(narrow) => (
                NARROW,
                PowerArgs {
                    narrow,
                    ..PowerArgs::new(e, 0)
                },
            ),
            None => (REAL, PowerArgs::new(e, 0)),
        },
        // The lobe's parameter h travels in e's place (halved for the
        // distance form, whose d2 is twice 1 - c).
        Power::Ggx(h) => (GGX, PowerArgs::new(h, 0)),
        Power::GgxNear(h) => (GGX_NEAR, PowerArgs::new(0.5 * h, 0)),
    };
    // The distance form tests d2 against its own cut-off.
    let cmin = if mode == GGX_NEAR { cut.d2max } else { cmin };
    macro_rules! with_arrays {
        ($mode:expr) => {
            match (texels.dw, texels.z) {
                (None, _) => spans_loop::<FMA, { $mode }, false, false, PAIRED>(
                    acc,
                    cmin,
                    &args,
                    t,
                    &[],
                    &[],
                    spans,
                ),
                (Some(dw), None) => spans_loop::<FMA, { $mode }, true, false, PAIRED>(
                    acc,
                    cmin,
                    &args,
                    t,
                    dw,
                    &[],
                    spans,
                ),
                (Some(dw), Some(z)) => spans_loop::<FMA, { $mode }, true, true, PAIRED>(
                    acc, cmin, &args, t, dw, z, spans,
                ),
            }
        };
    }
    match mode {
        LINEAR => with_arrays!(LINEAR),
        INTEGER => with_arrays!(INTEGER),
        REAL => with_arrays!(REAL),
        NARROW => with_arrays!(NARROW),
        GGX_NEAR => {
            let (Some(dw), Some(z)) = (texels.dw, texels.z) else {
                panic!("the distance form needs gathered directions");
            };
            spans_loop::<FMA, GGX_NEAR, true, true, PAIRED>(acc, cmin, &args, t, dw, z, spans)
        }
        _ => with_arrays!(GGX),
    }
}

#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn spans_loop<
    const FMA: bool,
    const MODE: u8,
    const DW: bool,
    const Z: bool,
    const PAIRED: bool,
>(
    acc: &mut Accumulator,
    cmin: f32,
    args: &PowerArgs,
    texels: &Texels,
    dw: &[f32],
    z: &[f32],
    spans: &[Span],
) {
    // A local copy stays in registers; through the reference the compiler
    // stored every accumulator back on every chunk.
    let mut lanes = acc.lanes;
    for span in spans {
        let padded = padded_len(span.len);
        let ab = span.ab..span.ab + padded;
        let first = span.first..span.first + padded;
        let slices = Slices {
            a: &texels.a[ab.clone()],
            b: &texels.b[ab.clone()],
            z: if Z { &z[ab] } else { z },
            dw: if DW { &dw[first.clone()] } else { dw },
            red: &texels.red[first.clone()],
            green: &texels.green[first.clone()],
            blue: &texels.blue[first],
        };
        sums::<FMA, MODE, DW, Z, PAIRED>(&mut lanes, span, cmin, args, &slices);
        acc.evaluated += span.len as u64;
        acc.pending += span.len;
        if acc.pending >= FLUSH_TEXELS {
            acc.lanes = lanes;
            acc.flush();
            lanes = Lanes::ZERO;
        }
    }
    acc.lanes = lanes;
}

/// `len` rounded up to whole chunks of [`LANES`].
pub(crate) fn padded_len(len: usize) -> usize {
    len.div_ceil(LANES) * LANES
}

/// `a b + c`, fused when the instruction set has it.
#[inline(always)]
fn madd<const FMA: bool>(a: f32, b: f32, c: f32) -> f32 {
    if FMA {
        a.mul_add(b, c)
    } else {
        a * b + c
    }
}

/// The lane accumulators. The in-cone counts are 16-bit: half the
/// registers of 32-bit counts (on AVX2, s = 513 on one thread took 1.50 s
/// with 32-bit counts, 1.44 and 1.54 s with 16-bit: within the noise, kept
/// for the registers; without any count it took 1.30 s), and a lane takes
/// one texel in [`LANES`] between folds, so a
/// count stays below `(FLUSH_TEXELS + span) / LANES`, far from 65535 for
/// any row a map can have.
#[derive(Clone, Copy)]
struct Lanes {
    weight: [f32; LANES],
    red: [f32; LANES],
    green: [f32; LANES],
    blue: [f32; LANES],
    in_cone: [u16; LANES],
}

impl Lanes {
    const ZERO: Lanes = Lanes {
        weight: [0.0; LANES],
        red: [0.0; LANES],
        green: [0.0; LANES],
        blue: [0.0; LANES],
        in_cone: [0; LANES],
    };
}

/// `x^n` lane by lane by binary exponentiation, `n >= 1`, for the chunk
/// `$x` and, when `$pair`, the chunk `$y` beside it: the bits of `n` are
/// the same in every lane, so the control flow is scalar and the
/// multiplies are whole vectors, and the two chunks' chains of squarings
/// are independent (see [`PAIR`]). A macro, not a function: as a function
/// returning the array, inlined or not, the compiler split the lanes into
/// mismatched vector pieces through the stack (the integer path ran 3x
/// slower).
macro_rules! integer_power {
    ($pair:expr, $x:expr, $y:expr, $n:expr) => {{
        let (mut x, mut y, mut m) = ($x, $y, $n);
        // The lowest set bit starts the product (no multiply by 1).
        while m & 1 == 0 {
            for l in 0..LANES {
                x[l] *= x[l];
                if $pair {
                    y[l] *= y[l];
                }
            }
            m >>= 1;
        }
        let (mut px, mut py) = (x, y);
        m >>= 1;
        while m != 0 {
            for l in 0..LANES {
                x[l] *= x[l];
                if $pair {
                    y[l] *= y[l];
                }
            }
            if m & 1 == 1 {
                for l in 0..LANES {
                    px[l] *= x[l];
                    if $pair {
                        py[l] *= y[l];
                    }
                }
            }
            m >>= 1;
        }
        (px, py)
    }};
}

/// Whole chunks whose powers are formed together: two, whose independent
/// chains of dependent multiplies (`c^513` is nine squarings deep) fill
/// the pipeline where one chunk's would wait, and which halve the scalar
/// work of the power's loop per texel. Their sums still go into the lanes
/// chunk after chunk, so the bits are those of one chunk at a time.
///
/// Only on AVX-512, whose 32 registers hold both chunks' chains and the
/// sums. AVX2's 16 do not: paired, each AVX2 register of a chunk's 32
/// lanes spilled mid-chain, and cmft's s = 513, 232.9 and 106 on one
/// thread took 1.82, 1.40 and 0.65 s against 1.54, 0.96 and 0.51 s
/// unpaired (each level alone on one thread, best of three, one build).
const PAIR: usize = 2;

/// The lobe's weight `k(c)` of one chunk's cosines `safe` (0 outside the
/// cone, 1 for [`REAL`]), with the integer part `integer` of the power
/// already taken (`c^n` for [`INTEGER`] and [`NARROW`]).
#[inline(always)]
fn weights<const FMA: bool, const MODE: u8>(
    safe: [f32; LANES],
    integer: [f32; LANES],
    args: &PowerArgs,
) -> [f32; LANES] {
    let e = args.e;
    match MODE {
        LINEAR => safe,
        INTEGER => integer,
        NARROW => {
            let plan = &args.narrow;
            let mut power = integer;
            // v = c / c0 - 1, c^f = sum_k c0^f a_k v^k by Horner (a scalar
            // loop count, whole-vector multiply-adds).
            let mut v = safe;
            for x in &mut v {
                *x = madd::<FMA>(*x, plan.inv_c0, -1.0);
            }
            let mut series = [plan.series[0]; LANES];
            for &coefficient in &plan.series[1..=plan.terms] {
                for l in 0..LANES {
                    series[l] = madd::<FMA>(series[l], v[l], coefficient);
                }
            }
            for l in 0..LANES {
                power[l] *= series[l];
            }
            power
        }
        GGX => {
            // e holds h: k = c / (1 + h (1 - c))^2, one division per lane.
            let mut k = safe;
            for v in &mut k {
                let u = madd::<FMA>(e, 1.0 - *v, 1.0);
                *v /= u * u;
            }
            k
        }
        GGX_NEAR => {
            // safe holds d2 and e holds h / 2: k = (1 - d2 / 2) / (1 + h
            // d2 / 2)^2.
            let mut k = safe;
            for v in &mut k {
                let u = madd::<FMA>(e, *v, 1.0);
                *v = madd::<FMA>(-0.5, *v, 1.0) / (u * u);
            }
            k
        }
        _ => {
            // A loop, not `map`: a closure would not inherit the caller's
            // target features and would call a software fused multiply-add.
            let mut power = safe;
            for p in &mut power {
                *p = pow::<FMA>(*p, e);
            }
            power
        }
    }
}

/// The cosines of the chunk at texel `at` (0 outside the cone, 1 there for
/// [`REAL`]), which lanes are kept (with `MASKED`, only those before
/// `valid`), and their count.
#[inline(always)]
fn cosines<const FMA: bool, const MODE: u8, const Z: bool, const MASKED: bool>(
    acc: &mut Lanes,
    span: &Span,
    cmin: f32,
    at: usize,
    valid: usize,
    t: &Slices,
) -> ([f32; LANES], [bool; LANES]) {
    let outside = match MODE {
        REAL => 1.0,
        // d2 = 2 is c = 0, weight 0.
        GGX_NEAR => 2.0,
        _ => 0.0,
    };
    let (a, b) = (&t.a[at..at + LANES], &t.b[at..at + LANES]);
    let z = if Z { &t.z[at..at + LANES] } else { t.z };
    let mut keep = [false; LANES];
    let mut safe = [0.0f32; LANES];
    for l in 0..LANES {
        if MODE == GGX_NEAR {
            // `cmin` holds the cut-off of d2 = |w - r|^2.
            let (dx, dy, dz) = (a[l] - span.p, b[l] - span.q, z[l] - span.r);
            let d2 = madd::<FMA>(dx, dx, madd::<FMA>(dy, dy, dz * dz));
            keep[l] = d2 <= cmin && (!MASKED || l < valid);
            safe[l] = if keep[l] { d2 } else { outside };
        } else {
            let r = if Z { span.r * z[l] } else { span.r };
            let c = madd::<FMA>(span.p, a[l], madd::<FMA>(span.q, b[l], r));
            keep[l] = c >= cmin && (!MASKED || l < valid);
            safe[l] = if keep[l] { c } else { outside };
        }
        acc.in_cone[l] += keep[l] as u16;
    }
    (safe, keep)
}

/// One chunk of [`LANES`] texels from texel `at` of the span's slices,
/// and with `PAIR2` the next chunk too, into the lane accumulators: the
/// only place the sums are formed. With `MASKED`, texels at or past
/// `valid` (counted from `at`) contribute nothing (the padding of a span's
/// end); whole chunks skip that test. Each stage is a loop over the
/// lanes, which the compiler turns into one vector operation each.
///
/// A texel outside the cone has its power evaluated on 0 and so weighs 0
/// (`0^n`, the narrow path's `0^n exp(...)`, GGX's `0 / (1 + h)^2`), with
/// no select after the power; the general real power, whose `log2` needs
/// a positive argument, takes 1 and is dropped after.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn accumulate<
    const FMA: bool,
    const MODE: u8,
    const DW: bool,
    const Z: bool,
    const PAIR2: bool,
    const MASKED: bool,
>(
    acc: &mut Lanes,
    span: &Span,
    cmin: f32,
    args: &PowerArgs,
    at: usize,
    valid: usize,
    t: &Slices,
) {
    let (safe0, keep0) = cosines::<FMA, MODE, Z, MASKED>(acc, span, cmin, at, valid, t);
    let (safe1, keep1) = if PAIR2 {
        cosines::<FMA, MODE, Z, MASKED>(acc, span, cmin, at + LANES, valid.wrapping_sub(LANES), t)
    } else {
        (safe0, keep0)
    };
    let n = match MODE {
        INTEGER => args.n,
        NARROW => args.narrow.n,
        _ => 0,
    };
    let (int0, int1) = if n > 0 {
        integer_power!(PAIR2, safe0, safe1, n)
    } else {
        (safe0, safe1)
    };
    let chunks = [(safe0, int0, keep0), (safe1, int1, keep1)];
    for (ch, &(safe, integer, keep)) in chunks[..if PAIR2 { 2 } else { 1 }].iter().enumerate() {
        let k = weights::<FMA, MODE>(safe, integer, args);
        let i = at + ch * LANES;
        let dw = if DW { &t.dw[i..i + LANES] } else { t.dw };
        let (red, green, blue) = (
            &t.red[i..i + LANES],
            &t.green[i..i + LANES],
            &t.blue[i..i + LANES],
        );
        for l in 0..LANES {
            let k = if MODE == REAL && !keep[l] { 0.0 } else { k[l] };
            if DW {
                // The radiance arrays hold L dw: four multiply-adds.
                acc.weight[l] = madd::<FMA>(k, dw[l], acc.weight[l]);
                acc.red[l] = madd::<FMA>(k, red[l], acc.red[l]);
                acc.green[l] = madd::<FMA>(k, green[l], acc.green[l]);
                acc.blue[l] = madd::<FMA>(k, blue[l], acc.blue[l]);
            } else {
                let w = k * span.scale;
                acc.weight[l] += w;
                acc.red[l] = madd::<FMA>(w, red[l], acc.red[l]);
                acc.green[l] = madd::<FMA>(w, green[l], acc.green[l]);
                acc.blue[l] = madd::<FMA>(w, blue[l], acc.blue[l]);
            }
        }
    }
}

/// One span's arrays, each starting at the span's first texel and holding
/// its padded length (`z` and `dw` empty where the mode has none).
struct Slices<'a> {
    a: &'a [f32],
    b: &'a [f32],
    z: &'a [f32],
    dw: &'a [f32],
    red: &'a [f32],
    green: &'a [f32],
    blue: &'a [f32],
}

/// One span's texels into the lanes: its whole chunks [`PAIR`] at a time,
/// then what is left (one whole chunk, a pair whose second is cut short,
/// or one short chunk) with the lanes past the span's end masked.
#[inline(always)]
fn sums<const FMA: bool, const MODE: u8, const DW: bool, const Z: bool, const PAIRED: bool>(
    acc: &mut Lanes,
    span: &Span,
    cmin: f32,
    args: &PowerArgs,
    t: &Slices,
) {
    // A copy that never leaves this function stays in registers; through
    // the reference every chunk stored the accumulators back.
    let mut lanes = *acc;
    let mut at = 0;
    if !PAIRED {
        while at + LANES <= span.len {
            accumulate::<FMA, MODE, DW, Z, false, false>(&mut lanes, span, cmin, args, at, 0, t);
            at += LANES;
        }
        if at < span.len {
            let left = span.len - at;
            accumulate::<FMA, MODE, DW, Z, false, true>(&mut lanes, span, cmin, args, at, left, t);
        }
        *acc = lanes;
        return;
    }
    while at + PAIR * LANES <= span.len {
        accumulate::<FMA, MODE, DW, Z, true, false>(&mut lanes, span, cmin, args, at, 0, t);
        at += PAIR * LANES;
    }
    let left = span.len - at;
    if left > LANES {
        accumulate::<FMA, MODE, DW, Z, true, true>(&mut lanes, span, cmin, args, at, left, t);
    } else if left > 0 {
        accumulate::<FMA, MODE, DW, Z, false, true>(&mut lanes, span, cmin, args, at, left, t);
    }
    *acc = lanes;
}

/// Pairwise sum of the lanes in a fixed order.
#[inline(always)]
fn reduce(v: &[f32; LANES]) -> f32 {
    let mut h = *v;
    let mut width = LANES / 2;
    while width > 0 {
        for l in 0..width {
            h[l] += h[l + width];
        }
        width /= 2;
    }
    h[0]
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
/// negligible next to the lobe's peak (see `accurate.rs`).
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
    fn plain_sums(cut: &Cut, texels: &Texels, span: &Span) -> (f64, [f64; 3], u64) {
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

    type AddSpans = fn(&mut Accumulator, &Cut, &Texels, &[Span]);

    fn run(add: AddSpans, cut: &Cut, texels: &Texels, spans: &[Span]) -> Accumulator {
        let mut acc = Accumulator::new();
        add(&mut acc, cut, texels, spans);
        acc.flush();
        acc
    }

    #[test]
    fn avx2_and_avx512_agree_bit_for_bit_and_with_the_plain_sum() {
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
                    Power::GgxNear(h) => Cut::ggx_near(cmin as f64, h),
                    _ => Cut::new(cmin, power),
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
                let fast = run(Accumulator::add_spans, &cut, &texels, &spans);
                #[cfg(target_arch = "x86_64")]
                if std::arch::is_x86_feature_detected!("avx2")
                    && std::arch::is_x86_feature_detected!("fma")
                {
                    // SAFETY: the features were just checked.
                    #[allow(unsafe_code)]
                    let (single, paired) = unsafe {
                        (
                            run(
                                |a, c, t, s| add_spans_avx2(a, c, t, s),
                                &cut,
                                &texels,
                                &spans,
                            ),
                            run(
                                |a, c, t, s| add_spans_avx2_paired(a, c, t, s),
                                &cut,
                                &texels,
                                &spans,
                            ),
                        )
                    };
                    assert_eq!(
                        (single.weight, single.rgb, single.in_cone),
                        (paired.weight, paired.rgb, paired.in_cone),
                        "len = {len}"
                    );
                }
                #[cfg(target_arch = "x86_64")]
                if std::arch::is_x86_feature_detected!("avx512f")
                    && std::arch::is_x86_feature_detected!("fma")
                {
                    // SAFETY: the features were just checked (AVX-512F implies AVX2).
                    #[allow(unsafe_code)]
                    let avx2 = run(
                        |acc, cut, t, s| unsafe { add_spans_avx2(acc, cut, t, s) },
                        &cut,
                        &texels,
                        &spans,
                    );
                    assert_eq!(
                        (fast.weight, fast.rgb),
                        (avx2.weight, avx2.rgb),
                        "len = {len}"
                    );
                }
                let portable = run(add_spans_portable, &cut, &texels, &spans);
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
                for acc in [&fast, &portable] {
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
        let cut = Cut::new(0.0, Power::Linear);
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
}
