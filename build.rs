//! Names the git commit the tools are built from, for `--version` only
//! (issue 22): `LIGHTPROBE_VERSION` is `0.1.0 (commit abc1234)`, or the
//! crate version alone where git or the repository is absent (a crates.io
//! tarball, a copy without `.git`). No written file carries it: KTX2's
//! `KTXwriter` and the manifests keep `CARGO_PKG_VERSION`, so a map's bytes
//! do not depend on the commit.

use std::path::PathBuf;
use std::process::Command;

fn git(args: &[&str]) -> Option<String> {
    let out = Command::new("git").args(args).output().ok()?;
    if !out.status.success() {
        return None;
    }
    let text = String::from_utf8(out.stdout).ok()?.trim().to_string();
    (!text.is_empty()).then_some(text)
}

fn main() {
    println!("cargo:rerun-if-changed=build.rs");
    let version = env!("CARGO_PKG_VERSION");
    // Only a repository of this crate: a tarball unpacked inside another
    // repository must not name that one's commit.
    let manifest_dir = PathBuf::from(std::env::var_os("CARGO_MANIFEST_DIR").unwrap_or_default());
    let top = git(&["rev-parse", "--show-toplevel"]).map(PathBuf::from);
    let ours = match (
        top.and_then(|t| t.canonicalize().ok()),
        manifest_dir.canonicalize().ok(),
    ) {
        (Some(top), Some(dir)) => top == dir,
        _ => false,
    };
    let commit = ours
        .then(|| git(&["rev-parse", "--short", "HEAD"]))
        .flatten();
    if ours {
        // HEAD moves on a checkout; the branch's ref on a commit (loose or
        // packed). `--git-path` finds them in a worktree too.
        for path in ["HEAD", "packed-refs"] {
            if let Some(p) = git(&["rev-parse", "--git-path", path]) {
                println!("cargo:rerun-if-changed={p}");
            }
        }
        if let Some(name) = git(&["symbolic-ref", "-q", "HEAD"]) {
            if let Some(p) = git(&["rev-parse", "--git-path", &name]) {
                println!("cargo:rerun-if-changed={p}");
            }
        }
    }
    let line = match commit {
        Some(commit) => format!("{version} (commit {commit})"),
        None => version.to_string(),
    };
    println!("cargo:rustc-env=LIGHTPROBE_VERSION={line}");
}
