//! A map's SH coefficients and their JSON form.
//!
//! Rules: RGB in `f64`, indexed `i = l (l + 1) + m` (so ordered by band:
//! the first `b^2` are the projection on `b` bands, [`ShCoefficients::prefix`]),
//! in the basis of [`crate::sphere::sh`] (no Condon-Shortley phase) and
//! the world frame of CONVENTIONS.md; the JSON says both.

use crate::sphere::sh::{sh_count, sh_index};
use serde_json::{json, Value};

/// A map's SH coefficients, RGB, in `f64`.
#[derive(Clone, Debug, PartialEq)]
pub struct ShCoefficients {
    /// Number of bands `B`.
    pub bands: usize,
    /// `B^2` coefficients by index `i = l (l + 1) + m`.
    pub coefficients: Vec<[f64; 3]>,
}

impl ShCoefficients {
    /// Coefficient `(l, m)`; panics unless `|m| <= l < bands`.
    pub fn get(&self, l: usize, m: isize) -> [f64; 3] {
        self.coefficients[sh_index(l, m)]
    }

    /// The JSON form the CLI writes for `--sh-coefficients`:
    /// `{"bands", "basis", "frame", "coefficients": [[r, g, b], ...]}`.
    pub fn to_json(&self) -> Value {
        json!({
            "bands": self.bands,
            "basis": "real, i = l(l+1)+m, without Condon-Shortley phase",
            "frame": "CONVENTIONS.md world axes",
            "coefficients": self.coefficients,
        })
    }

    /// The first `bands` bands: the coefficients `i < bands^2`, since `i =
    /// l (l + 1) + m` orders them by band. Each coefficient is its own
    /// integral over the map, so these are the projection on `bands`
    /// bands, up to the quadrature's tolerance (bit for bit where that
    /// projection's rule has the same nodes; see the module doc). Panics
    /// if `bands > self.bands`.
    pub fn prefix(&self, bands: usize) -> ShCoefficients {
        assert!(bands <= self.bands, "{bands} of {} bands", self.bands);
        ShCoefficients {
            bands,
            coefficients: self.coefficients[..sh_count(bands)].to_vec(),
        }
    }

    /// Every coefficient of band `l` times `factors[l]`.
    pub(super) fn scaled(&self, factors: &[f64]) -> ShCoefficients {
        let mut coefficients = self.coefficients.clone();
        for (l, &f) in factors.iter().enumerate() {
            for c in &mut coefficients[l * l..(l + 1) * (l + 1)] {
                *c = c.map(|v| v * f);
            }
        }
        ShCoefficients {
            bands: self.bands,
            coefficients,
        }
    }
}
