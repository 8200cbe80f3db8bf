//! PNG and JPEG, through the `image` crate: 8- and 16-bit sRGB decoded to
//! linear on reading, 8-bit sRGB previews on writing.
//!
//! Both directions use the exact piecewise sRGB curves of IEC 61966-2-1,
//! not a 2.2 power: decoding `c <= 0.04045 ? c / 12.92 : ((c + 0.055) /
//! 1.055)^2.4`, encoding `v <= 0.0031308 ? 12.92 v : 1.055 v^(1 / 2.4) -
//! 0.055`. Embedded gamma or ICC data is ignored: every file is taken to be
//! sRGB. Grey images give equal channels; alpha is dropped, not applied.

use super::{IoError, Limits, Raster, View};
use image::codecs::jpeg::JpegDecoder;
use image::codecs::png::{PngDecoder, PngEncoder};
use image::{ColorType, DynamicImage, ExtendedColorType, ImageDecoder, ImageEncoder, ImageError};
use std::fs::File;
use std::io::{BufReader, Cursor, Read, Seek, SeekFrom, Write};
use std::path::Path;

/// Decoding memory the `image` crate may use per pixel: the widest pixel
/// it returns here, 16-bit RGBA.
const DECODE_BYTES_PER_PIXEL: u64 = 8;
/// Head room on top of the output buffer for the decoders' own state.
const DECODE_SLACK_BYTES: u64 = 64 << 20;

/// The exact sRGB decoding curve (electro-optical transfer function).
pub(crate) fn srgb_to_linear(c: f64) -> f64 {
    if c <= 0.04045 {
        c / 12.92
    } else {
        ((c + 0.055) / 1.055).powf(2.4)
    }
}

/// The exact sRGB encoding curve, on `[0, 1]`.
pub(crate) fn linear_to_srgb(v: f64) -> f64 {
    if v <= 0.0031308 {
        12.92 * v
    } else {
        1.055 * v.powf(1.0 / 2.4) - 0.055
    }
}

/// An 8-bit preview code: clamped to `[0, 1]`, NaN as 0, rounded.
fn preview_code(v: f32) -> u8 {
    if v.is_nan() || v <= 0.0 {
        return 0;
    }
    let s = linear_to_srgb(f64::from(v).min(1.0));
    (s * 255.0).round() as u8
}

/// Which of the two formats to decode.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Ldr {
    Png,
    Jpeg,
}

/// Reads a PNG or JPEG file to linear RGB.
pub(crate) fn read(path: &Path, kind: Ldr, limits: &Limits) -> Result<Raster, IoError> {
    let opened = open(path, kind)?;
    let (w, h) = opened.dimensions();
    limits.check(path, w as usize, h as usize)?;
    let img = opened.decode(path, decoder_limits(limits))?;
    Ok(to_linear(img))
}

/// The most bytes deflate (RFC 1951) can expand one byte of its stream
/// to: a 258-byte match coded in 2 bits (a 1-bit length code and a 1-bit
/// distance code, neither with extra bits) is 1032 bytes a byte.
const DEFLATE_MAX_RATIO: u128 = 1032;

/// An LDR file opened and its header read: the size is known, no pixel
/// has been decoded and no pixel memory allocated. What the header says
/// is checked against the file before a decoder may trust it: a PNG's
/// size against what its bytes can hold, a JPEG's end-of-image marker.
pub(crate) enum Opened {
    Png {
        /// Boxed: the PNG decoder's state is some kilobytes, a JPEG's a
        /// buffer.
        decoder: Box<PngDecoder<BufReader<File>>>,
        /// The file's length.
        len: u64,
        /// Bits per pixel from the IHDR, when it is well formed.
        bits: Option<u32>,
    },
    Jpeg(JpegDecoder<Cursor<Vec<u8>>>),
}

/// Opens `path` as `kind` and reads its header (module rules of
/// [`Opened`]).
pub(crate) fn open(path: &Path, kind: Ldr) -> Result<Opened, IoError> {
    let mut file = super::open_for_read(path)?;
    let len = file.metadata().map_err(|e| IoError::read(path, e))?.len();
    match kind {
        Ldr::Png => {
            let bits = png_bits_per_pixel(&mut file).map_err(|e| IoError::read(path, e))?;
            let reader = BufReader::new(file);
            let decoder = super::guard_decoder(path, || {
                PngDecoder::with_limits(reader, image::Limits::no_limits())
                    .map_err(|e| map_err(path, e))
            })?;
            Ok(Opened::Png {
                decoder: Box::new(decoder),
                len,
                bits,
            })
        }
        Ldr::Jpeg => {
            let mut bytes = Vec::with_capacity(usize::try_from(len).unwrap_or(0));
            file.read_to_end(&mut bytes)
                .map_err(|e| IoError::read(path, e))?;
            jpeg_complete(path, &bytes)?;
            let d = super::guard_decoder(path, || {
                JpegDecoder::new(Cursor::new(bytes)).map_err(|e| map_err(path, e))
            })?;
            Ok(Opened::Jpeg(d))
        }
    }
}

impl Opened {
    /// Width and height, from the header.
    pub(crate) fn dimensions(&self) -> (u32, u32) {
        match self {
            Opened::Png { decoder, .. } => decoder.dimensions(),
            Opened::Jpeg(d) => d.dimensions(),
        }
    }

    /// The decoded pixels' type, from the header.
    pub(crate) fn color_type(&self) -> ColorType {
        match self {
            Opened::Png { decoder, .. } => decoder.color_type(),
            Opened::Jpeg(d) => d.color_type(),
        }
    }

    /// Decodes the pixels, the decoders' memory bounded by `limits`; a
    /// PNG whose bytes cannot hold its size is refused first (checked
    /// here, after the caller's own checks of the size, so that their
    /// more specific message wins).
    pub(crate) fn decode(
        self,
        path: &Path,
        limits: image::Limits,
    ) -> Result<DynamicImage, IoError> {
        if let Opened::Png {
            decoder,
            len,
            bits: Some(bits),
        } = &self
        {
            let (w, h) = decoder.dimensions();
            png_data_fits(path, *len, w, h, *bits)?;
        }
        super::guard_decoder(path, || {
            let decoded = match self {
                Opened::Png { mut decoder, .. } => decoder
                    .set_limits(limits)
                    .and_then(|()| DynamicImage::from_decoder(*decoder)),
                Opened::Jpeg(mut d) => d
                    .set_limits(limits)
                    .and_then(|()| DynamicImage::from_decoder(d)),
            };
            decoded.map_err(|e| map_err(path, e))
        })
    }
}

/// Bits per pixel of a PNG from its IHDR (depth times channels), the
/// file left at its start; `None` when the first chunk is not a
/// well-formed IHDR (the decoder says what is wrong).
fn png_bits_per_pixel(file: &mut File) -> std::io::Result<Option<u32>> {
    let mut head = [0u8; 26];
    let got = file.read(&mut head)?;
    file.seek(SeekFrom::Start(0))?;
    if got < head.len() || &head[12..16] != b"IHDR" {
        return Ok(None);
    }
    let channels = match head[25] {
        0 | 3 => 1,
        2 => 3,
        4 => 2,
        6 => 4,
        _ => return Ok(None),
    };
    Ok(Some(u32::from(head[24]) * channels))
}

/// Refuses a PNG whose header claims more pixel bytes than its file can
/// hold: its pixel data is a deflate stream shorter than the file, which
/// expands at most [`DEFLATE_MAX_RATIO`] times, so a few hundred bytes
/// cannot be a 16384 x 16384 image (and the decoder would allocate the
/// whole image before finding out).
fn png_data_fits(path: &Path, len: u64, w: u32, h: u32, bits: u32) -> Result<(), IoError> {
    let pixel_bytes = u128::from(w) * u128::from(h) * u128::from(bits) / 8;
    if u128::from(len) * DEFLATE_MAX_RATIO < pixel_bytes {
        return Err(IoError::truncated(
            path,
            format!(
                "the header's {w}x{h} at {bits} bits a pixel is {pixel_bytes} bytes, more than \
                 the file's {len} bytes can hold (deflate expands at most {DEFLATE_MAX_RATIO} times)"
            ),
        ));
    }
    Ok(())
}

/// Refuses a JPEG that stops before its end-of-image marker: the
/// decoder would fill what is missing with grey and say nothing. Walks
/// the markers (ITU-T T.81 annex B): segments by their length, the
/// entropy-coded data after each start of scan up to the next marker
/// (`FF` followed by neither `00`, a stuffed byte, nor a restart marker
/// `D0`..`D7`). What is not a JPEG at all is left to the decoder.
fn jpeg_complete(path: &Path, b: &[u8]) -> Result<(), IoError> {
    if !b.starts_with(&[0xff, 0xd8]) {
        return Ok(());
    }
    let ends = |what: String| Err(IoError::truncated(path, what));
    let n = b.len();
    let mut i = 2;
    loop {
        if i >= n {
            return ends(format!(
                "the file ends at byte {n} without the end-of-image marker"
            ));
        }
        if b[i] != 0xff {
            // Not a marker where one must be: corrupt, the decoder's to say.
            return Ok(());
        }
        while i < n && b[i] == 0xff {
            i += 1;
        }
        if i >= n {
            return ends(format!("the file ends at byte {n} inside a marker"));
        }
        let marker = b[i];
        i += 1;
        match marker {
            0xd9 => return Ok(()),
            0x01 | 0xd0..=0xd8 => continue,
            _ => {}
        }
        if i + 2 > n {
            return ends(format!(
                "the file ends at byte {n} in the length of marker FF{marker:02X}"
            ));
        }
        let len = usize::from(u16::from_be_bytes([b[i], b[i + 1]]));
        if len < 2 {
            return Ok(());
        }
        if i + len > n {
            return ends(format!(
                "marker FF{marker:02X} at byte {} announces {len} bytes, the file ends at byte {n}",
                i - 2
            ));
        }
        i += len;
        if marker == 0xda {
            let scan = i;
            loop {
                match b[i..].iter().position(|&x| x == 0xff) {
                    Some(k) if i + k + 1 < n => {
                        let next = b[i + k + 1];
                        if next == 0x00 || (0xd0..=0xd7).contains(&next) {
                            i += k + 2;
                            continue;
                        }
                        i += k;
                        break;
                    }
                    _ => {
                        return ends(format!(
                            "the scan data from byte {scan} stops at byte {n}, the end of the \
                             file, without the end-of-image marker"
                        ))
                    }
                }
            }
        }
    }
}

/// The `image` crate's limits: ours are checked first, with our message;
/// these only bound the decoders' memory.
pub(crate) fn decoder_limits(limits: &Limits) -> image::Limits {
    let mut l = image::Limits::no_limits();
    let pixels = u64::try_from(limits.max_pixels).unwrap_or(u64::MAX);
    l.max_alloc = Some(
        pixels
            .saturating_mul(DECODE_BYTES_PER_PIXEL)
            .saturating_add(DECODE_SLACK_BYTES),
    );
    l
}

fn to_linear(img: DynamicImage) -> Raster {
    let (width, height) = (img.width() as usize, img.height() as usize);
    let texels = match img {
        DynamicImage::ImageLuma8(_)
        | DynamicImage::ImageLumaA8(_)
        | DynamicImage::ImageRgb8(_)
        | DynamicImage::ImageRgba8(_) => {
            let lut: [f32; 256] = std::array::from_fn(|k| srgb_to_linear(k as f64 / 255.0) as f32);
            img.into_rgb8()
                .pixels()
                .map(|p| p.0.map(|c| lut[usize::from(c)]))
                .collect()
        }
        _ => img
            .into_rgb16()
            .pixels()
            .map(|p| p.0.map(|c| srgb_to_linear(f64::from(c) / 65535.0) as f32))
            .collect(),
    };
    Raster {
        width,
        height,
        texels,
    }
}

/// An `image` error as one readable line: the cause in words, never a
/// Rust debug structure (the `png` crate prints chunk types as
/// `ChunkType { type: IDAT, critical: true, ... }`).
pub(crate) fn map_err(path: &Path, e: ImageError) -> IoError {
    match e {
        ImageError::IoError(e) if e.kind() == std::io::ErrorKind::UnexpectedEof => {
            IoError::truncated(path, "the file ends early")
        }
        ImageError::IoError(e) => IoError::read(path, e),
        ImageError::Unsupported(u) => IoError::unsupported(path, readable(&u.to_string())),
        ImageError::Limits(l) => IoError::unsupported(path, l.to_string()),
        ImageError::Decoding(d) => {
            // The decoder's own message, without "Format error decoding Png: ".
            let text =
                std::error::Error::source(&d).map_or_else(|| d.to_string(), |s| s.to_string());
            if let Some(chunk) = crc_chunk(&text) {
                return IoError::Checksum {
                    path: path.to_path_buf(),
                    chunk,
                };
            }
            IoError::decode(path, readable(&text))
        }
        other => IoError::decode(path, readable(&other.to_string())),
    }
}

/// The chunk of a `png` CRC error ("CRC error: expected 0x.. have 0x..
/// while decoding ChunkType { type: IDAT, ... } chunk.").
fn crc_chunk(text: &str) -> Option<String> {
    if !text.starts_with("CRC error") {
        return None;
    }
    let name = chunk_name(text)?;
    Some(name.to_string())
}

/// The four letters after the first `type: `.
fn chunk_name(text: &str) -> Option<&str> {
    let at = text.find("type: ")? + "type: ".len();
    let rest = &text[at..];
    let end = rest.find([',', ' ', '}']).unwrap_or(rest.len());
    Some(&rest[..end]).filter(|n| !n.is_empty())
}

/// A decoder's message as words: chunk types by name, quotes and a final
/// full stop dropped, a leading capital lowered (not an acronym's), and
/// anything still shaped like a debug structure cut off.
fn readable(text: &str) -> String {
    let mut s = text.trim().to_string();
    while let Some(start) = s.find("ChunkType {") {
        let end = s[start..].find('}').map_or(s.len(), |e| start + e + 1);
        let name = chunk_name(&s[start..end]).unwrap_or("a").to_string();
        s.replace_range(start..end, &name);
    }
    if let Some(rest) = s.strip_prefix("Corrupt deflate stream. ") {
        s = format!("the compressed pixel data is corrupt ({})", words(rest));
    }
    let s = s.trim_matches('"').trim_end_matches('.').trim();
    let cut = [s.find('{'), s.find("::")].into_iter().flatten().min();
    let s = match cut {
        Some(k) => s[..k].trim_end_matches([' ', ':', '(']).trim(),
        None => s,
    };
    if s.is_empty() {
        return "the data cannot be decoded".to_string();
    }
    let mut chars = s.chars();
    match (chars.next(), chars.next()) {
        (Some(a), Some(b)) if a.is_ascii_uppercase() && b.is_ascii_lowercase() => {
            a.to_ascii_lowercase().to_string() + &s[1..]
        }
        _ => s.to_string(),
    }
}

/// `InvalidDistanceCode` as `invalid distance code`.
fn words(ident: &str) -> String {
    let mut out = String::new();
    for c in ident.trim().chars() {
        if c.is_ascii_uppercase() && !out.is_empty() {
            out.push(' ');
        }
        out.push(c.to_ascii_lowercase());
    }
    out
}

/// Writes an 8-bit sRGB preview of `img` scaled by `2^exposure_ev`.
pub(crate) fn encode_png(
    w: &mut impl Write,
    img: View<'_>,
    exposure_ev: f32,
    path: &Path,
) -> Result<(), IoError> {
    let (Ok(width), Ok(height)) = (u32::try_from(img.width), u32::try_from(img.height)) else {
        return Err(IoError::unsupported(
            path,
            format!(
                "{}x{} is too large for PNG (at most {} a side)",
                img.width,
                img.height,
                u32::MAX
            ),
        ));
    };
    let scale = exposure_ev.exp2();
    let bytes: Vec<u8> = img
        .texels
        .iter()
        .flat_map(|t| t.map(|c| preview_code(c * scale)))
        .collect();
    PngEncoder::new(w)
        .write_image(&bytes, width, height, ExtendedColorType::Rgb8)
        .map_err(|e| match e {
            ImageError::IoError(e) => IoError::write(path, e),
            other => IoError::write(path, std::io::Error::other(other.to_string())),
        })
}

#[cfg(test)]
mod tests {
    use super::*;
    use image::codecs::jpeg::JpegEncoder;

    fn read_file(name: &str, bytes: &[u8], limits: &Limits) -> Result<Raster, IoError> {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join(name);
        std::fs::write(&path, bytes).unwrap();
        let kind = if name.ends_with(".png") {
            Ldr::Png
        } else {
            Ldr::Jpeg
        };
        read(&path, kind, limits)
    }

    fn png_bytes(data: &[u8], w: u32, h: u32, color: ExtendedColorType) -> Vec<u8> {
        let mut out = Vec::new();
        PngEncoder::new(&mut out)
            .write_image(data, w, h, color)
            .unwrap();
        out
    }

    #[test]
    fn known_codes_decode_to_the_exact_curve() {
        // ((128 / 255 + 0.055) / 1.055)^2.4 = 0.21586050011389926.
        assert_eq!(srgb_to_linear(0.0), 0.0);
        assert_eq!(srgb_to_linear(1.0), 1.0);
        assert!((srgb_to_linear(128.0 / 255.0) - 0.215_860_500_113_899_26).abs() < 1e-15);
        // The linear segment: 10 / 255 / 12.92.
        assert!((srgb_to_linear(10.0 / 255.0) - 10.0 / 255.0 / 12.92).abs() < 1e-17);
        // The preview encoder inverts the decoder on every code.
        for k in 0..=255u8 {
            assert_eq!(preview_code(srgb_to_linear(f64::from(k) / 255.0) as f32), k);
        }
    }

    #[test]
    fn png_8_and_16_bit_grey_and_alpha() {
        let lim = Limits::default();
        let rgb = png_bytes(&[0, 128, 255, 10, 20, 30], 2, 1, ExtendedColorType::Rgb8);
        let r = read_file("a.png", &rgb, &lim).unwrap();
        assert_eq!((r.width, r.height), (2, 1));
        assert_eq!(r.texels[0], [0.0, 0.2158605, 1.0]);
        assert_eq!(r.texels[1][0], (srgb_to_linear(10.0 / 255.0)) as f32);

        let grey = png_bytes(&[128, 255], 2, 1, ExtendedColorType::L8);
        let r = read_file("g.png", &grey, &lim).unwrap();
        assert_eq!(r.texels, vec![[0.2158605; 3], [1.0; 3]]);

        let rgba = png_bytes(&[128, 128, 128, 0], 1, 1, ExtendedColorType::Rgba8);
        let r = read_file("a.png", &rgba, &lim).unwrap();
        assert_eq!(r.texels, vec![[0.2158605; 3]]);

        // 16-bit: 0x8080 / 65535 = 128 / 255 exactly.
        let wide = png_bytes(&[0x80, 0x80, 0xff, 0xff], 2, 1, ExtendedColorType::L16);
        let r = read_file("w.png", &wide, &lim).unwrap();
        assert_eq!(r.texels, vec![[0.2158605; 3], [1.0; 3]]);
    }

    #[test]
    fn jpeg_reads_to_linear() {
        // A flat grey survives JPEG's quantisation to within a code or so.
        let mut jpg = Vec::new();
        JpegEncoder::new_with_quality(&mut jpg, 95)
            .write_image(&[128u8; 16 * 16 * 3], 16, 16, ExtendedColorType::Rgb8)
            .unwrap();
        let r = read_file("a.jpg", &jpg, &Limits::default()).unwrap();
        assert_eq!((r.width, r.height), (16, 16));
        for t in &r.texels {
            for c in t {
                assert!((c - 0.2158605).abs() < 0.005, "{t:?}");
            }
        }
    }

    #[test]
    fn preview_round_trip_with_exposure() {
        // Values that are exact codes after the 2^-1 exposure read back as
        // those codes' linear values; out-of-range values clamp, NaN is 0.
        let codes: Vec<f32> = (0..=255u32)
            .map(|k| srgb_to_linear(f64::from(k) / 255.0) as f32)
            .collect();
        let mut texels: Vec<[f32; 3]> =
            codes.iter().map(|&v| [2.0 * v, 2.0 * v, 2.0 * v]).collect();
        texels.extend([[f32::NAN, -1.0, 1e9], [f32::INFINITY, 0.0, 0.5]]);
        texels.extend(std::iter::repeat_n([0.0; 3], 256 - 2));
        let view = View {
            width: 256,
            height: 2,
            texels: &texels,
        };
        let mut bytes = Vec::new();
        encode_png(&mut bytes, view, -1.0, Path::new("p.png")).unwrap();
        let r = read_file("p.png", &bytes, &Limits::default()).unwrap();
        for (k, (got, &want)) in r.texels.iter().zip(&codes).enumerate() {
            assert_eq!(*got, [want; 3], "code {k}");
        }
        assert_eq!(r.texels[256], [0.0, 0.0, 1.0]);
        assert_eq!(r.texels[257][0], 1.0);
        assert_eq!(r.texels[257][2], codes[usize::from(preview_code(0.25))]);
    }

    #[test]
    fn bad_pngs_are_errors_not_panics() {
        let lim = Limits::default();
        let data: Vec<u8> = (0..40 * 20 * 3).map(|i| (i * 7 % 251) as u8).collect();
        let good = png_bytes(&data, 40, 20, ExtendedColorType::Rgb8);
        for cut in [8, 20, 33, good.len() / 2, good.len() - 13] {
            assert!(read_file("t.png", &good[..cut], &lim).is_err(), "cut {cut}");
        }
        assert!(matches!(
            read_file("t.png", b"GIF89a....", &lim),
            Err(IoError::Decode { .. })
        ));
        assert!(matches!(
            read_file("t.png", &[], &lim),
            Err(IoError::Empty { .. })
        ));
        for pos in (0..good.len()).step_by(3) {
            let mut bad = good.clone();
            bad[pos] ^= 0xa5;
            let _ = read_file("t.png", &bad, &lim);
        }
        let small = Limits {
            max_pixels: 799,
            ..Limits::default()
        };
        let e = read_file("t.png", &good, &small).unwrap_err();
        assert_eq!(e.limits_size(), Some((40, 20)), "{e}");
    }
}
