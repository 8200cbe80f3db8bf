//! Triangle meshes from files: OBJ, PLY (ASCII and binary), glTF and GLB,
//! each through a maintained crate, normalised once here into one
//! [`Mesh`] (positions, unit normals, triangles) so that the renderer never
//! sees a file format.
//!
//! Rules every loader follows:
//! - Polygons are split into fans of triangles; lines and points are
//!   ignored.
//! - Every position must be finite and every index in range; a mesh
//!   without a triangle is an error. Errors are one line that starts with
//!   the file's path ([`MeshError`]), never a panic.
//! - Normals from the file are used when every vertex has one; otherwise
//!   the vertices are welded by position ([`weld`]) and smooth normals are
//!   computed by angle-weighted averaging ([`normals`]), so a mesh whose
//!   patches are not welded (the Utah teapot) still shades smoothly.
//! - glTF node transforms are applied (positions by the node matrix,
//!   normals by its inverse transpose).
//!
//! # Hostile files (issue 21)
//! A mesh may come from anywhere, so nothing in it is trusted:
//! - Only regular files are read (the rule of [`crate::io`]): a device, a
//!   FIFO or a folder is refused unopened, the mesh and every glTF buffer.
//! - Counts are checked before the data is read, against limits that keep
//!   a run's memory in a few GB: [`MAX_VERTICES`] and [`MAX_TRIANGLES`]
//!   for the whole mesh (a glTF scene's instances included: 2,000 nodes
//!   that each draw one mesh count it 2,000 times), [`MAX_GLTF_BYTES`]
//!   for a glTF or GLB file and for each of its buffers, [`MAX_LINE_BYTES`]
//!   for a line of OBJ or ASCII PLY and [`MAX_PLY_HEADER_BYTES`] for a PLY
//!   header, so that an endless line is not read into memory.
//! - glTF node graphs are walked without recursion and must be the forest
//!   the specification asks for: a node that lists itself as a child, a
//!   node with two parents, a cycle, or a scene root that is also a child
//!   is refused, naming the nodes; a scene deeper than [`MAX_NODE_DEPTH`]
//!   levels is refused.
//! - glTF accessors are checked before the `gltf` crate reads them: the
//!   component type and type of each (`POSITION` and `NORMAL` FLOAT VEC3,
//!   indices UNSIGNED_BYTE, UNSIGNED_SHORT or UNSIGNED_INT SCALAR), a count
//!   of at least 1, a buffer view, `byteStride` at least an element,
//!   a multiple of the component size and at most 252, the accessor inside
//!   its buffer view and the view inside its buffer. Sparse accessors are
//!   refused (no mesh this renders needs them).
//! - glTF buffer URIs: `data:` URIs (base64) are decoded; any other URI
//!   must be relative, as the specification says: no scheme (`file:`,
//!   `http:`), no leading `/`, and, once percent-decoded (`sp%20ace.bin`
//!   names `sp ace.bin`), no `..` that climbs out of the mesh's folder.
//!   The rule is on the URI's text: a symbolic link inside the folder is
//!   followed wherever it points (someone with access to the folder made
//!   it; a downloaded file cannot), but the file it names must still be a
//!   regular file. A buffer file is read with [`crate::io::read_bounded`],
//!   its declared `byteLength` as the limit, and must be that long.
//! - OBJ material libraries are never opened (materials are not used): an
//!   `mtllib` naming a FIFO, a device or a file outside the folder changes
//!   nothing.
//! - The decoders run under [`std::panic::catch_unwind`] as a last guard
//!   only (the checks above are meant to leave no panic to reach), with a
//!   panic hook that stays silent on that thread, so what the user sees
//!   is the one line of the error, with or without `RUST_BACKTRACE`.
//!
//! [`files_read`] lists the files a mesh reads (the mesh, and a glTF's
//! buffer files), for the rule that no output may replace an input.
//!
//! [`Placement`] then puts the mesh into the world: scale, then rotate
//! (about x, then y, then z), then translate; or fit it to the unit sphere
//! and stand it on a point.

mod error;
mod gltf_file;
mod guard;
mod lines;
pub mod normals;
mod obj;
mod placement;
mod ply;
pub mod weld;

pub use error::MeshError;
pub use placement::{Placement, Transform};

use glam::Vec3;
use std::path::{Path, PathBuf};

/// The most vertices a mesh may have (2^27), counted before they are
/// read: with a normal each, 3.2 GB.
pub const MAX_VERTICES: u64 = 1 << 27;

/// The most triangles a mesh may have (2^27), counted before they are
/// read where the file says how many it holds.
pub const MAX_TRIANGLES: u64 = 1 << 27;

/// The largest glTF or GLB file, and the largest glTF buffer (4 GiB): a
/// GLB file's length is a 32-bit field.
pub const MAX_GLTF_BYTES: u64 = 1 << 32;

/// The deepest glTF node hierarchy (levels from a scene's root). Real
/// scenes nest a few dozen levels (a skeleton's joints); the bound keeps a
/// hostile chain of nodes from costing time and memory.
pub const MAX_NODE_DEPTH: usize = 1024;

/// The longest line of an OBJ file or of ASCII PLY data (4 MiB).
pub const MAX_LINE_BYTES: u64 = 1 << 22;

/// The longest PLY header (1 MiB, all its lines).
pub const MAX_PLY_HEADER_BYTES: u64 = 1 << 20;

/// `n` with its digits in groups of three (`137,625,600`), as messages
/// print counts.
pub(crate) fn grouped(n: u64) -> String {
    let digits = n.to_string();
    let mut out = String::with_capacity(digits.len() + digits.len() / 3);
    for (k, c) in digits.chars().enumerate() {
        if k > 0 && (digits.len() - k) % 3 == 0 {
            out.push(',');
        }
        out.push(c);
    }
    out
}

/// Opens a mesh file under the regular-file rule of [`crate::io`].
pub(crate) fn open_mesh(path: &Path) -> Result<std::fs::File, MeshError> {
    crate::io::open_for_read(path).map_err(MeshError::File)
}

/// A triangle mesh: one position and one unit normal per vertex, counter-
/// clockwise triangles (the side the normals point to is the front).
#[derive(Clone, Debug, PartialEq)]
pub struct Mesh {
    /// Vertex positions.
    pub positions: Vec<Vec3>,
    /// Unit vertex normals, one per position.
    pub normals: Vec<Vec3>,
    /// Vertex indices, three per triangle.
    pub triangles: Vec<[u32; 3]>,
}

/// Which loader reads a file, from its extension.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum MeshFormat {
    /// Wavefront `.obj`.
    Obj,
    /// Stanford `.ply`, ASCII or binary.
    Ply,
    /// glTF 2.0, `.gltf` (JSON) or `.glb` (binary).
    Gltf,
}

impl MeshFormat {
    /// The format of `path` from its extension, ignoring case.
    pub fn from_path(path: &Path) -> Result<MeshFormat, MeshError> {
        let ext = path
            .extension()
            .and_then(|e| e.to_str())
            .map(str::to_ascii_lowercase);
        match ext.as_deref() {
            Some("obj") => Ok(MeshFormat::Obj),
            Some("ply") => Ok(MeshFormat::Ply),
            Some("gltf") | Some("glb") => Ok(MeshFormat::Gltf),
            other => Err(MeshError::Extension {
                path: path.to_path_buf(),
                extension: other.map(str::to_string),
            }),
        }
    }
}

/// What a loader found, before checking and normals.
#[derive(Debug, Default)]
pub(crate) struct RawMesh {
    pub(crate) positions: Vec<Vec3>,
    /// Empty, or one per position.
    pub(crate) normals: Vec<Vec3>,
    /// Indices as found (may be out of range: checked by [`Mesh::from_raw`]).
    pub(crate) triangles: Vec<[u32; 3]>,
}

impl RawMesh {
    /// Appends the fan of the polygon `corners` (each already offset).
    pub(crate) fn push_polygon(&mut self, corners: &[u32]) {
        for k in 1..corners.len().saturating_sub(1) {
            self.triangles
                .push([corners[0], corners[k], corners[k + 1]]);
        }
    }
}

/// Reads the mesh at `path` (format from the extension) and gives it
/// normals.
pub fn load(path: &Path) -> Result<Mesh, MeshError> {
    let format = MeshFormat::from_path(path)?;
    if path.is_dir() {
        return Err(MeshError::Open {
            path: path.to_path_buf(),
            source: std::io::Error::other("it is a folder, not a file"),
        });
    }
    let raw = guard::guarded(path, || match format {
        MeshFormat::Obj => obj::read(path),
        MeshFormat::Ply => ply::read(path),
        MeshFormat::Gltf => gltf_file::read(path),
    })?;
    Mesh::from_raw(path, raw)
}

/// The files that [`load`] reads for the mesh at `path`: the file itself
/// and, for glTF, every buffer file its URIs name (not `data:` URIs, nor
/// the binary chunk of a GLB file), resolved as [`load`] resolves them.
/// Reads only the glTF JSON (a GLB file's first chunk), not the buffers.
pub fn files_read(path: &Path) -> Result<Vec<PathBuf>, MeshError> {
    let mut files = vec![path.to_path_buf()];
    if MeshFormat::from_path(path)? == MeshFormat::Gltf {
        files.extend(guard::guarded(path, || gltf_file::buffer_files(path))?);
    }
    Ok(files)
}

impl Mesh {
    /// Checks a loaded mesh and gives it normals: the file's when every
    /// vertex has a usable one, else smooth normals over welded vertices.
    pub(crate) fn from_raw(path: &Path, raw: RawMesh) -> Result<Mesh, MeshError> {
        if let Some(i) = raw.positions.iter().position(|p| !p.is_finite()) {
            return Err(MeshError::invalid(
                path,
                format!(
                    "vertex {i} is not finite ({:?})",
                    raw.positions[i].to_array()
                ),
            ));
        }
        let n = raw.positions.len();
        if let Some((t, tri)) = raw
            .triangles
            .iter()
            .enumerate()
            .find(|(_, tri)| tri.iter().any(|&i| i as usize >= n))
        {
            return Err(MeshError::invalid(
                path,
                format!(
                    "triangle {t} has index {} but there are {n} vertices",
                    tri.iter().max().copied().unwrap_or(0)
                ),
            ));
        }
        if raw.triangles.is_empty() {
            return Err(MeshError::invalid(path, "the mesh has no triangles"));
        }
        let usable = |v: &Vec3| v.is_finite() && v.length_squared() > 0.0;
        if raw.normals.len() == n && raw.normals.iter().all(usable) {
            return Ok(Mesh {
                positions: raw.positions,
                normals: raw.normals.iter().map(|v| v.normalize()).collect(),
                triangles: raw.triangles,
            });
        }
        let welded = weld::weld(&raw.positions, &raw.triangles);
        let normals = normals::angle_weighted(&welded.positions, &welded.triangles);
        Ok(Mesh {
            positions: welded.positions,
            normals,
            triangles: welded.triangles,
        })
    }

    /// The axis-aligned box `(min, max)` of the vertices that triangles use.
    pub fn bounds(&self) -> (Vec3, Vec3) {
        self.positions.iter().fold(
            (Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY)),
            |(lo, hi), &p| (lo.min(p), hi.max(p)),
        )
    }

    /// The centre of the bounding box and the largest distance from it to a
    /// vertex: a bounding sphere (not the smallest one).
    pub fn bounding_sphere(&self) -> (Vec3, f32) {
        let (lo, hi) = self.bounds();
        let c = 0.5 * (lo + hi);
        let r = self
            .positions
            .iter()
            .map(|&p| p.distance(c))
            .fold(0.0_f32, f32::max);
        (c, r)
    }
}

#[cfg(test)]
mod tests;
