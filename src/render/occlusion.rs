//! Ambient occlusion, the object's occlusion of itself (THEORY 7b):
//! `A(x) = (1/pi) integral V(x, l) (n.l) dl`, estimated with cosine-
//! distributed directions (pdf `n.l / pi`, so the estimate is the fraction
//! of rays that escape within `distance`).
//!
//! Baked per vertex (the thesis' "light mapping") and interpolated like
//! the normals: the cost follows the mesh (the dragon's 100k vertices),
//! not the image and its samples (1280x720x4 = 3.7M shading points), and
//! vertex `i` always draws the same directions, so the result is the same
//! on every thread count. On a coarse mesh the occlusion is as coarse as
//! its vertices; per pixel would cost rays in proportion to the image.

use super::bvh::{Occluder, Ray};
use super::sampling::{around, offsets, point, square_to_cosine_hemisphere};
use glam::{DVec3, Vec3};
use rayon::prelude::*;

/// Origin offset along the normal, in units of the mesh's bounding radius:
/// keeps a ray from hitting the triangles around its own vertex.
pub const SURFACE_OFFSET: f32 = 1e-4;

/// Per-vertex visibility in `[0, 1]` (1 unoccluded) with `rays` rays each,
/// occluders counted up to `distance`; `scale` is the mesh's bounding
/// radius. With `needed`, only the vertices it marks are traced (the
/// others are left at 1, for a caller that never reads them); each traced
/// vertex gets the value it gets without `needed`, since vertex `v` draws
/// its own directions. Calls `progress(k)` after every block of `k`
/// vertices traced.
#[allow(clippy::too_many_arguments)]
pub fn per_vertex<O: Occluder + ?Sized>(
    bvh: &O,
    positions: &[Vec3],
    normals: &[Vec3],
    needed: Option<&[bool]>,
    rays: u32,
    distance: f32,
    scale: f32,
    progress: &(dyn Fn(u64) + Sync),
) -> Vec<f32> {
    const BLOCK: usize = 1024;
    let eps = SURFACE_OFFSET * scale;
    let mut out = vec![1.0; positions.len()];
    out.par_chunks_mut(BLOCK)
        .enumerate()
        .for_each(|(b, chunk)| {
            let mut traced = 0;
            for (k, a) in chunk.iter_mut().enumerate() {
                let v = b * BLOCK + k;
                if needed.is_none_or(|needed| needed[v]) {
                    *a = at_point(bvh, positions[v], normals[v], rays, distance, eps, v as u64);
                    traced += 1;
                }
            }
            progress(traced);
        });
    out
}

/// Visibility at one point with normal `n`; `key` chooses the rotation of
/// the sample set.
pub fn at_point<O: Occluder + ?Sized>(
    bvh: &O,
    p: Vec3,
    n: Vec3,
    rays: u32,
    distance: f32,
    eps: f32,
    key: u64,
) -> f32 {
    if rays == 0 {
        return 1.0;
    }
    let nd = n.as_dvec3();
    let origin = p + n * eps;
    let offset = offsets(key);
    let mut open = 0u32;
    for k in 0..rays {
        let (u, v) = point(k, rays, offset);
        let d: DVec3 = around(nd, square_to_cosine_hemisphere(u, v));
        let ray = Ray {
            origin,
            dir: d.as_vec3(),
        };
        if !bvh.occluded(&ray, 0.0, distance) {
            open += 1;
        }
    }
    open as f32 / rays as f32
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::render::bvh::Bvh;

    #[test]
    fn a_point_in_the_corner_of_a_wall_and_a_floor_sees_half_the_sky() {
        // A point on a large floor (normal +Y) right at the foot of a large
        // wall x = 0 (facing +X): the wall hides the directions with
        // l.x < 0, half the hemisphere, and by symmetry half of the cosine
        // weight: A = 1/2 on paper.
        let big = 1000.0;
        let positions = vec![
            Vec3::new(0.0, 0.0, -big),
            Vec3::new(0.0, 0.0, big),
            Vec3::new(0.0, big, big),
            Vec3::new(0.0, big, -big),
        ];
        let bvh = Bvh::new(&positions, &[[0, 1, 2], [0, 2, 3]]);
        let a = at_point(&bvh, Vec3::new(1e-3, 0.0, 0.0), Vec3::Y, 1024, 1e6, 1e-5, 7);
        assert!((a - 0.5).abs() < 0.02, "{a}");
        // Beyond the distance, nothing occludes.
        let a = at_point(&bvh, Vec3::new(10.0, 0.0, 0.0), Vec3::Y, 256, 1.0, 1e-5, 7);
        assert_eq!(a, 1.0);
    }
}
