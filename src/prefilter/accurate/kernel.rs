//! The inner loop of the accurate method: the lobe-weighted sums over one
//! contiguous run ("span") of input texels.
//!
//! Rules:
//!
//! - **Layout.** Input texels are stored as structure-of-arrays. A texel's
//!   cosine to the lobe axis is written as `c = p a + q b + r` with
//!   per-texel `a`, `b` and per-span constants `p`, `q`, `r` (see
//!   `accurate/source.rs` for what they are on each layout), or as
//!   `c = p a + q b + r z` with a third per-texel factor `z` (a tile's gathered
//!   texels, whose `(a, b, z)` is the direction), so a span streams five to
//!   seven `f32` arrays and nothing else. With per-texel solid angles the
//!   radiance comes already multiplied by them, so a texel's weight `k`
//!   goes into the four sums by four multiply-adds.
//! - **Order.** The loop runs over [`LANES`] independent accumulators and
//!   the span's tail goes through the same per-lane arithmetic, so the
//!   result depends only on the spans, never on threads or scheduling.
//!   Whole chunks skip the test for lanes past the span's end; only the
//!   last chunk or pair is masked. On AVX-512 whole chunks form their
//!   powers two at a time ([`PAIR`]); on AVX2, with half the registers,
//!   one at a time; the sums go into the lanes chunk after chunk either
//!   way.
//! - **One arithmetic at every level.** Every multiply-add is fused
//!   (`f32::mul_add`) whatever the [`simd::Level`], chosen once for the
//!   library by [`simd::level`]: the AVX2 and AVX-512 builds compile it to
//!   FMA instructions, the portable build (any CPU) to the hardware's
//!   fused multiply-add on aarch64 and, on an x86-64 build without the
//!   `fma` target feature, to a call of the C library's `fmaf`: exact, so
//!   the bits are the same as the FMA paths', and slow (in software on a
//!   CPU without FMA; `LIGHTPROBE_SIMD=portable cargo bench --bench
//!   prefilter -- "chain cmft accurate"` prices it). So every level writes
//!   the same bits (`kernel/tests.rs` checks the kernels against each
//!   other, `tests/simd_levels` the maps).
//! - **Powers** (`power.rs`): `c^e` by repeated squaring for a whole `e`,
//!   by a short binomial series on a narrow cone, else `exp2(e log2 c)`;
//!   GGX's rational weight from the cosine or, when `f32` cosines cannot
//!   resolve it, from the distance to the axis ([`Power::GgxNear`]).

use super::power::{pow, Power, PowerArgs, WeightRule};
use crate::simd::{self, Level};

/// Independent accumulators per span, and texels per chunk: two AVX-512
/// registers, four AVX2 ones. Two registers' worth, not one, because a
/// chunk is a long chain of dependent multiplies (`c^80` is seven
/// squarings deep), and two independent chains fill the pipeline: 32 lanes
/// ran faster than 16 on every bounded case, and 64 slower than 32 on all
/// but one (`cargo bench --bench prefilter -- Tolerance`).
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

/// The kernel's power evaluation modes, as const generic parameters.
const LINEAR: u8 = 0;
const INTEGER: u8 = 1;
const REAL: u8 = 2;
const GGX: u8 = 3;
/// A real power on a narrow cone (see [`Narrow`]).
const NARROW: u8 = 4;
/// GGX from the distance to the axis ([`Power::GgxNear`]).
const GGX_NEAR: u8 = 5;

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

    /// Adds the lobe-weighted sums over every span, in order, at the
    /// library's one [`simd::level`]: the same bits at every level.
    pub(crate) fn add_spans(&mut self, cut: &WeightRule, texels: &Texels, spans: &[Span]) {
        match simd::level() {
            #[cfg(target_arch = "x86_64")]
            // SAFETY: `simd::level` is `Avx512` only on a CPU that has
            // AVX-512F and FMA, the features the function is compiled for.
            #[allow(unsafe_code)]
            Level::Avx512 => unsafe { add_spans_avx512(self, cut, texels, spans) },
            #[cfg(target_arch = "x86_64")]
            // SAFETY: as above, for AVX2 and FMA.
            #[allow(unsafe_code)]
            Level::Avx2 => unsafe { add_spans_avx2(self, cut, texels, spans) },
            _ => add_spans_portable(self, cut, texels, spans),
        }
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
fn add_spans_avx512(acc: &mut Accumulator, cut: &WeightRule, texels: &Texels, spans: &[Span]) {
    add_spans_with::<true, true>(acc, cut, texels, spans)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
fn add_spans_avx2(acc: &mut Accumulator, cut: &WeightRule, texels: &Texels, spans: &[Span]) {
    add_spans_with::<true, false>(acc, cut, texels, spans)
}

/// The AVX2 kernel with chunks paired as on AVX-512: the tests' check, on
/// any AVX2 machine, that pairing changes no bit.
#[cfg(all(test, target_arch = "x86_64"))]
#[target_feature(enable = "avx2,fma")]
fn add_spans_avx2_paired(acc: &mut Accumulator, cut: &WeightRule, texels: &Texels, spans: &[Span]) {
    add_spans_with::<true, true>(acc, cut, texels, spans)
}

/// The same loop for any CPU, with the same fused multiply-adds as the
/// FMA paths (`f32::mul_add`): the hardware's on aarch64, the C library's
/// `fmaf` on an x86-64 build without the `fma` feature (exact, so the bits
/// are the FMA paths'; slow, in software, on a CPU without FMA).
fn add_spans_portable(acc: &mut Accumulator, cut: &WeightRule, texels: &Texels, spans: &[Span]) {
    add_spans_with::<true, false>(acc, cut, texels, spans)
}

/// The kernel for one instruction set: `PAIRED` forms the powers of whole
/// chunks two at a time ([`PAIR`]).
#[inline(always)]
fn add_spans_with<const FMA: bool, const PAIRED: bool>(
    acc: &mut Accumulator,
    cut: &WeightRule,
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
pub(super) fn madd<const FMA: bool>(a: f32, b: f32, c: f32) -> f32 {
    if FMA {
        a.mul_add(b, c)
    } else {
        a * b + c
    }
}

/// The lane accumulators. The in-cone counts are 16-bit: half the
/// registers of 32-bit counts, at a speed within the noise of theirs on
/// AVX2 (`cargo bench --bench prefilter -- "chain cmft accurate"`, s =
/// 513), and a lane takes one texel in [`LANES`] between folds, so a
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
/// lanes spilled mid-chain, and cmft's s = 513, 232.9 and 106 ran slower
/// paired than unpaired (`cargo bench --bench prefilter -- "chain cmft
/// accurate"`, each level alone on one thread).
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

#[cfg(test)]
mod tests;
