//! The input's irradiance as Babylon.js holds it: its `SphericalHarmonics`
//! (`l00 .. l22`, what its PBR shader sums) and the `SphericalPolynomial`
//! (`x, y, z, xx, yy, zz, yz, zx, xy`) it makes of them, the form a `.env`
//! manifest's `irradiance` and `sh_babylon.json` store, so that Babylon's
//! default shading returns `I(n)` (CONVENTIONS section 4's irradiance map,
//! Babylon's "Lambertian radiance") for a normal `n` in Babylon's axes.
//!
//! Sources read (BabylonJS/Babylon.js, `packages/dev/core/src/`):
//! `Maths/sphericalPolynomial.pure.ts` (commit 0143a7eb),
//! `Misc/HighDynamicRange/cubemapToSphericalPolynomial.ts` (3883d3c6),
//! `Shaders/ShadersInclude/harmonicsFunctions.fx` (51656297),
//! `Shaders/ShadersInclude/pbrBlockReflection.fx` (00a4cd96), and the glTF
//! loader's `EXT_lights_image_based`.
//!
//! # Rules
//! - **Frame: `(-x, y, z)`.** Babylon computes the harmonics of a cube
//!   texture from its faces by the GL face rule, unmirrored
//!   (`CubeMapToSphericalPolynomialTools._FileFaces`: `+X` has file x
//!   along `-z` and file y along `-y`, ...), and our cube files hold the
//!   world direction `(-d_x, d_y, d_z)` at the GL direction `d`
//!   (CONVENTIONS section 3). So Babylon's direction `b` is our `(-b_x,
//!   b_y, b_z)`: Babylon's default (left-handed) scene sees our world
//!   with x negated. A right-handed scene (`scene.useRightHandedSystem`)
//!   sets `REFLECTIONMAP_OPPOSITEZ` for a cube texture and negates z of
//!   both the reflection vector and the irradiance normal before the
//!   lookup (`pbrBlockReflection.fx`): its world direction `w` reads
//!   Babylon's `(w_x, w_y, -w_z)`, which is our `(-w_x, w_y, -w_z)`, our
//!   world turned half a turn about +Y. (Turning the texture with
//!   `rotationY = pi` undoes it.)
//! - **Basis** (`SH3ylmBasisConstants` and `SH3ylmBasisTrigonometricTerms`):
//!   real SH with the Condon-Shortley phase, polar axis z, in the order
//!   `l00, l1_1 (y), l10 (z), l11 (x), l2_2 (xy), l2_1 (yz), l20 (3z^2 -
//!   1), l21 (xz), l22 (x^2 - y^2)`, constants `sqrt(1/4pi)`,
//!   `-sqrt(3/4pi)`, `sqrt(3/4pi)`, `-sqrt(3/4pi)`, `sqrt(15/4pi)`,
//!   `-sqrt(15/4pi)`, `sqrt(5/16pi)`, `-sqrt(15/4pi)`, `sqrt(15/16pi)`.
//!   From three.js's unsigned basis in the same order
//!   ([`three_coefficients`](super::three_coefficients), `t_i`), the
//!   phase negates `y, x, yz, xz` and the frame's `-x` negates the terms
//!   odd in x (`x, xy, xz`): radiance projections `L_i = s_i t_i`, `s =
//!   (+, -, +, +, -, -, +, +, +)`.
//! - **Harmonics** (`ConvertCubeMapToSphericalPolynomial`: `addLight` per
//!   texel, `convertIncidentRadianceToIrradiance` by `pi, 2pi/3, pi/4`,
//!   then `convertIrradianceToLambertianRadiance` by `1/pi`): `h_i = (A_l
//!   / pi) L_i`, `A_l / pi = 1, 2/3, 1/4`, so `sum_i h_i Y_i(n) = I(n)`.
//!   These are [`babylon_harmonics`]. glTF's `EXT_lights_image_based`
//!   `irradianceCoefficients` are `pi h_i` (Babylon's loader scales them
//!   by `intensity`, then by `1/pi`, then makes the polynomial).
//! - **Polynomial** (`SphericalPolynomial.updateFromHarmonics`): each
//!   `h_i` is multiplied by `A_l Y_i`'s constant (`pi sqrt(1/4pi)`,
//!   `2pi/3 sqrt(3/4pi) = 1.02333`, `pi/4 sqrt(5/16pi) = 0.247708`, ...)
//!   and the whole by `1/pi`, the band-2 `3 z^2 - 1` spread as `2 z^2 -
//!   x^2 - y^2`: `P(n) = sum_i (A_l / pi) h_i Y_i(n)`. Babylon writes the
//!   l00 constant `0.886277`, `sqrt(pi) / 2 = 0.886227` mistyped (5.6e-5
//!   high); here the exact constants are used, so that Babylon's inverse
//!   (`SphericalHarmonics.FromPolynomial`, constants `0.376127 = 1 / (3
//!   0.886227)`, `0.977204`, `1.16538`, `1.34567`, `0.672834`, times `pi`)
//!   gives back `h` to its six digits.
//! - **What Babylon shades with.** The PBR default
//!   (`PBRBRDFConfiguration.DEFAULT_USE_SPHERICAL_HARMONICS = true`) takes
//!   `polynomial.preScaledHarmonics`: `FromPolynomial`, then
//!   `preScaleForRendering` (times the basis constants), summed by
//!   `computeEnvironmentIrradiance` (`harmonicsFunctions.fx`): `I(n)`.
//!   With `useSphericalHarmonics = false` the shader evaluates `P(n)`
//!   itself, which is `I` filtered by the cosine lobe once more (band
//!   gains 1, 4/9, 1/16 on radiance): blurrier, Babylon's own behaviour.
//! - **Not copied:** Babylon's projection clamps texels at
//!   `MAX_HDRI_VALUE = 4096` and uses the midpoint rule; ours is the exact
//!   projection of the map as stored ([`super::sh_project`]), unclamped.

use super::{three_coefficients, ShCoefficients};
use serde_json::{json, Value};
use std::f64::consts::PI;

/// Sign of each coefficient from three.js's basis to Babylon's (the
/// Condon-Shortley phase and the frame's `-x`; see the module doc).
const SIGNS: [f64; 9] = [1.0, -1.0, 1.0, 1.0, -1.0, -1.0, 1.0, 1.0, 1.0];

/// The clamped cosine's gain over pi, per coefficient: `A_l / pi = 1, 2/3,
/// 1/4` for bands 0, 1, 2.
const COSINE_OVER_PI: [f64; 9] = [
    1.0,
    2.0 / 3.0,
    2.0 / 3.0,
    2.0 / 3.0,
    0.25,
    0.25,
    0.25,
    0.25,
    0.25,
];

/// The names of the polynomial's nine terms, in the `.env` manifest's
/// order.
pub const BABYLON_POLYNOMIAL_TERMS: [&str; 9] = ["x", "y", "z", "xx", "yy", "zz", "yz", "zx", "xy"];

/// Babylon's `SphericalHarmonics` of the input's irradiance, `l00, l1_1,
/// l10, l11, l2_2, l2_1, l20, l21, l22` (RGB each), in Babylon's frame
/// and basis, as its cube-map projection leaves them (irradiance over
/// pi: `sum h_i Y_i(n) = I(n)`), from a projection of at least three
/// bands. glTF `EXT_lights_image_based`'s `irradianceCoefficients` are
/// these times pi.
pub fn babylon_harmonics(sh: &ShCoefficients) -> [[f64; 3]; 9] {
    let t = three_coefficients(sh);
    std::array::from_fn(|i| t[i].map(|v| v * SIGNS[i] * COSINE_OVER_PI[i]))
}

/// Babylon's `SphericalPolynomial.updateFromHarmonics` (exact constants,
/// see the module doc) of harmonics in Babylon's order: the nine terms
/// `x, y, z, xx, yy, zz, yz, zx, xy` ([`BABYLON_POLYNOMIAL_TERMS`]).
pub fn babylon_polynomial_from_harmonics(h: &[[f64; 3]; 9]) -> [[f64; 3]; 9] {
    let k0 = (1.0 / (4.0 * PI)).sqrt();
    let k1 = (2.0 / 3.0) * (3.0 / (4.0 * PI)).sqrt();
    let k20 = 0.25 * (5.0 / (16.0 * PI)).sqrt();
    let k22 = 0.25 * (15.0 / (16.0 * PI)).sqrt();
    let k2 = 0.25 * (15.0 / (4.0 * PI)).sqrt();
    let [l00, l1_1, l10, l11, l2_2, l2_1, l20, l21, l22] = *h;
    use std::array::from_fn;
    [
        from_fn(|c| -k1 * l11[c]),
        from_fn(|c| -k1 * l1_1[c]),
        from_fn(|c| k1 * l10[c]),
        from_fn(|c| k0 * l00[c] - k20 * l20[c] + k22 * l22[c]),
        from_fn(|c| k0 * l00[c] - k20 * l20[c] - k22 * l22[c]),
        from_fn(|c| k0 * l00[c] + 2.0 * k20 * l20[c]),
        from_fn(|c| -k2 * l2_1[c]),
        from_fn(|c| -k2 * l21[c]),
        from_fn(|c| k2 * l2_2[c]),
    ]
}

/// Babylon's `SphericalPolynomial` of the input's irradiance (the `.env`
/// manifest's `irradiance`), in [`BABYLON_POLYNOMIAL_TERMS`]' order.
pub fn babylon_polynomial(sh: &ShCoefficients) -> [[f64; 3]; 9] {
    babylon_polynomial_from_harmonics(&babylon_harmonics(sh))
}

/// The polynomial as the `.env` manifest's `irradiance` object: `{"x":
/// [r, g, b], "y": ..., ...}` in Babylon's order.
pub fn babylon_irradiance_json(polynomial: &[[f64; 3]; 9]) -> Value {
    let mut map = serde_json::Map::new();
    for (name, rgb) in BABYLON_POLYNOMIAL_TERMS.iter().zip(polynomial) {
        map.insert((*name).to_string(), json!(rgb));
    }
    Value::Object(map)
}

/// `sh_babylon.json`: the polynomial (`"polynomial"`, the `.env` form,
/// and `"coefficients"`, its 27 numbers term after term) and the
/// harmonics it stands for, with what they mean.
pub fn babylon_json(sh: &ShCoefficients) -> Value {
    let harmonics = babylon_harmonics(sh);
    let polynomial = babylon_polynomial_from_harmonics(&harmonics);
    let flat: Vec<f64> = polynomial.iter().flatten().copied().collect();
    let harmonics_flat: Vec<f64> = harmonics.iter().flatten().copied().collect();
    json!({
        "format": "Babylon.js SphericalPolynomial (the .env manifest's irradiance)",
        "load": "texture.sphericalPolynomial = SphericalPolynomial.FromArray([data.polynomial.x, data.polynomial.y, data.polynomial.z, data.polynomial.xx, data.polynomial.yy, data.polynomial.zz, data.polynomial.yz, data.polynomial.zx, data.polynomial.xy])",
        "frame": "Babylon world (left-handed, +Y up) = CONVENTIONS.md world with x negated; a right-handed scene (REFLECTIONMAP_OPPOSITEZ) also negates z",
        "order": "x, y, z, xx, yy, zz, yz, zx, xy; RGB each",
        "meaning": "SphericalPolynomial.FromHarmonics of the harmonics below; Babylon's default shading (preScaledHarmonics) then gives I(n) of the irradiance map",
        "polynomial": babylon_irradiance_json(&polynomial),
        "coefficients": flat,
        "harmonics": {
            "order": "l00, l1_1 (y), l10 (z), l11 (x), l2_2 (xy), l2_1 (yz), l20 (3z^2-1), l21 (zx), l22 (x^2-y^2); RGB each",
            "meaning": "SphericalHarmonics with the Condon-Shortley phase after convertIncidentRadianceToIrradiance and convertIrradianceToLambertianRadiance: sum h_i Y_i(n) = I(n); glTF EXT_lights_image_based irradianceCoefficients are these times pi",
            "coefficients": harmonics_flat,
        },
    })
}
