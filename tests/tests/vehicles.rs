//! Vehicle library: the HS20-44 and user-defined 3-D trucks.

use vbi_tests::{deflections, run_inproc, shipped};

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
    let w = deflections;
    let peak = w(&m).iter().cloned().fold(0.0, f64::max);
    let d = vbi_tests::max_abs_diff(&w(&o), &w(&m)) / peak;
    println!("HS20-44 (11 DOFs, 6 wheels, coherent tracks): max |w − w_mono| / peak = {d:.2e}");
    assert!(d <= 1e-8, "{d:e}");
}

#[test]
fn builtin_trucks_carry_their_weight_and_report_per_tyre_forces() {
    for (model, mass, axles) in [
        ("three-axle-34t", 34_000.0, 3),
        ("two-axle-20t", 20_000.0, 2),
    ] {
        let set = format!("vehicle={{ model = \"{model}\" }}");
        let o = run_inproc(&shipped("cao-guanying-south.toml", &[&set]));
        let loads = &o.vehicle.static_axle_loads_n;
        assert_eq!(loads.len(), axles, "{model}");
        assert!(
            (loads.iter().sum::<f64>() - mass * 9.81).abs() < 1e-6 * mass,
            "{model}: {loads:?}"
        );
        // Per-tyre forces add up to the total contact force at every step.
        for (r, t) in o.history.records.iter().zip(&o.tyre_forces) {
            assert_eq!(t.len(), 2 * axles);
            let sum: f64 = t.iter().sum();
            assert!((sum - r.contact_force_n).abs() <= 1e-9 * r.contact_force_n.abs().max(1.0));
        }
        println!(
            "{model}: static axle loads {:?} kN, frequencies {:?} Hz",
            loads
                .iter()
                .map(|l| (l / 10.0).round() / 100.0)
                .collect::<Vec<_>>(),
            o.vehicle
                .frequencies_hz
                .iter()
                .map(|f| (f * 100.0).round() / 100.0)
                .collect::<Vec<_>>()
        );
    }
}

#[test]
fn half_car_is_the_two_axle_planar_truck() {
    let hc = "vehicle={ model = \"half-car\", body_mass = 15000.0, pitch_inertia = 5.0e4, front_distance = 2.0, rear_distance = 1.5, unsprung_masses = [500.0, 800.0], suspension_stiffnesses = [4.0e5, 8.0e5], suspension_dampings = [5.0e3, 8.0e3], tyre_stiffnesses = [1.5e6, 3.0e6], tyre_dampings = [1.0e3, 1.0e3] }";
    let pt = "vehicle={ model = \"planar-truck\", body_mass = 15000.0, pitch_inertia = 5.0e4, axle_positions = [2.0, -1.5], unsprung_masses = [500.0, 800.0], suspension_stiffnesses = [4.0e5, 8.0e5], suspension_dampings = [5.0e3, 8.0e3], tyre_stiffnesses = [1.5e6, 3.0e6], tyre_dampings = [1.0e3, 1.0e3] }";
    let a = run_inproc(&shipped("quickstart-rough.toml", &[hc]));
    let b = run_inproc(&shipped("quickstart-rough.toml", &[pt]));
    assert_eq!(a.vehicle.dof_names.len(), 4);
    assert_eq!(a.history.records, b.history.records);
}

#[test]
fn five_axle_40t_tractor_semitrailer_carries_its_weight_and_converges_to_monolithic() {
    // The preset added in vehicle-proc alone (its scenario and this test aside).
    let s = shipped("five-axle-40t-50m.toml", &["coupling.tolerance=1e-12"]);
    let v = &s.vehicle;
    assert_eq!(v.model, "five-axle-40t");
    assert_eq!(v.static_axle_loads_n.len(), 5);
    assert_eq!(v.contacts.len(), 10, "two wheels per axle");
    assert!((v.total_mass_kg - 40_000.0).abs() < 1e-6);
    let total: f64 = v.static_axle_loads_n.iter().sum();
    assert!(
        (total - 40_000.0 * 9.81).abs() < 1e-6 * total,
        "axle loads carry the weight: {total}"
    );
    // Steer and drive axles as documented; the tridem carries 210 kN.
    let l = &v.static_axle_loads_n;
    assert!(
        (l[0] - 65.5e3).abs() < 0.5e3 && (l[1] - 116.3e3).abs() < 0.5e3,
        "{l:?}"
    );
    assert!((l[2] + l[3] + l[4] - 210.6e3).abs() < 1.0e3, "{l:?}");
    assert!((v.wheelbase_m - 12.11).abs() < 1e-9, "{}", v.wheelbase_m);
    // Body modes in the usual 1–3 Hz band, wheel hop near 10 Hz.
    let f = &v.frequencies_hz;
    assert!(f[0] > 1.0 && f[4] < 3.0, "{f:?}");
    assert!(f[5] > 8.0 && f[f.len() - 1] < 14.0, "{f:?}");
    // A linear vehicle in the coupled run: partitioned = monolithic.
    let o = run_inproc(&s);
    let m = orchestrator::monolithic::run_monolithic(&s).unwrap();
    let w = deflections;
    let peak = w(&m).iter().cloned().fold(0.0, f64::max);
    let d = vbi_tests::max_abs_diff(&w(&o), &w(&m)) / peak;
    println!(
        "five-axle 40 t: axle loads {l:?} N, f {:?} Hz, |w − w_mono| / peak = {d:.2e}",
        &f[..6]
    );
    assert!(d <= 1e-8, "{d:e}");
}

/// A sweep's plan keeps no per-tyre logs (`RunPlan::tyre_logs` off): the
/// records, the airborne counts and the smallest contact force are those of
/// the run that keeps them, bit for bit, and the logs are empty.
#[test]
fn a_run_without_tyre_logs_differs_only_by_them() {
    use orchestrator::run::{run_planned, RunPlan};
    use orchestrator::transport::{ShmOptions, TransportKind};
    let s = shipped("hs20-44-user.toml", &["road.class=\"average\""]);
    let with = run_inproc(&s);
    let plan = RunPlan {
        tyre_logs: false,
        ..RunPlan::new(&s)
    };
    let without = run_planned(&s, &plan, TransportKind::Inproc, &ShmOptions::default()).unwrap();
    assert!(without.failure.is_none());
    assert_eq!(with.tyre_forces.len(), with.history.records.len());
    assert_eq!(with.tyre_horizontal.len(), with.history.records.len());
    assert!(without.tyre_forces.is_empty() && without.tyre_horizontal.is_empty());
    assert_eq!(with.history.records, without.history.records);
    assert_eq!(with.airborne_steps, without.airborne_steps);
    assert_eq!(
        with.min_contact_force_n.to_bits(),
        without.min_contact_force_n.to_bits()
    );
}
