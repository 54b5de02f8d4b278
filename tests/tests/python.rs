//! The Python package (`vbi-bridge`, import `vbi_bridge`): its pytest suite
//! (python/tests) against this build's `vbi` — runs, modes, vehicle info,
//! roads and sweeps bit-identical to the CLI, errors with file, key and
//! range, the docs/python.md example. `VBI_PYTHON` names a Python with the
//! wheel and pytest installed (`.ci/python.sh` makes one in target/py-venv);
//! without it this test says so and passes, except under `CI`.

use std::path::PathBuf;
use std::process::Command;

use vbi_tests::{bin, repo_root};

#[test]
fn the_python_package_equals_the_cli() {
    let python = match std::env::var_os("VBI_PYTHON") {
        Some(p) => PathBuf::from(p),
        None => {
            assert!(
                std::env::var_os("CI").is_none(),
                "CI must set VBI_PYTHON (a Python with the vbi-bridge wheel and pytest; see .ci/python.sh)"
            );
            eprintln!("VBI_PYTHON not set: the Python package was not tested here");
            return;
        }
    };
    let o = Command::new(&python)
        .args([
            "-m",
            "pytest",
            "-q",
            "-p",
            "no:cacheprovider",
            "python/tests",
        ])
        .env("VBI_BIN", bin("vbi"))
        .current_dir(repo_root())
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(
        o.status.success(),
        "pytest failed:\n{text}\n{}",
        String::from_utf8_lossy(&o.stderr)
    );
    assert!(text.contains(" passed"), "{text}");
}
