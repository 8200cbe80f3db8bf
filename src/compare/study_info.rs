//! What a study's `report.json` (version 2) records besides its rows: the
//! study itself (probes, methods, lobe parameters, the flags that change
//! results and their hash), the shard a partial report is, and each run
//! that made it (command line and machine).
//!
//! ```json
//! {"version": 2, "rows": [...], "unmatched": [],
//!  "study": {"tool_version": "0.1.0", "hash": "<sha-256 hex>",
//!            "probes": ["a.hdr"], "methods": ["mipmap", "sh", "accurate"],
//!            "lobe": "phong", "parameters": [1, 10, 80],
//!            "size": 64, "sh_bands": 35, "repeat": 3,
//!            "shard": {"index": 2, "count": 3},
//!            "cases": [{"probe": 0, "parameter": 2}],
//!            "runs": [{"shard": {"index": 2, "count": 3}, "command": "...",
//!                      "machine": {"os": "linux", "arch": "x86_64",
//!                                  "cpu": "...", "logical_cpus": 2,
//!                                  "threads": 2, "host": "node7"}}]}}
//! ```
//!
//! Rules:
//! - A version 2 row adds `seconds_runs`: every timed run's seconds in the
//!   order they ran (`seconds` is their median). Version 1 reports (no
//!   `study`, no `seconds_runs`) still read: their plots have no whiskers
//!   and their header says what it cannot know.
//! - `shard` and `cases` are present only in a partial report (`--shard
//!   K/N`): `cases` lists the (probe, parameter) cases it ran, indices into
//!   `probes` and `parameters`, and its rows are those cases' rows in that
//!   order, `methods.len()` rows per case. A whole study (one run, or a
//!   merge) has neither, and lists every case's rows probe by probe,
//!   parameter by parameter, method by method.
//! - `runs` has one entry per run that measured rows: one for a study run
//!   at once, one per shard (in shard order) for a merge. Its command and
//!   machine, and every row's `seconds`, `seconds_runs` and `speedup`, are
//!   the timing fields: everything else is the same whichever way the
//!   study was split.

use serde::{Deserialize, Serialize};

/// Version of a study's `report.json` (version 1 had neither `study` nor
/// `seconds_runs`). Reports of two maps or two folders stay version 1
/// ([`super::REPORT_VERSION`]): nothing in them changed.
pub const STUDY_REPORT_VERSION: u32 = 2;

/// The study a report belongs to.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct StudyInfo {
    /// The crate version that ran it.
    pub tool_version: String,
    /// SHA-256 (hex) of every input's bytes and every flag that changes
    /// results (see `pipeline::study_hash`); shards of one study share it.
    pub hash: String,
    /// The probes as given on the command line.
    pub probes: Vec<String>,
    /// The methods compared with accurate, in order.
    pub methods: Vec<String>,
    /// `"phong"` or `"ggx"`.
    pub lobe: String,
    /// Shininess (Phong) or roughness (GGX) values, in order.
    pub parameters: Vec<f64>,
    /// `--size`, or `None` for each lobe's default grid.
    pub size: Option<usize>,
    /// `--sh-bands`.
    pub sh_bands: usize,
    /// `--repeat`.
    pub repeat: usize,
    /// The shard of a partial report.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub shard: Option<Shard>,
    /// The cases of a partial report, in the order of its rows.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub cases: Vec<Case>,
    /// The runs that measured the rows.
    pub runs: Vec<Run>,
}

impl StudyInfo {
    /// Whether the study is of GGX roughness (else of Phong shininess).
    pub fn is_ggx(&self) -> bool {
        self.lobe == "ggx"
    }
}

/// Shard `index` (1-based) of `count`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Shard {
    /// From 1 to `count`.
    pub index: usize,
    /// How many shards the study has.
    pub count: usize,
}

impl std::fmt::Display for Shard {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}/{}", self.index, self.count)
    }
}

/// One (probe, lobe parameter) case: indices into the study's `probes`
/// and `parameters`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Serialize, Deserialize)]
pub struct Case {
    /// Index into `probes`.
    pub probe: usize,
    /// Index into `parameters`.
    pub parameter: usize,
}

/// A run that measured rows.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Run {
    /// The shard it ran, if it was one.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub shard: Option<Shard>,
    /// Its command line.
    pub command: String,
    /// Where it ran.
    pub machine: Machine,
}

/// The machine a run measured its times on.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Machine {
    /// `std::env::consts::OS`.
    pub os: String,
    /// `std::env::consts::ARCH`.
    pub arch: String,
    /// The processor's model name, or `"unknown"`.
    pub cpu: String,
    /// Logical processors the system reports.
    pub logical_cpus: usize,
    /// Worker threads the run used.
    pub threads: usize,
    /// The host name, or `"unknown"`.
    pub host: String,
}

impl std::fmt::Display for Machine {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{} worker threads, {} {} ({}, {} logical CPUs, host {})",
            self.threads, self.os, self.arch, self.cpu, self.logical_cpus, self.host
        )
    }
}
