//! Layouts on disk: detecting them, the horizontal cross, six face files,
//! and the face rule every cube layout on disk follows.
//!
//! # The left-handed face rule (CONVENTIONS section 3)
//! The face table of [`crate::sphere::cube`] is the OpenGL/RenderMan one,
//! and every tool that reads cube files (cmft, CubeMapGen, three.js, the GL
//! specification) applies it in a left-handed frame. So a cube texel on
//! disk, face `k`, texel `(i, j)`, holds the world direction
//! `(-d_x, d_y, d_z)` of the table's `d(k, i, j)`; the grid in memory holds
//! `d` itself. Mirroring x maps the table of `+X` onto that of `-X` and
//! every face's `s` onto `-s`:
//!
//! ```text
//!   disk face   +X   -X   +Y   -Y   +Z   -Z
//!   memory face -X   +X   +Y   -Y   +Z   -Z     texel (i, j) <-> (N-1-i, j)
//! ```
//!
//! [`mirrored_in_x`] is that exchange. It is its own inverse, and it is the
//! only place the rule lives: every cube reader calls it on the faces as
//! found on disk, every cube writer on the faces before they are laid out.
//! The manifest records the rule as [`super::CUBE_RULE`].

use super::{IoError, Layout, Raster, View};
use crate::envmap::{EnvMap, Grid, Rgb};
use crate::sphere::Face;
use std::path::{Path, PathBuf};

/// The in-memory face whose texels disk face `k` holds, mirrored
/// (see the module documentation).
const MIRROR_FACE: [usize; 6] = [1, 0, 2, 3, 4, 5];

/// Six faces of side `n` mirrored in x: disk face `k`'s texel `(i, j)` is
/// face `MIRROR_FACE[k]`'s texel `(n - 1 - i, j)`. The disk form of
/// in-memory texels and the in-memory form of disk texels alike.
pub(crate) fn mirrored_in_x(n: usize, texels: &[Rgb]) -> Vec<Rgb> {
    let face_len = n * n;
    if face_len == 0 {
        return texels.to_vec();
    }
    let mut out = Vec::with_capacity(texels.len());
    for src_face in MIRROR_FACE {
        let face = &texels[src_face * face_len..(src_face + 1) * face_len];
        for row in face.chunks_exact(n) {
            out.extend(row.iter().rev());
        }
    }
    out
}

/// How one single-image cube layout places the six disk faces: a grid of
/// `cols x rows` cells of `N x N`, face `k` (order `+X, -X, +Y, -Y, +Z,
/// -Z`) in cell `cells[k]`, turned 180 degrees when `turned[k]` (its texel
/// `(i, j)` at `(N-1-i, N-1-j)` of the cell). Unused cells are black.
///
/// ```text
///   Cross (4N x 3N)      VCross (3N x 4N)      HStrip (6N x N)
///        +Y                  +Y               +X -X +Y -Y +Z -Z
///   -X   +Z   +X   -Z    -X  +Z  +X
///        -Y                  -Y               VStrip (N x 6N): the same
///                            -Z (turned)      order from top to bottom
/// ```
///
/// The vertical cross is cmft's (and CubeMapGen's): the horizontal cross
/// with -Z moved below -Y and turned half a turn, so that its edge meets
/// -Y's bottom edge; every shared edge still lines up.
struct Arrangement {
    cols: usize,
    rows: usize,
    cells: [(usize, usize); 6],
    turned: [bool; 6],
}

const UNTURNED: [bool; 6] = [false; 6];

fn arrangement(layout: Layout) -> Option<Arrangement> {
    let (cols, rows, cells, turned) = match layout {
        Layout::Cross => (
            4,
            3,
            [(2, 1), (0, 1), (1, 0), (1, 2), (1, 1), (3, 1)],
            UNTURNED,
        ),
        Layout::VCross => (
            3,
            4,
            [(2, 1), (0, 1), (1, 0), (1, 2), (1, 1), (1, 3)],
            [false, false, false, false, false, true],
        ),
        Layout::HStrip => (
            6,
            1,
            [(0, 0), (1, 0), (2, 0), (3, 0), (4, 0), (5, 0)],
            UNTURNED,
        ),
        Layout::VStrip => (
            1,
            6,
            [(0, 0), (0, 1), (0, 2), (0, 3), (0, 4), (0, 5)],
            UNTURNED,
        ),
        Layout::Equirect | Layout::Faces | Layout::Cube => return None,
    };
    Some(Arrangement {
        cols,
        rows,
        cells,
        turned,
    })
}

/// The single-image cube layouts, in detection order.
const ARRANGED: [Layout; 4] = [
    Layout::Cross,
    Layout::VCross,
    Layout::HStrip,
    Layout::VStrip,
];

/// What a layout's aspect is, for messages.
fn aspect_name(layout: Layout) -> &'static str {
    match layout {
        Layout::Equirect => "2N x N (equirect)",
        Layout::Cross => "4N x 3N (horizontal cross)",
        Layout::VCross => "3N x 4N (vertical cross)",
        Layout::HStrip => "6N x N (horizontal strip)",
        Layout::VStrip => "N x 6N (vertical strip)",
        Layout::Faces => "six N x N files (faces)",
        Layout::Cube => "a .ktx2 or .dds file (cube)",
    }
}

/// Whether a `width x height` image has the aspect of `layout`.
fn fits(layout: Layout, width: usize, height: usize) -> bool {
    if width == 0 || height == 0 {
        return false;
    }
    match layout {
        Layout::Equirect => width == 2 * height,
        Layout::Faces | Layout::Cube => false,
        arranged => {
            let a = arrangement(arranged).expect("an arranged layout");
            width % a.cols == 0 && width / a.cols * a.rows == height
        }
    }
}

/// For the Faces layout: the six file paths for a base path (`dir/name.exr` -> `dir/name_px.exr` ... `_nz`, in face order +X,-X,+Y,-Y,+Z,-Z).
///
/// The suffix goes between the stem and the extension (`dir/name` without
/// an extension gives `dir/name_px`); the base path itself is used as
/// given, so a base `sky_px.exr` gives `sky_px_px.exr`.
pub fn face_paths(path: &Path) -> [PathBuf; 6] {
    let stem = path.file_stem().unwrap_or_default();
    Face::ALL.map(|face| {
        let mut name = stem.to_os_string();
        name.push("_");
        name.push(face.suffix());
        if let Some(ext) = path.extension() {
            name.push(".");
            name.push(ext);
        }
        path.with_file_name(name)
    })
}

/// The base of a faces path given to a reader: `dir/name_pz.exr` (any of
/// the six suffixes) becomes `dir/name.exr`; any other path is the base.
pub fn faces_base(path: &Path) -> PathBuf {
    let Some(stem) = path.file_stem().and_then(|s| s.to_str()) else {
        return path.to_path_buf();
    };
    for face in Face::ALL {
        if let Some(base) = stem.strip_suffix(&format!("_{}", face.suffix())) {
            let mut name = std::ffi::OsString::from(base);
            if let Some(ext) = path.extension() {
                name.push(".");
                name.push(ext);
            }
            return path.with_file_name(name);
        }
    }
    path.to_path_buf()
}

/// The layout of a single `width x height` image: `requested` checked, or
/// detected from the aspect when `None` (2:1 equirect, 4:3 and 3:4
/// crosses, 6:1 and 1:6 strips).
pub(crate) fn single_file_layout(
    path: &Path,
    width: usize,
    height: usize,
    requested: Option<Layout>,
) -> Result<Layout, IoError> {
    match requested {
        None => std::iter::once(Layout::Equirect)
            .chain(ARRANGED)
            .find(|&l| fits(l, width, height))
            .ok_or_else(|| {
                IoError::layout(
                    path,
                    format!(
                        "{width}x{height} fits no layout: equirect is 2:1, a horizontal cross \
                         4:3, a vertical cross 3:4, a strip 6:1 or 1:6, and the file is not a \
                         square face named *_px ... *_nz"
                    ),
                )
            }),
        Some(Layout::Faces) => Err(IoError::layout(
            path,
            "the faces layout needs six files, not one image".to_string(),
        )),
        Some(Layout::Cube) => Err(IoError::layout(
            path,
            "the cube layout is that of .ktx2 and .dds files".to_string(),
        )),
        Some(layout) if fits(layout, width, height) => Ok(layout),
        Some(layout) => Err(IoError::layout(
            path,
            format!(
                "width {width} and height {height} are not {}",
                aspect_name(layout)
            ),
        )),
    }
}

fn map_from(path: &Path, grid: Grid, texels: Vec<Rgb>) -> Result<EnvMap, IoError> {
    EnvMap::new(grid, texels).map_err(|e| IoError::layout(path, e.to_string()))
}

/// An equirect map from a 2:1 image.
pub(crate) fn equirect_from_raster(path: &Path, raster: Raster) -> Result<EnvMap, IoError> {
    let grid = Grid::Equirect {
        width: raster.width,
        height: raster.height,
    };
    map_from(path, grid, raster.texels)
}

/// A cube map from one image in the arranged `layout` (a cross or a
/// strip) under the face rule on disk; the unused cells are not read.
pub(crate) fn cube_from_arranged(
    layout: Layout,
    path: &Path,
    raster: &Raster,
) -> Result<EnvMap, IoError> {
    let Some(a) = arrangement(layout).filter(|_| fits(layout, raster.width, raster.height)) else {
        return Err(IoError::layout(
            path,
            format!(
                "width {} and height {} are not {}",
                raster.width,
                raster.height,
                aspect_name(layout)
            ),
        ));
    };
    let n = raster.width / a.cols;
    let mut texels = Vec::with_capacity(6 * n * n);
    for ((col, row), turned) in a.cells.into_iter().zip(a.turned) {
        for j in 0..n {
            for i in 0..n {
                let (x, y) = if turned {
                    (n - 1 - i, n - 1 - j)
                } else {
                    (i, j)
                };
                texels.push(raster.texels[(row * n + y) * raster.width + col * n + x]);
            }
        }
    }
    map_from(path, Grid::Cube { size: n }, mirrored_in_x(n, &texels))
}

/// The image, in the arranged `layout` (a cross or a strip) under the face
/// rule on disk, of a cube map of face size `n` whose in-memory texels are
/// `texels`; unused cells black.
pub(crate) fn arranged_from_cube(layout: Layout, n: usize, texels: &[Rgb]) -> Raster {
    let a = arrangement(layout).expect("an arranged layout");
    let mut image = Raster::black(a.cols * n, a.rows * n);
    let disk = mirrored_in_x(n, texels);
    for ((face, (col, row)), turned) in disk.chunks_exact(n * n).zip(a.cells).zip(a.turned) {
        for j in 0..n {
            for i in 0..n {
                let (x, y) = if turned {
                    (n - 1 - i, n - 1 - j)
                } else {
                    (i, j)
                };
                image.texels[(row * n + y) * image.width + col * n + x] = face[j * n + i];
            }
        }
    }
    image
}

/// Face `k` of six faces' texels, as an image. Give it the disk form
/// ([`mirrored_in_x`]) of a map's texels.
pub(crate) fn face_view(n: usize, texels: &[Rgb], k: usize) -> View<'_> {
    View {
        width: n,
        height: n,
        texels: &texels[k * n * n..(k + 1) * n * n],
    }
}

/// A cube map from six square images of one size under the face rule on
/// disk, `paths` naming them.
pub(crate) fn cube_from_faces(paths: &[PathBuf; 6], faces: Vec<Raster>) -> Result<EnvMap, IoError> {
    let mut texels = Vec::new();
    let mut size = None;
    for (path, face) in paths.iter().zip(faces) {
        if face.width != face.height {
            return Err(IoError::layout(
                path,
                format!(
                    "face is {}x{}, not square (faces layout)",
                    face.width, face.height
                ),
            ));
        }
        match size {
            None => {
                size = Some(face.width);
                texels.reserve_exact(6 * face.texels.len());
            }
            Some(n) if n != face.width => {
                return Err(IoError::layout(
                    path,
                    format!(
                        "face is {0}x{0} but {1} is {n}x{n} (faces layout)",
                        face.width,
                        paths[0].display()
                    ),
                ))
            }
            Some(_) => {}
        }
        texels.extend(face.texels);
    }
    let n = size.unwrap_or(0);
    map_from(&paths[0], Grid::Cube { size: n }, mirrored_in_x(n, &texels))
}

/// The horizontal cross as CONVENTIONS section 3 draws it, for tests:
/// per disk face, the memory face its cell holds mirrored in x (+X and -X
/// trade places) and the cell's column and row.
#[cfg(test)]
pub(super) const CROSS_CELLS: [(Face, Face, usize, usize); 6] = [
    (Face::PosY, Face::PosY, 1, 0),
    (Face::NegX, Face::PosX, 0, 1),
    (Face::PosZ, Face::PosZ, 1, 1),
    (Face::PosX, Face::NegX, 2, 1),
    (Face::NegZ, Face::NegZ, 3, 1),
    (Face::NegY, Face::NegY, 1, 2),
];

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn face_paths_put_the_suffix_before_the_extension() {
        let p = face_paths(Path::new("dir/name.exr"));
        let want = ["px", "nx", "py", "ny", "pz", "nz"]
            .map(|s| PathBuf::from(format!("dir/name_{s}.exr")));
        assert_eq!(p, want);
        assert_eq!(face_paths(Path::new("out"))[5], PathBuf::from("out_nz"));
        assert_eq!(
            faces_base(Path::new("dir/name_ny.exr")),
            PathBuf::from("dir/name.exr")
        );
        assert_eq!(
            faces_base(Path::new("dir/name.exr")),
            PathBuf::from("dir/name.exr")
        );
        assert_eq!(
            faces_base(Path::new("a_pxx.hdr")),
            PathBuf::from("a_pxx.hdr")
        );
        for q in face_paths(Path::new("x/sky.hdr")) {
            assert_eq!(faces_base(&q), PathBuf::from("x/sky.hdr"));
        }
    }

    #[test]
    fn layout_detection() {
        let p = Path::new("probe.hdr");
        let e = single_file_layout(p, 1000, 512, None).unwrap_err();
        assert!(matches!(e, IoError::Layout { .. }));
        assert_eq!(
            e.to_string(),
            "probe.hdr: 1000x512 fits no layout: equirect is 2:1, a horizontal cross 4:3, \
             a vertical cross 3:4, a strip 6:1 or 1:6, and the file is not a square face \
             named *_px ... *_nz"
        );
        let detected = [
            ((1024, 512), Layout::Equirect),
            ((256, 192), Layout::Cross),
            ((192, 256), Layout::VCross),
            ((384, 64), Layout::HStrip),
            ((64, 384), Layout::VStrip),
            ((6, 1), Layout::HStrip),
            ((3, 4), Layout::VCross),
        ];
        for ((w, h), want) in detected {
            assert_eq!(single_file_layout(p, w, h, None).unwrap(), want, "{w}x{h}");
            assert_eq!(single_file_layout(p, w, h, Some(want)).unwrap(), want);
        }
        // Near misses of each aspect.
        for (w, h) in [
            (1024, 513),
            (257, 192),
            (192, 255),
            (385, 64),
            (64, 383),
            (0, 0),
        ] {
            assert!(single_file_layout(p, w, h, None).is_err(), "{w}x{h}");
        }
        assert_eq!(
            single_file_layout(p, 4, 3, Some(Layout::Cross)).unwrap(),
            Layout::Cross
        );
        let e = single_file_layout(p, 1000, 512, Some(Layout::Equirect)).unwrap_err();
        assert_eq!(
            e.to_string(),
            "probe.hdr: width 1000 and height 512 are not 2N x N (equirect)"
        );
        let e = single_file_layout(p, 256, 192, Some(Layout::VStrip)).unwrap_err();
        assert_eq!(
            e.to_string(),
            "probe.hdr: width 256 and height 192 are not N x 6N (vertical strip)"
        );
        assert!(single_file_layout(p, 1024, 512, Some(Layout::Cross)).is_err());
        assert!(single_file_layout(p, 256, 192, Some(Layout::Equirect)).is_err());
    }

    #[test]
    fn arranged_layouts_round_trip_exactly_and_place_faces_as_drawn() {
        let n = 3;
        let texels: Vec<Rgb> = (0..6 * n * n).map(|t| [t as f32 + 1.0, 0.0, 0.0]).collect();
        let disk = mirrored_in_x(n, &texels);
        // (layout, image cells in columns x rows, face k's cell, turned)
        type Cells = [(usize, usize); 6];
        let drawn: [(Layout, (usize, usize), Cells, usize); 4] = [
            (
                Layout::Cross,
                (4, 3),
                [(2, 1), (0, 1), (1, 0), (1, 2), (1, 1), (3, 1)],
                6,
            ),
            (
                Layout::VCross,
                (3, 4),
                [(2, 1), (0, 1), (1, 0), (1, 2), (1, 1), (1, 3)],
                5,
            ),
            (
                Layout::HStrip,
                (6, 1),
                [(0, 0), (1, 0), (2, 0), (3, 0), (4, 0), (5, 0)],
                6,
            ),
            (
                Layout::VStrip,
                (1, 6),
                [(0, 0), (0, 1), (0, 2), (0, 3), (0, 4), (0, 5)],
                6,
            ),
        ];
        for (layout, (cols, rows), cells, turned_face) in drawn {
            let image = arranged_from_cube(layout, n, &texels);
            assert_eq!(
                (image.width, image.height),
                (cols * n, rows * n),
                "{layout:?}"
            );
            let mut used = 0;
            for (k, (col, row)) in cells.into_iter().enumerate() {
                for j in 0..n {
                    for i in 0..n {
                        // Only the vertical cross's -Z is turned half a turn.
                        let (x, y) = if k == turned_face {
                            (n - 1 - i, n - 1 - j)
                        } else {
                            (i, j)
                        };
                        let got = image.texels[(row * n + y) * image.width + col * n + x];
                        assert_eq!(got, disk[(k * n + j) * n + i], "{layout:?} face {k}");
                        used += 1;
                    }
                }
            }
            let black = image.texels.iter().filter(|t| **t == [0.0; 3]).count();
            assert_eq!(
                black + used,
                image.texels.len(),
                "{layout:?}: unused cells are black"
            );
            let back = cube_from_arranged(layout, Path::new("a.exr"), &image).unwrap();
            assert_eq!(back.texels(), &texels[..], "{layout:?}");
        }
    }

    /// Disk face `k`'s table direction at face point `(s, t)`, CONVENTIONS
    /// section 3 written out (not `Face::axes`).
    fn table_dir(k: usize, s: f64, t: f64) -> [f64; 3] {
        match k {
            0 => [1.0, -t, -s],
            1 => [-1.0, -t, s],
            2 => [s, 1.0, t],
            3 => [s, -1.0, -t],
            4 => [s, -t, 1.0],
            _ => [-s, -t, -1.0],
        }
    }

    #[test]
    fn a_disk_texel_holds_the_table_direction_mirrored_in_x() {
        // Memory texel t of a cube of side n holds its own index; after
        // mirrored_in_x, disk texel (k, i, j) must hold the memory texel
        // whose direction is the table's d(k, i, j) with x negated.
        for n in [1usize, 2, 5] {
            let texels: Vec<Rgb> = (0..6 * n * n).map(|t| [t as f32, 0.0, 0.0]).collect();
            let disk = mirrored_in_x(n, &texels);
            let centre = |i: usize| 2.0 * (i as f64 + 0.5) / n as f64 - 1.0;
            for k in 0..6 {
                for j in 0..n {
                    for i in 0..n {
                        let [x, y, z] = table_dir(k, centre(i), centre(j));
                        let world = glam::DVec3::new(-x, y, z).normalize();
                        let memory = disk[(k * n + j) * n + i][0] as usize;
                        let (mk, mj, mi) = (memory / (n * n), (memory / n) % n, memory % n);
                        let held = crate::sphere::face_texel_dir(Face::ALL[mk], mi, mj, n);
                        assert!(
                            (held - world).length() < 1e-12,
                            "n={n} disk face {k} texel ({i}, {j}): holds {held}, want {world}"
                        );
                    }
                }
            }
            // Its own inverse.
            assert_eq!(mirrored_in_x(n, &disk), texels);
        }
    }

    #[test]
    fn cross_cells_follow_the_diagram() {
        // Memory face m's texel (i, j) holds (m, i, j). Disk face k's cell
        // of the diagram
        //         +Y
        //    -X   +Z   +X   -Z
        //         -Y
        // must hold memory face `from` mirrored: texel (i, j) is memory
        // texel (n - 1 - i, j) (+X and -X trade places, CONVENTIONS
        // section 3's mirror in x).
        let n = 3;
        let texels: Vec<Rgb> = (0..6 * n * n)
            .map(|t| [(t / (n * n)) as f32, (t % n) as f32, ((t / n) % n) as f32])
            .collect();
        let cross = arranged_from_cube(Layout::Cross, n, &texels);
        for (face, from, col, row) in CROSS_CELLS {
            for j in 0..n {
                for i in 0..n {
                    let got = cross.texels[(row * n + j) * 4 * n + col * n + i];
                    let want = [from.index() as f32, (n - 1 - i) as f32, j as f32];
                    assert_eq!(got, want, "{face:?}");
                }
            }
        }
        for (col, row) in [(0, 0), (2, 0), (3, 0), (0, 2), (2, 2), (3, 2)] {
            assert_eq!(cross.texels[(row * n + 1) * 4 * n + col * n + 1], [0.0; 3]);
        }
        let back = cube_from_arranged(Layout::Cross, Path::new("c.exr"), &cross).unwrap();
        assert_eq!(back.grid(), Grid::Cube { size: n });
        assert_eq!(back.texels(), &texels[..]);
    }
}
