//! Lines of text read with a bound, so that a file of one endless line
//! (5 GB of zeros) is refused after [`MAX_LINE_BYTES`](super::MAX_LINE_BYTES)
//! instead of read into memory.

use std::io::{BufRead, Read};

/// How a bounded read of one line ended.
#[derive(Debug, PartialEq, Eq)]
pub(crate) enum Line {
    /// A line (its `\n` included, unless the file ends without one).
    Read,
    /// The file ended before any byte of a line.
    End,
    /// The line is longer than the limit; what was read is left in `buf`.
    TooLong,
}

/// Reads the next line into `buf` (cleared first), at most `limit` bytes
/// of it.
pub(crate) fn read_line<R: BufRead>(
    reader: &mut R,
    buf: &mut Vec<u8>,
    limit: u64,
) -> std::io::Result<Line> {
    buf.clear();
    loop {
        let chunk = reader.fill_buf()?;
        if chunk.is_empty() {
            return Ok(if buf.is_empty() {
                Line::End
            } else {
                Line::Read
            });
        }
        let (take, done) = match chunk.iter().position(|&b| b == b'\n') {
            Some(i) => (i + 1, true),
            None => (chunk.len(), false),
        };
        buf.extend_from_slice(&chunk[..take]);
        reader.consume(take);
        let length = buf.len() - usize::from(done);
        if length as u64 > limit {
            return Ok(Line::TooLong);
        }
        if done {
            return Ok(Line::Read);
        }
    }
}

/// What an OBJ file is found to break by [`ObjLines`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Breach {
    /// Line `n` (from 1) is longer than the limit.
    LongLine(u64),
    /// More `v` lines than [`MAX_VERTICES`](super::MAX_VERTICES).
    Vertices,
    /// More `f` lines than [`MAX_TRIANGLES`](super::MAX_TRIANGLES).
    Faces,
}

/// A reader of OBJ text for a parser that reads whole lines into memory
/// (tobj): it fails the read as soon as a line passes `max_line` bytes or
/// the `v` or `f` lines pass their limits, and says why in
/// [`ObjLines::breach`] (the parser's own error only says that reading
/// failed).
pub(crate) struct ObjLines<R> {
    inner: R,
    max_line: u64,
    max_vertices: u64,
    max_faces: u64,
    line: u64,
    length: u64,
    /// The first byte of the line, once the line has one.
    first: Option<u8>,
    vertices: u64,
    faces: u64,
    pub(crate) breach: Option<Breach>,
}

impl<R: Read> ObjLines<R> {
    pub(crate) fn new(inner: R, max_line: u64, max_vertices: u64, max_faces: u64) -> Self {
        ObjLines {
            inner,
            max_line,
            max_vertices,
            max_faces,
            line: 1,
            length: 0,
            first: None,
            vertices: 0,
            faces: 0,
            breach: None,
        }
    }

    fn scan(&mut self, bytes: &[u8]) -> Option<Breach> {
        for &b in bytes {
            if b == b'\n' {
                self.line += 1;
                self.length = 0;
                self.first = None;
                continue;
            }
            self.length += 1;
            if self.length > self.max_line {
                return Some(Breach::LongLine(self.line));
            }
            match (self.length, self.first) {
                (1, _) => self.first = Some(b),
                // A `v` or `f` keyword: the first byte, then a blank.
                (2, Some(k)) if b == b' ' || b == b'\t' => {
                    if k == b'v' {
                        self.vertices += 1;
                        if self.vertices > self.max_vertices {
                            return Some(Breach::Vertices);
                        }
                    } else if k == b'f' {
                        self.faces += 1;
                        if self.faces > self.max_faces {
                            return Some(Breach::Faces);
                        }
                    }
                }
                _ => {}
            }
        }
        None
    }
}

impl<R: Read> Read for ObjLines<R> {
    fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
        if self.breach.is_some() {
            return Err(std::io::Error::other("over a limit"));
        }
        let n = self.inner.read(buf)?;
        if let Some(breach) = self.scan(&buf[..n]) {
            self.breach = Some(breach);
            return Err(std::io::Error::other("over a limit"));
        }
        Ok(n)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_line_is_read_up_to_the_limit_and_no_further() {
        let mut r = std::io::Cursor::new(b"abc\nabcd\nab".to_vec());
        let mut buf = Vec::new();
        // "abc" is 3 bytes: under a limit of 3; "abcd" is over it.
        assert_eq!(read_line(&mut r, &mut buf, 3).unwrap(), Line::Read);
        assert_eq!(buf, b"abc\n");
        assert_eq!(read_line(&mut r, &mut buf, 3).unwrap(), Line::TooLong);
        let mut r = std::io::Cursor::new(b"ab".to_vec());
        assert_eq!(read_line(&mut r, &mut buf, 3).unwrap(), Line::Read);
        assert_eq!(buf, b"ab");
        assert_eq!(read_line(&mut r, &mut buf, 3).unwrap(), Line::End);
    }

    #[test]
    fn obj_lines_count_vertices_and_faces_and_measure_lines() {
        let text = b"v 0 0 0\nvn 0 0 1\nv\t1 0 0\nf 1 2 3\n# v 1\nabcdef\n";
        let read = |max_line, max_v, max_f| {
            let mut r = ObjLines::new(&text[..], max_line, max_v, max_f);
            let mut out = Vec::new();
            let ok = r.read_to_end(&mut out).is_ok();
            (ok, r.breach)
        };
        // Two `v` lines (not `vn`, not the comment), one `f`, lines of at
        // most 8 bytes.
        assert_eq!(read(8, 2, 1), (true, None));
        assert_eq!(read(8, 1, 1), (false, Some(Breach::Vertices)));
        assert_eq!(read(8, 2, 0), (false, Some(Breach::Faces)));
        // The longest line is "vn 0 0 1" (line 2, 8 bytes); the first,
        // "v 0 0 0", has 7.
        assert_eq!(read(7, 2, 1), (false, Some(Breach::LongLine(2))));
        assert_eq!(read(6, 2, 1), (false, Some(Breach::LongLine(1))));
    }
}
