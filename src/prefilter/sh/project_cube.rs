//! The projection of a cube map: a product Gauss-Legendre rule per texel
//! ([`cube_nodes`], [`TexelRule`]) and the recurrences run across blocks of
//! quadrature nodes, summed in vector lanes.
//!
//! Rules:
//!
//! - The node count per axis depends on the grid and the bands alone
//!   ([`cube_nodes`]), the weights of a texel sum to its exact solid angle.
//! - The nodes are added in order, node `k` of a block to lane `k %`
//!   [`PROJECT_LANES`], the lanes summed in a fixed order: the bits depend
//!   on the block alone.
//! - The widest vector instructions come from the library's one
//!   [`simd::level`]; the arithmetic is the same IEEE operations at every
//!   level (no fused multiply-adds, which Rust never forms on its own), so
//!   the bits are too.

use super::tables::Recurrence;
use crate::envmap::{EnvMap, Grid, Rgb};
use crate::simd::{self, Level};
use crate::sphere::sh::{gauss_legendre_error_bound, sh_angles, GaussLegendre, SH_Y00};
use crate::sphere::{cube_texel_solid_angle, Face};
use glam::DVec3;
use std::f64::consts::SQRT_2;

/// Lanes of the cube projection's sums: one AVX-512 register of `f64` per
/// coefficient and channel (node `k` of a block adds to lane `k % 8`).
pub(super) const PROJECT_LANES: usize = 8;

/// The cube texel quadrature's tolerance: the Gauss-Legendre bound
/// ([`gauss_legendre_error_bound`]) for the top band across a texel's
/// width in face coordinates, relative to the texel's share (see
/// [`cube_nodes`]).
pub const CUBE_TEXEL_TOLERANCE: f64 = 1e-4;

/// The tighter tolerance [`cube_nodes`] uses while the map's nodes stay
/// within [`CUBE_CHEAP_NODES`].
pub const CUBE_TEXEL_TOLERANCE_CHEAP: f64 = 1e-10;

/// A map of at most this many quadrature nodes projects in milliseconds
/// per 1000 functions (a 64-cube's texel count times 2/3).
pub const CUBE_CHEAP_NODES: usize = 1 << 17;

/// The fewest Gauss-Legendre nodes per axis of a cube texel. One node is
/// the centre rule, whose `O(h^2)` bias has one sign over a face and does
/// not cancel: the bound below accepted it for up to 6 bands from a 256
/// cube, where a constant map's `L_40` came out 2.6e-5 of `c` and the
/// white furnace 1.1e-5 off (two nodes: 1e-10 and `f32` rounding).
pub const CUBE_MIN_NODES: usize = 2;

/// Gauss-Legendre nodes per axis of a cube texel for `bands` bands: the
/// fewest, and at least [`CUBE_MIN_NODES`], whose bound, for a trigonometric polynomial of degree `bands`
/// over the texel's width `2 / N` in face coordinates, is within
/// [`CUBE_TEXEL_TOLERANCE`], or within [`CUBE_TEXEL_TOLERANCE_CHEAP`] if
/// the map then has at most [`CUBE_CHEAP_NODES`] nodes (small faces, where
/// every texel is wide and the bound is nearly attained). Along a face
/// line the direction moves on a great circle at most one radian per unit
/// of face coordinate, so there `Y_lm` is a trigonometric polynomial of
/// degree `l` in an angle that moves no faster than the coordinate; the
/// Jacobian `1 / r^3` is smooth, its singularities a unit away in the
/// complex plane, and their own term (below) is added. The bound is a
/// guide, not a proof: the tests check convergence against finer rules,
/// closed-form texel integrals and the white furnace.
pub(crate) fn cube_nodes(grid: Grid, bands: usize) -> usize {
    let Grid::Cube { size } = grid else {
        return 1;
    };
    let x = bands as f64 * 2.0 / size as f64;
    // The area element's poles, s = +-i sqrt(1 + t^2), lie a unit or more
    // off the real axis: over a texel of half-width 1 / N the rule's
    // error falls like rho^(-2n), rho = N + sqrt(N^2 + 1) (the Bernstein
    // ellipse through them), whatever the bands.
    let rho = size as f64 + ((size * size) as f64 + 1.0).sqrt();
    let needed = |tolerance: f64| {
        let mut n = CUBE_MIN_NODES;
        while gauss_legendre_error_bound(n, x) > tolerance || rho.powi(-2 * n as i32) > tolerance {
            n += 1;
        }
        n
    };
    let tight = needed(CUBE_TEXEL_TOLERANCE_CHEAP);
    if grid.len() * tight * tight <= CUBE_CHEAP_NODES {
        tight
    } else {
        needed(CUBE_TEXEL_TOLERANCE)
    }
}

/// A product Gauss-Legendre rule over the texels of a face of side `size`:
/// per texel column `i` the nodes `s` (and per row the nodes `t`) in face
/// coordinates with their weights, `ds dt / (1 + s^2 + t^2)^(3/2)` being
/// the solid angle (CONVENTIONS section 3's area element).
pub(super) struct TexelRule {
    size: usize,
    /// `(offset in [0, 2 / N], weight)` of each node from a texel's edge.
    nodes: Vec<(f64, f64)>,
}

impl TexelRule {
    pub(super) fn new(size: usize, per_axis: usize) -> TexelRule {
        let rule = GaussLegendre::new(per_axis);
        let half = 1.0 / size as f64;
        let nodes = rule
            .nodes()
            .iter()
            .zip(rule.weights())
            .map(|(&x, &w)| (half * (1.0 + x), half * w))
            .collect();
        TexelRule { size, nodes }
    }

    /// The texel's nodes: direction (unit) and weight, the weights scaled
    /// to sum to the texel's exact solid angle (the scale is 1 to the
    /// rule's error on `1 / r^3`, and makes `L_00` exact).
    pub(super) fn texel(&self, face: Face, i: usize, j: usize, out: &mut Vec<(DVec3, f64)>) {
        out.clear();
        let edge = |k: usize| 2.0 * k as f64 / self.size as f64 - 1.0;
        let (s0, t0) = (edge(i), edge(j));
        let mut total = 0.0;
        for &(dt, wt) in &self.nodes {
            for &(ds, ws) in &self.nodes {
                let d = face.point_dir(s0 + ds, t0 + dt);
                let r2 = d.length_squared();
                let r = r2.sqrt();
                let w = ws * wt / (r2 * r);
                total += w;
                out.push((d / r, w));
            }
        }
        let scale = cube_texel_solid_angle(i, j, self.size) / total;
        for node in out.iter_mut() {
            node.1 *= scale;
        }
    }
}

/// Adds cube rows `rows` (face-major) of `map` to the `m`-major lane sums:
/// every node of every texel, in order, with the weight `L_t w_node`, in
/// blocks of [`BLOCK_NODES`], with the widest vector instructions the CPU
/// has (chosen at run time). The arithmetic is the same IEEE operations
/// whatever the width (no fused multiply-adds), so the bits are too.
pub(super) fn project_cube_rows(
    recurrence: &Recurrence,
    rule: &TexelRule,
    map: &EnvMap,
    rows: &[usize],
    acc: &mut [[[f64; PROJECT_LANES]; 6]],
) {
    match simd::level() {
        #[cfg(target_arch = "x86_64")]
        // SAFETY: `simd::level` is `Avx512` only on a CPU that has
        // AVX-512F (and FMA), the feature the function is compiled for.
        #[allow(unsafe_code)]
        Level::Avx512 => unsafe { project_cube_rows_avx512(recurrence, rule, map, rows, acc) },
        #[cfg(target_arch = "x86_64")]
        // SAFETY: as above, for AVX2.
        #[allow(unsafe_code)]
        Level::Avx2 => unsafe { project_cube_rows_avx2(recurrence, rule, map, rows, acc) },
        _ => project_cube_rows_portable(recurrence, rule, map, rows, acc),
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
fn project_cube_rows_avx512(
    recurrence: &Recurrence,
    rule: &TexelRule,
    map: &EnvMap,
    rows: &[usize],
    acc: &mut [[[f64; PROJECT_LANES]; 6]],
) {
    project_cube_rows_portable(recurrence, rule, map, rows, acc)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn project_cube_rows_avx2(
    recurrence: &Recurrence,
    rule: &TexelRule,
    map: &EnvMap,
    rows: &[usize],
    acc: &mut [[[f64; PROJECT_LANES]; 6]],
) {
    project_cube_rows_portable(recurrence, rule, map, rows, acc)
}

#[inline(always)]
fn project_cube_rows_portable(
    recurrence: &Recurrence,
    rule: &TexelRule,
    map: &EnvMap,
    rows: &[usize],
    acc: &mut [[[f64; PROJECT_LANES]; 6]],
) {
    let size = map.grid().row_len();
    let mut block = Box::new(NodeBlock::new());
    let mut nodes = Vec::with_capacity(rule.nodes.len().pow(2));
    for &row in rows {
        let (face, j) = (Face::ALL[row / size], row % size);
        for i in 0..size {
            rule.texel(face, i, j, &mut nodes);
            let texel = map.texels()[row * size + i];
            for &(d, w) in &nodes {
                block.push(d, texel, w);
                if block.len == BLOCK_NODES {
                    block.project(recurrence, acc);
                }
            }
        }
    }
    if block.len > 0 {
        block.project(recurrence, acc);
    }
}

/// Quadrature nodes projected together, per node in its own array slot:
/// the recurrences run across all of them for one `(l, m)` at a time, so
/// the nodes' chains are independent and each coefficient's lane sums are
/// read and written once per block (per chunk of [`PROJECT_LANES`], they
/// bounded the loop; `cargo bench --bench prefilter -- sh` times the cube
/// projection).
const BLOCK_NODES: usize = 256;

/// The nodes of one block: direction angles, weighted radiance, and the
/// recurrences' state, `len` of them filled.
struct NodeBlock {
    len: usize,
    x: [f64; BLOCK_NODES],
    sin_t: [f64; BLOCK_NODES],
    cos_p: [f64; BLOCK_NODES],
    sin_p: [f64; BLOCK_NODES],
    l: [[f64; BLOCK_NODES]; 3],
    diagonal: [f64; BLOCK_NODES],
    cos_m: [f64; BLOCK_NODES],
    sin_m: [f64; BLOCK_NODES],
    weights: [[f64; BLOCK_NODES]; 6],
    p: [[f64; BLOCK_NODES]; 2],
}

impl NodeBlock {
    fn new() -> NodeBlock {
        NodeBlock {
            len: 0,
            x: [0.0; BLOCK_NODES],
            sin_t: [0.0; BLOCK_NODES],
            cos_p: [0.0; BLOCK_NODES],
            sin_p: [0.0; BLOCK_NODES],
            l: [[0.0; BLOCK_NODES]; 3],
            diagonal: [0.0; BLOCK_NODES],
            cos_m: [0.0; BLOCK_NODES],
            sin_m: [0.0; BLOCK_NODES],
            weights: [[0.0; BLOCK_NODES]; 6],
            p: [[0.0; BLOCK_NODES]; 2],
        }
    }

    #[inline(always)]
    fn push(&mut self, d: DVec3, texel: Rgb, w: f64) {
        let k = self.len;
        (self.x[k], self.sin_t[k], self.cos_p[k], self.sin_p[k]) = sh_angles(d);
        for (l, &v) in self.l.iter_mut().zip(&texel) {
            l[k] = v as f64 * w;
        }
        self.len += 1;
    }

    /// Adds the filled nodes to `acc` (lane `k % PROJECT_LANES` of node
    /// `k`, the lanes added in node order) and empties the block. The
    /// values per node are those of [`Recurrence::walk`], the same
    /// operations in the same order.
    #[inline(always)]
    fn project(&mut self, recurrence: &Recurrence, acc: &mut [[[f64; PROJECT_LANES]; 6]]) {
        // A short block is padded to whole chunks with nodes of weight 0.
        let n = self.len.div_ceil(PROJECT_LANES) * PROJECT_LANES;
        for k in self.len..n {
            (self.x[k], self.sin_t[k], self.cos_p[k], self.sin_p[k]) = (0.0, 1.0, 1.0, 0.0);
            for l in self.l.iter_mut() {
                l[k] = 0.0;
            }
        }
        self.diagonal[..n].fill(SH_Y00);
        self.cos_m[..n].fill(1.0);
        self.sin_m[..n].fill(0.0);
        let bands = recurrence.bands;
        let mut at = 0;
        for m in 0..bands {
            if m > 0 {
                let step = recurrence.diagonal[m];
                for k in 0..n {
                    self.diagonal[k] *= step * self.sin_t[k];
                    let c = self.cos_m[k] * self.cos_p[k] - self.sin_m[k] * self.sin_p[k];
                    self.sin_m[k] = self.sin_m[k] * self.cos_p[k] + self.cos_m[k] * self.sin_p[k];
                    self.cos_m[k] = c;
                }
            }
            for c in 0..3 {
                for k in 0..n {
                    self.weights[c][k] = self.l[c][k] * self.cos_m[k];
                    self.weights[3 + c][k] = self.l[c][k] * self.sin_m[k];
                }
            }
            let scale = if m == 0 { 1.0 } else { SQRT_2 };
            let [older, newer] = &mut self.p;
            for (p, &d) in newer[..n].iter_mut().zip(&self.diagonal) {
                *p = d * scale;
            }
            add_band(&self.weights, newer, n, &mut acc[at]);
            at += 1;
            if m + 1 < bands {
                let f = ((2 * m + 3) as f64).sqrt();
                for k in 0..n {
                    older[k] = f * self.x[k] * newer[k];
                }
                add_band(&self.weights, older, n, &mut acc[at]);
                at += 1;
                // `older` now holds the newest values: the roles swap.
                let (mut p1, mut p2) = (&mut *older, &mut *newer);
                for _ in m + 2..bands {
                    let (a, ab) = recurrence.steps[at];
                    for k in 0..n {
                        p2[k] = a * self.x[k] * p1[k] - ab * p2[k];
                    }
                    add_band(&self.weights, p2, n, &mut acc[at]);
                    at += 1;
                    std::mem::swap(&mut p1, &mut p2);
                }
            }
        }
        self.len = 0;
    }
}

/// `acc[c][lane] += sum over the chunks of q * weights[c]` for the first
/// `n` nodes (whole chunks), the chunks in order.
#[inline(always)]
fn add_band(
    weights: &[[f64; BLOCK_NODES]; 6],
    q: &[f64; BLOCK_NODES],
    n: usize,
    acc: &mut [[f64; PROJECT_LANES]; 6],
) {
    let mut sums = [[0.0; PROJECT_LANES]; 6];
    for chunk in 0..n / PROJECT_LANES {
        let at = chunk * PROJECT_LANES;
        for (sum, w) in sums.iter_mut().zip(weights) {
            for k in 0..PROJECT_LANES {
                sum[k] += q[at + k] * w[at + k];
            }
        }
    }
    for (a, sum) in acc.iter_mut().zip(&sums) {
        for k in 0..PROJECT_LANES {
            a[k] += sum[k];
        }
    }
}
