use lightprobe::envmap::{EnvMap, Grid};
use lightprobe::prefilter::*;
use std::time::Instant;
fn main() {
    let args: Vec<String> = std::env::args().collect();
    let input = EnvMap::from_fn(Grid::equirect(512), |d| {
        [(1.0 + d.x) as f32, (d.y * d.y) as f32, (2.0 + d.z) as f32]
    });
    let inp = if args[1] == "cube" {
        lightprobe::envmap::resample(&input, Grid::Cube { size: 256 })
    } else {
        input
    };
    let grid = if args[2] == "cube" {
        Grid::Cube { size: 64 }
    } else {
        Grid::equirect(64)
    };
    let s: f64 = args[3].parse().unwrap();
    let t = Instant::now();
    let f = prefilter(
        &inp,
        Lobe::Phong { shininess: s },
        grid,
        &Options::default(),
        &NoProgress,
    );
    let dt = t.elapsed().as_secs_f64();
    println!(
        "{} s={s} {grid:?}: {dt:.3}s eval {:.3}G in_cone {:.3}G",
        args[1],
        f.stats.evaluated as f64 / 1e9,
        f.stats.in_cone as f64 / 1e9
    );
}
