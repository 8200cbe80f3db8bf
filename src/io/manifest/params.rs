//! The manifest's `params` and `input_grid`: the settings of the run and
//! the input's grid, as typed values whose fields are in the order the
//! manifest has always listed them (alphabetical, as the JSON object they
//! were first written from sorted them).

use super::values::{format_name, layout_name, whole_list, LobeName};
use crate::io::{Format, Layout};
use serde::{Deserialize, Deserializer, Serialize, Serializer};

/// The settings of a run: `prefilter`'s, or, in a manifest this version
/// does not know (a hand-written one, one of an older or newer tool), the
/// object as it is.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum Params {
    /// A `prefilter` run's settings.
    Prefilter(Box<PrefilterParams>),
    /// Any other object, kept as read.
    Other(serde_json::Map<String, serde_json::Value>),
}

impl Default for Params {
    fn default() -> Params {
        Params::Other(serde_json::Map::new())
    }
}

/// A `prefilter` run's settings.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PrefilterParams {
    /// The BC6H encoder's quality (`--bc6h-quality`: `fast`, `normal`,
    /// `slow`), present only when `encode` is `bc6h`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub bc6h_quality: Option<String>,
    /// The bounds tolerance, `null` when bounds are off.
    pub bounds_tolerance: Option<f64>,
    /// The `--brdf-lut` table, when one is written.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub brdf_lut: Option<BrdfLutParams>,
    /// The texel encoding of KTX2 and DDS maps (`--encode`: `f32`,
    /// `f16`, `rgb9e5`, `r11g11b10`, `bc6h`); absent for EXR and HDR maps, whose
    /// texels `half` describes, and in manifests written before it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub encode: Option<String>,
    /// The maps' file format.
    #[serde(with = "format_name")]
    pub format: Format,
    /// Half-float texels.
    pub half: bool,
    /// Whether the irradiance map is written.
    pub irradiance: bool,
    /// The maps' layout.
    #[serde(with = "layout_name")]
    pub layout: Layout,
    /// The reflection lobe.
    pub lobe: LobeName,
    /// The error target of auto and reduced.
    pub max_error: f64,
    /// The chain, when the reflections are one.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mip_chain: Option<ChainParams>,
    /// PNG previews beside the maps.
    pub preview: bool,
    /// RGB9E5 texels.
    pub rgb9e5: bool,
    /// The GGX maps' roughness (empty beside a chain); absent for Phong.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub roughness: Option<Vec<f64>>,
    /// Non-finite and negative input values set to 0.
    pub sanitize: bool,
    /// The SH settings.
    pub sh: super::ShSettings,
    /// The Phong maps' shininess, whole numbers without a fraction
    /// (empty beside a chain or with GGX).
    #[serde(serialize_with = "whole_list")]
    pub shininess: Vec<f64>,
    /// The output side asked for, `null` for each lobe's default.
    pub size: Option<usize>,
    /// Worker threads (metadata: the bytes do not depend on it).
    pub threads: usize,
    /// The Zstandard level of KTX2 supercompression (`--zstd`), when one
    /// was given; absent otherwise, and in manifests written before it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub zstd: Option<u8>,
}

/// The `--brdf-lut` table's entry in `params`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BrdfLutParams {
    /// What each channel holds.
    pub channels: String,
    /// The path as given.
    pub path: String,
    /// Its side.
    pub size: usize,
    /// Where each texel is on the table's axes.
    pub texels: String,
}

impl BrdfLutParams {
    /// The entry of a table of `size x size` at `path`.
    pub fn new(path: String, size: usize) -> BrdfLutParams {
        BrdfLutParams {
            channels: "R scale of F0, G bias, B 0, A 1 (GGX, height-correlated Smith)".into(),
            path,
            size,
            texels: "column i at n.v = (i + 0.5) / W, row j (top first) at roughness (j + 0.5) / H"
                .into(),
        }
    }
}

/// A chain's entry in `params`: its levels' lobes and the ladder that
/// chose them.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ChainParams {
    /// Level 0 is the input resampled.
    pub exclude_base: bool,
    /// Levels.
    pub levels: usize,
    /// A GGX chain's roughness per level.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub roughness: Option<Vec<f64>>,
    /// A GGX chain's ladder, as [`crate::pipeline::RoughnessLadder`]
    /// describes it or `typed: --roughness`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub roughness_ladder: Option<String>,
    /// A Phong chain's shininess per level (empty for GGX).
    pub shininess: Vec<f64>,
    /// Side of level 0.
    pub size: usize,
}

/// The input map's grid.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum InputGrid {
    /// An equirect map of `width x height`.
    Equirect {
        /// Width.
        width: usize,
        /// Height.
        height: usize,
    },
    /// A cube of faces `size x size`.
    Cube {
        /// Face side.
        size: usize,
    },
}

/// `input_grid` as written: `{"height", "layout", "width"}` or
/// `{"layout", "size"}`, in that order.
#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct GridFields {
    #[serde(default, skip_serializing_if = "Option::is_none")]
    height: Option<usize>,
    layout: String,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    size: Option<usize>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    width: Option<usize>,
}

impl Serialize for InputGrid {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        let fields = match *self {
            InputGrid::Equirect { width, height } => GridFields {
                height: Some(height),
                layout: "equirect".into(),
                size: None,
                width: Some(width),
            },
            InputGrid::Cube { size } => GridFields {
                height: None,
                layout: "cube".into(),
                size: Some(size),
                width: None,
            },
        };
        fields.serialize(s)
    }
}

impl<'de> Deserialize<'de> for InputGrid {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<InputGrid, D::Error> {
        let f = GridFields::deserialize(d)?;
        match (f.layout.as_str(), f.width, f.height, f.size) {
            ("equirect", Some(width), Some(height), None) => {
                Ok(InputGrid::Equirect { width, height })
            }
            ("cube", None, None, Some(size)) => Ok(InputGrid::Cube { size }),
            _ => Err(serde::de::Error::custom(
                "input_grid: an equirect width and height, or a cube size",
            )),
        }
    }
}

impl From<crate::envmap::Grid> for InputGrid {
    fn from(grid: crate::envmap::Grid) -> InputGrid {
        match grid {
            crate::envmap::Grid::Equirect { width, height } => {
                InputGrid::Equirect { width, height }
            }
            crate::envmap::Grid::Cube { size } => InputGrid::Cube { size },
        }
    }
}

impl From<serde_json::Map<String, serde_json::Value>> for Params {
    /// `prefilter`'s settings when the object is theirs, else the object.
    fn from(map: serde_json::Map<String, serde_json::Value>) -> Params {
        serde_json::from_value(serde_json::Value::Object(map)).unwrap_or_default()
    }
}
