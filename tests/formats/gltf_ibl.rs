//! The `EXT_lights_image_based` document ([`lightprobe::io::gltf_ibl`])
//! checked against the glTF 2.0 schema and the extension's schemas,
//! vendored unmodified in `tests/data/gltf_schema` from
//! KhronosGroup/glTF, by the `jsonschema` crate, offline; and its
//! structure read back field by field against the extension's README.

use lightprobe::io::gltf_ibl::{gltf_ibl_document, GltfIbl, GltfIblError};
use serde_json::Value;
use std::path::Path;

/// Where the schemas are registered: every `$ref` in them is a bare file
/// name, resolved against this base.
const BASE: &str = "https://lightprobe.invalid/gltf_schema/";

fn schema_dir() -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/gltf_schema")
}

/// Every vendored schema, registered under [`BASE`].
pub(crate) fn registry() -> jsonschema::Registry<'static> {
    let mut registry = jsonschema::Registry::new();
    let mut names: Vec<_> = std::fs::read_dir(schema_dir())
        .unwrap()
        .map(|e| e.unwrap().file_name().into_string().unwrap())
        .filter(|n| n.ends_with(".schema.json"))
        .collect();
    names.sort();
    assert_eq!(names.len(), 36, "the vendored schema set: {names:?}");
    for name in names {
        let text = std::fs::read_to_string(schema_dir().join(&name)).unwrap();
        let value: Value = serde_json::from_str(&text).unwrap();
        registry = registry.add(format!("{BASE}{name}"), value).unwrap();
    }
    registry.prepare().unwrap()
}

/// The errors of `instance` against the vendored schema `name`.
fn schema_errors(registry: &jsonschema::Registry, name: &str, instance: &Value) -> Vec<String> {
    let schema = serde_json::json!({ "$ref": format!("{BASE}{name}") });
    let validator = jsonschema::options()
        .offline()
        .with_registry(registry)
        .build(&schema)
        .unwrap_or_else(|e| panic!("{name}: {e}"));
    validator
        .iter_errors(instance)
        .map(|e| format!("{} at {}", e, e.instance_path()))
        .collect()
}

/// Every schema the document must meet: the core one on the whole, the
/// extension's on the root extension and on the scene's.
pub(crate) fn all_errors(registry: &jsonschema::Registry, doc: &Value) -> Vec<String> {
    let mut errors = schema_errors(registry, "glTF.schema.json", doc);
    errors.extend(schema_errors(
        registry,
        "glTF.EXT_lights_image_based.schema.json",
        &doc["extensions"]["EXT_lights_image_based"],
    ));
    for scene in doc["scenes"].as_array().unwrap() {
        errors.extend(schema_errors(
            registry,
            "scene.EXT_lights_image_based.schema.json",
            &scene["extensions"]["EXT_lights_image_based"],
        ));
    }
    errors
}

fn light(levels: usize) -> GltfIbl {
    GltfIbl {
        name: "probe".into(),
        generator: "lightprobe test".into(),
        irradiance_coefficients: std::array::from_fn(|k| {
            [k as f64 * 0.25 - 1.0, 0.5, -(k as f64) / 3.0]
        }),
        intensity: 1.0,
        specular_image_size: 64,
        levels: (0..levels)
            .map(|m| std::array::from_fn(|k| format!("probe_{m}_{k}.png")))
            .collect(),
    }
}

#[test]
fn the_document_meets_the_gltf_and_extension_schemas() {
    let registry = registry();
    let text = gltf_ibl_document(&light(4)).unwrap();
    let doc: Value = serde_json::from_str(&text).unwrap();
    let errors = all_errors(&registry, &doc);
    assert!(errors.is_empty(), "{errors:#?}");
}

#[test]
fn the_validator_rejects_what_the_schemas_forbid() {
    // The check above can fail: each of these breaks one rule of the
    // vendored schemas, and the validator names it.
    let registry = registry();
    let good: Value = serde_json::from_str(&gltf_ibl_document(&light(2)).unwrap()).unwrap();
    type Break = fn(&mut Value);
    let cases: [(&str, Break); 6] = [
        ("no asset version", |d| {
            d["asset"].as_object_mut().unwrap().remove("version");
        }),
        ("8 coefficient rows", |d| {
            d["extensions"]["EXT_lights_image_based"]["lights"][0]["irradianceCoefficients"]
                .as_array_mut()
                .unwrap()
                .pop();
        }),
        ("5 faces in a level", |d| {
            d["extensions"]["EXT_lights_image_based"]["lights"][0]["specularImages"][1]
                .as_array_mut()
                .unwrap()
                .pop();
        }),
        ("a rotation component below -1", |d| {
            d["extensions"]["EXT_lights_image_based"]["lights"][0]["rotation"][0] =
                serde_json::json!(-1.5);
        }),
        ("a negative intensity", |d| {
            d["extensions"]["EXT_lights_image_based"]["lights"][0]["intensity"] =
                serde_json::json!(-1.0);
        }),
        ("a scene light that is no index", |d| {
            d["scenes"][0]["extensions"]["EXT_lights_image_based"]["light"] = serde_json::json!(-1);
        }),
    ];
    for (what, break_it) in cases {
        let mut doc = good.clone();
        break_it(&mut doc);
        assert!(!all_errors(&registry, &doc).is_empty(), "{what}: accepted");
    }
    // A negative rotation component within [-1, 1] is allowed: the
    // schema bounds each component to [-1, 1], nothing more.
    let mut doc = good.clone();
    doc["extensions"]["EXT_lights_image_based"]["lights"][0]["rotation"] =
        serde_json::json!([0.0, -0.6, 0.0, 0.8]);
    let errors = all_errors(&registry, &doc);
    assert!(errors.is_empty(), "{errors:#?}");
}

#[test]
fn the_document_holds_the_light_as_the_extension_readme_lays_it_out() {
    let ibl = light(3);
    let doc: Value = serde_json::from_str(&gltf_ibl_document(&ibl).unwrap()).unwrap();
    assert_eq!(doc["asset"]["version"], "2.0");
    assert_eq!(
        doc["extensionsUsed"],
        serde_json::json!(["EXT_lights_image_based"])
    );
    assert_eq!(doc["scene"], 0);
    assert_eq!(
        doc["scenes"][0]["extensions"]["EXT_lights_image_based"]["light"],
        0
    );
    let lights = doc["extensions"]["EXT_lights_image_based"]["lights"]
        .as_array()
        .unwrap();
    assert_eq!(lights.len(), 1);
    let l = &lights[0];
    // Written although optional: Babylon's loader scales by it.
    assert_eq!(l["intensity"], 1.0);
    assert_eq!(l["rotation"], serde_json::json!([0.0, 0.0, 0.0, 1.0]));
    assert_eq!(l["specularImageSize"], 64);
    // Row k of the coefficients, as `light` made them.
    for k in 0..9 {
        let row: Vec<f64> = l["irradianceCoefficients"][k]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_f64().unwrap())
            .collect();
        assert_eq!(row, [k as f64 * 0.25 - 1.0, 0.5, -(k as f64) / 3.0]);
    }
    // Level m, face k is image 6 m + k, whose uri is the face's file.
    let images = doc["images"].as_array().unwrap();
    assert_eq!(images.len(), 18);
    for m in 0..3 {
        for k in 0..6 {
            let index = l["specularImages"][m][k].as_u64().unwrap() as usize;
            assert_eq!(index, 6 * m + k);
            assert_eq!(images[index]["uri"], format!("probe_{m}_{k}.png"));
            assert_eq!(images[index]["mimeType"], "image/png");
        }
    }
}

#[test]
fn a_light_json_cannot_hold_is_refused() {
    let mut ibl = light(1);
    ibl.irradiance_coefficients[4][2] = f64::NAN;
    assert_eq!(
        gltf_ibl_document(&ibl).unwrap_err().to_string(),
        "irradiance coefficient 4 channel 2 is not finite"
    );
    let mut ibl = light(1);
    ibl.intensity = f64::INFINITY;
    assert!(matches!(
        gltf_ibl_document(&ibl),
        Err(GltfIblError::NotFinite(_))
    ));
    assert_eq!(gltf_ibl_document(&light(0)), Err(GltfIblError::NoLevels));
}
