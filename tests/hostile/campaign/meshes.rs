//! The campaign's mesh formats, each through `render`: the bundled bunny as
//! OBJ and as ASCII and binary PLY, suzanne as GLB and as `.gltf` beside
//! its `.bin`.

use super::*;
use super::{run_bounded, Bounds, Ran};
use crate::common::Rng;
use lightprobe::envmap::{EnvMap, Grid};
use lightprobe::io::{write_map, WriteOptions};
use serde_json::{json, Value};
use std::ffi::OsString;
use std::path::{Path, PathBuf};

// ---------------------------------------------------------------------------
// Meshes through `render`.

/// Constant maps and a small background to render the mutants over,
/// outside the mutants' folder.
struct Scene {
    _dir: tempfile::TempDir,
    irr: PathBuf,
    refl: PathBuf,
    bg: PathBuf,
    scratch: PathBuf,
}

impl Scene {
    fn new() -> Scene {
        let dir = crate::common::tempdir();
        let map = EnvMap::constant(Grid::equirect(8), [0.5; 3]);
        let irr = dir.path().join("irr.exr");
        let refl = dir.path().join("refl.exr");
        write_map(&map, &irr, &WriteOptions::default()).unwrap();
        write_map(&map, &refl, &WriteOptions::default()).unwrap();
        let bg = dir.path().join("bg.png");
        let grey = [90u8; 8 * 6 * 3];
        image::save_buffer(&bg, &grey, 8, 6, image::ExtendedColorType::Rgb8).unwrap();
        let scratch = dir.path().join("scratch");
        std::fs::create_dir(&scratch).unwrap();
        Scene {
            irr,
            refl,
            bg,
            scratch,
            _dir: dir,
        }
    }

    /// `render` on `dir/mesh`, into `dir/out.png` (so that a buffer URI
    /// may name the output), with every stage on at its cheapest.
    fn render(&self, dir: &Path, mesh: &str) -> Ran {
        let args: Vec<OsString> = vec![
            "--mesh".into(),
            dir.join(mesh).into(),
            "--irradiance".into(),
            self.irr.clone().into(),
            "--reflection".into(),
            self.refl.clone().into(),
            "--background".into(),
            self.bg.clone().into(),
            "-o".into(),
            dir.join("out.png").into(),
            "--fit".into(),
            "--samples".into(),
            "1".into(),
            "--ao-rays".into(),
            "4".into(),
            "--shadow-samples".into(),
            "4".into(),
            "--quiet".into(),
        ];
        let bounds = Bounds {
            address_space_kib: ADDRESS_SPACE_KIB,
            timeout: TIMEOUT,
        };
        run_bounded(RENDER, &args, &self.scratch, &bounds)
    }
}

fn mesh_format(
    name: &'static str,
    seed: u64,
    base: Files,
    mutate: impl Fn(&mut Rng, &Files) -> (String, Files) + 'static,
) -> Format {
    let scene = Scene::new();
    let mesh = base[0].0.clone();
    Format {
        name,
        seed,
        base,
        mutate: Box::new(mutate),
        run: Box::new(move |dir| scene.render(dir, &mesh)),
    }
}

/// The bunny's vertices and triangles (1-based indices as in the OBJ).
fn bunny() -> (Vec<[f32; 3]>, Vec<[u32; 3]>) {
    let text = std::fs::read_to_string(in_repo("samples/bunny.obj")).unwrap();
    let (mut v, mut f) = (Vec::new(), Vec::new());
    for line in text.lines() {
        let mut it = line.split_whitespace();
        match it.next() {
            Some("v") => v.push([0; 3].map(|_| it.next().unwrap().parse().unwrap())),
            Some("f") => f.push([0; 3].map(|_| it.next().unwrap().parse().unwrap())),
            _ => {}
        }
    }
    (v, f)
}

/// The bunny as a PLY of `format`, and the length of its header.
fn bunny_ply(format: &str) -> (Vec<u8>, usize) {
    let (v, f) = bunny();
    let header = format!(
        "ply\nformat {format} 1.0\ncomment the bunny of samples/bunny.obj\n\
         element vertex {}\nproperty float x\nproperty float y\nproperty float z\n\
         element face {}\nproperty list uchar int vertex_indices\nend_header\n",
        v.len(),
        f.len()
    );
    let mut bytes = header.clone().into_bytes();
    for p in &v {
        if format == "ascii" {
            bytes.extend(format!("{} {} {}\n", p[0], p[1], p[2]).bytes());
        } else {
            p.iter().for_each(|c| bytes.extend(c.to_le_bytes()));
        }
    }
    for t in &f {
        let t = t.map(|i| i - 1);
        if format == "ascii" {
            bytes.extend(format!("3 {} {} {}\n", t[0], t[1], t[2]).bytes());
        } else {
            bytes.push(3);
            t.iter().for_each(|i| bytes.extend(i.to_le_bytes()));
        }
    }
    (bytes, header.len())
}

#[test]
fn obj_mutants_render_or_fail_in_one_line() {
    let bytes = std::fs::read(in_repo("samples/bunny.obj")).unwrap();
    let base = vec![("mesh.obj".to_string(), bytes)];
    sweep(mesh_format("obj", 0x6f62_6a21, base, |rng, base| {
        let b = file(base, "mesh.obj");
        let (what, v) = if rng.below(2) == 0 {
            byte_edit(rng, b, b.len())
        } else {
            number_edit(rng, b, b.len(), 0)
        };
        (what, vec![("mesh.obj".to_string(), v)])
    }));
}

#[test]
fn ascii_ply_mutants_render_or_fail_in_one_line() {
    let (bytes, header) = bunny_ply("ascii");
    let base = vec![("mesh.ply".to_string(), bytes)];
    sweep(mesh_format(
        "ply-ascii",
        0x706c_7961,
        base,
        move |rng, base| {
            let b = file(base, "mesh.ply");
            let (what, v) = if rng.below(2) == 0 {
                byte_edit(rng, b, header)
            } else {
                number_edit(rng, b, b.len(), header)
            };
            (what, vec![("mesh.ply".to_string(), v)])
        },
    ));
}

#[test]
fn binary_ply_mutants_render_or_fail_in_one_line() {
    let (bytes, header) = bunny_ply("binary_little_endian");
    let base = vec![("mesh.ply".to_string(), bytes)];
    sweep(mesh_format(
        "ply-binary",
        0x706c_7962,
        base,
        move |rng, base| {
            let b = file(base, "mesh.ply");
            let (what, v) = if rng.below(3) == 0 {
                number_edit(rng, b, header, header)
            } else {
                // Past the header, binary fields: favour the first
                // vertices and faces as much as the header.
                byte_edit(rng, b, header + 64)
            };
            (what, vec![("mesh.ply".to_string(), v)])
        },
    ));
}

/// The JSON and the binary chunk of a GLB.
fn glb_parts(glb: &[u8]) -> (Value, Vec<u8>) {
    let word = |at: usize| u32::from_le_bytes(glb[at..at + 4].try_into().unwrap()) as usize;
    let json_len = word(12);
    let doc = serde_json::from_slice(&glb[20..20 + json_len]).unwrap();
    let bin_at = 20 + json_len;
    let bin_len = word(bin_at);
    (doc, glb[bin_at + 8..bin_at + 8 + bin_len].to_vec())
}

/// A GLB of `doc` and `bin`, with every length right (chunks padded to 4
/// bytes, JSON with spaces, as the specification says).
fn glb_of(doc: &Value, bin: &[u8]) -> Vec<u8> {
    let mut json = serde_json::to_vec(doc).unwrap();
    json.resize(json.len().div_ceil(4) * 4, b' ');
    let mut bin = bin.to_vec();
    bin.resize(bin.len().div_ceil(4) * 4, 0);
    let total = 12 + 8 + json.len() + 8 + bin.len();
    let mut out = Vec::with_capacity(total);
    out.extend(b"glTF");
    out.extend(2u32.to_le_bytes());
    out.extend((total as u32).to_le_bytes());
    out.extend((json.len() as u32).to_le_bytes());
    out.extend(b"JSON");
    out.extend(json);
    out.extend((bin.len() as u32).to_le_bytes());
    out.extend(b"BIN\0");
    out.extend(bin);
    out
}

/// Names a glTF URI may hold: empty, absolute, a device, outside the
/// folder, percent-encoded wrongly, the mesh itself, the render's output
/// (an input that is also the output: exit 2), data URIs.
const GLTF_URIS: &[&str] = &[
    "",
    "/dev/zero",
    "file:///dev/zero",
    "../suzanne.bin",
    "%2e%2e/suzanne.bin",
    "sp%2gace.bin",
    "suzanne%2ebin",
    "missing.bin",
    "mesh.gltf",
    "out.png",
    "suzanne.bin",
    "data:application/octet-stream;base64,AAAA",
    "data:,",
    "x",
];

#[test]
fn glb_mutants_render_or_fail_in_one_line() {
    let glb = std::fs::read(in_repo("tests/data/suzanne.glb")).unwrap();
    let (doc, bin) = glb_parts(&glb);
    let json_end = 20 + u32::from_le_bytes(glb[12..16].try_into().unwrap()) as usize;
    let base = vec![("mesh.glb".to_string(), glb)];
    sweep(mesh_format("glb", 0x676c_6221, base, move |rng, base| {
        let (what, v) = if rng.below(5) < 2 {
            // A GLB's buffer has no URI; a fifth of the JSON edits give it one.
            let mut doc = doc.clone();
            let uri = (rng.below(5) == 0).then(|| *pick(rng, GLTF_URIS));
            if let Some(uri) = uri {
                doc["buffers"][0]["uri"] = json!(uri);
            }
            let (what, doc) = json_edit(rng, &doc, GLTF_URIS);
            let what = match uri {
                Some(uri) => format!("buffers[0].uri {uri:?}, {what}"),
                None => what,
            };
            (format!("JSON: {what}"), glb_of(&doc, &bin))
        } else {
            // The headers, the JSON chunk and the binary chunk's header.
            byte_edit(rng, file(base, "mesh.glb"), json_end + 8)
        };
        (what, vec![("mesh.glb".to_string(), v)])
    }));
}

#[test]
fn gltf_mutants_render_or_fail_in_one_line() {
    let (mut doc, bin) = glb_parts(&std::fs::read(in_repo("tests/data/suzanne.glb")).unwrap());
    doc["buffers"][0]["uri"] = json!("suzanne.bin");
    let base = vec![
        (
            "mesh.gltf".to_string(),
            serde_json::to_vec_pretty(&doc).unwrap(),
        ),
        ("suzanne.bin".to_string(), bin),
    ];
    sweep(mesh_format(
        "gltf",
        0x676c_7466,
        base,
        move |rng, base| match rng.below(20) {
            0..=11 => {
                let (what, doc) = json_edit(rng, &doc, GLTF_URIS);
                let text = serde_json::to_vec_pretty(&doc).unwrap();
                (
                    format!("JSON: {what}"),
                    vec![("mesh.gltf".to_string(), text)],
                )
            }
            12..=16 => {
                let b = file(base, "mesh.gltf");
                let (what, v) = if rng.below(2) == 0 {
                    byte_edit(rng, b, b.len())
                } else {
                    number_edit(rng, b, b.len(), 0)
                };
                (
                    format!("mesh.gltf: {what}"),
                    vec![("mesh.gltf".to_string(), v)],
                )
            }
            _ => {
                let (what, v) = byte_edit(rng, file(base, "suzanne.bin"), 0);
                (
                    format!("suzanne.bin: {what}"),
                    vec![("suzanne.bin".to_string(), v)],
                )
            }
        },
    ));
}
