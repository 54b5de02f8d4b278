//! The report of a study: IM (deflection) against every axis, one series per
//! class (the combination of the other axes' values) with a ±1 std band and
//! the design-code provisions as levels; the histogram of all runs with the
//! code values; the fitted response surface; the table of cells — from
//! `results.csv` and the study's `sweep.toml` (written by `vbi sweep`).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use super::html::Page;
use super::{num, ReportError};
use crate::plot::{self, Band, Level, Line};
use crate::sweep::{self, Analysis, ResultRow, Stats, SweepFile};

fn numeric(v: &str) -> Option<f64> {
    v.trim_matches('"').parse::<f64>().ok()
}

/// The code provisions of the analysis as chart levels.
fn code_levels(a: &Analysis) -> Vec<Level> {
    a.codes
        .as_ref()
        .map(|c| {
            c.design_values()
                .into_iter()
                .map(|(n, v)| (n.to_owned(), v))
                .collect()
        })
        .unwrap_or_default()
}

/// The page of the sweep in `dir`.
pub fn page(dir: &Path) -> Result<Page, ReportError> {
    let sweep_path = dir.join("sweep.toml");
    let spec = if sweep_path.exists() {
        Some(SweepFile::load(&sweep_path)?)
    } else {
        None
    };
    let base = spec.as_ref().map_or_else(PathBuf::new, |s| {
        sweep_path.parent().unwrap_or(Path::new(".")).join(&s.base)
    });
    let a = sweep::analyse(dir, spec.as_ref(), &base)?;
    let (_, rows) = sweep::read_results(&dir.join("results.csv"))?;
    let mut ok: Vec<&ResultRow> = rows.iter().filter(|r| r.status == "ok").collect();
    ok.sort_by_key(|r| (r.cell, r.sample));
    let title = spec
        .as_ref()
        .and_then(|s| s.description.clone())
        .unwrap_or_else(|| dir.display().to_string());
    let mut p = Page::new(&format!("vbi sweep — {title}"));
    p.raw(&format!(
        "<h1>{}</h1><p class=\"lead\">vbi {} · {} runs ({} failed) · {} cells · axes: {}</p>",
        plot::escape(&title),
        env!("CARGO_PKG_VERSION"),
        a.runs,
        a.failed,
        a.cells.len(),
        plot::escape(&a.axes.join(", "))
    ));
    let levels = code_levels(&a);
    if let Some(c) = &a.codes {
        p.p(&format!(
            "Code provisions for the base bridge (f₁ = {} Hz, span {} m, {} axle(s)): JTG D60-2015 {:.3}, AASHTO LRFD {:.2}, AASHTO Standard {:.3}, CSA S6 {:.2} — the dashed levels in the figures.",
            num(c.frequency_hz),
            num(c.span_m),
            c.axles,
            c.jtg_d60_2015,
            c.aashto_lrfd,
            c.aashto_standard,
            c.csa_s6
        ));
    } else {
        p.note("The base scenario was not found: no code provisions.");
    }
    let all = Stats::of(&ok.iter().map(|r| r.metrics[0]).collect::<Vec<_>>());
    p.kpis(&[
        ("runs".into(), format!("{}", a.runs)),
        ("mean IM".into(), num(all.mean)),
        ("std".into(), num(all.std)),
        ("max IM".into(), num(all.max)),
    ]);

    p.h2("axes", "Impact factor against each axis");
    for (ai, axis) in a.axes.iter().enumerate() {
        let (svg, caption) = axis_figure(&a.axes, ai, &ok, &levels);
        p.figure(
            &format!("im-vs-{}", axis.replace(['.', '/', ' '], "-")),
            &svg,
            &format!("{axis}: {caption}"),
        );
    }

    p.h2("distribution", "Distribution");
    let ims: Vec<f64> = ok.iter().map(|r| r.metrics[0]).collect();
    p.figure(
        "histogram",
        &plot::histogram_marked(&ims, "impact factor IM (deflection)", &levels),
        "Impact factor of every run, with the code values.",
    );
    if !a.correlations.is_empty() {
        p.p(&format!(
            "Correlation of IM with the numeric axes: {}.",
            a.correlations
                .iter()
                .map(|(k, v)| format!("{k} {v:.3}"))
                .collect::<Vec<_>>()
                .join(", ")
        ));
    }

    if let (Some(r), Some(spec)) = (
        &a.regression,
        spec.as_ref().and_then(|s| s.regression.as_ref()),
    ) {
        p.h2("surface", "Response surface");
        p.p(&format!(
            "Least squares, n = {}, R² = {:.4}: IM ≈ {}.",
            r.n,
            r.r2,
            polynomial(&r.terms, &r.coefficients)
        ));
        if let Some((svg, caption)) = surface_figure(&a.axes, &ok, r, &spec.variables) {
            p.figure("surface", &svg, &caption);
        }
    }

    p.h2("cells", "Cells");
    let mut head: Vec<String> = a.axes.clone();
    head.extend(
        [
            "n",
            "mean IM",
            "std",
            "COV",
            "min",
            "max",
            "mean IM (moment)",
            "mean IM (JTG test)",
            "mean exceeds",
        ]
        .map(str::to_owned),
    );
    let table: Vec<Vec<String>> = a
        .cells
        .iter()
        .map(|c| {
            let mut r: Vec<String> = c
                .values
                .iter()
                .map(|v| v.trim_matches('"').to_owned())
                .collect();
            r.extend([
                format!("{}", c.im.n),
                num(c.im.mean),
                num(c.im.std),
                num(c.im.cov),
                num(c.im.min),
                num(c.im.max),
                num(c.im_moment.mean),
                num(c.im_jtg_test.mean),
                if c.exceeds.is_empty() {
                    "—".into()
                } else {
                    c.exceeds.join(", ")
                },
            ]);
            r
        })
        .collect();
    p.table(&head, &table, a.axes.len());
    let failed: Vec<Vec<String>> = rows
        .iter()
        .filter(|r| r.status != "ok")
        .take(50)
        .map(|r| vec![r.key.clone(), r.status.clone()])
        .collect();
    if !failed.is_empty() {
        p.h2("failed", "Failed runs");
        p.table(&["run".into(), "status".into()], &failed, 2);
    }
    Ok(p)
}

/// IM against axis `ai`, one band per class of the other axes.
fn axis_figure(
    axes: &[String],
    ai: usize,
    ok: &[&ResultRow],
    levels: &[Level],
) -> (String, String) {
    let categorical = ok.iter().any(|r| numeric(&r.values[ai]).is_none());
    let mut categories: Vec<String> = Vec::new();
    for r in ok {
        if !categories.contains(&r.values[ai]) {
            categories.push(r.values[ai].clone());
        }
    }
    let class_of = |r: &ResultRow| -> String {
        let parts: Vec<String> = (0..axes.len())
            .filter(|&k| k != ai)
            .map(|k| format!("{} {}", short(&axes[k]), r.values[k].trim_matches('"')))
            .collect();
        if parts.is_empty() {
            "all runs".into()
        } else {
            parts.join(", ")
        }
    };
    let mut classes: BTreeMap<String, BTreeMap<usize, Vec<f64>>> = BTreeMap::new();
    let mut order: Vec<String> = Vec::new();
    for r in ok {
        let c = class_of(r);
        if !order.contains(&c) {
            order.push(c.clone());
        }
        let k = categories
            .iter()
            .position(|v| *v == r.values[ai])
            .expect("listed");
        classes
            .entry(c)
            .or_default()
            .entry(k)
            .or_default()
            .push(r.metrics[0]);
    }
    let series: Vec<Band> = order
        .iter()
        .map(|c| {
            let mut b = Band {
                name: c.clone(),
                ..Band::default()
            };
            for (&k, v) in &classes[c] {
                let st = Stats::of(v);
                let sd = if st.std.is_finite() { st.std } else { 0.0 };
                b.x.push(if categorical {
                    k as f64
                } else {
                    numeric(&categories[k]).unwrap_or(f64::NAN)
                });
                b.mean.push(st.mean);
                b.lo.push(st.mean - sd);
                b.hi.push(st.mean + sd);
            }
            b
        })
        .collect();
    let labels: Vec<String> = categories
        .iter()
        .map(|v| v.trim_matches('"').to_owned())
        .collect();
    let svg = plot::bands(
        &format!("IM against {}", axes[ai]),
        &axes[ai],
        "IM (deflection)",
        &series,
        categorical.then_some(labels.as_slice()),
        levels,
    );
    (
        svg,
        "mean impact factor per value, one line per class of the other axes; shaded: mean ± 1 standard deviation over the class's samples; dashed: code provisions.".into(),
    )
}

/// The last part of a dotted key (`run.speed_kmh` → `speed_kmh`).
fn short(key: &str) -> &str {
    key.rsplit('.').next().unwrap_or(key)
}

/// Evaluates the polynomial `Σ cₖ termₖ` (terms like `1`, `r`, `r^2*v`).
fn evaluate(r: &sweep::Regression, vars: &BTreeMap<String, f64>) -> f64 {
    r.terms
        .iter()
        .zip(&r.coefficients)
        .map(|(t, c)| {
            if t.trim() == "1" {
                return *c;
            }
            c * t
                .split('*')
                .map(|f| {
                    let (v, e) = f.trim().split_once('^').unwrap_or((f.trim(), "1"));
                    vars.get(v.trim())
                        .copied()
                        .unwrap_or(f64::NAN)
                        .powi(e.trim().parse().unwrap_or(1))
                })
                .product::<f64>()
        })
        .sum()
}

/// `c₀ + c₁·t₁ − c₂·t₂ …`: signs written once, the constant term bare.
fn polynomial(terms: &[String], coefficients: &[f64]) -> String {
    let mut out = String::new();
    for (k, (t, c)) in terms.iter().zip(coefficients).enumerate() {
        let magnitude = if k == 0 { *c } else { c.abs() };
        if k > 0 {
            out.push_str(if *c < 0.0 { " − " } else { " + " });
        }
        out.push_str(&format!("{magnitude:.4e}"));
        if t != "1" {
            out.push('·');
            out.push_str(&plot::escape(t));
        }
    }
    out
}

/// The fitted surface: a curve with the runs for one variable, a colour map
/// with the runs for two (further variables held at their means).
fn surface_figure(
    axes: &[String],
    ok: &[&ResultRow],
    r: &sweep::Regression,
    variables: &BTreeMap<String, String>,
) -> Option<(String, String)> {
    let mut data: Vec<(String, usize, Vec<f64>)> = Vec::new();
    for (name, key) in variables {
        let ai = axes.iter().position(|a| a == key)?;
        let xs: Option<Vec<f64>> = ok.iter().map(|row| numeric(&row.values[ai])).collect();
        data.push((name.clone(), ai, xs?));
    }
    let ims: Vec<f64> = ok.iter().map(|row| row.metrics[0]).collect();
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len().max(1) as f64;
    let mut held: BTreeMap<String, f64> = data
        .iter()
        .map(|(n, _, xs)| (n.clone(), mean(xs)))
        .collect();
    let span = |v: &[f64]| {
        let lo = v.iter().copied().fold(f64::INFINITY, f64::min);
        let hi = v.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        (lo, hi)
    };
    match data.len() {
        1 => {
            let (name, ai, xs) = &data[0];
            let (lo, hi) = span(xs);
            let grid: Vec<f64> = (0..=100)
                .map(|k| lo + (hi - lo) * k as f64 / 100.0)
                .collect();
            let fit: Vec<f64> = grid
                .iter()
                .map(|&x| {
                    held.insert(name.clone(), x);
                    evaluate(r, &held)
                })
                .collect();
            let svg = plot::lines(
                &format!("response surface IM({name})"),
                &axes[*ai],
                "IM (deflection)",
                &[
                    Line {
                        name: "runs".into(),
                        x: xs.clone(),
                        y: ims,
                        dots: true,
                        ..Line::default()
                    },
                    Line {
                        name: format!("fit, R² = {:.3}", r.r2),
                        x: grid,
                        y: fit,
                        ..Line::default()
                    },
                ],
                &[],
            );
            Some((
                svg,
                format!("Fitted IM against {} with every run.", axes[*ai]),
            ))
        }
        n if n >= 2 => {
            let (nx, ax, xs) = &data[0];
            let (ny, ay, ys) = &data[1];
            let (x0, x1) = span(xs);
            let (y0, y1) = span(ys);
            let gx: Vec<f64> = (0..40).map(|k| x0 + (x1 - x0) * k as f64 / 39.0).collect();
            let gy: Vec<f64> = (0..40).map(|k| y0 + (y1 - y0) * k as f64 / 39.0).collect();
            let z: Vec<Vec<f64>> = gy
                .iter()
                .map(|&y| {
                    gx.iter()
                        .map(|&x| {
                            held.insert(nx.clone(), x);
                            held.insert(ny.clone(), y);
                            evaluate(r, &held)
                        })
                        .collect()
                })
                .collect();
            let pts: Vec<(f64, f64)> = xs.iter().copied().zip(ys.iter().copied()).collect();
            let svg = plot::heat_map(
                &format!("response surface IM({nx}, {ny}), R² = {:.3}", r.r2),
                &axes[*ax],
                &axes[*ay],
                (&gx, &gy, &z),
                &pts,
            );
            Some((
                svg,
                format!(
                    "Fitted IM over {} × {} (colour; other variables at their means); dots: the runs.",
                    axes[*ax], axes[*ay]
                ),
            ))
        }
        _ => None,
    }
}
