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
//! `containers/`.

mod capture;
mod meshes;
mod mutate;

use mutate::{byte_edit, csv_edit, json_edit, number_edit, pick};

use super::{run_bounded, Bounds, Ran};
use crate::common::{in_repo, Rng, MERGE, RENDER, SIMULATE};
use std::collections::BTreeMap;
use std::path::Path;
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

fn mutants() -> usize {
    match std::env::var("LIGHTPROBE_MUTANTS") {
        Ok(v) => v
            .parse()
            .unwrap_or_else(|_| panic!("LIGHTPROBE_MUTANTS={v:?} is not a count")),
        Err(_) => DEFAULT_MUTANTS,
    }
}

/// A file of a mutant, by its path relative to the mutant's folder.
type Files = Vec<(String, Vec<u8>)>;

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
    let tmp = crate::common::tempdir();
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
            let keep =
                in_repo("tests/output/hostile_campaign").join(format!("{}_{k}", format.name));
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
