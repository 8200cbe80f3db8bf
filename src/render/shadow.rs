//! The object's shadow on the real surface, by differential rendering
//! (Debevec 1998; THEORY 7b).
//!
//! The surface is a plane `y = ground_y` facing +Y. At a point `x` of it,
//! `E_with = integral L(l) V(x, l) (n.l) dl` and `E_without` the same
//! integral with `V = 1` are estimated from the same directions, drawn by
//! [`EnvSampler`] in proportion to luminance times cosine (a sun is found
//! by every sample; a grey sky spreads them out), and the photo is
//! multiplied by `E_with / E_without` per channel. Where no sample is
//! blocked the two sums are the same numbers added in the same order, so
//! the ratio is exactly 1 and the photo's pixel is untouched.
//!
//! With a sun ([`SunLight`], issue 25) the environment is the residual
//! (the probe without its sun) and the sun adds its own term to both
//! sides, shadowed by its own rays over its disc:
//! `E_with = with / N + E_sun max(l.y, 0) V_sun`, `E_without = without / N
//! + E_sun max(l.y, 0)` (`N` the environment's samples, `with` and
//! `without` their sums). A sun below the plane's horizon (`l.y <= 0`)
//! adds nothing and traces no ray. Where nothing is blocked the two sides
//! are again the same numbers, so the ratio is exactly 1. Without a sun
//! the ratio is `with / without`, as it always was.
//!
//! The directions are drawn once: [`PATTERNS`] sets of `samples`, each a
//! Hammersley set with its own Cranley-Patterson rotation. A point uses
//! the set its key hashes to, so each point has a stratified set,
//! neighbours have different ones, and the table stays in cache (drawing
//! from the full-size 2D table per ray was three quarters of the shadow's
//! time, in cache misses).

use super::bvh::{Occluder, Ray};
use super::camera::Camera;
use super::sampling::{hash, offsets, point, EnvSample, EnvSampler};
use super::sun_light::SunLight;
use glam::{DMat3, DVec3};
use rayon::prelude::*;
use std::time::Instant;

/// Distinct sample sets the points choose from.
pub const PATTERNS: usize = 64;

/// The shadow catcher.
#[derive(Clone, Debug)]
pub struct Catcher<'a, O: Occluder + ?Sized> {
    bvh: &'a O,
    /// `samples x PATTERNS` directions, in the world.
    table: Vec<EnvSample>,
    ground_y: f64,
    samples: u32,
    lift: f64,
    /// The sun and its irradiance on the plane, if any.
    sun: Option<(&'a SunLight, [f64; 3])>,
}

impl<'a, O: Occluder + ?Sized> Catcher<'a, O> {
    /// The catcher of the plane `y = ground_y` under the environment of
    /// `sampler`, turned into the world by `map_to_world`; shadow rays
    /// start `lift` above the plane.
    pub fn new(
        bvh: &'a O,
        sampler: &EnvSampler,
        map_to_world: DMat3,
        ground_y: f64,
        samples: u32,
        lift: f64,
    ) -> Catcher<'a, O> {
        let table = (0..PATTERNS as u64)
            .flat_map(|o| (0..samples).map(move |k| point(k, samples, offsets(o))))
            .map(|(u, v)| sampler.sample(u, v, &map_to_world))
            .collect();
        Catcher {
            bvh,
            table,
            ground_y,
            samples,
            lift,
            sun: None,
        }
    }

    /// The catcher of an environment whose upper half is black: no
    /// environment rays, only a sun's ([`Catcher::with_sun`]).
    pub fn without_environment(bvh: &'a O, ground_y: f64, lift: f64) -> Catcher<'a, O> {
        Catcher {
            bvh,
            table: Vec::new(),
            ground_y,
            samples: 0,
            lift,
            sun: None,
        }
    }

    /// The same catcher with the sun's term on both sides (module
    /// documentation).
    pub fn with_sun(mut self, sun: &'a SunLight) -> Catcher<'a, O> {
        self.sun = Some((sun, sun.plane_irradiance()));
        self
    }

    /// Rays a ground point traces: the environment's, and the sun's.
    pub fn rays(&self) -> (u64, u64) {
        let sun = match self.sun {
            Some((s, e)) if e.iter().any(|&c| c > 0.0) => u64::from(s.samples()),
            _ => 0,
        };
        (u64::from(self.samples), sun)
    }

    /// `E_with / E_without` at the plane point `x` (its `y` is taken to be
    /// `ground_y`), RGB; `key` rotates the sample sets (one per pixel).
    pub fn ratio(&self, x: DVec3, key: u64) -> [f32; 3] {
        self.ratio_timed(x, key).0
    }

    /// [`Catcher::ratio`] and the seconds spent on the sun's rays.
    fn ratio_timed(&self, x: DVec3, key: u64) -> ([f32; 3], f64) {
        let origin = DVec3::new(x.x, self.ground_y + self.lift, x.z).as_vec3();
        let pattern = (hash(key) % PATTERNS as u64) as usize;
        let mut with = [0.0f64; 3];
        let mut without = [0.0f64; 3];
        for k in 0..self.samples as usize {
            let EnvSample { dir, contribution } = self.table[pattern * self.samples as usize + k];
            let ray = Ray {
                origin,
                dir: dir.as_vec3(),
            };
            let visible = !self.bvh.occluded(&ray, 0.0, f32::INFINITY);
            for c in 0..3 {
                without[c] += contribution[c];
                if visible {
                    with[c] += contribution[c];
                }
            }
        }
        let Some((sun, plane)) = self.sun else {
            let ratio = std::array::from_fn(|c| {
                if without[c] > 0.0 && with[c] != without[c] {
                    (with[c] / without[c]) as f32
                } else {
                    1.0
                }
            });
            return (ratio, 0.0);
        };
        let clock = Instant::now();
        let n = f64::from(self.samples.max(1));
        let v = if plane.iter().any(|&c| c > 0.0) {
            let (open, rays) = sun.visible(self.bvh, origin, sun.pattern(key), 0, 1);
            f64::from(open) / f64::from(rays)
        } else {
            1.0
        };
        let ratio = std::array::from_fn(|c| {
            let e_with = with[c] / n + plane[c] * v;
            let e_without = without[c] / n + plane[c];
            if e_without > 0.0 && e_with != e_without {
                (e_with / e_without) as f32
            } else {
                1.0
            }
        });
        (ratio, clock.elapsed().as_secs_f64())
    }
}

/// What [`ratios`] measured.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct RatioStats {
    /// Environment rays traced.
    pub env_rays: u64,
    /// The sun's rays traced.
    pub sun_rays: u64,
    /// Seconds spent on the sun's rays, summed over threads.
    pub sun_seconds: f64,
}

/// The ratio of every pixel of `camera`'s image whose centre ray meets
/// the plane (1 elsewhere), row-major, and the environment's rays traced
/// ([`ratios_measured`] counts the sun's too).
pub fn ratios<O: Occluder + ?Sized>(
    camera: &Camera,
    catcher: &Catcher<'_, O>,
    progress: &(dyn Fn(u64) + Sync),
) -> (Vec<[f32; 3]>, u64) {
    let (ratios, stats) = ratios_measured(camera, catcher, progress);
    (ratios, stats.env_rays)
}

/// The ratio of every pixel of `camera`'s image whose centre ray meets
/// the plane (1 elsewhere), row-major, and the rays traced. Rows run in
/// parallel; pixel `(px, py)` uses the key `py W + px`, whatever thread
/// computes it. Calls `progress(1)` after each row.
pub fn ratios_measured<O: Occluder + ?Sized>(
    camera: &Camera,
    catcher: &Catcher<'_, O>,
    progress: &(dyn Fn(u64) + Sync),
) -> (Vec<[f32; 3]>, RatioStats) {
    let (env_rays, sun_rays) = catcher.rays();
    let rows: Vec<(Vec<[f32; 3]>, u64, f64)> = (0..camera.height)
        .into_par_iter()
        .map(|py| {
            let mut hits = 0;
            let mut seconds = 0.0;
            let row = (0..camera.width)
                .map(|px| {
                    let d = camera.direction(px as f64 + 0.5, py as f64 + 0.5);
                    match on_plane(camera.eye, d, catcher.ground_y) {
                        Some(x) => {
                            hits += 1;
                            let (r, s) = catcher.ratio_timed(x, (py * camera.width + px) as u64);
                            seconds += s;
                            r
                        }
                        None => [1.0; 3],
                    }
                })
                .collect();
            progress(1);
            (row, hits, seconds)
        })
        .collect();
    let ground: u64 = rows.iter().map(|r| r.1).sum();
    let stats = RatioStats {
        env_rays: ground * env_rays,
        sun_rays: ground * sun_rays,
        sun_seconds: rows.iter().map(|r| r.2).sum(),
    };
    (rows.into_iter().flat_map(|r| r.0).collect(), stats)
}

/// Where the ray `eye + t dir` meets the plane `y = ground_y` in front of
/// the eye, seen from above.
pub fn on_plane(eye: DVec3, dir: DVec3, ground_y: f64) -> Option<DVec3> {
    if eye.y <= ground_y || dir.y >= 0.0 {
        return None;
    }
    let t = (ground_y - eye.y) / dir.y;
    Some(eye + t * dir)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::envmap::{EnvMap, Grid};
    use crate::render::bvh::Bvh;

    /// A huge roof at `y = 1` over the half plane `x < 0`: its corners and
    /// the BVH of its two triangles.
    fn half_roof() -> (Vec<glam::Vec3>, Bvh) {
        let big = 1e4;
        let positions = vec![
            glam::Vec3::new(-big, 1.0, -big),
            glam::Vec3::new(0.0, 1.0, -big),
            glam::Vec3::new(0.0, 1.0, big),
            glam::Vec3::new(-big, 1.0, big),
        ];
        let bvh = Bvh::new(&positions, &[[0, 1, 2], [0, 2, 3]]);
        (positions, bvh)
    }

    #[test]
    fn a_roof_over_half_a_constant_sky_halves_nothing_but_blocks_its_share() {
        // A huge roof y = 1 over x < 0 (half plane) seen from the origin of
        // the plane y = 0 under a constant sky: it hides the directions
        // with l.x < 0, half the cosine weight, so the ratio is 1/2 (on
        // paper; the estimate has 256 samples).
        let (positions, bvh) = half_roof();
        let sky = EnvMap::constant(Grid::equirect(64), [1.0; 3]);
        let sampler = EnvSampler::new(&sky).unwrap();
        let catcher = Catcher::new(&bvh, &sampler, DMat3::IDENTITY, 0.0, 256, 1e-6);
        let r = catcher.ratio(DVec3::ZERO, 3);
        assert!((r[0] - 0.5).abs() < 0.05, "{r:?}");
        // Far beyond the roof's edge, its cone shrinks: the ratio tends to 1.
        let r = catcher.ratio(DVec3::new(1e3, 0.0, 0.0), 3);
        assert!(r[0] > 0.99, "{r:?}");
        // Nothing above at all: exactly 1.
        let none = Bvh::new(&positions, &[]);
        let catcher = Catcher::new(&none, &sampler, DMat3::IDENTITY, 0.0, 256, 1e-6);
        assert_eq!(catcher.ratio(DVec3::ZERO, 3), [1.0; 3]);
    }

    #[test]
    fn a_sun_counts_on_both_sides_and_below_the_horizon_lights_nothing() {
        // The roof of the test above, x < 0 at height 1, over a black sky.
        // A sun straight up: the origin (under the roof's edge, the disc
        // half hidden) sees half its disc, far under the roof none and
        // far outside all of it, so the ratio is V itself: 1/2, 0, 1.
        let (_, bvh) = half_roof();
        let up = SunLight::new(DVec3::Y, 2.0, [5.0; 3], DMat3::IDENTITY, 80.0, 256);
        let catcher = Catcher::without_environment(&bvh, 0.0, 1e-6).with_sun(&up);
        let r = catcher.ratio(DVec3::ZERO, 9);
        assert!((r[0] - 0.5).abs() < 0.05, "{r:?}");
        assert_eq!(catcher.ratio(DVec3::new(-10.0, 0.0, 0.0), 9), [0.0; 3]);
        assert_eq!(catcher.ratio(DVec3::new(10.0, 0.0, 0.0), 9), [1.0; 3]);
        assert_eq!(catcher.rays(), (0, 256));
        // Below the plane's horizon: no term, no ray, and under a sky the
        // ratio is the sky's alone.
        let down = SunLight::new(
            DVec3::new(0.6, -0.8, 0.0),
            2.0,
            [5.0; 3],
            DMat3::IDENTITY,
            80.0,
            16,
        );
        let sky = EnvMap::constant(Grid::equirect(64), [1.0; 3]);
        let sampler = EnvSampler::new(&sky).unwrap();
        let alone = Catcher::new(&bvh, &sampler, DMat3::IDENTITY, 0.0, 256, 1e-6);
        let with = Catcher::new(&bvh, &sampler, DMat3::IDENTITY, 0.0, 256, 1e-6).with_sun(&down);
        assert_eq!(with.rays(), (256, 0));
        let (a, b) = (alone.ratio(DVec3::ZERO, 3), with.ratio(DVec3::ZERO, 3));
        assert!((a[0] - b[0]).abs() < 1e-6 && a[0] < 0.6, "{a:?} {b:?}");
    }
}
