//! The manifest's bytes, and manifests written before its types.

use super::*;

#[test]
fn shininess_is_written_as_typed_numbers() {
    let out = |s: Option<f64>| ManifestOutput {
        kind: OutputKind::Reflection,
        shininess: s,
        roughness: None,
        path: "reflection_s80.exr".into(),
        faces: None,
        method: super::OutputMethod::Accurate,
        layout: OutputLayout::Map(crate::io::Layout::Equirect),
        width: 128,
        height: 64,
        seconds: 0.5,
        bounds_tolerance: Some(1e-5),
        evaluations: 10,
        in_cone: 9,
        why: None,
        sh: None,
        reduced: None,
        preview: None,
        preview_faces: None,
        levels: None,
    };
    let text = |s| serde_json::to_string(&out(s)).unwrap();
    assert!(
        text(Some(80.0)).contains("\"shininess\":80,"),
        "{}",
        text(Some(80.0))
    );
    assert!(text(Some(2.5)).contains("\"shininess\":2.5,"));
    assert!(text(None).contains("\"shininess\":null,"));
    assert!(!text(None).contains("faces"));
    let back: ManifestOutput = serde_json::from_str(&text(Some(80.0))).unwrap();
    assert_eq!(back, out(Some(80.0)));
}

/// Manifests the tool wrote before the manifest had types (prefilter at
/// commit 7a47ff6): a GGX chain under auto, faces with SH, a BRDF table
/// and the three.js export, reduced on a cross without bounds, a typed
/// GGX chain in half DDS, a Phong chain in RGB9E5 KTX2.
const BEFORE: [(&str, &str); 5] = [
    (
        "ggx_chain_auto",
        include_str!("fixtures/ggx_chain_auto.json"),
    ),
    ("faces_sh_lut", include_str!("fixtures/faces_sh_lut.json")),
    ("reduced_cross", include_str!("fixtures/reduced_cross.json")),
    (
        "ggx_typed_chain",
        include_str!("fixtures/ggx_typed_chain.json"),
    ),
    ("phong_chain", include_str!("fixtures/phong_chain.json")),
];

#[test]
fn manifests_written_before_the_types_read_and_write_back_byte_for_byte() {
    for (name, text) in BEFORE {
        let manifest: Manifest =
            serde_json::from_str(text).unwrap_or_else(|e| panic!("{name}: {e}"));
        assert!(
            matches!(manifest.params, Params::Prefilter(_)),
            "{name}: {:?}",
            manifest.params
        );
        assert!(manifest.input_grid.is_some(), "{name}");
        assert!(
            manifest
                .outputs
                .iter()
                .all(|o| !matches!(o.kind, OutputKind::Other(_))
                    && !matches!(o.layout, OutputLayout::Other(_))),
            "{name}"
        );
        assert_eq!(manifest.to_json(), text, "{name}");
    }
}

#[test]
fn a_manifest_this_version_does_not_know_reads_as_it_is() {
    // As compare's tests write by hand: no params, no grid, a kind and a
    // layout of some other tool.
    let text = r#"{"tool": "prefilter", "version": "0.0.1", "input": "p.exr",
        "method": "fastest", "params": {"knob": 3}, "input_grid": {"layout": "dome"},
        "outputs": [{"kind": "sky", "shininess": null, "path": "a.exr",
        "method": "accurate", "layout": "dome", "width": 8, "height": 4, "seconds": 0.1}]}"#;
    let manifest: Manifest = serde_json::from_str(text).unwrap();
    assert_eq!(manifest.method, RunMethod::Other("fastest".into()));
    assert!(matches!(&manifest.params, Params::Other(m) if m["knob"] == 3));
    assert_eq!(manifest.input_grid, None);
    let out = &manifest.outputs[0];
    assert_eq!((out.kind.as_str(), out.layout.as_str()), ("sky", "dome"));
    assert_eq!(out.layout.map(), None);
}
