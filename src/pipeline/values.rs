//! The names the tools' command lines give the library's enums, as
//! [`clap::ValueEnum`]: the method (`prefilter --method`, `compare study
//! --methods`) and the lobe (`--lobe` of both). One definition for both
//! binaries, from the names the library already writes in its manifests
//! ([`Method::name`], [`LobeKind::name`]), so a new method is a new name
//! on every command line at once.

use super::LobeKind;
use crate::prefilter::Method;
use clap::builder::PossibleValue;
use clap::ValueEnum;

impl ValueEnum for Method {
    fn value_variants<'a>() -> &'a [Self] {
        &[
            Method::Accurate,
            Method::Mipmap,
            Method::Sh,
            Method::Reduced,
            Method::Auto,
        ]
    }

    fn to_possible_value(&self) -> Option<PossibleValue> {
        Some(PossibleValue::new(self.name()))
    }
}

impl ValueEnum for LobeKind {
    fn value_variants<'a>() -> &'a [Self] {
        &LobeKind::ALL
    }

    fn to_possible_value(&self) -> Option<PossibleValue> {
        Some(PossibleValue::new(self.name()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_method_and_lobe_parses_back_from_its_name() {
        for m in Method::value_variants() {
            assert_eq!(Method::from_str(m.name(), false), Ok(*m));
        }
        for l in LobeKind::value_variants() {
            assert_eq!(LobeKind::from_str(l.name(), false), Ok(*l));
        }
        assert!(Method::from_str("fast", false).is_err());
    }
}
