//! The filter lobes of CONVENTIONS.md section 4 and docs/GGX.md,
//! and their cut-off cones. Every lobe is a function of `c = r.l` alone,
//! the cosine between the lobe axis and a direction, peaked at `c = 1`:
//!
//! - irradiance and Phong are cosine powers, `k(c) = max(0, c)^e`: `e = 1`
//!   for irradiance (the clamped cosine), `e = s` for a normalised Phong
//!   reflection lobe of shininess `s`;
//! - GGX is the split-sum lobe `k(c) = D(cos(theta/2)) max(0, c)` of a
//!   perceptual roughness (`ggx.rs`), a rational function of `c`.
//!
//! The accurate method normalises by the discrete weight sum, so the
//! analytic constants (`1 / pi`, `(s + 1) / (2 pi)`, GGX's
//! `1 / integral k dw`) cancel and never appear in the sums;
//! [`Lobe::weight`] is the lobe relative to its peak.
//!
//! With a bounds tolerance `eps` the accurate method skips texels outside
//! a cone `c < cutoff_cos(eps)`:
//! - for the cosine powers, where the weight `c^e` is below `eps`:
//!   `theta_max = acos(eps^(1 / e))` (THEORY section 3), which leaves
//!   `eps^((e + 1) / e)` of the mass outside;
//! - for GGX, whose tails fall off only as `(1 - c)^-2`, the smallest cone
//!   that leaves at most `eps` of the lobe's mass outside (computed from
//!   the lobe's closed-form integral per roughness), so that `eps` means
//!   the same share of the weight for every lobe.

use super::ggx;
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
    /// The GGX split-sum prefiltered radiance (Karis 2013, `n = v = r`):
    /// `R(r) = integral L(l) k(r.l) dl / integral k(r.l) dl` with
    /// `k(c) = D(cos(theta/2)) max(0, c)` (docs/GGX.md).
    Ggx {
        /// Perceptual roughness in `[0, 1]` (`alpha = roughness^2`, as
        /// glTF, Filament and three.js define it); 0 is a delta: the
        /// input itself, resampled.
        roughness: f64,
    },
}

/// Largest relative weight error allowed from the `f32` kernel, for GGX
/// (`2^-10`): by its cosines (`2^-24` near `c = 1`, times `d ln k / dc`,
/// [`Lobe::exponent`]) down to roughness about 0.088, by its distances
/// ([`Lobe::f32_distances_suffice`]) down to about 0.011; sharper lobes
/// are summed in `f64`. The cosine powers keep their own rule
/// (`accurate/`).
const MAX_F32_WEIGHT_ERROR: f64 = 1.0 / 1024.0;

impl Lobe {
    /// The cosine power `e` of irradiance and Phong lobes. GGX is no
    /// power: for it, the power with the same sharpness at the peak,
    /// `d ln k / dc` at `c = 1`, which is `1 / alpha^2` (what the `f32`
    /// cosines' rounding is amplified by).
    pub fn exponent(&self) -> f64 {
        match *self {
            Lobe::Irradiance => 1.0,
            Lobe::Phong { shininess } => shininess,
            Lobe::Ggx { roughness } => roughness.powi(4).recip(),
        }
    }

    /// The lobe relative to its peak, `k(c) / k(1)`: `max(0, c)^e`, or
    /// GGX's `c / (1 + h (1 - c))^2` (0 for `c <= 0`).
    pub fn weight(&self, c: f64) -> f64 {
        match *self {
            _ if self.is_delta() => f64::from(c >= 1.0),
            Lobe::Ggx { roughness } => ggx::weight(ggx::h_of(roughness), c),
            _ => c.powf(self.exponent()),
        }
    }

    /// Whether the lobe is a delta (GGX at roughness 0): its map is the
    /// input resampled, and no method filters it.
    pub fn is_delta(&self) -> bool {
        matches!(*self, Lobe::Ggx { roughness } if roughness == 0.0)
    }

    /// The cosine of the bounds' cone for a tolerance `eps`: `eps^(1 / e)`
    /// for the cosine powers (the weight falls under `eps`); for GGX the
    /// largest cosine whose outside holds at most `eps` of the mass.
    pub fn cutoff_cos(&self, eps: f64) -> f64 {
        match *self {
            _ if self.is_delta() => 1.0,
            Lobe::Ggx { roughness } => ggx::cutoff_cos(ggx::h_of(roughness), eps),
            _ => eps.powf(1.0 / self.exponent()),
        }
    }

    /// The share of the lobe's mass (its continuous integral) outside the
    /// cone `c < c0`: `c0^(e + 1)` for the cosine powers, GGX's
    /// `F(c0) / F(1)`. At `c0 = cutoff_cos(eps)` it is at most `eps`.
    pub fn share_outside(&self, c0: f64) -> f64 {
        let c0 = c0.clamp(0.0, 1.0);
        match *self {
            _ if self.is_delta() => f64::from(c0 >= 1.0),
            Lobe::Ggx { roughness } => ggx::share_below(ggx::h_of(roughness), c0),
            _ => c0.powf(self.exponent() + 1.0),
        }
    }

    /// The largest cosine at which the weight is at most `w`:
    /// `w^(1 / e)` for the cosine powers (the same arithmetic as
    /// [`Lobe::cutoff_cos`]), by bisection for GGX.
    pub(crate) fn cos_at_weight(&self, w: f64) -> f64 {
        match *self {
            _ if self.is_delta() => 1.0,
            Lobe::Ggx { roughness } => ggx::cos_at_weight(ggx::h_of(roughness), w),
            _ => w.powf(1.0 / self.exponent()),
        }
    }

    /// GGX's `h = (1 - alpha^2) / (2 alpha^2)` (the kernel's parameter),
    /// `None` for the other lobes.
    pub(crate) fn ggx_h(&self) -> Option<f64> {
        match *self {
            Lobe::Ggx { roughness } => Some(ggx::h_of(roughness)),
            _ => None,
        }
    }

    /// Whether the `f32` kernel's cosines resolve the lobe: always for the
    /// cosine powers (their rule is the peak weight, in `accurate/mod.rs`);
    /// for GGX while `2^-24 / alpha^2` stays within
    /// [`MAX_F32_WEIGHT_ERROR`].
    pub(crate) fn f32_cosines_suffice(&self) -> bool {
        match self {
            Lobe::Ggx { .. } => {
                self.exponent() * f64::from(f32::EPSILON) / 2.0 <= MAX_F32_WEIGHT_ERROR
            }
            _ => true,
        }
    }

    /// Whether the `f32` kernel resolves the lobe from gathered directions,
    /// by the distance form `1 - c = |w - r|^2 / 2` (GGX only; `true` for
    /// the others, whose rule is elsewhere). Each component of `w` and `r`
    /// is within `2^-25` of its value once stored in `f32`, so `|w - r|` is
    /// off by at most about `sqrt(3) 2^-24`, and `d = |w - r|^2 / 2` by
    /// `|w - r|` times that; with `|d ln k / dd| <= 2h / (1 + h d) + 1 /
    /// (1 - d)`, the weight's relative error is at most about
    /// `2h sqrt(2d) sqrt(3) 2^-24 / (1 + h d) <= sqrt(6 h) 2^-24` (largest
    /// at `h d = 1`), held within [`MAX_F32_WEIGHT_ERROR`] with a tenth to
    /// spare: roughness down to about 0.011, where the cosine form stops
    /// at 0.088.
    pub(crate) fn f32_distances_suffice(&self) -> bool {
        match self.ggx_h() {
            Some(h) => {
                1.1 * (6.0 * h).sqrt() * f64::from(f32::EPSILON) / 2.0 <= MAX_F32_WEIGHT_ERROR
            }
            None => true,
        }
    }

    /// Angle at which the lobe falls to half its peak, `acos(2^(-1 / e))`
    /// (by bisection for GGX; 0 for a delta).
    pub fn half_angle(&self) -> f64 {
        match self {
            Lobe::Ggx { .. } => self.cos_at_weight(0.5).acos(),
            _ => 0.5f64.powf(1.0 / self.exponent()).acos(),
        }
    }

    /// The lobe's zonal (Legendre) coefficients `rho_l`, `l < bands`,
    /// normalised to `rho_0 = 1`: filtering multiplies a map's `L_lm` by
    /// `rho_l` (the Funk-Hecke theorem, `rho_l = 2 pi integral k(t) P_l(t)
    /// dt`). The cosine powers in closed form, GGX by converged quadrature
    /// (`ggx.rs`; all 1 for a delta).
    pub(crate) fn zonal_coefficients(&self, bands: usize) -> Vec<f64> {
        match *self {
            Lobe::Irradiance => clamped_cosine_kernel(bands),
            Lobe::Phong { shininess } => phong_kernel(shininess, bands),
            _ if self.is_delta() => vec![1.0; bands],
            Lobe::Ggx { roughness } => ggx::zonal_coefficients(ggx::h_of(roughness), bands),
        }
    }

    /// For GGX, `sum_l (2l + 1) rho_l^2` over every band (infinite for a
    /// delta); `None` for the cosine powers.
    pub(crate) fn ggx_legendre_energy(&self) -> Option<f64> {
        match *self {
            _ if self.is_delta() => Some(f64::INFINITY),
            Lobe::Ggx { roughness } => Some(ggx::legendre_energy(ggx::h_of(roughness))),
            _ => None,
        }
    }

    /// `integral (Lap k)^2 dw / integral k^2 dw`, where `Lap` is the
    /// sphere's Laplacian, for a zonal `k(c)` `(1 - c^2) k'' - 2 c k'`: how
    /// far sampling the lobe at texel centres (the midpoint rule) is from
    /// integrating it over texels. A texel of width `h` is off by `h^2 / 24`
    /// times `Lap k` at its centre, so a point light's filtered image is off
    /// by `h^2 / 24` times the square root of this, relative (RMS over the
    /// sphere; `prefilter::auto`).
    ///
    /// Cosine powers `c^e`, in closed form from `integral_0^1 c^p dc = 1 /
    /// (p + 1)`: `8 e^2 (e - 1)^2 / ((2e - 3)(2e - 1)) - 8 e^2 (e - 1) /
    /// (2e - 1) + 4 e^2`, which is `2 e^2 (1 + O(1 / e))`, 4 for irradiance
    /// and 16 at `e = 2`. For `1 < e < 2` the value at `e = 2`: below that the
    /// lobe's second derivative is unbounded at the horizon, where its
    /// weight is small. GGX by quadrature (`ggx.rs`). A delta: infinite.
    pub(crate) fn laplacian_ratio(&self) -> f64 {
        match *self {
            _ if self.is_delta() => f64::INFINITY,
            Lobe::Ggx { roughness } => ggx::laplacian_ratio(ggx::h_of(roughness)),
            _ => {
                let e = self.exponent();
                if e == 1.0 {
                    return 4.0;
                }
                let e = e.max(2.0);
                8.0 * e * e * (e - 1.0) * (e - 1.0) / ((2.0 * e - 3.0) * (2.0 * e - 1.0))
                    - 8.0 * e * e * (e - 1.0) / (2.0 * e - 1.0)
                    + 4.0 * e * e
            }
        }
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
            Lobe::Ggx { .. } if self.is_delta() => usize::MAX,
            Lobe::Phong { .. } | Lobe::Ggx { .. } => {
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

/// The clamped cosine over `pi` (Ramamoorthi and Hanrahan 2001, eq. 8 over
/// `pi`): `rho_0 = 1`, `rho_1 = 2/3`, odd `l > 1`: 0, even `l`:
/// `2 (-1)^(l/2 - 1) / ((l + 2)(l - 1)) l! / (2^l ((l/2)!)^2)`, with the
/// central binomial ratio `c_l = l! / (2^l ((l/2)!)^2)` by
/// `c_{l+2} = c_l (l + 1) / (l + 2)` so that nothing overflows.
fn clamped_cosine_kernel(bands: usize) -> Vec<f64> {
    let mut central = 1.0;
    (0..bands)
        .map(|l| match l {
            0 => 1.0,
            1 => 2.0 / 3.0,
            _ if l % 2 == 1 => 0.0,
            _ => {
                central *= (l - 1) as f64 / l as f64;
                let sign = if (l / 2) % 2 == 1 { 1.0 } else { -1.0 };
                2.0 * sign / ((l + 2) as f64 * (l - 1) as f64) * central
            }
        })
        .collect()
}

/// The normalised Phong lobe `((s + 1) / (2 pi)) max(0, c)^s`:
/// `rho_0 = 1`, `rho_1 = (s + 1) / (s + 2)`,
/// `rho_{l+2} = rho_l (s - l) / (s + l + 3)` (exact for any real `s > 0`).
fn phong_kernel(s: f64, bands: usize) -> Vec<f64> {
    let mut rho = Vec::with_capacity(bands);
    for l in 0..bands {
        let value = match l {
            0 => 1.0,
            1 => (s + 1.0) / (s + 2.0),
            _ => {
                let k = (l - 2) as f64;
                rho[l - 2] * (s - k) / (s + k + 3.0)
            }
        };
        rho.push(value);
    }
    rho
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

    /// `integral_0^1 (Lap k)^2 dc / integral_0^1 k^2 dc` by a plain midpoint
    /// sum, the Laplacian from central differences of [`Lobe::weight`]
    /// (an independent twin of the closed forms and the quadrature).
    fn laplacian_ratio_slowly(lobe: Lobe) -> f64 {
        let n = 400_000;
        let (mut num, mut den) = (0.0, 0.0);
        for i in 0..n {
            let c = (i as f64 + 0.5) / n as f64;
            let d = 1e-4 * (1.0 - c).min(c).max(1e-7);
            let (k, lo, hi) = (lobe.weight(c), lobe.weight(c - d), lobe.weight(c + d));
            let k1 = (hi - lo) / (2.0 * d);
            let k2 = (hi - 2.0 * k + lo) / (d * d);
            let lap = (1.0 - c * c) * k2 - 2.0 * c * k1;
            num += lap * lap;
            den += k * k;
        }
        num / den
    }

    #[test]
    fn laplacian_ratios_match_a_slow_twin() {
        // Large e: 2 e^2 to O(1 / e), the 2D Gaussian's (Lap = (s^2 r^2 -
        // 2 s) k, integral of (x - 2)^2 e^-x = 2).
        let big = Lobe::Phong { shininess: 2048.0 }.laplacian_ratio();
        assert!((big / (2.0 * 2048.0 * 2048.0) - 1.0).abs() < 2e-3, "{big}");
        assert_eq!(Lobe::Irradiance.laplacian_ratio(), 4.0);
        for lobe in [
            Lobe::Phong { shininess: 3.0 },
            Lobe::Phong { shininess: 10.0 },
            Lobe::Phong { shininess: 100.0 },
            Lobe::Ggx { roughness: 1.0 },
            Lobe::Ggx { roughness: 0.6 },
            Lobe::Ggx { roughness: 0.3 },
        ] {
            let (got, want) = (lobe.laplacian_ratio(), laplacian_ratio_slowly(lobe));
            assert!((got / want - 1.0).abs() < 1e-3, "{lobe:?}: {got} vs {want}");
        }
    }

    #[test]
    fn ggx_weight_is_the_issue_formula_over_its_peak() {
        // k(c) = D(sqrt((1 + c) / 2)) max(c, 0) with D(mu) = a2 / (pi
        // (mu^2 (a2 - 1) + 1)^2), written out here, over k(1) = D(1).
        for roughness in [0.05, 0.3, 0.7, 1.0] {
            let a2: f64 = roughness * roughness * roughness * roughness;
            let d = |mu2: f64| a2 / (PI * (mu2 * (a2 - 1.0) + 1.0).powi(2));
            let lobe = Lobe::Ggx { roughness };
            for c in [-0.5, 0.0, 0.2, 0.9, 0.999, 1.0] {
                let want = d((1.0 + c) / 2.0) * f64::max(c, 0.0) / d(1.0);
                let got = lobe.weight(c);
                // The direct D(1) computes (a2 - 1) + 1 = a2, which loses
                // about 1e-16 / a2 (2e-11 at roughness 0.05).
                assert!(
                    (got - want).abs() <= 1e-9 * want.max(1e-300),
                    "{roughness} {c}"
                );
            }
            // Half the peak at the half angle; the cone keeps 1 - eps.
            assert!((lobe.weight(lobe.half_angle().cos()) - 0.5).abs() < 1e-9);
            let c0 = lobe.cutoff_cos(1e-5);
            assert!(lobe.share_outside(c0) <= 1e-5 && lobe.share_outside(c0 + 1e-6) > 1e-5);
        }
        // Roughness 1 is the clamped cosine, irradiance's lobe.
        let one = Lobe::Ggx { roughness: 1.0 };
        assert!((one.half_angle() - Lobe::Irradiance.half_angle()).abs() < 1e-12);
        assert!(Lobe::Ggx { roughness: 0.0 }.is_delta());
        assert!(!Lobe::Ggx { roughness: 0.01 }.is_delta());
        // f32 cosines: roughness 0.1 yes, 0.08 no (2^-24 / alpha^2 > 2^-10).
        assert!(Lobe::Ggx { roughness: 0.1 }.f32_cosines_suffice());
        assert!(!Lobe::Ggx { roughness: 0.08 }.f32_cosines_suffice());
    }

    /// Irradiance is the Phong lobe at s = 1 (THEORY section 1): the two
    /// kernels are computed independently, one closed form, one recurrence.
    #[test]
    fn clamped_cosine_is_phong_at_one() {
        let a = clamped_cosine_kernel(40);
        let b = phong_kernel(1.0, 40);
        for l in 0..40 {
            assert!((a[l] - b[l]).abs() < 1e-15, "l = {l}: {} vs {}", a[l], b[l]);
        }
        let want = [
            1.0,
            2.0 / 3.0,
            0.25,
            0.0,
            -1.0 / 24.0,
            0.0,
            1.0 / 64.0,
            0.0,
            -1.0 / 128.0,
        ];
        for (l, w) in want.iter().enumerate() {
            assert!((a[l] - w).abs() < 1e-16, "l = {l}: {}", a[l]);
        }
    }

    #[test]
    fn phong_kernel_matches_theory_at_s_100() {
        let rho = phong_kernel(100.0, 35);
        for (l, want, tol) in [
            (1, 0.990196, 5e-7),
            (2, 0.970874, 5e-7),
            (5, 0.862559, 5e-7),
            (10, 0.581103, 5e-7),
            (20, 0.124530, 5e-7),
            (34, 2.528e-3, 5e-7),
        ] {
            assert!((rho[l] - want).abs() < tol, "rho_{l} = {}", rho[l]);
        }
    }

    #[test]
    fn phong_kernel_is_the_funk_hecke_integral() {
        // rho_l = 2 pi int_0^1 ((s + 1) / (2 pi)) t^s P_l(t) dt
        //       = (s + 1) int_0^1 t^s P_l(t) dt, by Simpson's rule on a
        // fine grid with P_l from Bonnet's recurrence: an independent
        // check of the recurrence for a non-integer s.
        let s = 37.5;
        let rho = phong_kernel(s, 12);
        let n = 200_000;
        for (l, &r) in rho.iter().enumerate() {
            let f = |t: f64| t.powf(s) * legendre(l, t);
            let h = 1.0 / n as f64;
            let mut sum = f(0.0) + f(1.0);
            for k in 1..n {
                sum += f(k as f64 * h) * if k % 2 == 1 { 4.0 } else { 2.0 };
            }
            let integral = (s + 1.0) * sum * h / 3.0;
            assert!((integral - r).abs() < 1e-9, "l = {l}: {integral} vs {r}");
        }
    }

    fn legendre(l: usize, x: f64) -> f64 {
        let (mut p0, mut p1) = (1.0, x);
        if l == 0 {
            return 1.0;
        }
        for n in 1..l {
            let n = n as f64;
            (p0, p1) = (p1, ((2.0 * n + 1.0) * x * p1 - n * p0) / (n + 1.0));
        }
        p1
    }
}
