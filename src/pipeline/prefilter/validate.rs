//! The rules a `prefilter` run must follow beyond each value's own range,
//! checked once here for every caller: a [`PrefilterRequest`] (loose
//! settings, as a command line gives them) becomes a [`PrefilterJob`] or
//! the first rule it breaks, as an [`InvalidJob`]. The messages name the
//! settings in the library's words; the `prefilter` binary names its
//! flags instead.

use super::super::RoughnessLadder;
use super::job::{
    BrdfLut, ChainLadder, Gloss, LobeKind, LobeParam, MipChain, PrefilterJob, Reflections, Texels,
    Typed, DEFAULT_CHAIN_SIZE, DEFAULT_GLOSS, DEFAULT_ROUGHNESS, DEFAULT_SHININESS,
};
use crate::io::{self, Format, Layout, ZstdLevel};
use crate::prefilter::{Options, ShEngine};
use std::path::PathBuf;

/// A `prefilter` run as asked for: every setting, the lists as given
/// (`None` where not given, so that the defaults apply), not yet checked
/// against each other.
#[derive(Clone, Debug)]
pub struct PrefilterRequest {
    /// The probe.
    pub input: PathBuf,
    /// Its layout, or `None` to detect it.
    pub input_layout: Option<Layout>,
    /// The output folder.
    pub out_dir: PathBuf,
    /// The method and its settings.
    pub options: Options,
    /// Whether to write the irradiance map.
    pub irradiance: bool,
    /// The reflection lobe.
    pub lobe: LobeKind,
    /// The shininess list given, or `None` for [`DEFAULT_SHININESS`].
    pub shininess: Option<Vec<Typed>>,
    /// The roughness list given, or `None` for [`DEFAULT_ROUGHNESS`].
    pub roughness: Option<Vec<Typed>>,
    /// The engine ladder of a GGX chain, if one is named.
    pub roughness_ladder: Option<RoughnessLadder>,
    /// Output side, or `None` for each lobe's default.
    pub size: Option<usize>,
    /// Layout of the written maps, or `None` for the format's.
    pub layout: Option<Layout>,
    /// The file format.
    pub format: Format,
    /// How texels are stored.
    pub texels: Texels,
    /// See [`PrefilterJob::zstd`].
    pub zstd: Option<ZstdLevel>,
    /// One chain of levels instead of one map per lobe.
    pub mip_chain: Option<ChainRequest>,
    /// See [`PrefilterJob::sanitize`].
    pub sanitize: bool,
    /// See [`PrefilterJob::preview`].
    pub preview: bool,
    /// See [`PrefilterJob::threads`].
    pub threads: usize,
    /// See [`PrefilterJob::sh_coefficients`].
    pub sh_coefficients: Option<PathBuf>,
    /// See [`PrefilterJob::sh_exports`] (any order, repeats allowed).
    pub sh_exports: Vec<ShEngine>,
    /// See [`PrefilterJob::sun`].
    pub sun: Option<f64>,
    /// See [`PrefilterJob::brdf_lut`].
    pub brdf_lut: Option<BrdfLut>,
    /// See [`PrefilterJob::gltf_ibl`].
    pub gltf_ibl: Option<String>,
}

/// A chain as asked for.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ChainRequest {
    /// Side of level 0, or `None` for [`DEFAULT_CHAIN_SIZE`] (the
    /// request's `size` when given).
    pub count: Option<usize>,
    /// cmft's gloss ladder if given, or `None` for [`DEFAULT_GLOSS`].
    pub gloss: Option<Gloss>,
    /// Level 0 is the input resampled.
    pub exclude_base: bool,
}

/// The first rule a [`PrefilterRequest`] breaks.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum InvalidJob {
    /// A shininess list for the GGX lobe.
    #[error("a shininess list is for the Phong lobe; the GGX lobe takes roughness")]
    ShininessForGgx,
    /// A roughness list for the Phong lobe.
    #[error("a roughness list is for the GGX lobe")]
    RoughnessForPhong,
    /// cmft's gloss ladder for a GGX chain.
    #[error("the gloss ladder makes cmft's Phong chain; a GGX chain takes roughness")]
    GlossForGgx,
    /// A roughness ladder outside a GGX chain.
    #[error("a roughness ladder applies to a GGX mip chain")]
    LadderOutsideGgxChain,
    /// A `.env` file without a GGX chain.
    #[error("a .env file holds a GGX mip chain")]
    EnvNeedsGgxChain,
    /// A setting a `.env` file fixes itself.
    #[error("a .env file fixes its own {setting}")]
    EnvFixes {
        /// What was set: the texel encoding, the level count, the
        /// roughness ladder or the roughness levels.
        setting: &'static str,
    },
    /// A `.env` cube whose side is no power of two.
    #[error("a .env cube's side is a power of two, not {size}")]
    EnvSize {
        /// The side asked for.
        size: usize,
    },
    /// A roughness ladder and a roughness list.
    #[error("a roughness ladder and a roughness list both set the chain's levels")]
    LadderAndRoughness,
    /// No irradiance map, no reflection map and no BRDF table.
    #[error("nothing to do: no irradiance map, no reflection map, no BRDF table")]
    NothingToDo,
    /// Half floats in a Radiance file.
    #[error("half floats need exr, ktx2 or dds")]
    HalfInHdr,
    /// A packed encoding (RGB9E5, R11G11B10) outside KTX2 and DDS.
    #[error("{} texels need ktx2 or dds", texels.name())]
    PackedOutsideContainer {
        /// The encoding asked for.
        texels: Texels,
    },
    /// Zstandard supercompression outside KTX2.
    #[error("Zstandard supercompression needs ktx2")]
    ZstdOutsideKtx2,
    /// A layout for a cube container.
    #[error("{} writes one cube file: the {} layout does not apply", format.extension(), layout.name())]
    LayoutOfContainer {
        /// The container.
        format: Format,
        /// The layout asked for.
        layout: Layout,
    },
    /// A chain outside KTX2 and DDS.
    #[error("a mip chain needs ktx2 or dds")]
    ChainOutsideContainer,
    /// A typed chain list of the wrong length.
    #[error("{values} {} values for a chain of {levels} levels", param.name())]
    ChainLength {
        /// The list's parameter.
        param: LobeParam,
        /// Its length.
        values: usize,
        /// The chain's levels.
        levels: usize,
    },
    /// A typed chain list out of order: shininess must fall, roughness
    /// rise, level by level.
    #[error("a chain's {} values go one per level, {} first", param.name(), chain_order(*param))]
    ChainOrder {
        /// The list's parameter.
        param: LobeParam,
    },
    /// `--gltf-ibl` without a GGX chain.
    #[error("a glTF image-based light needs a GGX mip chain")]
    GltfWithoutGgxChain,
    /// `--gltf-ibl` with a ladder or typed list: Babylon's glTF rule
    /// fixes the levels.
    #[error("a glTF image-based light fixes the chain's roughness by Babylon's glTF rule")]
    GltfAndLadder,
    /// `--gltf-ibl` with a `.env` file: the two fix different ladders.
    #[error("a glTF image-based light and a .env file hold different levels")]
    GltfWithEnv,
    /// `--gltf-ibl` with a level 0 that is not a power of two.
    #[error("a glTF image-based light's cube side is a power of two, not {size}")]
    GltfSize {
        /// The chain's side.
        size: usize,
    },
    /// `--gltf-ibl` with a name that is not a plain `.gltf` file name.
    #[error("a glTF image-based light is named by a plain .gltf file name, not {name:?}")]
    GltfName {
        /// The name given.
        name: String,
    },
    /// One number typed two ways (`10`, `1e1`): two names for one map.
    #[error("{first} and {second} are the same {}", param.name())]
    SameValue {
        /// The list's parameter.
        param: LobeParam,
        /// The first spelling.
        first: String,
        /// The second.
        second: String,
    },
}

/// Which end of a typed chain list comes first.
pub fn chain_order(param: LobeParam) -> &'static str {
    match param {
        LobeParam::Shininess => "largest",
        LobeParam::Roughness => "smallest",
    }
}

/// Refuses a list given for the other lobe: a shininess list with GGX, a
/// roughness list with Phong (what `compare study` checks too).
pub fn check_lobe_lists(
    lobe: LobeKind,
    shininess_given: bool,
    roughness_given: bool,
) -> Result<(), InvalidJob> {
    match lobe {
        LobeKind::Ggx if shininess_given => Err(InvalidJob::ShininessForGgx),
        LobeKind::Phong if roughness_given => Err(InvalidJob::RoughnessForPhong),
        _ => Ok(()),
    }
}

/// A default list, as typed.
fn default_list(text: &str, parse: fn(&str) -> Result<Typed, super::TypedError>) -> Vec<Typed> {
    text.split(',')
        .map(|t| parse(t).expect("the defaults are valid"))
        .collect()
}

impl PrefilterRequest {
    /// The job, or the first rule the request breaks (in a fixed order,
    /// so that one request always gives the same error).
    pub fn validate(self) -> Result<PrefilterJob, InvalidJob> {
        let ggx = self.lobe == LobeKind::Ggx;
        let shininess_given = self.shininess.is_some();
        let roughness_given = self.roughness.is_some();
        check_lobe_lists(self.lobe, shininess_given, roughness_given)?;
        if self.format == Format::Env {
            check_env(&self)?;
        }
        let gloss_given = self.mip_chain.is_some_and(|c| c.gloss.is_some());
        if ggx && gloss_given {
            return Err(InvalidJob::GlossForGgx);
        }
        if self.roughness_ladder.is_some() && !(ggx && self.mip_chain.is_some()) {
            return Err(InvalidJob::LadderOutsideGgxChain);
        }
        if self.roughness_ladder.is_some() && roughness_given {
            return Err(InvalidJob::LadderAndRoughness);
        }
        if let Some(name) = &self.gltf_ibl {
            if !(ggx && self.mip_chain.is_some()) {
                return Err(InvalidJob::GltfWithoutGgxChain);
            }
            if self.roughness_ladder.is_some() || roughness_given {
                return Err(InvalidJob::GltfAndLadder);
            }
            if self.format == Format::Env {
                return Err(InvalidJob::GltfWithEnv);
            }
            if !io::gltf_ibl::is_document_name(name) {
                return Err(InvalidJob::GltfName { name: name.clone() });
            }
        }
        let shininess = self
            .shininess
            .unwrap_or_else(|| default_list(DEFAULT_SHININESS, Typed::shininess));
        let roughness = self
            .roughness
            .unwrap_or_else(|| default_list(DEFAULT_ROUGHNESS, Typed::roughness));
        if !self.irradiance && shininess.is_empty() && !ggx && self.brdf_lut.is_none() {
            return Err(InvalidJob::NothingToDo);
        }
        let format = self.format;
        if self.texels == Texels::Half && format == Format::Hdr {
            return Err(InvalidJob::HalfInHdr);
        }
        if self.texels.is_packed() && !format.is_container() {
            return Err(InvalidJob::PackedOutsideContainer {
                texels: self.texels,
            });
        }
        if self.zstd.is_some() && format != Format::Ktx2 {
            return Err(InvalidJob::ZstdOutsideKtx2);
        }
        let cube_file = format.is_container() || format == Format::Env;
        let layout = match (cube_file, self.layout) {
            (true, None) => Layout::Cube,
            (true, Some(layout)) => return Err(InvalidJob::LayoutOfContainer { format, layout }),
            (false, layout) => layout.unwrap_or(Layout::Equirect),
        };
        if self.mip_chain.is_some() && !cube_file {
            return Err(InvalidJob::ChainOutsideContainer);
        }
        let chain = match self.mip_chain {
            Some(request) if format == Format::Env => {
                let size = self.size.unwrap_or(DEFAULT_CHAIN_SIZE);
                Some(MipChain {
                    size,
                    ladder: ChainLadder::BabylonLod {
                        count: crate::io::env_level_count(size),
                        size,
                        lod_scale: crate::io::ENV_LOD_GENERATION_SCALE,
                    },
                    exclude_base: request.exclude_base,
                })
            }
            Some(request) => Some(chain(
                request,
                self.size,
                self.lobe,
                (roughness_given, &roughness),
                (shininess_given, &shininess),
                self.roughness_ladder,
            )?),
            None => None,
        };
        let chain = match (chain, &self.gltf_ibl) {
            (Some(chain), Some(_)) => Some(gltf_chain(chain)?),
            (chain, _) => chain,
        };
        // The same text twice is one output, merged silently. The same
        // number typed two ways (10, 10.0, 1e1) would write identical maps
        // under different names, and a folder comparison pairs outputs by
        // value, so only one of them would be compared: refuse it.
        let (list, param) = match self.lobe {
            LobeKind::Ggx => (roughness, LobeParam::Roughness),
            LobeKind::Phong => (shininess, LobeParam::Shininess),
        };
        let list = unique(list, param)?;
        let reflections = match (chain, self.lobe) {
            (Some(chain), _) => Reflections::Chain(chain),
            (None, LobeKind::Phong) => Reflections::Phong(list),
            (None, LobeKind::Ggx) => Reflections::Ggx(list),
        };
        Ok(PrefilterJob {
            input: self.input,
            input_layout: self.input_layout,
            out_dir: self.out_dir,
            options: self.options,
            // A .env file carries the irradiance as its polynomial.
            irradiance: self.irradiance && format != Format::Env,
            reflections,
            size: self.size,
            layout,
            format,
            texels: self.texels,
            zstd: self.zstd,
            sanitize: self.sanitize,
            preview: self.preview,
            threads: self.threads,
            sh_coefficients: self.sh_coefficients,
            sh_exports: {
                let mut engines = self.sh_exports;
                engines.sort();
                engines.dedup();
                engines
            },
            sun: self.sun,
            brdf_lut: self.brdf_lut,
            gltf_ibl: self.gltf_ibl,
        })
    }
}

/// The rules of `--format env`: a GGX chain whose encoding, levels and
/// ladder the file fixes, on a cube whose side is a power of two.
fn check_env(request: &PrefilterRequest) -> Result<(), InvalidJob> {
    let Some(chain) = request.mip_chain.filter(|_| request.lobe == LobeKind::Ggx) else {
        return Err(InvalidJob::EnvNeedsGgxChain);
    };
    let fixed = [
        (request.texels != Texels::Float, "texel encoding"),
        (chain.count.is_some(), "level count"),
        (request.roughness_ladder.is_some(), "roughness ladder"),
        (request.roughness.is_some(), "roughness levels"),
    ];
    if let Some(&(_, setting)) = fixed.iter().find(|(set, _)| *set) {
        return Err(InvalidJob::EnvFixes { setting });
    }
    let size = request.size.unwrap_or(DEFAULT_CHAIN_SIZE);
    if !size.is_power_of_two() {
        return Err(InvalidJob::EnvSize { size });
    }
    Ok(())
}

/// The chain of `request`: its levels from the typed list of the lobe
/// when one was given, else from its ladder.
fn chain(
    request: ChainRequest,
    size: Option<usize>,
    lobe: LobeKind,
    (roughness_given, roughness): (bool, &[Typed]),
    (shininess_given, shininess): (bool, &[Typed]),
    roughness_ladder: Option<RoughnessLadder>,
) -> Result<MipChain, InvalidJob> {
    let size = size.unwrap_or(DEFAULT_CHAIN_SIZE);
    let count = request
        .count
        .unwrap_or_else(|| MipChain::default_count(size));
    let typed = |list: &[Typed], param: LobeParam| {
        let values: Vec<f64> = list.iter().map(|t| t.value).collect();
        if values.len() != count {
            return Err(InvalidJob::ChainLength {
                param,
                values: values.len(),
                levels: count,
            });
        }
        let out_of_order = |w: &[f64]| match param {
            LobeParam::Shininess => w[1] > w[0],
            LobeParam::Roughness => w[1] < w[0],
        };
        if values.windows(2).any(out_of_order) {
            return Err(InvalidJob::ChainOrder { param });
        }
        Ok(values)
    };
    let ladder = match lobe {
        LobeKind::Ggx if roughness_given => {
            ChainLadder::TypedRoughness(typed(roughness, LobeParam::Roughness)?)
        }
        LobeKind::Ggx => ChainLadder::Roughness {
            count,
            ladder: roughness_ladder.unwrap_or(RoughnessLadder::Linear),
        },
        LobeKind::Phong if shininess_given => {
            ChainLadder::Shininess(typed(shininess, LobeParam::Shininess)?)
        }
        LobeKind::Phong => ChainLadder::Gloss {
            count,
            gloss: request.gloss.unwrap_or(DEFAULT_GLOSS),
        },
    };
    Ok(MipChain {
        size,
        ladder,
        exclude_base: request.exclude_base,
    })
}

/// `chain` with its levels on Babylon's glTF rule (`--gltf-ibl`): the
/// lod scale Babylon's loader derives from the level count and side.
fn gltf_chain(chain: MipChain) -> Result<MipChain, InvalidJob> {
    let size = chain.size;
    if !size.is_power_of_two() {
        return Err(InvalidJob::GltfSize { size });
    }
    let count = chain.ladder.lobes().len();
    Ok(MipChain {
        ladder: ChainLadder::BabylonLod {
            count,
            size,
            lod_scale: crate::pipeline::gltf_lod_scale(count, size),
        },
        ..chain
    })
}

/// `list` with each text once; one number typed two ways is an error.
fn unique(list: Vec<Typed>, param: LobeParam) -> Result<Vec<Typed>, InvalidJob> {
    let mut seen: Vec<Typed> = Vec::new();
    for t in list {
        match seen.iter().find(|s| s.value == t.value) {
            Some(s) if s.text == t.text => {}
            Some(s) => {
                return Err(InvalidJob::SameValue {
                    param,
                    first: s.text.clone(),
                    second: t.text,
                })
            }
            None => seen.push(t),
        }
    }
    Ok(seen)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::prefilter::Lobe;

    fn request() -> PrefilterRequest {
        PrefilterRequest {
            input: "in.hdr".into(),
            input_layout: None,
            out_dir: "out".into(),
            options: Options::default(),
            irradiance: true,
            lobe: LobeKind::Phong,
            shininess: None,
            roughness: None,
            roughness_ladder: None,
            size: None,
            layout: None,
            format: Format::Exr,
            texels: Texels::Float,
            zstd: None,
            mip_chain: None,
            sanitize: false,
            preview: false,
            threads: 1,
            sh_coefficients: None,
            sh_exports: Vec::new(),
            sun: None,
            brdf_lut: None,
            gltf_ibl: None,
        }
    }

    fn typed(
        texts: &[&str],
        parse: fn(&str) -> Result<Typed, super::super::TypedError>,
    ) -> Vec<Typed> {
        texts.iter().map(|t| parse(t).unwrap()).collect()
    }

    #[test]
    fn defaults_are_the_phong_maps_10_80_320_in_equirect_exr() {
        let job = request().validate().unwrap();
        let names: Vec<String> = job.reflections.maps().into_iter().map(|(_, n)| n).collect();
        assert_eq!(
            names,
            ["reflection_s10", "reflection_s80", "reflection_s320"]
        );
        assert_eq!((job.layout, job.texels), (Layout::Equirect, Texels::Float));
    }

    #[test]
    fn each_rule_gives_its_own_error() {
        let ggx_with_shininess = PrefilterRequest {
            lobe: LobeKind::Ggx,
            shininess: Some(typed(&["10"], Typed::shininess)),
            ..request()
        };
        assert_eq!(
            ggx_with_shininess.validate().unwrap_err(),
            InvalidJob::ShininessForGgx
        );
        let two_spellings = PrefilterRequest {
            shininess: Some(typed(&["10", "1e1"], Typed::shininess)),
            ..request()
        };
        assert_eq!(
            two_spellings.validate().unwrap_err(),
            InvalidJob::SameValue {
                param: LobeParam::Shininess,
                first: "10".into(),
                second: "1e1".into()
            }
        );
        let cross_ktx2 = PrefilterRequest {
            format: Format::Ktx2,
            layout: Some(Layout::Cross),
            ..request()
        };
        assert_eq!(
            cross_ktx2.validate().unwrap_err(),
            InvalidJob::LayoutOfContainer {
                format: Format::Ktx2,
                layout: Layout::Cross
            }
        );
        let chain = ChainRequest {
            count: Some(3),
            gloss: None,
            exclude_base: false,
        };
        let short_list = PrefilterRequest {
            format: Format::Dds,
            mip_chain: Some(chain),
            shininess: Some(typed(&["100", "10"], Typed::shininess)),
            ..request()
        };
        assert_eq!(
            short_list.validate().unwrap_err(),
            InvalidJob::ChainLength {
                param: LobeParam::Shininess,
                values: 2,
                levels: 3
            }
        );
        let rising = PrefilterRequest {
            format: Format::Dds,
            mip_chain: Some(chain),
            shininess: Some(typed(&["1", "10", "100"], Typed::shininess)),
            ..request()
        };
        assert_eq!(
            rising.validate().unwrap_err(),
            InvalidJob::ChainOrder {
                param: LobeParam::Shininess
            }
        );
        // No message of the library names a flag.
        for e in [
            InvalidJob::ShininessForGgx,
            InvalidJob::LadderAndRoughness,
            InvalidJob::NothingToDo,
            InvalidJob::ChainOrder {
                param: LobeParam::Roughness,
            },
        ] {
            assert!(!e.to_string().contains("--"), "{e}");
        }
    }

    #[test]
    fn a_ggx_chain_without_a_list_takes_the_linear_ladder() {
        let job = PrefilterRequest {
            lobe: LobeKind::Ggx,
            format: Format::Ktx2,
            size: Some(16),
            mip_chain: Some(ChainRequest {
                count: None,
                gloss: None,
                exclude_base: false,
            }),
            ..request()
        }
        .validate()
        .unwrap();
        let chain = job.reflections.chain().unwrap();
        // Down to 4x4 from 16: three levels, roughness 0, 1/2, 1.
        assert_eq!(
            chain.ladder.lobes(),
            [0.0, 0.5, 1.0].map(|roughness| Lobe::Ggx { roughness })
        );
        assert_eq!(job.layout, Layout::Cube);
    }
}
