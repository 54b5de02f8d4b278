//! The `bridge-proc` binary refuses bad start-up input with a clear message
//! (the protocol's `FAILED` line) instead of hanging.

use std::io::Write;
use std::process::{Command, Stdio};

fn start(args: &[&str], stdin_line: &str) -> (bool, String) {
    let mut child = Command::new(env!("CARGO_BIN_EXE_bridge-proc"))
        .args(args)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let mut stdin = child.stdin.take().unwrap();
    let _ = writeln!(stdin, "{stdin_line}");
    drop(stdin);
    let out = child.wait_with_output().unwrap();
    (
        out.status.success(),
        String::from_utf8_lossy(&out.stdout).into(),
    )
}

#[test]
fn malformed_configuration_is_refused() {
    let (ok, stdout) = start(&["--run-id", "vbitestbp1"], "{not json");
    assert!(!ok);
    assert!(stdout.starts_with("FAILED configuration"), "{stdout}");
}

#[test]
fn invalid_bridge_parameters_are_named() {
    let cfg = r#"{"params":{"spans":[30.0],"flexural_rigidity":0.0,"mass_per_length":1000.0},"monitors_m":[15.0]}"#;
    let (ok, stdout) = start(&["--run-id", "vbitestbp2"], cfg);
    assert!(!ok);
    assert!(
        stdout.starts_with("FAILED") && stdout.contains("bridge.flexural_rigidity"),
        "{stdout}"
    );
}
