//! How each output was made, beyond its method: the SH settings that made
//! an SH output and the pyramid level and check that made a reduced one,
//! as typed values (fields in the order the manifest has always listed
//! them: alphabetical, as the JSON objects they were first written from
//! sorted them). Every field reads with a default, so a manifest of an
//! older version that lacked one still reads.

use serde::{Deserialize, Serialize};

/// The SH settings of a run (`params.sh`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ShSettings {
    /// Bands `B` (degrees `l < B`).
    #[serde(default)]
    pub bands: usize,
    /// The window, as `--sh-window` names it (`none`, `hann`, `sloan:1e-7`).
    #[serde(default)]
    pub window: String,
    /// A window applies only to lobes that miss more than this share.
    #[serde(default)]
    pub window_min_truncation: f64,
}

/// How an SH output (or chain level) was made: its own bands (under auto,
/// at most the run's), the window and whether it applied to this lobe.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ShProvenance {
    /// Bands of this output.
    #[serde(default)]
    pub bands: usize,
    /// The run's window.
    #[serde(default)]
    pub window: String,
    /// Whether the window was applied to this output's lobe.
    #[serde(default)]
    pub window_applied: bool,
    /// The run's threshold for applying a window.
    #[serde(default)]
    pub window_min_truncation: f64,
}

/// How a reduced output (or chain level) was made: the pyramid level it
/// summed, that level's side, the check lattice's side and the error
/// measured on it against the accurate method.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ReducedProvenance {
    /// The check lattice's side.
    #[serde(default)]
    pub check_size: usize,
    /// The pyramid level's side (a cube's face, an equirect map's rows).
    #[serde(default)]
    pub input_side: usize,
    /// The pyramid level, `>= 1`.
    #[serde(default)]
    pub level: usize,
    /// Relative RMSE on the check lattice against accurate.
    #[serde(default)]
    pub measured_error: f64,
}
