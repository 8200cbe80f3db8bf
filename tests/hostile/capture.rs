//! Hostile capture sets and LDR frames (issue 21): side files that are
//! devices or far too large, frames whose header lies about their size,
//! paths that leave the capture's folder, truncated JPEGs and corrupt
//! PNGs. Each is one line naming the file, exit 1, and costs neither
//! memory nor time; `--allow-outside-paths` lets a capture name files
//! elsewhere.

use super::{run_bounded, Bounds, Ran};
use crate::common::capture::copy_dir;
use crate::common::{run, s, Rng, MERGE, SIMULATE};
use lightprobe::io::{read_frame, read_image, write_frame, Frame8, IoError, Limits};
use serde_json::Value;
use std::ffi::OsString;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

const PROBE: &str = "samples/venice_sunset_1k.hdr";
/// Address space a run may take, KiB: far above what a 32 x 24 capture
/// needs (the threads' stacks and malloc arenas included), far below a
/// 16384 x 16384 frame (1 GiB) or `/dev/zero` read until memory runs out,
/// so a regression aborts instead of eating the machine's memory.
const ADDRESS_SPACE_KIB: u64 = 768 << 10;

/// Past this a run is killed (and fails its test): far above what any of
/// these runs takes, so only a run that waits or loops forever meets it.
const TIMEOUT: Duration = Duration::from_secs(120);

/// Runs `bin` under [`ADDRESS_SPACE_KIB`] of address space, with the
/// hostile tests' one bounded runner ([`run_bounded`]).
fn bounded(bin: &str, args: &[&str]) -> Ran {
    let scratch = crate::common::tempdir();
    let args: Vec<OsString> = args.iter().map(OsString::from).collect();
    let bounds = Bounds {
        address_space_kib: ADDRESS_SPACE_KIB,
        timeout: TIMEOUT,
    };
    run_bounded(bin, &args, scratch.path(), &bounds)
}

/// The error line of a failed run: exit 1, exactly one line on stderr
/// (no warning beside it), starting `error: `.
fn one_error(out: &Ran, what: &str) -> String {
    one_error_of(out.code, &out.stderr, what)
}

/// [`one_error`] of a run's exit code and stderr.
fn one_error_of(code: Option<i32>, err: &str, what: &str) -> String {
    assert_eq!(code, Some(1), "{what}: {err}");
    let lines: Vec<&str> = err.lines().collect();
    assert_eq!(lines.len(), 1, "{what}: {err}");
    assert!(lines[0].starts_with("error: "), "{what}: {err}");
    lines[0].to_string()
}

/// A small capture in `dir/name`: 2 orientations, a 2-frame bracket,
/// 32 x 24 frames of `format`.
fn capture(dir: &Path, name: &str, format: &str) -> PathBuf {
    let cap = dir.join(name);
    let out = run(
        SIMULATE,
        &[
            PROBE,
            "-o",
            s(&cap),
            "--orientations",
            "2",
            "--exposure",
            "bracket:1,0.25",
            "--frame-size",
            "32x24",
            "--format",
            format,
            "--quiet",
        ],
    );
    crate::common::ok(&out);
    cap
}

/// An edit that breaks a copy of a good capture.
type Break = Box<dyn Fn(&Path)>;

fn edit_capture(cap: &Path, f: impl FnOnce(&mut Value)) {
    let path = cap.join("capture.json");
    let mut v: Value = serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
    f(&mut v);
    std::fs::write(&path, v.to_string()).unwrap();
}

/// `capture-merge cap -o out/m.exr` with the known response (no
/// recovery, no refinement: the fast path) and `extra`.
fn merge(cap: &Path, extra: &[&str]) -> Ran {
    let out_dir = cap.with_extension("out");
    std::fs::create_dir_all(&out_dir).unwrap();
    let map = out_dir.join("m.exr");
    let mut args = vec![s(cap), "-o", s(&map), "--width", "32", "--refine", "none"];
    args.extend_from_slice(extra);
    bounded(MERGE, &args)
}

// ------------------------------------------------------------ side files

/// `/dev/zero` (named, or through a symlink) as the response or the IMU
/// log, on the command line or in `capture.json`, is refused as not a
/// regular file; a regular file far larger than what it should hold is
/// refused from its size, before it is read.
#[test]
fn side_files_that_are_devices_or_too_large_are_one_line_errors() {
    let tmp = crate::common::tempdir();
    let good = capture(tmp.path(), "good", "png");
    let cases: Vec<(&str, Break, Vec<&str>, &str)> = vec![
        (
            "response /dev/zero in capture.json",
            Box::new(|c| edit_capture(c, |v| v["response"] = "/dev/zero".into())),
            vec!["--allow-outside-paths"],
            "/dev/zero: not a regular file (a character device)",
        ),
        (
            "imu /dev/zero in capture.json",
            Box::new(|c| edit_capture(c, |v| v["imu"] = "/dev/zero".into())),
            vec!["--allow-outside-paths"],
            "/dev/zero: not a regular file (a character device)",
        ),
        (
            "imu a symlink to /dev/zero",
            Box::new(|c| {
                std::os::unix::fs::symlink("/dev/zero", c.join("zero.csv")).unwrap();
                edit_capture(c, |v| v["imu"] = "zero.csv".into());
            }),
            vec!["--allow-outside-paths"],
            "zero.csv: not a regular file (a character device)",
        ),
        (
            "--response /dev/zero",
            Box::new(|_| {}),
            vec!["--response", "/dev/zero"],
            "/dev/zero: not a regular file (a character device)",
        ),
        (
            "an IMU log of 600 MB",
            Box::new(|c| {
                let f = std::fs::OpenOptions::new()
                    .append(true)
                    .open(c.join("imu.csv"))
                    .unwrap();
                f.set_len(600_000_000).unwrap();
            }),
            vec![],
            "imu.csv: 600000000 bytes, more than the",
        ),
        (
            "a response of 1 MB",
            Box::new(|c| {
                let mut text = std::fs::read_to_string(c.join("response_truth.json")).unwrap();
                text.push_str(&" ".repeat(1 << 20));
                std::fs::write(c.join("big.json"), text).unwrap();
                edit_capture(c, |v| v["response"] = "big.json".into());
            }),
            vec![],
            "big.json: 10",
        ),
        (
            "a capture.json of 200 MB",
            Box::new(|c| {
                let f = std::fs::OpenOptions::new()
                    .append(true)
                    .open(c.join("capture.json"))
                    .unwrap();
                f.set_len(200_000_000).unwrap();
            }),
            vec![],
            "capture.json: 200000000 bytes, more than the",
        ),
    ];
    for (k, (what, breaker, extra, says)) in cases.iter().enumerate() {
        let cap = tmp.path().join(format!("case{k}"));
        copy_dir(&good, &cap);
        if !what.starts_with("--response") {
            // The capture's own response, so that the run reads it.
            edit_capture(&cap, |v| v["response"] = "response_truth.json".into());
        }
        breaker(&cap);
        let started = Instant::now();
        let line = one_error(&merge(&cap, extra), what);
        assert!(line.contains(says), "{what}: {line}");
        assert!(
            started.elapsed() < Duration::from_secs(20),
            "{what}: {:?}",
            started.elapsed()
        );
    }
    // The figures are in the message: what the file should hold and its limit.
    let cap = tmp.path().join("case4");
    let line = one_error(&merge(&cap, &[]), "imu figures");
    assert!(line.contains("an IMU log"), "{line}");
}

/// `capture-merge calibrate` reads `exposures.txt` bounded, and
/// `capture-simulate --response` too.
#[test]
fn calibrate_and_simulate_side_files_are_bounded() {
    let tmp = crate::common::tempdir();
    let bracket = tmp.path().join("bracket");
    std::fs::create_dir(&bracket).unwrap();
    for (k, code) in [200u8, 50].iter().enumerate() {
        write_frame(
            &bracket.join(format!("{k}.png")),
            &Frame8 {
                width: 8,
                height: 8,
                codes: vec![*code; 192],
            },
        )
        .unwrap();
    }
    std::os::unix::fs::symlink("/dev/zero", bracket.join("exposures.txt")).unwrap();
    let out = bounded(
        MERGE,
        &[
            "calibrate",
            s(&bracket),
            "-o",
            s(&tmp.path().join("r.json")),
        ],
    );
    let line = one_error(&out, "exposures.txt /dev/zero");
    assert!(line.contains("exposures.txt: not a regular file"), "{line}");
    let out = bounded(
        SIMULATE,
        &[
            PROBE,
            "-o",
            s(&tmp.path().join("sim")),
            "--response",
            "/dev/zero",
            "--frame-size",
            "32x24",
        ],
    );
    let line = one_error(&out, "simulate --response /dev/zero");
    assert!(line.contains("/dev/zero: not a regular file"), "{line}");
}

// ------------------------------------------------- frames that lie in size

fn crc32(bytes: &[u8]) -> u32 {
    // The CRC of ISO 3309 that PNG uses (reflected polynomial 0xedb88320).
    let mut crc = !0u32;
    for &b in bytes {
        crc ^= u32::from(b);
        for _ in 0..8 {
            crc = if crc & 1 == 1 {
                (crc >> 1) ^ 0xedb8_8320
            } else {
                crc >> 1
            };
        }
    }
    !crc
}

fn chunk(out: &mut Vec<u8>, kind: &[u8; 4], data: &[u8]) {
    out.extend_from_slice(&(data.len() as u32).to_be_bytes());
    let start = out.len();
    out.extend_from_slice(kind);
    out.extend_from_slice(data);
    let crc = crc32(&out[start..]);
    out.extend_from_slice(&crc.to_be_bytes());
}

/// A PNG whose IHDR says `w x h` RGBA 8-bit, with one tiny IDAT (a
/// stored zlib block of one row's worth of zeros at most) and IEND:
/// valid chunks, valid CRCs, far too little data.
fn lying_png(w: u32, h: u32) -> Vec<u8> {
    let mut png = b"\x89PNG\r\n\x1a\n".to_vec();
    let mut ihdr = Vec::new();
    ihdr.extend_from_slice(&w.to_be_bytes());
    ihdr.extend_from_slice(&h.to_be_bytes());
    ihdr.extend_from_slice(&[8, 6, 0, 0, 0]);
    chunk(&mut png, b"IHDR", &ihdr);
    let data = [0u8; 64];
    let mut z = vec![0x78, 0x01, 0x01];
    z.extend_from_slice(&(data.len() as u16).to_le_bytes());
    z.extend_from_slice(&(!(data.len() as u16)).to_le_bytes());
    z.extend_from_slice(&data);
    // Adler-32 of 64 zeros: a = 1, b = 64.
    z.extend_from_slice(&((64u32 << 16) | 1).to_be_bytes());
    chunk(&mut png, b"IDAT", &z);
    chunk(&mut png, b"IEND", &[]);
    png
}

/// A frame whose header claims 16384 x 16384 RGBA (1 GiB decoded) in a
/// capture of 32 x 24 frames is refused from its header: the size
/// mismatch, at once, within an address space a quarter of the decoded
/// size (a decode before the check aborts there).
#[test]
fn a_frame_whose_header_claims_16384_squared_is_refused_from_its_header() {
    let tmp = crate::common::tempdir();
    let cap = capture(tmp.path(), "cap", "png");
    std::fs::write(cap.join("frames/0001.png"), lying_png(16384, 16384)).unwrap();
    let started = Instant::now();
    let line = one_error(
        &merge(&cap, &["--response", s(&cap.join("response_truth.json"))]),
        "lying frame",
    );
    assert!(
        line.contains("frames/0001.png: 16384x16384 differs from the camera's 32x24"),
        "{line}"
    );
    assert!(started.elapsed() < Duration::from_secs(10));
    // Peak memory, measured where GNU time is there to measure it.
    if Path::new("/usr/bin/time").exists() {
        let out = Command::new("/usr/bin/time")
            .args(["-f", "maxrss_kib=%M", MERGE])
            .args([
                s(&cap),
                "-o",
                s(&tmp.path().join("m.exr")),
                "--width",
                "32",
                "--refine",
                "none",
            ])
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        let kib: u64 = err
            .lines()
            .find_map(|l| l.strip_prefix("maxrss_kib="))
            .and_then(|v| v.trim().parse().ok())
            .unwrap_or_else(|| panic!("{err}"));
        assert!(kib < 100 << 10, "peak RSS {kib} KiB: {err}");
    }
    // The first frame of a calibration bracket has no size to differ
    // from: the file is refused because its few bytes cannot hold what
    // the header claims, before a decode.
    let bracket = tmp.path().join("bracket");
    std::fs::create_dir(&bracket).unwrap();
    std::fs::write(bracket.join("0.png"), lying_png(16384, 16384)).unwrap();
    std::fs::write(bracket.join("1.png"), lying_png(16384, 16384)).unwrap();
    std::fs::write(bracket.join("exposures.txt"), "0.png 0.01\n1.png 0.0025\n").unwrap();
    let started = Instant::now();
    let out = bounded(
        MERGE,
        &[
            "calibrate",
            s(&bracket),
            "-o",
            s(&tmp.path().join("r.json")),
        ],
    );
    let line = one_error(&out, "lying bracket frame");
    assert!(line.contains("0.png: truncated"), "{line}");
    assert!(started.elapsed() < Duration::from_secs(10));
}

/// Every LDR input (a render background, a map) checks the header's
/// size against the limits before decoding, and a header that claims
/// more than the file's bytes can hold is refused before a decode.
#[test]
fn ldr_inputs_check_the_header_before_decoding() {
    let tmp = crate::common::tempdir();
    let path = tmp.path().join("background.png");
    std::fs::write(&path, lying_png(16384, 16384)).unwrap();
    let tight = Limits {
        max_width: 4096,
        max_height: 4096,
        max_pixels: 1 << 24,
    };
    let e = read_image(&path, &tight).unwrap_err();
    assert!(
        matches!(
            e,
            IoError::Limits {
                width: 16384,
                height: 16384,
                ..
            }
        ),
        "{e}"
    );
    let started = Instant::now();
    let e = read_image(&path, &Limits::default()).unwrap_err();
    assert!(matches!(e, IoError::Truncated { .. }), "{e}");
    assert!(e.to_string().contains("16384x16384"), "{e}");
    assert!(started.elapsed() < Duration::from_secs(2));
    let e = read_frame(&path, &Limits::default()).unwrap_err();
    assert!(matches!(e, IoError::Truncated { .. }), "{e}");
}

// --------------------------------------------------------------- paths

/// Absolute paths and paths that leave the capture's folder (by `..`,
/// or by a symlink that resolves outside) are refused by default, with
/// one line naming capture.json, the key and the path; with
/// `--allow-outside-paths` the same captures merge. A `..` that stays
/// inside is fine.
#[test]
fn capture_paths_stay_inside_the_folder_unless_allowed() {
    let tmp = crate::common::tempdir();
    let good = capture(tmp.path(), "good", "png");
    let elsewhere = tmp.path().join("elsewhere");
    copy_dir(&good, &elsewhere);
    let abs_frame = elsewhere.join("frames/0000.png");
    let abs_frame = abs_frame.to_str().unwrap().to_string();
    let cases: Vec<(&str, Break, &str)> = vec![
        (
            "absolute frame",
            Box::new(move |c| {
                edit_capture(c, |v| v["frames"][0]["file"] = abs_frame.clone().into())
            }),
            "frames[0].file",
        ),
        (
            "imu climbing out",
            Box::new(|c| edit_capture(c, |v| v["imu"] = "../elsewhere/imu.csv".into())),
            "imu",
        ),
        (
            "response climbing out",
            Box::new(|c| {
                edit_capture(c, |v| {
                    v["response"] = "../elsewhere/response_truth.json".into()
                })
            }),
            "response",
        ),
        (
            "frames through a symlink outside",
            Box::new(|c| {
                std::fs::remove_dir_all(c.join("frames")).unwrap();
                std::os::unix::fs::symlink("../elsewhere/frames", c.join("frames")).unwrap();
            }),
            "frames[0].file",
        ),
        (
            "a frame climbing out and back in under another name",
            Box::new(|c| {
                edit_capture(c, |v| {
                    v["frames"][1]["file"] = "frames/../../elsewhere/frames/0001.png".into()
                })
            }),
            "frames[1].file",
        ),
    ];
    for (k, (what, breaker, key)) in cases.iter().enumerate() {
        let cap = tmp.path().join(format!("case{k}"));
        copy_dir(&good, &cap);
        edit_capture(&cap, |v| v["response"] = "response_truth.json".into());
        breaker(&cap);
        let line = one_error(&merge(&cap, &[]), what);
        assert!(
            line.contains("capture.json") && line.contains(key) && line.contains("outside"),
            "{what}: {line}"
        );
        assert!(line.contains("--allow-outside-paths"), "{what}: {line}");
        let out = merge(&cap, &["--allow-outside-paths"]);
        assert!(out.code == Some(0), "{what} allowed: {}", out.stderr);
    }
    let cap = tmp.path().join("inside");
    copy_dir(&good, &cap);
    edit_capture(&cap, |v| {
        v["frames"][0]["file"] = "frames/../frames/0000.png".into();
        v["response"] = "./response_truth.json".into();
    });
    let out = merge(&cap, &[]);
    assert!(out.code == Some(0), "{}", out.stderr);
    let help = run(MERGE, &["--help"]);
    let help = String::from_utf8_lossy(&help.stdout);
    assert!(help.contains("--allow-outside-paths"), "{help}");
}

// ------------------------------------------------- truncated and corrupt

/// A JPEG frame cut at half its bytes is an error naming the frame, not
/// a frame merged with its lower half grey.
#[test]
fn a_truncated_jpeg_frame_is_refused() {
    let tmp = crate::common::tempdir();
    let cap = capture(tmp.path(), "cap", "jpg");
    let frame = cap.join("frames/0001.jpg");
    let bytes = std::fs::read(&frame).unwrap();
    std::fs::write(&frame, &bytes[..bytes.len() / 2]).unwrap();
    let line = one_error(
        &merge(&cap, &["--response", s(&cap.join("response_truth.json"))]),
        "truncated jpeg",
    );
    assert!(line.contains("frames/0001.jpg: truncated: "), "{line}");
    // The whole file still reads, and so does a PNG cut short (refused).
    let whole = tmp.path().join("whole.jpg");
    std::fs::write(&whole, &bytes).unwrap();
    assert!(read_frame(&whole, &Limits::default()).is_ok());
}

/// The byte offsets of each chunk of a PNG: (type, start of its length
/// field, length).
fn png_chunks(png: &[u8]) -> Vec<([u8; 4], usize, usize)> {
    let mut at = 8;
    let mut out = Vec::new();
    while at + 12 <= png.len() {
        let len = u32::from_be_bytes(png[at..at + 4].try_into().unwrap()) as usize;
        let kind: [u8; 4] = png[at + 4..at + 8].try_into().unwrap();
        out.push((kind, at, len));
        at += 12 + len;
    }
    out
}

/// A flipped byte in IDAT's CRC says which checksum failed, in words.
#[test]
fn a_png_crc_error_says_which_checksum_in_words() {
    let tmp = crate::common::tempdir();
    let cap = capture(tmp.path(), "cap", "png");
    let frame = cap.join("frames/0000.png");
    let mut bytes = std::fs::read(&frame).unwrap();
    let (_, at, len) = png_chunks(&bytes)
        .into_iter()
        .find(|c| &c.0 == b"IDAT")
        .unwrap();
    bytes[at + 8 + len] ^= 0x01;
    std::fs::write(&frame, &bytes).unwrap();
    let line = one_error(
        &merge(&cap, &["--response", s(&cap.join("response_truth.json"))]),
        "crc",
    );
    assert_eq!(
        line,
        format!(
            "error: {}: corrupt (checksum of an IDAT chunk)",
            frame.display()
        )
    );
}

/// Bit flips across a small PNG and a small JPEG: every error, through
/// the frame reader and the map reader, is one line in words, no Rust
/// debug structure (`{`, `::`, `ChunkType`).
#[test]
fn bit_flipped_frames_give_readable_errors() {
    let tmp = crate::common::tempdir();
    let mut rng = Rng::new(21);
    let codes: Vec<u8> = (0..24 * 16 * 3).map(|i| (i * 37 % 251) as u8).collect();
    let frame = Frame8 {
        width: 24,
        height: 16,
        codes,
    };
    let mut errors = 0;
    for ext in ["png", "jpg"] {
        let good = tmp.path().join(format!("good.{ext}"));
        write_frame(&good, &frame).unwrap();
        let bytes = std::fs::read(&good).unwrap();
        for k in 0..40 {
            let mut bad = bytes.clone();
            // Half the flips in the first 64 bytes, where the headers are.
            let at = if k % 2 == 0 {
                rng.below(64.min(bad.len()))
            } else {
                rng.below(bad.len())
            };
            bad[at] ^= 1 << rng.below(8);
            let path = tmp.path().join(format!("m{k}.{ext}"));
            std::fs::write(&path, &bad).unwrap();
            let results = [
                read_frame(&path, &Limits::default()).err(),
                read_image(&path, &Limits::default()).err(),
            ];
            for e in results.into_iter().flatten() {
                errors += 1;
                let line = e.to_string();
                assert!(
                    !line.contains('{')
                        && !line.contains("::")
                        && !line.contains("ChunkType")
                        && !line.contains('\n'),
                    "{ext} flip at {at}: {line}"
                );
                assert!(line.starts_with(path.to_str().unwrap()), "{line}");
            }
        }
    }
    assert!(errors > 20, "only {errors} mutants were errors");
}

// ------------------------------------------------------------- progress

/// What a job reported: stages started (name, total, unit) and steps.
#[derive(Default)]
struct Recorder {
    stages: std::sync::Mutex<Vec<(String, u64, String)>>,
    steps: std::sync::atomic::AtomicU64,
}

impl lightprobe::prefilter::Progress for Recorder {
    fn advance(&self, n: u64) {
        self.steps
            .fetch_add(n, std::sync::atomic::Ordering::Relaxed);
    }
}

impl lightprobe::pipeline::JobReport for Recorder {
    fn output_started(&self, name: &str, rows: u64) {
        self.stage_started(name, rows, "rows");
    }
    fn stage_started(&self, name: &str, total: u64, unit: &'static str) {
        let mut v = self.stages.lock().unwrap();
        v.push((name.to_string(), total, unit.to_string()));
    }
    fn output_finished(&self) {}
    fn warn(&self, _: &str) {}
}

/// Loading a capture is a progress stage counted in frames, one step a
/// frame (what capture-merge's bar shows on a terminal).
#[test]
fn loading_a_capture_reports_progress_in_frames() {
    let tmp = crate::common::tempdir();
    let cap = capture(tmp.path(), "cap", "png");
    let r = Recorder::default();
    let loaded = lightprobe::pipeline::load_capture(&cap, &r).unwrap();
    assert_eq!(loaded.frames.len(), 4);
    assert_eq!(
        *r.stages.lock().unwrap(),
        vec![("load".to_string(), 4, "frames".to_string())]
    );
    assert_eq!(r.steps.load(std::sync::atomic::Ordering::Relaxed), 4);
}

/// A pipe named as the IMU log is refused at once: opening it would wait
/// for a writer that never comes.
#[test]
fn a_pipe_named_as_the_imu_log_is_refused_not_waited_on() {
    let tmp = crate::common::tempdir();
    let cap = capture(tmp.path(), "cap", "png");
    std::fs::remove_file(cap.join("imu.csv")).unwrap();
    let made = Command::new("mkfifo").arg(cap.join("imu.csv")).status();
    if !made.is_ok_and(|s| s.success()) {
        eprintln!("no mkfifo here: skipped");
        return;
    }
    let mut child = Command::new(MERGE)
        .args([s(&cap), "-o", s(&tmp.path().join("m.exr")), "--quiet"])
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let started = Instant::now();
    while child.try_wait().unwrap().is_none() {
        if started.elapsed() > Duration::from_secs(20) {
            child.kill().unwrap();
            panic!("capture-merge waited on the pipe");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    let out = child.wait_with_output().unwrap();
    let line = one_error_of(
        out.status.code(),
        &String::from_utf8_lossy(&out.stderr),
        "pipe",
    );
    assert!(
        line.contains("imu.csv: not a regular file (a pipe)"),
        "{line}"
    );
}

/// A warning the run gives (a frame a moment before the log's first
/// sample takes that sample) is printed when the run succeeds, and is not
/// printed when a later frame then fails it: a failure is one line (the
/// campaign's mutant 1540 printed the warning, with its time written out
/// to 300 digits, above the error).
#[test]
fn warnings_are_not_printed_above_an_error() {
    let dir = crate::common::tempdir();
    let good = capture(dir.path(), "cap", "png");
    let log = std::fs::read_to_string(good.join("imu.csv")).unwrap();
    let first: f64 = log
        .lines()
        .find_map(|l| l.split(',').next()?.trim().parse().ok())
        .unwrap();
    let early = dir.path().join("early");
    copy_dir(&good, &early);
    edit_capture(&early, |v| {
        v["frames"][0]["t"] = serde_json::json!(first - 1e-300 - 0.001)
    });
    let out = merge(&early, &[]);
    let err = out.stderr;
    assert!(out.code == Some(0), "{err}");
    let warnings: Vec<&str> = err.lines().filter(|l| l.starts_with("warning: ")).collect();
    assert_eq!(warnings.len(), 1, "{err}");
    assert!(warnings[0].contains("before the first"), "{err}");
    assert!(warnings[0].len() < 400, "{err}");
    let broken = dir.path().join("broken");
    copy_dir(&early, &broken);
    edit_capture(&broken, |v| {
        v["frames"][1]["file"] = serde_json::json!("frames/missing.png")
    });
    let line = one_error(&merge(&broken, &[]), "warning then error");
    assert!(line.contains("missing.png"), "{line}");
}
