//! The auto method: per output, the fastest method whose expected error
//! holds the target (`--max-error`), one SH projection shared by the
//! outputs that use it, and the reason for each choice in the manifest.

use crate::common::{accurate, prefilter as prefilter_bin, rel_rmse, small_probe, stderr};
use crate::methods::sh::{read, sh_options};
use glam::DVec3;
use lightprobe::envmap::{resample, EnvMap, Grid};
use lightprobe::io::{read_map, Manifest, ReadOptions};
use lightprobe::prefilter::{
    expected_sh_error, prefilter, Lobe, Method, NoProgress, Options, Prepared, ShWindow,
};

/// cmft's chain ladder (Phong `s + 1`, gloss scale 8, bias 1), level 0
/// first.
const CMFT_SHININESS: [f64; 7] = [513.0, 232.9, 106.0, 48.6, 22.5, 10.8, 5.4];

#[test]
fn an_auto_chain_holds_its_target_on_fewer_bands() {
    // cmft's ladder of lobes on 64 cubes from a 64 cube (outputs as large
    // as the input, as at a chain's top, so that SH's projection pays for
    // the broad ones), planned together under auto at 1 %: the broad
    // lobes go to SH, each on the fewest bands whose expected error
    // (truncation plus the midpoint term, the bound for a point light) is
    // within the target, from one projection on the most of them.
    // Against accurate they stay within the target on a point light (one
    // bright texel), where the bound is nearly reached so that a band
    // fewer misses it, and on the bundled sunset. Measured (bands, error,
    // one band fewer): point light s = 48.6 22, 0.66 %, 1.03 %; 22.5 15,
    // 0.57 %, 1.16 %; 10.8 10, 0.70 %, 2.1 %; 5.4 7, 0.41 %, 3.3 %;
    // sunset 0.13, 0.08, 0.09, 0.05 %.
    let grid = Grid::Cube { size: 64 };
    let mut point = EnvMap::constant(grid, [0.0; 3]);
    let toward = DVec3::new(0.3, 0.8, -0.5).normalize();
    let sun = (0..grid.len())
        .max_by(|&a, &b| {
            let (a, b) = (grid.texel_dir(a).dot(toward), grid.texel_dir(b).dot(toward));
            a.total_cmp(&b)
        })
        .unwrap();
    point.texels_mut()[sun] = [100.0, 60.0, 30.0];
    let sunset = resample(
        &read(&crate::common::in_repo("tests/data/sunset.exr")),
        grid,
    );
    let outputs: Vec<(Lobe, Grid)> = CMFT_SHININESS
        .iter()
        .map(|&shininess| (Lobe::Phong { shininess }, grid))
        .collect();
    let options = Options {
        method: Method::Auto,
        max_error: 0.01,
        ..Options::default()
    };
    for (name, input) in [("point light", &point), ("sunset", &sunset)] {
        let prepared = Prepared::new(input, &options);
        prepared.plan(&outputs);
        let filtered: Vec<_> = outputs
            .iter()
            .map(|&(lobe, out)| prepared.filter(lobe, out, &NoProgress))
            .collect();
        let projection = filtered
            .iter()
            .filter_map(|f| f.sh)
            .map(|sh| sh.bands)
            .max();
        let projection = projection.unwrap_or_else(|| panic!("{name}: no output on sh"));
        assert!(projection < 35, "{name}: {projection}");
        let mut on_sh = 0;
        for (f, &(lobe, out)) in filtered.iter().zip(&outputs) {
            let why = f.why.as_ref().unwrap().to_string();
            let Some(sh) = f.sh else {
                // Off SH: accurate, or the reduced method within the target.
                match f.method {
                    Method::Accurate => eprintln!("{name} {lobe:?}: accurate ({why})"),
                    Method::Reduced => {
                        let reference = accurate(input, lobe, out, options.bounds);
                        let error = rel_rmse(&f.map, &reference);
                        eprintln!("{name} {lobe:?}: reduced {error:.4} ({why})");
                        assert!(error <= options.max_error, "{name} {lobe:?}: {error}");
                    }
                    other => panic!("{name} {lobe:?}: {other:?} ({why})"),
                }
                continue;
            };
            on_sh += 1;
            let reference = accurate(input, lobe, out, options.bounds);
            let error = rel_rmse(&f.map, &reference);
            let fewer = sh_options(sh.bands - 1, ShWindow::None);
            let fewer = prefilter(input, lobe, out, &fewer, &NoProgress).map;
            let one_fewer = rel_rmse(&fewer, &reference);
            eprintln!(
                "{name} {lobe:?}: {} bands {error:.4}, one fewer {one_fewer:.4}",
                sh.bands
            );
            assert!(
                error <= options.max_error,
                "{name} {lobe:?}: {error} ({why})"
            );
            if name == "point light" {
                assert!(one_fewer > options.max_error, "{lobe:?}: {one_fewer}");
            }
            let fewest = (1..=35)
                .find(|&b| expected_sh_error(lobe, grid, b) <= options.max_error)
                .unwrap();
            assert_eq!(sh.bands, fewest, "{name} {lobe:?}: {why}");
            assert!(why.starts_with(&format!("sh ({fewest} bands)")), "{why}");
            assert!(
                why.contains(&format!("a projection on {projection} bands")),
                "{why}"
            );
        }
        // s = 22.5 and broader at least; s = 48.6 is a near tie that the
        // plan gives the reduced method (which declines on the point
        // light: its one bright texel, moved to a level-1 texel's centre,
        // is off by 7 %).
        assert!(on_sh >= 3, "{name}: {on_sh}");
    }
}

#[test]
fn sh_and_auto_record_their_method_and_why() {
    let tmp = crate::common::tempdir();
    let input = small_probe(tmp.path());
    let out = tmp.path().join("out");
    let coefficients = tmp.path().join("sh.json");
    let run = prefilter_bin(&[
        input.to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
        "--method",
        "auto",
        "--shininess",
        "10,1000",
        "--size",
        "8",
        "--sh-bands",
        "9",
        "--max-error",
        "0.05",
        "--sh-coefficients",
        coefficients.to_str().unwrap(),
        "-q",
    ]);
    assert!(run.status.success(), "{}", stderr(&run));
    let manifest = Manifest::read(&out.join("manifest.json")).unwrap();
    assert_eq!(manifest.method, "auto");
    let methods: Vec<&str> = manifest.outputs.iter().map(|o| o.method.as_str()).collect();
    // 9 bands hold the clamped cosine and s = 10 within 5 % (point-light
    // truncation 1.9 % and 1.4 %) but not s = 1000 (96 %).
    assert_eq!(methods, ["sh", "sh", "accurate"], "{manifest:?}");
    assert!(manifest.outputs.iter().all(|o| o.why.is_some()));
    // The coefficients file's projection is on all 9 bands and free; each
    // output reconstructs on the fewest within 5 %. For the clamped cosine
    // (rho = 1, 2/3, 1/4, 0, -1/24; energy 8/3 in all) 5 bands miss
    // sqrt(1 - (1 + 4/3 + 5/16 + 9/576) / (8/3)) = 4.4 %, 3 miss 8.8 %.
    let why = |i: usize| manifest.outputs[i].why.as_deref().unwrap();
    let irradiance = manifest.outputs[0].sh.as_ref().unwrap();
    assert_eq!(irradiance.bands, 5, "{}", why(0));
    assert!(!irradiance.window_applied);
    assert!(why(0).starts_with("sh (5 bands): "), "{}", why(0));
    assert!(
        why(0).contains("the run's own projection (9 bands)"),
        "{}",
        why(0)
    );
    let lobe = lightprobe::prefilter::Lobe::Phong { shininess: 10.0 };
    let grid = read_map(&input, &ReadOptions::default()).unwrap().grid();
    let fewest = (1..=9)
        .find(|&b| lightprobe::prefilter::expected_sh_error(lobe, grid, b) <= 0.05)
        .unwrap();
    assert_eq!(manifest.outputs[1].sh.as_ref().unwrap().bands, fewest);
    assert!(
        why(1).starts_with(&format!("sh ({fewest} bands): ")),
        "{}",
        why(1)
    );
    assert!(manifest.outputs[2].sh.is_none());
    let json: serde_json::Value =
        serde_json::from_slice(&std::fs::read(&coefficients).unwrap()).unwrap();
    assert_eq!(json["bands"], 9);
    assert_eq!(json["coefficients"].as_array().unwrap().len(), 81);
    assert!(json["basis"]
        .as_str()
        .unwrap()
        .contains("without Condon-Shortley"));

    let bad = prefilter_bin(&[input.to_str().unwrap(), "-o", "x", "--sh-window", "hamming"]);
    assert_eq!(bad.status.code(), Some(2));
    let bad = prefilter_bin(&[input.to_str().unwrap(), "-o", "x", "--sh-bands", "0"]);
    assert_eq!(bad.status.code(), Some(2));
}

#[test]
fn auto_prints_expected_times_that_differ_as_different() {
    // A target of 1.2 (120 %) lets SH hold s = 1000 from this 64 x 32
    // probe on about 31 of the 100 bands allowed (the midpoint term is
    // 57 % here, and 30 bands miss 64 % of the lobe, 35 bands 54 %), whose
    // projection alone is 2048 texels x ~960 coefficients, about 0.2 ms,
    // while accurate's cone covers 0.6 % of the sphere, about a
    // microsecond: accurate wins on time, so the reason is the time
    // comparison. Two decimals of a second printed both as 0.00 s.
    let tmp = crate::common::tempdir();
    let input = small_probe(tmp.path());
    let out = tmp.path().join("out");
    let run = prefilter_bin(&[
        input.to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
        "--method",
        "auto",
        "--max-error",
        "1.2",
        "--sh-bands",
        "100",
        "--no-irradiance",
        "--shininess",
        "1000",
        "--size",
        "8",
        "--threads",
        "1",
        "-q",
    ]);
    assert!(run.status.success(), "{}", stderr(&run));
    let manifest = Manifest::read(&out.join("manifest.json")).unwrap();
    let why = manifest.outputs[0].why.as_deref().unwrap();
    let times = why
        .strip_prefix("accurate: expected ")
        .and_then(|rest| rest.split_once(", faster than sh's "))
        .and_then(|(accurate, rest)| Some((accurate, rest.strip_suffix(" bands")?)))
        .and_then(|(accurate, rest)| Some((accurate, rest.rsplit_once(" on ")?)));
    let (accurate, (sh, bands)) = times.unwrap_or_else(|| panic!("{why}"));
    let bands: usize = bands.parse().unwrap_or_else(|_| panic!("{why}"));
    assert!(bands > 25 && bands < 40, "{why}");
    assert_ne!(accurate, sh, "{why}");
    // Both in milliseconds with two significant digits, the SH one the
    // larger (the figures themselves follow the measured rates).
    let ms = |t: &str| -> f64 {
        let v = t.strip_suffix(" ms").unwrap_or_else(|| panic!("{why}"));
        v.parse().unwrap_or_else(|_| panic!("{why}"))
    };
    assert!(ms(accurate) < ms(sh), "{why}");
}

#[test]
fn auto_plans_a_chain_with_one_shared_projection() {
    // Under auto the job plans every output at once: the SH outputs (the
    // irradiance map and the chain's broad levels) share one projection,
    // and each one's reason says how many share it; the sharp levels
    // (s = 2048 and 203 from a 32 cube down to 4, beyond 35 bands) stay
    // accurate.
    let tmp = crate::common::tempdir();
    let probe = crate::common::write_small_probe(tmp.path(), 128, 0.97, 20.0);
    let out = tmp.path().join("chain");
    let run = prefilter_bin(&[
        probe.to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
        "--format",
        "ktx2",
        "--mip-chain",
        "--size",
        "32",
        "--method",
        "auto",
        "-q",
    ]);
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    let manifest = Manifest::read(&out.join("manifest.json")).unwrap();
    let levels = manifest.outputs[1].levels.as_ref().unwrap();
    let mut whys: Vec<(&str, &str)> = vec![(
        manifest.outputs[0].method.as_str(),
        manifest.outputs[0].why.as_deref().unwrap(),
    )];
    whys.extend(
        levels
            .iter()
            .map(|l| (l.method.as_str(), l.why.as_deref().unwrap())),
    );
    let methods: Vec<&str> = whys.iter().map(|w| w.0).collect();
    assert_eq!(
        methods,
        ["sh", "accurate", "accurate", "sh", "sh"],
        "{whys:?}"
    );
    for (method, why) in &whys {
        if *method == "sh" {
            assert!(why.contains("shared by 3 outputs"), "{why}");
        }
    }
}
