//! The texel encodings of KTX2 and DDS files (`--encode`): the
//! `B10G11R11` packing against values worked on paper, every code, and a
//! slow twin written here from the format's definition (Vulkan
//! specification, "Unsigned 11-Bit / 10-Bit Floating-Point Numbers");
//! then every encoding in both containers, its header read byte by byte
//! against the specifications and by the `ktx2` and `ddsfile` crates, its
//! texels decoded here.

use super::{direction_chain, disk_world_dir};
use crate::common::Rng;
use lightprobe::envmap::{EnvMap, Grid};
use lightprobe::io::r11g11b10::{
    f32_from_small_float, r11g11b10_from_rgb, rgb_from_r11g11b10, small_float_from_f32, Packed,
};
use lightprobe::io::{read_levels, write_levels, ReadOptions, TexelFormat};

/// The value of a small-float code of `m` mantissa bits, from the
/// definition: `e = 0` is `mant 2^(-14 - m)`, else `(2^m + mant) 2^(e - 15 - m)`.
fn twin_value(code: u32, m: u32) -> f64 {
    let (e, mant) = ((code >> m) as i32, (code & ((1 << m) - 1)) as f64);
    if e == 0 {
        mant * 2f64.powi(-14 - m as i32)
    } else {
        (2f64.powi(m as i32) + mant) * 2f64.powi(e - 15 - m as i32)
    }
}

/// The code nearest `x` among every finite code (exponent below 31), by
/// brute force, ties to the even code; negatives and NaN give 0.
fn twin_nearest(x: f32, m: u32) -> u32 {
    if x.is_nan() || x <= 0.0 {
        return 0;
    }
    let x = x as f64;
    // Above the largest finite value that value is the nearest (said
    // here, as f64 differences from a huge x would tie).
    let max_code = (31u32 << m) - 1;
    if x >= twin_value(max_code, m) {
        return max_code;
    }
    let mut best = (f64::INFINITY, 0u32);
    for code in 0..(31u32 << m) {
        let d = (x - twin_value(code, m)).abs();
        if d < best.0 || (d == best.0 && code % 2 == 0) {
            best = (d, code);
        }
    }
    best.1
}

#[test]
fn small_floats_round_hand_worked_values_to_nearest_even() {
    // R and G: 6-bit mantissa, ulp at 1.0 is 1/64; B: 5 bits, 1/32. The
    // largest codes are exponent 30, mantissa all ones: 30 * 64 + 63 =
    // 1983 (65024) and 30 * 32 + 31 = 991 (64512).
    let p = |k: i32| 2f32.powi(k);
    let cases_6: [(f32, u32); 20] = [
        (1.0, 15 << 6),
        (65024.0, 1983),
        (65025.0, 1983),
        (65279.0, 1983),
        (1e9, 1983),
        (f32::MAX, 1983),
        (f32::INFINITY, 1983),
        // Half an ulp above 1: a tie, to the even mantissa 0; above 1 + 1/64 to 2.
        (1.0 + p(-7), 15 << 6),
        (1.0 + 3.0 * p(-7), (15 << 6) | 2),
        (1.0 + p(-7) + p(-23), (15 << 6) | 1),
        // The smallest denormal 2^-20, half of it a tie to 0, just over half to 1.
        (p(-20), 1),
        (p(-21), 0),
        (p(-21) * (1.0 + p(-23)), 1),
        (3.0 * p(-21), 2),
        // Up into the next exponent: 2 - 2^-8 is nearer 2 than 1 + 63/64;
        // the largest denormal and a half ties to the smallest normal 2^-14.
        (2.0 - p(-8), 16 << 6),
        (63.5 * p(-20), 1 << 6),
        (-1.0, 0),
        (-0.0, 0),
        (f32::NAN, 0),
        (f32::NEG_INFINITY, 0),
    ];
    for (x, want) in cases_6 {
        assert_eq!(small_float_from_f32(x, 6), want, "{x:e} in 11 bits");
    }
    let cases_5: [(f32, u32); 9] = [
        (1.0, 15 << 5),
        (64512.0, 991),
        (65024.0, 991),
        (1.0 + p(-6), 15 << 5),
        (1.0 + 3.0 * p(-6), (15 << 5) | 2),
        (p(-19), 1),
        (p(-20), 0),
        (2.0 - p(-7), 16 << 5),
        (-5.0, 0),
    ];
    for (x, want) in cases_5 {
        assert_eq!(small_float_from_f32(x, 5), want, "{x:e} in 10 bits");
    }
    // The word: R bits 0-10, G 11-21, B 22-31; 1, 2 and 0.5 are
    // 15 << 6, 16 << 6 and 14 << 5.
    let mut changes = Packed::default();
    let word = r11g11b10_from_rgb([1.0, 2.0, 0.5], &mut changes);
    assert_eq!(word, 0x3C0 | (0x400 << 11) | (0x1C0 << 22));
    assert_eq!(changes, Packed::default());
    assert_eq!(rgb_from_r11g11b10(word), [1.0, 2.0, 0.5]);
    let word = r11g11b10_from_rgb([-1.0, 70000.0, f32::NAN], &mut changes);
    assert_eq!(word, 1983 << 11);
    assert_eq!(
        (changes.zeroed, changes.clamped, changes.largest),
        (2, 1, 70000.0)
    );
    // Decoding: the extremes and the exponent 31 codes.
    assert_eq!(f32_from_small_float(1, 6), p(-20));
    assert_eq!(f32_from_small_float(1983, 6), 65024.0);
    assert_eq!(f32_from_small_float(991, 5), 64512.0);
    assert_eq!(f32_from_small_float(31 << 6, 6), f32::INFINITY);
    assert!(f32_from_small_float((31 << 6) | 1, 6).is_nan());
}

#[test]
fn every_finite_code_decodes_and_packs_back_to_itself() {
    for m in [6u32, 5] {
        for code in 0..(31u32 << m) {
            let v = f32_from_small_float(code, m);
            assert_eq!(v as f64, twin_value(code, m), "code {code} of {m} bits");
            assert_eq!(small_float_from_f32(v, m), code, "code {code} of {m} bits");
        }
    }
}

#[test]
fn packing_matches_the_brute_force_twin_on_random_values() {
    let mut rng = Rng::new(26);
    for m in [6u32, 5] {
        let mut values: Vec<f32> = Vec::new();
        for _ in 0..20000 {
            // Positive floats from 2^-25 to 2^17, every bit random.
            let exponent = 127 - 25 + rng.below(43) as u32;
            let fraction = rng.next_u64() as u32 & 0x7F_FFFF;
            values.push(f32::from_bits((exponent << 23) | fraction));
        }
        for _ in 0..4000 {
            // Exact ties: the midpoint of two neighbouring codes.
            let code = rng.below((31 << m) - 1) as u32;
            let mid = (twin_value(code, m) + twin_value(code + 1, m)) / 2.0;
            assert_eq!(mid as f32 as f64, mid);
            values.push(mid as f32);
        }
        for _ in 0..2000 {
            values.push(f32::from_bits(rng.next_u64() as u32));
        }
        for x in values {
            assert_eq!(
                small_float_from_f32(x, m),
                twin_nearest(x, m),
                "{x:e} ({:#010x}) in {m} mantissa bits",
                x.to_bits()
            );
        }
    }
}

/// Every encoding: its name in the containers, its bytes, and the most a
/// decoded channel `v` may differ from the value written.
struct Encoding {
    format: TexelFormat,
    vk_format: u32,
    dxgi_format: u32,
    bytes: usize,
}

const ENCODINGS: [Encoding; 4] = [
    Encoding {
        format: TexelFormat::Rgba32F,
        vk_format: 109,
        dxgi_format: 2,
        bytes: 16,
    },
    Encoding {
        format: TexelFormat::Rgba16F,
        vk_format: 97,
        dxgi_format: 10,
        bytes: 8,
    },
    Encoding {
        format: TexelFormat::Rgb9e5,
        vk_format: 123,
        dxgi_format: 67,
        bytes: 4,
    },
    Encoding {
        format: TexelFormat::R11g11b10,
        vk_format: 122,
        dxgi_format: 26,
        bytes: 4,
    },
];

/// One texel's RGB as this test reads the encoding's bytes: floats and
/// halves as they are, `E5B9G9R9` as `mantissa 2^(e - 24)`, `B10G11R11`
/// by [`twin_value`].
fn decode_texel(format: TexelFormat, t: &[u8]) -> [f64; 3] {
    let word = || u32::from_le_bytes(t[..4].try_into().unwrap());
    match format {
        TexelFormat::Rgba32F => std::array::from_fn(|c| {
            f32::from_le_bytes(t[4 * c..4 * c + 4].try_into().unwrap()) as f64
        }),
        TexelFormat::Rgba16F => std::array::from_fn(|c| {
            exr::prelude::f16::from_le_bytes(t[2 * c..2 * c + 2].try_into().unwrap()).to_f64()
        }),
        TexelFormat::Rgb9e5 => {
            let w = word();
            let scale = 2f64.powi((w >> 27) as i32 - 24);
            [0, 9, 18].map(|s| ((w >> s) & 0x1FF) as f64 * scale)
        }
        TexelFormat::R11g11b10 => {
            let w = word();
            [
                twin_value(w & 0x7FF, 6),
                twin_value((w >> 11) & 0x7FF, 6),
                twin_value(w >> 22, 5),
            ]
        }
        TexelFormat::Bc6h(_) => unreachable!("BC6H blocks are read in bc6h.rs"),
    }
}

/// Checks level `m`'s six faces (face after face) against
/// `direction_chain`'s values at CONVENTIONS section 3's directions: for
/// `B10G11R11` each channel's code is the twin's nearest, for the others
/// within the encoding's rounding.
fn check_level(format: TexelFormat, faces: &[&[u8]], side: usize, m: usize) {
    let bytes = format.bytes();
    for (k, face) in faces.iter().enumerate() {
        assert_eq!(face.len(), side * side * bytes);
        for j in 0..side {
            for i in 0..side {
                let t = &face[(j * side + i) * bytes..(j * side + i + 1) * bytes];
                let got = decode_texel(format, t);
                let w = disk_world_dir(k, i, j, side);
                let want = [w.x + 2.0 + m as f64 / 8.0, w.y + 2.0, w.z + 2.0];
                for c in 0..3 {
                    let want32 = want[c] as f32;
                    let ok = match format {
                        TexelFormat::Rgba32F => got[c] == want32 as f64,
                        TexelFormat::Rgba16F => (got[c] - want[c]).abs() <= 2e-3,
                        TexelFormat::Rgb9e5 => (got[c] - want[c]).abs() <= 2f64.powi(-8),
                        TexelFormat::R11g11b10 => {
                            let mb = [6, 6, 5][c];
                            got[c] == twin_value(twin_nearest(want32, mb), mb)
                        }
                        TexelFormat::Bc6h(_) => unreachable!("BC6H blocks are read in bc6h.rs"),
                    };
                    assert!(
                        ok,
                        "{format:?} level {m} face {k} texel ({i}, {j}) channel {c}: {} against {}",
                        got[c], want[c]
                    );
                }
            }
        }
    }
}

/// `direction_chain` with each channel rounded by the twin.
fn twin_rounded_chain(n: usize, count: usize) -> Vec<EnvMap> {
    (0..count)
        .map(|m| {
            EnvMap::from_fn(
                Grid::Cube {
                    size: (n >> m).max(1),
                },
                |d| {
                    let v = [
                        (d.x + 2.0 + m as f64 / 8.0) as f32,
                        (d.y + 2.0) as f32,
                        (d.z + 2.0) as f32,
                    ];
                    std::array::from_fn(|c| {
                        let mb = [6, 6, 5][c];
                        twin_value(twin_nearest(v[c], mb), mb) as f32
                    })
                },
            )
        })
        .collect()
}

fn u32_at(bytes: &[u8], at: usize) -> u32 {
    u32::from_le_bytes(bytes[at..at + 4].try_into().unwrap())
}

#[test]
fn every_encoding_round_trips_through_ktx2_with_its_descriptor() {
    let tmp = crate::common::tempdir();
    let (n, count) = (4, 3);
    let chain = direction_chain(n, count);
    for e in &ENCODINGS {
        let path = tmp.path().join(format!("{:?}.ktx2", e.format));
        write_levels(&chain, &path, e.format, &[]).unwrap();
        let bytes = std::fs::read(&path).unwrap();
        // The header: vkFormat and typeSize (KTX 2.0 section 3).
        assert_eq!(u32_at(&bytes, 12), e.vk_format, "{:?}", e.format);
        assert_eq!(u32_at(&bytes, 16), if e.bytes == 8 { 2 } else { 4 });
        let reader = ktx2::Reader::new(&bytes[..]).expect("the ktx2 crate parses it");
        let (basic, type_size) =
            ktx2::dfd::Basic::from_format(reader.header().format.unwrap()).unwrap();
        assert_eq!(reader.header().type_size, type_size);
        assert_eq!(reader.basic_dfd(), Some(&basic), "{:?}", e.format);
        for (m, level) in reader.levels().enumerate() {
            let side = (n >> m).max(1);
            let faces: Vec<&[u8]> = level.data.chunks_exact(side * side * e.bytes).collect();
            check_level(e.format, &faces, side, m);
        }
        // The library's reader gives what this test decodes.
        let back = read_levels(&path, &ReadOptions::default()).unwrap();
        assert_eq!(back.len(), count);
        if e.format == TexelFormat::Rgba32F {
            assert_eq!(back, chain);
        }
        if e.format == TexelFormat::R11g11b10 {
            assert_eq!(back, twin_rounded_chain(n, count));
        }
    }
}

/// The descriptor of `B10G11R11_UFLOAT_PACK32` word by word (Khronos Data
/// Format 1.3, basic block; KTX-Software's `createDFDPacked(0, 3,
/// {11, 11, 10}, {R, G, B}, s_UFLOAT)`): three samples, float unsigned,
/// bounds 0.0 and 1.0.
#[test]
fn the_b10g11r11_descriptor_has_the_specified_samples() {
    let tmp = crate::common::tempdir();
    let path = tmp.path().join("r11.ktx2");
    write_levels(&direction_chain(2, 1), &path, TexelFormat::R11g11b10, &[]).unwrap();
    let bytes = std::fs::read(&path).unwrap();
    let (at, len) = (u32_at(&bytes, 48) as usize, u32_at(&bytes, 52) as usize);
    assert_eq!(len, 4 + 24 + 3 * 16);
    let w = |k: usize| u32_at(&bytes, at + 4 * k);
    assert_eq!(w(0), len as u32); // dfdTotalSize
    assert_eq!(w(1), 0); // vendor Khronos, type basic
    assert_eq!(w(2), 2 | (72 << 16)); // version 1.3, block size 72
    assert_eq!(w(3), 1 | (1 << 8) | (1 << 16)); // RGBSDA, BT.709, linear, no flags
    assert_eq!(w(4), 0); // 1x1x1x1
    assert_eq!((w(5), w(6)), (4, 0)); // bytesPlane0 = 4
                                      // (bit offset, bit length - 1, channel | KHR_DF_SAMPLE_DATATYPE_FLOAT)
    let samples = [(0, 10, 0x80), (11, 10, 0x81), (22, 9, 0x82)];
    for (s, (offset, length, channel)) in samples.into_iter().enumerate() {
        let base = 7 + 4 * s;
        assert_eq!(
            w(base),
            offset | (length << 16) | (channel << 24),
            "sample {s}"
        );
        assert_eq!(w(base + 1), 0, "sample {s} position");
        assert_eq!(w(base + 2), 0.0f32.to_bits(), "sample {s} lower");
        assert_eq!(w(base + 3), 1.0f32.to_bits(), "sample {s} upper");
    }
}

#[test]
fn every_encoding_round_trips_through_dds_with_its_dx10_format() {
    let tmp = crate::common::tempdir();
    let (n, count) = (4, 3);
    let chain = direction_chain(n, count);
    for e in &ENCODINGS {
        let path = tmp.path().join(format!("{:?}.dds", e.format));
        write_levels(&chain, &path, e.format, &[]).unwrap();
        let bytes = std::fs::read(&path).unwrap();
        // "DX10" FourCC, then DXGI_FORMAT first in DDS_HEADER_DXT10.
        assert_eq!(&bytes[84..88], b"DX10");
        assert_eq!(u32_at(&bytes, 128), e.dxgi_format, "{:?}", e.format);
        // dwPitchOrLinearSize with DDSD_PITCH: a row of level 0.
        assert_eq!(u32_at(&bytes, 20) as usize, n * e.bytes);
        let dds = ddsfile::Dds::read(std::fs::File::open(&path).unwrap()).unwrap();
        let want = match e.format {
            TexelFormat::Rgba32F => ddsfile::DxgiFormat::R32G32B32A32_Float,
            TexelFormat::Rgba16F => ddsfile::DxgiFormat::R16G16B16A16_Float,
            TexelFormat::Rgb9e5 => ddsfile::DxgiFormat::R9G9B9E5_SharedExp,
            TexelFormat::R11g11b10 => ddsfile::DxgiFormat::R11G11B10_Float,
            TexelFormat::Bc6h(_) => ddsfile::DxgiFormat::BC6H_UF16,
        };
        assert_eq!(dds.get_dxgi_format(), Some(want));
        assert_eq!(dds.get_num_mipmap_levels(), count as u32);
        let layers: Vec<&[u8]> = (0..6).map(|k| dds.get_data(k).unwrap()).collect();
        let mut within = 0;
        for m in 0..count {
            let side = (n >> m).max(1);
            let face_len = side * side * e.bytes;
            let faces: Vec<&[u8]> = layers
                .iter()
                .map(|l| &l[within..within + face_len])
                .collect();
            check_level(e.format, &faces, side, m);
            within += face_len;
        }
        let back = read_levels(&path, &ReadOptions::default()).unwrap();
        assert_eq!(back.len(), count);
        let ktx = tmp.path().join(format!("{:?}.ktx2", e.format));
        write_levels(&chain, &ktx, e.format, &[]).unwrap();
        // Both containers decode to the same maps.
        assert_eq!(back, read_levels(&ktx, &ReadOptions::default()).unwrap());
    }
}
