//! The engines `--sh-export` writes a 3-band light probe for, one file
//! each in the output folder.
//!
//! Rules: the names parse as the CLI spells them; every engine's file is
//! made from one projection of the input on 3 bands; the canonical order
//! (three, filament, babylon, unity) is the order the files are written and
//! listed in.

use super::{babylon, filament, three, unity, ShCoefficients};
use serde_json::Value;

/// An engine `--sh-export` writes a light probe for.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum ShEngine {
    /// three.js `SphericalHarmonics3`: `sh_three.json`.
    Three,
    /// Filament `IndirectLight::Builder::irradiance(3, sh)`: `sh_filament.json`.
    Filament,
    /// Babylon.js `SphericalPolynomial` (the `.env` manifest's
    /// irradiance): `sh_babylon.json`.
    Babylon,
    /// Unity `SphericalHarmonicsL2`: `sh_unity.json`.
    Unity,
}

impl ShEngine {
    /// Every engine, in the canonical order.
    pub const ALL: [ShEngine; 4] = [
        ShEngine::Three,
        ShEngine::Filament,
        ShEngine::Babylon,
        ShEngine::Unity,
    ];

    /// The name the CLI takes.
    pub fn name(self) -> &'static str {
        match self {
            ShEngine::Three => "three",
            ShEngine::Filament => "filament",
            ShEngine::Babylon => "babylon",
            ShEngine::Unity => "unity",
        }
    }

    /// The file written in the output folder.
    pub fn file_name(self) -> &'static str {
        match self {
            ShEngine::Three => "sh_three.json",
            ShEngine::Filament => "sh_filament.json",
            ShEngine::Babylon => "sh_babylon.json",
            ShEngine::Unity => "sh_unity.json",
        }
    }

    /// The file's JSON, from a projection of at least 3 bands.
    pub fn json(self, sh: &ShCoefficients) -> Value {
        match self {
            ShEngine::Three => three::three_json(sh),
            ShEngine::Filament => filament::filament_json(sh),
            ShEngine::Babylon => babylon::babylon_json(sh),
            ShEngine::Unity => unity::unity_json(sh),
        }
    }
}
