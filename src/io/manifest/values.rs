//! The manifest's named values, each a serde enum written as the name the
//! manifest has always used: an output's kind and layout, the run's method
//! and lobe. A name this version does not know (a newer tool's, a
//! hand-written manifest's) is kept as it is, so any manifest reads.

use crate::io::{Format, Layout};
use serde::{Deserialize, Deserializer, Serialize, Serializer};
use std::fmt;

/// Writes `$t` as its name and reads it back from any string.
macro_rules! by_name {
    ($t:ty) => {
        impl Serialize for $t {
            fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
                s.serialize_str(self.as_str())
            }
        }

        impl<'de> Deserialize<'de> for $t {
            fn deserialize<D: Deserializer<'de>>(d: D) -> Result<$t, D::Error> {
                Ok(<$t>::from_name(&String::deserialize(d)?))
            }
        }

        impl fmt::Display for $t {
            fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                f.write_str(self.as_str())
            }
        }

        impl PartialEq<&str> for $t {
            fn eq(&self, other: &&str) -> bool {
                self.as_str() == *other
            }
        }
    };
}

/// What an output is.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum OutputKind {
    /// The irradiance map.
    Irradiance,
    /// A reflection map (Phong or GGX).
    Reflection,
    /// One KTX2 or DDS cube map of reflection levels.
    ReflectionChain,
    /// The split-sum DFG table (`--brdf-lut`): no map on the sphere.
    BrdfLut,
    /// A kind this version does not know.
    Other(String),
}

impl OutputKind {
    /// The manifest's name.
    pub fn as_str(&self) -> &str {
        match self {
            OutputKind::Irradiance => "irradiance",
            OutputKind::Reflection => "reflection",
            OutputKind::ReflectionChain => "reflection_chain",
            OutputKind::BrdfLut => "brdf_lut",
            OutputKind::Other(name) => name,
        }
    }

    fn from_name(name: &str) -> OutputKind {
        match name {
            "irradiance" => OutputKind::Irradiance,
            "reflection" => OutputKind::Reflection,
            "reflection_chain" => OutputKind::ReflectionChain,
            "brdf_lut" => OutputKind::BrdfLut,
            other => OutputKind::Other(other.into()),
        }
    }
}

by_name!(OutputKind);

/// How an output's file lays its texels out.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum OutputLayout {
    /// A map on the sphere in one of the layouts `io` reads and writes.
    Map(Layout),
    /// A table (the BRDF table): rows and columns, no directions.
    Table,
    /// A layout this version does not know.
    Other(String),
}

impl OutputLayout {
    /// The manifest's name.
    pub fn as_str(&self) -> &str {
        match self {
            OutputLayout::Map(layout) => layout.name(),
            OutputLayout::Table => "table",
            OutputLayout::Other(name) => name,
        }
    }

    /// The map layout, if the output is a map in a known layout.
    pub fn map(&self) -> Option<Layout> {
        match self {
            OutputLayout::Map(layout) => Some(*layout),
            _ => None,
        }
    }

    fn from_name(name: &str) -> OutputLayout {
        match (name, Layout::from_name(name)) {
            (_, Some(layout)) => OutputLayout::Map(layout),
            ("table", None) => OutputLayout::Table,
            (other, None) => OutputLayout::Other(other.into()),
        }
    }
}

by_name!(OutputLayout);

/// The method a run was asked for.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum RunMethod {
    /// Every input texel with its exact solid angle.
    Accurate,
    /// A box-filtered pyramid.
    Mipmap,
    /// Spherical harmonics.
    Sh,
    /// Accurate's sums on a coarser level of the pyramid.
    Reduced,
    /// The fastest method within the error target, per output.
    Auto,
    /// A method this version does not know.
    Other(String),
}

impl RunMethod {
    /// The manifest's name.
    pub fn as_str(&self) -> &str {
        match self {
            RunMethod::Accurate => "accurate",
            RunMethod::Mipmap => "mipmap",
            RunMethod::Sh => "sh",
            RunMethod::Reduced => "reduced",
            RunMethod::Auto => "auto",
            RunMethod::Other(name) => name,
        }
    }

    fn from_name(name: &str) -> RunMethod {
        match name {
            "accurate" => RunMethod::Accurate,
            "mipmap" => RunMethod::Mipmap,
            "sh" => RunMethod::Sh,
            "reduced" => RunMethod::Reduced,
            "auto" => RunMethod::Auto,
            other => RunMethod::Other(other.into()),
        }
    }
}

by_name!(RunMethod);

/// The method that made one output or one chain level.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum OutputMethod {
    /// Every input texel with its exact solid angle.
    Accurate,
    /// A box-filtered pyramid.
    Mipmap,
    /// Spherical harmonics.
    Sh,
    /// Accurate's sums on a coarser level of the pyramid.
    Reduced,
    /// Not filtered: the input resampled (a chain's level 0 under
    /// `exclude_base`), written `none`.
    Unfiltered,
    /// The BRDF table's numerical integration.
    Quadrature,
    /// A chain whose levels were made by more than one method.
    Mixed,
    /// A method this version does not know.
    Other(String),
}

impl OutputMethod {
    /// The manifest's name.
    pub fn as_str(&self) -> &str {
        match self {
            OutputMethod::Accurate => "accurate",
            OutputMethod::Mipmap => "mipmap",
            OutputMethod::Sh => "sh",
            OutputMethod::Reduced => "reduced",
            OutputMethod::Unfiltered => "none",
            OutputMethod::Quadrature => "quadrature",
            OutputMethod::Mixed => "mixed",
            OutputMethod::Other(name) => name,
        }
    }

    fn from_name(name: &str) -> OutputMethod {
        match name {
            "accurate" => OutputMethod::Accurate,
            "mipmap" => OutputMethod::Mipmap,
            "sh" => OutputMethod::Sh,
            "reduced" => OutputMethod::Reduced,
            "none" => OutputMethod::Unfiltered,
            "quadrature" => OutputMethod::Quadrature,
            "mixed" => OutputMethod::Mixed,
            other => OutputMethod::Other(other.into()),
        }
    }
}

by_name!(OutputMethod);

/// The reflection lobe of a run.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum LobeName {
    /// Normalised Phong.
    Phong,
    /// Split-sum GGX.
    Ggx,
}

/// A [`Layout`] as its name.
pub mod layout_name {
    use super::*;

    /// Writes the name.
    pub fn serialize<S: Serializer>(layout: &Layout, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(layout.name())
    }

    /// Reads a known name.
    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Layout, D::Error> {
        let name = String::deserialize(d)?;
        Layout::from_name(&name)
            .ok_or_else(|| serde::de::Error::custom(format!("unknown layout {name:?}")))
    }
}

/// A [`Format`] as its extension.
pub mod format_name {
    use super::*;

    /// Writes the extension.
    pub fn serialize<S: Serializer>(format: &Format, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(format.extension())
    }

    /// Reads a known extension.
    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Format, D::Error> {
        let name = String::deserialize(d)?;
        Format::from_path(std::path::Path::new(&format!("x.{name}")))
            .map_err(|_| serde::de::Error::custom(format!("unknown format {name:?}")))
    }
}

/// Whole numbers written without a fraction (`80`, `2.5`): shininess as
/// the manifest has always listed it.
pub fn whole(v: f64) -> serde_json::Value {
    if v.fract() == 0.0 && v.abs() < 9.0e15 {
        serde_json::Value::from(v as i64)
    } else {
        serde_json::Value::from(v)
    }
}

/// `Option<f64>` with [`whole`] numbers.
pub fn whole_as_integer<S: Serializer>(value: &Option<f64>, s: S) -> Result<S::Ok, S::Error> {
    match value {
        Some(v) => whole(*v).serialize(s),
        None => s.serialize_none(),
    }
}

/// A list of [`whole`] numbers.
pub fn whole_list<S: Serializer>(values: &[f64], s: S) -> Result<S::Ok, S::Error> {
    s.collect_seq(values.iter().map(|&v| whole(v)))
}

impl From<&str> for OutputKind {
    fn from(name: &str) -> OutputKind {
        OutputKind::from_name(name)
    }
}

impl From<&str> for OutputLayout {
    fn from(name: &str) -> OutputLayout {
        OutputLayout::from_name(name)
    }
}

impl From<Layout> for OutputLayout {
    fn from(layout: Layout) -> OutputLayout {
        OutputLayout::Map(layout)
    }
}

impl From<&str> for RunMethod {
    fn from(name: &str) -> RunMethod {
        RunMethod::from_name(name)
    }
}
