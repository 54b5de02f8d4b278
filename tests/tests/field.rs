//! Field tests beside the model: synthetic field records with known truth
//! (a vbi run of the "as built" bridge, recorded at 50 Hz with an unknown
//! clock offset, sensor noise and a drift), imported and compared by the
//! real `vbi` binary; bad files; the sampling warning; the shipped Cao
//! Guanying example records.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use orchestrator::field::record::MeasuredRecord;
use orchestrator::field::{dsp, import, modal, process, synth};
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

/// The radar: 50 Hz with an anti-aliasing filter at 20 Hz, its clock
/// 3.2173 s ahead of the simulation, starting 2.6 s before the truck, noise
/// 0.01 mm, drift 0.05 mm + 0.004 mm/s.
fn radar(seed: u64) -> synth::Instrument {
    synth::Instrument {
        sample_rate_hz: 50.0,
        time_offset_s: 3.2173,
        first_sample_s: 0.6,
        duration_s: 60.0,
        noise_std: 1e-5,
        drift: (5e-5, 4e-6),
        seed,
        anti_alias_hz: Some(20.0),
    }
}

/// The accelerometer on the same logger: noise 1e-3 m/s² (≈ 100 µg), an
/// anti-aliasing filter at 20 Hz, no drift.
fn accelerometer(radar: &synth::Instrument) -> synth::Instrument {
    synth::Instrument {
        noise_std: 1e-3,
        drift: (0.0, 0.0),
        anti_alias_hz: Some(20.0),
        ..radar.clone()
    }
}

const SIDECAR_30: &str = r#"
[record]
description = "synthetic: as-built run, 50 Hz radar, noise, clock offset, drift"
anti_alias_hz = 20.0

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
fn write_record(
    dir: &Path,
    name: &str,
    c: &Crossing,
    ins: &synth::Instrument,
    sidecar: &str,
) -> PathBuf {
    let (tm, mid) = point(c, 0);
    let (_, quarter) = point(c, 1);
    let (_, acc) = point(c, 2);
    let (t, m) = synth::record(ins, &tm, &mid, 0);
    let (_, q) = synth::record(ins, &tm, &quarter, 1);
    let (_, a) = synth::record(&accelerometer(ins), &tm, &acc, 2);
    let csv = dir.join(format!("{name}.csv"));
    synth::write_csv(
        &csv,
        &t,
        &[
            ("mid", "mm", 1e3, &m),
            ("quarter", "mm", 1e3, &q),
            ("acc", "m/s2", 1.0, &a),
        ],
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
    let j = json_of(&vbi(&[
        "measured",
        "import",
        csv.to_str().unwrap(),
        "--json",
    ]));
    assert!(
        (f(&j["record"]["sample_rate_hz"]) - 50.0).abs() < 1e-6,
        "{}",
        j["record"]
    );
    let a = &j["alignment"];
    let (t0, s0) = (f(&a["entry_time_s"]), f(&a["entry_time_std_s"]));
    eprintln!("rise alignment: {t0} ± {s0} s (truth {entry_true})");
    assert!(
        (t0 - entry_true).abs() <= 3.0 * s0.max(0.002),
        "rise {t0} ± {s0} vs {entry_true}"
    );
    let m = &j["modal"];
    let (fm, zm, zh) = (
        f(&m["frequency_hz"]),
        f(&m["damping_log_decrement"]),
        f(&m["damping_half_power"]),
    );
    eprintln!("import: f1 {fm} (truth {f1_true}), ζ {zm} / {zh} (truth 0.025): {m}");
    assert!(
        (fm - f1_true).abs() / f1_true <= 0.005,
        "f1 {fm} vs {f1_true}"
    );
    assert!((zm - 0.025).abs() / 0.025 <= 0.10, "ζ log decrement {zm}");
    assert!(
        (fm - f1_true).abs() <= f(&m["frequency_bound_hz"]),
        "f1 outside its bound: {m}"
    );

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
    eprintln!(
        "model alignment: {t0} ± {} s (truth {entry_true}): {a}",
        f(&a["entry_time_std_s"])
    );
    assert!(
        (t0 - entry_true).abs() <= 1.0 / 50.0,
        "model alignment {t0} vs {entry_true}"
    );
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
            assert!(
                (im - t).abs() <= band,
                "{} IM {name}: {im} ± {band} vs {t}",
                s["name"]
            );
            assert!(
                band < 0.02,
                "the noise band {band} is too wide to say anything"
            );
        }
    }
    for f in [
        "report.md",
        "compare.json",
        "mid.svg",
        "quarter.svg",
        "simulated/history.csv",
    ] {
        assert!(out.join(f).exists(), "{f} missing");
    }
}

/// A clean 50 Hz record of `n` rows with one deflection column.
fn clean_rows(n: usize) -> Vec<String> {
    (0..n)
        .map(|i| format!("{:.2},{:.4}", i as f64 * 0.02, 0.1 * (i as f64 * 0.3).sin()))
        .collect()
}

#[test]
fn bad_measured_files_are_refused_with_file_line_column_and_problem() {
    let dir = tmpdir("bad");
    let header = "time [s],G1 [mm]";
    let mut cases: Vec<(&str, Vec<String>, Vec<&str>)> = Vec::new();
    // line numbers: the header is line 1, data row i is line i + 2
    let mut r = clean_rows(100);
    r.swap(40, 41);
    cases.push((
        "backwards",
        r,
        vec!["line 43", "`time`", "is not after", "line 42"],
    ));
    let mut r = clean_rows(100);
    r.drain(50..55);
    cases.push((
        "gap",
        r,
        vec![
            "line 52",
            "gap of 0.12",
            "after line 51",
            "median step 0.02",
        ],
    ));
    let mut r = clean_rows(100);
    r[30] = "0.60,NaN".into();
    cases.push((
        "nan",
        r,
        vec!["line 32", "column 2 `G1`", "`NaN` is not a finite number"],
    ));
    let mut r = clean_rows(100);
    r[10] = "0.20,1.2.3".into();
    cases.push((
        "text",
        r,
        vec!["line 12", "column 2 `G1`", "`1.2.3` is not a number"],
    ));
    let mut r = clean_rows(100);
    r[70] = "1.40".into();
    cases.push(("short", r, vec!["line 72", "1 values, the header has 2"]));
    for (name, rows, expect) in &cases {
        let p = dir.join(format!("{name}.csv"));
        std::fs::write(&p, format!("{header}\n{}\n", rows.join("\n"))).unwrap();
        let o = vbi(&["measured", "import", p.to_str().unwrap()]);
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success(), "{name}: accepted");
        assert!(
            err.contains(p.to_str().unwrap()),
            "{name}: no file in {err}"
        );
        for e in expect {
            assert!(err.contains(e), "{name}: `{e}` not in {err}");
        }
    }
    // every problem at once, not only the first
    let mut r = clean_rows(100);
    r[10] = "0.20,x".into();
    r[20] = "0.40,y".into();
    let p = dir.join("two.csv");
    std::fs::write(&p, format!("{header}\n{}\n", r.join("\n"))).unwrap();
    let err = String::from_utf8_lossy(&vbi(&["measured", "import", p.to_str().unwrap()]).stderr)
        .into_owned();
    assert!(err.contains("line 12") && err.contains("line 22"), "{err}");
    // a unit nobody knows, a column without a unit
    let p = dir.join("unit.csv");
    std::fs::write(&p, "time [s],G1 [furlong],G2\n0,1,2\n").unwrap();
    let err = String::from_utf8_lossy(&vbi(&["measured", "import", p.to_str().unwrap()]).stderr)
        .into_owned();
    assert!(
        err.contains("`G1`: unit `furlong`") && err.contains("`G2`: no unit"),
        "{err}"
    );
    // sidecar keys: unknown, out of range, a nominal rate the time column contradicts
    let p = dir.join("side.csv");
    std::fs::write(&p, format!("{header}\n{}\n", clean_rows(100).join("\n"))).unwrap();
    for (side, expect) in [
        ("[crossing]\nsped_kmh = 30\n", "crossing.sped_kmh"),
        ("[crossing]\nspeed_kmh = -30\n", "crossing.speed_kmh"),
        (
            "[record]\nsampling_rate_hz = 100.0\n",
            "record.sampling_rate_hz",
        ),
        (
            "[record]\nanti_alias_hz = 30.0\n",
            "below the Nyquist frequency 25.0000 Hz",
        ),
        ("[[sensors]]\ncolumn = \"G9\"\n", "sensors[0].column \"G9\""),
    ] {
        std::fs::write(p.with_extension("toml"), side).unwrap();
        let o = vbi(&["measured", "import", p.to_str().unwrap()]);
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success(), "{side}: accepted");
        assert!(
            err.contains("side.") && err.contains(expect),
            "`{expect}` not in {err}"
        );
    }
}

#[test]
fn a_50_hz_record_below_2_56_f1_is_warned_about() {
    let dir = tmpdir("rate");
    let p = dir.join("r.csv");
    std::fs::write(
        &p,
        format!("time [s],G1 [mm]\n{}\n", clean_rows(200).join("\n")),
    )
    .unwrap();
    let o = vbi(&[
        "measured",
        "import",
        p.to_str().unwrap(),
        "--first-frequency",
        "22",
        "--json",
    ]);
    let err = String::from_utf8_lossy(&o.stderr).into_owned();
    let j = json_of(&o);
    let w = j["record"]["warnings"].as_array().unwrap();
    assert_eq!(w.len(), 1, "{j}");
    let w = w[0].as_str().unwrap();
    assert!(
        w.contains("50.0000 Hz") && w.contains("2.56 × 22") && w.contains("56.3"),
        "{w}"
    );
    assert!(err.contains("warning:") && err.contains("2.56"), "{err}");
    // 5.42 Hz needs 13.9 Hz: no warning
    let j = json_of(&vbi(&[
        "measured",
        "import",
        p.to_str().unwrap(),
        "--first-frequency",
        "5.42",
        "--json",
    ]));
    assert_eq!(j["record"]["warnings"].as_array().unwrap().len(), 0, "{j}");
    // vbi compare takes f1 from the model: a stiff deck (f1 ≈ 22 Hz) is warned about
    let c = as_built(30.0, 0.002);
    let csv = write_record(&dir, "radar", &c, &radar(3), SIDECAR_30);
    let j = json_of(&vbi(&[
        "compare",
        scenario_path("cao-guanying-south.toml").to_str().unwrap(),
        csv.to_str().unwrap(),
        "--set",
        "run.time_step=0.002",
        "--set",
        "bridge.flexural_rigidity=1.2e12",
        "--out",
        dir.join("out").to_str().unwrap(),
        "--json",
    ]));
    let f1 = f(&j["model"]["f1_hz"]);
    assert!(f1 > 50.0 / 2.56, "{f1}");
    assert!(
        j["warnings"]
            .as_array()
            .unwrap()
            .iter()
            .any(|w| w.as_str().unwrap().contains("below 2.56 × f1")),
        "{}",
        j["warnings"]
    );
}

#[test]
fn axle_passages_from_a_support_reaction_give_speed_and_entry() {
    // The left support's reaction of a simply supported span steps up by
    // each axle's load as it enters: R = Σ Pᵢ (1 − xᵢ/L) for 0 ≤ xᵢ ≤ L
    // (closed form, the static axle loads of the test truck), recorded at
    // 50 Hz with 0.3 kN noise.
    let dir = tmpdir("axles");
    let c = as_built(30.0, 0.002);
    let loads = c.outcome.vehicle.static_axle_loads_n.clone();
    let d = [0.0, 4.125, 5.475];
    let (v, l) = (30.0 / 3.6, 25.0);
    let tm: Vec<f64> = (0..6000).map(|i| i as f64 * 1e-3).collect();
    let reaction: Vec<f64> = tm
        .iter()
        .map(|&t| {
            loads
                .iter()
                .zip(d)
                .map(|(p, d)| {
                    let x = v * t - d;
                    if (0.0..=l).contains(&x) {
                        p * (1.0 - x / l)
                    } else {
                        0.0
                    }
                })
                .sum()
        })
        .collect();
    let ins = synth::Instrument {
        noise_std: 300.0,
        drift: (0.0, 0.0),
        anti_alias_hz: None,
        ..radar(5)
    };
    let (t, r) = synth::record(&ins, &tm, &reaction, 0);
    let csv = dir.join("r.csv");
    synth::write_csv(&csv, &t, &[("R0", "kN", 1e-3, &r)], 3, "left reaction").unwrap();
    std::fs::write(
        csv.with_extension("toml"),
        "[crossing]\nalignment = \"axles\"\naxle_sensor = \"R0\"\naxle_station_m = 0.0\naxle_offsets_m = [4.125, 5.475]\n",
    )
    .unwrap();
    let j = json_of(&vbi(&[
        "measured",
        "import",
        csv.to_str().unwrap(),
        "--json",
    ]));
    let a = &j["alignment"];
    eprintln!("{a}");
    let (t0, speed) = (f(&a["entry_time_s"]), f(&a["speed_mps"]));
    assert!((t0 - ins.time_offset_s).abs() <= 1.0 / 50.0, "entry {t0}");
    assert!((speed - v).abs() / v <= 0.01, "speed {speed}");
    assert!(
        (t0 - ins.time_offset_s).abs() <= 3.0 * f(&a["entry_time_std_s"]),
        "{a}"
    );
}

#[test]
fn measured_im_of_a_rough_crossing_is_within_its_noise_band() {
    // A class C deck at 40 km/h: an impact factor well above the noise. The
    // band is a 95 % statement: over 12 noise seeds, at least 10 measured
    // IMs (of each definition) lie within 2σ of the true one, and their
    // mean error is inside the band too (the maximum of a noisy record is
    // biased upward by about one σ of its peak: measured, not hidden).
    let dir = tmpdir("rough");
    let s = shipped(
        "field-cao-guanying-as-built.toml",
        &[
            "run.speed_kmh=40",
            "run.time_step=0.002",
            "road.profile=\"iso8608\"",
            "road.class=\"C\"",
            "road.seed=4",
        ],
    );
    let c = run::cross(&s, TransportKind::Inproc, &ShmOptions::default()).unwrap();
    let f1 = c.outcome.bridge.frequencies_hz[0];
    let (tm, y) = point(&c, 0);
    let speed = 40.0 / 3.6;
    let span = process::LoadedSpan {
        entry_s: Some(0.0),
        exit_s: Some((25.0 + c.outcome.vehicle.wheelbase_m) / speed),
    };
    let truth = process::process(
        &tm,
        &y,
        500.0,
        f1,
        span,
        &Default::default(),
        Some(0.0),
        "m",
    )
    .unwrap()
    .peaks
    .unwrap();
    let side = SIDECAR_30.replace("speed_kmh = 30.0", "speed_kmh = 40.0");
    let seeds = 12;
    let (mut inside, mut z_sum) = ([0usize; 2], [0.0f64; 2]);
    for seed in 0..seeds {
        let csv = write_record(&dir, &format!("rough{seed}"), &c, &radar(100 + seed), &side);
        let r = import::analyse(MeasuredRecord::load(&csv, None).unwrap()).unwrap();
        let (name, p) = &r.processed[0];
        assert_eq!(name, "mid");
        let p = p.peaks.unwrap();
        for (k, (im, std, t)) in [
            (p.im_ratio, p.im_ratio_std, truth.im_ratio),
            (p.im_trough, p.im_trough_std, truth.im_trough),
        ]
        .into_iter()
        .enumerate()
        {
            assert!(
                2.0 * std < 0.5 * t,
                "band {} not small beside {t}",
                2.0 * std
            );
            inside[k] += usize::from((im - t).abs() <= 2.0 * std);
            z_sum[k] += (im - t) / std;
        }
    }
    eprintln!(
        "rough (true IM ratio {:.4}, trough {:.4}): within 2σ {inside:?} of {seeds}, mean z {:?}",
        truth.im_ratio,
        truth.im_trough,
        z_sum.map(|z| z / seeds as f64)
    );
    for k in 0..2 {
        assert!(
            inside[k] >= 10,
            "{k}: only {} of {seeds} within the band",
            inside[k]
        );
        assert!(
            (z_sum[k] / seeds as f64).abs() < 2.0,
            "{k}: biased, mean z {}",
            z_sum[k] / seeds as f64
        );
    }
}

#[test]
fn free_decay_bounds_cover_the_truth() {
    // 40 noisy free decays (f = 5.42 Hz, ζ = 0.025, noise 2 % of the first
    // amplitude, 50 Hz, 10 s): the 95 % bounds of f and of ζ by logarithmic
    // decrement must hold the truth in ≥ 90 % of them, and the estimates
    // meet the accuracy the field tests need.
    let (f0, z0, fs): (f64, f64, f64) = (5.42, 0.025, 50.0);
    let w = 2.0 * std::f64::consts::PI * f0;
    let wd = w * (1.0 - z0 * z0).sqrt();
    let (mut cover_f, mut cover_z, mut worst_f, mut worst_z) = (0, 0, 0.0f64, 0.0f64);
    let runs = 40;
    for seed in 0..runs {
        let mut g = synth::Gaussian::new(seed);
        let phase = seed as f64 * 0.37;
        let x: Vec<f64> = (0..500)
            .map(|i| {
                let t = i as f64 / fs;
                (-z0 * w * t).exp() * (wd * t + phase).cos() + 0.02 * g.sample()
            })
            .collect();
        let e = modal::free_decay(&x, fs, 0.0, 0.02, None).unwrap();
        cover_f += usize::from((e.frequency_hz - f0).abs() <= e.frequency_bound_hz);
        cover_z +=
            usize::from((e.damping_log_decrement - z0).abs() <= e.damping_log_decrement_bound);
        worst_f = worst_f.max((e.frequency_hz - f0).abs() / f0);
        worst_z = worst_z.max((e.damping_log_decrement - z0).abs() / z0);
    }
    eprintln!("coverage f {cover_f}/{runs}, ζ {cover_z}/{runs}; worst error f {worst_f:.2e}, ζ {worst_z:.3}");
    assert!(
        cover_f * 10 >= runs as usize * 9,
        "f bound covers {cover_f}/{runs}"
    );
    assert!(
        cover_z * 10 >= runs as usize * 9,
        "ζ bound covers {cover_z}/{runs}"
    );
    assert!(
        worst_f <= 0.005 && worst_z <= 0.10,
        "f {worst_f}, ζ {worst_z}"
    );
}

#[test]
fn ambient_record_by_random_decrement() {
    // A single-degree-of-freedom oscillator (f = 5.42 Hz, ζ = 0.02) under
    // white noise, integrated at 1 kHz (Newmark, average acceleration),
    // anti-alias filtered and recorded at 50 Hz for 10 minutes.
    let (f0, z0): (f64, f64) = (5.42, 0.02);
    let w = 2.0 * std::f64::consts::PI * f0;
    let (h, n) = (1e-3, 600_000);
    let mut g = synth::Gaussian::new(99);
    let (mut x, mut v, mut a) = (0.0, 0.0, 0.0);
    let keff = w * w + 2.0 * z0 * w * 2.0 / h + 4.0 / (h * h);
    let mut y = Vec::with_capacity(n);
    for _ in 0..n {
        let p = g.sample();
        let rhs = p + (4.0 / (h * h)) * x + (4.0 / h) * v + a + 2.0 * z0 * w * (2.0 / h * x + v);
        let xn = rhs / keff;
        let vn = 2.0 / h * (xn - x) - v;
        let an = 4.0 / (h * h) * (xn - x) - 4.0 / h * v - a;
        (x, v, a) = (xn, vn, an);
        y.push(x);
    }
    let y = dsp::lowpass(&y, 1000.0, 20.0, 4).unwrap();
    let rec: Vec<f64> = y.iter().step_by(20).copied().collect();
    let e = modal::ambient(&rec, 50.0, 0.0, None).unwrap();
    eprintln!("{e:?}");
    assert!((e.frequency_hz - f0).abs() / f0 <= 0.005, "{e:?}");
    // ambient damping is uncertain (a 10-minute record): its bound must
    // hold the truth, and say something
    assert!(
        (e.damping_log_decrement - z0).abs() <= e.damping_log_decrement_bound,
        "{e:?}"
    );
    assert!(e.damping_log_decrement_bound <= 0.5 * z0, "{e:?}");
    assert!((e.frequency_hz - f0).abs() <= e.frequency_bound_hz, "{e:?}");
    assert!((e.welch_peak_hz.unwrap() - f0).abs() / f0 <= 0.01, "{e:?}");
}

/// The shipped example: the as-built bridge crossed at `speed_kmh`, as the
/// radar (and an accelerometer on the same logger) recorded it. Returns the
/// CSV text and the sidecar.
fn example(speed_kmh: f64, seed: u64, offset_s: f64) -> (String, String) {
    let c = as_built(speed_kmh, 0.001);
    let ins = synth::Instrument {
        time_offset_s: offset_s,
        ..radar(seed)
    };
    let dir = tmpdir(&format!("example{speed_kmh}"));
    let sidecar = format!(
        r#"# Synthetic field record of the Cao Guanying South Bridge (made by
# tests/tests/field.rs from scenarios/field-cao-guanying-as-built.toml: a vbi
# run of the "as built" bridge recorded by a 50 Hz radar — anti-aliasing
# filter at 20 Hz, noise 0.01 mm, drift 0.05 mm + 0.004 mm/s, its own clock —
# and an accelerometer, noise 1e-3 m/s²). See docs/field-tests.md.
[record]
description = "34 t test truck at {speed_kmh} km/h, radar targets at midspan and quarter span, accelerometer at midspan"
anti_alias_hz = 20.0        # the logger's anti-aliasing filter

[crossing]
speed_kmh = {speed_kmh}
bridge_length_m = 25.0      # for `vbi measured import` alone (compare takes the model's)
vehicle_length_m = 5.475

[[sensors]]
column = "mid"
quantity = "deflection"
station_m = 12.5

[[sensors]]
column = "quarter"
quantity = "deflection"
station_m = 6.25

[[sensors]]
column = "acc"
quantity = "acceleration"
station_m = 12.5
"#
    );
    let csv = write_record(&dir, "r", &c, &ins, &sidecar);
    (std::fs::read_to_string(csv).unwrap(), sidecar)
}

/// Equal numbers to the last printed digit, line by line.
fn same_record(a: &str, b: &str) -> bool {
    let (la, lb): (Vec<&str>, Vec<&str>) = (a.lines().collect(), b.lines().collect());
    la.len() == lb.len()
        && la.iter().zip(&lb).all(|(x, y)| {
            x == y || {
                let p = |l: &str| {
                    l.split(',')
                        .map(|v| v.parse::<f64>().ok())
                        .collect::<Vec<_>>()
                };
                let (px, py) = (p(x), p(y));
                px.len() == py.len()
                    && px.iter().zip(&py).all(|(u, v)| match (u, v) {
                        (Some(u), Some(v)) => (u - v).abs() <= 1.5e-5,
                        _ => false,
                    })
            }
        })
}

#[test]
fn cao_guanying_compared_to_its_records_at_20_and_30_kmh() {
    let data = repo_root().join("scenarios/data/field");
    let out = tmpdir("cao");
    for (speed, seed, offset) in [(20.0, 2020, 5.113), (30.0, 2030, 3.2173)] {
        let name = format!("cao-guanying-{speed}kmh");
        let (csv, side) = example(speed, seed, offset);
        let path = data.join(format!("{name}.csv"));
        if std::env::var_os("VBI_WRITE_FIELD_EXAMPLES").is_some() {
            std::fs::create_dir_all(&data).unwrap();
            std::fs::write(&path, &csv).unwrap();
            std::fs::write(path.with_extension("toml"), &side).unwrap();
        }
        let shipped = std::fs::read_to_string(&path)
            .expect("shipped example (VBI_WRITE_FIELD_EXAMPLES=1 writes it)");
        assert!(
            same_record(&shipped, &csv),
            "{name}.csv is not what the generator makes"
        );
        assert_eq!(
            std::fs::read_to_string(path.with_extension("toml")).unwrap(),
            side
        );
        let dir = out.join(&name);
        let mut args = vec![
            "compare".to_owned(),
            "scenarios/cao-guanying-south.toml".into(),
            format!("scenarios/data/field/{name}.csv"),
            "--out".into(),
            dir.to_str().unwrap().into(),
            "--json".into(),
        ];
        if speed == 30.0 {
            args.extend(
                [
                    "--fit",
                    "bridge.flexural_rigidity",
                    "--fit",
                    "bridge.mass_per_length",
                ]
                .map(String::from),
            );
        }
        let a: Vec<&str> = args.iter().map(String::as_str).collect();
        let j = json_of(&vbi(&a));
        eprintln!("{name}: {}", serde_json::to_string_pretty(&j["sensors"].as_array().unwrap().iter().map(|s| serde_json::json!({
            "sensor": s["name"], "eta_dyn": s["calibration_coefficient_dynamic"], "eta_static": s["calibration_coefficient_static"],
            "sim_to_meas": [s["simulated_to_measured_dynamic"], s["simulated_to_measured_static"]],
            "rms_rel": s["rms_difference_relative"], "corr": s["correlation"],
            "meas_peak": s["measured"]["peaks"]["dynamic_peak"], "sim_peak": s["simulated"]["peaks"]["dynamic_peak"],
            "meas_static": s["measured"]["peaks"]["static_peak"], "sim_crawl": s["simulated_static_peak_crawl"],
            "im_ratio": [s["measured"]["peaks"]["im_ratio"], s["measured"]["peaks"]["im_ratio_std"], s["simulated"]["peaks"]["im_ratio"]],
            "im_trough": [s["measured"]["peaks"]["im_trough"], s["measured"]["peaks"]["im_trough_std"], s["simulated"]["peaks"]["im_trough"]],
            "im_crawl": s["simulated_im_crawl"],
        })).collect::<Vec<_>>()).unwrap());
        eprintln!(
            "{name}: alignment {} modal {} model {} updated {}",
            j["alignment"], j["measured_modal"], j["model"]["f1_hz"], j["updated"]
        );
        // The as-built deck is 6 % stiffer than the design model: the static
        // calibration coefficient of the deflections is 1/1.06.
        for s in j["sensors"].as_array().unwrap().iter().take(2) {
            let eta = f(&s["calibration_coefficient_static"]);
            assert!(
                (eta - 1.0 / 1.06).abs() < 0.01,
                "{name} {}: η static {eta}",
                s["name"]
            );
            let eta_d = f(&s["calibration_coefficient_dynamic"]);
            assert!(
                (eta_d - 1.0 / 1.06).abs() < 0.02,
                "{name} {}: η dynamic {eta_d}",
                s["name"]
            );
            assert!(f(&s["correlation"]) > 0.99, "{s}");
        }
        let fm = f(&j["measured_modal"]["frequency_hz"]);
        assert!((fm - 5.42).abs() / 5.42 < 0.005, "{name}: f1 {fm}");
        let report = std::fs::read_to_string(dir.join("report.md")).unwrap();
        assert!(
            report.contains("η dynamic") && report.contains("**0.9"),
            "{report}"
        );
        if speed == 30.0 {
            let u = &j["updated"]["fit"]["factors"];
            assert!(
                (f(&u[0]) - 1.06).abs() < 0.0106 && (f(&u[1]) - 1.025).abs() < 0.0205,
                "{u}"
            );
        }
    }
}

#[test]
fn the_true_model_beside_its_own_record_calibrates_to_one() {
    // The shipped 30 km/h record was measured on the "as built" bridge: that
    // scenario compared with it must give η = 1 for every sensor (the
    // accelerometer too: the simulation is seen through the logger's
    // anti-aliasing filter and sampling) within the noise of the measured
    // peaks, and histories that coincide. The scenario's own named points
    // share the sensors' names: they must not clash.
    let out = tmpdir("self");
    let j = json_of(&vbi(&[
        "compare",
        "scenarios/field-cao-guanying-as-built.toml",
        "scenarios/data/field/cao-guanying-30kmh.csv",
        "--out",
        out.to_str().unwrap(),
        "--json",
    ]));
    let sensors = j["sensors"].as_array().unwrap();
    assert_eq!(sensors.len(), 3);
    for s in sensors {
        let p = &s["measured"]["peaks"];
        let rel = |peak: &str, std: &str| 2.0 * f(&p[std]) / f(&p[peak]).abs();
        let eta = f(&s["calibration_coefficient_dynamic"]);
        let band = rel("dynamic_peak", "dynamic_peak_std");
        eprintln!(
            "{}: η dynamic {eta} ± {band}, correlation {}",
            s["name"], s["correlation"]
        );
        assert!(
            (eta - 1.0).abs() <= band,
            "{}: η dynamic {eta} ± {band}",
            s["name"]
        );
        assert!(
            band < 0.06,
            "{}: the noise band {band} says nothing",
            s["name"]
        );
        assert!(
            f(&s["correlation"]) > 0.98,
            "{}: {}",
            s["name"],
            s["correlation"]
        );
        assert_eq!(f(&s["anti_alias_hz"][0]), 20.0);
        if s["quantity"] == "deflection" {
            let eta = f(&s["calibration_coefficient_static"]);
            let band = rel("static_peak", "static_peak_std");
            assert!(
                (eta - 1.0).abs() <= band,
                "{}: η static {eta} ± {band}",
                s["name"]
            );
            assert!(
                f(&s["correlation"]) > 0.999,
                "{}: {}",
                s["name"],
                s["correlation"]
            );
        } else {
            assert!(s["calibration_coefficient_static"].is_null(), "{s}");
        }
    }
}

/// The Python with scipy for the independent signal-processing check
/// (`VBI_SCIPY_PYTHON`); under `CI` it must be set.
fn scipy_python() -> Option<PathBuf> {
    match std::env::var_os("VBI_SCIPY_PYTHON") {
        Some(p) => Some(PathBuf::from(p)),
        None => {
            assert!(
                std::env::var_os("CI").is_none(),
                "CI must set VBI_SCIPY_PYTHON (a Python with scipy; see .ci/run)"
            );
            eprintln!("VBI_SCIPY_PYTHON not set: scipy cross-check not run here");
            None
        }
    }
}

#[test]
fn filters_and_spectra_agree_with_scipy() {
    // The processing's filters and spectra against scipy.signal, an
    // independent implementation: butter + sosfiltfilt (low-pass and
    // band-pass, zero phase, odd padding) and welch (its defaults), on a
    // drifting two-tone record with noise at 50 Hz.
    let Some(python) = scipy_python() else { return };
    let dir = tmpdir("scipy");
    let fs = 50.0;
    let mut g = synth::Gaussian::new(7);
    let x: Vec<f64> = (0..3000)
        .map(|i| {
            let t = i as f64 / fs;
            1e-3 * (std::f64::consts::TAU * 0.4 * t).sin()
                + 2e-4 * (std::f64::consts::TAU * 5.42 * t).sin()
                + 1e-5 * t
                + 2e-5 * g.sample()
        })
        .collect();
    let input = dir.join("x.txt");
    std::fs::write(
        &input,
        x.iter()
            .map(|v| format!("{v:e}"))
            .collect::<Vec<_>>()
            .join("\n"),
    )
    .unwrap();
    let script = r#"
import sys, json, numpy as np
from scipy import signal
x = np.loadtxt(sys.argv[1]); fs = 50.0
lp = signal.sosfiltfilt(signal.butter(4, 2.71, fs=fs, output='sos'), x)
bp = signal.sosfiltfilt(signal.butter(4, [3.5, 7.3], btype='bandpass', fs=fs, output='sos'), x)
f, p = signal.welch(x, fs=fs, nperseg=512)
print(json.dumps({"lp": lp.tolist(), "bp": bp.tolist(), "f": f.tolist(), "p": p.tolist()}))
"#;
    let o = Command::new(&python)
        .arg("-c")
        .arg(script)
        .arg(&input)
        .output()
        .expect("VBI_SCIPY_PYTHON runs");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let j: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let arr = |k: &str| -> Vec<f64> { j[k].as_array().unwrap().iter().map(f).collect() };
    let worst = |a: &[f64], b: &[f64]| {
        assert_eq!(a.len(), b.len());
        let scale = b.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        a.iter()
            .zip(b)
            .map(|(u, v)| (u - v).abs())
            .fold(0.0, f64::max)
            / scale
    };
    let lp = dsp::lowpass(&x, fs, 2.71, 4).unwrap();
    let bp = dsp::bandpass(&x, fs, 3.5, 7.3, 4).unwrap();
    let (fw, pw, segments) = dsp::welch(&x, fs, 512);
    let (e_lp, e_bp) = (worst(&lp, &arr("lp")), worst(&bp, &arr("bp")));
    let (e_f, e_p) = (worst(&fw, &arr("f")), worst(&pw, &arr("p")));
    eprintln!("scipy: low-pass {e_lp:.2e}, band-pass {e_bp:.2e}, welch f {e_f:.2e}, psd {e_p:.2e} ({segments} segments)");
    assert!(
        e_lp < 1e-9 && e_bp < 1e-9,
        "filters: {e_lp:e}, {e_bp:e} of the peak"
    );
    assert!(
        e_f < 1e-12 && e_p < 1e-9,
        "welch: {e_f:e}, {e_p:e} of the peak"
    );
}
