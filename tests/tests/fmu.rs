//! FMI 3.0: vbi vehicles exported as FMUs and hosted back (`model = "fmu"`),
//! against the built-in models; FMU-state rollbacks; malformed FMUs; and the
//! independent importer FMPy (in CI: `.ci/run` installs it in a venv and sets
//! `VBI_FMPY_PYTHON`).

use std::io::{Read, Write};
use std::path::{Path, PathBuf};
use std::process::Command;

use orchestrator::run::RunOutcome;
use orchestrator::scenario::Scenario;
use vbi_tests::{bin, repo_root, run_inproc, scenario_path};

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("vbi-fmu-{}-{name}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// `vbi fmu export SCENARIO --out FILE [extra…]`.
fn export(scenario: &Path, out: &Path, extra: &[&str]) {
    let o = Command::new(bin("vbi"))
        .args(["fmu", "export"])
        .arg(scenario)
        .arg("--out")
        .arg(out)
        .args(extra)
        .output()
        .unwrap();
    assert!(
        o.status.success(),
        "export: {}",
        String::from_utf8_lossy(&o.stderr)
    );
}

/// The shipped scenario `name` with its `[vehicle]` table replaced by `vehicle`.
fn with_vehicle(name: &str, vehicle: &str, dir: &Path, file: &str) -> PathBuf {
    let text = std::fs::read_to_string(scenario_path(name)).unwrap();
    let start = text.find("\n[vehicle]").unwrap() + 1;
    let end = start + 1 + text[start + 1..].find("\n[").unwrap() + 1;
    let out = format!("{}{vehicle}\n{}", &text[..start], &text[end..]);
    let path = dir.join(file);
    std::fs::write(&path, out).unwrap();
    path
}

fn load(path: &Path, set: &[&str]) -> Scenario {
    let o: Vec<String> = set.iter().map(|s| (*s).to_owned()).collect();
    Scenario::load(path, &o).unwrap_or_else(|e| panic!("{e}"))
}

/// Largest difference of deflection and contact force, relative to their peaks.
fn compare(a: &RunOutcome, b: &RunOutcome) -> (f64, f64) {
    assert_eq!(a.history.records.len(), b.history.records.len());
    let rel = |f: &dyn Fn(&orchestrator::observer::StepRecord) -> f64| {
        let peak = b
            .history
            .records
            .iter()
            .map(|r| f(r).abs())
            .fold(0.0, f64::max);
        a.history
            .records
            .iter()
            .zip(&b.history.records)
            .map(|(x, y)| (f(x) - f(y)).abs())
            .fold(0.0, f64::max)
            / peak
    };
    (rel(&|r| r.deflection_m), rel(&|r| r.contact_force_n))
}

#[test]
fn exported_quarter_car_crossing_equals_the_builtin_with_rollbacks() {
    let dir = tmp("qc");
    let fmu = dir.join("qc.fmu");
    export(&scenario_path("quickstart-rough.toml"), &fmu, &[]);
    let path = with_vehicle(
        "quickstart-rough.toml",
        "[vehicle]\nmodel = \"fmu\"\nfmu = \"qc.fmu\"\n",
        &dir,
        "qc-fmu.toml",
    );
    let fmu_run = run_inproc(&load(&path, &[]));
    let native = run_inproc(&vbi_tests::shipped("quickstart-rough.toml", &[]));
    // Implicit coupling with rollbacks: every step restored the FMU's state at
    // least once (more than one iteration per step).
    let steps = fmu_run.history.records.len() as u64 - 1;
    assert!(
        fmu_run.coupling.iterations_total > steps + steps / 2,
        "{} iterations over {steps} steps",
        fmu_run.coupling.iterations_total
    );
    assert_eq!(
        fmu_run.coupling.iterations_total,
        native.coupling.iterations_total
    );
    let (dw, df) = compare(&fmu_run, &native);
    eprintln!("quarter car FMU vs built-in: deflection {dw:e}, contact force {df:e} of the peak");
    assert!(dw <= 1e-9 && df <= 1e-9, "{dw:e} {df:e}");
    // The same over shared memory (vehicle-proc hosts the FMU).
    let shm = orchestrator::run::run(
        &load(&path, &[]),
        orchestrator::transport::TransportKind::Shm,
        &orchestrator::transport::ShmOptions {
            vehicle_proc: Some(bin("vehicle-proc")),
            bridge_proc: Some(bin("bridge-proc")),
            ..Default::default()
        },
    )
    .unwrap();
    assert!(shm.failure.is_none());
    let (dw, df) = compare(&shm, &native);
    assert!(dw <= 1e-9 && df <= 1e-9, "shm: {dw:e} {df:e}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn exported_3d_truck_and_its_parameters() {
    // The HS20-44 (a truck-3d description, 11 DOFs, 6 contacts) through an FMU.
    let dir = tmp("hs20");
    let fmu = dir.join("hs20.fmu");
    export(&scenario_path("box-girder-40m.toml"), &fmu, &[]);
    let set = ["run.approach_length=10"];
    let path = with_vehicle(
        "box-girder-40m.toml",
        "[vehicle]\nmodel = \"fmu\"\nfmu = \"hs20.fmu\"\n",
        &dir,
        "hs20-fmu.toml",
    );
    let a = run_inproc(&load(&path, &set));
    let b = run_inproc(&vbi_tests::shipped("box-girder-40m.toml", &set));
    assert_eq!(a.vehicle.contacts.len(), 6);
    let (dw, df) = compare(&a, &b);
    eprintln!("HS20-44 FMU vs built-in: deflection {dw:e}, contact force {df:e} of the peak");
    assert!(dw <= 1e-9 && df <= 1e-9, "{dw:e} {df:e}");
    // Static axle loads reported by the host equal the built-in's.
    for (x, y) in a
        .vehicle
        .static_axle_loads_n
        .iter()
        .zip(&b.vehicle.static_axle_loads_n)
    {
        assert!((x - y).abs() < 1e-9 * y, "{x} vs {y}");
    }
    // An FMU parameter set from the scenario = the same change in the built-in.
    let path = with_vehicle(
        "box-girder-40m.toml",
        "[vehicle]\nmodel = \"fmu\"\nfmu = \"hs20.fmu\"\nparameters = { \"vehicle.bodies[0].mass\" = 6000.0 }\n",
        &dir,
        "hs20-param.toml",
    );
    let a = run_inproc(&load(&path, &set));
    let mut t = vehicle_proc::params::Truck3dParams::hs20_44();
    t.bodies[0].mass = 6000.0;
    #[derive(serde::Serialize)]
    struct Wrap {
        vehicle: vehicle_proc::params::VehicleModel,
    }
    let table = toml::to_string(&Wrap {
        vehicle: vehicle_proc::params::VehicleModel::Truck3d(t),
    })
    .unwrap();
    let path = with_vehicle("box-girder-40m.toml", &table, &dir, "hs20-builtin.toml");
    let b = run_inproc(&load(&path, &set));
    let (dw, df) = compare(&a, &b);
    assert!(dw <= 1e-9 && df <= 1e-9, "parameter: {dw:e} {df:e}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn an_fmu_without_state_support_is_refused_for_implicit_coupling_and_runs_explicit() {
    let dir = tmp("nostate");
    let fmu = dir.join("qc.fmu");
    export(
        &scenario_path("quickstart.toml"),
        &fmu,
        &["--without-state"],
    );
    let path = with_vehicle(
        "quickstart.toml",
        "[vehicle]\nmodel = \"fmu\"\nfmu = \"qc.fmu\"\n",
        &dir,
        "nostate.toml",
    );
    let e = Scenario::load(&path, &[]).unwrap_err().to_string();
    assert!(
        e.contains("coupling.scheme")
            && e.contains("explicit")
            && e.contains("canGetAndSetFMUState"),
        "{e}"
    );
    let a = run_inproc(&load(&path, &["coupling.scheme=\"explicit\""]));
    let b = run_inproc(&vbi_tests::shipped(
        "quickstart.toml",
        &["coupling.scheme=\"explicit\""],
    ));
    let (dw, df) = compare(&a, &b);
    assert!(dw <= 1e-9 && df <= 1e-9, "explicit: {dw:e} {df:e}");
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Rewrites an FMU archive: `edit` may change or drop entries.
fn rewrite(src: &Path, dst: &Path, edit: impl Fn(&str, Vec<u8>) -> Option<Vec<u8>>) {
    let mut z = zip::ZipArchive::new(std::fs::File::open(src).unwrap()).unwrap();
    let mut w = zip::ZipWriter::new(std::fs::File::create(dst).unwrap());
    for i in 0..z.len() {
        let mut f = z.by_index(i).unwrap();
        let name = f.name().to_owned();
        let mut bytes = Vec::new();
        f.read_to_end(&mut bytes).unwrap();
        if let Some(b) = edit(&name, bytes) {
            w.start_file(name, zip::write::SimpleFileOptions::default())
                .unwrap();
            w.write_all(&b).unwrap();
        }
    }
    w.finish().unwrap();
}

#[test]
fn malformed_fmus_are_refused_naming_what_is_wrong() {
    let dir = tmp("bad");
    let good = dir.join("good.fmu");
    export(&scenario_path("quickstart.toml"), &good, &[]);
    let md = |p: &Path, from: &str, to: &str| {
        rewrite(&good, p, |name, b| {
            Some(if name == "modelDescription.xml" {
                String::from_utf8(b).unwrap().replace(from, to).into_bytes()
            } else {
                b
            })
        })
    };
    type Make<'a> = Box<dyn Fn(&Path) + 'a>;
    let cases: Vec<(&str, Make, &str)> = vec![
        (
            "missing-variable.fmu",
            Box::new(|p: &Path| md(p, "name=\"elevation_0\"", "name=\"surface_0\"")),
            "has no variable `elevation_0`",
        ),
        (
            "fmi2.fmu",
            Box::new(|p: &Path| md(p, "fmiVersion=\"3.0\"", "fmiVersion=\"2.0\"")),
            "fmiVersion = \"2.0\"",
        ),
        (
            "no-binary.fmu",
            Box::new(|p: &Path| {
                rewrite(&good, p, |n, b| (!n.starts_with("binaries/")).then_some(b))
            }),
            "no binary for this platform: expected `binaries/x86_64-linux/vbi_vehicle.so`",
        ),
        (
            "no-description.fmu",
            Box::new(|p: &Path| {
                rewrite(&good, p, |n, b| (n != "modelDescription.xml").then_some(b))
            }),
            "no modelDescription.xml",
        ),
        (
            "not-a-zip.fmu",
            Box::new(|p: &Path| std::fs::write(p, b"hello").unwrap()),
            "not a zip archive",
        ),
        (
            "model-exchange-only.fmu",
            Box::new(|p: &Path| md(p, "<CoSimulation ", "<ModelExchange ")),
            "no <CoSimulation> element",
        ),
    ];
    for (file, make, expect) in cases {
        let fmu = dir.join(file);
        make(&fmu);
        let path = with_vehicle(
            "quickstart.toml",
            &format!("[vehicle]\nmodel = \"fmu\"\nfmu = \"{file}\"\n"),
            &dir,
            "bad.toml",
        );
        let e = Scenario::load(&path, &[]).unwrap_err().to_string();
        assert!(e.contains(expect), "{file}: {e}");
        assert!(
            e.contains("vehicle.fmu") && e.contains(file),
            "{file}: names key and file: {e}"
        );
        // The CLI says the same and fails.
        let o = Command::new(bin("vbi"))
            .arg("run")
            .arg(&path)
            .output()
            .unwrap();
        assert!(!o.status.success());
        assert!(
            String::from_utf8_lossy(&o.stderr).contains(expect),
            "{file} (CLI)"
        );
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn fmpy_validates_and_reproduces_the_exported_fmu() {
    let python = match std::env::var_os("VBI_FMPY_PYTHON") {
        Some(p) => PathBuf::from(p),
        None => {
            // CI installs FMPy and sets VBI_FMPY_PYTHON: there the check must run.
            assert!(
                std::env::var_os("CI").is_none(),
                "CI must set VBI_FMPY_PYTHON (a Python with fmpy; see .ci/run)"
            );
            eprintln!("VBI_FMPY_PYTHON not set: FMPy cross-check not run here");
            return;
        }
    };
    let dir = tmp("fmpy");
    let fmu = dir.join("qc.fmu");
    export(&scenario_path("quickstart.toml"), &fmu, &[]);
    // Inputs: a rough surface moving under the tyre (2 s at 1 ms).
    let inputs = dir.join("inputs.csv");
    let mut text = String::from("time,elevation_0,elevation_rate_0\n");
    for k in 0..=2000 {
        let t = k as f64 * 1e-3;
        let w = std::f64::consts::TAU;
        let e = 0.004 * (w * 1.7 * t).sin() + 0.002 * (w * 9.3 * t).sin() - 0.001 * t;
        let r =
            0.004 * w * 1.7 * (w * 1.7 * t).cos() + 0.002 * w * 9.3 * (w * 9.3 * t).cos() - 0.001;
        text.push_str(&format!("{t:?},{e:?},{r:?}\n"));
    }
    std::fs::write(&inputs, text).unwrap();
    let vbi_out = dir.join("vbi.csv");
    let o = Command::new(bin("vbi"))
        .args(["fmu", "simulate"])
        .arg(&fmu)
        .arg("--inputs")
        .arg(&inputs)
        .arg("--out")
        .arg(&vbi_out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let o = Command::new(&python)
        .arg(repo_root().join("tests").join("fmpy_check.py"))
        .arg(&fmu)
        .arg(&inputs)
        .arg(&vbi_out)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&o.stdout);
    eprintln!("FMPy: {stdout}");
    assert!(
        o.status.success(),
        "FMPy check failed: {stdout}\n{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let j: serde_json::Value = serde_json::from_str(stdout.trim()).unwrap();
    assert_eq!(j["validation_problems"], serde_json::json!([]));
    assert!(j["max_relative_difference"].as_f64().unwrap() <= 1e-12);
    assert_eq!(j["state_restore_max_difference"].as_f64(), Some(0.0));
    assert_eq!(j["serialized_state_max_difference"].as_f64(), Some(0.0));
    std::fs::remove_dir_all(&dir).unwrap();
}
