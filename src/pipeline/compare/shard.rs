//! A study in shards: which (probe, lobe parameter) cases shard `K` of
//! `N` runs, and the hash that tells whether partial reports belong to one
//! study.
//!
//! - **The split.** Every case runs accurate and all the methods on one
//!   machine, so its errors and speed-ups never mix machines. Each case's
//!   expected time is the accurate method's under auto's cost model
//!   ([`crate::prefilter::accurate_expected_seconds`], times `--repeat`;
//!   the reference dominates a case, mipmap and SH take a fraction of it),
//!   rounded to whole nanoseconds so that every machine compares the same
//!   integers. Cases are taken from the most expensive down (ties: the
//!   earlier case first, probe by probe, parameter by parameter), each
//!   given to the shard with the least expected time so far (ties: the
//!   lower shard): the longest-processing-time rule, within 4/3 of the
//!   best balance. Each shard then runs its cases in study order.
//! - **The study hash** is the SHA-256, in lower-case hex, of this text
//!   and bytes, in order (numbers as Rust's `Display` writes them, `\n`
//!   a line feed):
//!
//!   ```text
//!   lightprobe compare study\n
//!   tool_version <crate version>\n
//!   methods <method>,<method>,...\n
//!   lobe <phong|ggx>\n
//!   parameters <p>,<p>,...\n
//!   size <N|default>\n
//!   sh_bands <B>\n
//!   repeat <K>\n
//!   then per probe, in order: probe <path as given>\n<byte count>\n<the file's bytes>\n
//!   ```
//!
//!   Those are every flag that changes a result; `--shard`, `-o`,
//!   `--threads`, `--quiet`, `--json`, `--csv` and the gates do not, and
//!   are not in it. The probes' paths are (the report names them), so
//!   every shard must be given the same paths.

use super::*;
use crate::compare::{Case, Shard};
use sha2::{Digest, Sha256};

/// The hash of `job`'s study (the module's rules), reading each probe.
pub(super) fn study_hash(job: &StudyJob) -> Result<String, CompareError> {
    let mut hash = Sha256::new();
    let mut line = |text: String| hash.update(text.as_bytes());
    line("lightprobe compare study\n".into());
    line(format!("tool_version {}\n", env!("CARGO_PKG_VERSION")));
    line(format!(
        "methods {}\n",
        job.methods
            .iter()
            .map(|m| m.name())
            .collect::<Vec<_>>()
            .join(",")
    ));
    line(format!("lobe {}\n", lobe_kind(&job.lobes)));
    line(format!(
        "parameters {}\n",
        job.lobes
            .iter()
            .map(|&l| lobe_parameter(l).to_string())
            .collect::<Vec<_>>()
            .join(",")
    ));
    line(format!(
        "size {}\n",
        job.size.map_or("default".into(), |n| n.to_string())
    ));
    line(format!("sh_bands {}\n", job.sh.bands));
    line(format!("repeat {}\n", job.repeat.max(1)));
    for path in &job.inputs {
        let bytes = std::fs::read(path).map_err(|source| IoError::Read {
            path: path.clone(),
            source,
        })?;
        hash.update(format!("probe {}\n{}\n", path.display(), bytes.len()).as_bytes());
        hash.update(&bytes);
        hash.update(b"\n");
    }
    Ok(hash.finalize().iter().map(|b| format!("{b:02x}")).collect())
}

/// `"phong"` or `"ggx"`: the study's lobe (a study has one kind).
pub(super) fn lobe_kind(lobes: &[Lobe]) -> &'static str {
    if lobes.iter().any(|l| matches!(l, Lobe::Ggx { .. })) {
        "ggx"
    } else {
        "phong"
    }
}

/// A lobe's shininess or roughness (0 for irradiance, which a study
/// does not have).
pub(super) fn lobe_parameter(lobe: Lobe) -> f64 {
    match lobe {
        Lobe::Phong { shininess } => shininess,
        Lobe::Ggx { roughness } => roughness,
        Lobe::Irradiance => 0.0,
    }
}

/// The cases of `shard`, in study order, given each case's expected
/// nanoseconds in study order (probe by probe, parameter by parameter,
/// `parameters` per probe).
pub(super) fn shard_cases(costs: &[u64], parameters: usize, shard: Shard) -> Vec<Case> {
    let mut order: Vec<usize> = (0..costs.len()).collect();
    // Most expensive first; the sort is stable, so ties keep study order.
    order.sort_by(|&a, &b| costs[b].cmp(&costs[a]));
    let mut load = vec![0u64; shard.count];
    let mut owner = vec![0usize; costs.len()];
    for case in order {
        let least = (0..shard.count)
            .min_by_key(|&k| (load[k], k))
            .expect("at least one shard");
        load[least] += costs[case];
        owner[case] = least;
    }
    (0..costs.len())
        .filter(|&c| owner[c] == shard.index - 1)
        .map(|c| Case {
            probe: c / parameters.max(1),
            parameter: c % parameters.max(1),
        })
        .collect()
}

/// The expected nanoseconds of every case of `job` on probes `grids`, in
/// study order.
pub(super) fn case_costs(job: &StudyJob, grids: &[Grid]) -> Vec<u64> {
    let mut costs = Vec::new();
    for &input in grids {
        for &lobe in &job.lobes {
            let output = output_grid(job, lobe, input);
            let seconds = crate::prefilter::accurate_expected_seconds(
                input,
                lobe,
                output,
                Options::default().bounds,
            ) * job.repeat.max(1) as f64;
            costs.push((seconds * 1e9).round() as u64);
        }
    }
    costs
}

/// The grid a study filters `lobe` onto from an input on `input`.
pub(super) fn output_grid(job: &StudyJob, lobe: Lobe, input: Grid) -> Grid {
    match job.size {
        Some(n) => Grid::equirect(n),
        None => lobe.default_grid(false, input),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cases(costs: &[u64], parameters: usize, count: usize) -> Vec<Vec<Case>> {
        (1..=count)
            .map(|index| shard_cases(costs, parameters, Shard { index, count }))
            .collect()
    }

    fn case(probe: usize, parameter: usize) -> Case {
        Case { probe, parameter }
    }

    #[test]
    fn the_longest_cases_go_first_to_the_least_loaded_shard() {
        // Costs 5, 1, 4 | 3, 3, 2 (two probes, three parameters), two
        // shards A and B. From the most expensive: 5 -> A (a tie: the
        // lower); 4 -> B; 3 (1,0) -> B (4 < 5); 3 (1,1) -> A (5 < 7);
        // 2 -> B (7 < 8); 1 -> A (8 < 9). A: 5+3+1 = 9, B: 4+3+2 = 9.
        let split = cases(&[5, 1, 4, 3, 3, 2], 3, 2);
        assert_eq!(split[0], vec![case(0, 0), case(0, 1), case(1, 1)]);
        assert_eq!(split[1], vec![case(0, 2), case(1, 0), case(1, 2)]);
    }

    #[test]
    fn every_case_in_exactly_one_shard() {
        let costs: Vec<u64> = (0..17).map(|i| (i * 7919 % 13) as u64).collect();
        for count in 1..6 {
            let mut all: Vec<Case> = cases(&costs, 4, count).concat();
            all.sort();
            let want: Vec<Case> = (0..17).map(|c| case(c / 4, c % 4)).collect();
            assert_eq!(all, want, "{count} shards");
        }
        // More shards than cases: the extra ones are empty.
        assert_eq!(cases(&[1, 1], 2, 3)[2], vec![]);
    }
}
