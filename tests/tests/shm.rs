//! End-to-end tests of the `shm` transport with the real three binaries:
//! bit-identical results to `inproc`, crash detection and cleanup, parallel
//! runs, handshake refusal, orphan exit.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

use vbi_tests::{
    bin, children_of, process_alive, repo_root, scenario_path, shm_entries_of_orchestrator,
};

fn tmpdir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("vbi-shm-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn vbi_run(scenario: &Path, out: &Path, transport: &str, extra: &[&str]) -> Output {
    Command::new(bin("vbi"))
        .args([
            "run",
            scenario.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--transport",
            transport,
        ])
        .args(extra)
        .current_dir(repo_root())
        .output()
        .expect("vbi runs")
}

/// summary.json without the fields that legitimately differ between runs.
fn numbers(dir: &Path) -> serde_json::Value {
    let mut j: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    let o = j.as_object_mut().unwrap();
    o.remove("wall_time_s");
    o.remove("transport");
    j
}

fn assert_identical(name: &str, extra: &[&str]) {
    let s = scenario_path(name);
    let a = tmpdir(&format!("{name}-shm"));
    let b = tmpdir(&format!("{name}-inproc"));
    let oa = vbi_run(&s, &a, "shm", extra);
    assert!(
        oa.status.success(),
        "shm: {}",
        String::from_utf8_lossy(&oa.stderr)
    );
    let ob = vbi_run(&s, &b, "inproc", extra);
    assert!(
        ob.status.success(),
        "inproc: {}",
        String::from_utf8_lossy(&ob.stderr)
    );
    let ha = std::fs::read(a.join("history.csv")).unwrap();
    let hb = std::fs::read(b.join("history.csv")).unwrap();
    assert!(
        ha == hb,
        "{name}: history.csv differs between shm and inproc"
    );
    assert_eq!(numbers(&a), numbers(&b), "{name}: summary numbers differ");
}

#[test]
fn shm_is_bit_identical_to_inproc_quickstart() {
    assert_identical("quickstart.toml", &[]);
}

#[test]
fn shm_is_bit_identical_to_inproc_with_many_iterations() {
    // Planar truck with a tight tolerance and under-relaxation: several
    // iterations (checkpoint restores) every step.
    let extra = [
        "--set",
        "coupling.tolerance=1e-13",
        "--set",
        "coupling.acceleration={ kind = \"constant\", relaxation = 0.7 }",
    ];
    let s = scenario_path("cao-guanying-south.toml");
    let d = tmpdir("iters");
    let o = vbi_run(&s, &d, "inproc", &extra);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let mean = numbers(&d)["coupling"]["iterations_mean"].as_f64().unwrap();
    assert!(
        mean >= 4.0,
        "case should need several iterations per step, got {mean}"
    );
    assert_identical("cao-guanying-south.toml", &extra);
}

/// Starts a long shm run and returns it with the pids of its two children.
/// The caller waits for the returned child.
#[allow(clippy::zombie_processes)]
fn start_long_run(out: &Path) -> (Child, u32, u32) {
    let mut child = Command::new(bin("vbi"))
        .args([
            "run",
            scenario_path("quickstart.toml").to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ])
        .args(["--set", "run.free_vibration=300", "--transport", "shm"])
        .current_dir(repo_root())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let pid = child.id();
    let deadline = Instant::now() + Duration::from_secs(20);
    loop {
        let kids = children_of(pid);
        let v = kids
            .iter()
            .find(|(_, c)| c.starts_with("vehicle-proc"))
            .map(|k| k.0);
        let b = kids
            .iter()
            .find(|(_, c)| c.starts_with("bridge-proc"))
            .map(|k| k.0);
        if let (Some(v), Some(b)) = (v, b) {
            // Let it get into the time loop.
            std::thread::sleep(Duration::from_millis(300));
            return (child, v, b);
        }
        if Instant::now() > deadline {
            let _ = child.kill();
            let _ = child.wait();
            panic!("children did not start");
        }
        std::thread::sleep(Duration::from_millis(10));
    }
}

fn kill9(pid: u32) {
    let s = Command::new("kill")
        .args(["-9", &pid.to_string()])
        .status()
        .unwrap();
    assert!(s.success());
}

fn wait_with_deadline(mut child: Child, limit: Duration) -> (Output, Duration) {
    let t0 = Instant::now();
    loop {
        if child.try_wait().unwrap().is_some() {
            return (child.wait_with_output().unwrap(), t0.elapsed());
        }
        if t0.elapsed() > limit + Duration::from_secs(10) {
            let _ = child.kill();
            panic!("vbi did not exit within {:?}", t0.elapsed());
        }
        std::thread::sleep(Duration::from_millis(5));
    }
}

fn killed_child_is_detected(victim: &str) {
    let out = tmpdir(&format!("kill-{victim}"));
    let (run, vehicle, bridge) = start_long_run(&out);
    let vbi_pid = run.id();
    let (target, other) = if victim == "vehicle-proc" {
        (vehicle, bridge)
    } else {
        (bridge, vehicle)
    };
    kill9(target);
    let (o, took) = wait_with_deadline(run, Duration::from_secs(2));
    let err = String::from_utf8_lossy(&o.stderr);
    println!(
        "{victim} killed: vbi exited after {took:?}: {}",
        err.lines().next().unwrap_or("")
    );
    assert!(!o.status.success(), "vbi must fail");
    assert!(took < Duration::from_secs(2), "detection took {took:?}");
    assert!(
        err.contains(victim) && err.contains("killed"),
        "message must name the process:\n{err}"
    );
    assert!(err.contains("step"), "message must name the step:\n{err}");
    assert!(
        !process_alive(other),
        "the other child (pid {other}) is still running"
    );
    assert!(children_of(vbi_pid).is_empty());
    let left = shm_entries_of_orchestrator(vbi_pid);
    assert!(left.is_empty(), "shared memory left behind: {left:?}");
    // What was computed up to the failure is written.
    let hist = std::fs::read_to_string(out.join("history.csv")).unwrap();
    assert!(hist.lines().count() > 10);
    let summary = std::fs::read_to_string(out.join("summary.json")).unwrap();
    assert!(summary.contains(victim));
}

#[test]
fn killed_vehicle_process_is_detected_and_cleaned_up() {
    killed_child_is_detected("vehicle-proc");
}

#[test]
fn killed_bridge_process_is_detected_and_cleaned_up() {
    killed_child_is_detected("bridge-proc");
}

#[test]
fn killed_orchestrator_leaves_no_orphans_and_next_run_is_clean() {
    let out = tmpdir("orphans");
    let (mut run, vehicle, bridge) = start_long_run(&out);
    let vbi_pid = run.id();
    kill9(vbi_pid);
    let _ = run.wait();
    let t0 = Instant::now();
    while (process_alive(vehicle) || process_alive(bridge)) && t0.elapsed() < Duration::from_secs(5)
    {
        std::thread::sleep(Duration::from_millis(10));
    }
    println!(
        "children exited {:?} after the orchestrator was killed",
        t0.elapsed()
    );
    assert!(
        !process_alive(vehicle) && !process_alive(bridge),
        "children outlived the orchestrator"
    );
    // A later run succeeds and removes what the dead run left behind.
    let out2 = tmpdir("orphans-next");
    let o = vbi_run(&scenario_path("quickstart.toml"), &out2, "shm", &[]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let left = shm_entries_of_orchestrator(vbi_pid);
    assert!(
        left.is_empty(),
        "stale shared memory of the dead run: {left:?}"
    );
}

/// SIGTERM (`kill`, a Slurm job's time limit, `scancel`) and SIGINT (Ctrl-C)
/// to `vbi` mid-run: it ends its slave processes, removes its runs' shared
/// memory, says so, and exits with 128 + the signal (not the default action,
/// which left tens of MB in /dev/shm until a later run cleaned up).
#[test]
fn a_signalled_orchestrator_ends_its_children_and_removes_its_shared_memory() {
    for (signal, code) in [("TERM", 143), ("INT", 130)] {
        let out = tmpdir(&format!("signal-{signal}"));
        let (run, vehicle, bridge) = start_long_run(&out);
        let vbi_pid = run.id();
        assert!(
            !shm_entries_of_orchestrator(vbi_pid).is_empty(),
            "the run has shared memory"
        );
        let s = Command::new("kill")
            .args([&format!("-{signal}"), &vbi_pid.to_string()])
            .status()
            .unwrap();
        assert!(s.success());
        let (o, took) = wait_with_deadline(run, Duration::from_secs(2));
        let err = String::from_utf8_lossy(&o.stderr);
        println!("SIG{signal}: vbi exited after {took:?}: {}", err.trim());
        assert_eq!(o.status.code(), Some(code), "{err}");
        assert!(
            err.contains(&format!("stopped by SIG{signal}"))
                && err.contains("ended 2 slave process(es)"),
            "{err}"
        );
        assert!(
            !process_alive(vehicle) && !process_alive(bridge),
            "children outlived the orchestrator"
        );
        let left = shm_entries_of_orchestrator(vbi_pid);
        assert!(left.is_empty(), "shared memory left behind: {left:?}");
    }
}

#[test]
fn two_runs_side_by_side_both_succeed() {
    let s = scenario_path("quickstart.toml");
    let dirs: Vec<PathBuf> = (0..2).map(|i| tmpdir(&format!("side-{i}"))).collect();
    let kids: Vec<Child> = dirs
        .iter()
        .map(|d| {
            Command::new(bin("vbi"))
                .args([
                    "run",
                    s.to_str().unwrap(),
                    "--out",
                    d.to_str().unwrap(),
                    "--transport",
                    "shm",
                ])
                .args(["--set", "run.free_vibration=3"])
                .current_dir(repo_root())
                .stdout(Stdio::null())
                .stderr(Stdio::piped())
                .spawn()
                .unwrap()
        })
        .collect();
    for k in kids {
        let o = k.wait_with_output().unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    }
    let reference = tmpdir("side-ref");
    let o = vbi_run(&s, &reference, "inproc", &["--set", "run.free_vibration=3"]);
    assert!(o.status.success());
    let want = std::fs::read(reference.join("history.csv")).unwrap();
    for d in &dirs {
        assert!(
            std::fs::read(d.join("history.csv")).unwrap() == want,
            "{} differs",
            d.display()
        );
    }
}

#[test]
fn protocol_mismatch_is_a_clear_error() {
    let out = tmpdir("mismatch");
    let t0 = Instant::now();
    let o = Command::new(bin("vbi"))
        .args([
            "run",
            scenario_path("quickstart.toml").to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--transport",
            "shm",
        ])
        .env("VBI_TEST_SLAVE_ARGS", "--protocol-version 999")
        .current_dir(repo_root())
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success());
    assert!(
        t0.elapsed() < Duration::from_secs(10),
        "took {:?}",
        t0.elapsed()
    );
    assert!(
        err.contains("handshake") && err.contains("protocol_version: 999"),
        "{err}"
    );
}

#[test]
fn missing_slave_binary_is_named() {
    let out = tmpdir("missing-bin");
    let o = vbi_run(
        &scenario_path("quickstart.toml"),
        &out,
        "shm",
        &["--vehicle-proc", "/nonexistent/vehicle-proc"],
    );
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success());
    assert!(err.contains("/nonexistent/vehicle-proc"), "{err}");
}

#[test]
fn shm_is_bit_identical_to_inproc_on_a_rough_deck() {
    assert_identical("quickstart-rough.toml", &[]);
}

#[test]
fn shm_is_bit_identical_to_inproc_with_patches_and_separation() {
    // 12 contact points per tyre, wheels leaving a class E deck.
    assert_identical(
        "quickstart-rough.toml",
        &[
            "--set",
            "contact.model=\"multi-point\"",
            "--set",
            "road.class=\"E\"",
            "--set",
            "run.speed_kmh=120",
        ],
    );
}

/// `vbi bench --json` of a 0.5 s quickstart crossing, idle only, one repeat.
fn bench_quickstart(exchanges: &str, batch: &str) -> serde_json::Value {
    let o = Command::new(bin("vbi"))
        .args(["bench", scenario_path("quickstart.toml").to_str().unwrap()])
        .args([
            "--json",
            "--no-loaded",
            "--repeats",
            "1",
            "--simulated-time",
            "0.5",
        ])
        .args(["--exchanges", exchanges, "--batch", batch])
        .current_dir(repo_root())
        .output()
        .expect("vbi bench runs");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    serde_json::from_slice(&o.stdout).expect("one JSON object")
}

/// The vehicle → bridge relay (serial-implicit iterations: the vehicle process
/// hands its loads straight to the bridge process): `vbi bench` counts three
/// hand-offs on the path of an iteration with it and four without, the
/// vehicle's reply read off the path once per iteration; and the results are
/// the same bits with the relay off, where every iteration passes the
/// orchestrator (several iterations with checkpoint restores every step).
#[test]
fn the_vehicle_relays_its_loads_to_the_bridge_with_one_hand_off_less() {
    let r = bench_quickstart("200", "0");
    let h = r["handoffs_per_iteration"].as_f64().unwrap();
    let h0 = r["handoffs_per_iteration_no_relay"].as_f64().unwrap();
    let seen = r["observed_replies_per_iteration"].as_f64().unwrap();
    // Initialization and the end of the run add a few messages to the count.
    assert!(
        (3.0..3.05).contains(&h),
        "relay: {h} hand-offs per iteration"
    );
    assert!(
        (4.0..4.05).contains(&h0),
        "no relay: {h0} hand-offs per iteration"
    );
    assert!((0.99..=1.0).contains(&seen), "observed replies: {seen}");

    let extra = [
        "--set",
        "coupling.tolerance=1e-13",
        "--set",
        "coupling.acceleration={ kind = \"aitken\", initial_relaxation = 0.5 }",
    ];
    let s = scenario_path("cao-guanying-south.toml");
    let (a, b) = (tmpdir("relay-on"), tmpdir("relay-off"));
    let oa = vbi_run(&s, &a, "shm", &extra);
    assert!(
        oa.status.success(),
        "{}",
        String::from_utf8_lossy(&oa.stderr)
    );
    let ob = Command::new(bin("vbi"))
        .args(["run", s.to_str().unwrap(), "--out", b.to_str().unwrap()])
        .args(["--transport", "shm"])
        .args(extra)
        .env("VBI_NO_RELAY", "1")
        .current_dir(repo_root())
        .output()
        .unwrap();
    assert!(
        ob.status.success(),
        "{}",
        String::from_utf8_lossy(&ob.stderr)
    );
    assert!(
        numbers(&a)["coupling"]["iterations_mean"].as_f64().unwrap() >= 3.0,
        "the case should iterate"
    );
    assert!(
        std::fs::read(a.join("history.csv")).unwrap()
            == std::fs::read(b.join("history.csv")).unwrap(),
        "history.csv differs between relay on and off"
    );
    assert_eq!(numbers(&a), numbers(&b));
}

/// `vbi bench`'s floor: the shm / in-process ratio iceoryx2 itself allows is
/// the in-process wall time plus a third of the three-process ring's round
/// trip per hand-off of the shm crossing, and the crossing's hand-offs are
/// the per-iteration count times its iterations (each step at least one
/// round trip through the vehicle: two hand-offs).
#[test]
fn the_bench_floor_adds_one_ring_hop_per_hand_off_to_the_in_process_time() {
    let r = bench_quickstart("200", "0");
    let f = |k: &str| r[k].as_f64().unwrap_or_else(|| panic!("{k} in {r}"));
    let inproc = r["idle"]["inproc_wall_time_s"].as_f64().unwrap();
    let handoffs = f("handoffs");
    let steps = f("steps");
    let iterations = f("iterations_mean") * steps;
    let expect = (inproc + handoffs * f("iceoryx_ring_median_us") / 3.0 * 1e-6) / inproc;
    assert!(
        (f("ratio_floor") - expect).abs() <= 1e-9 * expect,
        "floor {} against {expect}",
        f("ratio_floor")
    );
    assert!(f("ratio_floor") > 1.0);
    assert!(f("iceoryx_ring_p99_us") >= f("iceoryx_ring_median_us"));

    assert!(
        (handoffs - f("handoffs_per_iteration") * iterations).abs() < 0.5,
        "{handoffs} hand-offs, {iterations} iterations"
    );
    assert!(
        handoffs >= 2.0 * steps,
        "{handoffs} hand-offs for {steps} steps"
    );
}

/// `vbi bench --batch K`: `K` crossings through one process pair, as a sweep
/// runs them, exchange one message per process each way per round — with
/// the vehicle's message relayed to the bridge as a whole (protocol v14),
/// 3 / K messages on the path per coupling iteration of a crossing
/// (orchestrator → vehicle → bridge → orchestrator), without it 4 / K, plus
/// the few rounds of instantiation and termination — and every crossing,
/// relay on and off, records the in-process history.
#[test]
fn a_benched_batch_sends_one_message_per_process_and_round() {
    let r = bench_quickstart("100", "4");
    let b = &r["batch"];
    assert_eq!(b["runs"].as_u64(), Some(4));
    assert_eq!(b["same_history"].as_bool(), Some(true), "{b}");
    let m = b["messages_per_iteration"].as_f64().unwrap();
    assert!(
        (0.75..0.8).contains(&m),
        "relay: {m} messages per iteration of a crossing"
    );
    let m0 = b["messages_per_iteration_no_relay"].as_f64().unwrap();
    assert!(
        (1.0..1.05).contains(&m0),
        "no relay: {m0} messages per iteration of a crossing"
    );
    assert!(b["ratio"].as_f64().unwrap() > 0.0);
    let none = Command::new(bin("vbi"))
        .args(["bench", scenario_path("quickstart.toml").to_str().unwrap()])
        .args(["--batch", &(interfaces::shm::MAX_BATCH + 1).to_string()])
        .current_dir(repo_root())
        .output()
        .unwrap();
    assert!(
        !none.status.success(),
        "a batch larger than MAX_BATCH is refused"
    );
    assert!(
        String::from_utf8_lossy(&none.stderr).contains("--batch"),
        "{}",
        String::from_utf8_lossy(&none.stderr)
    );
}

/// A vehicle step that fails while it was to relay its loads (the serial
/// iteration over shm, relay on): nothing reaches the bridge, the
/// orchestrator — waiting on the bridge's reply event for the vehicle's
/// quiet reply (protocol v9) — is woken by the vehicle, reports the
/// vehicle's own error (not a bridge that never answered), keeps what was
/// computed and leaves no process or shared memory behind.
#[test]
fn a_vehicle_step_failing_while_relaying_ends_the_run_with_its_own_error() {
    let out = tmpdir("fail-relayed");
    let wrapper = vbi_tests::failing_vehicle_proc(&out, 300);
    let child = Command::new(bin("vbi"))
        .args([
            "run",
            scenario_path("quickstart.toml").to_str().unwrap(),
            "--out",
            out.join("run").to_str().unwrap(),
            "--transport",
            "shm",
            "--vehicle-proc",
            wrapper.to_str().unwrap(),
            "--reply-timeout",
            "30",
        ])
        .current_dir(repo_root())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let vbi_pid = child.id();
    let (o, took) = wait_with_deadline(child, Duration::from_secs(30));
    let err = String::from_utf8_lossy(&o.stderr);
    println!("failed relayed step: vbi exited after {took:?}");
    assert!(!o.status.success(), "vbi must fail");
    assert!(
        err.contains("step request 300 failed on purpose"),
        "the vehicle's own error must be reported:\n{err}"
    );
    assert!(
        !err.contains("did not answer"),
        "not as a slave that never answered:\n{err}"
    );
    assert!(children_of(vbi_pid).is_empty());
    let left = shm_entries_of_orchestrator(vbi_pid);
    assert!(left.is_empty(), "shared memory left behind: {left:?}");
    let hist = std::fs::read_to_string(out.join("run").join("history.csv")).unwrap();
    assert!(hist.lines().count() > 10, "the steps before are kept");
}
