//! DirectDraw Surface (`.dds`) cube maps with their levels.
//!
//! # Writing
//! The DX10 header: `DXGI_FORMAT_R32G32B32A32_FLOAT` (2), or
//! `R16G16B16A16_FLOAT` (10) for half floats, `TEXTURE2D` with the cube
//! flag and an array size of 1, `caps2` with all six faces, and the data
//! face after face (`+X, -X, +Y, -Y, +Z, -Z`), each face's levels inside
//! it, largest first (Microsoft's "DDS file layout for cubic environment
//! maps"). Faces follow [`super::container`]'s rules.
//!
//! # Reading
//! A cube map (`caps2` with the six faces) of float texels: the DX10
//! header with format 2 or 10, or a legacy header with the D3D9 FourCC
//! codes that cmft and older tools still write, 113 (`A16B16G16R16F`) and
//! 116 (`A32B32G32R32F`), both RGBA in memory. Anything else (block
//! compression, 8-bit formats, 2D textures, cube arrays) is
//! [`IoError::Unsupported`] naming what was found.

use super::container::{
    check_chain, check_limits, decode_level, encode_level, level_bytes, level_side, Bytes,
    TexelFormat,
};
use super::{IoError, Limits};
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
const DDPF_FOURCC: u32 = 0x4;
const DDSCAPS_COMPLEX: u32 = 0x8;
const DDSCAPS_TEXTURE: u32 = 0x1000;
const DDSCAPS_MIPMAP: u32 = 0x40_0000;
const DDSCAPS2_CUBEMAP: u32 = 0x200;
/// `DDSCAPS2_CUBEMAP_POSITIVEX` ... `NEGATIVEZ`.
const DDSCAPS2_ALL_FACES: u32 = 0xFC00;
const DXGI_R32G32B32A32_FLOAT: u32 = 2;
const DXGI_R16G16B16A16_FLOAT: u32 = 10;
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
    if format == TexelFormat::Rgb9e5 {
        return Err(IoError::unsupported(
            path,
            "RGB9E5 texels in DDS (KTX2 holds them)",
        ));
    }
    let mut header = Vec::with_capacity(DATA_OFFSET_DX10);
    let mut put = |v: u32| header.extend_from_slice(&v.to_le_bytes());
    let mip = if levels.len() > 1 { DDSCAPS_MIPMAP } else { 0 };
    put(u32::from_le_bytes(*MAGIC));
    put(HEADER_SIZE);
    put(DDSD_CAPS | DDSD_HEIGHT | DDSD_WIDTH | DDSD_PITCH | DDSD_PIXELFORMAT | DDSD_MIPMAPCOUNT);
    put(n as u32);
    put(n as u32);
    put((n * format.bytes()) as u32);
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
        TexelFormat::Rgba16F | TexelFormat::Rgb9e5 => DXGI_R16G16B16A16_FLOAT,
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

/// Every level of the cube map in the DDS file `path`, largest first.
pub(crate) fn read(path: &Path, limits: &Limits) -> Result<Vec<EnvMap>, IoError> {
    let data = super::read_whole(path)?;
    let b = Bytes { path, data: &data };
    if b.slice(0, 4, "the magic number")? != MAGIC {
        return Err(IoError::decode(path, "no DDS magic number"));
    }
    if b.u32(4, "the header")? != HEADER_SIZE {
        return Err(IoError::decode(path, "header size is not 124"));
    }
    let flags = b.u32(8, "the header")?;
    let (height, width) = (b.u32(12, "the header")?, b.u32(16, "the header")?);
    let mip_count = match b.u32(28, "the header")? {
        count if flags & DDSD_MIPMAPCOUNT != 0 && count > 0 => count,
        _ => 1,
    };
    let pf_flags = b.u32(80, "the pixel format")?;
    let four_cc = b.u32(84, "the pixel format")?;
    let caps2 = b.u32(112, "the header")?;
    let (format, data_offset) = if pf_flags & DDPF_FOURCC == 0 {
        return Err(IoError::unsupported(
            path,
            "an uncompressed DDS without a FourCC code (only float cube maps are read)",
        ));
    } else if four_cc == u32::from_le_bytes(*b"DX10") {
        let format = match b.u32(128, "the DX10 header")? {
            DXGI_R32G32B32A32_FLOAT => TexelFormat::Rgba32F,
            DXGI_R16G16B16A16_FLOAT => TexelFormat::Rgba16F,
            other => {
                return Err(IoError::unsupported(
                    path,
                    format!("DXGI format {other} (only 2, R32G32B32A32_FLOAT, and 10, R16G16B16A16_FLOAT, are read)"),
                ))
            }
        };
        let misc = b.u32(136, "the DX10 header")?;
        let array = b.u32(140, "the DX10 header")?;
        if misc & MISC_TEXTURECUBE == 0 {
            return Err(IoError::unsupported(path, "a 2D texture, not a cube map"));
        }
        if array != 1 {
            return Err(IoError::unsupported(
                path,
                format!("an array of {array} cube maps (one is read)"),
            ));
        }
        (format, DATA_OFFSET_DX10)
    } else {
        let format = match four_cc {
            D3D9_A16B16G16R16F => TexelFormat::Rgba16F,
            D3D9_A32B32G32R32F => TexelFormat::Rgba32F,
            other => {
                let text: String = other
                    .to_le_bytes()
                    .iter()
                    .map(|&c| if c.is_ascii_graphic() { c as char } else { '?' })
                    .collect();
                return Err(IoError::unsupported(
                    path,
                    format!("FourCC {other} ({text:?}); only float cube maps (113, 116 or DX10) are read"),
                ));
            }
        };
        (format, DATA_OFFSET_LEGACY)
    };
    if caps2 & (DDSCAPS2_CUBEMAP | DDSCAPS2_ALL_FACES) != DDSCAPS2_CUBEMAP | DDSCAPS2_ALL_FACES {
        return Err(IoError::unsupported(
            path,
            "not a cube map with all six faces (caps2)",
        ));
    }
    if width != height {
        return Err(IoError::decode(
            path,
            format!("cube faces of {width}x{height} are not square"),
        ));
    }
    let (n, count) = (width as usize, mip_count as usize);
    check_limits(path, n, count, limits)?;
    // Face after face, each face's levels inside it: gather level by level.
    let face_bytes: Vec<usize> = (0..count).map(|m| level_bytes(n, m, format) / 6).collect();
    let face_span: usize = face_bytes.iter().sum();
    b.slice(data_offset, 6 * face_span, "the six faces")?;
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
