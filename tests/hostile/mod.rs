//! Hostile and careless inputs (issue 21): every mutant of a mesh, a
//! capture set or a cube file gives exit 0, 1 or 2 and at most one line on
//! stderr, never a panic, a crash or unbounded memory.

mod campaign;
mod capture;
mod containers;
mod mesh;
mod overwrite;

use std::ffi::OsString;
use std::os::unix::process::{CommandExt, ExitStatusExt};
use std::path::Path;
use std::process::{Command, Stdio};
use std::sync::mpsc;
use std::time::{Duration, Instant};

/// GNU time, which reports the peak RSS of what it runs; where it is
/// missing, runs go without that figure.
const GNU_TIME: &str = "/usr/bin/time";

/// What a run of a tool may take: its address space (`ulimit -v`, so an
/// allocation past it fails and the tool aborts instead of eating the
/// machine) and its wall time (past it the run's process group is killed,
/// so a read that blocks or a loop that never ends is caught).
pub struct Bounds {
    pub address_space_kib: u64,
    pub timeout: Duration,
}

/// How a bounded run ended.
pub struct Ran {
    /// The command as typed, for a report.
    pub command: String,
    pub code: Option<i32>,
    pub signal: Option<i32>,
    pub timed_out: bool,
    pub stdout: String,
    pub stderr: String,
    pub took: Duration,
    /// Peak resident set, KiB (from GNU time; `None` without it).
    pub peak_rss_kib: Option<u64>,
}

impl Ran {
    /// Why this run breaks the rules a tool keeps on any input
    /// (CONVENTIONS.md section 8), if it does: exit 0, 1 or 2; when not
    /// 0, exactly one line on stderr, starting `error: `; never
    /// `panicked`; a peak RSS under `peak_rss_kib`.
    pub fn broken_rule(&self, peak_rss_kib: u64) -> Option<String> {
        if self.timed_out {
            return Some(format!("no end within {:?}: killed", self.took));
        }
        if let Some(signal) = self.signal {
            return Some(format!(
                "killed by signal {signal} (6: an abort, e.g. an allocation past the address-space limit; 11: a segmentation fault)"
            ));
        }
        if self.stderr.contains("panicked") || self.stdout.contains("panicked") {
            return Some("panicked".to_string());
        }
        match self.code {
            Some(0) => {}
            Some(1 | 2) => {
                if self.stderr.lines().count() != 1 || !self.stderr.starts_with("error: ") {
                    return Some("stderr is not one line starting `error: `".to_string());
                }
            }
            other => return Some(format!("exit status {other:?}")),
        }
        match self.peak_rss_kib {
            Some(kib) if kib > peak_rss_kib => Some(format!(
                "peak RSS {kib} KiB, over the bound of {peak_rss_kib} KiB"
            )),
            _ => None,
        }
    }
}

/// Runs `bin args` within `bounds`, in its own process group, with stdin
/// empty, backtraces asked for (so that a panic would show one), stdout
/// and stderr kept in files of `scratch` (a folder the caller owns).
pub fn run_bounded(bin: &str, args: &[OsString], scratch: &Path, bounds: &Bounds) -> Ran {
    let rusage = scratch.join("rusage.txt");
    let (out_path, err_path) = (scratch.join("stdout.txt"), scratch.join("stderr.txt"));
    let _ = std::fs::remove_file(&rusage);
    let timed = Path::new(GNU_TIME).exists();
    let mut cmd = if timed {
        let mut c = Command::new(GNU_TIME);
        c.arg("-o").arg(&rusage).args(["-f", "maxrss_kib=%M", "sh"]);
        c
    } else {
        Command::new("sh")
    };
    cmd.arg("-c")
        .arg(format!(
            "ulimit -v {} && exec \"$0\" \"$@\"",
            bounds.address_space_kib
        ))
        .arg(bin)
        .args(args)
        .env("RUST_BACKTRACE", "1")
        .stdin(Stdio::null())
        .stdout(std::fs::File::create(&out_path).unwrap())
        .stderr(std::fs::File::create(&err_path).unwrap())
        .process_group(0);
    let start = Instant::now();
    let mut child = cmd.spawn().expect("the tool runs");
    // A watchdog kills the whole group (GNU time, the tool) at the
    // timeout; the run itself waits, so a quick run costs no polling.
    let group = child.id();
    let timeout = bounds.timeout;
    let (done, finished) = mpsc::channel::<()>();
    let watchdog = std::thread::spawn(move || {
        let late = finished.recv_timeout(timeout).is_err();
        if late {
            let _ = Command::new("kill")
                .args(["-KILL", "--", &format!("-{group}")])
                .status();
        }
        late
    });
    let status = child.wait().unwrap();
    let took = start.elapsed();
    let _ = done.send(());
    let timed_out = watchdog.join().unwrap();
    let report = std::fs::read_to_string(&rusage).unwrap_or_default();
    let peak_rss_kib = report
        .lines()
        .find_map(|l| l.strip_prefix("maxrss_kib="))
        .and_then(|v| v.trim().parse().ok());
    // GNU time exits 128 + n for a tool killed by signal n and says so.
    let signal = status.signal().or_else(|| {
        report
            .lines()
            .find_map(|l| l.strip_prefix("Command terminated by signal "))
            .and_then(|v| v.trim().parse().ok())
    });
    let command = std::iter::once(bin.to_string())
        .chain(args.iter().map(|a| a.to_string_lossy().into_owned()))
        .collect::<Vec<_>>()
        .join(" ");
    Ran {
        command,
        code: if signal.is_some() {
            None
        } else {
            status.code()
        },
        signal,
        timed_out,
        stdout: lossy(&out_path),
        stderr: lossy(&err_path),
        took,
        peak_rss_kib,
    }
}

fn lossy(path: &Path) -> String {
    String::from_utf8_lossy(&std::fs::read(path).unwrap_or_default()).into_owned()
}
