//! The house's layering: which top-level library modules may refer to
//! which (issue 22, item 2).
//!
//! Every `.rs` file under `src/` (the binaries in `src/bin/` and the crate
//! root `src/lib.rs` aside: they sit above every module) belongs to the
//! top-level module of its first path component (`src/mesh/ply.rs` is
//! `mesh`, `src/progress.rs` is `progress`). A file refers to top-level
//! module `X` where its code, comments and string literals blanked out,
//! says `crate::X` or `crate::{.., X.., ..}`. Two rules:
//!
//! - **Downwards only.** [`LAYERS`] lists the floors, lowest first; a module
//!   may refer to any module on a lower floor, to one on its own floor only
//!   where [`SAME_FLOOR`] lists the pair, and never to one higher up.
//! - **No cycles** between top-level modules (which the first rule implies
//!   for a consistent table; checked on its own so that an edge listed in
//!   [`SAME_FLOOR`] both ways still fails).
//!
//! A module under `src/` that the table does not place fails too: a new
//! module says where it stands. A module the table names but `src/` lacks
//! is fine (the table may run ahead of a branch).
//!
//! Failures name the file and line of every offending reference.

use std::collections::{BTreeMap, BTreeSet};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// The floors of the house, lowest first.
const LAYERS: &[&[&str]] = &[
    // The ground floor: maths with no maps (bit-exact elementary
    // functions, quadrature, fast approximations), the progress callback,
    // the instruction-set level, the sphere's grids and SH basis.
    &["numeric", "progress", "simd", "sphere"],
    // The map types, lookups, resampling, pyramids, the map metric.
    &["envmap"],
    // Files in and out.
    &["io"],
    // The algorithms and the mesh.
    &["mesh", "compare", "prefilter", "capture", "sun"],
    // The renderer lights a mesh with prefiltered maps.
    &["render"],
    // Each tool's job, files in, files out.
    &["pipeline"],
];

/// References allowed within one floor, as `(from, to)`.
const SAME_FLOOR: &[(&str, &str)] = &[
    // The sphere's equirect grid and SH basis use the ground floor's
    // machine-independent trigonometry and Gauss-Legendre rule.
    ("sphere", "numeric"),
];

/// One reference from a file to a top-level module.
#[derive(Clone, Debug, PartialEq, Eq, PartialOrd, Ord)]
struct Reference {
    /// The referring file, as given (relative to the crate).
    file: String,
    /// 1-based line.
    line: usize,
    /// The top-level module referred to.
    target: String,
}

/// The top-level module a file under `src/` belongs to, `None` for the
/// crate root and the binaries.
fn owner(relative: &str) -> Option<String> {
    let rest = relative.strip_prefix("src/")?;
    let first = rest.split('/').next()?;
    if rest == "lib.rs" || rest == "main.rs" || first == "bin" {
        return None;
    }
    Some(first.strip_suffix(".rs").unwrap_or(first).to_string())
}

/// `text` with comments, string and character literals replaced by
/// spaces (newlines kept), so that only code remains at its own lines.
fn code_only(text: &str) -> String {
    let chars: Vec<char> = text.chars().collect();
    let mut out = String::with_capacity(text.len());
    let blank = |c: char| if c == '\n' { '\n' } else { ' ' };
    let mut i = 0;
    while i < chars.len() {
        let c = chars[i];
        let next = chars.get(i + 1).copied();
        if c == '/' && next == Some('/') {
            while i < chars.len() && chars[i] != '\n' {
                out.push(' ');
                i += 1;
            }
        } else if c == '/' && next == Some('*') {
            // Block comments nest in Rust.
            let mut depth = 0;
            while i < chars.len() {
                if chars[i] == '/' && chars.get(i + 1) == Some(&'*') {
                    depth += 1;
                    out.push_str("  ");
                    i += 2;
                } else if chars[i] == '*' && chars.get(i + 1) == Some(&'/') {
                    depth -= 1;
                    out.push_str("  ");
                    i += 2;
                    if depth == 0 {
                        break;
                    }
                } else {
                    out.push(blank(chars[i]));
                    i += 1;
                }
            }
        } else if c == 'r'
            && (next == Some('"') || next == Some('#'))
            && !chars[..i]
                .last()
                .is_some_and(|p| p.is_alphanumeric() || *p == '_')
            && raw_string_hashes(&chars[i + 1..]).is_some()
        {
            // r"..." or r#"..."#: ends at a quote followed by the hashes.
            let hashes = raw_string_hashes(&chars[i + 1..]).unwrap();
            let open = 2 + hashes;
            out.extend(std::iter::repeat_n(' ', open));
            i += open;
            while i < chars.len() {
                if chars[i] == '"' && chars[i + 1..].iter().take(hashes).all(|&h| h == '#') {
                    let close = (1 + hashes).min(chars.len() - i);
                    out.extend(std::iter::repeat_n(' ', close));
                    i += close;
                    break;
                }
                out.push(blank(chars[i]));
                i += 1;
            }
        } else if c == '"' {
            out.push(' ');
            i += 1;
            while i < chars.len() && chars[i] != '"' {
                if chars[i] == '\\' {
                    out.push(' ');
                    i += 1;
                }
                if i < chars.len() {
                    out.push(blank(chars[i]));
                    i += 1;
                }
            }
            if i < chars.len() {
                out.push(' ');
                i += 1;
            }
        } else if c == '\'' {
            // A character literal ('x', '\n', '\u{..}') or a lifetime ('a).
            let close = if next == Some('\\') {
                chars
                    .get(i + 3..)
                    .and_then(|rest| rest.iter().position(|&q| q == '\''))
                    .map(|p| i + 3 + p)
            } else if chars.get(i + 2) == Some(&'\'') {
                Some(i + 2)
            } else {
                None
            };
            match close {
                Some(end) => {
                    out.extend(std::iter::repeat_n(' ', end + 1 - i));
                    i = end + 1;
                }
                None => {
                    out.push(c);
                    i += 1;
                }
            }
        } else {
            out.push(c);
            i += 1;
        }
    }
    out
}

/// For `chars` just after an `r`, the number of `#` before the opening
/// quote of a raw string, or `None` if none opens here.
fn raw_string_hashes(chars: &[char]) -> Option<usize> {
    let hashes = chars.iter().take_while(|&&c| c == '#').count();
    (chars.get(hashes) == Some(&'"')).then_some(hashes)
}

fn is_ident(c: char) -> bool {
    c.is_alphanumeric() || c == '_'
}

/// The identifier starting at `at` (after any whitespace), and where it ends.
fn ident_at(chars: &[char], mut at: usize) -> Option<(String, usize)> {
    while at < chars.len() && chars[at].is_whitespace() {
        at += 1;
    }
    let start = at;
    while at < chars.len() && is_ident(chars[at]) {
        at += 1;
    }
    (at > start).then(|| (chars[start..at].iter().collect(), at))
}

/// Every top-level module that the code of `text` (one file, `file`)
/// refers to through `crate::X` or `crate::{X, ..}`, with its line.
fn references(file: &str, text: &str) -> Vec<Reference> {
    let code: Vec<char> = code_only(text).chars().collect();
    let line_of = |at: usize| 1 + code[..at].iter().filter(|&&c| c == '\n').count();
    let mut found = Vec::new();
    let mut push = |name: String, at: usize| {
        if name != "self" && name != "super" {
            found.push(Reference {
                file: file.to_string(),
                line: line_of(at),
                target: name,
            });
        }
    };
    let needle: Vec<char> = "crate".chars().collect();
    let mut i = 0;
    while i + needle.len() <= code.len() {
        let word = code[i..i + needle.len()] == needle[..]
            && (i == 0 || !is_ident(code[i - 1]))
            && code.get(i + needle.len()).is_none_or(|&c| !is_ident(c));
        if !word {
            i += 1;
            continue;
        }
        // `crate` then optional whitespace, then `::`.
        let mut at = i + needle.len();
        while at < code.len() && code[at].is_whitespace() {
            at += 1;
        }
        if !(code.get(at) == Some(&':') && code.get(at + 1) == Some(&':')) {
            i = at;
            continue;
        }
        at += 2;
        while at < code.len() && code[at].is_whitespace() {
            at += 1;
        }
        if code.get(at) == Some(&'{') {
            // The first identifier of each item at depth one.
            let mut depth = 0;
            let mut item_start = true;
            while at < code.len() {
                match code[at] {
                    '{' => {
                        depth += 1;
                        if depth == 1 {
                            item_start = true;
                        }
                        at += 1;
                    }
                    '}' => {
                        depth -= 1;
                        at += 1;
                        if depth == 0 {
                            break;
                        }
                    }
                    ',' if depth == 1 => {
                        item_start = true;
                        at += 1;
                    }
                    c if depth == 1 && item_start && is_ident(c) => {
                        let (name, end) = ident_at(&code, at).expect("an identifier");
                        push(name, at);
                        item_start = false;
                        at = end;
                    }
                    c => {
                        if !c.is_whitespace() {
                            item_start = false;
                        }
                        at += 1;
                    }
                }
            }
            i = at;
        } else if let Some((name, end)) = ident_at(&code, at) {
            push(name, at);
            i = end;
        } else {
            i = at;
        }
    }
    found
}

/// The floor of `module` in `layers`, if placed.
fn floor(layers: &[&[&str]], module: &str) -> Option<usize> {
    layers.iter().position(|floor| floor.contains(&module))
}

/// The references between top-level modules of `files` (`(path relative to
/// the crate, text)`), checked against `layers` and `same_floor`: the
/// edges `from -> to -> first witness` when every rule holds, else one
/// message per breach, each naming files and lines.
fn check(
    files: &[(String, String)],
    layers: &[&[&str]],
    same_floor: &[(&str, &str)],
) -> Result<BTreeMap<String, BTreeMap<String, Reference>>, Vec<String>> {
    let mut problems = Vec::new();
    let mut edges: BTreeMap<String, BTreeMap<String, Reference>> = BTreeMap::new();
    let mut modules = BTreeSet::new();
    for (file, text) in files {
        let Some(from) = owner(file) else { continue };
        modules.insert(from.clone());
        edges.entry(from.clone()).or_default();
        for r in references(file, text) {
            if r.target == from {
                continue;
            }
            match (floor(layers, &from), floor(layers, &r.target)) {
                (Some(a), Some(b)) => {
                    let allowed =
                        b < a || (a == b && same_floor.contains(&(from.as_str(), &*r.target)));
                    if !allowed {
                        let how = if a == b {
                            "on its own floor"
                        } else {
                            "higher up"
                        };
                        problems.push(format!(
                            "{}:{}: `{from}` (floor {a}) refers to `{}` (floor {b}, {how}); \
                             move the shared code below both, or change the layer table \
                             in tests/layering/mod.rs if the house really is built so",
                            r.file, r.line, r.target
                        ));
                    }
                }
                (_, None) => problems.push(format!(
                    "{}:{}: `{from}` refers to `{}`, which the layer table does not place",
                    r.file, r.line, r.target
                )),
                (None, _) => {}
            }
            edges
                .entry(from.clone())
                .or_default()
                .entry(r.target.clone())
                .or_insert(r);
        }
    }
    for module in &modules {
        if floor(layers, module).is_none() {
            problems.push(format!(
                "src/{module}: the top-level module `{module}` is not in the layer table \
                 of tests/layering/mod.rs: put it on a floor"
            ));
        }
    }
    for cycle in cycles(&edges) {
        let mut message = format!("a cycle between top-level modules: {}", cycle.join(" -> "));
        for pair in cycle.windows(2) {
            let r = &edges[&pair[0]][&pair[1]];
            let _ = write!(
                message,
                "\n  {}:{}: {} -> {}",
                r.file, r.line, pair[0], pair[1]
            );
        }
        problems.push(message);
    }
    if problems.is_empty() {
        Ok(edges)
    } else {
        Err(problems)
    }
}

/// One cycle (first module repeated at the end) for each strongly
/// connected group of modules that has one, found by depth-first search.
fn cycles(edges: &BTreeMap<String, BTreeMap<String, Reference>>) -> Vec<Vec<String>> {
    #[derive(Clone, Copy, PartialEq)]
    enum Mark {
        New,
        Open,
        Done,
    }
    fn visit(
        node: &str,
        edges: &BTreeMap<String, BTreeMap<String, Reference>>,
        marks: &mut BTreeMap<String, Mark>,
        path: &mut Vec<String>,
        out: &mut Vec<Vec<String>>,
    ) {
        marks.insert(node.to_string(), Mark::Open);
        path.push(node.to_string());
        for next in edges.get(node).into_iter().flat_map(|e| e.keys()) {
            match marks.get(next).copied().unwrap_or(Mark::New) {
                Mark::New => visit(next, edges, marks, path, out),
                Mark::Open => {
                    let start = path.iter().position(|p| p == next).expect("on the path");
                    let mut cycle = path[start..].to_vec();
                    cycle.push(next.clone());
                    out.push(cycle);
                }
                Mark::Done => {}
            }
        }
        path.pop();
        marks.insert(node.to_string(), Mark::Done);
    }
    let mut marks = BTreeMap::new();
    let mut out = Vec::new();
    for node in edges.keys() {
        if marks.get(node).copied().unwrap_or(Mark::New) == Mark::New {
            visit(node, edges, &mut marks, &mut Vec::new(), &mut out);
        }
    }
    out
}

/// Every `.rs` file under `dir`, with its path relative to `root`.
fn sources(root: &Path, dir: &Path, out: &mut Vec<(String, String)>) {
    let mut entries: Vec<PathBuf> = std::fs::read_dir(dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .map(|e| e.expect("a directory entry").path())
        .collect();
    entries.sort();
    for path in entries {
        if path.is_dir() {
            sources(root, &path, out);
        } else if path.extension().is_some_and(|e| e == "rs") {
            let text = std::fs::read_to_string(&path)
                .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
            let relative = path.strip_prefix(root).expect("under the root");
            out.push((relative.to_string_lossy().replace('\\', "/"), text));
        }
    }
}

#[test]
fn the_library_refers_only_downwards_and_has_no_cycles() {
    // LIGHTPROBE_LAYERING_ROOT checks another checkout's tree (e.g. one
    // from before a change), to see the check fail there.
    let root = std::env::var_os("LIGHTPROBE_LAYERING_ROOT")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")));
    let mut files = Vec::new();
    sources(&root, &root.join("src"), &mut files);
    assert!(
        files.iter().filter(|(f, _)| owner(f).is_some()).count() > 20,
        "the library's sources were not found under {}",
        root.display()
    );
    match check(&files, LAYERS, SAME_FLOOR) {
        Ok(edges) => {
            // The graph, for the record (`cargo test -- --nocapture`).
            for (from, to) in &edges {
                let to: Vec<&str> = to.keys().map(String::as_str).collect();
                println!("{from} -> {{{}}}", to.join(", "));
            }
        }
        Err(problems) => panic!(
            "{} breach(es) of the house's layering:\n{}",
            problems.len(),
            problems.join("\n")
        ),
    }
}

fn file(path: &str, text: &str) -> (String, String) {
    (path.to_string(), text.to_string())
}

const TOY_LAYERS: &[&[&str]] = &[&["ground", "beside"], &["middle"], &["top"]];

#[test]
fn an_upward_reference_fails_with_its_file_and_line() {
    let files = [
        file("src/ground/mod.rs", "//! Nothing.\npub fn f() {}\n"),
        file(
            "src/middle/mod.rs",
            "use crate::ground::f;\n\nfn g() {\n    crate::top::h();\n}\n",
        ),
        file(
            "src/top.rs",
            "use crate::{middle, ground::f};\npub fn h() {}\n",
        ),
    ];
    let problems = check(&files, TOY_LAYERS, &[]).unwrap_err();
    assert_eq!(problems.len(), 2, "{problems:#?}");
    assert!(
        problems[0].starts_with("src/middle/mod.rs:4: `middle` (floor 1) refers to `top` (floor 2"),
        "{problems:#?}"
    );
    assert!(problems[1].starts_with("a cycle between top-level modules: middle -> top -> middle"));
    assert!(problems[1].contains("src/middle/mod.rs:4: middle -> top"));
    assert!(problems[1].contains("src/top.rs:1: top -> middle"));
}

#[test]
fn a_cycle_fails_even_where_the_table_allows_both_edges() {
    let files = [
        file("src/ground/a.rs", "pub(crate) use crate::beside::b;\n"),
        file("src/beside.rs", "\n\nuse crate::{\n    ground::a,\n};\n"),
    ];
    let both = [("ground", "beside"), ("beside", "ground")];
    let problems = check(&files, TOY_LAYERS, &both).unwrap_err();
    assert_eq!(problems.len(), 1, "{problems:#?}");
    assert!(
        problems[0].contains("beside -> ground -> beside"),
        "{problems:#?}"
    );
    assert!(problems[0].contains("src/beside.rs:4: beside -> ground"));
    assert!(problems[0].contains("src/ground/a.rs:1: ground -> beside"));
    // One way only, and listed: fine.
    let one = [file("src/ground/a.rs", "use crate::beside::b;\n")];
    let edges = check(&one, TOY_LAYERS, &both[..1]).unwrap();
    assert!(edges["ground"].contains_key("beside"));
    // Not listed: a breach on the same floor.
    let problems = check(&one, TOY_LAYERS, &[]).unwrap_err();
    assert!(problems[0].contains("on its own floor"), "{problems:#?}");
}

#[test]
fn comments_strings_and_unplaced_modules() {
    let files = [
        file(
            "src/ground/mod.rs",
            concat!(
                "//! See `crate::top` (a doc comment).\n",
                "/* crate::top /* nested */ crate::top */\n",
                "const S: &str = \"crate::top\";\n",
                "const R: &str = r#\"crate::top \"quoted\"\"#;\n",
                "const C: char = '\"';\n",
                "fn f<'a>(x: &'a str) -> &'a str { x } // crate::top\n",
            ),
        ),
        file("src/bin/tool.rs", "use crate::top;\n"),
        file("src/lib.rs", "pub mod top;\n"),
    ];
    let edges = check(&files, TOY_LAYERS, &[]).unwrap();
    assert!(edges["ground"].is_empty(), "{edges:?}");
    // A reference to, and a module of, a name the table lacks.
    let files = [file(
        "src/attic/mod.rs",
        "use crate::ground;\nuse crate::cellar::x;\n",
    )];
    let problems = check(&files, TOY_LAYERS, &[]).unwrap_err();
    assert_eq!(problems.len(), 2, "{problems:#?}");
    assert!(problems[0].starts_with("src/attic/mod.rs:2: `attic` refers to `cellar`"));
    assert!(problems[1].contains("`attic` is not in the layer table"));
}
