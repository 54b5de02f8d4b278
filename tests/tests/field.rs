//! Field tests beside the model: synthetic field records with known truth
//! (a vbi run of the "as built" bridge, recorded at 50 Hz with an unknown
//! clock offset, sensor noise and a drift), imported and compared by the
//! real `vbi` binary; bad files; the sampling warning; the shipped Cao
//! Guanying example records.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use orchestrator::field::{process, synth};
use orchestrator::run::{self, Crossing};
use orchestrator::transport::{ShmOptions, TransportKind};
use vbi_tests::{bin, repo_root, scenario_path, shipped};

fn vbi(args: &[&str]) -> Output {
    Command::new(bin("vbi"))
        .args(args)
        .current_dir(repo_root())
        .output()
        .expect("vbi runs")
}

fn tmpdir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("vbi-field-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn json_of(o: &Output) -> serde_json::Value {
    assert!(
        o.status.success(),
        "{}\n{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    );
    serde_json::from_str(String::from_utf8_lossy(&o.stdout).trim()).expect("one JSON object")
}

fn f(v: &serde_json::Value) -> f64 {
    v.as_f64().unwrap_or_else(|| panic!("not a number: {v}"))
}

/// The as-built bridge (EI × 1.06, mass × 1.025, ζ = 2.5 %) crossed at
/// `speed_kmh`.
fn as_built(speed_kmh: f64, time_step: f64) -> Crossing {
    let s = shipped(
        "field-cao-guanying-as-built.toml",
        &[
            &format!("run.speed_kmh={speed_kmh}"),
            &format!("run.time_step={time_step}"),
        ],
    );
    let c = run::cross(&s, TransportKind::Inproc, &ShmOptions::default()).unwrap();
    assert!(c.outcome.failure.is_none());
    c
}

fn point(c: &Crossing, k: usize) -> (Vec<f64>, Vec<f64>) {
    let r = &c.outcome.history.records;
    (
        r.iter().map(|r| r.t).collect(),
        r.iter().map(|r| r.monitors.point_value[k]).collect(),
    )
}

/// The radar: 50 Hz, its clock 3.2173 s ahead of the simulation, starting
/// 2.6 s before the truck, noise 0.01 mm, drift 0.05 mm + 0.004 mm/s.
fn radar(seed: u64) -> synth::Instrument {
    synth::Instrument {
        sample_rate_hz: 50.0,
        time_offset_s: 3.2173,
        first_sample_s: 0.6,
        duration_s: 60.0,
        noise_std: 1e-5,
        drift: (5e-5, 4e-6),
        seed,
        anti_alias_hz: None,
    }
}

/// The accelerometer on the same logger: noise 1e-3 m/s² (≈ 100 µg), an
/// anti-aliasing filter at 20 Hz, no drift.
fn accelerometer(seed: u64) -> synth::Instrument {
    synth::Instrument {
        noise_std: 1e-3,
        drift: (0.0, 0.0),
        anti_alias_hz: Some(20.0),
        ..radar(seed)
    }
}

const SIDECAR_30: &str = r#"
[record]
description = "synthetic: as-built run, 50 Hz radar, noise, clock offset, drift"

[crossing]
speed_kmh = 30.0
bridge_length_m = 25.0        # import only: when the truck has left
vehicle_length_m = 5.475

[[sensors]]
column = "mid"
station_m = 12.5

[[sensors]]
column = "quarter"
station_m = 6.25

[[sensors]]
column = "acc"
quantity = "acceleration"
station_m = 12.5
"#;

/// Writes the record of the radar's two targets; returns the CSV path.
fn write_record(dir: &Path, name: &str, c: &Crossing, ins: &synth::Instrument, sidecar: &str) -> PathBuf {
    let (tm, mid) = point(c, 0);
    let (_, quarter) = point(c, 1);
    let (_, acc) = point(c, 2);
    let (t, m) = synth::record(ins, &tm, &mid, 0);
    let (_, q) = synth::record(ins, &tm, &quarter, 1);
    let (_, a) = synth::record(&accelerometer(ins.seed), &tm, &acc, 2);
    let csv = dir.join(format!("{name}.csv"));
    synth::write_csv(
        &csv,
        &t,
        &[("mid", "mm", 1e3, &m), ("quarter", "mm", 1e3, &q), ("acc", "m/s2", 1.0, &a)],
        5,
        "synthetic radar record (see tests/tests/field.rs)",
    )
    .unwrap();
    std::fs::write(csv.with_extension("toml"), sidecar).unwrap();
    csv
}

/// The same processing on the clean simulated history at its own rate: the
/// truth of the measured impact factors.
fn true_processing(c: &Crossing, k: usize, f1: f64) -> process::Peaks {
    let (tm, y) = point(c, k);
    let v = c.outcome.vehicle.wheelbase_m;
    let speed = 30.0 / 3.6;
    let span = process::LoadedSpan {
        entry_s: Some(0.0),
        exit_s: Some((25.0 + v) / speed),
    };
    let fs = 1.0 / (tm[1] - tm[0]);
    process::process(&tm, &y, fs, f1, span, &Default::default(), Some(0.0), "m")
        .unwrap()
        .peaks
        .unwrap()
}

#[test]
fn synthetic_crossing_alignment_identification_im_and_updating_recover_the_truth() {
    let dir = tmpdir("truth");
    let c = as_built(30.0, 0.002);
    let f1_true = c.outcome.bridge.frequencies_hz[0];
    let ins = radar(11);
    let csv = write_record(&dir, "radar", &c, &ins, SIDECAR_30);
    let entry_true = ins.time_offset_s; // the truck enters at model time 0

    // Import alone: the rate is found from the time column; rise alignment;
    // f1 and ζ from the free vibration after the truck left.
    let j = json_of(&vbi(&["measured", "import", csv.to_str().unwrap(), "--json"]));
    assert!((f(&j["record"]["sample_rate_hz"]) - 50.0).abs() < 1e-6, "{}", j["record"]);
    let a = &j["alignment"];
    let (t0, s0) = (f(&a["entry_time_s"]), f(&a["entry_time_std_s"]));
    eprintln!("rise alignment: {t0} ± {s0} s (truth {entry_true})");
    assert!((t0 - entry_true).abs() <= 3.0 * s0.max(0.002), "rise {t0} ± {s0} vs {entry_true}");
    let m = &j["modal"];
    let (fm, zm, zh) = (
        f(&m["frequency_hz"]),
        f(&m["damping_log_decrement"]),
        f(&m["damping_half_power"]),
    );
    eprintln!("import: f1 {fm} (truth {f1_true}), ζ {zm} / {zh} (truth 0.025): {m}");
    assert!((fm - f1_true).abs() / f1_true <= 0.005, "f1 {fm} vs {f1_true}");
    assert!((zm - 0.025).abs() / 0.025 <= 0.10, "ζ log decrement {zm}");
    assert!((fm - f1_true).abs() <= f(&m["frequency_bound_hz"]), "f1 outside its bound: {m}");

    // Compare with the design model and update EI and mass.
    let out = dir.join("compare");
    let j = json_of(&vbi(&[
        "compare",
        scenario_path("cao-guanying-south.toml").to_str().unwrap(),
        csv.to_str().unwrap(),
        "--set",
        "run.time_step=0.002",
        "--fit",
        "bridge.flexural_rigidity",
        "--fit",
        "bridge.mass_per_length",
        "--out",
        out.to_str().unwrap(),
        "--json",
    ]));
    let a = &j["alignment"];
    let t0 = f(&a["entry_time_s"]);
    eprintln!("model alignment: {t0} ± {} s (truth {entry_true}): {a}", f(&a["entry_time_std_s"]));
    assert!((t0 - entry_true).abs() <= 1.0 / 50.0, "model alignment {t0} vs {entry_true}");
    let u = &j["updated"]["fit"];
    let (ei, mass) = (f(&u["factors"][0]), f(&u["factors"][1]));
    eprintln!("updated: EI × {ei}, mass × {mass} (truth 1.06, 1.025): {u}");
    assert!((ei - 1.06).abs() / 1.06 <= 0.01, "EI factor {ei}");
    assert!((mass - 1.025).abs() / 1.025 <= 0.02, "mass factor {mass}");

    // Measured IM within the noise band (2σ) of the true one (the same
    // definitions on the clean history).
    for (k, s) in j["sensors"].as_array().unwrap().iter().enumerate().take(2) {
        let truth = true_processing(&c, k, f1_true);
        let p = &s["measured"]["peaks"];
        for (name, t, std) in [
            ("ratio", truth.im_ratio, "im_ratio_std"),
            ("trough", truth.im_trough, "im_trough_std"),
        ] {
            let im = f(&p[format!("im_{name}")]);
            let band = 2.0 * f(&p[std]);
            eprintln!("{} IM {name}: measured {im} ± {band}, true {t}", s["name"]);
            assert!((im - t).abs() <= band, "{} IM {name}: {im} ± {band} vs {t}", s["name"]);
            assert!(band < 0.02, "the noise band {band} is too wide to say anything");
        }
    }
    for f in ["report.md", "compare.json", "mid.svg", "quarter.svg", "simulated/history.csv"] {
        assert!(out.join(f).exists(), "{f} missing");
    }
}
