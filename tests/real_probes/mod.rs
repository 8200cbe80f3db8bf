//! The accurate method on real probes bundled with the project.

use crate::common::rel_rmse;
use lightprobe::envmap::{EnvMap, Grid};
use lightprobe::io::{read_map, ReadOptions};
use lightprobe::prefilter::{prefilter, Lobe, NoProgress, Options};
use std::path::Path;

fn read(relative: &str) -> EnvMap {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join(relative);
    read_map(&path, &ReadOptions::default()).expect("bundled probe reads")
}

#[test]
fn the_hdr_and_exr_sunsets_prefilter_alike() {
    // The same scene in two formats (tests/data/README.md). The EXR's maker
    // decoded RGBE without Radiance's + 0.5, about 0.46 % low (measured in
    // io's tests), and stored half floats: prefiltered maps agree to about
    // that, and an upside-down map does not.
    let hdr = read("samples/venice_sunset_1k.hdr");
    let exr = read("tests/data/sunset.exr");
    let options = Options::default();
    for (lobe, grid) in [
        (Lobe::Irradiance, Grid::equirect(16)),
        (Lobe::Phong { shininess: 10.0 }, Grid::Cube { size: 8 }),
        (Lobe::Phong { shininess: 80.0 }, Grid::equirect(16)),
    ] {
        let a = prefilter(&hdr, lobe, grid, &options, &NoProgress).map;
        let b = prefilter(&exr, lobe, grid, &options, &NoProgress).map;
        let err = rel_rmse(&a, &b);
        eprintln!("{lobe:?}: hdr vs exr relative RMSE {err:.2e}");
        assert!(err < 0.01, "{lobe:?}: relative RMSE {err}");
        // The same map mirrored top to bottom is far off: the test can fail.
        let mirrored = EnvMap::from_fn(grid, |d| a.sample(glam::DVec3::new(d.x, -d.y, d.z)));
        assert!(rel_rmse(&mirrored, &b) > 10.0 * err, "{lobe:?}");
    }
}
