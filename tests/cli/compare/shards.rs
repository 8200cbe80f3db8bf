//! `compare study --shard K/N` and `compare study merge` (issue 27): 1, 2
//! and 3 shards merged are the study one run writes, but for the timing
//! fields; the study hash is SHA-256 of what the docs say; merges of
//! shards that do not belong together are refused naming the problem;
//! shards of different machines merge with a warning; and the recipes of
//! docs/compare.md parse (YAML) or pass `bash -n`.

use super::{constant, small_probe};
use crate::common::{assert_one_line_error, assert_usage_error, compare, in_repo, s, stderr};
use serde_json::Value;
use sha2::{Digest, Sha256};
use std::path::{Path, PathBuf};

/// The fields that hold times or say where and how a run ran: they differ
/// between any two runs of one study. Rows: `seconds`, `seconds_runs`,
/// `speedup`; the study: `runs` (command lines and machines).
const ROW_TIMING: [&str; 3] = ["seconds", "seconds_runs", "speedup"];
const STUDY_TIMING: [&str; 1] = ["runs"];
/// report.csv's timing columns.
const CSV_TIMING: [&str; 2] = ["seconds", "speedup"];

fn read_json(path: &Path) -> Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

fn without_timing(mut report: Value) -> Value {
    for row in report["rows"].as_array_mut().unwrap() {
        for key in ROW_TIMING {
            assert!(row.as_object_mut().unwrap().remove(key).is_some(), "{key}");
        }
    }
    for key in STUDY_TIMING {
        assert!(report["study"]
            .as_object_mut()
            .unwrap()
            .remove(key)
            .is_some());
    }
    report
}

fn csv_without_timing(text: &str) -> Vec<Vec<String>> {
    let lines: Vec<Vec<String>> = text
        .lines()
        .map(|l| l.split(',').map(String::from).collect())
        .collect();
    let keep: Vec<usize> = (0..lines[0].len())
        .filter(|&i| !CSV_TIMING.contains(&lines[0][i].as_str()))
        .collect();
    assert_eq!(keep.len(), lines[0].len() - CSV_TIMING.len());
    lines
        .iter()
        .map(|l| keep.iter().map(|&i| l[i].clone()).collect())
        .collect()
}

/// Two probes (different stems, different contents): a smooth probe with
/// a sun and a constant map.
fn probes(dir: &Path) -> Vec<PathBuf> {
    vec![small_probe(dir), constant(dir, "flat.exr", 8, 2.0)]
}

fn study_args<'a>(probes: &'a [PathBuf], out: &'a Path, extra: &[&'a str]) -> Vec<&'a str> {
    let mut args = vec!["study"];
    args.extend(probes.iter().map(|p| s(p)));
    args.extend([
        "-o",
        s(out),
        "--size",
        "8",
        "--shininess",
        "1,10,80",
        "--repeat",
        "1",
        "--quiet",
    ]);
    args.extend(extra);
    args
}

fn run_ok(args: &[&str]) {
    let run = compare(args);
    assert!(run.status.success(), "{args:?}: {}", stderr(&run));
}

/// Runs `count` shards of the study into `dir/shards_<count>/<k>`.
fn shards(dir: &Path, probes: &[PathBuf], count: usize) -> Vec<PathBuf> {
    (1..=count)
        .map(|k| {
            let out = dir.join(format!("shards_{count}/{k}"));
            let shard = format!("{k}/{count}");
            // Shard 1 on one thread: --threads is not part of the study.
            let threads = if k == 1 { "1" } else { "2" };
            run_ok(&study_args(
                probes,
                &out,
                &["--shard", &shard, "--threads", threads],
            ));
            out
        })
        .collect()
}

fn merge(dirs: &[PathBuf], out: &Path) -> std::process::Output {
    let mut args = vec!["study", "merge"];
    args.extend(dirs.iter().map(|d| s(d)));
    args.extend(["-o", s(out), "--quiet"]);
    compare(&args)
}

#[test]
fn one_two_and_three_shards_merge_into_the_study_of_one_run() {
    let tmp = crate::common::tempdir();
    let dir = tmp.path();
    let probes = probes(dir);
    let whole = dir.join("whole");
    run_ok(&study_args(&probes, &whole, &[]));
    let one = read_json(&whole.join("report.json"));
    assert_eq!(one["rows"].as_array().unwrap().len(), 2 * 3 * 3);
    let mut hashes = Vec::new();
    let mut covered_by_two = Vec::new();
    for count in [1, 2, 3] {
        let parts = shards(dir, &probes, count);
        // Each shard ran some cases, the cases of all of them are all the
        // study's once: 2 probes x 3 shininess values.
        let mut cases = Vec::new();
        for part in &parts {
            let report = read_json(&part.join("report.json"));
            assert_eq!(report["study"]["shard"]["count"], count);
            hashes.push(report["study"]["hash"].as_str().unwrap().to_string());
            let mine = report["study"]["cases"].as_array().unwrap().clone();
            assert_eq!(report["rows"].as_array().unwrap().len(), 3 * mine.len());
            assert!(!mine.is_empty(), "6 cases, {count} shards: none is idle");
            cases.extend(mine);
            // A shard draws no page: the merge does.
            assert!(!part.join("report.html").exists());
        }
        assert_eq!(cases.len(), 6);
        if count == 2 {
            covered_by_two = cases.clone();
        }
        let merged = dir.join(format!("merged_{count}"));
        let run = merge(&parts, &merged);
        assert!(run.status.success(), "{}", stderr(&run));
        // Shard 1 ran on one thread, the others on two: "different
        // machines" when there are several.
        assert_eq!(
            stderr(&run).contains("different machines"),
            count > 1,
            "{}",
            stderr(&run)
        );
        let report = read_json(&merged.join("report.json"));
        assert_eq!(report["study"]["runs"].as_array().unwrap().len(), count);
        let mut report = report;
        // The warning is the merge's own, about the times.
        report.as_object_mut().unwrap().remove("warnings");
        assert_eq!(
            without_timing(report),
            without_timing(one.clone()),
            "{count} shards"
        );
        let csv = |d: &Path| std::fs::read_to_string(d.join("report.csv")).unwrap();
        assert_eq!(
            csv_without_timing(&csv(&merged)),
            csv_without_timing(&csv(&whole))
        );
        // The images are the one run's, byte for byte.
        for name in [
            "contact_sheet_probe.png",
            "contact_sheet_flat.png",
            "errors/probe_sh_s80.png",
            "errors/flat_mipmap_s1.png",
        ] {
            assert_eq!(
                std::fs::read(merged.join(name)).unwrap(),
                std::fs::read(whole.join(name)).unwrap(),
                "{name}, {count} shards"
            );
        }
        for name in ["report.md", "report.html", "plots/probe_error.svg"] {
            assert!(merged.join(name).is_file(), "{name}");
        }
    }
    // One study, one hash, whatever the threads and the shard.
    assert!(hashes.iter().all(|h| *h == hashes[0]));
    assert_eq!(hashes.len(), 1 + 2 + 3);
    assert_eq!(
        hashes[0],
        study_hash(&probes, &["mipmap", "sh", "accurate"], "1,10,80", "8", 1)
    );
    assert_eq!(covered_by_two.len(), 6);
}

/// The study hash as docs/compare.md and shard.rs state it.
fn study_hash(
    probes: &[PathBuf],
    methods: &[&str],
    parameters: &str,
    size: &str,
    repeat: usize,
) -> String {
    let mut text = format!(
        "lightprobe compare study\ntool_version {}\nmethods {}\nlobe phong\nparameters {parameters}\n\
         size {size}\nsh_bands 35\nrepeat {repeat}\n",
        env!("CARGO_PKG_VERSION"),
        methods.join(",")
    )
    .into_bytes();
    for p in probes {
        let bytes = std::fs::read(p).unwrap();
        text.extend(format!("probe {}\n{}\n", p.display(), bytes.len()).into_bytes());
        text.extend(bytes);
        text.push(b'\n');
    }
    Sha256::digest(&text)
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect()
}

#[test]
fn merges_that_are_not_one_study_are_refused_naming_the_problem() {
    let tmp = crate::common::tempdir();
    let dir = tmp.path();
    let probes = probes(dir);
    let parts = shards(dir, &probes, 3);
    let out = dir.join("merged");
    // A missing shard, named.
    let run = merge(&[parts[0].clone(), parts[2].clone()], &out);
    assert_one_line_error(&run, 1, "shard 2/3 is missing");
    // One given twice.
    let run = merge(
        &[parts[0].clone(), parts[1].clone(), parts[0].clone()],
        &out,
    );
    assert_one_line_error(&run, 1, "shard 1/3 again");
    // A shard of another study: other shininess values.
    let other = dir.join("other");
    let mut args = study_args(&probes, &other, &["--shard", "2/3"]);
    let at = args.iter().position(|a| *a == "1,10,80").unwrap();
    args[at] = "1,10,81";
    run_ok(&args);
    let run = merge(&[parts[0].clone(), other.clone(), parts[2].clone()], &out);
    assert_one_line_error(&run, 1, "a shard of another study");
    assert!(stderr(&run).contains(s(&other)), "{}", stderr(&run));
    // Another shard count.
    let two = shards(dir, &probes, 2);
    let run = merge(&[parts[0].clone(), two[1].clone(), parts[2].clone()], &out);
    assert_one_line_error(&run, 1, "shard 2/2, but");
    // A whole study is not a shard.
    let whole = dir.join("whole");
    run_ok(&study_args(&probes, &whole, &[]));
    let run = merge(std::slice::from_ref(&whole), &out);
    assert_one_line_error(&run, 1, "not a partial report");
    // A folder without a report.
    let run = merge(&[dir.join("nothing")], &out);
    assert_one_line_error(&run, 1, "report.json");
    assert!(!out.exists());
    // Writing over a shard's report is a usage error.
    let run = merge(&parts, &parts[0]);
    assert_usage_error(&run, "is also an input");
    // --shard out of range is a usage error.
    for bad in ["0/3", "4/3", "1/0", "2", "a/b"] {
        let run = compare(&study_args(&probes, &out, &["--shard", bad]));
        assert_usage_error(&run, "is not a shard K/N");
    }
}

#[test]
fn shards_of_different_machines_merge_with_a_warning() {
    let tmp = crate::common::tempdir();
    let dir = tmp.path();
    let probes = vec![small_probe(dir)];
    let parts: Vec<PathBuf> = (1..=2)
        .map(|k| {
            let out = dir.join(format!("s{k}"));
            let shard = format!("{k}/2");
            run_ok(&study_args(
                &probes,
                &out,
                &["--shard", &shard, "--threads", "2"],
            ));
            out
        })
        .collect();
    let out = dir.join("same");
    let run = merge(&parts, &out);
    assert!(
        run.status.success() && stderr(&run).is_empty(),
        "{}",
        stderr(&run)
    );
    // Shard 2 as if it ran elsewhere.
    let path = parts[1].join("report.json");
    let mut report = read_json(&path);
    report["study"]["runs"][0]["machine"]["host"] = "node7".into();
    std::fs::write(&path, report.to_string()).unwrap();
    let out = dir.join("elsewhere");
    let run = merge(&parts, &out);
    assert!(run.status.success(), "{}", stderr(&run));
    assert!(
        stderr(&run).contains("different machines") && stderr(&run).contains("host node7"),
        "{}",
        stderr(&run)
    );
    let merged = read_json(&out.join("report.json"));
    assert!(merged["warnings"][0]
        .as_str()
        .unwrap()
        .contains("speed-ups within a case"));
}

/// The fenced blocks of `lang` in `text`.
fn blocks<'a>(text: &'a str, lang: &str) -> Vec<&'a str> {
    let fence = format!("```{lang}\n");
    text.match_indices(&fence)
        .map(|(i, _)| {
            let body = &text[i + fence.len()..];
            &body[..body.find("```").unwrap()]
        })
        .collect()
}

#[test]
fn the_recipes_of_the_docs_parse() {
    use yaml_rust2::YamlLoader;
    let docs = std::fs::read_to_string(in_repo("docs/compare.md")).unwrap();
    let section = &docs[docs.find("## Studies beyond one machine").unwrap()..];
    let section = &section[..section[3..].find("\n## ").map_or(section.len(), |e| e + 3)];
    let yaml = blocks(section, "yaml");
    assert_eq!(yaml.len(), 2, "the Kubernetes Job and the GitHub workflow");
    let job = &YamlLoader::load_from_str(yaml[0]).expect("the manifest is YAML")[0];
    assert_eq!(job["kind"].as_str(), Some("Job"));
    assert_eq!(job["apiVersion"].as_str(), Some("batch/v1"));
    let spec = &job["spec"];
    assert_eq!(spec["completionMode"].as_str(), Some("Indexed"));
    let n = spec["completions"].as_i64().unwrap();
    let container = &spec["template"]["spec"]["containers"][0];
    let command = container["args"][0].as_str().unwrap();
    // 0-based index, 1-based shard of `completions`.
    assert!(
        command.contains("K=$((JOB_COMPLETION_INDEX + 1))"),
        "{command}"
    );
    assert!(
        command.contains(&format!("--shard \"$K/{n}\"")),
        "{command}"
    );
    assert_eq!(
        spec["template"]["spec"]["restartPolicy"].as_str(),
        Some("Never")
    );
    // The folded command is one line for the shell.
    let sh = tempfile_with(command);
    bash_n(&sh);

    let workflow = &YamlLoader::load_from_str(yaml[1]).expect("the workflow is YAML")[0];
    let matrix: Vec<i64> = workflow["jobs"]["shard"]["strategy"]["matrix"]["shard"]
        .as_vec()
        .unwrap()
        .iter()
        .map(|v| v.as_i64().unwrap())
        .collect();
    assert_eq!(matrix, [1, 2, 3, 4]);
    assert_eq!(workflow["jobs"]["merge"]["needs"].as_str(), Some("shard"));
    let steps = workflow["jobs"]["merge"]["steps"].as_vec().unwrap();
    assert!(steps
        .iter()
        .any(|s| s["run"].as_str() == Some("compare study merge shards/* -o study")));

    let scripts = blocks(section, "bash");
    assert_eq!(scripts.len(), 4, "Slurm's two, kubectl's, GNU parallel's");
    assert!(scripts[0].contains("#SBATCH --array=1-8") && scripts[0].contains("N=8"));
    assert!(scripts[0].contains("--shard \"$SLURM_ARRAY_TASK_ID/$N\""));
    assert!(scripts[1].contains("compare study merge"));
    assert!(scripts[3].contains("compare study merge shards/* -o study"));
    for script in scripts {
        bash_n(&tempfile_with(script));
    }
    // prefilter's many-probes lines.
    let prefilter = std::fs::read_to_string(in_repo("docs/prefilter.md")).unwrap();
    let section = &prefilter[prefilter.find("## Many probes").unwrap()..];
    let lines = blocks(section, "bash");
    assert!(lines[0].contains("parallel -j") && lines[0].contains("xargs -0 -P"));
    bash_n(&tempfile_with(lines[0]));
}

fn tempfile_with(text: &str) -> tempfile::NamedTempFile {
    use std::io::Write;
    let mut file = tempfile::NamedTempFile::new().unwrap();
    file.write_all(text.as_bytes()).unwrap();
    file
}

fn bash_n(file: &tempfile::NamedTempFile) {
    let run = std::process::Command::new("bash")
        .arg("-n")
        .arg(file.path())
        .output()
        .unwrap();
    assert!(
        run.status.success(),
        "bash -n: {}\n{}",
        String::from_utf8_lossy(&run.stderr),
        std::fs::read_to_string(file.path()).unwrap()
    );
}
