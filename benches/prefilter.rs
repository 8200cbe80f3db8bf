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
//! The SH method (35 bands) then runs the same cases, in a second table
//! with the projection timed on its own and the total of each output
//! size's set from the 1024 x 512 input (irradiance at 32 and the three
//! reflection maps, cube and equirect).
//!
//! Each case runs once (they take seconds; the machine is shared and noisy,
//! so compare figures within one run).
//!
//! Then the mipmap method (issue: MIP-map prefilter) on the same input:
//! the pyramid's build time, each output's lookups on a shared pyramid
//! (irradiance and s = 10, 80, 320 at 128 and 256, cube faces and
//! equirect), and the sets of equirect, cube and all outputs three ways:
//! one pyramid built and shared, that and one pass per output grid for
//! all its lobes (`prefilter_lobes_with_pyramid`), and `prefilter`
//! building a pyramid per output. These take milliseconds, so each is the
//! median of [`MIPMAP_RUNS`] runs. `-- mipmap` runs only them.
//!
//! Last, the reflection mip chains of `--mip-chain` (issue 12), by the
//! accurate and auto methods, through one `Prepared` input as the job
//! does: the default chain from the 1024 x 512 probe (256, 7 levels, gloss
//! scale 10, bias 1), and cmft's README job (its 256 cube in, 8 levels,
//! gloss scale 8, bias 1, its `phongbrdf` exponent s + 1). `-- chain` runs
//! only them.

use lightprobe::envmap::{resample, EnvMap, Grid, Pyramid};
use lightprobe::io::{read_map, ReadOptions};
use lightprobe::pipeline::MipChain;
use lightprobe::prefilter::{
    prefilter, prefilter_lobes_with_pyramid, prefilter_with_pyramid, sh_project, Bounds, Lobe,
    Method, NoProgress, Options, Prepared, DEFAULT_SH_BANDS,
};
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
            let (out_name, lobe_name) = (grid_name(grid), lobe_name(lobe));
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
    sh_cases(&input, &cube_input, &cases, filter.as_deref());
    if filter
        .as_ref()
        .is_none_or(|f| "mipmap".contains(f.as_str()))
    {
        mipmap_cases(&input);
    }
    if filter.as_ref().is_none_or(|f| "chain".contains(f.as_str())) {
        chain_cases(&input, &cube_input);
    }
}

/// The `--mip-chain` ladders, each level filtered at its own size from the
/// full input: total seconds per chain and method, and each level's.
fn chain_cases(input: &EnvMap, cube_input: &EnvMap) {
    println!("\n| chain | method | seconds | CPU seconds | per level (s, seconds, method) |");
    println!("|---|---|---:|---:|---|");
    let jobs: [(&str, &EnvMap, usize, f64, f64, f64); 2] = [
        (
            "default: equirect 1024 -> 256, 7 levels, scale 10, bias 1",
            input,
            7,
            10.0,
            1.0,
            0.0,
        ),
        (
            "cmft README: cube 256 -> 256, 8 levels, scale 8, bias 1, s + 1",
            cube_input,
            8,
            8.0,
            1.0,
            1.0,
        ),
    ];
    // Per level: the work done, printed after the totals.
    let short = ["default", "cmft"];
    let mut work = Vec::new();
    for (name, map, count, scale, bias, plus) in jobs {
        let ladder: Vec<f64> = MipChain::gloss_ladder(count, scale, bias)
            .into_iter()
            .map(|s| s + plus)
            .collect();
        for method in [Method::Accurate, Method::Auto] {
            let options = Options {
                method,
                ..Options::default()
            };
            let (start, cpu_start) = (Instant::now(), cpu_seconds());
            let prepared = Prepared::new(map, &options);
            let mut levels = Vec::new();
            for (m, &s) in ladder.iter().enumerate() {
                let grid = Grid::Cube {
                    size: (256usize >> m).max(1),
                };
                let t = Instant::now();
                let out = prepared.filter(Lobe::Phong { shininess: s }, grid, &NoProgress);
                let seconds = t.elapsed().as_secs_f64();
                levels.push(format!("{s:.0}: {seconds:.3} {}", out.method.name()));
                work.push(format!(
                    "| {} | {} | {m} | {s:.1} | {} | {seconds:.3} | {:.3e} | {:.3e} | {:.2} |",
                    short[usize::from(plus != 0.0)],
                    method.name(),
                    out.method.name(),
                    out.stats.in_cone as f64,
                    out.stats.evaluated as f64,
                    out.stats.in_cone as f64 / seconds / 1e9,
                ));
            }
            println!(
                "| {name} | {} | {:.2} | {:.2} | {} |",
                method.name(),
                start.elapsed().as_secs_f64(),
                cpu_seconds() - cpu_start,
                levels.join(", ")
            );
        }
    }
    println!(
        "\n| chain | method | level | s | ran | seconds | in-cone | evaluated | in-cone G/s |"
    );
    println!("|---|---|---:|---:|---|---:|---:|---:|---:|");
    for line in work {
        println!("{line}");
    }
}

/// User and system time of this process so far, from `/proc/self/stat`
/// (0 where that is missing): on a shared machine the wall time of a case
/// grows with the other work, its CPU time much less.
fn cpu_seconds() -> f64 {
    let Ok(stat) = std::fs::read_to_string("/proc/self/stat") else {
        return 0.0;
    };
    // Fields after the parenthesised command name; utime and stime are the
    // 14th and 15th fields of the whole line, in clock ticks of 1/100 s.
    let rest = stat.rsplit_once(')').map_or("", |(_, r)| r);
    let fields: Vec<&str> = rest.split_whitespace().collect();
    let ticks = |i: usize| fields.get(i).and_then(|f| f.parse::<f64>().ok());
    match (ticks(11), ticks(12)) {
        (Some(user), Some(system)) => (user + system) / 100.0,
        _ => 0.0,
    }
}

/// The SH method on the cases from the equirect input: a table of seconds
/// per output, the projection alone, and the sum per output size.
fn sh_cases(
    input: &EnvMap,
    cube_input: &EnvMap,
    cases: &[(&str, &EnvMap, Grid, Lobe)],
    filter: Option<&str>,
) {
    let bands = DEFAULT_SH_BANDS;
    println!(
        "\nSH, {bands} bands. Projection alone (best of 3; every output below projects again):"
    );
    for (name, map) in [("equirect 1024 x 512", input), ("cube 256", cube_input)] {
        let best = (0..3)
            .map(|_| {
                let start = Instant::now();
                let projection = sh_project(map, bands);
                assert_eq!(projection.coefficients.len(), bands * bands);
                start.elapsed().as_secs_f64()
            })
            .fold(f64::INFINITY, f64::min);
        println!(
            "- {name}: {best:.3} s, {:.2} G texels x B^2 / s",
            (map.grid().len() * bands * bands) as f64 / best / 1e9
        );
    }
    println!();
    println!("| input | output | lobe | seconds | output texels x B^2 / s (G) |");
    println!("|---|---|---|---:|---:|");
    let options = Options {
        method: Method::Sh,
        ..Options::default()
    };
    let mut totals: Vec<(usize, f64)> = Vec::new();
    for &(name, map, grid, lobe) in cases {
        let label = format!("sh {name} {grid:?} {lobe:?}");
        if filter.is_some_and(|f| !label.contains(f)) {
            continue;
        }
        let start = Instant::now();
        let out = prefilter(map, lobe, grid, &options, &NoProgress);
        let seconds = start.elapsed().as_secs_f64();
        assert_eq!(out.map.grid(), grid);
        let (out_name, lobe_name) = (grid_name(grid), lobe_name(lobe));
        println!(
            "| {name} | {out_name} | {lobe_name} | {seconds:.3} | {:.2} |",
            (grid.len() * bands * bands) as f64 / seconds / 1e9
        );
        // Irradiance (at 32) belongs to both sizes' sets; the cube input's
        // case to none.
        let sizes: Vec<usize> = match lobe {
            _ if !std::ptr::eq(map, input) => vec![],
            Lobe::Irradiance => vec![128, 256],
            Lobe::Phong { .. } | Lobe::Ggx { .. } => vec![grid.side()],
        };
        for size in sizes {
            match totals.iter_mut().find(|(s, _)| *s == size) {
                Some((_, t)) => *t += seconds,
                None => totals.push((size, seconds)),
            }
        }
    }
    for (size, seconds) in totals {
        println!("\nSH set at size {size} (irradiance at 32, s = 10, 80, 320 as cube and equirect): {seconds:.2} s");
    }
}

/// Runs of each mipmap case; the table shows their median.
const MIPMAP_RUNS: usize = 11;

/// Median seconds of [`MIPMAP_RUNS`] runs of `f`.
fn median_seconds(mut f: impl FnMut()) -> f64 {
    let mut times: Vec<f64> = (0..MIPMAP_RUNS)
        .map(|_| {
            let start = Instant::now();
            f();
            start.elapsed().as_secs_f64()
        })
        .collect();
    times.sort_by(f64::total_cmp);
    times[MIPMAP_RUNS / 2]
}

fn mipmap_cases(input: &EnvMap) {
    let mut outputs: Vec<(Grid, Lobe)> = Vec::new();
    for size in [128, 256] {
        for grid in [Grid::equirect(size), Grid::Cube { size }] {
            outputs.push((grid, Lobe::Irradiance));
            for s in [10.0, 80.0, 320.0] {
                outputs.push((grid, Lobe::Phong { shininess: s }));
            }
        }
    }
    println!("\nmipmap, input equirect 1024 x 512, median of {MIPMAP_RUNS} runs\n");
    println!("| case | ms | output texels / s |");
    println!("|---|---:|---:|");
    let build = median_seconds(|| {
        std::hint::black_box(Pyramid::new(input));
    });
    println!("| pyramid build | {:.2} | |", build * 1e3);
    let pyramid = Pyramid::new(input);
    for &(grid, lobe) in &outputs {
        let seconds = median_seconds(|| {
            std::hint::black_box(prefilter_with_pyramid(&pyramid, lobe, grid, &NoProgress));
        });
        println!(
            "| {} {} | {:.2} | {:.3e} |",
            grid_name(grid),
            lobe_name(lobe),
            seconds * 1e3,
            grid.len() as f64 / seconds
        );
    }
    let options = Options {
        method: Method::Mipmap,
        ..Options::default()
    };
    let is_cube = |grid: Grid| matches!(grid, Grid::Cube { .. });
    for (set, keep) in [
        (
            "equirect",
            &(|g: Grid| !is_cube(g)) as &dyn Fn(Grid) -> bool,
        ),
        ("cube", &|g: Grid| is_cube(g)),
        ("all", &|_: Grid| true),
    ] {
        let set_outputs: Vec<(Grid, Lobe)> =
            outputs.iter().copied().filter(|&(g, _)| keep(g)).collect();
        let shared = median_seconds(|| {
            let pyramid = Pyramid::new(input);
            for &(grid, lobe) in &set_outputs {
                std::hint::black_box(prefilter_with_pyramid(&pyramid, lobe, grid, &NoProgress));
            }
        });
        let batched = median_seconds(|| {
            let pyramid = Pyramid::new(input);
            for grid in [
                Grid::equirect(128),
                Grid::Cube { size: 128 },
                Grid::equirect(256),
                Grid::Cube { size: 256 },
            ] {
                let lobes: Vec<Lobe> = set_outputs
                    .iter()
                    .filter(|&&(g, _)| g == grid)
                    .map(|&(_, lobe)| lobe)
                    .collect();
                if !lobes.is_empty() {
                    std::hint::black_box(prefilter_lobes_with_pyramid(
                        &pyramid,
                        &lobes,
                        grid,
                        &NoProgress,
                    ));
                }
            }
        });
        let each = median_seconds(|| {
            for &(grid, lobe) in &set_outputs {
                std::hint::black_box(prefilter(input, lobe, grid, &options, &NoProgress));
            }
        });
        let n = set_outputs.len();
        println!(
            "| {set} {n} outputs, one pyramid built and shared | {:.2} | |",
            shared * 1e3
        );
        println!(
            "| {set} {n} outputs, one pyramid, one pass per grid for its lobes | {:.2} | |",
            batched * 1e3
        );
        println!(
            "| {set} {n} outputs, `prefilter` (a pyramid per output) | {:.2} | |",
            each * 1e3
        );
    }
}

fn grid_name(grid: Grid) -> String {
    match grid {
        Grid::Cube { size } => format!("cube {size}"),
        Grid::Equirect { width, height } => format!("equirect {width} x {height}"),
    }
}

fn lobe_name(lobe: Lobe) -> String {
    match lobe {
        Lobe::Irradiance => "irradiance".to_string(),
        Lobe::Phong { shininess } => format!("s = {shininess}"),
        Lobe::Ggx { roughness } => format!("ggx r = {roughness}"),
    }
}
