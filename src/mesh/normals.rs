//! Smooth vertex normals, angle-weighted (Thurmer and Wuthrich 1998): each
//! triangle adds its unit normal times its interior angle at the vertex,
//! so the result does not depend on how a surface is cut into triangles
//! (a fan of thin triangles does not outvote one large one).

use glam::Vec3;

/// Fallback for a vertex whose triangles all have zero area.
const DEGENERATE_NORMAL: Vec3 = Vec3::Y;

/// One unit normal per position: the angle-weighted mean of the normals of
/// the counter-clockwise triangles around it.
pub fn angle_weighted(positions: &[Vec3], triangles: &[[u32; 3]]) -> Vec<Vec3> {
    let mut sum = vec![glam::DVec3::ZERO; positions.len()];
    for t in triangles {
        let p = t.map(|i| positions[i as usize].as_dvec3());
        let face = (p[1] - p[0]).cross(p[2] - p[0]);
        let Some(unit) = face.try_normalize() else {
            continue;
        };
        for k in 0..3 {
            let a = p[(k + 1) % 3] - p[k];
            let b = p[(k + 2) % 3] - p[k];
            // atan2(|a x b|, a.b): the angle without acos's clamping,
            // from the renderer's libm-free atan2 (the same bits on every
            // machine).
            let angle = crate::numeric::exact::atan2(a.cross(b).length(), a.dot(b));
            if angle.is_finite() {
                sum[t[k] as usize] += unit * angle;
            }
        }
    }
    sum.iter()
        .map(|s| s.try_normalize().map_or(DEGENERATE_NORMAL, |n| n.as_vec3()))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_cube_corner_gets_the_diagonal_whatever_the_split() {
        // The corner (1,1,1) of the unit cube with its three faces, the +X
        // face cut into two triangles at the corner and the others into one
        // each there: angles are 90 degrees per face in total (45 + 45 for
        // the split face), so the normal is (1,1,1)/sqrt(3) on paper. An
        // area- or count-weighted mean would tilt towards +X.
        let p = vec![
            Vec3::new(1.0, 1.0, 1.0), // 0: the corner
            Vec3::new(1.0, 0.0, 1.0), // 1
            Vec3::new(1.0, 0.0, 0.0), // 2
            Vec3::new(1.0, 1.0, 0.0), // 3
            Vec3::new(0.0, 1.0, 1.0), // 4
            Vec3::new(0.0, 0.0, 1.0), // 5
            Vec3::new(0.0, 1.0, 0.0), // 6
        ];
        let tris = [
            [0, 1, 2], // +X, 45 degrees at the corner
            [0, 2, 3], // +X, 45 degrees
            [0, 3, 6], // +Y (normal (0,1,0)), 90 degrees (with 6,4)
            [0, 6, 4],
            [0, 4, 5], // +Z, 90 degrees (with 5,1)
            [0, 5, 1],
        ];
        let n = angle_weighted(&p, &tris)[0];
        let want = Vec3::splat(1.0 / 3f32.sqrt());
        assert!((n - want).length() < 1e-6, "{n:?}");
    }
}
