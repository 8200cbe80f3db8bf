//! The key-value data: written sorted after `KTXwriter`, checked on
//! reading (KTX 2.0 specification, "Key/Value Data").
//!
//! Rules:
//! - Written: `KTXwriter` naming the tool and the crate version, then the
//!   caller's keys, sorted by key; each entry's length, key, NUL, value,
//!   NUL, padded with zeros to 4 bytes.
//! - Read: entries that fill `kvdByteLength`, keys UTF-8,
//!   NUL-terminated, without a byte order mark, sorted and unique, zero
//!   padding; `KTXorientation` `rd` and a `KTXswizzle` that keeps R, G, B
//!   in place; no key of another texture type, no unknown `KTX` key.

use super::vk_format;
use crate::io::container::TexelFormat;
use crate::io::IoError;
use std::path::Path;

/// Key-value entries and their values are padded to 4 bytes.
const KVD_ALIGN: usize = 4;
/// `KTXorientation` of a cube map's faces (the KTX 2.0 specification
/// requires `rd`), and the swizzles that leave R, G and B in place.
const CUBE_ORIENTATION: &[u8] = b"rd\0";
const PLAIN_SWIZZLES: [&[u8]; 6] = [
    b"rgba\0", b"rgb1\0", b"rgb0\0", b"rgbr\0", b"rgbg\0", b"rgbb\0",
];

/// Key-value data: `KTXwriter` first, then `keys` (which must sort after
/// it and among themselves), each value NUL-terminated and padded to 4.
pub(super) fn key_values(keys: &[(String, String)]) -> Vec<u8> {
    let writer = (
        "KTXwriter".to_string(),
        format!("lightprobe {}", env!("CARGO_PKG_VERSION")),
    );
    let mut entries: Vec<&(String, String)> = std::iter::once(&writer).chain(keys).collect();
    entries.sort_by(|a, b| a.0.as_bytes().cmp(b.0.as_bytes()));
    let mut out = Vec::new();
    for (key, value) in entries {
        let len = key.len() + 1 + value.len() + 1;
        out.extend_from_slice(&(len as u32).to_le_bytes());
        out.extend_from_slice(key.as_bytes());
        out.push(0);
        out.extend_from_slice(value.as_bytes());
        out.push(0);
        out.resize(out.len().next_multiple_of(4), 0);
    }
    out
}

/// Checks the key-value data `kvd` (KTX 2.0 specification, "Key/Value
/// Data"): entries that fill it exactly, each at least a 1-byte key and
/// its NUL, keys UTF-8 without a byte order mark, sorted by code point and
/// unique, padding zero; and the keys of the specification that would
/// change what the texels mean (an orientation other than `rd`, a swizzle
/// that moves R, G or B, metadata of other texture types) or that name no
/// key of it (`KTX`/`ktx` are reserved) refused.
pub(super) fn check_key_values(
    path: &Path,
    format: TexelFormat,
    kvd: &[u8],
) -> Result<(), IoError> {
    let corrupt = |detail: String| Err(IoError::decode(path, detail));
    let mut at = 0;
    let mut previous: Option<&[u8]> = None;
    let mut entry = 0;
    while at < kvd.len() {
        let left = kvd.len() - at;
        if left < 4 {
            return corrupt(format!(
                "key-value entry {entry}: {left} bytes left of kvdByteLength {}, too few for a keyAndValueByteLength",
                kvd.len()
            ));
        }
        let len = u32::from_le_bytes(kvd[at..at + 4].try_into().unwrap()) as usize;
        if len < 2 {
            return corrupt(format!(
                "key-value entry {entry}: keyAndValueByteLength {len} (at least 2: a 1-byte key and its NUL)"
            ));
        }
        if len > left - 4 {
            return corrupt(format!(
                "key-value entry {entry}: keyAndValueByteLength {len} runs past kvdByteLength {} ({} bytes left)",
                kvd.len(),
                left - 4
            ));
        }
        let pair = &kvd[at + 4..at + 4 + len];
        let Some(nul) = pair.iter().position(|&c| c == 0) else {
            return corrupt(format!(
                "key-value entry {entry}: the key has no NUL terminator"
            ));
        };
        let (key, value) = (&pair[..nul], &pair[nul + 1..]);
        let shown = String::from_utf8_lossy(key);
        if key.is_empty() {
            return corrupt(format!("key-value entry {entry}: an empty key"));
        }
        if key.starts_with(b"\xEF\xBB\xBF") {
            return corrupt(format!(
                "key-value entry {entry}: key {shown:?} starts with a byte order mark"
            ));
        }
        if std::str::from_utf8(key).is_err() {
            return corrupt(format!(
                "key-value entry {entry}: key {shown:?} is not UTF-8"
            ));
        }
        // UTF-8 byte order is code point order.
        if let Some(prev) = previous {
            if key == prev {
                return corrupt(format!(
                    "key-value entry {entry}: key {shown:?} appears twice"
                ));
            }
            if key < prev {
                return corrupt(format!(
                    "key-value entry {entry}: key {shown:?} sorts before {:?} (keys are sorted by code point)",
                    String::from_utf8_lossy(prev)
                ));
            }
        }
        check_known_key(path, format, entry, key, value)?;
        let end = at + 4 + len.next_multiple_of(KVD_ALIGN);
        if end > kvd.len() {
            return corrupt(format!(
                "key-value entry {entry}: its padding runs past kvdByteLength {}",
                kvd.len()
            ));
        }
        if let Some(p) = kvd[at + 4 + len..end].iter().find(|&&c| c != 0) {
            return corrupt(format!(
                "key-value entry {entry}: valuePadding byte {p} (padding is 0)"
            ));
        }
        previous = Some(key);
        at = end;
        entry += 1;
    }
    Ok(())
}

/// The value rules of the keys the KTX 2.0 specification defines.
fn check_known_key(
    path: &Path,
    format: TexelFormat,
    entry: usize,
    key: &[u8],
    value: &[u8],
) -> Result<(), IoError> {
    let name = String::from_utf8_lossy(key);
    let corrupt = |detail: String| Err(IoError::decode(path, detail));
    let text = |v: &[u8]| {
        v.split_last()
            .filter(|(&last, body)| last == 0 && std::str::from_utf8(body).is_ok())
            .is_some()
    };
    let shown = || {
        String::from_utf8_lossy(value)
            .trim_end_matches('\0')
            .to_string()
    };
    match key {
        b"KTXwriter" | b"KTXwriterScParams" | b"KTXastcDecodeMode" if !text(value) => {
            corrupt(format!(
                "key-value entry {entry}: {name}'s value is not a NUL-terminated UTF-8 string"
            ))
        }
        b"KTXorientation" if value != CUBE_ORIENTATION => Err(IoError::unsupported(
            path,
            format!(
                "KTXorientation {:?}: cube faces are read in orientation \"rd\", the one the specification allows them",
                shown()
            ),
        )),
        b"KTXswizzle" if !PLAIN_SWIZZLES.contains(&value) => Err(IoError::unsupported(
            path,
            format!(
                "KTXswizzle {:?}: texels are read with R, G and B in place (rgba)",
                shown()
            ),
        )),
        b"KTXwriter" | b"KTXwriterScParams" | b"KTXastcDecodeMode" | b"KTXorientation"
        | b"KTXswizzle" => Ok(()),
        b"KTXcubemapIncomplete" | b"KTXanimData" => corrupt(format!(
            "key-value entry {entry}: {name} in a cube map with faceCount 6; it belongs to arrays"
        )),
        b"KTXglFormat" | b"KTXdxgiFormat__" | b"KTXmetalPixelFormat" => corrupt(format!(
            "key-value entry {entry}: {name} with vkFormat {} (it is for VK_FORMAT_UNDEFINED only)",
            vk_format(format)
        )),
        _ if key.starts_with(b"KTX") || key.starts_with(b"ktx") => corrupt(format!(
            "key-value entry {entry}: key {name:?} starts with KTX or ktx, which are reserved, and the specification defines no such key"
        )),
        _ => Ok(()),
    }
}
