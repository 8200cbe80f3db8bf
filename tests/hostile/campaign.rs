//! The bad-input campaign of issue 21 as a test: fixed-seed mutants of the
//! bundled meshes, run through `render`, and of a tiny capture set, run
//! through `capture-merge`, each under an address-space limit and a
//! timeout ([`super::run_bounded`]), and each held to the rules of a bad
//! input (CONVENTIONS.md section 8): exit 0, 1 or 2; when not 0, exactly
//! one line on stderr, starting `error: `; no `panicked`; done within
//! [`TIMEOUT`]; a peak RSS under [`PEAK_RSS_KIB`].
//!
//! `LIGHTPROBE_MUTANTS` sets the mutants per format (default
//! [`DEFAULT_MUTANTS`], a few hundred, what `cargo test` can afford);
//! `scripts/fuzz_inputs.sh` runs thousands. Each format has its own seeded
//! generator, consumed mutant by mutant, so mutant `k` is the same
//! whatever the count: a failure's number and recipe reproduce it, and its
//! files are kept in `tests/output/hostile_campaign/`. Each format prints
//! a summary: mutants, exit statuses, the slowest run, the largest peak.
//!
//! The formats: `bunny.obj` of `samples/`, the same bunny as ASCII and
//! binary PLY (no PLY is bundled), `suzanne.glb` of `tests/data/` and its
//! JSON as a `.gltf` beside a `.bin`, and a 6-frame 32 x 24 capture that
//! `capture-simulate` makes of `samples/venice_sunset_1k.hdr`. KTX2 and
//! DDS have their own sweeps, which also check what is read, in
//! `containers.rs`.

use super::{run_bounded, Bounds, Ran};
use crate::common::Rng;
use lightprobe::envmap::{EnvMap, Grid};
use lightprobe::io::{write_map, WriteOptions};
use serde_json::{json, Value};
use std::collections::BTreeMap;
use std::ffi::OsString;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// Mutants per format when `LIGHTPROBE_MUTANTS` is not set.
const DEFAULT_MUTANTS: usize = 400;

/// Longer than any of these tiny runs takes on a loaded 2-core machine
/// (they take 10 to 60 ms); a run past it has hung.
const TIMEOUT: Duration = Duration::from_secs(20);

/// The address space a run may map: what the existing hostile tests give
/// `render` (threads' stacks and allocator arenas take a few hundred MiB
/// of it), and enough for `capture-merge` too. A reader that trusts a
/// count or follows `/dev/zero` fails an allocation here and aborts,
/// which the campaign reports.
const ADDRESS_SPACE_KIB: u64 = 1 << 20;

/// The peak resident set a run may reach: these inputs take 5 to 20 MiB
/// when good, and no mutant of them needs more than a few times that.
const PEAK_RSS_KIB: u64 = 256 << 10;

const RENDER: &str = env!("CARGO_BIN_EXE_render");
const MERGE: &str = env!("CARGO_BIN_EXE_capture-merge");
const SIMULATE: &str = env!("CARGO_BIN_EXE_capture-simulate");

fn mutants() -> usize {
    match std::env::var("LIGHTPROBE_MUTANTS") {
        Ok(v) => v
            .parse()
            .unwrap_or_else(|_| panic!("LIGHTPROBE_MUTANTS={v:?} is not a count")),
        Err(_) => DEFAULT_MUTANTS,
    }
}

fn data(rel: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(rel)
}

// ---------------------------------------------------------------------------
// The mutator: byte edits for any file, number edits for text formats,
// JSON edits for glTF and capture.json, CSV edits for the IMU log.

/// A file of a mutant, by its path relative to the mutant's folder.
type Files = Vec<(String, Vec<u8>)>;

fn pick<'a, T>(rng: &mut Rng, items: &'a [T]) -> &'a T {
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
fn byte_edit(rng: &mut Rng, b: &[u8], header: usize) -> (String, Vec<u8>) {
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
fn number_edit(rng: &mut Rng, text: &[u8], within: usize, header: usize) -> (String, Vec<u8>) {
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
fn json_edit(rng: &mut Rng, doc: &Value, paths: &[&str]) -> (String, Value) {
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
fn csv_edit(rng: &mut Rng, text: &str) -> (String, String) {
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

// ---------------------------------------------------------------------------
// The driver.

/// Makes a mutant of a format's files: its recipe and the files it
/// changes.
type Mutate = Box<dyn Fn(&mut Rng, &Files) -> (String, Files)>;

/// One format of the campaign.
struct Format {
    name: &'static str,
    seed: u64,
    /// The files of a good input.
    base: Files,
    /// A mutant: its recipe and the files it changes.
    mutate: Mutate,
    /// Runs the tool on the input in the given folder.
    run: Box<dyn Fn(&Path) -> Ran>,
}

fn file<'a>(files: &'a Files, name: &str) -> &'a [u8] {
    &files.iter().find(|f| f.0 == name).expect(name).1
}

fn write_files(dir: &Path, base: &Files, edits: &Files) {
    if dir.exists() {
        std::fs::remove_dir_all(dir).unwrap();
    }
    for (name, bytes) in base {
        let bytes = edits.iter().find(|e| &e.0 == name).map_or(bytes, |e| &e.1);
        let p = dir.join(name);
        std::fs::create_dir_all(p.parent().unwrap()).unwrap();
        std::fs::write(p, bytes).unwrap();
    }
}

/// What a format's sweep saw.
#[derive(Default)]
struct Summary {
    mutants: usize,
    exits: BTreeMap<String, usize>,
    slowest: (Duration, String),
    largest: (u64, String),
}

impl Summary {
    fn line(&self, name: &str, took: Duration, failures: usize) -> String {
        let exits: Vec<String> = self
            .exits
            .iter()
            .map(|(k, n)| format!("{k}: {n}"))
            .collect();
        format!(
            "campaign {name}: {} mutants in {:.1} s; exit {}; slowest {:.3} s ({}); largest peak RSS {} KiB ({}); {failures} failed",
            self.mutants,
            took.as_secs_f64(),
            exits.join(", "),
            self.slowest.0.as_secs_f64(),
            self.slowest.1,
            self.largest.0,
            self.largest.1,
        )
    }
}

fn sweep(format: Format) {
    let count = mutants();
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("input");
    write_files(&dir, &format.base, &Vec::new());
    let good = (format.run)(&dir);
    assert_eq!(
        good.code,
        Some(0),
        "{}: the unmutated input must work: {} gave {:?}",
        format.name,
        good.command,
        good.stderr
    );
    let mut rng = Rng::new(format.seed);
    let mut summary = Summary::default();
    let mut failures = Vec::new();
    let mut log = std::env::var_os("LIGHTPROBE_CAMPAIGN_LOG").map(|d| {
        std::fs::create_dir_all(&d).unwrap();
        std::fs::File::create(Path::new(&d).join(format!("{}.tsv", format.name))).unwrap()
    });
    let start = Instant::now();
    for k in 0..count {
        let (recipe, edits) = (format.mutate)(&mut rng, &format.base);
        write_files(&dir, &format.base, &edits);
        let ran = (format.run)(&dir);
        let label = format!("{} mutant {k}: {recipe}", format.name);
        summary.mutants += 1;
        let exit = match (ran.code, ran.signal, ran.timed_out) {
            (_, _, true) => "timeout".to_string(),
            (_, Some(s), _) => format!("signal {s}"),
            (Some(c), ..) => c.to_string(),
            _ => "?".to_string(),
        };
        if let Some(log) = &mut log {
            use std::io::Write;
            let err = ran.stderr.trim_end().replace('\n', "\\n");
            writeln!(
                log,
                "{k}\t{exit}\t{:.3}\t{recipe}\t{err}",
                ran.took.as_secs_f64()
            )
            .unwrap();
        }
        *summary.exits.entry(exit).or_default() += 1;
        if ran.took > summary.slowest.0 {
            summary.slowest = (ran.took, format!("mutant {k}"));
        }
        if let Some(kib) = ran.peak_rss_kib.filter(|&kib| kib > summary.largest.0) {
            summary.largest = (kib, format!("mutant {k}"));
        }
        if let Some(why) = ran.broken_rule(PEAK_RSS_KIB) {
            let keep = data("tests/output/hostile_campaign").join(format!("{}_{k}", format.name));
            write_files(&keep, &format.base, &edits);
            failures.push(format!(
                "{label}\n  broke: {why}\n  command: {}\n  exit {:?}, signal {:?}, {:.3} s, peak {:?} KiB\n  stderr: {:?}\n  kept in {}",
                ran.command,
                ran.code,
                ran.signal,
                ran.took.as_secs_f64(),
                ran.peak_rss_kib,
                ran.stderr.chars().take(600).collect::<String>(),
                keep.display()
            ));
        }
    }
    let line = summary.line(format.name, start.elapsed(), failures.len());
    println!("{line}");
    assert!(
        failures.is_empty(),
        "{line}\n{}",
        failures
            .iter()
            .take(20)
            .cloned()
            .collect::<Vec<_>>()
            .join("\n")
    );
}

// ---------------------------------------------------------------------------
// Meshes through `render`.

/// Constant maps and a small background to render the mutants over,
/// outside the mutants' folder.
struct Scene {
    _dir: tempfile::TempDir,
    irr: PathBuf,
    refl: PathBuf,
    bg: PathBuf,
    scratch: PathBuf,
}

impl Scene {
    fn new() -> Scene {
        let dir = tempfile::tempdir().unwrap();
        let map = EnvMap::constant(Grid::equirect(8), [0.5; 3]);
        let irr = dir.path().join("irr.exr");
        let refl = dir.path().join("refl.exr");
        write_map(&map, &irr, &WriteOptions::default()).unwrap();
        write_map(&map, &refl, &WriteOptions::default()).unwrap();
        let bg = dir.path().join("bg.png");
        let grey = [90u8; 8 * 6 * 3];
        image::save_buffer(&bg, &grey, 8, 6, image::ExtendedColorType::Rgb8).unwrap();
        let scratch = dir.path().join("scratch");
        std::fs::create_dir(&scratch).unwrap();
        Scene {
            irr,
            refl,
            bg,
            scratch,
            _dir: dir,
        }
    }

    /// `render` on `dir/mesh`, into `dir/out.png` (so that a buffer URI
    /// may name the output), with every stage on at its cheapest.
    fn render(&self, dir: &Path, mesh: &str) -> Ran {
        let args: Vec<OsString> = vec![
            "--mesh".into(),
            dir.join(mesh).into(),
            "--irradiance".into(),
            self.irr.clone().into(),
            "--reflection".into(),
            self.refl.clone().into(),
            "--background".into(),
            self.bg.clone().into(),
            "-o".into(),
            dir.join("out.png").into(),
            "--fit".into(),
            "--samples".into(),
            "1".into(),
            "--ao-rays".into(),
            "4".into(),
            "--shadow-samples".into(),
            "4".into(),
            "--quiet".into(),
        ];
        let bounds = Bounds {
            address_space_kib: ADDRESS_SPACE_KIB,
            timeout: TIMEOUT,
        };
        run_bounded(RENDER, &args, &self.scratch, &bounds)
    }
}

fn mesh_format(
    name: &'static str,
    seed: u64,
    base: Files,
    mutate: impl Fn(&mut Rng, &Files) -> (String, Files) + 'static,
) -> Format {
    let scene = Scene::new();
    let mesh = base[0].0.clone();
    Format {
        name,
        seed,
        base,
        mutate: Box::new(mutate),
        run: Box::new(move |dir| scene.render(dir, &mesh)),
    }
}

/// The bunny's vertices and triangles (1-based indices as in the OBJ).
fn bunny() -> (Vec<[f32; 3]>, Vec<[u32; 3]>) {
    let text = std::fs::read_to_string(data("samples/bunny.obj")).unwrap();
    let (mut v, mut f) = (Vec::new(), Vec::new());
    for line in text.lines() {
        let mut it = line.split_whitespace();
        match it.next() {
            Some("v") => v.push([0; 3].map(|_| it.next().unwrap().parse().unwrap())),
            Some("f") => f.push([0; 3].map(|_| it.next().unwrap().parse().unwrap())),
            _ => {}
        }
    }
    (v, f)
}

/// The bunny as a PLY of `format`, and the length of its header.
fn bunny_ply(format: &str) -> (Vec<u8>, usize) {
    let (v, f) = bunny();
    let header = format!(
        "ply\nformat {format} 1.0\ncomment the bunny of samples/bunny.obj\n\
         element vertex {}\nproperty float x\nproperty float y\nproperty float z\n\
         element face {}\nproperty list uchar int vertex_indices\nend_header\n",
        v.len(),
        f.len()
    );
    let mut bytes = header.clone().into_bytes();
    for p in &v {
        if format == "ascii" {
            bytes.extend(format!("{} {} {}\n", p[0], p[1], p[2]).bytes());
        } else {
            p.iter().for_each(|c| bytes.extend(c.to_le_bytes()));
        }
    }
    for t in &f {
        let t = t.map(|i| i - 1);
        if format == "ascii" {
            bytes.extend(format!("3 {} {} {}\n", t[0], t[1], t[2]).bytes());
        } else {
            bytes.push(3);
            t.iter().for_each(|i| bytes.extend(i.to_le_bytes()));
        }
    }
    (bytes, header.len())
}

#[test]
fn obj_mutants_render_or_fail_in_one_line() {
    let bytes = std::fs::read(data("samples/bunny.obj")).unwrap();
    let base = vec![("mesh.obj".to_string(), bytes)];
    sweep(mesh_format("obj", 0x6f62_6a21, base, |rng, base| {
        let b = file(base, "mesh.obj");
        let (what, v) = if rng.below(2) == 0 {
            byte_edit(rng, b, b.len())
        } else {
            number_edit(rng, b, b.len(), 0)
        };
        (what, vec![("mesh.obj".to_string(), v)])
    }));
}

#[test]
fn ascii_ply_mutants_render_or_fail_in_one_line() {
    let (bytes, header) = bunny_ply("ascii");
    let base = vec![("mesh.ply".to_string(), bytes)];
    sweep(mesh_format(
        "ply-ascii",
        0x706c_7961,
        base,
        move |rng, base| {
            let b = file(base, "mesh.ply");
            let (what, v) = if rng.below(2) == 0 {
                byte_edit(rng, b, header)
            } else {
                number_edit(rng, b, b.len(), header)
            };
            (what, vec![("mesh.ply".to_string(), v)])
        },
    ));
}

#[test]
fn binary_ply_mutants_render_or_fail_in_one_line() {
    let (bytes, header) = bunny_ply("binary_little_endian");
    let base = vec![("mesh.ply".to_string(), bytes)];
    sweep(mesh_format(
        "ply-binary",
        0x706c_7962,
        base,
        move |rng, base| {
            let b = file(base, "mesh.ply");
            let (what, v) = if rng.below(3) == 0 {
                number_edit(rng, b, header, header)
            } else {
                // Past the header, binary fields: favour the first
                // vertices and faces as much as the header.
                byte_edit(rng, b, header + 64)
            };
            (what, vec![("mesh.ply".to_string(), v)])
        },
    ));
}

/// The JSON and the binary chunk of a GLB.
fn glb_parts(glb: &[u8]) -> (Value, Vec<u8>) {
    let word = |at: usize| u32::from_le_bytes(glb[at..at + 4].try_into().unwrap()) as usize;
    let json_len = word(12);
    let doc = serde_json::from_slice(&glb[20..20 + json_len]).unwrap();
    let bin_at = 20 + json_len;
    let bin_len = word(bin_at);
    (doc, glb[bin_at + 8..bin_at + 8 + bin_len].to_vec())
}

/// A GLB of `doc` and `bin`, with every length right (chunks padded to 4
/// bytes, JSON with spaces, as the specification says).
fn glb_of(doc: &Value, bin: &[u8]) -> Vec<u8> {
    let mut json = serde_json::to_vec(doc).unwrap();
    json.resize(json.len().div_ceil(4) * 4, b' ');
    let mut bin = bin.to_vec();
    bin.resize(bin.len().div_ceil(4) * 4, 0);
    let total = 12 + 8 + json.len() + 8 + bin.len();
    let mut out = Vec::with_capacity(total);
    out.extend(b"glTF");
    out.extend(2u32.to_le_bytes());
    out.extend((total as u32).to_le_bytes());
    out.extend((json.len() as u32).to_le_bytes());
    out.extend(b"JSON");
    out.extend(json);
    out.extend((bin.len() as u32).to_le_bytes());
    out.extend(b"BIN\0");
    out.extend(bin);
    out
}

/// Names a glTF URI may hold: empty, absolute, a device, outside the
/// folder, percent-encoded wrongly, the mesh itself, the render's output
/// (an input that is also the output: exit 2), data URIs.
const GLTF_URIS: &[&str] = &[
    "",
    "/dev/zero",
    "file:///dev/zero",
    "../suzanne.bin",
    "%2e%2e/suzanne.bin",
    "sp%2gace.bin",
    "suzanne%2ebin",
    "missing.bin",
    "mesh.gltf",
    "out.png",
    "suzanne.bin",
    "data:application/octet-stream;base64,AAAA",
    "data:,",
    "x",
];

#[test]
fn glb_mutants_render_or_fail_in_one_line() {
    let glb = std::fs::read(data("tests/data/suzanne.glb")).unwrap();
    let (doc, bin) = glb_parts(&glb);
    let json_end = 20 + u32::from_le_bytes(glb[12..16].try_into().unwrap()) as usize;
    let base = vec![("mesh.glb".to_string(), glb)];
    sweep(mesh_format("glb", 0x676c_6221, base, move |rng, base| {
        let (what, v) = if rng.below(5) < 2 {
            // A GLB's buffer has no URI; a fifth of the JSON edits give it one.
            let mut doc = doc.clone();
            let uri = (rng.below(5) == 0).then(|| *pick(rng, GLTF_URIS));
            if let Some(uri) = uri {
                doc["buffers"][0]["uri"] = json!(uri);
            }
            let (what, doc) = json_edit(rng, &doc, GLTF_URIS);
            let what = match uri {
                Some(uri) => format!("buffers[0].uri {uri:?}, {what}"),
                None => what,
            };
            (format!("JSON: {what}"), glb_of(&doc, &bin))
        } else {
            // The headers, the JSON chunk and the binary chunk's header.
            byte_edit(rng, file(base, "mesh.glb"), json_end + 8)
        };
        (what, vec![("mesh.glb".to_string(), v)])
    }));
}

#[test]
fn gltf_mutants_render_or_fail_in_one_line() {
    let (mut doc, bin) = glb_parts(&std::fs::read(data("tests/data/suzanne.glb")).unwrap());
    doc["buffers"][0]["uri"] = json!("suzanne.bin");
    let base = vec![
        (
            "mesh.gltf".to_string(),
            serde_json::to_vec_pretty(&doc).unwrap(),
        ),
        ("suzanne.bin".to_string(), bin),
    ];
    sweep(mesh_format(
        "gltf",
        0x676c_7466,
        base,
        move |rng, base| match rng.below(20) {
            0..=11 => {
                let (what, doc) = json_edit(rng, &doc, GLTF_URIS);
                let text = serde_json::to_vec_pretty(&doc).unwrap();
                (
                    format!("JSON: {what}"),
                    vec![("mesh.gltf".to_string(), text)],
                )
            }
            12..=16 => {
                let b = file(base, "mesh.gltf");
                let (what, v) = if rng.below(2) == 0 {
                    byte_edit(rng, b, b.len())
                } else {
                    number_edit(rng, b, b.len(), 0)
                };
                (
                    format!("mesh.gltf: {what}"),
                    vec![("mesh.gltf".to_string(), v)],
                )
            }
            _ => {
                let (what, v) = byte_edit(rng, file(base, "suzanne.bin"), 0);
                (
                    format!("suzanne.bin: {what}"),
                    vec![("suzanne.bin".to_string(), v)],
                )
            }
        },
    ));
}

// ---------------------------------------------------------------------------
// Capture sets through `capture-merge`.

/// The frames of the capture.
const FRAMES: usize = 6;

/// Names a capture's paths may hold: empty, absolute, a device, outside
/// the folder, another file of the capture (of the wrong kind), a folder,
/// a missing file, a very long name.
const CAPTURE_PATHS: &[&str] = &[
    "",
    "/dev/zero",
    "/etc/passwd",
    "../imu.csv",
    "frames/../../frames/0000.png",
    "imu.csv",
    "capture.json",
    "response_truth.json",
    "truth.json",
    "frames",
    "frames/0000.png",
    "frames/0005.png",
    "frames/missing.png",
    "frames/0000.png\u{0}",
    "./frames/./0001.png",
];

#[test]
fn capture_mutants_merge_or_fail_in_one_line() {
    let tmp = tempfile::tempdir().unwrap();
    let made = tmp.path().join("cap");
    let out = std::process::Command::new(SIMULATE)
        .arg(data("samples/venice_sunset_1k.hdr"))
        .arg("-o")
        .arg(&made)
        .args(["--frame-size", "32x24", "--orientations", "6", "--quiet"])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let mut base: Files = Vec::new();
    let mut doc: Value =
        serde_json::from_slice(&std::fs::read(made.join("capture.json")).unwrap()).unwrap();
    // The capture's own response, so that the run reads that file too
    // (and does not spend its time recovering one).
    doc["response"] = json!("response_truth.json");
    base.push((
        "cap/capture.json".into(),
        serde_json::to_vec_pretty(&doc).unwrap(),
    ));
    for name in ["imu.csv", "response_truth.json"] {
        base.push((
            format!("cap/{name}"),
            std::fs::read(made.join(name)).unwrap(),
        ));
    }
    for k in 0..FRAMES {
        let name = format!("frames/{k:04}.png");
        base.push((
            format!("cap/{name}"),
            std::fs::read(made.join(&name)).unwrap(),
        ));
    }
    let response: Value = serde_json::from_slice(file(&base, "cap/response_truth.json")).unwrap();
    let scratch = tmp.path().join("scratch");
    std::fs::create_dir(&scratch).unwrap();
    let run = move |dir: &Path| {
        let out = dir.join("out");
        std::fs::create_dir_all(&out).unwrap();
        let args: Vec<OsString> = vec![
            dir.join("cap").into(),
            "-o".into(),
            out.join("m.exr").into(),
            "--width".into(),
            "32".into(),
            "--quiet".into(),
        ];
        let bounds = Bounds {
            address_space_kib: ADDRESS_SPACE_KIB,
            timeout: TIMEOUT,
        };
        run_bounded(MERGE, &args, &scratch, &bounds)
    };
    let mutate = move |rng: &mut Rng, base: &Files| -> (String, Files) {
        let one = |name: &str, what: String, v: Vec<u8>| {
            (format!("{name}: {what}"), vec![(format!("cap/{name}"), v)])
        };
        match rng.below(20) {
            0..=5 => {
                let (what, doc) = json_edit(rng, &doc, CAPTURE_PATHS);
                one(
                    "capture.json",
                    what,
                    serde_json::to_vec_pretty(&doc).unwrap(),
                )
            }
            6..=8 => {
                let b = file(base, "cap/capture.json");
                let (what, v) = byte_edit(rng, b, b.len());
                one("capture.json", what, v)
            }
            9..=12 => {
                let text = std::str::from_utf8(file(base, "cap/imu.csv")).unwrap();
                let (what, v) = csv_edit(rng, text);
                one("imu.csv", what, v.into_bytes())
            }
            13 => {
                let (what, doc) = json_edit(rng, &response, CAPTURE_PATHS);
                one(
                    "response_truth.json",
                    what,
                    serde_json::to_vec(&doc).unwrap(),
                )
            }
            _ => {
                // A frame's PNG: the signature and IHDR (33 bytes) and
                // the start of IDAT are where an edit matters most.
                let name = format!("frames/{:04}.png", rng.below(FRAMES));
                let (what, v) = byte_edit(rng, file(base, &format!("cap/{name}")), 64);
                one(&name, what, v)
            }
        }
    };
    sweep(Format {
        name: "capture",
        seed: 0x6361_7074,
        base,
        mutate: Box::new(mutate),
        run: Box::new(run),
    });
}
