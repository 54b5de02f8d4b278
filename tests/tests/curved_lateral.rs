//! Issue 17, phase 2: a steering truck on the curved grillage
//! (`scenarios/curved-composite-3x35m.toml`, R = 180 m). The path comes from
//! the deck's plan geometry, the tyres' lateral forces reach the deck at deck
//! level and the deck answers its lateral motion; the static reference is
//! the crawl pass on the same path (no centripetal part). The bridge's
//! closed forms for horizontal wheel forces are in
//! `bridge-proc/tests/frame3d.rs`.

use orchestrator::run::RunOutcome;
use orchestrator::scenario::Scenario;
use vbi_tests::{run_inproc, scenario_path, shipped};

const SCENARIO: &str = "curved-composite-3x35m.toml";

/// The records during which the whole truck is on the deck, 10 m clear of
/// either end (past the entry transient of the approach).
fn on_deck(o: &RunOutcome, s: &Scenario) -> Vec<usize> {
    let (length, base) = (o.bridge.length_m, s.vehicle_length_m());
    o.history
        .records
        .iter()
        .enumerate()
        .filter(|(_, r)| r.vehicle_x - base > 10.0 && r.vehicle_x < length - 10.0)
        .map(|(i, _)| i)
        .collect()
}

#[test]
fn the_tyres_hold_the_truck_on_the_curve_and_push_the_deck_outwards() {
    let s = shipped(SCENARIO, &[]);
    let o = run_inproc(&s);
    assert!(o.bridge.contact_interface.lateral_force && o.bridge.contact_interface.lateral_motion);
    assert!(o.vehicle.contact_interface.lateral_force);
    // The lane at −1.75 m of a deck with R = 180 m (centre on the left).
    let (v, r_lane) = (s.run.speed_mps(), 180.0 + 1.75);
    let m = o.vehicle.total_mass_kg;
    let centripetal = m * v * v / r_lane;
    let idx = on_deck(&o, &s);
    assert!(idx.len() > 1000, "{} records on the deck", idx.len());
    // Σ F_y on the deck = −m v²/R on average (the tyres supply the truck's
    // centripetal force; the deck takes its reaction outwards, to the right).
    let mean: f64 = idx
        .iter()
        .map(|&i| o.tyre_horizontal[i].lateral_n.iter().sum::<f64>())
        .sum::<f64>()
        / idx.len() as f64;
    assert!(
        (mean + centripetal).abs() < 0.01 * centripetal,
        "mean Σ F_y on the deck {mean:.1} N vs −m v²/R = {:.1} N",
        -centripetal
    );
    // Every tyre turns the truck left by slipping: its slip angle and the
    // force it puts on the deck are both negative (outwards) on average —
    // a Fiala tyre's F_y on the vehicle is −C tan α.
    let tyres = o.tyre_horizontal[idx[0]].slip_angle_rad.len();
    for t in 0..tyres {
        let mean = |f: &dyn Fn(&orchestrator::run::TyreHorizontal) -> f64| {
            idx.iter().map(|&i| f(&o.tyre_horizontal[i])).sum::<f64>() / idx.len() as f64
        };
        let (alpha, fy) = (mean(&|h| h.slip_angle_rad[t]), mean(&|h| h.lateral_n[t]));
        assert!(
            alpha < 0.0 && fy < 0.0,
            "tyre {t}: α {alpha} rad, F_y on the deck {fy} N"
        );
    }
    // The truck's lateral acceleration is v²/R (its own measurement).
    let ay: f64 = idx
        .iter()
        .map(|&i| o.history.records[i].body_lateral_acceleration_mps2)
        .sum::<f64>()
        / idx.len() as f64;
    assert!(
        (ay - v * v / r_lane).abs() < 0.01 * v * v / r_lane,
        "a_y {ay} vs v²/R {}",
        v * v / r_lane
    );
    // The outer girder moves outwards (right, negative) under the truck,
    // far beyond what the crawl pass's vertical loads alone give it.
    let k = o
        .bridge
        .points
        .iter()
        .position(|p| p.name == "outer_lateral")
        .expect("point outer_lateral");
    let lateral: Vec<f64> = o
        .history
        .records
        .iter()
        .map(|r| r.monitors.point_value[k])
        .collect();
    let outward = lateral.iter().copied().fold(0.0f64, f64::min);
    let inward = lateral.iter().copied().fold(0.0f64, f64::max);
    assert!(
        outward < -3.0 * inward && outward < -1e-5,
        "outer girder lateral deflection −{} … +{inward} m",
        -outward
    );
}

#[test]
fn the_deck_answers_the_same_lateral_motion_modal_and_sparse_direct() {
    // Two bridge integrators of the same grillage (30 modes + static
    // correction vs the sparse direct Newmark, Rayleigh damping through ω1, ω2):
    // the outer girder's outward peak and the tyres' lateral forces agree.
    let peak = |solver: &str| {
        let s = shipped(SCENARIO, &[&format!("bridge.solver=\"{solver}\"")]);
        let o = run_inproc(&s);
        let k = o
            .bridge
            .points
            .iter()
            .position(|p| p.name == "outer_lateral")
            .unwrap();
        let lat = o
            .history
            .records
            .iter()
            .map(|r| r.monitors.point_value[k])
            .fold(0.0f64, f64::min);
        let fy = on_deck(&o, &s)
            .iter()
            .map(|&i| o.tyre_horizontal[i].lateral_n.iter().sum::<f64>())
            .fold(0.0f64, f64::min);
        (lat, fy)
    };
    let (modal, direct) = (peak("modal"), peak("direct"));
    assert!(
        (modal.0 - direct.0).abs() < 0.01 * direct.0.abs(),
        "outward peak modal {} vs direct {} m",
        modal.0,
        direct.0
    );
    assert!(
        (modal.1 - direct.1).abs() < 0.01 * direct.1.abs(),
        "Σ F_y peak modal {} vs direct {} N",
        modal.1,
        direct.1
    );
}

#[test]
fn the_lateral_rates_are_the_integrators_own() {
    // The sparse direct bridge steps by Newmark's average acceleration, so
    // its reported lateral deflection, velocity and acceleration satisfy
    // u₊ − u = Δt (v + v₊)/2 and v₊ − v = Δt (a + a₊)/2 at every step: the
    // points report the integrator's own rates, not finite differences.
    let s = shipped(SCENARIO, &["bridge.solver=\"direct\""]);
    let o = run_inproc(&s);
    let dt = s.run.time_step;
    let col = |name: &str| {
        let k = o.bridge.points.iter().position(|p| p.name == name).unwrap();
        o.history
            .records
            .iter()
            .map(|r| r.monitors.point_value[k])
            .collect::<Vec<f64>>()
    };
    let (u, a) = (col("outer_lateral"), col("outer_lateral_acc"));
    let peak = |x: &[f64]| x.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    assert!(peak(&a) > 0.0 && peak(&u) > 0.0);
    // v from the acceleration history (v₀ = 0 at rest), then u from v.
    let mut v = vec![0.0; a.len()];
    for n in 1..a.len() {
        v[n] = v[n - 1] + 0.5 * dt * (a[n - 1] + a[n]);
    }
    let mut worst = 0.0f64;
    for n in 1..u.len() {
        let du = 0.5 * dt * (v[n - 1] + v[n]);
        worst = worst.max((u[n] - u[n - 1] - du).abs());
    }
    assert!(
        worst < 1e-6 * peak(&u),
        "Newmark relation off by {worst:e} m (peak {:e} m)",
        peak(&u)
    );
}

#[test]
fn lateral_coupling_over_shared_memory_is_bit_identical_to_in_process() {
    let dir = vbi_tests::fresh_dir("curved-lateral", "transports");
    let run = |transport: &str| {
        let out = dir.join(transport);
        vbi_tests::vbi_ok(&[
            "run",
            scenario_path(SCENARIO).to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--transport",
            transport,
        ]);
        let mut s: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap())
                .unwrap();
        for k in ["wall_time_s", "transport"] {
            s.as_object_mut().unwrap().remove(k);
        }
        (s, std::fs::read_to_string(out.join("history.csv")).unwrap())
    };
    let (a, b) = (run("inproc"), run("shm"));
    let header = a.1.lines().next().unwrap();
    for col in [
        "tyre1_lateral_force_N",
        "tyre1_longitudinal_force_N",
        "tyre1_slip_angle_rad",
        "body_lateral_acceleration_mps2",
        "outer_lateral_acc_lateral_acceleration_mps2",
    ] {
        assert!(header.split(',').any(|h| h == col), "{col} not in {header}");
    }
    assert_eq!(a.0, b.0, "summary");
    assert_eq!(a.1, b.1, "history.csv");
}

#[test]
fn a_curve_the_truck_cannot_follow_is_refused_at_load_with_the_numbers() {
    // HS20-44 on μ = 0.8: its trailer axle slides beyond 3.6 m/s² of steady
    // lateral acceleration, ≈ 92 km/h on the 181.75 m lane; 130 km/h is
    // refused before any step.
    let err = Scenario::load(&scenario_path(SCENARIO), &["run.speed_kmh=130".to_owned()])
        .expect_err("beyond the steady-turn limit")
        .to_string();
    for want in [
        SCENARIO,
        "run.speed_kmh",
        "steady-turn limit",
        "km/h on this lane",
    ] {
        assert!(err.contains(want), "{want:?} not in: {err}");
    }
    // Just inside the limit it loads.
    let s = shipped(SCENARIO, &["run.speed_kmh=90"]);
    assert!(s.path().curvature_1pm > 0.0);
}

#[test]
fn the_steady_turn_reference_carries_the_centripetal_load_and_is_the_smooth_deck_limit() {
    // The vehicle describes, beside its crawl state, the steady turn at the
    // run speed: Σ F_y on the deck = −m v²/R of the lane, the weight the same,
    // and load moved onto the outer (right) wheels.
    let (v_kmh, r_lane) = (60.0, 180.0 + 1.75);
    let speed = format!("run.speed_kmh={v_kmh}");
    let s = shipped(SCENARIO, &["road.profile=\"smooth\"", &speed]);
    let o = run_inproc(&s);
    let v = s.run.speed_mps();
    let m = o.vehicle.total_mass_kg;
    let contacts = &o.vehicle.contacts;
    let steady: Vec<[f64; 3]> = contacts
        .iter()
        .map(|c| c.steady_turn_loads_n.expect("steady-turn loads on a curve"))
        .collect();
    let sum = |k: usize| steady.iter().map(|f| f[k]).sum::<f64>();
    let weight: f64 = contacts.iter().map(|c| c.static_load_n).sum();
    let centripetal = m * v * v / r_lane;
    assert!(
        (sum(1) + centripetal).abs() < 1e-6 * centripetal,
        "Σ steady F_y {} N vs −m v²/R {} N",
        sum(1),
        -centripetal
    );
    assert!(
        (sum(0) - weight).abs() < 1e-9 * weight,
        "{} vs {weight}",
        sum(0)
    );
    let right = |f: &dyn Fn(usize) -> f64| {
        (0..contacts.len())
            .filter(|&i| contacts[i].y_m < -1.75)
            .map(f)
            .sum::<f64>()
    };
    let transfer = right(&|i| steady[i][0]) - right(&|i| contacts[i].static_load_n);
    assert!(transfer > 0.0, "load onto the outer wheels: {transfer} N");
    // On a smooth deck at a speed parameter v/(2 f L) ≈ 0.04 the dynamic
    // response is the quasi-static one of the loads it carries: the outer
    // girder's lateral deflection peaks at the steady-turn static within
    // 1 %, while the crawl reference (no centripetal load) is tens of times
    // smaller; the vertical deflection's two IMs agree.
    let c = orchestrator::run::postprocess(&s, o).unwrap();
    let points = orchestrator::output::point_results(
        &c.outcome.history.records,
        &c.stat,
        c.steady.as_deref().map(Vec::as_slice),
        &c.outcome.bridge.points,
    );
    let point = |name: &str| points.iter().find(|p| p.name == name).unwrap();
    let lateral = point("outer_lateral");
    let im_steady = lateral.impact_factor_steady_turn.unwrap();
    eprintln!(
        "outer_lateral: dynamic {:.4e} m, steady turn {:.4e} m (IM {im_steady:.4}), crawl {:.4e} m (IM {:.1})",
        lateral.max_dynamic_vs_steady_turn.unwrap(),
        lateral.max_steady_turn.unwrap(),
        lateral.max_static,
        lateral.impact_factor
    );
    assert!(lateral.max_steady_turn.unwrap() < 0.0, "outwards");
    assert!(im_steady.abs() < 0.01, "steady-turn IM {im_steady}");
    assert!(
        lateral.impact_factor > 10.0,
        "crawl IM {}",
        lateral.impact_factor
    );
    let mid = point("mid_deflection");
    assert!(
        (mid.impact_factor_steady_turn.unwrap() - mid.impact_factor).abs() < 0.01,
        "{mid:?}"
    );
    // history.csv gets the steady-turn column beside the static one.
    let dir = vbi_tests::fresh_dir("curved-lateral", "steady");
    let summary = orchestrator::output::Summary::of(&s, &c, SCENARIO, "inproc");
    orchestrator::output::write_run(&dir, &c, &summary, false).unwrap();
    let json = std::fs::read_to_string(dir.join("summary.json")).unwrap();
    assert!(
        json.contains("\"impact_factor_steady_turn\""),
        "summary.json"
    );
    let history = std::fs::read_to_string(dir.join("history.csv")).unwrap();
    let header = history.lines().next().unwrap();
    assert!(
        header
            .split(',')
            .any(|h| h == "outer_lateral_steady_turn_lateral_deflection_m"),
        "{header}"
    );
}
