//! Auto's choices on known cases: the band counts, the shared projection,
//! the window's rule, the cmft chain's plan and the `why` lines' times.

use super::cost::*;
use super::plan::expected_time;
use super::*;
use crate::prefilter::sh::{cube_nodes, sh_truncation_error};
use crate::prefilter::{ShOptions, ShWindow, WINDOW_MIN_TRUNCATION};
use std::f64::consts::PI;

#[test]
fn sh_for_broad_lobes_reduced_or_accurate_for_sharp_ones() {
    let input = Grid::equirect(512);
    let options = Options::default();
    let pick = |lobe, out| choose(input, lobe, out, &options, 0.01, 2).method;
    // THEORY: 35 bands are within 1 % up to about s = 150 and 4.7 % off
    // at s = 200.
    assert_eq!(pick(Lobe::Irradiance, Grid::equirect(32)), Method::Sh);
    assert_eq!(
        pick(Lobe::Phong { shininess: 10.0 }, Grid::Cube { size: 128 }),
        Method::Sh
    );
    assert_eq!(
        pick(Lobe::Phong { shininess: 100.0 }, Grid::Cube { size: 256 }),
        Method::Sh
    );
    // SH cannot hold s = 320; the reduced method is expected to, for
    // less than accurate, on a 256 cube (its check lattice is 29 a
    // side); on a 16 cube the lattice would be finer than the output.
    let sharp = choose(
        input,
        Lobe::Phong { shininess: 320.0 },
        Grid::Cube { size: 256 },
        &options,
        0.01,
        2,
    );
    assert_eq!(sharp.method, Method::Reduced, "{}", sharp.why);
    assert!(sharp.why.contains("sh (35 bands) could be off by 14.851 %"));
    assert_eq!(
        pick(Lobe::Phong { shininess: 320.0 }, Grid::Cube { size: 16 }),
        Method::Accurate
    );
    // SH on its own output takes the fewest bands within the target,
    // and projects on no more: s = 100 within 1 % on a 256 cube.
    let lobe = Lobe::Phong { shininess: 100.0 };
    let loose = choose(input, lobe, Grid::Cube { size: 256 }, &options, 0.01, 2);
    assert_eq!(loose.method, Method::Sh, "{}", loose.why);
    let fewest = (1..=35)
        .find(|&b| expected_sh_error(lobe, input, b) <= 0.01)
        .unwrap();
    assert!(fewest < 35, "{fewest}");
    assert_eq!(
        loose.sh,
        Some(ShBands {
            bands: fewest,
            projection: fewest
        })
    );
    let error = expected_sh_error(lobe, input, fewest);
    assert!(error > expected_sh_error(lobe, input, 35), "{error}");
    let named = format!(
        "sh ({fewest} bands): worst-case error {:.3} %",
        100.0 * error
    );
    assert!(loose.why.starts_with(&named), "{}", loose.why);
    let anything = choose(
        input,
        Lobe::Phong { shininess: 80.0 },
        Grid::equirect(64),
        &options,
        5.0,
        2,
    );
    assert_eq!(anything.method, Method::Mipmap);
}

#[test]
fn the_midpoint_term_is_the_papers_leading_term() {
    // On paper, for c^s near its peak (a 2D Gaussian of variance 1 / s):
    // Lap k = (s^2 r^2 - 2 s) k, and integral (x - 2)^2 e^-x dx = 2
    // gives sqrt(2) s h^2 / 24; 256 x 128 texels are h = pi / 128 wide.
    let h = PI / 128.0;
    for s in [100.0, 1000.0] {
        let want = 2f64.sqrt() * s * h * h / 24.0;
        let got = midpoint_error(Lobe::Phong { shininess: s }, Grid::equirect(128));
        assert!((got / want - 1.0).abs() < 0.01, "s = {s}: {got} vs {want}");
    }
    // A cube face's centre texel is 2 / N wide.
    let cube = midpoint_error(Lobe::Phong { shininess: 100.0 }, Grid::Cube { size: 64 });
    let want = 2f64.sqrt() * 100.0 * (2.0f64 / 64.0).powi(2) / 24.0;
    assert!((cube / want - 1.0).abs() < 0.01, "{cube} vs {want}");
    // It adds to the truncation: at s = 100 from 256 x 128 the sum is
    // 0.20 % + 0.36 %.
    let lobe = Lobe::Phong { shininess: 100.0 };
    let sum = expected_sh_error(lobe, Grid::equirect(128), 35);
    assert!((sum - 0.0020 - 0.00357).abs() < 1e-4, "{sum}");
}

#[test]
fn sh_outputs_share_one_projection() {
    // A 256 cube's 35-band projection is the dearest part of SH (2 x 2
    // nodes per texel). For a lobe whose accurate run costs less than
    // the projection but more than its reconstruction, one output
    // alone goes to accurate, and enough of them together go to SH,
    // as does one whose run makes the projection anyway.
    let input = Grid::Cube { size: 256 };
    let options = Options::default();
    // On an 8 cube, finer than none of its check lattices, the reduced
    // method does not compete.
    let lobe = Lobe::Phong { shininess: 20.0 };
    let output = Grid::Cube { size: 8 };
    let alone = choose(input, lobe, output, &options, 0.01, 2);
    assert_eq!(alone.method, Method::Accurate, "{}", alone.why);
    assert!(
        alone.why.contains("less than a projection"),
        "{}",
        alone.why
    );
    let free = plan(input, &[(lobe, output)], &options, 0.01, 2, true);
    assert_eq!(free[0].method, Method::Sh, "{}", free[0].why);
    // The smallest number of such outputs that pays for the projection.
    let many = (1..200)
        .find(|&n| {
            let outputs = vec![(lobe, output); n];
            let choices = plan(input, &outputs, &options, 0.01, 2, false);
            let methods: Vec<Method> = choices.iter().map(|c| c.method).collect();
            // All or none: they share the projection.
            assert!(methods.iter().all(|&m| m == methods[0]), "{n}: {methods:?}");
            methods[0] == Method::Sh
        })
        .expect("some number of outputs pays for the projection");
    assert!(many > 1, "{many}");
    // An output SH cannot hold stays accurate in the same plan.
    let sharp = (Lobe::Phong { shininess: 500.0 }, output);
    let mut outputs = vec![(lobe, output); many];
    outputs.push(sharp);
    let choices = plan(input, &outputs, &options, 0.01, 2, false);
    assert_eq!(choices[0].method, Method::Sh);
    assert_eq!(choices[many].method, Method::Accurate);
}

/// cmft's chain job (issue 12, the bench's): a 256 cube in, level `m`
/// of 8 at side `256 >> m` with Phong `s + 1` of the gloss ladder,
/// `s = 2^(8 (1 - m / 7) + 1)`: 513, 232.9, 106.0, 48.6, 22.5, 10.8,
/// 5.4, 3 (real exponents but the first and last, which the accurate
/// kernel runs at different rates).
fn cmft_chain() -> Vec<(Lobe, Grid)> {
    (0..8)
        .map(|m| {
            let s = (8.0 * (1.0 - m as f64 / 7.0) + 1.0).exp2();
            (
                Lobe::Phong { shininess: s + 1.0 },
                Grid::Cube { size: 256 >> m },
            )
        })
        .collect()
}

/// One output's expected thread-seconds by each method, from the
/// module's rates but by the test's own arithmetic, and SH's fewest
/// bands within `target` up to `most` by a direct loop over
/// [`expected_sh_error`].
struct Costs {
    /// Without SH: the faster of accurate and the reduced method's
    /// estimate.
    accurate: f64,
    fewest: Option<usize>,
    output_texels: f64,
}

fn costs(input: Grid, outputs: &[(Lobe, Grid)], most: usize, target: f64) -> Vec<Costs> {
    outputs
        .iter()
        .map(|&(lobe, output)| Costs {
            accurate: {
                let bounds = Options::default().bounds;
                let accurate = accurate_seconds(input, lobe, output, bounds);
                reduced_estimate(input, lobe, output, bounds, target)
                    .map_or(accurate, |r| r.seconds.min(accurate))
            },
            fewest: (1..=most).find(|&b| expected_sh_error(lobe, input, b) <= target),
            output_texels: output.len() as f64,
        })
        .collect()
}

fn reconstruction(c: &Costs, bands: usize) -> f64 {
    c.output_texels * (bands * bands) as f64 / SH_RECONSTRUCT_RATE
}

/// A 256 cube's projection on `bands` bands, in thread-seconds.
fn cube_projection(bands: usize) -> f64 {
    let input = Grid::Cube { size: 256 };
    let nodes = (input.len() * cube_nodes(input, bands).pow(2)) as f64;
    nodes * (SH_CUBE_NODE_SECONDS + (bands * bands) as f64 / SH_CUBE_PROJECT_RATE)
}

/// The run's expected thread-seconds: SH on `on_sh` outputs (with
/// each one's fewest bands) from a projection on `projection` bands,
/// accurate for the rest.
fn run_seconds(costs: &[Costs], on_sh: &[bool], projection: usize) -> f64 {
    let mut total = 0.0;
    for (c, &sh) in costs.iter().zip(on_sh) {
        total += if sh {
            let bands = c.fewest.expect("sh holds it");
            assert!(bands <= projection);
            reconstruction(c, bands)
        } else {
            c.accurate
        };
    }
    if on_sh.iter().any(|&sh| sh) {
        total += cube_projection(projection);
    }
    total
}

#[test]
fn cmft_chain_projects_fewer_bands_for_its_broad_levels() {
    let input = Grid::Cube { size: 256 };
    let outputs = cmft_chain();
    let options = Options::default();
    let target = 0.01;
    let choices = plan(input, &outputs, &options, target, 2, false);
    let whys: Vec<&str> = choices.iter().map(|c| c.why.as_str()).collect();
    let costs = costs(input, &outputs, 35, target);
    // The sharp levels stay off SH (it is off by 30 % and 7 %) and go
    // to the reduced method, the broadest go to SH; which of the
    // levels between go where follows the rates, and the search below
    // checks that no other split does better.
    let methods: Vec<Method> = choices.iter().map(|c| c.method).collect();
    assert_eq!(methods[..2], [Method::Reduced; 2], "{whys:#?}");
    assert_eq!(methods[7], Method::Sh, "{whys:#?}");
    let first_sh = methods.iter().position(|&m| m == Method::Sh).unwrap();
    assert!(
        methods[first_sh..].iter().all(|&m| m == Method::Sh),
        "{whys:#?}"
    );
    // One projection, on fewer than 35 bands and no more than the SH
    // levels need; each of them on its fewest bands within 1 %.
    let projection = choices[first_sh].sh.unwrap().projection;
    assert!(projection < 35, "{whys:#?}");
    let mut most_needed = 0;
    for ((choice, c), (lobe, _)) in choices.iter().zip(&costs).zip(&outputs) {
        let Some(sh) = choice.sh else {
            assert_ne!(choice.method, Method::Sh);
            continue;
        };
        assert_eq!(choice.method, Method::Sh);
        assert_eq!(sh.projection, projection);
        assert_eq!(Some(sh.bands), c.fewest, "{lobe:?}: {}", choice.why);
        assert!(choice.why.starts_with(&format!("sh ({} bands)", sh.bands)));
        most_needed = most_needed.max(sh.bands);
    }
    assert_eq!(projection, most_needed);
    let taken = methods.iter().filter(|&&m| m == Method::Sh).count();
    assert!(
        choices[first_sh].why.contains(&format!(
            "a projection on {projection} bands of {} shared by {taken} outputs",
            expected_time(cube_projection(projection) / 2.0)
        )),
        "{}",
        choices[first_sh].why
    );
    // The plan's expected time against the old rule's: a projection on
    // all 35 bands, taken by every output within the target whose
    // reconstruction beats accurate if they save more than it costs,
    // by none otherwise.
    let on_sh: Vec<bool> = choices.iter().map(|c| c.method == Method::Sh).collect();
    let planned = run_seconds(&costs, &on_sh, projection);
    let old_takers: Vec<bool> = costs
        .iter()
        // Within the target on 35 bands: some count up to 35 is.
        .map(|c| c.fewest.is_some() && reconstruction(c, 35) < c.accurate)
        .collect();
    let saved: f64 = costs
        .iter()
        .zip(&old_takers)
        .filter(|(_, &t)| t)
        .map(|(c, _)| c.accurate - reconstruction(c, 35))
        .sum();
    let all_accurate: f64 = costs.iter().map(|c| c.accurate).sum();
    let old = if saved > cube_projection(35) {
        // At 35 bands every taker reconstructs on all of them.
        all_accurate - saved + cube_projection(35)
    } else {
        all_accurate
    };
    eprintln!("cmft chain: planned {planned:.3} thread-s, fixed 35 bands {old:.3}, all accurate {all_accurate:.3}");
    assert!(planned < old, "{planned} vs {old}");
    // And no assignment does better: every subset of the levels on SH
    // with every projection that holds them.
    let n = outputs.len();
    for subset in 0u32..1 << n {
        let on: Vec<bool> = (0..n).map(|i| subset & (1 << i) != 0).collect();
        let fits = |i: usize| costs[i].fewest.is_some();
        if (0..n).any(|i| on[i] && !fits(i)) {
            continue;
        }
        let least = (0..n)
            .filter(|&i| on[i])
            .map(|i| costs[i].fewest.unwrap())
            .max()
            .unwrap_or(1);
        for p in least..=35 {
            let other = run_seconds(&costs, &on, p);
            assert!(
                planned <= other * (1.0 + 1e-12),
                "{on:?} on {p} bands: {other} < {planned}"
            );
        }
    }
}

#[test]
fn a_window_keeps_its_rule_on_fewer_bands() {
    // A window applies where the series of `--sh-bands` misses more
    // than 1 % of the lobe (s = 320 at 35 bands misses 14.8 %): such a
    // lobe keeps all 35 bands and the window, as under --method sh.
    // The others take no fewer bands than keep the window off (the
    // estimate is the plain series'); without a window, fewer still.
    let input = Grid::equirect(512);
    let none = Options::default();
    let hann = Options {
        sh: ShOptions {
            window: ShWindow::Hann,
            ..ShOptions::default()
        },
        ..Options::default()
    };
    // The bands SH would take (whether SH or the reduced method is the
    // faster here: the reduced method is for s = 320 at 20 %).
    let bands = |options: &Options, lobe: Lobe, target: f64| {
        fewest_bands(lobe, input, &options.sh, target)
            .0
            .expect("within the target")
    };
    let sharp = Lobe::Phong { shininess: 320.0 };
    assert!(hann.sh.window_applies(sharp));
    assert_eq!(bands(&hann, sharp, 0.2), 35);
    assert!(bands(&none, sharp, 0.2) < 35);
    // s = 48.6 within 5 %: the window's rule needs truncation <= 1 %.
    let broad = Lobe::Phong { shininess: 48.6 };
    assert!(!hann.sh.window_applies(broad));
    let windowed = bands(&hann, broad, 0.05);
    let kept_off = (1..=35)
        .find(|&b| sh_truncation_error(broad, b) <= WINDOW_MIN_TRUNCATION)
        .unwrap();
    assert_eq!(windowed, kept_off);
    let at = ShOptions {
        bands: windowed,
        ..hann.sh
    };
    assert!(!at.window_applies(broad));
    let plain = bands(&none, broad, 0.05);
    assert!(plain < windowed, "{plain} {windowed}");
    assert!(ShOptions {
        bands: plain,
        ..hann.sh
    }
    .window_applies(broad));
}

#[test]
fn expected_times_print_to_two_significant_digits() {
    let cases = [
        (0.0314, "31 ms"),
        (0.0336, "34 ms"),
        (0.00126, "1.3 ms"),
        (3.1e-6, "0.0031 ms"),
        (0.0994, "99 ms"),
        // Rounds to 0.10 s: seconds, not "100 ms".
        (0.0996, "0.10 s"),
        (0.314, "0.31 s"),
        (1.49, "1.5 s"),
        (12.3, "12 s"),
        (1234.0, "1200 s"),
        (0.0, "0 ms"),
    ];
    for (seconds, text) in cases {
        assert_eq!(expected_time(seconds), text, "{seconds} s");
    }
}
