//! The one in-memory map type every format and layout becomes at the
//! boundary: linear RGB radiance, `f32`, on an equirect or a cube grid.
//!
//! Texels are stored row-major; a cube map stores its six faces one after
//! another in the order `+X, -X, +Y, -Y, +Z, -Z` (see [`crate::sphere`]).
//! Lookups are bilinear and never show a seam: an equirect lookup wraps in
//! `u` and crosses a pole onto the opposite meridian, a cube lookup reads
//! across a face edge into the neighbouring face.

mod hygiene;
pub mod metric;
mod pyramid;
mod resample;
mod texel_table;

pub use hygiene::{check_radiance, describe_texel, sanitize, RadianceReport};
pub use pyramid::Pyramid;
pub use resample::resample;
pub use texel_table::TexelTable;

use crate::sphere::{
    cube_texel_solid_angle, equirect_dir_to_uv, equirect_row_solid_angle, equirect_texel_dir,
    equirect_uv_to_dir, face_texel_dir, Face, FaceCoord,
};
use glam::DVec3;

/// Linear RGB radiance.
pub type Rgb = [f32; 3];

/// A map's shape in a texel grid that [`crate::sphere`] defines.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Grid {
    /// `width x height` equirect map, `width = 2 height`.
    Equirect {
        /// Columns.
        width: usize,
        /// Rows.
        height: usize,
    },
    /// Six faces of `size x size`.
    Cube {
        /// Side of a face.
        size: usize,
    },
}

impl Grid {
    /// The equirect grid `2n x n`.
    pub fn equirect(n: usize) -> Grid {
        Grid::Equirect {
            width: 2 * n,
            height: n,
        }
    }

    /// Number of texels.
    pub fn len(&self) -> usize {
        match *self {
            Grid::Equirect { width, height } => width * height,
            Grid::Cube { size } => 6 * size * size,
        }
    }

    /// True for a grid without texels.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Texels per row (equirect width, or the face side).
    pub fn row_len(&self) -> usize {
        match *self {
            Grid::Equirect { width, .. } => width,
            Grid::Cube { size } => size,
        }
    }

    /// Number of rows (equirect height, or six times the face side).
    pub fn rows(&self) -> usize {
        match *self {
            Grid::Equirect { height, .. } => height,
            Grid::Cube { size } => 6 * size,
        }
    }

    /// The side length `N` of CONVENTIONS: the face size of a cube, the
    /// height of an equirect map.
    pub fn side(&self) -> usize {
        match *self {
            Grid::Equirect { height, .. } => height,
            Grid::Cube { size } => size,
        }
    }

    /// Unit direction through the point `(ox, oy)` of texel `index`, where
    /// `(0.5, 0.5)` is the texel centre and `(0, 0)` its top-left corner.
    pub fn texel_point_dir(&self, index: usize, ox: f64, oy: f64) -> DVec3 {
        match *self {
            Grid::Equirect { width, height } => {
                let (i, j) = (index % width, index / width);
                equirect_uv_to_dir(
                    (i as f64 + ox) / width as f64,
                    (j as f64 + oy) / height as f64,
                )
            }
            Grid::Cube { size } => {
                let face = Face::ALL[index / (size * size)];
                let (i, j) = (index % size, (index / size) % size);
                let n = size as f64;
                face.point_dir(
                    2.0 * (i as f64 + ox) / n - 1.0,
                    2.0 * (j as f64 + oy) / n - 1.0,
                )
                .normalize()
            }
        }
    }

    /// Unit direction through the centre of texel `index`.
    pub fn texel_dir(&self, index: usize) -> DVec3 {
        match *self {
            Grid::Equirect { width, height } => {
                equirect_texel_dir(index % width, index / width, width, height)
            }
            Grid::Cube { size } => face_texel_dir(
                Face::ALL[index / (size * size)],
                index % size,
                (index / size) % size,
                size,
            ),
        }
    }

    /// Exact solid angle of texel `index`, in steradians.
    pub fn texel_solid_angle(&self, index: usize) -> f64 {
        match *self {
            Grid::Equirect { width, height } => {
                equirect_row_solid_angle(index / width, width, height)
            }
            Grid::Cube { size } => {
                cube_texel_solid_angle(index % size, (index / size) % size, size)
            }
        }
    }

    /// The texel that direction `d` (not zero, need not be unit) falls
    /// in: its equirect column and row, or its cube face (largest
    /// component, ties to x, then y, then z) and face texel.
    pub fn texel_at(&self, d: DVec3) -> usize {
        let cell = |x: f64, n: usize| ((x * n as f64).floor().max(0.0) as usize).min(n - 1);
        match *self {
            Grid::Equirect { width, height } => {
                let (u, v) = equirect_dir_to_uv(d);
                cell(v, height) * width + cell(u.rem_euclid(1.0), width)
            }
            Grid::Cube { size } => {
                let fc = FaceCoord::from_dir(d);
                let (i, j) = (
                    cell(0.5 * (fc.s + 1.0), size),
                    cell(0.5 * (fc.t + 1.0), size),
                );
                (fc.face.index() * size + j) * size + i
            }
        }
    }

    /// The four texels that share an edge with texel `index` (left, right,
    /// up, down in its row and column), across the equirect seam and poles
    /// (a pole row's neighbour beyond the pole is the texel half a turn
    /// round) and across cube face edges (the texel one step beyond the
    /// edge on the face plane's extension falls in).
    pub fn neighbours(&self, index: usize) -> [usize; 4] {
        match *self {
            Grid::Equirect { width, height } => {
                let (i, j) = (index % width, index / width);
                let at = |i: usize, j: usize| j * width + i % width;
                let half = width / 2;
                let up = if j == 0 {
                    at(i + half, 0)
                } else {
                    at(i, j - 1)
                };
                let down = if j + 1 == height {
                    at(i + half, j)
                } else {
                    at(i, j + 1)
                };
                [at(i + width - 1, j), at(i + 1, j), up, down]
            }
            Grid::Cube { size } => {
                let (i, j) = (index % size, (index / size) % size);
                let base = index - (j * size + i);
                let step = |di: i64, dj: i64| {
                    let (x, y) = (i as i64 + di, j as i64 + dj);
                    if (0..size as i64).contains(&x) && (0..size as i64).contains(&y) {
                        base + y as usize * size + x as usize
                    } else {
                        self.texel_at(self.texel_point_dir(index, 0.5 + di as f64, 0.5 + dj as f64))
                    }
                };
                [step(-1, 0), step(1, 0), step(0, -1), step(0, 1)]
            }
        }
    }

    /// Angular size of a texel near the middle of the grid, in radians
    /// (`pi / H` for an equirect map, `(pi / 2) / N` for a cube face).
    pub fn texel_angle(&self) -> f64 {
        match *self {
            Grid::Equirect { height, .. } => std::f64::consts::PI / height as f64,
            Grid::Cube { size } => std::f64::consts::FRAC_PI_2 / size as f64,
        }
    }
}

/// An environment map: linear RGB radiance on a [`Grid`].
#[derive(Clone, Debug, PartialEq)]
pub struct EnvMap {
    grid: Grid,
    texels: Vec<Rgb>,
}

/// A map whose texel count does not fit its grid, or a grid that is not
/// one (an equirect map whose width is not twice its height, a zero size).
#[derive(Debug, thiserror::Error, PartialEq, Eq)]
pub enum MapError {
    /// The grid is not a valid equirect or cube grid.
    #[error("width {width} is not twice the height {height}")]
    NotTwoToOne {
        /// Columns given.
        width: usize,
        /// Rows given.
        height: usize,
    },
    /// A zero-sized grid.
    #[error("the map has no texels")]
    Empty,
    /// The texel buffer has the wrong length.
    #[error("{got} texels given for a grid of {expected}")]
    WrongLength {
        /// Texels the grid has.
        expected: usize,
        /// Texels given.
        got: usize,
    },
}

impl EnvMap {
    /// A map from texels in grid order (row-major; cube faces in order).
    pub fn new(grid: Grid, texels: Vec<Rgb>) -> Result<EnvMap, MapError> {
        if let Grid::Equirect { width, height } = grid {
            if width != 2 * height {
                return Err(MapError::NotTwoToOne { width, height });
            }
        }
        if grid.is_empty() {
            return Err(MapError::Empty);
        }
        if texels.len() != grid.len() {
            return Err(MapError::WrongLength {
                expected: grid.len(),
                got: texels.len(),
            });
        }
        Ok(EnvMap { grid, texels })
    }

    /// A map whose texel centres hold `f(direction)`.
    pub fn from_fn(grid: Grid, f: impl Fn(DVec3) -> Rgb) -> EnvMap {
        let texels = (0..grid.len()).map(|t| f(grid.texel_dir(t))).collect();
        EnvMap { grid, texels }
    }

    /// A constant map.
    pub fn constant(grid: Grid, value: Rgb) -> EnvMap {
        EnvMap {
            grid,
            texels: vec![value; grid.len()],
        }
    }

    /// The map's grid.
    pub fn grid(&self) -> Grid {
        self.grid
    }

    /// Texels in grid order.
    pub fn texels(&self) -> &[Rgb] {
        &self.texels
    }

    /// Texels in grid order, for editing in place.
    pub fn texels_mut(&mut self) -> &mut [Rgb] {
        &mut self.texels
    }

    /// Consumes the map, returning its texels.
    pub fn into_texels(self) -> Vec<Rgb> {
        self.texels
    }

    /// Bilinear lookup in direction `d` (need not be normalised, not zero).
    pub fn sample(&self, d: DVec3) -> Rgb {
        match self.grid {
            Grid::Equirect { width, height } => self.sample_equirect(d, width, height),
            Grid::Cube { size } => self.sample_cube(d, size),
        }
    }

    fn sample_equirect(&self, d: DVec3, width: usize, height: usize) -> Rgb {
        let (u, v) = equirect_dir_to_uv(d);
        self.sample_equirect_uv(u, v, width, height)
    }

    /// The bilinear part of an equirect lookup, from `(u, v)` on a `width x
    /// height` grid (this map's): wraps in u and crosses the poles. The
    /// renderer calls it with `(u, v)` from its own libm-free atan2.
    pub(crate) fn sample_equirect_uv(&self, u: f64, v: f64, width: usize, height: usize) -> Rgb {
        let x = u * width as f64 - 0.5;
        let y = v * height as f64 - 0.5;
        let (x0, y0) = (x.floor(), y.floor());
        let (fx, fy) = ((x - x0) as f32, (y - y0) as f32);
        let (x0, y0) = (x0 as i64, y0 as i64);
        let (w, h) = (width as i64, height as i64);
        // Row -1 is row 0 seen across the pole, half a turn round (phi + pi);
        // likewise row H is row H - 1.
        let texel = |i: i64, j: i64| {
            let (i, j) = if j < 0 {
                (i + w / 2, 0)
            } else if j >= h {
                (i + w / 2, h - 1)
            } else {
                (i, j)
            };
            self.texels[(j * w + i.rem_euclid(w)) as usize]
        };
        bilerp(
            texel(x0, y0),
            texel(x0 + 1, y0),
            texel(x0, y0 + 1),
            texel(x0 + 1, y0 + 1),
            fx,
            fy,
        )
    }

    fn sample_cube(&self, d: DVec3, size: usize) -> Rgb {
        let fc = FaceCoord::from_dir(d);
        let n = size as f64;
        let x = (fc.s + 1.0) * 0.5 * n - 0.5;
        let y = (fc.t + 1.0) * 0.5 * n - 0.5;
        let (x0, y0) = (x.floor(), y.floor());
        let (fx, fy) = ((x - x0) as f32, (y - y0) as f32);
        let quad = self.cube_quad(fc.face, x0 as i64, y0 as i64, size);
        bilerp(quad[0], quad[1], quad[2], quad[3], fx, fy)
    }

    /// The four texels `(x0, y0)`, `(x0 + 1, y0)`, `(x0, y0 + 1)` and
    /// `(x0 + 1, y0 + 1)` of `face` of this cube map of side `size`, one
    /// texel beyond the face read across its edges. Near a cube corner one
    /// of them is off the face in both directions, where no face is: its
    /// value is [`corner_stand_in`].
    fn cube_quad(&self, face: Face, x0: i64, y0: i64, size: usize) -> [Rgb; 4] {
        let n = size as i64;
        let off = |k: i64| !(0..n).contains(&k);
        let at = [(x0, y0), (x0 + 1, y0), (x0, y0 + 1), (x0 + 1, y0 + 1)];
        let mut quad = at.map(|(i, j)| self.texels[cube_texel_across_edges(face, i, j, size)]);
        if let Some(missing) = at.iter().position(|&(i, j)| off(i) && off(j)) {
            quad[missing] = corner_stand_in(&quad, missing);
        }
        quad
    }
}

/// The value a cube lookup uses for the texel `quad[missing]` off a face in
/// both directions, which does not exist (only three faces meet at a
/// corner): the mean of the quad's other three, which gives the same value
/// from all three faces.
fn corner_stand_in(quad: &[Rgb; 4], missing: usize) -> Rgb {
    let mut mean = [0.0f32; 3];
    for (k, value) in quad.iter().enumerate() {
        if k != missing {
            for c in 0..3 {
                mean[c] += value[c] / 3.0;
            }
        }
    }
    mean
}

/// Index of texel `(i, j)` of `face`, where `i` or `j` may be one texel
/// beyond the face: such a texel is the one of the neighbouring face that
/// the extended face plane's texel centre looks at, so lookups read across
/// edges and a direction on an edge gets the same value from either face.
fn cube_texel_across_edges(face: Face, i: i64, j: i64, size: usize) -> usize {
    let n = size as i64;
    let (face, i, j) = if (0..n).contains(&i) && (0..n).contains(&j) {
        (face, i, j)
    } else {
        let centre = |k: i64| 2.0 * (k as f64 + 0.5) / size as f64 - 1.0;
        let fc = FaceCoord::from_dir(face.point_dir(centre(i), centre(j)));
        let texel = |c: f64| (((c + 1.0) * 0.5 * size as f64).floor() as i64).clamp(0, n - 1);
        (fc.face, texel(fc.s), texel(fc.t))
    };
    (face.index() * size + j as usize) * size + i as usize
}

fn bilerp(a: Rgb, b: Rgb, c: Rgb, d: Rgb, fx: f32, fy: f32) -> Rgb {
    let mut out = [0.0; 3];
    for k in 0..3 {
        let top = a[k] + (b[k] - a[k]) * fx;
        let bottom = c[k] + (d[k] - c[k]) * fx;
        out[k] = top + (bottom - top) * fy;
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn linear_field(d: DVec3) -> Rgb {
        [d.x as f32, d.y as f32, d.z as f32]
    }

    #[test]
    fn cube_lookups_are_continuous_across_every_edge() {
        // A smooth field sampled just either side of each edge must agree
        // to within what the field changes over a texel.
        let map = EnvMap::from_fn(Grid::Cube { size: 16 }, linear_field);
        for face in Face::ALL {
            for k in 0..64 {
                let along = -1.0 + 2.0 * (k as f64 + 0.5) / 64.0;
                for (s, t) in [(1.0, along), (-1.0, along), (along, 1.0), (along, -1.0)] {
                    let d = face.point_dir(s, t);
                    let inside = face.point_dir(s * 0.999, t * 0.999);
                    let (a, b) = (map.sample(d), map.sample(inside));
                    for c in 0..3 {
                        assert!((a[c] - b[c]).abs() < 0.02, "{face:?} {s} {t}: {a:?} {b:?}");
                    }
                }
            }
        }
    }

    #[test]
    fn equirect_lookups_cross_the_poles() {
        let map = EnvMap::from_fn(Grid::equirect(16), linear_field);
        for k in 0..32 {
            let phi = k as f64 * 0.2;
            for y in [0.9999, -0.9999] {
                let r = (1.0f64 - y * y).sqrt();
                let d = DVec3::new(r * phi.cos(), y, r * phi.sin());
                let got = map.sample(d);
                // Interpolating across the pole between row 0 and row 0 half
                // a turn round reproduces x and z, which change sign there;
                // clamping the row would give |x| near sin(pi / 32) = 0.098.
                assert!((got[0] as f64 - d.x).abs() < 2e-3, "{d} {got:?}");
                assert!((got[2] as f64 - d.z).abs() < 2e-3, "{d} {got:?}");
                // y is off by the first row's cos(pi / 32) = 0.995.
                assert!((got[1].abs() - 0.995).abs() < 0.001, "{got:?}");
            }
        }
    }

    #[test]
    fn lookups_at_texel_centres_return_the_texel() {
        for grid in [Grid::equirect(8), Grid::Cube { size: 5 }] {
            let map = EnvMap::from_fn(grid, linear_field);
            for t in 0..grid.len() {
                let got = map.sample(grid.texel_dir(t));
                let want = map.texels()[t];
                for c in 0..3 {
                    assert!((got[c] - want[c]).abs() < 1e-5, "{grid:?} {t}");
                }
            }
        }
    }

    #[test]
    fn bad_grids_are_refused() {
        let bad = Grid::Equirect {
            width: 1000,
            height: 512,
        };
        assert_eq!(
            EnvMap::new(bad, vec![[0.0; 3]; 512_000]),
            Err(MapError::NotTwoToOne {
                width: 1000,
                height: 512
            })
        );
        assert!(matches!(
            EnvMap::new(Grid::equirect(2), vec![]),
            Err(MapError::WrongLength { .. })
        ));
    }
}
