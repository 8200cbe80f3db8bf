//! The material and its lighting: the thesis' equation (THEORY 7b,
//! CONVENTIONS section 4),
//!
//! ```text
//!   L_o = k_e + k_d A I(n) + k_s R_s(r),    r = 2 (n.v) n - v
//! ```
//! with `v` the unit vector towards the eye, `A` the ambient occlusion
//! (1 without it) and `I`, `R_s` looked up bilinearly in the prefiltered
//! maps. The environment may be turned about +Y by `a` (counter-clockwise
//! seen from +Y, looking down): what the turned environment shows in the
//! world direction `d` is what the map holds at `Ry(-a) d`.

use super::lookup;
use crate::envmap::{EnvMap, Rgb};
use crate::numeric::exact as math;
use glam::{DMat3, DVec3};

/// `k_e`, `k_d`, `k_s` (RGB).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Material {
    /// Emission.
    pub ke: Rgb,
    /// Diffuse albedo.
    pub kd: Rgb,
    /// Specular weight.
    pub ks: Rgb,
}

/// The reflection term: one map, or two maps of neighbouring shininess
/// blended linearly in `log s`.
#[derive(Clone, Debug)]
pub enum Reflection {
    /// The map of the material's shininess.
    One(EnvMap),
    /// `(1 - t) lower + t upper`.
    Blend {
        /// The map of the next lower shininess.
        lower: EnvMap,
        /// The map of the next higher shininess.
        upper: EnvMap,
        /// Weight of `upper`, in `[0, 1]`.
        t: f32,
    },
}

/// The prefiltered maps and the environment's turn.
#[derive(Clone, Debug)]
pub struct Lighting {
    /// `I(n)`.
    pub irradiance: EnvMap,
    /// `R_s(r)`.
    pub reflection: Reflection,
    /// World to map: `Ry(-a)`.
    to_map: DMat3,
}

/// `Ry(a)`: turns a direction about +Y, counter-clockwise seen from +Y
/// (`x -> (cos a, 0, -sin a)`, `z -> (sin a, 0, cos a)`).
pub fn turn(degrees: f64) -> DMat3 {
    let (s, c) = math::sin_cos(degrees.to_radians());
    DMat3::from_cols(DVec3::new(c, 0.0, -s), DVec3::Y, DVec3::new(s, 0.0, c))
}

impl Lighting {
    /// The maps, the environment turned by `env_rotate_deg`.
    pub fn new(irradiance: EnvMap, reflection: Reflection, env_rotate_deg: f64) -> Lighting {
        Lighting {
            irradiance,
            reflection,
            to_map: turn(-env_rotate_deg),
        }
    }

    /// `I(n)` of the turned environment.
    pub fn irradiance(&self, n: DVec3) -> Rgb {
        lookup::sample(&self.irradiance, self.to_map * n)
    }

    /// `R_s(r)` of the turned environment.
    pub fn reflection(&self, r: DVec3) -> Rgb {
        let d = self.to_map * r;
        match &self.reflection {
            Reflection::One(m) => lookup::sample(m, d),
            Reflection::Blend { lower, upper, t } => {
                let (a, b) = (lookup::sample(lower, d), lookup::sample(upper, d));
                std::array::from_fn(|k| (1.0 - t) * a[k] + t * b[k])
            }
        }
    }
}

/// Outgoing radiance of the material at unit normal `n`, seen along unit
/// `v` (towards the eye), with ambient occlusion `ao` on the diffuse term.
pub fn shade(material: &Material, lighting: &Lighting, n: DVec3, v: DVec3, ao: f32) -> Rgb {
    let r = 2.0 * n.dot(v) * n - v;
    let i = lighting.irradiance(n);
    let s = lighting.reflection(r);
    std::array::from_fn(|k| material.ke[k] + material.kd[k] * ao * i[k] + material.ks[k] * s[k])
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::envmap::Grid;

    #[test]
    fn a_constant_environment_shades_to_ke_plus_kd_plus_ks_times_c() {
        // I = R_s = c for a constant environment (CONVENTIONS 4).
        let c = EnvMap::constant(Grid::equirect(8), [0.5, 1.0, 2.0]);
        let light = Lighting::new(c.clone(), Reflection::One(c), 30.0);
        let m = Material {
            ke: [0.1, 0.0, 0.0],
            kd: [0.5, 0.5, 0.5],
            ks: [0.25, 0.25, 0.25],
        };
        let out = shade(&m, &light, DVec3::Y, DVec3::new(0.6, 0.8, 0.0), 1.0);
        let want = [0.1 + 0.75 * 0.5, 0.75, 1.5];
        for k in 0..3 {
            assert!((out[k] - want[k]).abs() < 1e-6, "{out:?}");
        }
    }

    #[test]
    fn turning_the_environment_moves_what_a_direction_sees() {
        // A map that holds the direction's x component: turned by 90
        // degrees counter-clockwise seen from +Y, +X goes to -Z, so the
        // world direction -Z sees what the map holds at +X (x = 1).
        let grid = Grid::equirect(64);
        let map = EnvMap::from_fn(grid, |d| [d.x as f32 + 2.0; 3]);
        let light = Lighting::new(map.clone(), Reflection::One(map), 90.0);
        let seen = light.irradiance(DVec3::NEG_Z)[0];
        assert!((seen - 3.0).abs() < 0.01, "{seen}");
        let seen = light.irradiance(DVec3::X)[0];
        assert!((seen - 2.0).abs() < 0.01, "{seen}");
    }
}
