//! The `render` binary as a user runs it: bad inputs are one-line errors
//! naming the file and write nothing, bad arguments are usage errors; how
//! it chooses its maps and its environment in `maps.rs`, its sun in
//! `sun.rs`. The picture
//! itself is checked in `accuracy/render/`.

mod maps;
mod occlusion;
mod sun;

use crate::common::scene::{constant_maps, write_png};
use crate::common::{assert_usage_error, render, s as path, stderr};
use std::path::Path;
use std::process::Output;

/// A failed run: exit 1, one `error: ` line naming `file`, no output.
fn assert_fails_cleanly(out: &Output, file: &str, outputs: &[&Path]) {
    let err = stderr(out);
    assert_eq!(out.status.code(), Some(1), "stderr: {err}");
    assert!(!err.contains("panicked"), "{err}");
    assert_eq!(err.lines().count(), 1, "not one line: {err:?}");
    assert!(
        err.starts_with("error: ") && err.contains(file),
        "{err:?} does not name {file}"
    );
    for o in outputs {
        assert!(!o.exists(), "{} was written", o.display());
    }
}

#[test]
fn bad_inputs_are_one_line_errors_naming_the_file_and_write_nothing() {
    let dir = crate::common::tempdir();
    let d = dir.path();
    let (irr, refl) = constant_maps(d, 1.0);
    let bg = write_png(d, "bg.png", 40, 30, |_, _| [50, 60, 70]);
    let (png, exr) = (d.join("out.png"), d.join("out.exr"));
    let run = |mesh: &Path, irr: &Path, bg: &Path| {
        render(&[
            "--mesh",
            path(mesh),
            "--irradiance",
            path(irr),
            "--reflection",
            path(&refl),
            "--background",
            path(bg),
            "-o",
            path(&png),
            "--exr",
            path(&exr),
            "--quiet",
        ])
    };
    let tri = "v 0 0 0\nv 1 0 0\nv 0 1 0\n";
    let good = d.join("good.obj");
    std::fs::write(&good, format!("{tri}f 1 2 3\n")).unwrap();
    let cases: Vec<(&str, String)> = vec![
        ("nan.obj", "v 0 0 0\nv nan 0 0\nv 0 1 0\nf 1 2 3\n".into()),
        ("range.obj", format!("{tri}f 1 2 9\n")),
        ("empty.obj", tri.into()),
        ("range.ply", "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n1 0 0\n0 1 0\n3 0 1 7\n".into()),
        ("truncated.ply", "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n1 0 0\n".into()),
        ("garbage.glb", "not a glb at all".into()),
        ("mesh.stl", tri.into()),
    ];
    for (name, text) in &cases {
        let mesh = d.join(name);
        std::fs::write(&mesh, text).unwrap();
        assert_fails_cleanly(&run(&mesh, &irr, &bg), name, &[&png, &exr]);
    }
    assert_fails_cleanly(
        &run(&d.join("missing.obj"), &irr, &bg),
        "missing.obj",
        &[&png, &exr],
    );
    // A binary PLY cut short.
    let mut ply = b"ply\nformat binary_little_endian 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n".to_vec();
    ply.extend([0u8; 20]);
    let cut = d.join("cut.ply");
    std::fs::write(&cut, &ply).unwrap();
    assert_fails_cleanly(&run(&cut, &irr, &bg), "cut.ply", &[&png, &exr]);
    // A binary PLY whose second vertex is NaN.
    let mut ply = ply[..ply.len() - 20].to_vec();
    for v in [0.0f32, 0.0, 0.0, f32::NAN, 0.0, 0.0, 0.0, 1.0, 0.0] {
        ply.extend(v.to_le_bytes());
    }
    ply.push(3);
    for i in [0i32, 1, 2] {
        ply.extend(i.to_le_bytes());
    }
    let nan = d.join("nan.ply");
    std::fs::write(&nan, &ply).unwrap();
    let out = run(&nan, &irr, &bg);
    assert_fails_cleanly(&out, "nan.ply", &[&png, &exr]);
    assert!(
        stderr(&out).contains("vertex 1 is not finite"),
        "{}",
        stderr(&out)
    );
    // A truncated and an unreadable background.
    let bytes = std::fs::read(&bg).unwrap();
    let half = d.join("half.png");
    std::fs::write(&half, &bytes[..bytes.len() / 2]).unwrap();
    assert_fails_cleanly(&run(&good, &irr, &half), "half.png", &[&png, &exr]);
    assert_fails_cleanly(
        &run(&good, &irr, &d.join("nope.png")),
        "nope.png",
        &[&png, &exr],
    );
    // An --irradiance file that is not an environment map (3:1).
    let wide = write_png(d, "wide.png", 30, 10, |_, _| [1, 2, 3]);
    assert_fails_cleanly(&run(&good, &wide, &bg), "wide.png", &[&png, &exr]);
    // Maps folders without an irradiance map, without a reflection map.
    let maps = d.join("maps");
    let status = crate::common::prefilter(&[
        path(&irr),
        "-o",
        path(&maps),
        "--size",
        "8",
        "--shininess",
        "10",
        "--quiet",
    ])
    .status;
    assert!(status.success());
    let manifest = std::fs::read_to_string(maps.join("manifest.json")).unwrap();
    let mut json: serde_json::Value = serde_json::from_str(&manifest).unwrap();
    for (kind, what) in [
        ("irradiance", "no irradiance map"),
        ("reflection", "no reflection map"),
    ] {
        let mut edited = json.clone();
        edited["outputs"]
            .as_array_mut()
            .unwrap()
            .retain(|o| o["kind"] != kind);
        std::fs::write(maps.join("manifest.json"), edited.to_string()).unwrap();
        let out = render(&[
            "--mesh",
            path(&good),
            "--maps",
            path(&maps),
            "--background",
            path(&bg),
            "-o",
            path(&png),
            "--exr",
            path(&exr),
            "--shadow",
            "off",
            "--quiet",
        ]);
        assert_fails_cleanly(&out, "manifest.json", &[&png, &exr]);
        assert!(stderr(&out).contains(what), "{}", stderr(&out));
    }
    json["input"] = serde_json::Value::from("nowhere.exr");
    std::fs::write(maps.join("manifest.json"), json.to_string()).unwrap();
    let out = render(&[
        "--mesh",
        path(&good),
        "--maps",
        path(&maps),
        "--background",
        path(&bg),
        "-o",
        path(&png),
        "--quiet",
    ]);
    assert_fails_cleanly(&out, "nowhere.exr", &[&png]);
    // A good run for contrast, so the cases above fail for their reason.
    assert!(run(&good, &irr, &bg).status.success());
    assert!(png.exists() && exr.exists());
}

#[test]
fn bad_arguments_are_usage_errors() {
    let base = [
        "--mesh",
        "samples/bunny.obj",
        "--irradiance",
        "a.exr",
        "--reflection",
        "b.exr",
        "--background",
        "samples/coffee.png",
        "-o",
        "never.png",
    ];
    let cases: [(&[&str], &str); 6] = [
        (
            &["--eye", "1,2,3", "--target", "1,2,3"],
            "the eye is at the target",
        ),
        (&["--eye", "0,3,0", "--target", "0,0,0"], "parallel"),
        (&["--fov-deg", "0"], "field of view"),
        (&["--fov-deg", "180"], "field of view"),
        (&["--fov-deg", "-10"], "field of view"),
        (&["--samples", "3"], "is not 1, 4 or 16"),
    ];
    for (extra, message) in cases {
        let mut args = base.to_vec();
        args.extend_from_slice(extra);
        assert_usage_error(&render(&args), message);
    }
    // Negative components are values, not flags.
    let mut args = base.to_vec();
    args.extend_from_slice(&["--eye", "-1,-2,-3", "--target", "-1,-2,-3"]);
    assert_usage_error(&render(&args), "the eye is at the target");
    assert!(!Path::new("never.png").exists());
}
