//! Babylon.js's `.env` environment file, version 2, as its
//! `EnvironmentTextureTools` writes and reads it (BabylonJS/Babylon.js,
//! `packages/dev/core/src/Misc/environmentTextureTools.pure.ts`, commit
//! d9a493d9: `CreateEnvTextureAsync`, `GetEnvInfo`,
//! `CreateRadianceImageDataArrayBufferViews`, `_UploadLevelsAsync`).
//!
//! ```text
//!   86 16 87 96 f6 d6 96 36          the 8-byte magic
//!   {"version":2,"width":N, ...}\0   the manifest: ASCII JSON, a NUL after it
//!   PNG PNG PNG ... (6 (log2 N + 1))  level 0's +X -X +Y -Y +Z -Z, then level 1's, ...
//! ```
//!
//! # Rules
//! - **Manifest**, in the order Babylon's writer makes it:
//!   `{"version":2,"width":N,"imageType":"image/png","irradiance":{"x":[r,g,b],
//!   "y", "z", "xx", "yy", "zz", "yz", "zx", "xy"},"specular":{"mipmaps":
//!   [{"length":L,"position":P}, ...],"lodGenerationScale":0.8}}`. `position`
//!   counts from the byte after the NUL (Babylon's `binaryDataPosition`);
//!   the images follow one another in the manifest's order. The
//!   irradiance is Babylon's `SphericalPolynomial` (its frame and form:
//!   `crate::prefilter::babylon_polynomial`); no irradiance texture.
//! - **Levels**: every level down to 1 x 1, `log2 N + 1` of them (the
//!   reader refuses any other count: `Unsupported specular mipmaps
//!   number`), `N` a power of two (`Texture size must be a power of
//!   two`). Level `m` holds the GGX lobe of `alphaG = 2^(m / 0.8) / N`
//!   (`crate::pipeline::babylon_lod_roughness` at the scale
//!   [`ENV_LOD_GENERATION_SCALE`]).
//! - **Faces**: RGBA8 PNGs of RGBD texels ([`super::rgbd`]), in Babylon's
//!   frame, which is the GL face rule read unmirrored: a face holds what
//!   our cube files hold (CONVENTIONS section 3, world `(-d_x, d_y, d_z)`
//!   at the GL direction `d`), **bottom row first**. Babylon's writer
//!   reads each face back from the GPU (`readPixels`, row 0 at `t = 0`),
//!   draws it into a texture made with `invertY` and reads that back, so
//!   the PNG's row 0 is the face's `t = 1`; its reader uploads the PNG
//!   with `invertY` again (or, expanding RGBD, samples the flipped upload
//!   from `t = 0`), which puts it back.
//! - Bytes: the same for the same levels (the `image` crate's PNG encoder
//!   at its defaults; the manifest's numbers as `serde_json` prints them).

use super::rgbd::{rgbd_png, RgbdLoss};
use super::{layout, write_atomic, IoError};
use crate::envmap::{EnvMap, Grid};
use std::io::Write;
use std::path::Path;

/// The file's first eight bytes (`MagicBytes`).
pub const ENV_MAGIC: [u8; 8] = [0x86, 0x16, 0x87, 0x96, 0xf6, 0xd6, 0x96, 0x36];

/// The manifest's `version`.
pub const ENV_VERSION: u32 = 2;

/// The manifest's `specular.lodGenerationScale`: Babylon's own filter's
/// (`HDRFiltering._lodGenerationScale`, `Materials/Textures/Filtering/hdrFiltering.ts`),
/// also what its reader assumes when the field is missing.
pub const ENV_LOD_GENERATION_SCALE: f64 = 0.8;

/// The names of the irradiance polynomial's terms, in the manifest's order.
const IRRADIANCE_TERMS: [&str; 9] = ["x", "y", "z", "xx", "yy", "zz", "yz", "zx", "xy"];

/// The number of levels of a `.env` file of side `size` (a power of
/// two): down to 1 x 1, `log2 size + 1`.
pub fn env_level_count(size: usize) -> usize {
    size.max(1).ilog2() as usize + 1
}

/// Writes `levels` (level `m` a cube of side `N >> m`, `N` a power of
/// two, down to 1 x 1) and the irradiance `polynomial` (Babylon's terms
/// `x, y, z, xx, yy, zz, yz, zx, xy`, RGB each) as a `.env` file at
/// `path`, atomically; returns what RGBD could not hold.
pub fn write_env(
    levels: &[EnvMap],
    polynomial: &[[f64; 3]; 9],
    path: &Path,
) -> Result<RgbdLoss, IoError> {
    let size = match levels.first().map(EnvMap::grid) {
        Some(Grid::Cube { size }) => size,
        _ => return Err(IoError::unsupported(path, "a .env file holds a cube map")),
    };
    if !size.is_power_of_two() {
        return Err(IoError::unsupported(
            path,
            format!("a .env cube's side is a power of two, not {size}"),
        ));
    }
    let count = env_level_count(size);
    if levels.len() != count {
        return Err(IoError::unsupported(
            path,
            format!(
                "a .env file of side {size} holds {count} levels (down to 1 x 1), not {}",
                levels.len()
            ),
        ));
    }
    let mut images = Vec::with_capacity(6 * count);
    let mut loss = RgbdLoss::default();
    for (m, level) in levels.iter().enumerate() {
        let n = size >> m;
        if level.grid() != (Grid::Cube { size: n }) {
            return Err(IoError::unsupported(
                path,
                format!("level {m} of a .env chain of side {size} is a cube of side {n}"),
            ));
        }
        loss = loss.combined(RgbdLoss::of(level.texels()));
        images.extend(babylon_faces(n, level.texels()));
    }
    let manifest = manifest(size, polynomial, &images);
    write_atomic(path, |w| {
        let mut put = |bytes: &[u8]| w.write_all(bytes).map_err(|e| IoError::write(path, e));
        put(&ENV_MAGIC)?;
        put(manifest.as_bytes())?;
        put(&[0])?;
        for image in &images {
            put(image)?;
        }
        Ok(())
    })?;
    Ok(loss)
}

/// The six RGBD PNG faces (`+X, -X, +Y, -Y, +Z, -Z`) of a cube of side
/// `n` (`texels` in the grid's order) as Babylon uploads them: under the
/// cube files' face rule, bottom row first (module rules). The `.env`
/// file's faces, and glTF `EXT_lights_image_based`'s, whose images
/// Babylon's loader uploads by the same routine (`RawCubeTexture.updateRGBDAsync`
/// is `_UpdateRGBDAsync` of `environmentTextureTools`).
pub fn babylon_faces(n: usize, texels: &[[f32; 3]]) -> [Vec<u8>; 6] {
    let disk = layout::mirrored_in_x(n, texels);
    std::array::from_fn(|k| {
        let face = layout::face_view(n, &disk, k);
        let bottom_first: Vec<[f32; 3]> = face
            .texels
            .chunks_exact(n)
            .rev()
            .flatten()
            .copied()
            .collect();
        rgbd_png(n, n, &bottom_first)
    })
}

/// The manifest's JSON, keys in Babylon's order, no spaces (as
/// `JSON.stringify` writes it).
fn manifest(size: usize, polynomial: &[[f64; 3]; 9], images: &[Vec<u8>]) -> String {
    let number = |v: f64| serde_json::to_string(&v).expect("JSON");
    let irradiance: Vec<String> = IRRADIANCE_TERMS
        .iter()
        .zip(polynomial)
        .map(|(name, rgb)| {
            format!(
                "\"{name}\":[{},{},{}]",
                number(rgb[0]),
                number(rgb[1]),
                number(rgb[2])
            )
        })
        .collect();
    let mut position = 0;
    let mipmaps: Vec<String> = images
        .iter()
        .map(|image| {
            let entry = format!("{{\"length\":{},\"position\":{position}}}", image.len());
            position += image.len();
            entry
        })
        .collect();
    format!(
        "{{\"version\":{ENV_VERSION},\"width\":{size},\"imageType\":\"image/png\",\"irradiance\":{{{}}},\"specular\":{{\"mipmaps\":[{}],\"lodGenerationScale\":{}}}}}",
        irradiance.join(","),
        mipmaps.join(","),
        number(ENV_LOD_GENERATION_SCALE)
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_file_holds_every_level_down_to_1x1() {
        // 256: 9 levels (their roughness: pipeline::babylon_lod_roughness).
        assert_eq!(env_level_count(256), 9);
        assert_eq!(env_level_count(1), 1);
    }

    #[test]
    fn a_chain_that_does_not_reach_1x1_is_refused() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("x.env");
        let levels: Vec<EnvMap> = [4, 2]
            .map(|size| EnvMap::from_fn(Grid::Cube { size }, |_| [1.0; 3]))
            .to_vec();
        let err = write_env(&levels, &[[0.0; 3]; 9], &path).unwrap_err();
        assert!(err.to_string().contains("holds 3 levels"), "{err}");
        assert!(!path.exists());
    }
}
