//! Ambient occlusion is traced only where the image can show it: at the
//! vertices of the triangles some sample sees (`render::seen_vertices`).
//! The count is derived on paper from a scene built for it; that the
//! picture is the same as tracing every vertex is held by the regression
//! render (`accuracy/render/golden.rs`), whose reference predates the rule.

use crate::common::scene::{constant_maps, write_png};
use crate::common::{render, s as path, stderr};

/// Three separate triangles seen from `(0, 0, 5)` looking at the origin:
/// `A` in the plane `z = 0`, facing the camera; `B` at `z = -1`, whose
/// corners project (scaled by 5/6 onto `A`'s plane) to `(-0.25, -0.25)`,
/// `(0.25, -0.25)` and `(0, 0.25)`, inside `A` (whose edges pass `x =
/// -+0.625` at `y = -0.25`), so every sample that could see `B` sees `A`
/// nearer; and `C` 20 units to the right, 76 degrees off the view axis,
/// outside the image. No vertex is shared, so only `A`'s three are seen.
const SCENE: &str = "\
v -1 -1 0\nv 1 -1 0\nv 0 1 0\n\
v -0.3 -0.3 -1\nv 0.3 -0.3 -1\nv 0 0.3 -1\n\
v 20 0 0\nv 21 0 0\nv 20.5 1 0\n\
f 1 2 3\nf 4 5 6\nf 7 8 9\n";

#[test]
fn occlusion_rays_are_traced_only_from_the_vertices_of_seen_triangles() {
    let dir = crate::common::tempdir();
    let d = dir.path();
    let mesh = d.join("three.obj");
    std::fs::write(&mesh, SCENE).unwrap();
    let (irr, refl) = constant_maps(d, 1.0);
    let bg = write_png(d, "bg.png", 64, 48, |_, _| [90, 90, 90]);
    let png = d.join("out.png");
    let frame = |eye: &str| {
        let args = [
            "--mesh",
            path(&mesh),
            "--irradiance",
            path(&irr),
            "--reflection",
            path(&refl),
            "--background",
            path(&bg),
            "-o",
            path(&png),
            "--eye",
            eye,
            "--target",
            "0,0,0",
            "--shadow",
            "off",
            "--ao-rays",
            "4",
            "--json",
            "--quiet",
        ];
        let out = render(&args);
        assert!(out.status.success(), "{}", stderr(&out));
        let json: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
        json["frame"].clone()
    };
    let seen = frame("0,0,5");
    assert_eq!(seen["ao_rays"], 3 * 4, "{seen}");
    assert_eq!(seen["triangles"], 3, "{seen}");
    // From behind, at (0, 0, -5), `B` is the nearer: its corners project
    // (scaled by 5/4) inside `A`, which is drawn from either side, so `B`
    // hides only part of `A` and all six of their vertices count.
    let behind = frame("0,0,-5");
    assert_eq!(behind["ao_rays"], 6 * 4, "{behind}");
}
