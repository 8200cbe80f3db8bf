//! Reports of comparisons: one [`Row`] per compared output, written as a
//! Markdown table, CSV or the `--json` document (`{"version": 1, "rows":
//! [...], "unmatched": [...]}`).
//!
//! A row's top-level `rmse`, `rel_rmse`, `bias`, `max_abs`, `max_rel`,
//! `psnr_db` and `psnr_log_db` pool the three channels; `luminance` holds
//! the same metrics on Rec. 709 luminance and `channels` on R, G, B alone.
//! Non-finite numbers (an infinite PSNR of identical maps) are `null`.
//! A reflection row names its `lobe` (`"phong"` or `"ggx"`) and the lobe's
//! parameter: `shininess` for Phong, `roughness` for GGX (its `shininess`
//! is then `null`).
//!
//! The Markdown and CSV forms give five lines per row, one per channel
//! set: `R`, `G`, `B`, `RGB` (pooled) and `Y` (luminance). Tables of Phong
//! rows only keep the columns they had before GGX (`s`, `shininess`); a
//! table with a GGX row adds a `lobe` column and shows the roughness in
//! the parameter column (CSV: a `roughness` column beside `shininess`).

use super::{Comparison, Metrics, StudyInfo};
use serde::{Deserialize, Serialize};

/// Version of the JSON document; bumped only when a key changes meaning.
pub const REPORT_VERSION: u32 = 1;

/// One compared output.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Row {
    /// The reference, as named to the user (a path, or a method).
    pub reference: String,
    /// The candidate, likewise.
    pub candidate: String,
    /// `"irradiance"` or `"reflection"`, `None` for two plain maps.
    pub kind: Option<String>,
    /// The Phong shininess of a reflection map (`None` for a GGX one).
    pub shininess: Option<f64>,
    /// The lobe of a reflection map, `"phong"` or `"ggx"`; `None` for
    /// irradiance, plain maps and an unfiltered chain level.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub lobe: Option<String>,
    /// The GGX roughness of a reflection map (`None` for a Phong one).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub roughness: Option<f64>,
    /// The level of a `reflection_chain` (paired level by level).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub level: Option<usize>,
    /// The three channels pooled.
    #[serde(flatten)]
    pub pooled: Metrics,
    /// Rec. 709 luminance.
    pub luminance: Metrics,
    /// R, G and B alone.
    pub channels: [Metrics; 3],
    /// Study rows: the probe.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub probe: Option<String>,
    /// Study rows: the candidate's method.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub method: Option<String>,
    /// Study rows: the candidate's median wall-clock seconds.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub seconds: Option<f64>,
    /// Study rows: the accurate method's seconds over the candidate's.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub speedup: Option<f64>,
    /// Study rows (report version 2): every timed run's seconds, in the
    /// order they ran; `seconds` is their median.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub seconds_runs: Option<Vec<f64>>,
    /// Study rows: the false-colour error image, relative to the study's
    /// folder (none for the accurate method against itself).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub error_image: Option<String>,
}

impl Row {
    /// A row of `comparison` of `candidate` against `reference`.
    pub fn new(reference: String, candidate: String, comparison: &Comparison) -> Row {
        Row {
            reference,
            candidate,
            kind: None,
            shininess: None,
            lobe: None,
            roughness: None,
            level: None,
            pooled: comparison.pooled,
            luminance: comparison.luminance,
            channels: comparison.channels,
            probe: None,
            method: None,
            seconds: None,
            speedup: None,
            seconds_runs: None,
            error_image: None,
        }
    }

    /// Sets the lobe parameter of a reflection row: a shininess makes it
    /// a Phong row, a roughness a GGX row, neither no lobe.
    pub fn set_lobe(&mut self, shininess: Option<f64>, roughness: Option<f64>) {
        self.shininess = shininess;
        self.roughness = roughness;
        self.lobe = match (shininess, roughness) {
            (_, Some(_)) => Some("ggx".into()),
            (Some(_), None) => Some("phong".into()),
            (None, None) => None,
        };
    }

    /// `s=80` (Phong), `r=0.25` (GGX), or `None`.
    pub fn parameter(&self) -> Option<String> {
        parameter(self.shininess, self.roughness)
    }

    /// `irradiance`, `reflection s=80` or `reflection r=0.25`, or the
    /// candidate for plain maps.
    pub fn label(&self) -> String {
        let kind = self.kind.as_ref().map(|k| match self.level {
            Some(m) => format!("{k} level {m}"),
            None => k.clone(),
        });
        match (&kind, self.parameter()) {
            (Some(kind), Some(p)) => format!("{kind} {p}"),
            (Some(kind), None) => kind.clone(),
            _ => self.candidate.clone(),
        }
    }

    /// The lobe parameter's cell: the roughness of a GGX row, else the
    /// shininess, else `-`.
    fn parameter_cell(&self) -> String {
        self.roughness
            .or(self.shininess)
            .map_or_else(|| "-".into(), number)
    }

    fn channel_sets(&self) -> [(&'static str, &Metrics); 5] {
        [
            ("R", &self.channels[0]),
            ("G", &self.channels[1]),
            ("B", &self.channels[2]),
            ("RGB", &self.pooled),
            ("Y", &self.luminance),
        ]
    }

    fn is_study(&self) -> bool {
        self.method.is_some()
    }
}

/// An output present on one side only of a folder comparison.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Unmatched {
    /// `"reference"` or `"candidate"`: the side that has it.
    pub side: String,
    /// Its kind.
    pub kind: String,
    /// Its shininess (Phong).
    pub shininess: Option<f64>,
    /// Its roughness (GGX).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub roughness: Option<f64>,
    /// Its file.
    pub path: String,
}

impl Unmatched {
    /// `irradiance`, `reflection s=80` or `reflection r=0.25`.
    pub fn label(&self) -> String {
        match parameter(self.shininess, self.roughness) {
            Some(p) => format!("{} {p}", self.kind),
            None => self.kind.clone(),
        }
    }
}

/// `s=80`, `r=0.25` or `None`.
fn parameter(shininess: Option<f64>, roughness: Option<f64>) -> Option<String> {
    match (shininess, roughness) {
        (_, Some(r)) => Some(format!("r={}", number(r))),
        (Some(s), None) => Some(format!("s={}", number(s))),
        (None, None) => None,
    }
}

/// The columns a table gives the lobe: Phong-only tables keep the `s`
/// column they always had; a table with a GGX row adds a `lobe` column
/// and heads the parameter column `roughness` (`s / roughness` when
/// Phong rows share it). `None` for the former, the header for the latter.
fn ggx_parameter_head(rows: &[Row]) -> Option<&'static str> {
    if !rows.iter().any(|r| r.roughness.is_some()) {
        None
    } else if rows.iter().any(|r| r.shininess.is_some()) {
        Some("s / roughness")
    } else {
        Some("roughness")
    }
}

/// The whole `--json` document.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Report {
    /// [`REPORT_VERSION`].
    pub version: u32,
    /// One per compared output.
    pub rows: Vec<Row>,
    /// Outputs found on one side only (folder mode).
    #[serde(default)]
    pub unmatched: Vec<Unmatched>,
    /// One-line warnings about the comparison itself (folder mode: cube
    /// maps paired across the face rule of CONVENTIONS section 3).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub warnings: Vec<String>,
    /// A study's own record (version 2): the study, its shard, its runs.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub study: Option<StudyInfo>,
}

impl Report {
    /// A report of `rows` and `unmatched`.
    pub fn new(rows: Vec<Row>, unmatched: Vec<Unmatched>) -> Report {
        Report {
            version: REPORT_VERSION,
            rows,
            unmatched,
            warnings: Vec::new(),
            study: None,
        }
    }

    /// Pretty JSON with a final newline.
    pub fn to_json(&self) -> String {
        let mut text = serde_json::to_string_pretty(self).expect("a report always serialises");
        text.push('\n');
        text
    }

    /// Every row as a Markdown table, five lines per row (R, G, B, RGB
    /// pooled, Y luminance); study rows add method, seconds and speed-up;
    /// a table with GGX rows adds the lobe and heads the parameter column
    /// `roughness`.
    pub fn to_markdown(&self) -> String {
        let study = self.rows.iter().any(Row::is_study);
        let ggx = ggx_parameter_head(&self.rows);
        let mut head = vec!["reference", "candidate", "kind"];
        if let Some(parameter) = ggx {
            head.extend(["lobe", parameter]);
        } else {
            head.push("s");
        }
        if study {
            head.splice(0..0, ["probe", "method"]);
        }
        head.extend(METRIC_HEADS);
        if study {
            head.extend(["seconds", "speed-up"]);
        }
        let mut text = markdown_line(head.iter().map(|h| h.to_string()));
        text += &markdown_line(head.iter().map(|_| "---".to_string()));
        for row in &self.rows {
            for (set, m) in row.channel_sets() {
                let mut cells = Vec::new();
                if study {
                    cells.push(opt_text(&row.probe));
                    cells.push(opt_text(&row.method));
                }
                cells.extend([
                    row.reference.clone(),
                    row.candidate.clone(),
                    opt_text(&row.kind),
                ]);
                if ggx.is_some() {
                    cells.push(opt_text(&row.lobe));
                }
                cells.extend([row.parameter_cell(), set.to_string()]);
                cells.extend(
                    metric_cells(m)
                        .into_iter()
                        .map(|v| v.map_or("-".into(), short)),
                );
                if study {
                    cells.push(row.seconds.map_or("-".into(), short));
                    cells.push(row.speedup.map_or("-".into(), short));
                }
                text += &markdown_line(cells.into_iter());
            }
        }
        text
    }

    /// Every row as CSV with a header line, five lines per row like
    /// [`Report::to_markdown`]; numbers at full precision, empty cells for
    /// none. A table with GGX rows adds a `lobe` column before `shininess`
    /// and a `roughness` column after it.
    pub fn to_csv(&self) -> String {
        let study = self.rows.iter().any(Row::is_study);
        let ggx = ggx_parameter_head(&self.rows).is_some();
        let mut head = vec!["reference", "candidate", "kind"];
        if ggx {
            head.extend(["lobe", "shininess", "roughness"]);
        } else {
            head.push("shininess");
        }
        head.push("channel");
        if study {
            head.splice(0..0, ["probe", "method"]);
        }
        head.extend(METRIC_KEYS);
        if study {
            head.extend(["seconds", "speedup"]);
        }
        let mut text = head.join(",") + "\n";
        for row in &self.rows {
            for (set, m) in row.channel_sets() {
                let mut cells = Vec::new();
                if study {
                    cells.push(csv_text(row.probe.as_deref().unwrap_or("")));
                    cells.push(csv_text(row.method.as_deref().unwrap_or("")));
                }
                cells.extend([
                    csv_text(&row.reference),
                    csv_text(&row.candidate),
                    csv_text(row.kind.as_deref().unwrap_or("")),
                ]);
                if ggx {
                    cells.push(csv_text(row.lobe.as_deref().unwrap_or("")));
                }
                cells.push(row.shininess.map_or_else(String::new, number));
                if ggx {
                    cells.push(row.roughness.map_or_else(String::new, number));
                }
                cells.push(set.to_string());
                cells.extend(metric_cells(m).into_iter().map(csv_number));
                if study {
                    cells.push(csv_number(row.seconds));
                    cells.push(csv_number(row.speedup));
                }
                text += &(cells.join(",") + "\n");
            }
        }
        text
    }

    /// The study table of a paper: probe, method, s, relative RMSE, max
    /// relative error, PSNR (pooled RGB), seconds and speed-up over the
    /// accurate method, one line per row; with GGX rows, the lobe and
    /// `roughness` in place of `s`.
    pub fn to_study_markdown(&self) -> String {
        let (head, rows) = self.study_table();
        let mut text = markdown_line(head.iter().cloned());
        text += &markdown_line(head.iter().map(|_| "---".to_string()));
        for cells in rows {
            text += &markdown_line(cells.into_iter());
        }
        text
    }

    /// The study table's header and cells, as [`Report::to_study_markdown`]
    /// shows them (the report page's table is made of the same cells).
    pub fn study_table(&self) -> (Vec<String>, Vec<Vec<String>>) {
        let ggx = ggx_parameter_head(&self.rows);
        let mut head = vec!["probe", "method"];
        match ggx {
            Some(parameter) => head.extend(["lobe", parameter]),
            None => head.push("s"),
        }
        head.extend([
            "rel. RMSE",
            "max rel. error",
            "PSNR (dB)",
            "seconds",
            "speed-up",
        ]);
        let rows = self
            .rows
            .iter()
            .map(|row| {
                let mut cells = vec![opt_text(&row.probe), opt_text(&row.method)];
                if ggx.is_some() {
                    cells.push(opt_text(&row.lobe));
                }
                cells.push(row.parameter_cell());
                cells.extend([
                    short(row.pooled.rel_rmse),
                    short(row.pooled.max_rel),
                    row.pooled
                        .psnr_db
                        .map_or("inf".into(), |p| format!("{p:.1}")),
                    row.seconds.map_or("-".into(), short),
                    row.speedup.map_or("-".into(), |x| format!("{x:.1}x")),
                ]);
                cells
            })
            .collect();
        (head.into_iter().map(String::from).collect(), rows)
    }
}

const METRIC_HEADS: [&str; 8] = [
    "channel",
    "RMSE",
    "rel. RMSE",
    "bias",
    "max abs",
    "max rel",
    "PSNR (dB)",
    "PSNR log (dB)",
];

const METRIC_KEYS: [&str; 7] = [
    "rmse",
    "rel_rmse",
    "bias",
    "max_abs",
    "max_rel",
    "psnr_db",
    "psnr_log_db",
];

fn metric_cells(m: &Metrics) -> [Option<f64>; 7] {
    [
        Some(m.rmse),
        Some(m.rel_rmse),
        Some(m.bias),
        Some(m.max_abs),
        Some(m.max_rel),
        m.psnr_db,
        m.psnr_log_db,
    ]
}

fn markdown_line(cells: impl Iterator<Item = String>) -> String {
    let cells: Vec<String> = cells.map(|c| c.replace('|', "\\|")).collect();
    format!("| {} |\n", cells.join(" | "))
}

fn opt_text(text: &Option<String>) -> String {
    text.clone().unwrap_or_else(|| "-".into())
}

/// A shininess or roughness as a user writes it: `80`, `2.5`, `0.25`.
fn number(v: f64) -> String {
    format!("{v}")
}

/// Four significant digits, scientific outside `[1e-3, 1e5)`.
fn short(v: f64) -> String {
    let a = v.abs();
    if v == 0.0 || !v.is_finite() || (1e-3..1e5).contains(&a) {
        let digits = if a >= 1.0 || v == 0.0 || !v.is_finite() {
            3usize.saturating_sub(a.log10().floor().max(0.0) as usize)
        } else {
            3 + (-a.log10()).ceil() as usize
        };
        format!("{v:.digits$}")
    } else {
        format!("{v:.3e}")
    }
}

fn csv_number(v: Option<f64>) -> String {
    match v {
        Some(x) if x.is_finite() => format!("{x}"),
        Some(x) => format!("{x}"),
        None => String::new(),
    }
}

/// A CSV field, quoted when it holds a comma, a quote or a line break.
fn csv_text(text: &str) -> String {
    if text.contains([',', '"', '\n', '\r']) {
        format!("\"{}\"", text.replace('"', "\"\""))
    } else {
        text.to_string()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::compare::compare_maps;
    use crate::envmap::{EnvMap, Grid};

    fn row() -> Row {
        let y = EnvMap::constant(Grid::equirect(4), [1.0, 1.0, 1.0]);
        let x = EnvMap::constant(Grid::equirect(4), [1.1, 1.1, 1.1]);
        Row::new("a,b.exr".into(), "c.exr".into(), &compare_maps(&y, &x))
    }

    #[test]
    fn json_has_the_documented_keys_and_reads_back() {
        let report = Report::new(vec![row()], vec![]);
        let value: serde_json::Value = serde_json::from_str(&report.to_json()).unwrap();
        assert_eq!(value["version"], 1);
        let r = &value["rows"][0];
        for key in ["rmse", "rel_rmse", "bias", "max_abs", "max_rel", "psnr_db"] {
            assert!(r[key].is_number(), "{key}: {r}");
            assert!(r["luminance"][key].is_number(), "{key}");
        }
        assert!(r["kind"].is_null() && r["shininess"].is_null());
        assert!(r.get("method").is_none());
        // serde_json parses floats to within an ulp, not always exactly.
        let back: Report = serde_json::from_str(&report.to_json()).unwrap();
        assert_eq!(back.rows[0].reference, report.rows[0].reference);
        let (a, b) = (back.rows[0].pooled, report.rows[0].pooled);
        assert!((a.max_rel - b.max_rel).abs() < 1e-15);
        assert_eq!(a.psnr_db.is_some(), b.psnr_db.is_some());
    }

    #[test]
    fn csv_quotes_and_has_five_lines_per_row() {
        let csv = Report::new(vec![row()], vec![]).to_csv();
        let lines: Vec<&str> = csv.lines().collect();
        assert_eq!(lines.len(), 6);
        assert!(lines[0].starts_with("reference,candidate,kind,shininess,channel,rmse,"));
        assert!(
            lines[4].starts_with("\"a,b.exr\",c.exr,,,RGB,"),
            "{}",
            lines[4]
        );
    }

    #[test]
    fn phong_tables_keep_their_columns_and_ggx_rows_add_the_lobe() {
        let mut phong = row();
        phong.kind = Some("reflection".into());
        phong.set_lobe(Some(80.0), None);
        let mut ggx = row();
        ggx.kind = Some("reflection".into());
        ggx.set_lobe(None, Some(0.25));
        assert_eq!(
            (phong.lobe.as_deref(), ggx.lobe.as_deref()),
            (Some("phong"), Some("ggx"))
        );
        assert_eq!(
            (phong.label().as_str(), ggx.label().as_str()),
            ("reflection s=80", "reflection r=0.25")
        );
        let first = |text: String| text.lines().next().unwrap().to_string();
        let only_phong = Report::new(vec![phong.clone()], vec![]);
        assert_eq!(
            first(only_phong.to_csv()),
            "reference,candidate,kind,shininess,channel,rmse,rel_rmse,bias,max_abs,max_rel,psnr_db,psnr_log_db"
        );
        assert!(first(only_phong.to_markdown())
            .starts_with("| reference | candidate | kind | s | channel |"));
        let only_ggx = Report::new(vec![ggx.clone()], vec![]);
        assert!(first(only_ggx.to_markdown())
            .starts_with("| reference | candidate | kind | lobe | roughness | channel |"));
        assert!(only_ggx
            .to_markdown()
            .contains("| reflection | ggx | 0.25 | RGB |"));
        let both = Report::new(vec![phong, ggx], vec![]);
        assert!(first(both.to_markdown()).contains("| kind | lobe | s / roughness | channel |"));
        let csv = both.to_csv();
        assert!(csv.starts_with("reference,candidate,kind,lobe,shininess,roughness,channel,"));
        // Pooled lines: Phong s=80 then GGX r=0.25, each in its own column.
        let pooled: Vec<&str> = csv.lines().filter(|l| l.contains(",RGB,")).collect();
        assert!(pooled[0].contains(",reflection,phong,80,,RGB,"), "{csv}");
        assert!(pooled[1].contains(",reflection,ggx,,0.25,RGB,"), "{csv}");
    }

    #[test]
    fn short_numbers() {
        assert_eq!(short(0.1), "0.1000");
        assert_eq!(short(12.345), "12.35");
        assert_eq!(short(1234.4), "1234");
        assert_eq!(short(0.0), "0.000");
        assert_eq!(short(2e-7), "2.000e-7");
    }
}
