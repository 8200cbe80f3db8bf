//! Every tool's `--generate` output (issue 22): the man page renders and
//! names every long flag its `--help` lists, subcommands included; the
//! completion scripts name the tool and its flags; `--generate` needs none
//! of the tool's required arguments; `--version` names the crate version.

use std::process::{Command, Stdio};

use crate::common::{in_repo, run, COMPARE, MERGE, PREFILTER, RENDER, SIMULATE};

/// Each tool and its subcommands.
const TOOLS: [(&str, &str, &[&str]); 5] = [
    ("prefilter", PREFILTER, &[]),
    ("compare", COMPARE, &["study"]),
    ("render", RENDER, &[]),
    ("capture-merge", MERGE, &["calibrate"]),
    ("capture-simulate", SIMULATE, &[]),
];

/// stdout of a run that must succeed.
fn stdout_ok(exe: &str, args: &[&str]) -> String {
    let out = run(exe, args);
    assert!(
        out.status.success(),
        "{exe} {args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout).expect("UTF-8")
}

/// The long flags `--help` lists, one per option line (`  -q, --quiet`,
/// `      --size <N>`), not the ones its descriptions mention.
fn listed_flags(help: &str) -> Vec<String> {
    let mut flags = Vec::new();
    for line in help.lines() {
        let line = line.trim_start();
        let line = match line.as_bytes() {
            [b'-', c, b',', b' ', ..] if *c != b'-' => &line[4..],
            _ => line,
        };
        if let Some(rest) = line.strip_prefix("--") {
            let name: String = rest
                .chars()
                .take_while(|c| c.is_ascii_alphanumeric() || *c == '-')
                .collect();
            if !name.is_empty() {
                flags.push(format!("--{name}"));
            }
        }
    }
    flags
}

/// A man page as text: groff's output, or `man -l`'s, on one long line per
/// paragraph (no wrapping, no hyphenation, so that no flag is split), with
/// the typographic hyphens and minus signs made `-` and the bold and
/// underline escapes removed. `None` (with a line saying why) when neither
/// tool is on the machine.
fn rendered(page: &str) -> Option<String> {
    let groff = Command::new("groff")
        .args(["-man", "-Tutf8", "-rLL=2000n", "-rHY=0", "-P-cbou"])
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn();
    let out = match groff {
        Ok(mut child) => {
            use std::io::Write;
            child
                .stdin
                .take()
                .unwrap()
                .write_all(page.as_bytes())
                .unwrap();
            child.wait_with_output().unwrap()
        }
        Err(_) => {
            let dir = tempfile::tempdir().unwrap();
            let file = dir.path().join("page.1");
            std::fs::write(&file, page).unwrap();
            match Command::new("man")
                .arg("-l")
                .arg(&file)
                .env("MANWIDTH", "2000")
                .env("MANPAGER", "cat")
                .env("GROFF_NO_SGR", "1")
                .output()
            {
                Ok(out) => out,
                Err(_) => {
                    println!("skipped: neither groff nor man is installed to render the page");
                    return None;
                }
            }
        }
    };
    assert!(
        out.status.success(),
        "the page does not render: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8_lossy(&out.stdout);
    let mut plain = String::new();
    let mut chars = text.chars().peekable();
    while let Some(c) = chars.next() {
        match c {
            // Overstrike: `x\bx` bold, `_\bx` underline.
            '\u{8}' => {
                plain.pop();
            }
            '\u{1b}' => {
                // An SGR sequence, `ESC [ ... m`.
                for d in chars.by_ref() {
                    if d == 'm' {
                        break;
                    }
                }
            }
            '\u{2010}' | '\u{2011}' | '\u{2212}' => plain.push('-'),
            c => plain.push(c),
        }
    }
    Some(plain)
}

/// The flags of `flags` the rendered page does not name.
fn missing<'a>(page: &str, flags: &'a [String]) -> Vec<&'a str> {
    flags
        .iter()
        .map(String::as_str)
        .filter(|f| !page.contains(f))
        .collect()
}

#[test]
fn man_pages_name_every_flag_of_help_subcommands_included() {
    for (tool, exe, subcommands) in TOOLS {
        // No INPUT, no -o: --generate needs none of the required arguments.
        let page = stdout_ok(exe, &["--generate", "man"]);
        let headers = page.lines().filter(|l| l.starts_with(".TH ")).count();
        assert_eq!(headers, 1 + subcommands.len(), "{tool}: one page each");
        assert!(
            !page.contains("commit"),
            "{tool}: the page keeps the crate version"
        );
        let Some(text) = rendered(&page) else {
            return;
        };
        let mut helps = vec![(tool.to_string(), stdout_ok(exe, &["--help"]))];
        for sub in subcommands {
            helps.push((format!("{tool} {sub}"), stdout_ok(exe, &[sub, "--help"])));
        }
        for (command, help) in helps {
            let flags = listed_flags(&help);
            assert!(flags.len() >= 3, "{command}: {flags:?}");
            assert!(flags.iter().any(|f| f == "--help"), "{command}: {flags:?}");
            let lost = missing(&text, &flags);
            assert!(lost.is_empty(), "{command}: the man page lacks {lost:?}");
            // Each subcommand's page shows how it is called.
            assert!(text.contains(&command), "{command}: not in its page");
        }
    }
}

#[test]
fn the_flag_check_finds_a_flag_the_page_lacks() {
    // The check above is only worth something if a page without a flag
    // fails it: drop --threads from prefilter's page and look again.
    let exe = env!("CARGO_BIN_EXE_prefilter");
    let page = stdout_ok(exe, &["--generate", "man"]);
    let flags = listed_flags(&stdout_ok(exe, &["--help"]));
    assert!(flags.iter().any(|f| f == "--threads"), "{flags:?}");
    let without: String = page
        .lines()
        .filter(|l| !l.contains("threads"))
        .map(|l| format!("{l}\n"))
        .collect();
    let Some(text) = rendered(&without) else {
        return;
    };
    assert_eq!(missing(&text, &flags), ["--threads"]);
}

#[test]
fn completions_name_the_tool_and_its_flags() {
    for (tool, exe, _) in TOOLS {
        let flags = listed_flags(&stdout_ok(exe, &["--help"]));
        for shell in ["bash", "zsh", "fish"] {
            let script = stdout_ok(exe, &["--generate", &format!("complete-{shell}")]);
            assert!(script.contains(tool), "{tool} {shell}: no tool name");
            // Fish spells a long flag `-l size`, the others `--size`.
            let named = |flag: &str| match shell {
                "fish" => script.contains(&format!("-l {}", &flag[2..])),
                _ => script.contains(flag),
            };
            let lost: Vec<&String> = flags.iter().filter(|f| !named(f)).collect();
            assert!(lost.is_empty(), "{tool} {shell}: lacks {lost:?}");
        }
    }
}

#[test]
fn generate_refuses_other_arguments_and_unknown_targets() {
    let exe = env!("CARGO_BIN_EXE_prefilter");
    let probe = in_repo("samples/venice_sunset_1k.hdr");
    let with_input = run(exe, &["--generate", "man", probe.to_str().unwrap()]);
    assert_eq!(with_input.status.code(), Some(2));
    let unknown = run(exe, &["--generate", "complete-powershell-7"]);
    assert_eq!(unknown.status.code(), Some(2));
    let err = String::from_utf8_lossy(&unknown.stderr);
    assert!(
        err.starts_with("error: ") && err.lines().count() == 1,
        "{err}"
    );
}

#[test]
fn version_names_the_tool_and_the_crate_version() {
    for (tool, exe, _) in TOOLS {
        let line = stdout_ok(exe, &["--version"]);
        assert!(
            line.starts_with(&format!("{tool} {}", env!("CARGO_PKG_VERSION"))),
            "{line}"
        );
        assert_eq!(line.lines().count(), 1, "{line}");
    }
}

#[test]
fn each_page_says_what_its_own_tool_does() {
    // The NAME line is the tool's own summary (its `--help`'s first line),
    // not the crate's description shared by all five.
    for (name, exe, _) in TOOLS {
        let page = stdout_ok(exe, &["--generate", "man"]);
        let help = stdout_ok(exe, &["--help"]);
        let summary = help.lines().next().unwrap().trim_end_matches('.');
        let lines: Vec<&str> = page.lines().collect();
        let at = lines
            .iter()
            .position(|l| *l == ".SH NAME")
            .expect(".SH NAME");
        let line = lines[at + 1].replace("\\-", "-");
        assert_eq!(line, format!("{name} - {summary}"), "{name}");
        assert!(
            !line.contains(env!("CARGO_PKG_DESCRIPTION")),
            "{name}: the crate's description, not the tool's: {line}"
        );
    }
}
