//! Tiles of output texels that gather their input texels once.
//!
//! Rules:
//!
//! - A tile's cap holds the caps of all its members ([`tile_cap`]); the
//!   tile gathers the texels of that cap's spans, each span trimmed to the
//!   cap, so nothing a member's kernel could keep is ever dropped.
//! - Short runs are copied into one contiguous run in the direction form
//!   `c = r_x x + r_y y + r_z z`; runs of at least [`LONG_RUN`] are read
//!   where they are, in the source's own form.
//! - The tile side ([`tile_side`]) depends on the grids and the lobe
//!   alone, so the output bits do not depend on the threads.

use super::kernel::{self, Span, Texels};
use super::source::{Geometry, Source};
use crate::envmap::Grid;
use glam::DVec3;

/// The cap holding the caps of cosine `span_cos` around every one of
/// `members` (unit, at least one): its centre and cosine, `None` when it
/// is the whole sphere. By the triangle inequality the union lies in the
/// cap around the members' mean direction widened by their largest
/// angle from it (plus 1e-9 rad against the rounding of that angle).
pub(super) fn tile_cap(
    members: impl Iterator<Item = DVec3> + Clone,
    span_cos: f64,
) -> (DVec3, Option<f64>) {
    let first = members.clone().next().expect("a tile has members");
    let centre = members
        .clone()
        .sum::<DVec3>()
        .try_normalize()
        .unwrap_or(first);
    let radius = members
        .map(|d| d.dot(centre).clamp(-1.0, 1.0).acos())
        .fold(0.0, f64::max)
        + 1e-9;
    let a = span_cos.clamp(-1.0, 1.0).acos() + radius;
    (centre, (a < std::f64::consts::PI).then(|| a.cos()))
}

/// Texels summed by all of a tile's members before the next ones: 8192
/// gathered texels are 224 KiB, well inside a core's L2 cache.
pub(super) const SEGMENT_TEXELS: usize = 8192;

/// The span of `len` texels from `first` on, in the direction form, for
/// the axis `r`.
pub(super) fn axis_span(r: DVec3, first: usize, len: usize) -> Span {
    Span {
        p: r.x as f32,
        q: r.y as f32,
        r: r.z as f32,
        scale: 1.0,
        ab: first,
        first,
        len,
    }
}

/// `runs` in order, cut into segments of at most [`SEGMENT_TEXELS`]
/// texels (a longer run is split).
pub(super) fn segments(runs: &[(Span, Geometry)]) -> Vec<Vec<(Span, Geometry)>> {
    let mut all = Vec::new();
    let mut current = Vec::new();
    let mut total = 0;
    for &(span, geometry) in runs {
        let mut done = 0;
        while done < span.len {
            let take = (span.len - done).min(SEGMENT_TEXELS - total);
            let piece = Span {
                ab: span.ab + done,
                first: span.first + done,
                len: take,
                ..span
            };
            current.push((piece, geometry));
            (done, total) = (done + take, total + take);
            if total == SEGMENT_TEXELS {
                all.push(std::mem::take(&mut current));
                total = 0;
            }
        }
    }
    if !current.is_empty() {
        all.push(current);
    }
    all
}

/// The input texels a tile of output texels can reach. Short runs are
/// gathered into one contiguous run, which each member then streams as
/// one long span where the rows' own spans would be many short ones (a
/// lobe of s = 513 on a 256 cube crosses about 55 rows of about 45
/// texels: there the per-span work and each span's padded last chunk cost
/// more than the sums). Long runs are summed where they are.
///
/// A texel is taken when it lies in the spans of the tile's cap (see
/// bounds.rs) and its centre, within [`GATHER_MARGIN`], in the cap
/// itself: each span is trimmed at both ends to the first and last such
/// texel, so nothing between them is ever dropped.
#[derive(Default)]
pub(super) struct Tile {
    pub(super) dir: [Vec<f32>; 3],
    solid_angle: Vec<f32>,
    rgb: [Vec<f32>; 3],
    /// Texels gathered (the arrays hold at least [`kernel::LANES`] more,
    /// zero).
    pub(super) len: usize,
    /// The long runs, summed in place in the source's own form.
    pub(super) long: Vec<(Span, Geometry)>,
}

/// How far (in cosine) a gathered texel's centre may lie outside the
/// tile's cap: above the rounding of the `f64` dot product of the tile's
/// centre with a texel direction stored in `f32` (at most `2^-24` relative
/// per component, so `2^-24 |centre| |dir|` by Cauchy-Schwarz, 6e-8).
pub(super) const GATHER_MARGIN: f64 = 1e-6;

/// Runs at least this long are summed in place rather than gathered:
/// their padding and per-span work are small next to their sums, and the
/// source's own form reads less (an equirect row shares its `cos phi`,
/// `sin phi` and solid angle).
const LONG_RUN: usize = 256;

/// Gathered runs are copied in whole multiples of this many floats (one
/// AVX-512 register), so a copy may spill past its run into the next one
/// or the padding. One `copy_from_slice` per run and array: against a loop
/// of 16-float chunk copies with their bounds checks, 0.93-0.99 of the CPU
/// time on the cmft ladder's top four levels (mostly within the noise).
const COPY_CHUNK: usize = 16;

/// Copies `src[from..from + len]` to `dst[at..at + len]` in whole chunks
/// of [`COPY_CHUNK`]: the last chunk may write past `at + len` (the next
/// run, or the padding, overwrites it) and read past `from + len` (into
/// the source's padding).
#[inline(always)]
fn copy_run(dst: &mut [f32], at: usize, src: &[f32], from: usize, len: usize) {
    // One copy of the whole rounded length (the library's vector memcpy),
    // not a loop of chunk copies each with its bounds checks.
    let whole = len.div_ceil(COPY_CHUNK) * COPY_CHUNK;
    dst[at..at + whole].copy_from_slice(&src[from..from + whole]);
}

impl Tile {
    /// Gathers the texels of `source` for the cap `{w : centre.w >=
    /// tile_cos}` (every texel for `None`), the long runs too with
    /// `pack_all`; `spans` is scratch space.
    pub(super) fn gather(
        &mut self,
        source: &Source,
        centre: DVec3,
        tile_cos: Option<f64>,
        pack_all: bool,
        spans: &mut Vec<(Span, Geometry)>,
    ) {
        let long_run = if pack_all { usize::MAX } else { LONG_RUN };
        source.spans(centre, tile_cos, spans);
        let [x, y, z] = &source.dir;
        let inside = |t: usize| {
            tile_cos.is_none_or(|k| {
                centre.x * x[t] as f64 + centre.y * y[t] as f64 + centre.z * z[t] as f64
                    >= k - GATHER_MARGIN
            })
        };
        let short: usize = spans
            .iter()
            .map(|(span, _)| span.len)
            .filter(|&len| len < long_run)
            .sum();
        let room = short + kernel::LANES + COPY_CHUNK;
        for v in self.dir.iter_mut().chain(self.rgb.iter_mut()) {
            if v.len() < room {
                v.resize(room, 0.0);
            }
        }
        if self.solid_angle.len() < room {
            self.solid_angle.resize(room, 0.0);
        }
        let rgb = &source.weighted;
        self.long.clear();
        let mut n = 0;
        for (span, geometry) in spans.iter() {
            let (mut lo, mut hi) = (span.first, span.first + span.len);
            while lo < hi && !inside(lo) {
                lo += 1;
            }
            while hi > lo && !inside(hi - 1) {
                hi -= 1;
            }
            let len = hi - lo;
            if span.len >= long_run {
                if len > 0 {
                    let trimmed = Span {
                        ab: span.ab + (lo - span.first),
                        first: lo,
                        len,
                        ..*span
                    };
                    self.long.push((trimmed, *geometry));
                }
                continue;
            }
            let arrays = self.dir.iter_mut().zip(&source.dir);
            for (to, from) in arrays.chain(self.rgb.iter_mut().zip(rgb)) {
                copy_run(to, n, from, lo, len);
            }
            copy_run(&mut self.solid_angle, n, &source.solid_angle, lo, len);
            n += len;
        }
        self.len = n;
        for v in self.dir.iter_mut().chain(self.rgb.iter_mut()) {
            v[n..n + kernel::LANES].fill(0.0);
        }
        self.solid_angle[n..n + kernel::LANES].fill(0.0);
    }

    /// The gathered texels as the kernel reads them: the cosine to axis
    /// `r` is `r_x x + r_y y + r_z z`.
    pub(super) fn texels(&self) -> Texels<'_> {
        Texels {
            a: &self.dir[0],
            b: &self.dir[1],
            z: Some(&self.dir[2]),
            dw: Some(&self.solid_angle),
            red: &self.rgb[0],
            green: &self.rgb[1],
            blue: &self.rgb[2],
        }
    }
}

/// Tile sides to choose from.
const TILE_SIDES: [usize; 9] = [1, 2, 3, 4, 6, 8, 12, 16, 24];

/// Cost of gathering one texel into a tile, in lobe evaluations.
const GATHER_COST: f64 = 3.0;

/// Cost of one input row's span (the quadratic of bounds.rs), in lobe
/// evaluations.
const ROW_COST: f64 = 150.0;

/// The tile side for lobes whose cone has radius `cone` (radians) from an
/// input on `input` onto `output`. A tile of side `T` gathers the cone
/// widened by its half-diagonal `delta_T`, which every member evaluates,
/// and pays for the gathering and the spans once for all its members: in
/// all about `tiles(T) (g n(cone + delta_T) + 150 rows) + N_out n(cone +
/// delta_T)` evaluations, with `n(a)` the input texels in a cap of radius
/// `a`, `g` [`GATHER_COST`] and `tiles(T)` the tiles that cover the
/// output's faces, those cut short at a face's edge included (a side that
/// does not divide the face leaves narrow tiles there, each paying a whole
/// gather: cmft's s = 22.5 at 16 took 0.25-0.47 s with tiles of 3 and 0.14 s
/// with tiles of 4). The side with the least is taken; it is the same for
/// every tile, so it depends on the grids and the lobe alone.
pub(super) fn tile_side(input: Grid, output: Grid, cone: f64) -> usize {
    use std::f64::consts::{FRAC_1_SQRT_2, PI};
    // Largest distance between neighbouring texel centres: 2 / N radians
    // at a cube face's centre, pi / H along an equirect row's equator.
    let spacing = match output {
        Grid::Cube { size } => 2.0 / size as f64,
        Grid::Equirect { height, .. } => PI / height as f64,
    };
    // Rows and columns of one face, and the faces.
    let (face_rows, face_cols, faces) = match output {
        Grid::Cube { size } => (size, size, 6),
        Grid::Equirect { width, height } => (height, width, 1),
    };
    let cost = |side: usize| {
        let delta = (side - 1) as f64 * FRAC_1_SQRT_2 * spacing;
        let a = (cone + delta).min(PI);
        let texels = input.len() as f64 * (1.0 - a.cos()) / 2.0;
        let rows = (2.0 * a / input.texel_angle() + 2.0).min(input.rows() as f64);
        let tiles = (faces * face_rows.div_ceil(side) * face_cols.div_ceil(side)) as f64;
        tiles * (GATHER_COST * texels + ROW_COST * rows) + output.len() as f64 * texels
    };
    let most = face_rows.min(face_cols);
    TILE_SIDES
        .into_iter()
        .filter(|&side| side <= most.max(1))
        .min_by(|&a, &b| cost(a).total_cmp(&cost(b)))
        .unwrap_or(1)
}
