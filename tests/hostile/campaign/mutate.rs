//! The campaign's mutator: byte edits for any file, number edits for text
//! formats, JSON edits for glTF and capture.json, CSV edits for the IMU
//! log. Each draws from the format's seeded generator only.

use crate::common::Rng;
use serde_json::{json, Value};

pub(super) fn pick<'a, T>(rng: &mut Rng, items: &'a [T]) -> &'a T {
    &items[rng.below(items.len())]
}

/// Where a point edit lands: in `0..header` seven times in ten (the
/// header is where a bad byte matters), anywhere otherwise.
fn place(rng: &mut Rng, len: usize, header: usize) -> usize {
    if header > 0 && rng.below(10) < 7 {
        rng.below(header.min(len))
    } else {
        rng.below(len)
    }
}

/// Word values a careless or hostile edit puts in a binary field.
fn interesting_word(rng: &mut Rng, was: u32) -> u32 {
    let values = [
        0,
        1,
        2,
        3,
        4,
        12,
        0xFF,
        0xFFFF,
        0x1_0000,
        0x7FFF_FFFF,
        0x8000_0000,
        u32::MAX,
        was.wrapping_add(1),
        was.wrapping_sub(1),
        was.wrapping_mul(2),
        was / 2,
        was ^ (1 << rng.below(32)),
    ];
    *pick(rng, &values)
}

/// One byte-level edit of `b`: a truncation, a bit flip, a zeroed run, a
/// duplicated run, a byte set, or a 32-bit word (either byte order) set
/// to an interesting value. Point edits favour `0..header` (0: the whole
/// file is header).
pub(super) fn byte_edit(rng: &mut Rng, b: &[u8], header: usize) -> (String, Vec<u8>) {
    let len = b.len();
    let header = if header == 0 { len } else { header.min(len) };
    let mut v = b.to_vec();
    match rng.below(6) {
        0 => {
            let at = rng.below(len);
            (format!("cut at byte {at} of {len}"), b[..at].to_vec())
        }
        1 => {
            let (at, bit) = (place(rng, len, header), rng.below(8));
            v[at] ^= 1 << bit;
            (format!("bit {bit} of byte {at} flipped"), v)
        }
        2 => {
            let at = place(rng, len, header);
            let end = (at + 1 + rng.below(64)).min(len);
            v[at..end].fill(0);
            (format!("bytes {at}..{end} zeroed"), v)
        }
        3 => {
            let at = place(rng, len, header);
            let end = (at + 1 + rng.below(64)).min(len);
            v.splice(end..end, b[at..end].to_vec());
            (format!("bytes {at}..{end} doubled"), v)
        }
        4 if len >= 4 => {
            let at = 4 * rng.below((header / 4).max(1)).min((len - 4) / 4);
            let big = rng.below(2) == 0;
            let word: [u8; 4] = b[at..at + 4].try_into().unwrap();
            let was = if big {
                u32::from_be_bytes(word)
            } else {
                u32::from_le_bytes(word)
            };
            let value = interesting_word(rng, was);
            let bytes = if big {
                value.to_be_bytes()
            } else {
                value.to_le_bytes()
            };
            v[at..at + 4].copy_from_slice(&bytes);
            let order = if big { "be" } else { "le" };
            (format!("{order} word at {at} set to {value:#x}"), v)
        }
        _ => {
            let (at, value) = (place(rng, len, header), rng.below(256) as u8);
            v[at] = value;
            (format!("byte {at} set to {value:#04x}"), v)
        }
    }
}

/// What a careless or hostile edit writes where a number was: huge,
/// negative, not finite, not a number at all, or nothing.
const NUMBERS: &[&str] = &[
    "0",
    "-1",
    "-2147483649",
    "4294967296",
    "18446744073709551616",
    "99999999999999999999999999",
    "1e300",
    "-1e300",
    "3.5e38",
    "1e-320",
    "nan",
    "NaN",
    "inf",
    "-inf",
    "-0",
    "1.5",
    "0x10",
    "1,5",
    "abc",
    "",
];

/// Byte ranges of the number tokens of `text[..within]`: runs between
/// whitespace, `/` and `,` that hold a digit and parse as a number.
fn number_spans(text: &[u8], within: usize) -> Vec<(usize, usize)> {
    let mut spans = Vec::new();
    let mut start = None;
    let within = within.min(text.len());
    for i in 0..=within {
        let sep = i == within || matches!(text[i], b' ' | b'\t' | b'\r' | b'\n' | b'/' | b',');
        match (sep, start) {
            (true, Some(s)) => {
                let token = &text[s..i];
                let numeric = std::str::from_utf8(token).is_ok_and(|t| {
                    t.parse::<f64>().is_ok() && t.bytes().any(|c| c.is_ascii_digit())
                });
                if numeric {
                    spans.push((s, i));
                }
                start = None;
            }
            (false, None) => start = Some(i),
            _ => {}
        }
    }
    spans
}

/// One to three numbers of `text[..within]` replaced by [`NUMBERS`];
/// half the time, when `header` is not 0, a number of `text[..header]`
/// (a count, where one is wrong most cheaply).
pub(super) fn number_edit(
    rng: &mut Rng,
    text: &[u8],
    within: usize,
    header: usize,
) -> (String, Vec<u8>) {
    let mut v = text.to_vec();
    let mut what = Vec::new();
    for _ in 0..1 + rng.below(3) {
        // Earlier replacements moved what follows them.
        let moved = |at: usize| (at + v.len()).saturating_sub(text.len());
        let (within, header) = (moved(within), if header == 0 { 0 } else { moved(header) });
        let spans = number_spans(&v, within);
        let in_header: Vec<_> = spans.iter().filter(|s| s.1 <= header).copied().collect();
        let (s, e) = if !in_header.is_empty() && rng.below(2) == 0 {
            *pick(rng, &in_header)
        } else if !spans.is_empty() {
            *pick(rng, &spans)
        } else {
            break;
        };
        let new = *pick(rng, NUMBERS);
        what.push(format!(
            "{:?} at byte {s} set to {new:?}",
            String::from_utf8_lossy(&v[s..e])
        ));
        v.splice(s..e, new.bytes());
    }
    (what.join(", "), v)
}

/// A step from a JSON value to one of its children.
#[derive(Clone, Debug)]
enum Step {
    Key(String),
    Index(usize),
}

/// The path of every value under `v` (the root left out).
fn json_paths(v: &Value, at: &mut Vec<Step>, out: &mut Vec<Vec<Step>>) {
    let children: Vec<(Step, &Value)> = match v {
        Value::Object(m) => m.iter().map(|(k, c)| (Step::Key(k.clone()), c)).collect(),
        Value::Array(a) => a
            .iter()
            .enumerate()
            .map(|(i, c)| (Step::Index(i), c))
            .collect(),
        _ => Vec::new(),
    };
    for (step, child) in children {
        at.push(step);
        out.push(at.clone());
        json_paths(child, at, out);
        at.pop();
    }
}

fn json_at<'a>(v: &'a mut Value, path: &[Step]) -> &'a mut Value {
    path.iter().fold(v, |v, step| match step {
        Step::Key(k) => &mut v[k.as_str()],
        Step::Index(i) => &mut v[*i],
    })
}

fn path_text(path: &[Step]) -> String {
    path.iter()
        .map(|s| match s {
            Step::Key(k) => format!(".{k}"),
            Step::Index(i) => format!("[{i}]"),
        })
        .collect()
}

/// One to three edits of `doc`: a value removed, replaced by one of
/// another type, by a huge, negative, fractional or small number, by one
/// of `paths` (file names a hostile or careless user writes), an array
/// element doubled or the array emptied.
pub(super) fn json_edit(rng: &mut Rng, doc: &Value, paths: &[&str]) -> (String, Value) {
    let mut v = doc.clone();
    let mut what = Vec::new();
    for _ in 0..1 + rng.below(3) {
        let mut all = Vec::new();
        json_paths(&v, &mut Vec::new(), &mut all);
        if all.is_empty() {
            break;
        }
        // A path edit goes to a string (where the file names are) when
        // the document has one.
        let op = rng.below(9);
        let strings: Vec<_> = all
            .iter()
            .filter(|p| json_at(&mut v, p).is_string())
            .cloned()
            .collect();
        let path = if matches!(op, 5 | 6) && !strings.is_empty() {
            pick(rng, &strings).clone()
        } else {
            pick(rng, &all).clone()
        };
        let name = path_text(&path);
        let (parent, last) = path.split_at(path.len() - 1);
        let new = match op {
            0 => {
                match (json_at(&mut v, parent), &last[0]) {
                    (Value::Object(m), Step::Key(k)) => {
                        m.remove(k);
                    }
                    (Value::Array(a), Step::Index(i)) => {
                        a.remove(*i);
                    }
                    _ => unreachable!("a path steps into objects and arrays"),
                }
                what.push(format!("{name} removed"));
                continue;
            }
            1 => pick(
                rng,
                &[
                    json!("1"),
                    json!(true),
                    json!(null),
                    json!([]),
                    json!({}),
                    json!([1, 2]),
                ],
            )
            .clone(),
            2 => pick(
                rng,
                &[
                    json!(1e300),
                    json!(4294967296u64),
                    json!(u64::MAX),
                    json!(9007199254740993u64),
                    json!(2147483648u64),
                ],
            )
            .clone(),
            3 => pick(
                rng,
                &[
                    json!(-1),
                    json!(i64::MIN),
                    json!(-2147483648i64),
                    json!(-1e-300),
                    json!(-0.0),
                ],
            )
            .clone(),
            4 => pick(
                rng,
                &[
                    json!(0),
                    json!(1),
                    json!(2),
                    json!(3),
                    json!(65535),
                    json!(0.5),
                    json!(1e-320),
                ],
            )
            .clone(),
            5 | 6 => json!(*pick(rng, paths)),
            7 => {
                let target = json_at(&mut v, &path);
                if let Value::Array(a) = target {
                    if !a.is_empty() {
                        let i = rng.below(a.len());
                        let copy = a[i].clone();
                        a.insert(i, copy);
                        what.push(format!("{name}[{i}] doubled"));
                        continue;
                    }
                }
                json!([])
            }
            _ => match json_at(&mut v, &path) {
                Value::Number(n) => json!(-n.as_f64().unwrap_or(0.0) - 1.0),
                Value::String(s) => json!(format!("{s}{s}")),
                _ => json!({}),
            },
        };
        what.push(format!("{name} set to {new}"));
        *json_at(&mut v, &path) = new;
    }
    (what.join(", "), v)
}

/// One edit of a CSV log with a header line: rows swapped, doubled or
/// reversed; a field made NaN, infinite, huge or garbage; a field or a
/// column missing; an extra column; the header gone or its columns
/// reordered; the log cut to a few rows; a zero quaternion; a time
/// repeated or negative.
pub(super) fn csv_edit(rng: &mut Rng, text: &str) -> (String, String) {
    let mut lines: Vec<String> = text.lines().map(str::to_string).collect();
    let rows = lines.len() - 1;
    let row = 1 + rng.below(rows);
    let what = match rng.below(12) {
        0 => {
            let other = 1 + rng.below(rows);
            lines.swap(row, other);
            format!("rows {row} and {other} swapped")
        }
        1 => {
            let copy = lines[row].clone();
            lines.insert(row, copy);
            format!("row {row} doubled")
        }
        2 => {
            lines[1..].reverse();
            "rows reversed".to_string()
        }
        3 => {
            let mut fields: Vec<String> = lines[row].split(',').map(str::to_string).collect();
            let f = rng.below(fields.len());
            let new = *pick(rng, NUMBERS);
            fields[f] = new.to_string();
            lines[row] = fields.join(",");
            format!("row {row} field {f} set to {new:?}")
        }
        4 => {
            let mut fields: Vec<&str> = lines[row].split(',').collect();
            let f = rng.below(fields.len());
            fields.remove(f);
            lines[row] = fields.join(",");
            format!("row {row} field {f} removed")
        }
        5 => {
            let f = rng.below(lines[0].split(',').count());
            for line in &mut lines {
                let mut fields: Vec<&str> = line.split(',').collect();
                if f < fields.len() {
                    fields.remove(f);
                }
                *line = fields.join(",");
            }
            format!("column {f} removed")
        }
        6 => {
            lines[row].push_str(",0.5");
            format!("row {row} given an extra field")
        }
        7 => {
            lines.remove(0);
            "header removed".to_string()
        }
        8 => {
            let mut names: Vec<&str> = lines[0].split(',').collect();
            let other = 1 + rng.below(names.len() - 1);
            names.swap(0, other);
            lines[0] = names.join(",");
            format!("header reordered to {}", lines[0])
        }
        9 => {
            let keep = rng.below(3);
            lines.truncate(1 + keep);
            format!("cut to {keep} rows")
        }
        10 => {
            let t = lines[row].split(',').next().unwrap_or("0").to_string();
            lines[row] = format!("{t},0,0,0,0");
            format!("row {row} a zero quaternion")
        }
        _ => {
            let rest: String = lines[row].split_once(',').map_or("", |r| r.1).to_string();
            let t = if row > 1 && rng.below(2) == 0 {
                lines[row - 1].split(',').next().unwrap_or("0").to_string()
            } else {
                "-5".to_string()
            };
            lines[row] = format!("{t},{rest}");
            format!("row {row} time set to {t}")
        }
    };
    (what, lines.join("\n") + "\n")
}
