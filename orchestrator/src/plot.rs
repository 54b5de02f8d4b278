//! Small SVG plots for reports (no plotting dependency needed for line charts
//! with error bars and histograms). Every function takes plain data: the
//! plots know neither the studies nor the models.

use std::fmt::Write as _;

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
        for k in 0..=5 {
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
        let _ = writeln!(
            s,
            r#"<path d="{path}" fill="none" stroke="{col}" stroke-width="1.6"/>"#
        );
        for q in &p {
            let (x, ya, yb) = (f.px(q.0), f.py(q.1 - q.2), f.py(q.1 + q.2));
            let _ = writeln!(
                s,
                r#"<line x1="{x:.1}" x2="{x:.1}" y1="{ya:.1}" y2="{yb:.1}" stroke="{col}"/><circle cx="{x:.1}" cy="{:.1}" r="3" fill="{col}"/>"#,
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
    for (k, &c) in counts.iter().enumerate() {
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
            r##"<line x1="{x:.1}" x2="{x:.1}" y1="{:.1}" y2="{:.1}" stroke="#1f77b4"/><circle cx="{x:.1}" cy="{:.1}" r="4" fill="#1f77b4"/><text x="{x:.1}" y="{:.1}" text-anchor="middle">{}</text>"##,
            f.py(mean - sd),
            f.py(mean + sd),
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
