//! One determinism policy (CONVENTIONS section 8): the prefilter writes the
//! same map bytes at every instruction-set level this machine has
//! (`LIGHTPROBE_SIMD=portable|avx2|avx512`, `lightprobe::simd`).
//!
//! Every level of [`simd::available`] runs the same jobs through the real
//! binary, and every file each writes (manifests aside: their timings and
//! the level that ran are metadata) must be byte for byte the portable
//! level's. The jobs cover the accurate kernel's forms: Phong (whole, real
//! on a narrow cone, real by `exp2(e log2 c)`) and GGX lobes, from an
//! equirect input (per-span solid angles, the rows' own two-factor form)
//! and a cube input (per-texel solid angles), with bounds (tiles gathering
//! the three-factor direction form) and without; the SH method's equirect
//! and cube projections and cube reconstruction; reduced and auto; mipmap.
//!
//! A machine with one level (an aarch64 runner) compares nothing here;
//! the CI runners' hashes across machines are the check there.

use crate::common::{
    assert_usage_error, in_repo, run_env, tempdir, COMPARE, MERGE, PREFILTER, RENDER, SIMULATE,
};
use lightprobe::envmap::{resample, Grid};
use lightprobe::io::{read_map, write_map, Manifest, ReadOptions, WriteOptions};
use lightprobe::simd::{self, Level, SimdError};
use std::collections::BTreeMap;
use std::path::Path;

/// Every file under `dir` but the manifests, by path relative to it.
fn outputs(dir: &Path) -> BTreeMap<String, Vec<u8>> {
    let mut files = BTreeMap::new();
    let mut pending = vec![dir.to_path_buf()];
    while let Some(at) = pending.pop() {
        for entry in std::fs::read_dir(&at).expect("reads the output folder") {
            let path = entry.expect("an entry").path();
            if path.is_dir() {
                pending.push(path);
            } else if path.file_name().is_some_and(|n| n != "manifest.json") {
                let name = path
                    .strip_prefix(dir)
                    .unwrap()
                    .to_string_lossy()
                    .into_owned();
                files.insert(name, std::fs::read(&path).expect("reads an output"));
            }
        }
    }
    files
}

/// Runs `prefilter` at `level` with `args`, writing into `out`, and
/// checks that its manifest names the level that ran.
fn prefilter_at(level: Level, input: &Path, out: &Path, args: &[&str]) {
    let mut all = vec![input.to_str().unwrap(), "-o", out.to_str().unwrap()];
    all.extend(["--quiet", "--threads", "2"]);
    all.extend(args);
    let run = run_env(PREFILTER, &[(simd::ENV_VAR, level.name())], &all);
    assert!(
        run.status.success(),
        "{}={} {args:?}: {}",
        simd::ENV_VAR,
        level.name(),
        String::from_utf8_lossy(&run.stderr)
    );
    let manifest = Manifest::read(&out.join("manifest.json")).unwrap();
    assert_eq!(manifest.simd.as_deref(), Some(level.name()), "{args:?}");
}

#[test]
fn every_simd_level_writes_the_same_map_bytes() {
    let levels = simd::available();
    assert_eq!(levels.first(), Some(&Level::Portable));
    let dir = tempdir();
    // A small equirect input (128 x 64) from the bundled probe, with its sun.
    let probe = read_map(
        &in_repo("samples/venice_sunset_1k.hdr"),
        &ReadOptions::default(),
    )
    .unwrap();
    let equirect = dir.path().join("probe.exr");
    write_map(
        &resample(&probe, Grid::equirect(64)),
        &equirect,
        &WriteOptions::default(),
    )
    .unwrap();
    let cube = in_repo("tests/data/venice_cmft_cube64.dds");
    let eq = equirect.as_path();
    let jobs: &[(&str, &Path, &[&str])] = &[
        // Whole, narrow-cone real and exp2/log2 real powers, irradiance.
        (
            "phong_eq",
            eq,
            &["--shininess", "10,22.5,1000.5", "--size", "16"],
        ),
        (
            "phong_eq_cube_out",
            eq,
            &[
                "--shininess",
                "80",
                "--size",
                "8",
                "--layout",
                "cross",
                "--no-irradiance",
            ],
        ),
        (
            "phong_eq_unbounded",
            eq,
            &["--shininess", "7.5,40", "--size", "8", "--no-bounds"],
        ),
        (
            "ggx_eq",
            eq,
            &["--lobe", "ggx", "--roughness", "0.02,0.3,1", "--size", "16"],
        ),
        (
            "phong_cube",
            &cube,
            &["--shininess", "10,232.9", "--size", "16"],
        ),
        (
            "phong_cube_unbounded",
            &cube,
            &[
                "--shininess",
                "80",
                "--size",
                "8",
                "--no-bounds",
                "--no-irradiance",
            ],
        ),
        (
            "ggx_cube",
            &cube,
            &[
                "--lobe",
                "ggx",
                "--roughness",
                "0.05,0.5",
                "--size",
                "16",
                "--no-irradiance",
            ],
        ),
        (
            "sh_eq",
            eq,
            &[
                "--method",
                "sh",
                "--size",
                "8",
                "--layout",
                "cross",
                "--sh-coefficients",
                "sh_eq.json",
            ],
        ),
        (
            "sh_cube",
            &cube,
            &[
                "--method",
                "sh",
                "--sh-bands",
                "12",
                "--size",
                "8",
                "--sh-export",
                "three",
            ],
        ),
        (
            "reduced",
            &cube,
            &[
                "--method",
                "reduced",
                "--shininess",
                "20,200",
                "--size",
                "16",
            ],
        ),
        (
            "auto",
            eq,
            &[
                "--method",
                "auto",
                "--shininess",
                "2.5,40,1000",
                "--size",
                "16",
            ],
        ),
        ("mipmap", eq, &["--method", "mipmap", "--size", "16"]),
    ];
    let mut reference: Option<BTreeMap<String, Vec<u8>>> = None;
    for &level in &levels {
        let root = dir.path().join(level.name());
        for (name, input, args) in jobs {
            let out = root.join(name);
            // `--sh-coefficients` takes a path: keep it inside the job's folder.
            let args: Vec<String> = args
                .iter()
                .map(|a| match a.strip_suffix(".json") {
                    Some(_) => out.join(a).to_string_lossy().into_owned(),
                    None => a.to_string(),
                })
                .collect();
            let args: Vec<&str> = args.iter().map(String::as_str).collect();
            prefilter_at(level, input, &out, &args);
        }
        let files = outputs(&root);
        assert!(files.len() >= 2 * jobs.len(), "{} files", files.len());
        match &reference {
            None => reference = Some(files),
            Some(want) => {
                assert_eq!(
                    files.keys().collect::<Vec<_>>(),
                    want.keys().collect::<Vec<_>>(),
                    "{}: other files than portable's",
                    level.name()
                );
                // Every file that differs, with how much, before failing.
                let differing: Vec<String> = files
                    .iter()
                    .filter(|(name, bytes)| *bytes != &want[*name])
                    .map(|(name, bytes)| {
                        let base = &want[name];
                        let differ = bytes.iter().zip(base).filter(|(a, b)| a != b).count();
                        format!("{name} ({differ} of {} bytes)", base.len())
                    })
                    .collect();
                assert!(
                    differing.is_empty(),
                    "{} writes other bytes than portable in {} of {} files: {}",
                    level.name(),
                    differing.len(),
                    files.len(),
                    differing.join(", ")
                );
            }
        }
    }
}

#[test]
fn a_level_the_cpu_lacks_or_an_unknown_name_is_one_line() {
    // The parsing the binaries call at start-up (`simd::from_env`), on a
    // CPU given here, so that every case runs on any machine.
    let portable_only = [Level::Portable];
    let error = simd::parse("avx512", &portable_only).unwrap_err();
    assert_eq!(
        error,
        SimdError::Unavailable {
            level: Level::Avx512,
            available: portable_only.to_vec()
        }
    );
    for (value, have) in [
        ("avx512", &portable_only[..]),
        ("avx2", &portable_only[..]),
        ("neon", &Level::ALL[..]),
        ("Portable", &Level::ALL[..]),
    ] {
        let message = simd::parse(value, have).unwrap_err().to_string();
        assert!(
            message.starts_with(&format!("LIGHTPROBE_SIMD={value}: ")),
            "{message}"
        );
        assert_eq!(message.lines().count(), 1, "{message}");
    }
    // Every level this CPU has parses to itself; unset or empty is the best.
    for level in simd::available() {
        assert_eq!(simd::parse(level.name(), &simd::available()), Ok(level));
    }
    assert_eq!(simd::parse("", &simd::available()), Ok(simd::best()));
}

#[test]
fn every_tool_refuses_a_level_the_cpu_lacks_or_an_unknown_name() {
    // What the binaries do with `simd::from_env` at start-up: a usage
    // error (exit 2) of one line naming the variable, before any work, so
    // nothing is written.
    let lacking = Level::ALL
        .into_iter()
        .find(|level| !simd::available().contains(level));
    let mut values = vec!["neon", "AVX2"];
    values.extend(lacking.map(Level::name));
    let dir = tempdir();
    let at = |name: &str| dir.path().join(name).to_str().unwrap().to_string();
    let probe = in_repo("samples/venice_sunset_1k.hdr");
    let probe = probe.to_str().unwrap();
    // Arguments each tool parses, so that only the level is wrong.
    let tools: [(&str, Vec<String>); 5] = [
        (PREFILTER, vec![probe.into(), "-o".into(), at("maps")]),
        (COMPARE, vec![probe.into(), probe.into()]),
        (
            RENDER,
            [
                "--mesh",
                "m.obj",
                "--maps",
                "maps",
                "--background",
                "b.png",
                "-o",
            ]
            .map(String::from)
            .into_iter()
            .chain([at("render.png")])
            .collect(),
        ),
        (MERGE, vec![at("capture"), "-o".into(), at("merged.exr")]),
        (SIMULATE, vec![probe.into(), "-o".into(), at("capture")]),
    ];
    for (tool, args) in &tools {
        for value in &values {
            let run = run_env(tool, &[(simd::ENV_VAR, value)], args);
            let line = assert_usage_error(&run, &format!("{}={value}: ", simd::ENV_VAR));
            assert!(
                line.starts_with("error: LIGHTPROBE_SIMD="),
                "{tool}: {line}"
            );
        }
    }
    let written: Vec<_> = std::fs::read_dir(dir.path()).unwrap().collect();
    assert!(written.is_empty(), "a refused run wrote {written:?}");
}
