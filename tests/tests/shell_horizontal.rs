//! Horizontal wheel forces on a shell deck (`[bridge.shell]
//! horizontal_wheel_forces`, `scenarios/box-girder-shell-40m.toml`): a
//! tyre's lateral and longitudinal forces act on the deck slab's **top
//! face**, `t/2` above the mid-surface the element DOFs live on, and the deck
//! answers the top face's lateral motion with the same weights.
//!
//! Two exact truths of the static solution, whatever the mesh:
//! - global equilibrium: a longitudinal force `F` at the top face, resisted
//!   by the longitudinal bearing at height `z_b`, is a pitching moment
//!   `F (z_top − z_b)` that only the vertical bearings can balance, so the
//!   support reactions are `±F (z_top − z_b)/L` (the `t/2` lever of the top
//!   face is 5 % of it here: leaving it out fails by far);
//! - reciprocity (Maxwell–Betti across components): the lateral deflection
//!   at contact B under a vertical wheel load at A equals the downward
//!   deflection at A under the same lateral load at B — the loads and the
//!   answers use the same weights and signs (no spurious work at the
//!   contacts), with the loads spread over their patch cells.

use bridge_proc::Bridge;
use interfaces::CoSimSlave;
use orchestrator::run::RunPlan;
use vbi_tests::{shipped, static_response as statics};

fn static_box_girder(horizontal: Option<bool>) -> impl Fn() -> Bridge {
    let set = horizontal.map(|h| format!("bridge.shell.horizontal_wheel_forces={h}"));
    let s = shipped(
        "box-girder-shell-40m.toml",
        &set.iter().map(String::as_str).collect::<Vec<_>>(),
    );
    let mut cfg = RunPlan::new(&s).bridge;
    cfg.quasi_static = true;
    move || Bridge::new(&cfg).unwrap()
}

#[test]
fn a_longitudinal_wheel_force_on_the_top_face_pitches_the_girder_onto_its_bearings() {
    let bridge = static_box_girder(Some(true));
    let probe = bridge();
    let Bridge::Shell(b) = &probe else {
        panic!("a shell deck")
    };
    assert!(b.info().contact_interface.longitudinal_force);
    let deck = b.deck();
    let m = &deck.model;
    // The longitudinal bearing: the one node whose DOF 0 is restrained.
    let fixed: Vec<usize> = (0..m.nodes.len())
        .filter(|&n| m.dof(n, 0) == bridge_proc::shell::model::FIXED)
        .collect();
    assert_eq!(fixed.len(), 1, "one longitudinal bearing: {fixed:?}");
    let z_b = m.nodes[fixed[0]].z;
    let z_top = m.nodes[deck.deck.nodes[0]].z + 0.5 * deck.deck.thickness_m;
    let (x0, x1) = (deck.supports_m[0], deck.supports_m[1]);
    let lever = z_top - z_b;
    assert!(lever > 1.0, "top face {z_top} m, bearing {z_b} m");
    let f = 1.0e5;
    // Off the centreline, between nodes, over a patch cell.
    let out = statics(&mut bridge(), &[(13.3, 0.95, [0.1, 0.1], [0.0, 0.0, f])]);
    assert_eq!(out.reaction_count, 2);
    let (r0, r1) = (out.reaction_n[0], out.reaction_n[1]);
    let expected = f * lever / (x1 - x0);
    eprintln!(
        "F = {f} N at the top face, lever {lever:.4} m (t/2 = {:.3} m): reactions {r0:.3} / {r1:.3} N, expected ∓{expected:.3} N",
        0.5 * deck.deck.thickness_m
    );
    assert!((r0 + r1).abs() < 1e-6 * expected, "Σ R = {}", r0 + r1);
    assert!(
        (r1 - expected).abs() < 1e-6 * expected,
        "far reaction {r1} N vs F (z_top − z_b)/L = {expected} N"
    );
}

#[test]
fn vertical_and_lateral_wheel_loads_are_reciprocal() {
    let bridge = static_box_girder(Some(true));
    let (a, b) = ((15.2, 0.9), (24.7, -1.3));
    let cell = [0.067, 0.1];
    let f = 1.0e5;
    let vertical_at_a = statics(
        &mut bridge(),
        &[
            (a.0, a.1, cell, [f, 0.0, 0.0]),
            (b.0, b.1, cell, [0.0, 0.0, 0.0]),
        ],
    );
    let lateral_at_b = statics(
        &mut bridge(),
        &[
            (a.0, a.1, cell, [0.0, 0.0, 0.0]),
            (b.0, b.1, cell, [0.0, f, 0.0]),
        ],
    );
    let u_b = vertical_at_a.lateral_deflection_m[1];
    let w_a = lateral_at_b.deflection_m[0];
    let scale = vertical_at_a.deflection_m[0].abs();
    eprintln!(
        "lateral at B under vertical at A {u_b:.6e} m; downward at A under lateral at B {w_a:.6e} m; vertical at A {scale:.3e} m"
    );
    assert!(u_b.abs() > 1e-4 * scale, "the box couples them: {u_b}");
    assert!(
        (u_b - w_a).abs() < 1e-9 * scale,
        "Maxwell–Betti: {u_b} vs {w_a}"
    );
}

#[test]
fn without_horizontal_wheel_forces_the_deck_takes_vertical_loads_only() {
    // Off by default on a straight deck, on on a curved one.
    for (file, on) in [
        ("box-girder-shell-40m.toml", false),
        ("box-girder-shell-curved-40m.toml", true),
    ] {
        let plan = RunPlan::new(&shipped(file, &[]));
        let d = bridge_proc::describe(&plan.bridge).unwrap();
        assert_eq!(d.contact_interface.lateral_force, on, "{file}");
    }
    let bridge = static_box_girder(None);
    let probe = bridge();
    let Bridge::Shell(b) = &probe else {
        panic!("a shell deck")
    };
    let ci = b.info().contact_interface;
    assert!(!ci.lateral_force && !ci.longitudinal_force && !ci.lateral_motion);
    let out = statics(
        &mut bridge(),
        &[(13.3, 0.95, [0.1, 0.1], [0.0, 1.0e5, 1.0e5])],
    );
    assert_eq!(out.reaction_n[0], 0.0);
    assert_eq!(out.reaction_n[1], 0.0);
    assert_eq!(out.deflection_m[0], 0.0);
    assert_eq!(out.lateral_deflection_m[0], 0.0);
}
