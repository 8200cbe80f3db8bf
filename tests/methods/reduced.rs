//! The reduced method: the level it filters from and the error it measured
//! against accurate on a check lattice, recorded in the manifest and held
//! within the target (the plan that picks it under auto is in
//! `auto.rs`).

use crate::common::{prefilter, stderr};
use lightprobe::io::Manifest;

#[test]
fn reduced_records_its_level_and_what_it_measured() {
    let tmp = crate::common::tempdir();
    let out = tmp.path().join("out");
    let sample = crate::common::in_repo("samples/venice_sunset_1k.hdr");
    let run = prefilter(&[
        sample.to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
        "--method",
        "reduced",
        "--shininess",
        "100",
        "--no-irradiance",
        "--size",
        "64",
        "-q",
    ]);
    assert!(run.status.success(), "{}", stderr(&run));
    let manifest = Manifest::read(&out.join("manifest.json")).unwrap();
    assert_eq!(manifest.method, "reduced");
    let output = &manifest.outputs[0];
    assert_eq!(output.method, "reduced", "{:?}", output.why);
    let reduced = output.reduced.as_ref().expect("the level and the check");
    // s = 100: a check lattice of ceil((pi / 2) 10) = 16 a side; the
    // 1024 x 512 input's level j has 512 >> j rows.
    assert_eq!(reduced.check_size, 16);
    let level = reduced.level;
    assert!(level >= 1);
    assert_eq!(reduced.input_side, 512 >> level);
    let measured = reduced.measured_error;
    assert!(measured > 0.0 && measured <= 0.01, "{measured}");
    let why = output.why.as_deref().unwrap();
    assert!(
        why.starts_with(&format!("reduced: level {level} ")),
        "{why}"
    );
}
