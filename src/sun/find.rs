//! Finding the sun in a map: the compact bright region around its
//! brightest texel (issue 25; docs/sun.md, "Finding it").
//!
//! Rules:
//! - Luminance is Rec. 709's ([`super::luminance`]) of each texel,
//!   negatives taken as 0.
//! - **The peak** `P`: the brightest texel (the first in texel order on a
//!   tie).
//! - **The sky around it** `B`: the median luminance of the texels whose
//!   centres lie between [`SKY_INNER_DEG`] and [`SKY_OUTER_DEG`] from the
//!   peak's (solid-angle weighted, so an equirect map's crowded pole rows
//!   count for what they cover), at least `P` times [`MIN_SKY_FRACTION`]
//!   (a black surround would make every lit texel the sun's).
//! - **The threshold** `tau` (`--sun-threshold`, default
//!   [`DEFAULT_THRESHOLD`]) sets the level between the two on a log
//!   scale: `T = B^(1 - tau) P^tau` (0 the sky's level, 1 the peak's).
//! - **The region**: the texels brighter than `T` connected to the peak
//!   through shared edges ([`crate::envmap::Grid::neighbours`]: across the
//!   equirect seam and poles and across cube face edges), a path being
//!   allowed to cross up to [`BRIDGE_DEG`] of dimmer texels (in texel
//!   steps of the grid's [`crate::envmap::Grid::texel_angle`]) between
//!   two bright ones, grown breadth first in a fixed order. The bridge
//!   takes in the glare and flare around a sun that a camera records as
//!   separate specks (the `sky` and `esplanade` probes have 8 and 17 such
//!   texels 0.7 to 5 degrees from the disc): left in the map, each is a
//!   firefly the filters would sample.
//! - **A sun** is a region that is bright (`P / B` at least
//!   [`MIN_CONTRAST`]) and compact (the cap of its solid angle no wider
//!   than [`MAX_RADIUS_DEG`], and no texel of it farther than that from
//!   the peak); otherwise there is none, and [`NoSun`] says which test
//!   failed with its figures. A region that grows past the cap stops
//!   growing there (the test has failed).

use super::luminance;
use crate::envmap::{EnvMap, Grid};
use glam::DVec3;
use std::collections::{HashMap, HashSet, VecDeque};

/// The sky is sampled from this far from the peak, degrees.
pub const SKY_INNER_DEG: f64 = 10.0;
/// ... to this far, degrees.
pub const SKY_OUTER_DEG: f64 = 20.0;
/// The sky's level is at least the peak's times this.
pub const MIN_SKY_FRACTION: f64 = 1e-6;
/// The default `tau` (docs/sun.md: chosen on the shared probes).
pub const DEFAULT_THRESHOLD: f64 = 0.5;
/// A sun is at least this many times brighter than the sky around it.
pub const MIN_CONTRAST: f64 = 100.0;
/// A sun's region is no wider than a cap of this radius, degrees.
pub const MAX_RADIUS_DEG: f64 = 5.0;
/// A path through the region may cross this much of dimmer texels,
/// degrees.
pub const BRIDGE_DEG: f64 = 1.5;

/// The region found (module rules).
#[derive(Clone, Debug, PartialEq)]
pub struct Region {
    /// Its texels, in the order they were reached (the peak first).
    pub texels: Vec<usize>,
    /// The peak's luminance `P`.
    pub peak: f64,
    /// The sky's level `B`.
    pub sky: f64,
    /// The level `T` its texels exceed.
    pub level: f64,
    /// The threshold `tau`.
    pub threshold: f64,
}

/// Why a map has no sun (module rules).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum NoSun {
    /// The map has no light at all.
    Black,
    /// The peak stands out from the sky around it by only this much.
    Dim {
        /// `P / B`.
        contrast: f64,
    },
    /// The region above the level is wider than a sun.
    Wide {
        /// `P / B`.
        contrast: f64,
    },
}

impl NoSun {
    /// The one line prefilter prints.
    pub fn describe(self) -> String {
        match self {
            NoSun::Black => "no sun: the map is black".into(),
            NoSun::Dim { contrast } => format!(
                "no sun: the brightest texel is {contrast:.1} times the sky {SKY_INNER_DEG}-{SKY_OUTER_DEG} degrees around it, under the {MIN_CONTRAST} a sun needs"
            ),
            NoSun::Wide { contrast } => format!(
                "no sun: the bright region around the brightest texel ({contrast:.0} times the sky around it) is wider than a {MAX_RADIUS_DEG}-degree cap"
            ),
        }
    }
}

/// Luminance of every texel, negatives as 0.
pub fn luminances(map: &EnvMap) -> Vec<f64> {
    map.texels().iter().map(texel_luminance).collect()
}

/// A texel's luminance, negatives as 0.
fn texel_luminance(t: &[f32; 3]) -> f64 {
    luminance([t[0] as f64, t[1] as f64, t[2] as f64]).max(0.0)
}

/// The solid-angle weighted median of `(value, weight)` pairs.
fn weighted_median(mut v: Vec<(f64, f64)>) -> f64 {
    v.sort_by(|a, b| a.0.total_cmp(&b.0));
    let half = 0.5 * v.iter().map(|x| x.1).sum::<f64>();
    let mut acc = 0.0;
    for &(x, w) in &v {
        acc += w;
        if acc >= half {
            return x;
        }
    }
    v.last().map_or(0.0, |x| x.0)
}

/// The `(luminance, solid angle)` of every texel whose direction lies
/// between `cos_in` and `cos_out` of `d` (around the peak `p`), found by
/// a flood from the peak over the grid's neighbours through the cap
/// `cos >= cos_out`: a cap is connected across seams, poles and face
/// edges, so the flood visits every texel in it, and only those (a few
/// percent of the map rather than all of it).
fn sky_ring(
    grid: &Grid,
    y: impl Fn(usize) -> f64,
    p: usize,
    d: DVec3,
    cos_in: f64,
    cos_out: f64,
) -> Vec<(f64, f64)> {
    let mut seen = HashSet::from([p]);
    let mut stack = vec![p];
    let mut ring = Vec::new();
    while let Some(k) = stack.pop() {
        let c = grid.texel_dir(k).dot(d);
        if c <= cos_in {
            ring.push((y(k), grid.texel_solid_angle(k)));
        }
        for n in grid.neighbours(k) {
            if grid.texel_dir(n).dot(d) >= cos_out && seen.insert(n) {
                stack.push(n);
            }
        }
    }
    ring
}

/// Finds the sun's region in `map` at threshold `tau` (module rules).
pub fn find(map: &EnvMap, tau: f64) -> Result<Region, NoSun> {
    let grid = map.grid();
    // Luminances where they are needed, never a map-sized table: the
    // pages of one cost more than the whole search (docs/sun.md, "Cost").
    let y = |k: usize| texel_luminance(&map.texels()[k]);
    let (p, peak) =
        map.texels()
            .iter()
            .enumerate()
            .fold((0, f64::NEG_INFINITY), |(k, m), (i, t)| {
                let v = texel_luminance(t);
                if v > m {
                    (i, v)
                } else {
                    (k, m)
                }
            });
    if peak <= 0.0 || peak.is_nan() {
        return Err(NoSun::Black);
    }
    let d = grid.texel_dir(p);
    let (cos_in, cos_out) = (
        SKY_INNER_DEG.to_radians().cos(),
        SKY_OUTER_DEG.to_radians().cos(),
    );
    let ring = sky_ring(&grid, y, p, d, cos_in, cos_out);
    let sky = weighted_median(ring).max(peak * MIN_SKY_FRACTION);
    let contrast = peak / sky;
    if contrast < MIN_CONTRAST {
        return Err(NoSun::Dim { contrast });
    }
    let level = sky.powf(1.0 - tau) * peak.powf(tau);
    let max_omega = 2.0 * std::f64::consts::PI * (1.0 - MAX_RADIUS_DEG.to_radians().cos());
    let cos_max = MAX_RADIUS_DEG.to_radians().cos();
    let cos_explore = (MAX_RADIUS_DEG + BRIDGE_DEG).to_radians().cos();
    let bridge = (BRIDGE_DEG.to_radians() / grid.texel_angle()).ceil() as i64;
    // Per texel reached, the most dim steps a path reaching it may still
    // take (absent: not reached, -1).
    let mut left = HashMap::from([(p, bridge)]);
    let mut texels = vec![p];
    let mut omega = grid.texel_solid_angle(p);
    let mut queue = VecDeque::from([p]);
    while let Some(k) = queue.pop_front() {
        for n in grid.neighbours(k) {
            let c = grid.texel_dir(n).dot(d);
            if c < cos_explore {
                continue;
            }
            let bright = y(n) > level;
            let l = if bright { bridge } else { left[&k] - 1 };
            let before = left.get(&n).copied().unwrap_or(-1);
            if l <= before {
                continue;
            }
            if bright && before < 0 {
                if c < cos_max {
                    return Err(NoSun::Wide { contrast });
                }
                texels.push(n);
                omega += grid.texel_solid_angle(n);
                if omega > max_omega {
                    return Err(NoSun::Wide { contrast });
                }
            }
            left.insert(n, l);
            queue.push_back(n);
        }
    }
    Ok(Region {
        texels,
        peak,
        sky,
        level,
        threshold: tau,
    })
}
