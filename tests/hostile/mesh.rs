//! Hostile meshes (issue 21): glTF node graphs, accessors and buffers, PLY
//! syntax and truncation, OBJ material libraries, special files. Each input
//! is run through the real `render` binary, as a user would, under a
//! memory limit and a timeout, and must give exit 1 and one line on stderr
//! that names the file (or, where the input is legal, render).

use super::{run_bounded, Bounds};
use crate::common::RENDER;
use lightprobe::envmap::{EnvMap, Grid};
use lightprobe::io::{write_map, WriteOptions};
use serde_json::{json, Value};
use std::ffi::OsString;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Duration;

/// The address space a run may use. A render of these tiny scenes needs a
/// few hundred MiB of it (mostly thread stacks and allocator arenas); a
/// reader that follows `/dev/zero` or multiplies a mesh by instancing hits
/// the limit within a second and aborts instead of eating the machine.
const ADDRESS_SPACE_KIB: u64 = 1 << 20;

/// Longer than any of these runs takes on a loaded machine; a reader that
/// blocks on a FIFO is killed here.
const TIMEOUT: Duration = Duration::from_secs(30);

/// A scene to render the hostile meshes in: constant maps, a small
/// background, an output path.
struct Scene {
    dir: tempfile::TempDir,
    irr: PathBuf,
    refl: PathBuf,
    bg: PathBuf,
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
        image::save_buffer(
            &bg,
            &[90u8; 8 * 6 * 3],
            8,
            6,
            image::ExtendedColorType::Rgb8,
        )
        .unwrap();
        Scene { dir, irr, refl, bg }
    }

    fn path(&self) -> &Path {
        self.dir.path()
    }

    /// Writes `bytes` to `name` in the scene's folder (creating folders).
    fn write(&self, name: &str, bytes: impl AsRef<[u8]>) -> PathBuf {
        let p = self.path().join(name);
        std::fs::create_dir_all(p.parent().unwrap()).unwrap();
        std::fs::write(&p, bytes).unwrap();
        p
    }

    /// Runs `render` on `mesh` under the memory limit and the timeout.
    fn render(&self, mesh: &Path) -> Run {
        let out = self.path().join("out.png");
        let _ = std::fs::remove_file(&out);
        self.render_to(mesh, &out, &[])
    }

    /// Runs `render` on `mesh` into `out`, with `extra` flags, under the
    /// memory limit and the timeout, with backtraces asked for (so that
    /// a panic would show one).
    fn render_to(&self, mesh: &Path, out: &Path, extra: &[&std::ffi::OsStr]) -> Run {
        let mut args: Vec<OsString> = vec!["--mesh".into(), mesh.into()];
        for (flag, path) in [
            ("--irradiance", &self.irr),
            ("--reflection", &self.refl),
            ("--background", &self.bg),
        ] {
            args.extend([flag.into(), path.into()]);
        }
        args.extend(["-o".into(), out.into()]);
        for a in [
            "--fit",
            "--samples",
            "1",
            "--ao",
            "off",
            "--shadow",
            "off",
            "--quiet",
        ] {
            args.push(a.into());
        }
        args.extend(extra.iter().map(|&a| a.to_owned()));
        let scratch = crate::common::tempdir();
        let bounds = Bounds {
            address_space_kib: ADDRESS_SPACE_KIB,
            timeout: TIMEOUT,
        };
        let ran = run_bounded(RENDER, &args, scratch.path(), &bounds);
        Run {
            mesh: mesh.display().to_string(),
            code: ran.code,
            timed_out: ran.timed_out,
            stderr: ran.stderr,
            wrote: out.exists(),
        }
    }
}

/// How a run ended.
struct Run {
    mesh: String,
    code: Option<i32>,
    timed_out: bool,
    stderr: String,
    wrote: bool,
}

impl Run {
    /// Exit 1, one `error: ` line naming the mesh file and containing each
    /// of `words`, no panic, no output.
    fn refused(&self, words: &[&str]) -> &Run {
        let ctx = format!("{}: {:?}", self.mesh, self.stderr);
        assert!(!self.timed_out, "timed out: {ctx}");
        assert!(!self.stderr.contains("panicked"), "{ctx}");
        assert_eq!(self.code, Some(1), "{ctx}");
        assert_eq!(self.stderr.lines().count(), 1, "not one line: {ctx}");
        let name = Path::new(&self.mesh).file_name().unwrap().to_str().unwrap();
        assert!(
            self.stderr.starts_with("error: ") && self.stderr.contains(name),
            "does not name {name}: {ctx}"
        );
        for w in words {
            assert!(self.stderr.contains(w), "no {w:?}: {ctx}");
        }
        assert!(!self.wrote, "an output was written: {ctx}");
        self
    }

    /// Exit 0 and an output.
    fn rendered(&self) {
        assert!(!self.timed_out, "timed out: {}", self.mesh);
        assert_eq!(self.code, Some(0), "{}: {:?}", self.mesh, self.stderr);
        assert!(self.wrote, "{}", self.mesh);
    }
}

/// A unit square as four float VEC3 positions (48 bytes), then its two
/// triangles as u16 indices (12 bytes).
fn square_bin() -> Vec<u8> {
    let mut bin = Vec::new();
    for p in [[0f32, 0., 0.], [1., 0., 0.], [1., 1., 0.], [0., 1., 0.]] {
        for c in p {
            bin.extend(c.to_le_bytes());
        }
    }
    for k in [0u16, 1, 2, 0, 2, 3] {
        bin.extend(k.to_le_bytes());
    }
    bin
}

/// The glTF of [`square_bin`] in the buffer file `uri`: one scene, one
/// node, one mesh. Tests edit it into the hostile form.
fn square_gltf(uri: &str) -> Value {
    json!({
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

/// Writes `square.bin` and `name` (the glTF `doc`) into the scene.
fn write_gltf(scene: &Scene, name: &str, doc: &Value) -> PathBuf {
    scene.write("square.bin", square_bin());
    scene.write(name, doc.to_string())
}

fn mkfifo(path: &Path) {
    let status = Command::new("mkfifo").arg(path).status().unwrap();
    assert!(status.success());
}

#[test]
fn the_square_renders_as_the_baseline_of_the_gltf_cases() {
    let scene = Scene::new();
    scene
        .render(&write_gltf(&scene, "mesh.gltf", &square_gltf("square.bin")))
        .rendered();
}

#[test]
fn a_gltf_node_that_lists_itself_as_a_child_is_refused() {
    let scene = Scene::new();
    let mut doc = square_gltf("square.bin");
    doc["nodes"] = json!([{"mesh": 0, "children": [0]}]);
    scene
        .render(&write_gltf(&scene, "mesh.gltf", &doc))
        .refused(&["node 0", "lists itself as a child"]);
}

#[test]
fn a_gltf_node_cycle_is_refused() {
    let scene = Scene::new();
    let mut doc = square_gltf("square.bin");
    doc["nodes"] = json!([{"children": [1]}, {"mesh": 0, "children": [0]}]);
    scene
        .render(&write_gltf(&scene, "mesh.gltf", &doc))
        .refused(&["node 0", "cycle", "node 1"]);
}

#[test]
fn a_gltf_node_reached_twice_is_refused() {
    let scene = Scene::new();
    let mut doc = square_gltf("square.bin");
    // Node 2 has two parents; then node 0 is both a scene root and a child.
    doc["scenes"] = json!([{"nodes": [0, 1]}]);
    doc["nodes"] = json!([{"children": [2]}, {"children": [2]}, {"mesh": 0}]);
    scene
        .render(&write_gltf(&scene, "mesh.gltf", &doc))
        .refused(&["node 2", "child of both node 0 and node 1"]);
    doc["nodes"] = json!([{"mesh": 0}, {"children": [0]}]);
    scene
        .render(&write_gltf(&scene, "mesh.gltf", &doc))
        .refused(&["node 0", "root of scene 0", "child of node 1"]);
}

/// Nodes `0 -> 1 -> ... -> depth - 1`, the square on the last.
fn chain(depth: usize) -> Value {
    let mut doc = square_gltf("square.bin");
    let mut nodes: Vec<Value> = (1..depth).map(|c| json!({"children": [c]})).collect();
    nodes.push(json!({"mesh": 0}));
    doc["nodes"] = Value::Array(nodes);
    doc
}

#[test]
fn a_gltf_chain_20000_nodes_deep_is_refused_and_1000_renders() {
    let scene = Scene::new();
    scene
        .render(&write_gltf(&scene, "deep.gltf", &chain(20_000)))
        .refused(&["levels deep", "node 1024"]);
    scene
        .render(&write_gltf(&scene, "ok.gltf", &chain(1_000)))
        .rendered();
}

#[test]
fn gltf_indices_on_a_float_vec3_accessor_are_refused_without_a_panic() {
    let scene = Scene::new();
    let mut doc = square_gltf("square.bin");
    doc["meshes"][0]["primitives"][0]["indices"] = json!(0);
    scene
        .render(&write_gltf(&scene, "mesh.gltf", &doc))
        .refused(&["accessor 0", "indices", "VEC3 FLOAT"]);
}

#[test]
fn a_gltf_byte_stride_shorter_than_an_element_is_refused_without_a_panic() {
    let scene = Scene::new();
    let mut doc = square_gltf("square.bin");
    doc["bufferViews"][0]["byteStride"] = json!(4);
    scene
        .render(&write_gltf(&scene, "mesh.gltf", &doc))
        .refused(&["buffer view 0", "byteStride 4", "12 bytes"]);
}

#[test]
fn gltf_buffers_on_special_files_are_refused() {
    let scene = Scene::new();
    let d = scene.path();
    std::os::unix::fs::symlink("/dev/zero", d.join("zero.bin")).unwrap();
    mkfifo(&d.join("pipe.bin"));
    scene
        .render(&write_gltf(&scene, "abs.gltf", &square_gltf("/dev/zero")))
        .refused(&["buffer 0", "absolute"]);
    scene
        .render(&write_gltf(&scene, "zero.gltf", &square_gltf("zero.bin")))
        .refused(&["buffer 0", "zero.bin", "not a regular file"]);
    scene
        .render(&write_gltf(&scene, "pipe.gltf", &square_gltf("pipe.bin")))
        .refused(&["buffer 0", "pipe.bin", "not a regular file"]);
}

#[test]
fn gltf_buffer_uris_outside_the_mesh_folder_are_refused() {
    let scene = Scene::new();
    scene.write("square.bin", square_bin());
    scene.write("inner/x", "");
    let outside = scene.write("sub/up.gltf", square_gltf("../square.bin").to_string());
    scene.render(&outside).refused(&["buffer 0", "outside"]);
    let deeper = square_gltf("../sub/../../square.bin");
    let deeper = scene.write("sub/deeper.gltf", deeper.to_string());
    scene.render(&deeper).refused(&["buffer 0", "outside"]);
    let absolute = square_gltf(scene.path().join("square.bin").to_str().unwrap());
    let absolute = scene.write("sub/abs.gltf", absolute.to_string());
    scene.render(&absolute).refused(&["buffer 0", "absolute"]);
    let file = square_gltf(&format!("file://{}/square.bin", scene.path().display()));
    let file = scene.write("sub/file.gltf", file.to_string());
    scene.render(&file).refused(&["buffer 0", "absolute"]);
    // A path that steps down and back up stays inside: it renders.
    let inside = scene.write("in.gltf", square_gltf("inner/../square.bin").to_string());
    scene.render(&inside).rendered();
}

#[test]
fn percent_encoded_gltf_uris_are_decoded() {
    let scene = Scene::new();
    scene.write("sp ace.bin", square_bin());
    let mesh = scene.write("mesh.gltf", square_gltf("sp%20ace.bin").to_string());
    scene.render(&mesh).rendered();
    let bad = scene.write("bad.gltf", square_gltf("sp%2gace.bin").to_string());
    scene.render(&bad).refused(&["buffer 0", "percent"]);
}

#[test]
fn an_empty_gltf_uri_names_the_mesh_and_the_buffer() {
    let scene = Scene::new();
    let run = scene.render(&write_gltf(&scene, "mesh.gltf", &square_gltf("")));
    run.refused(&["mesh.gltf", "buffer 0", "empty"]);
    assert!(!run.stderr.starts_with("error: :"), "{}", run.stderr);
}

#[test]
fn gltf_instancing_past_the_vertex_limit_is_refused_before_reading() {
    // 2,100 nodes each instancing one mesh of 65,536 vertices: 137.6 M
    // vertices (3.3 GB of positions and normals) from a 0.8 MB buffer,
    // past the loaders' limit of 2^27. Read as it stands it would hit the
    // memory limit of the run.
    let scene = Scene::new();
    let n = 65_536usize;
    let bin: Vec<u8> = (0..n)
        .flat_map(|i| [i as f32, (i % 7) as f32, (i % 3) as f32])
        .flat_map(f32::to_le_bytes)
        .collect();
    scene.write("big.bin", &bin);
    let nodes: Vec<Value> = (0..2_100).map(|_| json!({"mesh": 0})).collect();
    let doc = json!({
        "asset": {"version": "2.0"},
        "scenes": [{"nodes": (0..2_100).collect::<Vec<_>>()}],
        "nodes": nodes,
        "meshes": [{"primitives": [{"attributes": {"POSITION": 0}}]}],
        "buffers": [{"uri": "big.bin", "byteLength": bin.len()}],
        "bufferViews": [{"buffer": 0, "byteLength": bin.len()}],
        "accessors": [{"bufferView": 0, "componentType": 5126, "count": n, "type": "VEC3",
                       "min": [0, 0, 0], "max": [n, 6, 2]}]
    });
    let mesh = scene.write("many.gltf", doc.to_string());
    scene
        .render(&mesh)
        .refused(&["137,625,600 vertices", "134,217,728"]);
}

#[test]
fn an_output_that_names_a_gltf_buffer_is_a_usage_error() {
    // A glTF's buffer files are inputs of the render like the mesh itself:
    // an output that is one of them (by another name: a hard link, or the
    // percent-decoded name of its URI) is refused before anything is
    // written, exit 2, and the buffer keeps its bytes.
    let scene = Scene::new();
    let d = scene.path();
    let mesh = write_gltf(&scene, "mesh.gltf", &square_gltf("square.bin"));
    std::fs::hard_link(d.join("square.bin"), d.join("alias.png")).unwrap();
    let run = scene.render_to(&mesh, &d.join("alias.png"), &[]);
    let ctx = format!("{:?}", run.stderr);
    assert_eq!(run.code, Some(2), "{ctx}");
    assert_eq!(run.stderr.lines().count(), 1, "{ctx}");
    assert!(
        run.stderr.starts_with("error: ")
            && run.stderr.contains("alias.png")
            && run.stderr.contains("square.bin")
            && run.stderr.contains("is also an input"),
        "{ctx}"
    );
    assert_eq!(std::fs::read(d.join("square.bin")).unwrap(), square_bin());

    scene.write("geo data.exr", square_bin());
    let mesh = scene.write("exr.gltf", square_gltf("geo%20data.exr").to_string());
    let out = d.join("out.png");
    let exr = d.join("geo data.exr");
    let run = scene.render_to(&mesh, &out, &["--exr".as_ref(), exr.as_os_str()]);
    let ctx = format!("{:?}", run.stderr);
    assert_eq!(run.code, Some(2), "{ctx}");
    assert!(run.stderr.contains("is also an input"), "{ctx}");
    assert!(!out.exists(), "{ctx}");
    assert_eq!(std::fs::read(&exr).unwrap(), square_bin());
    // The same flags with the buffer elsewhere render: the refusal is the
    // buffer's, not the flags'.
    let run = scene.render_to(
        &mesh,
        &out,
        &["--exr".as_ref(), d.join("x.exr").as_os_str()],
    );
    assert_eq!(run.code, Some(0), "{:?}", run.stderr);
}

/// An ASCII PLY header of `vertices` x, y, z floats and `faces` lists.
fn ply_header(format: &str, vertices: u64, faces: u64) -> String {
    format!(
        "ply\nformat {format} 1.0\ncomment hostile\nelement vertex {vertices}\n\
         property float x\nproperty float y\nproperty float z\nelement face {faces}\n\
         property list uchar int vertex_indices\nend_header\n"
    )
}

#[test]
fn ply_syntax_errors_are_one_line_that_says_where_and_what() {
    let scene = Scene::new();
    // The header is lines 1 to 10; vertex 2 of 3 is on line 12.
    let text = ply_header("ascii", 3, 1) + "0 0 0\n1 abc 0\n0 1 0\n3 0 1 2\n";
    let run = scene.render(&scene.write("mesh.ply", text));
    run.refused(&["line 12", "vertex 2 of 3", "expected a number", "'abc'"]);
    assert!(!run.stderr.contains('{'), "{}", run.stderr);
    // A list shorter than its count.
    let text = ply_header("ascii", 3, 1) + "0 0 0\n1 0 0\n0 1 0\n3 0 1\n";
    scene.render(&scene.write("short.ply", text)).refused(&[
        "line 14",
        "face 1 of 1",
        "ends before",
    ]);
    // A typo in the header.
    let text = ply_header("ascii", 3, 1).replace("property float y", "property flaot y");
    let run = scene.render(&scene.write("header.ply", text + "0 0 0\n"));
    run.refused(&["line 6", "flaot"]);
    assert!(!run.stderr.contains("ParseError"), "{}", run.stderr);
}

#[test]
fn a_truncated_binary_ply_says_in_which_element_it_ends() {
    let scene = Scene::new();
    let mut bytes = ply_header("binary_little_endian", 3, 2_000).into_bytes();
    for v in [0f32, 0., 0., 1., 0., 0., 0., 1., 0.] {
        bytes.extend(v.to_le_bytes());
    }
    let face = |bytes: &mut Vec<u8>| {
        bytes.push(3);
        for i in [0i32, 1, 2] {
            bytes.extend(i.to_le_bytes());
        }
    };
    for _ in 0..1_202 {
        face(&mut bytes);
    }
    // Face 1,203 has its count and one index and a half.
    bytes.extend([3, 0, 0, 0, 0, 1, 0]);
    let run = scene.render(&scene.write("faces.ply", &bytes));
    run.refused(&["the file ends in face 1,203 of 2,000"]);
    assert!(!run.stderr.contains("Error {"), "{}", run.stderr);
    // Cut in the vertices.
    let mut cut = ply_header("binary_big_endian", 3, 1).into_bytes();
    cut.extend([0u8; 20]);
    scene
        .render(&scene.write("vertices.ply", &cut))
        .refused(&["the file ends in vertex 2 of 3"]);
}

#[test]
fn ply_counts_past_the_limits_are_refused_before_reading() {
    let scene = Scene::new();
    let text = ply_header("binary_little_endian", 4_000_000_000, 1);
    scene
        .render(&scene.write("huge.ply", text))
        .refused(&["4,000,000,000 vertices", "134,217,728"]);
    let text = ply_header("ascii", 3, 200_000_000);
    scene
        .render(&scene.write("faces.ply", text))
        .refused(&["200,000,000 faces", "134,217,728"]);
}

#[test]
fn obj_material_libraries_are_never_opened() {
    // Materials are not used: an `mtllib` that names a FIFO (which blocks
    // an open), `/dev/zero` (read until memory runs out) or a malformed
    // library outside the folder (whose `Ka 1 2` panics tobj) changes
    // nothing. The OBJ renders.
    let scene = Scene::new();
    let d = scene.path();
    scene.write("evil.mtl", "newmtl m\nKa 1 2\n");
    std::fs::create_dir(d.join("sub")).unwrap();
    mkfifo(&d.join("sub/pipe.mtl"));
    let tri = "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n";
    for lib in ["pipe.mtl", "/dev/zero", "../evil.mtl"] {
        let obj = scene.write("sub/mesh.obj", format!("mtllib {lib}\nusemtl m\n{tri}"));
        scene.render(&obj).rendered();
    }
}

#[test]
fn special_files_are_refused_as_meshes() {
    let scene = Scene::new();
    let d = scene.path();
    for name in ["zero.obj", "zero.ply", "zero.glb", "zero.gltf"] {
        std::os::unix::fs::symlink("/dev/zero", d.join(name)).unwrap();
        scene
            .render(&d.join(name))
            .refused(&["not a regular file", "character device"]);
    }
    for name in ["pipe.obj", "pipe.ply", "pipe.glb"] {
        mkfifo(&d.join(name));
        scene
            .render(&d.join(name))
            .refused(&["not a regular file", "a pipe"]);
    }
}

/// A sparse file of `header` then zero bytes up to 5 GiB: regular, and
/// instant to make, but longer than any limit and than the memory of a
/// run.
fn five_gib(path: &Path, header: &[u8]) {
    std::fs::write(path, header).unwrap();
    let file = std::fs::OpenOptions::new().write(true).open(path).unwrap();
    file.set_len(5 << 30).unwrap();
}

#[test]
fn files_past_the_size_and_line_limits_are_refused_before_reading() {
    let scene = Scene::new();
    let d = scene.path();
    five_gib(&d.join("big.glb"), b"glTF");
    scene
        .render(&d.join("big.glb"))
        .refused(&["5,368,709,120 bytes", "4,294,967,296"]);
    five_gib(&d.join("big.bin"), &[]);
    let mut doc = square_gltf("big.bin");
    doc["buffers"][0]["byteLength"] = json!(5u64 << 30);
    scene
        .render(&scene.write("big.gltf", doc.to_string()))
        .refused(&["buffer 0", "byteLength 5,368,709,120", "4,294,967,296"]);
    // One endless line: an OBJ, a PLY header, a line of ASCII PLY data.
    five_gib(&d.join("line.obj"), b"v 0 0 0\n");
    scene
        .render(&d.join("line.obj"))
        .refused(&["line 2 is longer than 4,194,304 bytes"]);
    five_gib(&d.join("header.ply"), b"ply\nformat ascii 1.0\ncomment ");
    scene
        .render(&d.join("header.ply"))
        .refused(&["header is longer than 1,048,576 bytes"]);
    five_gib(&d.join("data.ply"), ply_header("ascii", 3, 1).as_bytes());
    scene
        .render(&d.join("data.ply"))
        .refused(&["line 11 is longer than 4,194,304 bytes"]);
}

#[test]
fn every_file_of_the_hostile_mesh_corpus_is_a_one_line_error() {
    // tests/data/hostile/mesh/: past failures kept as files (see the
    // README there); each one, whatever it is, must be refused cleanly.
    let corpus = crate::common::in_repo("tests/data/hostile/mesh");
    let scene = Scene::new();
    let mut files: Vec<PathBuf> = std::fs::read_dir(&corpus)
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    files.sort();
    assert!(files.len() >= 4, "{files:?}");
    for file in files {
        scene.render(&file).refused(&[]);
    }
}
