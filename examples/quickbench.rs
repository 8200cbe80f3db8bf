use lightprobe::envmap::{EnvMap, Grid};
use lightprobe::prefilter::*;
use std::time::Instant;
fn main() {
    let input = EnvMap::from_fn(Grid::equirect(512), |d| {
        [(1.0 + d.x) as f32, (d.y * d.y) as f32, (2.0 + d.z) as f32]
    });
    let cube_in = lightprobe::envmap::resample(&input, Grid::Cube { size: 256 });
    for (name, inp) in [("eq1024", &input), ("cube256", &cube_in)] {
        for s in [80.0] {
            for grid in [Grid::Cube { size: 64 }, Grid::equirect(64)] {
                let t = Instant::now();
                let f = prefilter(
                    inp,
                    Lobe::Phong { shininess: s },
                    grid,
                    &Options::default(),
                    &NoProgress,
                );
                let dt = t.elapsed().as_secs_f64();
                println!("{name} s={s} {grid:?}: {dt:.3}s eval {:.3}G in_cone {:.3}G -> {:.2} G/s in-cone, {:.2} G/s eval", f.stats.evaluated as f64/1e9, f.stats.in_cone as f64/1e9, f.stats.in_cone as f64/1e9/dt, f.stats.evaluated as f64/1e9/dt);
            }
        }
    }
}
