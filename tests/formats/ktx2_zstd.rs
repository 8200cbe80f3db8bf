//! KTX2 Zstandard supercompression (`supercompressionScheme` 2,
//! `prefilter --zstd`): the file parsed here by the KTX 2.0
//! specification's byte offsets and each level's frame by RFC 8478's
//! frame header, the frames inflated by the `zstd` crate against the
//! uncompressed file's own levels, the library reading both to the same
//! maps, hostile files refused in one line, and the bytes the same run
//! after run and at any thread count.

use super::direction_chain;
use crate::common::{assert_one_line_error, prefilter, run_prefilter_ok, s, small_probe};
use lightprobe::envmap::EnvMap;
use lightprobe::io::{
    read_levels, write_levels, write_levels_with, Layout, ReadOptions, TexelFormat, WriteOptions,
    ZstdLevel,
};
use std::path::{Path, PathBuf};

/// Header fields (KTX 2.0 specification, "File Structure"): byte offsets
/// after the 12-byte identifier.
const AT_VK_FORMAT: usize = 12;
const AT_TYPE_SIZE: usize = 16;
const AT_LEVEL_COUNT: usize = 40;
const AT_SCHEME: usize = 44;
const AT_DFD_OFFSET: usize = 48;
const AT_DFD_LENGTH: usize = 52;
const AT_KVD_OFFSET: usize = 56;
const AT_KVD_LENGTH: usize = 60;
const AT_SGD_OFFSET: usize = 64;
const AT_SGD_LENGTH: usize = 72;
const AT_LEVEL_INDEX: usize = 80;
/// RFC 8478 section 3.1.1: a Zstandard frame's magic number.
const ZSTD_MAGIC: u32 = 0xFD2F_B528;

fn u32_at(b: &[u8], at: usize) -> u32 {
    u32::from_le_bytes(b[at..at + 4].try_into().unwrap())
}

fn u64_at(b: &[u8], at: usize) -> u64 {
    u64::from_le_bytes(b[at..at + 8].try_into().unwrap())
}

fn put_u32(b: &mut [u8], at: usize, v: u32) {
    b[at..at + 4].copy_from_slice(&v.to_le_bytes());
}

fn put_u64(b: &mut [u8], at: usize, v: u64) {
    b[at..at + 8].copy_from_slice(&v.to_le_bytes());
}

/// Level `m`'s index entry: byteOffset, byteLength,
/// uncompressedByteLength.
fn entry(b: &[u8], m: usize) -> [u64; 3] {
    std::array::from_fn(|k| u64_at(b, AT_LEVEL_INDEX + 24 * m + 8 * k))
}

/// Level `m`'s stored bytes, by the level index.
fn stored(b: &[u8], m: usize) -> &[u8] {
    let [offset, len, _] = entry(b, m);
    &b[offset as usize..(offset + len) as usize]
}

/// The key-value data's entries (key, value without its NUL).
fn key_values(b: &[u8]) -> Vec<(String, String)> {
    let (at, len) = (
        u32_at(b, AT_KVD_OFFSET) as usize,
        u32_at(b, AT_KVD_LENGTH) as usize,
    );
    let kvd = &b[at..at + len];
    let mut out = Vec::new();
    let mut k = 0;
    while k < kvd.len() {
        let n = u32_at(kvd, k) as usize;
        let pair = &kvd[k + 4..k + 4 + n];
        let nul = pair.iter().position(|&c| c == 0).unwrap();
        let value = &pair[nul + 1..pair.len() - 1];
        out.push((
            String::from_utf8(pair[..nul].to_vec()).unwrap(),
            String::from_utf8(value.to_vec()).unwrap(),
        ));
        k += 4 + n.next_multiple_of(4);
    }
    out
}

/// RFC 8478 section 3.1.1.1: a frame's header fields, from its
/// descriptor byte: (single segment, checksum, dictionary id bytes,
/// content size if present, header length).
fn frame_header(frame: &[u8]) -> (bool, bool, usize, Option<u64>, usize) {
    assert_eq!(u32_at(frame, 0), ZSTD_MAGIC, "not a Zstandard frame");
    let fhd = frame[4];
    let fcs_flag = fhd >> 6;
    let single = fhd & 0x20 != 0;
    assert_eq!(fhd & 0x08, 0, "the reserved bit is set");
    let checksum = fhd & 0x04 != 0;
    let did_bytes = [0, 1, 2, 4][(fhd & 3) as usize];
    let fcs_bytes = match (fcs_flag, single) {
        (0, false) => 0,
        (0, true) => 1,
        (1, _) => 2,
        (2, _) => 4,
        _ => 8,
    };
    let at = 5 + usize::from(!single) + did_bytes;
    let size = match fcs_bytes {
        0 => None,
        1 => Some(u64::from(frame[at])),
        2 => Some(u64::from(u16::from_le_bytes([frame[at], frame[at + 1]])) + 256),
        4 => Some(u64::from(u32_at(frame, at))),
        _ => Some(u64_at(frame, at)),
    };
    (single, checksum, did_bytes, size, at + fcs_bytes)
}

fn zstd(level: i64) -> Option<ZstdLevel> {
    Some(ZstdLevel::new(level).unwrap())
}

/// Writes `chain` as `name`, levels compressed at `level` when given.
fn write(
    dir: &Path,
    name: &str,
    chain: &[EnvMap],
    format: TexelFormat,
    level: Option<i64>,
) -> PathBuf {
    let path = dir.join(name);
    let opts = WriteOptions {
        layout: Layout::Cube,
        encoding: Some(format),
        zstd: level.map(|l| ZstdLevel::new(l).unwrap()),
        ..WriteOptions::default()
    };
    write_levels_with(chain, &path, &opts, &[]).unwrap();
    path
}

/// A texel's bytes in each encoding (16 for four floats, 8 for four
/// halves, 4 for a packed word).
fn texel_bytes(format: TexelFormat) -> usize {
    match format {
        TexelFormat::Rgba32F => 16,
        TexelFormat::Rgba16F => 8,
        _ => 4,
    }
}

#[test]
fn zstd_levels_are_one_frame_each_packed_smallest_first_and_inflate_to_the_plain_levels() {
    let tmp = crate::common::tempdir();
    let (n, count) = (16, 5);
    let chain = direction_chain(n, count);
    let formats = [
        (TexelFormat::Rgba32F, 109, 4),
        (TexelFormat::Rgba16F, 97, 2),
        (TexelFormat::R11g11b10, 122, 4),
        (TexelFormat::Rgb9e5, 123, 4),
    ];
    for (format, vk, type_size) in formats {
        let plain = std::fs::read(write(tmp.path(), "plain.ktx2", &chain, format, None)).unwrap();
        let packed =
            std::fs::read(write(tmp.path(), "zstd.ktx2", &chain, format, Some(19))).unwrap();
        let b = &packed;
        assert_eq!(&b[..12], &plain[..12], "{format:?}: identifier");
        assert_eq!(u32_at(b, AT_VK_FORMAT), vk, "{format:?}: vkFormat kept");
        assert_eq!(
            u32_at(b, AT_TYPE_SIZE),
            type_size,
            "{format:?}: typeSize kept"
        );
        assert_eq!(u32_at(b, AT_LEVEL_COUNT), count as u32);
        assert_eq!(
            u32_at(b, AT_SCHEME),
            2,
            "{format:?}: supercompressionScheme"
        );
        assert_eq!(u32_at(&plain, AT_SCHEME), 0);
        assert_eq!((u64_at(b, AT_SGD_OFFSET), u64_at(b, AT_SGD_LENGTH)), (0, 0));
        // The descriptor right after the level index, the same bytes as
        // the uncompressed file's (the specification keeps the
        // pre-deflation descriptor).
        let dfd_at = u32_at(b, AT_DFD_OFFSET) as usize;
        assert_eq!(dfd_at, AT_LEVEL_INDEX + 24 * count);
        let dfd_len = u32_at(b, AT_DFD_LENGTH) as usize;
        assert_eq!(
            &b[dfd_at..dfd_at + dfd_len],
            &plain[dfd_at..dfd_at + dfd_len]
        );
        let kv = key_values(b);
        assert!(
            kv.contains(&("KTXwriterScParams".into(), "--zstd 19".into())),
            "{kv:?}"
        );
        assert!(!key_values(&plain)
            .iter()
            .any(|(k, _)| k == "KTXwriterScParams"));
        let kvd_end = (u32_at(b, AT_KVD_OFFSET) + u32_at(b, AT_KVD_LENGTH)) as usize;
        // Smallest level first, right after the key-value data, each next
        // one right after the one before (required alignment 1).
        let mut at = kvd_end as u64;
        for m in (0..count).rev() {
            let side = n >> m;
            let [offset, len, uncompressed] = entry(b, m);
            assert_eq!(offset, at, "{format:?} level {m}: byteOffset");
            assert_eq!(
                uncompressed,
                (6 * side * side * texel_bytes(format)) as u64,
                "{format:?} level {m}: uncompressedByteLength"
            );
            assert_eq!(entry(&plain, m)[1], uncompressed);
            at = offset + len;
            let frame = stored(b, m);
            let (_, checksum, did_bytes, size, _) = frame_header(frame);
            assert!(checksum, "{format:?} level {m}: a content checksum");
            assert_eq!(did_bytes, 0, "no dictionary id");
            assert_eq!(size, Some(uncompressed), "the content size in the header");
            // Exactly one frame fills the level.
            assert_eq!(
                zstd::zstd_safe::find_frame_compressed_size(frame).unwrap(),
                frame.len()
            );
            let inflated = zstd::bulk::decompress(frame, uncompressed as usize).unwrap();
            assert!(
                inflated == stored(&plain, m),
                "{format:?} level {m}: the inflated bytes differ from the plain file's"
            );
        }
        assert_eq!(at, b.len() as u64, "{format:?}: the file ends with level 0");
        // Float texels of a smooth field compress.
        assert!(
            b.len() < plain.len(),
            "{format:?}: {} >= {}",
            b.len(),
            plain.len()
        );
    }
}

#[test]
fn the_library_reads_zstd_files_to_the_plain_maps_at_every_level() {
    let tmp = crate::common::tempdir();
    let chain = direction_chain(8, 4);
    let opts = ReadOptions::default();
    for format in [
        TexelFormat::Rgba32F,
        TexelFormat::Rgba16F,
        TexelFormat::R11g11b10,
        TexelFormat::Rgb9e5,
    ] {
        let plain = read_levels(&write(tmp.path(), "p.ktx2", &chain, format, None), &opts).unwrap();
        for level in [1, 3, 22] {
            let packed = read_levels(
                &write(tmp.path(), "z.ktx2", &chain, format, Some(level)),
                &opts,
            )
            .unwrap();
            assert_eq!(packed.len(), plain.len());
            for (m, (a, b)) in packed.iter().zip(&plain).enumerate() {
                assert_eq!(a.grid(), b.grid());
                assert!(
                    a.texels() == b.texels(),
                    "{format:?} --zstd {level} level {m}: texels differ"
                );
            }
        }
    }
}

#[test]
fn the_same_chain_gives_the_same_bytes_every_time() {
    let tmp = crate::common::tempdir();
    let chain = direction_chain(16, 5);
    let a = std::fs::read(write(
        tmp.path(),
        "a.ktx2",
        &chain,
        TexelFormat::Rgba32F,
        Some(10),
    ));
    let b = std::fs::read(write(
        tmp.path(),
        "b.ktx2",
        &chain,
        TexelFormat::Rgba32F,
        Some(10),
    ));
    assert!(a.unwrap() == b.unwrap());
    // And through prefilter, on one thread and on four.
    let input = small_probe(tmp.path());
    let run = |name: &str, threads: &str| {
        let out = tmp.path().join(name);
        run_prefilter_ok(&[
            s(&input),
            "-o",
            s(&out),
            "--format",
            "ktx2",
            "--lobe",
            "ggx",
            "--mip-chain",
            "--size",
            "16",
            "--zstd",
            "19",
            "--threads",
            threads,
        ]);
        out
    };
    let (one, four) = (run("one", "1"), run("four", "4"));
    for file in ["reflection_chain.ktx2", "irradiance.ktx2"] {
        let a = std::fs::read(one.join(file)).unwrap();
        assert_eq!(u32_at(&a, AT_SCHEME), 2, "{file} is supercompressed");
        assert!(a == std::fs::read(four.join(file)).unwrap(), "{file}");
    }
}

#[test]
fn the_manifest_records_the_level_only_when_given() {
    let tmp = crate::common::tempdir();
    let input = small_probe(tmp.path());
    let params = |name: &str, extra: &[&str]| {
        let out = tmp.path().join(name);
        let mut args = vec![
            s(&input),
            "-o",
            s(&out),
            "--shininess",
            "10",
            "--format",
            "ktx2",
        ];
        args.extend_from_slice(extra);
        run_prefilter_ok(&args);
        let text = std::fs::read_to_string(out.join("manifest.json")).unwrap();
        let json: serde_json::Value = serde_json::from_str(&text).unwrap();
        (json["params"].clone(), out)
    };
    let (with, out) = params("with", &["--zstd", "7"]);
    assert_eq!(with["zstd"], 7);
    for file in ["irradiance.ktx2", "reflection_s10.ktx2"] {
        let b = std::fs::read(out.join(file)).unwrap();
        assert_eq!(u32_at(&b, AT_SCHEME), 2, "{file}");
        assert!(key_values(&b).contains(&("KTXwriterScParams".into(), "--zstd 7".into())));
    }
    let (without, _) = params("without", &[]);
    assert!(without.get("zstd").is_none(), "{without}");
}

/// Writes `bytes` as `name` and asserts the library refuses it in one
/// line naming the file and saying each of `says`; then `prefilter` on
/// it fails in one line too, without a panic.
fn refused(dir: &Path, name: &str, bytes: &[u8], says: &[&str]) {
    let path = dir.join(name);
    std::fs::write(&path, bytes).unwrap();
    let e = read_levels(&path, &ReadOptions::default())
        .unwrap_err()
        .to_string();
    assert_eq!(e.lines().count(), 1, "{name}: {e}");
    assert!(e.contains(name), "{name}: {e}");
    for s in says {
        assert!(e.contains(s), "{name}: {e:?} does not say {s:?}");
    }
    let out = dir.join(format!("out_{name}"));
    assert_one_line_error(
        &prefilter(&[crate::common::s(&path), "-o", crate::common::s(&out)]),
        1,
        name,
    );
}

#[test]
fn hostile_zstd_files_are_one_line_errors() {
    let tmp = crate::common::tempdir();
    let (n, count) = (32, 3);
    let chain = direction_chain(n, count);
    let good = std::fs::read(write(
        tmp.path(),
        "good.ktx2",
        &chain,
        TexelFormat::Rgba32F,
        Some(3),
    ))
    .unwrap();
    let level0 = 6 * n * n * 16;
    let [offset0, len0, _] = entry(&good, 0);

    // Level 0's frame cut short by 9 bytes, its byteLength with it: the
    // index is consistent, the frame is not.
    let mut cut = good[..good.len() - 9].to_vec();
    put_u64(&mut cut, AT_LEVEL_INDEX + 8, len0 - 9);
    refused(tmp.path(), "cut.ktx2", &cut, &["level 0", "Zstandard"]);

    // The file itself shorter than the index says.
    refused(
        tmp.path(),
        "short.ktx2",
        &good[..good.len() - 9],
        &["truncated"],
    );

    // uncompressedByteLength off by one texel, and huge: refused from the
    // index, before anything is inflated.
    for (name, value) in [
        ("wrong_length.ktx2", level0 as u64 - 16),
        ("huge.ktx2", 1 << 40),
    ] {
        let mut b = good.clone();
        put_u64(&mut b, AT_LEVEL_INDEX + 16, value);
        refused(
            tmp.path(),
            name,
            &b,
            &[
                &format!("level 0 uncompressedByteLength {value}"),
                &level0.to_string(),
            ],
        );
    }

    // The frame's own content size (RFC 8478's Frame_Content_Size, 4
    // bytes for a level of 98304 bytes, above 65791) set to 4 GiB - 1.
    let mut b = good.clone();
    let frame = offset0 as usize;
    let (_, _, _, size, header_end) = frame_header(&b[frame..]);
    assert_eq!(size, Some(level0 as u64));
    put_u32(&mut b, frame + header_end - 4, u32::MAX);
    refused(tmp.path(), "announces.ktx2", &b, &["level 0", "4294967295"]);

    // A byte of the frame's payload flipped: the checksum (or the block
    // structure) catches it.
    let mut b = good.clone();
    let k = frame + header_end + (len0 as usize - header_end) / 2;
    b[k] ^= 0x40;
    refused(tmp.path(), "flipped.ktx2", &b, &["level 0", "Zstandard"]);

    // Not a frame at all.
    let mut b = good.clone();
    put_u32(&mut b, frame, 0x1234_5678);
    refused(tmp.path(), "magic.ktx2", &b, &["level 0", "Zstandard"]);

    // byteLength 0, and an offset with padding before it.
    let mut b = good.clone();
    let [offset2, _, _] = entry(&good, 2);
    put_u64(&mut b, AT_LEVEL_INDEX + 48 + 8, 0);
    refused(tmp.path(), "empty.ktx2", &b, &["level 2 byteLength 0"]);
    let mut b = good.clone();
    put_u64(&mut b, AT_LEVEL_INDEX + 48, offset2 + 4);
    refused(
        tmp.path(),
        "offset.ktx2",
        &b,
        &[&format!("level 2 byteOffset {}", offset2 + 4)],
    );

    // The other schemes: refused by name.
    for (scheme, says) in [
        (1, "supercompressionScheme 1 (BasisLZ) is not read"),
        (3, "supercompressionScheme 3 (ZLIB) is not read"),
    ] {
        let mut b = good.clone();
        put_u32(&mut b, AT_SCHEME, scheme);
        refused(tmp.path(), &format!("scheme{scheme}.ktx2"), &b, &[says]);
    }
}

#[test]
fn zstd_is_refused_outside_ktx2_and_levels_outside_1_to_22() {
    let tmp = crate::common::tempdir();
    let chain = direction_chain(4, 1);
    let opts = WriteOptions {
        layout: Layout::Cube,
        zstd: zstd(3),
        ..WriteOptions::default()
    };
    let e = write_levels_with(&chain, &tmp.path().join("x.dds"), &opts, &[]).unwrap_err();
    assert!(e.to_string().contains("a .dds file has none"), "{e}");
    let e = lightprobe::io::write_map(
        &chain[0],
        &tmp.path().join("x.exr"),
        &WriteOptions {
            layout: Layout::Equirect,
            ..opts
        },
    )
    .unwrap_err();
    assert!(e.to_string().contains("a .exr file has none"), "{e}");
    for bad in [0, 23, -1, -5, 255, 256] {
        assert!(ZstdLevel::new(bad).is_err(), "{bad}");
    }
    for good in 1..=22 {
        assert_eq!(ZstdLevel::new(good).unwrap().get() as i64, good);
    }
    // write_levels is the uncompressed write.
    let path = tmp.path().join("plain.ktx2");
    write_levels(&chain, &path, TexelFormat::Rgba32F, &[]).unwrap();
    assert_eq!(u32_at(&std::fs::read(&path).unwrap(), AT_SCHEME), 0);
}
