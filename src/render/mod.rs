//! The renderer: a mesh lit by prefiltered environment maps, rasterised
//! over a photograph with its ambient occlusion and its shadow on the
//! ground (THEORY 7b).
//!
//! # Pipeline
//! 1. [`occlusion`] (optional): ambient occlusion baked per vertex with
//!    rays against a [`bvh`] of the mesh, at the vertices of the triangles
//!    some sample sees only: the frame is rasterised once first, without
//!    it, to find them (no other vertex's value reaches a pixel, and the
//!    depth tests do not depend on it, so the bytes are those of tracing
//!    every vertex).
//! 2. [`raster`]: triangles projected by the [`camera`], clipped, snapped
//!    and binned into [`TILE`]-pixel tiles; each tile is rasterised with
//!    its own depth buffer and `m x m` samples per pixel.
//! 3. [`shading`]: every covered sample is shaded with `k_e + k_d A I(n) +
//!    k_s R_s(r)`, exposed by `2^EV` and tone-mapped ([`tonemap`]).
//! 4. [`shadow`] (optional): each pixel whose view ray meets the ground
//!    plane gets the ratio `E_with / E_without`.
//! 5. [`composite`]: the samples over the photograph.
//!
//! With a sun ([`sun_light`]) the maps and the environment are those of
//! the residual (the probe without its sun), and the sun is a disc light
//! of its own: its diffuse and specular terms are added to every shaded
//! sample, shadowed by rays over its disc and never by the ambient
//! occlusion (which darkens the residual's `k_d A I(n)` only), and the
//! ground's ratio counts it on both sides.
//!
//! # Determinism
//! Tiles and vertex blocks run in parallel with rayon, but every value is
//! computed by one task from inputs that do not depend on scheduling
//! (tiles see their triangles in mesh order; every pixel and vertex draws
//! its own fixed sample set), and results are placed by index: the bytes
//! are the same for any thread count.

pub mod background;
pub mod bvh;
pub mod camera;
pub mod composite;
pub mod lookup;
/// The bit-exact elementary functions, at their old path: they live in
/// [`crate::numeric::exact`], below the mesh, which uses them too.
pub use crate::numeric::exact as math;
pub mod occlusion;
pub mod raster;
pub mod sampling;
pub mod shading;
pub mod shadow;
pub mod sun_light;
pub mod tonemap;

pub use camera::{Camera, CameraError};
pub use raster::Samples;
pub use shading::{Lighting, Material, Reflection};
pub use tonemap::ToneMap;

use crate::envmap::{EnvMap, Rgb};
use crate::mesh::Mesh;
use bvh::Bvh;
use composite::PixelSamples;
use glam::DVec3;
use raster::{ScreenTri, ATTRS};
use rayon::prelude::*;
use std::time::Instant;

/// Side of a raster tile in pixels.
pub const TILE: usize = 32;
/// Near plane distance, relative to the distance from the eye to the far
/// side of the mesh's bounding sphere.
const NEAR_FRACTION: f64 = 1e-5;
/// Shadow-ray origins are lifted off the plane by this much of the mesh's
/// bounding radius.
pub const PLANE_LIFT: f64 = 1e-4;

/// Ambient occlusion settings.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AoSettings {
    /// Rays per vertex.
    pub rays: u32,
    /// Occluders further than this do not count (world units).
    pub distance: f32,
}

/// Ground shadow settings.
#[derive(Clone, Debug)]
pub struct ShadowSettings<'a> {
    /// Height of the ground plane.
    pub ground_y: f64,
    /// Directions per pixel.
    pub samples: u32,
    /// The environment's radiance, equirect (for importance sampling).
    pub env: &'a EnvMap,
}

/// The sun as a disc light ([`sun_light`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SunSettings {
    /// Unit direction towards the sun in the map's frame (the scene's
    /// `env_rotate_deg` turns it with the maps).
    pub direction: DVec3,
    /// Angular radius in degrees.
    pub angular_radius_deg: f64,
    /// Irradiance at normal incidence, RGB.
    pub irradiance: [f64; 3],
    /// The material's Phong shininess (the specular lobe over the disc).
    pub shininess: f64,
    /// Shadow rays per pixel, spread over its samples.
    pub samples: u32,
}

/// Everything one frame needs.
#[derive(Clone, Debug)]
pub struct Scene<'a> {
    /// The mesh, already placed in the world.
    pub mesh: &'a Mesh,
    /// The camera (its size is the image's).
    pub camera: Camera,
    /// The surface.
    pub material: Material,
    /// The prefiltered maps.
    pub lighting: &'a Lighting,
    /// The environment's turn about +Y in degrees (the one `lighting` has).
    pub env_rotate_deg: f64,
    /// The photograph in linear light, `camera.width x camera.height`.
    pub background: &'a [Rgb],
    /// Samples per pixel.
    pub samples: Samples,
    /// Ambient occlusion, or none.
    pub ao: Option<AoSettings>,
    /// The shadow on the ground, or none.
    pub shadow: Option<ShadowSettings<'a>>,
    /// The sun, or none.
    pub sun: Option<SunSettings>,
    /// The object's exposure in stops.
    pub exposure_ev: f32,
    /// The object's tone map.
    pub tonemap: ToneMap,
}

/// Progress of a frame, stage by stage (the library's one progress
/// callback, at its old path here): each stage is announced with
/// [`Progress::stage`] and closed with [`Progress::finish`].
pub use crate::progress::Progress;

/// Counts and wall-clock seconds of a frame.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize)]
pub struct Stats {
    /// Mesh triangles.
    pub triangles: usize,
    /// Triangles after clipping (what was rasterised).
    pub screen_triangles: usize,
    /// Pixels that see the object in at least one sample.
    pub pixels_covered: usize,
    /// Ambient-occlusion rays traced: `--ao-rays` for each vertex of a
    /// triangle that some sample sees.
    pub ao_rays: u64,
    /// The ground's shadow rays towards the environment (the culled ones
    /// included).
    pub shadow_rays: u64,
    /// Of those, culled: they could meet nothing and were not traced
    /// (`shadow` module documentation, "Culling").
    pub shadow_rays_culled: u64,
    /// The sun's shadow rays (object and ground; the culled ones
    /// included).
    pub sun_rays: u64,
    /// Of the ground's, culled: they could meet nothing and were not
    /// traced.
    pub sun_rays_culled: u64,
    /// Building the BVH.
    pub bvh_seconds: f64,
    /// Ambient occlusion.
    pub ao_seconds: f64,
    /// The ground shadow.
    pub shadow_seconds: f64,
    /// Triangle setup, rasterisation, shading and compositing.
    pub raster_seconds: f64,
    /// Of the shadow's and the raster's time, the sun's rays and terms,
    /// summed over threads (CPU seconds, not wall-clock).
    pub sun_seconds: f64,
}

/// A rendered frame.
#[derive(Clone, Debug)]
pub struct Frame {
    /// Width in pixels.
    pub width: usize,
    /// Height in pixels.
    pub height: usize,
    /// Display values in `[0, 1]` (linear, to be sRGB-encoded), each at
    /// the centre of its 8-bit sRGB code ([`composite::Srgb8`]).
    pub display: Vec<Rgb>,
    /// The composite in linear light before the tone map.
    pub linear: Vec<Rgb>,
    /// Counts and times.
    pub stats: Stats,
}

/// Renders `scene`.
pub fn render(scene: &Scene<'_>, progress: &dyn Progress) -> Frame {
    let cam = &scene.camera;
    let mesh = scene.mesh;
    let mut stats = Stats {
        triangles: mesh.triangles.len(),
        ..Stats::default()
    };
    let (centre, radius) = mesh.bounding_sphere();
    let radius = f64::from(radius).max(f64::MIN_POSITIVE);
    let clock = Instant::now();
    let bvh = (scene.ao.is_some() || scene.shadow.is_some() || scene.sun.is_some())
        .then(|| Bvh::new(&mesh.positions, &mesh.triangles));
    stats.bvh_seconds = clock.elapsed().as_secs_f64();
    let sun = scene.sun.map(|s| {
        sun_light::SunLight::new(
            s.direction,
            s.angular_radius_deg,
            s.irradiance,
            shading::turn(scene.env_rotate_deg),
            s.shininess,
            s.samples,
        )
    });

    let far = cam.eye.distance(centre.as_dvec3()) + radius;
    let near = NEAR_FRACTION * far;
    let tiles_x = cam.width.div_ceil(TILE);
    let tiles_y = cam.height.div_ceil(TILE);

    let clock = Instant::now();
    let ao = match (&bvh, scene.ao) {
        (Some(bvh), Some(s)) => {
            let needed = seen_vertices(scene, near, tiles_x, tiles_y);
            let traced = needed.iter().filter(|&&n| n).count() as u64;
            progress.stage("occlusion", traced);
            let ao = occlusion::per_vertex(
                bvh,
                &mesh.positions,
                &mesh.normals,
                Some(&needed),
                s.rays,
                s.distance,
                radius as f32,
                &|n| progress.advance(n),
            );
            progress.finish();
            stats.ao_rays = traced * u64::from(s.rays);
            ao
        }
        _ => vec![1.0; mesh.positions.len()],
    };
    stats.ao_seconds = clock.elapsed().as_secs_f64();

    let clock = Instant::now();
    let ratios = match (&bvh, &scene.shadow) {
        (Some(bvh), Some(s)) => {
            let (ratios, r) = shadow_ratios(scene, bvh, s, sun.as_ref(), radius, progress);
            stats.shadow_rays = r.env_rays;
            stats.shadow_rays_culled = r.env_culled;
            stats.sun_rays_culled = r.sun_culled;
            stats.sun_rays += r.sun_rays;
            stats.sun_seconds += r.sun_seconds;
            ratios
        }
        _ => None,
    };
    stats.shadow_seconds = clock.elapsed().as_secs_f64();

    let clock = Instant::now();
    let (tris, _) = screen_triangles(scene, near, &ao);
    stats.screen_triangles = tris.len();
    let bins = raster::bin(&tris, TILE, tiles_x, tiles_y);
    progress.stage("raster", (tiles_x * tiles_y) as u64);
    let sun_lit = match (&bvh, &sun) {
        (Some(bvh), Some(light)) => Some(SunLit {
            light,
            bvh,
            offset: occlusion::SURFACE_OFFSET * radius as f32,
        }),
        _ => None,
    };
    let tiles: Vec<TileOut> = (0..tiles_x * tiles_y)
        .into_par_iter()
        .map(|k| {
            let out = tile(
                scene,
                &tris,
                &bins[k],
                ratios.as_deref(),
                sun_lit.as_ref(),
                k % tiles_x,
                k / tiles_x,
            );
            progress.advance(1);
            out
        })
        .collect();
    progress.finish();
    let (w, h) = (cam.width, cam.height);
    let mut display = vec![[0.0; 3]; w * h];
    let mut linear = vec![[0.0; 3]; w * h];
    for (
        k,
        TileOut {
            display: d,
            linear: l,
            covered,
            sun_rays,
            sun_seconds,
        },
    ) in tiles.into_iter().enumerate()
    {
        stats.sun_rays += sun_rays;
        stats.sun_seconds += sun_seconds;
        let (x0, y0, tw, _) = tile_rect(cam, k % tiles_x, k / tiles_x);
        for (j, (drow, lrow)) in d.chunks_exact(tw).zip(l.chunks_exact(tw)).enumerate() {
            let at = (y0 + j) * w + x0;
            display[at..at + tw].copy_from_slice(drow);
            linear[at..at + tw].copy_from_slice(lrow);
        }
        stats.pixels_covered += covered;
    }
    let srgb8 = composite::Srgb8::default();
    for p in &mut display {
        *p = p.map(|c| srgb8.snap(c));
    }
    stats.raster_seconds = clock.elapsed().as_secs_f64();
    Frame {
        width: w,
        height: h,
        display,
        linear,
        stats,
    }
}

/// The shadow ratio of every pixel whose centre ray meets the ground
/// (1 elsewhere), and the rays traced; `None` when the environment's upper
/// half is black and there is no sun (nothing to shadow).
fn shadow_ratios(
    scene: &Scene<'_>,
    bvh: &Bvh,
    s: &ShadowSettings<'_>,
    sun: Option<&sun_light::SunLight>,
    radius: f64,
    progress: &dyn Progress,
) -> (Option<Vec<[f32; 3]>>, shadow::RatioStats) {
    let sampler = sampling::EnvSampler::new(s.env);
    let to_world = shading::turn(scene.env_rotate_deg);
    let lift = PLANE_LIFT * radius;
    let catcher = match (&sampler, sun) {
        (None, None) => return (None, shadow::RatioStats::default()),
        (Some(sampler), _) => {
            shadow::Catcher::new(bvh, sampler, to_world, s.ground_y, s.samples, lift)
        }
        (None, Some(_)) => shadow::Catcher::without_environment(bvh, s.ground_y, lift),
    };
    let catcher = match sun {
        Some(sun) => catcher.with_sun(sun),
        None => catcher,
    };
    progress.stage("shadow", scene.camera.height as u64);
    let (ratios, stats) =
        shadow::ratios_measured(&scene.camera, &catcher, &|n| progress.advance(n));
    progress.finish();
    (Some(ratios), stats)
}

/// The sun, the mesh that shadows it and the offset of its rays' origins
/// along the normal.
struct SunLit<'a> {
    light: &'a sun_light::SunLight,
    bvh: &'a Bvh,
    offset: f32,
}

/// What a tile hands back.
struct TileOut {
    /// Display pixels, row-major, the tile's width.
    display: Vec<Rgb>,
    /// Linear pixels.
    linear: Vec<Rgb>,
    /// Pixels that see the object.
    covered: usize,
    /// The sun's rays traced.
    sun_rays: u64,
    /// Seconds spent on the sun.
    sun_seconds: f64,
}

/// The mesh's triangles projected, clipped and snapped for the camera,
/// with the ambient occlusion `ao` per vertex among their attributes, and
/// for each the index of the mesh triangle it came from. Their geometry
/// does not depend on `ao`.
fn screen_triangles(scene: &Scene<'_>, near: f64, ao: &[f32]) -> (Vec<ScreenTri>, Vec<u32>) {
    let mesh = scene.mesh;
    let parts: Vec<(Vec<ScreenTri>, Vec<u32>)> = mesh
        .triangles
        .par_chunks(4096)
        .enumerate()
        .map(|(c, chunk)| {
            let mut out = Vec::with_capacity(chunk.len());
            let mut from = Vec::with_capacity(chunk.len());
            for (k, t) in chunk.iter().enumerate() {
                let corners = t.map(|i| {
                    let i = i as usize;
                    let p = mesh.positions[i].as_dvec3();
                    let n = mesh.normals[i].as_dvec3();
                    let attr: [f64; ATTRS] = [p.x, p.y, p.z, n.x, n.y, n.z, f64::from(ao[i])];
                    (p, attr)
                });
                raster::setup(&scene.camera, near, corners, &mut out);
                from.resize(out.len(), (c * 4096 + k) as u32);
            }
            (out, from)
        })
        .collect();
    let mut tris = Vec::with_capacity(mesh.triangles.len());
    let mut from = Vec::with_capacity(mesh.triangles.len());
    for (t, f) in parts {
        tris.extend(t);
        from.extend(f);
    }
    (tris, from)
}

/// The vertices whose ambient occlusion can reach a pixel: those of the
/// mesh triangles that some sample of the image sees. A sample is shaded
/// with the attributes of the one triangle its depth test kept, and those
/// are interpolated from its mesh triangle's three vertices only; the
/// depth tests do not depend on the occlusion, so rasterising the frame
/// once without it finds exactly the triangles the frame shows.
fn seen_vertices(scene: &Scene<'_>, near: f64, tiles_x: usize, tiles_y: usize) -> Vec<bool> {
    let mesh = scene.mesh;
    let cam = &scene.camera;
    let (tris, from) = screen_triangles(scene, near, &vec![1.0; mesh.positions.len()]);
    let bins = raster::bin(&tris, TILE, tiles_x, tiles_y);
    let seen: Vec<Vec<u32>> = (0..tiles_x * tiles_y)
        .into_par_iter()
        .map(|k| {
            let rect = tile_rect(cam, k % tiles_x, k / tiles_x);
            let buffer = raster::rasterize_tile(&tris, &bins[k], scene.samples, rect);
            // Each seen triangle once: at most the tile's own list, however
            // many samples the image has.
            let mut seen: Vec<u32> = buffer.hits.iter().flatten().map(|hit| hit.tri).collect();
            seen.sort_unstable();
            seen.dedup();
            seen
        })
        .collect();
    let mut needed = vec![false; mesh.positions.len()];
    for t in seen.into_iter().flatten() {
        for v in mesh.triangles[from[t as usize] as usize] {
            needed[v as usize] = true;
        }
    }
    needed
}

/// Tile `(tx, ty)`'s pixels: its corner `(x0, y0)` and its width and
/// height, [`TILE`] or less at the image's right and bottom edges.
fn tile_rect(cam: &Camera, tx: usize, ty: usize) -> (usize, usize, usize, usize) {
    let (x0, y0) = (tx * TILE, ty * TILE);
    (x0, y0, TILE.min(cam.width - x0), TILE.min(cam.height - y0))
}

/// One tile: its pixels, its count of covered pixels and its sun's work.
fn tile(
    scene: &Scene<'_>,
    tris: &[ScreenTri],
    list: &[u32],
    ratios: Option<&[[f32; 3]]>,
    sun: Option<&SunLit<'_>>,
    tx: usize,
    ty: usize,
) -> TileOut {
    let cam = &scene.camera;
    let (x0, y0, tw, th) = tile_rect(cam, tx, ty);
    let buffer = raster::rasterize_tile(tris, list, scene.samples, (x0, y0, tw, th));
    let n = scene.samples.count();
    let exposure = crate::numeric::exact::exp2(f64::from(scene.exposure_ev)) as f32;
    let mut out = TileOut {
        display: Vec::with_capacity(tw * th),
        linear: Vec::with_capacity(tw * th),
        covered: 0,
        sun_rays: 0,
        sun_seconds: 0.0,
    };
    for j in 0..th {
        for i in 0..tw {
            let at = (y0 + j) * cam.width + x0 + i;
            let mut px = PixelSamples::default();
            for (sample, hit) in buffer.hits[(j * tw + i) * n..(j * tw + i + 1) * n]
                .iter()
                .enumerate()
                .filter_map(|(k, h)| h.as_ref().map(|h| (k, h)))
            {
                let tri = &tris[hit.tri as usize];
                let a = tri.attributes(hit.b);
                let pos = DVec3::new(a[0], a[1], a[2]);
                let mut normal = DVec3::new(a[3], a[4], a[5]).normalize_or(DVec3::Y);
                if tri.back {
                    normal = -normal;
                }
                let v = (cam.eye - pos).normalize_or(-cam.forward);
                let mut l = shading::shade(&scene.material, scene.lighting, normal, v, a[6] as f32);
                if let Some(sun) = sun {
                    let clock = Instant::now();
                    let (add, rays) = sun_term(scene, sun, pos, normal, v, at as u64, sample, n);
                    for (lc, add) in l.iter_mut().zip(add) {
                        *lc += add;
                    }
                    out.sun_rays += u64::from(rays);
                    out.sun_seconds += clock.elapsed().as_secs_f64();
                }
                for (c, &lc) in l.iter().enumerate() {
                    let e = lc * exposure;
                    px.linear[c] += e;
                    px.display[c] += scene.tonemap.apply(e);
                }
                px.covered += 1;
            }
            let ratio = ratios.map_or([1.0; 3], |r| r[at]);
            let (d, l) = composite::pixel(&px, n as u32, scene.background[at], ratio);
            out.covered += usize::from(px.covered > 0);
            out.display.push(d);
            out.linear.push(l);
        }
    }
    out
}

/// The sun's diffuse and specular terms at a shaded sample (raster sample
/// `sample` of `n` of the pixel `key`), shadowed by its rays
/// ([`sun_light`]), and the rays traced. A sample the sun lights by
/// neither term traces none.
#[allow(clippy::too_many_arguments)]
fn sun_term(
    scene: &Scene<'_>,
    sun: &SunLit<'_>,
    pos: DVec3,
    normal: DVec3,
    v: DVec3,
    key: u64,
    sample: usize,
    n: usize,
) -> ([f32; 3], u32) {
    let m = &scene.material;
    let r = 2.0 * normal.dot(v) * normal - v;
    let diffuse = sun.light.diffuse(normal);
    let specular = if m.ks.iter().any(|&k| k != 0.0) {
        sun.light.specular(r)
    } else {
        [0.0; 3]
    };
    let lit: [f64; 3] =
        std::array::from_fn(|c| f64::from(m.kd[c]) * diffuse[c] + f64::from(m.ks[c]) * specular[c]);
    if lit.iter().all(|&c| c == 0.0) {
        return ([0.0; 3], 0);
    }
    let origin = (pos.as_vec3()) + normal.as_vec3() * sun.offset;
    let (open, rays) = sun.light.visible(
        sun.bvh,
        origin,
        sun.light.pattern(key),
        sample as u32,
        n as u32,
    );
    let vis = f64::from(open) / f64::from(rays);
    (lit.map(|c| (c * vis) as f32), rays)
}
