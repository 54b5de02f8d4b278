//! The `bridge-proc` binary refuses bad start-up input with a clear message
//! (the protocol's `FAILED` line, a JSON `BuildFailure`) instead of hanging,
//! and describes its model with `--describe`.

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
    let f: interfaces::BuildFailure =
        serde_json::from_str(stdout.strip_prefix("FAILED ").expect("FAILED line")).unwrap();
    assert!(f.message.starts_with("configuration"), "{stdout}");
}

#[test]
fn invalid_bridge_parameters_are_named() {
    let cfg = r#"{"tables":{"bridge":{"spans":[30.0],"flexural_rigidity":0.0,"mass_per_length":1000.0}},"monitors_m":[15.0]}"#;
    let (ok, stdout) = start(&["--run-id", "vbitestbp2"], cfg);
    assert!(!ok);
    let f: interfaces::BuildFailure =
        serde_json::from_str(stdout.strip_prefix("FAILED ").expect("FAILED line")).unwrap();
    assert_eq!(f.errors.len(), 1, "{stdout}");
    assert_eq!(f.errors[0].key, "bridge.flexural_rigidity");
    assert!(f.errors[0].allowed.contains("> 0"), "{stdout}");
}

#[test]
fn describe_prints_the_description_of_raw_tables() {
    let cfg = r#"{"tables":{"bridge":{"spans":[20.0,30.0],"flexural_rigidity":5e10,"mass_per_length":1000.0}},"monitors_m":[]}"#;
    let (ok, stdout) = start(&["--describe"], cfg);
    assert!(ok, "{stdout}");
    let d: interfaces::BridgeDescription = serde_json::from_str(
        stdout
            .strip_prefix("DESCRIPTION ")
            .expect("DESCRIPTION line"),
    )
    .unwrap();
    assert_eq!(d.length_m, 50.0);
    assert_eq!(d.supports_m, vec![0.0, 20.0, 50.0]);
    // The partition fills in its defaults: 40 elements per span.
    assert_eq!(d.tables["bridge"]["elements_per_span"], 40);
    assert!(
        d.frequencies_hz.is_empty(),
        "no eigen-solve before instantiation"
    );
}
