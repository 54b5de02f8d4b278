//! Shell decks with `wheel_load = "patch-pressure"`
//! (`scenarios/tbeam-shell-25m.toml`): a contact point's force spread
//! uniformly over the patch cell it stands for, the deck answering the
//! cell's mean deflection.

use bridge_proc::Bridge;
use interfaces::DeckResponse;
use orchestrator::run::RunPlan;
use vbi_tests::shipped;

/// The static response to vertical contacts `(s, y, cell, F)`.
fn statics(b: &mut Bridge, contacts: &[(f64, f64, [f64; 2], f64)]) -> DeckResponse {
    let c: Vec<vbi_tests::StaticContact> = contacts
        .iter()
        .map(|&(s, y, cell, f)| (s, y, cell, [f, 0.0, 0.0]))
        .collect();
    vbi_tests::static_response(b, &c)
}

#[test]
fn a_pressure_over_one_element_is_a_quarter_of_the_force_at_each_corner() {
    // A uniform pressure over exactly one bilinear element has the consistent
    // nodal loads F/4 at its corners (3 × 3 Gauss points integrate the
    // bilinear shape functions exactly), and the cell's mean deflection is
    // the mean of the corner deflections. So one contact carrying F over the
    // element's cell must load the deck as four point loads F/4 at the
    // corners: the same girder deflections, and the mean of the four corner
    // deflections.
    let s = shipped(
        "tbeam-shell-25m.toml",
        &["bridge.shell.wheel_load=\"patch-pressure\""],
    );
    let mut cfg = RunPlan::new(&s).bridge;
    cfg.quasi_static = true;
    let bridge = || Bridge::new(&cfg).unwrap();
    let (stations, lines) = match &bridge() {
        Bridge::Shell(b) => (b.deck().stations_m.clone(), b.deck().deck.lines_m.clone()),
        _ => panic!("a shell deck"),
    };
    // The element left of mid-span, in the bay right of the reference line.
    let k = stations.partition_point(|&x| x < 12.5) - 1;
    let j = lines.partition_point(|&y| y < 0.9) - 1;
    let (s0, s1, y0, y1) = (stations[k], stations[k + 1], lines[j], lines[j + 1]);
    assert!(s1 - s0 > 0.2 && y1 - y0 > 0.2, "{s0} {s1} {y0} {y1}");
    let f = 5.0e4;
    let cell = [s1 - s0, y1 - y0];
    let pressure = statics(
        &mut bridge(),
        &[(0.5 * (s0 + s1), 0.5 * (y0 + y1), cell, f)],
    );
    let corners = [(s0, y0), (s1, y0), (s0, y1), (s1, y1)];
    let points = statics(
        &mut bridge(),
        &corners.map(|(s, y)| (s, y, [0.0, 0.0], f / 4.0)),
    );
    let peak = (0..points.monitor_count as usize)
        .map(|g| points.monitor_deflection_m[g].abs())
        .fold(0.0, f64::max);
    assert!(peak > 1e-5, "girder deflection {peak} m");
    for g in 0..points.monitor_count as usize {
        let (a, b) = (
            pressure.monitor_deflection_m[g],
            points.monitor_deflection_m[g],
        );
        assert!((a - b).abs() < 1e-9 * peak, "girder {g}: {a} vs {b}");
    }
    let mean = points.deflection_m[..4].iter().sum::<f64>() / 4.0;
    assert!(
        (pressure.deflection_m[0] - mean).abs() < 1e-9 * mean.abs(),
        "cell mean {} vs corners' mean {mean}",
        pressure.deflection_m[0]
    );
}
