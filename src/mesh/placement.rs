//! Putting a mesh into the world.
//!
//! [`Placement::Transform`]: `p' = T + R (s p)` with
//! `R = Rz(z) Ry(y) Rx(x)`: scale first, then rotate about x, then y,
//! then z (right-handed, counter-clockwise seen from the axis' tip), then
//! translate. [`Placement::Fit`]: scale about the bounding sphere's centre
//! to radius 1, rotate, then move so that the bottom centre of the
//! bounding box (centre in x and z, lowest y) is at the target point.

use super::Mesh;
use glam::{Mat3, Vec3};

/// Scale, rotation in degrees about x, y, z (applied in that order), and
/// translation.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Transform {
    /// Uniform scale, > 0.
    pub scale: f32,
    /// Degrees about x, then y, then z.
    pub rotate_deg: Vec3,
    /// Added last.
    pub translate: Vec3,
}

impl Default for Transform {
    fn default() -> Transform {
        Transform {
            scale: 1.0,
            rotate_deg: Vec3::ZERO,
            translate: Vec3::ZERO,
        }
    }
}

/// How the mesh is placed.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Placement {
    /// Scale, rotate, translate.
    Transform(Transform),
    /// Unit bounding sphere, rotated by `rotate_deg`, standing on `target`.
    Fit {
        /// Degrees about x, then y, then z.
        rotate_deg: Vec3,
        /// Where the bottom centre of the box goes.
        target: Vec3,
    },
}

/// `Rz Ry Rx`: about x first. Sines and cosines from the renderer's
/// libm-free functions, in `f64`, so that the placed mesh has the same
/// bits on every machine.
fn rotation(deg: Vec3) -> Mat3 {
    let sc = |d: f32| {
        let (s, c) = crate::numeric::exact::sin_cos(f64::from(d).to_radians());
        (s as f32, c as f32)
    };
    let ((sx, cx), (sy, cy), (sz, cz)) = (sc(deg.x), sc(deg.y), sc(deg.z));
    let rx = Mat3::from_cols(Vec3::X, Vec3::new(0.0, cx, sx), Vec3::new(0.0, -sx, cx));
    let ry = Mat3::from_cols(Vec3::new(cy, 0.0, -sy), Vec3::Y, Vec3::new(sy, 0.0, cy));
    let rz = Mat3::from_cols(Vec3::new(cz, sz, 0.0), Vec3::new(-sz, cz, 0.0), Vec3::Z);
    rz * ry * rx
}

impl Mesh {
    /// The mesh moved into the world by `placement`.
    pub fn placed(&self, placement: &Placement) -> Mesh {
        let (r, scale, offset) = match *placement {
            Placement::Transform(t) => (rotation(t.rotate_deg), t.scale, Vec3::ZERO),
            Placement::Fit { rotate_deg, .. } => {
                let (c, radius) = self.bounding_sphere();
                let s = if radius > 0.0 { 1.0 / radius } else { 1.0 };
                (rotation(rotate_deg), s, -c)
            }
        };
        let mut positions: Vec<Vec3> = self
            .positions
            .iter()
            .map(|&p| r * ((p + offset) * scale))
            .collect();
        let shift = match *placement {
            Placement::Transform(t) => t.translate,
            Placement::Fit { target, .. } => {
                let (lo, hi) = bounds(&positions);
                target - Vec3::new(0.5 * (lo.x + hi.x), lo.y, 0.5 * (lo.z + hi.z))
            }
        };
        for p in &mut positions {
            *p += shift;
        }
        Mesh {
            positions,
            normals: self.normals.iter().map(|&n| (r * n).normalize()).collect(),
            triangles: self.triangles.clone(),
        }
    }
}

fn bounds(points: &[Vec3]) -> (Vec3, Vec3) {
    points.iter().fold(
        (Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY)),
        |(lo, hi), &p| (lo.min(p), hi.max(p)),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    fn one_point(p: Vec3) -> Mesh {
        Mesh {
            positions: vec![p],
            normals: vec![Vec3::Y],
            triangles: vec![[0, 0, 0]],
        }
    }

    #[test]
    fn scale_then_x_then_y_then_z_then_translate() {
        // (1,0,0) scaled by 2 is (2,0,0); 90 about x leaves it; 90 about y
        // takes +X to -Z: (0,0,-2); 90 about z leaves it; +(1,1,1).
        let t = Transform {
            scale: 2.0,
            rotate_deg: Vec3::new(90.0, 90.0, 90.0),
            translate: Vec3::ONE,
        };
        let m = one_point(Vec3::X).placed(&Placement::Transform(t));
        assert!((m.positions[0] - Vec3::new(1.0, 1.0, -1.0)).length() < 1e-5);
        // The normal +Y: about x by 90 it becomes +Z, about y by 90 +X,
        // about z by 90 +Y.
        assert!(
            (m.normals[0] - Vec3::Y).length() < 1e-5,
            "{:?}",
            m.normals[0]
        );
        let only_x = Transform {
            rotate_deg: Vec3::new(90.0, 0.0, 0.0),
            ..Transform::default()
        };
        let n = one_point(Vec3::Y)
            .placed(&Placement::Transform(only_x))
            .normals[0];
        assert!((n - Vec3::Z).length() < 1e-5);
    }

    #[test]
    fn fit_makes_a_unit_sphere_standing_on_the_target() {
        let m = Mesh {
            positions: vec![Vec3::new(10.0, 10.0, 10.0), Vec3::new(14.0, 13.0, 10.0)],
            normals: vec![Vec3::Y; 2],
            triangles: vec![[0, 1, 1]],
        };
        let target = Vec3::new(1.0, 2.0, 3.0);
        let f = m.placed(&Placement::Fit {
            rotate_deg: Vec3::ZERO,
            target,
        });
        // Diagonal 5 long: radius 2.5 becomes 1, so the box is 1.6 x 1.2.
        let (lo, hi) = bounds(&f.positions);
        assert!((hi - lo - Vec3::new(1.6, 1.2, 0.0)).length() < 1e-5);
        assert!((lo.y - 2.0).abs() < 1e-6);
        assert!((0.5 * (lo.x + hi.x) - 1.0).abs() < 1e-6);
        assert!((0.5 * (lo.z + hi.z) - 3.0).abs() < 1e-6);
    }
}
