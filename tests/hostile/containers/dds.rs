//! Hostile DDS files: sides of zero or past the data, a DX10 header under
//! a legacy FourCC, header fields that disagree (each refused naming the
//! field), huge sides refused from the header; headers that agree still
//! read.

use super::*;
use lightprobe::io::TexelFormat;
use std::time::{Duration, Instant};

#[test]
fn dds_with_sides_of_zero_is_refused_not_read_as_1x1() {
    let tmp = crate::common::tempdir();
    let base = written("dds", TexelFormat::Rgba16F, 1, 1);
    let zero = edited(&base, &[(DDS_WIDTH, 0), (DDS_HEIGHT, 0)]);
    refused(tmp.path(), "zero.dds", &zero, &["dwWidth 0", "dwHeight 0"]);
    let zero_width = edited(&base, &[(DDS_WIDTH, 0)]);
    refused(tmp.path(), "zero_width.dds", &zero_width, &["dwWidth 0"]);
}

#[test]
fn dds_with_a_dx10_header_under_a_legacy_fourcc_is_refused() {
    let tmp = crate::common::tempdir();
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
    let tmp = crate::common::tempdir();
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

#[test]
fn dds_header_fields_that_disagree_are_refused_naming_the_field() {
    let tmp = crate::common::tempdir();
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
    let tmp = crate::common::tempdir();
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
    let tmp = crate::common::tempdir();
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
