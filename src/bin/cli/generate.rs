//! What every tool's command line has besides its own flags: `--version`
//! with the commit the tool was built from, and `--generate`, which prints
//! the tool's man page or a shell completion script rendered from the same
//! clap definitions as `--help` (as ripgrep does).
//!
//! The man page is the tool's page followed by one page per subcommand
//! (`capture-merge-calibrate`, `compare-study`), each with its own `.TH`
//! header, in one stream: `TOOL --generate man > TOOL.1` installs them
//! together and `man -l TOOL.1` shows them one after the other.

use clap::builder::PossibleValuesParser;
use clap::parser::ValueSource;
use clap::{Arg, ArgMatches, Command, CommandFactory, FromArgMatches};
use std::io::Write;

/// `0.1.0 (commit abc1234)`, or the crate version alone when the build
/// had no git repository (`build.rs`). Shown by `--version` only: no
/// written file carries the commit.
pub const VERSION: &str = env!("LIGHTPROBE_VERSION");

/// The id of `--generate`.
const GENERATE: &str = "generate";

/// What `--generate` prints.
const WHAT: [&str; 4] = ["man", "complete-bash", "complete-zsh", "complete-fish"];

/// The tool's name, as its binary is called (the crate's name otherwise
/// names every tool).
const NAME: &str = env!("CARGO_BIN_NAME");

/// The tool's command: its clap definition with its name, the version
/// line and `--generate`.
pub fn command<A: CommandFactory>() -> Command {
    A::command().name(NAME).version(VERSION).arg(
        Arg::new(GENERATE)
            .long(GENERATE)
            .value_name("WHAT")
            .value_parser(PossibleValuesParser::new(WHAT))
            // Alone on the line: the tool's required arguments are not
            // asked for.
            .exclusive(true)
            .help("Print the man page or a shell completion script on stdout, and exit"),
    )
}

/// The command line's matches; `--generate` prints what it asks for and
/// ends the process, and a usage error is one line, exit 2
/// ([`super::exit_usage`]).
fn matches<A: CommandFactory>() -> ArgMatches {
    let mut cmd = command::<A>();
    let asks = std::env::args_os().skip(1).any(|a| {
        a.to_str()
            .is_some_and(|a| a.split('=').next() == Some("--generate"))
    });
    if asks {
        // `exclusive` waives the required arguments but not a required
        // group (render's --maps or --irradiance): parse with neither
        // required, then render the page from the command as it is.
        let matches = relaxed(cmd.clone())
            .try_get_matches_from(std::env::args_os())
            .unwrap_or_else(|e| super::exit_usage(e));
        if let Some(what) = matches.get_one::<String>(GENERATE) {
            let code = match generate(cmd, what) {
                Ok(()) => 0,
                Err(e) => {
                    // A closed pipe (`| head`) is no error of the tool's.
                    if e.kind() != std::io::ErrorKind::BrokenPipe {
                        eprintln!("error: cannot write to stdout: {e}");
                    }
                    i32::from(super::EXIT_ERROR)
                }
            };
            std::process::exit(code);
        }
    }
    cmd.try_get_matches_from_mut(std::env::args_os())
        .unwrap_or_else(|e| super::exit_usage(e))
}

/// `cmd` with no argument and no group required.
fn relaxed(cmd: Command) -> Command {
    let groups: Vec<clap::Id> = cmd.get_groups().map(|g| g.get_id().clone()).collect();
    let mut cmd = cmd.mut_args(|a| a.required(false));
    for id in groups {
        cmd = cmd.mut_group(id, |g| g.required(false));
    }
    cmd
}

/// The tool's arguments, parsed from [`matches`], and whether a flag (by
/// clap id, `gloss_scale`) was typed on the command line, the
/// subcommand's included: a default is not typed.
pub fn parse<A: CommandFactory + FromArgMatches>() -> (A, impl Fn(&str) -> bool) {
    let mut matches = matches::<A>();
    let mut typed = Vec::new();
    let mut level = Some(&matches);
    while let Some(m) = level {
        typed.extend(
            m.ids()
                .filter(|id| m.value_source(id.as_str()) == Some(ValueSource::CommandLine))
                .map(|id| id.to_string()),
        );
        level = m.subcommand().map(|(_, sub)| sub);
    }
    let args = A::from_arg_matches_mut(&mut matches)
        .unwrap_or_else(|e| super::exit_usage(e.format(&mut command::<A>())));
    // LIGHTPROBE_SIMD is part of how the tool was asked to run: a level
    // this CPU lacks, or an unknown name, is a usage error before any work.
    if let Err(e) = lightprobe::simd::from_env() {
        eprintln!("error: {e}");
        std::process::exit(super::exit::EXIT_USAGE);
    }
    (args, move |id: &str| typed.iter().any(|t| t == id))
}

/// Writes the man pages or the completion script `what` of `cmd`.
fn generate(mut cmd: Command, what: &str) -> std::io::Result<()> {
    let mut out = std::io::stdout().lock();
    let name = cmd.get_name().to_string();
    let shell = match what {
        "complete-bash" => clap_complete::Shell::Bash,
        "complete-zsh" => clap_complete::Shell::Zsh,
        "complete-fish" => clap_complete::Shell::Fish,
        _ => {
            // The page is a file one installs: it keeps the crate version,
            // as every written file does; the commit is for --version.
            cmd = cmd.version(env!("CARGO_PKG_VERSION"));
            // Built, so that the subcommands have their full names and
            // their own --help.
            cmd.build();
            clap_mangen::Man::new(cmd.clone()).render(&mut out)?;
            for sub in cmd.get_subcommands().filter(|s| s.get_name() != "help") {
                clap_mangen::Man::new(sub.clone()).render(&mut out)?;
            }
            return out.flush();
        }
    };
    clap_complete::generate(shell, &mut cmd, name, &mut out);
    out.flush()
}
