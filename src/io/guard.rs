//! The last guard around the third-party decoders (images, EXR, meshes):
//! a panic becomes the decoder's error, one line, and prints nothing.
//!
//! The checks of the readers and loaders are meant to leave no input that reaches a
//! panic; this only catches what they missed. The default panic hook
//! would print `thread 'main' panicked at ...` (and a backtrace with
//! `RUST_BACKTRACE=1`) before the unwind is caught, so a hook is installed
//! once that keeps quiet on a thread inside [`guarded`], keeping the
//! panic's message for the error, and hands every other panic to the hook
//! it replaced (a test's failure, a bug elsewhere, still print as usual).

use std::cell::{Cell, RefCell};
use std::panic::{self, AssertUnwindSafe};
use std::sync::Once;

thread_local! {
    /// Whether this thread runs inside [`guarded`].
    static QUIET: Cell<bool> = const { Cell::new(false) };
    /// What the last quiet panic said, and where.
    static LAST: RefCell<Option<String>> = const { RefCell::new(None) };
}

/// The longest panic message kept in an error (a decoder's message may
/// quote the input).
const MAX_MESSAGE_CHARS: usize = 200;

fn install_hook() {
    static INSTALL: Once = Once::new();
    INSTALL.call_once(|| {
        let previous = panic::take_hook();
        panic::set_hook(Box::new(move |info| {
            if !QUIET.with(Cell::get) {
                return previous(info);
            }
            let payload = info.payload();
            let message = payload
                .downcast_ref::<&str>()
                .map(|s| s.to_string())
                .or_else(|| payload.downcast_ref::<String>().cloned())
                .unwrap_or_else(|| "no message".to_string());
            let at = info
                .location()
                .map(|l| format!(" at {}:{}", l.file(), l.line()))
                .unwrap_or_default();
            LAST.with(|last| *last.borrow_mut() = Some(format!("{message}{at}")));
        }));
    });
}

/// Runs `f`; a panic inside it is `Err` with what the panic said (where,
/// at most [`MAX_MESSAGE_CHARS`] characters), and nothing is printed.
pub(crate) fn quietly<T>(f: impl FnOnce() -> T) -> Result<T, String> {
    install_hook();
    let was_quiet = QUIET.with(|q| q.replace(true));
    let result = panic::catch_unwind(AssertUnwindSafe(f));
    QUIET.with(|q| q.set(was_quiet));
    result.map_err(|_| {
        let said = LAST
            .with(|last| last.borrow_mut().take())
            .unwrap_or_default();
        // One line, whatever the message held.
        let said = said.split_whitespace().collect::<Vec<_>>().join(" ");
        said.chars().take(MAX_MESSAGE_CHARS).collect()
    })
}

/// For the guard's tests: runs the test `name` of this test binary again
/// as a child process, with `env` set (the child's cue to make a guarded
/// decoder panic and print the error as a line `RESULT <error>`) and
/// backtraces asked for, checks that it passed and printed no panic, and
/// returns its one `RESULT` line's error.
#[cfg(test)]
pub(crate) fn child_result(name: &str, env: &str) -> String {
    let child = std::process::Command::new(std::env::current_exe().unwrap())
        .args([name, "--exact", "--nocapture", "--test-threads=1"])
        .env(env, "1")
        .env("RUST_BACKTRACE", "1")
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&child.stderr);
    assert!(child.status.success(), "{stderr}");
    assert!(
        !stderr.contains("panicked") && !stderr.contains("backtrace"),
        "{stderr}"
    );
    let result: Vec<&str> = stderr
        .lines()
        .filter_map(|l| l.strip_prefix("RESULT "))
        .collect();
    assert_eq!(result.len(), 1, "{stderr}");
    result[0].to_string()
}
