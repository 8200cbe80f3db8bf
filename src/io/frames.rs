//! Camera frames as their raw 8-bit codes, for `capture-merge`.
//!
//! Unlike [`super::read_map`], nothing here decodes sRGB: a capture's
//! response curve (CONVENTIONS section 6) is what linearises its frames,
//! so the codes `0..=255` reach the capture code unchanged. Grey frames
//! give three equal channels; alpha is dropped; 16-bit frames are refused
//! (a response curve has 256 rows).
//!
//! The exposure time and ISO of a frame come from its EXIF
//! (`ExposureTime`, `PhotographicSensitivity`) through `kamadak-exif`.

use super::{IoError, Limits};
use image::codecs::jpeg::{JpegDecoder, JpegEncoder};
use image::codecs::png::{PngDecoder, PngEncoder};
use image::{DynamicImage, ExtendedColorType, ImageDecoder, ImageEncoder};
use std::io::BufReader;
use std::path::Path;

/// An 8-bit RGB frame, row 0 at the top, `3 * width * height` codes.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Frame8 {
    /// Columns.
    pub width: usize,
    /// Rows.
    pub height: usize,
    /// Codes, row-major, R G B per pixel.
    pub codes: Vec<u8>,
}

/// What a frame's EXIF says about its exposure.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ExifExposure {
    /// `ExposureTime` in seconds, when present, finite and positive.
    pub exposure_s: Option<f64>,
    /// `PhotographicSensitivity` (ISO), when present and positive.
    pub iso: Option<f64>,
}

/// Reads a PNG or JPEG frame to its 8-bit codes (the format from the
/// extension, the size checked against `limits` before decoding).
pub fn read_frame(path: &Path, limits: &Limits) -> Result<Frame8, IoError> {
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase);
    let png = match ext.as_deref() {
        Some("png") => true,
        Some("jpg" | "jpeg") => false,
        _ => {
            return Err(IoError::unsupported(
                path,
                "a frame must be .png, .jpg or .jpeg",
            ))
        }
    };
    let file = super::open_for_read(path)?;
    let reader = BufReader::new(file);
    super::guard_decoder(path, || {
        let img = if png {
            let d = PngDecoder::new(reader).map_err(|e| decode_error(path, e))?;
            checked(d, path, limits)?
        } else {
            let d = JpegDecoder::new(reader).map_err(|e| decode_error(path, e))?;
            checked(d, path, limits)?
        };
        let (width, height) = (img.width() as usize, img.height() as usize);
        let codes = match img {
            DynamicImage::ImageLuma8(_)
            | DynamicImage::ImageLumaA8(_)
            | DynamicImage::ImageRgb8(_)
            | DynamicImage::ImageRgba8(_) => img.into_rgb8().into_raw(),
            _ => {
                return Err(IoError::unsupported(
                    path,
                    "a frame must have 8 bits per channel (a response curve has 256 rows)",
                ))
            }
        };
        Ok(Frame8 {
            width,
            height,
            codes,
        })
    })
}

fn checked(
    decoder: impl ImageDecoder,
    path: &Path,
    limits: &Limits,
) -> Result<DynamicImage, IoError> {
    let (w, h) = decoder.dimensions();
    limits.check(path, w as usize, h as usize)?;
    DynamicImage::from_decoder(decoder).map_err(|e| decode_error(path, e))
}

fn decode_error(path: &Path, e: image::ImageError) -> IoError {
    match e {
        image::ImageError::IoError(e) if e.kind() == std::io::ErrorKind::UnexpectedEof => {
            IoError::truncated(path, "the file ends early")
        }
        image::ImageError::IoError(e) => IoError::read(path, e),
        other => IoError::decode(path, other.to_string()),
    }
}

/// The exposure time and ISO in a frame's EXIF; both `None` when the file
/// has no EXIF or no such fields (never an error: the caller decides
/// whether the exposure was needed).
pub fn read_exif_exposure(path: &Path) -> ExifExposure {
    let none = ExifExposure {
        exposure_s: None,
        iso: None,
    };
    let Ok(file) = std::fs::File::open(path) else {
        return none;
    };
    let Ok(exif) = exif::Reader::new().read_from_container(&mut BufReader::new(file)) else {
        return none;
    };
    let exposure_s = exif
        .get_field(exif::Tag::ExposureTime, exif::In::PRIMARY)
        .and_then(|f| match &f.value {
            exif::Value::Rational(v) => v.first().map(|r| r.to_f64()),
            _ => None,
        })
        .filter(|t| t.is_finite() && *t > 0.0);
    let iso = exif
        .get_field(exif::Tag::PhotographicSensitivity, exif::In::PRIMARY)
        .and_then(|f| f.value.get_uint(0))
        .map(f64::from)
        .filter(|iso| *iso > 0.0);
    ExifExposure { exposure_s, iso }
}

/// Writes a frame as PNG or JPEG (quality 95) by the extension, atomically.
pub fn write_frame(path: &Path, frame: &Frame8) -> Result<(), IoError> {
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase);
    let (w, h) = (frame.width as u32, frame.height as u32);
    super::write_atomic(path, |out| {
        let result = match ext.as_deref() {
            Some("png") => {
                PngEncoder::new(out).write_image(&frame.codes, w, h, ExtendedColorType::Rgb8)
            }
            Some("jpg" | "jpeg") => JpegEncoder::new_with_quality(out, 95).write_image(
                &frame.codes,
                w,
                h,
                ExtendedColorType::Rgb8,
            ),
            _ => {
                return Err(IoError::unsupported(
                    path,
                    "a frame must be .png, .jpg or .jpeg",
                ))
            }
        };
        result.map_err(|e| IoError::write(path, std::io::Error::other(e.to_string())))
    })
}
