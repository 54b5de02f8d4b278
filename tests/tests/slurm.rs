//! `vbi sweep --slurm`: the job-array script's tasks run the shards (an
//! interrupted task resumes), the merge script joins them, and the merged
//! results equal the unsharded sweep row for row — first by running the
//! scripts as Slurm would (the array variables set, one task after the
//! other), then on a real Slurm cluster when `VBI_SBATCH` names `sbatch`
//! (`.ci/slurm.sh` starts a single-node cluster and sets it; without it that
//! test says so and passes, except under `CI`).

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

use vbi_tests::{bin, results_rows, scenario_path, vbi_ok};

fn unsharded(dir: &Path) -> Vec<String> {
    let study = scenario_path("sweep-quickstart.toml");
    vbi_ok(&[
        "sweep",
        study.to_str().unwrap(),
        "--out",
        dir.to_str().unwrap(),
        "--jobs",
        "2",
    ]);
    let r = results_rows(dir);
    assert_eq!(r.len(), 8);
    assert!(r.iter().all(|l| l.ends_with(",true,ok")));
    r
}

fn write_scripts(out: &Path, extra: &[&str]) -> serde_json::Value {
    let study = scenario_path("sweep-quickstart.toml");
    let mut args = vec![
        "sweep",
        study.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--slurm",
        "--tasks",
        "4",
        "--jobs",
        "1",
        "--json",
    ];
    args.extend_from_slice(extra);
    serde_json::from_str(&vbi_ok(&args)).unwrap()
}

/// Runs an sbatch script with bash, as a task of an array would run.
fn run_task(script: &Path, task: Option<usize>) -> String {
    let mut c = Command::new("bash");
    c.arg(script).current_dir(std::env::temp_dir());
    if let Some(i) = task {
        c.env("SLURM_ARRAY_TASK_ID", i.to_string())
            .env("SLURM_ARRAY_TASK_COUNT", "4")
            .env("SLURM_CPUS_PER_TASK", "1");
    }
    let o = c.output().unwrap();
    assert!(
        o.status.success(),
        "{}: {}",
        script.display(),
        String::from_utf8_lossy(&o.stderr)
    );
    String::from_utf8(o.stdout).unwrap()
}

#[test]
fn array_tasks_run_the_shards_resume_and_merge_to_the_unsharded_sweep() {
    let want = unsharded(&tmpdir("ref"));
    let out = tmpdir("scripts");
    let j = write_scripts(
        &out,
        &[
            "--sbatch=--time=00:30:00",
            "--slurm-setup",
            "export VBI_SETUP_RAN=1",
        ],
    );
    assert_eq!(j["submitted"], serde_json::Value::Null);
    assert_eq!(j["scripts"]["tasks"], 4);
    assert_eq!(j["scripts"]["runs"], 8);
    let array = PathBuf::from(j["scripts"]["array"].as_str().unwrap());
    let merge = PathBuf::from(j["scripts"]["merge"].as_str().unwrap());
    let text = std::fs::read_to_string(&array).unwrap();
    for line in [
        "#SBATCH --array=1-4",
        "#SBATCH --cpus-per-task=1",
        "#SBATCH --requeue",
        "#SBATCH --time=00:30:00",
        "export VBI_SETUP_RAN=1",
        "--shard \"$I/4\"",
    ] {
        assert!(text.contains(line), "{line} not in\n{text}");
    }
    // Without the array's variables the script refuses to guess its shard.
    let o = Command::new("bash").arg(&array).output().unwrap();
    assert!(!o.status.success());
    for i in 1..=4 {
        let log = run_task(&array, Some(i));
        assert!(
            log.contains("2 runs in this share, 0 already done, 2 run now"),
            "{log}"
        );
    }
    // Task 3 interrupted: its results cut to one row and a torn line, then
    // re-queued: it runs only what is missing.
    let r3 = out.join("shards/3/results.csv");
    let full = std::fs::read_to_string(&r3).unwrap();
    let mut lines: Vec<&str> = full.lines().collect();
    lines.truncate(2);
    std::fs::write(&r3, lines.join("\n") + "\nc9s0,3,0,12").unwrap();
    let log = run_task(&array, Some(3));
    assert!(
        log.contains("2 runs in this share, 1 already done, 1 run now"),
        "{log}"
    );
    // Re-queued after it finished: nothing is redone.
    let log = run_task(&array, Some(3));
    assert!(log.contains("2 already done, 0 run now"), "{log}");
    run_task(&merge, None);
    assert_eq!(results_rows(&out), want, "merged = unsharded");
    assert!(
        out.join("report.html").exists(),
        "the merge job writes the report"
    );
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn a_bad_study_is_refused_before_anything_is_written() {
    let d = tmpdir("bad");
    std::fs::create_dir_all(&d).unwrap();
    let study = d.join("bad.toml");
    std::fs::write(
        &study,
        format!(
            "base = \"{}\"\n[[axis]]\nkey = \"run.speed\"\nvalues = [25.0, -5.0]\n",
            scenario_path("quickstart.toml").display()
        ),
    )
    .unwrap();
    let o = Command::new(bin("vbi"))
        .args([
            "sweep",
            study.to_str().unwrap(),
            "--out",
            d.join("o").to_str().unwrap(),
            "--slurm",
        ])
        .output()
        .unwrap();
    assert!(!o.status.success());
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(
        e.contains("quickstart.toml") && e.contains("run.speed") && e.contains("[0.01, 150] (m/s)"),
        "{e}"
    );
    assert!(!d.join("o/slurm/array.sbatch").exists());
    std::fs::remove_dir_all(&d).unwrap();
}

fn sbatch() -> Option<PathBuf> {
    match std::env::var_os("VBI_SBATCH") {
        Some(p) => Some(PathBuf::from(p)),
        None => {
            assert!(
                std::env::var_os("CI").is_none(),
                "CI must set VBI_SBATCH (a running Slurm cluster; see .ci/slurm.sh)"
            );
            eprintln!("VBI_SBATCH not set: the job array was not submitted to Slurm here");
            None
        }
    }
}

#[test]
fn on_slurm_the_four_task_array_and_its_merge_equal_the_unsharded_sweep() {
    let Some(sbatch) = sbatch() else { return };
    let squeue = sbatch.with_file_name("squeue");
    let want = unsharded(&tmpdir("slurm-ref"));
    let out = tmpdir("slurm");
    let j = write_scripts(&out, &["--submit"]);
    let ids: Vec<String> = ["array_job", "merge_job"]
        .iter()
        .map(|k| j["submitted"][k].as_str().unwrap().to_owned())
        .collect();
    let deadline = Instant::now() + Duration::from_secs(900);
    loop {
        let o = Command::new(&squeue)
            .args(["-h", "-o", "%i", "-j", &ids.join(",")])
            .output()
            .unwrap();
        if String::from_utf8_lossy(&o.stdout).trim().is_empty() {
            break;
        }
        assert!(Instant::now() < deadline, "jobs {ids:?} did not finish");
        std::thread::sleep(Duration::from_millis(500));
    }
    assert!(
        out.join("report.html").exists(),
        "merge job ran: {:?}",
        std::fs::read_dir(out.join("slurm/logs")).map(|d| d.count())
    );
    assert_eq!(results_rows(&out), want, "merged = unsharded");
    for i in 1..=4 {
        assert_eq!(
            results_rows(&out.join(format!("shards/{i}"))).len(),
            2,
            "shard {i}"
        );
    }
    let _ = std::fs::remove_dir_all(&out);
}

fn tmpdir(name: &str) -> PathBuf {
    vbi_tests::fresh_dir("slurm", name)
}
