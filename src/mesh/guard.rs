//! The last guard around the third-party decoders: a panic becomes one
//! line of [`MeshError::Decode`], and prints nothing.
//!
//! The checks of the loaders are meant to leave no input that reaches a
//! panic; this only catches what they missed. The default panic hook
//! would print `thread 'main' panicked at ...` (and a backtrace with
//! `RUST_BACKTRACE=1`) before the unwind is caught, so a hook is installed
//! once that keeps quiet on a thread inside [`guarded`], keeping the
//! panic's message for the error, and hands every other panic to the hook
//! it replaced (a test's failure, a bug elsewhere, still print as usual).

use super::MeshError;
use std::cell::{Cell, RefCell};
use std::panic::{self, AssertUnwindSafe};
use std::path::Path;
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

/// Runs the loader `f` for the file `path`; a panic inside it is an error
/// naming `path` and what the panic said, on one line, and nothing is
/// printed.
pub(crate) fn guarded<T>(
    path: &Path,
    f: impl FnOnce() -> Result<T, MeshError>,
) -> Result<T, MeshError> {
    install_hook();
    let was_quiet = QUIET.with(|q| q.replace(true));
    let result = panic::catch_unwind(AssertUnwindSafe(f));
    QUIET.with(|q| q.set(was_quiet));
    result.unwrap_or_else(|_| {
        let said = LAST
            .with(|last| last.borrow_mut().take())
            .unwrap_or_default();
        let said: String = said.chars().take(MAX_MESSAGE_CHARS).collect();
        Err(MeshError::decode(
            path,
            format!("the decoder failed on malformed data (a bug in the decoder: {said})"),
        ))
    })
}
