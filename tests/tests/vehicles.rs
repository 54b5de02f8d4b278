//! Vehicle library: the HS20-44 and user-defined 3-D trucks.

use vbi_tests::{run_inproc, shipped};

#[test]
fn user_defined_truck_equals_the_builtin_hs20_44() {
    let user = run_inproc(&shipped("hs20-44-user.toml", &[]));
    let builtin = run_inproc(&shipped(
        "hs20-44-user.toml",
        &["vehicle={ model = \"hs20-44\" }"],
    ));
    assert_eq!(user.vehicle.dof_names.len(), 11);
    assert_eq!(
        user.history.records, builtin.history.records,
        "histories must be identical"
    );
    let loads: Vec<f64> = user.vehicle.static_axle_loads_n.clone();
    println!(
        "HS20-44 static axle loads {:?} N; frequencies {:?} Hz",
        loads, user.vehicle.frequencies_hz
    );
    for (l, want) in loads.iter().zip([35.6e3, 142.3e3, 142.3e3]) {
        assert!((l - want).abs() / want < 0.005, "{l} vs {want}");
    }
}

#[test]
fn coherent_tracks_make_the_truck_roll() {
    let o = run_inproc(&shipped("hs20-44-user.toml", &["road.class=\"average\""]));
    // Left and right wheels see different profiles: their loads differ.
    let f = o.airborne_fraction();
    assert_eq!(f.len(), 6);
    let same = shipped(
        "hs20-44-user.toml",
        &["road.class=\"average\"", "road.tracks=\"identical\""],
    );
    let s = run_inproc(&same);
    assert!(
        o.history.records != s.history.records,
        "two-track roughness must change the response"
    );
}

#[test]
fn hs20_44_partitioned_converges_to_monolithic() {
    let s = shipped("hs20-44-user.toml", &["coupling.tolerance=1e-12"]);
    let o = run_inproc(&s);
    let m = orchestrator::monolithic::run_monolithic(&s).unwrap();
    let w = |o: &orchestrator::run::RunOutcome| {
        o.history
            .records
            .iter()
            .map(|r| r.deflection_m)
            .collect::<Vec<_>>()
    };
    let peak = w(&m).iter().cloned().fold(0.0, f64::max);
    let d = vbi_tests::max_abs_diff(&w(&o), &w(&m)) / peak;
    println!("HS20-44 (11 DOFs, 6 wheels, coherent tracks): max |w − w_mono| / peak = {d:.2e}");
    assert!(d <= 1e-8, "{d:e}");
}
