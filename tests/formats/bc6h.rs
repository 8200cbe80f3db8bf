//! BC6H unsigned in KTX2 and DDS (`--encode bc6h`): a block written here
//! bit by bit from the format's specification (the Khronos Data Format
//! specification's "BC6H", Microsoft's "BC6H Format" page: mode 11, two
//! 10-bit endpoints, 4-bit indices) read through the library's reader to
//! the values worked out on paper; the KTX2 header and descriptor and the
//! DDS header against the specifications' numbers and the `ktx2` and
//! `ddsfile` crates; the encoder held to a committed hash, the same bytes
//! on 1 and 4 threads; its error on a smooth map bounded; faces whose
//! side is not a multiple of 4 padded into whole blocks.

use super::direction_chain;
use lightprobe::envmap::{EnvMap, Grid};
use lightprobe::io::{read_levels, write_levels, Bc6hQuality, ReadOptions, TexelFormat};

const BC6H_NORMAL: TexelFormat = TexelFormat::Bc6h(Bc6hQuality::Normal);

/// Bits written least significant first into a 16-byte block, as BC6H
/// reads them.
struct Bits {
    block: [u8; 16],
    at: usize,
}

impl Bits {
    fn put(&mut self, value: u32, bits: usize) {
        for k in 0..bits {
            if value >> k & 1 == 1 {
                self.block[(self.at + k) / 8] |= 1 << ((self.at + k) % 8);
            }
        }
        self.at += bits;
    }
}

/// A mode 11 block (mode bits `00011`, one region, endpoints stored whole
/// in 10 bits: `rw gw bw` then `rx gx bx`), texel `t` (row-major) at
/// index `indices[t]`, texel 0's index in 3 bits (its high bit implied 0).
fn mode_11_block(e0: [u32; 3], e1: [u32; 3], indices: [u32; 16]) -> [u8; 16] {
    let mut bits = Bits {
        block: [0; 16],
        at: 0,
    };
    bits.put(0b00011, 5);
    for e in e0.iter().chain(&e1) {
        bits.put(*e, 10);
    }
    for (t, &i) in indices.iter().enumerate() {
        bits.put(i, if t == 0 { 3 } else { 4 });
    }
    assert_eq!(bits.at, 128);
    bits.block
}

/// The specification's decoding of an unsigned mode 11 channel: the
/// endpoint unquantized from 10 bits (`0` stays 0, `1023` is 0xFFFF, else
/// `((e << 16) + 0x8000) >> 10`), the two interpolated with the 4-bit
/// weights, `(a (64 - w) + b w + 32) >> 6`, then scaled by 31/64 into a
/// half float's bits, whose value is returned.
fn twin_mode_11(e0: u32, e1: u32, index: usize) -> f64 {
    const WEIGHTS: [u32; 16] = [0, 4, 9, 13, 17, 21, 26, 30, 34, 38, 43, 47, 51, 55, 60, 64];
    let unq = |e: u32| match e {
        0 => 0,
        1023 => 0xFFFF,
        _ => ((e << 16) + 0x8000) >> 10,
    };
    let w = WEIGHTS[index];
    let mixed = (unq(e0) * (64 - w) + unq(e1) * w + 32) >> 6;
    let half = (mixed * 31) >> 6;
    let (e, m) = ((half >> 10) as i32, (half & 0x3FF) as f64);
    if e == 0 {
        m * 2f64.powi(-24)
    } else {
        (1.0 + m / 1024.0) * 2f64.powi(e - 15)
    }
}

/// A DDS file of one cube level of side 4 in `BC6H_UF16`, face `k` the
/// block `blocks[k]`, its header written from Microsoft's `DDS_HEADER`
/// and `DDS_HEADER_DXT10` pages.
fn bc6h_dds(blocks: &[[u8; 16]; 6]) -> Vec<u8> {
    let mut out = b"DDS ".to_vec();
    let mut put = |v: u32| out.extend_from_slice(&v.to_le_bytes());
    put(124);
    // CAPS | HEIGHT | WIDTH | PIXELFORMAT | LINEARSIZE
    put(0x1 | 0x2 | 0x4 | 0x1000 | 0x8_0000);
    put(4);
    put(4);
    put(16); // one block: the linear size of level 0's face
    put(0);
    put(1);
    (0..11).for_each(|_| put(0));
    put(32);
    put(0x4); // DDPF_FOURCC
    put(u32::from_le_bytes(*b"DX10"));
    (0..5).for_each(|_| put(0));
    put(0x1000 | 0x8); // TEXTURE | COMPLEX
    put(0x200 | 0xFC00); // CUBEMAP and its six faces
    (0..3).for_each(|_| put(0));
    put(95); // DXGI_FORMAT_BC6H_UF16
    put(3); // TEXTURE2D
    put(0x4); // TEXTURECUBE
    put(1);
    put(0);
    for block in blocks {
        out.extend_from_slice(block);
    }
    out
}

#[test]
fn a_mode_11_block_written_from_the_specification_reads_as_worked_on_paper() {
    // Red from 0 to 1023 (0 to 0xFFFF unquantized), green 512 at both ends,
    // blue 0; face k's texel t at index (t + k) mod 16, texel 0's below 8.
    let blocks: [[u8; 16]; 6] = std::array::from_fn(|k| {
        mode_11_block(
            [0, 512, 0],
            [1023, 512, 0],
            std::array::from_fn(|t| {
                if t == 0 {
                    k as u32
                } else {
                    ((t + k) % 16) as u32
                }
            }),
        )
    });
    let tmp = crate::common::tempdir();
    let path = tmp.path().join("hand.dds");
    std::fs::write(&path, bc6h_dds(&blocks)).unwrap();
    let levels = read_levels(&path, &ReadOptions::default()).unwrap();
    assert_eq!(levels.len(), 1);
    // The same cube written as float32: its disk texels are the BC6H
    // file's, face by face, row by row (both follow one face rule).
    let f32_path = tmp.path().join("hand_f32.dds");
    write_levels(&levels, &f32_path, TexelFormat::Rgba32F, &[]).unwrap();
    let bytes = std::fs::read(&f32_path).unwrap();
    let texel = |k: usize, t: usize| -> [f64; 3] {
        let at = 148 + 16 * (16 * k + t);
        std::array::from_fn(|c| {
            f32::from_le_bytes(bytes[at + 4 * c..at + 4 * c + 4].try_into().unwrap()) as f64
        })
    };
    // Worked on paper: index 0 is red 0; index 15 (weight 64) red 0xFFFF,
    // 31/64 of it 0x7BFF = 65504; index 8 (weight 34): 65535 * 34 / 64 + 1/2
    // gives 34815, times 31/64 16863 = 0x41DF, (1 + 479/1024) 2 =
    // 2.935546875. Green: 512 unquantizes to (2^25 + 2^15) >> 10 = 32800,
    // times 31/64 15887 = 0x3E0F, 1 + 527/1024 = 1.5146484375.
    assert_eq!(texel(0, 0), [0.0, 1.5146484375, 0.0]);
    assert_eq!(texel(0, 15), [65504.0, 1.5146484375, 0.0]);
    assert_eq!(texel(0, 8), [2.935546875, 1.5146484375, 0.0]);
    for k in 0..6 {
        for t in 0..16 {
            let index = if t == 0 { k } else { (t + k) % 16 };
            let want = [
                twin_mode_11(0, 1023, index),
                twin_mode_11(512, 512, index),
                0.0,
            ];
            assert_eq!(texel(k, t), want, "face {k} texel {t}");
        }
    }
}

/// FNV-1a, 64 bits, of `bytes`.
fn fnv1a(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xCBF2_9CE4_8422_2325, |h, &b| {
        (h ^ b as u64).wrapping_mul(0x0000_0100_0000_01B3)
    })
}

/// An HDR cube chain of side `n`: a sky from about 0.06 to 70 with
/// colour, an exponential of the direction (steep: its 4x4 faces span
/// a factor of hundreds).
fn sky_chain(n: usize, count: usize) -> Vec<EnvMap> {
    (0..count)
        .map(|m| {
            EnvMap::from_fn(
                Grid::Cube {
                    size: (n >> m).max(1),
                },
                |d| {
                    [
                        (3.0 * d.y + 0.5 * d.x).exp() as f32 * 2.0,
                        (2.5 * d.y).exp() as f32 * 1.5 + 0.1,
                        (2.0 * d.y - 0.5 * d.z).exp() as f32,
                    ]
                },
            )
        })
        .collect()
}

#[test]
fn the_encoder_writes_the_committed_bytes_on_any_thread_count() {
    // A chain of sides 16, 8, 4, 2 and 1 (the last two padded blocks) at
    // each quality; the hashes were taken once from this encoder, so a
    // change of encoder, settings, padding or layout shows here.
    let chain = sky_chain(16, 5);
    let tmp = crate::common::tempdir();
    let want: [(Bc6hQuality, u64); 3] = [
        (Bc6hQuality::Fast, 0x7f73_602c_06f2_f3c3),
        (Bc6hQuality::Normal, 0xea08_f173_8206_df9c),
        (Bc6hQuality::Slow, 0x300f_bc81_bfe8_d3cc),
    ];
    let mut got = Vec::new();
    for (quality, hash) in want {
        let mut files = Vec::new();
        for threads in [1, 4] {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            let path = tmp.path().join(format!("{quality:?}_{threads}.dds"));
            pool.install(|| write_levels(&chain, &path, TexelFormat::Bc6h(quality), &[]))
                .unwrap();
            files.push(std::fs::read(&path).unwrap());
        }
        assert_eq!(files[0], files[1], "{quality:?}: 1 and 4 threads differ");
        got.push((quality, fnv1a(&files[0]), hash));
    }
    assert!(
        got.iter().all(|(_, h, want)| h == want),
        "the encoder's bytes changed: {got:x?}"
    );
}

fn u32_at(bytes: &[u8], at: usize) -> u32 {
    u32::from_le_bytes(bytes[at..at + 4].try_into().unwrap())
}

fn u64_at(bytes: &[u8], at: usize) -> u64 {
    u64::from_le_bytes(bytes[at..at + 8].try_into().unwrap())
}

#[test]
fn ktx2_header_descriptor_and_levels_are_the_specifications() {
    let tmp = crate::common::tempdir();
    let (n, count) = (8, 4);
    let path = tmp.path().join("chain.ktx2");
    write_levels(&direction_chain(n, count), &path, BC6H_NORMAL, &[]).unwrap();
    let bytes = std::fs::read(&path).unwrap();
    // The header (KTX 2.0 specification, "File Structure"): vkFormat 143
    // (VK_FORMAT_BC6H_UFLOAT_BLOCK), typeSize 1 (block-compressed formats),
    // 8 x 8, depth 0, layers 0, six faces, four levels, no supercompression.
    let header: Vec<u32> = (0..9).map(|k| u32_at(&bytes, 12 + 4 * k)).collect();
    assert_eq!(header, [143, 1, 8, 8, 0, 0, 6, 4, 0]);
    // The descriptor (Khronos Data Format specification 1.3): total size
    // 44; vendor 0, type 0; version 2, block size 40 (24 + one sample);
    // colour model 133 (KHR_DF_MODEL_BC6H), primaries BT.709 (1), linear
    // transfer (1), flags 0; texel block 4 x 4 x 1 x 1 stored less one;
    // bytesPlane0 16; the sample: bit offset 0, bit length 128 stored less
    // one (127), channel 0 (KHR_DF_CHANNEL_BC6H_COLOR) with the float
    // qualifier 0x80 and not the signed one 0x40; position 0; bounds 0.0
    // and 1.0 as float bits.
    let dfd_at = u32_at(&bytes, 48) as usize;
    assert_eq!(u32_at(&bytes, 52), 44);
    let dfd: Vec<u32> = (0..11).map(|k| u32_at(&bytes, dfd_at + 4 * k)).collect();
    assert_eq!(
        dfd,
        [
            44,
            0,
            2 | (40 << 16),
            133 | (1 << 8) | (1 << 16),
            3 | (3 << 8),
            16,
            0,
            127 << 16 | 0x80 << 24,
            0,
            0,
            0x3F80_0000
        ]
    );
    // Levels: ceil(side / 4)^2 blocks of 16 bytes a face, six faces;
    // smallest first, each at a multiple of 16 (lcm of the block size and 4).
    let mut previous_end = None;
    for m in (0..count).rev() {
        let side = n >> m;
        let blocks = side.div_ceil(4).pow(2);
        let entry = 80 + 24 * m;
        let (offset, len, raw) = (
            u64_at(&bytes, entry),
            u64_at(&bytes, entry + 8),
            u64_at(&bytes, entry + 16),
        );
        assert_eq!((len, raw), (6 * 16 * blocks as u64, 6 * 16 * blocks as u64));
        assert_eq!(offset % 16, 0);
        if let Some(end) = previous_end {
            assert_eq!(offset, end);
        }
        previous_end = Some(offset + len);
    }
    assert_eq!(previous_end, Some(bytes.len() as u64));
    // The ktx2 crate's own descriptor for the format and reading.
    let reader = ktx2::Reader::new(&bytes[..]).unwrap();
    let format = ktx2::Format::BC6H_UFLOAT_BLOCK;
    assert_eq!(reader.header().format, Some(format));
    let (basic, type_size) = ktx2::dfd::Basic::from_format(format).unwrap();
    assert_eq!(reader.header().type_size, type_size);
    assert_eq!(reader.basic_dfd(), Some(&basic));
    assert_eq!(reader.levels().count(), count);
}

#[test]
fn dds_header_is_the_specifications_and_ddsfile_reads_it() {
    let tmp = crate::common::tempdir();
    let (n, count) = (8, 4);
    let path = tmp.path().join("chain.dds");
    write_levels(&direction_chain(n, count), &path, BC6H_NORMAL, &[]).unwrap();
    let bytes = std::fs::read(&path).unwrap();
    // DDS_HEADER: flags CAPS, HEIGHT, WIDTH, PIXELFORMAT, MIPMAPCOUNT and,
    // for a block-compressed format, LINEARSIZE (0x80000) and not PITCH
    // (0x8); dwPitchOrLinearSize the bytes of level 0's face, (8 / 4)^2
    // blocks of 16; no bit count; the DX10 header's dxgiFormat 95.
    let flags = u32_at(&bytes, 8);
    assert_eq!(flags, 0x1 | 0x2 | 0x4 | 0x1000 | 0x2_0000 | 0x8_0000);
    assert_eq!(u32_at(&bytes, 20), 4 * 16);
    assert_eq!(u32_at(&bytes, 28), 4);
    assert_eq!(u32_at(&bytes, 88), 0);
    assert_eq!(u32_at(&bytes, 128), 95);
    // Six faces, each its levels: 4, 1, 1, 1 blocks.
    let face = 16 * (4 + 1 + 1 + 1);
    assert_eq!(bytes.len(), 148 + 6 * face);
    let dds = ddsfile::Dds::read(&bytes[..]).unwrap();
    assert_eq!(dds.get_dxgi_format(), Some(ddsfile::DxgiFormat::BC6H_UF16));
    assert_eq!(dds.get_num_array_layers(), 6);
    assert_eq!(dds.get_array_stride().unwrap() as usize, face);
    for k in 0..6 {
        assert_eq!(
            dds.get_data(k).unwrap(),
            &bytes[148 + k as usize * face..148 + (k as usize + 1) * face]
        );
    }
}

/// Relative RMSE of `b` against `a`, pooled over RGB, in f64.
fn relative_rmse(a: &EnvMap, b: &EnvMap) -> f64 {
    let (mut err, mut sum) = (0.0f64, 0.0f64);
    for (x, y) in a.texels().iter().zip(b.texels()) {
        for c in 0..3 {
            err += (x[c] as f64 - y[c] as f64).powi(2);
            sum += (x[c] as f64).powi(2);
        }
    }
    (err / sum).sqrt()
}

/// A smooth cube chain of side `n`: each channel linear in the
/// direction, from 0.5 to 3.5 at most, a factor of 7 over the sphere;
/// the channels vary along different axes, so a face's colours fill a
/// plane of RGB, not the one line a BC6H region holds.
fn smooth_chain(n: usize, count: usize) -> Vec<EnvMap> {
    (0..count)
        .map(|m| {
            EnvMap::from_fn(
                Grid::Cube {
                    size: (n >> m).max(1),
                },
                |d| {
                    [
                        (2.0 + d.y + 0.3 * d.x) as f32,
                        (1.5 + 0.8 * d.y) as f32,
                        (1.2 + 0.5 * d.z - 0.2 * d.y) as f32,
                    ]
                },
            )
        })
        .collect()
}

#[test]
fn a_smooth_map_reads_back_within_the_encoders_error() {
    // Sides 32 down to 1, and 6, 3, 1 (not multiples of 4: padded by the
    // edge into whole blocks, cropped on reading). Each region of a block
    // interpolates along one line of colour, so the error grows as a
    // block covers more of the sphere: measured 0.5 to 1.7 % on the 32,
    // 16 and 8 faces at normal, 3.8 % on the 4x4 ones (one block a face),
    // 6.1 % at fast; bounded here at 5 % (8 % at fast). Never exact
    // either (it is lossy, so a reader handing the floats through would
    // show), not even at 1x1, where only the half floats' rounding is
    // left (0.04 %).
    let tmp = crate::common::tempdir();
    let bound = |q: Bc6hQuality| match q {
        Bc6hQuality::Fast => 0.08,
        _ => 0.05,
    };
    let (mut errors, mut ok) = (Vec::new(), true);
    for (n, count) in [(32, 6), (6, 3)] {
        let chain = smooth_chain(n, count);
        for quality in Bc6hQuality::ALL {
            for ext in ["ktx2", "dds"] {
                let path = tmp.path().join(format!("{n}_{quality:?}.{ext}"));
                write_levels(&chain, &path, TexelFormat::Bc6h(quality), &[]).unwrap();
                let back = read_levels(&path, &ReadOptions::default()).unwrap();
                assert_eq!(back.len(), count);
                for (m, (a, b)) in chain.iter().zip(&back).enumerate() {
                    assert_eq!(a.grid(), b.grid());
                    let e = relative_rmse(a, b);
                    errors.push(format!("side {n} level {m} {quality:?} {ext}: {e:.5}"));
                    ok &= e < bound(quality) && e > 0.0;
                }
            }
        }
    }
    assert!(ok, "{errors:#?}");
}

#[test]
fn a_truncated_bc6h_file_is_a_one_line_error() {
    let tmp = crate::common::tempdir();
    for ext in ["ktx2", "dds"] {
        let path = tmp.path().join(format!("chain.{ext}"));
        write_levels(&direction_chain(8, 4), &path, BC6H_NORMAL, &[]).unwrap();
        let bytes = std::fs::read(&path).unwrap();
        std::fs::write(&path, &bytes[..bytes.len() - 16]).unwrap();
        let err = read_levels(&path, &ReadOptions::default())
            .unwrap_err()
            .to_string();
        assert!(err.contains("chain.") && !err.contains('\n'), "{err}");
    }
}
