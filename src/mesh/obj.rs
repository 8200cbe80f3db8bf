//! Wavefront OBJ through `tobj`: every object of the file in one mesh,
//! polygons triangulated by tobj, one index per corner (`single_index`).
//!
//! tobj reads from [`ObjLines`], which stops a line past
//! [`MAX_LINE_BYTES`] and counts `v` and `f` lines against
//! [`MAX_VERTICES`] and [`MAX_TRIANGLES`] as they stream by, so memory
//! stays bounded whatever the file. Material libraries (`mtllib`) are
//! never opened: materials are not used, and a library may name a FIFO,
//! a device or a file outside the folder.

use super::lines::{Breach, ObjLines};
use super::{grouped, MeshError, RawMesh, MAX_LINE_BYTES, MAX_TRIANGLES, MAX_VERTICES};
use glam::Vec3;
use std::io::BufReader;
use std::path::Path;

pub(crate) fn read(path: &Path) -> Result<RawMesh, MeshError> {
    let options = tobj::LoadOptions {
        triangulate: true,
        single_index: true,
        ignore_points: true,
        ignore_lines: true,
    };
    let file = super::open_mesh(path)?;
    let mut reader = BufReader::new(ObjLines::new(
        file,
        MAX_LINE_BYTES,
        MAX_VERTICES,
        MAX_TRIANGLES,
    ));
    let loaded = tobj::load_obj_buf(&mut reader, &options, |_| {
        Ok((Vec::new(), Default::default()))
    });
    if let Some(breach) = reader.get_ref().breach {
        return Err(MeshError::limit(
            path,
            match breach {
                Breach::LongLine(n) => format!(
                    "line {} is longer than {} bytes",
                    grouped(n),
                    grouped(MAX_LINE_BYTES)
                ),
                Breach::Vertices => format!(
                    "more than {} vertices (the most a mesh may have)",
                    grouped(MAX_VERTICES)
                ),
                Breach::Faces => format!(
                    "more than {} faces (the most a mesh may have)",
                    grouped(MAX_TRIANGLES)
                ),
            },
        ));
    }
    let (models, _materials) = loaded.map_err(|e| MeshError::decode(path, e.to_string()))?;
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
