//! The `prefilter` job: what one run writes, in types that hold only
//! valid runs. A reflection set is Phong or GGX, never both; a chain is a
//! ladder of lobes whose kind (cmft's gloss ladder, a named roughness
//! ladder, a typed list) is an enum; float32, half floats, RGB9E5,
//! R11G11B10 and BC6H (with its encoder's quality) are one choice of
//! texels. [`super::PrefilterRequest::validate`] builds one from
//! the loose settings a command line gives.

use super::super::RoughnessLadder;
use crate::io::{Bc6hQuality, Format, Layout, TexelFormat, ZstdLevel};
use crate::prefilter::{Lobe, Options, ShEngine};
use std::path::PathBuf;

/// A lobe parameter as the user typed it (the text names the file) and
/// its value: a shininess (`reflection_s<text>`) or a roughness
/// (`reflection_r<text>`).
#[derive(Clone, Debug, PartialEq)]
pub struct Typed {
    /// The value: a shininess `> 0`, or a roughness in `[0, 1]`.
    pub value: f64,
    /// As typed, e.g. `80` or `2.5`.
    pub text: String,
}

/// Why a typed value is no shininess or roughness.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum TypedError {
    /// Not a number at all.
    #[error("{0:?} is not a number")]
    NotANumber(String),
    /// A shininess that parses as infinity (`1e400`).
    #[error("{0} is not a finite shininess")]
    InfiniteShininess(String),
    /// A shininess of 0 or less.
    #[error("{0} is not a shininess above 0")]
    ShininessNotAbove0(String),
    /// A roughness outside `[0, 1]` (NaN and the infinities included).
    #[error("{0} is not a roughness in [0, 1]")]
    RoughnessOutside(String),
}

impl Typed {
    /// A shininess as typed: any finite number above 0.
    pub fn shininess(text: &str) -> Result<Typed, TypedError> {
        let text = text.trim();
        let value: f64 = text
            .parse()
            .map_err(|_| TypedError::NotANumber(text.into()))?;
        // `1e400` parses as infinity: saying it is not above 0 would puzzle.
        if !value.is_finite() {
            return Err(TypedError::InfiniteShininess(text.into()));
        }
        if value <= 0.0 {
            return Err(TypedError::ShininessNotAbove0(text.into()));
        }
        Ok(Typed {
            value,
            text: text.into(),
        })
    }

    /// A perceptual roughness as typed: a number in `[0, 1]`.
    pub fn roughness(text: &str) -> Result<Typed, TypedError> {
        let text = text.trim();
        let value: f64 = text
            .parse()
            .map_err(|_| TypedError::NotANumber(text.into()))?;
        if !(0.0..=1.0).contains(&value) {
            return Err(TypedError::RoughnessOutside(text.into()));
        }
        Ok(Typed {
            value,
            text: text.into(),
        })
    }
}

/// The shininess list a run without one writes, as typed.
pub const DEFAULT_SHININESS: &str = "10,80,320";

/// The roughness list a GGX run without one writes, as typed.
pub const DEFAULT_ROUGHNESS: &str = "0.25,0.5,1";

/// The side of a chain's level 0 when none is given (cmft's and the glTF
/// IBL sampler's usual 256).
pub const DEFAULT_CHAIN_SIZE: usize = 256;

/// cmft's gloss scale and bias, the default Phong ladder's.
pub const DEFAULT_GLOSS: Gloss = Gloss {
    scale: 10.0,
    bias: 1.0,
};

/// The reflection lobe family of a run.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LobeKind {
    /// Normalised Phong, one shininess per map.
    Phong,
    /// Split-sum GGX, one perceptual roughness per map.
    Ggx,
}

impl LobeKind {
    /// Both, in the order `--help` lists them.
    pub const ALL: [LobeKind; 2] = [LobeKind::Phong, LobeKind::Ggx];

    /// The name the tools and the manifest give it.
    pub fn name(self) -> &'static str {
        match self {
            LobeKind::Phong => "phong",
            LobeKind::Ggx => "ggx",
        }
    }
}

/// The lobe parameter a list holds.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LobeParam {
    /// Phong's shininess.
    Shininess,
    /// GGX's perceptual roughness.
    Roughness,
}

impl LobeParam {
    /// `shininess` or `roughness`.
    pub fn name(self) -> &'static str {
        match self {
            LobeParam::Shininess => "shininess",
            LobeParam::Roughness => "roughness",
        }
    }
}

/// The reflection maps a run writes.
#[derive(Clone, Debug, PartialEq)]
pub enum Reflections {
    /// One Phong map per shininess, `reflection_s<text>`, each value once.
    Phong(Vec<Typed>),
    /// One GGX map per roughness, `reflection_r<text>`, each value once.
    Ggx(Vec<Typed>),
    /// One KTX2 or DDS cube map of reflection levels.
    Chain(MipChain),
}

impl Reflections {
    /// The single maps and their names (none for a chain).
    pub fn maps(&self) -> Vec<(Lobe, String)> {
        match self {
            Reflections::Phong(list) => list
                .iter()
                .map(|s| {
                    (
                        Lobe::Phong { shininess: s.value },
                        format!("reflection_s{}", s.text),
                    )
                })
                .collect(),
            Reflections::Ggx(list) => list
                .iter()
                .map(|r| {
                    (
                        Lobe::Ggx { roughness: r.value },
                        format!("reflection_r{}", r.text),
                    )
                })
                .collect(),
            Reflections::Chain(_) => Vec::new(),
        }
    }

    /// The chain, if the reflections are one.
    pub fn chain(&self) -> Option<&MipChain> {
        match self {
            Reflections::Chain(chain) => Some(chain),
            _ => None,
        }
    }

    /// The lobe family.
    pub fn kind(&self) -> LobeKind {
        match self {
            Reflections::Phong(_) => LobeKind::Phong,
            Reflections::Ggx(_) => LobeKind::Ggx,
            Reflections::Chain(chain) => chain.ladder.kind(),
        }
    }
}

/// cmft's gloss ladder: `s_m = 2^(scale (1 - m / (M - 1)) + bias)`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Gloss {
    /// cmft's gloss scale.
    pub scale: f64,
    /// cmft's gloss bias.
    pub bias: f64,
}

/// What level `m` of a chain holds.
#[derive(Clone, Debug, PartialEq)]
pub enum ChainLadder {
    /// Phong levels on cmft's gloss ladder.
    Gloss {
        /// Levels.
        count: usize,
        /// Its scale and bias.
        gloss: Gloss,
    },
    /// Phong levels of a typed shininess list, one per level, largest
    /// first.
    Shininess(Vec<f64>),
    /// GGX levels on an engine's ladder ([`RoughnessLadder`]).
    Roughness {
        /// Levels.
        count: usize,
        /// The ladder.
        ladder: RoughnessLadder,
    },
    /// GGX levels of a typed roughness list, one per level, smallest
    /// first.
    TypedRoughness(Vec<f64>),
    /// GGX levels on Babylon.js's rule for a shader lod scale
    /// ([`crate::pipeline::babylon_lod_roughness`]): what glTF
    /// `EXT_lights_image_based` files hold (`--gltf-ibl`).
    BabylonLod {
        /// Levels.
        count: usize,
        /// Side of level 0.
        size: usize,
        /// The shader's `lodGenerationScale`.
        lod_scale: f64,
    },
}

impl ChainLadder {
    /// The lobe of each level, level 0 first.
    pub fn lobes(&self) -> Vec<Lobe> {
        match self {
            ChainLadder::Gloss { count, gloss } => {
                MipChain::gloss_ladder(*count, gloss.scale, gloss.bias)
                    .into_iter()
                    .map(|shininess| Lobe::Phong { shininess })
                    .collect()
            }
            ChainLadder::Shininess(list) => list
                .iter()
                .map(|&shininess| Lobe::Phong { shininess })
                .collect(),
            ChainLadder::Roughness { count, ladder } => ladder
                .levels(*count)
                .into_iter()
                .map(|roughness| Lobe::Ggx { roughness })
                .collect(),
            ChainLadder::TypedRoughness(list) => list
                .iter()
                .map(|&roughness| Lobe::Ggx { roughness })
                .collect(),
            ChainLadder::BabylonLod {
                count,
                size,
                lod_scale,
            } => (0..*count)
                .map(|m| Lobe::Ggx {
                    roughness: crate::pipeline::babylon_lod_roughness(m, *size, *lod_scale),
                })
                .collect(),
        }
    }

    /// The lobe family of the levels.
    pub fn kind(&self) -> LobeKind {
        match self {
            ChainLadder::Gloss { .. } | ChainLadder::Shininess(_) => LobeKind::Phong,
            ChainLadder::Roughness { .. }
            | ChainLadder::TypedRoughness(_)
            | ChainLadder::BabylonLod { .. } => LobeKind::Ggx,
        }
    }
}

/// A reflection chain: level `m` of one cube map holds the reflection map
/// of the ladder's lobe `m` at side `max(1, size >> m)`, each level
/// filtered from the full input on its own grid.
#[derive(Clone, Debug, PartialEq)]
pub struct MipChain {
    /// Side of level 0.
    pub size: usize,
    /// What each level holds.
    pub ladder: ChainLadder,
    /// Level 0 is the input itself resampled, unfiltered (cmft's
    /// `--excludeBase`).
    pub exclude_base: bool,
}

impl MipChain {
    /// cmft's gloss ladder for `count` levels:
    /// `s_m = 2^(scale (1 - m / (count - 1)) + bias)` (`2^(scale + bias)`
    /// for a single level).
    pub fn gloss_ladder(count: usize, scale: f64, bias: f64) -> Vec<f64> {
        (0..count)
            .map(|m| {
                let t = if count > 1 {
                    m as f64 / (count - 1) as f64
                } else {
                    0.0
                };
                (scale * (1.0 - t) + bias).exp2()
            })
            .collect()
    }

    /// Levels down to 4x4 (at least one): 7 for a side of 256.
    pub fn default_count(size: usize) -> usize {
        (0..usize::BITS as usize)
            .take_while(|&m| size >> m >= 4)
            .count()
            .max(1)
    }
}

/// How the written maps store their texels.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Texels {
    /// 32-bit floats (RGBE for `.hdr`).
    Float,
    /// Half floats (EXR, KTX2, DDS).
    Half,
    /// `E5B9G9R9` shared exponent (KTX2, DDS); negatives become 0, with
    /// a warning.
    Rgb9e5,
    /// `B10G11R11` small floats (KTX2, DDS), correctly rounded;
    /// negatives become 0 and values above the maxima are clamped, each
    /// with a warning.
    R11g11b10,
    /// BC6H unsigned blocks (KTX2, DDS) at an encoder quality; negatives
    /// become 0 and values above 65504 are clamped, each with a warning.
    Bc6h(Bc6hQuality),
}

impl Texels {
    /// How a container stores a texel of this encoding.
    pub fn texel_format(self) -> TexelFormat {
        match self {
            Texels::Float => TexelFormat::Rgba32F,
            Texels::Half => TexelFormat::Rgba16F,
            Texels::Rgb9e5 => TexelFormat::Rgb9e5,
            Texels::R11g11b10 => TexelFormat::R11g11b10,
            Texels::Bc6h(quality) => TexelFormat::Bc6h(quality),
        }
    }

    /// Whether the encoding packs RGB into one word or a BC6H block,
    /// which only KTX2 and DDS hold (and which hold no negatives).
    pub fn is_packed(self) -> bool {
        matches!(self, Texels::Rgb9e5 | Texels::R11g11b10 | Texels::Bc6h(_))
    }

    /// The encoding's name on the command line and in messages: `f32`,
    /// `f16`, `rgb9e5`, `r11g11b10`, `bc6h`.
    pub fn name(self) -> &'static str {
        match self {
            Texels::Float => "f32",
            Texels::Half => "f16",
            Texels::Rgb9e5 => "rgb9e5",
            Texels::R11g11b10 => "r11g11b10",
            Texels::Bc6h(_) => "bc6h",
        }
    }
}

/// The split-sum DFG table a run writes beside its maps
/// ([`crate::prefilter::dfg_table`]): red the scale and green the bias of
/// `F0`, blue 0, alpha 1, as `.exr` (float32) or 16-bit `.png` (linear
/// codes). Inside the output folder it is staged with the maps (all or
/// nothing); elsewhere it is written atomically once they are in place.
#[derive(Clone, Debug, PartialEq)]
pub struct BrdfLut {
    /// Where it goes: `.exr` or `.png`.
    pub path: PathBuf,
    /// Its side: `size x size` texels.
    pub size: usize,
}

/// Everything one `prefilter` run needs.
#[derive(Clone, Debug)]
pub struct PrefilterJob {
    /// The probe.
    pub input: PathBuf,
    /// Its layout, or `None` to detect it from the aspect.
    pub input_layout: Option<Layout>,
    /// Where the outputs go (created if missing).
    pub out_dir: PathBuf,
    /// The method and its bounds.
    pub options: Options,
    /// Whether to write the irradiance map.
    pub irradiance: bool,
    /// The reflection maps, or chain.
    pub reflections: Reflections,
    /// Output side `N` for every map, or `None` for each lobe's default.
    pub size: Option<usize>,
    /// Layout of the written maps ([`Layout::Cube`] for a container).
    pub layout: Layout,
    /// The file format.
    pub format: Format,
    /// How texels are stored.
    pub texels: Texels,
    /// KTX2 only: every file's levels Zstandard frames at this level
    /// (`supercompressionScheme` 2), or `None` for uncompressed levels.
    pub zstd: Option<ZstdLevel>,
    /// Replace NaN, infinite and negative input values by 0 instead of
    /// refusing (NaN, infinite) or warning (negative).
    pub sanitize: bool,
    /// Also write a tone-mapped `.png` beside every map.
    pub preview: bool,
    /// Worker threads in use (recorded in the manifest).
    pub threads: usize,
    /// Also write the input's SH coefficients, with the SH options' number
    /// of bands, to this file.
    pub sh_coefficients: Option<PathBuf>,
    /// Also write each engine's 3-band irradiance probe (`sh_three.json`,
    /// `sh_filament.json`, `sh_babylon.json`, `sh_unity.json`) into the output folder: no
    /// engine twice, in [`ShEngine::ALL`]'s order.
    pub sh_exports: Vec<ShEngine>,
    /// Also write a glTF `EXT_lights_image_based` document of this name
    /// (a plain `.gltf` name) into the output folder, with its RGBD face
    /// images beside it ([`crate::io::gltf_ibl`]); the chain's levels are
    /// then on Babylon's glTF rule ([`ChainLadder::BabylonLod`]).
    pub gltf_ibl: Option<String>,
    /// Also write the split-sum DFG table.
    pub brdf_lut: Option<BrdfLut>,
    /// `--sun auto`: take the sun out of the input at this threshold
    /// ([`crate::sun::find`]) and filter the residual; `None` for `--sun
    /// off`.
    pub sun: Option<f64>,
}

impl PrefilterJob {
    /// Whether texels are half floats.
    pub fn half(&self) -> bool {
        self.texels == Texels::Half
    }

    /// Whether texels are RGB9E5.
    pub fn rgb9e5(&self) -> bool {
        self.texels == Texels::Rgb9e5
    }
}
