//! Stanford PLY, ASCII and binary (either byte order), through
//! `ply-rs-bw`: the `vertex` element's `x, y, z` (and `nx, ny, nz` when
//! present), the `face` element's `vertex_indices` (or `vertex_index`)
//! lists, split into fans. Other elements are read and ignored.

use super::{MeshError, RawMesh};
use glam::Vec3;
use ply_rs_bw::parser::Parser;
use ply_rs_bw::ply::{DefaultElement, Property, PropertyAccess};
use std::io::BufReader;
use std::path::Path;

/// One `vertex` element.
#[derive(Default)]
struct Vertex {
    p: [f32; 3],
    n: [f32; 3],
    has_normal: [bool; 3],
}

/// One `face` element.
#[derive(Default)]
struct Face {
    corners: Vec<i64>,
}

fn scalar(p: &Property) -> Option<f64> {
    Some(match *p {
        Property::Char(v) => v.into(),
        Property::UChar(v) => v.into(),
        Property::Short(v) => v.into(),
        Property::UShort(v) => v.into(),
        Property::Int(v) => v.into(),
        Property::UInt(v) => v.into(),
        Property::Float(v) => v.into(),
        Property::Double(v) => v,
        _ => return None,
    })
}

impl PropertyAccess for Vertex {
    fn new() -> Self {
        Vertex::default()
    }
    fn set_property(&mut self, key: &str, property: Property) {
        let Some(v) = scalar(&property) else { return };
        match key {
            "x" => self.p[0] = v as f32,
            "y" => self.p[1] = v as f32,
            "z" => self.p[2] = v as f32,
            "nx" => (self.n[0], self.has_normal[0]) = (v as f32, true),
            "ny" => (self.n[1], self.has_normal[1]) = (v as f32, true),
            "nz" => (self.n[2], self.has_normal[2]) = (v as f32, true),
            _ => {}
        }
    }
}

impl PropertyAccess for Face {
    fn new() -> Self {
        Face::default()
    }
    fn set_property(&mut self, key: &str, property: Property) {
        if key != "vertex_indices" && key != "vertex_index" {
            return;
        }
        self.corners = match property {
            Property::ListChar(v) => v.into_iter().map(i64::from).collect(),
            Property::ListUChar(v) => v.into_iter().map(i64::from).collect(),
            Property::ListShort(v) => v.into_iter().map(i64::from).collect(),
            Property::ListUShort(v) => v.into_iter().map(i64::from).collect(),
            Property::ListInt(v) => v.into_iter().map(i64::from).collect(),
            Property::ListUInt(v) => v.into_iter().map(i64::from).collect(),
            _ => return,
        };
    }
}

pub(crate) fn read(path: &Path) -> Result<RawMesh, MeshError> {
    let file = std::fs::File::open(path).map_err(|e| MeshError::open(path, e))?;
    let mut reader = BufReader::new(file);
    let decode = |e: std::io::Error| match e.kind() {
        std::io::ErrorKind::UnexpectedEof => MeshError::decode(path, "the file ends early"),
        _ => MeshError::decode(path, e.to_string()),
    };
    let vertex_parser = Parser::<Vertex>::new();
    let face_parser = Parser::<Face>::new();
    let other_parser = Parser::<DefaultElement>::new();
    let header = vertex_parser.read_header(&mut reader).map_err(decode)?;
    let mut raw = RawMesh::default();
    let mut vertices_seen = false;
    let mut all_normals = true;
    let limit = u32::MAX as i64;
    for element in header.elements.values() {
        match element.name.as_str() {
            "vertex" => {
                let vs = vertex_parser
                    .read_payload_for_element(&mut reader, element, &header)
                    .map_err(decode)?;
                vertices_seen = true;
                all_normals = vs.iter().all(|v| v.has_normal == [true; 3]);
                raw.positions = vs.iter().map(|v| Vec3::from_array(v.p)).collect();
                if all_normals {
                    raw.normals = vs.iter().map(|v| Vec3::from_array(v.n)).collect();
                }
            }
            "face" => {
                let faces = face_parser
                    .read_payload_for_element(&mut reader, element, &header)
                    .map_err(decode)?;
                let mut corners = Vec::new();
                for (f, face) in faces.iter().enumerate() {
                    corners.clear();
                    for &c in &face.corners {
                        if !(0..limit).contains(&c) {
                            return Err(MeshError::invalid(
                                path,
                                format!("face {f} has index {c}, not a vertex"),
                            ));
                        }
                        corners.push(c as u32);
                    }
                    raw.push_polygon(&corners);
                }
            }
            _ => {
                other_parser
                    .read_payload_for_element(&mut reader, element, &header)
                    .map_err(decode)?;
            }
        }
    }
    if !vertices_seen {
        return Err(MeshError::decode(path, "no vertex element"));
    }
    if !all_normals {
        raw.normals.clear();
    }
    Ok(raw)
}
