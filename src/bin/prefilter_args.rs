//! `prefilter`'s command line: its flags, their help and the range
//! checks of their values (the first level of checking; the library's
//! [`PrefilterRequest::validate`](lightprobe::pipeline::PrefilterRequest::validate)
//! is the second).

use crate::cli;
use clap::{Parser, ValueEnum};
use lightprobe::io::{Bc6hQuality, Format, Layout, ZstdLevel};
use lightprobe::pipeline::{
    LobeKind, RoughnessLadder, Texels, Typed, DEFAULT_GLOSS, DEFAULT_ROUGHNESS, DEFAULT_SHININESS,
};
use lightprobe::prefilter::{
    Method, ShWindow, DEFAULT_BOUNDS_TOLERANCE, DEFAULT_MAX_ERROR, DFG_DEFAULT_SIZE,
};
use std::path::PathBuf;

/// Most SH bands accepted (10000 coefficients).
const MAX_SH_BANDS: i64 = 100;

/// Largest output side accepted (an equirect map of 32768 x 16384).
const MAX_SIZE: usize = 16384;

/// Largest --brdf-lut-size accepted (1024 x 1024 takes about a minute
/// per core).
const MAX_LUT_SIZE: usize = 1024;

/// Prefilter an HDR environment map into an irradiance map and Phong
/// reflection maps (CONVENTIONS.md section 4), written with a
/// manifest.json into OUTDIR.
#[derive(Parser, Debug)]
#[command(
    about = "Prefilter an HDR environment map into an irradiance map and Phong reflection maps, \
             written with a manifest.json into OUTDIR",
    long_about = None
)]
pub struct Args {
    /// The environment map: .hdr, .exr, .png or .jpg (2:1 equirect, 4:3 or
    /// 3:4 cross, 6:1 or 1:6 strip, detected; or see --input-layout), or a
    /// float .ktx2 or .dds cube map.
    pub input: PathBuf,

    /// Output folder (created if missing; files in it are replaced only
    /// once every output is written).
    #[arg(short = 'o', long = "output", value_name = "OUTDIR")]
    pub out_dir: PathBuf,

    /// Prefilter method: accurate sums every input texel with its exact
    /// solid angle; mipmap reads a box-filtered pyramid at the level the
    /// shininess picks (fast, inaccurate); sh projects onto spherical harmonics (--sh-bands) and
    /// convolves with the lobe's exact kernel; reduced runs accurate's sums
    /// on the coarsest level of the input's pyramid whose error, measured
    /// against accurate on a check lattice, is within --max-error
    /// (accurate where none is); auto picks, per output, the fastest method
    /// expected within --max-error.
    #[arg(long, value_enum, default_value_t = Method::Accurate)]
    pub method: Method,

    /// SH bands B (l < B, B^2 coefficients) for --method sh; for --method
    /// auto the most it may use (each SH output takes the fewest within
    /// --max-error, and the projection no more than they need).
    #[arg(long, value_name = "B", default_value_t = 35, value_parser = clap::value_parser!(u16).range(1..=MAX_SH_BANDS))]
    pub sh_bands: u16,

    /// SH ringing control: none, hann, lanczos, sloan or sloan:GAMMA
    /// (applied only to lobes whose truncation error on --sh-bands bands
    /// exceeds 1 %, under auto too; the manifest says when).
    #[arg(long, value_name = "WINDOW", default_value = "none")]
    pub sh_window: ShWindow,

    /// Also write the input's SH coefficients (--sh-bands bands; real basis
    /// without the Condon-Shortley phase, i = l(l+1)+m) to FILE.json.
    #[arg(long, value_name = "FILE.json")]
    pub sh_coefficients: Option<PathBuf>,

    /// Also write the input's 3-band irradiance light probe for engines
    /// into OUTDIR, a comma list: three writes sh_three.json, loaded by
    /// three.js as new SphericalHarmonics3().fromArray(data.coefficients)
    /// (its getIrradianceAt(n) is pi times our irradiance map at n);
    /// filament writes sh_filament.json (cmgen's pre-scaled sh.txt, for
    /// IndirectLight::Builder::irradiance(3, sh)); babylon writes
    /// sh_babylon.json (the SphericalPolynomial of a .env manifest, x
    /// negated); unity writes
    /// sh_unity.json (the 27 floats of SphericalHarmonicsL2, x negated).
    #[arg(long, value_name = "ENGINE[,ENGINE...]", value_delimiter = ',')]
    pub sh_export: Vec<ShExportArg>,

    /// The sun as a light: auto finds the compact bright region around the
    /// brightest texel, writes it to sun.json (with sun_gltf.json and
    /// sun_three.json for engines) and residual.exr (the input with it
    /// filled from the sky around it), and filters the residual; off (the
    /// default) leaves the map as it is.
    #[arg(long, value_name = "MODE", default_value = "off")]
    pub sun: SunArg,

    /// --sun auto's threshold: a sun texel is brighter than
    /// sky^(1 - T) peak^T (0 the sky around it, 1 the peak).
    #[arg(long, value_name = "T", default_value_t = lightprobe::sun::find::DEFAULT_THRESHOLD, value_parser = parse_sun_threshold)]
    pub sun_threshold: f64,

    /// Error target of --method auto and reduced: relative RMSE against
    /// accurate (0.01 = 1 %).
    // Hyphen values let `-1` reach parse_max_error and its message instead
    // of clap's "unexpected argument"; clap's own negative-number test
    // would still refuse `-1e-3`. One value per flag, so a flag after it
    // is still a flag.
    #[arg(long, value_name = "E", default_value_t = DEFAULT_MAX_ERROR, value_parser = parse_max_error, allow_hyphen_values = true)]
    pub max_error: f64,

    /// Phong shininess of each reflection map, comma-separated; any real
    /// number > 0. The file name keeps the number as typed
    /// (reflection_s2.5.exr), so one number typed two ways (10, 1e1) is an
    /// error.
    // Hyphen values: see --max-error (clap's number test also refuses
    // `-3,10`).
    #[arg(long, value_delimiter = ',', value_parser = Typed::shininess, default_value = DEFAULT_SHININESS, allow_hyphen_values = true)]
    pub shininess: Vec<Typed>,

    /// Lobe of the reflection maps: phong (normalised Phong, --shininess)
    /// or ggx (the split-sum GGX prefiltered radiance of PBR engines,
    /// --roughness).
    #[arg(long, value_enum, default_value_t = LobeKind::Phong)]
    pub lobe: LobeKind,

    /// With --lobe ggx: the perceptual roughness of each reflection map
    /// (alpha = roughness^2, as glTF, Filament and three.js), comma-
    /// separated, each in [0, 1]; 0 is the input resampled. Files are
    /// named as typed (reflection_r0.25.exr). With --mip-chain: one value
    /// per level, smallest first [default there: --roughness-ladder].
    // Hyphen values: see --max-error.
    #[arg(long, value_delimiter = ',', value_parser = Typed::roughness, default_value = DEFAULT_ROUGHNESS, allow_hyphen_values = true)]
    pub roughness: Vec<Typed>,

    /// Do not write the irradiance map.
    #[arg(long)]
    pub no_irradiance: bool,

    /// Output side N for every map: equirect maps are 2N x N, cube faces N x N.
    /// Default: 32 for irradiance; for a reflection map the smallest power
    /// of two whose texels are at most half the lobe's half-width, never
    /// finer than the input.
    #[arg(long, value_parser = parse_size, value_name = "N")]
    pub size: Option<usize>,

    /// Layout of the written maps: equirect (the default), cross (horizontal
    /// 4N x 3N), vcross (3N x 4N, -Z below -Y turned 180 degrees, as cmft),
    /// hstrip (6N x N), vstrip (N x 6N), or faces (six files _px _nx _py
    /// _ny _pz _nz); --format ktx2 and dds write one cube file and take no
    /// --layout. Cube files, read
    /// and written, follow the left-handed face rule of cmft, three.js and
    /// GL: _px holds the world's -X side.
    #[arg(long, value_enum)]
    pub layout: Option<LayoutArg>,

    /// Layout of the input, when it cannot be detected from the aspect
    /// (faces: INPUT is name.ext or one of name_px.ext ... name_nz.ext).
    #[arg(long, value_enum)]
    pub input_layout: Option<LayoutArg>,

    /// File format of the written maps: exr, hdr, or a GPU cube container
    /// (ktx2, dds; their texels as --encode says), or env: Babylon.js's
    /// .env (with --lobe ggx --mip-chain; RGBD PNG levels down to 1 x 1
    /// on Babylon's roughness rule, the irradiance as its polynomial).
    #[arg(long, value_enum, default_value_t = FormatArg::Exr)]
    pub format: FormatArg,

    /// Texel encoding of ktx2 and dds files: f32 (KTX2
    /// R32G32B32A32_SFLOAT, DXGI R32G32B32A32_FLOAT), f16 (R16G16B16A16
    /// half floats; also EXR), rgb9e5 (E5B9G9R9_UFLOAT_PACK32 /
    /// R9G9B9E5_SHAREDEXP, 4 bytes, a shared exponent), r11g11b10
    /// (B10G11R11_UFLOAT_PACK32 / R11G11B10_FLOAT, 4 bytes, correctly
    /// rounded) or bc6h (BC6H_UFLOAT_BLOCK / BC6H_UF16, 1 byte a texel in
    /// 4x4 blocks, lossy, see --bc6h-quality). The last three store
    /// negatives as 0 and clamp values above their maxima (rgb9e5 65408;
    /// r11g11b10 65024, 65024, 64512; bc6h 65504), each with a warning
    /// [default: f32].
    #[arg(long, value_enum, value_name = "E")]
    pub encode: Option<EncodeArg>,

    /// --format ktx2: supercompress each level with Zstandard at LEVEL, 1
    /// (fastest) to 22 (smallest), as KTX-Software's ktx create --zstd
    /// (supercompressionScheme 2: one frame per level, the texels as
    /// --encode says once inflated). Lossless; every KTX2 reader that
    /// implements the specification's Zstandard scheme reads it.
    // Hyphen values: see --max-error (a negative level reaches the
    // parser's message).
    #[arg(long, value_name = "LEVEL", value_parser = parse_zstd, allow_hyphen_values = true)]
    pub zstd: Option<ZstdLevel>,

    /// With --encode bc6h: how hard the encoder searches, fast, normal or
    /// slow (docs/prefilter.md gives each one's error and time)
    /// [default: normal].
    #[arg(long, value_enum, value_name = "Q")]
    pub bc6h_quality: Option<Bc6hQualityArg>,

    /// Same as --encode f16.
    #[arg(long)]
    pub half: bool,

    /// Same as --encode rgb9e5.
    #[arg(long, conflicts_with = "half")]
    pub rgb9e5: bool,

    /// Write the reflection maps as one ktx2 or dds cube map whose level m
    /// (side --size / 2^m, default size 256) holds shininess s_m:
    /// cmft's ladder s_m = 2^(gloss_scale (1 - m/(M-1)) + gloss_bias), or a
    /// typed --shininess list of --mip-count values, largest first. With
    /// --lobe ggx, level m holds roughness m/(M-1) (level 0 the input
    /// resampled) by default, or --roughness-ladder's, or a typed --roughness
    /// list. The irradiance map is its
    /// own cube file beside it.
    #[arg(long)]
    pub mip_chain: bool,

    /// --mip-chain --lobe ggx: which roughness level m of M holds, the
    /// inverse of the engine's level-from-roughness (t = m / (M - 1)):
    /// linear r = t (Khronos glTF IBL sampler lib/source/lib.cpp, glTF
    /// Sample Viewer, Bevy environment_map.wgsl); filament r = 1 -
    /// sqrt(1 - t) (Filament shaders/src/light_indirect.fs
    /// perceptualRoughnessToLod, lod = (M-1) r (2 - r)); unity r = (1.7 -
    /// sqrt(2.89 - 2.8 t)) / 1.4 (Unity SRP core ImageBasedLighting.hlsl
    /// PerceptualRoughnessToMipmapLevel, lod = 6 r (1.7 - 0.7 r): exact
    /// with 7 levels). The manifest's roughness_ladder names it.
    #[arg(long, value_name = "NAME", value_parser = parse_ladder)]
    pub roughness_ladder: Option<RoughnessLadder>,

    /// --mip-chain --lobe ggx: also write NAME (a .gltf file name) into
    /// OUTDIR, a glTF 2.0 document with the chain as one
    /// EXT_lights_image_based light: every face of every level an RGBD PNG
    /// beside it (STEM_M_px.png ... STEM_M_nz.png), the irradiance as
    /// Babylon's spherical harmonics. The chain's levels then follow
    /// Babylon's glTF loader (level m of M holds alpha = 2^(m/s) / N, s =
    /// (M - 1) / log2 N, level 0 unfiltered), so no --roughness-ladder or
    /// --roughness list; N a power of two.
    #[arg(long, value_name = "NAME")]
    pub gltf_ibl: Option<String>,

    /// Also write the split-sum DFG table of GGX (height-correlated Smith
    /// visibility) to FILE: red the scale and green the bias of F0 (specular
    /// = F0 * R + G), blue 0, alpha 1; column i at n.v = (i + 0.5) / W, row
    /// j (top row first) at perceptual roughness (j + 0.5) / H. .exr
    /// (float32 RGBA) or .png (16-bit RGBA, linear codes, no sRGB curve).
    /// Inside OUTDIR it is written with the maps and listed in the
    /// manifest (kind brdf_lut); it does not depend on the input or the
    /// lobe.
    #[arg(long, value_name = "FILE", value_parser = parse_lut_path)]
    pub brdf_lut: Option<PathBuf>,

    /// Side N of the --brdf-lut table (N x N), 1 to 1024.
    #[arg(long, value_name = "N", default_value_t = DFG_DEFAULT_SIZE, requires = "brdf_lut", value_parser = parse_lut_size)]
    pub brdf_lut_size: usize,

    /// Levels of --mip-chain [default: down to 4x4, 7 from 256].
    #[arg(long, value_name = "M", value_parser = clap::value_parser!(u16).range(1..=32), requires = "mip_chain")]
    pub mip_count: Option<u16>,

    /// cmft's gloss scale of the --mip-chain ladder.
    #[arg(long, value_name = "G", default_value_t = DEFAULT_GLOSS.scale, requires = "mip_chain", allow_hyphen_values = true, value_parser = parse_finite)]
    pub gloss_scale: f64,

    /// cmft's gloss bias of the --mip-chain ladder.
    #[arg(long, value_name = "B", default_value_t = DEFAULT_GLOSS.bias, requires = "mip_chain", allow_hyphen_values = true, value_parser = parse_finite)]
    pub gloss_bias: f64,

    /// --mip-chain: level 0 is the input resampled, unfiltered (cmft's
    /// --excludeBase).
    #[arg(long, requires = "mip_chain")]
    pub exclude_base: bool,

    /// Skip input texels whose lobe weight is below EPS (0 < EPS < 1; for
    /// --lobe ggx, whose tails are long, the share of the lobe's mass left
    /// outside its cone); results differ from --no-bounds by at most about
    /// 2 EPS max(L).
    // Hyphen values: see --max-error.
    #[arg(long, value_name = "EPS", value_parser = parse_tolerance, default_value_t = DEFAULT_BOUNDS_TOLERANCE, allow_hyphen_values = true)]
    pub bounds_tolerance: f64,

    /// Sum over every input texel (no bounds optimisation).
    #[arg(long, conflicts_with = "bounds_tolerance")]
    pub no_bounds: bool,

    /// Replace NaN, infinite and negative input values by 0 (otherwise NaN
    /// and infinity are an error and negative values a warning).
    #[arg(long)]
    pub sanitize: bool,

    /// Also write a tone-mapped PNG preview beside every map.
    #[arg(long)]
    pub preview: bool,

    #[command(flatten)]
    pub threads: cli::Threads,

    #[command(flatten)]
    pub quiet: cli::Quiet,

    /// Print the manifest as JSON on stdout.
    #[arg(long)]
    pub json: bool,
}

#[derive(Clone, Copy, Debug, ValueEnum)]
pub enum ShExportArg {
    Three,
    Filament,
    Babylon,
    Unity,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum SunArg {
    Auto,
    Off,
}

/// `--sun-threshold`: a number strictly between 0 and 1.
fn parse_sun_threshold(text: &str) -> Result<f64, String> {
    match text.trim().parse::<f64>() {
        Ok(t) if t > 0.0 && t < 1.0 => Ok(t),
        _ => Err(format!(
            "{text:?} is not a number between 0 and 1 (exclusive)"
        )),
    }
}

/// `--encode`'s values.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum EncodeArg {
    F32,
    F16,
    Rgb9e5,
    R11g11b10,
    Bc6h,
}

impl From<EncodeArg> for Texels {
    /// The encoding, BC6H at its default quality.
    fn from(arg: EncodeArg) -> Texels {
        match arg {
            EncodeArg::F32 => Texels::Float,
            EncodeArg::F16 => Texels::Half,
            EncodeArg::Rgb9e5 => Texels::Rgb9e5,
            EncodeArg::R11g11b10 => Texels::R11g11b10,
            EncodeArg::Bc6h => Texels::Bc6h(Bc6hQuality::default()),
        }
    }
}

/// `--bc6h-quality`'s values.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum Bc6hQualityArg {
    Fast,
    Normal,
    Slow,
}

impl From<Bc6hQualityArg> for Bc6hQuality {
    fn from(arg: Bc6hQualityArg) -> Bc6hQuality {
        match arg {
            Bc6hQualityArg::Fast => Bc6hQuality::Fast,
            Bc6hQualityArg::Normal => Bc6hQuality::Normal,
            Bc6hQualityArg::Slow => Bc6hQuality::Slow,
        }
    }
}

#[derive(Clone, Copy, Debug, ValueEnum)]
pub enum LayoutArg {
    Equirect,
    Cross,
    Vcross,
    Hstrip,
    Vstrip,
    Faces,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum FormatArg {
    Exr,
    Hdr,
    Ktx2,
    Dds,
    Env,
}

impl From<FormatArg> for Format {
    fn from(arg: FormatArg) -> Format {
        match arg {
            FormatArg::Exr => Format::Exr,
            FormatArg::Hdr => Format::Hdr,
            FormatArg::Ktx2 => Format::Ktx2,
            FormatArg::Dds => Format::Dds,
            FormatArg::Env => Format::Env,
        }
    }
}

impl From<LayoutArg> for Layout {
    fn from(arg: LayoutArg) -> Layout {
        match arg {
            LayoutArg::Equirect => Layout::Equirect,
            LayoutArg::Cross => Layout::Cross,
            LayoutArg::Vcross => Layout::VCross,
            LayoutArg::Hstrip => Layout::HStrip,
            LayoutArg::Vstrip => Layout::VStrip,
            LayoutArg::Faces => Layout::Faces,
        }
    }
}

fn parse_zstd(text: &str) -> Result<ZstdLevel, String> {
    match text.trim().parse::<i64>() {
        Ok(level) => ZstdLevel::new(level).map_err(|e| e.to_string()),
        Err(_) => Err(format!(
            "{text:?} is not a Zstandard level (a whole number from 1 to 22)"
        )),
    }
}

fn parse_ladder(text: &str) -> Result<RoughnessLadder, String> {
    text.parse().map_err(|e| format!("{e}"))
}

fn parse_lut_path(text: &str) -> Result<PathBuf, String> {
    let path = PathBuf::from(text);
    let ext = path
        .extension()
        .map(|e| e.to_string_lossy().to_ascii_lowercase());
    match ext.as_deref() {
        Some("exr" | "png") => Ok(path),
        _ => Err(format!("{text:?}: the table is written as .exr or .png")),
    }
}

fn parse_lut_size(text: &str) -> Result<usize, String> {
    match text.parse::<usize>() {
        Ok(n) if (1..=MAX_LUT_SIZE).contains(&n) => Ok(n),
        _ => Err(format!(
            "{text:?} is not a table side from 1 to {MAX_LUT_SIZE}"
        )),
    }
}

fn parse_finite(text: &str) -> Result<f64, String> {
    match text.parse::<f64>() {
        Ok(v) if v.is_finite() => Ok(v),
        _ => Err(format!("{text:?} is not a finite number")),
    }
}

fn parse_size(text: &str) -> Result<usize, String> {
    match text.parse::<usize>() {
        Ok(n) if (1..=MAX_SIZE).contains(&n) => Ok(n),
        _ => Err(format!("{text:?} is not a size from 1 to {MAX_SIZE}")),
    }
}

fn parse_max_error(text: &str) -> Result<f64, String> {
    match text.parse::<f64>() {
        Ok(e) if !e.is_finite() => Err(format!("{text:?} is not a finite error target")),
        Ok(e) if e > 0.0 => Ok(e),
        _ => Err(format!("{text:?} is not an error target above 0")),
    }
}

fn parse_tolerance(text: &str) -> Result<f64, String> {
    match text.parse::<f64>() {
        Ok(eps) if !eps.is_finite() => Err(format!("{text:?} is not a finite tolerance")),
        Ok(eps) if eps > 0.0 && eps < 1.0 => Ok(eps),
        _ => Err(format!("{text:?} is not a tolerance between 0 and 1")),
    }
}
