//! Gauss-Legendre quadrature on `[-1, 1]`: the rule, and the error bound
//! that chooses its size for a trigonometric polynomial.
//!
//! ```text
//!   int_{-1}^{1} f(x) dx  ~  sum_k w_k f(x_k),
//!   x_k the roots of P_n, w_k = 2 / ((1 - x_k^2) P_n'(x_k)^2),
//!   exact for polynomials of degree < 2n
//! ```
//!
//! # Rules
//! - One construction for the whole library: the sphere's SH projection
//!   integrates texels with it, the prefilter's lobe integrals and DFG
//!   table on graded panels of it (`prefilter::quadrature`).
//! - The nodes are exactly symmetric (each pair is computed once, by
//!   Newton's method from its positive-side estimate, and mirrored; the
//!   middle node of an odd rule is exactly 0), stored increasing, so that
//!   a caller summing in either order sums the same pairs.
//! - `f64` throughout; libm's `cos` gives only Newton's starting
//!   estimates.

use std::f64::consts::PI;

/// A Gauss-Legendre rule on `[-1, 1]`: `n` nodes, exact for polynomials
/// of degree `< 2n`.
#[derive(Clone, Debug, PartialEq)]
pub struct GaussLegendre {
    nodes: Vec<f64>,
    weights: Vec<f64>,
}

impl GaussLegendre {
    /// The `n`-point rule (`n >= 1`): the nodes are the roots of `P_n`,
    /// found by Newton's method from Tricomi's estimate
    /// `cos(pi (k + 3/4) / (n + 1/2))`, and the weights
    /// `2 / ((1 - x^2) P_n'(x)^2)`.
    pub fn new(n: usize) -> GaussLegendre {
        assert!(n >= 1, "a rule has at least one node");
        let mut nodes = vec![0.0; n];
        let mut weights = vec![0.0; n];
        let nf = n as f64;
        for k in 0..n.div_ceil(2) {
            let mut x = (PI * (k as f64 + 0.75) / (nf + 0.5)).cos();
            let mut derivative = 1.0;
            for _ in 0..100 {
                // P_n(x) by Bonnet's recurrence, P_n'(x) = n (x P_n -
                // P_{n-1}) / (x^2 - 1).
                let (mut p0, mut p1) = (1.0, x);
                for j in 1..n {
                    let j = j as f64;
                    (p0, p1) = (p1, ((2.0 * j + 1.0) * x * p1 - j * p0) / (j + 1.0));
                }
                let (p, p_prev) = if n == 1 { (x, 1.0) } else { (p1, p0) };
                derivative = nf * (x * p - p_prev) / (x * x - 1.0);
                let step = p / derivative;
                x -= step;
                if step.abs() < 1e-16 {
                    break;
                }
            }
            let w = 2.0 / ((1.0 - x * x) * derivative * derivative);
            // Symmetric pairs, in increasing order; the middle node of an
            // odd rule is 0.
            nodes[k] = -x;
            nodes[n - 1 - k] = x;
            weights[k] = w;
            weights[n - 1 - k] = w;
        }
        if n % 2 == 1 {
            nodes[n / 2] = 0.0;
        }
        GaussLegendre { nodes, weights }
    }

    /// The fewest nodes whose error bound for a trigonometric polynomial
    /// of degree `degree` (in its variable) integrated over an interval of
    /// length `h` is at most `tolerance` of `h max|g|`
    /// ([`gauss_legendre_error_bound`]).
    pub fn for_trig_degree(degree: usize, h: f64, tolerance: f64) -> GaussLegendre {
        GaussLegendre::new(nodes_needed(degree as f64 * h, tolerance))
    }

    /// Number of nodes.
    pub fn len(&self) -> usize {
        self.nodes.len()
    }

    /// Never empty (at least one node); for clippy's `len` rule.
    pub fn is_empty(&self) -> bool {
        self.nodes.is_empty()
    }

    /// The nodes in `[-1, 1]`, increasing.
    pub fn nodes(&self) -> &[f64] {
        &self.nodes
    }

    /// The weights, summing to 2.
    pub fn weights(&self) -> &[f64] {
        &self.weights
    }
}

/// The `n`-point Gauss-Legendre error bound, relative to `h max|g|`, for a
/// trigonometric polynomial `g` of degree `K` over an interval of length
/// `h`, with `x = K h`:
///
/// ```text
///   |int g - G_n g| = h^(2n+1) (n!)^4 / ((2n + 1) ((2n)!)^3) |g^(2n)(xi)|
///                  <= h max|g| x^(2n) (n!)^4 / ((2n + 1) ((2n)!)^3)
/// ```
///
/// (the rule's remainder on `[-1, 1]`, `2^(2n+1) (n!)^4 / ((2n + 1)
/// ((2n)!)^3) f^(2n)`, rescaled, and Bernstein's inequality `|g^(k)| <= K^k
/// max|g|`). The product is built term by term (`e_1 = x^2 / 24`), so it
/// neither overflows nor underflows for `x` up to a few hundred.
pub fn gauss_legendre_error_bound(n: usize, x: f64) -> f64 {
    let mut e = x * x / 24.0;
    for k in 1..n {
        let k = k as f64;
        e *= x * x * (k + 1.0).powi(4) * (2.0 * k + 1.0)
            / ((2.0 * k + 3.0) * ((2.0 * k + 1.0) * (2.0 * k + 2.0)).powi(3));
    }
    e
}

/// The fewest `n` with [`gauss_legendre_error_bound`]`(n, x) <= tolerance`.
fn nodes_needed(x: f64, tolerance: f64) -> usize {
    let mut n = 1;
    while gauss_legendre_error_bound(n, x) > tolerance {
        n += 1;
    }
    n
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    #[test]
    fn gauss_legendre_matches_published_nodes() {
        // Abramowitz and Stegun table 25.4: n = 3: 0, +-sqrt(3/5) with
        // weights 8/9, 5/9; n = 5: 0, +-(1/3) sqrt(5 - 2 sqrt(10/7)),
        // +-(1/3) sqrt(5 + 2 sqrt(10/7)) with 128/225, (322 +- 13 sqrt 70)
        // / 900.
        let r = GaussLegendre::new(3);
        let want = [-(0.6f64).sqrt(), 0.0, 0.6f64.sqrt()];
        let weights = [5.0 / 9.0, 8.0 / 9.0, 5.0 / 9.0];
        for k in 0..3 {
            assert!((r.nodes()[k] - want[k]).abs() < 1e-15, "{:?}", r.nodes());
            assert!(
                (r.weights()[k] - weights[k]).abs() < 1e-15,
                "{:?}",
                r.weights()
            );
        }
        let r = GaussLegendre::new(5);
        let (a, b) = (
            (5.0 - 2.0 * (10.0f64 / 7.0).sqrt()).sqrt() / 3.0,
            (5.0 + 2.0 * (10.0f64 / 7.0).sqrt()).sqrt() / 3.0,
        );
        let s70 = 70f64.sqrt();
        let want = [-b, -a, 0.0, a, b];
        let weights = [
            (322.0 - 13.0 * s70) / 900.0,
            (322.0 + 13.0 * s70) / 900.0,
            128.0 / 225.0,
            (322.0 + 13.0 * s70) / 900.0,
            (322.0 - 13.0 * s70) / 900.0,
        ];
        for k in 0..5 {
            assert!((r.nodes()[k] - want[k]).abs() < 1e-15, "{:?}", r.nodes());
            assert!(
                (r.weights()[k] - weights[k]).abs() < 1e-15,
                "{:?}",
                r.weights()
            );
        }
        assert_eq!(GaussLegendre::new(1).nodes(), &[0.0]);
        assert_eq!(GaussLegendre::new(1).weights(), &[2.0]);
    }

    #[test]
    fn gauss_legendre_is_exact_to_degree_2n_minus_1() {
        // int_{-1}^{1} x^k dx = 2 / (k + 1) for even k, 0 for odd k: exact
        // up to k = 2n - 1, wrong at k = 2n.
        for n in [1, 2, 7, 20, 64, 130] {
            let r = GaussLegendre::new(n);
            let moment = |k: i32| -> f64 {
                r.nodes()
                    .iter()
                    .zip(r.weights())
                    .map(|(x, w)| w * x.powi(k))
                    .sum()
            };
            for k in 0..2 * n as i32 {
                let want = if k % 2 == 0 {
                    2.0 / (k + 1) as f64
                } else {
                    0.0
                };
                assert!((moment(k) - want).abs() < 1e-13, "n = {n}, x^{k}");
            }
            let k = 2 * n as i32;
            if n <= 7 {
                // (Above, x^(2n) is too flat for its error to show.)
                assert!((moment(k) - 2.0 / (k + 1) as f64).abs() > 1e-15, "n = {n}");
            }
        }
    }

    #[test]
    fn the_error_bound_bounds_and_is_nearly_attained() {
        // cos(K x) over an interval of length h: int = (2 / K) sin(K h /
        // 2) about its centre; the rule's error never exceeds h times the
        // bound, and for the pure top frequency with K h < 3 (rows of 12
        // or more at 35 bands) it is within a factor of 10 of it while the
        // bound is above rounding; for wider intervals the bound is looser
        // (measured 120 times at K h = 55, n = 20).
        for (degree, h) in [
            (35usize, PI / 64.0),
            (35, PI / 2.0),
            (100, PI / 3.0),
            (12, 0.2),
            (35, 0.08),
        ] {
            let x = degree as f64 * h;
            for n in 1..40 {
                let r = GaussLegendre::new(n);
                let k = degree as f64;
                let got: f64 = r
                    .nodes()
                    .iter()
                    .zip(r.weights())
                    .map(|(t, w)| 0.5 * h * w * (k * 0.5 * h * t).cos())
                    .sum();
                let exact = 2.0 / k * (0.5 * k * h).sin();
                let err = (got - exact).abs() / h;
                let bound = gauss_legendre_error_bound(n, x);
                assert!(
                    err <= bound * (1.0 + 1e-9) + 1e-15,
                    "{degree} {h} n = {n}: {err:e} > {bound:e}"
                );
                if x < 3.0 && bound > 1e-12 && bound < 1e-2 {
                    assert!(
                        err > bound / 10.0,
                        "{degree} {h} n = {n}: {err:e} << {bound:e}"
                    );
                }
            }
        }
    }
}
