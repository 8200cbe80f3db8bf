//! The probe files bundled with the project (`samples/`, `tests/data/`:
//! Radiance HDR and OpenEXR) as the readers see them.

use crate::common::read_probe;
use lightprobe::envmap::Grid;

#[test]
fn the_bundled_probes_read_as_their_readme_says() {
    // What the shared-data reading tests check on the large set, on the
    // files every checkout has: the grid, finite values, non-negative
    // Radiance, EXR radiance with only the small negatives the lossy DWAB
    // originals left (measured: sunset -3.4e-4, studio -3.0e-6; allowed
    // -1e-3), the pmndrs copy's large negatives passed through (measured
    // -1876; tests/data/README.md says "down to -3.9e3", which this file
    // does not reach), the sun's peak (6512, methods::mipmap's
    // measurement), and inputs left untouched.
    let root = crate::common::in_repo("");
    for (file, grid, lowest) in [
        (
            "samples/venice_sunset_1k.hdr",
            Grid::equirect(512),
            0.0..f32::MAX,
        ),
        ("tests/data/sunset.exr", Grid::equirect(512), -1e-3..0.0),
        ("tests/data/studio.exr", Grid::equirect(512), -1e-3..0.0),
        ("tests/data/park.exr", Grid::equirect(256), -2e3..-1.5e3),
    ] {
        let path = root.join(file);
        let before = std::fs::metadata(&path).unwrap().modified().unwrap();
        let map = read_probe(file);
        assert_eq!(map.grid(), grid, "{file}");
        let values = || map.texels().iter().flatten();
        assert!(values().all(|v| v.is_finite()), "{file}");
        let min = values().fold(f32::MAX, |m, &v| m.min(v));
        assert!(lowest.contains(&min), "{file}: min {min}");
        assert_eq!(
            std::fs::metadata(&path).unwrap().modified().unwrap(),
            before
        );
    }
    let peak = read_probe("samples/venice_sunset_1k.hdr")
        .texels()
        .iter()
        .flatten()
        .fold(0.0f32, |m, &v| m.max(v));
    assert!((6000.0..7000.0).contains(&peak), "peak {peak}");
}
