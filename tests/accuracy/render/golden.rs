//! The regression render of issue 10: one small scene from the bundled
//! files, every stage on (placement rotation, supersampling, an equirect
//! and a cube map, the environment turned, AO, the shadow from a cube
//! environment, exposure and a tone map), compared byte for byte with the
//! committed reference, which any machine and thread count must
//! reproduce (the renderer computes with its own libm-free functions,
//! `src/numeric/exact.rs`).
//!
//! On a mismatch the render, the reference and a difference image (16 x
//! the absolute byte difference) go to `tests/output/render_golden/`.
//! After a change that is meant to alter the image, `REPLACE=1 cargo test
//! --release --test tests golden` rewrites the reference; say why in the
//! commit.

use crate::common::{render, s as path, stderr};
use lightprobe::io::{read_image, Limits};
use std::path::Path;

const REFERENCE_PNG: &str = "tests/data/render_golden.png";
/// FNV-1a (64 bits) of the linear EXR's float bits, one line of hex.
const REFERENCE_EXR_DIGEST: &str = "tests/data/render_golden_exr.fnv1a";

/// FNV-1a over bytes (Fowler, Noll and Vo; offset basis and prime of the
/// 64-bit variant).
fn fnv1a(bytes: impl IntoIterator<Item = u8>) -> u64 {
    bytes.into_iter().fold(0xcbf2_9ce4_8422_2325, |h, b| {
        (h ^ u64::from(b)).wrapping_mul(0x0000_0100_0000_01b3)
    })
}

fn rgb8(p: &Path) -> (u32, u32, Vec<u8>) {
    let img = image::open(p).unwrap().into_rgb8();
    (img.width(), img.height(), img.into_raw())
}

#[test]
fn the_regression_render_is_the_committed_one_byte_for_byte() {
    let dir = crate::common::tempdir();
    let d = dir.path();
    let (png, exr) = (d.join("golden.png"), d.join("golden.exr"));
    let out = render(&[
        "--mesh",
        "samples/bunny.obj",
        "--fit",
        "--rotate-deg",
        "10,35,-5",
        "--irradiance",
        "samples/venice_sunset_1k.hdr",
        "--reflection",
        "tests/data/venice_cmft_cube64.dds",
        "--env",
        "tests/data/venice_cmft_cube64.dds",
        "--env-rotate-deg",
        "40",
        "--background",
        "samples/coffee.png",
        "--width",
        "96",
        "--eye",
        "0.4,1.1,2.6",
        "--target",
        "0,0.45,0",
        "--fov-deg",
        "37.5",
        "--kd",
        "0.7,0.6,0.5",
        "--ks",
        "0.3",
        "--samples",
        "4",
        "--ao-rays",
        "8",
        "--shadow-samples",
        "16",
        "--exposure",
        "0.5",
        "--tonemap",
        "aces",
        "-o",
        path(&png),
        "--exr",
        path(&exr),
        "--quiet",
    ]);
    assert!(out.status.success(), "{}", stderr(&out));
    let linear = read_image(&exr, &Limits::default()).unwrap();
    let digest = format!(
        "{:016x}",
        fnv1a(
            linear
                .pixels
                .iter()
                .flat_map(|p| p.iter().flat_map(|c| c.to_le_bytes()))
        )
    );
    if std::env::var_os("REPLACE").is_some() {
        std::fs::copy(&png, REFERENCE_PNG).unwrap();
        std::fs::write(REFERENCE_EXR_DIGEST, format!("{digest}\n")).unwrap();
        eprintln!("REPLACE: wrote {REFERENCE_PNG} and {REFERENCE_EXR_DIGEST} ({digest})");
        return;
    }
    let (w, h, got) = rgb8(&png);
    let (rw, rh, want) = rgb8(Path::new(REFERENCE_PNG));
    let want_digest = std::fs::read_to_string(REFERENCE_EXR_DIGEST).unwrap();
    let pixels_differ = (w, h) != (rw, rh) || got != want;
    if pixels_differ || digest != want_digest.trim() {
        let keep = Path::new("tests/output/render_golden");
        std::fs::create_dir_all(keep).unwrap();
        std::fs::copy(&png, keep.join("render.png")).unwrap();
        std::fs::copy(&exr, keep.join("render.exr")).unwrap();
        std::fs::copy(REFERENCE_PNG, keep.join("reference.png")).unwrap();
        let mut differing = 0;
        if (w, h) == (rw, rh) {
            let diff: Vec<u8> = got
                .iter()
                .zip(&want)
                .map(|(a, b)| a.abs_diff(*b).saturating_mul(16))
                .collect();
            differing = diff.chunks(3).filter(|p| p.iter().any(|&c| c > 0)).count();
            image::save_buffer(
                keep.join("diff.png"),
                &diff,
                w,
                h,
                image::ExtendedColorType::Rgb8,
            )
            .unwrap();
        }
        panic!(
            "the regression render differs from the reference: {w} x {h} vs {rw} x {rh}, \
             {differing} pixels differ, EXR digest {digest} vs {}; see {} \
             (REPLACE=1 rewrites the reference)",
            want_digest.trim(),
            keep.display()
        );
    }
    // The scene is what it says: the object, its shadow and the untouched
    // photo all appear (not a blank or all-background frame).
    assert_eq!((w, h), (96, 64));
    let bg = rgb8(Path::new("samples/coffee.png"));
    assert_eq!((bg.0, bg.1), (600, 400));
    let distinct: std::collections::BTreeSet<&[u8]> = got.chunks(3).collect();
    assert!(distinct.len() > 500, "{} colours", distinct.len());
}
