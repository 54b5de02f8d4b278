//! The `vehicle-proc` binary refuses bad start-up input with a clear message
//! (the protocol's `FAILED` line, a JSON `BuildFailure`) instead of hanging,
//! and describes its model with `--describe`.

use std::io::Write;
use std::process::{Command, Stdio};

fn start(args: &[&str], stdin_line: &str) -> (bool, String, String) {
    let mut child = Command::new(env!("CARGO_BIN_EXE_vehicle-proc"))
        .args(args)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut stdin = child.stdin.take().unwrap();
    let _ = writeln!(stdin, "{stdin_line}");
    drop(stdin);
    let out = child.wait_with_output().unwrap();
    (
        out.status.success(),
        String::from_utf8_lossy(&out.stdout).into(),
        String::from_utf8_lossy(&out.stderr).into(),
    )
}

#[test]
fn missing_run_id_is_refused() {
    let (ok, stdout, _) = start(&[], "{}");
    assert!(!ok);
    assert!(
        stdout.starts_with("FAILED") && stdout.contains("--run-id"),
        "{stdout}"
    );
}

#[test]
fn invalid_vehicle_parameters_are_named() {
    let cfg = r#"{"tables":{"vehicle":{"model":"sprung-mass","mass":-1.0,"stiffness":1e6}},"speed_mps":10.0,"front_axle_start_m":0.0,"gravity_mps2":9.81}"#;
    let (ok, stdout, _) = start(&["--run-id", "vbitestvp1"], cfg);
    assert!(!ok);
    let f: interfaces::BuildFailure =
        serde_json::from_str(stdout.strip_prefix("FAILED ").expect("FAILED line")).unwrap();
    assert_eq!(f.errors.len(), 1, "{stdout}");
    assert_eq!(f.errors[0].key, "vehicle.mass");
}

#[test]
fn describe_prints_the_description_of_raw_tables() {
    let cfg = r#"{"tables":{"vehicle":{"model":"quarter-car","sprung_mass":18000,"unsprung_mass":2000,"suspension_stiffness":2e6,"tyre_stiffness":8e6}},"speed_mps":10.0,"front_axle_start_m":0.0,"gravity_mps2":9.81}"#;
    let (ok, stdout, _) = start(&["--describe"], cfg);
    assert!(ok, "{stdout}");
    let d: interfaces::VehicleDescription = serde_json::from_str(
        stdout
            .strip_prefix("DESCRIPTION ")
            .expect("DESCRIPTION line"),
    )
    .unwrap();
    assert_eq!(d.model, "quarter-car");
    assert_eq!(d.total_mass_kg, 20_000.0);
    let load: f64 = d.static_axle_loads_n.iter().sum();
    assert!((load - 20_000.0 * 9.81).abs() < 1e-6 * load, "{load}");
    assert_eq!(d.modes.len(), 2, "body bounce and wheel hop");
}
