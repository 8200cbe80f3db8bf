//! What the two GPU containers, KTX2 and DDS, share: a cube map with a
//! chain of levels, its texels as RGBA floats, and the face rule.
//!
//! # Rules
//! - A container holds one cube map: six faces in the order
//!   `+X, -X, +Y, -Y, +Z, -Z`, each under the left-handed face rule of
//!   CONVENTIONS section 3 ([`super::layout::mirrored_in_x`]: the same
//!   texels, face by face, that a cross of the map holds), row 0 first
//!   (the top row), as OpenGL, Vulkan and Direct3D sample them
//!   (CONVENTIONS section 7).
//! - Level `m` of a chain whose level 0 has side `N` has side
//!   `max(1, N >> m)`, the only sizes either container can hold.
//! - Texels are RGBA with alpha 1: `f32` or, on request, `f16`, little
//!   endian. Reading takes RGB and ignores alpha.

use super::layout::mirrored_in_x;
use super::{IoError, Limits};
use crate::envmap::{EnvMap, Grid, Rgb};
use exr::prelude::f16;
use std::path::Path;

/// How a container stores one texel.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum TexelFormat {
    /// Four 32-bit floats, RGBA.
    Rgba32F,
    /// Four 16-bit floats, RGBA.
    Rgba16F,
}

impl TexelFormat {
    /// Bytes of one texel.
    pub fn bytes(self) -> usize {
        match self {
            TexelFormat::Rgba32F => 16,
            TexelFormat::Rgba16F => 8,
        }
    }
}

/// The side of level `m` of a chain whose level 0 has side `n`.
pub fn level_side(n: usize, m: usize) -> usize {
    n.checked_shr(m as u32).unwrap_or(0).max(1)
}

/// Checks that `levels` is a chain of cube maps of sides `max(1, N >> m)`
/// and returns `N`; names `path` in the error.
pub(crate) fn check_chain(path: &Path, levels: &[EnvMap]) -> Result<usize, IoError> {
    let side = |m: &EnvMap| match m.grid() {
        Grid::Cube { size } => Some(size),
        Grid::Equirect { .. } => None,
    };
    let n = levels
        .first()
        .and_then(side)
        .ok_or_else(|| IoError::unsupported(path, "a container holds a cube map, not this map"))?;
    for (m, level) in levels.iter().enumerate() {
        if side(level) != Some(level_side(n, m)) {
            return Err(IoError::unsupported(
                path,
                format!(
                    "level {m} is not a cube of side {} (level 0 has side {n})",
                    level_side(n, m)
                ),
            ));
        }
    }
    Ok(n)
}

/// One level's six faces as they go on disk, texel after texel.
pub(crate) fn encode_level(level: &EnvMap, format: TexelFormat, out: &mut Vec<u8>) {
    let n = level.grid().side();
    for texel in mirrored_in_x(n, level.texels()) {
        let [r, g, b] = texel;
        for v in [r, g, b, 1.0] {
            match format {
                TexelFormat::Rgba32F => out.extend_from_slice(&v.to_le_bytes()),
                TexelFormat::Rgba16F => out.extend_from_slice(&f16::from_f32(v).to_le_bytes()),
            }
        }
    }
}

/// A cube map of side `n` from the six faces' texels as found on disk
/// (face after face, `bytes` exactly `6 n^2` texels long).
pub(crate) fn decode_level(
    path: &Path,
    n: usize,
    bytes: &[u8],
    format: TexelFormat,
) -> Result<EnvMap, IoError> {
    let texels: Vec<Rgb> = bytes
        .chunks_exact(format.bytes())
        .map(|t| {
            let channel = |c: usize| match format {
                TexelFormat::Rgba32F => f32::from_le_bytes(t[4 * c..4 * c + 4].try_into().unwrap()),
                TexelFormat::Rgba16F => {
                    f16::from_le_bytes(t[2 * c..2 * c + 2].try_into().unwrap()).to_f32()
                }
            };
            [channel(0), channel(1), channel(2)]
        })
        .collect();
    EnvMap::new(Grid::Cube { size: n }, mirrored_in_x(n, &texels))
        .map_err(|e| IoError::decode(path, e.to_string()))
}

/// The bytes of level `m` of a chain of side `n`: `6 side^2` texels.
pub(crate) fn level_bytes(n: usize, m: usize, format: TexelFormat) -> usize {
    let side = level_side(n, m);
    6 * side * side * format.bytes()
}

/// Checks a container's announced cube side and level count against
/// `limits` (each face as an image) before anything is allocated.
pub(crate) fn check_limits(
    path: &Path,
    n: usize,
    levels: usize,
    limits: &Limits,
) -> Result<(), IoError> {
    limits.check(path, n, n)?;
    if levels == 0 || levels > 32 || level_side(n, levels - 1) == 0 {
        return Err(IoError::decode(
            path,
            format!("{levels} levels for a cube of side {n}"),
        ));
    }
    Ok(())
}

/// A little-endian reader over a whole file's bytes that reports a short
/// file as truncated.
pub(crate) struct Bytes<'a> {
    pub(crate) path: &'a Path,
    pub(crate) data: &'a [u8],
}

impl Bytes<'_> {
    pub(crate) fn slice(&self, at: usize, len: usize, what: &str) -> Result<&[u8], IoError> {
        at.checked_add(len)
            .and_then(|end| self.data.get(at..end))
            .ok_or_else(|| {
                IoError::truncated(
                    self.path,
                    format!(
                        "{what} needs bytes {at}..{} but the file has {}",
                        at.saturating_add(len),
                        self.data.len()
                    ),
                )
            })
    }

    pub(crate) fn u32(&self, at: usize, what: &str) -> Result<u32, IoError> {
        Ok(u32::from_le_bytes(
            self.slice(at, 4, what)?.try_into().unwrap(),
        ))
    }

    pub(crate) fn u64(&self, at: usize, what: &str) -> Result<u64, IoError> {
        Ok(u64::from_le_bytes(
            self.slice(at, 8, what)?.try_into().unwrap(),
        ))
    }
}
