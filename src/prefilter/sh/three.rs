//! The input's irradiance as the 3-band light probe three.js loads:
//! `new SphericalHarmonics3().fromArray(data.coefficients)`, so that its
//! `getIrradianceAt(n)` returns `E(n) = pi I(n)` (CONVENTIONS section 4's
//! `I`, times pi) for a world direction `n`, within the 3-band truncation.
//!
//! # Rules
//! - **Frame.** three.js's world is right-handed with +Y up, and its
//!   equirect lookup (`equirectUv`) is CONVENTIONS section 2's: the two
//!   frames are one, and a direction needs no change.
//! - **Basis and order** (three.js `SphericalHarmonics3.getBasisAt`, the
//!   source checked: mrdoob/three.js `src/math/SphericalHarmonics3.js`
//!   and `src/nodes/functions/material/getShIrradianceAt.js`), as
//!   polynomials of `(x, y, z)`:
//!
//!   ```text
//!   t0 = 0.282095          t1 = 0.488603 y    t2 = 0.488603 z    t3 = 0.488603 x
//!   t4 = 1.092548 x y      t5 = 1.092548 y z  t6 = 0.315392 (3 z^2 - 1)
//!   t7 = 1.092548 x z      t8 = 0.546274 (x^2 - y^2)
//!   ```
//!
//!   and the coefficients are `c_i = integral L(w) t_i(w) dw`: raw
//!   projections of radiance. `getIrradianceAt` applies the clamped-cosine
//!   gains `pi`, `2 pi / 3`, `pi / 4` itself (no 1/pi), so no scaling is
//!   applied here.
//! - **From our basis** ([`crate::sphere::sh`], polar axis +Y, no
//!   Condon-Shortley phase): `t0..t5, t7` are our `(0,0) (1,0) (1,-1)
//!   (1,1) (2,1) (2,-1) (2,-2)` exactly; `t6` and `t8` are band-2 functions
//!   about +Z, and on the sphere `3 z^2 - 1 = -(3 y^2 - 1)/2 - 3 (x^2 -
//!   z^2)/2` and `x^2 - y^2 = -(3 y^2 - 1)/2 + (x^2 - z^2)/2`, so
//!   `c6 = -c20 / 2 - (sqrt 3 / 2) c22` and `c8 = -(sqrt 3 / 2) c20 + c22 / 2`.

use super::ShCoefficients;
use serde_json::{json, Value};

/// The nine RGB coefficients in three.js's order, from a projection of at
/// least three bands.
pub fn three_coefficients(sh: &ShCoefficients) -> [[f64; 3]; 9] {
    assert!(sh.bands >= 3, "three.js's light probe has 3 bands");
    let half_sqrt3 = 3f64.sqrt() / 2.0;
    let mix =
        |a: [f64; 3], wa: f64, b: [f64; 3], wb: f64| std::array::from_fn(|c| wa * a[c] + wb * b[c]);
    let (c20, c22) = (sh.get(2, 0), sh.get(2, 2));
    [
        sh.get(0, 0),
        sh.get(1, 0),
        sh.get(1, -1),
        sh.get(1, 1),
        sh.get(2, 1),
        sh.get(2, -1),
        mix(c20, -0.5, c22, -half_sqrt3),
        sh.get(2, -2),
        mix(c20, -half_sqrt3, c22, 0.5),
    ]
}

/// `sh_three.json`: `{"coefficients": [27 numbers], ...}` with what they
/// mean.
pub fn three_json(sh: &ShCoefficients) -> Value {
    let flat: Vec<f64> = three_coefficients(sh).iter().flatten().copied().collect();
    json!({
        "format": "three.js SphericalHarmonics3",
        "load": "new THREE.LightProbe(new THREE.SphericalHarmonics3().fromArray(data.coefficients))",
        "frame": "three.js world = CONVENTIONS.md world (right-handed, +Y up)",
        "meaning": "raw radiance projections; getIrradianceAt(n) = pi * I(n) of the irradiance map",
        "coefficients": flat,
    })
}
