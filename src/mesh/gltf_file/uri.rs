//! glTF buffer URIs: where a buffer's bytes come from, under the rules of
//! the module documentation. `data:` URIs are decoded here (base64); any
//! other URI is a relative reference (RFC 3986), percent-decoded, that
//! must stay inside the mesh's folder.

use crate::mesh::MeshError;
use std::path::{Path, PathBuf};

/// Where a buffer's bytes are.
pub(crate) enum Resolved {
    /// Decoded from a `data:` URI.
    Data(Vec<u8>),
    /// In this file.
    File(PathBuf),
}

/// The longest part of a URI an error quotes.
const MAX_QUOTED_CHARS: usize = 80;

fn quoted(uri: &str) -> String {
    let short: String = uri.chars().take(MAX_QUOTED_CHARS).collect();
    let more = if short.len() < uri.len() { "..." } else { "" };
    format!("'{}{more}'", short.escape_debug())
}

/// Buffer `index` of the glTF file `mesh`, whose URI is `uri`.
pub(crate) fn resolve(mesh: &Path, index: usize, uri: &str) -> Result<Resolved, MeshError> {
    match uri.strip_prefix("data:") {
        Some(data) => decode_data(data)
            .map(Resolved::Data)
            .map_err(|why| MeshError::buffer(mesh, index, format!("data: uri {why}"))),
        None => relative_file(mesh, index, uri).map(Resolved::File),
    }
}

/// The file a URI that is not a `data:` URI names, beside `mesh`.
pub(crate) fn relative_file(mesh: &Path, index: usize, uri: &str) -> Result<PathBuf, MeshError> {
    let refuse = |why: String| MeshError::buffer(mesh, index, why);
    if uri.is_empty() {
        return Err(refuse("empty uri".to_string()));
    }
    let absolute = || {
        refuse(format!(
            "uri {} is absolute; a glTF buffer uri is relative to the mesh's folder",
            quoted(uri)
        ))
    };
    if has_scheme(uri) || uri.starts_with(['/', '\\']) {
        return Err(absolute());
    }
    let decoded = percent_decoded(uri).ok_or_else(|| {
        refuse(format!(
            "uri {} has a bad percent-encoding (a % not followed by two hex digits, or not UTF-8)",
            quoted(uri)
        ))
    })?;
    if decoded.starts_with(['/', '\\']) {
        return Err(absolute());
    }
    let mut parts: Vec<&str> = Vec::new();
    for part in decoded.split('/') {
        match part {
            "" | "." => {}
            ".." => {
                if parts.pop().is_none() {
                    return Err(refuse(format!(
                        "uri {} climbs outside the mesh's folder",
                        quoted(uri)
                    )));
                }
            }
            name => parts.push(name),
        }
    }
    if parts.is_empty() {
        return Err(refuse(format!(
            "uri {} names the mesh's folder, not a file",
            quoted(uri)
        )));
    }
    let mut file = mesh.parent().unwrap_or(Path::new("")).to_path_buf();
    file.extend(parts);
    Ok(file)
}

/// Whether `uri` starts with a scheme (`file:`, `http:`, `C:`): RFC 3986,
/// `ALPHA *( ALPHA / DIGIT / "+" / "-" / "." ) ":"`.
fn has_scheme(uri: &str) -> bool {
    let Some((scheme, _)) = uri.split_once(':') else {
        return false;
    };
    let mut chars = scheme.chars();
    chars.next().is_some_and(|c| c.is_ascii_alphabetic())
        && chars.all(|c| c.is_ascii_alphanumeric() || matches!(c, '+' | '-' | '.'))
}

/// `uri` with every `%XY` replaced by its byte; `None` for a `%` without
/// two hex digits or bytes that are not UTF-8.
fn percent_decoded(uri: &str) -> Option<String> {
    let bytes = uri.as_bytes();
    let mut out = Vec::with_capacity(bytes.len());
    let mut k = 0;
    while k < bytes.len() {
        if bytes[k] == b'%' {
            let hex = bytes.get(k + 1..k + 3)?;
            let hex = std::str::from_utf8(hex).ok()?;
            out.push(u8::from_str_radix(hex, 16).ok()?);
            k += 3;
        } else {
            out.push(bytes[k]);
            k += 1;
        }
    }
    String::from_utf8(out).ok()
}

/// The bytes of a `data:` URI after `data:`: `[<media type>];base64,<data>`
/// (glTF embeds buffers in base64 only).
fn decode_data(data: &str) -> Result<Vec<u8>, String> {
    let (head, body) = data
        .split_once(',')
        .ok_or_else(|| "has no ',' before its data".to_string())?;
    if !head.ends_with(";base64") {
        return Err(format!("is not base64 ({})", quoted(head)));
    }
    base64(body).ok_or_else(|| "is not valid base64".to_string())
}

/// Decodes base64 (RFC 4648, the standard alphabet, padding optional).
fn base64(text: &str) -> Option<Vec<u8>> {
    let text = text
        .strip_suffix("==")
        .or(text.strip_suffix('='))
        .unwrap_or(text);
    if text.len() % 4 == 1 {
        return None;
    }
    let mut out = Vec::with_capacity(text.len() / 4 * 3 + 2);
    let (mut acc, mut bits) = (0u32, 0u32);
    for b in text.bytes() {
        let v = match b {
            b'A'..=b'Z' => b - b'A',
            b'a'..=b'z' => b - b'a' + 26,
            b'0'..=b'9' => b - b'0' + 52,
            b'+' => 62,
            b'/' => 63,
            _ => return None,
        };
        acc = (acc << 6) | u32::from(v);
        bits += 6;
        if bits >= 8 {
            bits -= 8;
            out.push((acc >> bits) as u8);
            acc &= (1 << bits) - 1;
        }
    }
    Some(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn base64_decodes_the_rfc_4648_test_vectors() {
        // RFC 4648 section 10.
        for (plain, coded) in [
            ("", ""),
            ("f", "Zg=="),
            ("fo", "Zm8="),
            ("foo", "Zm9v"),
            ("foob", "Zm9vYg=="),
            ("fooba", "Zm9vYmE="),
            ("foobar", "Zm9vYmFy"),
        ] {
            assert_eq!(base64(coded).as_deref(), Some(plain.as_bytes()), "{coded}");
        }
        assert_eq!(base64("Zm9v!"), None);
        assert_eq!(base64("Z"), None);
    }

    #[test]
    fn uris_resolve_inside_the_folder_or_are_refused() {
        let mesh = Path::new("/m/a.gltf");
        let file = |uri| relative_file(mesh, 0, uri).map_err(|e| e.to_string());
        assert_eq!(file("b.bin").unwrap(), Path::new("/m/b.bin"));
        assert_eq!(file("sp%20ace.bin").unwrap(), Path::new("/m/sp ace.bin"));
        assert_eq!(file("./x/../y/b.bin").unwrap(), Path::new("/m/y/b.bin"));
        for (uri, why) in [
            ("", "empty uri"),
            ("../b.bin", "outside"),
            ("x/../../b.bin", "outside"),
            ("%2E%2E/b.bin", "outside"),
            ("/etc/passwd", "absolute"),
            ("%2Fetc/passwd", "absolute"),
            ("file:///etc/passwd", "absolute"),
            ("C:/b.bin", "absolute"),
            ("b%2.bin", "percent"),
            ("b%ff.bin", "percent"),
            ("x/..", "not a file"),
        ] {
            let e = file(uri).unwrap_err();
            assert!(
                e.starts_with("/m/a.gltf: buffer 0: ") && e.contains(why),
                "{uri}: {e}"
            );
        }
    }
}
