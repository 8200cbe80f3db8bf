//! Triangle setup and coverage: near-plane and guard-band clipping, fixed-
//! point edge functions with the top-left fill rule, a depth buffer and
//! perspective-correct barycentrics.
//!
//! # Rules
//! - A vertex at camera space `(xc, yc, zc)` becomes the homogeneous image
//!   point `h = (W/2 zc + f xc, H/2 zc - f yc, zc)` (so `x = h.x / h.z`,
//!   `y = h.y / h.z` are the image coordinates of [`super::camera`]).
//!   Polygons are clipped in `h` against `zc >= near` and a guard band
//!   [`GUARD`] pixels outside the image; the clipped polygon is a fan.
//!   An intersection point is computed from the edge's endpoints in one
//!   canonical order, so two triangles clipped along a shared edge get the
//!   same point.
//! - Image positions are snapped to `1 / SUBPIXEL` of a pixel and the edge
//!   functions `E_ab(p) = (b - a) x (p - a)` are exact integers: coverage
//!   decisions have no rounding. Triangles are turned counter-clockwise on
//!   screen (`E > 0` inside); a sample on an edge belongs to the triangle
//!   only when the edge is a top edge (horizontal, interior below) or a
//!   left edge (going up the screen, interior to its right):
//!   ```text
//!        a ------> b       top edge: d = b - a has d.y = 0, d.x > 0
//!        ^       /
//!        |     /           left edge (c -> a): d.y < 0 (rows grow down)
//!        |   /
//!        c /
//!   ```
//!   Each edge a triangle shares with a neighbour is traversed the other
//!   way by the neighbour, and exactly one of `d` and `-d` passes that
//!   test, so every sample on it is covered exactly once.
//! - Samples: `m x m` per pixel (`m` = 1, 2, 4) at the centres of a
//!   regular grid of strata, `px + (2k + 1) / (2m)`.
//! - Depth: `1 / zc` interpolated linearly on screen (it is affine there);
//!   the largest wins, the first triangle in mesh order on a tie.
//! - Attributes: `b_i / zc_i` normalised (perspective-correct).

use super::camera::Camera;
use glam::DVec3;

/// Subpixel resolution of the snapped vertex positions.
pub const SUBPIXEL: i64 = 256;
/// Guard band: triangles are clipped this many pixels outside the image,
/// which keeps the fixed-point products inside `i64` (coordinates under
/// 2^24 subpixels, products under 2^50).
pub const GUARD: f64 = 16384.0;
/// Largest image side the fixed-point range allows with the guard band.
pub const MAX_SIDE: usize = 16384;
/// Per-vertex attributes: world position (3), normal (3), occlusion (1).
pub const ATTRS: usize = 7;

/// A vertex after projection.
#[derive(Clone, Copy, Debug)]
struct ClipVertex {
    h: DVec3,
    attr: [f64; ATTRS],
}

/// A triangle ready to rasterise.
#[derive(Clone, Debug)]
pub struct ScreenTri {
    /// Snapped image positions, counter-clockwise on screen.
    x: [i64; 3],
    y: [i64; 3],
    /// Twice the signed area in subpixels^2 (> 0).
    area: i64,
    /// `1 / zc` per vertex.
    inv_z: [f64; 3],
    /// Attributes divided by `zc`, per vertex.
    attr_z: [[f64; ATTRS]; 3],
    /// The mesh triangle faces away from the camera.
    pub back: bool,
    /// Pixel bounding box, inclusive, clamped to the image.
    pub bbox: [usize; 4],
}

/// Samples per pixel (stratified, `m x m`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Samples {
    /// One sample at the pixel centre.
    One,
    /// 2 x 2.
    Four,
    /// 4 x 4.
    Sixteen,
}

impl Samples {
    /// Samples per row of a pixel, `m`.
    pub fn per_side(self) -> usize {
        match self {
            Samples::One => 1,
            Samples::Four => 2,
            Samples::Sixteen => 4,
        }
    }

    /// Samples per pixel, `m^2`.
    pub fn count(self) -> usize {
        self.per_side() * self.per_side()
    }

    /// Subpixel offset of stratum `k` of `m` (`(2k + 1) / (2m)` of a pixel).
    fn offset(self, k: usize) -> i64 {
        let m = self.per_side() as i64;
        (2 * k as i64 + 1) * SUBPIXEL / (2 * m)
    }

    /// The offsets of stratum `k` in pixels (for tests and for rays).
    pub fn offset_px(self, k: usize) -> f64 {
        self.offset(k) as f64 / SUBPIXEL as f64
    }
}

/// Projects, clips and snaps one mesh triangle; up to several screen
/// triangles (a clipped polygon's fan).
pub fn setup(
    camera: &Camera,
    near: f64,
    corners: [(DVec3, [f64; ATTRS]); 3],
    out: &mut Vec<ScreenTri>,
) {
    let face = (corners[1].0 - corners[0].0).cross(corners[2].0 - corners[0].0);
    let back = face.dot(camera.eye - corners[0].0) < 0.0;
    let (w, h) = (camera.width as f64, camera.height as f64);
    let project = |p: DVec3| {
        let c = camera.to_camera(p);
        DVec3::new(
            w / 2.0 * c.z + camera.focal * c.x,
            h / 2.0 * c.z - camera.focal * c.y,
            c.z,
        )
    };
    let mut poly: Vec<ClipVertex> = corners
        .iter()
        .map(|&(p, attr)| ClipVertex {
            h: project(p),
            attr,
        })
        .collect();
    // Planes as functions of h, >= 0 inside.
    let planes: [&dyn Fn(DVec3) -> f64; 5] = [
        &|v| v.z - near,
        &|v| v.x + GUARD * v.z,
        &|v| (w + GUARD) * v.z - v.x,
        &|v| v.y + GUARD * v.z,
        &|v| (h + GUARD) * v.z - v.y,
    ];
    for plane in planes {
        if poly.iter().all(|v| plane(v.h) >= 0.0) {
            continue;
        }
        poly = clip(&poly, plane);
        if poly.len() < 3 {
            return;
        }
    }
    let snapped: Vec<(i64, i64)> = poly
        .iter()
        .map(|v| {
            let s = SUBPIXEL as f64;
            (
                (v.h.x / v.h.z * s).round() as i64,
                (v.h.y / v.h.z * s).round() as i64,
            )
        })
        .collect();
    for k in 1..poly.len() - 1 {
        let mut idx = [0, k, k + 1];
        let area = edge(snapped[idx[0]], snapped[idx[1]], snapped[idx[2]]);
        if area == 0 {
            continue;
        }
        if area < 0 {
            idx.swap(1, 2);
        }
        let x = idx.map(|i| snapped[i].0);
        let y = idx.map(|i| snapped[i].1);
        let inv_z = idx.map(|i| 1.0 / poly[i].h.z);
        let attr_z = idx.map(|i| poly[i].attr.map(|a| a / poly[i].h.z));
        let px = |v: i64, max: usize| (v.div_euclid(SUBPIXEL)).clamp(0, max as i64 - 1) as usize;
        let bbox = [
            px(*x.iter().min().unwrap_or(&0), camera.width),
            px(*y.iter().min().unwrap_or(&0), camera.height),
            px(*x.iter().max().unwrap_or(&0), camera.width),
            px(*y.iter().max().unwrap_or(&0), camera.height),
        ];
        let off_image = *x.iter().max().unwrap_or(&0) < 0
            || *y.iter().max().unwrap_or(&0) < 0
            || *x.iter().min().unwrap_or(&0) >= camera.width as i64 * SUBPIXEL
            || *y.iter().min().unwrap_or(&0) >= camera.height as i64 * SUBPIXEL;
        if off_image {
            continue;
        }
        out.push(ScreenTri {
            x,
            y,
            area: area.abs(),
            inv_z,
            attr_z,
            back,
            bbox,
        });
    }
}

/// Sutherland-Hodgman against one plane.
fn clip(poly: &[ClipVertex], plane: &dyn Fn(DVec3) -> f64) -> Vec<ClipVertex> {
    let mut out = Vec::with_capacity(poly.len() + 1);
    for k in 0..poly.len() {
        let a = poly[k];
        let b = poly[(k + 1) % poly.len()];
        let (da, db) = (plane(a.h), plane(b.h));
        if da >= 0.0 {
            out.push(a);
        }
        if (da >= 0.0) != (db >= 0.0) {
            out.push(intersect(a, b, plane));
        }
    }
    out
}

/// The point where segment `ab` crosses the plane, computed from the
/// endpoints in a canonical order (lexicographic in `h`), so that the
/// segment `ba` gives the same bits.
fn intersect(a: ClipVertex, b: ClipVertex, plane: &dyn Fn(DVec3) -> f64) -> ClipVertex {
    let key = |v: &ClipVertex| v.h.to_array();
    let (p, q) = if key(&a).partial_cmp(&key(&b)) == Some(std::cmp::Ordering::Greater) {
        (b, a)
    } else {
        (a, b)
    };
    let (dp, dq) = (plane(p.h), plane(q.h));
    let t = dp / (dp - dq);
    let mut attr = [0.0; ATTRS];
    for (k, out) in attr.iter_mut().enumerate() {
        *out = p.attr[k] + t * (q.attr[k] - p.attr[k]);
    }
    ClipVertex {
        h: p.h + t * (q.h - p.h),
        attr,
    }
}

/// `E_ab(c) = (b - a) x (c - a)`.
fn edge(a: (i64, i64), b: (i64, i64), c: (i64, i64)) -> i64 {
    (b.0 - a.0) * (c.1 - a.1) - (b.1 - a.1) * (c.0 - a.0)
}

/// The top-left rule for the edge `a -> b` of a counter-clockwise (on
/// screen, rows down) triangle.
fn top_left(a: (i64, i64), b: (i64, i64)) -> bool {
    let (dx, dy) = (b.0 - a.0, b.1 - a.1);
    dy < 0 || (dy == 0 && dx > 0)
}

/// What a sample sees: the nearest screen triangle and its linear
/// barycentrics.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Hit {
    /// Index into the screen triangles.
    pub tri: u32,
    /// Linear (screen-space) barycentrics of vertices 1 and 2.
    pub b: [f64; 2],
    depth: f64,
}

/// The sample buffer of one tile: `m^2` samples per pixel, row-major by
/// pixel, then by stratum row, then column.
#[derive(Clone, Debug)]
pub struct TileSamples {
    /// First pixel column and row of the tile.
    pub x0: usize,
    /// First row.
    pub y0: usize,
    /// Width in pixels.
    pub width: usize,
    /// Height in pixels.
    pub height: usize,
    /// One entry per sample.
    pub hits: Vec<Option<Hit>>,
}

/// Rasterises the screen triangles `list` (in order) into the tile
/// `[x0, x0 + width) x [y0, y0 + height)`.
pub fn rasterize_tile(
    tris: &[ScreenTri],
    list: &[u32],
    samples: Samples,
    (x0, y0, width, height): (usize, usize, usize, usize),
) -> TileSamples {
    let m = samples.per_side();
    let n = samples.count();
    let mut hits: Vec<Option<Hit>> = vec![None; width * height * n];
    for &t in list {
        let tri = &tris[t as usize];
        let [bx0, by0, bx1, by1] = tri.bbox;
        let (px0, px1) = (bx0.max(x0), bx1.min(x0 + width - 1));
        let (py0, py1) = (by0.max(y0), by1.min(y0 + height - 1));
        if px0 > px1 || py0 > py1 {
            continue;
        }
        let v = |i: usize| (tri.x[i], tri.y[i]);
        // Edge k is opposite vertex k: its value is vertex k's weight.
        let edges = [(v(1), v(2)), (v(2), v(0)), (v(0), v(1))];
        let owns = edges.map(|(a, b)| top_left(a, b));
        let area = tri.area as f64;
        for py in py0..=py1 {
            for sy in 0..m {
                let y = py as i64 * SUBPIXEL + samples.offset(sy);
                for px in px0..=px1 {
                    for sx in 0..m {
                        let x = px as i64 * SUBPIXEL + samples.offset(sx);
                        let e = edges.map(|(a, b)| edge(a, b, (x, y)));
                        let inside = (0..3).all(|k| e[k] > 0 || (e[k] == 0 && owns[k]));
                        if !inside {
                            continue;
                        }
                        let b1 = e[1] as f64 / area;
                        let b2 = e[2] as f64 / area;
                        let b0 = 1.0 - b1 - b2;
                        let depth = b0 * tri.inv_z[0] + b1 * tri.inv_z[1] + b2 * tri.inv_z[2];
                        let slot = &mut hits[((py - y0) * width + (px - x0)) * n + sy * m + sx];
                        if slot.is_none_or(|h| depth > h.depth) {
                            *slot = Some(Hit {
                                tri: t,
                                b: [b1, b2],
                                depth,
                            });
                        }
                    }
                }
            }
        }
    }
    TileSamples {
        x0,
        y0,
        width,
        height,
        hits,
    }
}

impl ScreenTri {
    /// The attributes at a hit, interpolated perspective-correctly.
    pub fn attributes(&self, b: [f64; 2]) -> [f64; ATTRS] {
        let w = [1.0 - b[0] - b[1], b[0], b[1]];
        let z: f64 = (0..3).map(|i| w[i] * self.inv_z[i]).sum();
        let mut out = [0.0; ATTRS];
        for (k, o) in out.iter_mut().enumerate() {
            *o = (0..3).map(|i| w[i] * self.attr_z[i][k]).sum::<f64>() / z;
        }
        out
    }
}

/// Which tiles each screen triangle may touch: per tile, the triangle
/// indices in order.
pub fn bin(tris: &[ScreenTri], tile: usize, tiles_x: usize, tiles_y: usize) -> Vec<Vec<u32>> {
    let mut bins = vec![Vec::new(); tiles_x * tiles_y];
    for (t, tri) in tris.iter().enumerate() {
        let [x0, y0, x1, y1] = tri.bbox;
        for ty in y0 / tile..=y1 / tile {
            for tx in x0 / tile..=x1 / tile {
                bins[ty * tiles_x + tx].push(t as u32);
            }
        }
    }
    bins
}

#[cfg(test)]
mod tests {
    use super::*;

    fn camera(w: usize, h: usize) -> Camera {
        Camera::look_at(DVec3::new(0.0, 0.0, 3.0), DVec3::ZERO, DVec3::Y, 60.0, w, h).unwrap()
    }

    /// Coverage count per sample of `tris` (mesh triangles in world space).
    fn coverage(cam: &Camera, world: &[[DVec3; 3]], samples: Samples) -> Vec<u32> {
        let mut screen = Vec::new();
        for c in world {
            setup(cam, 1e-3, c.map(|p| (p, [0.0; ATTRS])), &mut screen);
        }
        let n = samples.count();
        let mut count = vec![0u32; cam.width * cam.height * n];
        // Each triangle alone, so that overlaps are counted, not depth-tested.
        for t in 0..screen.len() as u32 {
            let tile = rasterize_tile(&screen, &[t], samples, (0, 0, cam.width, cam.height));
            for (c, h) in count.iter_mut().zip(&tile.hits) {
                *c += u32::from(h.is_some());
            }
        }
        count
    }

    #[test]
    fn a_fan_of_triangles_covers_its_disc_exactly_once() {
        // 17 triangles around a centre, with vertices on exact sample
        // positions and edges at every slope: the union is covered once,
        // never twice, whatever edge each sample falls on.
        let cam = camera(48, 48);
        let centre = DVec3::new(0.013, -0.021, 0.0);
        let ring: Vec<DVec3> = (0..17)
            .map(|k| {
                let a = k as f64 * std::f64::consts::TAU / 17.0;
                centre + DVec3::new(a.cos(), a.sin(), 0.0) * 0.9
            })
            .collect();
        let world: Vec<[DVec3; 3]> = (0..17)
            .map(|k| [centre, ring[k], ring[(k + 1) % 17]])
            .collect();
        let count = coverage(&cam, &world, Samples::Sixteen);
        assert!(count.iter().all(|&c| c <= 1), "a sample covered twice");
        // The centre pixel is inside.
        let n = Samples::Sixteen.count();
        assert_eq!(count[(24 * 48 + 24) * n], 1);
    }

    #[test]
    fn the_top_left_rule_takes_the_top_and_left_edges_only() {
        // A square in pixel units covering samples exactly on its border:
        // with one sample per pixel at +0.5, the square x, y in [2.5, 5.5]
        // (image coordinates) has samples on all four sides; the left and
        // top ones count, the right and bottom ones do not: 3 x 3 pixels,
        // columns and rows 2, 3, 4.
        let cam = camera(8, 8);
        // Invert the projection for z = 0: x = 4 + f xc / 3.
        let f = cam.focal;
        let world_at = |x: f64, y: f64| DVec3::new((x - 4.0) * 3.0 / f, -(y - 4.0) * 3.0 / f, 0.0);
        let (a, b, c, d) = (
            world_at(2.5, 2.5),
            world_at(5.5, 2.5),
            world_at(5.5, 5.5),
            world_at(2.5, 5.5),
        );
        let count = coverage(&cam, &[[a, d, c], [a, c, b]], Samples::One);
        let covered: Vec<(usize, usize)> = (0..64)
            .filter(|&i| count[i] > 0)
            .map(|i| (i % 8, i / 8))
            .collect();
        let want: Vec<(usize, usize)> = (2..5).flat_map(|y| (2..5).map(move |x| (x, y))).collect();
        assert_eq!(covered, want);
    }
}
