//! Outputs read the way their readers read them: `history.csv` by header
//! name, every row complete, every named column meaning what its name says
//! (checked against summary.json, which is computed independently from the
//! records), for every shipped scenario; and the run length on curved decks.

use std::collections::HashMap;
use std::path::Path;
use std::process::Command;

use vbi_tests::{bin, repo_root, run_inproc, shipped};

/// A CSV read by header name.
struct Csv {
    header: Vec<String>,
    rows: Vec<Vec<String>>,
}

impl Csv {
    fn read(path: &Path) -> Self {
        let text = std::fs::read_to_string(path).unwrap();
        let mut lines = text.lines();
        let header: Vec<String> = lines
            .next()
            .unwrap()
            .split(',')
            .map(str::to_owned)
            .collect();
        let rows = lines
            .map(|l| l.split(',').map(str::to_owned).collect())
            .collect();
        Self { header, rows }
    }

    fn col(&self, name: &str) -> Option<Vec<f64>> {
        let k = self.header.iter().position(|h| h == name)?;
        Some(
            self.rows
                .iter()
                .map(|r| r[k].parse::<f64>().unwrap_or(f64::NAN))
                .collect(),
        )
    }
}

fn max(v: &[f64]) -> f64 {
    v.iter().copied().fold(f64::NEG_INFINITY, f64::max)
}

fn max_abs(v: &[f64]) -> f64 {
    v.iter().fold(0.0, |a: f64, b| a.max(b.abs()))
}

#[test]
fn every_shipped_history_reads_by_header_name_and_agrees_with_its_summary() {
    let dir = std::env::temp_dir().join(format!("vbi-outputs-{}", std::process::id()));
    let mut checked = 0;
    let mut scenarios: Vec<_> = std::fs::read_dir(repo_root().join("scenarios"))
        .unwrap()
        .flatten()
        .map(|e| e.path())
        .filter(|p| {
            p.extension().is_some_and(|e| e == "toml")
                && !p
                    .file_name()
                    .unwrap()
                    .to_string_lossy()
                    .starts_with("sweep-")
        })
        .collect();
    scenarios.sort();
    for path in scenarios {
        let name = path.file_stem().unwrap().to_string_lossy().into_owned();
        let out = dir.join(&name);
        let o = Command::new(bin("vbi"))
            .arg("run")
            .arg(&path)
            .args(["--transport", "inproc", "--out"])
            .arg(&out)
            .output()
            .unwrap();
        assert!(
            o.status.success(),
            "{name}: {}",
            String::from_utf8_lossy(&o.stderr)
        );
        let h = Csv::read(&out.join("history.csv"));
        let s: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap())
                .unwrap();
        // Every row as long as the header; every column name unique.
        for (i, r) in h.rows.iter().enumerate() {
            assert_eq!(r.len(), h.header.len(), "{name}: row {} is ragged", i + 1);
        }
        let mut seen = HashMap::new();
        for c in &h.header {
            assert!(
                seen.insert(c.clone(), ()).is_none(),
                "{name}: column {c} twice"
            );
        }
        assert_eq!(
            h.rows.len() as u64,
            s["steps"].as_u64().unwrap() + 1,
            "{name}"
        );
        let get = |k: &str| h.col(k).unwrap_or_else(|| panic!("{name}: no column {k}"));
        let num = |v: &serde_json::Value| v.as_f64().unwrap();
        // Headline columns = the summary's headline peaks.
        assert_eq!(
            max(&get("deflection_m")),
            num(&s["max_dynamic_deflection_m"]),
            "{name}"
        );
        assert_eq!(
            max(&get("static_deflection_m")),
            num(&s["max_static_deflection_m"]),
            "{name}"
        );
        assert_eq!(
            max(&get("moment_Nm")),
            num(&s["max_dynamic_moment_nm"]),
            "{name}"
        );
        assert_eq!(
            max(&get("static_moment_Nm")),
            num(&s["max_static_moment_nm"]),
            "{name}"
        );
        // Time on the step grid, the vehicle at x₀ + v t.
        let (t, x) = (get("t"), get("vehicle_x"));
        let dt = num(&s["time_step_s"]);
        let run = &s["scenario"]["run"];
        let v = run["speed"]
            .as_f64()
            .unwrap_or_else(|| num(&run["speed_kmh"]) / 3.6);
        for k in 0..t.len() {
            assert!(
                (t[k] - k as f64 * dt).abs() <= 1e-9 * dt.max(t[k]),
                "{name}: t[{k}]"
            );
            assert!(
                (x[k] - x[0] - v * t[k]).abs() <= 1e-9 * (1.0 + x[k].abs()),
                "{name}: x[{k}]"
            );
        }
        // The tyre columns are the contact force split by tyre.
        let tyres: Vec<Vec<f64>> = (1..)
            .map_while(|k| h.col(&format!("tyre{k}_force_N")))
            .collect();
        assert_eq!(
            tyres.len(),
            s["vehicle"]["contacts"]
                .as_array()
                .unwrap()
                .iter()
                .map(|c| c["wheel_id"].as_u64().unwrap() + 1)
                .max()
                .unwrap() as usize,
            "{name}: one column per tyre"
        );
        let total = get("contact_force_N");
        for k in 0..total.len() {
            let sum: f64 = tyres.iter().map(|c| c[k]).sum();
            assert!(
                (sum - total[k]).abs() <= 1e-9 * total[k].abs().max(1.0),
                "{name}: row {k}"
            );
        }
        // Body monitors: only those the vehicle reports, and they are not all zero.
        let monitors: Vec<&str> = s["vehicle"]["monitors"]
            .as_array()
            .unwrap()
            .iter()
            .map(|m| m.as_str().unwrap())
            .collect();
        for (m, col) in [
            ("body_displacement", "body_displacement_m"),
            ("body_acceleration", "body_acceleration_mps2"),
            ("body_pitch", "body_pitch_rad"),
            ("body_roll", "body_roll_rad"),
        ] {
            assert_eq!(monitors.contains(&m), h.col(col).is_some(), "{name}: {col}");
        }
        // Per girder: the summary's per-girder peaks.
        if let Some(girders) = s["girders"].as_array() {
            for g in girders {
                let k = g["girder"].as_u64().unwrap();
                let col = |q: &str| get(&format!("g{k}_{q}"));
                assert_eq!(
                    max(&col("deflection_m")),
                    num(&g["max_dynamic_deflection_m"]),
                    "{name} g{k}"
                );
                assert_eq!(
                    max(&col("static_deflection_m")),
                    num(&g["max_static_deflection_m"]),
                    "{name} g{k}"
                );
                assert_eq!(
                    max(&col("moment_Nm")),
                    num(&g["max_dynamic_moment_nm"]),
                    "{name} g{k}"
                );
                assert_eq!(
                    max(&col("static_moment_Nm")),
                    num(&g["max_static_moment_nm"]),
                    "{name} g{k}"
                );
                assert_eq!(
                    max_abs(&col("torque_Nm")),
                    num(&g["max_dynamic_torque_nm"]),
                    "{name} g{k}"
                );
            }
            // The headline columns are the headline girder's.
            let head = s["output_girder"].as_u64().unwrap();
            assert_eq!(
                get("deflection_m"),
                get(&format!("g{head}_deflection_m")),
                "{name}"
            );
        }
        // Reactions: the summary's dynamic peaks, one column per support line.
        let reactions = s["max_reactions_n"].as_array().unwrap();
        assert_eq!(
            reactions.len(),
            s["bridge"]["supports_m"].as_array().unwrap().len(),
            "{name}"
        );
        for (j, r) in reactions.iter().enumerate() {
            assert_eq!(
                max(&get(&format!("reaction{j}_N"))),
                num(&r[0]),
                "{name} reaction {j}"
            );
        }
        checked += 1;
    }
    assert!(checked >= 10, "only {checked} shipped scenarios");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn on_a_curved_deck_the_run_lasts_until_the_vehicle_has_left_its_lane() {
    // R = 180 m: the outer lane (y = −1.75 m) is longer than the reference
    // line, the inner one shorter; each run must end with the rear axle just
    // off the deck end of its own lane.
    for lane in ["-1.75", "1.75"] {
        let s = shipped(
            "curved-composite-3x35m.toml",
            &[
                &format!("run.lane_offset_m={lane}"),
                "run.free_vibration=0",
                "road.profile=\"smooth\"",
            ],
        );
        let y: f64 = lane.parse().unwrap();
        let r = s.bridge.radius_m.unwrap();
        let path = s.bridge.length_m * (r - y) / r;
        assert!(
            (s.bridge.path_length_m - path).abs() < 1e-9,
            "{}",
            s.bridge.path_length_m
        );
        let o = run_inproc(&s);
        let last = o.history.records.last().unwrap().vehicle_x;
        let past = last - path - o.vehicle.wheelbase_m;
        let step = s.run.speed_mps() * s.run.time_step;
        println!(
            "lane y = {y} m: path {path:.4} m (reference line {} m), last front-axle position {last:.4} m → rear axle {past:.4} m past the end",
            s.bridge.length_m
        );
        assert!(
            (-1e-9..step + 1e-9).contains(&past),
            "rear axle {past} m past the lane's end (one step = {step} m)"
        );
    }
}

#[test]
fn named_output_points_report_what_their_names_say() {
    // Quickstart beam (EI = 5e10 N·m², L = 30 m) under the quarter car,
    // without the static correction so that the Newmark identity below holds
    // for the whole response.
    let dir = std::env::temp_dir().join(format!("vbi-points-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let text = std::fs::read_to_string(vbi_tests::scenario_path("quickstart.toml")).unwrap();
    let path = dir.join("points.toml");
    std::fs::write(
        &path,
        format!(
            "{text}\n[[output.points]]\nname = \"mid\"\nstation_m = 15.0\nquantity = \"deflection\"\n\
             [[output.points]]\nname = \"mid\"\nstation_m = 15.0\nquantity = \"moment\"\n\
             [[output.points]]\nname = \"mid\"\nstation_m = 15.0\nquantity = \"acceleration\"\n\
             [[output.points]]\nname = \"quarter\"\nstation_m = 7.5\nquantity = \"deflection\"\n"
        ),
    )
    .unwrap();
    let out = dir.join("run");
    let o = Command::new(bin("vbi"))
        .arg("run")
        .arg(&path)
        .args([
            "--transport",
            "inproc",
            "--set",
            "bridge.static_correction=false",
            "--out",
        ])
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let h = Csv::read(&out.join("history.csv"));
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    let get = |k: &str| {
        h.col(k)
            .unwrap_or_else(|| panic!("no column {k}: {:?}", h.header))
    };
    // The midspan points are the headline monitor.
    assert_eq!(get("mid_deflection_m"), get("deflection_m"));
    assert_eq!(get("mid_moment_Nm"), get("moment_Nm"));
    assert_eq!(get("mid_static_deflection_m"), get("static_deflection_m"));
    let pts = s["points"].as_array().unwrap();
    assert_eq!(pts.len(), 4);
    assert_eq!(pts[0]["impact_factor"], s["impact_factor"]);
    // The quarter-point static peak: the maximum of the deflection influence
    // line at x = L/4, w = P x b (L² − x² − b²) / 6 L EI for a load at b from
    // the far support, largest at b² = (L² − x²)/3 (Hermite elements are
    // exact at the nodes; the load positions are 2.5 cm apart).
    let (p, l, ei) = (20_000.0 * 9.81, 30.0f64, 5.0e10);
    let x = l / 4.0;
    let b = ((l * l - x * x) / 3.0).sqrt();
    let exact = p * x * b * (l * l - x * x - b * b) / (6.0 * l * ei);
    let quarter = pts[3]["max_static"].as_f64().unwrap();
    assert!((quarter / exact - 1.0).abs() < 1e-6, "{quarter} vs {exact}");
    // Acceleration: Newmark's identity (u⁺ − 2u + u⁻)/Δt² = (a⁺ + 2a + a⁻)/4.
    let (w, acc) = (get("mid_deflection_m"), get("mid_acceleration_mps2"));
    let dt = s["time_step_s"].as_f64().unwrap();
    let peak = acc.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    let mut worst = 0.0f64;
    for k in 2..w.len() - 1 {
        let lhs = (w[k + 1] - 2.0 * w[k] + w[k - 1]) / (dt * dt);
        let rhs = (acc[k + 1] + 2.0 * acc[k] + acc[k - 1]) / 4.0;
        worst = worst.max((lhs - rhs).abs());
    }
    println!("points: quarter-point static peak {quarter:.6e} m (closed form {exact:.6e}); Newmark acceleration identity {:.1e} of the peak {peak:.3} m/s²", worst / peak);
    assert!(worst <= 1e-6 * peak, "{worst:e} vs {peak:e}");
    assert!(pts[2]["impact_factor"].is_null(), "no static acceleration");
    // Bad points are refused naming the key.
    let o = Command::new(bin("vbi"))
        .arg("check")
        .arg(&path)
        .args([
            "--set",
            "output.points=[{ name = \"x\", station_m = 40.0, quantity = \"torque\" }]",
        ])
        .output()
        .unwrap();
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success());
    assert!(
        e.contains("output.points[0].station_m") && e.contains("output.points[0].quantity"),
        "{e}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn diagnostics_log_every_step_and_iteration_and_only_when_asked() {
    // `--diagnostics` writes iterations.csv (one row per step) and
    // convergence.csv (one row per coupling iteration), read by header and
    // checked against summary.json's coupling counts; a plain run writes
    // neither.
    let dir = std::env::temp_dir().join(format!("vbi-diagnostics-{}", std::process::id()));
    let scenario = repo_root().join("scenarios/vbi2d-case-b.toml");
    for diagnostics in [true, false] {
        let out = dir.join(if diagnostics { "with" } else { "without" });
        let mut cmd = Command::new(bin("vbi"));
        cmd.arg("run")
            .arg(&scenario)
            .args(["--transport", "inproc", "--out"])
            .arg(&out);
        if diagnostics {
            cmd.arg("--diagnostics");
        }
        let o = cmd.output().unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        if !diagnostics {
            assert!(!out.join("iterations.csv").exists());
            assert!(!out.join("convergence.csv").exists());
            continue;
        }
        let s: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap())
                .unwrap();
        let steps = s["steps"].as_u64().unwrap() as usize;
        let total = s["coupling"]["iterations_total"].as_u64().unwrap() as usize;
        let most = s["coupling"]["iterations_max"].as_u64().unwrap() as f64;
        let per_step = Csv::read(&out.join("iterations.csv"));
        let step = per_step.col("step").unwrap();
        assert_eq!(step.len(), steps);
        assert!(step.iter().enumerate().all(|(i, &k)| k == (i + 1) as f64));
        let its = per_step.col("iterations").unwrap();
        assert_eq!(its.iter().sum::<f64>() as usize, total);
        assert_eq!(max(&its), most);
        let per_iteration = Csv::read(&out.join("convergence.csv"));
        assert_eq!(per_iteration.rows.len(), total);
        // Each step's last iteration holds the final values of iterations.csv.
        let measure = &per_step.header[3];
        assert_eq!(&per_iteration.header[2], measure);
        let (last, k) = (
            per_iteration.col(measure).unwrap(),
            per_iteration.col("iteration").unwrap(),
        );
        let finals = per_step.col(measure).unwrap();
        let mut row = 0;
        for (i, &n) in its.iter().enumerate() {
            row += n as usize;
            assert_eq!(k[row - 1], n, "step {}", i + 1);
            assert_eq!(last[row - 1], finals[i], "step {}", i + 1);
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
}
