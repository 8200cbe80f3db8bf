//! Hostile KTX2 files: the data format descriptor against `vkFormat`, the
//! key/value data entry by entry, the header, the level index and the
//! levels, huge sides refused from the header.

use super::*;
use lightprobe::io::TexelFormat;
use std::time::{Duration, Instant};

#[test]
fn ktx2_descriptor_fields_are_checked_against_vk_format() {
    let tmp = crate::common::tempdir();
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

#[test]
fn ktx2_key_value_data_is_checked_entry_by_entry() {
    let tmp = crate::common::tempdir();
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
    let tmp = crate::common::tempdir();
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
        // Scheme 2 is read: uncompressed levels called Zstandard are not
        // frames (or not packed as Zstandard levels are).
        ("zstd", vec![(KTX_SCHEME, 2)], "Zstandard"),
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
    let tmp = crate::common::tempdir();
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
