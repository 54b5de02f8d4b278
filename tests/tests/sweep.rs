//! Sweeps: a killed/limited sweep resumes to exactly the uninterrupted result;
//! shards merge to the unsharded sweep; results do not depend on --jobs.

use std::path::{Path, PathBuf};
use std::process::Command;

use vbi_tests::{bin, repo_root, scenario_path};

fn tmpdir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("vbi-sweep-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

fn sweep(out: &Path, extra: &[&str]) {
    let o = Command::new(bin("vbi"))
        .args([
            "sweep",
            scenario_path("sweep-quickstart.toml").to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ])
        .args(extra)
        .current_dir(repo_root())
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
}

/// Rows of results.csv without the wall-time column, sorted by key.
fn rows(dir: &Path) -> Vec<String> {
    let text = std::fs::read_to_string(dir.join("results.csv")).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let wall = header.iter().position(|h| *h == "wall_time_s").unwrap();
    let mut out: Vec<String> = lines
        .map(|l| {
            let mut f: Vec<&str> = l.split(',').collect();
            f.remove(wall);
            f.join(",")
        })
        .collect();
    out.sort();
    out
}

#[test]
fn interrupted_sweep_resumes_to_the_full_result() {
    let full = tmpdir("full");
    sweep(&full, &["--jobs", "2"]);
    let want = rows(&full);
    assert_eq!(want.len(), 8);
    assert!(want.iter().all(|r| r.ends_with(",true,ok")));
    // Interrupted after 3 runs, and killed in the middle of writing a line.
    let part = tmpdir("part");
    sweep(&part, &["--jobs", "1", "--limit", "3"]);
    assert_eq!(rows(&part).len(), 3);
    let mut f = std::fs::OpenOptions::new()
        .append(true)
        .open(part.join("results.csv"))
        .unwrap();
    std::io::Write::write_all(&mut f, b"c3s0,3,0,123,90,\"C\",0.1").unwrap();
    drop(f);
    sweep(&part, &["--jobs", "1"]);
    assert_eq!(
        rows(&part),
        want,
        "resumed sweep differs from the uninterrupted one"
    );
    // Statistics and report are there.
    let stats: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(part.join("stats.json")).unwrap()).unwrap();
    assert_eq!(stats["runs"], 8);
    assert_eq!(stats["cells"].as_array().unwrap().len(), 4);
    assert!(std::fs::read_to_string(part.join("report.md"))
        .unwrap()
        .contains("mean IM"));
}

#[test]
fn three_shards_merge_to_the_unsharded_sweep() {
    let full = tmpdir("unsharded");
    sweep(&full, &["--jobs", "2"]);
    let shards: Vec<PathBuf> = (1..=3).map(|i| tmpdir(&format!("shard{i}"))).collect();
    for (i, d) in shards.iter().enumerate() {
        sweep(d, &["--shard", &format!("{}/3", i + 1), "--jobs", "1"]);
    }
    let total: usize = shards.iter().map(|d| rows(d).len()).sum();
    assert_eq!(total, 8, "shards must partition the runs");
    let merged = tmpdir("merged");
    let mut cmd = Command::new(bin("vbi"));
    cmd.arg("sweep").arg("merge");
    for d in &shards {
        cmd.arg(d);
    }
    let o = cmd.arg("--out").arg(&merged).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(rows(&merged), rows(&full));
    let a: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(merged.join("stats.json")).unwrap()).unwrap();
    let b: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(full.join("stats.json")).unwrap()).unwrap();
    assert_eq!(a["cells"], b["cells"]);
}

#[test]
fn code_provisions_from_the_cli() {
    let o = Command::new(bin("vbi"))
        .args(["code", "--frequency", "2.24", "--span", "40", "--json"])
        .output()
        .unwrap();
    assert!(o.status.success());
    let j: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert!((j["jtg_d60_2015"].as_f64().unwrap() - 0.127).abs() < 1e-3);
    assert_eq!(j["aashto_lrfd"], 0.33);
    assert!((j["aashto_standard"].as_f64().unwrap() - 15.24 / 78.1).abs() < 1e-12);
    assert_eq!(j["csa_s6"], 0.25);
}
