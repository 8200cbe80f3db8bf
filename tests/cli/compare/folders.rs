//! `compare` on two folders written by the real `prefilter` (or by hand):
//! outputs paired by kind, shininess or roughness and level, the unmatched
//! listed, manifests that are missing or empty, BRDF tables beside the
//! maps.

use super::{constant, json_report, small_probe};
use crate::common::{assert_one_line_error, compare, s, stderr};
use lightprobe::envmap::EnvMap;
use std::path::Path;

pub(super) fn prefilter(input: &Path, out: &Path, method: &str, shininess: &str) {
    let run = crate::common::run(
        crate::common::PREFILTER,
        &[
            s(input),
            "-o",
            s(out),
            "--method",
            method,
            "--shininess",
            shininess,
            "--size",
            "4",
            "--quiet",
        ],
    );
    assert!(run.status.success(), "{}", stderr(&run));
}

#[test]
fn folders_pair_by_kind_and_shininess_and_list_the_unmatched() {
    let tmp = crate::common::tempdir();
    let probe = small_probe(tmp.path());
    let (reference, candidate) = (tmp.path().join("ref"), tmp.path().join("cand"));
    prefilter(&probe, &reference, "accurate", "10,80");
    // The candidate lacks s=80 and has s=3 instead.
    prefilter(&probe, &candidate, "mipmap", "3,10");
    let run = compare(&[s(&reference), s(&candidate), "--json"]);
    assert!(run.status.success(), "{}", stderr(&run));
    let report = json_report(&run);
    let rows: Vec<(Option<&str>, Option<f64>)> = report
        .rows
        .iter()
        .map(|r| (r.kind.as_deref(), r.shininess))
        .collect();
    assert_eq!(
        rows,
        [(Some("irradiance"), None), (Some("reflection"), Some(10.0))]
    );
    assert!(report.rows[1].candidate.ends_with("reflection_s10.exr"));
    assert!(report.rows.iter().all(|r| r.pooled.rel_rmse > 0.0));
    let unmatched: Vec<(&str, Option<f64>)> = report
        .unmatched
        .iter()
        .map(|u| (u.side.as_str(), u.shininess))
        .collect();
    assert_eq!(
        unmatched,
        [("reference", Some(80.0)), ("candidate", Some(3.0))]
    );
    let err = stderr(&run);
    assert_eq!(err.lines().count(), 2, "{err}");
    assert!(
        err.contains("reflection s=80 only in the reference"),
        "{err}"
    );

    // A folder against itself: every output pairs, errors are 0.
    let same = compare(&[s(&reference), s(&reference), "--json", "--max-abs", "0"]);
    assert_eq!(same.status.code(), Some(0), "{}", stderr(&same));
    assert_eq!(json_report(&same).rows.len(), 3);
}

#[test]
fn empty_or_missing_manifests_are_errors() {
    let tmp = crate::common::tempdir();
    let (a, b) = (tmp.path().join("a"), tmp.path().join("b"));
    std::fs::create_dir_all(&a).unwrap();
    std::fs::create_dir_all(&b).unwrap();
    let err = assert_one_line_error(&compare(&[s(&a), s(&b)]), 1, "manifest.json");
    assert!(err.contains("cannot open"), "{err}");
    std::fs::write(a.join("manifest.json"), b"").unwrap();
    let err = assert_one_line_error(&compare(&[s(&a), s(&b)]), 1, "manifest.json");
    assert!(err.contains("empty manifest"), "{err}");
    let none = r#"{"tool": "prefilter", "version": "0.1.0", "input": "p.exr",
        "method": "accurate", "params": {}, "outputs": []}"#;
    std::fs::write(a.join("manifest.json"), none).unwrap();
    let err = assert_one_line_error(&compare(&[s(&a), s(&b)]), 1, "manifest.json");
    assert!(err.contains("lists no outputs"), "{err}");
}

/// A prefilter folder made by hand: each output a constant 8 x 4 map of
/// `value`, listed with `key` (`"shininess": 1` or `"roughness": 0.5`,
/// empty for irradiance).
fn hand_folder(dir: &Path, outputs: &[(&str, &str, f32)]) {
    std::fs::create_dir_all(dir).unwrap();
    let mut entries = Vec::new();
    for (n, &(kind, key, value)) in outputs.iter().enumerate() {
        let file = format!("map{n}.exr");
        constant(dir, &file, 4, value);
        let key = match key {
            "" => r#""shininess": null"#.to_string(),
            k if k.starts_with("\"roughness\"") => format!(r#""shininess": null, {k}"#),
            k => k.to_string(),
        };
        entries.push(format!(
            r#"{{"kind": "{kind}", {key}, "path": "{file}", "method": "accurate",
              "layout": "equirect", "width": 8, "height": 4, "seconds": 0.1}}"#
        ));
    }
    let manifest = format!(
        r#"{{"tool": "prefilter", "version": "0.1.0", "input": "p.exr",
            "method": "accurate", "params": {{}}, "outputs": [{}]}}"#,
        entries.join(",\n")
    );
    std::fs::write(dir.join("manifest.json"), manifest).unwrap();
}

#[test]
fn folders_pair_ggx_by_roughness_and_never_with_phong() {
    let tmp = crate::common::tempdir();
    let (a, b) = (tmp.path().join("a"), tmp.path().join("b"));
    // Every map is constant, so a pair's relative RMSE is |x / y - 1| and
    // tells which candidate was paired: 1.1 -> 0.1, 1.2 -> 0.2, 1.5 -> 0.5.
    hand_folder(
        &a,
        &[
            ("irradiance", "", 1.0),
            ("reflection", r#""shininess": 1"#, 1.0),
            ("reflection", r#""roughness": 0.5"#, 1.0),
            ("reflection", r#""roughness": 0.25"#, 1.0),
        ],
    );
    // The candidate lists r=1 first: a pairing blind to roughness would
    // take it for r=0.5 and r=0.25; s=1 and r=1 are the same number.
    hand_folder(
        &b,
        &[
            ("reflection", r#""roughness": 1"#, 9.0),
            ("reflection", r#""shininess": 1"#, 1.2),
            ("irradiance", "", 1.1),
            ("reflection", r#""roughness": 0.5"#, 1.5),
        ],
    );
    let run = compare(&[s(&a), s(&b), "--json"]);
    assert!(run.status.success(), "{}", stderr(&run));
    let report = json_report(&run);
    let f32_off = |v: f32| (v as f64 - 1.0).abs();
    let rows: Vec<String> = report
        .rows
        .iter()
        .map(|r| {
            let file = r.candidate.rsplit('/').next().unwrap();
            format!("{:?} {:?} {:?} {file}", r.lobe, r.shininess, r.roughness)
        })
        .collect();
    assert_eq!(
        rows,
        [
            "None None None map2.exr",
            "Some(\"phong\") Some(1.0) None map1.exr",
            "Some(\"ggx\") None Some(0.5) map3.exr",
        ]
    );
    for (row, value) in report.rows.iter().zip([1.1f32, 1.2, 1.5]) {
        assert!(
            (row.pooled.rel_rmse - f32_off(value)).abs() < 1e-9,
            "{row:?}"
        );
    }
    let unmatched: Vec<(&str, Option<f64>, Option<f64>)> = report
        .unmatched
        .iter()
        .map(|u| (u.side.as_str(), u.shininess, u.roughness))
        .collect();
    assert_eq!(
        unmatched,
        [
            ("reference", None, Some(0.25)),
            ("candidate", None, Some(1.0))
        ]
    );
    let err = stderr(&run);
    assert_eq!(err.lines().count(), 2, "{err}");
    assert!(
        err.contains("unmatched: reflection r=0.25 only in the reference"),
        "{err}"
    );
    assert!(
        err.contains("unmatched: reflection r=1 only in the candidate"),
        "{err}"
    );

    // The tables name the lobe; Phong and GGX rows share the parameter
    // column.
    let md = String::from_utf8(compare(&[s(&a), s(&b), "-q"]).stdout).unwrap();
    assert!(md.is_empty());
    let md = String::from_utf8(compare(&[s(&a), s(&b)]).stdout).unwrap();
    assert!(
        md.starts_with("| reference | candidate | kind | lobe | s / roughness | channel |"),
        "{md}"
    );
    assert!(md.contains("| reflection | ggx | 0.5 | RGB |"), "{md}");
    assert!(md.contains("| reflection | phong | 1 | RGB |"), "{md}");
    let csv = String::from_utf8(compare(&[s(&a), s(&b), "--csv"]).stdout).unwrap();
    assert!(
        csv.starts_with("reference,candidate,kind,lobe,shininess,roughness,channel,"),
        "{csv}"
    );
    // A gate names the GGX output by its roughness.
    let run = compare(&[s(&a), s(&b), "-q", "--max-rel-rmse", "0.3"]);
    assert_eq!(run.status.code(), Some(3));
    assert!(
        stderr(&run).contains("reflection r=0.5 ("),
        "{}",
        stderr(&run)
    );

    // GGX only against Phong only: nothing in common.
    let (g, p) = (tmp.path().join("g"), tmp.path().join("p"));
    hand_folder(&g, &[("reflection", r#""roughness": 1"#, 1.0)]);
    hand_folder(&p, &[("reflection", r#""shininess": 1"#, 1.0)]);
    let err = assert_one_line_error(&compare(&[s(&g), s(&p)]), 1, s(&g));
    assert!(err.contains("no output of one folder"), "{err}");
}

/// `rel_rmse = sqrt(sum dw |x - y|^2 / sum dw |y|^2)` over two cube maps
/// of side `n` (THEORY section 8), with CONVENTIONS section 3's texel
/// solid angle, written out here.
fn cube_rel_rmse(y: &EnvMap, x: &EnvMap, n: usize) -> f64 {
    let area = |a: f64, b: f64| (a * b).atan2((a * a + b * b + 1.0).sqrt());
    let edge = |k: usize| 2.0 * k as f64 / n as f64 - 1.0;
    let (mut num, mut den) = (0.0, 0.0);
    for (t, (y, x)) in y.texels().iter().zip(x.texels()).enumerate() {
        let (i, j) = (t % n, (t / n) % n);
        let (x0, x1, y0, y1) = (edge(i), edge(i + 1), edge(j), edge(j + 1));
        let dw = area(x0, y0) - area(x0, y1) - area(x1, y0) + area(x1, y1);
        for c in 0..3 {
            num += dw * (x[c] as f64 - y[c] as f64).powi(2);
            den += dw * (y[c] as f64).powi(2);
        }
    }
    (num / den).sqrt()
}

#[test]
fn ggx_ktx2_chains_pair_level_by_level_with_roughness() {
    let tmp = crate::common::tempdir();
    let probe = small_probe(tmp.path());
    let chain = |name: &str, extra: &[&str]| {
        let out = tmp.path().join(name);
        let mut args = vec![
            s(&probe),
            "-o",
            s(&out),
            "--format",
            "ktx2",
            "--mip-chain",
            "--size",
            "16",
            "-q",
        ];
        args.extend(extra);
        let run = crate::common::run(crate::common::PREFILTER, &args);
        assert!(run.status.success(), "{}", stderr(&run));
        out
    };
    let reference = chain("accurate", &["--lobe", "ggx"]);
    let candidate = chain("mipmap", &["--lobe", "ggx", "--method", "mipmap"]);
    let run = compare(&[s(&reference), s(&candidate), "--json"]);
    assert!(run.status.success(), "{}", stderr(&run));
    let report = json_report(&run);
    assert!(report.unmatched.is_empty(), "{:?}", report.unmatched);
    // Sides 16, 8, 4: the linear ladder m / (M - 1).
    let levels: Vec<(Option<usize>, Option<&str>, Option<f64>)> = report
        .rows
        .iter()
        .map(|r| (r.level, r.lobe.as_deref(), r.roughness))
        .collect();
    assert_eq!(
        levels,
        [
            (None, None, None),
            (Some(0), Some("ggx"), Some(0.0)),
            (Some(1), Some("ggx"), Some(0.5)),
            (Some(2), Some("ggx"), Some(1.0)),
        ]
    );
    // Level 0 is the input resampled by both; level 1 against a hand
    // computation from the files.
    assert_eq!(report.rows[1].pooled.rel_rmse, 0.0);
    let read = |dir: &Path| {
        lightprobe::io::read_levels(
            &dir.join("reflection_chain.ktx2"),
            &lightprobe::io::ReadOptions::default(),
        )
        .unwrap()
    };
    let (y, x) = (read(&reference), read(&candidate));
    for level in [1, 2] {
        let want = cube_rel_rmse(&y[level], &x[level], 16 >> level);
        let got = report.rows[1 + level].pooled.rel_rmse;
        assert!(want > 0.01, "{want}");
        assert!(
            (got - want).abs() <= 1e-9 * want,
            "level {level}: {got} vs {want}"
        );
    }
    let md = String::from_utf8(compare(&[s(&reference), s(&candidate)]).stdout).unwrap();
    assert!(
        md.contains("| reflection_chain | ggx | 0.5 | RGB |"),
        "{md}"
    );

    // Another ladder: level 1 at roughness 0.3 pairs with nothing.
    let other = chain("ladder", &["--lobe", "ggx", "--roughness", "0,0.3,1"]);
    let run = compare(&[s(&reference), s(&other), "--json"]);
    assert!(run.status.success(), "{}", stderr(&run));
    let report = json_report(&run);
    let levels: Vec<(Option<usize>, Option<f64>)> =
        report.rows.iter().map(|r| (r.level, r.roughness)).collect();
    assert_eq!(
        levels,
        [(None, None), (Some(0), Some(0.0)), (Some(2), Some(1.0))]
    );
    let unmatched: Vec<(&str, Option<f64>)> = report
        .unmatched
        .iter()
        .map(|u| (u.side.as_str(), u.roughness))
        .collect();
    assert_eq!(
        unmatched,
        [("reference", Some(0.5)), ("candidate", Some(0.3))]
    );
    assert!(
        stderr(&run).contains("unmatched: reflection_chain level 1 r=0.3 only in the candidate"),
        "{}",
        stderr(&run)
    );

    // A Phong chain: its levels hold shininess, so none pairs with a GGX
    // level; only the irradiance maps pair.
    let phong = chain("phong", &[]);
    let run = compare(&[s(&reference), s(&phong), "--json"]);
    assert!(run.status.success(), "{}", stderr(&run));
    let report = json_report(&run);
    let kinds: Vec<Option<&str>> = report.rows.iter().map(|r| r.kind.as_deref()).collect();
    assert_eq!(kinds, [Some("irradiance")]);
    let unmatched: Vec<(&str, &str, Option<f64>)> = report
        .unmatched
        .iter()
        .map(|u| (u.side.as_str(), u.kind.as_str(), u.roughness))
        .collect();
    assert_eq!(
        unmatched,
        [
            ("reference", "reflection_chain level 0", Some(0.0)),
            ("reference", "reflection_chain level 1", Some(0.5)),
            ("reference", "reflection_chain level 2", Some(1.0)),
            ("candidate", "reflection_chain level 0", None),
            ("candidate", "reflection_chain level 1", None),
            ("candidate", "reflection_chain level 2", None),
        ]
    );
    assert!(report.unmatched[3..].iter().all(|u| u.shininess.is_some()));
}

#[test]
fn folders_with_brdf_tables_compare_their_maps_and_say_so() {
    // A BRDF table (prefilter --brdf-lut inside the folder) is listed in the
    // manifest as an output, but it is no map on the sphere: the folders'
    // maps pair as before, the tables are left out with a warning each.
    let tmp = crate::common::tempdir();
    let probe = small_probe(tmp.path());
    let mut folders = Vec::new();
    for (name, method) in [("ref", "accurate"), ("cand", "sh")] {
        let out = tmp.path().join(name);
        let lut = out.join("lut.exr");
        let run = crate::common::run(
            crate::common::PREFILTER,
            &[
                s(&probe),
                "-o",
                s(&out),
                "--method",
                method,
                "--lobe",
                "ggx",
                "--roughness",
                "0.5",
                "--size",
                "4",
                "--brdf-lut",
                s(&lut),
                "--brdf-lut-size",
                "8",
                "--quiet",
            ],
        );
        assert!(run.status.success(), "{}", stderr(&run));
        folders.push(out);
    }
    let run = compare(&[s(&folders[0]), s(&folders[1]), "--json"]);
    assert!(run.status.success(), "{}", stderr(&run));
    let report = json_report(&run);
    let rows: Vec<(Option<&str>, Option<f64>)> = report
        .rows
        .iter()
        .map(|r| (r.kind.as_deref(), r.roughness))
        .collect();
    assert_eq!(
        rows,
        [(Some("irradiance"), None), (Some("reflection"), Some(0.5))]
    );
    assert!(report.unmatched.is_empty());
    assert_eq!(report.warnings.len(), 2, "{:?}", report.warnings);
    assert!(report
        .warnings
        .iter()
        .all(|w| w.contains("lut.exr") && w.contains("not compared")));
}
