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
//!
//! **Culling** (issue 28). A ray that fails the slab test of the
//! geometry's box ([`Occluder::bounds`]) hits nothing, so it is not
//! traced. For each direction `d` of the table with `d.y` above
//! [`MIN_RISE`] of its length, the origins on the rays' plane `y = y0`
//! whose rays can meet the box are the box's shadow along `d`, the
//! projection `p - d (p.y - y0) / d.y` of its part above the plane; its
//! bounding rectangle is that of the 8 corners' projections ([`Reach`]).
//! An origin outside the rectangle is not traced. The box is widened
//! first, by [`BOX_MARGIN`] of its size plus its largest coordinate, and
//! the rectangle by [`ORIGIN_MARGIN`] of the origin's largest coordinate.
//! The slab test's error in a time along axis `a` is a few units of the
//! `f32` rounding (6e-8) times `|b_a - o_a| / |d_a|`; widening by `m_a`
//! moves that axis's interval by `m_a / |d_a|`, so the direction cancels,
//! the box's margin covers its coordinates and the origin's covers the
//! origin's (and, through the distance a grazing ray must start from,
//! the plane's height): at least 50 times the rounding, for coordinates
//! in `f32`'s normal range. So no ray the test would pass is culled, and
//! every ratio is the same bits as with every ray traced. Tests compare
//! the ratios, and search the `f32` origins just past each edge against
//! the root's own slab test (none passes; with zero margins some do).
//! Directions nearer the horizon are always traced. The render summary
//! counts the culled rays (`shadow_rays_culled`): 46.7 M of the 59 M on
//! the dragon frame of `docs/performance.md`. A sun's rays from the
//! plane are culled by set: outside the union of the reaches of its
//! set's directions every ray of the set is open, and `V_sun` is
//! `rays / rays`, exactly 1 (`sun_rays_culled`: 12.6 M of that frame's
//! 17.1 M with the benchmark's sun).

use super::bvh::{Occluder, Ray};
use super::camera::Camera;
use super::sampling::{hash, offsets, point, EnvSample, EnvSampler};
use super::sun_light::SunLight;
use glam::{DMat3, DVec3, Vec3};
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
    /// Where each of them can start and still meet the geometry
    /// (module documentation, "Culling").
    reach: Vec<Reach>,
    ground_y: f64,
    samples: u32,
    lift: f64,
    /// The sun and its irradiance on the plane, if any.
    sun: Option<(&'a SunLight, [f64; 3])>,
    /// Per sample set of the sun: the union of its directions' reaches
    /// (outside it every ray of the set is open).
    sun_reach: Vec<Reach>,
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
        let table: Vec<EnvSample> = (0..PATTERNS as u64)
            .flat_map(|o| (0..samples).map(move |k| point(k, samples, offsets(o))))
            .map(|(u, v)| sampler.sample(u, v, &map_to_world))
            .collect();
        let plane = origin_height(ground_y, lift);
        let reach = table
            .iter()
            .map(|s| Reach::new(bvh.bounds(), plane, s.dir.as_vec3()))
            .collect();
        Catcher {
            bvh,
            table,
            reach,
            ground_y,
            samples,
            lift,
            sun: None,
            sun_reach: Vec::new(),
        }
    }

    /// The catcher of an environment whose upper half is black: no
    /// environment rays, only a sun's ([`Catcher::with_sun`]).
    pub fn without_environment(bvh: &'a O, ground_y: f64, lift: f64) -> Catcher<'a, O> {
        Catcher {
            bvh,
            table: Vec::new(),
            reach: Vec::new(),
            ground_y,
            samples: 0,
            lift,
            sun: None,
            sun_reach: Vec::new(),
        }
    }

    /// The same catcher with the sun's term on both sides (module
    /// documentation).
    pub fn with_sun(mut self, sun: &'a SunLight) -> Catcher<'a, O> {
        self.sun = Some((sun, sun.plane_irradiance()));
        let plane = origin_height(self.ground_y, self.lift);
        self.sun_reach = (0..super::sun_light::PATTERNS)
            .map(|p| {
                sun.set(p).iter().fold(Reach::Nowhere, |union, &d| {
                    union.union(Reach::new(self.bvh.bounds(), plane, d))
                })
            })
            .collect();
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

    /// [`Catcher::ratio`], the seconds spent on the sun's rays, and the
    /// environment's and the sun's rays culled (module documentation,
    /// "Culling").
    fn ratio_timed(&self, x: DVec3, key: u64) -> ([f32; 3], f64, [u32; 2]) {
        let origin = Vec3::new(
            x.x as f32,
            origin_height(self.ground_y, self.lift),
            x.z as f32,
        );
        let pattern = (hash(key) % PATTERNS as u64) as usize;
        let mut with = [0.0f64; 3];
        let mut without = [0.0f64; 3];
        let mut culled = 0;
        for k in 0..self.samples as usize {
            let i = pattern * self.samples as usize + k;
            let EnvSample { dir, contribution } = self.table[i];
            let ray = Ray {
                origin,
                dir: dir.as_vec3(),
            };
            let visible = if self.reach[i].may_hit(origin) {
                !self.bvh.occluded(&ray, 0.0, f32::INFINITY)
            } else {
                culled += 1;
                true
            };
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
            return (ratio, 0.0, [culled, 0]);
        };
        let clock = Instant::now();
        let n = f64::from(self.samples.max(1));
        let pattern = sun.pattern(key);
        let mut sun_culled = 0;
        let v = if !plane.iter().any(|&c| c > 0.0) {
            1.0
        } else if self.sun_reach[pattern].may_hit(origin) {
            let (open, rays) = sun.visible(self.bvh, origin, pattern, 0, 1);
            f64::from(open) / f64::from(rays)
        } else {
            // Every ray of the set open: `rays / rays`, exactly 1.
            sun_culled = sun.samples();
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
        (ratio, clock.elapsed().as_secs_f64(), [culled, sun_culled])
    }
}

/// The height of the plane the shadow rays start on, as their `f32`
/// origins hold it.
fn origin_height(ground_y: f64, lift: f64) -> f32 {
    (ground_y + lift) as f32
}

/// Margin around the geometry's box, relative to its size plus its
/// largest coordinate (module documentation, "Culling").
const BOX_MARGIN: f64 = 1e-4;
/// Margin around a footprint, relative to the origin's largest
/// coordinate.
const ORIGIN_MARGIN: f64 = 1e-5;
/// Directions whose `y` is at most this fraction of their length are
/// not culled (their footprint is unbounded in the limit).
const MIN_RISE: f64 = 1e-3;

/// Where on the plane `y = plane` of the shadow rays' origins a ray along
/// one direction can start and still pass the slab test of the
/// geometry's box.
#[derive(Clone, Copy, Debug)]
enum Reach {
    /// Every origin must be traced (no box, or a direction too close to
    /// the plane's horizon).
    Anywhere,
    /// No origin: the box lies wholly below the plane.
    Nowhere,
    /// Origins whose `(x, z)` lie in the rectangle `lo..hi`, widened by
    /// `margin` ([`ORIGIN_MARGIN`]) of the origin's largest coordinate.
    Within {
        lo: [f64; 2],
        hi: [f64; 2],
        margin: f64,
    },
}

impl Reach {
    /// The reach of rays along `dir` from the plane `y = plane` towards the
    /// box `bounds`.
    fn new(bounds: Option<[Vec3; 2]>, plane: f32, dir: Vec3) -> Reach {
        Reach::with_margins(bounds, plane, dir, BOX_MARGIN, ORIGIN_MARGIN)
    }

    /// [`Reach::new`] with other margins (the tests' zero margins show
    /// that the rounding they cover is real).
    fn with_margins(
        bounds: Option<[Vec3; 2]>,
        plane: f32,
        dir: Vec3,
        box_margin: f64,
        origin_margin: f64,
    ) -> Reach {
        let Some([lo, hi]) = bounds else {
            return Reach::Anywhere;
        };
        let d = dir.as_dvec3();
        // A NaN direction is traced too.
        let rises = d.y > MIN_RISE * d.length();
        if !rises {
            return Reach::Anywhere;
        }
        let (lo, hi) = (lo.as_dvec3(), hi.as_dvec3());
        let margin = box_margin * ((hi - lo).max_element() + lo.abs().max(hi.abs()).max_element());
        let (lo, hi) = (lo - margin, hi + margin);
        let y0 = f64::from(plane);
        // A ray rising from the plane meets only the box's part above it.
        if hi.y < y0 {
            return Reach::Nowhere;
        }
        let mut reach = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
        for x in [lo.x, hi.x] {
            for y in [lo.y.max(y0), hi.y] {
                for z in [lo.z, hi.z] {
                    // The origin on the plane whose ray passes this corner.
                    let t = (y - y0) / d.y;
                    let o = [x - t * d.x, z - t * d.z];
                    for (a, o) in o.into_iter().enumerate() {
                        reach.0[a] = reach.0[a].min(o);
                        reach.1[a] = reach.1[a].max(o);
                    }
                }
            }
        }
        Reach::Within {
            lo: reach.0,
            hi: reach.1,
            margin: origin_margin,
        }
    }

    /// The smallest reach holding both.
    fn union(self, other: Reach) -> Reach {
        match (self, other) {
            (Reach::Anywhere, _) | (_, Reach::Anywhere) => Reach::Anywhere,
            (Reach::Nowhere, r) | (r, Reach::Nowhere) => r,
            (
                Reach::Within {
                    lo: a,
                    hi: b,
                    margin,
                },
                Reach::Within {
                    lo: c,
                    hi: d,
                    margin: m,
                },
            ) => Reach::Within {
                lo: [a[0].min(c[0]), a[1].min(c[1])],
                hi: [b[0].max(d[0]), b[1].max(d[1])],
                margin: margin.max(m),
            },
        }
    }

    /// False only when a ray from `origin` (on the plane) cannot pass
    /// the box's slab test.
    fn may_hit(&self, origin: Vec3) -> bool {
        match *self {
            Reach::Anywhere => true,
            Reach::Nowhere => false,
            Reach::Within { lo, hi, margin } => {
                let o = origin.as_dvec3();
                let m = margin * o.abs().max_element();
                let (x, z) = (o.x, o.z);
                x >= lo[0] - m && x <= hi[0] + m && z >= lo[1] - m && z <= hi[1] + m
            }
        }
    }
}

/// What [`ratios`] measured.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct RatioStats {
    /// Environment rays cast (the culled ones included).
    pub env_rays: u64,
    /// Of those, culled: they could meet nothing and were not traced.
    pub env_culled: u64,
    /// The sun's rays cast (the culled ones included).
    pub sun_rays: u64,
    /// Of those, culled (module documentation, "Culling").
    pub sun_culled: u64,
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

/// One row of [`ratios_measured`]: its ratios, its plane points, the
/// seconds of its sun rays, and its environment and sun rays culled.
type Row = (Vec<[f32; 3]>, u64, f64, [u64; 2]);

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
    let rows: Vec<Row> = (0..camera.height)
        .into_par_iter()
        .map(|py| {
            let mut hits = 0;
            let mut seconds = 0.0;
            let mut culled = [0u64; 2];
            let row = (0..camera.width)
                .map(|px| {
                    let d = camera.direction(px as f64 + 0.5, py as f64 + 0.5);
                    match on_plane(camera.eye, d, catcher.ground_y) {
                        Some(x) => {
                            hits += 1;
                            let (r, s, c) = catcher.ratio_timed(x, (py * camera.width + px) as u64);
                            seconds += s;
                            culled[0] += u64::from(c[0]);
                            culled[1] += u64::from(c[1]);
                            r
                        }
                        None => [1.0; 3],
                    }
                })
                .collect();
            progress(1);
            (row, hits, seconds, culled)
        })
        .collect();
    let ground: u64 = rows.iter().map(|r| r.1).sum();
    let stats = RatioStats {
        env_rays: ground * env_rays,
        env_culled: rows.iter().map(|r| r.3[0]).sum(),
        sun_rays: ground * sun_rays,
        sun_culled: rows.iter().map(|r| r.3[1]).sum(),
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
    /// Uniform numbers in `[0, 1)` from a xorshift generator seeded with
    /// `state` (non-zero).
    fn uniform(mut state: u64) -> impl FnMut() -> f64 {
        move || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            (state >> 11) as f64 / (1u64 << 53) as f64
        }
    }

    /// A ray against a box in `f64`, slab by slab, from CONVENTIONS'
    /// geometry alone: true when `o + t d` meets `[lo, hi]` for some `t >=
    /// 0`.
    fn meets_slowly(lo: DVec3, hi: DVec3, o: DVec3, d: DVec3) -> bool {
        let (mut enter, mut leave) = (0.0f64, f64::INFINITY);
        for a in 0..3 {
            if d[a] == 0.0 {
                if o[a] < lo[a] || o[a] > hi[a] {
                    return false;
                }
                continue;
            }
            let (t0, t1) = ((lo[a] - o[a]) / d[a], (hi[a] - o[a]) / d[a]);
            enter = enter.max(t0.min(t1));
            leave = leave.min(t0.max(t1));
        }
        enter <= leave
    }

    #[test]
    fn the_reach_culls_only_rays_that_miss_the_box_and_most_that_do() {
        // Random boxes straddling, above and below the plane, random
        // rising directions and origins: every origin whose ray meets the
        // box (its slab test in f64, written here) is inside the reach;
        // of those that miss, most are culled.
        let mut unit = uniform(0x2545_f491_4f6c_dd1d);
        let (mut met, mut missed, mut culled) = (0, 0, 0);
        for _ in 0..400 {
            let c = DVec3::new(unit() * 2.0 - 1.0, unit() * 2.5 - 0.5, unit() * 2.0 - 1.0);
            let half = DVec3::new(unit(), unit(), unit()) + 0.3;
            let (lo, hi) = ((c - half).as_vec3(), (c + half).as_vec3());
            let plane = 0.0f32;
            let d = DVec3::new(unit() - 0.5, unit() * 0.9 + 0.01, unit() - 0.5)
                .normalize()
                .as_vec3();
            let reach = Reach::new(Some([lo, hi]), plane, d);
            for _ in 0..50 {
                let o =
                    glam::Vec3::new(unit() as f32 * 6.0 - 3.0, plane, unit() as f32 * 6.0 - 3.0);
                let meets = meets_slowly(lo.as_dvec3(), hi.as_dvec3(), o.as_dvec3(), d.as_dvec3());
                if meets {
                    met += 1;
                    assert!(reach.may_hit(o), "{lo} {hi} {d} {o}: meets, culled");
                } else {
                    missed += 1;
                    culled += usize::from(!reach.may_hit(o));
                }
            }
        }
        assert!(met > 1000 && missed > 1000, "{met} {missed}");
        // The reach is the footprint's bounding rectangle: it keeps some
        // misses beside a tilted footprint, but culls most.
        assert!(culled * 10 > missed * 7, "{culled} of {missed}");
        // No box: trace everything; a box below the plane: nothing.
        let up = glam::Vec3::Y;
        assert!(Reach::new(None, 0.0, up).may_hit(glam::Vec3::ZERO));
        let below = [glam::Vec3::splat(-2.0), glam::Vec3::splat(-1.0)];
        assert!(!Reach::new(Some(below), 0.0, up).may_hit(glam::Vec3::new(-1.5, 0.0, -1.5)));
        // Along the horizon: traced.
        let flat = glam::Vec3::new(1.0, 1e-4, 0.0);
        assert!(Reach::new(Some(below), 0.0, flat).may_hit(glam::Vec3::new(1e6, 0.0, 0.0)));
        // A union (the sun's sets) keeps what either keeps, and only that.
        let cube = [
            glam::Vec3::new(-0.5, 1.0, -0.5),
            glam::Vec3::new(0.5, 2.0, 0.5),
        ];
        let tilted = glam::Vec3::new(1.0, 1.0, 0.0).normalize();
        let (a, b) = (
            Reach::new(Some(cube), 0.0, up),
            Reach::new(Some(cube), 0.0, tilted),
        );
        let both = a.union(b).union(Reach::Nowhere);
        for x in [-2.2f32, -1.5, -1.0, 0.0, 0.4, 0.7] {
            let o = glam::Vec3::new(x, 0.0, 0.0);
            assert_eq!(both.may_hit(o), a.may_hit(o) || b.may_hit(o), "{x}");
        }
        assert!(!both.may_hit(glam::Vec3::new(0.0, 0.0, 0.7)));
        assert!(a.union(Reach::Anywhere).may_hit(glam::Vec3::splat(1e3)));
    }

    /// The hierarchy without its box: every ray is traced.
    struct Unbounded<'a>(&'a Bvh);

    impl Occluder for Unbounded<'_> {
        fn occluded(&self, ray: &Ray, t_min: f32, t_max: f32) -> bool {
            self.0.occluded(ray, t_min, t_max)
        }
    }

    #[test]
    fn culling_changes_no_ratio_and_skips_most_rays() {
        // A tetrahedron above the plane y = 0 under a sky brighter towards
        // +x, seen from above at an angle: every pixel's ratio with the
        // rays culled by the reach equals, to the bit, its ratio with every
        // ray traced; the shadow is there to compare (pixels darkened), and
        // most of the plane's rays are culled.
        let positions = vec![
            glam::Vec3::new(-0.5, 0.3, -0.5),
            glam::Vec3::new(0.6, 0.3, -0.4),
            glam::Vec3::new(0.0, 0.4, 0.6),
            glam::Vec3::new(0.1, 1.2, 0.0),
        ];
        let bvh = Bvh::new(&positions, &[[0, 1, 2], [0, 1, 3], [1, 2, 3], [2, 0, 3]]);
        let grid = Grid::equirect(64);
        let texels = (0..grid.len())
            .map(|i| {
                let d = grid.texel_dir(i);
                [1.0 + d.x.max(0.0) as f32 * 4.0, 1.0, 0.5 + d.y.abs() as f32]
            })
            .collect();
        let sky = EnvMap::new(grid, texels).unwrap();
        let sampler = EnvSampler::new(&sky).unwrap();
        let camera = Camera::look_at(
            DVec3::new(0.0, 4.0, 5.0),
            DVec3::ZERO,
            DVec3::Y,
            50.0,
            72,
            40,
        )
        .unwrap();
        let culled = Catcher::new(&bvh, &sampler, DMat3::IDENTITY, 0.0, 32, 1e-4);
        let every = Unbounded(&bvh);
        let traced = Catcher::new(&every, &sampler, DMat3::IDENTITY, 0.0, 32, 1e-4);
        let (a, stats) = ratios_measured(&camera, &culled, &|_| {});
        let (b, every_stats) = ratios_measured(&camera, &traced, &|_| {});
        let bits = |v: &[[f32; 3]]| v.iter().map(|c| c.map(f32::to_bits)).collect::<Vec<_>>();
        assert_eq!(bits(&a), bits(&b));
        let shaded = a.iter().filter(|c| c[0] < 0.999).count();
        assert!(shaded > 100, "{shaded} pixels in shadow");
        assert!(stats.env_rays > 32 * 1000, "{}", stats.env_rays);
        // The image pass culls most of them, and without a box none.
        assert!(stats.env_culled * 2 > stats.env_rays, "{stats:?}");
        assert_eq!(every_stats.env_culled, 0);
        assert_eq!(every_stats.env_rays, stats.env_rays);
        // The reach of each direction against a lattice of the plane's
        // points around the tetrahedron.
        let (mut skipped, mut rays) = (0, 0);
        for reach in &culled.reach {
            for i in 0..1000 {
                let o = glam::Vec3::new(
                    (i % 40) as f32 * 0.2 - 4.0,
                    1e-4,
                    (i / 40) as f32 * 0.2 - 2.5,
                );
                rays += 1;
                skipped += usize::from(!reach.may_hit(o));
            }
        }
        assert!(skipped * 2 > rays, "{skipped} of {rays}");
        assert!(traced.reach.iter().all(|r| matches!(r, Reach::Anywhere)));
        // With a sun of 2 degrees at 60 degrees up, its rays culled alike.
        let sun = SunLight::new(
            DVec3::new(0.3, 0.866, 0.4).normalize(),
            2.0,
            [5.0; 3],
            DMat3::IDENTITY,
            80.0,
            16,
        );
        let (a, stats) = ratios_measured(&camera, &culled.with_sun(&sun), &|_| {});
        let (b, every_stats) = ratios_measured(&camera, &traced.with_sun(&sun), &|_| {});
        assert_eq!(bits(&a), bits(&b));
        assert!(a.iter().filter(|c| c[0] < 0.999).count() > 100);
        assert!(stats.sun_culled * 2 > stats.sun_rays, "{stats:?}");
        assert_eq!(every_stats.sun_culled, 0);
    }

    /// The hierarchy of the box `lo..hi` as 12 triangles.
    fn box_mesh(lo: glam::Vec3, hi: glam::Vec3) -> Bvh {
        let corner = |i: usize| {
            glam::Vec3::new(
                if i & 1 == 0 { lo.x } else { hi.x },
                if i & 2 == 0 { lo.y } else { hi.y },
                if i & 4 == 0 { lo.z } else { hi.z },
            )
        };
        let positions: Vec<glam::Vec3> = (0..8).map(corner).collect();
        let faces = [
            [0, 1, 3, 2],
            [4, 5, 7, 6],
            [0, 1, 5, 4],
            [2, 3, 7, 6],
            [0, 2, 6, 4],
            [1, 3, 7, 5],
        ];
        let triangles: Vec<[u32; 3]> = faces
            .iter()
            .flat_map(|f| [[f[0], f[1], f[2]], [f[0], f[2], f[3]]])
            .collect();
        Bvh::new(&positions, &triangles)
    }

    /// An `f32`'s place in the order of all `f32`s, and back.
    fn order_key(x: f32) -> i64 {
        let b = i64::from(x.to_bits() as i32);
        if b < 0 {
            i64::from(i32::MIN) - b
        } else {
            b
        }
    }

    fn from_order_key(k: i64) -> f32 {
        let b = if k < 0 { i64::from(i32::MIN) - k } else { k };
        f32::from_bits(b as i32 as u32)
    }

    /// For random boxes, planes and directions: past each edge of the
    /// reach's rectangle, the first `f32` origin the reach culls (found by
    /// doubling and bisection over the `f32`s), and whether its ray passes
    /// the slab test of a lane of the root ([`Bvh::enters_root`], the real
    /// traversal's first step). Returns (origins tried, of those entering).
    fn culled_yet_entering(box_margin: f64, origin_margin: f64) -> (usize, usize) {
        let mut unit = uniform(0x9e37_79b9_7f4a_7c15);
        let (mut tried, mut entering) = (0, 0);
        for case in 0..1500 {
            let size = 10f64.powf(unit() * 5.0 - 2.0);
            let offset = 10f64.powf(unit() * 6.0 - 2.0) * f64::from(u8::from(unit() < 0.7));
            let c = DVec3::new(unit() * 2.0 - 1.0, unit() * 2.0 - 1.0, unit() * 2.0 - 1.0) * offset;
            let half = DVec3::new(unit(), unit(), unit()) * size;
            let (lo, hi) = ((c - half).as_vec3(), (c + half).as_vec3());
            let bvh = box_mesh(lo, hi);
            let bottom = f64::from(lo.y);
            let plane = match case % 4 {
                0 => bottom,
                1 => bottom + 1e-4 * size,
                2 => bottom - 10f64.powf(unit() * 5.0 - 2.0) * size,
                _ => (bottom + f64::from(hi.y)) / 2.0,
            } as f32;
            let rise = match case % 3 {
                0 => MIN_RISE * (1.0 + unit() * 0.05),
                1 => 10f64.powf(unit() * 3.0 - 3.0),
                _ => unit(),
            };
            let azimuth = unit() * std::f64::consts::TAU;
            let flat = (1.0 - rise * rise).sqrt();
            let d = DVec3::new(flat * azimuth.cos(), rise, flat * azimuth.sin()).as_vec3();
            let reach = Reach::with_margins(bvh.bounds(), plane, d, box_margin, origin_margin);
            let Reach::Within { lo: rl, hi: rh, .. } = reach else {
                continue;
            };
            for edge in 0..4 {
                let (axis, outward) = (edge / 2, if edge % 2 == 0 { -1 } else { 1 });
                for _ in 0..3 {
                    let across = rl[1 - axis] + (rh[1 - axis] - rl[1 - axis]) * unit();
                    let at = |x: f32| {
                        let mut o = [across as f32; 2];
                        o[axis] = x;
                        glam::Vec3::new(o[0], plane, o[1])
                    };
                    let start = order_key(if outward < 0 { rl[axis] } else { rh[axis] } as f32);
                    let (mut inside, mut step) = (start, 1i64);
                    let mut outside = start;
                    while reach.may_hit(at(from_order_key(outside))) && step < 1 << 40 {
                        inside = outside;
                        outside = start + outward * step;
                        step *= 2;
                    }
                    if reach.may_hit(at(from_order_key(outside))) {
                        continue;
                    }
                    while (outside - inside).abs() > 1 {
                        let mid = (inside + outside) / 2;
                        if reach.may_hit(at(from_order_key(mid))) {
                            inside = mid;
                        } else {
                            outside = mid;
                        }
                    }
                    let o = at(from_order_key(outside));
                    assert!(!reach.may_hit(o));
                    tried += 1;
                    entering += usize::from(bvh.enters_root(&Ray { origin: o, dir: d }));
                }
            }
        }
        (tried, entering)
    }

    #[test]
    fn no_culled_ray_enters_the_root_and_without_margins_some_would() {
        // Boxes of 0.01 to 1000 units up to 1e4 from the origin, planes at,
        // just above, across and far below them, directions from the
        // horizon limit up: no origin just past the reach's rectangle
        // passes the root's slab test, while with both margins zero such
        // origins do, so the margins cover rounding that happens.
        let (tried, entering) = culled_yet_entering(BOX_MARGIN, ORIGIN_MARGIN);
        assert!(tried > 10_000, "{tried}");
        assert_eq!(entering, 0, "{entering} of {tried}");
        let (tried, entering) = culled_yet_entering(0.0, 0.0);
        assert!(
            entering * 100 > tried,
            "{entering} of {tried} without margins"
        );
    }
}
