//! The MIP-map method (THEORY section 5): fast and inaccurate.
//!
//! Each output texel is one trilinear lookup, in the direction of its
//! centre, in a box-filtered [`Pyramid`] of the input. The level is chosen
//! by the lobe's width, as a side length in texels:
//!
//! ```text
//!   n(s) = min(max(s / 2, 4), N)        N = input side (face size, or rows)
//!   l(s) = l_max - log2 n(s)            level 0 = the input, l_max = log2 N
//!
//!   s  <  8  -> n = 4   (the 4 x 4 faces, the 8 x 4 equirect level)
//!   s >= 2N  -> n = N   (level 0)
//!   irradiance reads the n = 4 level, like s < 8
//! ```
//!
//! GGX lobes (roughness `r`) read the level whose texels are as wide as
//! the lobe's full width at half maximum, `2 theta_half(r)`, where a
//! texel of the side-`n` level spans `N a0 / n` (`a0` the input's texel
//! angle): `n(r) = max(N a0 / (2 theta_half), 4)`, level 0 for roughness
//! 0. It is an approximation like the Phong rule: a box of the lobe's
//! core width, without the GGX tails (the README gives its measured
//! error).
//!
//! Fractional levels blend the two levels around them linearly. On
//! non-power-of-two inputs, whose pyramids step from an odd side to a power
//! of two (see [`Pyramid`]), the level is the one of side `n(s)`,
//! interpolated in octaves between the levels around it
//! ([`Pyramid::level_of_side`]), which is the formula above whenever `N` is
//! a power of two.
//!
//! A box is not a cosine lobe, and the formula's box narrows faster than
//! the lobe: the level's texels are about `pi / s` wide on a cube (twice
//! that on an equirect map), while a Phong lobe is about `1 / sqrt(s)`
//! wide. So the box has the lobe's width only near `s = 10`; irradiance
//! (the 4-texel level, for a lobe of a hemisphere) comes out too sharp, and
//! from `s = 80` on the method nearly point-samples the input, which on a
//! probe with a sun is far off (the sun is not spread). An equirect
//! pyramid also smears near the poles, whose texels are thin. The
//! integration tests measure the error against the accurate method and
//! print it (`mipmap_method::error_against_the_accurate_method_on_a_real_probe`);
//! nothing here hides it.
//!
//! The method evaluates no lobe, so its [`Stats`] stay zero. Output rows
//! are spread over threads and every texel is one fixed computation, so
//! the result does not depend on the thread count.

use super::{Filtered, Lobe, Progress, Stats};
use crate::envmap::{EnvMap, Grid, Pyramid, Rgb};
use rayon::prelude::*;

/// Side of the level that irradiance and the widest Phong lobes
/// (`s < 8`) read: four texels across a cube face, or four equirect rows.
const WIDEST_SIDE: f64 = 4.0;

/// The fractional pyramid level the mipmap method reads for `lobe`:
/// the level of side `min(max(s / 2, 4), N)`, or of side 4 for irradiance
/// (see the module documentation). On a pyramid of side `N = 2^m` it is
/// `m - log2(min(max(s / 2, 4), N))`.
pub fn mipmap_level(pyramid: &Pyramid, lobe: Lobe) -> f64 {
    let side = match lobe {
        Lobe::Irradiance => WIDEST_SIDE,
        // `max` also sends a NaN shininess to the widest level.
        Lobe::Phong { shininess } => (shininess / 2.0).max(WIDEST_SIDE),
        Lobe::Ggx { .. } => {
            let input = pyramid.grid(0);
            let span = input.texel_angle() * input.side() as f64;
            // A delta's half angle is 0: the side is infinite, level 0.
            (span / (2.0 * lobe.half_angle())).max(WIDEST_SIDE)
        }
    };
    pyramid.level_of_side(side)
}

/// The mipmap method on a pyramid built beforehand, so that the outputs of
/// one input share it ([`super::prefilter`] with [`super::Method::Mipmap`]
/// builds one per call).
pub fn prefilter_with_pyramid(
    pyramid: &Pyramid,
    lobe: Lobe,
    grid: Grid,
    progress: &dyn Progress,
) -> Filtered {
    prefilter_lobes_with_pyramid(pyramid, &[lobe], grid, progress)
        .pop()
        .expect("one map per lobe")
}

/// [`prefilter_with_pyramid`] for several lobes onto one grid in one pass:
/// each output texel centre is located in the pyramid once for all lobes
/// (for a cube grid on an equirect input that is two polynomial `atan2`
/// per texel, measured about as long as one lobe's lookups in two levels:
/// 7 against 6.5 ms for a 256 cube on one thread). The maps, in the order of
/// `lobes`, are bit for bit those of one lobe at a time. `progress` counts
/// the grid's rows once.
pub fn prefilter_lobes_with_pyramid(
    pyramid: &Pyramid,
    lobes: &[Lobe],
    grid: Grid,
    progress: &dyn Progress,
) -> Vec<Filtered> {
    let levels: Vec<f64> = lobes.iter().map(|&l| mipmap_level(pyramid, l)).collect();
    let row_len = grid.row_len();
    let mut maps: Vec<Vec<Rgb>> = lobes.iter().map(|_| vec![[0.0; 3]; grid.len()]).collect();
    // Row r of every map, together, so that rows can go to threads.
    let mut rows: Vec<Vec<&mut [Rgb]>> = (0..grid.rows()).map(|_| Vec::new()).collect();
    for map in &mut maps {
        for (row, chunk) in rows.iter_mut().zip(map.chunks_mut(row_len)) {
            row.push(chunk);
        }
    }
    rows.into_par_iter()
        .enumerate()
        .for_each(|(row, mut outs)| {
            pyramid.sample_rows(&levels, grid, row, &mut outs);
            progress.advance(1);
        });
    maps.into_iter()
        .map(|texels| Filtered {
            map: EnvMap::new(grid, texels).expect("grid and texels agree"),
            stats: Stats::default(),
            method: super::Method::Mipmap,
            why: None,
            sh: None,
            reduced: None,
        })
        .collect()
}
