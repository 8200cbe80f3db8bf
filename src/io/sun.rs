//! `sun.json`: the sun as a directional light, the file prefilter
//! writes and render reads (issue 25; docs/sun.md). The finding and
//! removing are [`crate::sun`]'s; the record is here, with the other
//! files, so the manifest can hold it.
//!
//! Rules:
//! - A [`Sun`] is its direction (unit, CONVENTIONS' axes, towards the
//!   sun), angular radius, solid angle, irradiance at normal incidence `E`
//!   (RGB, the map's units), mean radiance `E / solid angle`, illuminance
//!   (the luminance of `E`, Rec. 709 weights), the texels it was measured
//!   from and the threshold that chose them.
//! - Reading one checks every number: a non-finite value, a direction
//!   that is not of unit length (within 1e-3), a radius outside (0, 90]
//!   degrees or a negative irradiance is a one-line error naming the file
//!   and the field.

use super::IoError;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// The Rec. 709 luminance weights (as `compare` uses).
pub const LUMINANCE: [f64; 3] = [0.2126, 0.7152, 0.0722];

/// The file name prefilter writes the sun to.
pub const SUN_FILE: &str = "sun.json";

/// The most bytes a `sun.json` may hold.
const MAX_SUN_FILE: u64 = 1 << 20;

/// The sun as a directional light (module rules).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Sun {
    /// Unit direction towards the sun, CONVENTIONS' axes.
    pub direction: [f64; 3],
    /// Angular radius `acos(1 - solid_angle / 2 pi)`, degrees.
    pub angular_radius_deg: f64,
    /// Solid angle of its texels, steradians.
    pub solid_angle_sr: f64,
    /// Irradiance at normal incidence, `sum (L - fill) dw`, RGB.
    pub irradiance: [f64; 3],
    /// Mean radiance, `irradiance / solid_angle_sr`, RGB.
    pub radiance: [f64; 3],
    /// The luminance of `irradiance`.
    pub illuminance: f64,
    /// Texels it was measured from.
    pub texels: usize,
    /// The threshold that chose them (`--sun-threshold`).
    pub threshold: f64,
}

/// The luminance of an RGB triple (Rec. 709).
pub fn luminance(c: [f64; 3]) -> f64 {
    LUMINANCE[0] * c[0] + LUMINANCE[1] * c[1] + LUMINANCE[2] * c[2]
}

impl Sun {
    /// The angular radius of a cap of solid angle `omega`, degrees.
    pub fn cap_radius_deg(omega: f64) -> f64 {
        (1.0 - omega / (2.0 * std::f64::consts::PI))
            .clamp(-1.0, 1.0)
            .acos()
            .to_degrees()
    }

    /// The file's text (pretty JSON, one trailing newline).
    pub fn to_json(&self) -> String {
        let mut text = serde_json::to_string_pretty(self).expect("a sun always serialises");
        text.push('\n');
        text
    }

    /// Reads and checks a `sun.json` (module rules).
    pub fn read(path: &Path) -> Result<Sun, IoError> {
        let text = super::read_text_bounded(path, MAX_SUN_FILE, "a sun.json")?;
        let bad = |detail: String| IoError::Decode {
            path: path.to_path_buf(),
            detail,
        };
        let sun: Sun =
            serde_json::from_str(&text).map_err(|e| bad(format!("not a sun.json: {e}")))?;
        sun.check().map_err(bad)?;
        Ok(sun)
    }

    /// Why the record is not a sun, naming the field.
    pub fn check(&self) -> Result<(), String> {
        let finite = |name: &str, v: &[f64]| {
            if v.iter().all(|x| x.is_finite()) {
                Ok(())
            } else {
                Err(format!("{name} is not finite: {v:?}"))
            }
        };
        finite("direction", &self.direction)?;
        finite("angular_radius_deg", &[self.angular_radius_deg])?;
        finite("solid_angle_sr", &[self.solid_angle_sr])?;
        finite("irradiance", &self.irradiance)?;
        finite("radiance", &self.radiance)?;
        finite("illuminance", &[self.illuminance])?;
        finite("threshold", &[self.threshold])?;
        let [x, y, z] = self.direction;
        let len = (x * x + y * y + z * z).sqrt();
        if (len - 1.0).abs() > 1e-3 {
            return Err(format!(
                "direction has length {len}, expected a unit vector"
            ));
        }
        if self.angular_radius_deg <= 0.0
            || self.angular_radius_deg > 90.0
            || self.angular_radius_deg.is_nan()
        {
            return Err(format!(
                "angular_radius_deg is {}, expected more than 0 and at most 90",
                self.angular_radius_deg
            ));
        }
        if self.solid_angle_sr <= 0.0 || self.solid_angle_sr.is_nan() {
            return Err(format!(
                "solid_angle_sr is {}, expected more than 0",
                self.solid_angle_sr
            ));
        }
        if self.irradiance.iter().any(|&e| e < 0.0) {
            return Err(format!(
                "irradiance is {:?}, expected no negative channel",
                self.irradiance
            ));
        }
        Ok(())
    }

    /// The direction as a vector.
    pub fn dir(&self) -> glam::DVec3 {
        glam::DVec3::from_array(self.direction).normalize()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sun() -> Sun {
        Sun {
            direction: [0.0, 0.6, -0.8],
            angular_radius_deg: 0.5,
            solid_angle_sr: 2.392e-4,
            irradiance: [10.0, 8.0, 6.0],
            radiance: [10.0 / 2.392e-4, 8.0 / 2.392e-4, 6.0 / 2.392e-4],
            illuminance: 0.2126 * 10.0 + 0.7152 * 8.0 + 0.0722 * 6.0,
            texels: 7,
            threshold: 0.5,
        }
    }

    /// A cap of half a degree: `2 pi (1 - cos 0.5 deg)` = 2.3925e-4 sr.
    #[test]
    fn a_cap_radius_on_paper() {
        let omega = 2.0 * std::f64::consts::PI * (1.0 - 0.5f64.to_radians().cos());
        assert!((omega - 2.3925e-4).abs() < 1e-7);
        assert!((Sun::cap_radius_deg(omega) - 0.5).abs() < 1e-9);
        assert!((Sun::cap_radius_deg(2.0 * std::f64::consts::PI) - 90.0).abs() < 1e-9);
    }

    #[test]
    fn a_sun_reads_back_and_bad_fields_are_named() {
        let dir = std::env::temp_dir().join(format!("lightprobe-sun-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("sun.json");
        std::fs::write(&path, sun().to_json()).unwrap();
        // serde_json's default parser reads a float back within an ulp
        // (its exact round trip is the `float_roundtrip` feature).
        let back = Sun::read(&path).unwrap();
        let close = |a: &[f64], b: &[f64]| {
            a.iter()
                .zip(b)
                .all(|(x, y)| (x - y).abs() <= 1e-15 * y.abs())
        };
        assert!(close(&back.radiance, &sun().radiance), "{back:?}");
        assert_eq!(
            Sun {
                radiance: sun().radiance,
                ..back
            },
            sun()
        );
        for (edit, says) in [
            (
                r#""direction": [0.0, 0.0, 0.5]"#,
                "direction has length 0.5",
            ),
            (r#""angular_radius_deg": 0.0"#, "angular_radius_deg is 0"),
            (r#""irradiance": [1.0, -1.0, 0.0]"#, "no negative channel"),
        ] {
            let key = edit.split(':').next().unwrap();
            let mut v: serde_json::Value = serde_json::from_str(&sun().to_json()).unwrap();
            let new: serde_json::Value = serde_json::from_str(&format!("{{{edit}}}")).unwrap();
            v[key.trim_matches('"')] = new[key.trim_matches('"')].clone();
            std::fs::write(&path, v.to_string()).unwrap();
            let e = Sun::read(&path).unwrap_err().to_string();
            assert!(
                e.starts_with(&path.display().to_string()) && e.contains(says),
                "{e}"
            );
        }
        std::fs::write(&path, "{}").unwrap();
        let e = Sun::read(&path).unwrap_err().to_string();
        assert!(e.contains("not a sun.json"), "{e}");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
