//! `manifest.json`, the index `prefilter` writes into its output folder
//! (CONVENTIONS.md section 5). Paths are relative to the folder. Keys may be
//! added over time; the ones of the convention are never removed or
//! renamed.
//!
//! The manifest is the serialisation of typed values: the kind and layout
//! of each output, the run's method and lobe are enums ([`values`]), the
//! run's settings and the input's grid structs ([`params`]), in the key
//! order manifests have always had, so that a manifest written before
//! them reads, and one written now has the same bytes, but for keys added
//! since, each an `Option` field with `skip_serializing_if` (`simd`, the
//! level that ran, after `cube_rule`).

mod params;
mod provenance;
mod values;

pub use params::{BrdfLutParams, ChainParams, InputGrid, Params, PrefilterParams};
pub use provenance::{ReducedProvenance, ShProvenance, ShSettings};
pub use values::{LobeName, OutputKind, OutputLayout, OutputMethod, RunMethod};

use serde::{Deserialize, Deserializer, Serialize};
use std::path::Path;
use values::whole_as_integer;

/// The whole manifest.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Manifest {
    /// Always `"prefilter"`.
    pub tool: String,
    /// The tool's version.
    pub version: String,
    /// The input file, as given.
    pub input: String,
    /// The method asked for.
    pub method: RunMethod,
    /// The settings of the run.
    pub params: Params,
    /// The face rule of the folder's cube files, [`super::CUBE_RULE`];
    /// `None` in manifests written before the rule, whose cube files are
    /// mirrored in x against it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cube_rule: Option<String>,
    /// The instruction-set level the vector kernels ran at
    /// ([`crate::simd::Level::name`]): metadata, like the outputs'
    /// `seconds`, since every level writes the same bytes; absent in
    /// manifests written before it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub simd: Option<String>,
    /// `--sh-export`: the engines' SH files in the folder.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sh_export: Option<ShExportFiles>,
    /// `--gltf-ibl`: the glTF document and its face images in the
    /// folder; absent without one.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub gltf_ibl: Option<ManifestGltfIbl>,
    /// `--sun auto`: the sun taken out of the maps; absent without one.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sun: Option<ManifestSun>,
    /// Whether the maps were filtered from the input with the sun taken
    /// out (`true` with a sun); absent without one.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub maps_exclude_sun: Option<bool>,
    /// The input map's grid; `null` in manifests written before it (or
    /// with one this version does not read).
    #[serde(default, deserialize_with = "lenient_grid")]
    pub input_grid: Option<InputGrid>,
    /// One entry per output map.
    pub outputs: Vec<ManifestOutput>,
}

/// The manifest's glTF image-based light: the document and its images.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ManifestGltfIbl {
    /// The `.gltf` document's file name.
    pub document: String,
    /// Its RGBD face images, level by level, `+X, -X, +Y, -Y, +Z, -Z`.
    pub images: Vec<String>,
}

/// The manifest's sun: the light and the files it is written to.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ManifestSun {
    /// The light, as `sun.json` holds it.
    #[serde(flatten)]
    pub light: super::sun::Sun,
    /// `sun.json`, `sun_gltf.json` and `sun_three.json`.
    pub files: Vec<String>,
}

/// One output map.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ManifestOutput {
    /// What the output is.
    pub kind: OutputKind,
    /// The shininess of a reflection map, `null` for irradiance; whole
    /// numbers are written without a fraction (`80`, `2.5`).
    #[serde(serialize_with = "whole_as_integer")]
    pub shininess: Option<f64>,
    /// The GGX roughness of a reflection map (`--lobe ggx`); absent for
    /// the other outputs.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub roughness: Option<f64>,
    /// The file (the first face for the faces layout).
    pub path: String,
    /// The six faces in order `+X, -X, +Y, -Y, +Z, -Z`, for the faces layout.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub faces: Option<Vec<String>>,
    /// The method that made it.
    pub method: OutputMethod,
    /// How the file lays its texels out.
    pub layout: OutputLayout,
    /// Width of the written image (an equirect map, a cross, a face).
    pub width: usize,
    /// Height of the written image.
    pub height: usize,
    /// Wall-clock seconds spent filtering (file writing excluded).
    pub seconds: f64,
    /// The bounds tolerance used, `null` when bounds were off.
    #[serde(default)]
    pub bounds_tolerance: Option<f64>,
    /// Lobe evaluations done (input texels looked at).
    #[serde(default)]
    pub evaluations: u64,
    /// Of those, inside the lobe's cone.
    #[serde(default)]
    pub in_cone: u64,
    /// Under `--method auto`, why this output's method was chosen; under
    /// `--method reduced`, the level and its check, or why it declined.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub why: Option<String>,
    /// For SH outputs: bands (under auto the output's own, at most
    /// `--sh-bands`), window, and whether the window applied.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sh: Option<ShProvenance>,
    /// For a reduced output: the pyramid level summed, its side, the check
    /// lattice's side and the error measured there against accurate.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub reduced: Option<ReducedProvenance>,
    /// The tone-mapped PNG preview written beside the map (`--preview`;
    /// the first face for the faces layout).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub preview: Option<String>,
    /// The six preview faces in face order, for the faces layout.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub preview_faces: Option<Vec<String>>,
    /// For a `reflection_chain` (one KTX2 or DDS cube map of several
    /// levels): what each level holds, level 0 first.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub levels: Option<Vec<ChainLevel>>,
}

/// One level of a `reflection_chain` output.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ChainLevel {
    /// The level, 0 the largest.
    pub level: usize,
    /// Its face side, `max(1, N >> level)`.
    pub size: usize,
    /// The Phong shininess it is filtered with; `null` for an unfiltered
    /// level 0 (`--exclude-base`).
    #[serde(serialize_with = "whole_as_integer")]
    pub shininess: Option<f64>,
    /// The GGX roughness it is filtered with (`--lobe ggx`; 0 for the
    /// unfiltered level 0); absent for a Phong chain.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub roughness: Option<f64>,
    /// The method that made it (`"none"` for an unfiltered level 0).
    pub method: OutputMethod,
    /// Wall-clock seconds spent filtering it.
    pub seconds: f64,
    /// Under `--method auto`, why the method was chosen, with its error
    /// estimate; under `--method reduced`, the level and its check, or why
    /// it declined.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub why: Option<String>,
    /// For an SH level, as [`ManifestOutput::sh`]: its bands (under auto
    /// the level's own), window, and whether the window applied.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sh: Option<ShProvenance>,
    /// For a reduced level, as [`ManifestOutput::reduced`].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub reduced: Option<ReducedProvenance>,
}

impl ManifestOutput {
    /// Every file of the output: its map (or six faces) and its preview.
    pub fn files(&self) -> Vec<&str> {
        fn one_or_six<'a>(first: Option<&'a str>, six: &'a Option<Vec<String>>) -> Vec<&'a str> {
            match six {
                Some(faces) => faces.iter().map(String::as_str).collect(),
                None => first.into_iter().collect(),
            }
        }
        let mut files = one_or_six(Some(&self.path), &self.faces);
        files.extend(one_or_six(self.preview.as_deref(), &self.preview_faces));
        files
    }
}

/// The input grid, or `None` for one this version does not read (the
/// manifest still reads: folder comparison needs only the outputs).
fn lenient_grid<'de, D: Deserializer<'de>>(d: D) -> Result<Option<InputGrid>, D::Error> {
    let value = serde_json::Value::deserialize(d)?;
    Ok(serde_json::from_value(value).ok())
}

/// `--sh-export`'s files: one name as a string, the shape of manifests
/// written before the other engines (`"sh_three.json"`), several as a list
/// in the order written; both shapes are read back.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum ShExportFiles {
    /// One file.
    One(String),
    /// Several.
    Many(Vec<String>),
}

impl ShExportFiles {
    /// The shape for `names`: `None` for none, a string for one.
    pub fn from_names(mut names: Vec<String>) -> Option<ShExportFiles> {
        match names.len() {
            0 => None,
            1 => names.pop().map(ShExportFiles::One),
            _ => Some(ShExportFiles::Many(names)),
        }
    }

    /// The file names.
    pub fn names(&self) -> &[String] {
        match self {
            ShExportFiles::One(name) => std::slice::from_ref(name),
            ShExportFiles::Many(names) => names,
        }
    }
}

impl Manifest {
    /// Pretty JSON with a final newline.
    pub fn to_json(&self) -> String {
        let mut text = serde_json::to_string_pretty(self).expect("a manifest always serialises");
        text.push('\n');
        text
    }

    /// The side files beside the maps: the SH exports, the glTF light's
    /// files and the sun's files.
    pub fn side_files(&self) -> impl Iterator<Item = &str> {
        self.sh_export
            .iter()
            .flat_map(|e| e.names().iter().map(String::as_str))
            .chain(self.gltf_ibl.iter().flat_map(|g| {
                std::iter::once(g.document.as_str()).chain(g.images.iter().map(String::as_str))
            }))
            .chain(
                self.sun
                    .iter()
                    .flat_map(|s| s.files.iter().map(String::as_str)),
            )
    }

    /// Reads a manifest back.
    pub fn read(path: &Path) -> Result<Manifest, super::IoError> {
        let text = std::fs::read_to_string(path).map_err(|source| super::IoError::Open {
            path: path.to_path_buf(),
            source,
        })?;
        serde_json::from_str(&text).map_err(|e| super::IoError::Decode {
            path: path.to_path_buf(),
            detail: format!("not a prefilter manifest: {e}"),
        })
    }
}

#[cfg(test)]
mod tests;
