//! Loading each format, and every mesh of the shared data set.

use super::*;
use std::path::PathBuf;

fn write(dir: &Path, name: &str, bytes: &[u8]) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, bytes).unwrap();
    p
}

/// A unit square in z = 0 as two triangles, counter-clockwise from +Z.
const SQUARE: [[f32; 3]; 4] = [
    [0.0, 0.0, 0.0],
    [1.0, 0.0, 0.0],
    [1.0, 1.0, 0.0],
    [0.0, 1.0, 0.0],
];

fn assert_square(m: &Mesh) {
    assert_eq!(m.positions.len(), 4, "{m:?}");
    assert_eq!(m.triangles.len(), 2);
    for n in &m.normals {
        assert!((*n - Vec3::Z).length() < 1e-6, "{n:?}");
    }
}

#[test]
fn obj_ply_and_gltf_give_the_same_square() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    // OBJ, a quad (split into a fan).
    let obj = "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nf 1 2 3 4\n";
    assert_square(&load(&write(d, "a.obj", obj.as_bytes())).unwrap());
    // ASCII PLY, a quad.
    let header = |format: &str| {
        format!(
            "ply\nformat {format} 1.0\nelement vertex 4\nproperty float x\nproperty float y\n\
             property float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n"
        )
    };
    let ascii = header("ascii") + "0 0 0\n1 0 0\n1 1 0\n0 1 0\n4 0 1 2 3\n";
    assert_square(&load(&write(d, "a.ply", ascii.as_bytes())).unwrap());
    // Binary PLY, both byte orders.
    for (format, le) in [("binary_little_endian", true), ("binary_big_endian", false)] {
        let mut bytes = header(format).into_bytes();
        let f = |v: f32| if le { v.to_le_bytes() } else { v.to_be_bytes() };
        let i = |v: i32| if le { v.to_le_bytes() } else { v.to_be_bytes() };
        for p in SQUARE {
            for c in p {
                bytes.extend(f(c));
            }
        }
        bytes.push(4);
        for k in 0..4 {
            bytes.extend(i(k));
        }
        assert_square(&load(&write(d, &format!("{format}.ply"), &bytes)).unwrap());
    }
    // glTF with a .bin buffer beside it: positions then u16 indices.
    let mut bin = Vec::new();
    for p in SQUARE {
        for c in p {
            bin.extend(c.to_le_bytes());
        }
    }
    for k in [0u16, 1, 2, 0, 2, 3] {
        bin.extend(k.to_le_bytes());
    }
    write(d, "square.bin", &bin);
    let gltf = r#"{"asset":{"version":"2.0"},"scene":0,"scenes":[{"nodes":[0]}],
      "nodes":[{"mesh":0}],
      "meshes":[{"primitives":[{"attributes":{"POSITION":0},"indices":1}]}],
      "buffers":[{"uri":"square.bin","byteLength":60}],
      "bufferViews":[{"buffer":0,"byteOffset":0,"byteLength":48},
                     {"buffer":0,"byteOffset":48,"byteLength":12}],
      "accessors":[{"bufferView":0,"componentType":5126,"count":4,"type":"VEC3",
                    "min":[0,0,0],"max":[1,1,0]},
                   {"bufferView":1,"componentType":5123,"count":6,"type":"SCALAR"}]}"#;
    assert_square(&load(&write(d, "square.gltf", gltf.as_bytes())).unwrap());
}

#[test]
fn file_normals_are_kept_and_missing_ones_are_smooth_over_welded_seams() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    // Normals given (tilted on purpose): they are used, normalised.
    let obj = "v 0 0 0\nv 1 0 0\nv 0 1 0\nvn 0 2 0\nf 1//1 2//1 3//1\n";
    let m = load(&write(d, "n.obj", obj.as_bytes())).unwrap();
    assert!(m.normals.iter().all(|n| (*n - Vec3::Y).length() < 1e-6));
    // Two faces of a roof meeting at a ridge, stored unwelded (each face
    // has its own copy of the ridge): after welding the ridge vertices are
    // shared and their normal is the mean of the faces', +Y on paper.
    let obj = "v -1 0 0\nv 0 1 0\nv 0 1 1\nv 0 1 0\nv 1 0 0\nv 0 1 1\n\
               f 1 3 2\nf 4 6 5\n";
    let m = load(&write(d, "roof.obj", obj.as_bytes())).unwrap();
    assert_eq!(m.positions.len(), 4);
    let ridge = m
        .positions
        .iter()
        .position(|p| *p == Vec3::new(0.0, 1.0, 0.0))
        .unwrap();
    assert!(
        (m.normals[ridge] - Vec3::Y).length() < 1e-6,
        "{:?}",
        m.normals[ridge]
    );
}

#[test]
fn every_shared_mesh_loads() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/data/meshes");
    if !dir.is_dir() {
        println!("skipped: ../shared/data absent");
        return;
    }
    for (name, triangles) in [
        ("bunny_npm.obj", 3674),
        ("teapot_npm.obj", 0),
        ("suzanne_pmndrs.obj", 0),
        ("suzanne_pmndrs.glb", 0),
        ("dragon_vrip_res4.ply", 11102),
        ("dragon_vrip_res3.ply", 47794),
        ("dragon_vrip_res2_bin.ply", 202520),
    ] {
        let m = load(&dir.join(name)).unwrap_or_else(|e| panic!("{e}"));
        if triangles > 0 {
            assert_eq!(m.triangles.len(), triangles, "{name}");
        }
        assert!(
            m.normals.iter().all(|n| (n.length() - 1.0).abs() < 1e-4),
            "{name}"
        );
    }
    // The teapot's patches are not welded in the file: welding joins the
    // seams, so there are fewer vertices than the file's 792.
    let teapot = load(&dir.join("teapot_npm.obj")).unwrap();
    assert!(teapot.positions.len() < 792, "{}", teapot.positions.len());
}

#[test]
fn the_bundled_glb_loads_with_its_own_normals() {
    // tests/data/suzanne.glb (pmndrs' Suzanne, CC0): 14 842 triangles
    // (the shared data's MANIFEST), with normals in the file, which are
    // kept: unit length and, on this closed-ish head, facing away from
    // the centre of its bounding box for most vertices.
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/suzanne.glb");
    let m = load(&path).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(m.triangles.len(), 14842);
    assert!(m.normals.iter().all(|n| (n.length() - 1.0).abs() < 1e-4));
    let (lo, hi) = m.positions.iter().fold(
        (Vec3::splat(f32::MAX), Vec3::splat(f32::MIN)),
        |(lo, hi), p| (lo.min(*p), hi.max(*p)),
    );
    let centre = (lo + hi) / 2.0;
    let outward = m
        .positions
        .iter()
        .zip(&m.normals)
        .filter(|(p, n)| (**p - centre).dot(**n) > 0.0)
        .count();
    assert!(
        outward * 10 > m.positions.len() * 7,
        "{outward} of {}",
        m.positions.len()
    );
}
