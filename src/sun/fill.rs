//! Taking the sun out: its region filled from the sky around it, and the
//! light measured as what the fill took away (issue 25; docs/sun.md,
//! "Removing it").
//!
//! Rules:
//! - **The fill is harmonic**: each region texel becomes the mean of its
//!   four edge neighbours ([`crate::envmap::Grid::neighbours`]), the
//!   texels outside the region (its border ring) held as they are: the
//!   discrete Laplace equation with the ring as its boundary. It is the
//!   smoothest surface through the ring: it carries a sky's gradient
//!   across the hole (a sun on a sunset's horizon sits on a steep one),
//!   where the ring's mean would leave a flat patch, and by the maximum
//!   principle it is never brighter than the ring, so the residual has no
//!   new peak.
//! - It is solved per channel by successive over-relaxation in the
//!   region's texel order, from the ring's solid-angle weighted mean,
//!   `omega = 2 / (1 + sin(pi / (d + 1)))` for a region `d` texels across
//!   (`d = 2 sqrt(n / pi)` for `n` texels), until no texel moves by more
//!   than [`TOLERANCE`] of the ring's largest value, at most
//!   [`MAX_SWEEPS`] sweeps; the values are stored as the map's f32, each
//!   channel at most the input texel's (where the input dips below the
//!   fill in one channel, nothing of that channel is taken: the light has
//!   no negative part).
//! - **At the input's precision**: when every input value is exactly a
//!   half float ([`crate::io::is_half`]: a half EXR, or an RGBE `.hdr`
//!   whose values, `(m + 0.5) 2^(e - 136)` with 9 significant bits, all
//!   lie in the half's reach: no lit texel's brightest channel below
//!   about 1.5e-5 or above 65504, and no `EXPOSURE` but a power of two),
//!   each fill value is rounded to the nearest half, so the whole
//!   residual is halves and is written as such without loss
//!   ([`Removed::half`]). Rounding is monotone and the input's value is
//!   a half, so the fill stays at most the input.
//! - **The light** is what the fill took away, from the f32 values
//!   stored: `E = sum_t (L_t - F_t) dw_t` (RGB, exact solid angles), so
//!   residual plus light is the input's energy to rounding. Its direction
//!   is the mean of the region's texel directions weighted by the
//!   luminance taken away times solid angle, its solid angle the sum of
//!   the texels', its radius that of a cap of that solid angle, its
//!   radiance `E` over the solid angle.

use super::find::Region;
use super::{luminance, Sun};
use crate::envmap::EnvMap;
use crate::io;
use glam::DVec3;
use std::collections::HashMap;

/// The fill has converged when no texel moves by more than this fraction
/// of the ring's largest value in a sweep.
pub const TOLERANCE: f64 = 1e-7;
/// Sweeps at most.
pub const MAX_SWEEPS: usize = 20_000;

/// The sun taken out of a map.
#[derive(Clone, Debug, PartialEq)]
pub struct Removed {
    /// The map with the region filled.
    pub residual: EnvMap,
    /// The light.
    pub sun: Sun,
    /// Sweeps the fill took.
    pub sweeps: usize,
    /// Every residual value is exactly a half float (module rules).
    pub half: bool,
}

/// A region texel's neighbour: another region texel (its index in the
/// region) or a ring texel (its index in the map), held as it is.
#[derive(Clone, Copy)]
enum Link {
    Region(usize),
    Ring(usize),
}

/// Fills `region` of `map` from its ring and measures the light (module
/// rules). The map becomes the residual in place: nothing map-sized is
/// allocated, whose pages alone would cost more than the fill.
pub fn remove(map: EnvMap, region: &Region) -> Removed {
    let grid = map.grid();
    let slot: HashMap<usize, usize> = region
        .texels
        .iter()
        .enumerate()
        .map(|(s, &k)| (k, s))
        .collect();
    let n = region.texels.len();
    let links: Vec<[Link; 4]> = region
        .texels
        .iter()
        .map(|&k| {
            grid.neighbours(k)
                .map(|m| slot.get(&m).map_or(Link::Ring(m), |&s| Link::Region(s)))
        })
        .collect();
    // The ring: neighbours outside the region, each once.
    let mut ring: Vec<usize> = links
        .iter()
        .flatten()
        .filter_map(|l| match *l {
            Link::Ring(m) => Some(m),
            Link::Region(_) => None,
        })
        .collect();
    ring.sort_unstable();
    ring.dedup();
    let input = map.texels();
    let mut values: Vec<[f64; 3]> = vec![[0.0; 3]; n];
    let mut sweeps = 0;
    let d = 2.0 * (n as f64 / std::f64::consts::PI).sqrt();
    let omega = 2.0 / (1.0 + (std::f64::consts::PI / (d + 1.0)).sin());
    for c in 0..3 {
        let (mut num, mut den, mut top) = (0.0, 0.0, 0.0f64);
        for &m in &ring {
            let w = grid.texel_solid_angle(m);
            num += w * input[m][c] as f64;
            den += w;
            top = top.max((input[m][c] as f64).abs());
        }
        let mean = if den > 0.0 { num / den } else { 0.0 };
        let mut v: Vec<f64> = vec![mean; n];
        let tol = TOLERANCE * top;
        for sweep in 1..=MAX_SWEEPS {
            let mut moved = 0.0f64;
            for s in 0..n {
                let sum: f64 = links[s]
                    .iter()
                    .map(|l| match *l {
                        Link::Ring(m) => input[m][c] as f64,
                        Link::Region(r) => v[r],
                    })
                    .sum();
                let new = v[s] + omega * (0.25 * sum - v[s]);
                moved = moved.max((new - v[s]).abs());
                v[s] = new;
            }
            sweeps = sweeps.max(sweep);
            if moved <= tol {
                break;
            }
        }
        for s in 0..n {
            values[s][c] = v[s];
        }
    }
    let half = input.iter().flatten().all(|&v| io::is_half(v));
    let precision = |v: f32| if half { io::round_to_half(v) } else { v };
    let mut fills = Vec::with_capacity(n);
    let mut e = [0.0f64; 3];
    let mut solid = 0.0;
    let mut toward = DVec3::ZERO;
    for (s, &k) in region.texels.iter().enumerate() {
        // Never above the input, channel by channel: the light has no
        // negative part.
        let fill: [f32; 3] =
            std::array::from_fn(|c| precision((values[s][c] as f32).min(input[k][c])));
        fills.push(fill);
        let w = grid.texel_solid_angle(k);
        let taken: [f64; 3] = std::array::from_fn(|c| (input[k][c] as f64 - fill[c] as f64) * w);
        for c in 0..3 {
            e[c] += taken[c];
        }
        solid += w;
        toward += grid.texel_dir(k) * luminance(taken);
    }
    let direction = if toward.length() > 0.0 {
        toward.normalize()
    } else {
        grid.texel_dir(region.texels[0])
    };
    let sun = Sun {
        direction: direction.to_array(),
        angular_radius_deg: Sun::cap_radius_deg(solid),
        solid_angle_sr: solid,
        irradiance: e,
        radiance: e.map(|x| x / solid),
        illuminance: luminance(e),
        texels: n,
        threshold: region.threshold,
    };
    Removed {
        residual: {
            let mut map = map;
            for (&k, fill) in region.texels.iter().zip(fills) {
                map.texels_mut()[k] = fill;
            }
            map
        },
        sun,
        sweeps,
        half,
    }
}
