//! Hosting an FMU that vbi did not write: `tests/fmu-c/quarter_car.c`, an
//! FMI 3.0 Co-Simulation quarter car in C (RK4 inside, its own variable
//! names, FMI start-of-step input semantics, no body monitors, one instance
//! per process), compiled by this test with the system C compiler and
//! packaged with its own `modelDescription.xml`. Hosted under shm and
//! in-process with implicit coupling (FMU-state rollbacks), it must agree
//! with vbi's built-in quarter car to the accuracy of the two integrators,
//! its log must reach vbi's log, and the monitors it lacks must be absent.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::Command;

use vbi_tests::{bin, repo_root, scenario_path};

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("vbi-cfmu-{}-{name}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// Compiles the C FMU and packs it as `dir/cqc.fmu`.
fn build_fmu(dir: &Path) -> PathBuf {
    let src = repo_root().join("tests").join("fmu-c");
    let so = dir.join("IndependentQuarterCar.so");
    let cc = std::env::var("CC").unwrap_or_else(|_| "cc".into());
    let o = Command::new(&cc)
        .args(["-shared", "-fPIC", "-O2", "-Wall", "-Werror", "-o"])
        .arg(&so)
        .arg(src.join("quarter_car.c"))
        .arg("-lm")
        .output()
        .unwrap_or_else(|e| panic!("the C compiler `{cc}` is needed for this test: {e}"));
    assert!(
        o.status.success(),
        "{cc}: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    let fmu = dir.join("cqc.fmu");
    let mut z = zip::ZipWriter::new(std::fs::File::create(&fmu).unwrap());
    let opts = zip::write::SimpleFileOptions::default();
    z.start_file("modelDescription.xml", opts).unwrap();
    z.write_all(&std::fs::read(src.join("modelDescription.xml")).unwrap())
        .unwrap();
    z.start_file("binaries/x86_64-linux/IndependentQuarterCar.so", opts)
        .unwrap();
    z.write_all(&std::fs::read(&so).unwrap()).unwrap();
    z.finish().unwrap();
    fmu
}

/// `quickstart-rough.toml` (quarter car on a class C deck) with the
/// `[vehicle]` table replaced by the C FMU, mapped by variable names, with
/// the built-in quarter car's parameters.
fn scenario_with_fmu(dir: &Path, extra: &str) -> PathBuf {
    let text = std::fs::read_to_string(scenario_path("quickstart-rough.toml")).unwrap();
    let start = text.find("\n[vehicle]").unwrap() + 1;
    let end = start + 1 + text[start + 1..].find("\n[").unwrap() + 1;
    let vehicle = format!(
        r#"[vehicle]
model = "fmu"
fmu = "cqc.fmu"
parameters = {{ m_body = 18000.0, m_wheel = 2000.0, k_susp = 2.0e6, c_susp = 4.0e4, k_tyre = 8.0e6, c_tyre = 2000.0, g = 9.81 }}
{extra}
[[vehicle.contacts]]
x_offset_m = 0.0
elevation = "road.z"
elevation_rate = "road.dz"
force = "tyre.Fz"
"#
    );
    let path = dir.join(format!("cqc{}.toml", extra.len()));
    std::fs::write(
        &path,
        format!("{}{vehicle}\n{}", &text[..start], &text[end..]),
    )
    .unwrap();
    path
}

/// A CSV by header name.
fn columns(path: &Path) -> (Vec<String>, Vec<Vec<String>>) {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    let header = lines
        .next()
        .unwrap()
        .split(',')
        .map(str::to_owned)
        .collect();
    (
        header,
        lines
            .map(|l| l.split(',').map(str::to_owned).collect())
            .collect(),
    )
}

fn column(csv: &(Vec<String>, Vec<Vec<String>>), name: &str) -> Vec<f64> {
    let k = csv.0.iter().position(|h| h == name).unwrap();
    csv.1.iter().map(|r| r[k].parse().unwrap()).collect()
}

fn run(scenario: &Path, out: &Path, args: &[&str]) -> String {
    let o = Command::new(bin("vbi"))
        .arg("run")
        .arg(scenario)
        .arg("--out")
        .arg(out)
        .args(args)
        .env("RUST_LOG", "info")
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&o.stderr).into_owned();
    assert!(o.status.success(), "{stderr}");
    stderr
}

/// max |a − b| / peak |b| of the deflection, and of the dynamic part of the
/// contact force.
fn errors(a: &Path, b: &Path) -> (f64, f64) {
    let (a, b) = (
        columns(&a.join("history.csv")),
        columns(&b.join("history.csv")),
    );
    let rel = |x: Vec<f64>, y: Vec<f64>| {
        assert_eq!(x.len(), y.len());
        let peak = y.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        x.iter()
            .zip(&y)
            .map(|(u, v)| (u - v).abs())
            .fold(0.0, f64::max)
            / peak
    };
    let dynamic = |mut f: Vec<f64>| {
        let f0 = f[0];
        f.iter_mut().for_each(|x| *x -= f0);
        f
    };
    (
        rel(column(&a, "deflection_m"), column(&b, "deflection_m")),
        rel(
            dynamic(column(&a, "contact_force_N")),
            dynamic(column(&b, "contact_force_N")),
        ),
    )
}

#[test]
fn an_independent_c_fmu_is_hosted_the_standard_way() {
    let dir = tmp("host");
    let _fmu = build_fmu(&dir);
    let scenario = scenario_with_fmu(&dir, "");
    // The built-in quarter car with the same parameters.
    let builtin = dir.join("builtin");
    run(
        &scenario_path("quickstart-rough.toml"),
        &builtin,
        &["--transport", "inproc"],
    );
    // Under shm and in-process: the same bits, the FMU's log in vbi's log.
    let (shm, inproc) = (dir.join("shm"), dir.join("inproc"));
    let log_shm = run(&scenario, &shm, &["--transport", "shm"]);
    let log_inproc = run(&scenario, &inproc, &["--transport", "inproc"]);
    for log in [&log_shm, &log_inproc] {
        assert!(
            log.contains("IndependentQuarterCar instance `vbi-vehicle` created"),
            "the FMU's log message is not in vbi's log:\n{log}"
        );
    }
    assert!(
        log_shm.contains("vehicle-proc"),
        "under shm the message comes from vehicle-proc:\n{log_shm}"
    );
    assert_eq!(
        std::fs::read_to_string(shm.join("history.csv")).unwrap(),
        std::fs::read_to_string(inproc.join("history.csv")).unwrap(),
        "shm and inproc must give the same bits"
    );
    // Start-of-step inputs (the FMI default: the FMU declares nothing):
    // agreement with the built-in model to integrator accuracy (RK4 with
    // linearly extrapolated inputs vs Newmark with end-of-step inputs, 1 ms).
    let (dw, df) = errors(&shm, &builtin);
    // The same FMU driven with end-of-step inputs (the wrong convention for
    // it: it extrapolates from the end of the step) is a step ahead.
    let eos = dir.join("eos");
    let eos_scenario = scenario_with_fmu(&dir, "input_timing = \"end-of-step\"");
    run(&eos_scenario, &eos, &["--transport", "inproc"]);
    let (ew, ef) = errors(&eos, &builtin);
    println!(
        "C FMU vs built-in quarter car: start-of-step inputs Δw/peak = {dw:.2e}, ΔF_dyn/peak = {df:.2e}; end-of-step inputs {ew:.2e}, {ef:.2e}"
    );
    assert!(dw <= 1e-3 && df <= 1e-2, "{dw:e} {df:e}");
    assert!(ew > 10.0 * dw && ef > 10.0 * df, "{ew:e} {ef:e}");
    // The FMU declares no body monitors: absent, not zero.
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(shm.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["vehicle"]["monitors"], serde_json::json!([]));
    assert!(
        summary["coupling"]["iterations_mean"].as_f64().unwrap() > 1.5,
        "rollbacks used"
    );
    let (header, _) = columns(&shm.join("history.csv"));
    assert!(
        !header.iter().any(|h| h.starts_with("body_")),
        "absent monitors must not be written: {header:?}"
    );
    // `vbi fmu info` lists any FMU and checks the scenario's mapping.
    let o = Command::new(bin("vbi"))
        .args(["fmu", "info"])
        .arg(dir.join("cqc.fmu"))
        .arg("--scenario")
        .arg(&scenario)
        .arg("--json")
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let info: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(info["model_name"], "IndependentQuarterCar");
    assert_eq!(info["variables"].as_array().unwrap().len(), 11);
    assert_eq!(
        info["capabilities"]["can_be_instantiated_only_once_per_process"],
        true
    );
    assert_eq!(info["mapping"]["contacts"].as_array().unwrap().len(), 1);
    assert_eq!(info["mapping"]["input_timing"], "start-of-step");
    assert_eq!(info["mapping"]["problems"], serde_json::json!([]));
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_foreign_fmu_that_cannot_vary_its_step_refuses_halving_windows() {
    let dir = tmp("fixed-step");
    build_fmu(&dir);
    // The same FMU declaring a fixed communication step.
    let md = std::fs::read_to_string(repo_root().join("tests/fmu-c/modelDescription.xml"))
        .unwrap()
        .replace(
            "canHandleVariableCommunicationStepSize=\"true\"",
            "canHandleVariableCommunicationStepSize=\"false\"",
        );
    let fmu = dir.join("cqc.fmu");
    let so = std::fs::read(dir.join("IndependentQuarterCar.so")).unwrap();
    let mut z = zip::ZipWriter::new(std::fs::File::create(&fmu).unwrap());
    let opts = zip::write::SimpleFileOptions::default();
    z.start_file("modelDescription.xml", opts).unwrap();
    z.write_all(md.as_bytes()).unwrap();
    z.start_file("binaries/x86_64-linux/IndependentQuarterCar.so", opts)
        .unwrap();
    z.write_all(&so).unwrap();
    z.finish().unwrap();
    let scenario = scenario_with_fmu(&dir, "");
    let o = Command::new(bin("vbi"))
        .arg("run")
        .arg(&scenario)
        .args(["--set", "coupling.on_nonconvergence=\"retry-smaller-step\""])
        .output()
        .unwrap();
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success());
    assert!(
        e.contains("coupling.on_nonconvergence")
            && e.contains("canHandleVariableCommunicationStepSize"),
        "{e}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}
