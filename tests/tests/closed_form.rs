//! Bridge and moving-load closed forms: static deflections, frequencies, and
//! the moving constant force on a simply supported beam (Frýba's modal series).

use std::f64::consts::PI;

use bridge_proc::params::{BridgeParams, BridgeSolver};
use bridge_proc::BeamBridge;
use interfaces::{CoSimSlave, ContactLoads, DeckResponse, Ticks};
use vbi_tests::{run_inproc, scenario};

const L: f64 = 30.0;
const EI: f64 = 5.0e10;
const MU: f64 = 12_000.0;

fn beam(spans: Vec<f64>, solver: BridgeSolver) -> BridgeParams {
    BridgeParams {
        spans,
        flexural_rigidity: EI,
        mass_per_length: MU,
        damping_ratio: 0.0,
        elements_per_span: 40,
        solver,
        modes: 20,
        static_correction: true,
        ..BridgeParams::default()
    }
}

/// Static response at `monitors` under point loads, through the slave contract.
fn static_response(params: BridgeParams, loads: &[(f64, f64)], monitors: Vec<f64>) -> DeckResponse {
    let mut b = BeamBridge::new(&params.config(monitors, 0.0)).unwrap();
    let mut l = ContactLoads {
        count: loads.len() as u32,
        ..ContactLoads::default()
    };
    for (i, &(x, f)) in loads.iter().enumerate() {
        l.points[i].x_m = x;
        l.force_down_n[i] = f;
    }
    let _ = b.enter_initialization_mode(Ticks::ZERO).unwrap();
    b.set_inputs(&l).unwrap();
    let _ = b.exit_initialization_mode().unwrap();
    let mut out = DeckResponse::default();
    b.get_outputs(&mut out).unwrap();
    out
}

fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs()
}

#[test]
fn static_midspan_deflection_matches_pl3_over_48ei() {
    let p = 1.0e5;
    let out = static_response(
        beam(vec![L], BridgeSolver::Static),
        &[(L / 2.0, p)],
        vec![L / 2.0],
    );
    let exact = p * L.powi(3) / (48.0 * EI);
    let moment_exact = p * L / 4.0;
    let e = rel(out.monitor_deflection_m[0], exact);
    let em = rel(out.monitor_moment_nm[0], moment_exact);
    println!(
        "PL³/48EI: FE {:.9e} m, exact {exact:.9e} m, rel. error {e:.2e}; PL/4 rel. error {em:.2e}",
        out.monitor_deflection_m[0]
    );
    assert!(e <= 1e-3, "deflection error {e}");
    assert!(em <= 1e-3, "moment error {em}");
    // Off-node load: deflection at a quarter point under a load at 0.37 L
    // (Hermite elements are exact at nodes for point loads anywhere).
    let a = 0.37 * L;
    let b = L - a;
    let x = 0.25 * L;
    let out = static_response(beam(vec![L], BridgeSolver::Static), &[(a, p)], vec![x]);
    let exact = p * b * x * (L * L - b * b - x * x) / (6.0 * EI * L);
    let e = rel(out.monitor_deflection_m[0], exact);
    println!("off-centre load: rel. error {e:.2e}");
    assert!(e <= 1e-3, "off-centre deflection error {e}");
}

#[test]
fn two_span_continuous_beam_matches_closed_form() {
    // Two equal spans, point load P at the middle of span 1:
    // deflection under the load 23 P L³ / (1536 EI); moment over the central
    // support −3 P L / 32 (hogging).
    let p = 1.0e5;
    let out = static_response(
        beam(vec![L, L], BridgeSolver::Static),
        &[(L / 2.0, p)],
        vec![L / 2.0, L],
    );
    let w_exact = 23.0 * p * L.powi(3) / (1536.0 * EI);
    let m_exact = -3.0 * p * L / 32.0;
    let ew = rel(out.monitor_deflection_m[0], w_exact);
    let em = rel(out.monitor_moment_nm[1], m_exact);
    println!("two-span: deflection rel. error {ew:.2e}, support moment rel. error {em:.2e}");
    assert!(ew <= 1e-3, "deflection error {ew}");
    assert!(em <= 1e-3, "support moment error {em}");
}

#[test]
fn simply_supported_frequencies_match_closed_form() {
    let b = BeamBridge::new(&beam(vec![L], BridgeSolver::Modal).config(vec![], 0.0)).unwrap();
    let f = b.modes().frequencies_hz();
    for n in 1..=3 {
        let exact = (n as f64 * PI / L).powi(2) * (EI / MU).sqrt() / (2.0 * PI);
        let e = rel(f[n - 1], exact);
        println!(
            "mode {n}: FE {:.6} Hz, exact {exact:.6} Hz, rel. error {e:.2e}",
            f[n - 1]
        );
        assert!(e <= 1e-3, "mode {n} error {e}");
    }
}

/// Frýba: midspan deflection of an undamped simply supported beam under a
/// constant force `p` entering at t = 0 with speed `v`, from the modal series
/// (forced phase, then free vibration after the force leaves at L/v).
fn fryba_midspan(p: f64, v: f64, t: f64) -> f64 {
    let t_exit = L / v;
    let mut w = 0.0;
    for n in 1..=199 {
        let nf = n as f64;
        let wn = (nf * PI / L).powi(2) * (EI / MU).sqrt();
        let om = nf * PI * v / L;
        let a = 2.0 * p / (MU * L) / (wn * wn - om * om);
        let q = |t: f64| a * ((om * t).sin() - om / wn * (wn * t).sin());
        let qd = |t: f64| a * om * ((om * t).cos() - (wn * t).cos());
        let qn = if t <= t_exit {
            q(t)
        } else {
            let tau = t - t_exit;
            q(t_exit) * (wn * tau).cos() + qd(t_exit) / wn * (wn * tau).sin()
        };
        w += qn * (nf * PI / 2.0).sin();
    }
    w
}

fn moving_force_peak_error(alpha: f64, solver: &str) -> f64 {
    let p = 1.0e5;
    let f1 = (PI / L).powi(2) * (EI / MU).sqrt() / (2.0 * PI);
    let v = 2.0 * alpha * f1 * L;
    let dt = 1.0 / (f1 * 400.0);
    let free = 1.5 / f1;
    let text = format!(
        r#"
[bridge]
spans = [{L}]
flexural_rigidity = {EI:e}
mass_per_length = {MU}
solver = "{solver}"
modes = 20
[vehicle]
model = "moving-force"
axle_loads = [{p}]
[run]
speed = {v}
time_step = {dt}
free_vibration = {free}
"#
    );
    let out = run_inproc(&scenario(&text, &[]));
    let fe_peak = out
        .history
        .records
        .iter()
        .map(|r| r.deflection_m)
        .fold(f64::MIN, f64::max);
    let t_end = L / v + free;
    let exact_peak = (0..=20_000)
        .map(|i| fryba_midspan(p, v, t_end * i as f64 / 20_000.0))
        .fold(f64::MIN, f64::max);
    let e = rel(fe_peak, exact_peak);
    println!(
        "moving force α = {alpha}, {solver}: peak FE {fe_peak:.6e} m, Frýba {exact_peak:.6e} m (DAF {:.4}), rel. error {e:.2e}",
        exact_peak / (p * L.powi(3) / (48.0 * EI))
    );
    e
}

#[test]
fn moving_force_matches_fryba_modal_solver() {
    for alpha in [0.1, 0.3, 0.6] {
        let e = moving_force_peak_error(alpha, "modal");
        assert!(e <= 5e-3, "α = {alpha}: error {e}");
    }
}

#[test]
fn moving_force_matches_fryba_direct_solver() {
    for alpha in [0.1, 0.3, 0.6] {
        let e = moving_force_peak_error(alpha, "direct");
        assert!(e <= 5e-3, "α = {alpha}: error {e}");
    }
}
