//! The tools run as a user runs them: the five binaries by path, a run's
//! exit status, stdout and stderr, and the assertions on them that every
//! tool's tests share (CONVENTIONS.md section 7).

use std::ffi::OsStr;
use std::path::Path;
use std::process::{Command, Output};

pub const PREFILTER: &str = env!("CARGO_BIN_EXE_prefilter");
pub const COMPARE: &str = env!("CARGO_BIN_EXE_compare");
pub const RENDER: &str = env!("CARGO_BIN_EXE_render");
pub const MERGE: &str = env!("CARGO_BIN_EXE_capture-merge");
pub const SIMULATE: &str = env!("CARGO_BIN_EXE_capture-simulate");

/// Runs `bin args` to its end and returns its exit status, stdout and
/// stderr.
pub fn run<A: AsRef<OsStr>>(bin: &str, args: &[A]) -> Output {
    Command::new(bin)
        .args(args)
        .output()
        .expect("the binary runs")
}

/// [`run`] with the environment variables `env` set.
pub fn run_env<A: AsRef<OsStr>>(bin: &str, env: &[(&str, &str)], args: &[A]) -> Output {
    Command::new(bin)
        .envs(env.iter().copied())
        .args(args)
        .output()
        .expect("the binary runs")
}

/// [`run`] in the working directory `cwd`.
pub fn run_in<A: AsRef<OsStr>>(bin: &str, cwd: &Path, args: &[A]) -> Output {
    Command::new(bin)
        .current_dir(cwd)
        .args(args)
        .output()
        .expect("the binary runs")
}

/// The `prefilter` binary with `args`.
pub fn prefilter(args: &[&str]) -> Output {
    run(PREFILTER, args)
}

/// The `compare` binary with `args`.
pub fn compare(args: &[&str]) -> Output {
    run(COMPARE, args)
}

/// The `render` binary with `args`.
pub fn render(args: &[&str]) -> Output {
    run(RENDER, args)
}

/// Runs the `prefilter` binary with `args` and asserts it succeeded.
pub fn run_prefilter_ok(args: &[&str]) {
    let run = prefilter(args);
    assert!(run.status.success(), "{args:?}: {}", stderr(&run));
}

/// A run's stderr, as text.
pub fn stderr(out: &Output) -> String {
    String::from_utf8_lossy(&out.stderr).into_owned()
}

/// A path as `&str`, for an argument list (the tests' paths are UTF-8).
pub fn s(p: &Path) -> &str {
    p.to_str().expect("test paths are UTF-8")
}

/// Asserts that the run succeeded, showing its stderr if not.
pub fn ok(out: &Output) {
    assert!(out.status.success(), "failed: {}", stderr(out));
}

/// A failed run: the exit code, one line on stderr that starts `error: `
/// and names `file`, and no panic.
pub fn assert_one_line_error(out: &Output, code: i32, file: &str) -> String {
    let err = stderr(out);
    assert_eq!(out.status.code(), Some(code), "stderr: {err}");
    assert!(
        !err.contains("panicked") && !err.contains("RUST_BACKTRACE"),
        "{err}"
    );
    assert_eq!(err.lines().count(), 1, "not one line: {err:?}");
    assert!(err.starts_with("error: "), "{err}");
    assert!(err.contains(file), "{err:?} does not name {file}");
    err
}

/// A usage error: exit 2 and one `error: ` line saying `message` (clap's
/// tips and usage are folded into that line, CONVENTIONS section 7).
pub fn assert_usage_error(out: &Output, message: &str) -> String {
    let err = stderr(out);
    assert_eq!(out.status.code(), Some(2), "stderr: {err}");
    let lines: Vec<&str> = err.lines().collect();
    assert_eq!(lines.len(), 1, "not one line: {err:?}");
    assert!(lines[0].starts_with("error: "), "{err}");
    assert!(
        lines[0].contains(message),
        "{err:?} does not say {message:?}"
    );
    err
}
