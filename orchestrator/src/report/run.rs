//! The report of one crossing: headline numbers, the deflection, moment,
//! contact-force and acceleration histories (dynamic against the static
//! reference), the road profile under the deck and its PSD, the coupling
//! iterations per step and the proof of convergence — from `summary.json`
//! and `history.csv` (by column name) alone.

use std::path::Path;

use serde_json::Value;

use super::html::Page;
use super::{io, num, ReportError, Table};
use crate::plot::{self, Line};

fn f(v: &Value) -> f64 {
    v.as_f64().unwrap_or(f64::NAN)
}

fn text(v: &Value) -> String {
    match v {
        Value::String(s) => s.clone(),
        Value::Null => "—".into(),
        other => other.to_string(),
    }
}

fn scaled(v: &[f64], k: f64) -> Vec<f64> {
    v.iter().map(|x| x * k).collect()
}

/// The page of the run in `dir`.
pub fn page(dir: &Path) -> Result<Page, ReportError> {
    let sp = dir.join("summary.json");
    let s: Value =
        serde_json::from_str(&std::fs::read_to_string(&sp).map_err(io(&sp))?).map_err(|e| {
            ReportError::Parse {
                path: sp.clone(),
                message: e.to_string(),
            }
        })?;
    let h = Table::read(&dir.join("history.csv"))?;
    let need = |name: &str| {
        h.col(name).ok_or_else(|| ReportError::Parse {
            path: dir.join("history.csv"),
            message: format!("no column `{name}`"),
        })
    };
    let t = need("t")?;
    let x = need("vehicle_x")?;
    let sc = &s["scenario"];
    let title = sc["description"]
        .as_str()
        .map_or_else(|| text(&s["scenario_file"]), str::to_owned);
    let mut p = Page::new(&format!("vbi run — {title}"));
    p.raw(&format!(
        "<h1>{}</h1><p class=\"lead\">vbi {} · <code>{}</code> · {} transport · status: {}</p>",
        plot::escape(&title),
        plot::escape(&text(&s["vbi_version"])),
        plot::escape(&text(&s["scenario_file"])),
        plot::escape(&text(&s["transport"])),
        plot::escape(&text(&s["status"]))
    ));
    if s["status"] != "ok" {
        p.raw(&format!(
            "<p class=\"warn\">The run stopped early: {}. The figures show what was computed.</p>",
            plot::escape(&text(&s["status"]))
        ));
    }
    let point = f(&s["output_point_m"]);
    let bridge = &s["bridge"];
    let vehicle = &s["vehicle"];
    let f1 = f(&bridge["frequencies_hz"][0]);
    let speed = sc["run"]["speed"]
        .as_f64()
        .unwrap_or_else(|| f(&sc["run"]["speed_kmh"]) / 3.6);
    p.kpis(&[
        ("IM (deflection)".into(), num(f(&s["impact_factor"]))),
        ("IM (moment)".into(), num(f(&s["impact_factor_moment"]))),
        (
            "max deflection dyn / static".into(),
            format!(
                "{} / {} mm",
                num(f(&s["max_dynamic_deflection_m"]) * 1e3),
                num(f(&s["max_static_deflection_m"]) * 1e3)
            ),
        ),
        (
            "max moment dyn / static".into(),
            format!(
                "{} / {} kN·m",
                num(f(&s["max_dynamic_moment_nm"]) * 1e-3),
                num(f(&s["max_static_moment_nm"]) * 1e-3)
            ),
        ),
    ]);
    p.table(
        &["".into(), "".into()],
        &[
            vec![
                "bridge".into(),
                format!(
                    "{} · {} m · f₁ = {} Hz · {} DOFs",
                    text(&bridge["model"]),
                    num(f(&bridge["length_m"])),
                    num(f1),
                    text(&bridge["dofs"])
                ),
            ],
            vec![
                "vehicle".into(),
                format!(
                    "{} · {} kg · static axle loads {} kN",
                    text(&vehicle["model"]),
                    num(f(&vehicle["total_mass_kg"])),
                    vehicle["static_axle_loads_n"]
                        .as_array()
                        .map(|a| a
                            .iter()
                            .map(|v| num(f(v) * 1e-3))
                            .collect::<Vec<_>>()
                            .join(" / "))
                        .unwrap_or_default()
                ),
            ],
            vec![
                "run".into(),
                format!(
                    "{} m/s ({} km/h) · {} steps of {} s · {} s simulated · wall time {} s",
                    num(speed),
                    num(speed * 3.6),
                    text(&s["steps"]),
                    text(&s["time_step_s"]),
                    num(f(&s["simulated_time_s"])),
                    num(f(&s["wall_time_s"]))
                ),
            ],
            vec!["response point".into(), format!("x = {} m", num(point))],
            vec![
                "road".into(),
                format!(
                    "{} {}",
                    text(&sc["road"]["profile"]).replace('—', "smooth"),
                    sc["road"]["class"].as_str().unwrap_or("")
                ),
            ],
        ],
        2,
    );

    p.h2(
        "histories",
        "Histories: dynamic against the static reference",
    );
    let series2 = |a: &str, b: &str, k: f64| -> Result<Vec<Line>, ReportError> {
        Ok(vec![
            Line {
                name: "dynamic".into(),
                x: x.to_vec(),
                y: scaled(need(a)?, k),
                ..Line::default()
            },
            Line {
                name: "static".into(),
                x: x.to_vec(),
                y: scaled(need(b)?, k),
                dashed: true,
                ..Line::default()
            },
        ])
    };
    p.figure(
        "deflection",
        &plot::lines(
            &format!("deflection at x = {} m (positive downward)", num(point)),
            "front axle position (m)",
            "deflection (mm)",
            &series2("deflection_m", "static_deflection_m", 1e3)?,
            &[],
        ),
        "Deflection at the response point against the front-axle position: the coupled run and the quasi-static reference (the same vehicle's static axle loads at every position). IM = max dynamic / max static − 1.",
    );
    p.figure(
        "moment",
        &plot::lines(
            &format!("bending moment at x = {} m (sagging positive)", num(point)),
            "front axle position (m)",
            "moment (kN·m)",
            &series2("moment_Nm", "static_moment_Nm", 1e-3)?,
            &[],
        ),
        "Sagging bending moment at the response point, dynamic and static.",
    );
    let mut forces = vec![Line {
        name: "total".into(),
        x: t.to_vec(),
        y: scaled(need("contact_force_N")?, 1e-3),
        ..Line::default()
    }];
    let tyres: Vec<&String> = h
        .header
        .iter()
        .filter(|c| c.starts_with("tyre") && c.ends_with("_force_N"))
        .collect();
    if tyres.len() > 1 {
        for c in tyres.iter().take(12) {
            forces.push(Line {
                name: c.trim_end_matches("_force_N").to_owned(),
                x: t.to_vec(),
                y: scaled(h.col(c).unwrap_or_default(), 1e-3),
                ..Line::default()
            });
        }
    }
    let static_total: f64 = vehicle["static_axle_loads_n"]
        .as_array()
        .map_or(f64::NAN, |a| a.iter().map(f).sum());
    p.figure(
        "contact-force",
        &plot::lines(
            "contact forces (downward, gravity included)",
            "t (s)",
            "force (kN)",
            &forces,
            &[("static total".into(), static_total * 1e-3)],
        ),
        "Sum of the contact forces and, for several tyres, each tyre's force (the sum over its patch points); the dashed level is the vehicle's static weight.",
    );
    let accel: Vec<Line> = h
        .header
        .iter()
        .filter(|c| c.contains("acceleration") && !c.contains("static"))
        .map(|c| Line {
            name: c.clone(),
            x: t.to_vec(),
            y: h.col(c).unwrap_or_default().to_vec(),
            ..Line::default()
        })
        .collect();
    if accel.is_empty() {
        p.note("The vehicle reports no body acceleration (a moving force has no body) and no named output point is an acceleration: no acceleration history.");
    } else {
        p.figure(
            "acceleration",
            &plot::lines(
                "accelerations",
                "t (s)",
                "acceleration (m/s²)",
                &accel,
                &[],
            ),
            "Body acceleration of the vehicle (up positive; the ride-comfort input of ISO 2631) and any named output point that is an acceleration.",
        );
    }
    let girders: Vec<String> = h
        .header
        .iter()
        .filter(|c| c.starts_with('g') && c.ends_with("_deflection_m") && !c.contains("static"))
        .cloned()
        .collect();
    if girders.len() > 1 {
        let lines: Vec<Line> = girders
            .iter()
            .map(|c| Line {
                name: c.trim_end_matches("_deflection_m").to_owned(),
                x: x.to_vec(),
                y: scaled(h.col(c).unwrap_or_default(), 1e3),
                ..Line::default()
            })
            .collect();
        p.figure(
            "girders",
            &plot::lines(
                "deflection of every girder at the response station",
                "front axle position (m)",
                "deflection (mm)",
                &lines,
                &[],
            ),
            "3-D bridge: dynamic deflection of each girder (index right to left) at the response station.",
        );
        if let Some(g) = s["girders"].as_array() {
            let rows: Vec<Vec<String>> = g
                .iter()
                .map(|r| {
                    vec![
                        text(&r["girder"]),
                        num(f(&r["offset_m"])),
                        num(f(&r["impact_factor"])),
                        num(f(&r["impact_factor_moment"])),
                        num(f(&r["max_dynamic_deflection_m"]) * 1e3),
                        num(f(&r["max_static_deflection_m"]) * 1e3),
                    ]
                })
                .collect();
            p.table(
                &[
                    "girder".into(),
                    "offset (m)".into(),
                    "IM".into(),
                    "IM moment".into(),
                    "max dyn (mm)".into(),
                    "max static (mm)".into(),
                ],
                &rows,
                1,
            );
        }
    }

    road_section(&mut p, &s);

    p.h2("coupling", "Coupling");
    let it = need("iterations")?;
    let c = &s["coupling"];
    p.figure(
        "iterations",
        &plot::lines(
            "coupling iterations per time step",
            "t (s)",
            "iterations",
            &[Line {
                name: "iterations".into(),
                x: t[1..].to_vec(),
                y: it[1..].to_vec(),
                ..Line::default()
            }],
            &[("mean".into(), f(&c["iterations_mean"]))],
        ),
        &format!(
            "{} coupling ({}), {} iterations per step on average, {} at most.",
            text(&c["scheme"]),
            text(&c["acceleration"]),
            num(f(&c["iterations_mean"])),
            text(&c["iterations_max"])
        ),
    );
    if let Some(ms) = c["measures"].as_array() {
        let rows: Vec<Vec<String>> = ms
            .iter()
            .map(|m| {
                vec![
                    text(&m["measure"]),
                    text(&m["accepted_by_limit"]),
                    num(f(&m["worst_ratio_to_limit"])),
                    text(&m["accepted_by_floor"]),
                    num(f(&m["worst_ratio_to_floor"])),
                    text(&m["unmet"]),
                ]
            })
            .collect();
        p.table(
            &[
                "measure".into(),
                "steps meeting the limit".into(),
                "worst / limit".into(),
                "steps meeting the floor".into(),
                "worst / floor".into(),
                "unmet".into(),
            ],
            &rows,
            1,
        );
        p.note(&format!(
            "Proof of convergence: every accepted step met each measure's limit or its absolute floor; the worst measured value relative to its bound is {} (≤ 1 when every step converged).",
            num(f(&c["max_ratio_to_limit"]))
        ));
    }
    if let Some(r) = s["max_reactions_n"].as_array() {
        if !r.is_empty() {
            let rows: Vec<Vec<String>> = r
                .iter()
                .enumerate()
                .map(|(j, v)| vec![format!("{j}"), num(f(&v[0]) * 1e-3), num(f(&v[1]) * 1e-3)])
                .collect();
            p.h2("reactions", "Support reactions");
            p.table(
                &[
                    "support line".into(),
                    "max dynamic (kN)".into(),
                    "max static (kN)".into(),
                ],
                &rows,
                1,
            );
        }
    }
    if let Some(pts) = s["points"].as_array() {
        let rows: Vec<Vec<String>> = pts
            .iter()
            .map(|q| {
                vec![
                    text(&q["name"]),
                    text(&q["quantity"]),
                    text(&q["unit"]),
                    num(f(&q["max_dynamic"])),
                    num(f(&q["max_static"])),
                    num(f(&q["impact_factor"])),
                ]
            })
            .collect();
        p.h2("points", "Named output points");
        p.table(
            &[
                "point".into(),
                "quantity".into(),
                "unit".into(),
                "max dynamic".into(),
                "max static".into(),
                "IM".into(),
            ],
            &rows,
            3,
        );
    }
    Ok(p)
}

/// The road profile along the deck and its PSD against the ISO 8608
/// classes, regenerated from the road table as run (same seed: the same
/// profile the vehicle drove on, the harmonic sum being a function of x).
fn road_section(p: &mut Page, s: &Value) {
    let road = &s["scenario"]["road"];
    p.h2("road", "Road profile");
    match road["profile"].as_str() {
        Some("iso8608") => {}
        Some("file") => {
            p.note(&format!(
                "Measured profile {} (not redrawn here: `vbi road classify FILE --plot psd.svg` plots its PSD).",
                text(&road["file"])
            ));
            return;
        }
        _ => {
            p.note("Smooth deck: no road profile.");
            return;
        }
    }
    let length = f(&s["bridge"]["length_m"]);
    let two = matches!(road["tracks"].as_str(), Some("coherent" | "independent"));
    let dx = 0.05;
    let deck = crate::partitions::road_generate(road, length, dx, if two { 2 } else { 1 });
    let psd_len = length.max(400.0);
    let long = crate::partitions::road_generate(road, psd_len, dx, 1);
    let (Ok(deck), Ok(long)) = (deck, long) else {
        p.note("The road table could not be regenerated (a profile from another vbi version?).");
        return;
    };
    let mut x = Vec::new();
    let mut left = Vec::new();
    let mut right = Vec::new();
    for l in deck.csv.lines().skip(1) {
        let v: Vec<f64> = l.split(',').filter_map(|c| c.parse().ok()).collect();
        if v.len() >= 2 {
            x.push(v[0]);
            left.push(v[1] * 1e3);
            right.push(v.get(2).copied().unwrap_or(f64::NAN) * 1e3);
        }
    }
    let mut lines = vec![Line {
        name: if two { "left track" } else { "profile" }.into(),
        x: x.clone(),
        y: left,
        ..Line::default()
    }];
    if two {
        lines.push(Line {
            name: "right track".into(),
            x,
            y: right,
            dashed: true,
            ..Line::default()
        });
    }
    p.figure(
        "road-profile",
        &plot::lines(
            "road profile on the deck",
            "x (m from the left end)",
            "elevation (mm)",
            &lines,
            &[],
        ),
        &format!(
            "ISO 8608 random profile (class {}, seed {}), Gd(n₀) = {:.3e} m³ at n₀ = {} cycle/m, RMS {} mm.",
            road["class"].as_str().unwrap_or("explicit Gd"),
            text(&road["seed"]),
            deck.gd_n0,
            num(deck.n0),
            num(deck.rms_m * 1e3)
        ),
    );
    let tmp = std::env::temp_dir().join(format!(
        "vbi-report-road-{}-{}.csv",
        std::process::id(),
        std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0, |d| d.as_nanos())
    ));
    let band = road["band"]
        .as_array()
        .and_then(|b| Some([b.first()?.as_f64()?, b.get(1)?.as_f64()?]))
        .unwrap_or([0.011, 2.83]);
    let psd = std::fs::write(&tmp, &long.csv)
        .ok()
        .and_then(|()| crate::partitions::road_classify(&tmp, 0, 100.0, band, true).ok());
    let _ = std::fs::remove_file(&tmp);
    match psd {
        Some((c, Some(svg))) => p.figure(
            "road-psd",
            &svg,
            &format!(
                "Welch PSD of {} m of the same profile against the ISO 8608 class lines: fitted Gd(n₀ = 0.1) = {:.3e} m³ → class {}.",
                num(psd_len),
                c.gd_n0,
                c.class
            ),
        ),
        _ => p.note("The PSD could not be estimated."),
    }
}
