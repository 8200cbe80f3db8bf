//! The basis and its texel integrals against results known on paper:
//! explicit low orders, independent formulas, the addition theorem,
//! orthonormality, closed-form integrals.

use super::*;
use crate::sphere::{equirect_row_solid_angle, equirect_texel_dir};
use std::f64::consts::PI;

/// A few directions off the axes and off the symmetry planes.
fn directions() -> Vec<DVec3> {
    [
        (0.3, 0.5, 0.8),
        (-0.7, 0.2, 0.1),
        (0.1, -0.9, -0.4),
        (-0.2, -0.3, 0.9),
        (0.6, 0.0, -0.8),
        (0.0, 1.0, 0.0),
    ]
    .iter()
    .map(|&(x, y, z)| DVec3::new(x, y, z).normalize())
    .collect()
}

#[test]
fn low_orders_are_the_explicit_polynomials() {
    // The table of the module doc, derived by hand from the definition
    // without the Condon-Shortley phase (P_1^1 = sin theta,
    // P_2^1 = 3 cos theta sin theta, P_2^2 = 3 sin^2 theta):
    // sqrt(2) K_1^1 sin theta cos phi = sqrt(3 / (4 pi)) x, and so on.
    for d in directions() {
        let (x, y, z) = (d.x, d.y, d.z);
        let k1 = (3.0 / (4.0 * PI)).sqrt();
        let k2 = 0.5 * (15.0 / PI).sqrt();
        let want = [
            0.5 / PI.sqrt(),
            k1 * z,
            k1 * y,
            k1 * x,
            k2 * x * z,
            k2 * y * z,
            0.25 * (5.0 / PI).sqrt() * (3.0 * y * y - 1.0),
            k2 * x * y,
            0.5 * k2 * (x * x - z * z),
        ];
        let got = sh_eval(3, d);
        for (i, (g, w)) in got.iter().zip(want).enumerate() {
            assert!((g - w).abs() < 1e-14, "{d} i = {i}: {g} vs {w}");
        }
    }
    // The sign convention in one line: Y_1^1 is positive along +X.
    assert!(sh_eval(2, DVec3::X)[sh_index(1, 1)] > 0.0);
    assert!(sh_eval(2, DVec3::Z)[sh_index(1, -1)] > 0.0);
}

#[test]
fn indices_follow_l_times_l_plus_one_plus_m() {
    assert_eq!(sh_index(0, 0), 0);
    assert_eq!(sh_index(1, -1), 1);
    assert_eq!(sh_index(1, 1), 3);
    assert_eq!(sh_index(34, 34), 1224);
    assert_eq!(sh_count(35), 1225);
    assert_eq!(sh_polar_index(34, 34) + 1, sh_polar_count(35));
}

/// Legendre polynomial `P_l(x)` by Bonnet's recurrence
/// `(n + 1) P_{n+1} = (2n + 1) x P_n - n P_{n-1}`, independent of the
/// normalised recurrences.
fn bonnet(l: usize, x: f64) -> f64 {
    let (mut p0, mut p1) = (1.0, x);
    if l == 0 {
        return p0;
    }
    for n in 1..l {
        let n = n as f64;
        (p0, p1) = (p1, ((2.0 * n + 1.0) * x * p1 - n * p0) / (n + 1.0));
    }
    p1
}

/// `Y_l^l` in closed form: `sqrt(2) K_l^l (2l - 1)!! sin^l theta
/// cos(l phi)`, with `K_l^l (2l - 1)!! = sqrt((2l + 1) / (4 pi)
/// (2l - 1)!! / (2l)!!)`, the double-factorial ratio as a product of
/// `(2k - 1) / (2k)` to keep it finite.
fn sectoral(l: usize, d: DVec3) -> f64 {
    let ratio: f64 = (1..=l)
        .map(|k| (2 * k - 1) as f64 / (2 * k) as f64)
        .product();
    let norm = ((2 * l + 1) as f64 / (4.0 * PI) * ratio).sqrt();
    let (sin_t, phi) = (d.x.hypot(d.z), d.z.atan2(d.x));
    let scale = if l == 0 { 1.0 } else { SQRT_2 };
    scale * norm * sin_t.powi(l as i32) * (l as f64 * phi).cos()
}

#[test]
fn forty_bands_match_independent_formulas() {
    // Stability check at B = 41: zonal functions against Bonnet's
    // Legendre polynomials, sectoral ones against their closed form.
    let bands = 41;
    for d in directions() {
        let y = sh_eval(bands, d);
        for l in [0, 1, 5, 20, 33, 39, 40] {
            let zonal = ((2 * l + 1) as f64 / (4.0 * PI)).sqrt() * bonnet(l, d.y);
            let got = y[sh_index(l, 0)];
            assert!((got - zonal).abs() < 1e-12, "{d} l = {l}: {got} vs {zonal}");
            let want = sectoral(l, d);
            let got = y[sh_index(l, l as isize)];
            assert!((got - want).abs() < 1e-12, "{d} Y_{l}^{l}: {got} vs {want}");
        }
    }
}

#[test]
fn addition_theorem_holds_up_to_high_degree() {
    // Unnormalised P_m^m = (2m - 1)!! sin^m exceeds f64 near m = 150;
    // the normalised recurrences stay finite, and the addition theorem
    // sum_m Y_l^m(d)^2 = (2l + 1) / (4 pi) holds for every band.
    for d in directions() {
        let bands = 200;
        let y = sh_eval(bands, d);
        for l in 0..bands {
            let sum: f64 = (-(l as isize)..=l as isize)
                .map(|m| y[sh_index(l, m)].powi(2))
                .sum();
            let want = (2 * l + 1) as f64 / (4.0 * PI);
            assert!(
                (sum / want - 1.0).abs() < 1e-11,
                "{d} l = {l}: {sum} vs {want}"
            );
        }
    }
}

#[test]
fn basis_is_orthonormal_on_a_fine_grid() {
    // sum_t Y_i Y_j dw over a 1024 x 512 map, B = 8. Columns sample
    // cos / sin (m phi) exactly orthogonally for m + m' < W, so the
    // only error is the rows' midpoint-in-theta rule with exact band
    // areas: O(dtheta^2) = O(4e-5) times derivatives of degree < 16.
    let (w, h, bands) = (1024, 512, 8);
    let n = sh_count(bands);
    let mut gram = vec![0.0; n * n];
    for j in 0..h {
        let dw = equirect_row_solid_angle(j, w, h);
        for i in 0..w {
            let y = sh_eval(bands, equirect_texel_dir(i, j, w, h));
            for a in 0..n {
                for b in 0..n {
                    gram[a * n + b] += y[a] * y[b] * dw;
                }
            }
        }
    }
    let mut worst: f64 = 0.0;
    for a in 0..n {
        for b in 0..n {
            let want = if a == b { 1.0 } else { 0.0 };
            worst = worst.max((gram[a * n + b] - want).abs());
        }
    }
    assert!(worst < 2e-4, "worst |G - I| = {worst}");
}

#[test]
fn azimuth_by_complex_multiplication() {
    let phi = 2.3f64;
    let (mut c, mut s) = ([0.0; 40], [0.0; 40]);
    sh_azimuth(phi.cos(), phi.sin(), &mut c, &mut s);
    for m in 0..40 {
        let a = m as f64 * phi;
        assert!((c[m] - a.cos()).abs() < 1e-13 && (s[m] - a.sin()).abs() < 1e-13);
    }
}

#[test]
fn column_factor_is_the_azimuthal_integral() {
    // int_{phi0}^{phi1} cos(m phi) dphi = (sin(m phi1) - sin(m phi0))
    // / m, directly, against dphi sinc(m dphi / 2) cos(m phi_c); the
    // same for sin; and dphi for m = 0.
    let (w, bands) = (6usize, 40usize);
    let dphi = 2.0 * PI / w as f64;
    for i in 0..w {
        let (phi0, phi1) = (-PI + i as f64 * dphi, -PI + (i + 1) as f64 * dphi);
        let centre = 0.5 * (phi0 + phi1);
        for m in 0..bands {
            let f = sh_column_factor(m, dphi) * dphi;
            let mf = m as f64;
            let (want_c, want_s) = if m == 0 {
                (dphi, 0.0)
            } else {
                (
                    ((mf * phi1).sin() - (mf * phi0).sin()) / mf,
                    ((mf * phi0).cos() - (mf * phi1).cos()) / mf,
                )
            };
            assert!((f * (mf * centre).cos() - want_c).abs() < 1e-14, "m = {m}");
            assert!((f * (mf * centre).sin() - want_s).abs() < 1e-14, "m = {m}");
        }
    }
    // Multiples of W vanish: sin(k pi) = 0.
    assert!(sh_column_factor(w, dphi).abs() < 1e-15);
    assert_eq!(sh_column_factor(0, dphi), 1.0);
    assert!((sh_column_factor(1, 1e-6) - 1.0).abs() < 1e-13);
}

#[test]
fn polar_integrals_match_closed_forms() {
    // With u = sin theta, c = cos theta, on paper:
    //   Q_0^0 = 1/sqrt(4 pi):              int u = -c
    //   Q_1^0 = sqrt(3/(4 pi)) c:          int c u = u^2 / 2
    //   Q_1^1 = sqrt(3/(4 pi)) u:          int u^2 = theta/2 - sin(2 theta)/4
    //   Q_2^1 = sqrt(15/(4 pi)) c u:       int c u^2 = u^3 / 3
    //   Q_2^0 = sqrt(5/(16 pi)) (3c^2 - 1): int (3c^2 - 1) u = c - c^3
    //   Q_2^2 = sqrt(15/(16 pi)) u^2:      int u^3 = c^3 / 3 - c
    // (Q_l^m = sqrt(2) K_l^m P_l^m for m > 0, the table of the module
    // doc.) On a polar cap, a middle band and the south cap of a
    // 2-row map (wide bands: the rule needs many nodes there).
    let k1 = (3.0 / (4.0 * PI)).sqrt();
    let k21 = (15.0 / (4.0 * PI)).sqrt();
    let k20 = (5.0 / (16.0 * PI)).sqrt();
    let k22 = (15.0 / (16.0 * PI)).sqrt();
    let anti = |t: f64| -> [f64; 6] {
        let (u, c) = t.sin_cos();
        [
            -c * Q00,
            k1 * u * u / 2.0,
            k1 * (t / 2.0 - (2.0 * t).sin() / 4.0),
            k21 * u * u * u / 3.0,
            k20 * (c - c * c * c),
            k22 * (c * c * c / 3.0 - c),
        ]
    };
    let index = [
        sh_polar_index(0, 0),
        sh_polar_index(1, 0),
        sh_polar_index(1, 1),
        sh_polar_index(2, 1),
        sh_polar_index(2, 0),
        sh_polar_index(2, 2),
    ];
    for bands in [3, 35, 100] {
        for (t0, t1) in [(0.0, PI / 2.0), (0.3, 0.45), (PI / 2.0, PI)] {
            let integral = ShPolarIntegral::new(ShPolar::new(bands), PI / 2.0);
            let mut scratch = vec![0.0; sh_polar_count(bands)];
            let mut out = vec![0.0; sh_polar_count(bands)];
            integral.integrate(t0, t1, &mut scratch, &mut out);
            let (a, b) = (anti(t0), anti(t1));
            for k in 0..6 {
                let want = b[k] - a[k];
                let got = out[index[k]];
                assert!(
                    (got - want).abs() < 1e-14,
                    "B = {bands} [{t0}, {t1}] {k}: {got} vs {want}"
                );
            }
        }
    }
}

#[test]
fn polar_integrals_match_a_fine_simpson_rule_at_high_degree() {
    // Every (l, m) of 60 bands over a polar cap of a 3-row map and a
    // band near the equator, against composite Simpson with 20000
    // panels on sh_eval's values (error ~ (K h / 20000)^4 / 180).
    let bands = 60;
    for (t0, t1) in [(0.0, PI / 3.0), (1.4, 1.4 + PI / 3.0)] {
        let integral = ShPolarIntegral::new(ShPolar::new(bands), PI / 3.0);
        assert!(integral.nodes() > 20, "{}", integral.nodes());
        let mut scratch = vec![0.0; sh_polar_count(bands)];
        let mut out = vec![0.0; sh_polar_count(bands)];
        integral.integrate(t0, t1, &mut scratch, &mut out);
        let panels = 20_000;
        let step = (t1 - t0) / panels as f64;
        let mut want = vec![0.0; sh_count(bands)];
        for k in 0..=panels {
            let t: f64 = t0 + k as f64 * step;
            let y = sh_eval(bands, DVec3::new(t.sin(), t.cos(), 0.0));
            let w = step / 3.0
                * if k == 0 || k == panels {
                    1.0
                } else if k % 2 == 1 {
                    4.0
                } else {
                    2.0
                };
            for (a, v) in want.iter_mut().zip(&y) {
                *a += w * v * t.sin();
            }
        }
        for l in 0..bands {
            for m in 0..=l {
                // At phi = 0, Y_l^m = Q_l^m (cos 0 = 1).
                let want = want[sh_index(l, m as isize)];
                let got = out[sh_polar_index(l, m)];
                assert!((got - want).abs() < 1e-12, "({l}, {m}): {got} vs {want}");
            }
        }
    }
}
