//! glTF 2.0 through the `gltf` crate: `.glb` with its binary chunk, or
//! `.gltf` with buffers in files beside it (embedded `data:` URIs are not
//! supported). Every triangle primitive of every mesh node of the default
//! scene (else the first scene, else every mesh untransformed) is taken,
//! placed by its node's world matrix.

use super::{MeshError, RawMesh};
use glam::{Mat3, Mat4, Vec3};
use std::path::Path;

pub(crate) fn read(path: &Path) -> Result<RawMesh, MeshError> {
    let bytes = std::fs::read(path).map_err(|e| MeshError::open(path, e))?;
    let document =
        gltf::Gltf::from_slice(&bytes).map_err(|e| MeshError::decode(path, e.to_string()))?;
    let mut buffers = Vec::new();
    for buffer in document.buffers() {
        let data = match buffer.source() {
            gltf::buffer::Source::Bin => document
                .blob
                .clone()
                .ok_or_else(|| MeshError::decode(path, "the binary chunk is missing"))?,
            gltf::buffer::Source::Uri(uri) if uri.starts_with("data:") => {
                return Err(MeshError::decode(
                    path,
                    "buffers embedded as data: URIs are not supported (use .glb or a .bin file)",
                ))
            }
            gltf::buffer::Source::Uri(uri) => {
                let file = path.parent().unwrap_or(Path::new(".")).join(uri);
                std::fs::read(&file).map_err(|e| MeshError::open(&file, e))?
            }
        };
        if data.len() < buffer.length() {
            return Err(MeshError::decode(
                path,
                format!(
                    "buffer {} has {} bytes, {} declared",
                    buffer.index(),
                    data.len(),
                    buffer.length()
                ),
            ));
        }
        buffers.push(data);
    }
    let mut raw = RawMesh::default();
    let mut all_normals = true;
    let scene = document
        .default_scene()
        .or_else(|| document.scenes().next());
    match scene {
        Some(scene) => {
            for node in scene.nodes() {
                visit(
                    &node,
                    Mat4::IDENTITY,
                    &buffers,
                    &mut raw,
                    &mut all_normals,
                    path,
                )?;
            }
        }
        None => {
            for mesh in document.meshes() {
                add_mesh(
                    &mesh,
                    Mat4::IDENTITY,
                    &buffers,
                    &mut raw,
                    &mut all_normals,
                    path,
                )?;
            }
        }
    }
    if !all_normals {
        raw.normals.clear();
    }
    Ok(raw)
}

fn visit(
    node: &gltf::Node<'_>,
    parent: Mat4,
    buffers: &[Vec<u8>],
    raw: &mut RawMesh,
    all_normals: &mut bool,
    path: &Path,
) -> Result<(), MeshError> {
    let world = parent * Mat4::from_cols_array_2d(&node.transform().matrix());
    if let Some(mesh) = node.mesh() {
        add_mesh(&mesh, world, buffers, raw, all_normals, path)?;
    }
    for child in node.children() {
        visit(&child, world, buffers, raw, all_normals, path)?;
    }
    Ok(())
}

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
        if primitive.mode() != gltf::mesh::Mode::Triangles {
            continue;
        }
        let reader = primitive.reader(|b| buffers.get(b.index()).map(Vec::as_slice));
        let Some(positions) = reader.read_positions() else {
            return Err(MeshError::decode(path, "a primitive has no POSITION"));
        };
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
        let indices: Vec<u32> = match reader.read_indices() {
            Some(ix) => ix.into_u32().collect(),
            None => (0..count as u32).collect(),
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
