//! A glTF 2.0 document holding one image-based light by the
//! `EXT_lights_image_based` extension (issue 26; docs/engines.md): the
//! document `prefilter --gltf-ibl FILE.gltf` writes beside its face images.
//!
//! # Rules
//! - The document is the least glTF 2.0 that carries the light: `asset`
//!   (`version "2.0"`, the generator), `extensionsUsed`, the root
//!   extension's `lights` (one light), one scene referencing it
//!   (`scenes[0].extensions.EXT_lights_image_based.light = 0`, `scene
//!   0`), and one `images` entry per face of every level, `uri` relative
//!   to the document and `mimeType "image/png"`. No buffers, nodes or
//!   meshes: a viewer adds the document's scene to its own.
//! - The light holds `irradianceCoefficients` (9 rows of RGB, in the order
//!   `l00, l1-1, l10, l11, l2-2, l2-1, l20, l21, l22`), `specularImageSize`
//!   (level 0's side), `specularImages` (per level the six image indices
//!   in the order `+X, -X, +Y, -Y, +Z, -Z`), `intensity` and `rotation`.
//! - `intensity` is always written, though the extension's schema makes it
//!   optional with the default 1: Babylon's loader, the extension's
//!   reference reader, scales the coefficients by it unconditionally
//!   (`sphericalHarmonics.scaleInPlace(light.intensity)` in
//!   `packages/dev/loaders/src/glTF/2.0/Extensions/EXT_lights_image_based.ts`),
//!   which turns a missing one into NaN. `rotation` is written as the
//!   identity `[0, 0, 0, 1]` (x, y, z, w), the schema's default: the
//!   coefficients and faces are already in the reader's frame.
//! - Numbers are written as `serde_json` writes an `f64` (the shortest
//!   text that reads back to the same value), so the bytes depend only on
//!   the values. A non-finite coefficient cannot be written (JSON has no
//!   NaN): it is an error naming it.
//! - The document does not say how the coefficients are scaled or which
//!   roughness each level holds: the extension leaves both to the reader,
//!   and the values written are those Babylon's loader expects (the
//!   caller's business; docs/engines.md).

use super::rgbd::RgbdLoss;
use crate::envmap::{EnvMap, Grid};
use serde::Serialize;
use std::fmt;
use std::path::Path;

/// The faces' names in a file name, in the order `+X, -X, +Y, -Y, +Z,
/// -Z` (as the faces layout names them).
pub const FACE_NAMES: [&str; 6] = ["px", "nx", "py", "ny", "pz", "nz"];

/// Whether `name` can name a document: a plain file name (no folder)
/// ending in `.gltf` (any case), with a stem.
pub fn is_document_name(name: &str) -> bool {
    let path = Path::new(name);
    let mut parts = path.components();
    let plain = matches!(
        (parts.next(), parts.next()),
        (Some(std::path::Component::Normal(_)), None)
    );
    let gltf = path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("gltf"));
    let stem = path.file_stem().is_some_and(|s| !s.is_empty());
    plain && gltf && stem
}

/// The face images of a document named `name` with `levels` levels:
/// `STEM_M_FACE.png` beside it (`ibl_0_px.png`, ...), level by level.
pub fn face_image_names(name: &str, levels: usize) -> Vec<[String; 6]> {
    let stem = Path::new(name)
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    (0..levels)
        .map(|m| std::array::from_fn(|k| format!("{stem}_{m}_{}.png", FACE_NAMES[k])))
        .collect()
}

/// The six RGBD PNG images (`+X, -X, +Y, -Y, +Z, -Z`) of a cube `level`
/// as Babylon's loader uploads them ([`super::babylon_faces`]: the
/// `.env` file's faces), and what RGBD could not hold.
pub fn rgbd_faces(level: &EnvMap) -> Result<([Vec<u8>; 6], RgbdLoss), GltfIblError> {
    let Grid::Cube { size: n } = level.grid() else {
        return Err(GltfIblError::NotACube);
    };
    Ok((
        super::babylon_faces(n, level.texels()),
        RgbdLoss::of(level.texels()),
    ))
}

/// The extension's name, as glTF spells it.
pub const EXTENSION: &str = "EXT_lights_image_based";

/// One image-based light and the faces it references.
#[derive(Clone, Debug, PartialEq)]
pub struct GltfIbl {
    /// The light's name.
    pub name: String,
    /// What wrote the document (`asset.generator`).
    pub generator: String,
    /// Irradiance coefficients, 9 rows of RGB in the extension's order.
    pub irradiance_coefficients: [[f64; 3]; 9],
    /// The brightness multiplier the reader applies.
    pub intensity: f64,
    /// Level 0's side in texels.
    pub specular_image_size: usize,
    /// Per level, the six faces' URIs relative to the document, in the
    /// order `+X, -X, +Y, -Y, +Z, -Z`.
    pub levels: Vec<[String; 6]>,
}

/// Why a light cannot be written as a document.
#[derive(Clone, Debug, PartialEq)]
pub enum GltfIblError {
    /// A coefficient (row, channel) or the intensity is NaN or infinite.
    NotFinite(String),
    /// The light has no level.
    NoLevels,
    /// A level that is not a cube map.
    NotACube,
}

impl fmt::Display for GltfIblError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            GltfIblError::NotFinite(what) => write!(f, "{what} is not finite"),
            GltfIblError::NoLevels => write!(f, "the light has no specular level"),
            GltfIblError::NotACube => write!(f, "a specular level is not a cube map"),
        }
    }
}

impl std::error::Error for GltfIblError {}

#[derive(Serialize)]
#[serde(rename_all = "camelCase")]
struct Document<'a> {
    asset: Asset<'a>,
    extensions_used: [&'static str; 1],
    extensions: RootExtensions<'a>,
    scene: usize,
    scenes: [Scene; 1],
    images: Vec<Image<'a>>,
}

#[derive(Serialize)]
struct Asset<'a> {
    generator: &'a str,
    version: &'static str,
}

#[derive(Serialize)]
struct RootExtensions<'a> {
    #[serde(rename = "EXT_lights_image_based")]
    lights_image_based: Lights<'a>,
}

#[derive(Serialize)]
struct Lights<'a> {
    lights: [Light<'a>; 1],
}

#[derive(Serialize)]
#[serde(rename_all = "camelCase")]
struct Light<'a> {
    name: &'a str,
    intensity: f64,
    rotation: [f64; 4],
    irradiance_coefficients: &'a [[f64; 3]; 9],
    specular_image_size: usize,
    specular_images: Vec<[usize; 6]>,
}

#[derive(Serialize)]
struct Scene {
    extensions: SceneExtensions,
}

#[derive(Serialize)]
struct SceneExtensions {
    #[serde(rename = "EXT_lights_image_based")]
    lights_image_based: SceneLight,
}

#[derive(Serialize)]
struct SceneLight {
    light: usize,
}

#[derive(Serialize)]
#[serde(rename_all = "camelCase")]
struct Image<'a> {
    uri: &'a str,
    mime_type: &'static str,
}

/// The document of `ibl` as pretty-printed JSON text ending in a newline
/// (module rules).
pub fn gltf_ibl_document(ibl: &GltfIbl) -> Result<String, GltfIblError> {
    if ibl.levels.is_empty() {
        return Err(GltfIblError::NoLevels);
    }
    for (row, rgb) in ibl.irradiance_coefficients.iter().enumerate() {
        for (c, v) in rgb.iter().enumerate() {
            if !v.is_finite() {
                return Err(GltfIblError::NotFinite(format!(
                    "irradiance coefficient {row} channel {c}"
                )));
            }
        }
    }
    if !ibl.intensity.is_finite() {
        return Err(GltfIblError::NotFinite("the intensity".into()));
    }
    let images = ibl
        .levels
        .iter()
        .flatten()
        .map(|uri| Image {
            uri,
            mime_type: "image/png",
        })
        .collect();
    let specular_images = (0..ibl.levels.len())
        .map(|m| std::array::from_fn(|k| 6 * m + k))
        .collect();
    let document = Document {
        asset: Asset {
            generator: &ibl.generator,
            version: "2.0",
        },
        extensions_used: [EXTENSION],
        extensions: RootExtensions {
            lights_image_based: Lights {
                lights: [Light {
                    name: &ibl.name,
                    intensity: ibl.intensity,
                    rotation: [0.0, 0.0, 0.0, 1.0],
                    irradiance_coefficients: &ibl.irradiance_coefficients,
                    specular_image_size: ibl.specular_image_size,
                    specular_images,
                }],
            },
        },
        scene: 0,
        scenes: [Scene {
            extensions: SceneExtensions {
                lights_image_based: SceneLight { light: 0 },
            },
        }],
        images,
    };
    let mut text = serde_json::to_string_pretty(&document).expect("plain values serialise");
    text.push('\n');
    Ok(text)
}
