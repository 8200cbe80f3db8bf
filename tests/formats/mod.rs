//! Each file format the tools read and write, one file per format, checked
//! with readers, writers and tables of the test's own or of other projects
//! (the `exr`, `image`, `ktx2` and `ddsfile` crates, cmft's and three.js's
//! files), so that a reader and a writer wrong in the same way cannot pass.
//! The helpers below are the KTX2 and DDS files' common ground.

mod babylon_env;
mod bc6h;
mod bundled;
mod cube_layouts;
mod dds;
mod encodings;
mod exif;
mod exif_phone;
pub(crate) mod gltf_ibl;
mod ktx2;
mod ktx2_zstd;
pub(crate) mod sh_babylon;
mod sh_engines;
mod sh_three;

use glam::DVec3;
use lightprobe::envmap::{EnvMap, Grid};
use lightprobe::io::TexelFormat;

/// CONVENTIONS section 3: the world direction (the table's `d` mirrored
/// in x) of texel `(i, j)` of disk face `k`, side `n`.
fn disk_world_dir(k: usize, i: usize, j: usize, n: usize) -> DVec3 {
    crate::common::cube_disk_dir(k, i, j, n, true)
}

/// A chain of cube maps whose every texel holds its own world direction
/// (as `x + 2, y + 2, z + 2`, all positive) plus `level / 8` in red.
fn direction_chain(n: usize, count: usize) -> Vec<EnvMap> {
    (0..count)
        .map(|m| {
            EnvMap::from_fn(
                Grid::Cube {
                    size: (n >> m).max(1),
                },
                |d| {
                    [
                        (d.x + 2.0 + m as f64 / 8.0) as f32,
                        (d.y + 2.0) as f32,
                        (d.z + 2.0) as f32,
                    ]
                },
            )
        })
        .collect()
}

fn texel_format(half: bool) -> TexelFormat {
    if half {
        TexelFormat::Rgba16F
    } else {
        TexelFormat::Rgba32F
    }
}

fn f32_at(bytes: &[u8], k: usize) -> f32 {
    f32::from_le_bytes(bytes[4 * k..4 * k + 4].try_into().unwrap())
}

fn f16_at(bytes: &[u8], k: usize) -> f32 {
    exr::prelude::f16::from_le_bytes(bytes[2 * k..2 * k + 2].try_into().unwrap()).to_f32()
}

/// Checks one level's six faces (face after face, RGBA texels) against
/// `direction_chain`'s encoding at CONVENTIONS section 3's directions.
fn check_faces(faces: &[&[u8]], n: usize, m: usize, half: bool) {
    let tolerance = if half { 2e-3 } else { 1e-6 };
    for (k, face) in faces.iter().enumerate() {
        for j in 0..n {
            for i in 0..n {
                let t = j * n + i;
                let texel: [f32; 4] = std::array::from_fn(|c| {
                    if half {
                        f16_at(face, 4 * t + c)
                    } else {
                        f32_at(face, 4 * t + c)
                    }
                });
                let w = disk_world_dir(k, i, j, n);
                let want = [w.x + 2.0 + m as f64 / 8.0, w.y + 2.0, w.z + 2.0, 1.0];
                for c in 0..4 {
                    assert!(
                        (texel[c] as f64 - want[c]).abs() < tolerance,
                        "level {m} face {k} texel ({i}, {j}) channel {c}: {} against {}",
                        texel[c],
                        want[c]
                    );
                }
            }
        }
    }
}
