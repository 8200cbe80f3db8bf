//! Unit tests of the Radiance reader and writer: known pixels decoded
//! on paper, every scanline encoding, bad files, round trips.

use super::header::MAX_HEADER_BYTES;
use super::rgbe::{rgb_to_rgbe, rgbe_to_rgb};
use super::*;
use crate::envmap::Rgb;
use crate::io::View;

fn dec(bytes: &[u8]) -> Result<Raster, IoError> {
    decode(bytes, Path::new("t.hdr"), &Limits::default())
}

fn header(resolution: &str) -> Vec<u8> {
    format!("#?RADIANCE\nFORMAT=32-bit_rle_rgbe\n\n{resolution}\n").into_bytes()
}

#[test]
fn a_known_rgbe_pixel_decodes_to_the_interval_centre() {
    // (128, 64, 0, 129): 2^(129 - 136) = 1/128, so
    // R = 128.5 / 128 = 1.00390625, G = 64.5 / 128 = 0.50390625,
    // B = 0.5 / 128 = 0.00390625, all exact in f32.
    let mut f = header("-Y 1 +X 1");
    f.extend_from_slice(&[128, 64, 0, 129]);
    let r = dec(&f).unwrap();
    assert_eq!((r.width, r.height), (1, 1));
    assert_eq!(r.texels[0], [128.5 / 128.0, 64.5 / 128.0, 0.5 / 128.0]);
    // The same by bit pattern: 1 + 2^-8, 2^-1 (1 + 2^-7), 2^-8.
    let bits = r.texels[0].map(f32::to_bits);
    assert_eq!(bits, [0x3F80_8000, 0x3F01_0000, 0x3B80_0000]);
    // Exponent 0 is black whatever the mantissas.
    let mut f = header("-Y 1 +X 1");
    f.extend_from_slice(&[200, 200, 200, 0]);
    assert_eq!(dec(&f).unwrap().texels[0], [0.0; 3]);
}

#[test]
fn exposure_lines_divide_the_values() {
    // Two EXPOSURE lines multiply: 2 * 2 = 4, so 1.00390625 / 4.
    let mut f =
        b"#?RGBE\nEXPOSURE= 2\nEXPOSURE=2.0\nFORMAT=32-bit_rle_rgbe\n\n-Y 1 +X 1\n".to_vec();
    f.extend_from_slice(&[128, 128, 128, 129]);
    assert_eq!(dec(&f).unwrap().texels[0], [128.5 / 128.0 / 4.0; 3]);
    let bad = b"#?RADIANCE\nEXPOSURE=-1\n\n-Y 1 +X 1\n\0\0\0\0";
    let e = dec(bad).unwrap_err();
    assert!(
        e.to_string().contains("EXPOSURE=\"-1\" is not a positive"),
        "{e}"
    );
}

#[test]
fn flat_scanlines() {
    // 3 wide (below the run-length minimum) and 8 wide without a marker.
    let mut f = header("-Y 2 +X 3");
    for k in 0..6u8 {
        f.extend_from_slice(&[128 + k, 128, 128, 128]);
    }
    let r = dec(&f).unwrap();
    // (128 + k + 0.5) / 256 at exponent 128.
    for k in 0..6 {
        assert_eq!(r.texels[k][0], (128.5 + k as f32) / 256.0);
        assert_eq!(r.texels[k][1], 128.5 / 256.0);
    }
    let mut f = header("-Y 1 +X 8");
    for k in 0..8u8 {
        f.extend_from_slice(&[255, 128 + k, 130, 129]);
    }
    let r = dec(&f).unwrap();
    assert_eq!(r.texels[7], [255.5 / 128.0, 135.5 / 128.0, 130.5 / 128.0]);
}

#[test]
fn run_length_scanlines() {
    // One 8-pixel scanline, each channel coded differently:
    // R a run of 8 x 200; G 8 literals 130..=137; B a run of 4 x 140
    // then 4 literals 141..=144; E a run of 8 x 129.
    let mut f = header("-Y 1 +X 8");
    f.extend_from_slice(&[2, 2, 0, 8]);
    f.extend_from_slice(&[128 + 8, 200]);
    f.push(8);
    f.extend(130..=137u8);
    f.extend_from_slice(&[128 + 4, 140, 4, 141, 142, 143, 144]);
    f.extend_from_slice(&[128 + 8, 129]);
    let r = dec(&f).unwrap();
    for i in 0..8 {
        let b = if i < 4 { 140.0 } else { 137.0 + i as f32 };
        let want = [200.5 / 128.0, (130.5 + i as f32) / 128.0, (b + 0.5) / 128.0];
        assert_eq!(r.texels[i], want, "pixel {i}");
    }
    // A marker with the wrong width, and a run past the end.
    let mut f = header("-Y 1 +X 8");
    f.extend_from_slice(&[2, 2, 0, 9]);
    assert!(matches!(dec(&f), Err(IoError::Decode { .. })));
    let mut f = header("-Y 1 +X 8");
    f.extend_from_slice(&[2, 2, 0, 8, 128 + 9, 1]);
    let e = dec(&f).unwrap_err();
    assert!(e.to_string().contains("scanline 1 of 1: a run of 9"), "{e}");
}

#[test]
fn old_style_repeats() {
    // A, then (1,1,1,2): A twice more; B, then (1,1,1,2): B twice more.
    // In the second file B, (1,1,1,1) repeats B once, and the marker
    // right after it repeats 1 << 8 = 256 times: past the width of 6.
    let a = [150, 140, 130, 128];
    let b = [129, 128, 255, 127];
    let mut f = header("-Y 1 +X 6");
    f.extend_from_slice(&a);
    f.extend_from_slice(&[1, 1, 1, 2]);
    f.extend_from_slice(&b);
    f.extend_from_slice(&[1, 1, 1, 2]);
    let r = dec(&f).unwrap();
    let (da, db) = (rgbe_to_rgb(a, 1.0), rgbe_to_rgb(b, 1.0));
    assert_eq!(r.texels, vec![da, da, da, db, db, db]);
    let mut f = header("-Y 1 +X 6");
    f.extend_from_slice(&b);
    f.extend_from_slice(&[1, 1, 1, 1, 1, 1, 1, 1]);
    assert!(matches!(dec(&f), Err(IoError::Decode { .. })));
    let mut f = header("-Y 1 +X 6");
    f.extend_from_slice(&[1, 1, 1, 1]);
    assert!(matches!(dec(&f), Err(IoError::Decode { .. })));
}

#[test]
fn plus_y_files_are_flipped_so_row_0_is_the_top() {
    // File order: bottom row (exponent 129) first, then top (128).
    let mut f = header("+Y 2 +X 1");
    f.extend_from_slice(&[128, 128, 128, 129]);
    f.extend_from_slice(&[128, 128, 128, 128]);
    let r = dec(&f).unwrap();
    assert_eq!(r.texels[0], [128.5 / 256.0; 3]);
    assert_eq!(r.texels[1], [128.5 / 128.0; 3]);
}

#[test]
fn bad_files_give_specific_errors() {
    let e = dec(b"").unwrap_err();
    assert!(matches!(e, IoError::Empty { .. }), "{e}");
    assert_eq!(e.to_string(), "t.hdr: empty file");

    let e = dec(b"GIF89a\x01\x00garbage\n").unwrap_err();
    assert!(matches!(e, IoError::Decode { .. }), "{e}");
    assert!(e.to_string().contains("not a Radiance file"), "{e}");

    // Another kind of file is named as such, newline or not.
    for other in [&b"GIF89a"[..], &[0x89u8; MAX_HEADER_BYTES + 10][..]] {
        let e = dec(other).unwrap_err();
        assert!(e.to_string().contains("not a Radiance file"), "{e}");
    }

    let e = dec(b"#?RADIANCE\nFORMAT=32-bit_rle_rgbe\n").unwrap_err();
    assert!(matches!(e, IoError::Truncated { .. }), "{e}");

    let e = dec(b"#?RADIANCE\nFORMAT=32-bit_rle_xyze\n\n-Y 1 +X 1\n\0\0\0\0").unwrap_err();
    assert!(matches!(e, IoError::Unsupported { .. }), "{e}");
    assert!(e.to_string().contains("xyze"), "{e}");

    let e = dec(&header("+X 4 -Y 2")).unwrap_err();
    assert!(matches!(e, IoError::Unsupported { .. }), "{e}");
    let e = dec(&header("-Y 2 -X 4")).unwrap_err();
    assert!(matches!(e, IoError::Unsupported { .. }), "{e}");
    let e = dec(&header("-Y two +X 4")).unwrap_err();
    assert!(matches!(e, IoError::Decode { .. }), "{e}");
    let e = dec(&header("-Y 0 +X 4")).unwrap_err();
    assert!(matches!(e, IoError::Decode { .. }), "{e}");

    let mut long = b"#?RADIANCE\n".to_vec();
    long.extend(std::iter::repeat_n(b'#', MAX_HEADER_BYTES));
    assert!(matches!(dec(&long), Err(IoError::Decode { .. })));
}

#[test]
fn a_truncated_file_names_the_scanline() {
    let mut f = header("-Y 4 +X 2");
    f.extend_from_slice(&[128; 8 * 2 + 4]); // rows 1, 2 and half of 3
    let e = dec(&f).unwrap_err();
    assert!(matches!(e, IoError::Truncated { .. }), "{e}");
    assert_eq!(
        e.to_string(),
        "t.hdr: truncated: scanline 3 of 4 ends early"
    );
}

#[test]
fn huge_resolution_lines_fail_on_limits_before_allocating() {
    // 60000 x 60000 fits both side limits but not the pixel limit; had
    // the reader allocated first it would have asked for 43 GB.
    for (line, w, h) in [
        ("-Y 100000 +X 200000", 200000, 100000),
        ("-Y 60000 +X 60000", 60000, 60000),
    ] {
        let e = dec(&header(line)).unwrap_err();
        assert_eq!(e.limits_size(), Some((w, h)), "{e}");
    }
    let e = dec(&header("-Y 100000 +X 200000")).unwrap_err();
    assert_eq!(
        e.to_string(),
        "t.hdr: 200000x100000 exceeds the size limit of 65536 x 65536 / 268435456 pixels"
    );
    let e = dec(&header("-Y 99999999999999999999999 +X 2")).unwrap_err();
    assert!(matches!(e, IoError::Decode { .. }), "{e}");
}

/// Texels spanning many magnitudes, with flat stretches for the runs.
fn test_texels(width: usize, height: usize) -> Vec<Rgb> {
    (0..width * height)
        .map(|t| {
            if t % 7 < 3 {
                [0.25, 0.5, 1.0]
            } else {
                let x = t as f32;
                [
                    x * 0.37 + 0.001,
                    2f32.powi((t % 40) as i32 - 20),
                    1e4 / (x + 1.0),
                ]
            }
        })
        .collect()
}

/// The bytes [`encode`] writes for `texels`.
fn encoded(width: usize, height: usize, texels: &[Rgb]) -> Vec<u8> {
    let mut bytes = Vec::new();
    let view = View {
        width,
        height,
        texels,
    };
    encode(&mut bytes, view).unwrap();
    bytes
}

#[test]
fn write_then_read_is_within_rgbe_precision() {
    for (width, height) in [(4, 3), (8, 2), (50, 5), (300, 2)] {
        let texels = test_texels(width, height);
        let bytes = encoded(width, height, &texels);
        let back = dec(&bytes).unwrap();
        assert_eq!((back.width, back.height), (width, height));
        for (a, b) in texels.iter().zip(&back.texels) {
            // Each channel is within half a mantissa step of the centre
            // decode, a step being 2^-7 of a largest channel's value in
            // [2^(x-1), 2^x): at most 2^-8 of the largest channel.
            let max = a[0].max(a[1]).max(a[2]);
            for c in 0..3 {
                let err = (a[c] - b[c]).abs();
                assert!(err <= max / 256.0, "{a:?} -> {b:?}");
            }
        }
    }
}

#[test]
fn runs_compress_and_odd_values_are_clamped() {
    let texels = vec![[1.0f32, 1.0, 1.0]; 1000];
    let bytes = encoded(1000, 1, &texels);
    // Marker + per channel 7 full runs of 127 and one of 111.
    let header_len = header("-Y 1 +X 1000").len() + "# lightprobe\n".len();
    assert_eq!(bytes.len(), header_len + 4 + 4 * 8 * 2);

    assert_eq!(rgb_to_rgbe([-1.0, f32::NAN, 0.0]), [0; 4]);
    assert_eq!(rgb_to_rgbe([1e-40, 0.0, 0.0]), [0; 4]);
    // 1.0 = 0.5 * 2^1: exponent 129, mantissa 128.
    assert_eq!(rgb_to_rgbe([1.0, 0.5, -3.0]), [128, 64, 0, 129]);
    let sat = rgb_to_rgbe([f32::INFINITY, f32::MAX, 1.0]);
    assert_eq!(sat, [255, 255, 0, 255]);
}

#[test]
fn no_input_bytes_make_the_reader_panic() {
    // Every cut of a valid file, and single-byte corruptions of it,
    // must give a result or an error.
    let good = encoded(12, 3, &test_texels(12, 3));
    for cut in 0..good.len() {
        assert!(dec(&good[..cut]).is_err(), "cut at {cut}");
    }
    for pos in 0..good.len() {
        for v in [0u8, 1, 2, 0x7f, 0x80, 0x81, 0xff] {
            let mut bad = good.clone();
            bad[pos] = v;
            let _ = dec(&bad);
        }
    }
}
