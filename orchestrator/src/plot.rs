//! Small SVG plots for reports (no plotting dependency needed for line charts
//! with error bars and histograms). Every function takes plain data: the
//! plots know neither the studies nor the models.
//!
//! Every figure written to disk goes through [`write_figure`], which writes
//! the SVG and a PNG beside it, rasterised by resvg (pure Rust) with an
//! embedded DejaVu Sans, so no system font is needed and the PNG looks the
//! same on every machine.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::sync::{Arc, OnceLock};

use crate::partitions::ModeShapes;

/// (x, mean, std) of one cell.
pub type Point = (f64, f64, f64);
/// A named series of points.
pub type Series = (String, Vec<Point>);

const COLORS: [&str; 8] = [
    "#1f77b4", "#d62728", "#2ca02c", "#ff7f0e", "#9467bd", "#8c564b", "#e377c2", "#17becf",
];

struct Frame {
    w: f64,
    h: f64,
    ml: f64,
    mr: f64,
    mt: f64,
    mb: f64,
    x0: f64,
    x1: f64,
    y0: f64,
    y1: f64,
}

impl Frame {
    fn px(&self, x: f64) -> f64 {
        self.ml + (x - self.x0) / (self.x1 - self.x0).max(1e-300) * (self.w - self.ml - self.mr)
    }
    fn py(&self, y: f64) -> f64 {
        self.h
            - self.mb
            - (y - self.y0) / (self.y1 - self.y0).max(1e-300) * (self.h - self.mt - self.mb)
    }
    /// Legend entry `k` (a coloured line and its name) right of the frame.
    fn legend(&self, s: &mut String, k: usize, col: &str, name: &str) {
        let ly = self.mt + 16.0 * (k as f64 + 1.0);
        let (xa, xb, xt) = (
            self.w - self.mr + 10.0,
            self.w - self.mr + 30.0,
            self.w - self.mr + 35.0,
        );
        let _ = writeln!(
            s,
            r#"<line x1="{xa:.1}" x2="{xb:.1}" y1="{ly:.1}" y2="{ly:.1}" stroke="{col}" stroke-width="2"/><text x="{xt:.1}" y="{:.1}">{name}</text>"#,
            ly + 4.0
        );
    }

    fn open(&self, title: &str, xlabel: &str, ylabel: &str) -> String {
        self.open_with(title, xlabel, ylabel, true)
    }

    /// Canvas, frame, y grid, title and axis labels; numeric x ticks if `x_ticks`.
    fn open_with(&self, title: &str, xlabel: &str, ylabel: &str, x_ticks: bool) -> String {
        let mut s = String::new();
        let _ = writeln!(
            s,
            r#"<svg xmlns="http://www.w3.org/2000/svg" width="{}" height="{}" font-family="sans-serif" font-size="12">"#,
            self.w, self.h
        );
        let _ = writeln!(s, r#"<rect width="100%" height="100%" fill="white"/>"#);
        let _ = writeln!(
            s,
            r#"<rect x="{}" y="{}" width="{}" height="{}" fill="none" stroke="black"/>"#,
            self.ml,
            self.mt,
            self.w - self.ml - self.mr,
            self.h - self.mt - self.mb
        );
        // No grid where a range is undefined (e.g. a sweep whose runs all
        // failed has no finite value to scale by): never a NaN coordinate.
        let finite = [self.x0, self.x1, self.y0, self.y1]
            .iter()
            .all(|v| v.is_finite());
        for k in (0..=5).filter(|_| finite) {
            let x = self.x0 + (self.x1 - self.x0) * k as f64 / 5.0;
            let y = self.y0 + (self.y1 - self.y0) * k as f64 / 5.0;
            if x_ticks {
                let _ = writeln!(
                    s,
                    r#"<text x="{:.1}" y="{:.1}" text-anchor="middle">{}</text>"#,
                    self.px(x),
                    self.h - self.mb + 16.0,
                    fmt(x)
                );
            }
            let _ = writeln!(
                s,
                r##"<line x1="{:.1}" x2="{:.1}" y1="{:.1}" y2="{:.1}" stroke="#eee"/><text x="{:.1}" y="{:.1}" text-anchor="end">{}</text>"##,
                self.ml,
                self.w - self.mr,
                self.py(y),
                self.py(y),
                self.ml - 5.0,
                self.py(y) + 4.0,
                fmt(y)
            );
        }
        let _ = writeln!(
            s,
            r#"<text x="{:.1}" y="18" text-anchor="middle">{title}</text>"#,
            self.w / 2.0
        );
        let _ = writeln!(
            s,
            r#"<text x="{:.1}" y="{:.1}" text-anchor="middle">{xlabel}</text>"#,
            (self.ml + self.w - self.mr) / 2.0,
            self.h - 8.0
        );
        let _ = writeln!(
            s,
            r#"<text x="14" y="{0:.1}" transform="rotate(-90 14 {0:.1})" text-anchor="middle">{ylabel}</text>"#,
            self.h / 2.0
        );
        s
    }
}

/// A vertical error bar, or nothing where it would have no length (a
/// zero-length stroke is degenerate for rasterisers).
fn vbar(x: f64, ya: f64, yb: f64, col: &str) -> String {
    if (ya - yb).abs() < 0.05 || !(ya.is_finite() && yb.is_finite()) {
        return String::new();
    }
    format!(r#"<line x1="{x:.1}" x2="{x:.1}" y1="{ya:.1}" y2="{yb:.1}" stroke="{col}"/>"#)
}

fn fmt(v: f64) -> String {
    if v.abs() >= 1000.0 || (v != 0.0 && v.abs() < 0.01) {
        format!("{v:.2e}")
    } else {
        format!("{v:.3}")
            .trim_end_matches('0')
            .trim_end_matches('.')
            .to_owned()
    }
}

/// Series of (x, mean, std) points with error bars, one line per series.
#[must_use]
pub fn mean_std_series(title: &str, xlabel: &str, ylabel: &str, series: Vec<Series>) -> String {
    let pts: Vec<&(f64, f64, f64)> = series.iter().flat_map(|s| &s.1).collect();
    let (x0, x1) = pts
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), p| {
            (a.min(p.0), b.max(p.0))
        });
    let (y0, y1) = pts
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), p| {
            (a.min(p.1 - p.2), b.max(p.1 + p.2))
        });
    let pad = (y1 - y0).abs().max(1e-6) * 0.08;
    let f = Frame {
        w: 720.0,
        h: 460.0,
        ml: 70.0,
        mr: 130.0,
        mt: 30.0,
        mb: 45.0,
        x0,
        x1: if x1 > x0 { x1 } else { x0 + 1.0 },
        y0: y0 - pad,
        y1: y1 + pad,
    };
    let mut s = f.open(title, xlabel, ylabel);
    for (k, (name, mut p)) in series.into_iter().enumerate() {
        p.sort_by(|a, b| a.0.total_cmp(&b.0));
        let col = COLORS[k % COLORS.len()];
        let path: String = p
            .iter()
            .enumerate()
            .map(|(i, q)| {
                format!(
                    "{}{:.1},{:.1} ",
                    if i == 0 { "M" } else { "L" },
                    f.px(q.0),
                    f.py(q.1)
                )
            })
            .collect();
        if p.len() > 1 {
            let _ = writeln!(
                s,
                r#"<path d="{path}" fill="none" stroke="{col}" stroke-width="1.6"/>"#
            );
        }
        for q in &p {
            let (x, ya, yb) = (f.px(q.0), f.py(q.1 - q.2), f.py(q.1 + q.2));
            let _ = writeln!(
                s,
                r#"{}<circle cx="{x:.1}" cy="{:.1}" r="3" fill="{col}"/>"#,
                vbar(x, ya, yb, col),
                f.py(q.1)
            );
        }
        f.legend(&mut s, k, col, &name);
    }
    s.push_str("</svg>\n");
    s
}

/// Histogram with about √n bins.
#[must_use]
pub fn histogram(v: &[f64], xlabel: &str) -> String {
    let (lo, hi) = v
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &x| {
            (a.min(x), b.max(x))
        });
    let bins = ((v.len() as f64).sqrt().ceil() as usize).clamp(1, 40);
    let width = if hi > lo {
        (hi - lo) / bins as f64
    } else {
        1.0
    };
    let mut counts = vec![0usize; bins];
    for &x in v {
        let k = (((x - lo) / width) as usize).min(bins - 1);
        counts[k] += 1;
    }
    let cmax = *counts.iter().max().unwrap_or(&1) as f64;
    let f = Frame {
        w: 640.0,
        h: 400.0,
        ml: 60.0,
        mr: 20.0,
        mt: 30.0,
        mb: 45.0,
        x0: lo,
        x1: lo + width * bins as f64,
        y0: 0.0,
        y1: cmax * 1.05,
    };
    let mut s = f.open(&format!("histogram of {} runs", v.len()), xlabel, "runs");
    // Empty bins draw nothing (a zero-height rectangle is invalid SVG for
    // the rasteriser).
    for (k, &c) in counts.iter().enumerate().filter(|(_, &c)| c > 0) {
        let xa = f.px(lo + width * k as f64);
        let xb = f.px(lo + width * (k + 1) as f64);
        let _ = writeln!(
            s,
            r##"<rect x="{xa:.1}" y="{:.1}" width="{:.1}" height="{:.1}" fill="#1f77b4" stroke="white"/>"##,
            f.py(c as f64),
            (xb - xa).max(0.5),
            f.py(0.0) - f.py(c as f64)
        );
    }
    s.push_str("</svg>\n");
    s
}

/// Mean IM (±1 std) for each value of one axis (categorical x), e.g. IM vs
/// roughness class: `(value, mean, std)`.
#[must_use]
pub fn mean_std_by_value(axis: &str, groups: &[(String, f64, f64)]) -> String {
    let n = groups.len().max(1);
    let lo = groups
        .iter()
        .map(|g| g.1 - g.2.max(0.0))
        .fold(f64::INFINITY, f64::min);
    let hi = groups
        .iter()
        .map(|g| g.1 + g.2.max(0.0))
        .fold(f64::NEG_INFINITY, f64::max);
    let pad = (hi - lo).abs().max(1e-6) * 0.1;
    let f = Frame {
        w: 640.0,
        h: 420.0,
        ml: 70.0,
        mr: 20.0,
        mt: 30.0,
        mb: 45.0,
        x0: -0.5,
        x1: n as f64 - 0.5,
        y0: (lo - pad).min(0.0),
        y1: hi + pad,
    };
    let mut s = f.open_with(
        &format!("mean impact factor ± 1 std by {axis}"),
        axis,
        "IM (deflection)",
        false,
    );
    for (i, (v, mean, std)) in groups.iter().enumerate() {
        let x = f.px(i as f64);
        let sd = if std.is_finite() { *std } else { 0.0 };
        let _ = writeln!(
            s,
            r##"{}<circle cx="{x:.1}" cy="{:.1}" r="4" fill="#1f77b4"/><text x="{x:.1}" y="{:.1}" text-anchor="middle">{}</text>"##,
            vbar(x, f.py(mean - sd), f.py(mean + sd), "#1f77b4"),
            f.py(*mean),
            f.h - f.mb + 16.0,
            v.trim_matches('"')
        );
    }
    s.push_str("</svg>\n");
    s
}

/// Dynamic and static deflection at the response point against the front-axle position.
#[must_use]
pub fn deflection_history(x: &[f64], dynamic: &[f64], stat: &[f64]) -> String {
    let (x0, x1) = x
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| {
            (a.min(v), b.max(v))
        });
    let all = dynamic
        .iter()
        .chain(stat)
        .copied()
        .filter(|v| v.is_finite());
    let (lo, hi) = all.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
        (a.min(v), b.max(v))
    });
    let pad = (hi - lo).abs().max(1e-9) * 0.08;
    let f = Frame {
        w: 720.0,
        h: 420.0,
        ml: 80.0,
        mr: 110.0,
        mt: 30.0,
        mb: 45.0,
        x0,
        x1: if x1 > x0 { x1 } else { x0 + 1.0 },
        y0: lo - pad,
        y1: hi + pad,
    };
    let mut s = f.open(
        "deflection at the response point (positive downward)",
        "front axle position (m)",
        "deflection (m)",
    );
    for (k, (series, name)) in [(dynamic, "dynamic"), (stat, "static")]
        .into_iter()
        .enumerate()
    {
        let col = COLORS[k];
        let step = (series.len() / 2000).max(1);
        let path: String = (0..series.len())
            .step_by(step)
            .filter(|&i| series[i].is_finite())
            .enumerate()
            .map(|(j, i)| {
                format!(
                    "{}{:.1},{:.1} ",
                    if j == 0 { "M" } else { "L" },
                    f.px(x[i]),
                    f.py(series[i])
                )
            })
            .collect();
        let _ = writeln!(
            s,
            r#"<path d="{path}" fill="none" stroke="{col}" stroke-width="1.4"/>"#
        );
        f.legend(&mut s, k, col, name);
    }
    s.push_str("</svg>\n");
    s
}

/// Mode shapes of a deck model: one panel per mode, the vertical component
/// along every deck line (normalised to the largest |w| of the mode),
/// titled with its frequency and type.
#[must_use]
pub fn mode_shapes(m: &ModeShapes, types: &[String], count: usize) -> String {
    let count = count.min(m.shapes.len());
    let length =
        m.stations_m.last().copied().unwrap_or(1.0) - m.stations_m.first().copied().unwrap_or(0.0);
    let (pw, ph) = (720.0, 200.0);
    let mut s = format!(
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{pw}" height="{}" font-family="sans-serif" font-size="12">"#,
        ph * count as f64
    );
    s.push('\n');
    for j in 0..count {
        let shape = &m.shapes[j];
        let wmax = shape
            .iter()
            .flatten()
            .map(|w| w.abs())
            .fold(1e-300, f64::max);
        let f = Frame {
            w: pw,
            h: ph,
            ml: 60.0,
            mr: 150.0,
            mt: 28.0,
            mb: 40.0,
            x0: 0.0,
            x1: length,
            y0: -1.1,
            y1: 1.1,
        };
        let title = format!(
            "mode {}: {:.3} Hz, {}",
            j + 1,
            m.frequencies_hz[j],
            types.get(j).map_or("", String::as_str)
        );
        let panel = f.open(&title, "station along the reference line (m)", "w / max|w|");
        s.push_str(&panel.replacen("<svg ", &format!(r#"<svg y="{}" "#, ph * j as f64), 1));
        for (line, &y) in m.line_offsets_m.iter().enumerate() {
            let col = COLORS[line % COLORS.len()];
            let path: String = m
                .stations_m
                .iter()
                .zip(&shape[line])
                .enumerate()
                .map(|(k, (&x, &w))| {
                    format!(
                        "{}{:.1},{:.1} ",
                        if k == 0 { "M" } else { "L" },
                        f.px(x),
                        f.py(w / wmax)
                    )
                })
                .collect();
            let _ = writeln!(
                s,
                r#"<path d="{path}" fill="none" stroke="{col}" stroke-width="1.4"/>"#
            );
            f.legend(&mut s, line, col, &format!("line y = {y:.2} m"));
        }
        s.push_str("</svg>\n");
    }
    s.push_str("</svg>\n");
    s
}

/// DejaVu Sans (Bitstream Vera licence, `assets/DejaVuSans-LICENSE.txt`): the
/// one font of every rasterised figure; `sans-serif` resolves to it.
const FONT_TTF: &[u8] = include_bytes!("../assets/DejaVuSans.ttf");

/// Pixels per SVG user unit of the PNGs (2: sharp on high-density screens).
pub const PNG_SCALE: f32 = 2.0;

fn raster_options() -> &'static resvg::usvg::Options<'static> {
    static OPTIONS: OnceLock<resvg::usvg::Options<'static>> = OnceLock::new();
    OPTIONS.get_or_init(|| {
        let mut db = resvg::usvg::fontdb::Database::new();
        db.load_font_data(FONT_TTF.to_vec());
        let family = db.faces().next().map(|f| f.families[0].0.clone());
        if let Some(family) = family {
            db.set_sans_serif_family(family.clone());
            db.set_serif_family(family.clone());
            db.set_monospace_family(family);
        }
        resvg::usvg::Options {
            fontdb: Arc::new(db),
            font_family: "DejaVu Sans".into(),
            ..resvg::usvg::Options::default()
        }
    })
}

/// Rasterises an SVG document to PNG bytes at `scale` pixels per user unit.
pub fn rasterise(svg: &str, scale: f32) -> std::io::Result<Vec<u8>> {
    let tree = resvg::usvg::Tree::from_str(svg, raster_options())
        .map_err(|e| std::io::Error::other(format!("SVG not readable: {e}")))?;
    let size = tree.size().to_int_size().scale_by(scale).ok_or_else(|| {
        std::io::Error::other(format!("SVG of size {:?} cannot be scaled", tree.size()))
    })?;
    let mut pixmap = resvg::tiny_skia::Pixmap::new(size.width(), size.height())
        .ok_or_else(|| std::io::Error::other(format!("empty or huge figure: {size:?}")))?;
    pixmap.fill(resvg::tiny_skia::Color::WHITE);
    resvg::render(
        &tree,
        resvg::tiny_skia::Transform::from_scale(scale, scale),
        &mut pixmap.as_mut(),
    );
    pixmap.encode_png().map_err(std::io::Error::other)
}

/// Writes `svg` to `path_svg` and its rasterised twin (`.png`, same stem)
/// beside it; returns the PNG's path. Every module that writes a figure
/// calls this, so that every SVG has its PNG.
pub fn write_figure(path_svg: &Path, svg: &str) -> std::io::Result<PathBuf> {
    std::fs::write(path_svg, svg)?;
    let png = path_svg.with_extension("png");
    std::fs::write(&png, rasterise(svg, PNG_SCALE)?)?;
    Ok(png)
}

/// Text for SVG/HTML: `&`, `<`, `>` and quotes escaped.
#[must_use]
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

/// One line of a [`lines`] chart.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Line {
    /// Legend entry.
    pub name: String,
    /// Abscissae.
    pub x: Vec<f64>,
    /// Ordinates (non-finite values leave a gap).
    pub y: Vec<f64>,
    /// Dashed stroke (e.g. a static reference).
    pub dashed: bool,
    /// Draw the points as dots instead of a line (data against a fit).
    pub dots: bool,
}

/// A horizontal reference line (a code value, a limit): name and ordinate.
pub type Level = (String, f64);

/// A padded range of finite values (a unit range around a constant).
fn range_of(values: impl Iterator<Item = f64>, pad: f64) -> (f64, f64) {
    let (lo, hi) = values
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
            (a.min(v), b.max(v))
        });
    if !lo.is_finite() {
        return (0.0, 1.0);
    }
    if hi - lo <= 1e-300 + 1e-12 * hi.abs().max(lo.abs()) {
        let d = if lo == 0.0 { 1.0 } else { 0.1 * lo.abs() };
        return (lo - d, hi + d);
    }
    let p = (hi - lo) * pad;
    (lo - p, hi + p)
}

/// Widens `(lo, hi)` to five equal intervals of a round step (1, 2, 2.5 or
/// 5 × 10ᵏ), so that the y ticks read as round numbers.
fn nice(lo: f64, hi: f64) -> (f64, f64) {
    if !(hi > lo && lo.is_finite() && hi.is_finite()) {
        return (lo, hi);
    }
    let raw = (hi - lo) / 5.0;
    let mag = 10f64.powf(raw.log10().floor());
    for m in [1.0, 2.0, 2.5, 5.0, 10.0, 20.0] {
        let step = m * mag;
        let a = (lo / step).floor() * step;
        if a + 5.0 * step >= hi - 1e-9 * step {
            return (a, a + 5.0 * step);
        }
    }
    (lo, hi)
}

/// A path through the finite points, decimated to at most ~4000 vertices.
fn polyline(f: &Frame, x: &[f64], y: &[f64]) -> String {
    let n = x.len().min(y.len());
    let step = (n / 4000).max(1);
    let mut d = String::new();
    let mut pen_down = false;
    let mut vertices = 0;
    for i in (0..n).step_by(step) {
        if !(x[i].is_finite() && y[i].is_finite()) {
            pen_down = false;
            continue;
        }
        let _ = write!(
            d,
            "{}{:.1},{:.1} ",
            if pen_down { "L" } else { "M" },
            f.px(x[i]),
            f.py(y[i])
        );
        pen_down = true;
        vertices += 1;
    }
    if vertices < 2 {
        d.clear();
    }
    d
}

/// Horizontal reference lines across the frame, labelled at the right end.
fn levels(s: &mut String, f: &Frame, levels: &[Level]) {
    for (k, (name, y)) in levels.iter().enumerate() {
        if !(y.is_finite() && *y >= f.y0 && *y <= f.y1) {
            continue;
        }
        let col = LEVEL_COLORS[k % LEVEL_COLORS.len()];
        let py = f.py(*y);
        let _ = writeln!(
            s,
            r#"<line x1="{:.1}" x2="{:.1}" y1="{py:.1}" y2="{py:.1}" stroke="{col}" stroke-width="1.2" stroke-dasharray="6 3"/><text x="{:.1}" y="{:.1}" fill="{col}" font-size="10">{}</text>"#,
            f.ml,
            f.w - f.mr,
            f.w - f.mr + 4.0,
            py + 3.0,
            escape(&format!("{name} {y:.3}"))
        );
    }
}

const LEVEL_COLORS: [&str; 5] = ["#555555", "#8c564b", "#e377c2", "#7f7f7f", "#bcbd22"];

/// A line chart: several named lines against a common abscissa, optional
/// horizontal reference levels.
#[must_use]
pub fn lines(title: &str, xlabel: &str, ylabel: &str, series: &[Line], refs: &[Level]) -> String {
    // Dots on the frame's edge would be half hidden: pad x when there are dots.
    let x_pad = if series.iter().any(|l| l.dots) {
        0.03
    } else {
        0.0
    };
    let (x0, x1) = range_of(series.iter().flat_map(|l| l.x.iter().copied()), x_pad);
    let (y0, y1) = range_of(
        series
            .iter()
            .flat_map(|l| l.y.iter().copied())
            .chain(refs.iter().map(|r| r.1)),
        0.04,
    );
    let (y0, y1) = nice(y0, y1);
    let f = Frame {
        w: 760.0,
        h: 400.0,
        ml: 80.0,
        mr: 170.0,
        mt: 30.0,
        mb: 45.0,
        x0,
        x1,
        y0,
        y1,
    };
    let mut s = f.open(&escape(title), &escape(xlabel), &escape(ylabel));
    for (k, l) in series.iter().enumerate() {
        let col = COLORS[k % COLORS.len()];
        let dash = if l.dashed {
            r#" stroke-dasharray="5 3""#
        } else {
            ""
        };
        if l.dots {
            for (&x, &y) in l.x.iter().zip(&l.y) {
                if x.is_finite() && y.is_finite() {
                    let _ = writeln!(
                        s,
                        r#"<circle cx="{:.1}" cy="{:.1}" r="2.4" fill="{col}" fill-opacity="0.75"/>"#,
                        f.px(x),
                        f.py(y)
                    );
                }
            }
        } else {
            let d = polyline(&f, &l.x, &l.y);
            if !d.is_empty() {
                let _ = writeln!(
                    s,
                    r#"<path d="{d}" fill="none" stroke="{col}" stroke-width="1.4"{dash}/>"#
                );
            }
        }
        f.legend(&mut s, k, col, &escape(&l.name));
    }
    levels(&mut s, &f, refs);
    s.push_str("</svg>\n");
    s
}

/// One series of a [`bands`] chart: per abscissa the mean and a band
/// (e.g. mean ± 1 std, or the 5–95 % range).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Band {
    /// Legend entry (e.g. the roughness class).
    pub name: String,
    /// Abscissae (positions 0, 1, … for a categorical axis).
    pub x: Vec<f64>,
    /// Means.
    pub mean: Vec<f64>,
    /// Lower edge of the band.
    pub lo: Vec<f64>,
    /// Upper edge of the band.
    pub hi: Vec<f64>,
}

/// Mean lines with shaded bands, one per series, and horizontal reference
/// levels (code provisions). With `categories`, the abscissa is categorical:
/// position `k` is labelled `categories[k]`.
#[must_use]
pub fn bands(
    title: &str,
    xlabel: &str,
    ylabel: &str,
    series: &[Band],
    categories: Option<&[String]>,
    refs: &[Level],
) -> String {
    let (mut x0, mut x1) = range_of(series.iter().flat_map(|b| b.x.iter().copied()), 0.04);
    if let Some(c) = categories {
        (x0, x1) = (-0.5, c.len().max(1) as f64 - 0.5);
    }
    let (y0, y1) = range_of(
        series
            .iter()
            .flat_map(|b| b.lo.iter().chain(&b.hi).chain(&b.mean).copied())
            .chain(refs.iter().map(|r| r.1)),
        0.04,
    );
    let (y0, y1) = nice(y0, y1);
    let f = Frame {
        w: 760.0,
        h: 420.0,
        ml: 70.0,
        mr: 170.0,
        mt: 30.0,
        mb: 45.0,
        x0,
        x1,
        y0,
        y1,
    };
    let mut s = f.open_with(
        &escape(title),
        &escape(xlabel),
        &escape(ylabel),
        categories.is_none(),
    );
    if let Some(c) = categories {
        for (k, name) in c.iter().enumerate() {
            let _ = writeln!(
                s,
                r#"<text x="{:.1}" y="{:.1}" text-anchor="middle">{}</text>"#,
                f.px(k as f64),
                f.h - f.mb + 16.0,
                escape(name)
            );
        }
    }
    for (k, b) in series.iter().enumerate() {
        let col = COLORS[k % COLORS.len()];
        let mut idx: Vec<usize> = (0..b.x.len()).filter(|&i| b.mean[i].is_finite()).collect();
        idx.sort_by(|&i, &j| b.x[i].total_cmp(&b.x[j]));
        if idx.len() > 1 {
            let mut d = String::new();
            for (j, &i) in idx.iter().enumerate() {
                let _ = write!(
                    d,
                    "{}{:.1},{:.1} ",
                    if j == 0 { "M" } else { "L" },
                    f.px(b.x[i]),
                    f.py(b.hi[i])
                );
            }
            for &i in idx.iter().rev() {
                let _ = write!(d, "L{:.1},{:.1} ", f.px(b.x[i]), f.py(b.lo[i]));
            }
            let _ = writeln!(
                s,
                r#"<path d="{d}Z" fill="{col}" fill-opacity="0.18" stroke="none"/>"#
            );
        }
        let xs: Vec<f64> = idx.iter().map(|&i| b.x[i]).collect();
        let ys: Vec<f64> = idx.iter().map(|&i| b.mean[i]).collect();
        let d = polyline(&f, &xs, &ys);
        if !d.is_empty() {
            let _ = writeln!(
                s,
                r#"<path d="{d}" fill="none" stroke="{col}" stroke-width="1.8"/>"#
            );
        }
        for &i in &idx {
            let _ = writeln!(
                s,
                r#"{}<circle cx="{:.1}" cy="{:.1}" r="3.2" fill="{col}"/>"#,
                vbar(f.px(b.x[i]), f.py(b.lo[i]), f.py(b.hi[i]), col),
                f.px(b.x[i]),
                f.py(b.mean[i])
            );
        }
        f.legend(&mut s, k, col, &escape(&b.name));
    }
    levels(&mut s, &f, refs);
    s.push_str("</svg>\n");
    s
}

/// Histogram with about √n bins and vertical marks (e.g. code values).
#[must_use]
pub fn histogram_marked(v: &[f64], xlabel: &str, marks: &[Level]) -> String {
    let finite: Vec<f64> = v.iter().copied().filter(|x| x.is_finite()).collect();
    let (lo, hi) = range_of(
        finite
            .iter()
            .copied()
            .chain(marks.iter().map(|m| m.1).filter(|m| m.is_finite())),
        0.03,
    );
    let bins = ((finite.len() as f64).sqrt().ceil() as usize).clamp(1, 40);
    let width = (hi - lo) / bins as f64;
    let mut counts = vec![0usize; bins];
    for &x in &finite {
        counts[(((x - lo) / width) as usize).min(bins - 1)] += 1;
    }
    let cmax = counts.iter().copied().max().unwrap_or(1).max(1) as f64;
    let (_, ymax) = nice(0.0, cmax * 1.1);
    let f = Frame {
        w: 700.0,
        h: 400.0,
        ml: 60.0,
        mr: 20.0,
        mt: 30.0,
        mb: 45.0,
        x0: lo,
        x1: hi,
        y0: 0.0,
        y1: ymax,
    };
    let mut s = f.open(
        &format!("histogram of {} runs", finite.len()),
        &escape(xlabel),
        "runs",
    );
    // Empty bins draw nothing (a zero-height rectangle is invalid SVG for
    // the rasteriser).
    for (k, &c) in counts.iter().enumerate().filter(|(_, &c)| c > 0) {
        let xa = f.px(lo + width * k as f64);
        let xb = f.px(lo + width * (k + 1) as f64);
        let _ = writeln!(
            s,
            r##"<rect x="{xa:.1}" y="{:.1}" width="{:.1}" height="{:.1}" fill="#1f77b4" stroke="white"/>"##,
            f.py(c as f64),
            (xb - xa).max(0.5),
            f.py(0.0) - f.py(c as f64)
        );
    }
    for (k, (name, x)) in marks.iter().enumerate() {
        if !x.is_finite() {
            continue;
        }
        let col = LEVEL_COLORS[k % LEVEL_COLORS.len()];
        let px = f.px(*x);
        // A label near the right edge goes left of its line, inside the canvas.
        let (tx, anchor) = if px > f.w - 140.0 {
            (px - 3.0, "end")
        } else {
            (px + 3.0, "start")
        };
        let _ = writeln!(
            s,
            r#"<line x1="{px:.1}" x2="{px:.1}" y1="{:.1}" y2="{:.1}" stroke="{col}" stroke-width="1.2" stroke-dasharray="6 3"/><text x="{:.1}" y="{:.1}" fill="{col}" font-size="10" text-anchor="{anchor}">{}</text>"#,
            f.mt,
            f.h - f.mb,
            tx,
            f.mt + 12.0 + 12.0 * k as f64,
            escape(&format!("{name} {x:.3}"))
        );
    }
    s.push_str("</svg>\n");
    s
}

/// A colour map of `z[j][i]` over the grid `x[i]` × `y[j]` (e.g. a fitted
/// response surface) with data points on top and a colour bar.
#[must_use]
pub fn heat_map(
    title: &str,
    xlabel: &str,
    ylabel: &str,
    grid: (&[f64], &[f64], &[Vec<f64>]),
    points: &[(f64, f64)],
) -> String {
    let (x, y, z) = grid;
    let (x0, x1) = range_of(x.iter().copied(), 0.0);
    let (y0, y1) = range_of(y.iter().copied(), 0.0);
    let (z0, z1) = range_of(z.iter().flatten().copied(), 0.0);
    let f = Frame {
        w: 760.0,
        h: 440.0,
        ml: 70.0,
        mr: 120.0,
        mt: 30.0,
        mb: 45.0,
        x0,
        x1,
        y0,
        y1,
    };
    let mut s = f.open(&escape(title), &escape(xlabel), &escape(ylabel));
    let colour = |v: f64| {
        // Blue → white → red.
        let t = ((v - z0) / (z1 - z0)).clamp(0.0, 1.0);
        let (r, g, b) = if t < 0.5 {
            let u = t / 0.5;
            (
                (59.0 + u * 196.0) as u8,
                (76.0 + u * 179.0) as u8,
                (192.0 + u * 63.0) as u8,
            )
        } else {
            let u = (t - 0.5) / 0.5;
            (255, (255.0 - u * 214.0) as u8, (255.0 - u * 211.0) as u8)
        };
        format!("#{r:02x}{g:02x}{b:02x}")
    };
    let cell = |v: &[f64], i: usize| {
        let a = if i == 0 {
            v[0]
        } else {
            0.5 * (v[i - 1] + v[i])
        };
        let b = if i + 1 == v.len() {
            v[i]
        } else {
            0.5 * (v[i] + v[i + 1])
        };
        (a, b)
    };
    for (j, row) in z.iter().enumerate().take(y.len()) {
        let (ya, yb) = cell(y, j);
        for (i, &v) in row.iter().enumerate().take(x.len()) {
            let (xa, xb) = cell(x, i);
            let _ = writeln!(
                s,
                r#"<rect x="{:.1}" y="{:.1}" width="{:.1}" height="{:.1}" fill="{}"/>"#,
                f.px(xa),
                f.py(yb),
                (f.px(xb) - f.px(xa)).max(0.5) + 0.4,
                (f.py(ya) - f.py(yb)).max(0.5) + 0.4,
                colour(v)
            );
        }
    }
    for &(px, py) in points {
        let _ = writeln!(
            s,
            r#"<circle cx="{:.1}" cy="{:.1}" r="2.6" fill="black" fill-opacity="0.7"/>"#,
            f.px(px),
            f.py(py)
        );
    }
    // Colour bar.
    let (bx, bw) = (f.w - f.mr + 20.0, 16.0);
    let (top, bottom) = (f.mt, f.h - f.mb);
    for k in 0..50 {
        let t = k as f64 / 50.0;
        let _ = writeln!(
            s,
            r#"<rect x="{bx:.1}" y="{:.1}" width="{bw}" height="{:.1}" fill="{}"/>"#,
            bottom - (t + 0.02) * (bottom - top),
            (bottom - top) / 50.0 + 0.5,
            colour(z0 + (t + 0.01) * (z1 - z0))
        );
    }
    for k in 0..=4 {
        let t = k as f64 / 4.0;
        let _ = writeln!(
            s,
            r#"<text x="{:.1}" y="{:.1}" font-size="10">{}</text>"#,
            bx + bw + 4.0,
            bottom - t * (bottom - top) + 3.0,
            fmt(z0 + t * (z1 - z0))
        );
    }
    s.push_str("</svg>\n");
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The rasteriser draws the figure (not a blank page) and its text with
    /// the embedded font: a chart with a title has dark pixels where the
    /// title is, and none where the canvas is empty.
    #[test]
    fn png_has_the_figure_and_its_text() {
        let svg = lines(
            "Title text",
            "x (m)",
            "y (m)",
            &[Line {
                name: "a".into(),
                x: vec![0.0, 1.0, 2.0],
                y: vec![0.0, 1.0, 0.5],
                ..Line::default()
            }],
            &[("code".into(), 0.8)],
        );
        let png = rasterise(&svg, 1.0).unwrap();
        assert_eq!(&png[1..4], b"PNG");
        let dir = std::env::temp_dir().join(format!("vbi-plot-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = write_figure(&dir.join("f.svg"), &svg).unwrap();
        assert!(p.ends_with("f.png") && dir.join("f.svg").exists());
        // Decode: count dark pixels in the title band (y 5..25 around the
        // centre) vs. the empty margin band at the very top (y 0..3).
        let pix = resvg::tiny_skia::Pixmap::decode_png(&std::fs::read(&p).unwrap()).unwrap();
        assert_eq!(pix.width(), (760.0 * PNG_SCALE) as u32);
        let dark = |y0: u32, y1: u32, x0: u32, x1: u32| {
            let mut n = 0;
            for y in y0..y1 {
                for x in x0..x1 {
                    let c = pix.pixel(x, y).unwrap();
                    if c.red() < 100 && c.green() < 100 && c.blue() < 100 {
                        n += 1;
                    }
                }
            }
            n
        };
        let s = PNG_SCALE as u32;
        assert!(dark(8 * s, 22 * s, 300 * s, 460 * s) > 50, "title drawn");
        assert_eq!(dark(0, 3 * s, 0, 760 * s), 0, "margin empty");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn nice_ranges_have_round_steps() {
        assert_eq!(nice(-0.485, 2.544), (-1.0, 4.0));
        assert_eq!(nice(0.0, 0.95), (0.0, 1.0));
        let (a, b) = nice(28.99, 368.19);
        assert!(a <= 28.99 && b >= 368.19 && ((b - a) / 5.0 - 100.0).abs() < 1e-9);
    }

    #[test]
    fn escape_makes_text_safe() {
        assert_eq!(escape("a<b & \"c\""), "a&lt;b &amp; &quot;c&quot;");
    }
}
