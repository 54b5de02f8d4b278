//! Sweeps: a killed/limited sweep resumes to exactly the uninterrupted result;
//! shards merge to the unsharded sweep; results do not depend on --jobs; a
//! sweep over scenario files keeps every run's named points (points.csv).

use std::path::{Path, PathBuf};
use std::process::Command;

use vbi_tests::{bin, repo_root, results_rows, scenario_path};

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

#[test]
fn interrupted_sweep_resumes_to_the_full_result() {
    let full = tmpdir("full");
    sweep(&full, &["--jobs", "2"]);
    let want = results_rows(&full);
    assert_eq!(want.len(), 8);
    assert!(want.iter().all(|r| r.ends_with(",true,ok")));
    // Interrupted after 3 runs, and killed in the middle of writing a line.
    let part = tmpdir("part");
    sweep(&part, &["--jobs", "1", "--limit", "3"]);
    assert_eq!(results_rows(&part).len(), 3);
    let mut f = std::fs::OpenOptions::new()
        .append(true)
        .open(part.join("results.csv"))
        .unwrap();
    std::io::Write::write_all(&mut f, b"c3s0,3,0,123,90,\"C\",0.1").unwrap();
    drop(f);
    sweep(&part, &["--jobs", "1"]);
    assert_eq!(
        results_rows(&part),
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
    let total: usize = shards.iter().map(|d| results_rows(d).len()).sum();
    assert_eq!(total, 8, "shards must partition the runs");
    let merged = tmpdir("merged");
    let mut cmd = Command::new(bin("vbi"));
    cmd.arg("sweep").arg("merge");
    for d in &shards {
        cmd.arg(d);
    }
    let o = cmd.arg("--out").arg(&merged).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(results_rows(&merged), results_rows(&full));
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

/// Rows of results.csv as maps from header name to field.
fn table(dir: &Path) -> Vec<std::collections::BTreeMap<String, String>> {
    csv_maps(&dir.join("results.csv"))
}

fn sweep_json(out: &Path, extra: &[&str]) -> serde_json::Value {
    sweep_json_and_log(out, extra).0
}

/// The quickstart sweep's summary (`--json`) and its log (stderr).
fn sweep_json_and_log(out: &Path, extra: &[&str]) -> (serde_json::Value, String) {
    let o = Command::new(bin("vbi"))
        .args([
            "sweep",
            scenario_path("sweep-quickstart.toml").to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--json",
        ])
        .args(extra)
        .current_dir(repo_root())
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr).into_owned();
    assert!(o.status.success(), "{err}");
    (serde_json::from_slice(&o.stdout).unwrap(), err)
}

#[test]
fn shm_sweep_reuses_one_process_pair_per_worker_and_equals_inproc() {
    let shm = tmpdir("pool-shm");
    // One run at a time per pair (batches: the next test).
    let j = sweep_json(&shm, &["--jobs", "2", "--batch", "1"]);
    assert_eq!(j["transport"], "shm", "sweeps default to shm: {j}");
    assert_eq!(j["ran"], 8);
    let started = j["processes_started"].as_u64().unwrap();
    let reused = j["reinstantiations"].as_u64().unwrap();
    // One vehicle-proc + bridge-proc pair per worker that got work, reused
    // (re-instantiated over the protocol) for every later run.
    assert!(
        (2..=4).contains(&started) && started % 2 == 0,
        "processes started: {started}"
    );
    assert_eq!(reused, 2 * (8 - started / 2), "{j}");
    let inproc = tmpdir("pool-inproc");
    let k = sweep_json(&inproc, &["--jobs", "2", "--transport", "inproc"]);
    assert_eq!(k["processes_started"], 0);
    assert_eq!(
        results_rows(&shm),
        results_rows(&inproc),
        "shm sweep differs from inproc"
    );
}

#[test]
fn a_batched_sweep_equals_inproc_on_one_process_pair_per_worker() {
    // 8 runs, 2 workers, batches of 4: each worker's pair serves its 4 runs
    // at once (one model per run in each process).
    let batched = tmpdir("batch-shm");
    let j = sweep_json(&batched, &["--jobs", "2", "--batch", "4"]);
    assert_eq!(j["transport"], "shm", "{j}");
    assert_eq!(
        (j["ran"].as_u64(), j["failed"].as_u64()),
        (Some(8), Some(0)),
        "{j}"
    );
    let started = j["processes_started"].as_u64().unwrap();
    assert!(
        (2..=4).contains(&started) && started % 2 == 0,
        "one pair per worker, not one per run: {j}"
    );
    assert_eq!(j["rerun_alone"], 0, "{j}");
    let inproc = tmpdir("batch-inproc");
    sweep_json(&inproc, &["--jobs", "1", "--transport", "inproc"]);
    let single = tmpdir("batch-single");
    sweep_json(&single, &["--jobs", "1", "--batch", "1"]);
    let rows = results_rows(&batched);
    assert_eq!(rows.len(), 8);
    assert_eq!(
        rows,
        results_rows(&inproc),
        "batched shm sweep differs from inproc"
    );
    assert_eq!(
        rows,
        results_rows(&single),
        "batched shm sweep differs from one run per pair"
    );
}

/// A batch keeps its runs' step records until they end: `--batch-memory-mb`
/// (by default half the memory the process may still take) lowers the batch
/// to what fits, with a warning that says so, and the results stay those of
/// the runs in-process; a budget that holds them all keeps the batch asked for.
#[test]
fn a_batch_is_lowered_to_the_memory_its_records_may_take() {
    let run = |out: &Path, mb: &str| {
        sweep_json_and_log(
            out,
            &["--jobs", "1", "--batch", "8", "--batch-memory-mb", mb],
        )
    };
    // Each run's records take a few MB (≈ 1 kB per step): 1 MB holds none.
    let small = tmpdir("batch-memory-small");
    let (j, err) = run(&small, "1");
    assert_eq!(j["batch"], 1, "{j}");
    assert_eq!(
        (j["ran"].as_u64(), j["failed"].as_u64()),
        (Some(8), Some(0))
    );
    assert!(
        err.contains("runs per batch lowered from 8 to 1") && err.contains("--batch-memory-mb"),
        "{err}"
    );
    let inproc = tmpdir("batch-memory-inproc");
    sweep_json(&inproc, &["--jobs", "1", "--transport", "inproc"]);
    assert_eq!(results_rows(&small), results_rows(&inproc));
    let large = tmpdir("batch-memory-large");
    let (j, err) = run(&large, "1000000");
    assert_eq!(j["batch"], 8, "{j}");
    assert!(!err.contains("lowered"), "{err}");
}

/// A sweep asked to stop before it starts (`SweepOptions::stop`, what the
/// Python package sets on KeyboardInterrupt) runs nothing, says it stopped,
/// and resumes to all runs when asked again without it.
#[test]
fn a_stopped_sweep_takes_no_new_run_and_resumes() {
    use std::sync::atomic::AtomicBool;
    use std::sync::Arc;
    let out = tmpdir("stopped");
    let opts = |stop: Option<Arc<AtomicBool>>| orchestrator::sweep::SweepOptions {
        jobs: 2,
        shard: None,
        limit: None,
        progress: false,
        transport: None,
        slaves: orchestrator::sweep::SlaveBinaries {
            vehicle_proc: Some(bin("vehicle-proc")),
            bridge_proc: Some(bin("bridge-proc")),
        },
        batch: 4,
        batch_memory: None,
        stop,
    };
    let study = scenario_path("sweep-quickstart.toml");
    let r =
        orchestrator::sweep::run_sweep(&study, &out, opts(Some(Arc::new(AtomicBool::new(true)))))
            .unwrap();
    assert_eq!((r.ran, r.stopped), (0, true), "{r:?}");
    let r = orchestrator::sweep::run_sweep(&study, &out, opts(Some(Arc::default()))).unwrap();
    assert_eq!((r.ran, r.failed, r.stopped), (8, 0, false), "{r:?}");
    let inproc = tmpdir("stopped-inproc");
    sweep_json(&inproc, &["--jobs", "1", "--transport", "inproc"]);
    assert_eq!(results_rows(&out), results_rows(&inproc));
}

/// Ctrl-C (SIGINT) in the middle of a sweep over shm in batches: `vbi`
/// ends, every line of results.csv is a complete row, and the same command
/// resumes the sweep to the rows of an uninterrupted one.
#[test]
fn an_interrupted_sweep_keeps_whole_rows_and_resumes_to_the_full_result() {
    let dir = tmpdir("sigint-sweep");
    std::fs::create_dir_all(&dir).unwrap();
    let study = dir.join("study.toml");
    let base = scenario_path("quickstart-rough.toml");
    std::fs::write(
        &study,
        format!(
            "base = {:?}\nsamples = 3\nseed = 4\nset = [\"run.free_vibration=4\"]\n\n\
             [[axis]]\nkey = \"run.speed_kmh\"\nvalues = [60, 90, 120, 150]\n",
            base.to_str().unwrap()
        ),
    )
    .unwrap();
    let out = dir.join("out");
    let sweep = |out: &Path, extra: &[&str]| {
        let mut c = Command::new(bin("vbi"));
        c.args([
            "sweep",
            study.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ])
        .args(["--jobs", "2", "--batch", "3"])
        .args(extra)
        .current_dir(repo_root());
        c
    };
    let mut child = sweep(&out, &[])
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    // Until the first run is in (or the sweep is over), then Ctrl-C.
    let results = out.join("results.csv");
    let t0 = std::time::Instant::now();
    while std::fs::read_to_string(&results).map_or(0, |t| t.lines().count()) < 2
        && t0.elapsed() < std::time::Duration::from_secs(60)
        && child.try_wait().unwrap().is_none()
    {
        std::thread::sleep(std::time::Duration::from_millis(5));
    }
    let _ = Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status();
    let o = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    let text = std::fs::read_to_string(&results).unwrap();
    let fields = text.lines().next().unwrap().split(',').count();
    let rows = text.lines().count() - 1;
    println!("interrupted with {rows} of 12 rows: {}", err.trim());
    if rows < 12 {
        assert_eq!(o.status.code(), Some(130), "{err}");
        assert!(err.contains("stopped by SIGINT"), "{err}");
    }
    assert!(text.ends_with('\n'), "a partial last line");
    for l in text.lines() {
        assert_eq!(l.split(',').count(), fields, "an incomplete row: {l}");
    }
    let resumed = sweep(&out, &[]).output().unwrap();
    assert!(
        resumed.status.success(),
        "{}",
        String::from_utf8_lossy(&resumed.stderr)
    );
    let whole = dir.join("whole");
    let w = sweep(&whole, &["--transport", "inproc"]).output().unwrap();
    assert!(w.status.success(), "{}", String::from_utf8_lossy(&w.stderr));
    assert_eq!(results_rows(&out), results_rows(&whole));
}

#[test]
fn a_batch_of_runs_out_of_phase_equals_them_alone() {
    // All 8 runs in one batch on one worker. At 60 and 90 km/h the vehicles
    // leave the 20 m approach at different steps, and while on it a run
    // leaves its beam at rest (`coupling.skip_bridge_at_rest`): for those
    // steps it addresses only the vehicle process, the others both. Every
    // run still computes its own bits, and no run is re-run alone (a batch
    // once sent such a round as one message per run, more than the batch
    // services buffer: replies were lost and the batch failed).
    let batched = tmpdir("phase-shm");
    let j = sweep_json(&batched, &["--jobs", "1", "--batch", "8"]);
    assert_eq!(
        (
            j["ran"].as_u64(),
            j["failed"].as_u64(),
            j["rerun_alone"].as_u64()
        ),
        (Some(8), Some(0), Some(0)),
        "{j}"
    );
    assert_eq!(j["processes_started"], 2, "one pair for the batch: {j}");
    let inproc = tmpdir("phase-inproc");
    sweep_json(&inproc, &["--jobs", "1", "--transport", "inproc"]);
    assert_eq!(
        results_rows(&batched),
        results_rows(&inproc),
        "a batch of runs out of phase differs from the runs in-process"
    );
}

/// Runs `study` in-process on one worker into `out` (the reference a sweep
/// over shm must equal).
fn sweep_inproc(study: &Path, out: &Path) {
    let o = Command::new(bin("vbi"))
        .args(["sweep", study.to_str().unwrap(), "--out"])
        .arg(out)
        .args(["--jobs", "1", "--transport", "inproc"])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
}

/// A study of the quickstart over `run.free_vibration` (s) = `values`, in `dir`.
fn free_vibration_study(dir: &Path, name: &str, values: &str) -> PathBuf {
    let study = dir.join(format!("{name}.toml"));
    std::fs::write(
        &study,
        format!(
            "base = {:?}\n[[axis]]\nkey = \"run.free_vibration\"\nvalues = {values}\n",
            scenario_path("quickstart.toml").to_str().unwrap()
        ),
    )
    .unwrap();
    study
}

/// Runs `study` into `out` on one worker (`--batch batch`, JSON summary)
/// and kills its first vehicle process 0.5 s after it appears: the sweep's
/// output, its pid and the killed process's pid.
fn sweep_killing_its_vehicle_process(
    study: &Path,
    out: &Path,
    batch: &str,
) -> (std::process::Output, u32, u32) {
    use vbi_tests::children_of;
    let child = Command::new(bin("vbi"))
        .args(["sweep", study.to_str().unwrap(), "--out"])
        .arg(out)
        .args(["--jobs", "1", "--json", "--batch", batch])
        .current_dir(repo_root())
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let pid = child.id();
    let t0 = std::time::Instant::now();
    let victim = loop {
        if let Some(v) = children_of(pid)
            .into_iter()
            .find(|(_, c)| c.starts_with("vehicle-proc"))
        {
            break v.0;
        }
        assert!(
            t0.elapsed() < std::time::Duration::from_secs(30),
            "no vehicle-proc appeared"
        );
        std::thread::sleep(std::time::Duration::from_millis(10));
    };
    std::thread::sleep(std::time::Duration::from_millis(500));
    let s = Command::new("kill")
        .args(["-9", &victim.to_string()])
        .status()
        .unwrap();
    assert!(s.success());
    let o = child.wait_with_output().unwrap();
    (o, pid, victim)
}

#[test]
fn a_crashed_process_pair_fails_its_run_and_the_sweep_goes_on() {
    use vbi_tests::{children_of, process_alive, shm_entries_of_orchestrator};
    let dir = tmpdir("crash");
    std::fs::create_dir_all(&dir).unwrap();
    // Three runs on one worker; the first is long (300 s of free vibration),
    // and its vehicle process is killed while it runs.
    let study = free_vibration_study(&dir, "study", "[300, 1, 2]");
    let out = dir.join("out");
    let (o, pid, victim) = sweep_killing_its_vehicle_process(&study, &out, "1");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let j: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(j["ran"], 3, "{j}");
    assert_eq!(j["failed"], 1, "{j}");
    // Every run is served by a pair, each process started for it or
    // re-instantiated; the killed vehicle-proc is replaced. Its bridge-proc
    // is reused when it terminated cleanly (3 started, 3 re-instantiations),
    // or replaced too when the vehicle died during a step it was relaying to
    // it — the bridge may hold that step (4 and 2; what a kill during the time
    // loop gives).
    let started = j["processes_started"].as_u64().unwrap();
    let reused = j["reinstantiations"].as_u64().unwrap();
    assert!((3..=4).contains(&started), "{j}");
    assert_eq!(started + reused, 6, "{j}");
    assert!(!process_alive(victim));
    let rows = table(&out);
    assert_eq!(rows.len(), 3);
    for r in &rows {
        let long = r["run.free_vibration"] == "300";
        if long {
            assert!(
                r["status"].contains("vehicle-proc") && r["status"].contains("killed"),
                "the crashed run names the process: {r:?}"
            );
        } else {
            assert_eq!(r["status"], "ok", "{r:?}");
            assert!(r["impact_factor"].parse::<f64>().unwrap().is_finite());
        }
    }
    assert!(children_of(pid).is_empty());
    let left = shm_entries_of_orchestrator(pid);
    assert!(left.is_empty(), "shared memory left behind: {left:?}");
    // The surviving runs equal their in-process twins (a study of those two).
    let twins = free_vibration_study(&dir, "twins", "[1, 2]");
    let reference = dir.join("inproc");
    sweep_inproc(&twins, &reference);
    let want = table(&reference);
    assert_eq!(want.len(), 2);
    for w in &want {
        let got = rows
            .iter()
            .find(|r| r["run.free_vibration"] == w["run.free_vibration"])
            .unwrap();
        for m in [
            "impact_factor",
            "max_dynamic_deflection_m",
            "max_static_deflection_m",
            "iterations_mean",
        ] {
            assert_eq!(
                got[m], w[m],
                "{m} of free_vibration = {}",
                w["run.free_vibration"]
            );
        }
    }
}

#[test]
fn a_crash_in_a_batch_reruns_its_unfinished_runs_alone_and_the_sweep_goes_on() {
    use vbi_tests::{children_of, process_alive, shm_entries_of_orchestrator};
    let dir = tmpdir("batch-crash");
    std::fs::create_dir_all(&dir).unwrap();
    // Three runs in one batch on one worker; the first is long, and the
    // vehicle process serving all three is killed while it runs.
    let study = free_vibration_study(&dir, "study", "[60, 1, 2]");
    let out = dir.join("out");
    let (o, pid, victim) = sweep_killing_its_vehicle_process(&study, &out, "3");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let j: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(
        (j["ran"].as_u64(), j["failed"].as_u64()),
        (Some(3), Some(0)),
        "{j}"
    );
    // The long run (at least) was cut by the kill and run again alone, on a
    // new pair; the log says so.
    let rerun = j["rerun_alone"].as_u64().unwrap();
    assert!((1..=3).contains(&rerun), "{j}");
    assert!(j["processes_started"].as_u64().unwrap() >= 4, "{j}");
    let log = String::from_utf8_lossy(&o.stderr);
    assert!(log.contains("the batch's processes failed"), "{log}");
    assert!(!process_alive(victim));
    assert!(children_of(pid).is_empty());
    let left = shm_entries_of_orchestrator(pid);
    assert!(left.is_empty(), "shared memory left behind: {left:?}");
    // Every run equals its in-process twin, the rerun one included.
    let reference = dir.join("inproc");
    sweep_inproc(&study, &reference);
    assert_eq!(results_rows(&out), results_rows(&reference));
}

/// A vehicle step failing inside a batch whose rounds relay (the vehicle's
/// message goes on to the bridge as a whole, protocol v14): the failed item
/// reaches the bridge as a placeholder, so the bridge answers the round and
/// no run waits for a reply that never comes. That run alone is recorded
/// failed, with the vehicle's own error; the pair stays healthy (no run is
/// re-run alone, no process replaced), and the other runs equal their
/// in-process twins.
#[test]
fn a_step_failing_in_a_relayed_batch_fails_only_its_run() {
    let dir = tmpdir("batch-fail-relayed");
    let wrapper = vbi_tests::failing_vehicle_proc(&dir, 600);
    let study = free_vibration_study(&dir, "study", "[1, 1.5, 2]");
    let out = dir.join("out");
    let o = Command::new(bin("vbi"))
        .args(["sweep", study.to_str().unwrap(), "--out"])
        .arg(&out)
        .args(["--jobs", "1", "--json", "--batch", "3"])
        .env("VBI_VEHICLE_PROC", &wrapper)
        .current_dir(repo_root())
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let j: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(
        (
            j["ran"].as_u64(),
            j["failed"].as_u64(),
            j["rerun_alone"].as_u64(),
            j["processes_started"].as_u64()
        ),
        (Some(3), Some(1), Some(0), Some(2)),
        "{j}"
    );
    let rows = table(&out);
    let failed: Vec<_> = rows.iter().filter(|r| r["status"] != "ok").collect();
    assert_eq!(failed.len(), 1, "{rows:?}");
    assert!(
        failed[0]["status"].contains("step request 600 failed on purpose"),
        "the vehicle's own error: {}",
        failed[0]["status"]
    );
    let reference = dir.join("inproc");
    sweep_inproc(&study, &reference);
    let want = table(&reference);
    let mut compared = 0;
    for got in rows.iter().filter(|r| r["status"] == "ok") {
        let twin = want
            .iter()
            .find(|w| w["key"] == got["key"])
            .expect("the run in-process");
        for (column, value) in got {
            if column != "wall_time_s" {
                assert_eq!(value, &twin[column], "{column} of run {}", got["key"]);
            }
        }
        compared += 1;
    }
    assert_eq!(compared, 2);
}

/// The quickstart on a `span_m` simply supported beam, with named points at
/// mid-span (`station_fraction`, deflection and moment) and at a quarter of
/// the span, written to `dir/beam-<span>.toml`; its file name.
fn beam_with_points(dir: &Path, span_m: f64) -> String {
    let text = std::fs::read_to_string(scenario_path("quickstart.toml"))
        .unwrap()
        .replace("spans = [30.0]", &format!("spans = [{span_m:?}]"))
        .replace("point = 15.0", "")
        .replace("free_vibration = 0.5", "free_vibration = 0.2");
    let name = format!("beam-{span_m}.toml");
    std::fs::write(
        dir.join(&name),
        text + "\n[[output.points]]\nname = \"mid\"\nstation_fraction = 0.5\nquantity = \"deflection\"\n\
               [[output.points]]\nname = \"mid\"\nstation_fraction = 0.5\nquantity = \"moment\"\n\
               [[output.points]]\nname = \"quarter\"\nstation_fraction = 0.25\nquantity = \"deflection\"\n",
    )
    .unwrap();
    name
}

/// The rows of a CSV as maps from header name to field.
fn csv_maps(path: &Path) -> Vec<std::collections::BTreeMap<String, String>> {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    let header: Vec<String> = lines
        .next()
        .unwrap()
        .split(',')
        .map(str::to_owned)
        .collect();
    lines
        .map(|l| {
            let f: Vec<String> = l.split(',').map(str::to_owned).collect();
            assert_eq!(f.len(), header.len(), "{}: row {l}", path.display());
            header.iter().cloned().zip(f).collect()
        })
        .collect()
}

#[test]
fn a_sweep_over_scenario_files_keeps_every_runs_named_points() {
    let dir = tmpdir("points");
    std::fs::create_dir_all(&dir).unwrap();
    let (short, long) = (beam_with_points(&dir, 20.0), beam_with_points(&dir, 30.0));
    let study = dir.join("study.toml");
    std::fs::write(
        &study,
        format!(
            "base = {short:?}\ntransport = \"inproc\"\n[[axis]]\nkey = \"base\"\nvalues = [{short:?}, {long:?}]\n\
             [[axis]]\nkey = \"run.speed\"\nvalues = [20.0, 30.0]\n"
        ),
    )
    .unwrap();
    let out = dir.join("out");
    let (study_s, out_s) = (study.to_str().unwrap(), out.to_str().unwrap());
    // Interrupted after two runs, killed while writing a point row, resumed.
    vbi_tests::vbi_ok(&["sweep", study_s, "--out", out_s, "--limit", "2"]);
    let mut f = std::fs::OpenOptions::new()
        .append(true)
        .open(out.join("points.csv"))
        .unwrap();
    std::io::Write::write_all(&mut f, b"c2s0,2,0,1,beam-30.0.toml,20.0,mid,defl").unwrap();
    drop(f);
    vbi_tests::vbi_ok(&["sweep", study_s, "--out", out_s]);

    let runs = csv_maps(&out.join("results.csv"));
    let points = csv_maps(&out.join("points.csv"));
    assert_eq!(runs.len(), 4);
    assert_eq!(points.len(), 4 * 3, "three points per run, none twice");
    let (g, ei) = (9.81, 5.0e10);
    let weight_n = 20_000.0 * g;
    for run in &runs {
        let mine: Vec<_> = points.iter().filter(|p| p["key"] == run["key"]).collect();
        assert_eq!(mine.len(), 3, "run {}", run["key"]);
        // The same job through `vbi run`: the sweep's points are its summary's.
        let base = dir.join(&run["base"]);
        let one = dir.join(format!("run-{}", run["key"]));
        vbi_tests::vbi_ok(&[
            "run",
            base.to_str().unwrap(),
            "--out",
            one.to_str().unwrap(),
            "--transport",
            "inproc",
            "--set",
            &format!("run.speed={}", run["run.speed"]),
        ]);
        let summary: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(one.join("summary.json")).unwrap())
                .unwrap();
        for p in &mine {
            let s = summary["points"]
                .as_array()
                .unwrap()
                .iter()
                .find(|s| {
                    s["name"] == p["point"].as_str() && s["quantity"] == p["quantity"].as_str()
                })
                .unwrap_or_else(|| panic!("{} {} in summary.json", p["point"], p["quantity"]));
            for k in ["max_dynamic", "max_static", "impact_factor"] {
                let csv: f64 = p[k].parse().unwrap();
                assert_eq!(
                    csv,
                    s[k].as_f64().unwrap(),
                    "{} {} {k}",
                    p["key"],
                    p["point"]
                );
            }
        }
        // station_fraction follows each file's span: the static mid-span
        // deflection is W L³ / 48 EI of that span (the crawl-speed pass
        // puts the weight at mid-span to within a step).
        let span: f64 = if run["base"] == short { 20.0 } else { 30.0 };
        let mid = mine
            .iter()
            .find(|p| p["point"] == "mid" && p["quantity"] == "deflection")
            .unwrap();
        let exact = weight_n * span.powi(3) / (48.0 * ei);
        let got: f64 = mid["max_static"].parse().unwrap();
        assert!(
            (got / exact - 1.0).abs() < 1e-4,
            "span {span}: static mid-span deflection {got} vs W L³/48EI {exact}"
        );
    }
    // stats.json: each point's IM statistics per scenario file are those of
    // points.csv.
    let stats: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("stats.json")).unwrap()).unwrap();
    let quarter = stats["points"]
        .as_array()
        .unwrap()
        .iter()
        .find(|p| p["point"] == "quarter")
        .unwrap();
    for file in [&short, &long] {
        let ims: Vec<f64> = points
            .iter()
            .filter(|p| p["point"] == "quarter" && &p["base"] == file)
            .map(|p| p["impact_factor"].parse().unwrap())
            .collect();
        let mean = ims.iter().sum::<f64>() / ims.len() as f64;
        let by_file = quarter["marginals"]["base"]
            .as_array()
            .unwrap()
            .iter()
            .find(|g| g[0] == file.as_str())
            .unwrap();
        assert_eq!(by_file[1]["n"], 2);
        assert!((by_file[1]["mean"].as_f64().unwrap() - mean).abs() <= 1e-15 * mean.abs().max(1.0));
    }
    let md = std::fs::read_to_string(out.join("report.md")).unwrap();
    assert!(
        md.contains("## Named output points") && md.contains("By `base`"),
        "{md}"
    );
    // Each cell is held against its own bridge's code values: f1 of the
    // file's span (π/2L² √(EI/m)) and JTG D60-2015's μ = 0.1767 ln f − 0.0157.
    for cell in stats["cells"].as_array().unwrap() {
        let span: f64 = if cell["values"][0] == short.as_str() {
            20.0
        } else {
            30.0
        };
        let codes = &cell["codes"];
        let f1 = std::f64::consts::PI / (2.0 * span * span) * (ei / 12_000.0f64).sqrt();
        let got = codes["frequency_hz"].as_f64().unwrap();
        assert!(
            (got / f1 - 1.0).abs() < 1e-4,
            "span {span}: f1 {got} vs {f1}"
        );
        assert_eq!(codes["span_m"].as_f64().unwrap(), span);
        let jtg = 0.1767 * got.ln() - 0.0157;
        assert!((codes["jtg_d60_2015"].as_f64().unwrap() - jtg).abs() < 1e-12);
    }
}

#[test]
fn sweep_rows_carry_each_runs_ride_comfort() {
    let out = tmpdir("comfort");
    sweep(&out, &["--jobs", "2", "--transport", "inproc"]);
    let runs = csv_maps(&out.join("results.csv"));
    assert_eq!(runs.len(), 8);
    // Two runs again through `vbi run` with the job's overrides (sample
    // seed, the sweep's `set`, the axis values): the sweep's a_v and VDV are
    // the summary's ISO 2631-1 figures, bit for bit.
    for run in runs.iter().filter(|r| r["sample"] == "1").take(2) {
        let one = out.join(format!("run-{}", run["key"]));
        let sets = [
            format!("road.seed={}", run["seed"]),
            "run.free_vibration=0".into(),
            "road.harmonics=300".into(),
            "run.approach_length=20".into(),
            format!("run.speed_kmh={}", run["run.speed_kmh"]),
            format!("road.class=\"{}\"", run["road.class"]),
        ];
        let mut args = vec![
            "run".to_owned(),
            scenario_path("quickstart-rough.toml")
                .to_str()
                .unwrap()
                .to_owned(),
            "--out".into(),
            one.to_str().unwrap().to_owned(),
            "--transport".into(),
            "inproc".into(),
        ];
        for s in &sets {
            args.push("--set".into());
            args.push(s.clone());
        }
        let args: Vec<&str> = args.iter().map(String::as_str).collect();
        vbi_tests::vbi_ok(&args);
        let summary: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(one.join("summary.json")).unwrap())
                .unwrap();
        let c = &summary["ride_comfort"];
        assert_eq!(
            run["impact_factor"].parse::<f64>().unwrap(),
            summary["impact_factor"].as_f64().unwrap(),
            "the same job"
        );
        for (col, key) in [
            ("comfort_vector_sum_mps2", "vector_sum_mps2"),
            ("comfort_vdv_total_mps175", "vdv_total_mps175"),
        ] {
            let v: f64 = run[col].parse().unwrap();
            assert!(v > 0.0, "{col} {v}");
            assert_eq!(v, c[key].as_f64().unwrap(), "{} {col}", run["key"]);
        }
    }
    // Per cell, stats.json's comfort statistics are those of the rows.
    let stats: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("stats.json")).unwrap()).unwrap();
    for cell in stats["cells"].as_array().unwrap() {
        let index = cell["cell"].as_u64().unwrap().to_string();
        let mine: Vec<f64> = runs
            .iter()
            .filter(|r| r["cell"] == index)
            .map(|r| r["comfort_vector_sum_mps2"].parse().unwrap())
            .collect();
        let mean = mine.iter().sum::<f64>() / mine.len() as f64;
        let got = cell["comfort_vector_sum_mps2"]["mean"].as_f64().unwrap();
        assert!((got - mean).abs() <= 1e-15 * mean, "{got} vs {mean}");
    }
    // A results.csv written before the comfort columns existed resumes: its
    // rows are read by header name (comfort empty), nothing is re-run.
    let old = tmpdir("comfort-old");
    std::fs::create_dir_all(&old).unwrap();
    let text = std::fs::read_to_string(out.join("results.csv")).unwrap();
    let header: Vec<&str> = text.lines().next().unwrap().split(',').collect();
    let drop: Vec<usize> = ["comfort_vector_sum_mps2", "comfort_vdv_total_mps175"]
        .iter()
        .map(|c| header.iter().position(|h| h == c).unwrap())
        .collect();
    let strip = |l: &str| {
        l.split(',')
            .enumerate()
            .filter(|(i, _)| !drop.contains(i))
            .map(|(_, f)| f)
            .collect::<Vec<_>>()
            .join(",")
    };
    let legacy: String = text.lines().map(|l| strip(l) + "\n").collect();
    std::fs::write(old.join("results.csv"), legacy).unwrap();
    let j = sweep_json(&old, &["--transport", "inproc"]);
    assert_eq!(j["skipped"], 8, "{j}");
    assert_eq!(j["ran"], 0, "{j}");
}
