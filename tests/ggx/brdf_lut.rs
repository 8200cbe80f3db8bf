//! `--brdf-lut`: the split-sum DFG table against a brute-force integral
//! over light directions, its files, its staging; `--roughness-ladder`.

use super::prefilter_bin;
use crate::common::{assert_usage_error, write_small_probe};
use lightprobe::prefilter::{dfg, NoProgress};
use rayon::prelude::*;
use std::f64::consts::PI;
use std::path::Path;

/// `[scale, bias]` by a midpoint sum over light directions `l` in the
/// upper hemisphere, uniform in `z = n.l` and the azimuth (`dw = dz dphi`),
/// half the azimuths by symmetry, with the textbook terms: `h = (v + l) /
/// |v + l|`, GGX `D(n.h) = a2 / (pi ((n.h)^2 (a2 - 1) + 1)^2)`, Heitz's
/// height-correlated `V`, `Fc = (1 - v.h)^5`, `a2 = roughness^4`.
fn brute_force(n_dot_v: f64, roughness: f64, n: usize) -> [f64; 2] {
    let a2 = roughness.powi(4);
    let v = [(1.0 - n_dot_v * n_dot_v).sqrt(), 0.0, n_dot_v];
    let sums: Vec<[f64; 2]> = (0..n)
        .into_par_iter()
        .map(|iz| {
            let z = (iz as f64 + 0.5) / n as f64;
            let sz = (1.0 - z * z).sqrt();
            let mut sum = [0.0; 2];
            for ip in 0..2 * n {
                let phi = PI * (ip as f64 + 0.5) / (2 * n) as f64;
                let l = [sz * phi.cos(), sz * phi.sin(), z];
                let h = [v[0] + l[0], v[1] + l[1], v[2] + l[2]];
                let len = (h[0] * h[0] + h[1] * h[1] + h[2] * h[2]).sqrt();
                let (n_h, v_h) = (h[2] / len, (v[0] * h[0] + v[2] * h[2]) / len);
                let d = a2 / (PI * (n_h * n_h * (a2 - 1.0) + 1.0).powi(2));
                let vis = 0.5
                    / (z * (n_dot_v * n_dot_v * (1.0 - a2) + a2).sqrt()
                        + n_dot_v * (z * z * (1.0 - a2) + a2).sqrt());
                let fc = (1.0 - v_h).powi(5);
                sum[0] += d * vis * z * (1.0 - fc);
                sum[1] += d * vis * z * fc;
            }
            sum
        })
        .collect();
    // Two halves of the azimuth, cells of dz = 1/n and dphi = pi / (2n).
    let cell = 2.0 * (1.0 / n as f64) * (PI / (2 * n) as f64);
    [
        sums.iter().map(|s| s[0]).sum::<f64>() * cell,
        sums.iter().map(|s| s[1]).sum::<f64>() * cell,
    ]
}

#[test]
fn the_table_matches_a_brute_force_integral_over_light_directions() {
    // Roughness from 0.25 up, where a 1500 x 3000 grid resolves the lobe
    // (to about 1e-6: it agrees with a 3000 x 6000 grid to that).
    for (n_dot_v, roughness) in [
        (0.5, 0.5),
        (0.1, 0.3),
        (0.9, 0.8),
        (0.25, 1.0),
        (0.7, 0.25),
        (0.05, 0.6),
        (0.98, 0.4),
    ] {
        let got = dfg(n_dot_v, roughness);
        let want = brute_force(n_dot_v, roughness, 1500);
        for c in 0..2 {
            assert!(
                (got[c] - want[c]).abs() < 2e-5,
                "n.v {n_dot_v}, roughness {roughness}: {got:?} vs {want:?}"
            );
        }
    }
}

#[test]
fn the_mirror_limit_and_the_table_layout() {
    // n.v -> 1, roughness -> 0: a mirror seen head-on, Fc = 0 and D V n.l
    // integrates to 1, so scale -> 1 and bias -> 0.
    let table = lightprobe::prefilter::dfg_table(128, 128, &NoProgress);
    let [scale, bias] = table.at(127, 0);
    assert!((scale + bias - 1.0).abs() < 1e-3, "{scale} {bias}");
    assert!(bias < 1e-6 && (scale - 1.0).abs() < 1e-3);
    // Column i at (i + 0.5) / W, row j (top first) at (j + 0.5) / H.
    assert_eq!(table.at(5, 77), dfg(5.5 / 128.0, 77.5 / 128.0));
    assert_eq!(
        (table.n_dot_v(0), table.roughness(127)),
        (0.5 / 128.0, 127.5 / 128.0)
    );
    // Grazing mirror: everything is Fresnel's, bias near 1.
    let [scale, bias] = table.at(0, 0);
    assert!(bias > 0.97 && scale + bias > 0.99, "{scale} {bias}");
    // One thread or many: the same table.
    let one = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap()
        .install(|| lightprobe::prefilter::dfg_table(16, 8, &NoProgress));
    assert_eq!(one, lightprobe::prefilter::dfg_table(16, 8, &NoProgress));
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
    let dir = tempfile::tempdir().expect("temp dir");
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
    prefilter_bin(&[&head[..], base, extra].concat())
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
