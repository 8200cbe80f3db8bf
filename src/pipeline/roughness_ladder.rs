//! Which GGX roughness each level of a `--mip-chain` holds: the inverse of
//! the mapping an engine's shader uses to pick a level from a material's
//! perceptual roughness `r`, sampled at the integer levels `m` of an
//! `M`-level chain (`t = m / (M - 1)`, 0 for a single level):
//!
//! | ladder | engine's level from roughness | level `m` holds |
//! |---|---|---|
//! | `linear` | `lod = r (M - 1)`: Khronos glTF IBL sampler, glTF Sample Viewer, Bevy | `r = t` |
//! | `filament` | `lod = (M - 1) r (2 - r)`: Filament | `r = 1 - sqrt(1 - t)` |
//! | `unity` | `lod = 6 r (1.7 - 0.7 r)`: Unity (SRP core) | `r = (1.7 - sqrt(2.89 - 2.8 t)) / 1.4` |
//!
//! The sources read (see the README's GGX section for the lines):
//! - Khronos: `KhronosGroup/glTF-IBL-Sampler` `lib/source/lib.cpp`, the
//!   level loop's `roughness = currentMipLevel / (outputMipLevels - 1)`;
//!   Bevy `crates/bevy_pbr/src/light_probe/environment_map.wgsl`,
//!   `radiance_level = perceptual_roughness * (textureNumLevels - 1)`.
//! - Filament: `shaders/src/light_indirect.fs`
//!   `perceptualRoughnessToLod` (`iblRoughnessOneLevel r (2 - r)`, with
//!   `iblRoughnessOneLevel` the last level), and its inverse
//!   `lodToPerceptualRoughness` in `libs/iblprefilter/src/IBLPrefilterContext.cpp`
//!   applied to `i / (levelCount - 1)`.
//! - Unity: `Unity-Technologies/Graphics`
//!   `Packages/com.unity.render-pipelines.core/ShaderLibrary/ImageBasedLighting.hlsl`,
//!   `PerceptualRoughnessToMipmapLevel` (`r (1.7 - 0.7 r)
//!   UNITY_SPECCUBE_LOD_STEPS`, the steps 6: "we generate 7 mips") and its
//!   inverse `MipmapLevelToPerceptualRoughness`. Unity's shader divides by
//!   its fixed 6, so the chain matches it with 7 levels (`--mip-count 7`,
//!   the default from a 256 cube); other counts are scaled to `M - 1`, as
//!   the shader would be with `UNITY_SPECCUBE_LOD_STEPS = M - 1`.
//!
//! Level 0 holds roughness 0 in every ladder (the input resampled) and the
//! last level roughness 1.

use std::fmt;
use std::str::FromStr;

/// A level-to-roughness mapping of a GGX `--mip-chain`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum RoughnessLadder {
    /// `r = m / (M - 1)`.
    Linear,
    /// Filament's `lod = (M - 1) r (2 - r)`, inverted.
    Filament,
    /// Unity's `lod = (M - 1) r (1.7 - 0.7 r)`, inverted.
    Unity,
}

impl RoughnessLadder {
    /// Every ladder, in the order `--help` lists them.
    pub const ALL: [RoughnessLadder; 3] = [
        RoughnessLadder::Linear,
        RoughnessLadder::Filament,
        RoughnessLadder::Unity,
    ];

    /// The name `--roughness-ladder` takes.
    pub fn name(self) -> &'static str {
        match self {
            RoughnessLadder::Linear => "linear",
            RoughnessLadder::Filament => "filament",
            RoughnessLadder::Unity => "unity",
        }
    }

    /// What the manifest's `roughness_ladder` says: the name and the
    /// mapping it inverts.
    pub fn describe(self) -> &'static str {
        match self {
            RoughnessLadder::Linear => "linear: roughness = m / (M - 1)",
            RoughnessLadder::Filament => {
                "filament: m / (M - 1) = r (2 - r), r = 1 - sqrt(1 - m / (M - 1))"
            }
            RoughnessLadder::Unity => {
                "unity: m / (M - 1) = r (1.7 - 0.7 r), r = (1.7 - sqrt(2.89 - 2.8 m / (M - 1))) / 1.4"
            }
        }
    }

    /// The roughness of level `m` of a `count`-level chain.
    pub fn roughness(self, m: usize, count: usize) -> f64 {
        let t = if count > 1 {
            m as f64 / (count - 1) as f64
        } else {
            0.0
        };
        let r = match self {
            RoughnessLadder::Linear => t,
            RoughnessLadder::Filament => 1.0 - (1.0 - t).max(0.0).sqrt(),
            RoughnessLadder::Unity => (1.7 - (2.89 - 2.8 * t).max(0.0).sqrt()) / 1.4,
        };
        r.clamp(0.0, 1.0)
    }

    /// Every level's roughness, level 0 first.
    pub fn levels(self, count: usize) -> Vec<f64> {
        (0..count).map(|m| self.roughness(m, count)).collect()
    }
}

impl fmt::Display for RoughnessLadder {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// The GGX roughness level `level` of a chain holds under Babylon.js's
/// level rule, for level 0 of side `size` and the shader's lod scale `s`
/// (`lodGenerationScale`).
///
/// Babylon's PBR shader samples level `lod = s log2(size alphaG)`
/// (`getLodFromAlphaG` in `Shaders/ShadersInclude/pbrIBLFunctions.fx`,
/// scaled by `vReflectionMicrosurfaceInfos.y` in
/// `pbrBlockReflection.fx`), `alphaG = r^2 + 0.0005`
/// (`convertRoughnessToAverageSlope`); its own prefilter
/// (`HDRFiltering`) fills level `m >= 1` with GGX at `alphaG = 2^(m / s)
/// / size` and leaves level 0 unfiltered. So level 0 holds roughness 0
/// and level `m >= 1` roughness `sqrt(2^(m / s) / size)`, at most 1 (the
/// shader asks for no more). The `.env` file's scale is 0.8; glTF
/// `EXT_lights_image_based`'s is `(N - 1) / log2(size)` for `N` levels
/// (Babylon's glTF loader), which puts roughness 1 on the last level.
pub fn babylon_lod_roughness(level: usize, size: usize, lod_scale: f64) -> f64 {
    if level == 0 || lod_scale <= 0.0 {
        return 0.0;
    }
    let alpha = (level as f64 / lod_scale).exp2() / size.max(1) as f64;
    alpha.sqrt().min(1.0)
}

/// glTF `EXT_lights_image_based`'s lod scale for `levels` levels from
/// level 0 of side `size`, as Babylon's loader computes it:
/// `(levels - 1) / log2(size)` (0 for a side of 1).
pub fn gltf_lod_scale(levels: usize, size: usize) -> f64 {
    let log2 = (size.max(1) as f64).log2();
    if log2 > 0.0 {
        levels.saturating_sub(1) as f64 / log2
    } else {
        0.0
    }
}

/// An unknown `--roughness-ladder` name.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("{0:?} is not a roughness ladder (linear, filament or unity)")]
pub struct ParseLadderError(String);

impl FromStr for RoughnessLadder {
    type Err = ParseLadderError;

    fn from_str(text: &str) -> Result<Self, Self::Err> {
        RoughnessLadder::ALL
            .into_iter()
            .find(|l| l.name() == text)
            .ok_or_else(|| ParseLadderError(text.to_string()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn babylons_rule_on_paper() {
        // glTF, 7 levels from 256: s = 6 / 8, level m holds alphaG =
        // 256^(m / 6 - 1): level 3 at 2^-4 (r = 1/4), level 6 at 1.
        let s = gltf_lod_scale(7, 256);
        assert_eq!(s, 0.75);
        assert_eq!(babylon_lod_roughness(0, 256, s), 0.0);
        assert!((babylon_lod_roughness(3, 256, s) - 0.25).abs() < 1e-15);
        assert!((babylon_lod_roughness(6, 256, s) - 1.0).abs() < 1e-15);
        // Level 1: 2^(-20/3 / 2) = 2^(-10/3).
        let want = 2f64.powf(-10.0 / 3.0);
        assert!((babylon_lod_roughness(1, 256, s) - want).abs() < 1e-15);
        // .env, scale 0.8, side 256: level 4 at 2^(5 - 8), capped at 1
        // from level 7 (2^(8.75 - 8) > 1).
        assert!((babylon_lod_roughness(4, 256, 0.8) - 0.125f64.sqrt()).abs() < 1e-15);
        // Level 6: 2^7.5 / 256 = 0.70711, roughness 0.84090; 7 and 8
        // would be alpha 1.68 and 4.
        assert!((babylon_lod_roughness(6, 256, 0.8) - 0.5f64.sqrt().sqrt()).abs() < 1e-15);
        assert_eq!(babylon_lod_roughness(7, 256, 0.8), 1.0);
        assert_eq!(babylon_lod_roughness(8, 256, 0.8), 1.0);
        // Babylon's shader level of each roughness is the level again.
        for m in 1..7 {
            let r = babylon_lod_roughness(m, 256, s);
            let lod = s * (256.0 * r * r).log2();
            assert!((lod - m as f64).abs() < 1e-12, "{m}: {lod}");
        }
    }

    #[test]
    fn each_ladder_inverts_its_engines_level_function() {
        // The engines' own level-from-roughness functions, written out:
        // the level each ladder's roughness maps back to is m.
        let filament = |r: f64, last: f64| last * r * (2.0 - r);
        let unity = |r: f64, last: f64| last * r * (1.7 - 0.7 * r);
        for count in [2usize, 5, 7, 9] {
            let last = (count - 1) as f64;
            for m in 0..count {
                let r = RoughnessLadder::Filament.roughness(m, count);
                assert!((filament(r, last) - m as f64).abs() < 1e-12, "{count} {m}");
                let r = RoughnessLadder::Unity.roughness(m, count);
                assert!((unity(r, last) - m as f64).abs() < 1e-12, "{count} {m}");
                let r = RoughnessLadder::Linear.roughness(m, count);
                assert!((r * last - m as f64).abs() < 1e-12);
            }
        }
        // On paper, 7 levels: Filament r = 1 - sqrt(1 - m/6), level 3 is
        // 1 - sqrt(1/2); Unity level 3: (1.7 - sqrt(2.89 - 1.4)) / 1.4.
        let f = RoughnessLadder::Filament.levels(7);
        assert!((f[3] - (1.0 - 0.5f64.sqrt())).abs() < 1e-15);
        assert_eq!((f[0], f[6]), (0.0, 1.0));
        let u = RoughnessLadder::Unity.levels(7);
        assert!((u[3] - (1.7 - 1.49f64.sqrt()) / 1.4).abs() < 1e-15);
        assert!((u[6] - 1.0).abs() < 1e-15 && u[0] == 0.0);
        assert_eq!(RoughnessLadder::Linear.levels(1), [0.0]);
        assert_eq!("unity".parse(), Ok(RoughnessLadder::Unity));
        assert!("unreal".parse::<RoughnessLadder>().is_err());
    }
}
