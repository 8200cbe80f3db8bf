//! The sun as a disc light (issue 25): a cap of angular radius `alpha`
//! around the unit direction `l` (towards the sun), of uniform radiance
//! `E / Omega`, `Omega = 2 pi (1 - cos alpha)`, where `E` is the
//! irradiance at normal incidence that `sun.json` holds.
//!
//! # Terms
//! With `V` the fraction of the disc that shadow rays find unblocked:
//! ```text
//!   diffuse  = k_d E max(n.l, 0) V / pi
//!   specular = k_s V ((s + 1) / (2 pi)) (E / Omega) integral_disc max(0, r.w)^s dw
//! ```
//! the normalised Phong lobe of CONVENTIONS 4 (the one the reflection
//! maps hold) integrated over the disc. For a disc narrower than the lobe
//! the integral is `Omega max(0, r.l)^s` to second order: the disc's mean
//! of `exp(-s t^2 / 2)` (`t` the angle from `r`) differs from the centre's
//! value by `(alpha^2 / 8)` times its Laplacian, relative error about
//! `s alpha^2 / 4` at the peak and in the lobe's flanks. So the centre
//! alone is used while `s alpha^2 / 4 <= NARROW_ERROR` (1 %: the real sun,
//! half a degree, up to `s = 525`), and above it the disc is integrated by
//! a fixed quadrature: rings equal in angle, each of its exact solid angle
//! `2 pi (cos t_i - cos t_{i+1})`, split into sectors, one point at each
//! cell's middle angle; the weights sum to `Omega` exactly. The number of
//! rings follows the lobe (`ceil(4 alpha sqrt(s))`, at least 4, at most
//! 64; four sectors a ring), so a ring is at most a quarter of the
//! lobe's width `1 / sqrt(s)`. Where the lobe's weight over the whole disc
//! is under [`LOBE_CUT`] of its peak, the term is 0 (no evaluation).
//!
//! # Visibility
//! The disc is sampled uniformly in solid angle, `cos t = 1 - u (1 - cos
//! alpha)`, `phi = 2 pi v`, with the renderer's Hammersley points
//! ([`super::sampling`]): [`PATTERNS`] sets of `samples` directions, each
//! with its own rotation, drawn once. A pixel uses the set its index
//! hashes to; the pixel's `m` raster samples share it, sample `j` tracing
//! the points `j, j + m, j + 2m, ...` (at least one, `j mod samples` when
//! `j >= samples`), so `samples` rays per pixel in all and the pixel's
//! rays together are one stratified set. The ground catcher traces the
//! whole set at each ground pixel.

use super::bvh::{Occluder, Ray};
use super::sampling::{around, hash, offsets, point};
use crate::numeric::exact as math;
use glam::{DMat3, DVec3, Vec3};
use std::f64::consts::PI;

/// Distinct sample sets the pixels choose from (as the ground shadow).
pub const PATTERNS: usize = super::shadow::PATTERNS;

/// The centre's relative error allowed before the lobe is integrated over
/// the disc (module documentation).
pub const NARROW_ERROR: f64 = 0.01;

/// A lobe weight under this fraction of its peak counts as 0.
pub const LOBE_CUT: f64 = 1e-9;

/// Quadrature rings per lobe width over the disc's radius.
const RINGS_PER_LOBE: f64 = 4.0;
/// Fewest and most quadrature rings.
const RINGS: (usize, usize) = (4, 64);
/// Sectors per ring.
const SECTORS_PER_RING: usize = 4;

/// Keeps the sun's sample sets apart from the ground shadow's, which hash
/// the same pixel index.
const SALT: u64 = 0x5u64 << 60;

/// How the specular lobe meets the disc.
#[derive(Clone, Debug, PartialEq)]
pub enum SunLobe {
    /// The disc is narrower than the lobe: its centre.
    Centre,
    /// The fixed quadrature: unit directions and their solid angles.
    Disc {
        /// Rings of the quadrature.
        rings: usize,
        /// Sectors of each ring.
        sectors: usize,
        /// Points, in the world.
        dirs: Vec<DVec3>,
        /// Their solid angles (summing to `Omega`).
        weights: Vec<f64>,
    },
}

/// The sun, ready to light and to be shadowed.
#[derive(Clone, Debug)]
pub struct SunLight {
    /// Towards the sun's centre, in the world.
    dir: DVec3,
    /// `1 - cos alpha`, from `2 sin^2(alpha / 2)` (no cancellation).
    one_minus_cos: f64,
    /// `E`, RGB.
    irradiance: [f64; 3],
    /// Phong shininess of the material.
    shininess: f64,
    /// The centre or the quadrature.
    lobe: SunLobe,
    /// `c^s < LOBE_CUT` below this cosine.
    lobe_min_cos: f64,
    /// Rays per pixel.
    samples: u32,
    /// `PATTERNS x samples` directions over the disc, in the world.
    table: Vec<Vec3>,
}

impl SunLight {
    /// The sun whose centre the map holds towards `map_dir` (unit), turned
    /// into the world by `map_to_world`, of angular radius `radius_deg`
    /// and irradiance `irradiance`, for a material of Phong shininess
    /// `shininess`, with `samples` shadow rays a pixel.
    pub fn new(
        map_dir: DVec3,
        radius_deg: f64,
        irradiance: [f64; 3],
        map_to_world: DMat3,
        shininess: f64,
        samples: u32,
    ) -> SunLight {
        let dir = (map_to_world * map_dir).normalize();
        let radius = radius_deg.to_radians();
        let half = math::sin(radius / 2.0);
        let one_minus_cos = 2.0 * half * half;
        let lobe = if shininess * radius * radius / 4.0 <= NARROW_ERROR {
            SunLobe::Centre
        } else {
            quadrature(dir, radius, shininess)
        };
        let samples = samples.max(1);
        let table = (0..PATTERNS as u64)
            .flat_map(|o| (0..samples).map(move |k| point(k, samples, offsets(o ^ SALT))))
            .map(|(u, v)| disc_point(dir, one_minus_cos, u, v).as_vec3())
            .collect();
        SunLight {
            dir,
            one_minus_cos,
            irradiance,
            shininess,
            lobe,
            lobe_min_cos: math::powf(LOBE_CUT, 1.0 / shininess),
            samples,
            table,
        }
    }

    /// Towards the sun, in the world.
    pub fn direction(&self) -> DVec3 {
        self.dir
    }

    /// The disc's solid angle `2 pi (1 - cos alpha)`.
    pub fn solid_angle(&self) -> f64 {
        2.0 * PI * self.one_minus_cos
    }

    /// How the specular lobe is evaluated.
    pub fn lobe(&self) -> &SunLobe {
        &self.lobe
    }

    /// Shadow rays per pixel.
    pub fn samples(&self) -> u32 {
        self.samples
    }

    /// `E max(n.l, 0) / pi`: the diffuse term of an unshadowed white
    /// surface of unit normal `n`.
    pub fn diffuse(&self, n: DVec3) -> [f64; 3] {
        let c = n.dot(self.dir).max(0.0) / PI;
        self.irradiance.map(|e| e * c)
    }

    /// `E max(l.y, 0)`: the irradiance it gives the ground plane.
    pub fn plane_irradiance(&self) -> [f64; 3] {
        let c = self.dir.y.max(0.0);
        self.irradiance.map(|e| e * c)
    }

    /// `((s + 1) / (2 pi)) (E / Omega) integral_disc max(0, r.w)^s dw` at
    /// the unit reflection direction `r` (module documentation).
    pub fn specular(&self, r: DVec3) -> [f64; 3] {
        let s = self.shininess;
        let norm = (s + 1.0) / (2.0 * PI);
        let c = r.dot(self.dir).clamp(-1.0, 1.0);
        let mean = match &self.lobe {
            SunLobe::Centre => {
                if c <= self.lobe_min_cos {
                    return [0.0; 3];
                }
                math::powf(c, s)
            }
            SunLobe::Disc { dirs, weights, .. } => {
                // The disc's nearest point to r is at cos(max(0, t - alpha)).
                let cos_a = 1.0 - self.one_minus_cos;
                let nearest = if c >= cos_a {
                    1.0
                } else {
                    let sin_t = ((1.0 - c) * (1.0 + c)).sqrt();
                    let sin_a = (self.one_minus_cos * (2.0 - self.one_minus_cos)).sqrt();
                    c * cos_a + sin_t * sin_a
                };
                if nearest <= self.lobe_min_cos {
                    return [0.0; 3];
                }
                let mut sum = 0.0;
                for (w, &dw) in dirs.iter().zip(weights) {
                    let c = r.dot(*w);
                    if c > self.lobe_min_cos {
                        sum += math::powf(c, s) * dw;
                    }
                }
                sum / self.solid_angle()
            }
        };
        self.irradiance.map(|e| norm * e * mean)
    }

    /// The sample set of the pixel `key`.
    pub fn pattern(&self, key: u64) -> usize {
        (hash(key ^ SALT) % PATTERNS as u64) as usize
    }

    /// The directions of sample set `pattern`, in the world.
    pub fn set(&self, pattern: usize) -> &[Vec3] {
        &self.table[pattern * self.samples as usize..][..self.samples as usize]
    }

    /// Unblocked rays and rays traced from `origin` over the points of
    /// `pattern` that raster sample `j` of `m` owns (module
    /// documentation); `m = 1` traces the whole set.
    pub fn visible<O: Occluder + ?Sized>(
        &self,
        bvh: &O,
        origin: Vec3,
        pattern: usize,
        j: u32,
        m: u32,
    ) -> (u32, u32) {
        let set = self.set(pattern);
        let mut open = 0;
        let mut rays = 0;
        let mut trace = |k: u32| {
            let ray = Ray {
                origin,
                dir: set[k as usize],
            };
            rays += 1;
            if !bvh.occluded(&ray, 0.0, f32::INFINITY) {
                open += 1;
            }
        };
        if j >= self.samples {
            trace(j % self.samples);
        } else {
            let mut k = j;
            while k < self.samples {
                trace(k);
                k += m.max(1);
            }
        }
        (open, rays)
    }
}

/// The disc point of `(u, v)` in `[0, 1)^2`, uniform in solid angle.
fn disc_point(dir: DVec3, one_minus_cos: f64, u: f64, v: f64) -> DVec3 {
    let down = u * one_minus_cos;
    let cos_t = 1.0 - down;
    let sin_t = (down * (2.0 - down)).max(0.0).sqrt();
    let (s, c) = math::sin_cos(2.0 * PI * v);
    around(dir, DVec3::new(sin_t * c, sin_t * s, cos_t)).normalize()
}

/// The fixed quadrature of the disc (module documentation).
fn quadrature(dir: DVec3, radius: f64, shininess: f64) -> SunLobe {
    let rings =
        ((RINGS_PER_LOBE * radius * shininess.sqrt()).ceil() as usize).clamp(RINGS.0, RINGS.1);
    let sectors = SECTORS_PER_RING * rings;
    let mut dirs = Vec::with_capacity(rings * sectors);
    let mut weights = Vec::with_capacity(rings * sectors);
    for i in 0..rings {
        let (t0, t1) = (
            radius * i as f64 / rings as f64,
            radius * (i + 1) as f64 / rings as f64,
        );
        // cos t0 - cos t1 = 2 sin((t1 + t0) / 2) sin((t1 - t0) / 2).
        let band = 2.0 * math::sin((t1 + t0) / 2.0) * math::sin((t1 - t0) / 2.0);
        let (st, ct) = math::sin_cos((t0 + t1) / 2.0);
        for k in 0..sectors {
            let (sp, cp) = math::sin_cos(2.0 * PI * (k as f64 + 0.5) / sectors as f64);
            dirs.push(around(dir, DVec3::new(st * cp, st * sp, ct)).normalize());
            weights.push(2.0 * PI * band / sectors as f64);
        }
    }
    SunLobe::Disc {
        rings,
        sectors,
        dirs,
        weights,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sun(radius_deg: f64, s: f64) -> SunLight {
        SunLight::new(
            DVec3::new(0.0, 0.6, -0.8),
            radius_deg,
            [3.0, 2.0, 1.0],
            DMat3::IDENTITY,
            s,
            16,
        )
    }

    #[test]
    fn the_disc_samples_lie_in_the_disc_and_cover_it_evenly() {
        // Uniform in solid angle: the mean of 1 - cos t over the cap is
        // (1 - cos alpha) / 2, and no point is further than alpha.
        let light = sun(2.0, 80.0);
        let cos_a = 2f64.to_radians().cos();
        let mut mean = 0.0;
        for d in &light.table {
            let c = d.as_dvec3().dot(light.dir);
            assert!(c >= cos_a - 1e-6, "{c}");
            mean += (1.0 - c) / light.table.len() as f64;
        }
        assert!(
            (mean - (1.0 - cos_a) / 2.0).abs() < 0.02 * (1.0 - cos_a),
            "{mean}"
        );
    }

    #[test]
    fn the_quadrature_weights_sum_to_the_cap_and_the_switch_is_where_documented() {
        // s alpha^2 / 4 <= 0.01: half a degree is the centre up to s = 525.
        assert_eq!(sun(0.5, 500.0).lobe, SunLobe::Centre);
        let light = sun(0.5, 600.0);
        let SunLobe::Disc { weights, .. } = &light.lobe else {
            panic!("{:?}", light.lobe);
        };
        let omega = 2.0 * PI * (1.0 - 0.5f64.to_radians().cos());
        let sum: f64 = weights.iter().sum();
        assert!((sum - omega).abs() < 1e-12 * omega, "{sum} vs {omega}");
    }

    #[test]
    fn a_pixel_traces_its_rays_once_spread_over_its_samples() {
        // 16 rays over 4 samples: 4 each; over 16 samples: 1 each; with
        // more samples than rays each still traces one.
        struct Nothing;
        impl Occluder for Nothing {
            fn occluded(&self, _: &Ray, _: f32, _: f32) -> bool {
                false
            }
        }
        let light = sun(0.5, 80.0);
        let per = |m: u32| -> Vec<u32> {
            (0..m)
                .map(|j| light.visible(&Nothing, Vec3::ZERO, 3, j, m).1)
                .collect()
        };
        assert!(per(4).iter().all(|&r| r == 4));
        assert!(per(16).iter().all(|&r| r == 1));
        assert_eq!(light.visible(&Nothing, Vec3::ZERO, 3, 20, 32), (1, 1));
    }
}
