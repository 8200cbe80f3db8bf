//! OpenEXR (`.exr`) files, through the `exr` crate.
//!
//! Reading first decodes only the headers, to choose what to read and to
//! check the size before any pixel memory exists:
//! - the colour is the first layer (a part of a multi-part file, or a
//!   channel-name prefix such as `diffuse.` in a single part) that has
//!   `R`, `G` and `B`; the un-prefixed channels of a part come first.
//!   `A` and every other channel are ignored;
//! - a file without any such layer but with a luminance channel `Y` is
//!   read as grey (`R = G = B = Y`);
//! - otherwise the file is unsupported, and the message lists the channels
//!   found; a file whose only usable parts hold deep data says so;
//! - the size is the data window's; its origin is ignored (pixel `(0, 0)`
//!   of the map is the window's top-left corner), and so is the display
//!   window. Tiled and mip-mapped files give their full-resolution level.
//!
//! Half, float and unsigned-int samples all become `f32` (u32 by value);
//! every compression the `exr` crate decodes is read (none, RLE, ZIPS, ZIP,
//! PIZ, PXR24, B44, B44A, DWAA, DWAB). NaN, infinities and negatives pass
//! through unchanged.
//!
//! Writing gives one RGB layer of `f32` (or `f16` on request: values
//! beyond 65504 become infinite), ZIP-compressed (lossless, 16 scanlines a
//! block; PIZ or RLE on request), increasing line order, so the bytes
//! depend only on the map. [`is_half`] says whether a value survives
//! `f16` exactly, so a caller can ask for halves only where they lose
//! nothing.

use super::{ExrCompression, IoError, Limits, Raster, View};
use exr::error::Error as ExrError;
use exr::image::read::layers::ReadFirstValidLayer;
use exr::meta::header::Header;
use exr::prelude::{
    f16, Blocks, Compression, Encoding, Image, Layer, LayerAttributes, LineOrder, ReadChannels,
    ReadLayers, ReadSpecificChannel, SpecificChannels, Vec2, WritableImage,
};
use std::io::{BufRead, BufReader, Seek, SeekFrom, Write};
use std::path::Path;

/// What to read from the chosen layer.
#[derive(Debug, PartialEq)]
enum Channels {
    /// Full names of the red, green and blue channels.
    Rgb([String; 3]),
    /// Full name of the luminance channel.
    Grey(String),
}

/// Reads an OpenEXR file.
pub(crate) fn read(path: &Path, limits: &Limits) -> Result<Raster, IoError> {
    let file = super::open_for_read(path)?;
    let mut reader = BufReader::new(file);
    let meta = super::guard_decoder(path, || {
        exr::meta::MetaData::read_from_buffered(&mut reader, false).map_err(|e| map_err(path, e))
    })?;
    let channels = choose_channels(&meta.headers, path)?;
    // The reader below takes the first flat part holding these channels;
    // check every such part so whichever it is has been checked.
    for header in meta
        .headers
        .iter()
        .filter(|h| !h.deep && has_channels(h, &channels))
    {
        limits.check(path, header.layer_size.width(), header.layer_size.height())?;
    }
    reader
        .seek(SeekFrom::Start(0))
        .map_err(|e| IoError::read(path, e))?;
    super::guard_decoder(path, || {
        decode(reader, &channels).map_err(|e| map_err(path, e))
    })
}

fn channel_names(header: &Header) -> impl Iterator<Item = String> + '_ {
    header.channels.list.iter().map(|c| c.name.to_string())
}

fn has_channels(header: &Header, channels: &Channels) -> bool {
    let names: Vec<String> = channel_names(header).collect();
    match channels {
        Channels::Rgb(rgb) => rgb.iter().all(|n| names.contains(n)),
        Channels::Grey(y) => names.contains(y),
    }
}

/// Channel-name prefixes (`""`, `"diffuse."`, ...) of a part, un-prefixed
/// first, then in the order the channel list gives them.
fn prefixes(names: &[String]) -> Vec<String> {
    let mut out: Vec<String> = Vec::new();
    if names.iter().any(|n| !n.contains('.')) {
        out.push(String::new());
    }
    for n in names {
        if let Some(dot) = n.rfind('.') {
            let p = &n[..=dot];
            if !out.iter().any(|q| q == p) {
                out.push(p.to_string());
            }
        }
    }
    out
}

/// The channels to read, or why there are none; see the module doc.
fn choose_channels(headers: &[Header], path: &Path) -> Result<Channels, IoError> {
    let flat = || headers.iter().filter(|h| !h.deep);
    for header in flat() {
        let names: Vec<String> = channel_names(header).collect();
        for p in prefixes(&names) {
            let rgb = ["R", "G", "B"].map(|c| format!("{p}{c}"));
            if rgb.iter().all(|n| names.contains(n)) {
                return Ok(Channels::Rgb(rgb));
            }
        }
    }
    for header in flat() {
        let names: Vec<String> = channel_names(header).collect();
        for p in prefixes(&names) {
            let y = format!("{p}Y");
            if names.contains(&y) {
                return Ok(Channels::Grey(y));
            }
        }
    }
    if headers.iter().any(|h| h.deep) {
        return Err(IoError::unsupported(path, "deep data"));
    }
    let mut found: Vec<String> = Vec::new();
    for n in headers.iter().flat_map(channel_names) {
        if !found.contains(&n) {
            found.push(n);
        }
    }
    let found = if found.is_empty() {
        "none".to_string()
    } else {
        found.join(", ")
    };
    Err(IoError::unsupported(
        path,
        format!("no R, G, B channels (found: {found})"),
    ))
}

/// The pixel store the exr reader fills; its size was checked against the
/// limits from the same header.
fn create(size: Vec2<usize>) -> Raster {
    Raster::black(size.width(), size.height())
}

fn set(raster: &mut Raster, pos: Vec2<usize>, rgb: [f32; 3]) {
    if pos.x() < raster.width {
        if let Some(t) = raster.texels.get_mut(pos.y() * raster.width + pos.x()) {
            *t = rgb;
        }
    }
}

/// Decodes on the calling thread: the `exr` crate's parallel mode runs
/// blocks as detached rayon jobs, where a decoder panic on a crafted file
/// would abort the process instead of reaching [`super::guard_decoder`];
/// and it builds a new thread pool for every file. A 1024x512 map reads in
/// 8-18 ms either way (measured on two cores, ZIP and DWAB).
fn decode(reader: impl BufRead + Seek, channels: &Channels) -> Result<Raster, ExrError> {
    let reading = exr::prelude::read()
        .no_deep_data()
        .largest_resolution_level();
    match channels {
        Channels::Rgb([r, g, b]) => first_layer(
            reading
                .specific_channels()
                .required(r.as_str())
                .required(g.as_str())
                .required(b.as_str())
                .collect_pixels(
                    |size, _| create(size),
                    |raster, pos, (r, g, b): (f32, f32, f32)| set(raster, pos, [r, g, b]),
                ),
            reader,
        ),
        Channels::Grey(y) => first_layer(
            reading
                .specific_channels()
                .required(y.as_str())
                .collect_pixels(
                    |size, _| create(size),
                    |raster, pos, (y,): (f32,)| set(raster, pos, [y; 3]),
                ),
            reader,
        ),
    }
}

/// The pixels that `channels` collect from the first layer that has
/// them, read on the calling thread ([`decode`]).
fn first_layer<C, P>(channels: C, reader: impl BufRead + Seek) -> Result<Raster, ExrError>
where
    C: for<'s> ReadChannels<'s>,
    for<'s> ReadFirstValidLayer<C>: ReadLayers<'s, Layers = Layer<SpecificChannels<Raster, P>>>,
{
    Ok(channels
        .first_valid_layer()
        .all_attributes()
        .non_parallel()
        .from_buffered(reader)?
        .layer_data
        .channel_data
        .pixels)
}

fn map_err(path: &Path, e: ExrError) -> IoError {
    match e {
        ExrError::Io(e) if e.kind() == std::io::ErrorKind::UnexpectedEof => {
            IoError::truncated(path, "the file ends early")
        }
        ExrError::Io(e) => IoError::read(path, e),
        // The exr crate turns an unexpected end of file into this message.
        ExrError::Invalid(m) if m == "reference to missing bytes" => {
            IoError::truncated(path, "the file ends early (reference to missing bytes)")
        }
        ExrError::Invalid(m) => IoError::decode(path, m),
        ExrError::NotSupported(m) => IoError::unsupported(path, m),
        ExrError::Aborted => IoError::decode(path, "reading was aborted"),
    }
}

/// Scan lines, increasing, compressed as asked ([`ExrCompression`]).
fn encoding(compression: ExrCompression) -> Encoding {
    Encoding {
        compression: match compression {
            ExrCompression::Zip => Compression::ZIP16,
            ExrCompression::Piz => Compression::PIZ,
            ExrCompression::Rle => Compression::RLE,
        },
        blocks: Blocks::ScanLines,
        line_order: LineOrder::Increasing,
    }
}

/// Whether `v` is exactly an `f16` (a normal or subnormal half, zero of
/// either sign, or an infinity), so writing it as one loses nothing; NaN
/// is not (its payload would be cut). Read off the bits: a half keeps an
/// exponent from -24 to 15 and the top `10 - s` bits of the mantissa, `s`
/// the places a subnormal half is shifted by.
pub fn is_half(v: f32) -> bool {
    let bits = v.to_bits();
    let exponent = ((bits >> 23) & 0xff) as i32;
    let mantissa = bits & 0x7f_ffff;
    match exponent {
        0 => mantissa == 0,
        0xff => mantissa == 0,
        _ => {
            let e = exponent - 127;
            // Bits below the half's last one: 13 for a normal half, more
            // for a subnormal (its last bit is 2^-24).
            let dropped = match e {
                -14..=15 => 13,
                -24..=-15 => 13 + (-14 - e),
                _ => return false,
            };
            mantissa & ((1 << dropped) - 1) == 0
        }
    }
}

/// `v` rounded to the nearest `f16` (ties to even), as an `f32`.
pub fn round_to_half(v: f32) -> f32 {
    f16::from_f32(v).to_f32()
}

/// Writes `img` as a single-layer RGB file, `f16` when `half`.
///
/// Compresses on the calling thread, as [`decode`] reads: the `exr`
/// crate's parallel writer builds a thread pool of every core for each
/// file, whatever `--threads` says, and its start and idle spinning cost
/// more CPU than they save on our files. The bytes are the same either way
/// (its blocks are written in increasing order). Measured on the
/// `--sun auto` default job's 1024x512 `residual.exr` (PIZ at the time),
/// one thread: the write's share of the run's CPU samples fell from about
/// 3.7 to 2.8 %.
pub(crate) fn encode(
    w: &mut (impl Write + Seek),
    img: View<'_>,
    half: bool,
    compression: ExrCompression,
    path: &Path,
) -> Result<(), IoError> {
    let size = (img.width, img.height);
    let encoding = encoding(compression);
    let texel = move |p: Vec2<usize>| img.texels[p.y() * img.width + p.x()];
    let result = if half {
        let channels = SpecificChannels::rgb(move |p| texel(p).map(f16::from_f32).into());
        let layer = Layer::new(size, LayerAttributes::default(), encoding, channels);
        Image::from_layer(layer)
            .write()
            .non_parallel()
            .to_buffered(w)
    } else {
        let channels = SpecificChannels::rgb(move |p| -> (f32, f32, f32) { texel(p).into() });
        let layer = Layer::new(size, LayerAttributes::default(), encoding, channels);
        Image::from_layer(layer)
            .write()
            .non_parallel()
            .to_buffered(w)
    };
    result.map_err(|e| match e {
        ExrError::Io(e) => IoError::write(path, e),
        other => IoError::write(path, std::io::Error::other(other.to_string())),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::envmap::Rgb;
    use exr::image::write::layers::WritableLayers;
    use exr::prelude::{ImageAttributes, IntegerBounds};
    use std::io::Cursor;

    fn write_bytes(img: View<'_>, half: bool) -> Vec<u8> {
        let mut c = Cursor::new(Vec::new());
        encode(&mut c, img, half, ExrCompression::Zip, Path::new("t.exr")).unwrap();
        c.into_inner()
    }

    fn read_bytes(bytes: &[u8]) -> Result<Raster, IoError> {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("t.exr");
        std::fs::write(&path, bytes).unwrap();
        read(&path, &Limits::default())
    }

    /// Writes the `exr` crate's `image` to memory and reads it with [`read`].
    fn read_back<'i, L: WritableLayers<'i>>(image: &'i Image<L>) -> Result<Raster, IoError> {
        let mut c = Cursor::new(Vec::new());
        image.write().to_buffered(&mut c).unwrap();
        read_bytes(c.get_ref())
    }

    fn test_texels(n: usize) -> Vec<Rgb> {
        (0..n)
            .map(|t| {
                let x = t as f32;
                [
                    x * 0.1 - 3.0,
                    1.0 / (x + 1.0),
                    2f32.powi((t % 30) as i32 - 15),
                ]
            })
            .collect()
    }

    #[test]
    fn is_half_is_the_f16_round_trip() {
        // The twin: a value is a half when converting it to f16 and back
        // gives it again (the `half` crate's rounding, not our bits).
        let twin = |v: f32| !v.is_nan() && f16::from_f32(v).to_f32().to_bits() == v.to_bits();
        // Every half, its f32 neighbours one ulp away on both sides, and
        // every f32 whose upper 16 bits are anything and lower 16 a few
        // patterns: each exponent and the mantissa bits around the cut.
        let mut values: Vec<f32> = Vec::new();
        for h in 0..=u16::MAX {
            let v = f16::from_bits(h).to_f32();
            values.push(v);
            values.push(f32::from_bits(v.to_bits().wrapping_add(1)));
            values.push(f32::from_bits(v.to_bits().wrapping_sub(1)));
        }
        for hi in 0..=u16::MAX as u32 {
            for lo in [0u32, 1, 0x1000, 0x2000, 0x4000, 0x8000, 0xe000, 0xffff] {
                values.push(f32::from_bits(hi << 16 | lo));
            }
        }
        let mut halves = 0;
        for v in values {
            assert_eq!(is_half(v), twin(v), "{v:e} ({:#010x})", v.to_bits());
            halves += usize::from(is_half(v));
        }
        // The halves themselves (65536 less the 2046 NaNs), and those of
        // the bit patterns, are found.
        assert!(halves > 63_490, "{halves}");
    }

    #[test]
    fn float_round_trip_is_exact_and_half_within_f16_precision() {
        let (w, h) = (37, 21);
        let texels = test_texels(w * h);
        let view = View {
            width: w,
            height: h,
            texels: &texels,
        };
        let back = read_bytes(&write_bytes(view, false)).unwrap();
        assert_eq!((back.width, back.height), (w, h));
        assert_eq!(back.texels, texels);

        let back = read_bytes(&write_bytes(view, true)).unwrap();
        for (a, b) in texels.iter().zip(&back.texels) {
            for c in 0..3 {
                // f16 keeps 11 significant bits: rounding to nearest is
                // within 2^-11 relative for normal values (|x| >= 2^-14).
                assert!(
                    (a[c] - b[c]).abs() <= a[c].abs() * 2f32.powi(-11),
                    "{a:?} {b:?}"
                );
            }
        }
    }

    #[test]
    fn every_compression_and_tiles_are_read() {
        // A smooth half-float field: the lossless methods must give its
        // exact f16 values, the lossy ones (B44, DWA) stay close.
        let (w, h) = (48, 40);
        let field = |x: usize, y: usize| {
            let (u, v) = (x as f32 / w as f32, y as f32 / h as f32);
            [0.2 + u, 0.5 + 0.5 * v, 1.0 + u * v].map(f16::from_f32)
        };
        let exact: Vec<Rgb> = (0..w * h)
            .map(|t| field(t % w, t / w).map(f16::to_f32))
            .collect();
        let cases = [
            (Compression::Uncompressed, true),
            (Compression::RLE, true),
            (Compression::ZIP1, true),
            (Compression::ZIP16, true),
            (Compression::PIZ, true),
            (Compression::PXR24, true),
            (Compression::B44, false),
            (Compression::B44A, false),
            (Compression::DWAA(None), false),
            (Compression::DWAB(None), false),
        ];
        let tiled = Blocks::Tiles(Vec2(16, 16));
        let blocks = cases
            .iter()
            .map(|&(c, lossless)| (c, Blocks::ScanLines, lossless))
            .chain([(Compression::ZIP16, tiled, true)]);
        for (compression, blocks, lossless) in blocks {
            let encoding = Encoding {
                compression,
                blocks,
                line_order: LineOrder::Increasing,
            };
            let channels = SpecificChannels::rgb(|p: Vec2<usize>| -> (f16, f16, f16) {
                field(p.x(), p.y()).into()
            });
            let image = Image::from_layer(Layer::new(
                (w, h),
                LayerAttributes::default(),
                encoding,
                channels,
            ));
            let back = read_back(&image).unwrap();
            assert_eq!((back.width, back.height), (w, h), "{compression:?}");
            if lossless {
                assert_eq!(back.texels, exact, "{compression:?} {blocks:?}");
            } else {
                for (a, b) in exact.iter().zip(&back.texels) {
                    for k in 0..3 {
                        assert!(
                            (a[k] - b[k]).abs() <= 0.05 * a[k],
                            "{compression:?}: {a:?} {b:?}"
                        );
                    }
                }
            }
        }
    }

    #[test]
    fn the_data_window_origin_is_ignored() {
        let texels = test_texels(6);
        let attributes = LayerAttributes {
            layer_position: Vec2(10, -5),
            ..LayerAttributes::default()
        };
        let channels = SpecificChannels::rgb(|p: Vec2<usize>| -> (f32, f32, f32) {
            texels[p.y() * 3 + p.x()].into()
        });
        let image = Image::from_layer(Layer::new(
            (3, 2),
            attributes,
            encoding(ExrCompression::Zip),
            channels,
        ));
        let back = read_back(&image).unwrap();
        assert_eq!((back.width, back.height), (3, 2));
        assert_eq!(back.texels, texels);
    }

    #[test]
    fn a_depth_only_file_is_unsupported_and_names_its_channels() {
        let channels = SpecificChannels::build()
            .with_channel("Z")
            .with_channel("A")
            .with_pixel_fn(|_: Vec2<usize>| (1.0f32, 0.5f32));
        let image = Image::from_channels((4, 4), channels);
        let e = read_back(&image).unwrap_err();
        assert!(matches!(e, IoError::Unsupported { .. }), "{e}");
        let s = e.to_string();
        assert!(
            s.ends_with(": unsupported: no R, G, B channels (found: A, Z)"),
            "{s}"
        );
    }

    #[test]
    fn a_luminance_file_reads_as_grey() {
        let channels = SpecificChannels::build()
            .with_channel("Y")
            .with_pixel_fn(|p: Vec2<usize>| (p.x() as f32,));
        let image = Image::from_channels((3, 1), channels);
        let back = read_back(&image).unwrap();
        assert_eq!(back.texels, vec![[0.0; 3], [1.0; 3], [2.0; 3]]);
    }

    #[test]
    fn the_first_layer_with_rgb_is_read() {
        let depth = Layer::new(
            (2, 2),
            LayerAttributes::named("depth"),
            encoding(ExrCompression::Zip),
            SpecificChannels::build()
                .with_channel("Z")
                .with_pixel_fn(|_: Vec2<usize>| (9.0f32,)),
        );
        let colour = Layer::new(
            (2, 2),
            LayerAttributes::named("beauty"),
            encoding(ExrCompression::Zip),
            SpecificChannels::rgba(|_: Vec2<usize>| (1.0f32, 2.0f32, 3.0f32, 0.5f32)),
        );
        let image = Image::empty(ImageAttributes::new(IntegerBounds::from_dimensions((2, 2))))
            .with_layer(depth)
            .with_layer(colour);
        let back = read_back(&image).unwrap();
        assert_eq!(back.texels, vec![[1.0, 2.0, 3.0]; 4]);
    }

    #[test]
    fn prefixed_layers_are_found() {
        let names: Vec<String> = ["A", "diffuse.B", "diffuse.G", "diffuse.R", "Z"]
            .map(String::from)
            .to_vec();
        assert_eq!(
            prefixes(&names),
            vec!["".to_string(), "diffuse.".to_string()]
        );
        let channels = SpecificChannels::build()
            .with_channel("diffuse.R")
            .with_channel("diffuse.G")
            .with_channel("diffuse.B")
            .with_channel("Z")
            .with_pixel_fn(|_: Vec2<usize>| (0.25f32, 0.5f32, 0.75f32, 7.0f32));
        let image = Image::from_channels((2, 1), channels);
        let back = read_back(&image).unwrap();
        assert_eq!(back.texels, vec![[0.25, 0.5, 0.75]; 2]);
    }

    #[test]
    fn truncated_and_corrupt_files_are_errors_not_panics() {
        let texels = test_texels(64 * 32);
        let view = View {
            width: 64,
            height: 32,
            texels: &texels,
        };
        let good = write_bytes(view, false);
        let step = (good.len() / 97).max(1);
        for cut in (0..good.len()).step_by(step).chain([good.len() - 1]) {
            let e = read_bytes(&good[..cut]);
            assert!(e.is_err(), "cut at {cut} of {} read fine", good.len());
        }
        let e = read_bytes(&good[..good.len() / 2]).unwrap_err();
        assert!(matches!(e, IoError::Truncated { .. }), "{e}");
        assert!(matches!(read_bytes(&[]), Err(IoError::Empty { .. })));
        assert!(matches!(
            read_bytes(b"not an exr file"),
            Err(IoError::Decode { .. })
        ));
        for pos in (0..good.len()).step_by(step) {
            let mut bad = good.clone();
            bad[pos] ^= 0x5a;
            let _ = read_bytes(&bad);
        }
    }

    #[test]
    fn limits_are_checked_on_the_header() {
        let texels = test_texels(40 * 20);
        let view = View {
            width: 40,
            height: 20,
            texels: &texels,
        };
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("t.exr");
        std::fs::write(&path, write_bytes(view, true)).unwrap();
        let small = Limits {
            max_width: 39,
            ..Limits::default()
        };
        let e = read(&path, &small).unwrap_err();
        assert_eq!(e.limits_size(), Some((40, 20)), "{e}");
    }
}
