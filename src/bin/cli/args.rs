//! The flags that mean the same in every tool, flattened into each tool's
//! arguments (`#[command(flatten)]`), with their one set-up.
//!
//! `--quiet` is here only for the tools where it means "no progress bars
//! and no summary": `render --quiet` also drops its notes and `compare
//! --quiet` prints nothing on stdout, so those two keep their own flag and
//! say so in their help. `--json` stays with each tool: each prints a
//! different document, and its help names it.

use std::process::ExitCode;

/// `--threads N`: the size of rayon's global pool.
#[derive(clap::Args, Clone, Copy, Debug)]
pub struct Threads {
    /// Worker threads [default: one per core]. Output bytes do not depend on it.
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u16).range(1..))]
    threads: Option<u16>,
}

impl Threads {
    /// Sets up the global pool with the threads asked for (rayon's
    /// default, one per core, otherwise) and returns how many it has; a
    /// pool that cannot be made is the run's one error line, whose exit
    /// status this returns.
    pub fn install(self) -> Result<usize, ExitCode> {
        if let Some(n) = self.threads {
            rayon::ThreadPoolBuilder::new()
                .num_threads(n.into())
                .build_global()
                .map_err(|e| super::fail(&e))?;
        }
        Ok(rayon::current_num_threads())
    }
}

/// `-q, --quiet`: no progress bars and no summary (warnings and errors
/// still print).
#[derive(clap::Args, Clone, Copy, Debug)]
pub struct Quiet {
    /// No progress bars and no summary lines.
    #[arg(short, long)]
    pub quiet: bool,
}
