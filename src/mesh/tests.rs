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

/// The unit square of [`SQUARE`] as a glTF buffer: positions, then u16
/// indices (60 bytes).
fn square_bin() -> Vec<u8> {
    let mut bin = Vec::new();
    for p in SQUARE {
        for c in p {
            bin.extend(c.to_le_bytes());
        }
    }
    for k in [0u16, 1, 2, 0, 2, 3] {
        bin.extend(k.to_le_bytes());
    }
    bin
}

/// The glTF of [`square_bin`] in the buffer `uri`.
fn square_gltf(uri: &str) -> serde_json::Value {
    serde_json::json!({
        "asset": {"version": "2.0"},
        "scene": 0,
        "scenes": [{"nodes": [0]}],
        "nodes": [{"mesh": 0}],
        "meshes": [{"primitives": [{"attributes": {"POSITION": 0}, "indices": 1}]}],
        "buffers": [{"uri": uri, "byteLength": 60}],
        "bufferViews": [
            {"buffer": 0, "byteOffset": 0, "byteLength": 48},
            {"buffer": 0, "byteOffset": 48, "byteLength": 12}
        ],
        "accessors": [
            {"bufferView": 0, "componentType": 5126, "count": 4, "type": "VEC3",
             "min": [0, 0, 0], "max": [1, 1, 0]},
            {"bufferView": 1, "componentType": 5123, "count": 6, "type": "SCALAR"}
        ]
    })
}

/// Standard base64 of `bytes` (RFC 4648), written out here so that the
/// test does not share the loader's decoder.
fn base64(bytes: &[u8]) -> String {
    const ALPHABET: &[u8] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    let mut out = String::new();
    for chunk in bytes.chunks(3) {
        let b = [
            chunk[0],
            *chunk.get(1).unwrap_or(&0),
            *chunk.get(2).unwrap_or(&0),
        ];
        let n = (u32::from(b[0]) << 16) | (u32::from(b[1]) << 8) | u32::from(b[2]);
        for k in 0..4 {
            if k <= chunk.len() {
                out.push(ALPHABET[(n >> (18 - 6 * k) & 63) as usize] as char);
            } else {
                out.push('=');
            }
        }
    }
    out
}

#[test]
fn gltf_buffers_in_data_uris_load() {
    let dir = tempfile::tempdir().unwrap();
    let uri = format!(
        "data:application/octet-stream;base64,{}",
        base64(&square_bin())
    );
    let doc = square_gltf(&uri).to_string();
    let path = write(dir.path(), "data.gltf", doc.as_bytes());
    assert_square(&load(&path).unwrap());
    // A data: URI reads no file.
    assert_eq!(files_read(&path).unwrap(), std::slice::from_ref(&path));
    for (uri, why) in [
        (
            "data:application/octet-stream;base64,AAAA!",
            "not valid base64",
        ),
        ("data:application/octet-stream,AAAA", "not base64"),
        (
            "data:application/octet-stream;base64,AAAA",
            "fewer than its byteLength 60",
        ),
    ] {
        let path = write(
            dir.path(),
            "bad.gltf",
            square_gltf(uri).to_string().as_bytes(),
        );
        let e = load(&path).unwrap_err().to_string();
        assert!(
            e.contains("bad.gltf: buffer 0: ") && e.contains(why),
            "{uri}: {e}"
        );
    }
}

#[test]
fn the_files_a_gltf_reads_are_its_buffer_files() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    write(d, "sp ace.bin", &square_bin());
    let gltf = write(
        d,
        "a.gltf",
        square_gltf("sp%20ace.bin").to_string().as_bytes(),
    );
    assert_eq!(
        files_read(&gltf).unwrap(),
        [gltf.clone(), d.join("sp ace.bin")]
    );
    assert_square(&load(&gltf).unwrap());
    // A GLB file whose JSON names an external buffer: only its first chunk
    // is read to find it.
    let json = square_gltf("sp%20ace.bin").to_string().into_bytes();
    let mut glb = b"glTF".to_vec();
    glb.extend(2u32.to_le_bytes());
    glb.extend((20 + json.len() as u32).to_le_bytes());
    glb.extend((json.len() as u32).to_le_bytes());
    glb.extend(b"JSON");
    glb.extend(&json);
    let glb = write(d, "b.glb", &glb);
    assert_eq!(
        files_read(&glb).unwrap(),
        [glb.clone(), d.join("sp ace.bin")]
    );
    // OBJ and PLY read only themselves (OBJ material libraries are not
    // opened).
    let obj = write(
        d,
        "m.obj",
        b"mtllib m.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n",
    );
    assert_eq!(files_read(&obj).unwrap(), std::slice::from_ref(&obj));
}

#[test]
fn gltf_accessors_are_checked_before_the_crate_reads_them() {
    // Each edit of the square breaks one rule of the module documentation;
    // the words are what the one-line error must say.
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    write(d, "square.bin", &square_bin());
    /// A name, the edit, the words of the error.
    type Edit = (
        &'static str,
        fn(&mut serde_json::Value),
        &'static [&'static str],
    );
    let edits: Vec<Edit> = vec![
        (
            "positions of u16",
            |g| g["accessors"][0]["componentType"] = 5123.into(),
            &["POSITION accessor 0 is VEC3 UNSIGNED_SHORT, expected VEC3 FLOAT"],
        ),
        (
            "normals as VEC2",
            |g| {
                g["meshes"][0]["primitives"][0]["attributes"]["NORMAL"] = 2.into();
                g["accessors"]
                    .as_array_mut()
                    .unwrap()
                    .push(serde_json::json!(
                    {"bufferView": 0, "componentType": 5126, "count": 4, "type": "VEC2"}));
            },
            &["NORMAL accessor 2 is VEC2 FLOAT"],
        ),
        (
            "indices of i16",
            |g| g["accessors"][1]["componentType"] = 5122.into(),
            &["indices accessor 1 is SCALAR SHORT"],
        ),
        (
            "count 0",
            |g| g["accessors"][1]["count"] = 0.into(),
            &["indices accessor 1", "count 0"],
        ),
        (
            "no buffer view",
            |g| {
                g["accessors"][0]
                    .as_object_mut()
                    .unwrap()
                    .remove("bufferView");
            },
            // The crate's validation refuses it (an accessor without a
            // view is sparse or all zeros).
            &["accessors[0].bufferView", "Missing"],
        ),
        (
            "sparse",
            |g| {
                g["accessors"][0]["sparse"] = serde_json::json!({"count": 1,
                    "indices": {"bufferView": 1, "componentType": 5123},
                    "values": {"bufferView": 0}});
            },
            &["POSITION accessor 0", "sparse"],
        ),
        (
            "stride not a multiple of 4",
            |g| g["bufferViews"][0]["byteStride"] = 14.into(),
            &[
                "buffer view 0 has byteStride 14",
                "multiple of the 4-byte component",
            ],
        ),
        (
            // 4 elements of 12 bytes from byte 4: bytes 4..52 of 48.
            "accessor past its view",
            |g| g["accessors"][0]["byteOffset"] = 4.into(),
            &["4 elements from byte 4", "buffer view 0 of 48 bytes"],
        ),
        (
            // A stride of 16: the last element starts at 48, ends at 60.
            "stride past the view",
            |g| g["bufferViews"][0]["byteStride"] = 16.into(),
            &[
                "4 elements from byte 0 (byteStride 16)",
                "buffer view 0 of 48 bytes",
            ],
        ),
        (
            // Bytes 48..62 of a 60-byte buffer.
            "view past its buffer",
            |g| g["bufferViews"][1]["byteLength"] = 14.into(),
            &[
                "buffer view 1 (byteOffset 48, byteLength 14)",
                "buffer 0 (60 bytes)",
            ],
        ),
        // Indices out of range, which the crate's validation reads.
        (
            "POSITION out of range",
            |g| g["meshes"][0]["primitives"][0]["attributes"]["POSITION"] = 9.into(),
            &["mesh 0 primitive 0: an attribute names accessor 9, but there are 2"],
        ),
        (
            "indices out of range",
            |g| g["meshes"][0]["primitives"][0]["indices"] = 9.into(),
            &["indices"],
        ),
        (
            "mesh out of range",
            |g| g["nodes"][0]["mesh"] = 9.into(),
            &["mesh"],
        ),
        (
            "child out of range",
            |g| g["nodes"][0]["children"] = serde_json::json!([9]),
            &["children"],
        ),
        (
            "root out of range",
            |g| g["scenes"][0]["nodes"] = serde_json::json!([9]),
            &["nodes"],
        ),
        (
            "view out of range",
            |g| g["accessors"][0]["bufferView"] = 9.into(),
            &["bufferView"],
        ),
        (
            "buffer out of range",
            |g| g["bufferViews"][0]["buffer"] = 9.into(),
            &["buffer"],
        ),
    ];
    for (name, edit, words) in edits {
        let mut doc = square_gltf("square.bin");
        edit(&mut doc);
        let path = write(d, "edit.gltf", doc.to_string().as_bytes());
        let e = load(&path).expect_err(name).to_string();
        assert!(e.starts_with(path.to_str().unwrap()), "{name}: {e}");
        assert_eq!(e.lines().count(), 1, "{name}: {e}");
        assert!(!e.contains("decoder failed"), "{name}: a panic: {e}");
        for w in words {
            assert!(e.contains(w), "{name}: no {w:?} in {e}");
        }
    }
}

#[test]
fn a_panic_in_a_decoder_is_one_line_and_prints_nothing() {
    // Run again as a child process, where a panic's printing can be seen:
    // the child makes a guarded loader panic, with backtraces asked for.
    const CHILD: &str = "LIGHTPROBE_GUARD_CHILD";
    let name = "mesh::tests::a_panic_in_a_decoder_is_one_line_and_prints_nothing";
    if std::env::var_os(CHILD).is_some() {
        let e = guard::guarded::<()>(Path::new("x.glb"), || panic!("boom\nsecond line"));
        eprintln!("RESULT {}", e.unwrap_err());
        return;
    }
    let child = std::process::Command::new(std::env::current_exe().unwrap())
        .args([name, "--exact", "--nocapture", "--test-threads=1"])
        .env(CHILD, "1")
        .env("RUST_BACKTRACE", "1")
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&child.stderr);
    assert!(child.status.success(), "{stderr}");
    assert!(!stderr.contains("panicked"), "{stderr}");
    assert!(!stderr.contains("backtrace"), "{stderr}");
    let result: Vec<&str> = stderr
        .lines()
        .filter(|l| l.starts_with("RESULT "))
        .collect();
    assert_eq!(result.len(), 1, "{stderr}");
    assert!(
        result[0].starts_with("RESULT x.glb: not a valid mesh: the decoder failed")
            && result[0].contains("boom second line"),
        "{stderr}"
    );
}
