//! glTF 2.0 through the `gltf` crate: `.glb` with its binary chunk, or
//! `.gltf` with buffers in files beside it or in `data:` URIs. Every
//! triangle primitive of every mesh node of the default scene (else the
//! first scene, else every mesh untransformed) is taken, placed by its
//! node's world matrix.
//!
//! The order of the checks (module documentation of [`crate::mesh`]):
//! the file (a regular file of at most [`MAX_GLTF_BYTES`]), the JSON (the
//! crate's validation), each buffer's `byteLength`, the node hierarchy
//! ([`nodes`]), every accessor a drawn primitive reads ([`accessors`]),
//! the scene's total of vertices and triangles, every buffer URI
//! ([`uri`]); only then are the buffers read, and the crate reads the
//! accessors from them.

mod accessors;
mod nodes;
mod uri;

use super::{grouped, MeshError, RawMesh, MAX_GLTF_BYTES, MAX_TRIANGLES, MAX_VERTICES};
use accessors::Role;
use glam::{Mat3, Mat4, Vec3};
use gltf::mesh::Mode;
use gltf::Semantic;
use std::io::Read;
use std::path::{Path, PathBuf};

/// The first bytes of a GLB file.
const GLB_MAGIC: &[u8; 4] = b"glTF";

/// A GLB file's header (magic, version, length) and its first chunk's
/// header (length, type).
const GLB_HEADERS_BYTES: usize = 20;

/// The glTF or GLB file at `path`, whole, refused from its size past
/// [`MAX_GLTF_BYTES`].
fn read_document(path: &Path) -> Result<Vec<u8>, MeshError> {
    let file = super::open_mesh(path)?;
    let size = file.metadata().map_err(|e| MeshError::open(path, e))?.len();
    if size > MAX_GLTF_BYTES {
        return Err(MeshError::limit(
            path,
            format!(
                "{} bytes, more than the {} a glTF file may have",
                grouped(size),
                grouped(MAX_GLTF_BYTES)
            ),
        ));
    }
    let mut bytes = Vec::with_capacity(size as usize);
    file.take(MAX_GLTF_BYTES)
        .read_to_end(&mut bytes)
        .map_err(|e| MeshError::open(path, e))?;
    Ok(bytes)
}

/// Just the JSON of the glTF or GLB file at `path` (a GLB file's first
/// chunk, without reading the binary chunk).
fn read_json(path: &Path) -> Result<Vec<u8>, MeshError> {
    let file = super::open_mesh(path)?;
    let size = file.metadata().map_err(|e| MeshError::open(path, e))?.len();
    let mut reader = file.take(MAX_GLTF_BYTES);
    let mut head = Vec::with_capacity(GLB_HEADERS_BYTES);
    (&mut reader)
        .take(GLB_HEADERS_BYTES as u64)
        .read_to_end(&mut head)
        .map_err(|e| MeshError::open(path, e))?;
    let rest = if head.len() == GLB_HEADERS_BYTES && head.starts_with(GLB_MAGIC) {
        let json_length = u32::from_le_bytes([head[12], head[13], head[14], head[15]]);
        head.clear();
        u64::from(json_length)
    } else {
        MAX_GLTF_BYTES
    };
    let mut json = head;
    json.reserve(rest.min(size) as usize);
    reader
        .take(rest)
        .read_to_end(&mut json)
        .map_err(|e| MeshError::open(path, e))?;
    Ok(json)
}

/// The buffer files the glTF file at `path` names (for
/// [`super::files_read`]), resolved as [`read`] resolves them.
pub(crate) fn buffer_files(path: &Path) -> Result<Vec<PathBuf>, MeshError> {
    let json = read_json(path)?;
    let root: serde_json::Value =
        serde_json::from_slice(&json).map_err(|e| MeshError::decode(path, e.to_string()))?;
    let mut files = Vec::new();
    let buffers = root.get("buffers").and_then(serde_json::Value::as_array);
    for (index, buffer) in buffers.into_iter().flatten().enumerate() {
        if let Some(uri) = buffer.get("uri").and_then(serde_json::Value::as_str) {
            if !uri.starts_with("data:") {
                files.push(uri::relative_file(path, index, uri)?);
            }
        }
    }
    Ok(files)
}

/// What one mesh adds to the scene each time it is drawn.
#[derive(Clone, Copy, Default)]
struct Counts {
    vertices: u64,
    triangles: u64,
}

/// Checks the triangle primitives of `mesh`; gives what they hold.
fn check_mesh(mesh: &gltf::Mesh<'_>, path: &Path) -> Result<Counts, MeshError> {
    let mut counts = Counts::default();
    for primitive in mesh.primitives() {
        if primitive.mode() != Mode::Triangles {
            continue;
        }
        let at = format!("mesh {} primitive {}", mesh.index(), primitive.index());
        let positions = primitive
            .get(&Semantic::Positions)
            .ok_or_else(|| MeshError::decode(path, format!("{at}: no POSITION attribute")))?;
        accessors::check(&positions, Role::Positions, &at, path)?;
        if let Some(normals) = primitive.get(&Semantic::Normals) {
            accessors::check(&normals, Role::Normals, &at, path)?;
        }
        let corners = match primitive.indices() {
            Some(indices) => {
                accessors::check(&indices, Role::Indices, &at, path)?;
                indices.count()
            }
            None => positions.count(),
        };
        counts.vertices += positions.count() as u64;
        counts.triangles += corners as u64 / 3;
    }
    Ok(counts)
}

/// The bytes of every buffer of `gltf` (of the file `path`): the GLB
/// binary chunk, a `data:` URI or a file, at least `byteLength` of them.
fn read_buffers(gltf: &gltf::Gltf, path: &Path) -> Result<Vec<Vec<u8>>, MeshError> {
    // Every URI is checked before any buffer file is opened.
    let mut sources = Vec::new();
    for buffer in gltf.document.buffers() {
        sources.push(match buffer.source() {
            gltf::buffer::Source::Bin => None,
            gltf::buffer::Source::Uri(u) => Some(uri::resolve(path, buffer.index(), u)?),
        });
    }
    let mut buffers = Vec::with_capacity(sources.len());
    for (buffer, source) in gltf.document.buffers().zip(sources) {
        let index = buffer.index();
        let length = buffer.length();
        let (data, from) = match source {
            None => (
                gltf.blob.clone().ok_or_else(|| {
                    MeshError::buffer(path, index, "the file has no binary chunk")
                })?,
                "the binary chunk".to_string(),
            ),
            Some(uri::Resolved::Data(data)) => (data, "its data: uri".to_string()),
            Some(uri::Resolved::File(file)) => (
                crate::io::read_bounded(&file, length as u64, "the buffer's byteLength")
                    .map_err(|e| MeshError::buffer(path, index, e.to_string()))?,
                file.display().to_string(),
            ),
        };
        if data.len() < length {
            return Err(MeshError::buffer(
                path,
                index,
                format!(
                    "{from} has {} bytes, fewer than its byteLength {}",
                    grouped(data.len() as u64),
                    grouped(length as u64)
                ),
            ));
        }
        buffers.push(data);
    }
    Ok(buffers)
}

/// The smallest length a GLB header may give (its own 12 bytes).
const GLB_HEADER_BYTES: u32 = 12;

/// A GLB header's length must cover the header: the crate subtracts its
/// size from it (checked before the crate parses the file).
fn check_glb_header(bytes: &[u8], path: &Path) -> Result<(), MeshError> {
    if bytes.starts_with(GLB_MAGIC) && bytes.len() >= GLB_HEADER_BYTES as usize {
        let length = u32::from_le_bytes([bytes[8], bytes[9], bytes[10], bytes[11]]);
        if length < GLB_HEADER_BYTES {
            return Err(MeshError::decode(
                path,
                format!(
                    "the GLB header gives a length of {length}, less than its own {GLB_HEADER_BYTES} bytes"
                ),
            ));
        }
    }
    Ok(())
}

/// Every attribute must name an accessor before the crate validates the
/// JSON: its check of `POSITION`'s `min` and `max` indexes the accessors
/// with it.
fn check_attribute_indices(root: &gltf::json::Root, path: &Path) -> Result<(), MeshError> {
    let accessors = root.accessors.len();
    for (m, mesh) in root.meshes.iter().enumerate() {
        for (p, primitive) in mesh.primitives.iter().enumerate() {
            if let Some(index) = primitive
                .attributes
                .values()
                .find(|i| i.value() >= accessors)
            {
                return Err(MeshError::decode(
                    path,
                    format!(
                        "mesh {m} primitive {p}: an attribute names accessor {}, but there are {accessors}",
                        index.value()
                    ),
                ));
            }
        }
    }
    Ok(())
}

pub(crate) fn read(path: &Path) -> Result<RawMesh, MeshError> {
    let bytes = read_document(path)?;
    let decode = |e: gltf::Error| MeshError::decode(path, e.to_string());
    check_glb_header(&bytes, path)?;
    let parsed = gltf::Gltf::from_slice_without_validation(&bytes).map_err(decode)?;
    drop(bytes);
    let blob = parsed.blob;
    let root = parsed.document.into_json();
    check_attribute_indices(&root, path)?;
    let document = gltf::Document::from_json(root).map_err(decode)?;
    let gltf = gltf::Gltf { document, blob };
    let document = &gltf.document;
    for buffer in document.buffers() {
        let length = buffer.length() as u64;
        if length > MAX_GLTF_BYTES {
            return Err(MeshError::buffer(
                path,
                buffer.index(),
                format!(
                    "byteLength {}, more than the {} a glTF buffer may have",
                    grouped(length),
                    grouped(MAX_GLTF_BYTES)
                ),
            ));
        }
    }
    let instances = nodes::instances(document, path)?;
    let meshes: Vec<gltf::Mesh<'_>> = document.meshes().collect();
    let mut counts: Vec<Option<Counts>> = vec![None; meshes.len()];
    let mut total = Counts::default();
    for instance in &instances {
        let c = match counts[instance.mesh] {
            Some(c) => c,
            None => *counts[instance.mesh].insert(check_mesh(&meshes[instance.mesh], path)?),
        };
        total.vertices = total.vertices.saturating_add(c.vertices);
        total.triangles = total.triangles.saturating_add(c.triangles);
    }
    for (count, limit, noun) in [
        (total.vertices, MAX_VERTICES, "vertices"),
        (total.triangles, MAX_TRIANGLES, "triangles"),
    ] {
        if count > limit {
            return Err(MeshError::limit(
                path,
                format!(
                    "the scene draws {} {noun} ({} instances of meshes), more than the {} a mesh may have",
                    grouped(count),
                    grouped(instances.len() as u64),
                    grouped(limit)
                ),
            ));
        }
    }
    let buffers = read_buffers(&gltf, path)?;
    let mut raw = RawMesh::default();
    let mut all_normals = true;
    for instance in &instances {
        add_mesh(
            &meshes[instance.mesh],
            instance.world,
            &buffers,
            &mut raw,
            &mut all_normals,
            path,
        )?;
    }
    if !all_normals {
        raw.normals.clear();
    }
    Ok(raw)
}

/// Appends the triangle primitives of `mesh` (checked by [`check_mesh`])
/// placed by `world`.
fn add_mesh(
    mesh: &gltf::Mesh<'_>,
    world: Mat4,
    buffers: &[Vec<u8>],
    raw: &mut RawMesh,
    all_normals: &mut bool,
    path: &Path,
) -> Result<(), MeshError> {
    let normal_matrix = Mat3::from_mat4(world).inverse().transpose();
    for primitive in mesh.primitives() {
        if primitive.mode() != Mode::Triangles {
            continue;
        }
        let unread = |what: &str| {
            MeshError::decode(
                path,
                format!(
                    "mesh {} primitive {}: the {what} cannot be read",
                    mesh.index(),
                    primitive.index()
                ),
            )
        };
        let reader = primitive.reader(|b| buffers.get(b.index()).map(Vec::as_slice));
        let positions = reader.read_positions().ok_or_else(|| unread("POSITION"))?;
        let base = raw.positions.len();
        raw.positions
            .extend(positions.map(|p| world.transform_point3(Vec3::from_array(p))));
        let count = raw.positions.len() - base;
        match reader.read_normals() {
            Some(normals) if *all_normals => {
                raw.normals
                    .extend(normals.map(|n| normal_matrix * Vec3::from_array(n)));
                if raw.normals.len() != raw.positions.len() {
                    *all_normals = false;
                }
            }
            _ => *all_normals = false,
        }
        let base =
            u32::try_from(base).map_err(|_| MeshError::invalid(path, "more than 2^32 vertices"))?;
        let indices: Vec<u32> = match (primitive.indices(), reader.read_indices()) {
            (Some(_), Some(ix)) => ix.into_u32().collect(),
            (Some(_), None) => return Err(unread("indices")),
            (None, _) => (0..count as u32).collect(),
        };
        for tri in indices.chunks_exact(3) {
            raw.triangles.push([
                base.saturating_add(tri[0]),
                base.saturating_add(tri[1]),
                base.saturating_add(tri[2]),
            ]);
        }
    }
    Ok(())
}
