//! `--brdf-lut`'s split-sum DFG table against a brute-force integral over
//! light directions, its mirror limit and layout; `--roughness-ladder`
//! against the engines' inverses. (Its files and flags: `cli/prefilter/ggx.rs`.)

use lightprobe::prefilter::{dfg, NoProgress};
use rayon::prelude::*;
use std::f64::consts::PI;

/// `[scale, bias]` by a midpoint sum over light directions `l` in the
/// upper hemisphere, uniform in `z = n.l` and the azimuth (`dw = dz dphi`),
/// half the azimuths by symmetry, with the textbook terms: `h = (v + l) /
/// |v + l|`, GGX `D(n.h) = a2 / (pi ((n.h)^2 (a2 - 1) + 1)^2)`, Heitz's
/// height-correlated `V`, `Fc = (1 - v.h)^5`, `a2 = roughness^4`.
pub(crate) fn brute_force(n_dot_v: f64, roughness: f64, n: usize) -> [f64; 2] {
    let a2 = roughness.powi(4);
    let v = [(1.0 - n_dot_v * n_dot_v).sqrt(), 0.0, n_dot_v];
    let sums: Vec<[f64; 2]> = (0..n)
        .into_par_iter()
        .map(|iz| {
            let z = (iz as f64 + 0.5) / n as f64;
            let sz = (1.0 - z * z).sqrt();
            let mut sum = [0.0; 2];
            for ip in 0..2 * n {
                let phi = PI * (ip as f64 + 0.5) / (2 * n) as f64;
                let l = [sz * phi.cos(), sz * phi.sin(), z];
                let h = [v[0] + l[0], v[1] + l[1], v[2] + l[2]];
                let len = (h[0] * h[0] + h[1] * h[1] + h[2] * h[2]).sqrt();
                let (n_h, v_h) = (h[2] / len, (v[0] * h[0] + v[2] * h[2]) / len);
                let d = a2 / (PI * (n_h * n_h * (a2 - 1.0) + 1.0).powi(2));
                let vis = 0.5
                    / (z * (n_dot_v * n_dot_v * (1.0 - a2) + a2).sqrt()
                        + n_dot_v * (z * z * (1.0 - a2) + a2).sqrt());
                let fc = (1.0 - v_h).powi(5);
                sum[0] += d * vis * z * (1.0 - fc);
                sum[1] += d * vis * z * fc;
            }
            sum
        })
        .collect();
    // Two halves of the azimuth, cells of dz = 1/n and dphi = pi / (2n).
    let cell = 2.0 * (1.0 / n as f64) * (PI / (2 * n) as f64);
    [
        sums.iter().map(|s| s[0]).sum::<f64>() * cell,
        sums.iter().map(|s| s[1]).sum::<f64>() * cell,
    ]
}

#[test]
fn the_table_matches_a_brute_force_integral_over_light_directions() {
    // Roughness from 0.25 up, where a 1500 x 3000 grid resolves the lobe
    // (to about 1e-6: it agrees with a 3000 x 6000 grid to that).
    for (n_dot_v, roughness) in [
        (0.5, 0.5),
        (0.1, 0.3),
        (0.9, 0.8),
        (0.25, 1.0),
        (0.7, 0.25),
        (0.05, 0.6),
        (0.98, 0.4),
    ] {
        let got = dfg(n_dot_v, roughness);
        let want = brute_force(n_dot_v, roughness, 1500);
        for c in 0..2 {
            assert!(
                (got[c] - want[c]).abs() < 2e-5,
                "n.v {n_dot_v}, roughness {roughness}: {got:?} vs {want:?}"
            );
        }
    }
}

#[test]
fn the_mirror_limit_and_the_table_layout() {
    // n.v -> 1, roughness -> 0: a mirror seen head-on, Fc = 0 and D V n.l
    // integrates to 1, so scale -> 1 and bias -> 0.
    let table = lightprobe::prefilter::dfg_table(128, 128, &NoProgress);
    let [scale, bias] = table.at(127, 0);
    assert!((scale + bias - 1.0).abs() < 1e-3, "{scale} {bias}");
    assert!(bias < 1e-6 && (scale - 1.0).abs() < 1e-3);
    // Column i at (i + 0.5) / W, row j (top first) at (j + 0.5) / H.
    assert_eq!(table.at(5, 77), dfg(5.5 / 128.0, 77.5 / 128.0));
    assert_eq!(
        (table.n_dot_v(0), table.roughness(127)),
        (0.5 / 128.0, 127.5 / 128.0)
    );
    // Grazing mirror: everything is Fresnel's, bias near 1.
    let [scale, bias] = table.at(0, 0);
    assert!(bias > 0.97 && scale + bias > 0.99, "{scale} {bias}");
    // One thread or many: the same table.
    let one = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap()
        .install(|| lightprobe::prefilter::dfg_table(16, 8, &NoProgress));
    assert_eq!(one, lightprobe::prefilter::dfg_table(16, 8, &NoProgress));
}
