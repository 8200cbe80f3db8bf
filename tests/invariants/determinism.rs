//! Same inputs and flags, same output bytes, whatever the thread count
//! (CONVENTIONS section 8): every prefilter method, layout, format and
//! container through the binary and through the library, and render.

use crate::common::scene::{write_env, write_png};
use crate::common::{
    accurate, files_in, hdr_map, prefilter, render, s as path, small_probe, stderr,
};
use crate::methods::mipmap::{mipmap, phong};
use crate::methods::sh::sh;
use glam::DVec3;
use lightprobe::envmap::{EnvMap, Grid};
use lightprobe::io::Manifest;
use lightprobe::prefilter::{Bounds, Lobe, ShWindow};
use std::path::Path;

/// Every file `prefilter` wrote into `dir` but the manifest (whose
/// `seconds` are timings), by name, with its bytes.
fn written_files(dir: &Path) -> Vec<(String, Vec<u8>)> {
    files_in(dir)
        .into_iter()
        .filter(|name| name != "manifest.json")
        .map(|name| {
            let bytes = std::fs::read(dir.join(&name)).unwrap();
            (name, bytes)
        })
        .collect()
}

#[test]
fn output_bytes_do_not_depend_on_the_thread_count() {
    // CONVENTIONS section 8: same inputs and flags, same output bytes,
    // whatever the thread count. Every method, every output layout and
    // every format, run with 1 and with 2 threads, must write the same
    // files, byte for byte (irradiance and two reflection maps, one of a
    // fractional shininess; auto picks per output, so its run mixes
    // methods). 36 pairs of runs on a 64 x 32 probe at size 8 (22 s on two
    // cores loaded by other builds).
    let tmp = crate::common::tempdir();
    let input = small_probe(tmp.path());
    let mut runs = 0;
    for method in ["accurate", "sh", "mipmap", "auto"] {
        for layout in ["equirect", "cross", "faces"] {
            for format in [
                &["--format", "exr"][..],
                &["--format", "exr", "--half"],
                &["--format", "hdr"],
            ] {
                let mut written = Vec::new();
                for threads in ["1", "2"] {
                    let out = tmp
                        .path()
                        .join(format!("{method}-{layout}-{}-{threads}", format.len()));
                    let mut args = vec![
                        input.to_str().unwrap(),
                        "-o",
                        out.to_str().unwrap(),
                        "--method",
                        method,
                        "--layout",
                        layout,
                        "--shininess",
                        "80,2.5",
                        "--size",
                        "8",
                        "--sh-bands",
                        "12",
                        "--threads",
                        threads,
                        "-q",
                    ];
                    args.extend_from_slice(format);
                    let run = prefilter(&args);
                    assert!(run.status.success(), "{args:?}: {}", stderr(&run));
                    written.push(written_files(&out));
                    runs += 1;
                    if method == "auto" {
                        let manifest = Manifest::read(&out.join("manifest.json")).unwrap();
                        let mut used: Vec<String> = manifest
                            .outputs
                            .iter()
                            .map(|o| o.method.to_string())
                            .collect();
                        used.sort();
                        used.dedup();
                        assert!(used.len() > 1, "auto used only {used:?}");
                    }
                }
                let what = format!("--method {method} --layout {layout} {format:?}");
                let names = |w: &[(String, Vec<u8>)]| -> Vec<String> {
                    w.iter().map(|(n, _)| n.clone()).collect()
                };
                assert_eq!(names(&written[0]), names(&written[1]), "{what}: file names");
                // Three maps; six files each as faces.
                let per_map = if layout == "faces" { 6 } else { 1 };
                assert_eq!(
                    written[0].len(),
                    3 * per_map,
                    "{what}: {:?}",
                    names(&written[0])
                );
                for ((name, one), (_, two)) in written[0].iter().zip(&written[1]) {
                    assert!(one == two, "{what}: {name} differs between 1 and 2 threads");
                }
            }
        }
    }
    assert_eq!(runs, 72);
}

#[test]
fn container_and_strip_bytes_do_not_depend_on_the_thread_count() {
    // The same rule for the layouts and containers of issue 12: the
    // vertical cross and both strips, KTX2 (float, half, RGB9E5, a mip
    // chain) and DDS (float, half), every method, 1 and 2 threads.
    let tmp = crate::common::tempdir();
    let input = small_probe(tmp.path());
    let cases: [&[&str]; 9] = [
        &["--layout", "vcross"],
        &["--layout", "hstrip"],
        &["--layout", "vstrip"],
        &["--format", "ktx2"],
        &["--format", "ktx2", "--half"],
        &["--format", "ktx2", "--rgb9e5"],
        &["--format", "ktx2", "--mip-chain", "--mip-count", "3"],
        &["--format", "dds"],
        &["--format", "dds", "--half"],
    ];
    for method in ["accurate", "sh", "mipmap", "auto"] {
        for (k, extra) in cases.iter().enumerate() {
            let mut written = Vec::new();
            for threads in ["1", "2"] {
                let out = tmp.path().join(format!("{method}-{k}-{threads}"));
                let mut args = vec![
                    input.to_str().unwrap(),
                    "-o",
                    out.to_str().unwrap(),
                    "--method",
                    method,
                    "--size",
                    "8",
                    "--sh-bands",
                    "12",
                    "--threads",
                    threads,
                    "-q",
                ];
                args.extend_from_slice(extra);
                if !extra.contains(&"--mip-chain") {
                    args.extend_from_slice(&["--shininess", "80,2.5"]);
                }
                let run = prefilter(&args);
                assert!(run.status.success(), "{args:?}: {}", stderr(&run));
                written.push(written_files(&out));
            }
            assert_eq!(written[0].len(), if k == 6 { 2 } else { 3 }, "{extra:?}");
            for ((name, one), (_, two)) in written[0].iter().zip(&written[1]) {
                assert!(
                    one == two,
                    "--method {method} {extra:?}: {name} differs between 1 and 2 threads"
                );
            }
        }
    }
}

#[test]
fn accurate_bits_do_not_depend_on_the_thread_count() {
    // CONVENTIONS section 7 and HOUSE_STYLE practice 7: each output texel
    // is one fixed sequence of sums, so 1 and 2 threads (and the global
    // pool) give identical bits.
    let run = |threads: Option<usize>, input: &EnvMap, lobe: Lobe, grid: Grid, bounds: Bounds| {
        let filter = || accurate(input, lobe, grid, bounds);
        let map = match threads {
            Some(n) => rayon::ThreadPoolBuilder::new()
                .num_threads(n)
                .build()
                .expect("a thread pool")
                .install(filter),
            None => filter(),
        };
        map.texels()
            .iter()
            .flatten()
            .map(|v| v.to_bits())
            .collect::<Vec<u32>>()
    };
    for input in [
        hdr_map(Grid::equirect(32), 31, 4, 1e4),
        hdr_map(Grid::Cube { size: 16 }, 32, 4, 1e4),
    ] {
        for grid in [Grid::Cube { size: 8 }, Grid::equirect(16)] {
            for (lobe, bounds) in [
                (Lobe::Phong { shininess: 80.0 }, Bounds::Tolerance(1e-5)),
                (Lobe::Irradiance, Bounds::Tolerance(1e-5)),
                (Lobe::Irradiance, Bounds::Off),
            ] {
                let one = run(Some(1), &input, lobe, grid, bounds);
                let what = format!("{:?} -> {grid:?}, {lobe:?}, {bounds:?}", input.grid());
                assert_eq!(one, run(Some(2), &input, lobe, grid, bounds), "{what}");
                assert_eq!(one, run(None, &input, lobe, grid, bounds), "{what}");
            }
        }
    }
}

#[test]
fn mipmap_bits_do_not_depend_on_the_thread_count() {
    let bits = |threads: usize, input: &EnvMap, lobe: Lobe, grid: Grid| -> Vec<u32> {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .expect("a thread pool")
            .install(|| mipmap(input, lobe, grid))
            .texels()
            .iter()
            .flatten()
            .map(|v| v.to_bits())
            .collect()
    };
    for input in [
        hdr_map(Grid::equirect(32), 31, 4, 1e4),
        hdr_map(Grid::Cube { size: 16 }, 32, 4, 1e4),
    ] {
        for grid in [Grid::Cube { size: 8 }, Grid::equirect(16)] {
            for lobe in [Lobe::Irradiance, phong(10.0), phong(80.0)] {
                let what = format!("{:?} -> {grid:?}, {lobe:?}", input.grid());
                assert_eq!(
                    bits(1, &input, lobe, grid),
                    bits(3, &input, lobe, grid),
                    "{what}"
                );
            }
        }
    }
}

#[test]
fn sh_bits_do_not_depend_on_the_thread_count() {
    let inputs = [
        hdr_map(Grid::equirect(32), 3, 4, 1e3),
        hdr_map(Grid::Cube { size: 12 }, 4, 4, 1e3),
    ];
    let run = |threads: usize, input: &EnvMap, grid: Grid| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| {
                sh(
                    input,
                    Lobe::Phong { shininess: 320.0 },
                    grid,
                    20,
                    ShWindow::Hann,
                )
            })
    };
    for input in &inputs {
        for grid in [Grid::equirect(16), Grid::Cube { size: 9 }] {
            let one = run(1, input, grid);
            let many = run(4, input, grid);
            assert!(
                one.texels()
                    .iter()
                    .flatten()
                    .zip(many.texels().iter().flatten())
                    .all(|(a, b)| a.to_bits() == b.to_bits()),
                "{:?} -> {grid:?}",
                input.grid()
            );
        }
    }
}

#[test]
fn render_bytes_do_not_depend_on_the_thread_count() {
    let dir = crate::common::tempdir();
    let d = dir.path();
    let env = EnvMap::from_fn(Grid::equirect(32), |w| {
        let sun = if w.dot(DVec3::new(0.5, 0.8, 0.3).normalize()) > 0.97 {
            50.0
        } else {
            0.0
        };
        [(0.5 + 0.3 * w.y + sun) as f32; 3]
    });
    let probe = write_env(d, "probe.exr", &env);
    let bg = write_png(d, "bg.png", 160, 120, |x, y| {
        [(x % 256) as u8, (y % 256) as u8, 90]
    });
    let mut outputs = Vec::new();
    for threads in ["1", "2"] {
        let (png, exr) = (
            d.join(format!("t{threads}.png")),
            d.join(format!("t{threads}.exr")),
        );
        let out = render(&[
            "--mesh",
            "samples/bunny.obj",
            "--fit",
            "--irradiance",
            path(&probe),
            "--reflection",
            path(&probe),
            "--env",
            path(&probe),
            "--background",
            path(&bg),
            "-o",
            path(&png),
            "--exr",
            path(&exr),
            "--eye",
            "0.5,1.5,2.5",
            "--threads",
            threads,
            "--ao",
            "on",
            "--shadow",
            "on",
            "--ao-rays",
            "8",
            "--shadow-samples",
            "16",
            "--quiet",
        ]);
        assert!(out.status.success(), "{}", stderr(&out));
        outputs.push((std::fs::read(&png).unwrap(), std::fs::read(&exr).unwrap()));
    }
    assert!(outputs[0].0 == outputs[1].0, "the PNGs differ");
    assert!(outputs[0].1 == outputs[1].1, "the EXRs differ");
}
