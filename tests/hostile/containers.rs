//! Hostile DDS and KTX2 files (issue 21).
//!
//! Header fields that disagree with one another, with the format or with
//! the file's length are refused with one line that names the file and
//! the field, never read as garbage; files the library writes (and cmft's)
//! still read. A bounded, fixed-seed mutation sweep of small cubes the
//! library writes gives, for every mutant, either the original maps (or,
//! when only texel bytes changed, maps of the same sizes) or a one-line
//! error naming the file: never a panic, never another map. The mutants
//! that exposed bugs are kept in `tests/data/hostile/containers/`
//! (`REPLACE=1` rewrites them from the recipes below).

use lightprobe::envmap::{EnvMap, Grid};
use lightprobe::io::{read_levels, write_levels, IoError, Limits, ReadOptions, TexelFormat};
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

/// A chain of `count` cube levels from side `n`: smooth, positive texels
/// that differ from level to level.
fn chain(n: usize, count: usize) -> Vec<EnvMap> {
    (0..count)
        .map(|m| {
            EnvMap::from_fn(
                Grid::Cube {
                    size: (n >> m).max(1),
                },
                |d| {
                    [
                        (1.5 + d.x + m as f64 / 4.0) as f32,
                        (1.5 + d.y) as f32,
                        (1.5 + d.z) as f32,
                    ]
                },
            )
        })
        .collect()
}

/// The bytes the library writes for `chain(n, count)` as `.ext`.
fn written(ext: &str, texel: TexelFormat, n: usize, count: usize) -> Vec<u8> {
    written_with(ext, texel, n, count, &[])
}

fn written_with(
    ext: &str,
    texel: TexelFormat,
    n: usize,
    count: usize,
    keys: &[(&str, &str)],
) -> Vec<u8> {
    let tmp = tempfile::tempdir().unwrap();
    let path = tmp.path().join(format!("base.{ext}"));
    let keys: Vec<(String, String)> = keys
        .iter()
        .map(|(k, v)| (k.to_string(), v.to_string()))
        .collect();
    write_levels(&chain(n, count), &path, texel, &keys).unwrap();
    std::fs::read(&path).unwrap()
}

fn get_u32(b: &[u8], at: usize) -> u32 {
    u32::from_le_bytes(b[at..at + 4].try_into().unwrap())
}

fn get_u64(b: &[u8], at: usize) -> u64 {
    u64::from_le_bytes(b[at..at + 8].try_into().unwrap())
}

fn put_u32(b: &mut [u8], at: usize, v: u32) {
    b[at..at + 4].copy_from_slice(&v.to_le_bytes());
}

fn put_u64(b: &mut [u8], at: usize, v: u64) {
    b[at..at + 8].copy_from_slice(&v.to_le_bytes());
}

/// `bytes` with the little-endian words `edits` (offset, value) written.
fn edited(bytes: &[u8], edits: &[(usize, u32)]) -> Vec<u8> {
    let mut b = bytes.to_vec();
    for &(at, v) in edits {
        put_u32(&mut b, at, v);
    }
    b
}

/// Limits that never refuse, so that only the header and the length can.
fn unlimited() -> ReadOptions {
    ReadOptions {
        limits: Limits {
            max_width: usize::MAX,
            max_height: usize::MAX,
            max_pixels: usize::MAX,
        },
        ..ReadOptions::default()
    }
}

/// Reads `bytes` as the file `dir/name`.
fn read_as(
    dir: &Path,
    name: &str,
    bytes: &[u8],
    opts: &ReadOptions,
) -> (PathBuf, Result<Vec<EnvMap>, IoError>) {
    let path = dir.join(name);
    std::fs::write(&path, bytes).unwrap();
    let result = read_levels(&path, opts);
    (path, result)
}

/// Asserts that `message` is one line about `path`.
fn assert_one_line_about(message: &str, path: &Path) {
    assert!(
        message.starts_with(&*path.to_string_lossy()),
        "{message:?} does not start with {}",
        path.display()
    );
    assert_eq!(message.lines().count(), 1, "{message:?}");
}

/// Asserts that `bytes`, read as `dir/name`, are refused with one line
/// naming the file that says each of `says`; returns the line.
fn refused(dir: &Path, name: &str, bytes: &[u8], says: &[&str]) -> String {
    let (path, result) = read_as(dir, name, bytes, &ReadOptions::default());
    let message = match result {
        Ok(levels) => panic!(
            "{name}: read as {} levels, not refused (expected {says:?})",
            levels.len()
        ),
        Err(e) => e.to_string(),
    };
    assert_one_line_about(&message, &path);
    for s in says {
        assert!(
            message.contains(s),
            "{name}: {message:?} does not say {s:?}"
        );
    }
    message
}

/// Asserts that `bytes` read as `dir/name` give exactly `want`'s maps.
fn reads_as(dir: &Path, name: &str, bytes: &[u8], want: &[EnvMap]) {
    let (_, result) = read_as(dir, name, bytes, &ReadOptions::default());
    match result {
        Ok(levels) => assert!(levels == want, "{name}: read as other maps"),
        Err(e) => panic!("{name}: {e}"),
    }
}

// ---------------------------------------------------------------------------
// DDS: the header as the library writes it (magic, DDS_HEADER at 4, its
// DDS_PIXELFORMAT at 76, the DX10 header at 128, data at 148).

const DDS_FLAGS: usize = 8;
const DDS_HEIGHT: usize = 12;
const DDS_WIDTH: usize = 16;
const DDS_PITCH: usize = 20;
const DDS_DEPTH: usize = 24;
const DDS_MIP_COUNT: usize = 28;
const DDS_PF_SIZE: usize = 76;
const DDS_PF_FLAGS: usize = 80;
const DDS_FOURCC: usize = 84;
const DDS_BIT_COUNT: usize = 88;
const DDS_CAPS: usize = 108;
const DDS_CAPS2: usize = 112;
const DX10_FORMAT: usize = 128;
const DX10_DIMENSION: usize = 132;
const DX10_MISC: usize = 136;
const DX10_ARRAY: usize = 140;
const DX10_MISC2: usize = 144;
const DX10_END: usize = 148;
/// CAPS | HEIGHT | WIDTH | PITCH | PIXELFORMAT | MIPMAPCOUNT, as written.
const WRITTEN_FLAGS: u32 = 0x2_100F;
/// COMPLEX | TEXTURE | MIPMAP, as written for a chain.
const WRITTEN_CAPS: u32 = 0x40_1008;

/// The same cube under a legacy header: the D3D9 FourCC of the DX10
/// format (113 for half, 116 for float), without the DX10 header.
fn dds_legacy(dx10: &[u8]) -> Vec<u8> {
    let four_cc = if get_u32(dx10, DX10_FORMAT) == 10 {
        113
    } else {
        116
    };
    let mut b = edited(&dx10[..128], &[(DDS_FOURCC, four_cc)]);
    b.extend_from_slice(&dx10[DX10_END..]);
    b
}

#[test]
fn dds_with_sides_of_zero_is_refused_not_read_as_1x1() {
    let tmp = tempfile::tempdir().unwrap();
    let base = written("dds", TexelFormat::Rgba16F, 1, 1);
    let zero = edited(&base, &[(DDS_WIDTH, 0), (DDS_HEIGHT, 0)]);
    refused(tmp.path(), "zero.dds", &zero, &["dwWidth 0", "dwHeight 0"]);
    let zero_width = edited(&base, &[(DDS_WIDTH, 0)]);
    refused(tmp.path(), "zero_width.dds", &zero_width, &["dwWidth 0"]);
}

#[test]
fn dds_with_a_dx10_header_under_a_legacy_fourcc_is_refused() {
    let tmp = tempfile::tempdir().unwrap();
    let base = written("dds", TexelFormat::Rgba16F, 4, 3);
    // Read with the legacy layout the DX10 header's 20 bytes would be
    // texels and the last 20 bytes left over.
    let relabelled = edited(&base, &[(DDS_FOURCC, 113)]);
    refused(
        tmp.path(),
        "relabelled.dds",
        &relabelled,
        &["bytes past the data"],
    );
    let relabelled = edited(
        &written("dds", TexelFormat::Rgba32F, 2, 2),
        &[(DDS_FOURCC, 116)],
    );
    refused(
        tmp.path(),
        "relabelled_116.dds",
        &relabelled,
        &["bytes past"],
    );
    // Without the DX10 header the same file is a good legacy one.
    let want = read_levels_of(tmp.path(), "dds", &base);
    reads_as(tmp.path(), "legacy.dds", &dds_legacy(&base), &want);
}

#[test]
fn dds_sides_that_disagree_with_the_data_are_refused() {
    let tmp = tempfile::tempdir().unwrap();
    let base = written("dds", TexelFormat::Rgba16F, 16, 1);
    for (name, side, levels) in [
        ("as8", 8, 1),
        ("as1", 1, 1),
        ("as8x2", 8, 2),
        ("as4x3", 4, 3),
    ] {
        let mut edits = vec![(DDS_WIDTH, side), (DDS_HEIGHT, side), (DDS_PITCH, 8 * side)];
        edits.push((DDS_MIP_COUNT, levels));
        if levels > 1 {
            edits.push((DDS_CAPS, WRITTEN_CAPS));
        }
        let b = edited(&base, &edits);
        refused(tmp.path(), &format!("{name}.dds"), &b, &["bytes past"]);
    }
    // A 16-side file that claims all five levels ends early.
    let b = edited(&base, &[(DDS_MIP_COUNT, 5), (DDS_CAPS, WRITTEN_CAPS)]);
    refused(tmp.path(), "as16x5.dds", &b, &["truncated", "need"]);
}

/// Header words set to values that disagree with the rest, and what the
/// error says.
type EditCase = (&'static str, Vec<(usize, u32)>, &'static str);

/// One header field set to a value that disagrees with the rest.
type FieldCase = (&'static str, Vec<(usize, u32)>, &'static [&'static str]);

#[test]
fn dds_header_fields_that_disagree_are_refused_naming_the_field() {
    let tmp = tempfile::tempdir().unwrap();
    let base = written("dds", TexelFormat::Rgba16F, 4, 3);
    let f = WRITTEN_FLAGS;
    let cases: Vec<FieldCase> = vec![
        ("size", vec![(4, 123)], &["dwSize 123", "124"]),
        ("pf_size", vec![(DDS_PF_SIZE, 0)], &["ddspf.dwSize 0", "32"]),
        ("no_width", vec![(DDS_FLAGS, f & !0x4)], &["DDSD_WIDTH"]),
        ("no_height", vec![(DDS_FLAGS, f & !0x2)], &["DDSD_HEIGHT"]),
        (
            "flag_bit",
            vec![(DDS_FLAGS, f | 0x10)],
            &["dwFlags 0x2101f"],
        ),
        (
            "depth_flag",
            vec![(DDS_FLAGS, f | 0x80_0000)],
            &["DDSD_DEPTH"],
        ),
        (
            "pitch_and_linear",
            vec![(DDS_FLAGS, f | 0x8_0000)],
            &["both DDSD_PITCH and DDSD_LINEARSIZE"],
        ),
        (
            "pitch",
            vec![(DDS_PITCH, 31)],
            &["dwPitchOrLinearSize 31", "32 bytes"],
        ),
        (
            "linear_size",
            vec![(DDS_FLAGS, (f & !0x8) | 0x8_0000), (DDS_PITCH, 32)],
            &["dwPitchOrLinearSize 32 with DDSD_LINEARSIZE", "128 bytes"],
        ),
        ("depth", vec![(DDS_DEPTH, 2)], &["dwDepth 2"]),
        (
            "mip_count_0",
            vec![(DDS_MIP_COUNT, 0)],
            &["dwMipMapCount 0"],
        ),
        (
            "mip_count_past_1x1",
            vec![(DDS_MIP_COUNT, 4)],
            &["dwMipMapCount 4", "1 to 3"],
        ),
        (
            "mip_count_2_of_3",
            vec![(DDS_MIP_COUNT, 2)],
            &["bytes past"],
        ),
        (
            "mip_count_without_flag",
            vec![(DDS_FLAGS, f & !0x2_0000)],
            &["dwMipMapCount 3", "lacks DDSD_MIPMAPCOUNT"],
        ),
        (
            "no_mipmap_caps",
            vec![(DDS_CAPS, WRITTEN_CAPS & !0x40_0000)],
            &["lacks DDSCAPS_MIPMAP"],
        ),
        (
            "no_texture_caps",
            vec![(DDS_CAPS, WRITTEN_CAPS & !0x1000)],
            &["lacks DDSCAPS_TEXTURE"],
        ),
        (
            "no_complex_caps",
            vec![(DDS_CAPS, WRITTEN_CAPS & !0x8)],
            &["lacks DDSCAPS_COMPLEX"],
        ),
        (
            "caps_bit",
            vec![(DDS_CAPS, WRITTEN_CAPS | 0x2)],
            &["dwCaps 0x40100a"],
        ),
        ("no_cube", vec![(DDS_CAPS2, 0)], &["lacks DDSCAPS2_CUBEMAP"]),
        (
            "volume",
            vec![(DDS_CAPS2, 0x20_FE00)],
            &["dwCaps2 0x20fe00"],
        ),
        ("caps2_bit", vec![(DDS_CAPS2, 0xFE01)], &["dwCaps2 0xfe01"]),
        (
            "rgb_with_fourcc",
            vec![(DDS_PF_FLAGS, 0x44)],
            &["ddspf.dwFlags 0x44", "contradict"],
        ),
        (
            "no_fourcc",
            vec![(DDS_PF_FLAGS, 0x40)],
            &["without DDPF_FOURCC"],
        ),
        (
            "bit_count",
            vec![(DDS_BIT_COUNT, 32)],
            &["ddspf.dwRGBBitCount 32", "expected 64 or 0"],
        ),
        (
            "fourcc",
            vec![(DDS_FOURCC, u32::from_le_bytes(*b"DXT1"))],
            &["ddspf.dwFourCC", "DXT1"],
        ),
        ("dxgi_format", vec![(DX10_FORMAT, 28)], &["dxgiFormat 28"]),
        (
            "dimension_1d",
            vec![(DX10_DIMENSION, 2)],
            &["resourceDimension 2"],
        ),
        (
            "dimension_7",
            vec![(DX10_DIMENSION, 7)],
            &["resourceDimension 7"],
        ),
        (
            "not_cube",
            vec![(DX10_MISC, 0)],
            &["miscFlag 0x0", "TEXTURECUBE"],
        ),
        ("misc_bit", vec![(DX10_MISC, 0x5)], &["miscFlag 0x5"]),
        ("array_0", vec![(DX10_ARRAY, 0)], &["arraySize 0"]),
        ("array_2", vec![(DX10_ARRAY, 2)], &["arraySize 2"]),
        ("alpha_mode", vec![(DX10_MISC2, 5)], &["miscFlags2 0x5"]),
        (
            "not_square",
            vec![(DDS_WIDTH, 8)],
            &["dwWidth 8 and dwHeight 4 differ"],
        ),
        ("magic", vec![(0, u32::from_le_bytes(*b"DDS!"))], &["magic"]),
    ];
    for (name, edits, says) in &cases {
        refused(
            tmp.path(),
            &format!("{name}.dds"),
            &edited(&base, edits),
            says,
        );
    }
    let faces = [
        "POSITIVEX",
        "NEGATIVEX",
        "POSITIVEY",
        "NEGATIVEY",
        "POSITIVEZ",
        "NEGATIVEZ",
    ];
    for (k, face) in faces.iter().enumerate() {
        let b = edited(&base, &[(DDS_CAPS2, 0xFE00 & !(0x400 << k))]);
        let says = format!("lacks DDSCAPS2_CUBEMAP_{face}");
        refused(tmp.path(), &format!("face_{k}.dds"), &b, &[&says]);
    }
    // The length: one byte more or less than the header announces.
    let mut longer = base.clone();
    longer.push(0);
    refused(tmp.path(), "longer.dds", &longer, &["bytes past"]);
    refused(
        tmp.path(),
        "shorter.dds",
        &base[..base.len() - 1],
        &["truncated"],
    );
    refused(
        tmp.path(),
        "header_only.dds",
        &base[..100],
        &["truncated", "128"],
    );
    // The legacy header's bit count against its FourCC.
    let legacy = dds_legacy(&base);
    let b = edited(&legacy, &[(DDS_BIT_COUNT, 128)]);
    refused(
        tmp.path(),
        "legacy_bits.dds",
        &b,
        &["ddspf.dwRGBBitCount 128", "FourCC 113"],
    );
}

#[test]
fn dds_headers_that_agree_still_read() {
    let tmp = tempfile::tempdir().unwrap();
    let base = written("dds", TexelFormat::Rgba16F, 4, 3);
    let want = read_levels_of(tmp.path(), "dds", &base);
    let f = WRITTEN_FLAGS;
    let variants: [(&str, Vec<(usize, u32)>); 8] = [
        ("written", vec![]),
        ("bit_count_64", vec![(DDS_BIT_COUNT, 64)]),
        ("alpha_pixels", vec![(DDS_PF_FLAGS, 0x5)]),
        ("depth_1", vec![(DDS_DEPTH, 1)]),
        ("no_pitch", vec![(DDS_FLAGS, f & !0x8), (DDS_PITCH, 0)]),
        (
            "linear_size",
            vec![(DDS_FLAGS, (f & !0x8) | 0x8_0000), (DDS_PITCH, 128)],
        ),
        // Microsoft: readers should not rely on DDSD_CAPS and
        // DDSD_PIXELFORMAT being set.
        ("no_caps_flags", vec![(DDS_FLAGS, f & !0x1001)]),
        ("alpha_mode_4", vec![(DX10_MISC2, 4)]),
    ];
    for (name, edits) in &variants {
        reads_as(
            tmp.path(),
            &format!("{name}.dds"),
            &edited(&base, edits),
            &want,
        );
    }
    reads_as(tmp.path(), "legacy.dds", &dds_legacy(&base), &want);
    // One level, no mipmap caps.
    let one = written("dds", TexelFormat::Rgba32F, 2, 1);
    assert_eq!(get_u32(&one, DDS_CAPS) & 0x40_0000, 0);
    reads_as(tmp.path(), "one.dds", &one, &chain(2, 1));
}

#[test]
fn dds_huge_sides_fail_from_the_header_not_by_allocation() {
    let tmp = tempfile::tempdir().unwrap();
    let base = written("dds", TexelFormat::Rgba16F, 1, 1);
    assert!(base.len() < 1024);
    for side in [65536, 1 << 20, u32::MAX] {
        let b = edited(
            &base,
            &[(DDS_WIDTH, side), (DDS_HEIGHT, side), (DDS_PITCH, 0)],
        );
        let b = edited(&b, &[(DDS_FLAGS, WRITTEN_FLAGS & !0x8)]);
        // The default limits refuse it as too large, from the header.
        let message = refused(tmp.path(), "huge.dds", &b, &[]);
        assert!(message.contains("exceeds the size limit"), "{message}");
        // Without limits, its length refuses it, before allocating.
        let start = Instant::now();
        let (path, result) = read_as(tmp.path(), "huge.dds", &b, &unlimited());
        let message = result.expect_err("a 1 KB file is no huge cube").to_string();
        assert_one_line_about(&message, &path);
        assert!(message.contains("truncated"), "{message}");
        assert!(start.elapsed() < Duration::from_secs(1));
    }
}

// ---------------------------------------------------------------------------
// KTX2: the header words at 12, the index at 48, the level index at 80,
// then the data format descriptor, the key-value data and the levels.

const KTX_VK_FORMAT: usize = 12;
const KTX_TYPE_SIZE: usize = 16;
const KTX_WIDTH: usize = 20;
const KTX_HEIGHT: usize = 24;
const KTX_DEPTH: usize = 28;
const KTX_LAYERS: usize = 32;
const KTX_FACES: usize = 36;
const KTX_LEVELS: usize = 40;
const KTX_SCHEME: usize = 44;
const KTX_DFD_OFFSET: usize = 48;
const KTX_DFD_LENGTH: usize = 52;
const KTX_KVD_OFFSET: usize = 56;
const KTX_KVD_LENGTH: usize = 60;
const KTX_SGD_OFFSET: usize = 64;
const KTX_SGD_LENGTH: usize = 72;
const KTX_LEVEL_INDEX: usize = 80;

const FORMATS: [TexelFormat; 3] = [
    TexelFormat::Rgba32F,
    TexelFormat::Rgba16F,
    TexelFormat::Rgb9e5,
];

/// The level index entry of level `m`: offset, length, uncompressed length.
fn level_entry(m: usize) -> usize {
    KTX_LEVEL_INDEX + 24 * m
}

/// The alignment of levels in a KTX2 file of `vk_format`: lcm(texel, 4).
fn ktx2_align(b: &[u8]) -> usize {
    match get_u32(b, KTX_VK_FORMAT) {
        109 => 16,
        97 => 8,
        _ => 4,
    }
}

/// A KTX2 file as the library writes it with its key-value data replaced
/// by the raw bytes `kvd`: the index and the level index moved to match,
/// the levels' bytes unchanged, padding zero.
fn with_kvd(ktx2: &[u8], kvd: &[u8]) -> Vec<u8> {
    let count = get_u32(ktx2, KTX_LEVELS).max(1) as usize;
    let dfd_end = (get_u32(ktx2, KTX_DFD_OFFSET) + get_u32(ktx2, KTX_DFD_LENGTH)) as usize;
    let align = ktx2_align(ktx2);
    let mut out = ktx2[..dfd_end].to_vec();
    let kvd_offset = if kvd.is_empty() { 0 } else { dfd_end as u32 };
    put_u32(&mut out, KTX_KVD_OFFSET, kvd_offset);
    put_u32(&mut out, KTX_KVD_LENGTH, kvd.len() as u32);
    out.extend_from_slice(kvd);
    for m in (0..count).rev() {
        let offset = get_u64(ktx2, level_entry(m)) as usize;
        let len = get_u64(ktx2, level_entry(m) + 8) as usize;
        out.resize(out.len().next_multiple_of(align), 0);
        let at = out.len() as u64;
        put_u64(&mut out, level_entry(m), at);
        out.extend_from_slice(&ktx2[offset..offset + len]);
    }
    out
}

/// One key-value entry: its length, the key, NUL, the value, padding.
fn kv(key: &[u8], value: &[u8]) -> Vec<u8> {
    let mut out = ((key.len() + 1 + value.len()) as u32)
        .to_le_bytes()
        .to_vec();
    out.extend_from_slice(key);
    out.push(0);
    out.extend_from_slice(value);
    out.resize(out.len().next_multiple_of(4), 0);
    out
}

fn writer_entry() -> Vec<u8> {
    kv(b"KTXwriter", b"lightprobe test\0")
}

#[test]
fn ktx2_descriptor_fields_are_checked_against_vk_format() {
    let tmp = tempfile::tempdir().unwrap();
    for format in FORMATS {
        let base = written("ktx2", format, 4, 3);
        let d = get_u32(&base, KTX_DFD_OFFSET) as usize;
        let samples = (get_u32(&base, KTX_DFD_LENGTH) as usize - 28) / 16;
        // (name, byte offset, new value of the byte or word, says)
        let mut byte_cases: Vec<(String, usize, u8, String)> = vec![
            ("model".into(), d + 12, 2, "colorModel 2".into()),
            ("primaries".into(), d + 13, 200, "colorPrimaries 200".into()),
            ("transfer".into(), d + 14, 2, "transferFunction 2".into()),
            ("flags".into(), d + 15, 2, "flags 0x2".into()),
        ];
        for k in 0..4 {
            byte_cases.push((
                format!("dim{k}"),
                d + 16 + k,
                3,
                format!("texelBlockDimension{k} 3"),
            ));
        }
        let plane0 = base[d + 20];
        byte_cases.push((
            "plane0".into(),
            d + 20,
            plane0 + 4,
            format!("bytesPlane0 {}", plane0 + 4),
        ));
        for k in 1..8 {
            byte_cases.push((
                format!("plane{k}"),
                d + 20 + k,
                1,
                format!("bytesPlane{k} 1"),
            ));
        }
        for s in 0..samples {
            let at = d + 28 + 16 * s;
            let (length, channel) = (base[at + 2], base[at + 3]);
            byte_cases.push((
                format!("s{s}_offset"),
                at,
                base[at] ^ 1,
                format!("sample {s} bitOffset"),
            ));
            byte_cases.push((
                format!("s{s}_length"),
                at + 2,
                length ^ 1,
                format!("sample {s} bitLength"),
            ));
            byte_cases.push((
                format!("s{s}_channel"),
                at + 3,
                channel ^ 0x1,
                format!("sample {s} channelType"),
            ));
            // The LINEAR bit may differ only where a non-linear transfer
            // function requires it; here it may not.
            byte_cases.push((
                format!("s{s}_linear"),
                at + 3,
                channel ^ 0x10,
                format!("sample {s} qualifiers"),
            ));
            byte_cases.push((
                format!("s{s}_float"),
                at + 3,
                channel ^ 0x80,
                format!("sample {s} qualifiers"),
            ));
            for k in 0..4 {
                byte_cases.push((
                    format!("s{s}_pos{k}"),
                    at + 4 + k,
                    1,
                    format!("sample {s} samplePosition{k} 1"),
                ));
            }
            byte_cases.push((
                format!("s{s}_lower"),
                at + 8,
                base[at + 8] ^ 1,
                format!("sample {s} sampleLower"),
            ));
            byte_cases.push((
                format!("s{s}_upper"),
                at + 12,
                base[at + 12] ^ 1,
                format!("sample {s} sampleUpper"),
            ));
        }
        for (name, at, value, says) in &byte_cases {
            let mut b = base.clone();
            b[*at] = *value;
            refused(
                tmp.path(),
                &format!("{format:?}_{name}.ktx2"),
                &b,
                &["descriptor", says],
            );
        }
        let word = |at: usize, v: u32| edited(&base, &[(at, v)]);
        let total = get_u32(&base, d);
        let block = get_u32(&base, d + 8);
        let word_cases: [(&str, Vec<u8>, &str); 6] = [
            ("total", word(d, total + 16), "dfdTotalSize"),
            ("vendor", word(d + 4, 1), "vendorId 1"),
            ("type", word(d + 4, 1 << 17), "descriptorType 1"),
            (
                "version",
                word(d + 8, block & 0xFFFF_0000),
                "versionNumber 0",
            ),
            (
                "block_size",
                word(d + 8, block - (16 << 16)),
                "descriptorBlockSize",
            ),
            (
                "block_size_odd",
                word(d + 8, block + (4 << 16)),
                "descriptorBlockSize",
            ),
        ];
        for (name, b, says) in &word_cases {
            refused(
                tmp.path(),
                &format!("{format:?}_{name}.ktx2"),
                b,
                &["descriptor", says],
            );
        }
        // Primaries other than BT.709 would be read unconverted.
        let mut b = base.clone();
        b[d + 13] = 4;
        refused(
            tmp.path(),
            "bt2020.ktx2",
            &b,
            &["unsupported", "colorPrimaries 4 (BT.2020)"],
        );
        // Unspecified primaries and premultiplied alpha change nothing.
        let want = read_levels_of(tmp.path(), "ktx2", &base);
        for (at, value) in [(d + 13, 0u8), (d + 15, 1)] {
            let mut b = base.clone();
            b[at] = value;
            reads_as(tmp.path(), "allowed.ktx2", &b, &want);
        }
    }
}

/// The maps of `bytes`, read as a `.ext` file in `dir`.
fn read_levels_of(dir: &Path, ext: &str, bytes: &[u8]) -> Vec<EnvMap> {
    let name = format!("reference.{ext}");
    let (_, result) = read_as(dir, &name, bytes, &ReadOptions::default());
    result.unwrap()
}

#[test]
fn ktx2_key_value_data_is_checked_entry_by_entry() {
    let tmp = tempfile::tempdir().unwrap();
    let base = written_with(
        "ktx2",
        TexelFormat::Rgba16F,
        4,
        3,
        &[("lightprobe.levels", "[1, 2, 3]")],
    );
    let want = read_levels_of(tmp.path(), "ktx2", &base);
    let w = writer_entry();
    let join = |entries: &[Vec<u8>]| entries.concat();
    let raw = |len: u32, rest: &[u8]| {
        let mut e = len.to_le_bytes().to_vec();
        e.extend_from_slice(rest);
        e
    };
    // Files whose key-value data follows every rule: the maps are the same.
    let good: [(&str, Vec<u8>); 6] = [
        ("none", Vec::new()),
        ("writer", w.clone()),
        (
            "custom",
            join(&[w.clone(), kv(b"a", b"\xFF\x00binary"), kv(b"b", b"")]),
        ),
        (
            "orientation",
            join(&[kv(b"KTXorientation", b"rd\0"), w.clone()]),
        ),
        ("swizzle", join(&[kv(b"KTXswizzle", b"rgb1\0"), w.clone()])),
        (
            "astc_mode",
            join(&[kv(b"KTXastcDecodeMode", b"rgb9e5\0"), w.clone()]),
        ),
    ];
    for (name, kvd) in &good {
        reads_as(
            tmp.path(),
            &format!("good_{name}.ktx2"),
            &with_kvd(&base, kvd),
            &want,
        );
    }
    let mut padded = join(&[w.clone(), kv(b"ab", b"")]);
    let last = padded.len() - 1;
    padded[last] = 7;
    let bad: Vec<(&str, Vec<u8>, &str)> = vec![
        (
            "unsorted",
            join(&[w.clone(), kv(b"b", b"1"), kv(b"a", b"2")]),
            "key \"a\" sorts before \"b\"",
        ),
        (
            "duplicate",
            join(&[w.clone(), kv(b"a", b"1"), kv(b"a", b"2")]),
            "key \"a\" appears twice",
        ),
        (
            "bom",
            join(&[w.clone(), kv(b"\xEF\xBB\xBFa", b"1")]),
            "byte order mark",
        ),
        (
            "not_utf8",
            join(&[w.clone(), kv(b"a\xFF", b"1")]),
            "is not UTF-8",
        ),
        (
            "empty_key",
            join(&[w.clone(), kv(b"", b"value")]),
            "an empty key",
        ),
        (
            "no_nul",
            join(&[w.clone(), raw(4, b"abcd")]),
            "no NUL terminator",
        ),
        (
            "length_1",
            join(&[w.clone(), raw(1, b"a\0\0\0")]),
            "keyAndValueByteLength 1",
        ),
        (
            "length_past",
            join(&[w.clone(), raw(100, b"a\0\0\0")]),
            "keyAndValueByteLength 100 runs past",
        ),
        ("left_over", join(&[w.clone(), vec![0, 0]]), "2 bytes left"),
        (
            "no_padding",
            join(&[w.clone(), raw(3, b"ab\0")]),
            "padding runs past",
        ),
        ("padding", padded, "valuePadding byte 7"),
        (
            "orientation",
            join(&[kv(b"KTXorientation", b"ru\0"), w.clone()]),
            "KTXorientation \"ru\"",
        ),
        (
            "swizzle",
            join(&[kv(b"KTXswizzle", b"bgra\0"), w.clone()]),
            "KTXswizzle \"bgra\"",
        ),
        (
            "incomplete",
            join(&[kv(b"KTXcubemapIncomplete", b"\x3F"), w.clone()]),
            "KTXcubemapIncomplete",
        ),
        (
            "anim",
            join(&[kv(b"KTXanimData", &[0; 12]), w.clone()]),
            "KTXanimData",
        ),
        (
            "gl_format",
            join(&[kv(b"KTXglFormat", &[0; 12]), w.clone()]),
            "KTXglFormat",
        ),
        (
            "dxgi_format",
            join(&[kv(b"KTXdxgiFormat__", &[0; 4]), w.clone()]),
            "KTXdxgiFormat__",
        ),
        (
            "metal_format",
            join(&[kv(b"KTXmetalPixelFormat", &[0; 4]), w.clone()]),
            "KTXmetalPixelFormat",
        ),
        (
            "reserved",
            join(&[kv(b"KTXfoo", b"1\0"), w.clone()]),
            "key \"KTXfoo\"",
        ),
        (
            "reserved_lower",
            join(&[w.clone(), kv(b"ktxbar", b"1\0")]),
            "key \"ktxbar\"",
        ),
        (
            "writer_no_nul",
            kv(b"KTXwriter", b"lightprobe"),
            "KTXwriter's value",
        ),
        (
            "writer_utf8",
            kv(b"KTXwriter", b"light\xFFprobe\0"),
            "KTXwriter's value",
        ),
    ];
    for (name, kvd, says) in &bad {
        refused(
            tmp.path(),
            &format!("bad_{name}.ktx2"),
            &with_kvd(&base, kvd),
            &[says],
        );
    }
    // The index of the key-value data.
    let kvd_offset = get_u32(&base, KTX_KVD_OFFSET);
    let kvd_len = get_u32(&base, KTX_KVD_LENGTH);
    let cases: [EditCase; 4] = [
        (
            "offset",
            vec![(KTX_KVD_OFFSET, kvd_offset + 4)],
            "kvdByteOffset",
        ),
        (
            "offset_without_length",
            vec![(KTX_KVD_LENGTH, 0)],
            "with kvdByteLength 0",
        ),
        (
            "longer",
            vec![(KTX_KVD_LENGTH, kvd_len + 4)],
            "key-value entry 2: keyAndValueByteLength 0",
        ),
        (
            "shorter",
            vec![(KTX_KVD_LENGTH, kvd_len - 4)],
            "end of the key-value data",
        ),
    ];
    for (name, edits, says) in &cases {
        refused(
            tmp.path(),
            &format!("kvd_{name}.ktx2"),
            &edited(&base, edits),
            &[says],
        );
    }
}

#[test]
fn ktx2_header_index_and_levels_are_checked() {
    let tmp = tempfile::tempdir().unwrap();
    let base = written("ktx2", TexelFormat::Rgba16F, 4, 3);
    let dfd_offset = get_u32(&base, KTX_DFD_OFFSET);
    let dfd_len = get_u32(&base, KTX_DFD_LENGTH);
    let kvd_offset = get_u32(&base, KTX_KVD_OFFSET);
    let level = |m: usize, k: usize| get_u64(&base, level_entry(m) + 8 * k);
    let cases: Vec<EditCase> = vec![
        (
            "type_size_4",
            vec![(KTX_TYPE_SIZE, 4)],
            "typeSize 4 (vkFormat 97",
        ),
        ("type_size_1", vec![(KTX_TYPE_SIZE, 1)], "typeSize 1"),
        (
            "width_0",
            vec![(KTX_WIDTH, 0), (KTX_HEIGHT, 0)],
            "pixelWidth 0",
        ),
        (
            "height",
            vec![(KTX_HEIGHT, 8)],
            "pixelWidth 4 and pixelHeight 8 differ",
        ),
        ("depth", vec![(KTX_DEPTH, 1)], "pixelDepth 1"),
        ("layers", vec![(KTX_LAYERS, 2)], "layerCount 2"),
        ("faces_1", vec![(KTX_FACES, 1)], "faceCount 1"),
        ("faces_5", vec![(KTX_FACES, 5)], "faceCount 5"),
        ("levels_past_1x1", vec![(KTX_LEVELS, 4)], "levelCount 4"),
        ("levels_2_of_3", vec![(KTX_LEVELS, 2)], "dfdByteOffset"),
        (
            "basis",
            vec![(KTX_SCHEME, 1)],
            "supercompressionScheme 1 (BasisLZ)",
        ),
        (
            "zstd",
            vec![(KTX_SCHEME, 2)],
            "supercompressionScheme 2 (Zstandard)",
        ),
        (
            "zlib",
            vec![(KTX_SCHEME, 3)],
            "supercompressionScheme 3 (ZLIB)",
        ),
        (
            "reserved_scheme",
            vec![(KTX_SCHEME, 4)],
            "supercompressionScheme 4 is reserved",
        ),
        (
            "vendor_scheme",
            vec![(KTX_SCHEME, 0x1_0000)],
            "vendor scheme",
        ),
        (
            "dfd_offset",
            vec![(KTX_DFD_OFFSET, dfd_offset + 4)],
            "dfdByteOffset",
        ),
        (
            "dfd_length",
            vec![(KTX_DFD_LENGTH, dfd_len + 16)],
            "dfdByteLength",
        ),
        ("sgd_offset", vec![(KTX_SGD_OFFSET, 8)], "sgdByteOffset 8"),
        ("sgd_length", vec![(KTX_SGD_LENGTH, 8)], "sgdByteLength 8"),
        (
            "kvd_offset",
            vec![(KTX_KVD_OFFSET, kvd_offset - 4)],
            "kvdByteOffset",
        ),
        ("vk_format", vec![(KTX_VK_FORMAT, 37)], "vkFormat 37"),
    ];
    for (name, edits, says) in &cases {
        refused(
            tmp.path(),
            &format!("{name}.ktx2"),
            &edited(&base, edits),
            &[says],
        );
    }
    let level_cases: [(&str, usize, u64, &str); 6] = [
        (
            "level0_offset",
            level_entry(0),
            level(0, 0) + 8,
            "level 0 byteOffset",
        ),
        (
            "level2_unaligned",
            level_entry(2),
            level(2, 0) + 4,
            "level 2 byteOffset",
        ),
        (
            "level0_outside",
            level_entry(0),
            1 << 40,
            "level 0 byteOffset",
        ),
        (
            "level0_first",
            level_entry(0),
            level(2, 0),
            "level 0 byteOffset",
        ),
        (
            "level1_length",
            level_entry(1) + 8,
            2 * level(1, 1),
            "level 1 byteLength",
        ),
        (
            "level1_uncompressed",
            level_entry(1) + 16,
            level(1, 1) - 8,
            "level 1 uncompressedByteLength",
        ),
    ];
    for (name, at, value, says) in &level_cases {
        let mut b = base.clone();
        put_u64(&mut b, *at, *value);
        refused(tmp.path(), &format!("{name}.ktx2"), &b, &[says]);
    }
    let mut longer = base.clone();
    longer.push(0);
    refused(tmp.path(), "longer.ktx2", &longer, &["bytes past"]);
    refused(
        tmp.path(),
        "shorter.ktx2",
        &base[..base.len() - 1],
        &["truncated"],
    );
    // Padding before the first level is zero.
    for format in FORMATS {
        let b = written("ktx2", format, 4, 3);
        let kvd_end = (get_u32(&b, KTX_KVD_OFFSET) + get_u32(&b, KTX_KVD_LENGTH)) as usize;
        let first = get_u64(&b, level_entry(2)) as usize;
        if kvd_end < first {
            let mut b = b.clone();
            b[first - 1] = 1;
            refused(tmp.path(), "padding.ktx2", &b, &["mipPadding byte 1"]);
        }
    }
    // typeSize of each format.
    for (format, wrong) in [(TexelFormat::Rgba32F, 2), (TexelFormat::Rgb9e5, 1)] {
        let b = edited(&written("ktx2", format, 2, 1), &[(KTX_TYPE_SIZE, wrong)]);
        refused(
            tmp.path(),
            "type_size.ktx2",
            &b,
            &[&format!("typeSize {wrong}")],
        );
    }
    // layerCount 1 (an array of one cube: the same bytes) and levelCount 0
    // (one level, the rest for the loader to make) read as written.
    let want = read_levels_of(tmp.path(), "ktx2", &base);
    reads_as(
        tmp.path(),
        "layers_1.ktx2",
        &edited(&base, &[(KTX_LAYERS, 1)]),
        &want,
    );
    let one = written("ktx2", TexelFormat::Rgba16F, 4, 1);
    let want = read_levels_of(tmp.path(), "ktx2", &one);
    reads_as(
        tmp.path(),
        "levels_0.ktx2",
        &edited(&one, &[(KTX_LEVELS, 0)]),
        &want,
    );
}

#[test]
fn ktx2_huge_sides_fail_from_the_header_not_by_allocation() {
    let tmp = tempfile::tempdir().unwrap();
    let base = written("ktx2", TexelFormat::Rgba16F, 1, 1);
    assert!(base.len() < 1024);
    for side in [65536u32, 1 << 20, u32::MAX] {
        let mut b = edited(&base, &[(KTX_WIDTH, side), (KTX_HEIGHT, side)]);
        let len = ((side as u128).pow(2) * 48).min(u64::MAX as u128) as u64;
        put_u64(&mut b, level_entry(0) + 8, len);
        put_u64(&mut b, level_entry(0) + 16, len);
        let message = refused(tmp.path(), "huge.ktx2", &b, &[]);
        assert!(message.contains("exceeds the size limit"), "{message}");
        let start = Instant::now();
        let (path, result) = read_as(tmp.path(), "huge.ktx2", &b, &unlimited());
        let message = result.expect_err("a 1 KB file is no huge cube").to_string();
        assert_one_line_about(&message, &path);
        assert!(
            message.contains("truncated") || message.contains("byteLength"),
            "{message}"
        );
        assert!(start.elapsed() < Duration::from_secs(1));
    }
}

#[test]
fn files_the_library_and_cmft_write_still_read() {
    let tmp = tempfile::tempdir().unwrap();
    for ext in ["ktx2", "dds"] {
        for format in FORMATS {
            if ext == "dds" && format == TexelFormat::Rgb9e5 {
                continue;
            }
            for n in [1usize, 2, 3, 5, 8] {
                let most = (usize::BITS - n.leading_zeros()) as usize;
                for count in 1..=most {
                    let path = tmp.path().join(format!("c_{n}_{count}.{ext}"));
                    let keys = [("lightprobe.levels".to_string(), "[]".to_string())];
                    write_levels(&chain(n, count), &path, format, &keys).unwrap();
                    let levels = read_levels(&path, &ReadOptions::default())
                        .unwrap_or_else(|e| panic!("{format:?}: {e}"));
                    let sides: Vec<usize> = levels.iter().map(|l| l.grid().side()).collect();
                    let want: Vec<usize> = (0..count).map(|m| (n >> m).max(1)).collect();
                    assert_eq!(sides, want);
                    if format == TexelFormat::Rgba32F {
                        assert!(levels == chain(n, count));
                    }
                }
                // A chain past 1x1 is no chain either container can hold.
                let path = tmp.path().join(format!("past.{ext}"));
                let e = write_levels(&chain(n, most + 1), &path, format, &[]).unwrap_err();
                assert!(e.to_string().contains("a chain ends at 1x1"), "{e}");
                assert!(!path.exists());
            }
        }
    }
    let cmft = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/venice_cmft_cube64.dds");
    assert_eq!(
        read_levels(&cmft, &ReadOptions::default()).unwrap().len(),
        7
    );
}

// ---------------------------------------------------------------------------
// The regression corpus: mutants that were read as garbage before the
// readers checked their headers.

const CORPUS: &str = "tests/data/hostile/containers";

/// (file, its bytes as made from the library's own output, what the
/// error says).
fn corpus() -> Vec<(&'static str, Vec<u8>, &'static str)> {
    let half = TexelFormat::Rgba16F;
    let dds4 = written("dds", half, 4, 1);
    let ktx2 = written("ktx2", half, 2, 2);
    let d = get_u32(&ktx2, KTX_DFD_OFFSET) as usize;
    let byte = |at: usize, v: u8| {
        let mut b = ktx2.clone();
        b[at] = v;
        b
    };
    let dds43 = base("dds", half, 4, 3, false).bytes;
    let ktx2_43 = base("ktx2", half, 4, 3, false).bytes;
    let ktx2_float = base("ktx2", TexelFormat::Rgba32F, 2, 2, false).bytes;
    let doubled = |b: &[u8], from: usize, to: usize| {
        let mut b = b.to_vec();
        let run = b[from..to].to_vec();
        b.splice(to..to, run);
        b
    };
    let offset = |m: usize, at: u64| {
        let mut b = ktx2_float.clone();
        put_u64(&mut b, level_entry(m), at);
        b
    };
    let mut padding = kv(b"ab", b"");
    padding[7] = 7;
    vec![
        (
            "dds_sides_of_zero.dds",
            edited(
                &written("dds", half, 1, 1),
                &[(DDS_WIDTH, 0), (DDS_HEIGHT, 0)],
            ),
            "dwWidth 0",
        ),
        (
            "dds_dx10_as_fourcc_113.dds",
            edited(&written("dds", half, 2, 2), &[(DDS_FOURCC, 113)]),
            "bytes past",
        ),
        (
            "dds_side_4_declared_2.dds",
            edited(&dds4, &[(DDS_WIDTH, 2), (DDS_HEIGHT, 2), (DDS_PITCH, 16)]),
            "bytes past",
        ),
        (
            "dds_side_4_declared_1.dds",
            edited(&dds4, &[(DDS_WIDTH, 1), (DDS_HEIGHT, 1), (DDS_PITCH, 8)]),
            "bytes past",
        ),
        (
            "dds_mip_count_2_of_3.dds",
            edited(&written("dds", half, 4, 3), &[(DDS_MIP_COUNT, 2)]),
            "bytes past",
        ),
        ("ktx2_color_model_2.ktx2", byte(d + 12, 2), "colorModel 2"),
        (
            "ktx2_transfer_srgb.ktx2",
            byte(d + 14, 2),
            "transferFunction 2",
        ),
        (
            "ktx2_sample_0_bit_length.ktx2",
            byte(d + 30, 7),
            "sample 0 bitLength 7",
        ),
        (
            "ktx2_type_size_4.ktx2",
            edited(&ktx2, &[(KTX_TYPE_SIZE, 4)]),
            "typeSize 4",
        ),
        (
            "ktx2_keys_unsorted.ktx2",
            with_kvd(
                &ktx2,
                &[writer_entry(), kv(b"b", b"1"), kv(b"a", b"2")].concat(),
            ),
            "sorts before",
        ),
        (
            "ktx2_key_without_nul.ktx2",
            with_kvd(
                &ktx2,
                &[
                    writer_entry(),
                    4u32.to_le_bytes().to_vec(),
                    b"abcd".to_vec(),
                ]
                .concat(),
            ),
            "no NUL terminator",
        ),
        // Found by the sweep below (its mutants 11 and 57 of the DX10
        // half cube, 23 of the half KTX2, 18 and 42 of the float KTX2).
        (
            "dds_bytes_160_to_183_doubled.dds",
            doubled(&dds43, 160, 183),
            "bytes past",
        ),
        (
            "dds_mip_count_0.dds",
            edited(&dds43, &[(DDS_MIP_COUNT, 0)]),
            "dwMipMapCount 0",
        ),
        (
            "ktx2_bytes_456_to_461_doubled.ktx2",
            doubled(&ktx2_43, 456, 461),
            "bytes past",
        ),
        (
            "ktx2_level_1_byte_offset_1.ktx2",
            offset(1, 1),
            "level 1 byteOffset 1 ",
        ),
        (
            "ktx2_level_0_byte_offset_116.ktx2",
            offset(0, 116),
            "level 0 byteOffset 116 ",
        ),
        (
            "ktx2_value_padding_7.ktx2",
            with_kvd(&ktx2, &[writer_entry(), padding].concat()),
            "valuePadding byte 7",
        ),
    ]
}

/// The `prefilter` binary on the cube file `input`, writing into `out`.
fn prefilter_on(input: &Path, out: &Path) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_prefilter"))
        .arg(input)
        .arg("-o")
        .arg(out)
        .args(["--no-irradiance", "--shininess", "1", "--size", "2", "-q"])
        .output()
        .expect("the binary runs")
}

/// Asserts `run` (of `prefilter` on `input`) failed with exit 1 and one
/// `error: ` line naming `input`, without a panic.
fn assert_one_line_failure(run: &std::process::Output, input: &Path) {
    let err = String::from_utf8_lossy(&run.stderr);
    assert_eq!(run.status.code(), Some(1), "{}: {err}", input.display());
    assert_eq!(err.lines().count(), 1, "{}: {err:?}", input.display());
    assert!(err.starts_with("error: "), "{err}");
    assert!(err.contains(&*input.to_string_lossy()), "{err}");
    assert!(!err.contains("panicked"), "{err}");
}

#[test]
fn every_file_of_the_hostile_cube_corpus_is_a_one_line_error() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join(CORPUS);
    let corpus = corpus();
    if std::env::var_os("REPLACE").is_some() {
        std::fs::create_dir_all(&dir).unwrap();
        for (name, bytes, _) in &corpus {
            std::fs::write(dir.join(name), bytes).unwrap();
        }
    }
    let mut on_disk: Vec<String> = std::fs::read_dir(&dir)
        .unwrap_or_else(|e| panic!("{}: {e} (REPLACE=1 makes it)", dir.display()))
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    on_disk.sort();
    let mut listed: Vec<String> = corpus.iter().map(|c| c.0.to_string()).collect();
    listed.sort();
    assert_eq!(on_disk, listed, "every file of {CORPUS} has its case here");
    let tmp = tempfile::tempdir().unwrap();
    for (name, _, says) in &corpus {
        let path = dir.join(name);
        assert!(
            std::fs::metadata(&path).unwrap().len() < 2048,
            "{name} is small"
        );
        let message = read_levels(&path, &ReadOptions::default())
            .map(|_| ())
            .expect_err(name)
            .to_string();
        assert_one_line_about(&message, &path);
        assert!(message.contains(says), "{name}: {message}");
        let out = tmp.path().join(name);
        assert_one_line_failure(&prefilter_on(&path, &out), &path);
    }
}

// ---------------------------------------------------------------------------
// The mutation sweep.

/// A file the library writes (and reads back), and where its texels
/// begin.
struct Base {
    name: String,
    ext: &'static str,
    bytes: Vec<u8>,
    texels_from: usize,
}

fn base(ext: &'static str, texel: TexelFormat, n: usize, count: usize, legacy: bool) -> Base {
    let keys = [("lightprobe.levels", "[10, 20, 30]")];
    let mut bytes = written_with(
        ext,
        texel,
        n,
        count,
        if ext == "ktx2" { &keys } else { &[] },
    );
    if legacy {
        bytes = dds_legacy(&bytes);
    }
    let texels_from = match (ext, legacy) {
        ("ktx2", _) => get_u64(&bytes, level_entry(count - 1)) as usize,
        (_, false) => DX10_END,
        (_, true) => 128,
    };
    let tmp = tempfile::tempdir().unwrap();
    let (_, maps) = read_as(
        tmp.path(),
        &format!("b.{ext}"),
        &bytes,
        &ReadOptions::default(),
    );
    maps.expect("the library reads what it writes");
    Base {
        name: format!(
            "{texel:?}_{n}x{count}{}",
            if legacy { "_legacy" } else { "" }
        ),
        ext,
        bytes,
        texels_from,
    }
}

/// Word values a careless or hostile edit puts in a header field.
fn interesting(rng: &mut crate::common::Rng, was: u32) -> u32 {
    let values = [
        0,
        1,
        2,
        3,
        4,
        6,
        8,
        16,
        32,
        113,
        116,
        0xFF,
        0xFFFF,
        0x1_0000,
        0x7FFF_FFFF,
        0x8000_0000,
        u32::MAX,
        u32::from_le_bytes(*b"DX10"),
        was.wrapping_add(1),
        was.wrapping_sub(1),
        was.wrapping_mul(2),
        was / 2,
        was ^ (1 << (rng.below(32) as u32)),
    ];
    values[rng.below(values.len())]
}

/// One mutant of `b` (whose texels begin at `texels_from`): what was
/// done, and the bytes.
fn mutant(rng: &mut crate::common::Rng, b: &[u8], texels_from: usize) -> (String, Vec<u8>) {
    let len = b.len();
    // Most edits land in the header, where they matter.
    let place = |rng: &mut crate::common::Rng| {
        if rng.below(10) < 7 {
            rng.below(texels_from)
        } else {
            rng.below(len)
        }
    };
    let mut v = b.to_vec();
    match rng.below(6) {
        0 => {
            let at = rng.below(len);
            (format!("cut at {at}"), b[..at].to_vec())
        }
        1 => {
            let (at, bit) = (place(rng), rng.below(8));
            v[at] ^= 1 << bit;
            (format!("bit {bit} of byte {at} flipped"), v)
        }
        2 => {
            let at = place(rng);
            let end = (at + 1 + rng.below(32)).min(len);
            v[at..end].fill(0);
            (format!("bytes {at}..{end} zeroed"), v)
        }
        3 => {
            let at = rng.below(len);
            let end = (at + 1 + rng.below(32)).min(len);
            let run = b[at..end].to_vec();
            v.splice(end..end, run);
            (format!("bytes {at}..{end} doubled"), v)
        }
        4 => {
            let at = 4 * rng.below(texels_from / 4);
            let value = interesting(rng, get_u32(b, at));
            put_u32(&mut v, at, value);
            (format!("word at {at} set to {value:#x}"), v)
        }
        _ => {
            let (at, value) = (place(rng), rng.below(256) as u8);
            v[at] = value;
            (format!("byte {at} set to {value:#x}"), v)
        }
    }
}

/// Why an accepted mutant `bytes` of `base` read as `maps` is wrong, if
/// it is: the maps must be those of the base's header over the mutant's
/// texel bytes (the base's maps when no texel changed), bit for bit.
fn accepted_as(dir: &Path, base: &Base, bytes: &[u8], maps: &[EnvMap]) -> Option<String> {
    if bytes.len() != base.bytes.len() {
        return Some(format!("a file of {} bytes read", bytes.len()));
    }
    let mut reference = base.bytes[..base.texels_from].to_vec();
    reference.extend_from_slice(&bytes[base.texels_from..]);
    let name = format!("reference.{}", base.ext);
    let (_, want) = read_as(dir, &name, &reference, &ReadOptions::default());
    let bits = |l: &[EnvMap]| -> Vec<(Grid, Vec<u32>)> {
        l.iter()
            .map(|m| {
                (
                    m.grid(),
                    m.texels().iter().flatten().map(|v| v.to_bits()).collect(),
                )
            })
            .collect()
    };
    match want {
        Ok(want) if bits(&want) == bits(maps) => None,
        Ok(_) => Some("a header edit read as other maps".to_string()),
        Err(e) => Some(format!(
            "read, but its texels under the base's header are not: {e}"
        )),
    }
}

/// Reads `per_base` mutants of each base through the library: every one
/// gives the base's maps (or, if only texels changed, maps of the same
/// sizes) or a one-line error naming the file, within `PER_MUTANT`, and
/// never panics. Returns the number of mutants, the time taken and a few
/// mutants' files (kept in `dir`) for the binary.
fn sweep(
    dir: &Path,
    bases: &[Base],
    per_base: usize,
    seed: u64,
) -> (usize, Duration, Vec<(PathBuf, bool)>) {
    const PER_MUTANT: Duration = Duration::from_secs(2);
    const FOR_THE_BINARY: usize = 40;
    let mut rng = crate::common::Rng::new(seed);
    let mut failures = Vec::new();
    let mut for_binary = Vec::new();
    let mut total = 0;
    let start = Instant::now();
    for base in bases {
        for k in 0..per_base {
            let (what, bytes) = mutant(&mut rng, &base.bytes, base.texels_from);
            let label = format!("{} mutant {k} ({what})", base.name);
            let path = dir.join(format!("{}_{k}.{}", base.name, base.ext));
            std::fs::write(&path, &bytes).unwrap();
            let t = Instant::now();
            let result = catch_unwind(AssertUnwindSafe(|| {
                read_levels(&path, &ReadOptions::default())
            }));
            let took = t.elapsed();
            let verdict = match &result {
                Err(_) => Some("panicked".to_string()),
                Ok(Err(e)) => {
                    let m = e.to_string();
                    let one_line =
                        m.lines().count() == 1 && m.starts_with(&*path.to_string_lossy());
                    (!one_line).then(|| format!("not one line naming the file: {m:?}"))
                }
                Ok(Ok(maps)) => accepted_as(dir, base, &bytes, maps),
            };
            let verdict = verdict.or_else(|| (took > PER_MUTANT).then(|| format!("took {took:?}")));
            if let Some(why) = verdict {
                failures.push(format!("{label}: {why}"));
                let keep =
                    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/output/hostile_containers");
                std::fs::create_dir_all(&keep).unwrap();
                std::fs::write(keep.join(path.file_name().unwrap()), &bytes).unwrap();
            } else if k % FOR_THE_BINARY == 0 {
                for_binary.push((path.clone(), matches!(result, Ok(Ok(_)))));
            }
            total += 1;
        }
    }
    assert!(
        failures.is_empty(),
        "{} of {total} mutants failed (kept in tests/output/hostile_containers):\n{}",
        failures.len(),
        failures
            .iter()
            .take(30)
            .cloned()
            .collect::<Vec<_>>()
            .join("\n")
    );
    (total, start.elapsed(), for_binary)
}

/// Mutants of each base per format: a few hundred in all.
const PER_BASE: usize = 100;

fn sweep_and_run_the_binary(ext: &'static str, bases: &[Base], seed: u64) {
    let tmp = tempfile::tempdir().unwrap();
    let (count, took, for_binary) = sweep(tmp.path(), bases, PER_BASE, seed);
    println!("{ext}: {count} mutants read in {took:?}");
    assert!(count >= 300);
    // A handful through prefilter: exit 0 when the library reads the
    // mutant (or 1 when the map it holds is refused as an input), exit 1
    // with one line naming it when it does not; never a panic.
    let start = Instant::now();
    for (k, (input, read)) in for_binary.iter().enumerate() {
        let out = tmp.path().join(format!("out_{k}"));
        let run = prefilter_on(input, &out);
        if !(*read && run.status.success()) {
            assert_one_line_failure(&run, input);
            if *read {
                // The library read it; the tool refused what it holds.
                continue;
            }
        }
    }
    println!(
        "{ext}: {} mutants through prefilter in {:?}",
        for_binary.len(),
        start.elapsed()
    );
}

#[test]
fn ktx2_mutants_read_or_fail_in_one_line() {
    let bases = [
        base("ktx2", TexelFormat::Rgba16F, 4, 3, false),
        base("ktx2", TexelFormat::Rgba32F, 2, 2, false),
        base("ktx2", TexelFormat::Rgb9e5, 4, 2, false),
    ];
    sweep_and_run_the_binary("ktx2", &bases, 0x6b74_7832);
}

#[test]
fn dds_mutants_read_or_fail_in_one_line() {
    let bases = [
        base("dds", TexelFormat::Rgba16F, 4, 3, false),
        base("dds", TexelFormat::Rgba32F, 2, 2, false),
        base("dds", TexelFormat::Rgba16F, 4, 3, true),
    ];
    sweep_and_run_the_binary("dds", &bases, 0x6464_7320);
}
