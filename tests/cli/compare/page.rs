//! `compare study`'s report page (issue 27): its plots' points are the
//! report's numbers, its crossovers those worked out on paper, `compare
//! study plot` re-draws it from a report.json of version 2 or 1, a
//! validator finds nothing to say, and a real browser shows it.
//!
//! The page is read with the small HTML tokenizer below (tags and their
//! attributes, entities decoded; text, comments and `<style>` skipped),
//! written here rather than with the library's writer in mind: it reads
//! the file as Chromium serialises its DOM too.

use super::small_probe;
use crate::common::{compare, s, stderr};
use serde_json::{json, Value};
use std::collections::BTreeMap;
use std::path::Path;
use std::process::Command;

/// One start tag: its name, its attributes and the `id` of the `<svg>`
/// it is in (if any).
#[derive(Clone, Debug, PartialEq)]
pub struct Element {
    pub name: String,
    pub attrs: BTreeMap<String, String>,
    pub svg: Option<String>,
}

impl Element {
    fn attr(&self, key: &str) -> Option<&str> {
        self.attrs.get(key).map(String::as_str)
    }

    fn number(&self, key: &str) -> f64 {
        self.attr(key)
            .unwrap_or_else(|| panic!("no {key}: {self:?}"))
            .parse()
            .unwrap_or_else(|e| panic!("{key}: {e}: {self:?}"))
    }
}

fn decode(text: &str) -> String {
    text.replace("&lt;", "<")
        .replace("&gt;", ">")
        .replace("&quot;", "\"")
        .replace("&#39;", "'")
        .replace("&amp;", "&")
}

/// Every start tag of `html`, in order.
pub fn elements(html: &str) -> Vec<Element> {
    let mut out = Vec::new();
    let mut svg: Option<String> = None;
    let mut rest = html;
    while let Some(start) = rest.find('<') {
        rest = &rest[start..];
        if let Some(after) = rest.strip_prefix("<!--") {
            rest = &after[after.find("-->").map_or(after.len(), |e| e + 3)..];
            continue;
        }
        if rest.starts_with("<!") || rest.starts_with("<?") {
            rest = &rest[rest.find('>').map_or(rest.len(), |e| e + 1)..];
            continue;
        }
        if let Some(after) = rest.strip_prefix("</") {
            let end = after.find('>').expect("a closed end tag");
            if after[..end].trim().eq_ignore_ascii_case("svg") {
                svg = None;
            }
            rest = &after[end + 1..];
            continue;
        }
        // A start tag: name, then attributes up to '>' (quoted values may
        // hold '>').
        let bytes = rest.as_bytes();
        let mut i = 1;
        while i < bytes.len()
            && !bytes[i].is_ascii_whitespace()
            && bytes[i] != b'>'
            && bytes[i] != b'/'
        {
            i += 1;
        }
        let name = rest[1..i].to_ascii_lowercase();
        let mut attrs = BTreeMap::new();
        loop {
            while i < bytes.len() && (bytes[i].is_ascii_whitespace() || bytes[i] == b'/') {
                i += 1;
            }
            if i >= bytes.len() || bytes[i] == b'>' {
                break;
            }
            let k0 = i;
            while i < bytes.len() && !b"=> \t\n/".contains(&bytes[i]) {
                i += 1;
            }
            let key = rest[k0..i].to_ascii_lowercase();
            let mut value = String::new();
            if i < bytes.len() && bytes[i] == b'=' {
                i += 1;
                let quote = bytes[i];
                if quote == b'"' || quote == b'\'' {
                    let end = rest[i + 1..].find(quote as char).expect("a closed quote") + i + 1;
                    value = decode(&rest[i + 1..end]);
                    i = end + 1;
                } else {
                    let v0 = i;
                    while i < bytes.len() && !bytes[i].is_ascii_whitespace() && bytes[i] != b'>' {
                        i += 1;
                    }
                    value = decode(&rest[v0..i]);
                }
            }
            attrs.insert(key, value);
        }
        if name == "svg" {
            svg = attrs.get("id").cloned();
        }
        let raw = name == "style" || name == "script";
        out.push(Element {
            name: name.clone(),
            attrs,
            svg: svg.clone(),
        });
        rest = &rest[(i + 1).min(rest.len())..];
        if raw {
            let close = format!("</{name}");
            rest = &rest[rest.find(&close).unwrap_or(rest.len())..];
        }
    }
    out
}

/// The elements inside `<svg>` plots (the svg tags included).
fn svg_elements(html: &str) -> Vec<Element> {
    elements(html)
        .into_iter()
        .filter(|e| e.svg.is_some())
        .collect()
}

/// Relative difference small enough for two readings of one f64 (serde
/// parses within an ulp).
fn same(a: f64, b: f64) -> bool {
    (a - b).abs() <= 4.0 * f64::EPSILON * a.abs().max(b.abs())
}

fn run_study(dir: &Path) -> std::path::PathBuf {
    let probe = small_probe(dir);
    let out = dir.join("study");
    let run = compare(&[
        "study",
        s(&probe),
        "-o",
        s(&out),
        "--size",
        "8",
        "--shininess",
        "1,10,80",
        "--repeat",
        "3",
        "--quiet",
    ]);
    assert!(run.status.success(), "{}", stderr(&run));
    out
}

#[test]
fn the_page_plots_the_numbers_of_report_json() {
    let tmp = crate::common::tempdir();
    let out = run_study(tmp.path());
    let report: Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("report.json")).unwrap()).unwrap();
    assert_eq!(report["version"], 2);
    let html = std::fs::read_to_string(out.join("report.html")).unwrap();
    let points: Vec<Element> = elements(&html)
        .into_iter()
        .filter(|e| e.attr("class") == Some("point"))
        .collect();
    let rows = report["rows"].as_array().unwrap();
    // Every row but accurate's is an error point; every row a time point
    // with whiskers from its fastest to its slowest run.
    let (mut errors, mut times) = (0, 0);
    for row in rows {
        let (method, shininess) = (
            row["method"].as_str().unwrap(),
            row["shininess"].as_f64().unwrap(),
        );
        let find = |kind: &str| {
            points
                .iter()
                .filter(|p| p.svg.as_deref().unwrap().starts_with(kind))
                .filter(|p| p.attr("data-method") == Some(method))
                .find(|p| p.number("data-s") == shininess)
                .cloned()
        };
        assert_eq!(
            find("error").is_some(),
            method != "accurate",
            "{method} s={shininess}"
        );
        if let Some(p) = find("error") {
            assert_eq!(p.attr("data-probe"), row["probe"].as_str());
            assert!(
                same(p.number("data-error"), row["rel_rmse"].as_f64().unwrap()),
                "{p:?}\n{row}"
            );
            errors += 1;
        }
        let p = find("time").expect("a time point per row");
        assert!(same(
            p.number("data-seconds"),
            row["seconds"].as_f64().unwrap()
        ));
        times += 1;
        let runs: Vec<f64> = row["seconds_runs"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_f64().unwrap())
            .collect();
        assert_eq!(runs.len(), 3);
        // The median of three is the middle one.
        let mut sorted = runs.clone();
        sorted.sort_by(f64::total_cmp);
        assert!(same(sorted[1], row["seconds"].as_f64().unwrap()));
        let whisker = elements(&html)
            .into_iter()
            .filter(|e| e.attr("class") == Some("whisker"))
            .find(|e| e.attr("data-method") == Some(method) && e.number("data-s") == shininess)
            .expect("a whisker");
        assert!(same(whisker.number("data-low"), sorted[0]));
        assert!(same(whisker.number("data-high"), sorted[2]));
    }
    assert_eq!(points.len(), errors + times);
    assert_eq!((errors, times), (6, 9));

    // Where the points are: each series' line goes through its points in
    // order, on log axes: the x gaps of s = 1, 10, 80 are as ln 10 to
    // ln 8, and the y gaps as the logs of the errors.
    for e in elements(&html).iter().filter(|e| e.name == "polyline") {
        let xy: Vec<(f64, f64)> = e.attrs["points"]
            .split(' ')
            .map(|p| {
                let (x, y) = p.split_once(',').unwrap();
                (x.parse().unwrap(), y.parse().unwrap())
            })
            .collect();
        assert_eq!(xy.len(), 3);
        let ratio = (xy[2].0 - xy[1].0) / (xy[1].0 - xy[0].0);
        assert!((ratio - 8f64.ln() / 10f64.ln()).abs() < 1e-3, "{ratio}");
    }
    // The error plot has the 1 % line and a legend entry per method but
    // accurate; labelled axes.
    let error_svg = elements(&html)
        .into_iter()
        .find(|e| e.name == "svg" && e.attr("id").unwrap().starts_with("error-"))
        .unwrap();
    let id = error_svg.attr("id").unwrap().to_string();
    let lines: Vec<Element> = elements(&html)
        .into_iter()
        .filter(|e| {
            e.svg.as_deref() == Some(id.as_str()) && e.attr("class") == Some("reference-line")
        })
        .collect();
    assert_eq!(lines.len(), 1);
    assert_eq!(lines[0].number("data-value"), 0.01);
    assert!(html.contains("relative RMSE, RGB pooled (%)") && html.contains("Phong shininess s"));
    assert!(html.contains("seconds (median; whiskers: fastest to slowest run)"));
    // Self-contained: no script, nothing from the network, images beside it.
    assert!(!html.contains("<script"));
    assert_eq!(
        html.matches("http").count(),
        html.matches("http://www.w3.org/2000/svg").count()
    );
    for img in elements(&html).iter().filter(|e| e.name == "img") {
        let src = img.attr("src").unwrap();
        assert!(out.join(src).is_file(), "{src}");
    }
    let imgs = elements(&html).iter().filter(|e| e.name == "img").count();
    assert_eq!(imgs, 1 + 6, "the contact sheet and six error images");
    // The table is report.md's.
    let md = std::fs::read_to_string(out.join("report.md")).unwrap();
    let md_cells: Vec<String> = md
        .lines()
        .filter(|l| l.starts_with("| ") && !l.starts_with("| ---"))
        .flat_map(|l| {
            l.trim_matches('|')
                .split(" | ")
                .map(|c| c.trim().to_string())
                .collect::<Vec<_>>()
        })
        .collect();
    let table = &html[html.find("<table class=\"numbers\">").unwrap()..];
    let html_cells: Vec<String> = table
        .split("<t")
        .skip(1)
        .filter(|c| c.starts_with("d>") || c.starts_with("h>"))
        .map(|c| c[2..c.find("</").unwrap()].to_string())
        .collect();
    assert_eq!(html_cells, md_cells);
    // The standalone plots are the page's.
    let svg_file = std::fs::read_to_string(out.join("plots/probe_error.svg")).unwrap();
    assert!(svg_file.starts_with("<?xml"));
    let page_svg = &html[html.find("<svg").unwrap()..html.find("</svg>").unwrap()];
    assert!(svg_file.contains(page_svg));

    // Re-drawn from report.json: the same bytes.
    let before: Vec<Vec<u8>> = ["report.md", "report.html", "plots/probe_time.svg"]
        .iter()
        .map(|n| std::fs::read(out.join(n)).unwrap())
        .collect();
    for n in ["report.md", "report.html", "plots/probe_time.svg"] {
        std::fs::remove_file(out.join(n)).unwrap();
    }
    let run = compare(&["study", "plot", s(&out)]);
    assert!(run.status.success(), "{}", stderr(&run));
    for (n, bytes) in ["report.md", "report.html", "plots/probe_time.svg"]
        .iter()
        .zip(before)
    {
        assert_eq!(std::fs::read(out.join(n)).unwrap(), bytes, "{n}");
    }

    // A validator, if one is installed.
    validate(&out.join("report.html"));
    browser(&out, &html);
}

/// A row of a hand-made report: its pooled, luminance and channel
/// metrics all have relative RMSE `error`.
fn row(probe: &str, method: &str, s: f64, error: f64, seconds: f64, runs: Option<&[f64]>) -> Value {
    let m = json!({"rmse": error, "rel_rmse": error, "bias": 0.0, "max_abs": error,
                   "max_rel": error, "psnr_db": 40.0, "psnr_log_db": 40.0});
    let mut r = m.clone();
    let o = r.as_object_mut().unwrap();
    for (k, v) in [
        ("reference", json!(format!("{probe} accurate"))),
        ("candidate", json!(format!("{probe} {method}"))),
        ("kind", json!("reflection")),
        ("shininess", json!(s)),
        ("lobe", json!("phong")),
        ("luminance", m.clone()),
        ("channels", json!([m.clone(), m.clone(), m])),
        ("probe", json!(probe)),
        ("method", json!(method)),
        ("seconds", json!(seconds)),
        ("speedup", json!(1.0)),
    ] {
        o.insert(k.into(), v);
    }
    if let Some(runs) = runs {
        o.insert("seconds_runs".into(), json!(runs));
    }
    r
}

/// A report of two probes: `a.hdr`, whose SH errors and seconds cross
/// (worked out in the test), and `b.hdr`, where SH is within 1 % and
/// faster everywhere.
fn hand_made(version: u32) -> Value {
    let mut rows = Vec::new();
    let runs = |t: f64| (version == 2).then(|| vec![t * 0.9, t, t * 1.2]);
    // a.hdr: SH 0.1 %, 0.4 %, 4 % and 0.01 s; accurate 0.1, 0.02, 0.001 s.
    for (s, e, t) in [
        (10.0, 0.001, 0.1),
        (100.0, 0.004, 0.02),
        (1000.0, 0.04, 0.001),
    ] {
        rows.push(row("a.hdr", "sh", s, e, 0.01, runs(0.01).as_deref()));
        rows.push(row("a.hdr", "accurate", s, 0.0, t, runs(t).as_deref()));
    }
    for s in [10.0, 100.0, 1000.0] {
        rows.push(row("b.hdr", "sh", s, 0.002, 0.01, runs(0.01).as_deref()));
        rows.push(row("b.hdr", "accurate", s, 0.0, 1.0, runs(1.0).as_deref()));
    }
    let mut report = json!({"version": version, "rows": rows, "unmatched": []});
    if version == 2 {
        report["study"] = json!({
            "tool_version": "0.1.0", "hash": "00", "probes": ["a.hdr", "b.hdr"],
            "methods": ["sh", "accurate"], "lobe": "phong", "parameters": [10.0, 100.0, 1000.0],
            "size": 8, "sh_bands": 35, "repeat": 3,
            "runs": [{"command": "compare study a.hdr b.hdr -o x", "machine": {
                "os": "linux", "arch": "x86_64", "cpu": "paper", "logical_cpus": 2,
                "threads": 2, "host": "desk"}}]});
    }
    report
}

#[test]
fn crossovers_of_a_hand_made_report_are_those_worked_out_on_paper() {
    for version in [2, 1] {
        let tmp = crate::common::tempdir();
        let dir = tmp.path();
        std::fs::write(dir.join("report.json"), hand_made(version).to_string()).unwrap();
        let run = compare(&["study", "plot", s(dir)]);
        assert!(run.status.success(), "{}", stderr(&run));
        let html = std::fs::read_to_string(dir.join("report.html")).unwrap();
        let all = elements(&html);
        let line = |svg: &str| -> Vec<f64> {
            all.iter()
                .filter(|e| {
                    e.svg.as_deref() == Some(svg) && e.attr("class") == Some("crossover-line")
                })
                .map(|e| e.number("data-value"))
                .collect()
        };
        // Error: SH within 1 % up to s = 100 (0.4 %), over it at 1000 (4 %).
        // ln s* = ln 100 + (ln 0.01 - ln 0.004)(ln 1000 - ln 100) / (ln 0.04 - ln 0.004)
        //       = ln 100 + ln 2.5 * ln 10 / ln 10 = ln 250.
        let error = line("error-a");
        assert_eq!(error.len(), 1, "{version}");
        assert!((error[0] - 250.0).abs() < 1e-9, "{}", error[0]);
        // Time: SH / accurate = 0.1, 0.5, 10: SH as fast up to 100, accurate
        // faster at 1000. ln s* = ln 100 + (0 - ln 0.5) ln 10 / (ln 10 - ln 0.5)
        // = ln 100 + ln 2 ln 10 / ln 20: s* = 100 * 10^(ln 2 / ln 20).
        let time = line("time-a");
        let want = 100.0 * 10f64.powf(2f64.ln() / 20f64.ln());
        assert!((time[0] - want).abs() < 1e-9, "{} {want}", time[0]);
        assert!((want - 170.36).abs() < 0.01);
        // The table: the brackets, the rounded crossings; b has none.
        let row_a = &html[html.find("<tr data-probe=\"a.hdr\">").unwrap()..];
        let row_a = &row_a[..row_a.find("</tr>").unwrap()];
        assert_eq!(row_a.matches("<td>").count(), 7, "{row_a}");
        for cell in [
            "<td>100</td><td>1000</td><td>250</td>",
            "<td>100</td><td>1000</td><td>170</td>",
        ] {
            assert!(row_a.contains(cell), "{row_a}");
        }
        let row_b = &html[html.find("<tr data-probe=\"b.hdr\">").unwrap()..];
        let row_b = &row_b[..row_b.find("</tr>").unwrap()];
        assert_eq!(
            row_b.matches("none in the tested range").count(),
            2,
            "{row_b}"
        );
        assert!(line("error-b").is_empty() && line("time-b").is_empty());
        // Version 1 has no repeats: no whiskers, and the page says why.
        let whiskers = all
            .iter()
            .filter(|e| e.attr("class") == Some("whisker"))
            .count();
        if version == 1 {
            assert_eq!(whiskers, 0);
            assert!(html.contains("version 1 report.json"));
        } else {
            assert_eq!(whiskers, 12);
            assert!(html.contains("<code>compare study a.hdr b.hdr -o x</code>"));
        }
        let md = std::fs::read_to_string(dir.join("report.md")).unwrap();
        assert!(md.contains("| a.hdr | sh | 100 | 0.004000 |"), "{md}");
        validate(&dir.join("report.html"));
    }
}

#[test]
fn plot_refuses_what_is_not_a_whole_study_report() {
    let tmp = crate::common::tempdir();
    let dir = tmp.path();
    let run = compare(&["study", "plot", s(dir)]);
    crate::common::assert_one_line_error(&run, 1, "report.json");
    let mut partial = hand_made(2);
    partial["study"]["shard"] = json!({"index": 1, "count": 2});
    std::fs::write(dir.join("report.json"), partial.to_string()).unwrap();
    let run = compare(&["study", "plot", s(dir)]);
    crate::common::assert_one_line_error(&run, 1, "merge the shards first");
    std::fs::write(
        dir.join("report.json"),
        json!({"version": 3, "rows": []}).to_string(),
    )
    .unwrap();
    let run = compare(&["study", "plot", s(dir)]);
    crate::common::assert_one_line_error(&run, 1, "version 3");
    assert!(!dir.join("report.html").exists());
}

/// `tidy` (HTML Tidy 5) finds neither errors nor warnings; skipped, with
/// the reason printed, where it is not installed.
fn validate(page: &Path) {
    let Ok(run) = Command::new("tidy").args(["-q", "-e"]).arg(page).output() else {
        eprintln!("skipped: tidy is not installed (apt-get install tidy)");
        return;
    };
    assert!(
        run.status.success(),
        "tidy: {}",
        String::from_utf8_lossy(&run.stderr)
    );
}

/// The installed Chromium, if any.
fn chromium() -> Option<&'static str> {
    ["chromium", "chromium-browser", "google-chrome"]
        .into_iter()
        .find(|b| {
            Command::new(b)
                .arg("--version")
                .output()
                .is_ok_and(|o| o.status.success())
        })
}

fn headless(browser: &str, args: &[&str]) -> std::process::Output {
    Command::new(browser)
        .args([
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--hide-scrollbars",
            "--no-first-run",
            "--allow-file-access-from-files",
            "--virtual-time-budget=10000",
        ])
        .args(args)
        .output()
        .expect("the browser runs")
}

/// Chromium loads the page: its DOM holds the file's SVG elements, and in
/// a screenshot every plot's box is drawn on (not blank) in the series'
/// colours.
fn browser(out: &Path, html: &str) {
    let Some(browser) = chromium() else {
        eprintln!("skipped: no chromium installed (.ci/run installs it: apt-get install chromium)");
        return;
    };
    let url = |name: &str| format!("file://{}", out.join(name).display());
    let dom = headless(browser, &["--dump-dom", &url("report.html")]);
    assert!(
        dom.status.success(),
        "{}",
        String::from_utf8_lossy(&dom.stderr)
    );
    let dom = String::from_utf8(dom.stdout).unwrap();
    let (file_svg, dom_svg) = (svg_elements(html), svg_elements(&dom));
    assert!(file_svg.len() > 50);
    assert_eq!(dom_svg.len(), file_svg.len());
    for (a, b) in file_svg.iter().zip(&dom_svg) {
        assert_eq!(a, b);
    }

    // The plot boxes' places in the laid out page, from a page that holds
    // the report in a frame of the screenshot's width.
    const WIDTH: usize = 1200;
    std::fs::write(
        out.join("boxes.html"),
        format!(
            "<!DOCTYPE html><html><head><meta charset=\"utf-8\"><title>boxes</title></head>\
             <body style=\"margin:0\"><iframe id=\"f\" src=\"report.html\" \
             style=\"border:0;width:{WIDTH}px;height:30000px\"></iframe><script>\
             document.getElementById('f').addEventListener('load', function () {{\
             var d = this.contentDocument, out = [];\
             d.querySelectorAll('svg.plot rect.plot-area').forEach(function (r) {{\
             var b = r.getBoundingClientRect(); out.push([b.left, b.top, b.right, b.bottom].join(','));}});\
             var pre = document.createElement('pre'); pre.id = 'boxes';\
             pre.textContent = Math.ceil(d.body.getBoundingClientRect().bottom + 40) + '|' + out.join(';');\
             document.body.appendChild(pre);}});</script></body></html>"
        ),
    )
    .unwrap();
    let run = headless(browser, &["--dump-dom", &url("boxes.html")]);
    let dom = String::from_utf8(run.stdout).unwrap();
    let text = &dom[dom.find("<pre id=\"boxes\">").expect("the boxes") + 16..];
    let text = &text[..text.find('<').unwrap()];
    let (height, boxes) = text.split_once('|').unwrap();
    let height: usize = height.parse().unwrap();
    let boxes: Vec<[f64; 4]> = boxes
        .split(';')
        .map(|b| {
            let v: Vec<f64> = b.split(',').map(|x| x.parse().unwrap()).collect();
            [v[0], v[1], v[2], v[3]]
        })
        .collect();
    assert_eq!(boxes.len(), 2, "{text}");
    let shot = out.join("shot.png");
    let size = format!("--window-size={WIDTH},{height}");
    let screenshot = format!("--screenshot={}", shot.display());
    let run = headless(browser, &[&size, &screenshot, &url("report.html")]);
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    let image = image::open(&shot).unwrap().to_rgb8();
    assert_eq!(image.width() as usize, WIDTH);
    for (n, b) in boxes.iter().enumerate() {
        // Inside the frame, 3 px in.
        let (x0, y0, x1, y1) = (
            b[0] as u32 + 3,
            b[1] as u32 + 3,
            b[2] as u32 - 3,
            b[3] as u32 - 3,
        );
        assert!(y1 < image.height(), "box {n} {b:?} below the shot");
        let mut inked = 0usize;
        let mut blue = 0usize;
        let total = ((x1 - x0) * (y1 - y0)) as usize;
        for y in y0..y1 {
            for x in x0..x1 {
                let [r, g, bl] = image.get_pixel(x, y).0;
                if r < 235 || g < 235 || bl < 235 {
                    inked += 1;
                }
                // SH's #0072b2, give or take antialiasing.
                if r < 60 && (90..150).contains(&g) && bl > 150 {
                    blue += 1;
                }
            }
        }
        let share = inked as f64 / total as f64;
        assert!(
            share > 0.01 && share < 0.5,
            "plot {n}: {share} of its box inked"
        );
        assert!(blue > 20, "plot {n}: {blue} pixels of SH's colour");
    }
}
