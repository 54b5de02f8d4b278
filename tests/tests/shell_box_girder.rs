//! The shipped 40 m box girder in shell elements, end to end through `vbi
//! run`: local (L1–L6) and global (G1) impact factors in summary.json and
//! point columns in history.csv, the same over shared memory (separate
//! processes) as in-process, bit for bit; and the modal solution (every mode
//! below 80 Hz plus the static correction) against direct Newmark on the
//! sparse system, within 1 % on every point's dynamic peak — undamped, so
//! that the two damping models (modal ζ on every mode, Rayleigh ζ on the
//! first two) do not enter. The same girder curved in plan
//! (`box-girder-shell-curved-40m.toml`, R = 150 m) with the truck steering
//! round it: its tyres' horizontal forces on the deck slab's top face bend
//! the box outward (the lateral deflection at mid-span is negative, to the
//! right of a left turn), modal against direct within 1 % there too.

use std::path::Path;
use std::process::Command;

use vbi_tests::{bin, repo_root};

const SCENARIO: &str = "scenarios/box-girder-shell-40m.toml";
const CURVED: &str = "scenarios/box-girder-shell-curved-40m.toml";
const POINTS: [(&str, &str); 8] = [
    ("L1", "strain_transverse"),
    ("L2", "strain_transverse"),
    ("L3", "strain_transverse"),
    ("L4", "strain_transverse"),
    ("L5", "strain_transverse"),
    ("L6", "strain_transverse"),
    ("G1", "strain_longitudinal"),
    ("G1", "deflection"),
];

fn run(scenario: &str, out: &Path, transport: &str, set: &[&str]) -> serde_json::Value {
    let mut c = Command::new(bin("vbi"));
    c.current_dir(repo_root())
        .args(["run", scenario, "--transport", transport, "--out"])
        .arg(out);
    for s in set {
        c.args(["--set", s]);
    }
    let o = c.output().unwrap();
    assert!(
        o.status.success(),
        "{transport} {set:?}: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap()
}

fn point<'a>(s: &'a serde_json::Value, name: &str, quantity: &str) -> &'a serde_json::Value {
    s["points"]
        .as_array()
        .expect("points in summary.json")
        .iter()
        .find(|p| p["name"] == name && p["quantity"] == quantity)
        .unwrap_or_else(|| panic!("no point {name} {quantity}"))
}

fn num(v: &serde_json::Value, k: &str) -> f64 {
    v[k].as_f64().unwrap_or_else(|| panic!("{k} in {v}"))
}

#[test]
fn box_girder_local_and_global_impact_factors_modal_direct_and_transports() {
    check(SCENARIO, "straight", &POINTS);
}

#[test]
fn curved_box_girder_bends_outward_under_the_steering_truck_modal_direct_and_transports() {
    let mut points = POINTS.to_vec();
    points.push(("G2", "lateral_deflection"));
    check(CURVED, "curved", &points);
}

/// Runs `scenario` modal (inproc, shm), and undamped modal and direct:
/// every point's peak modal vs direct ≤ 1 %, downward / tension peaks
/// positive and lateral ones outward (negative), every point a history.csv
/// column, shm = inproc bit for bit.
fn check(scenario: &str, tag: &str, points: &[(&str, &str)]) {
    let dir = std::env::temp_dir().join(format!("vbi-shell-box-{tag}-{}", std::process::id()));
    let run =
        |out: &str, transport: &str, set: &[&str]| run(scenario, &dir.join(out), transport, set);
    let modal = run("modal", "inproc", &[]);
    let shm = run("shm", "shm", &[]);
    let undamped = "bridge.damping_ratio=0";
    let modal_undamped = run("modal-undamped", "inproc", &[undamped]);
    let direct = run(
        "direct-undamped",
        "inproc",
        &[undamped, "bridge.solver=direct"],
    );
    assert_eq!(modal["bridge"]["model"], "box-girder-shell");
    let history = std::fs::read_to_string(dir.join("modal/history.csv")).unwrap();
    let header: Vec<&str> = history.lines().next().unwrap().split(',').collect();
    eprintln!("undamped: point  quantity  IM (modal)  IM (direct)  peak modal/direct − 1  kept-mode static share");
    for &(name, quantity) in points {
        let (m, d) = (
            point(&modal_undamped, name, quantity),
            point(&direct, name, quantity),
        );
        let (pm, pd) = (num(m, "max_dynamic"), num(d, "max_dynamic"));
        let (im, id) = (num(m, "impact_factor"), num(d, "impact_factor"));
        eprintln!(
            "{name:<6} {quantity:<20} {im:>10.4} {id:>12.4} {:>22.2e} {:>10.3}",
            pm / pd - 1.0,
            num(m, "static_fraction_of_kept_modes")
        );
        if quantity.starts_with("lateral") {
            // Outward on the left turn: to the right, negative.
            assert!(pm < 0.0 && pd < 0.0, "{name} {quantity}: {pm} {pd}");
        } else {
            // Tension / downward responses: positive peaks.
            assert!(pm > 0.0 && pd > 0.0, "{name} {quantity}: {pm} {pd}");
        }
        assert!(
            (pm / pd - 1.0).abs() <= 0.01,
            "{name} {quantity}: modal {pm} vs direct {pd}"
        );
        let shipped = num(point(&modal, name, quantity), "impact_factor");
        assert!(
            shipped.is_finite() && shipped > -1.0,
            "{name} {quantity}: IM {shipped}"
        );
        // Every point is a history.csv column.
        assert!(
            header
                .iter()
                .any(|h| h.starts_with(name) && h.contains(quantity)),
            "no history.csv column for {name} {quantity} in {header:?}"
        );
    }
    // The separate processes over shared memory: the same numbers, bit for bit.
    let strip = |mut v: serde_json::Value| {
        v.as_object_mut().unwrap().remove("wall_time_s");
        v.as_object_mut().unwrap().remove("transport");
        v
    };
    assert_eq!(strip(modal.clone())["points"], strip(shm.clone())["points"]);
    assert_eq!(
        std::fs::read_to_string(dir.join("modal/history.csv")).unwrap(),
        std::fs::read_to_string(dir.join("shm/history.csv")).unwrap()
    );
}
