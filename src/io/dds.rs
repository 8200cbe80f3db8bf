//! DirectDraw Surface (`.dds`) cube maps with their levels.
//!
//! # Writing
//! The DX10 header: `DXGI_FORMAT_R32G32B32A32_FLOAT` (2), or
//! `R16G16B16A16_FLOAT` (10) for half floats, `R9G9B9E5_SHAREDEXP` (67)
//! or `R11G11B10_FLOAT` (26) for the packed words (the bits of Vulkan's
//! `E5B9G9R9` and `B10G11R11`, little endian), or `BC6H_UF16` (95) for
//! BC6H blocks ([`super::bc6h`]), `TEXTURE2D` with the cube
//! flag and an array size of 1, `caps2` with all six faces, and the data
//! face after face (`+X, -X, +Y, -Y, +Z, -Z`), each face's levels inside
//! it, largest first (Microsoft's "DDS file layout for cubic environment
//! maps"). Faces follow [`super::container`]'s rules. `dwPitchOrLinearSize`
//! is the bytes of a row of level 0 (`DDSD_PITCH`), or for BC6H, as
//! Microsoft's "DDS_HEADER" page asks of block-compressed formats, the
//! bytes of a face of level 0 (`DDSD_LINEARSIZE`: `max(1, ceil(N / 4))^2`
//! blocks of 16 bytes).
//!
//! # Reading
//! A cube map (`caps2` with the six faces) of float texels: the DX10
//! header with format 2, 10, 67, 26 or 95 (BC6H unsigned), or a legacy header with the D3D9 FourCC
//! codes that cmft and older tools still write, 113 (`A16B16G16R16F`) and
//! 116 (`A32B32G32R32F`), both RGBA in memory. Anything else (other block
//! compression, 8-bit formats, 2D textures, cube arrays) is
//! [`IoError::Unsupported`] naming what was found.
//!
//! Every header field is checked before a texel is read, and a file
//! whose fields disagree is [`IoError::Decode`] naming the field, the
//! value and what was expected:
//! - `dwSize` 124 and `ddspf.dwSize` 32; no flag or caps bit that no
//!   `DDSD_`/`DDPF_`/`DDSCAPS_` constant names;
//! - `dwFlags` with `DDSD_WIDTH` and `DDSD_HEIGHT`, square faces of at
//!   least 1 x 1, `dwDepth` 0 or 1 (no `DDSD_DEPTH`);
//! - `dwCaps` with `DDSCAPS_TEXTURE` and `DDSCAPS_COMPLEX`, and
//!   `DDSCAPS_MIPMAP` exactly when there is more than one level; `dwCaps2`
//!   with `DDSCAPS2_CUBEMAP` and all six face bits, not `VOLUME`;
//! - `dwMipMapCount` given by `DDSD_MIPMAPCOUNT` (0 or 1 without it), from
//!   1 to `floor(log2 N) + 1`;
//! - `dwPitchOrLinearSize`, when `DDSD_PITCH` or `DDSD_LINEARSIZE` gives
//!   it, the bytes of a row or of a face of level 0 (for BC6H a row of
//!   blocks or a face's blocks);
//! - with a FourCC, `ddspf.dwRGBBitCount` 0 or the texel's bits (the
//!   masks are ignored: cmft writes 8-bit ones); 0 for BC6H, whose texels
//!   have no bit count;
//! - the DX10 header's `resourceDimension` `TEXTURE2D`, `miscFlag`
//!   exactly `TEXTURECUBE`, `arraySize` 1 and an alpha mode in
//!   `miscFlags2`;
//! - the file's length exactly that of the header and the levels: a
//!   shorter file is [`IoError::Truncated`], a longer one (a DX10 file
//!   relabelled with a legacy FourCC, a 16-side file declared as 8) is
//!   refused. Sizes are checked against [`Limits`] and the length before
//!   anything is allocated.

use super::container::{
    check_chain, check_limits, checked_face_bytes, decode_level, encode_level, level_bytes,
    level_side, max_levels, too_large, Bytes, Source, TexelFormat,
};
use super::{bc6h, IoError, Limits};
use crate::envmap::EnvMap;
use std::io::Write;
use std::path::Path;

const MAGIC: &[u8; 4] = b"DDS ";
const HEADER_SIZE: u32 = 124;
const PIXEL_FORMAT_SIZE: u32 = 32;
const DDSD_CAPS: u32 = 0x1;
const DDSD_HEIGHT: u32 = 0x2;
const DDSD_WIDTH: u32 = 0x4;
const DDSD_PITCH: u32 = 0x8;
const DDSD_PIXELFORMAT: u32 = 0x1000;
const DDSD_MIPMAPCOUNT: u32 = 0x2_0000;
const DDSD_LINEARSIZE: u32 = 0x8_0000;
const DDSD_DEPTH: u32 = 0x80_0000;
const DDPF_ALPHAPIXELS: u32 = 0x1;
const DDPF_FOURCC: u32 = 0x4;
const DDSCAPS_COMPLEX: u32 = 0x8;
const DDSCAPS_TEXTURE: u32 = 0x1000;
const DDSCAPS_MIPMAP: u32 = 0x40_0000;
const DDSCAPS2_CUBEMAP: u32 = 0x200;
/// `DDSCAPS2_CUBEMAP_POSITIVEX` ... `NEGATIVEZ`.
const DDSCAPS2_ALL_FACES: u32 = 0xFC00;
const DDSCAPS2_VOLUME: u32 = 0x20_0000;
const DXGI_R32G32B32A32_FLOAT: u32 = 2;
const DXGI_R16G16B16A16_FLOAT: u32 = 10;
const DXGI_R11G11B10_FLOAT: u32 = 26;
const DXGI_R9G9B9E5_SHAREDEXP: u32 = 67;
const DXGI_BC6H_UF16: u32 = 95;
const D3D9_A16B16G16R16F: u32 = 113;
const D3D9_A32B32G32R32F: u32 = 116;
const DIMENSION_TEXTURE2D: u32 = 3;
const MISC_TEXTURECUBE: u32 = 0x4;
/// Magic, header and DX10 header.
const DATA_OFFSET_DX10: usize = 4 + 124 + 20;
const DATA_OFFSET_LEGACY: usize = 4 + 124;

/// The file's bytes for the cube-map chain `levels`.
pub(crate) fn encode(
    w: &mut impl Write,
    path: &Path,
    levels: &[EnvMap],
    format: TexelFormat,
) -> Result<(), IoError> {
    let n = check_chain(path, levels)?;
    let mut header = Vec::with_capacity(DATA_OFFSET_DX10);
    let mut put = |v: u32| header.extend_from_slice(&v.to_le_bytes());
    let mip = if levels.len() > 1 { DDSCAPS_MIPMAP } else { 0 };
    put(u32::from_le_bytes(*MAGIC));
    put(HEADER_SIZE);
    let (size_flag, pitch) = if format.is_block_compressed() {
        (DDSD_LINEARSIZE, level_bytes(n, 0, format) / 6)
    } else {
        (DDSD_PITCH, n * format.bytes())
    };
    put(DDSD_CAPS | DDSD_HEIGHT | DDSD_WIDTH | size_flag | DDSD_PIXELFORMAT | DDSD_MIPMAPCOUNT);
    put(n as u32);
    put(n as u32);
    put(pitch as u32);
    put(0); // depth
    put(levels.len() as u32);
    (0..11).for_each(|_| put(0));
    put(PIXEL_FORMAT_SIZE);
    put(DDPF_FOURCC);
    put(u32::from_le_bytes(*b"DX10"));
    (0..5).for_each(|_| put(0)); // bit count and masks
    put(DDSCAPS_COMPLEX | DDSCAPS_TEXTURE | mip);
    put(DDSCAPS2_CUBEMAP | DDSCAPS2_ALL_FACES);
    (0..3).for_each(|_| put(0)); // caps3, caps4, reserved2
    put(match format {
        TexelFormat::Rgba32F => DXGI_R32G32B32A32_FLOAT,
        TexelFormat::Rgba16F => DXGI_R16G16B16A16_FLOAT,
        TexelFormat::Rgb9e5 => DXGI_R9G9B9E5_SHAREDEXP,
        TexelFormat::R11g11b10 => DXGI_R11G11B10_FLOAT,
        TexelFormat::Bc6h(_) => DXGI_BC6H_UF16,
    });
    put(DIMENSION_TEXTURE2D);
    put(MISC_TEXTURECUBE);
    put(1); // one cube
    put(0); // alpha mode unknown
    let encoded: Vec<Vec<u8>> = levels
        .iter()
        .map(|level| {
            let mut bytes = Vec::new();
            encode_level(level, format, &mut bytes);
            bytes
        })
        .collect();
    let write =
        |w: &mut dyn Write, bytes: &[u8]| w.write_all(bytes).map_err(|e| IoError::write(path, e));
    write(w, &header)?;
    for face in 0..6 {
        for (m, bytes) in encoded.iter().enumerate() {
            let face_len = level_bytes(n, m, format) / 6;
            write(w, &bytes[face * face_len..(face + 1) * face_len])?;
        }
    }
    Ok(())
}

/// What a DDS header says, once every field has been checked.
struct Layout {
    format: TexelFormat,
    side: usize,
    count: usize,
    data_offset: usize,
}

/// Bits of `dwFlags`, `ddspf.dwFlags`, `dwCaps` and `dwCaps2` this reader
/// knows; any other bit set is refused.
const KNOWN_FLAGS: u32 = DDSD_CAPS
    | DDSD_HEIGHT
    | DDSD_WIDTH
    | DDSD_PITCH
    | DDSD_PIXELFORMAT
    | DDSD_MIPMAPCOUNT
    | DDSD_LINEARSIZE
    | DDSD_DEPTH;
const KNOWN_PF_FLAGS: u32 = DDPF_FOURCC | DDPF_ALPHAPIXELS;
const KNOWN_CAPS: u32 = DDSCAPS_COMPLEX | DDSCAPS_TEXTURE | DDSCAPS_MIPMAP;
const KNOWN_CAPS2: u32 = DDSCAPS2_CUBEMAP | DDSCAPS2_ALL_FACES | DDSCAPS2_VOLUME;
/// `DDSCAPS2_CUBEMAP_POSITIVEX` ... `NEGATIVEZ`, bit by bit.
const FACE_FLAGS: [(u32, &str); 6] = [
    (0x400, "DDSCAPS2_CUBEMAP_POSITIVEX"),
    (0x800, "DDSCAPS2_CUBEMAP_NEGATIVEX"),
    (0x1000, "DDSCAPS2_CUBEMAP_POSITIVEY"),
    (0x2000, "DDSCAPS2_CUBEMAP_NEGATIVEY"),
    (0x4000, "DDSCAPS2_CUBEMAP_POSITIVEZ"),
    (0x8000, "DDSCAPS2_CUBEMAP_NEGATIVEZ"),
];
/// `D3D10_RESOURCE_DIMENSION` of 1D and 3D textures.
const DIMENSION_TEXTURE1D: u32 = 2;
const DIMENSION_TEXTURE3D: u32 = 4;
/// `DDS_ALPHA_MODE_CUSTOM`, the largest alpha mode of `miscFlags2`.
const ALPHA_MODE_MAX: u32 = 4;
const ALPHA_MODE_MASK: u32 = 0x7;

/// The name of a float format, as the DDS header names it.
fn format_name(format: TexelFormat, dx10: bool) -> &'static str {
    match (format, dx10) {
        (TexelFormat::Rgba16F, true) => "DXGI format 10 (R16G16B16A16_FLOAT)",
        (TexelFormat::Rgba16F, false) => "FourCC 113 (A16B16G16R16F)",
        (TexelFormat::Rgb9e5, _) => "DXGI format 67 (R9G9B9E5_SHAREDEXP)",
        (TexelFormat::R11g11b10, _) => "DXGI format 26 (R11G11B10_FLOAT)",
        (TexelFormat::Bc6h(_), _) => "DXGI format 95 (BC6H_UF16)",
        (_, true) => "DXGI format 2 (R32G32B32A32_FLOAT)",
        (_, false) => "FourCC 116 (A32B32G32R32F)",
    }
}

/// Checks every field of the header in `b` (the file's first bytes)
/// against the others and returns the layout it announces; nothing is
/// allocated for texels here.
fn check_header(b: &Bytes, limits: &Limits) -> Result<Layout, IoError> {
    let path = b.path;
    let corrupt = |detail: String| Err(IoError::decode(path, detail));
    let unsupported = |detail: String| Err(IoError::unsupported(path, detail));
    if b.data.len() < DATA_OFFSET_LEGACY {
        return Err(IoError::truncated(
            path,
            format!(
                "the DDS header needs {DATA_OFFSET_LEGACY} bytes but the file has {}",
                b.data.len()
            ),
        ));
    }
    let field = |at: usize| b.u32(at, "the header");
    let size = field(4)?;
    if size != HEADER_SIZE {
        return corrupt(format!(
            "dwSize {size} (the DDS_HEADER size is {HEADER_SIZE})"
        ));
    }
    let pf_size = field(76)?;
    if pf_size != PIXEL_FORMAT_SIZE {
        return corrupt(format!(
            "ddspf.dwSize {pf_size} (the DDS_PIXELFORMAT size is {PIXEL_FORMAT_SIZE})"
        ));
    }
    let flags = field(8)?;
    let (height, width, pitch) = (field(12)?, field(16)?, field(20)?);
    let (depth, mip_count) = (field(24)?, field(28)?);
    let (pf_flags, four_cc, bit_count) = (field(80)?, field(84)?, field(88)?);
    let (caps, caps2) = (field(108)?, field(112)?);
    if flags & !KNOWN_FLAGS != 0 {
        return corrupt(format!(
            "dwFlags 0x{flags:x} has bits 0x{:x} that no DDSD_ flag names",
            flags & !KNOWN_FLAGS
        ));
    }
    if flags & (DDSD_HEIGHT | DDSD_WIDTH) != DDSD_HEIGHT | DDSD_WIDTH {
        return corrupt(format!(
            "dwFlags 0x{flags:x} lacks DDSD_HEIGHT or DDSD_WIDTH (0x6), so the size is not given"
        ));
    }
    if flags & DDSD_DEPTH != 0 {
        return unsupported(format!(
            "dwFlags 0x{flags:x} has DDSD_DEPTH: a volume texture, not a cube map"
        ));
    }
    if flags & DDSD_PITCH != 0 && flags & DDSD_LINEARSIZE != 0 {
        return corrupt(format!(
            "dwFlags 0x{flags:x} has both DDSD_PITCH and DDSD_LINEARSIZE"
        ));
    }

    // The pixel format: a float FourCC, or DX10 and a float DXGI format.
    if pf_flags & DDPF_FOURCC == 0 {
        return unsupported(format!(
            "ddspf.dwFlags 0x{pf_flags:x} without DDPF_FOURCC: an uncompressed RGB, luminance or alpha DDS (only float cube maps are read)"
        ));
    }
    if pf_flags & !KNOWN_PF_FLAGS != 0 {
        return corrupt(format!(
            "ddspf.dwFlags 0x{pf_flags:x}: DDPF_FOURCC with bits 0x{:x} (RGB, YUV, luminance...) that contradict it",
            pf_flags & !KNOWN_PF_FLAGS
        ));
    }
    let dx10 = four_cc == u32::from_le_bytes(*b"DX10");
    let format = if dx10 {
        check_dx10(b)?
    } else {
        match four_cc {
            D3D9_A16B16G16R16F => TexelFormat::Rgba16F,
            D3D9_A32B32G32R32F => TexelFormat::Rgba32F,
            other => {
                let text: String = other
                    .to_le_bytes()
                    .iter()
                    .map(|&c| if c.is_ascii_graphic() { c as char } else { '?' })
                    .collect();
                return unsupported(format!(
                    "ddspf.dwFourCC {other} ({text:?}); only float cube maps (113, 116 or DX10) are read"
                ));
            }
        }
    };
    // With a FourCC the bit count is unused: writers leave 0 or give the
    // texel's bits (cmft); the masks are ignored (cmft writes 8-bit ones).
    let bits = if format.is_block_compressed() {
        0
    } else {
        8 * format.bytes() as u32
    };
    if bit_count != 0 && bit_count != bits {
        return corrupt(format!(
            "ddspf.dwRGBBitCount {bit_count} for {} ({bits} bits a texel; expected {bits} or 0)",
            format_name(format, dx10)
        ));
    }

    // A cube map: its caps, all six faces, square faces of at least 1x1.
    if caps & !KNOWN_CAPS != 0 {
        return corrupt(format!(
            "dwCaps 0x{caps:x} has bits 0x{:x} that no DDSCAPS_ flag of a texture names",
            caps & !KNOWN_CAPS
        ));
    }
    if caps & DDSCAPS_TEXTURE == 0 {
        return corrupt(format!(
            "dwCaps 0x{caps:x} lacks DDSCAPS_TEXTURE (0x1000), which every DDS file has"
        ));
    }
    if caps2 & DDSCAPS2_CUBEMAP == 0 {
        return unsupported(format!(
            "dwCaps2 0x{caps2:x} lacks DDSCAPS2_CUBEMAP (0x200): a 2D texture, not a cube map"
        ));
    }
    if let Some((bit, name)) = FACE_FLAGS.iter().find(|(bit, _)| caps2 & bit == 0) {
        return unsupported(format!(
            "dwCaps2 0x{caps2:x} lacks {name} (0x{bit:x}): a cube map without all six faces"
        ));
    }
    if caps2 & !KNOWN_CAPS2 != 0 || caps2 & DDSCAPS2_VOLUME != 0 {
        return corrupt(format!(
            "dwCaps2 0x{caps2:x} has bits 0x{:x} besides the cube map's (0xfe00)",
            caps2 & !(DDSCAPS2_CUBEMAP | DDSCAPS2_ALL_FACES)
        ));
    }
    if caps & DDSCAPS_COMPLEX == 0 {
        return corrupt(format!(
            "dwCaps 0x{caps:x} lacks DDSCAPS_COMPLEX (0x8), which a cube map has"
        ));
    }
    if width == 0 || height == 0 {
        return corrupt(format!(
            "dwWidth {width}, dwHeight {height}: a cube face has at least one texel"
        ));
    }
    if width != height {
        return corrupt(format!(
            "dwWidth {width} and dwHeight {height} differ (cube faces are square)"
        ));
    }
    if depth > 1 {
        return corrupt(format!(
            "dwDepth {depth} without DDSD_DEPTH (expected 0 or 1)"
        ));
    }
    let n = width as usize;
    check_limits(path, n, limits)?;

    // The levels: the count the flags announce, within the sizes.
    let count = if flags & DDSD_MIPMAPCOUNT != 0 {
        mip_count as usize
    } else if mip_count <= 1 {
        1
    } else {
        return corrupt(format!(
            "dwMipMapCount {mip_count} but dwFlags 0x{flags:x} lacks DDSD_MIPMAPCOUNT (0x20000)"
        ));
    };
    if count == 0 || count > max_levels(n) {
        return corrupt(format!(
            "dwMipMapCount {mip_count} for faces of {n}x{n} (expected 1 to {}: the levels end at 1x1)",
            max_levels(n)
        ));
    }
    if (count > 1) != (caps & DDSCAPS_MIPMAP != 0) {
        return corrupt(format!(
            "dwMipMapCount {count} but dwCaps 0x{caps:x} {} DDSCAPS_MIPMAP (0x400000)",
            if count > 1 { "lacks" } else { "has" }
        ));
    }

    // The pitch or linear size, where the flags say one is given.
    let texel = format.bytes() as u128;
    let given = if format.is_block_compressed() {
        let blocks = bc6h::blocks_per_side(n) as u128;
        if flags & DDSD_PITCH != 0 {
            Some((
                blocks * texel,
                format!("DDSD_PITCH (a row of {blocks} {texel}-byte blocks"),
            ))
        } else if flags & DDSD_LINEARSIZE != 0 {
            Some((
                blocks * blocks * texel,
                format!(
                    "DDSD_LINEARSIZE (a face of level 0, {blocks}x{blocks} {texel}-byte blocks,"
                ),
            ))
        } else {
            None
        }
    } else if flags & DDSD_PITCH != 0 {
        Some((
            n as u128 * texel,
            format!("DDSD_PITCH (a row of {n} {texel}-byte texels"),
        ))
    } else if flags & DDSD_LINEARSIZE != 0 {
        Some((
            n as u128 * n as u128 * texel,
            format!("DDSD_LINEARSIZE (a face of level 0, {n}x{n} {texel}-byte texels,"),
        ))
    } else {
        None
    };
    if let Some((want, what)) = given.filter(|(want, _)| pitch as u128 != *want) {
        return corrupt(format!(
            "dwPitchOrLinearSize {pitch} with {what} is {want} bytes)"
        ));
    }
    Ok(Layout {
        format,
        side: n,
        count,
        data_offset: if dx10 {
            DATA_OFFSET_DX10
        } else {
            DATA_OFFSET_LEGACY
        },
    })
}

/// The format of the DX10 header, once its dimension, flags and array
/// size have been checked to be one cube map's.
fn check_dx10(b: &Bytes) -> Result<TexelFormat, IoError> {
    let path = b.path;
    if b.data.len() < DATA_OFFSET_DX10 {
        return Err(IoError::truncated(
            path,
            format!(
                "the DX10 header needs bytes {DATA_OFFSET_LEGACY}..{DATA_OFFSET_DX10} but the file has {}",
                b.data.len()
            ),
        ));
    }
    let field = |at: usize| b.u32(at, "the DX10 header");
    let format = match field(128)? {
        DXGI_R32G32B32A32_FLOAT => TexelFormat::Rgba32F,
        DXGI_R16G16B16A16_FLOAT => TexelFormat::Rgba16F,
        DXGI_R9G9B9E5_SHAREDEXP => TexelFormat::Rgb9e5,
        DXGI_R11G11B10_FLOAT => TexelFormat::R11g11b10,
        DXGI_BC6H_UF16 => TexelFormat::Bc6h(Default::default()),
        other => {
            return Err(IoError::unsupported(
                path,
                format!("dxgiFormat {other} (only 2, R32G32B32A32_FLOAT, 10, R16G16B16A16_FLOAT, 67, R9G9B9E5_SHAREDEXP, 26, R11G11B10_FLOAT, and 95, BC6H_UF16, are read)"),
            ))
        }
    };
    let (dimension, misc, array, misc2) = (field(132)?, field(136)?, field(140)?, field(144)?);
    match dimension {
        DIMENSION_TEXTURE2D => {}
        DIMENSION_TEXTURE1D | DIMENSION_TEXTURE3D => {
            return Err(IoError::unsupported(
                path,
                format!(
                "resourceDimension {dimension} (a 1D or 3D texture; a cube map is TEXTURE2D, 3)"
            ),
            ))
        }
        other => {
            return Err(IoError::decode(
                path,
                format!("resourceDimension {other} (a texture is 2, 3 or 4; a cube map is 3)"),
            ))
        }
    }
    if misc & MISC_TEXTURECUBE == 0 {
        return Err(IoError::unsupported(
            path,
            format!("miscFlag 0x{misc:x} lacks DDS_RESOURCE_MISC_TEXTURECUBE (0x4): a 2D texture, not a cube map"),
        ));
    }
    if misc != MISC_TEXTURECUBE {
        return Err(IoError::decode(
            path,
            format!("miscFlag 0x{misc:x} has bits besides DDS_RESOURCE_MISC_TEXTURECUBE (0x4)"),
        ));
    }
    if array == 0 {
        return Err(IoError::decode(
            path,
            "arraySize 0 (one cube map has arraySize 1)",
        ));
    }
    if array != 1 {
        return Err(IoError::unsupported(
            path,
            format!("arraySize {array}: an array of {array} cube maps (one is read)"),
        ));
    }
    if misc2 & !ALPHA_MODE_MASK != 0 || misc2 > ALPHA_MODE_MAX {
        return Err(IoError::decode(
            path,
            format!("miscFlags2 0x{misc2:x} (an alpha mode, 0 to {ALPHA_MODE_MAX})"),
        ));
    }
    Ok(format)
}

/// Every level of the cube map in the DDS file `path`, largest first.
pub(crate) fn read(path: &Path, limits: &Limits) -> Result<Vec<EnvMap>, IoError> {
    let mut source = Source::open(path)?;
    let b = Bytes {
        path,
        data: source.fill(DATA_OFFSET_DX10)?,
    };
    if b.slice(0, 4, "the magic number")? != MAGIC {
        return Err(IoError::decode(path, "no DDS magic number (\"DDS \")"));
    }
    let Layout {
        format,
        side: n,
        count,
        data_offset,
    } = check_header(&b, limits)?;
    // Face after face, each face's levels inside it: the sizes, checked
    // against the file's length before any texel is allocated.
    let face_bytes = (0..count)
        .map(|m| checked_face_bytes(n, m, format))
        .collect::<Option<Vec<usize>>>();
    let what = format!("six faces of {n}x{n} in {count} levels");
    let total = face_bytes
        .as_ref()
        .and_then(|f| f.iter().try_fold(0usize, |a, &x| a.checked_add(x)))
        .and_then(|span| span.checked_mul(6)?.checked_add(data_offset))
        .ok_or_else(|| too_large(path, &what))?;
    let face_bytes = face_bytes.unwrap_or_default();
    let face_span: usize = face_bytes.iter().sum();
    let data = source.exactly(total, &format!("the header and {what}"))?;
    (0..count)
        .map(|m| {
            let within: usize = face_bytes[..m].iter().sum();
            let mut level = Vec::with_capacity(6 * face_bytes[m]);
            for face in 0..6 {
                let at = data_offset + face * face_span + within;
                level.extend_from_slice(&data[at..at + face_bytes[m]]);
            }
            decode_level(path, level_side(n, m), &level, format)
        })
        .collect()
}
