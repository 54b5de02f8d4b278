//! The `vehicle-proc` binary refuses bad start-up input with a clear message
//! (the protocol's `FAILED` line) instead of hanging.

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
    let cfg = r#"{"model":{"model":"sprung-mass","mass":-1.0,"stiffness":1e6},"speed_mps":10.0,"front_axle_start_m":0.0,"gravity_mps2":9.81}"#;
    let (ok, stdout, _) = start(&["--run-id", "vbitestvp1"], cfg);
    assert!(!ok);
    assert!(
        stdout.starts_with("FAILED") && stdout.contains("vehicle.mass"),
        "{stdout}"
    );
}
