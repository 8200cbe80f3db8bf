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
//! The directions are drawn once: [`PATTERNS`] sets of `samples`, each a
//! Hammersley set with its own Cranley-Patterson rotation. A point uses
//! the set its key hashes to, so each point has a stratified set,
//! neighbours have different ones, and the table stays in cache (drawing
//! from the full-size 2D table per ray was three quarters of the shadow's
//! time, in cache misses).

use super::bvh::{Occluder, Ray};
use super::camera::Camera;
use super::sampling::{hash, offsets, point, EnvSample, EnvSampler};
use glam::{DMat3, DVec3};
use rayon::prelude::*;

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
        }
    }

    /// `E_with / E_without` at the plane point `x` (its `y` is taken to be
    /// `ground_y`), RGB; `key` rotates the sample set (one per pixel).
    pub fn ratio(&self, x: DVec3, key: u64) -> [f32; 3] {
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
        std::array::from_fn(|c| {
            if without[c] > 0.0 && with[c] != without[c] {
                (with[c] / without[c]) as f32
            } else {
                1.0
            }
        })
    }
}

/// The ratio of every pixel of `camera`'s image whose centre ray meets
/// the plane (1 elsewhere), row-major, and the rays traced. Rows run in
/// parallel; pixel `(px, py)` uses the key `py W + px`, whatever thread
/// computes it. Calls `progress(1)` after each row.
pub fn ratios<O: Occluder + ?Sized>(
    camera: &Camera,
    catcher: &Catcher<'_, O>,
    progress: &(dyn Fn(u64) + Sync),
) -> (Vec<[f32; 3]>, u64) {
    let rows: Vec<(Vec<[f32; 3]>, u64)> = (0..camera.height)
        .into_par_iter()
        .map(|py| {
            let mut rays = 0;
            let row = (0..camera.width)
                .map(|px| {
                    let d = camera.direction(px as f64 + 0.5, py as f64 + 0.5);
                    match on_plane(camera.eye, d, catcher.ground_y) {
                        Some(x) => {
                            rays += u64::from(catcher.samples);
                            catcher.ratio(x, (py * camera.width + px) as u64)
                        }
                        None => [1.0; 3],
                    }
                })
                .collect();
            progress(1);
            (row, rays)
        })
        .collect();
    let rays = rows.iter().map(|r| r.1).sum();
    (rows.into_iter().flat_map(|r| r.0).collect(), rays)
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

    #[test]
    fn a_roof_over_half_a_constant_sky_halves_nothing_but_blocks_its_share() {
        // A huge roof y = 1 over x < 0 (half plane) seen from the origin of
        // the plane y = 0 under a constant sky: it hides the directions
        // with l.x < 0, half the cosine weight, so the ratio is 1/2 (on
        // paper; the estimate has 256 samples).
        let big = 1e4;
        let positions = vec![
            glam::Vec3::new(-big, 1.0, -big),
            glam::Vec3::new(0.0, 1.0, -big),
            glam::Vec3::new(0.0, 1.0, big),
            glam::Vec3::new(-big, 1.0, big),
        ];
        let bvh = Bvh::new(&positions, &[[0, 1, 2], [0, 2, 3]]);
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
}
