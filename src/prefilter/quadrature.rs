//! Gauss-Legendre quadrature on graded panels, refined until it converges:
//! the integrals over `c = cos theta` in `[0, 1]` of the lobes that have no
//! closed form (the GGX lobe's Legendre coefficients and its square).
//!
//! A lobe peaked at `c = 1` with width `tau` in `t = 1 - c` is integrated
//! on panels in `t` that grow geometrically from `tau / 4` (`[0, tau/4]`,
//! `[tau/4, tau/2]`, `[tau/2, tau]`, ... up to 1), each no wider than
//! [`MAX_PANEL`] so that Legendre polynomials up to degree 100 are
//! resolved, with a [`POINTS`]-point rule per sub-panel. The sum is
//! recomputed with every panel split in two until two results agree to
//! [`CONVERGED`] (absolute, on quantities of order one), so the result is
//! the integral to about that, not a fixed rule's guess.

use crate::numeric::quadrature::GaussLegendre;

/// Points of the Gauss-Legendre rule on each sub-panel.
const POINTS: usize = 16;
/// Widest panel in `t`: Legendre polynomials up to degree 100 have about
/// 32 half-waves on `[0, 1]`; a 16-point rule (exact to degree 31) then
/// sees a few per panel at the first refinement already.
const MAX_PANEL: f64 = 1.0 / 32.0;
/// Agreement of two successive refinements at which they stop.
pub(crate) const CONVERGED: f64 = 1e-13;
/// Most refinements (each doubles the panels).
const MAX_REFINEMENTS: usize = 8;

/// Nodes and weights of the `n`-point Gauss-Legendre rule on `[-1, 1]`
/// (the library's one rule, [`GaussLegendre`]) as pairs, from the node
/// nearest 1 down: the order the panel sums and the DFG table have always
/// added them in (for the sizes used here, 8 to 64 points, the pairs are
/// bit for bit those of the Newton iteration this file had before the
/// rule moved to the ground floor).
pub(crate) fn gauss_legendre(n: usize) -> Vec<(f64, f64)> {
    let rule = GaussLegendre::new(n);
    let pairs = rule.nodes().iter().zip(rule.weights());
    pairs.rev().map(|(&x, &w)| (x, w)).collect()
}

/// The panels in `t = 1 - c` for a lobe of width `tau`, each split into
/// `2^refine` parts.
fn panels(tau: f64, refine: usize) -> Vec<(f64, f64)> {
    let mut edges = vec![0.0];
    let mut edge = (tau / 4.0).clamp(1e-300, 1.0);
    while edge < 1.0 {
        edges.push(edge);
        edge *= 2.0;
    }
    edges.push(1.0);
    let mut out = Vec::new();
    for w in edges.windows(2) {
        let (a, b) = (w[0], w[1]);
        let parts = (((b - a) / MAX_PANEL).ceil() as usize).max(1) << refine;
        for k in 0..parts {
            let lo = a + (b - a) * k as f64 / parts as f64;
            let hi = a + (b - a) * (k + 1) as f64 / parts as f64;
            out.push((lo, hi));
        }
    }
    out
}

/// `integral_0^1 f(c) dc` for the vector-valued `f` (each entry its own
/// integral), refined until successive results agree to [`CONVERGED`] in
/// every entry; `tau` is the width of `f`'s peak at `c = 1` in `1 - c`.
/// Returns the integrals and whether they converged within
/// [`MAX_REFINEMENTS`].
pub(crate) fn integrate_converged(
    tau: f64,
    len: usize,
    f: impl Fn(f64, &mut [f64]),
) -> (Vec<f64>, bool) {
    let rule = gauss_legendre(POINTS);
    let mut value = vec![0.0; len];
    let mut scratch = vec![0.0; len];
    let once = |refine: usize, out: &mut Vec<f64>, scratch: &mut Vec<f64>| {
        out.iter_mut().for_each(|v| *v = 0.0);
        for (lo, hi) in panels(tau, refine) {
            let (mid, half) = ((lo + hi) / 2.0, (hi - lo) / 2.0);
            for &(x, w) in &rule {
                let c = 1.0 - (mid + half * x);
                f(c, scratch);
                for (o, s) in out.iter_mut().zip(scratch.iter()) {
                    *o += w * half * s;
                }
            }
        }
    };
    once(0, &mut value, &mut scratch);
    let mut next = vec![0.0; len];
    for refine in 1..=MAX_REFINEMENTS {
        once(refine, &mut next, &mut scratch);
        let change = value
            .iter()
            .zip(&next)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        std::mem::swap(&mut value, &mut next);
        if change < CONVERGED {
            return (value, true);
        }
    }
    (value, false)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_rule_integrates_polynomials_and_peaks_exactly() {
        // A 16-point rule is exact to degree 31: integral_-1^1 x^30 = 2/31.
        let rule = gauss_legendre(POINTS);
        let sum: f64 = rule.iter().map(|&(x, w)| w * x.powi(30)).sum();
        assert!((sum - 2.0 / 31.0).abs() < 1e-14);
        assert!((rule.iter().map(|&(_, w)| w).sum::<f64>() - 2.0).abs() < 1e-14);
        // A narrow peak: integral_0^1 c^n dc = 1 / (n + 1) for n = 1e5.
        let n = 1e5;
        let (v, ok) = integrate_converged(1.0 / n, 1, |c, out| out[0] = c.powf(n));
        assert!(ok);
        assert!(
            (v[0] * (n + 1.0) - 1.0).abs() < 1e-9,
            "{}",
            v[0] * (n + 1.0)
        );
    }
}
