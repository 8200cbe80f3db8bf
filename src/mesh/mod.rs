//! Triangle meshes from files: OBJ, PLY (ASCII and binary), glTF and GLB,
//! each through a maintained crate, normalised once here into one
//! [`Mesh`] (positions, unit normals, triangles) so that the renderer never
//! sees a file format.
//!
//! Rules every loader follows:
//! - Polygons are split into fans of triangles; lines and points are
//!   ignored.
//! - Every position must be finite and every index in range; a mesh
//!   without a triangle is an error. Errors name the file.
//! - Normals from the file are used when every vertex has one; otherwise
//!   the vertices are welded by position ([`weld`]) and smooth normals are
//!   computed by angle-weighted averaging ([`normals`]), so a mesh whose
//!   patches are not welded (the Utah teapot) still shades smoothly.
//! - glTF node transforms are applied (positions by the node matrix,
//!   normals by its inverse transpose).
//!
//! [`Placement`] then puts the mesh into the world: scale, then rotate
//! (about x, then y, then z), then translate; or fit it to the unit sphere
//! and stand it on a point.

mod error;
mod gltf_file;
pub mod normals;
mod obj;
mod placement;
mod ply;
pub mod weld;

pub use error::MeshError;
pub use placement::{Placement, Transform};

use glam::Vec3;
use std::path::Path;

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
    let raw = std::panic::catch_unwind(|| match format {
        MeshFormat::Obj => obj::read(path),
        MeshFormat::Ply => ply::read(path),
        MeshFormat::Gltf => gltf_file::read(path),
    })
    .unwrap_or_else(|_| {
        Err(MeshError::decode(
            path,
            "the decoder failed on malformed data",
        ))
    })?;
    Mesh::from_raw(path, raw)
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
