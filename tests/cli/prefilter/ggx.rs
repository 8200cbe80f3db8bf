//! `prefilter --lobe ggx` as a user runs it: outputs named by roughness,
//! the lobe's flags refused with the other lobe, a GGX chain's ladder in
//! the manifest; `--brdf-lut`'s files, its listing and its staging (the
//! table's values are checked in `methods/ggx/brdf_lut.rs`).

use crate::common::{assert_usage_error, prefilter, write_small_probe};
use crate::methods::ggx::brdf_lut::brute_force;
use lightprobe::prefilter::dfg;
use std::path::Path;

#[test]
fn the_cli_names_ggx_outputs_and_refuses_mixed_lobes() {
    let dir = crate::common::tempdir();
    let probe = crate::common::write_small_probe(dir.path(), 16, 0.99, 50.0);
    let probe = probe.to_str().expect("utf-8");
    let out = dir.path().join("out");
    let out_s = out.to_str().expect("utf-8");
    let base = [probe, "-o", out_s, "--quiet", "--size", "8"];
    let run = |extra: &[&str]| prefilter(&[&base[..], extra].concat());
    let ok = run(&["--lobe", "ggx", "--roughness", "0,0.25,1"]);
    assert!(
        ok.status.success(),
        "{}",
        String::from_utf8_lossy(&ok.stderr)
    );
    let manifest: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("manifest.json")).expect("reads"))
            .expect("JSON");
    let outputs = manifest["outputs"].as_array().expect("outputs");
    let found: Vec<(String, Option<f64>)> = outputs
        .iter()
        .map(|o| {
            (
                o["path"].as_str().unwrap_or("").to_string(),
                o["roughness"].as_f64(),
            )
        })
        .collect();
    assert_eq!(
        found,
        [
            ("irradiance.exr".to_string(), None),
            ("reflection_r0.exr".to_string(), Some(0.0)),
            ("reflection_r0.25.exr".to_string(), Some(0.25)),
            ("reflection_r1.exr".to_string(), Some(1.0)),
        ]
    );
    assert_eq!(manifest["params"]["lobe"], "ggx");
    for (args, message) in [
        (
            &["--lobe", "ggx", "--roughness", "1.5"][..],
            "not a roughness in [0, 1]",
        ),
        (
            &["--lobe", "ggx", "--roughness", "-0.1"][..],
            "not a roughness in [0, 1]",
        ),
        (
            &["--roughness", "0.5"][..],
            "--roughness applies to --lobe ggx",
        ),
        (
            &["--lobe", "ggx", "--shininess", "10"][..],
            "--shininess applies to --lobe phong",
        ),
    ] {
        crate::common::assert_usage_error(&run(args), message);
    }
    // A GGX chain: the ladder m / (M - 1), named in the manifest.
    let chain = run(&[
        "--lobe",
        "ggx",
        "--mip-chain",
        "--format",
        "ktx2",
        "--mip-count",
        "4",
    ]);
    assert!(
        chain.status.success(),
        "{}",
        String::from_utf8_lossy(&chain.stderr)
    );
    let manifest: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("manifest.json")).expect("reads"))
            .expect("JSON");
    let levels = manifest["outputs"][1]["levels"].as_array().expect("levels");
    let ladder: Vec<f64> = levels
        .iter()
        .map(|l| l["roughness"].as_f64().unwrap_or(-1.0))
        .collect();
    assert_eq!(ladder, [0.0, 1.0 / 3.0, 2.0 / 3.0, 1.0]);
    assert_eq!(levels[0]["method"], "none");
    assert_eq!(
        manifest["params"]["mip_chain"]["roughness_ladder"],
        "linear: roughness = m / (M - 1)"
    );
}

fn read_exr_rgba(path: &Path) -> (usize, usize, Vec<[f32; 4]>) {
    let img = exr::prelude::read_first_rgba_layer_from_file(
        path,
        |size, _| (size.width(), vec![[0f32; 4]; size.width() * size.height()]),
        |(w, px): &mut (usize, Vec<[f32; 4]>), p, (r, g, b, a): (f32, f32, f32, f32)| {
            px[p.y() * *w + p.x()] = [r, g, b, a];
        },
    )
    .expect("reads the table");
    let size = img.layer_data.size;
    (
        size.width(),
        size.height(),
        img.layer_data.channel_data.pixels.1,
    )
}

fn manifest(dir: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(dir.join("manifest.json")).expect("reads"))
        .expect("JSON")
}

/// A temporary folder, a small probe in it (16 texels high, with a sun)
/// and the path of an output folder there, not yet made.
fn probe_and_out() -> (tempfile::TempDir, std::path::PathBuf, std::path::PathBuf) {
    let dir = crate::common::tempdir();
    let probe = write_small_probe(dir.path(), 16, 0.99, 50.0);
    let out = dir.path().join("out");
    (dir, probe, out)
}

/// `prefilter PROBE -o OUT --quiet` with `base` and then `extra` arguments.
fn prefilter_on(
    probe: &std::path::Path,
    out: &std::path::Path,
    base: &[&str],
    extra: &[&str],
) -> std::process::Output {
    let head = [
        probe.to_str().expect("utf-8"),
        "-o",
        out.to_str().expect("utf-8"),
        "--quiet",
    ];
    prefilter(&[&head[..], base, extra].concat())
}

#[test]
fn the_cli_writes_the_table_as_exr_or_16_bit_png_and_lists_it() {
    let (dir, probe, out) = probe_and_out();
    let run = |extra: &[&str]| prefilter_on(&probe, &out, &["--size", "8"], extra);
    let ok = |o: std::process::Output| {
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    };

    // Inside OUTDIR, with GGX maps: staged with them, in the manifest.
    let lut = out.join("dfg.exr");
    ok(run(&[
        "--lobe",
        "ggx",
        "--roughness",
        "0.5",
        "--brdf-lut",
        lut.to_str().unwrap(),
        "--brdf-lut-size",
        "16",
    ]));
    let (w, h, px) = read_exr_rgba(&lut);
    assert_eq!((w, h), (16, 16));
    for (i, j) in [(0, 0), (15, 0), (3, 9), (15, 15)] {
        let want = dfg((i as f64 + 0.5) / 16.0, (j as f64 + 0.5) / 16.0);
        let t = px[j * 16 + i];
        assert_eq!(
            [t[0], t[1], t[2], t[3]],
            [want[0] as f32, want[1] as f32, 0.0, 1.0]
        );
    }
    // Row 9, column 3: n.v 0.21875, roughness 0.59375, by brute force.
    let twin = brute_force(3.5 / 16.0, 9.5 / 16.0, 1500);
    assert!((f64::from(px[9 * 16 + 3][0]) - twin[0]).abs() < 1e-4);
    let m = manifest(&out);
    let listed: Vec<&serde_json::Value> = m["outputs"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|o| o["kind"] == "brdf_lut")
        .collect();
    assert_eq!(listed.len(), 1, "{m}");
    assert_eq!(listed[0]["path"], "dfg.exr");
    assert_eq!(
        (listed[0]["width"].as_u64(), listed[0]["height"].as_u64()),
        (Some(16), Some(16))
    );

    // A GGX chain and a PNG beside it: 16-bit, linear codes, blue 0, alpha 1.
    let png = out.join("dfg.png");
    ok(run(&[
        "--lobe",
        "ggx",
        "--mip-chain",
        "--format",
        "ktx2",
        "--mip-count",
        "3",
        "--brdf-lut",
        png.to_str().unwrap(),
        "--brdf-lut-size",
        "8",
    ]));
    let img = image::open(&png).expect("a PNG");
    assert_eq!(img.color(), image::ColorType::Rgba16);
    let codes = img.into_rgba16();
    for j in 0..8u32 {
        for i in 0..8u32 {
            let want = dfg((f64::from(i) + 0.5) / 8.0, (f64::from(j) + 0.5) / 8.0);
            let p = codes.get_pixel(i, j).0;
            let code = |v: f64| (v * 65535.0).round() as u16;
            assert_eq!(p, [code(want[0]), code(want[1]), 0, 65535], "{i} {j}");
        }
    }
    // The old table is not in this run's manifest: removed as stale.
    assert!(!lut.exists());

    // Outside OUTDIR (any lobe): written, listed by the path given.
    let elsewhere = dir.path().join("lut.exr");
    ok(run(&[
        "--brdf-lut",
        elsewhere.to_str().unwrap(),
        "--brdf-lut-size",
        "4",
    ]));
    assert_eq!(read_exr_rgba(&elsewhere).0, 4);
    let m = manifest(&out);
    let entry = m["outputs"]
        .as_array()
        .unwrap()
        .iter()
        .find(|o| o["kind"] == "brdf_lut")
        .expect("listed");
    assert_eq!(entry["path"], elsewhere.to_str().unwrap());
    assert_eq!(m["params"]["brdf_lut"]["size"], 4);
}

#[test]
fn bad_lut_arguments_are_one_line_errors_and_leave_earlier_files() {
    let (dir, probe, out) = probe_and_out();
    let run = |extra: &[&str]| prefilter_on(&probe, &out, &["--size", "8"], extra);
    for (args, message) in [
        (&["--brdf-lut", "t.tga"][..], "--brdf-lut"),
        (&["--brdf-lut", "t"][..], "written as .exr or .png"),
        (
            &["--brdf-lut", "t.png", "--brdf-lut-size", "0"][..],
            "--brdf-lut-size",
        ),
        (
            &["--brdf-lut", "t.png", "--brdf-lut-size", "5000"][..],
            "from 1 to 1024",
        ),
        (&["--brdf-lut-size", "64"][..], "--brdf-lut"),
    ] {
        assert_usage_error(&run(args), message);
    }
    // A good run, then runs whose table cannot be written: the first
    // run's files stay as they were, byte for byte.
    let lut = out.join("dfg.png");
    let first = run(&["--brdf-lut", lut.to_str().unwrap(), "--brdf-lut-size", "4"]);
    assert!(
        first.status.success(),
        "{}",
        String::from_utf8_lossy(&first.stderr)
    );
    let snapshot = |d: &Path| {
        let mut files: Vec<(String, Vec<u8>)> = std::fs::read_dir(d)
            .unwrap()
            .map(|e| e.unwrap().path())
            .filter(|p| p.is_file())
            .map(|p| {
                let name = p.file_name().unwrap().to_string_lossy().into_owned();
                (name, std::fs::read(&p).unwrap())
            })
            .collect();
        files.sort();
        files
    };
    let before = snapshot(&out);
    let missing = dir.path().join("no_such_folder").join("t.exr");
    let in_the_way = out.join("folder.png");
    std::fs::create_dir(&in_the_way).unwrap();
    for (target, message) in [
        (missing, "its folder does not exist"),
        (in_the_way.clone(), "it is a folder"),
        // The preview's name: refused before any work.
        (
            out.join("irradiance.png"),
            "would replace one of the outputs",
        ),
    ] {
        let failed = run(&["--preview", "--brdf-lut", target.to_str().unwrap()]);
        assert_eq!(failed.status.code(), Some(1), "{target:?}");
        let err = String::from_utf8_lossy(&failed.stderr);
        assert_eq!(err.lines().count(), 1, "{err}");
        assert!(err.contains(message), "{err}");
        assert_eq!(snapshot(&out), before, "{target:?}");
    }
    // The table and the SH coefficients in one file: refused.
    let same = out.join("x.png");
    let same = same.to_str().unwrap();
    let failed = run(&["--brdf-lut", same, "--sh-coefficients", same]);
    assert_eq!(failed.status.code(), Some(1));
    let err = String::from_utf8_lossy(&failed.stderr);
    assert!(err.contains("the SH coefficients"), "{err}");
    assert_eq!(snapshot(&out), before);
}

#[test]
fn the_roughness_ladders_are_the_engines_inverses() {
    let (_dir, probe, out) = probe_and_out();
    let base = [
        "--lobe",
        "ggx",
        "--mip-chain",
        "--format",
        "ktx2",
        "--size",
        "64",
        "--mip-count",
        "5",
        "--no-irradiance",
    ];
    let run = |extra: &[&str]| prefilter_on(&probe, &out, &base, extra);
    // Level m of 5 at t = m / 4. Filament picks lod = 4 r (2 - r); Unity
    // lod = 4 r (1.7 - 0.7 r) (its 6 steps scaled to this chain's 4):
    // each r below solves the engine's lod = m, on paper.
    let filament = [0.0, 1.0 - 0.75f64.sqrt(), 1.0 - 0.5f64.sqrt(), 0.5, 1.0];
    let unity: Vec<f64> = (0..5)
        .map(|m| (1.7 - (2.89 - 2.8 * f64::from(m) / 4.0).sqrt()) / 1.4)
        .collect();
    for (name, want) in [
        ("linear", vec![0.0, 0.25, 0.5, 0.75, 1.0]),
        ("filament", filament.to_vec()),
        ("unity", unity),
    ] {
        let o = run(&["--roughness-ladder", name]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let m = manifest(&out);
        let levels = m["outputs"][0]["levels"].as_array().expect("levels");
        let got: Vec<f64> = levels
            .iter()
            .map(|l| l["roughness"].as_f64().unwrap())
            .collect();
        for (g, w) in got.iter().zip(&want) {
            assert!((g - w).abs() < 1e-12, "{name}: {got:?} vs {want:?}");
        }
        let named = m["params"]["mip_chain"]["roughness_ladder"]
            .as_str()
            .unwrap();
        assert!(named.starts_with(&format!("{name}:")), "{named}");
    }
    for (args, message) in [
        (
            &["--roughness-ladder", "unreal"][..],
            "not a roughness ladder",
        ),
        (
            &[
                "--roughness-ladder",
                "unity",
                "--roughness",
                "0,0.1,0.2,0.3,1",
            ][..],
            "give one",
        ),
    ] {
        assert_usage_error(&run(args), message);
    }
    let plain = prefilter_on(
        &probe,
        &out,
        &["--lobe", "ggx", "--roughness-ladder", "unity"],
        &[],
    );
    assert_usage_error(
        &plain,
        "--roughness-ladder applies to --mip-chain --lobe ggx",
    );
}
