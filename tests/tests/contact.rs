//! Wheel–deck contact: multi-point tyre patches and tyre separation.
//! (Scenario: quickstart-rough.toml, with overrides.)

use orchestrator::monolithic::run_monolithic;
use vbi_tests::{max_abs_diff, run_inproc, shipped};

use vbi_tests::{deflections, peak_deflection as peak};

#[test]
fn multi_point_patch_keeps_the_static_loads_and_the_smooth_response() {
    let single = run_inproc(&shipped("quickstart.toml", &[]));
    let multi = run_inproc(&shipped(
        "quickstart.toml",
        &["contact.model=\"multi-point\""],
    ));
    assert_eq!(
        multi.vehicle.contacts.len(),
        12,
        "default patch: 0.20 × 0.30 m on a 0.10 m grid"
    );
    let a: f64 = single
        .vehicle
        .contacts
        .iter()
        .map(|c| c.static_load_n)
        .sum();
    let b: f64 = multi.vehicle.contacts.iter().map(|c| c.static_load_n).sum();
    assert!((a - b).abs() <= 1e-9 * a, "static load {a} vs {b}");
    let (pa, pb) = (peak(&single), peak(&multi));
    println!(
        "smooth deck: peak deflection single {pa:.6e} m, multi-point {pb:.6e} m ({:+.3} %)",
        (pb / pa - 1.0) * 100.0
    );
    assert!((pb / pa - 1.0).abs() < 2e-3);
    // The multi-point model is still linear: the monolithic solve agrees.
    let mono = run_monolithic(&shipped(
        "quickstart.toml",
        &["contact.model=\"multi-point\""],
    ))
    .unwrap();
    let o = run_inproc(&shipped(
        "quickstart.toml",
        &["contact.model=\"multi-point\"", "coupling.tolerance=1e-12"],
    ));
    let w = deflections;
    assert!(max_abs_diff(&w(&o), &w(&mono)) / pb <= 1e-8);
}

#[test]
fn multi_point_patch_filters_short_wavelengths_on_rough_decks() {
    println!("class  speed  single-point   multi-point   difference (mean peak deflection of 3 profiles)");
    for class in ["A", "B", "C", "D"] {
        for speed in ["20", "30"] {
            let mean = |model: &str| -> f64 {
                (1..=3)
                    .map(|seed| {
                        let set = [
                            format!("road.class=\"{class}\""),
                            format!("run.speed_kmh={speed}"),
                            format!("road.seed={seed}"),
                            format!("contact.model=\"{model}\""),
                            "road.harmonics=600".into(),
                            "run.approach_length=20".into(),
                            "run.free_vibration=0".into(),
                        ];
                        let set: Vec<&str> = set.iter().map(String::as_str).collect();
                        peak(&run_inproc(&shipped("quickstart-rough.toml", &set)))
                    })
                    .sum::<f64>()
                    / 3.0
            };
            let (s, m) = (mean("single-point"), mean("multi-point"));
            let d = m / s - 1.0;
            println!(
                "  {class}    {speed} km/h  {s:.6e}  {m:.6e}  {:+.2} %",
                d * 100.0
            );
            // On the smoothest class the two models are within sample noise
            // of each other (a tie is allowed); on B–D the patch must be lower.
            let limit = if class == "A" { 5e-3 } else { 0.0 };
            assert!(
                d < limit,
                "class {class} at {speed} km/h: multi-point should not be higher ({:+.2} %)",
                d * 100.0
            );
        }
    }
}

#[test]
fn tyres_leave_a_very_poor_deck_and_never_pull() {
    let rough = [
        "road.class=\"E\"",
        "run.speed_kmh=120",
        "road.seed=3",
        "run.approach_length=30",
    ];
    let o = run_inproc(&shipped("quickstart-rough.toml", &rough));
    let airborne = o.airborne_fraction();
    println!("class E at 120 km/h: airborne fraction {airborne:?}, min contact force {:.1} N, {:.2} it/step (max {})", o.min_contact_force_n, o.coupling.iterations_mean, o.coupling.iterations_max);
    assert!(o.failure.is_none() && o.coupling.converged);
    assert!(airborne[0] > 0.0, "the wheel should leave the deck");
    assert!(o.min_contact_force_n >= 0.0);
    let mut off = rough.to_vec();
    off.push("contact.separation=false");
    let o = run_inproc(&shipped("quickstart-rough.toml", &off));
    println!(
        "without separation: min contact force {:.1} N",
        o.min_contact_force_n
    );
    assert!(
        o.min_contact_force_n < 0.0,
        "without separation the tyre pulls on the deck"
    );
}
