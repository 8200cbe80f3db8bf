//! Log-log line plots as SVG text, for the study's report page and its
//! `plots/` files: the project's own small writer rather than the
//! `plotters` crate. The page needs one kind of plot (log-log, lines with
//! markers, whiskers, reference lines); a writer of our own keeps every
//! element where a test can find it (each point a `class="point"`
//! element with its values as `data-` attributes), writes the same bytes
//! on every machine (coordinates rounded to 0.01 px, no fonts measured,
//! no time stamps) and adds no dependency.
//!
//! ```text
//!  y (decades)                      legend
//!  10^0 |-  o---o                   o mipmap
//!       |         \                 ^ sh
//!  10^-2|- - - - - -^- - 1 %        ...
//!       |            \
//!       +---|-----|-----|--- x (decades)
//! ```
//!
//! Rules: both axes are base-10 logarithmic over whole decades that hold
//! every point, whisker and horizontal line (one decade more each side if
//! that is a single value); each series is a polyline through its points
//! in the given order, each point a marker of the series' shape (shapes
//! differ so that a grey print still tells the methods apart); whiskers
//! are vertical lines from a point's low to its high value with caps;
//! values that are not positive and finite cannot be drawn on a log axis
//! and must be left out by the caller (who says so under the plot).

use std::fmt::Write;

/// Width and height of a plot, in CSS pixels.
pub const WIDTH: f64 = 660.0;
/// See [`WIDTH`].
pub const HEIGHT: f64 = 400.0;
/// The plot box: left, top, right, bottom edges.
pub const BOX: [f64; 4] = [84.0, 40.0, 500.0, 340.0];

/// A marker's shape.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Marker {
    /// A disc.
    Circle,
    /// A square.
    Square,
    /// A triangle, point up.
    Triangle,
    /// A diamond.
    Diamond,
    /// A diagonal cross.
    Cross,
}

/// One plotted value.
#[derive(Clone, Debug, PartialEq)]
pub struct Point {
    /// The x value (> 0).
    pub x: f64,
    /// The y value (> 0).
    pub y: f64,
    /// The whisker's low and high values (> 0), if any.
    pub whisker: Option<(f64, f64)>,
    /// `data-` attributes of the marker (names without the prefix) and of
    /// its whisker.
    pub data: Vec<(String, String)>,
}

/// One line of a plot.
#[derive(Clone, Debug, PartialEq)]
pub struct Series {
    /// The legend's text.
    pub name: String,
    /// CSS colour.
    pub colour: &'static str,
    /// The marker.
    pub marker: Marker,
    /// Its points, joined in this order.
    pub points: Vec<Point>,
}

/// A log-log plot.
#[derive(Clone, Debug, PartialEq)]
pub struct Plot {
    /// The `id` of the `<svg>` element.
    pub id: String,
    /// The title above the box.
    pub title: String,
    /// The x axis' label (with its unit).
    pub x_label: String,
    /// The y axis' label (with its unit).
    pub y_label: String,
    /// Tick labels of the y axis in percent (the value 0.01 is `1 %`).
    pub y_percent: bool,
    /// The lines.
    pub series: Vec<Series>,
    /// Horizontal reference lines: value and label.
    pub h_lines: Vec<(f64, String)>,
    /// Vertical markers (a crossover): value and label.
    pub v_lines: Vec<(f64, String)>,
}

/// The plot as one `<svg>` element (no XML prolog: it is inlined in HTML
/// and is also a valid standalone SVG file).
pub fn render(plot: &Plot) -> String {
    let xs = plot
        .series
        .iter()
        .flat_map(|s| s.points.iter().map(|p| p.x))
        .chain(plot.v_lines.iter().map(|v| v.0));
    let ys = plot
        .series
        .iter()
        .flat_map(|s| {
            s.points.iter().flat_map(|p| {
                [p.y]
                    .into_iter()
                    .chain(p.whisker.into_iter().flat_map(|(a, b)| [a, b]))
            })
        })
        .chain(plot.h_lines.iter().map(|h| h.0));
    let (x0, x1) = decades(xs);
    let (y0, y1) = decades(ys);
    let [left, top, right, bottom] = BOX;
    let px = |x: f64| left + (x.log10() - x0 as f64) / (x1 - x0) as f64 * (right - left);
    let py = |y: f64| bottom - (y.log10() - y0 as f64) / (y1 - y0) as f64 * (bottom - top);

    let mut s = String::new();
    let _ = writeln!(
        s,
        "<svg xmlns=\"http://www.w3.org/2000/svg\" id=\"{}\" class=\"plot\" width=\"{WIDTH}\" height=\"{HEIGHT}\" \
         viewBox=\"0 0 {WIDTH} {HEIGHT}\" role=\"img\" aria-label=\"{}\" \
         style=\"font-family: 'DejaVu Sans', Helvetica, Arial, sans-serif; font-size: 13px\">",
        escape(&plot.id),
        escape(&plot.title)
    );
    let _ = writeln!(s, "<title>{}</title>", escape(&plot.title));
    let _ = writeln!(
        s,
        "<rect x=\"0\" y=\"0\" width=\"{WIDTH}\" height=\"{HEIGHT}\" fill=\"#ffffff\"/>"
    );
    let _ = writeln!(
        s,
        "<rect class=\"plot-area\" x=\"{}\" y=\"{}\" width=\"{}\" height=\"{}\" fill=\"#ffffff\" stroke=\"#000000\" stroke-width=\"1\"/>",
        f(left),
        f(top),
        f(right - left),
        f(bottom - top)
    );
    let _ = writeln!(
        s,
        "<text x=\"{}\" y=\"22\" text-anchor=\"middle\" style=\"font-size: 15px; font-weight: bold\">{}</text>",
        f((left + right) / 2.0),
        escape(&plot.title)
    );
    // Grid lines and ticks: each decade labelled, 2..9 as minor ticks.
    for k in x0..=x1 {
        let x = px(10f64.powi(k));
        let _ = writeln!(
            s,
            "<line class=\"grid\" x1=\"{0}\" y1=\"{1}\" x2=\"{0}\" y2=\"{2}\" stroke=\"#d0d0d0\" stroke-width=\"1\"/>",
            f(x),
            f(top),
            f(bottom)
        );
        let _ = writeln!(
            s,
            "<text x=\"{}\" y=\"{}\" text-anchor=\"middle\">{}</text>",
            f(x),
            f(bottom + 18.0),
            tick_label(k, false)
        );
        if k < x1 {
            for m in 2..10 {
                let x = px(m as f64 * 10f64.powi(k));
                let _ = writeln!(
                    s,
                    "<line x1=\"{0}\" y1=\"{1}\" x2=\"{0}\" y2=\"{2}\" stroke=\"#000000\" stroke-width=\"1\"/>",
                    f(x),
                    f(bottom),
                    f(bottom - 4.0)
                );
            }
        }
    }
    for k in y0..=y1 {
        let y = py(10f64.powi(k));
        let _ = writeln!(
            s,
            "<line class=\"grid\" x1=\"{1}\" y1=\"{0}\" x2=\"{2}\" y2=\"{0}\" stroke=\"#d0d0d0\" stroke-width=\"1\"/>",
            f(y),
            f(left),
            f(right)
        );
        let _ = writeln!(
            s,
            "<text x=\"{}\" y=\"{}\" text-anchor=\"end\">{}</text>",
            f(left - 6.0),
            f(y + 4.5),
            tick_label(k, plot.y_percent)
        );
        if k < y1 {
            for m in 2..10 {
                let y = py(m as f64 * 10f64.powi(k));
                let _ = writeln!(
                    s,
                    "<line x1=\"{1}\" y1=\"{0}\" x2=\"{2}\" y2=\"{0}\" stroke=\"#000000\" stroke-width=\"1\"/>",
                    f(y),
                    f(left),
                    f(left + 4.0)
                );
            }
        }
    }
    let _ = writeln!(
        s,
        "<text x=\"{}\" y=\"{}\" text-anchor=\"middle\">{}</text>",
        f((left + right) / 2.0),
        f(bottom + 42.0),
        escape(&plot.x_label)
    );
    let _ = writeln!(
        s,
        "<text x=\"0\" y=\"0\" text-anchor=\"middle\" transform=\"translate(18 {}) rotate(-90)\">{}</text>",
        f((top + bottom) / 2.0),
        escape(&plot.y_label)
    );
    for (value, label) in &plot.h_lines {
        let y = py(*value);
        let _ = writeln!(
            s,
            "<line class=\"reference-line\" data-value=\"{}\" x1=\"{}\" y1=\"{2}\" x2=\"{3}\" y2=\"{2}\" stroke=\"#c00000\" stroke-width=\"1.5\" stroke-dasharray=\"6 4\"/>",
            value,
            f(left),
            f(y),
            f(right)
        );
        let _ = writeln!(
            s,
            "<text x=\"{}\" y=\"{}\" text-anchor=\"end\" fill=\"#c00000\">{}</text>",
            f(right - 4.0),
            f(y - 5.0),
            escape(label)
        );
    }
    for (n, (value, label)) in plot.v_lines.iter().enumerate() {
        let x = px(*value);
        let _ = writeln!(
            s,
            "<line class=\"crossover-line\" data-value=\"{}\" x1=\"{1}\" y1=\"{2}\" x2=\"{1}\" y2=\"{3}\" stroke=\"#555555\" stroke-width=\"1.5\" stroke-dasharray=\"2 3\"/>",
            value,
            f(x),
            f(top),
            f(bottom)
        );
        let _ = writeln!(
            s,
            "<text x=\"{}\" y=\"{}\" fill=\"#333333\">{}</text>",
            f(x + 4.0),
            f(top + 16.0 + 16.0 * n as f64),
            escape(label)
        );
    }
    for series in &plot.series {
        let _ = writeln!(
            s,
            "<g class=\"series\" data-series=\"{}\" stroke=\"{c}\" fill=\"{c}\">",
            escape(&series.name),
            c = series.colour
        );
        if series.points.len() > 1 {
            let points: Vec<String> = series
                .points
                .iter()
                .map(|p| format!("{},{}", f(px(p.x)), f(py(p.y))))
                .collect();
            let _ = writeln!(
                s,
                "<polyline points=\"{}\" fill=\"none\" stroke-width=\"2\"/>",
                points.join(" ")
            );
        }
        for p in &series.points {
            let data = data_attributes(&p.data);
            let (x, y) = (px(p.x), py(p.y));
            if let Some((lo, hi)) = p.whisker {
                let (ylo, yhi) = (py(lo), py(hi));
                let _ = writeln!(
                    s,
                    "<path class=\"whisker\"{data} data-low=\"{lo}\" data-high=\"{hi}\" d=\"M{0} {1}V{2}M{3} {1}H{4}M{3} {2}H{4}\" fill=\"none\" stroke-width=\"1.5\"/>",
                    f(x),
                    f(ylo),
                    f(yhi),
                    f(x - 4.0),
                    f(x + 4.0)
                );
            }
            let _ = writeln!(
                s,
                "{}",
                marker(series.marker, x, y, &format!(" class=\"point\"{data}"))
            );
        }
        let _ = writeln!(s, "</g>");
    }
    // Legend, right of the box.
    let lx = right + 18.0;
    for (n, series) in plot.series.iter().enumerate() {
        let y = top + 12.0 + 22.0 * n as f64;
        let _ = writeln!(
            s,
            "<g class=\"legend\" stroke=\"{c}\" fill=\"{c}\"><line x1=\"{x1}\" y1=\"{y}\" x2=\"{x2}\" y2=\"{y}\" stroke-width=\"2\"/>{m}</g>",
            x1 = f(lx),
            y = f(y),
            x2 = f(lx + 28.0),
            m = marker(series.marker, lx + 14.0, y, ""),
            c = series.colour
        );
        let _ = writeln!(
            s,
            "<text x=\"{}\" y=\"{}\">{}</text>",
            f(lx + 36.0),
            f(y + 4.5),
            escape(&series.name)
        );
    }
    s.push_str("</svg>\n");
    s
}

/// The whole decades `(lo, hi)` holding every positive finite value
/// (`(0, 1)` for none; one more each side around a single decade).
fn decades(values: impl Iterator<Item = f64>) -> (i32, i32) {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for v in values.filter(|v| v.is_finite() && *v > 0.0) {
        lo = lo.min(v.log10());
        hi = hi.max(v.log10());
    }
    if !lo.is_finite() {
        return (0, 1);
    }
    let (a, b) = (lo.floor() as i32, hi.ceil() as i32);
    if a == b {
        (a - 1, b + 1)
    } else {
        (a, b)
    }
}

/// `10^k` as a tick label: `0.001`, `1`, `1000`, `1e6`; in percent
/// (`0.01` is `1 %`) when `percent`.
fn tick_label(k: i32, percent: bool) -> String {
    let k = if percent { k + 2 } else { k };
    let number = if (-4..=5).contains(&k) {
        let v = 10f64.powi(k);
        let digits = (-k).max(0) as usize;
        format!("{v:.digits$}")
    } else {
        format!("1e{k}")
    };
    if percent {
        format!("{number} %")
    } else {
        number
    }
}

/// A marker centred at `(x, y)` with extra attributes `attributes`.
fn marker(shape: Marker, x: f64, y: f64, attributes: &str) -> String {
    const R: f64 = 4.5;
    match shape {
        Marker::Circle => format!(
            "<circle{attributes} cx=\"{}\" cy=\"{}\" r=\"{}\"/>",
            f(x),
            f(y),
            f(R)
        ),
        Marker::Square => format!(
            "<rect{attributes} x=\"{}\" y=\"{}\" width=\"{2}\" height=\"{2}\"/>",
            f(x - R * 0.9),
            f(y - R * 0.9),
            f(2.0 * R * 0.9)
        ),
        Marker::Triangle => format!(
            "<polygon{attributes} points=\"{},{} {},{} {},{}\"/>",
            f(x),
            f(y - R * 1.2),
            f(x + R * 1.1),
            f(y + R * 0.8),
            f(x - R * 1.1),
            f(y + R * 0.8)
        ),
        Marker::Diamond => format!(
            "<polygon{attributes} points=\"{},{} {},{} {},{} {},{}\"/>",
            f(x),
            f(y - R * 1.2),
            f(x + R * 1.2),
            f(y),
            f(x),
            f(y + R * 1.2),
            f(x - R * 1.2),
            f(y)
        ),
        Marker::Cross => format!(
            "<path{attributes} d=\"M{} {}L{} {}M{} {}L{} {}\" fill=\"none\" stroke-width=\"2.5\"/>",
            f(x - R),
            f(y - R),
            f(x + R),
            f(y + R),
            f(x - R),
            f(y + R),
            f(x + R),
            f(y - R)
        ),
    }
}

fn data_attributes(data: &[(String, String)]) -> String {
    data.iter()
        .map(|(k, v)| format!(" data-{k}=\"{}\"", escape(v)))
        .collect()
}

/// A coordinate rounded to 0.01 px.
fn f(v: f64) -> String {
    let text = format!("{v:.2}");
    let text = text.trim_end_matches('0').trim_end_matches('.');
    if text == "-0" {
        "0".into()
    } else {
        text.into()
    }
}

/// Text or an attribute value with `& < > " '` escaped.
pub fn escape(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    for c in text.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&#39;"),
            c => out.push(c),
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn decades_hold_every_value() {
        assert_eq!(decades([0.002, 0.3].into_iter()), (-3, 0));
        assert_eq!(decades([1.0].into_iter()), (-1, 1));
        assert_eq!(decades([0.0, -1.0, f64::NAN].into_iter()), (0, 1));
        assert_eq!(decades([10.0, 1000.0].into_iter()), (1, 3));
    }

    #[test]
    fn tick_labels() {
        assert_eq!(tick_label(-2, true), "1 %");
        assert_eq!(tick_label(-4, true), "0.01 %");
        assert_eq!(tick_label(0, false), "1");
        assert_eq!(tick_label(-3, false), "0.001");
        assert_eq!(tick_label(3, false), "1000");
        assert_eq!(tick_label(7, false), "1e7");
    }

    #[test]
    fn a_point_lands_where_its_decades_put_it() {
        // x over [1, 1000] (3 decades), y over [0.01, 1] (2 decades):
        // x = 10 is a third of the way across, y = 0.1 half way up.
        let plot = Plot {
            id: "p".into(),
            title: "t".into(),
            x_label: "x".into(),
            y_label: "y".into(),
            y_percent: false,
            series: vec![Series {
                name: "a".into(),
                colour: "#000000",
                marker: Marker::Circle,
                points: vec![
                    Point {
                        x: 1.0,
                        y: 0.01,
                        whisker: None,
                        data: vec![],
                    },
                    Point {
                        x: 10.0,
                        y: 0.1,
                        whisker: None,
                        data: vec![("k".into(), "v<".into())],
                    },
                    Point {
                        x: 1000.0,
                        y: 1.0,
                        whisker: None,
                        data: vec![],
                    },
                ],
            }],
            h_lines: vec![],
            v_lines: vec![],
        };
        let svg = render(&plot);
        let [l, t, r, b] = BOX;
        let cx = l + (r - l) / 3.0;
        let cy = b - (b - t) / 2.0;
        let want = format!(
            "<circle class=\"point\" data-k=\"v&lt;\" cx=\"{}\" cy=\"{}\" r=\"4.5\"/>",
            f(cx),
            f(cy)
        );
        assert!(svg.contains(&want), "{want}\n{svg}");
        assert_eq!(f(cx), "222.67");
    }
}
