//! Shared helpers for vbi's cross-crate and end-to-end tests.
//!
//! The tests themselves live in `tests/tests/*.rs`; each asserts a physical or
//! contractual truth (closed forms, convergence, agreement of two paths).

use std::path::{Path, PathBuf};

use orchestrator::run::{self, RunOutcome};
use orchestrator::scenario::Scenario;
use orchestrator::transport::{ShmOptions, TransportKind};

/// Repository root.
#[must_use]
pub fn repo_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("tests/ has a parent")
        .to_owned()
}

/// A shipped scenario file.
#[must_use]
pub fn scenario_path(name: &str) -> PathBuf {
    repo_root().join("scenarios").join(name)
}

/// Parses scenario text with overrides; panics with the error message.
#[must_use]
pub fn scenario(text: &str, overrides: &[&str]) -> Scenario {
    let o: Vec<String> = overrides.iter().map(|s| (*s).to_owned()).collect();
    Scenario::from_toml(text, Path::new("<test>"), &o).unwrap_or_else(|e| panic!("{e}"))
}

/// Loads a shipped scenario with overrides.
#[must_use]
pub fn shipped(name: &str, overrides: &[&str]) -> Scenario {
    let o: Vec<String> = overrides.iter().map(|s| (*s).to_owned()).collect();
    Scenario::load(&scenario_path(name), &o).unwrap_or_else(|e| panic!("{e}"))
}

/// Runs a scenario in-process; panics if the run fails.
#[must_use]
pub fn run_inproc(s: &Scenario) -> RunOutcome {
    let out = run::run(s, TransportKind::Inproc, &ShmOptions::default())
        .unwrap_or_else(|e| panic!("{e}"));
    if let Some(f) = &out.failure {
        panic!("run failed: {f}");
    }
    out
}

/// Deflection at the response point over a run, m.
#[must_use]
pub fn deflections(o: &RunOutcome) -> Vec<f64> {
    o.history.records.iter().map(|r| r.deflection_m).collect()
}

/// Largest downward deflection at the response point, m.
#[must_use]
pub fn peak_deflection(o: &RunOutcome) -> f64 {
    o.history
        .records
        .iter()
        .map(|r| r.deflection_m)
        .fold(f64::MIN, f64::max)
}

/// Largest `|a − b|` over two equally long series.
#[must_use]
pub fn max_abs_diff(a: &[f64], b: &[f64]) -> f64 {
    assert_eq!(a.len(), b.len(), "series lengths differ");
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}

/// Path of a workspace binary (`vbi`, `vehicle-proc`, `bridge-proc`) next to
/// the test executable's target directory. Cargo builds them before running
/// tests because each owning package has integration tests.
#[must_use]
pub fn bin(name: &str) -> PathBuf {
    let exe = std::env::current_exe().expect("test executable path");
    // target/<profile>/deps/<test> → target/<profile>/<name>
    let dir = exe
        .parent()
        .and_then(Path::parent)
        .expect("target/<profile>");
    let p = dir.join(name);
    assert!(
        p.exists(),
        "{} not built; run `cargo build --workspace --bins` (or `cargo test --workspace`)",
        p.display()
    );
    p
}

/// Child processes of `pid`: `(pid, command name)`, from `/proc/*/stat`.
#[must_use]
pub fn children_of(pid: u32) -> Vec<(u32, String)> {
    let mut out = Vec::new();
    let Ok(dir) = std::fs::read_dir("/proc") else {
        return out;
    };
    for e in dir.flatten() {
        let Ok(p) = e.file_name().to_string_lossy().parse::<u32>() else {
            continue;
        };
        let Ok(stat) = std::fs::read_to_string(format!("/proc/{p}/stat")) else {
            continue;
        };
        // pid (comm) state ppid ...
        let (Some(open), Some(close)) = (stat.find('('), stat.rfind(')')) else {
            continue;
        };
        let comm = stat[open + 1..close].to_owned();
        let rest: Vec<&str> = stat[close + 1..].split_whitespace().collect();
        if rest.get(1).and_then(|s| s.parse::<u32>().ok()) == Some(pid)
            && rest.first() != Some(&"Z")
        {
            out.push((p, comm));
        }
    }
    out
}

/// Whether a process exists and is not a zombie.
#[must_use]
pub fn process_alive(pid: u32) -> bool {
    std::fs::read_to_string(format!("/proc/{pid}/stat"))
        .map(|s| {
            s.rfind(')')
                .and_then(|c| s[c + 1..].split_whitespace().next().map(|st| st != "Z"))
                .unwrap_or(false)
        })
        .unwrap_or(false)
}

/// `/dev/shm` entries of runs started by orchestrator process `pid`.
#[must_use]
pub fn shm_entries_of_orchestrator(pid: u32) -> Vec<String> {
    let prefix = format!("vbi{pid}x");
    std::fs::read_dir("/dev/shm")
        .map(|d| {
            d.flatten()
                .map(|e| e.file_name().to_string_lossy().into_owned())
                .filter(|n| n.starts_with(&prefix))
                .collect()
        })
        .unwrap_or_default()
}

/// A fresh (removed if present) directory `<tmp>/vbi-<prefix>-<name>-<pid>`.
#[must_use]
pub fn fresh_dir(prefix: &str, name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("vbi-{prefix}-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

/// Runs `vbi ARGS` in the repository root; panics with its stderr unless it
/// succeeds; its stdout.
pub fn vbi_ok(args: &[&str]) -> String {
    let o = std::process::Command::new(bin("vbi"))
        .args(args)
        .current_dir(repo_root())
        .output()
        .expect("vbi starts");
    assert!(
        o.status.success(),
        "vbi {args:?}: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    String::from_utf8(o.stdout).expect("UTF-8 output")
}

/// A `vehicle-proc` wrapper in `dir` whose `n`th `Step` request fails with
/// `Discard` (`--fail-step`, testing only): its path, for `--vehicle-proc`
/// or `$VBI_VEHICLE_PROC`.
#[must_use]
pub fn failing_vehicle_proc(dir: &Path, n: u64) -> PathBuf {
    use std::os::unix::fs::PermissionsExt;
    std::fs::create_dir_all(dir).expect("a directory for the wrapper");
    let wrapper = dir.join("vehicle-proc-failing");
    std::fs::write(
        &wrapper,
        format!(
            "#!/bin/sh\nexec '{}' \"$@\" --fail-step {n}\n",
            bin("vehicle-proc").display()
        ),
    )
    .expect("the wrapper is written");
    std::fs::set_permissions(&wrapper, std::fs::Permissions::from_mode(0o755))
        .expect("the wrapper is executable");
    wrapper
}

/// The rows of a sweep's results.csv without the wall-time column (the one
/// field that differs between equal runs), sorted.
#[must_use]
pub fn results_rows(dir: &Path) -> Vec<String> {
    let text = std::fs::read_to_string(dir.join("results.csv")).expect("results.csv");
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().expect("a header").split(',').collect();
    let wall = header
        .iter()
        .position(|h| *h == "wall_time_s")
        .expect("a wall_time_s column");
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

/// A contact of [`static_response`]: station, lateral offset (m), patch
/// cell (m, along and across; `[0, 0]` a point) and forces (down, lateral
/// + left, longitudinal + forward), N.
pub type StaticContact = (f64, f64, [f64; 2], [f64; 3]);

/// The response of a bridge configured `quasi_static` to `contacts`, through
/// the slave lifecycle (initialise with the loads, one step, outputs,
/// terminate).
pub fn static_response(
    b: &mut bridge_proc::Bridge,
    contacts: &[StaticContact],
) -> interfaces::DeckResponse {
    use interfaces::{CoSimSlave, ContactLoads, DeckResponse, Ticks};
    let mut l = ContactLoads {
        count: contacts.len() as u32,
        ..ContactLoads::default()
    };
    for (i, &(s, y, cell, [down, lateral, longitudinal])) in contacts.iter().enumerate() {
        l.points[i].x_m = s;
        l.points[i].y_m = y;
        l.points[i].cell_m = cell;
        l.force_down_n[i] = down;
        l.force_lateral_n[i] = lateral;
        l.force_longitudinal_n[i] = longitudinal;
    }
    let _ = b.enter_initialization_mode(Ticks::ZERO).unwrap();
    b.set_inputs(&l).unwrap();
    let _ = b.exit_initialization_mode().unwrap();
    let _ = b
        .do_step(Ticks::ZERO, Ticks::from_seconds(0.01).unwrap())
        .unwrap();
    let mut out = DeckResponse::default();
    b.get_outputs(&mut out).unwrap();
    let _ = b.terminate();
    out
}
