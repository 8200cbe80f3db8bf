//! The instruction-set level the library's vector kernels run at, detected
//! once for the whole process.
//!
//! Rules:
//!
//! - **One level, detected once.** [`level`] is the level every kernel
//!   dispatches on (prefilter's accurate kernel and the SH cube
//!   projection today); nothing else in the library asks the CPU.
//! - **No level changes a byte.** Every level computes the same IEEE
//!   operations in the same order, fused multiply-adds included
//!   (CONVENTIONS section 8). [`Level::Avx2`] and [`Level::Avx512`] mean
//!   "with FMA"; [`Level::Portable`] writes the same `mul_add`s in plain
//!   Rust: on aarch64 that is the hardware's fused multiply-add, on an
//!   x86-64 build without the `fma` target feature it is a call to the C
//!   library's `fmaf` (exact, and slow on a CPU without FMA, where it is
//!   done in software). The level is a matter of speed only.
//! - **The environment may force a level**: [`ENV_VAR`]
//!   (`LIGHTPROBE_SIMD=portable|avx2|avx512`), for tests that compare the
//!   levels and for measuring them. Unset or empty, the best level the
//!   CPU has is used. A level the CPU lacks, or an unknown value, is an
//!   error from [`from_env`], which the binaries call at start-up;
//!   [`level`] never fails and then uses the best level the CPU has.
//!
//! ```text
//!   LIGHTPROBE_SIMD   unset / ""   -> best of available()
//!                     portable     -> Portable (always available)
//!                     avx2         -> Avx2     (AVX2 + FMA)
//!                     avx512       -> Avx512   (AVX-512F + FMA)
//! ```

use std::fmt;
use std::sync::OnceLock;

/// The environment variable that forces a level.
pub const ENV_VAR: &str = "LIGHTPROBE_SIMD";

/// An instruction-set level, slowest first.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Level {
    /// Plain Rust for any CPU (what an aarch64 build runs).
    Portable,
    /// x86-64 AVX2 with FMA.
    Avx2,
    /// x86-64 AVX-512F with FMA.
    Avx512,
}

impl Level {
    /// Every level, slowest first.
    pub const ALL: [Level; 3] = [Level::Portable, Level::Avx2, Level::Avx512];

    /// The name [`ENV_VAR`] and the manifest use: `portable`, `avx2`,
    /// `avx512`.
    pub fn name(self) -> &'static str {
        match self {
            Level::Portable => "portable",
            Level::Avx2 => "avx2",
            Level::Avx512 => "avx512",
        }
    }

    /// What the level needs, as an error message says it.
    fn needs(self) -> &'static str {
        match self {
            Level::Portable => "nothing",
            Level::Avx2 => "AVX2 with FMA",
            Level::Avx512 => "AVX-512F with FMA",
        }
    }

    /// Whether this CPU runs the level.
    fn detected(self) -> bool {
        match self {
            Level::Portable => true,
            #[cfg(target_arch = "x86_64")]
            Level::Avx2 => {
                std::arch::is_x86_feature_detected!("avx2")
                    && std::arch::is_x86_feature_detected!("fma")
            }
            #[cfg(target_arch = "x86_64")]
            Level::Avx512 => {
                std::arch::is_x86_feature_detected!("avx512f")
                    && std::arch::is_x86_feature_detected!("fma")
            }
            #[cfg(not(target_arch = "x86_64"))]
            Level::Avx2 | Level::Avx512 => false,
        }
    }
}

impl fmt::Display for Level {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// Why [`ENV_VAR`] names no level this process can use. The message is
/// one line naming the variable, its value and what is wrong.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum SimdError {
    /// Not one of the names.
    #[error("{ENV_VAR}={value}: unknown level (expected portable, avx2 or avx512)")]
    Unknown {
        /// The variable's value (lossily decoded).
        value: String,
    },
    /// A level this CPU does not have.
    #[error("{ENV_VAR}={}: this CPU has no {} (it has: {})", .level, .level.needs(), names(.available))]
    Unavailable {
        /// The level asked for.
        level: Level,
        /// The levels this CPU has.
        available: Vec<Level>,
    },
}

/// `portable, avx2`.
fn names(levels: &[Level]) -> String {
    levels
        .iter()
        .map(|l| l.name())
        .collect::<Vec<_>>()
        .join(", ")
}

/// The levels this CPU has, slowest first ([`Level::Portable`] always).
pub fn available() -> Vec<Level> {
    static AVAILABLE: OnceLock<Vec<Level>> = OnceLock::new();
    AVAILABLE
        .get_or_init(|| Level::ALL.into_iter().filter(|l| l.detected()).collect())
        .clone()
}

/// The fastest level of [`available`].
pub fn best() -> Level {
    available().into_iter().max().unwrap_or(Level::Portable)
}

/// The level a value of [`ENV_VAR`] asks for, given the levels the CPU
/// has (`available`): empty means the best of them.
pub fn parse(value: &str, available: &[Level]) -> Result<Level, SimdError> {
    if value.is_empty() {
        return Ok(available.iter().copied().max().unwrap_or(Level::Portable));
    }
    let level = Level::ALL
        .into_iter()
        .find(|l| l.name() == value)
        .ok_or_else(|| SimdError::Unknown {
            value: value.to_string(),
        })?;
    if available.contains(&level) {
        Ok(level)
    } else {
        Err(SimdError::Unavailable {
            level,
            available: available.to_vec(),
        })
    }
}

/// The level [`ENV_VAR`] asks for on this CPU (the best one when it is
/// unset), or why it names none. The binaries call this at start-up and
/// refuse to run on an error.
pub fn from_env() -> Result<Level, SimdError> {
    match std::env::var_os(ENV_VAR) {
        None => Ok(best()),
        Some(value) => parse(&value.to_string_lossy(), &available()),
    }
}

/// The level the kernels run at: [`from_env`]'s, read once; the best
/// level the CPU has when that is an error. Never panics.
pub fn level() -> Level {
    static LEVEL: OnceLock<Level> = OnceLock::new();
    *LEVEL.get_or_init(|| from_env().unwrap_or_else(|_| best()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_parse_back_on_a_cpu_that_has_them() {
        for level in Level::ALL {
            assert_eq!(parse(level.name(), &Level::ALL), Ok(level));
            assert_eq!(level.to_string(), level.name());
        }
        assert_eq!(parse("", &[Level::Portable, Level::Avx2]), Ok(Level::Avx2));
        assert_eq!(parse("", &[]), Ok(Level::Portable));
    }

    #[test]
    fn unknown_and_missing_levels_are_one_line_errors() {
        let have = [Level::Portable, Level::Avx2];
        let missing = parse("avx512", &have).unwrap_err();
        assert_eq!(
            missing.to_string(),
            "LIGHTPROBE_SIMD=avx512: this CPU has no AVX-512F with FMA (it has: portable, avx2)"
        );
        let arm = parse("avx2", &[Level::Portable]).unwrap_err();
        assert_eq!(
            arm.to_string(),
            "LIGHTPROBE_SIMD=avx2: this CPU has no AVX2 with FMA (it has: portable)"
        );
        // Names are exact: no case folding, no spaces, no aliases.
        for value in ["AVX2", " avx2", "sse2", "avx-512", "fma"] {
            let error = parse(value, &Level::ALL).unwrap_err();
            assert_eq!(
                error.to_string(),
                format!(
                    "LIGHTPROBE_SIMD={value}: unknown level (expected portable, avx2 or avx512)"
                )
            );
            assert!(!error.to_string().contains('\n'));
        }
    }

    #[test]
    fn this_cpu_has_portable_and_level_is_one_of_its_levels() {
        let have = available();
        assert_eq!(have.first(), Some(&Level::Portable));
        assert!(have.windows(2).all(|w| w[0] < w[1]));
        assert!(have.contains(&level()));
        assert_eq!(best(), *have.last().unwrap());
    }
}
