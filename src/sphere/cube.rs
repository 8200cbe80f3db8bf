//! The cube-map grid, CONVENTIONS.md section 3.
//!
//! Six faces of `N x N` texels in the order `+X, -X, +Y, -Y, +Z, -Z`. Texel
//! `(i, j)` (row `j` from the top) has face coordinates
//! `s = 2 (i + 0.5) / N - 1`, `t = 2 (j + 0.5) / N - 1` and looks along
//! `s S + t T + N` with the per-face axes below (the OpenGL/Direct3D rule):
//!
//! ```text
//!   face   d (unnormalised)      S          T          N
//!   +X     ( 1, -t, -s)      (0,0,-1)   (0,-1,0)   (1,0,0)
//!   -X     (-1, -t,  s)      (0,0, 1)   (0,-1,0)  (-1,0,0)
//!   +Y     ( s,  1,  t)      (1,0, 0)   (0,0, 1)   (0,1,0)
//!   -Y     ( s, -1, -t)      (1,0, 0)   (0,0,-1)  (0,-1,0)
//!   +Z     ( s, -t,  1)      (1,0, 0)   (0,-1,0)   (0,0,1)
//!   -Z     (-s, -t, -1)     (-1,0, 0)   (0,-1,0)  (0,0,-1)
//! ```

use glam::DVec3;

/// One face of a cube map, in file order.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Face {
    /// +X, index 0.
    PosX,
    /// -X, index 1.
    NegX,
    /// +Y, index 2.
    PosY,
    /// -Y, index 3.
    NegY,
    /// +Z, index 4.
    PosZ,
    /// -Z, index 5.
    NegZ,
}

impl Face {
    /// The six faces in file order (KTX, DDS, OpenGL).
    pub const ALL: [Face; 6] = [
        Face::PosX,
        Face::NegX,
        Face::PosY,
        Face::NegY,
        Face::PosZ,
        Face::NegZ,
    ];

    /// Index in file order, `0..6`.
    pub fn index(self) -> usize {
        self as usize
    }

    /// File-name suffix of the `faces` layout: `px nx py ny pz nz`.
    pub fn suffix(self) -> &'static str {
        ["px", "nx", "py", "ny", "pz", "nz"][self.index()]
    }

    /// The face's axes `(S, T, N)`: a face point `(s, t)` looks along
    /// `s S + t T + N`.
    pub fn axes(self) -> (DVec3, DVec3, DVec3) {
        let (x, y, z) = (DVec3::X, DVec3::Y, DVec3::Z);
        match self {
            Face::PosX => (-z, -y, x),
            Face::NegX => (z, -y, -x),
            Face::PosY => (x, z, y),
            Face::NegY => (x, -z, -y),
            Face::PosZ => (x, -y, z),
            Face::NegZ => (-x, -y, -z),
        }
    }

    /// Unnormalised direction through face point `(s, t)`; `s`, `t` may lie
    /// outside `[-1, 1]` (the face plane extended).
    pub fn point_dir(self, s: f64, t: f64) -> DVec3 {
        let (sa, ta, na) = self.axes();
        sa * s + ta * t + na
    }
}

/// Where a direction meets the cube: its face and face coordinates in `[-1, 1]`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FaceCoord {
    /// The face the direction hits.
    pub face: Face,
    /// Horizontal face coordinate, `-1` at the left edge.
    pub s: f64,
    /// Vertical face coordinate, `-1` at the top edge (grows downward).
    pub t: f64,
}

impl FaceCoord {
    /// The face a direction hits (largest absolute component; ties go to
    /// x before y before z) and its coordinates there. `d` must not be zero.
    pub fn from_dir(d: DVec3) -> FaceCoord {
        let a = d.abs();
        let face = if a.x >= a.y && a.x >= a.z {
            if d.x >= 0.0 {
                Face::PosX
            } else {
                Face::NegX
            }
        } else if a.y >= a.z {
            if d.y >= 0.0 {
                Face::PosY
            } else {
                Face::NegY
            }
        } else if d.z >= 0.0 {
            Face::PosZ
        } else {
            Face::NegZ
        };
        let (sa, ta, na) = face.axes();
        let m = d.dot(na);
        FaceCoord {
            face,
            s: (d.dot(sa) / m).clamp(-1.0, 1.0),
            t: (d.dot(ta) / m).clamp(-1.0, 1.0),
        }
    }
}

/// Face coordinate of the centre of texel `i` of `n`: `2 (i + 0.5) / n - 1`.
pub(crate) fn texel_centre(i: usize, n: usize) -> f64 {
    2.0 * (i as f64 + 0.5) / n as f64 - 1.0
}

/// Unit direction through the centre of texel `(i, j)` of `face`, side `n`.
pub fn face_texel_dir(face: Face, i: usize, j: usize, n: usize) -> DVec3 {
    face.point_dir(texel_centre(i, n), texel_centre(j, n))
        .normalize()
}

/// Exact solid angle of texel `(i, j)` of a face of side `n` (the same on
/// every face). With `A(x, y) = atan2(x y, sqrt(x^2 + y^2 + 1))` the solid
/// angle of the face rectangle `[0, x] x [0, y]` seen from the cube's
/// centre, a texel `[x0, x1] x [y0, y1]` subtends
/// `A(x1, y1) - A(x0, y1) - A(x1, y0) + A(x0, y0)`.
pub fn cube_texel_solid_angle(i: usize, j: usize, n: usize) -> f64 {
    let area = |x: f64, y: f64| (x * y).atan2((x * x + y * y + 1.0).sqrt());
    let edge = |k: usize| 2.0 * k as f64 / n as f64 - 1.0;
    let (x0, x1, y0, y1) = (edge(i), edge(i + 1), edge(j), edge(j + 1));
    area(x1, y1) - area(x0, y1) - area(x1, y0) + area(x0, y0)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    #[test]
    fn solid_angles_sum_to_4pi() {
        for n in [1usize, 2, 8, 64, 256] {
            let mut face = 0.0;
            for j in 0..n {
                for i in 0..n {
                    face += cube_texel_solid_angle(i, j, n);
                }
            }
            assert!(
                (6.0 * face - 4.0 * PI).abs() < 1e-11,
                "N={n}: {}",
                6.0 * face
            );
        }
    }

    #[test]
    fn face_table_matches_conventions() {
        // Each row of CONVENTIONS section 3's table, at s = 0.25, t = 0.5.
        let (s, t) = (0.25, 0.5);
        let expected = [
            DVec3::new(1.0, -t, -s),
            DVec3::new(-1.0, -t, s),
            DVec3::new(s, 1.0, t),
            DVec3::new(s, -1.0, -t),
            DVec3::new(s, -t, 1.0),
            DVec3::new(-s, -t, -1.0),
        ];
        for (face, want) in Face::ALL.iter().zip(expected) {
            assert_eq!(face.point_dir(s, t), want, "{face:?}");
            let back = FaceCoord::from_dir(want);
            assert_eq!(back.face, *face);
            assert!((back.s - s).abs() < 1e-15 && (back.t - t).abs() < 1e-15);
        }
    }

    #[test]
    fn texel_centre_of_one_texel_face_is_the_axis() {
        assert_eq!(face_texel_dir(Face::NegY, 0, 0, 1), -DVec3::Y);
        // A 1-texel face subtends a sixth of the sphere.
        assert!((cube_texel_solid_angle(0, 0, 1) - 4.0 * PI / 6.0).abs() < 1e-14);
    }
}
