//! The `vbi` binary starts and documents its subcommands. (Having an
//! integration test here also makes `cargo test` build the binary that the
//! end-to-end tests in `tests/` run.)

use std::process::Command;

#[test]
fn help_lists_subcommands() {
    let out = Command::new(env!("CARGO_BIN_EXE_vbi"))
        .arg("--help")
        .output()
        .unwrap();
    assert!(out.status.success());
    let text = String::from_utf8_lossy(&out.stdout);
    for sub in ["run", "modes", "check"] {
        assert!(
            text.contains(sub),
            "--help does not mention `{sub}`:\n{text}"
        );
    }
}
