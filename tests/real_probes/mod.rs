//! The accurate method on real probes bundled with the project, and the
//! bundled probes as the readers see them.

use crate::common::{rel_rmse, sphere_texels, Twin};
use lightprobe::envmap::{EnvMap, Grid};
use lightprobe::io::{read_map, ReadOptions};
use lightprobe::prefilter::{prefilter, Lobe, NoProgress, Options};
use rayon::prelude::*;
use std::path::Path;

fn read(relative: &str) -> EnvMap {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join(relative);
    read_map(&path, &ReadOptions::default()).expect("bundled probe reads")
}

/// The twin's map of `input` filtered with `lobe` onto `grid`, with the
/// default bounds (eps = 1e-5), every output texel.
fn twin_map(twin: &Twin, lobe: Lobe, grid: Grid) -> EnvMap {
    let texels = sphere_texels(grid)
        .par_iter()
        .map(|&(r, _)| {
            twin.value(lobe.exponent(), Some(1e-5), r)
                .rgb
                .map(|v| v as f32)
        })
        .collect();
    EnvMap::new(grid, texels).expect("one value per texel")
}

#[test]
fn the_hdr_and_exr_sunsets_prefilter_alike() {
    // The same scene in two formats (tests/data/README.md). The EXR's maker
    // decoded RGBE without Radiance's + 0.5, about 0.46 % low (measured in
    // io's tests), and stored half floats: prefiltered maps agree to about
    // that, and an upside-down map does not. One side is the library's
    // prefilter of the HDR file, the other the f64 twin (tests/common, its
    // own geometry) of the EXR file, so that a prefilter bug cannot cancel
    // out (both sides through the library's accurate path, a kernel that
    // dropped the rows' solid angles passed). Measured: 0.48 % for
    // irradiance, 0.50 % at s = 10, 0.61 % at s = 80; allowed 0.8 %.
    let hdr = read("samples/venice_sunset_1k.hdr");
    let exr = read("tests/data/sunset.exr");
    let twin = Twin::new(&exr);
    let options = Options::default();
    for (lobe, grid) in [
        (Lobe::Irradiance, Grid::equirect(8)),
        (Lobe::Phong { shininess: 10.0 }, Grid::Cube { size: 4 }),
        (Lobe::Phong { shininess: 80.0 }, Grid::equirect(8)),
    ] {
        let a = prefilter(&hdr, lobe, grid, &options, &NoProgress).map;
        let b = twin_map(&twin, lobe, grid);
        let err = rel_rmse(&a, &b);
        eprintln!("{lobe:?}: hdr (prefilter) vs exr (twin) relative RMSE {err:.2e}");
        assert!(err < 0.008, "{lobe:?}: relative RMSE {err}");
        // The same map mirrored top to bottom is far off: the test can fail.
        let mirrored = EnvMap::from_fn(grid, |d| a.sample(glam::DVec3::new(d.x, -d.y, d.z)));
        assert!(rel_rmse(&mirrored, &b) > 10.0 * err, "{lobe:?}");
    }
}

#[test]
fn the_bundled_probes_read_as_their_readme_says() {
    // What the shared-data reading tests check on the large set, on the
    // files every checkout has: the grid, finite values, non-negative
    // Radiance, EXR radiance with only the small negatives the lossy DWAB
    // originals left (measured: sunset -3.4e-4, studio -3.0e-6; allowed
    // -1e-3), the pmndrs copy's large negatives passed through (measured
    // -1876; tests/data/README.md says "down to -3.9e3", which this file
    // does not reach), the sun's peak (6512, mipmap_method's
    // measurement), and inputs left untouched.
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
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
        let map = read(file);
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
    let peak = read("samples/venice_sunset_1k.hdr")
        .texels()
        .iter()
        .flatten()
        .fold(0.0f32, |m, &v| m.max(v));
    assert!((6000.0..7000.0).contains(&peak), "peak {peak}");
}
