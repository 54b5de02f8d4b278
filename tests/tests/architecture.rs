//! The shape of the code, checked: the contract knows no model, the
//! partitions depend on the contract only, and the studies code and the CLI
//! reach the models only through the run API, the descriptions and the
//! orchestrator's one door to the partitions (`orchestrator::partitions`).

use std::path::{Path, PathBuf};

use vbi_tests::repo_root;

fn rust_files(dir: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_owned()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap().flatten() {
            let p = e.path();
            if p.is_dir() {
                stack.push(p);
            } else if p.extension().is_some_and(|x| x == "rs") {
                out.push(p);
            }
        }
    }
    out.sort();
    out
}

fn hits(files: &[PathBuf], needles: &[&str]) -> Vec<String> {
    let mut found = Vec::new();
    for f in files {
        let text = std::fs::read_to_string(f).unwrap().to_lowercase();
        for (n, line) in text.lines().enumerate() {
            for needle in needles {
                if line.contains(needle) {
                    found.push(format!("{}:{}: `{needle}`", f.display(), n + 1));
                }
            }
        }
    }
    found
}

#[test]
fn the_contract_names_no_model() {
    let files = rust_files(&repo_root().join("interfaces/src"));
    let h = hits(
        &files,
        &[
            "hs20", "quarter", "sprung", "grillage", "girder", "truck", "iso8608",
        ],
    );
    assert!(
        h.is_empty(),
        "model names in the contract:\n{}",
        h.join("\n")
    );
}

#[test]
fn partitions_depend_on_the_contract_only() {
    for krate in ["vehicle-proc", "bridge-proc", "interfaces"] {
        let toml = std::fs::read_to_string(repo_root().join(krate).join("Cargo.toml")).unwrap();
        let deps = toml
            .split("[dependencies]")
            .nth(1)
            .unwrap_or("")
            .split("\n[")
            .next()
            .unwrap_or("");
        for ours in ["bridge-proc", "vehicle-proc", "orchestrator", "vbi-tests"] {
            assert!(
                !deps.lines().any(|l| l.trim_start().starts_with(ours)),
                "{krate} depends on {ours}"
            );
        }
        if krate == "interfaces" {
            assert!(
                !deps.contains("interfaces"),
                "interfaces depends on itself?"
            );
        }
    }
}

#[test]
fn studies_code_and_cli_reach_models_only_through_the_run_api() {
    let o = repo_root().join("orchestrator/src");
    let mut files = rust_files(&o.join("sweep"));
    files.extend(
        [
            "plot.rs",
            "cli.rs",
            "output.rs",
            "codes.rs",
            "observer.rs",
            "bench.rs",
        ]
        .iter()
        .map(|f| o.join(f)),
    );
    let h = hits(&files, &["vehicle_proc::", "bridge_proc::", "extern crate"]);
    assert!(
        h.is_empty(),
        "partition crates named outside the run API:\n{}",
        h.join("\n")
    );
}
