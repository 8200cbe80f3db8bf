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
use image::{DynamicImage, ExtendedColorType, ImageDecoder, ImageEncoder, ImageError};
use std::io::{BufReader, Write};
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
    let file = super::open_for_read(path)?;
    let reader = BufReader::new(file);
    let image_limits = decoder_limits(limits);
    super::guard_decoder(path, || match kind {
        Ldr::Png => {
            let d = PngDecoder::with_limits(reader, image_limits.clone())
                .map_err(|e| map_err(path, e))?;
            decode(d, path, limits, image_limits)
        }
        Ldr::Jpeg => {
            let d = JpegDecoder::new(reader).map_err(|e| map_err(path, e))?;
            decode(d, path, limits, image_limits)
        }
    })
}

/// The `image` crate's limits: ours are checked first, with our message;
/// these only bound the decoders' memory.
fn decoder_limits(limits: &Limits) -> image::Limits {
    let mut l = image::Limits::no_limits();
    let pixels = u64::try_from(limits.max_pixels).unwrap_or(u64::MAX);
    l.max_alloc = Some(
        pixels
            .saturating_mul(DECODE_BYTES_PER_PIXEL)
            .saturating_add(DECODE_SLACK_BYTES),
    );
    l
}

fn decode(
    mut decoder: impl ImageDecoder,
    path: &Path,
    limits: &Limits,
    image_limits: image::Limits,
) -> Result<Raster, IoError> {
    let (w, h) = decoder.dimensions();
    limits.check(path, w as usize, h as usize)?;
    decoder
        .set_limits(image_limits)
        .map_err(|e| map_err(path, e))?;
    let img = DynamicImage::from_decoder(decoder).map_err(|e| map_err(path, e))?;
    Ok(to_linear(img))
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

fn map_err(path: &Path, e: ImageError) -> IoError {
    match e {
        ImageError::IoError(e) if e.kind() == std::io::ErrorKind::UnexpectedEof => {
            IoError::truncated(path, "the file ends early")
        }
        ImageError::IoError(e) => IoError::read(path, e),
        ImageError::Unsupported(u) => IoError::unsupported(path, u.to_string()),
        ImageError::Limits(l) => IoError::unsupported(path, l.to_string()),
        other => IoError::decode(path, other.to_string()),
    }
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
        assert!(
            matches!(
                e,
                IoError::Limits {
                    width: 40,
                    height: 20,
                    ..
                }
            ),
            "{e}"
        );
    }
}
