//! The filter lobes of CONVENTIONS.md section 4 and their cut-off cones.
//!
//! Every lobe is a power of the cosine to the lobe axis, `k(c) = max(0, c)^e`:
//! `e = 1` for irradiance (the clamped cosine) and `e = s` for a normalised
//! Phong reflection lobe of shininess `s`. The accurate method normalises by
//! the discrete weight sum, so the analytic constants (`1 / pi`,
//! `(s + 1) / (2 pi)`) cancel and never appear in the sums.
//!
//! With a bounds tolerance `eps`, texels whose weight `c^e` is below `eps`
//! are skipped: those outside the cone `c < eps^(1 / e)`, i.e. beyond
//! `theta_max = acos(eps^(1 / e))` (THEORY section 3).

use crate::envmap::Grid;
use std::f64::consts::PI;

/// What a prefiltered map holds.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Lobe {
    /// `I(n) = (1 / pi) integral L(w) max(0, n.w) dw`.
    Irradiance,
    /// `R_s(r) = ((s + 1) / (2 pi)) integral L(w) max(0, r.w)^s dw`, `s > 0`.
    Phong {
        /// The shininess `s`, any real number above 0.
        shininess: f64,
    },
}

impl Lobe {
    /// The cosine power `e` of the lobe.
    pub fn exponent(&self) -> f64 {
        match *self {
            Lobe::Irradiance => 1.0,
            Lobe::Phong { shininess } => shininess,
        }
    }

    /// Cosine below which the lobe's weight is under `eps`: `eps^(1 / e)`.
    pub fn cutoff_cos(&self, eps: f64) -> f64 {
        eps.powf(1.0 / self.exponent())
    }

    /// Angle at which the lobe falls to half its peak, `acos(2^(-1 / e))`.
    pub fn half_angle(&self) -> f64 {
        0.5f64.powf(1.0 / self.exponent()).acos()
    }

    /// The output grid a lobe gets when no size is asked for, on an
    /// equirect (`cube == false`) or cube grid, for an input on `input`.
    ///
    /// Irradiance is 32 (`64 x 32` equirect, `32 x 32` faces). A reflection
    /// map gets the smallest power of two `N` whose texels are at most half
    /// the lobe's half-width (texel angle `pi / N` on equirect maps,
    /// `pi / (2 N)` on cube faces), at least 8: on equirect maps s = 10 ->
    /// 32, 80 -> 64, 320 -> 128, 1000 -> 256 (cube faces half that). Never
    /// finer than the input: `N` is capped where the output's texel angle
    /// would drop below the input's.
    pub fn default_grid(&self, cube: bool, input: Grid) -> Grid {
        let per_texel = if cube { PI / 2.0 } else { PI };
        let wanted = match self {
            Lobe::Irradiance => IRRADIANCE_SIDE,
            Lobe::Phong { .. } => {
                let needed = (per_texel / (self.half_angle() / 2.0)).ceil() as usize;
                needed.next_power_of_two().max(MIN_REFLECTION_SIDE)
            }
        };
        let finest = ((per_texel / input.texel_angle()).round() as usize).max(1);
        let side = wanted.min(finest);
        if cube {
            Grid::Cube { size: side }
        } else {
            Grid::equirect(side)
        }
    }
}

/// Default side of an irradiance map: its content is smooth to a few
/// degrees, so 64 x 32 already holds it.
const IRRADIANCE_SIDE: usize = 32;
/// Smallest default side of a reflection map.
const MIN_REFLECTION_SIDE: usize = 8;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cone_angles_match_theory_table() {
        // THEORY section 3, eps = 1e-5: s = 4: 86.8 deg, 16: 60.9, 64: 33.4,
        // 100: 27.0, 256: 17.1, 1000: 8.7.
        for (s, deg) in [
            (4.0, 86.8),
            (16.0, 60.9),
            (64.0, 33.4),
            (100.0, 27.0),
            (256.0, 17.1),
            (1000.0, 8.7),
        ] {
            let a = Lobe::Phong { shininess: s }
                .cutoff_cos(1e-5)
                .acos()
                .to_degrees();
            assert!((a - deg).abs() < 0.06, "s = {s}: {a}");
        }
    }

    #[test]
    fn default_sizes_follow_the_documented_rule() {
        let big = Grid::equirect(512);
        let side = |s: f64, cube: bool| Lobe::Phong { shininess: s }.default_grid(cube, big).side();
        assert_eq!(
            Lobe::Irradiance.default_grid(false, big),
            Grid::equirect(32)
        );
        assert_eq!(
            Lobe::Irradiance.default_grid(true, big),
            Grid::Cube { size: 32 }
        );
        let eq: Vec<usize> = [1.0, 10.0, 80.0, 320.0, 1000.0]
            .iter()
            .map(|&s| side(s, false))
            .collect();
        assert_eq!(eq, [8, 32, 64, 128, 256]);
        let cube: Vec<usize> = [1.0, 10.0, 80.0, 320.0, 1000.0]
            .iter()
            .map(|&s| side(s, true))
            .collect();
        assert_eq!(cube, [8, 16, 32, 64, 128]);
        // Capped by the input: a 256 x 128 map holds at most 128 rows, or
        // cube faces of 64.
        let small = Grid::equirect(128);
        assert_eq!(
            Lobe::Phong { shininess: 1e5 }.default_grid(false, small),
            Grid::equirect(128)
        );
        assert_eq!(
            Lobe::Phong { shininess: 1e5 }.default_grid(true, small),
            Grid::Cube { size: 64 }
        );
        assert_eq!(
            Lobe::Irradiance.default_grid(false, Grid::equirect(16)),
            Grid::equirect(16)
        );
    }
}
