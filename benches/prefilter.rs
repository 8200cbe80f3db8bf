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
//! so compare figures within one run). The header names the instruction-set
//! level the kernels ran at; `LIGHTPROBE_SIMD=portable` (or `avx2`,
//! `avx512`) forces one, e.g. to price the portable path: every level
//! writes the same bytes, only the time differs.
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
//! Last, the reflection mip chains of `--mip-chain` (issues 12 and 13), by
//! the accurate and auto methods, through one `Prepared` input as the job
//! does: the default chain from the 1024 x 512 probe (256, 7 levels, gloss
//! scale 10, bias 1), cmft's README job (its 256 cube in, 8 levels, gloss
//! scale 8, bias 1, its `phongbrdf` exponent s + 1), and the GGX chain from
//! the probe (256, 7 levels, roughness m / 6, level 0 the input resampled).
//! Each level's wall and CPU seconds (the threads' run time from
//! `/proc/self/task/*/schedstat`, steadier than wall time on a shared
//! machine). `-- chain` runs only them (and skips the SH tables); `--
//! "chain cmft accurate"` and the like one chain and method.
//!
//! Then BC6H (`--encode bc6h`, issue 26): the GGX chain above (256, 7
//! levels, by auto) encoded into a KTX2 file at each `--bc6h-quality`,
//! wall and CPU seconds of the encode (the target: under 1 CPU second at
//! normal), and each level's relative RMSE against float32 once read
//! back (pooled RGB, f64). `-- bc6h` runs only them.

use lightprobe::envmap::{resample, EnvMap, Grid, Pyramid};
use lightprobe::io::{read_levels, read_map, write_levels, Bc6hQuality, ReadOptions, TexelFormat};
use lightprobe::pipeline::{MipChain, RoughnessLadder};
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
        "threads: {}, simd: {}, input: {} (1024 x 512) and its 256 cube\n",
        rayon::current_num_threads(),
        lightprobe::simd::level().name(),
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
    // The chains and the mipmap cases alone skip the SH tables (whose
    // projections run whatever the filter).
    if filter
        .as_ref()
        .is_none_or(|f| !f.contains("chain") && !"mipmap".contains(f.as_str()))
    {
        sh_cases(&input, &cube_input, &cases, filter.as_deref());
    }
    if filter
        .as_ref()
        .is_none_or(|f| "mipmap".contains(f.as_str()))
    {
        mipmap_cases(&input);
    }
    if filter.as_ref().is_none_or(|f| f.contains("chain")) {
        chain_cases(&input, &cube_input, filter.as_deref());
    }
    if filter.as_ref().is_none_or(|f| f.contains("bc6h")) {
        bc6h_cases(&input);
    }
}

/// The default GGX chain (256, 7 levels, roughness m / 6, by auto) in
/// BC6H at each quality: the encode's seconds and CPU seconds, and each
/// level's relative RMSE once decoded, against float32.
fn bc6h_cases(input: &EnvMap) {
    let options = Options {
        method: Method::Auto,
        ..Options::default()
    };
    let prepared = Prepared::new(input, &options);
    let levels: Vec<(Lobe, Grid)> = RoughnessLadder::Linear
        .levels(7)
        .into_iter()
        .enumerate()
        .map(|(m, roughness)| (Lobe::Ggx { roughness }, Grid::Cube { size: 256 >> m }))
        .collect();
    prepared.plan(&levels);
    let chain: Vec<EnvMap> = levels
        .iter()
        .map(|&(lobe, grid)| {
            if lobe.is_delta() {
                resample(input, grid)
            } else {
                prepared.filter(lobe, grid, &NoProgress).map
            }
        })
        .collect();
    let dir = std::env::temp_dir().join(format!("lightprobe_bench_bc6h_{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("a temporary folder");
    println!("\n| BC6H of the GGX chain (256, 7 levels) | seconds | CPU seconds | relative RMSE per level, 0 to 6 |");
    println!("|---|---:|---:|---|");
    for quality in Bc6hQuality::ALL {
        let path = dir.join(format!("{}.ktx2", quality.name()));
        let (start, cpu_start) = (Instant::now(), cpu_seconds());
        write_levels(&chain, &path, TexelFormat::Bc6h(quality), &[]).expect("the chain writes");
        let (seconds, cpu) = (start.elapsed().as_secs_f64(), cpu_seconds() - cpu_start);
        let back = read_levels(&path, &ReadOptions::default()).expect("the chain reads");
        let errors: Vec<String> = chain
            .iter()
            .zip(&back)
            .map(|(a, b)| {
                let (mut err, mut sum) = (0.0f64, 0.0f64);
                for (x, y) in a.texels().iter().zip(b.texels()) {
                    for c in 0..3 {
                        err += (x[c] as f64 - y[c] as f64).powi(2);
                        sum += (x[c] as f64).powi(2);
                    }
                }
                format!("{:.3} %", 100.0 * (err / sum).sqrt())
            })
            .collect();
        println!(
            "| {} | {seconds:.3} | {cpu:.3} | {} |",
            quality.name(),
            errors.join(", ")
        );
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// One `--mip-chain` job: its name, short name, input and one lobe per
/// level (level `m` at side `256 >> m`).
struct Chain<'a> {
    name: &'static str,
    short: &'static str,
    input: &'a EnvMap,
    lobes: Vec<Lobe>,
}

/// The `--mip-chain` ladders, each level filtered at its own size from the
/// full input: total seconds per chain and method, and each level's. With
/// a filter other than `chain`, only the chains and methods whose label
/// (`chain SHORT METHOD`, e.g. `chain cmft accurate`) contains it.
fn chain_cases(input: &EnvMap, cube_input: &EnvMap, filter: Option<&str>) {
    let phong = |count: usize, scale: f64, bias: f64, plus: f64| -> Vec<Lobe> {
        MipChain::gloss_ladder(count, scale, bias)
            .into_iter()
            .map(|s| Lobe::Phong {
                shininess: s + plus,
            })
            .collect()
    };
    let chains = [
        Chain {
            name: "default: equirect 1024 -> 256, 7 levels, scale 10, bias 1",
            short: "default",
            input,
            lobes: phong(7, 10.0, 1.0, 0.0),
        },
        Chain {
            name: "cmft README: cube 256 -> 256, 8 levels, scale 8, bias 1, s + 1",
            short: "cmft",
            input: cube_input,
            lobes: phong(8, 8.0, 1.0, 1.0),
        },
        Chain {
            name: "GGX: equirect 1024 -> 256, 7 levels, roughness m / 6",
            short: "ggx",
            input,
            lobes: RoughnessLadder::Linear
                .levels(7)
                .into_iter()
                .map(|roughness| Lobe::Ggx { roughness })
                .collect(),
        },
    ];
    let everything = filter.is_none_or(|f| "chain".contains(f));
    println!("\n| chain | method | seconds | CPU seconds | per level (lobe, seconds, method) |");
    println!("|---|---|---:|---:|---|");
    // Per level: the work done, printed after the totals.
    let mut work = Vec::new();
    for chain in &chains {
        for method in [Method::Accurate, Method::Reduced, Method::Auto] {
            let label = format!("chain {} {}", chain.short, method.name());
            if !everything && filter.is_some_and(|f| !label.contains(f)) {
                continue;
            }
            let options = Options {
                method,
                ..Options::default()
            };
            let (start, cpu_start) = (Instant::now(), cpu_seconds());
            let prepared = Prepared::new(chain.input, &options);
            // Auto plans the levels together (one shared SH projection), as
            // the job does; the other methods ignore the plan.
            let planned: Vec<(Lobe, Grid)> = chain
                .lobes
                .iter()
                .enumerate()
                .map(|(m, &lobe)| {
                    let size = (256usize >> m).max(1);
                    (lobe, Grid::Cube { size })
                })
                .collect();
            prepared.plan(&planned);
            let mut levels = Vec::new();
            for (m, &lobe) in chain.lobes.iter().enumerate() {
                let grid = Grid::Cube {
                    size: (256usize >> m).max(1),
                };
                let (t, cpu) = (Instant::now(), cpu_seconds());
                let out = prepared.filter(lobe, grid, &NoProgress);
                let (seconds, cpu) = (t.elapsed().as_secs_f64(), cpu_seconds() - cpu);
                let lobe = match lobe {
                    Lobe::Phong { shininess } => format!("s = {shininess:.1}"),
                    Lobe::Ggx { roughness } => format!("r = {roughness:.3}"),
                    Lobe::Irradiance => "irradiance".to_string(),
                };
                levels.push(format!("{lobe}: {seconds:.3} {}", out.method.name()));
                work.push(format!(
                    "| {} | {} | {m} | {lobe} | {} | {seconds:.3} | {cpu:.3} | {:.3e} | {:.3e} | {:.2} |",
                    chain.short,
                    method.name(),
                    out.method.name(),
                    out.stats.in_cone as f64,
                    out.stats.evaluated as f64,
                    out.stats.evaluated as f64 / cpu.max(1e-9) / 1e9,
                ));
            }
            println!(
                "| {} | {} | {:.2} | {:.2} | {} |",
                chain.name,
                method.name(),
                start.elapsed().as_secs_f64(),
                cpu_seconds() - cpu_start,
                levels.join(", ")
            );
        }
    }
    println!(
        "\n| chain | method | level | lobe | ran | seconds | CPU seconds | in-cone | evaluated | evaluated G/s per CPU s |"
    );
    println!("|---|---|---:|---|---|---:|---:|---:|---:|---:|");
    for line in work {
        println!("{line}");
    }
}

/// CPU time of this process's threads so far, from the nanosecond run
/// times of `/proc/self/task/*/schedstat` (0 where that is missing): on a
/// shared machine the wall time of a case grows with the other work, its
/// CPU time much less.
fn cpu_seconds() -> f64 {
    let Ok(tasks) = std::fs::read_dir("/proc/self/task") else {
        return 0.0;
    };
    tasks
        .flatten()
        .filter_map(|task| std::fs::read_to_string(task.path().join("schedstat")).ok())
        .filter_map(|stat| stat.split_whitespace().next()?.parse::<f64>().ok())
        .sum::<f64>()
        * 1e-9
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
