//! A study's report page, `report.html`: one self-contained HTML file
//! (inline CSS and SVG, images linked relative to it, no script, nothing
//! from the network) made from the report alone, so that `compare study
//! plot DIR` re-draws it from `report.json`.
//!
//! What it shows, in order: the run (tool version, command lines,
//! machines, what the seconds and errors are); the crossovers of every
//! probe ([`super::crossover`]); per probe the error plot (every method but
//! accurate: relative RMSE against shininess or roughness, log-log, the
//! 1 % line dashed), the time plot (every method, accurate included: the
//! median seconds, whiskers from the fastest to the slowest repeat), the
//! contact sheet and every error image (each with its colour bar); then
//! the table of `report.md`, cell for cell ([`Report::study_table`]).
//!
//! Points that a log axis cannot show (an error of 0, roughness 0) are
//! left out of the plots and counted under them.

use super::crossover::{crossovers, parameter, Crossing, ProbeCrossovers, ERROR_TARGET};
use super::svg::{self, escape, Marker, Plot, Point, Series};
use super::{Report, Row};
use std::fmt::Write;

/// A probe of the page and its contact sheet's path (relative to the page).
#[derive(Clone, Debug, PartialEq)]
pub struct PageProbe {
    /// The probe as the rows name it.
    pub name: String,
    /// Its contact sheet, relative to the page.
    pub contact_sheet: String,
    /// The stem of its plot files (`plots/<stem>_error.svg`).
    pub stem: String,
}

/// A method's colour (the Okabe-Ito palette, which colour-blind readers
/// tell apart) and marker (which a grey print tells apart).
pub fn method_style(method: &str) -> (&'static str, Marker) {
    match method {
        "accurate" => ("#000000", Marker::Circle),
        "mipmap" => ("#d55e00", Marker::Square),
        "sh" => ("#0072b2", Marker::Triangle),
        "reduced" => ("#009e73", Marker::Diamond),
        "auto" => ("#cc79a7", Marker::Cross),
        _ => ("#777777", Marker::Circle),
    }
}

/// Whether the report's rows are of GGX roughness.
fn is_ggx(report: &Report) -> bool {
    match &report.study {
        Some(study) => study.is_ggx(),
        None => report.rows.iter().any(|r| r.roughness.is_some()),
    }
}

/// The methods of the rows, in order of first appearance.
fn methods(rows: &[&Row]) -> Vec<String> {
    let mut names: Vec<String> = Vec::new();
    for row in rows {
        if let Some(m) = &row.method {
            if !names.contains(m) {
                names.push(m.clone());
            }
        }
    }
    names
}

/// The two plots of `probe` (error, time), and how many values each left
/// out.
pub fn probe_plots(report: &Report, probe: &PageProbe) -> [(Plot, usize); 2] {
    let ggx = is_ggx(report);
    let rows: Vec<&Row> = report
        .rows
        .iter()
        .filter(|r| r.probe.as_deref() == Some(probe.name.as_str()))
        .collect();
    let crossover = crossovers(&report.rows, ggx)
        .into_iter()
        .find(|c| c.probe == probe.name);
    let (key, x_label) = if ggx {
        (
            "roughness",
            "GGX roughness (perceptual, alpha = roughness²)",
        )
    } else {
        ("s", "Phong shininess s")
    };
    let mut plots = Vec::new();
    for timing in [false, true] {
        let mut left_out = 0;
        let mut series = Vec::new();
        for method in methods(&rows) {
            if !timing && method == "accurate" {
                continue;
            }
            let mut mine: Vec<&Row> = rows
                .iter()
                .copied()
                .filter(|r| r.method.as_deref() == Some(method.as_str()))
                .collect();
            mine.sort_by(|a, b| parameter(a, ggx).partial_cmp(&parameter(b, ggx)).unwrap());
            let mut points = Vec::new();
            for row in mine {
                let value = if timing {
                    row.seconds
                } else {
                    Some(row.pooled.rel_rmse)
                };
                let (Some(x), Some(y)) = (parameter(row, ggx), value) else {
                    continue;
                };
                let whisker = if timing {
                    row.seconds_runs.as_ref().and_then(|runs| {
                        let lo = runs.iter().copied().fold(f64::INFINITY, f64::min);
                        let hi = runs.iter().copied().fold(f64::NEG_INFINITY, f64::max);
                        (lo > 0.0 && hi.is_finite()).then_some((lo, hi))
                    })
                } else {
                    None
                };
                if !(x > 0.0 && y > 0.0 && x.is_finite() && y.is_finite()) {
                    left_out += 1;
                    continue;
                }
                points.push(Point {
                    x,
                    y,
                    whisker,
                    data: vec![
                        ("probe".into(), probe.name.clone()),
                        ("method".into(), method.clone()),
                        (key.into(), format!("{x}")),
                        (
                            if timing { "seconds" } else { "error" }.into(),
                            format!("{y}"),
                        ),
                    ],
                });
            }
            let (colour, marker) = method_style(&method);
            series.push(Series {
                name: method.clone(),
                colour,
                marker,
                points,
            });
        }
        let crossing = crossover
            .as_ref()
            .and_then(|c| if timing { c.time } else { c.error });
        let v_lines = crossing
            .and_then(|c| c.interpolated)
            .map(|at| {
                let label = if timing {
                    format!("accurate faster past {}", significant(at))
                } else {
                    format!("SH at 1 %: {}", significant(at))
                };
                vec![(at, label)]
            })
            .unwrap_or_default();
        let plot = if timing {
            Plot {
                id: format!("time-{}", probe.stem),
                title: format!("{}: time", probe.name),
                x_label: x_label.into(),
                y_label: "seconds (median; whiskers: fastest to slowest run)".into(),
                y_percent: false,
                series,
                h_lines: Vec::new(),
                v_lines,
            }
        } else {
            Plot {
                id: format!("error-{}", probe.stem),
                title: format!("{}: error against accurate", probe.name),
                x_label: x_label.into(),
                y_label: "relative RMSE, RGB pooled (%)".into(),
                y_percent: true,
                series,
                h_lines: vec![(ERROR_TARGET, "1 %".into())],
                v_lines,
            }
        };
        plots.push((plot, left_out));
    }
    let time = plots.pop().expect("two plots");
    let error = plots.pop().expect("two plots");
    [error, time]
}

/// Three significant digits.
fn significant(v: f64) -> String {
    if v == 0.0 || !v.is_finite() {
        return format!("{v}");
    }
    let digits = (2 - v.abs().log10().floor() as i32).max(0) as usize;
    format!("{v:.digits$}")
}

/// The page.
pub fn study_page(report: &Report, probes: &[PageProbe]) -> String {
    let ggx = is_ggx(report);
    let p = if ggx { "roughness" } else { "s" };
    let mut h = String::new();
    h.push_str(
        "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n\
         <meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">\n\
         <title>Prefilter study</title>\n<style>\n",
    );
    h.push_str(STYLE);
    h.push_str("</style>\n</head>\n<body>\n<h1>Prefilter study</h1>\n");

    // The run.
    h.push_str("<section id=\"run\">\n<h2>The run</h2>\n<dl>\n");
    match &report.study {
        Some(study) => {
            let _ = writeln!(
                h,
                "<dt>version</dt><dd>lightprobe {}</dd>",
                escape(&study.tool_version)
            );
            let _ = writeln!(
                h,
                "<dt>study hash</dt><dd><code>{}</code></dd>",
                escape(&study.hash)
            );
            for run in &study.runs {
                let shard = run
                    .shard
                    .map(|s| format!(" (shard {s})"))
                    .unwrap_or_default();
                let _ = writeln!(
                    h,
                    "<dt>command{shard}</dt><dd><code>{}</code></dd>\n<dt>machine{shard}</dt><dd>{}</dd>",
                    escape(&run.command),
                    escape(&run.machine.to_string())
                );
            }
            let _ = writeln!(
                h,
                "<dt>seconds</dt><dd>median of {} run(s) of the filtering alone (no file I/O); \
                 speed-up: accurate seconds / method seconds</dd>",
                study.repeat
            );
            let _ = writeln!(h, "<dt>SH</dt><dd>{} bands</dd>", study.sh_bands);
        }
        None => h.push_str(
            "<dt>run</dt><dd>re-drawn from a version 1 report.json, which records no \
             version, command line, machine or repeats (no whiskers)</dd>\n",
        ),
    }
    h.push_str(
        "<dt>errors</dt><dd>against the accurate method, RGB pooled, solid-angle weighted</dd>\n</dl>\n</section>\n",
    );

    // Crossovers.
    let all = crossovers(&report.rows, ggx);
    h.push_str("<section id=\"crossovers\">\n<h2>Crossovers</h2>\n");
    let _ = writeln!(
        h,
        "<p>Lobes from broad to sharp ({}). SH within 1 %: the sharpest tested lobe where \
         SH's relative RMSE is at most 1 %, the next tested one (over 1 %) and the crossing \
         interpolated linearly in log error against log {p}. Accurate faster: likewise for \
         SH's seconds over accurate's crossing 1.</p>",
        if ggx {
            "decreasing roughness; roughness 0, a delta, left out"
        } else {
            "increasing s"
        }
    );
    let _ = writeln!(
        h,
        "<table class=\"crossovers\">\n<thead><tr><th>probe</th><th>SH within 1 % up to {p}</th>\
         <th>SH over 1 % at {p}</th><th>1 % crossing at {p} ≈</th><th>SH at least as fast up to {p}</th>\
         <th>accurate faster at {p}</th><th>time crossing at {p} ≈</th></tr></thead>\n<tbody>"
    );
    for c in &all {
        let _ = writeln!(
            h,
            "<tr data-probe=\"{}\">{}</tr>",
            escape(&c.probe),
            crossover_cells(c)
        );
    }
    h.push_str("</tbody>\n</table>\n</section>\n");

    // Probes.
    for (n, probe) in probes.iter().enumerate() {
        let _ = writeln!(
            h,
            "<section class=\"probe\" id=\"probe-{n}\">\n<h2>{}</h2>",
            escape(&probe.name)
        );
        let captions = [
            "Relative RMSE of each method against accurate, log-log; dashed: 1 %; dotted: SH's \
             1 % crossing, interpolated.",
            "Median seconds of each method's filtering, log-log; whiskers from the fastest to the \
             slowest timed run; dotted: where accurate becomes faster than SH, interpolated.",
        ];
        for ((plot, left_out), caption) in probe_plots(report, probe).into_iter().zip(captions) {
            h.push_str("<figure>\n");
            h.push_str(&svg::render(&plot));
            let note = if left_out > 0 {
                format!(
                    " {left_out} value(s) of 0 (or at roughness 0) are not shown: a log axis has no 0."
                )
            } else {
                String::new()
            };
            let _ = writeln!(h, "<figcaption>{caption}{note}</figcaption>\n</figure>");
        }
        let _ =
            writeln!(
            h,
            "<figure>\n<img src=\"{}\" alt=\"contact sheet of {}\">\n<figcaption>Contact sheet: \
             rows are methods, columns are {}; each cell the tone-mapped map (Reinhard, one \
             exposure per column, set by the accurate map's mean).</figcaption>\n</figure>",
            escape(&probe.contact_sheet),
            escape(&probe.name),
            if ggx { "roughness values" } else { "shininess values" }
        );
        h.push_str("<div class=\"errors\">\n");
        for row in report
            .rows
            .iter()
            .filter(|r| r.probe.as_deref() == Some(probe.name.as_str()))
        {
            if let Some(image) = &row.error_image {
                let label = format!(
                    "{} {}",
                    row.method.as_deref().unwrap_or("-"),
                    row.parameter().unwrap_or_default()
                );
                let _ = writeln!(
                    h,
                    "<figure><img src=\"{}\" alt=\"relative error of {} on {}\"><figcaption>{}</figcaption></figure>",
                    escape(image),
                    escape(&label),
                    escape(&probe.name),
                    escape(&label)
                );
            }
        }
        h.push_str(
            "</div>\n<p class=\"legend\">Error images: each texel's relative error against \
             accurate, log colour scale from 0.01 % to 100 %, the colour bar and its percent \
             scale below each map.</p>\n</section>\n",
        );
    }

    // The table.
    let (head, rows) = report.study_table();
    h.push_str("<section id=\"table\">\n<h2>Table</h2>\n<table class=\"numbers\">\n<thead><tr>");
    for cell in &head {
        let _ = write!(h, "<th>{}</th>", escape(cell));
    }
    h.push_str("</tr></thead>\n<tbody>\n");
    for cells in rows {
        h.push_str("<tr>");
        for cell in cells {
            let _ = write!(h, "<td>{}</td>", escape(&cell));
        }
        h.push_str("</tr>\n");
    }
    h.push_str("</tbody>\n</table>\n</section>\n</body>\n</html>\n");
    h
}

/// The six cells of a probe's crossover row.
fn crossover_cells(c: &ProbeCrossovers) -> String {
    if !c.has_sh {
        return "<td colspan=\"6\">no sh rows (sh not in --methods)</td>".into();
    }
    let cells = |x: Option<Crossing>| match x {
        Some(x) => format!(
            "<td>{}</td><td>{}</td><td>{}</td>",
            x.last_good.parameter,
            x.first_bad.parameter,
            x.interpolated.map_or("-".into(), significant)
        ),
        None => "<td colspan=\"3\">none in the tested range</td>".into(),
    };
    format!(
        "<td>{}</td>{}{}",
        escape(&c.probe),
        cells(c.error),
        cells(c.time)
    )
}

const STYLE: &str = "body { font-family: 'DejaVu Sans', Helvetica, Arial, sans-serif; font-size: 15px; \
line-height: 1.4; color: #000; background: #fff; margin: 1.5em auto; max-width: 1120px; padding: 0 1em; }
h1 { font-size: 1.6em; } h2 { font-size: 1.25em; margin-top: 1.6em; border-bottom: 1px solid #999; }
dl { display: grid; grid-template-columns: max-content auto; gap: 0.2em 1em; }
dt { font-weight: bold; } dd { margin: 0; }
code { font-size: 0.9em; word-break: break-all; }
figure { margin: 1em 0; break-inside: avoid; }
svg.plot { max-width: 100%; height: auto; }
img { max-width: 100%; height: auto; }
.errors { display: flex; flex-wrap: wrap; gap: 0.5em; }
.errors figure { margin: 0; width: 360px; }
table { border-collapse: collapse; margin: 0.5em 0; }
th, td { border: 1px solid #bbb; padding: 0.15em 0.5em; text-align: left; }
table.numbers td { font-variant-numeric: tabular-nums; }
@media print { body { max-width: none; font-size: 11pt; } section.probe { break-before: page; } }
";
