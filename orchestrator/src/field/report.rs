//! Reports of field comparisons: report.md, overlay plots (SVG, written by
//! [`overlay_svg`]), and the numbers in readable units.

use std::fmt::Write as _;

use super::compare::CompareReport;
use super::modal::ModalEstimate;

const COLORS: [&str; 4] = ["#1f77b4", "#d62728", "#2ca02c", "#ff7f0e"];

fn tick(v: f64) -> String {
    if v != 0.0 && (v.abs() >= 1e4 || v.abs() < 1e-2) {
        format!("{v:.2e}")
    } else {
        format!("{v:.3}")
            .trim_end_matches('0')
            .trim_end_matches('.')
            .to_owned()
    }
}

/// Overlaid line series `(name, [(x, y)])` over `x_range`, one colour each
/// (the first two solid, the others dashed): measured beside simulated.
#[must_use]
pub fn overlay_svg(
    title: &str,
    xlabel: &str,
    ylabel: &str,
    series: &[(&str, &[(f64, f64)])],
    x_range: (f64, f64),
) -> String {
    let (w, h, ml, mr, mt, mb) = (820.0, 440.0, 85.0, 190.0, 30.0, 45.0);
    let (x0, x1) = if x_range.1 > x_range.0 {
        x_range
    } else {
        (x_range.0, x_range.0 + 1.0)
    };
    let inside = |p: &&(f64, f64)| p.0 >= x0 && p.0 <= x1 && p.1.is_finite();
    let (lo, hi) = series
        .iter()
        .flat_map(|s| s.1.iter().filter(inside))
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), p| {
            (a.min(p.1), b.max(p.1))
        });
    let (lo, hi) = if lo.is_finite() { (lo, hi) } else { (0.0, 1.0) };
    let pad = (hi - lo).abs().max(1e-12) * 0.06;
    let (y0, y1) = (lo - pad, hi + pad);
    let px = |x: f64| ml + (x - x0) / (x1 - x0) * (w - ml - mr);
    let py = |y: f64| h - mb - (y - y0) / (y1 - y0) * (h - mt - mb);
    let mut s = String::new();
    let _ = writeln!(
        s,
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{w}" height="{h}" font-family="sans-serif" font-size="12">"#
    );
    let _ = writeln!(s, r#"<rect width="100%" height="100%" fill="white"/>"#);
    let _ = writeln!(
        s,
        r#"<rect x="{ml}" y="{mt}" width="{}" height="{}" fill="none" stroke="black"/>"#,
        w - ml - mr,
        h - mt - mb
    );
    for k in 0..=5 {
        let x = x0 + (x1 - x0) * k as f64 / 5.0;
        let y = y0 + (y1 - y0) * k as f64 / 5.0;
        let _ = writeln!(
            s,
            r##"<text x="{:.1}" y="{:.1}" text-anchor="middle">{}</text><line x1="{ml}" x2="{:.1}" y1="{:.1}" y2="{:.1}" stroke="#eee"/><text x="{:.1}" y="{:.1}" text-anchor="end">{}</text>"##,
            px(x),
            h - mb + 16.0,
            tick(x),
            w - mr,
            py(y),
            py(y),
            ml - 5.0,
            py(y) + 4.0,
            tick(y)
        );
    }
    let esc = |t: &str| {
        t.replace('&', "&amp;")
            .replace('<', "&lt;")
            .replace('>', "&gt;")
    };
    let _ = writeln!(
        s,
        r#"<text x="{:.1}" y="18" text-anchor="middle">{}</text>"#,
        w / 2.0,
        esc(title)
    );
    let _ = writeln!(
        s,
        r#"<text x="{:.1}" y="{:.1}" text-anchor="middle">{}</text>"#,
        (ml + w - mr) / 2.0,
        h - 8.0,
        esc(xlabel)
    );
    let _ = writeln!(
        s,
        r#"<text x="14" y="{0:.1}" transform="rotate(-90 14 {0:.1})" text-anchor="middle">{1}</text>"#,
        h / 2.0,
        esc(ylabel)
    );
    for (k, (name, pts)) in series.iter().enumerate() {
        let col = COLORS[k % COLORS.len()];
        let dash = if k >= 2 {
            r#" stroke-dasharray="6 3""#
        } else {
            ""
        };
        let visible: Vec<&(f64, f64)> = pts.iter().filter(inside).collect();
        let step = (visible.len() / 3000).max(1);
        let d: String = visible
            .iter()
            .step_by(step)
            .enumerate()
            .map(|(j, p)| {
                format!(
                    "{}{:.1},{:.1} ",
                    if j == 0 { "M" } else { "L" },
                    px(p.0),
                    py(p.1)
                )
            })
            .collect();
        let _ = writeln!(
            s,
            r#"<path d="{d}" fill="none" stroke="{col}" stroke-width="1.3"{dash}/>"#
        );
        let ly = mt + 16.0 * (k as f64 + 1.0);
        let _ = writeln!(
            s,
            r#"<line x1="{:.1}" x2="{:.1}" y1="{ly:.1}" y2="{ly:.1}" stroke="{col}" stroke-width="2"{dash}/><text x="{:.1}" y="{:.1}">{}</text>"#,
            w - mr + 10.0,
            w - mr + 30.0,
            w - mr + 35.0,
            ly + 4.0,
            esc(name)
        );
    }
    s.push_str("</svg>\n");
    s
}

/// A value in SI unit `si` in the unit a bridge engineer reads: (value, unit).
#[must_use]
pub fn readable(v: f64, si: &str) -> (f64, &'static str) {
    match si {
        "m" => (v * 1e3, "mm"),
        "mps" => (v * 1e3, "mm/s"),
        "mps2" => (v, "m/s²"),
        "Nm" => (v * 1e-3, "kN·m"),
        "N" => (v * 1e-3, "kN"),
        _ => (v * 1e6, "µε"),
    }
}

/// `v` with `prec` decimals, `—` where there is no value (NaN: a quantity
/// without a static part has no static peak, η static or IM).
#[must_use]
pub fn num(v: f64, prec: usize) -> String {
    if v.is_finite() {
        format!("{v:.prec$}")
    } else {
        "—".into()
    }
}

fn modal_row(s: &mut String, label: &str, m: &ModalEstimate) {
    let _ = writeln!(
        s,
        "| {label} | {:.4} ± {:.4} | {:.4} ± {:.4} | {:.4} ± {:.4} | {} |",
        m.frequency_hz,
        m.frequency_bound_hz,
        m.damping_log_decrement,
        m.damping_log_decrement_bound,
        m.damping_half_power,
        m.damping_half_power_bound,
        m.half_cycles
    );
}

/// report.md of a comparison.
#[must_use]
pub fn compare_markdown(r: &CompareReport) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "# vbi compare: model beside measurement\n");
    let _ = writeln!(s, "* scenario: `{}`", r.scenario_file);
    let _ = writeln!(
        s,
        "* measured: `{}`{}, sampled at {:.3} Hz",
        r.measured_file,
        r.sidecar_file
            .as_ref()
            .map(|p| format!(" (sidecar `{p}`)"))
            .unwrap_or_default(),
        r.sample_rate_hz
    );
    let a = &r.alignment;
    let _ = writeln!(
        s,
        "* speed {:.3} km/h; alignment by {:?}: front axle at the bridge at record time {:.4} s ± {:.4} s ({})",
        r.speed_kmh, a.method, a.entry_time_s, a.entry_time_std_s, a.note
    );
    if let Some(f) = &r.alignment_start {
        let _ = writeln!(
            s,
            "* first estimate ({:?}): {:.4} s ± {:.4} s ({})",
            f.method, f.entry_time_s, f.entry_time_std_s, f.note
        );
    }
    let _ = writeln!(s, "\n## First mode\n");
    let _ = writeln!(
        s,
        "| | f1 (Hz) | ζ log. decrement | ζ half-power | half-cycles |"
    );
    let _ = writeln!(s, "|---|---|---|---|---|");
    let _ = writeln!(
        s,
        "| model ({}) | {:.4} | | | |",
        r.model.f1_mode, r.model.f1_hz
    );
    if let Some(m) = &r.model.identified {
        modal_row(&mut s, "model, identified from its free vibration", m);
    }
    match &r.measured_modal {
        Some(m) => modal_row(&mut s, "measured", m),
        None => {
            let _ = writeln!(s, "| measured | not identified | | | |");
        }
    }
    let _ = writeln!(
        s,
        "\nThe record's filters use f1 = {:.4} Hz ({}).",
        r.measured_f1_used_hz.0, r.measured_f1_used_hz.1
    );
    let _ = writeln!(s, "\n## Sensors\n");
    let _ = writeln!(s, "| sensor | quantity | peak measured | peak simulated as recorded | peak simulated (model rate, unfiltered) | η dynamic | static measured | static simulated (crawl) | η static | simulated / measured (dyn, static) | RMS difference | correlation |");
    let _ = writeln!(s, "|---|---|---|---|---|---|---|---|---|---|---|---|");
    for c in &r.sensors {
        let m = c.measured.peaks.expect("crossing");
        let sr = c.simulated_as_recorded.peaks.expect("crossing");
        let (dm, u) = readable(m.dynamic_peak, &c.unit);
        let (dr, _) = readable(sr.dynamic_peak, &c.unit);
        let (ds, _) = readable(c.simulated_dynamic_peak_model, &c.unit);
        let (sm, _) = readable(m.static_peak, &c.unit);
        let (ss, _) = readable(c.simulated_static_peak_crawl, &c.unit);
        let (rms, _) = readable(c.rms_difference, &c.unit);
        let _ = writeln!(
            s,
            "| {} | {} at {} m, offset {} m | {dm:.4} {u} | {dr:.4} {u} | {ds:.4} {u} | **{}** | {} {u} | {} {u} | **{}** | {}, {} | {rms:.4} {u} ({:.1} %) | {:.4} |",
            c.name,
            c.quantity,
            c.station_m,
            c.offset_m,
            num(c.calibration_coefficient_dynamic, 3),
            num(sm, 4),
            num(ss, 4),
            num(c.calibration_coefficient_static, 3),
            num(c.simulated_to_measured_dynamic, 3),
            num(c.simulated_to_measured_static, 3),
            100.0 * c.rms_difference_relative,
            c.correlation
        );
    }
    if let Some(c) = r.sensors.first() {
        let _ = writeln!(
            s,
            "
The simulated histories are seen through the logger: low-passed at {:.3} Hz ({}) and sampled at the record's times, then processed exactly as the record; η dynamic, the RMS difference and the correlation compare the record with them.",
            c.anti_alias_hz.0, c.anti_alias_hz.1
        );
    }
    let _ = writeln!(s, "\n### Impact factors\n");
    let _ = writeln!(s, "| sensor | IM ratio measured (± 2σ noise) | IM ratio simulated | IM trough (JTG/T J21) measured (± 2σ) | IM trough simulated | model IM (crawl reference) |");
    let _ = writeln!(s, "|---|---|---|---|---|---|");
    for c in &r.sensors {
        let m = c.measured.peaks.expect("crossing");
        let sp = c.simulated.peaks.expect("crossing");
        let _ = writeln!(
            s,
            "| {} | {} ± {} | {} | {} ± {} | {} | {} |",
            c.name,
            num(m.im_ratio, 4),
            num(2.0 * m.im_ratio_std, 4),
            num(sp.im_ratio, 4),
            num(m.im_trough, 4),
            num(2.0 * m.im_trough_std, 4),
            num(sp.im_trough, 4),
            num(c.simulated_im_crawl, 4)
        );
    }
    let _ = writeln!(
        s,
        "\nPlots: {}.",
        r.sensors
            .iter()
            .map(|c| format!("[{0}]({0})", c.plot))
            .collect::<Vec<_>>()
            .join(", ")
    );
    if let Some(u) = &r.updated {
        let f = &u.fit;
        let _ = writeln!(s, "\n## Model updating\n");
        let _ = writeln!(
            s,
            "Least squares on the relative residuals ({} iterations, {} model evaluations):\n",
            f.iterations, f.evaluations
        );
        let _ = writeln!(s, "| key | fitted scale factor (± 95 %) |");
        let _ = writeln!(s, "|---|---|");
        for ((k, c), b) in f.keys.iter().zip(&f.factors).zip(&f.factor_bounds) {
            let _ = writeln!(s, "| `{k}` | {c:.4} ± {b:.4} |");
        }
        let _ = writeln!(s, "\n| target | measured | model before | residual before | model after | residual after |");
        let _ = writeln!(s, "|---|---|---|---|---|---|");
        for t in &f.targets {
            let _ = writeln!(
                s,
                "| {} | {:.6e} | {:.6e} | {:+.4} % | {:.6e} | {:+.4} % |",
                t.name,
                t.measured,
                t.initial,
                100.0 * t.residual_initial,
                t.fitted,
                100.0 * t.residual_fitted
            );
        }
        let _ = writeln!(
            s,
            "\nUpdated model: f1 = {:.4} Hz; calibration coefficients η (dynamic, static): {}. Overrides: `{}`.",
            u.f1_hz,
            u.calibration
                .iter()
                .map(|(n, d, st)| format!("{n} {}, {}", num(*d, 3), num(*st, 3)))
                .collect::<Vec<_>>()
                .join("; "),
            f.overrides.join("` `")
        );
    }
    let _ = writeln!(s, "\n## Definitions\n");
    for d in &r.definitions {
        let _ = writeln!(s, "* {d}");
    }
    if !r.warnings.is_empty() {
        let _ = writeln!(s, "\n## Warnings\n");
        for w in &r.warnings {
            let _ = writeln!(s, "* {w}");
        }
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn overlay_is_an_svg_with_every_series() {
        let a: Vec<(f64, f64)> = (0..100).map(|i| (i as f64, (i as f64).sin())).collect();
        let s = overlay_svg("t", "x", "y", &[("a", &a), ("b", &a)], (0.0, 99.0));
        assert!(s.starts_with("<svg") && s.trim_end().ends_with("</svg>"));
        assert_eq!(s.matches("<path").count(), 2);
    }
}
