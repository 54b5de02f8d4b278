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

#[test]
fn explicit_coupling_error_is_reported() {
    let (wi, peak, _) = deflections(&["coupling.tolerance=1e-12"]);
    let (we, _, ite) = deflections(&["coupling.scheme=\"explicit\""]);
    let d = max_abs_diff(&wi, &we) / peak;
    println!("quarter car: explicit vs implicit max |Δw|/peak = {d:.3e} (explicit: {ite} it/step)");
    assert_eq!(ite, 1.0);
    // The explicit scheme feeds the vehicle the previous step's deck, so it is
    // a different discrete solution: its error is visible but O(Δt)-small.
    assert!(d > 1e-9, "explicit and implicit cannot coincide: {d:e}");
    assert!(d < 0.05, "explicit lag error unexpectedly large: {d:e}");
    // First-order in Δt: halving the step roughly halves the lag error.
    let (wi2, peak2, _) = deflections(&["coupling.tolerance=1e-12", "run.time_step=0.0005"]);
    let (we2, _, _) = deflections(&["coupling.scheme=\"explicit\"", "run.time_step=0.0005"]);
    let d2 = max_abs_diff(&wi2, &we2) / peak2;
    println!("  with Δt/2: {d2:.3e} (ratio {:.2})", d / d2);
    assert!(
        d / d2 > 1.6 && d / d2 < 2.5,
        "explicit error ratio {} not first order",
        d / d2
    );
}
