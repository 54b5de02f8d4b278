//! End-to-end tests of the real `vbi` binary: outputs, JSON mode, bad input.

use std::process::{Command, Output};

use vbi_tests::{bin, repo_root, scenario_path};

fn vbi(args: &[&str]) -> Output {
    Command::new(bin("vbi"))
        .args(args)
        .current_dir(repo_root())
        .output()
        .expect("vbi runs")
}

fn tmpdir(name: &str) -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("vbi-test-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

#[test]
fn run_writes_summary_and_history() {
    let out_dir = tmpdir("run");
    let q = scenario_path("quickstart.toml");
    let o = vbi(&[
        "run",
        q.to_str().unwrap(),
        "--out",
        out_dir.to_str().unwrap(),
        "--json",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let stdout = String::from_utf8(o.stdout).unwrap();
    let j: serde_json::Value =
        serde_json::from_str(stdout.trim()).expect("exactly one JSON object on stdout");
    let file: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out_dir.join("summary.json")).unwrap())
            .unwrap();
    assert_eq!(j["impact_factor"], file["impact_factor"]);
    for key in [
        "impact_factor",
        "max_dynamic_deflection_m",
        "max_static_deflection_m",
        "steps",
        "wall_time_s",
    ] {
        assert!(file[key].is_number(), "summary lacks {key}");
    }
    for key in [
        "scheme",
        "iterations_total",
        "iterations_max",
        "iterations_mean",
        "max_ratio_to_limit",
        "converged",
    ] {
        assert!(
            !file["coupling"][key].is_null(),
            "summary.coupling lacks {key}"
        );
    }
    assert_eq!(file["coupling"]["converged"], true);
    // The proof of convergence: every measure met its limit or its floor at
    // every accepted step, and no ratio to its bound exceeds 1.
    let steps = file["steps"].as_u64().unwrap();
    let ratio = file["coupling"]["max_ratio_to_limit"].as_f64().unwrap();
    assert!(ratio <= 1.0, "max ratio to limit {ratio}");
    for m in file["coupling"]["measures"].as_array().unwrap() {
        let n = |k: &str| m[k].as_u64().unwrap();
        assert_eq!(
            n("accepted_by_limit") + n("accepted_by_floor"),
            steps,
            "{m}"
        );
        assert_eq!(n("unmet"), 0, "{m}");
        assert!(m["worst_ratio_to_limit"].as_f64().unwrap() <= 1.0, "{m}");
        assert!(m["worst_ratio_to_floor"].as_f64().unwrap() <= 1.0, "{m}");
    }
    assert!(file["bridge"]["frequencies_hz"][0].as_f64().unwrap() > 3.0);
    assert_eq!(file["scenario"]["run"]["speed"], 25.0);
    // IM is consistent with the reported maxima.
    let im = file["impact_factor"].as_f64().unwrap();
    let dd = file["max_dynamic_deflection_m"].as_f64().unwrap();
    let sd = file["max_static_deflection_m"].as_f64().unwrap();
    assert!((im - (dd / sd - 1.0)).abs() < 1e-15);
    // Static reference of a 20 t quarter car at midspan: PL³/48EI.
    let exact = 20_000.0 * 9.81 * 30f64.powi(3) / (48.0 * 5.0e10);
    assert!((sd - exact).abs() / exact < 1e-6, "static {sd} vs {exact}");

    let hist = std::fs::read_to_string(out_dir.join("history.csv")).unwrap();
    let header: Vec<&str> = hist.lines().next().unwrap().split(',').collect();
    for col in [
        "t",
        "vehicle_x",
        "deflection_m",
        "moment_Nm",
        "contact_force_N",
        "body_acceleration_mps2",
    ] {
        assert!(
            header.contains(&col),
            "history lacks column {col}: {header:?}"
        );
    }
    let rows = hist.lines().count() - 1;
    assert_eq!(rows as u64, file["steps"].as_u64().unwrap() + 1);
}

#[test]
fn modes_and_check_print_one_json_object() {
    let q = scenario_path("cao-guanying-south.toml");
    let o = vbi(&["modes", q.to_str().unwrap(), "--json"]);
    assert!(o.status.success());
    let j: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let f1 = j["frequencies_hz"][0].as_f64().unwrap();
    assert!((f1 - 5.33).abs() < 0.01, "Cao Guanying f1 = {f1}");
    let o = vbi(&["check", q.to_str().unwrap(), "--json"]);
    assert!(o.status.success());
    let j: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let mass = j["vehicle"]["total_mass_kg"].as_f64().unwrap();
    assert!((mass - 34_000.0).abs() < 1e-6);
}

fn assert_fails_naming(o: &Output, needles: &[&str]) {
    assert!(!o.status.success(), "expected failure");
    let err = String::from_utf8_lossy(&o.stderr);
    for n in needles {
        assert!(err.contains(n), "stderr does not name `{n}`:\n{err}");
    }
}

#[test]
fn bad_input_fails_with_a_message_naming_key_and_file() {
    let q = scenario_path("quickstart.toml");
    let qs = q.to_str().unwrap();
    let o = vbi(&["check", qs, "--set", "vehicle.sprung_mass=-18000"]);
    assert_fails_naming(&o, &["quickstart.toml", "vehicle.sprung_mass", "> 0"]);
    let o = vbi(&[
        "run",
        qs,
        "--set",
        "run.time_step=0",
        "--out",
        tmpdir("bad").to_str().unwrap(),
    ]);
    assert_fails_naming(&o, &["quickstart.toml", "run.time_step", "0.1] (s)"]);

    let dir = tmpdir("unknown");
    let bad = dir.join("typo.toml");
    let text = std::fs::read_to_string(&q)
        .unwrap()
        .replace("tyre_damping", "tire_damping");
    std::fs::write(&bad, text).unwrap();
    let o = vbi(&["check", bad.to_str().unwrap()]);
    assert_fails_naming(&o, &["typo.toml", "tire_damping"]);

    let o = vbi(&["run", "scenarios/does-not-exist.toml"]);
    assert_fails_naming(&o, &["does-not-exist.toml"]);
}

#[test]
fn every_shipped_scenario_is_valid() {
    let mut n = 0;
    for e in std::fs::read_dir(repo_root().join("scenarios")).unwrap() {
        let p = e.unwrap().path();
        if p.extension().is_some_and(|x| x == "toml") && !p.to_string_lossy().contains("sweep") {
            let o = vbi(&["check", p.to_str().unwrap()]);
            assert!(
                o.status.success(),
                "{}: {}",
                p.display(),
                String::from_utf8_lossy(&o.stderr)
            );
            n += 1;
        }
    }
    assert!(n >= 2);
}

#[test]
fn road_generate_is_reproducible_and_classify_finds_the_class() {
    let dir = tmpdir("road");
    let a = dir.join("a.csv");
    let b = dir.join("b.csv");
    let c = dir.join("c.csv");
    for (path, seed) in [(&a, "7"), (&b, "7"), (&c, "8")] {
        let o = vbi(&[
            "road",
            "generate",
            "--class",
            "D",
            "--length",
            "400",
            "--dx",
            "0.05",
            "--seed",
            seed,
            "--tracks",
            "2",
            "--out",
            path.to_str().unwrap(),
        ]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    }
    let (ta, tb, tc) = (
        std::fs::read(&a).unwrap(),
        std::fs::read(&b).unwrap(),
        std::fs::read(&c).unwrap(),
    );
    assert!(ta == tb, "same seed must give identical files");
    assert!(ta != tc, "another seed must give another profile");
    let svg = dir.join("psd.svg");
    let o = vbi(&[
        "road",
        "classify",
        a.to_str().unwrap(),
        "--json",
        "--plot",
        svg.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let j: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(j["class"], "D");
    let gd = j["gd_n0"].as_f64().unwrap();
    assert!((gd / 1024e-6 - 1.0).abs() < 0.25, "Gd(n0) {gd}");
    assert!(std::fs::read_to_string(&svg).unwrap().starts_with("<svg"));
}

#[test]
fn road_file_outside_the_path_is_refused_with_its_name() {
    let dir = tmpdir("roadfile");
    let f = dir.join("short.csv");
    std::fs::write(&f, "x_m,left_m\n0,0\n10,0.001\n").unwrap();
    let q = scenario_path("quickstart.toml");
    let set = format!("road.file=\"{}\"", f.display());
    let o = vbi(&[
        "run",
        q.to_str().unwrap(),
        "--transport",
        "inproc",
        "--out",
        dir.to_str().unwrap(),
        "--set",
        "road.profile=\"file\"",
        "--set",
        &set,
    ]);
    assert_fails_naming(&o, &["short.csv", "covers"]);
}

#[test]
fn vehicle_info_lists_modes_and_loads() {
    let o = vbi(&[
        "vehicle",
        "info",
        scenario_path("quickstart.toml").to_str().unwrap(),
        "--json",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let j: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(j["total_mass_kg"], 20_000.0);
    assert_eq!(j["static_axle_loads_n"][0], 20_000.0 * 9.81);
    // Two-DOF closed form for the quickstart quarter car.
    let (ms, mu, ks, kt) = (18_000.0f64, 2_000.0f64, 2.0e6f64, 8.0e6f64);
    let b = ks / ms + (ks + kt) / mu;
    let disc = (b * b - 4.0 * ks * kt / (ms * mu)).sqrt();
    let f = |w2: f64| w2.sqrt() / (2.0 * std::f64::consts::PI);
    let fj: Vec<f64> = j["frequencies_hz"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_f64().unwrap())
        .collect();
    assert!(
        (fj[0] - f((b - disc) / 2.0)).abs() < 1e-9 && (fj[1] - f((b + disc) / 2.0)).abs() < 1e-9,
        "{fj:?}"
    );
    assert_eq!(j["modes"][0], "bounce");
    assert_eq!(j["modes"][1], "wheel hop");
}

#[test]
fn a_closed_pipe_ends_the_cli_quietly() {
    // `vbi modes … | head`: the reader is gone before vbi writes.
    let mut child = Command::new(bin("vbi"))
        .arg("modes")
        .arg(scenario_path("t-beam-25m.toml"))
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    drop(child.stdout.take());
    let o = child.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "status {:?}: {stderr}", o.status);
    assert!(
        !stderr.contains("panicked") && !stderr.contains("Broken pipe"),
        "{stderr}"
    );
}

#[test]
fn tiny_numbers_in_errors_read_as_written() {
    let o = vbi(&[
        "check",
        scenario_path("quickstart.toml").to_str().unwrap(),
        "--set",
        "run.time_step=1e-9",
    ]);
    assert!(!o.status.success());
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(
        e.contains("run.time_step` = 1e-9") && e.contains("[1e-6, 0.1]"),
        "{e}"
    );
}

/// The three executables are linked position-dependent on Linux/glibc
/// (`build/position-dependent.rs`: a PIE of this size applies ≈ 26 000
/// relocations at every start). ELF header: `e_type` (bytes 16–17, little
/// endian) is 2 for an executable, 3 for a PIE / shared object.
#[cfg(all(target_os = "linux", target_env = "gnu"))]
#[test]
fn the_executables_are_linked_position_dependent() {
    if std::env::var_os("VBI_PIE").is_some_and(|v| v != "0") {
        return; // built as PIE on request
    }
    for name in ["vbi", "vehicle-proc", "bridge-proc"] {
        let mut head = [0u8; 18];
        use std::io::Read;
        std::fs::File::open(bin(name))
            .and_then(|mut f| f.read_exact(&mut head))
            .expect("ELF header");
        assert_eq!(&head[..4], b"\x7fELF", "{name} is an ELF file");
        let e_type = u16::from_le_bytes([head[16], head[17]]);
        assert_eq!(e_type, 2, "{name}: e_type {e_type} (3 = PIE)");
    }
}
