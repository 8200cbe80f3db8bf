//! The sun for engines: a glTF 2.0 document with one `KHR_lights_punctual`
//! directional light, and a three.js `DirectionalLight`'s settings
//! (issue 25; docs/sun.md, "Engines").
//!
//! Rules:
//! - Both split `E` (the irradiance at normal incidence) into a colour and
//!   an intensity the way both read them, `color * intensity = E`:
//!   `intensity = max(E)`, `color = E / max(E)` (a black sun: colour 0,
//!   intensity 0).
//! - **glTF** (the KHR_lights_punctual README): a directional light shines
//!   along its node's local -Z, and its intensity is in lux; the node's
//!   `rotation` (`[x, y, z, w]`) is the shortest arc taking -Z onto
//!   `-direction`, the way the light travels. The document is complete
//!   and minimal: `asset` (version 2.0), `extensionsUsed`, the light, one
//!   node, one scene.
//! - **three.js** (r155 and later, whose lights are physical by default):
//!   `{"direction", "color", "intensity"}`; a `DirectionalLight` placed at
//!   `direction` (any distance) shines towards its target at the origin.
//! - The map's units are lux only for a calibrated probe; both files carry
//!   the map's units as they are.

use super::Sun;
use glam::{DQuat, DVec3};
use serde_json::{json, Value};

/// The file names prefilter writes.
pub const GLTF_FILE: &str = "sun_gltf.json";
/// ...
pub const THREE_FILE: &str = "sun_three.json";

/// `(color, intensity)` with `color * intensity = E` (module rules).
pub fn color_intensity(sun: &Sun) -> ([f64; 3], f64) {
    let top = sun.irradiance.iter().copied().fold(0.0, f64::max);
    if top > 0.0 {
        (sun.irradiance.map(|e| e / top), top)
    } else {
        ([0.0; 3], 0.0)
    }
}

/// The node rotation `[x, y, z, w]` turning -Z onto `-direction`.
pub fn gltf_rotation(sun: &Sun) -> [f64; 4] {
    let q = DQuat::from_rotation_arc(DVec3::NEG_Z, -sun.dir()).normalize();
    [q.x, q.y, q.z, q.w]
}

/// The glTF document (module rules).
pub fn gltf_json(sun: &Sun) -> Value {
    let (color, intensity) = color_intensity(sun);
    json!({
        "asset": {"version": "2.0", "generator": concat!("lightprobe ", env!("CARGO_PKG_VERSION"))},
        "extensionsUsed": ["KHR_lights_punctual"],
        "extensions": {"KHR_lights_punctual": {"lights": [
            {"name": "sun", "type": "directional", "color": color, "intensity": intensity}
        ]}},
        "nodes": [{"name": "sun", "rotation": gltf_rotation(sun),
                   "extensions": {"KHR_lights_punctual": {"light": 0}}}],
        "scenes": [{"nodes": [0]}],
        "scene": 0
    })
}

/// The three.js settings (module rules).
pub fn three_json(sun: &Sun) -> Value {
    let (color, intensity) = color_intensity(sun);
    json!({"direction": sun.direction, "color": color, "intensity": intensity})
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A sun straight overhead shines down (-Y). `R_x(t)` takes `(0, 0,
    /// -1)` to `(0, sin t, -cos t)`, so -Z onto -Y is `t = -90` degrees:
    /// the quaternion `(x, y, z, w) = (-sin 45, 0, 0, cos 45)`.
    #[test]
    fn a_sun_overhead_on_paper() {
        let sun = Sun {
            direction: [0.0, 1.0, 0.0],
            angular_radius_deg: 0.5,
            solid_angle_sr: 2.39e-4,
            irradiance: [2.0, 4.0, 1.0],
            radiance: [0.0; 3],
            illuminance: 0.0,
            texels: 1,
            threshold: 0.5,
        };
        let r = gltf_rotation(&sun);
        let h = std::f64::consts::FRAC_1_SQRT_2;
        for (a, b) in r.iter().zip([-h, 0.0, 0.0, h]) {
            assert!((a - b).abs() < 1e-12, "{r:?}");
        }
        assert_eq!(color_intensity(&sun), ([0.5, 1.0, 0.25], 4.0));
        let three = three_json(&sun);
        assert_eq!(three["intensity"], 4.0);
        assert_eq!(three["color"], json!([0.5, 1.0, 0.25]));
    }
}
