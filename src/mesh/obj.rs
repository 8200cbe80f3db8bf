//! Wavefront OBJ through `tobj`: every object of the file in one mesh,
//! polygons triangulated by tobj, one index per corner (`single_index`).

use super::{MeshError, RawMesh};
use glam::Vec3;
use std::path::Path;

pub(crate) fn read(path: &Path) -> Result<RawMesh, MeshError> {
    let options = tobj::LoadOptions {
        triangulate: true,
        single_index: true,
        ignore_points: true,
        ignore_lines: true,
    };
    // tobj reports an unopenable file as a bare "open file failed": ask the
    // file system first, for its reason.
    std::fs::File::open(path).map_err(|e| MeshError::open(path, e))?;
    // Materials are not used: a missing .mtl must not fail the mesh.
    let (models, _materials) =
        tobj::load_obj(path, &options).map_err(|e| MeshError::decode(path, e.to_string()))?;
    let mut raw = RawMesh::default();
    let mut all_have_normals = true;
    for model in &models {
        let m = &model.mesh;
        let base = raw.positions.len() as u32;
        let count = m.positions.len() / 3;
        raw.positions.extend(
            m.positions
                .chunks_exact(3)
                .map(|p| Vec3::new(p[0], p[1], p[2])),
        );
        if m.normals.len() == 3 * count {
            raw.normals.extend(
                m.normals
                    .chunks_exact(3)
                    .map(|n| Vec3::new(n[0], n[1], n[2])),
            );
        } else {
            all_have_normals = false;
        }
        for tri in m.indices.chunks_exact(3) {
            raw.triangles
                .push([base + tri[0], base + tri[1], base + tri[2]]);
        }
    }
    if !all_have_normals {
        raw.normals.clear();
    }
    Ok(raw)
}
