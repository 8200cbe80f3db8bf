//! `cargo bench --bench prefilter [-- --quick] [-- FILTER]`: the accurate
//! method's speed on a real probe, as a Markdown table of seconds and lobe
//! evaluations per second (all inside the lobe's cone, and all looked at).
//!
//! Cases (issue 2): `venice_sunset_1k.hdr` (1024 x 512) -> irradiance at 32
//! and reflection maps at s = 10, 80, 320 for output sizes 128 and 256, cube
//! faces and equirect, bounded (eps = 1e-5) and unbounded; plus the cube ->
//! cube job cmft is quoted for (a 256 cube input, s = 80). `--quick` skips
//! the unbounded runs at size 256, which take minutes.
//!
//! Each case runs once (they take seconds; the machine is shared and noisy,
//! so compare figures within one run).

use lightprobe::envmap::{resample, EnvMap, Grid};
use lightprobe::io::{read_map, ReadOptions};
use lightprobe::prefilter::{prefilter, Bounds, Lobe, Method, NoProgress, Options};
use std::path::Path;
use std::time::Instant;

fn main() {
    let args: Vec<String> = std::env::args()
        .skip(1)
        .filter(|a| a != "--bench")
        .collect();
    let quick = args.iter().any(|a| a == "--quick");
    let filter = args.iter().find(|a| !a.starts_with("--")).cloned();
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("samples/venice_sunset_1k.hdr");
    let input = read_map(&path, &ReadOptions::default()).expect("the bundled sample reads");
    let cube_input = resample(&input, Grid::Cube { size: 256 });
    println!(
        "threads: {}, input: {} (1024 x 512) and its 256 cube\n",
        rayon::current_num_threads(),
        path.file_name().unwrap().to_string_lossy()
    );
    println!(
        "| input | output | lobe | bounds | seconds | in-cone G/s | evaluated G/s | evaluations |"
    );
    println!("|---|---|---|---|---:|---:|---:|---:|");
    let mut cases: Vec<(&str, &EnvMap, Grid, Lobe)> = Vec::new();
    for size in [128, 256] {
        for grid in [Grid::Cube { size }, Grid::equirect(size)] {
            let irradiance_grid = match grid {
                Grid::Cube { .. } => Grid::Cube { size: 32 },
                Grid::Equirect { .. } => Grid::equirect(32),
            };
            if size == 128 {
                cases.push(("equirect 1024", &input, irradiance_grid, Lobe::Irradiance));
            }
            for s in [10.0, 80.0, 320.0] {
                cases.push(("equirect 1024", &input, grid, Lobe::Phong { shininess: s }));
            }
        }
    }
    cases.push((
        "cube 256",
        &cube_input,
        Grid::Cube { size: 256 },
        Lobe::Phong { shininess: 80.0 },
    ));
    for bounds in [Bounds::Tolerance(1e-5), Bounds::Off] {
        for &(name, map, grid, lobe) in &cases {
            let label = format!("{name} {grid:?} {lobe:?} {bounds:?}");
            if filter.as_ref().is_some_and(|f| !label.contains(f.as_str())) {
                continue;
            }
            if quick && bounds == Bounds::Off && grid.side() == 256 {
                continue;
            }
            let options = Options {
                method: Method::Accurate,
                bounds,
                ..Options::default()
            };
            let start = Instant::now();
            let out = prefilter(map, lobe, grid, &options, &NoProgress);
            let seconds = start.elapsed().as_secs_f64();
            let out_name = match grid {
                Grid::Cube { size } => format!("cube {size}"),
                Grid::Equirect { width, height } => format!("equirect {width} x {height}"),
            };
            let lobe_name = match lobe {
                Lobe::Irradiance => "irradiance".to_string(),
                Lobe::Phong { shininess } => format!("s = {shininess}"),
            };
            let bounds_name = match bounds {
                Bounds::Tolerance(eps) => format!("{eps:e}"),
                Bounds::Off => "off".to_string(),
            };
            println!(
                "| {name} | {out_name} | {lobe_name} | {bounds_name} | {seconds:.2} | {:.2} | {:.2} | {:.3e} |",
                out.stats.in_cone as f64 / seconds / 1e9,
                out.stats.evaluated as f64 / seconds / 1e9,
                out.stats.evaluated as f64,
            );
        }
    }
}
