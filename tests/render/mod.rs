//! The `render` tool, run as a user runs it, measured against results
//! derived on paper (CONVENTIONS sections 4 and 7, THEORY 7b) rather than
//! against the renderer's own helpers.

use crate::common::{accurate, assert_usage_error};
use glam::DVec3;
use lightprobe::envmap::{EnvMap, Grid};
use lightprobe::io::{read_image, write_map, Limits, WriteOptions};
use lightprobe::prefilter::{Bounds, Lobe};
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

mod geometry;
mod golden;
mod maps;

pub(super) fn render(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_render"))
        .args(args)
        .output()
        .expect("the binary runs")
}

pub(super) fn stderr(out: &Output) -> String {
    String::from_utf8_lossy(&out.stderr).into_owned()
}

pub(super) fn path(p: &Path) -> &str {
    p.to_str().expect("temp paths are UTF-8")
}

/// A UV sphere of `radius` at `centre` as an OBJ file, with its exact
/// normals: `rings` latitude bands, `2 rings` longitude segments.
pub(super) fn write_sphere(dir: &Path, centre: DVec3, radius: f64, rings: usize) -> PathBuf {
    let segs = 2 * rings;
    let mut text = String::new();
    let mut normals = String::new();
    for i in 0..=rings {
        let theta = std::f64::consts::PI * i as f64 / rings as f64;
        for j in 0..segs {
            let phi = std::f64::consts::TAU * j as f64 / segs as f64;
            let n = DVec3::new(
                theta.sin() * phi.cos(),
                theta.cos(),
                theta.sin() * phi.sin(),
            );
            let p = centre + radius * n;
            text += &format!("v {} {} {}\n", p.x, p.y, p.z);
            normals += &format!("vn {} {} {}\n", n.x, n.y, n.z);
        }
    }
    text += &normals;
    let v = |i: usize, j: usize| i * segs + (j % segs) + 1;
    for i in 0..rings {
        for j in 0..segs {
            // Counter-clockwise seen from outside.
            let (a, b, c, d) = (v(i, j), v(i, j + 1), v(i + 1, j + 1), v(i + 1, j));
            text += &format!("f {a}//{a} {b}//{b} {c}//{c}\nf {a}//{a} {c}//{c} {d}//{d}\n");
        }
    }
    let p = dir.join("sphere.obj");
    std::fs::write(&p, text).unwrap();
    p
}

/// A PNG of `w x h` whose pixel bytes come from `f(x, y)`.
pub(super) fn write_png(
    dir: &Path,
    name: &str,
    w: u32,
    h: u32,
    f: impl Fn(u32, u32) -> [u8; 3],
) -> PathBuf {
    let bytes: Vec<u8> = (0..h)
        .flat_map(|y| (0..w).map(move |x| (x, y)))
        .flat_map(|(x, y)| f(x, y))
        .collect();
    let p = dir.join(name);
    image::save_buffer(&p, &bytes, w, h, image::ExtendedColorType::Rgb8).unwrap();
    p
}

pub(super) fn write_env(dir: &Path, name: &str, map: &EnvMap) -> PathBuf {
    let p = dir.join(name);
    write_map(map, &p, &WriteOptions::default()).unwrap();
    p
}

pub(super) fn rgb8(p: &Path) -> Vec<u8> {
    image::open(p).unwrap().into_rgb8().into_raw()
}

/// Maps for a constant environment `c`: both the irradiance and the
/// reflection map are `c` (CONVENTIONS 4).
pub(super) fn constant_maps(dir: &Path, c: f32) -> (PathBuf, PathBuf) {
    let map = EnvMap::constant(Grid::equirect(16), [c; 3]);
    (
        write_env(dir, "irr.exr", &map),
        write_env(dir, "refl.exr", &map),
    )
}

#[test]
fn a_sphere_under_a_constant_sky_is_the_sky_and_covers_its_disc() {
    // kd 1, ks 0, no AO, no shadow: L_o = I(n) = c on every sample, so a
    // fully covered pixel of the linear EXR is c. The silhouette of a
    // sphere of radius r seen from distance D on the axis is the cone of
    // half-angle asin(r / D), a disc of radius f tan(asin(r / D)) pixels
    // (f = (H/2) / tan(fov/2)); its area is the covered pixel count.
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let sphere = write_sphere(d, DVec3::ZERO, 1.0, 96);
    let (irr, refl) = constant_maps(d, 0.5);
    let bg = write_png(d, "bg.png", 161, 121, |_, _| [10, 20, 30]);
    let (png, exr) = (d.join("out.png"), d.join("out.exr"));
    let out = render(&[
        "--mesh",
        path(&sphere),
        "--irradiance",
        path(&irr),
        "--reflection",
        path(&refl),
        "--background",
        path(&bg),
        "-o",
        path(&png),
        "--exr",
        path(&exr),
        "--eye",
        "0,0,4",
        "--fov-deg",
        "40",
        "--kd",
        "1",
        "--ks",
        "0",
        "--ao",
        "off",
        "--shadow",
        "off",
        "--samples",
        "16",
        "--quiet",
    ]);
    assert!(out.status.success(), "{}", stderr(&out));
    let linear = read_image(&exr, &Limits::default()).unwrap();
    let bg_linear = read_image(&bg, &Limits::default()).unwrap().pixels[0];
    let mut full = 0;
    let mut coverage = 0.0;
    for p in &linear.pixels {
        // Coverage from the mix: p = a c + (1 - a) B, per channel 0.
        let a = (p[0] - bg_linear[0]) / (0.5 - bg_linear[0]);
        coverage += f64::from(a);
        if a > 0.9999 {
            full += 1;
            for c in p {
                assert!((c - 0.5).abs() < 1e-6, "{p:?}");
            }
        }
    }
    let f = 60.5 / (20f64.to_radians()).tan();
    let rho = f * (1.0f64 / 4.0).asin().tan();
    let disc = std::f64::consts::PI * rho * rho;
    assert!(full > 0);
    assert!(
        (coverage - disc).abs() < 0.01 * disc,
        "coverage {coverage}, disc {disc}"
    );
}

/// `L(w) = a + b.w` per channel: on paper (CONVENTIONS 4)
/// `I(n) = a + (2/3) b.n` and `R_s(r) = a + (s + 1)/(s + 2) b.r`, from
/// `integral w max(0, n.w) dw = (2 pi / 3) n` and
/// `integral w max(0, r.w)^s dw = 2 pi r / (s + 2)`.
const A: [f64; 3] = [1.0, 0.8, 1.2];
const B: [DVec3; 3] = [
    DVec3::new(0.5, -0.3, 0.2),
    DVec3::new(-0.2, 0.6, 0.1),
    DVec3::new(0.1, 0.2, -0.7),
];

#[test]
fn the_centre_pixel_is_i_of_n_and_r_of_n_on_paper() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let env = EnvMap::from_fn(Grid::equirect(64), |w| {
        std::array::from_fn(|k| (A[k] + B[k].dot(w)) as f32)
    });
    let s = 20.0;
    let irr_map = accurate(&env, Lobe::Irradiance, Grid::equirect(32), Bounds::Off);
    let refl_map = accurate(
        &env,
        Lobe::Phong { shininess: s },
        Grid::equirect(64),
        Bounds::Off,
    );
    let irr = write_env(d, "irr.exr", &irr_map);
    let refl = write_env(d, "refl.exr", &refl_map);
    let sphere = write_sphere(d, DVec3::ZERO, 1.0, 64);
    let bg = write_png(d, "bg.png", 41, 31, |_, _| [0, 0, 0]);
    let eye = DVec3::new(1.5, 2.0, 2.5);
    let n = eye.normalize();
    for (kd, ks, want) in [
        (
            "1",
            "0",
            std::array::from_fn::<f64, 3, _>(|k| A[k] + 2.0 / 3.0 * B[k].dot(n)),
        ),
        (
            "0",
            "1",
            std::array::from_fn(|k| A[k] + (s + 1.0) / (s + 2.0) * B[k].dot(n)),
        ),
    ] {
        let exr = d.join("out.exr");
        let out = render(&[
            "--mesh",
            path(&sphere),
            "--irradiance",
            path(&irr),
            "--reflection",
            path(&refl),
            "--background",
            path(&bg),
            "-o",
            path(&d.join("out.png")),
            "--exr",
            path(&exr),
            "--eye",
            "1.5,2,2.5",
            "--kd",
            kd,
            "--ks",
            ks,
            "--samples",
            "1",
            "--ao",
            "off",
            "--shadow",
            "off",
            "--quiet",
        ]);
        assert!(out.status.success(), "{}", stderr(&out));
        let img = read_image(&exr, &Limits::default()).unwrap();
        // The centre pixel (20, 15) of the odd-sized image looks exactly
        // along forward, at the sphere's point facing the eye: n = v = r.
        let got = img.pixels[15 * 41 + 20];
        for k in 0..3 {
            assert!(
                (f64::from(got[k]) - want[k]).abs() < 3e-3,
                "kd {kd} ks {ks}: {got:?} vs {want:?}"
            );
        }
    }
}

/// Pixels that see the object (`coverage > 0`) in an EXR rendered with
/// `ke 100` over a black background.
fn covered(exr: &Path) -> (Vec<bool>, usize, usize) {
    let img = read_image(exr, &Limits::default()).unwrap();
    (
        img.pixels.iter().map(|p| p[0] > 0.0).collect(),
        img.width,
        img.height,
    )
}

#[test]
fn the_bunny_has_no_cracks() {
    // A closed mesh seen whole: every pixel the flood fill from the border
    // cannot reach through background pixels is inside the silhouette, and
    // must be covered.
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let (irr, refl) = constant_maps(d, 1.0);
    let bg = write_png(d, "bg.png", 320, 240, |_, _| [0, 0, 0]);
    let exr = d.join("out.exr");
    for eye in ["0,1,3", "2,0.5,-2", "0,3,0.01"] {
        let out = render(&[
            "--mesh",
            "samples/bunny.obj",
            "--fit",
            "--irradiance",
            path(&irr),
            "--reflection",
            path(&refl),
            "--background",
            path(&bg),
            "-o",
            path(&d.join("out.png")),
            "--exr",
            path(&exr),
            "--eye",
            eye,
            "--target",
            "0,0.4,0",
            "--kd",
            "0",
            "--ks",
            "0",
            "--ke",
            "100",
            "--samples",
            "1",
            "--ao",
            "off",
            "--shadow",
            "off",
            "--quiet",
        ]);
        assert!(out.status.success(), "{}", stderr(&out));
        let (cov, w, h) = covered(&exr);
        let mut outside = vec![false; w * h];
        let mut stack: Vec<usize> = (0..w * h)
            .filter(|&i| (i % w == 0 || i % w == w - 1 || i / w == 0 || i / w == h - 1) && !cov[i])
            .collect();
        while let Some(i) = stack.pop() {
            if outside[i] || cov[i] {
                continue;
            }
            outside[i] = true;
            let (x, y) = (i % w, i / w);
            if x > 0 {
                stack.push(i - 1);
            }
            if x + 1 < w {
                stack.push(i + 1);
            }
            if y > 0 {
                stack.push(i - w);
            }
            if y + 1 < h {
                stack.push(i + w);
            }
        }
        let holes: Vec<(usize, usize)> = (0..w * h)
            .filter(|&i| !cov[i] && !outside[i])
            .map(|i| (i % w, i / w))
            .collect();
        let inside = cov.iter().filter(|&&c| c).count();
        assert!(inside > 5000, "eye {eye}: only {inside} pixels");
        assert!(holes.is_empty(), "eye {eye}: cracks at {holes:?}");
    }
}

#[test]
fn one_and_two_threads_write_the_same_bytes() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let env = EnvMap::from_fn(Grid::equirect(32), |w| {
        let sun = if w.dot(DVec3::new(0.5, 0.8, 0.3).normalize()) > 0.97 {
            50.0
        } else {
            0.0
        };
        [(0.5 + 0.3 * w.y + sun) as f32; 3]
    });
    let probe = write_env(d, "probe.exr", &env);
    let bg = write_png(d, "bg.png", 160, 120, |x, y| {
        [(x % 256) as u8, (y % 256) as u8, 90]
    });
    let mut outputs = Vec::new();
    for threads in ["1", "2"] {
        let (png, exr) = (
            d.join(format!("t{threads}.png")),
            d.join(format!("t{threads}.exr")),
        );
        let out = render(&[
            "--mesh",
            "samples/bunny.obj",
            "--fit",
            "--irradiance",
            path(&probe),
            "--reflection",
            path(&probe),
            "--env",
            path(&probe),
            "--background",
            path(&bg),
            "-o",
            path(&png),
            "--exr",
            path(&exr),
            "--eye",
            "0.5,1.5,2.5",
            "--threads",
            threads,
            "--ao",
            "on",
            "--shadow",
            "on",
            "--ao-rays",
            "8",
            "--shadow-samples",
            "16",
            "--quiet",
        ]);
        assert!(out.status.success(), "{}", stderr(&out));
        outputs.push((std::fs::read(&png).unwrap(), std::fs::read(&exr).unwrap()));
    }
    assert!(outputs[0].0 == outputs[1].0, "the PNGs differ");
    assert!(outputs[0].1 == outputs[1].1, "the EXRs differ");
}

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
    let dir = tempfile::tempdir().unwrap();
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
    let status = Command::new(env!("CARGO_BIN_EXE_prefilter"))
        .args([
            path(&irr),
            "-o",
            path(&maps),
            "--size",
            "8",
            "--shininess",
            "10",
            "--quiet",
        ])
        .status()
        .unwrap();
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
