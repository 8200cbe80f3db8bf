//! `prefilter --sun auto` as a user runs it (issue 25): the light's files,
//! the residual and the manifest; a sky without a sun; the flags' errors.

use crate::common::{files_in, prefilter, stderr, write_small_probe};
use lightprobe::io::{read_map, Manifest, ReadOptions};
use lightprobe::sun::Sun;

#[test]
fn sun_auto_writes_the_light_the_residual_and_says_so_in_the_manifest() {
    let tmp = crate::common::tempdir();
    // A 256 x 128 sky with a sun of 5000 over a cap of cosine 0.9999
    // (0.81 degrees) around (0.6, 0.6, 0.5).
    let input = write_small_probe(tmp.path(), 128, 0.9999, 5000.0);
    let out = tmp.path().join("out");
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
