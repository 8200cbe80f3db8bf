//! Stanford PLY, ASCII and binary (either byte order), through
//! `ply-rs-bw`: the `vertex` element's `x, y, z` (and `nx, ny, nz` when
//! present), the `face` element's `vertex_indices` (or `vertex_index`)
//! lists, split into fans. Other elements are read and ignored.
//!
//! The crate parses each header line and each element; this file drives it
//! one element at a time, so that every error says where it is, in words:
//! `line 12 (vertex 2 of 3): expected a number, found 'abc'`, or
//! `the file ends in face 1,203 of 2,000` (elements and lines counted from
//! 1), never the crate's debug structures. Before any data is read the
//! header's counts are checked against [`MAX_VERTICES`] and
//! [`MAX_TRIANGLES`], the header against [`MAX_PLY_HEADER_BYTES`]; a line
//! of ASCII data may be [`MAX_LINE_BYTES`] long.

use super::lines::{self, Line};
use super::{
    grouped, MeshError, RawMesh, MAX_LINE_BYTES, MAX_PLY_HEADER_BYTES, MAX_TRIANGLES, MAX_VERTICES,
};
use glam::Vec3;
use ply_rs_bw::parser::Parser;
use ply_rs_bw::ply::{
    DefaultElement, ElementDef, Encoding, Header, Property, PropertyAccess, PropertyType,
    ScalarType,
};
use std::io::{BufReader, Read};
use std::path::Path;

/// One `vertex` element.
#[derive(Default)]
struct Vertex {
    p: [f32; 3],
    n: [f32; 3],
    has_normal: [bool; 3],
}

/// One `face` element.
#[derive(Default)]
struct Face {
    corners: Vec<i64>,
}

fn scalar(p: &Property) -> Option<f64> {
    Some(match *p {
        Property::Char(v) => v.into(),
        Property::UChar(v) => v.into(),
        Property::Short(v) => v.into(),
        Property::UShort(v) => v.into(),
        Property::Int(v) => v.into(),
        Property::UInt(v) => v.into(),
        Property::Float(v) => v.into(),
        Property::Double(v) => v,
        _ => return None,
    })
}

impl PropertyAccess for Vertex {
    fn new() -> Self {
        Vertex::default()
    }
    fn set_property(&mut self, key: &str, property: Property) {
        let Some(v) = scalar(&property) else { return };
        match key {
            "x" => self.p[0] = v as f32,
            "y" => self.p[1] = v as f32,
            "z" => self.p[2] = v as f32,
            "nx" => (self.n[0], self.has_normal[0]) = (v as f32, true),
            "ny" => (self.n[1], self.has_normal[1]) = (v as f32, true),
            "nz" => (self.n[2], self.has_normal[2]) = (v as f32, true),
            _ => {}
        }
    }
}

impl PropertyAccess for Face {
    fn new() -> Self {
        Face::default()
    }
    fn set_property(&mut self, key: &str, property: Property) {
        if key != "vertex_indices" && key != "vertex_index" {
            return;
        }
        self.corners = match property {
            Property::ListChar(v) => v.into_iter().map(i64::from).collect(),
            Property::ListUChar(v) => v.into_iter().map(i64::from).collect(),
            Property::ListShort(v) => v.into_iter().map(i64::from).collect(),
            Property::ListUShort(v) => v.into_iter().map(i64::from).collect(),
            Property::ListInt(v) => v.into_iter().map(i64::from).collect(),
            Property::ListUInt(v) => v.into_iter().map(i64::from).collect(),
            _ => return,
        };
    }
}

/// The file under the buffer, noting whether it has ended (the crate
/// reports the end of the file inside a list as an invalid input).
struct Tracked<R> {
    inner: R,
    ended: bool,
}

impl<R: Read> Read for Tracked<R> {
    fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
        let n = self.inner.read(buf)?;
        if n == 0 && !buf.is_empty() {
            self.ended = true;
        }
        Ok(n)
    }
}

/// The reader and where it is.
struct Source<'a, R> {
    path: &'a Path,
    reader: BufReader<Tracked<R>>,
    encoding: Encoding,
    /// The last line read (ASCII), from 1.
    line: u64,
    buf: Vec<u8>,
}

/// The longest part of a line an error quotes.
const MAX_QUOTED_CHARS: usize = 60;

fn quoted(text: &str) -> String {
    let text = text.trim_end_matches(['\n', '\r']);
    let short: String = text.chars().take(MAX_QUOTED_CHARS).collect();
    let more = if short.len() < text.len() { "..." } else { "" };
    format!("'{}{more}'", short.escape_debug())
}

/// `vertex 2 of 3`, `face 1,203 of 2,000`: element `i` (from 0) of `def`.
fn which(def: &ElementDef, i: usize) -> String {
    format!(
        "{} {} of {}",
        def.name,
        grouped(i as u64 + 1),
        grouped(def.count as u64)
    )
}

impl<R: Read> Source<'_, R> {
    /// Element `i` of `def`, read by `parser`.
    fn element<E: PropertyAccess>(
        &mut self,
        parser: &Parser<E>,
        def: &ElementDef,
        i: usize,
    ) -> Result<E, MeshError> {
        let path = self.path;
        let ends = || MeshError::decode(path, format!("the file ends in {}", which(def, i)));
        let binary = match self.encoding {
            Encoding::Ascii => None,
            Encoding::BinaryLittleEndian => Some(true),
            Encoding::BinaryBigEndian => Some(false),
        };
        if let Some(little) = binary {
            let read = if little {
                parser.read_little_endian_element(&mut self.reader, def)
            } else {
                parser.read_big_endian_element(&mut self.reader, def)
            };
            return read.map_err(|e| {
                if self.reader.get_ref().ended || e.kind() == std::io::ErrorKind::UnexpectedEof {
                    ends()
                } else {
                    MeshError::decode(path, format!("{}: {e}", which(def, i)))
                }
            });
        }
        self.line += 1;
        match lines::read_line(&mut self.reader, &mut self.buf, MAX_LINE_BYTES)
            .map_err(|e| MeshError::open(path, e))?
        {
            Line::End => return Err(ends()),
            Line::TooLong => {
                return Err(MeshError::limit(
                    path,
                    format!(
                        "line {} is longer than {} bytes",
                        grouped(self.line),
                        grouped(MAX_LINE_BYTES)
                    ),
                ))
            }
            Line::Read => {}
        }
        let at = format!("line {} ({})", grouped(self.line), which(def, i));
        let text = std::str::from_utf8(&self.buf)
            .map_err(|_| MeshError::decode(path, format!("{at}: not text")))?;
        check_ascii(text, def).map_err(|what| MeshError::decode(path, format!("{at}: {what}")))?;
        parser
            .read_ascii_element(text, def)
            .map_err(|e| MeshError::decode(path, format!("{at}: {e}")))
    }
}

/// Whether `token` is a number as the PLY grammar of the crate has it:
/// `[+-]digits[.digits][(e|E)[+-]digits]`.
fn is_number(token: &str) -> bool {
    let b = token.as_bytes();
    let mut k = usize::from(matches!(b.first(), Some(b'+' | b'-')));
    let digits = |k: &mut usize| {
        let start = *k;
        while b.get(*k).is_some_and(u8::is_ascii_digit) {
            *k += 1;
        }
        *k > start
    };
    if !digits(&mut k) {
        return false;
    }
    if b.get(k) == Some(&b'.') {
        k += 1;
        if !digits(&mut k) {
            return false;
        }
    }
    if matches!(b.get(k), Some(b'e' | b'E')) {
        k += 1;
        if matches!(b.get(k), Some(b'+' | b'-')) {
            k += 1;
        }
        if !digits(&mut k) {
            return false;
        }
    }
    k == b.len()
}

/// The range of an integer type, or `None` for a float type.
fn integer_range(t: &ScalarType) -> Option<(i64, i64, &'static str)> {
    Some(match t {
        ScalarType::Char => (i8::MIN.into(), i8::MAX.into(), "char"),
        ScalarType::UChar => (0, u8::MAX.into(), "uchar"),
        ScalarType::Short => (i16::MIN.into(), i16::MAX.into(), "short"),
        ScalarType::UShort => (0, u16::MAX.into(), "ushort"),
        ScalarType::Int => (i32::MIN.into(), i32::MAX.into(), "int"),
        ScalarType::UInt => (0, u32::MAX.into(), "uint"),
        ScalarType::Float | ScalarType::Double => return None,
    })
}

/// The value of `token` for a property of type `t` (an integer's value,
/// 0 for a float), or what is wrong with it.
fn check_value(token: Option<&str>, t: &ScalarType, what: &str) -> Result<i64, String> {
    let token = token.ok_or_else(|| format!("the line ends before {what}"))?;
    match integer_range(t) {
        None if is_number(token) => Ok(0),
        None => Err(format!("expected a number, found {}", quoted(token))),
        Some((lo, hi, name)) => match token.parse::<i64>() {
            Ok(v) if (lo..=hi).contains(&v) => Ok(v),
            Ok(v) => Err(format!("{v} is out of the range of {name}, {what}")),
            Err(_) => Err(format!("expected an integer, found {}", quoted(token))),
        },
    }
}

/// Checks an ASCII element line against its properties, so that what is
/// wrong is said in words before the crate parses it.
fn check_ascii(text: &str, def: &ElementDef) -> Result<(), String> {
    let mut tokens = text
        .trim_end_matches(['\n', '\r'])
        .split([' ', '\t'])
        .filter(|t| !t.is_empty());
    for (name, p) in &def.properties {
        match &p.data_type {
            PropertyType::Scalar(t) => {
                check_value(tokens.next(), t, &format!("property {name}"))?;
            }
            PropertyType::List(count_type, item_type) => {
                let what = format!("the length of list {name}");
                let n = check_value(tokens.next(), count_type, &what)?;
                if n < 0 {
                    return Err(format!("list {name} has a negative length, {n}"));
                }
                for k in 0..n {
                    let what = format!("item {} of the {n} of list {name}", k + 1);
                    check_value(tokens.next(), item_type, &what)?;
                }
            }
        }
    }
    Ok(())
}

/// Reads the header, line by line, up to `end_header` (`source.line` is
/// then its last line).
fn read_header<R: Read>(source: &mut Source<'_, R>) -> Result<Header, MeshError> {
    let path = source.path;
    let parser = Parser::<DefaultElement>::new();
    let mut text = Vec::new();
    let too_long = || {
        MeshError::limit(
            path,
            format!(
                "the header is longer than {} bytes",
                grouped(MAX_PLY_HEADER_BYTES)
            ),
        )
    };
    loop {
        source.line += 1;
        let budget = MAX_PLY_HEADER_BYTES - text.len() as u64;
        match lines::read_line(&mut source.reader, &mut source.buf, budget)
            .map_err(|e| MeshError::open(path, e))?
        {
            Line::End => {
                return Err(MeshError::decode(
                    path,
                    "the file ends in the header (no end_header line)",
                ))
            }
            Line::TooLong => return Err(too_long()),
            Line::Read => {}
        }
        if (text.len() + source.buf.len()) as u64 > MAX_PLY_HEADER_BYTES {
            return Err(too_long());
        }
        let at = format!("line {}", grouped(source.line));
        let line = std::str::from_utf8(&source.buf)
            .map_err(|_| MeshError::decode(path, format!("{at}: the header is not text")))?;
        if source.line == 1 && line.trim_end() != "ply" {
            return Err(MeshError::decode(
                path,
                "not a PLY file (the first line is not 'ply')",
            ));
        }
        if parser.read_header_line(line).is_err() {
            return Err(MeshError::decode(
                path,
                format!("{at}: not a PLY header line: {}", quoted(line)),
            ));
        }
        text.extend_from_slice(&source.buf);
        if line.trim_end() == "end_header" {
            break;
        }
    }
    parser
        .read_header(&mut &text[..])
        .map_err(|e| MeshError::decode(path, format!("the header: {e}")))
}

pub(crate) fn read(path: &Path) -> Result<RawMesh, MeshError> {
    let file = super::open_mesh(path)?;
    let mut source = Source {
        path,
        reader: BufReader::new(Tracked {
            inner: file,
            ended: false,
        }),
        encoding: Encoding::Ascii,
        line: 0,
        buf: Vec::new(),
    };
    let header = read_header(&mut source)?;
    source.encoding = header.encoding;
    for def in header.elements.values() {
        let (limit, noun) = match def.name.as_str() {
            "vertex" => (MAX_VERTICES, "vertices".to_string()),
            "face" => (MAX_TRIANGLES, "faces".to_string()),
            other => (MAX_VERTICES, format!("'{other}' elements")),
        };
        if def.count as u64 > limit {
            return Err(MeshError::limit(
                path,
                format!(
                    "{} {noun}, more than the {} a mesh may have",
                    grouped(def.count as u64),
                    grouped(limit)
                ),
            ));
        }
    }
    let vertex_parser = Parser::<Vertex>::new();
    let face_parser = Parser::<Face>::new();
    let other_parser = Parser::<DefaultElement>::new();
    let mut raw = RawMesh::default();
    let mut vertices_seen = false;
    let mut all_normals = true;
    let limit = u32::MAX as i64;
    // Reserved up to what a small file needs; a large count grows as read.
    let reserve = |count: usize| count.min(1 << 16);
    let mut corners = Vec::new();
    for def in header.elements.values() {
        match def.name.as_str() {
            "vertex" => {
                vertices_seen = true;
                raw.positions.reserve(reserve(def.count));
                for i in 0..def.count {
                    let v = source.element(&vertex_parser, def, i)?;
                    all_normals &= v.has_normal == [true; 3];
                    raw.positions.push(Vec3::from_array(v.p));
                    if all_normals {
                        raw.normals.push(Vec3::from_array(v.n));
                    }
                }
            }
            "face" => {
                raw.triangles.reserve(reserve(def.count));
                for f in 0..def.count {
                    let face = source.element(&face_parser, def, f)?;
                    corners.clear();
                    for &c in &face.corners {
                        if !(0..limit).contains(&c) {
                            return Err(MeshError::invalid(
                                path,
                                format!("{}: index {c} is not a vertex", which(def, f)),
                            ));
                        }
                        corners.push(c as u32);
                    }
                    raw.push_polygon(&corners);
                    if raw.triangles.len() as u64 > MAX_TRIANGLES {
                        return Err(MeshError::limit(
                            path,
                            format!(
                                "the faces make more than {} triangles, the most a mesh may have",
                                grouped(MAX_TRIANGLES)
                            ),
                        ));
                    }
                }
            }
            _ => {
                for i in 0..def.count {
                    source.element(&other_parser, def, i)?;
                }
            }
        }
    }
    if !vertices_seen {
        return Err(MeshError::decode(path, "no vertex element"));
    }
    if !all_normals {
        raw.normals.clear();
    }
    Ok(raw)
}
