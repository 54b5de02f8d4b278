//! Coupling convergence: the serial-implicit fixed point is a converged
//! solution (tightening the tolerance does not change it), and the explicit
//! scheme's lag error is measured, not hidden.

use vbi_tests::{max_abs_diff, run_inproc, shipped};

fn deflections(overrides: &[&str]) -> (Vec<f64>, f64, f64) {
    let out = run_inproc(&shipped("quickstart.toml", overrides));
    let w: Vec<f64> = out.history.records.iter().map(|r| r.deflection_m).collect();
    let peak = w.iter().cloned().fold(0.0, f64::max);
    (w, peak, out.coupling.iterations_mean)
}

#[test]
fn implicit_result_is_unchanged_when_tolerance_is_tightened() {
    let (w12, peak, it12) = deflections(&["coupling.tolerance=1e-12"]);
    let (w14, _, it14) =
        deflections(&["coupling.tolerance=1e-14", "coupling.absolute_tolerance=0"]);
    let d = max_abs_diff(&w12, &w14) / peak;
    println!("quarter car: tol 1e-12 ({it12:.2} it/step) vs 1e-14 ({it14:.2} it/step): max |Δw|/peak = {d:.3e}");
    assert!(
        it14 > it12,
        "a tighter tolerance must take more iterations ({it12} vs {it14})"
    );
    assert!(d <= 1e-9, "history changed by {d:e} of the peak");
}

/// The explicit scheme feeds the vehicle a guess of this step's deck (one
/// pass, no iteration): a different discrete solution whose error is
/// visible and shrinks with Δt at the predictor's order — first order from
/// the previous step's value (`constant`), second order from the linear
/// extrapolation (the default).
#[test]
fn explicit_coupling_error_is_reported() {
    let order = |predictor: &str| {
        let p = format!("coupling.predictor=\"{predictor}\"");
        let explicit = ["coupling.scheme=\"explicit\"", p.as_str()];
        let (wi, peak, _) = deflections(&["coupling.tolerance=1e-12"]);
        let (we, _, ite) = deflections(&explicit);
        assert_eq!(ite, 1.0);
        let d = max_abs_diff(&wi, &we) / peak;
        let (wi2, peak2, _) = deflections(&["coupling.tolerance=1e-12", "run.time_step=0.0005"]);
        let (we2, _, _) = deflections(&[explicit[0], explicit[1], "run.time_step=0.0005"]);
        let d2 = max_abs_diff(&wi2, &we2) / peak2;
        println!(
            "quarter car, explicit ({predictor} predictor) vs implicit: max |Δw|/peak = {d:.3e}, with Δt/2 {d2:.3e} (ratio {:.2})",
            d / d2
        );
        assert!(d > 1e-9, "explicit and implicit cannot coincide: {d:e}");
        assert!(d < 0.05, "explicit lag error unexpectedly large: {d:e}");
        (d, d / d2)
    };
    let (d_const, r_const) = order("constant");
    let (d_lin, r_lin) = order("linear");
    assert!(
        r_const > 1.6 && r_const < 2.5,
        "constant predictor: error ratio {r_const} not first order"
    );
    assert!(
        r_lin > 3.2 && r_lin < 5.0,
        "linear predictor: error ratio {r_lin} not second order"
    );
    assert!(d_lin < d_const, "{d_lin:e} vs {d_const:e}");
}

/// The linear predictor (default) only changes where each step's iteration
/// starts: it reaches the same fixed point, from a guess whose error is
/// O(Δt²) instead of the constant guess's O(Δt), so in fewer iterations.
#[test]
fn linear_predictor_reaches_the_same_solution_in_fewer_iterations() {
    let tol = "coupling.tolerance=1e-12";
    let (wc, peak, itc) = deflections(&[tol, "coupling.predictor=\"constant\""]);
    let (wl, _, itl) = deflections(&[tol, "coupling.predictor=\"linear\""]);
    let (wd, _, itd) = deflections(&[tol]);
    let run = |predictor: Option<&str>| {
        let p = predictor.map(|p| format!("coupling.predictor=\"{p}\""));
        run_inproc(&shipped(
            "quickstart.toml",
            &p.iter().map(String::as_str).collect::<Vec<_>>(),
        ))
        .coupling
        .predictor
    };
    assert_eq!(run(None), "linear", "summary.json names the default");
    assert_eq!(run(Some("constant")), "constant");
    let d = max_abs_diff(&wc, &wl) / peak;
    println!(
        "quarter car, tol 1e-12: constant {itc:.2} it/step, linear {itl:.2} it/step; max |Δw|/peak = {d:.3e}"
    );
    assert!(
        d <= 1e-9,
        "the predictor changed the solution by {d:e} of the peak"
    );
    assert!(itl < itc, "linear {itl} vs constant {itc} it/step");
    assert_eq!(wd, wl, "the default predictor is the linear one");
    assert_eq!(itd, itl);
}

/// Leaving the beam at rest while the truck is on the approach (the
/// default) and stepping it throughout give the same history, bit for bit:
/// modal and direct, implicit and explicit — and the approach is skipped
/// (fewer bridge calls is the point; here: the same iterations, steps and
/// records).
#[test]
fn skipping_the_bridge_at_rest_changes_no_bit() {
    for set in [
        vec!["run.speed_kmh=120"],
        vec!["run.speed_kmh=120", "bridge.solver=\"direct\""],
        vec!["run.speed_kmh=120", "coupling.scheme=\"explicit\""],
    ] {
        let run = |skip: &str| {
            let mut o = set.clone();
            o.push(skip);
            run_inproc(&shipped("box-girder-40m.toml", &o))
        };
        let (a, b) = (
            run("coupling.skip_bridge_at_rest=true"),
            run("coupling.skip_bridge_at_rest=false"),
        );
        assert!(
            a.history.records.len() > 400,
            "{set:?}: {} records",
            a.history.records.len()
        );
        // The approach is there: the truck starts 50 m before the deck.
        assert!(a.history.records[1].vehicle_x < -40.0);
        // `{:?}` writes every bit (−0 and 0 differ), the monitor arrays too.
        for (x, y) in a.history.records.iter().zip(&b.history.records) {
            assert_eq!(format!("{x:?}"), format!("{y:?}"), "{set:?}, t = {}", x.t);
        }
        assert_eq!(a.history.records.len(), b.history.records.len());
        assert_eq!(a.coupling.iterations_mean, b.coupling.iterations_mean);
    }
}
