//! `prefilter --sun auto` as a user runs it (issue 25): the light's files,
//! the residual and the manifest; a sky without a sun; the flags' errors;
//! the residual of cross, faces and KTX2 inputs, in its documented layout,
//! changed only in the sun and short of the input by exactly `E`
//! (`cube_inputs`).

use crate::common::{files_in, prefilter, stderr, write_small_probe};
use lightprobe::io::{read_map, Manifest, ReadOptions};
use lightprobe::sun::Sun;

/// `prefilter input -o out --sun auto` with small maps (one Phong map of
/// shininess 10, 8 texels a face); panics with its stderr if it fails.
fn prefilter_sun(input: &std::path::Path, out: &std::path::Path) {
    let run = prefilter(&[
        input.to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
        "--sun",
        "auto",
        "--shininess",
        "10",
        "--size",
        "8",
        "--quiet",
    ]);
    assert!(run.status.success(), "{}", stderr(&run));
}

#[test]
fn sun_auto_writes_the_light_the_residual_and_says_so_in_the_manifest() {
    let tmp = crate::common::tempdir();
    // A 256 x 128 sky with a sun of 5000 over a cap of cosine 0.9999
    // (0.81 degrees) around (0.6, 0.6, 0.5).
    let input = write_small_probe(tmp.path(), 128, 0.9999, 5000.0);
    let out = tmp.path().join("out");
    prefilter_sun(&input, &out);
    let files = files_in(&out);
    for f in [
        "sun.json",
        "sun_gltf.json",
        "sun_three.json",
        "residual.exr",
        "manifest.json",
    ] {
        assert!(files.iter().any(|x| x == f), "{f} missing from {files:?}");
    }
    let sun = Sun::read(&out.join("sun.json")).unwrap();
    let axis = glam::DVec3::new(0.6, 0.6, 0.5).normalize();
    assert!(sun.dir().dot(axis) > 0.5f64.to_radians().cos(), "{sun:?}");
    let manifest = Manifest::read(&out.join("manifest.json")).unwrap();
    assert_eq!(manifest.maps_exclude_sun, Some(true));
    assert_eq!(manifest.sun.as_ref().unwrap().light, sun);
    let residual = manifest
        .outputs
        .iter()
        .find(|o| o.kind == "residual")
        .expect("a residual entry");
    assert_eq!(residual.path, "residual.exr");
    // The residual is the input with the sun taken: input minus residual
    // is E, summed with the texels' solid angles.
    let a = read_map(&input, &ReadOptions::default()).unwrap();
    let b = read_map(&out.join("residual.exr"), &ReadOptions::default()).unwrap();
    let g = a.grid();
    let taken: f64 = (0..g.len())
        .map(|k| (a.texels()[k][0] - b.texels()[k][0]) as f64 * g.texel_solid_angle(k))
        .sum();
    assert!(
        (taken / sun.irradiance[0] - 1.0).abs() < 1e-5,
        "{taken} against {}",
        sun.irradiance[0]
    );
    // Both engine files as the engines read them: colour times intensity
    // is E, and the glTF node shines along -direction.
    let three: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("sun_three.json")).unwrap())
            .unwrap();
    let gltf: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("sun_gltf.json")).unwrap()).unwrap();
    let light = &gltf["extensions"]["KHR_lights_punctual"]["lights"][0];
    assert_eq!(light["type"], "directional");
    assert_eq!(gltf["asset"]["version"], "2.0");
    for c in 0..3 {
        for v in [&three, light] {
            let e = v["color"][c].as_f64().unwrap() * v["intensity"].as_f64().unwrap();
            assert!((e / sun.irradiance[c] - 1.0).abs() < 1e-12);
        }
    }
    let r: Vec<f64> = gltf["nodes"][0]["rotation"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect();
    let q = glam::DQuat::from_xyzw(r[0], r[1], r[2], r[3]);
    assert!((q * glam::DVec3::NEG_Z + sun.dir()).length() < 1e-9);
    // And as the gltf crate reads it (its KHR_lights_punctual feature): a
    // complete document, one directional light on the scene's one node.
    let doc = gltf::Gltf::from_slice(&std::fs::read(out.join("sun_gltf.json")).unwrap()).unwrap();
    let lights: Vec<_> = doc.lights().expect("the extension's lights").collect();
    assert_eq!(lights.len(), 1);
    assert!(matches!(
        lights[0].kind(),
        gltf::khr_lights_punctual::Kind::Directional
    ));
    let scene = doc.default_scene().expect("a default scene");
    let node = scene.nodes().next().expect("one node");
    assert_eq!(node.light().expect("the node's light").index(), 0);
    let (_, rotation, _) = node.transform().decomposed();
    let q = glam::Quat::from_array(rotation).as_dquat();
    assert!((q * glam::DVec3::NEG_Z + sun.dir()).length() < 1e-6);
    for c in 0..3 {
        let e = (lights[0].color()[c] * lights[0].intensity()) as f64;
        assert!((e / sun.irradiance[c] - 1.0).abs() < 1e-6);
    }
}

/// `residual.exr` keeps the input's precision (docs/sun.md, "Files"):
/// the bundled RGBE probe, whose every value is a half float, gives a
/// residual of halves, every texel outside the sun the input's bit for
/// bit, each filled one at most the input's, and `sun.json`'s `E` the
/// energy taken to 1e-9 (so the fill was rounded to halves before `E`
/// was measured); a float32 input of values no half holds gives a
/// float32 residual.
#[test]
fn the_residual_keeps_the_input_s_precision() {
    use crate::common::{exr_sample_types, in_repo, read_exr_rgb};
    use exr::meta::attribute::SampleType;
    let tmp = crate::common::tempdir();
    let input = in_repo("samples/venice_sunset_1k.hdr");
    let out = tmp.path().join("rgbe");
    prefilter_sun(&input, &out);
    let residual_path = out.join("residual.exr");
    assert_eq!(exr_sample_types(&residual_path), vec![SampleType::F16; 3]);
    let sun = Sun::read(&out.join("sun.json")).unwrap();
    let a = read_map(&input, &ReadOptions::default()).unwrap();
    let b = read_exr_rgb(&residual_path);
    let (w, h) = (b.width, b.height);
    assert_eq!((w, h), (1024, 512));
    let mut taken = [0.0f64; 3];
    let mut changed = 0;
    for j in 0..h {
        // CONVENTIONS 2: the exact solid angle of row j's texels.
        let pi = std::f64::consts::PI;
        let dw = 2.0 * pi / w as f64
            * ((pi * j as f64 / h as f64).cos() - (pi * (j + 1) as f64 / h as f64).cos());
        for i in 0..w {
            let (x, y) = (a.texels()[j * w + i], b.at(i, j));
            if (0..3).all(|c| x[c].to_bits() == y[c].to_bits()) {
                continue;
            }
            changed += 1;
            for c in 0..3 {
                assert!(
                    y[c] <= x[c],
                    "texel ({i}, {j}): {y:?} above the input's {x:?}"
                );
                taken[c] += (f64::from(x[c]) - f64::from(y[c])) * dw;
            }
        }
    }
    assert_eq!(changed, sun.texels);
    for (c, (t, e)) in taken.iter().zip(sun.irradiance).enumerate() {
        let rel = t / e - 1.0;
        assert!(
            rel.abs() < 1e-9,
            "channel {c}: taken {t} against E {e} ({rel:e})"
        );
    }
    // A float32 input: 1 + d.x and the like are not halves.
    let float_input = write_small_probe(tmp.path(), 128, 0.9999, 5000.0);
    let out = tmp.path().join("float");
    prefilter_sun(&float_input, &out);
    assert_eq!(
        exr_sample_types(&out.join("residual.exr")),
        vec![SampleType::F32; 3]
    );
}

#[test]
fn a_sky_without_a_sun_is_filtered_as_with_sun_off() {
    let tmp = crate::common::tempdir();
    let input = write_small_probe(tmp.path(), 32, 0.97, 0.0);
    let (on, off) = (tmp.path().join("on"), tmp.path().join("off"));
    let run = prefilter(&[
        input.to_str().unwrap(),
        "-o",
        on.to_str().unwrap(),
        "--sun",
        "auto",
        "--size",
        "8",
    ]);
    assert!(run.status.success(), "{}", stderr(&run));
    assert!(
        stderr(&run).contains("no sun: the brightest texel is"),
        "{}",
        stderr(&run)
    );
    let run = prefilter(&[
        input.to_str().unwrap(),
        "-o",
        off.to_str().unwrap(),
        "--size",
        "8",
        "--quiet",
    ]);
    assert!(run.status.success(), "{}", stderr(&run));
    assert_eq!(files_in(&on), files_in(&off));
    for f in ["irradiance.exr", "reflection_s80.exr"] {
        assert_eq!(
            std::fs::read(on.join(f)).unwrap(),
            std::fs::read(off.join(f)).unwrap(),
            "{f}"
        );
    }
    let run = prefilter(&[
        input.to_str().unwrap(),
        "-o",
        off.to_str().unwrap(),
        "--sun-threshold",
        "0.5",
    ]);
    assert_eq!(run.status.code(), Some(2));
    assert!(
        stderr(&run).contains("--sun-threshold applies to --sun auto"),
        "{}",
        stderr(&run)
    );
    let run = prefilter(&[
        input.to_str().unwrap(),
        "-o",
        off.to_str().unwrap(),
        "--sun",
        "auto",
        "--sun-threshold",
        "1",
    ]);
    assert_eq!(run.status.code(), Some(2));
}

/// Cube inputs with a sun (issue 25's residual layouts): a cube of side
/// [`N`] whose disk texel `(i, j)` of face `k` holds, at its world
/// direction `w` (CONVENTIONS 3's face rule, mirrored in x on disk:
/// `crate::common::cube_disk_dir`), the sky `(1 + 0.3 w.y, 0.8 + 0.2
/// w.y, 0.6 + 0.4 w.y)` plus [`SUN_RGB`] inside the cap `w.s >`
/// [`SUN_COS`] around `s = (0.6, 0.6, 0.5)`: on the edge between two
/// faces, a radius of 1.8 degrees, 8 texels. The sun's texels are 5000 times the
/// sky and the sky's under 2, so the region `prefilter` finds is the cap's
/// texels exactly (its level, `sqrt(sky peak)`, is about 70).
mod cube_inputs {
    use crate::common::{
        cube_disk_dir, read_exr_rgb as read_exr, tempdir, write_exr_rgb as write_exr, RgbImage,
    };
    use glam::DVec3;
    use lightprobe::envmap::{EnvMap, Grid};
    use lightprobe::io::{write_map, Layout, WriteOptions};
    use lightprobe::sun::Sun;
    use std::path::Path;

    const N: usize = 48;
    const SUN_COS: f64 = 0.9995;
    const SUN_RGB: [f64; 3] = [5000.0, 4500.0, 4000.0];
    /// Face suffixes in CONVENTIONS 3's order.
    const SUFFIXES: [&str; 6] = ["px", "nx", "py", "ny", "pz", "nz"];
    /// Cell `(column, row)` of disk face `k` in the horizontal cross
    /// (CONVENTIONS 3's diagram).
    const CROSS_CELLS: [(usize, usize); 6] = [(2, 1), (0, 1), (1, 0), (1, 2), (1, 1), (3, 1)];

    fn axis() -> DVec3 {
        DVec3::new(0.6, 0.6, 0.5).normalize()
    }

    fn field(w: DVec3) -> [f32; 3] {
        let sky = [1.0 + 0.3 * w.y, 0.8 + 0.2 * w.y, 0.6 + 0.4 * w.y];
        let sun = w.dot(axis()) > SUN_COS;
        std::array::from_fn(|c| (sky[c] + if sun { SUN_RGB[c] } else { 0.0 }) as f32)
    }

    /// The face and texel of the cross pixel `(x, y)`, if it is in a face.
    fn cross_face(x: usize, y: usize) -> Option<(usize, usize, usize)> {
        let cell = (x / N, y / N);
        CROSS_CELLS
            .iter()
            .position(|&c| c == cell)
            .map(|k| (k, x % N, y % N))
    }

    /// Six disk faces (each `N * N`, row-major) as a cross image holds
    /// them, and whether every unused cell is black.
    fn faces_of_cross(img: &RgbImage) -> (Vec<Vec<[f32; 3]>>, bool) {
        assert_eq!((img.width, img.height), (4 * N, 3 * N));
        let mut faces = vec![vec![[0.0; 3]; N * N]; 6];
        let mut black = true;
        for y in 0..3 * N {
            for x in 0..4 * N {
                let v = img.texels[y * img.width + x];
                match cross_face(x, y) {
                    Some((k, i, j)) => faces[k][j * N + i] = v,
                    None => black &= v == [0.0; 3],
                }
            }
        }
        (faces, black)
    }

    /// The exact solid angle of texel `(i, j)` of a face of side `N`,
    /// CONVENTIONS 3 written out: `A(x, y) = atan2(x y, sqrt(x^2 + y^2 +
    /// 1))` over the texel's corners, `A(x0,y0) - A(x0,y1) - A(x1,y0) +
    /// A(x1,y1)`.
    fn texel_solid_angle(i: usize, j: usize) -> f64 {
        let a = |x: f64, y: f64| (x * y).atan2((x * x + y * y + 1.0).sqrt());
        let edge = |k: usize| 2.0 * k as f64 / N as f64 - 1.0;
        let (x0, x1, y0, y1) = (edge(i), edge(i + 1), edge(j), edge(j + 1));
        a(x0, y0) - a(x0, y1) - a(x1, y0) + a(x1, y1)
    }

    /// `prefilter input -o out --sun auto`, small maps; the run's sun and
    /// its manifest as serde_json reads it.
    fn run_sun(input: &Path, out: &Path) -> (Sun, serde_json::Value) {
        super::prefilter_sun(input, out);
        let sun = Sun::read(&out.join("sun.json")).unwrap();
        let manifest: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(out.join("manifest.json")).unwrap())
                .unwrap();
        (sun, manifest)
    }

    /// The manifest's one residual entry.
    fn residual_entry(manifest: &serde_json::Value) -> &serde_json::Value {
        let all: Vec<&serde_json::Value> = manifest["outputs"]
            .as_array()
            .unwrap()
            .iter()
            .filter(|o| o["kind"] == "residual")
            .collect();
        assert_eq!(all.len(), 1, "{manifest}");
        all[0]
    }

    /// The checks every layout shares, on the input's and the residual's
    /// disk faces: outside the cap every residual texel is the input's
    /// bit for bit, every texel inside it changed (so the region is the
    /// cap: `sun.json`'s `texels`), and the energy taken, `sum (input -
    /// residual) dw` with the solid angles written out here, is
    /// `sun.json`'s irradiance within 1e-6 relative per channel.
    fn check_residual(name: &str, input: &[Vec<[f32; 3]>], residual: &[Vec<[f32; 3]>], sun: &Sun) {
        let mut taken = [0.0f64; 3];
        let (mut changed, mut in_cap) = (0, 0);
        for k in 0..6 {
            for j in 0..N {
                for i in 0..N {
                    let (a, b) = (input[k][j * N + i], residual[k][j * N + i]);
                    let c = cube_disk_dir(k, i, j, N, true).dot(axis());
                    // No texel centre sits within 1e-7 of the cap's edge
                    // (checked here), so the test's directions and the
                    // library's agree on which texels the cap holds.
                    assert!(
                        (c - SUN_COS).abs() > 1e-7,
                        "{name}: a texel on the cap's edge"
                    );
                    let same = (0..3).all(|ch| a[ch].to_bits() == b[ch].to_bits());
                    if c > SUN_COS {
                        in_cap += 1;
                        assert!(!same, "{name}: sun texel {k} ({i}, {j}) not filled: {a:?}");
                    } else {
                        assert!(
                            same,
                            "{name}: texel {k} ({i}, {j}) outside the sun changed: {a:?} -> {b:?}"
                        );
                    }
                    if !same {
                        changed += 1;
                        let dw = texel_solid_angle(i, j);
                        for ch in 0..3 {
                            taken[ch] += (f64::from(a[ch]) - f64::from(b[ch])) * dw;
                        }
                    }
                }
            }
        }
        assert_eq!(in_cap, 8, "{name}: the cap's texels");
        assert_eq!(
            changed, sun.texels,
            "{name}: changed texels against sun.json"
        );
        for (ch, (t, e)) in taken.iter().zip(sun.irradiance).enumerate() {
            let rel = t / e - 1.0;
            assert!(
                rel.abs() < 1e-6,
                "{name}: channel {ch}: taken {t} against E {e} ({rel:e})"
            );
        }
        println!(
            "{name}: {changed} texels filled, energy taken {taken:?}, sun.json E {:?}, worst rel {:.1e}",
            sun.irradiance,
            (0..3)
                .map(|ch| (taken[ch] / sun.irradiance[ch] - 1.0).abs())
                .fold(0.0, f64::max)
        );
    }

    /// The input's disk faces, from the field.
    fn disk_faces() -> Vec<Vec<[f32; 3]>> {
        (0..6)
            .map(|k| {
                (0..N * N)
                    .map(|t| field(cube_disk_dir(k, t % N, t / N, N, true)))
                    .collect()
            })
            .collect()
    }

    #[test]
    fn a_cross_input_s_residual_is_a_cross_of_its_size_that_differs_only_in_the_sun() {
        let tmp = tempdir();
        let faces = disk_faces();
        let input = tmp.path().join("probe.exr");
        write_exr(&input, 4 * N, 3 * N, |x, y| match cross_face(x, y) {
            Some((k, i, j)) => faces[k][j * N + i],
            None => [0.0; 3],
        });
        let out = tmp.path().join("out");
        let (sun, manifest) = run_sun(&input, &out);
        let entry = residual_entry(&manifest);
        assert_eq!(
            (
                &entry["path"],
                &entry["layout"],
                &entry["width"],
                &entry["height"]
            ),
            (
                &"residual.exr".into(),
                &"cross".into(),
                &(4 * N).into(),
                &(3 * N).into()
            ),
            "{entry}"
        );
        let back = read_exr(&out.join("residual.exr"));
        let (residual, black) = faces_of_cross(&back);
        assert!(black, "the residual cross's unused cells are black");
        let read_in = faces_of_cross(&read_exr(&input)).0;
        assert_eq!(read_in, faces);
        check_residual("cross", &faces, &residual, &sun);
    }

    #[test]
    fn a_faces_input_s_residual_is_six_faces_named_as_the_docs_say() {
        let tmp = tempdir();
        let faces = disk_faces();
        for (k, suffix) in SUFFIXES.iter().enumerate() {
            write_exr(
                &tmp.path().join(format!("probe_{suffix}.exr")),
                N,
                N,
                |x, y| faces[k][y * N + x],
            );
        }
        let out = tmp.path().join("out");
        let (sun, manifest) = run_sun(&tmp.path().join("probe_px.exr"), &out);
        // docs/sun.md: six faces for a faces input, named as every faces
        // output is (CONVENTIONS 5): residual_px.exr ... residual_nz.exr.
        let names: Vec<String> = SUFFIXES
            .iter()
            .map(|f| format!("residual_{f}.exr"))
            .collect();
        let entry = residual_entry(&manifest);
        assert_eq!(entry["faces"], serde_json::json!(names), "{entry}");
        assert_eq!(
            (
                &entry["path"],
                &entry["layout"],
                &entry["width"],
                &entry["height"]
            ),
            (
                &names[0].clone().into(),
                &"faces".into(),
                &N.into(),
                &N.into()
            ),
            "{entry}"
        );
        let files = crate::common::files_in(&out);
        assert!(!files.iter().any(|f| f == "residual.exr"), "{files:?}");
        let residual: Vec<Vec<[f32; 3]>> = names
            .iter()
            .map(|f| {
                let img = read_exr(&out.join(f));
                assert_eq!((img.width, img.height), (N, N), "{f}");
                img.texels
            })
            .collect();
        check_residual("faces", &faces, &residual, &sun);
    }

    #[test]
    fn a_ktx2_input_s_residual_is_a_horizontal_cross_of_its_faces() {
        let tmp = tempdir();
        // The library writes the KTX2 file (float32); the ktx2 crate reads
        // its faces back, and those bytes are the input the residual is
        // held to.
        let input = tmp.path().join("probe.ktx2");
        let map = EnvMap::from_fn(Grid::Cube { size: N }, field);
        let layout = WriteOptions {
            layout: Layout::Cube,
            ..WriteOptions::default()
        };
        write_map(&map, &input, &layout).unwrap();
        let bytes = std::fs::read(&input).unwrap();
        let reader = ktx2::Reader::new(&bytes[..]).expect("the ktx2 crate parses it");
        assert_eq!(
            reader.header().format,
            Some(ktx2::Format::R32G32B32A32_SFLOAT)
        );
        assert_eq!(
            (reader.header().pixel_width, reader.header().face_count),
            (N as u32, 6)
        );
        let level = reader.levels().next().unwrap();
        let f32_at =
            |k: usize| f32::from_le_bytes(level.data[4 * k..4 * k + 4].try_into().unwrap());
        let faces: Vec<Vec<[f32; 3]>> = (0..6)
            .map(|k| {
                (0..N * N)
                    .map(|t| std::array::from_fn(|c| f32_at(4 * (k * N * N + t) + c)))
                    .collect()
            })
            .collect();
        let out = tmp.path().join("out");
        let (sun, manifest) = run_sun(&input, &out);
        let entry = residual_entry(&manifest);
        assert_eq!(
            (
                &entry["path"],
                &entry["layout"],
                &entry["width"],
                &entry["height"]
            ),
            (
                &"residual.exr".into(),
                &"cross".into(),
                &(4 * N).into(),
                &(3 * N).into()
            ),
            "{entry}"
        );
        let (residual, black) = faces_of_cross(&read_exr(&out.join("residual.exr")));
        assert!(black, "the residual cross's unused cells are black");
        check_residual("ktx2", &faces, &residual, &sun);
    }
}
