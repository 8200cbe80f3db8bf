//! Scenes for the `render` tool's tests: a UV sphere as OBJ, PNG
//! backgrounds, maps written as files.

use glam::DVec3;
use lightprobe::envmap::{EnvMap, Grid};
use lightprobe::io::{write_map, WriteOptions};
use std::path::{Path, PathBuf};

/// A UV sphere of `radius` at `centre` as an OBJ file, with its exact
/// normals: `rings` latitude bands, `2 rings` longitude segments.
pub fn write_sphere(dir: &Path, centre: DVec3, radius: f64, rings: usize) -> PathBuf {
    let segs = 2 * rings;
    let mut text = String::new();
    let mut normals = String::new();
    for i in 0..=rings {
        let theta = std::f64::consts::PI * i as f64 / rings as f64;
        for j in 0..segs {
            let phi = std::f64::consts::TAU * j as f64 / segs as f64;
            let n = DVec3::new(
                theta.sin() * phi.cos(),
                theta.cos(),
                theta.sin() * phi.sin(),
            );
            let p = centre + radius * n;
            text += &format!("v {} {} {}\n", p.x, p.y, p.z);
            normals += &format!("vn {} {} {}\n", n.x, n.y, n.z);
        }
    }
    text += &normals;
    let v = |i: usize, j: usize| i * segs + (j % segs) + 1;
    for i in 0..rings {
        for j in 0..segs {
            // Counter-clockwise seen from outside.
            let (a, b, c, d) = (v(i, j), v(i, j + 1), v(i + 1, j + 1), v(i + 1, j));
            text += &format!("f {a}//{a} {b}//{b} {c}//{c}\nf {a}//{a} {c}//{c} {d}//{d}\n");
        }
    }
    let p = dir.join("sphere.obj");
    std::fs::write(&p, text).unwrap();
    p
}

/// A PNG of `w x h` whose pixel bytes come from `f(x, y)`.
pub fn write_png(
    dir: &Path,
    name: &str,
    w: u32,
    h: u32,
    f: impl Fn(u32, u32) -> [u8; 3],
) -> PathBuf {
    let bytes: Vec<u8> = (0..h)
        .flat_map(|y| (0..w).map(move |x| (x, y)))
        .flat_map(|(x, y)| f(x, y))
        .collect();
    let p = dir.join(name);
    image::save_buffer(&p, &bytes, w, h, image::ExtendedColorType::Rgb8).unwrap();
    p
}

pub fn write_env(dir: &Path, name: &str, map: &EnvMap) -> PathBuf {
    let p = dir.join(name);
    write_map(map, &p, &WriteOptions::default()).unwrap();
    p
}

pub fn rgb8(p: &Path) -> Vec<u8> {
    image::open(p).unwrap().into_rgb8().into_raw()
}

/// Maps for a constant environment `c`: both the irradiance and the
/// reflection map are `c` (CONVENTIONS 4).
pub fn constant_maps(dir: &Path, c: f32) -> (PathBuf, PathBuf) {
    let map = EnvMap::constant(Grid::equirect(16), [c; 3]);
    (
        write_env(dir, "irr.exr", &map),
        write_env(dir, "refl.exr", &map),
    )
}
