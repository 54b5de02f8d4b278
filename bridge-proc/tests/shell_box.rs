//! The box-girder shell model and the sparse eigen-solver: the lowest 50
//! frequencies of shift-invert Lanczos equal the dense solver's on a coarse
//! box girder where both run; on a ≥ 20 000-DOF box girder the modes' true
//! residuals ‖Kφ − λMφ‖/‖Kφ‖ stay below 1e-8; the global bending frequency
//! and the mid-span deflection under a central load against beam theory with
//! shear (Timoshenko), and the first local deck-slab mode against a plate
//! strip estimate; curved decks against the straight deck they tend to as
//! 1/R → 0; two continuous spans against one (beam theory: the same first
//! bending frequency, once the longitudinal restraint sits at the centroid).

use bridge_proc::eigen::{self, Request};
use bridge_proc::modal::Modes;
use bridge_proc::params::{BridgeKind, BridgeParams};
use bridge_proc::shell::deck::ShellDeck;
use bridge_proc::shell::generate::box_girder;
use bridge_proc::shell::params::{
    BoxGirderParams, LongitudinalRestraint, Material, ShellMeshParams,
};
use bridge_proc::sparse::Factor;
use std::f64::consts::PI;

/// The 40 m scenario's section (scenarios/box-girder-shell-40m.toml).
fn section() -> BoxGirderParams {
    BoxGirderParams {
        deck_width_m: 11.1,
        depth_m: 2.4,
        web_spacing_top_m: 6.5,
        web_spacing_bottom_m: None,
        top_slab_thickness_m: 0.25,
        bottom_slab_thickness_m: 0.22,
        web_thickness_m: 0.40,
        diaphragm_thickness_m: 0.8,
        material: Material::default(),
        surfacing_kgpm2: 0.0,
        barrier_kgpm: 0.0,
        radius_m: None,
        fixed_bearing_support: 0,
        longitudinal_restraint: LongitudinalRestraint::Bearing,
    }
}

fn generate(span: f64, element: f64, b: &BoxGirderParams) -> ShellDeck {
    generate_spans(&[span], element, b)
}

fn generate_spans(spans: &[f64], element: f64, b: &BoxGirderParams) -> ShellDeck {
    let p = BridgeParams {
        model: BridgeKind::BoxGirder,
        spans: spans.to_vec(),
        box_girder: Some(b.clone()),
        ..BridgeParams::default()
    };
    let mesh = ShellMeshParams {
        element_size_m: element,
        ..ShellMeshParams::default()
    };
    let (deck, _) = box_girder(&p, b, &mesh);
    assert!(deck.model.degenerate.is_empty());
    deck
}

/// Section properties of the box by thin-walled beam theory (mid-surface
/// dimensions): area, second moment about the centroid, web shear area.
fn beam_section(b: &BoxGirderParams) -> (f64, f64, f64) {
    let hw = b.web_height();
    let at = b.deck_width_m * b.top_slab_thickness_m;
    let ab = b.web_spacing_bottom() * b.bottom_slab_thickness_m;
    let aw = 2.0 * hw * b.web_thickness_m;
    let a = at + ab + aw;
    let zc = (ab * -hw + aw * -hw / 2.0) / a;
    let i = at * zc * zc
        + b.deck_width_m * b.top_slab_thickness_m.powi(3) / 12.0
        + ab * (hw + zc).powi(2)
        + b.web_spacing_bottom() * b.bottom_slab_thickness_m.powi(3) / 12.0
        + aw * (hw / 2.0 + zc).powi(2)
        + 2.0 * b.web_thickness_m * hw.powi(3) / 12.0;
    (a, i, aw)
}

#[test]
fn sparse_eigen_solver_matches_the_dense_solver() {
    // A coarse 12 m box (2 m elements): small enough for the dense solver.
    let b = section();
    let deck = generate(12.0, 2.0, &b);
    let s = &deck.model.system;
    eprintln!("coarse box girder: {} DOFs", s.n);
    assert!(s.n > 500 && s.n < 3000, "{} DOFs", s.n);
    let (kd, md) = (s.dense(s.k()), s.dense(s.m()));
    // Dense reference: the symmetric eigenvalues θ = 1/λ of L⁻¹ M L⁻ᵀ with
    // K = L Lᵀ (dense Cholesky, Householder tridiagonalisation and QR). A
    // dense solver's absolute error is ~ ε times the largest eigenvalue: in
    // this inverse form that is ε/λ₁, so the lowest modes come out to
    // ε λⱼ/λ₁ relative — the direct form L⁻¹KL⁻ᵀ (bridge_proc::modal) would
    // carry ε λ_max/λⱼ, 1e-7 for the lowest mode of a shell model.
    let l = kd.clone().cholesky().expect("K positive definite").l();
    let x = l.solve_lower_triangular(&md).unwrap();
    let a = l.solve_lower_triangular(&x.transpose()).unwrap();
    let a = (&a + a.transpose()) * 0.5;
    let mut theta: Vec<f64> = a.symmetric_eigen().eigenvalues.iter().copied().collect();
    theta.sort_by(|p, q| q.total_cmp(p));
    let dense: Vec<f64> = theta.iter().take(50).map(|t| 1.0 / t).collect();
    let direct = Modes::solve(&kd, &md, 1).unwrap();
    let sym = s.symbolic().unwrap();
    let sparse = eigen::solve(s, &sym, 0.0, Request::lowest(50)).unwrap();
    assert_eq!(sparse.lambda.len(), 50);
    let mut worst = 0.0f64;
    for j in 0..50 {
        let e = (sparse.lambda[j] / dense[j] - 1.0).abs();
        worst = worst.max(e);
        assert!(
            e < 1e-10,
            "mode {}: λ {} (sparse) vs {} (dense)",
            j + 1,
            sparse.lambda[j],
            dense[j]
        );
        assert!(
            sparse.residuals[j] < 1e-8,
            "residual {}",
            sparse.residuals[j]
        );
    }
    eprintln!(
        "largest relative difference of λ to the dense solver {worst:.1e}; the direct dense form's λ₁ is off by {:.1e}",
        (direct.omega[0].powi(2) / dense[0] - 1.0).abs()
    );
    eprintln!(
        "50 modes, {:.2}–{:.2} Hz: largest relative difference to the dense solver {worst:.1e}, {} solves",
        sparse.lambda[0].sqrt() / (2.0 * PI),
        sparse.lambda[49].sqrt() / (2.0 * PI),
        sparse.solves
    );
}

#[test]
fn big_box_girder_modes_have_small_residuals_and_match_beam_theory() {
    // The 40 m box at 0.5 m elements (> 20 000 DOFs).
    let b = section();
    let span = 40.0;
    let deck = generate(span, 0.5, &b);
    let m = &deck.model;
    let s = &m.system;
    eprintln!(
        "40 m box girder: {} nodes, {} shells, {} DOFs",
        m.nodes.len(),
        m.shells.len(),
        s.n
    );
    assert!(s.n >= 20_000, "{} DOFs", s.n);
    let sym = s.symbolic().unwrap();
    let modes = eigen::solve(s, &sym, 0.0, Request::lowest(50)).unwrap();
    let worst = modes.residuals.iter().fold(0.0f64, |a, r| a.max(*r));
    eprintln!(
        "50 modes up to {:.2} Hz, {} solves, {} restarts, largest residual {worst:.1e}",
        modes.lambda[49].sqrt() / (2.0 * PI),
        modes.solves,
        modes.restarts
    );
    assert!(worst < 1e-8, "largest residual {worst:e}");
    // "Every mode below a frequency" returns exactly those of the lowest 50
    // below it (a cut halfway between modes 30 and 31).
    let cut_hz = 0.5 * (modes.lambda[29].sqrt() + modes.lambda[30].sqrt()) / (2.0 * PI);
    let below = eigen::solve(s, &sym, 0.0, Request::below(cut_hz, 300)).unwrap();
    assert_eq!(below.lambda.len(), 30, "modes below {cut_hz} Hz");
    for j in 0..30 {
        assert!(
            (below.lambda[j] / modes.lambda[j] - 1.0).abs() < 1e-10,
            "mode {}",
            j + 1
        );
    }

    // Beam theory with shear: the first vertical bending mode of a simply
    // supported Timoshenko beam, ω² = ω_EB² / (1 + (π/L)² EI/(κGA_w)).
    let (area, inertia, shear_area) = beam_section(&b);
    let mat = b.material;
    let g = mat.e_pa / (2.0 * (1.0 + mat.poisson));
    let mass = mat.density_kgpm3 * area;
    let w_eb = (PI / span).powi(2) * (mat.e_pa * inertia / mass).sqrt();
    let shear = (PI / span).powi(2) * mat.e_pa * inertia / (g * shear_area);
    let f_beam = w_eb / (1.0 + shear).sqrt() / (2.0 * PI);
    // The first mode that moves the webs' tops vertically in phase.
    let m_diag: Vec<f64> = (0..s.n)
        .map(|j| s.pattern.position(j, j).map_or(0.0, |p| s.m()[p]))
        .collect();
    let labels: Vec<String> = (0..modes.lambda.len())
        .map(|j| {
            let shape: Vec<f64> = modes.shapes.col(j).iter().copied().collect();
            bridge_proc::shell::labels::ShellModeMix::of(&deck, &shape, &m_diag).label()
        })
        .collect();
    let first_bending = labels
        .iter()
        .position(|l| l == "vertical bending")
        .expect("a vertical bending mode");
    let f_shell = modes.lambda[first_bending].sqrt() / (2.0 * PI);
    eprintln!(
        "global f1: shell {f_shell:.3} Hz (mode {}), beam with shear {f_beam:.3} Hz, difference {:+.2} %",
        first_bending + 1,
        100.0 * (f_shell / f_beam - 1.0)
    );
    for (j, l) in labels.iter().enumerate().take(12) {
        eprintln!(
            "  mode {:>2}: {:7.3} Hz  {l}",
            j + 1,
            modes.lambda[j].sqrt() / (2.0 * PI)
        );
    }
    // Shear lag (flanges not fully effective) and the section's distortion
    // make the shell softer than the plane-section beam, by less than 10 %.
    assert!(first_bending == 0, "the first mode is vertical bending");
    assert!(
        f_shell < f_beam && f_shell > 0.9 * f_beam,
        "f1 {f_shell} vs beam {f_beam}"
    );

    // The first local deck-slab mode against the one-way plate strip
    // between the webs (span b): f = β/(2π b²) √(D/ρt), with β = π²
    // (simply supported on the webs) and 22.37 (clamped): the webs restrain
    // the slab's rotation elastically, so the shell lies between the two.
    let local = labels
        .iter()
        .position(|l| l == "local deck slab")
        .expect("a local deck-slab mode among the lowest 50");
    let f_local = modes.lambda[local].sqrt() / (2.0 * PI);
    let t = b.top_slab_thickness_m;
    let d = mat.e_pa * t.powi(3) / (12.0 * (1.0 - mat.poisson * mat.poisson));
    let strip = |beta: f64| {
        beta / (2.0 * PI * b.web_spacing_top_m.powi(2)) * (d / (mat.density_kgpm3 * t)).sqrt()
    };
    let (f_ss, f_cc) = (strip(PI * PI), strip(22.373));
    eprintln!(
        "first local deck-slab mode: {f_local:.2} Hz (mode {}); plate strip {f_ss:.2} Hz (simply supported) – {f_cc:.2} Hz (clamped)",
        local + 1
    );
    assert!(f_local > f_ss && f_local < f_cc);

    // Mid-span deflection under a central load P split on the web tops.
    let p = 1.0e6;
    let sym_k = s.symbolic().unwrap();
    let mut k = Factor::of_combination(s, &sym_k, 1.0, 0.0, "K").unwrap();
    let mut f = vec![0.0; s.n];
    let mid = span / 2.0;
    for &j in &deck.web_lines {
        let y = deck.deck.lines_m[j];
        let sp = deck.deck.locate(&deck.stations_m, mid, y).unwrap();
        let (w, _) = deck.vertical_weights(&sp);
        for (d, v) in w {
            if d != bridge_proc::shell::model::FIXED {
                f[d] -= 0.5 * p * v;
            }
        }
    }
    k.solve(&mut f);
    let w_fun = deck.line_deflection(0, mid);
    let w_shell = -w_fun.iter().map(|&(d, c)| c * f[d]).sum::<f64>();
    let w_bend = p * span.powi(3) / (48.0 * mat.e_pa * inertia);
    let w_shear = p * span / (4.0 * g * shear_area);
    eprintln!(
        "mid-span deflection under {p:.0} N: shell {:.3} mm, beam {:.3} mm (bending {:.3} + shear {:.3}), difference {:+.2} %",
        1e3 * w_shell,
        1e3 * (w_bend + w_shear),
        1e3 * w_bend,
        1e3 * w_shear,
        100.0 * (w_shell / (w_bend + w_shear) - 1.0)
    );
    let w_beam = w_bend + w_shear;
    assert!(
        w_shell > w_beam && w_shell < 1.1 * w_beam,
        "{w_shell} vs {w_beam}"
    );
}

/// The lowest `n` eigenvalues (rad²/s²) of `deck` and their mode labels.
fn lowest_modes(deck: &ShellDeck, n: usize) -> (Vec<f64>, Vec<String>) {
    let s = &deck.model.system;
    let sym = s.symbolic().unwrap();
    let modes = eigen::solve(s, &sym, 0.0, Request::lowest(n)).unwrap();
    let m_diag: Vec<f64> = (0..s.n)
        .map(|j| s.pattern.position(j, j).map_or(0.0, |p| s.m()[p]))
        .collect();
    let labels = (0..modes.lambda.len())
        .map(|j| {
            let shape: Vec<f64> = modes.shapes.col(j).iter().copied().collect();
            bridge_proc::shell::labels::ShellModeMix::of(deck, &shape, &m_diag).label()
        })
        .collect();
    (modes.lambda, labels)
}

#[test]
fn curved_box_girders_tend_to_the_straight_one() {
    let b = section();
    let hz = |l: f64| l.sqrt() / (2.0 * PI);
    let (single, single_labels) = lowest_modes(&generate(24.0, 2.0, &b), 12);

    // Plan curvature: the curved deck must tend to the straight one as
    // 1/R → 0. The deck is not mirror-symmetric (the lateral and the
    // longitudinal bearings sit under the right web), so curving it left or
    // right gives two different bridges: a frequency has a first-order term
    // in 1/R that is odd in its sign, and an even remainder O((L/R)²)
    // (5.8e-8 at R = 1e5 m over 24 m). Asserted: the even part vanishes to
    // 1e-6, the odd part is small and first order (R = 1e4 m gives ten times
    // R = 1e5 m's, to 10 %: the O((L/R)²) share at 1e4 m is a few per cent).
    // An error in the curved geometry or the rotated nodal frames would
    // leave an offset that does not scale so.
    let modes_at = |r: f64| {
        let c = BoxGirderParams {
            radius_m: Some(r),
            ..b.clone()
        };
        lowest_modes(&generate(24.0, 2.0, &c), 6).0
    };
    let (left, right, left_tight) = (modes_at(1.0e5), modes_at(-1.0e5), modes_at(1.0e4));
    for j in 0..6 {
        let rel = |l: f64| (l / single[j]).sqrt() - 1.0;
        let (even, odd) = (
            0.5 * (rel(left[j]) + rel(right[j])),
            0.5 * (rel(left[j]) - rel(right[j])),
        );
        let scale = rel(left_tight[j]) / rel(left[j]);
        eprintln!(
            "mode {}: f {:.4} Hz; R = ±1e5 m: even {even:+.1e}, odd {odd:+.1e}; R = 1e4 m / 1e5 m: {scale:.3}",
            j + 1,
            hz(single[j])
        );
        assert!(even.abs() < 1e-6, "mode {}: even part {even:e}", j + 1);
        assert!(odd.abs() < 1e-3, "mode {}: odd part {odd:e}", j + 1);
        assert!(
            (9.0..11.0).contains(&scale),
            "mode {}: first-order scaling {scale}",
            j + 1
        );
    }
    // A real curve (R = 60 m, 24 m span, 23° of arc) couples bending and
    // torsion and lowers the first bending frequency (curved-beam theory).
    let tight = BoxGirderParams {
        radius_m: Some(60.0),
        ..b.clone()
    };
    let (tight_modes, _) = lowest_modes(&generate(24.0, 2.0, &tight), 12);
    let f1_single = single_labels
        .iter()
        .position(|l| l == "vertical bending")
        .map(|j| hz(single[j]))
        .expect("a vertical bending mode");
    eprintln!(
        "24 m box girder: f1 straight {f1_single:.4} Hz; lowest mode at R = 60 m {:.4} Hz",
        hz(tight_modes[0])
    );
    assert!(hz(tight_modes[0]) < f1_single);
}

#[test]
fn two_continuous_spans_bend_first_at_the_single_spans_frequency() {
    // Beam theory: the first mode of two equal continuous spans is
    // antisymmetric, with no moment and no reaction at the pier, so each
    // span vibrates as the simply supported span does — the same f1. That
    // holds for the shell model once the one longitudinal restraint sits at
    // the section's centroid (`longitudinal_restraint = "centroid"`); at the
    // bearing under the web (the default, and real) it is eccentric, and the
    // deck's longitudinal inertia — twice as much with two spans — joins the
    // bending mode and lowers it.
    let hz = |l: f64| l.sqrt() / (2.0 * PI);
    let first_bending = |spans: &[f64], r: LongitudinalRestraint, fixed: usize| {
        let b = BoxGirderParams {
            longitudinal_restraint: r,
            fixed_bearing_support: fixed,
            ..section()
        };
        let (l, labels) = lowest_modes(&generate_spans(spans, 1.0, &b), 8);
        let j = labels
            .iter()
            .position(|s| s == "vertical bending")
            .unwrap_or_else(|| panic!("no vertical bending mode in {labels:?}"));
        hz(l[j])
    };
    let centroid = LongitudinalRestraint::Centroid;
    let (one, two) = (
        first_bending(&[24.0], centroid, 0),
        first_bending(&[24.0, 24.0], centroid, 0),
    );
    // The restraint on the pier instead of the abutment changes nothing.
    let two_pier = first_bending(&[24.0, 24.0], centroid, 1);
    let bearing = LongitudinalRestraint::Bearing;
    let (one_b, two_b) = (
        first_bending(&[24.0], bearing, 0),
        first_bending(&[24.0, 24.0], bearing, 0),
    );
    eprintln!(
        "f1, centroid restraint: one span {one:.4} Hz, two spans {two:.4} Hz ({:+.2e}), fixed on the pier {two_pier:.4} Hz; \
         at the bearing: one span {one_b:.4} Hz, two spans {two_b:.4} Hz ({:+.2e})",
        two / one - 1.0,
        two_b / one_b - 1.0
    );
    // Measured: +3.2e-3 at 1 m elements, +3.5e-3 at 0.75 m (not a mesh
    // effect; the diaphragms' rotary inertia — three for two spans, two for
    // one — accounts for +0.3e-3 of it by Rayleigh's quotient; the rest is
    // the shell's own response near the supports, beyond beam theory).
    assert!((two / one - 1.0).abs() < 5e-3, "{two} vs {one}");
    assert!((two_pier / two - 1.0).abs() < 1e-4, "{two_pier} vs {two}");
    // An eccentric restraint only adds inertia to the bending mode.
    assert!(one_b <= one * (1.0 + 1e-9) && two_b <= two * (1.0 + 1e-9));
}

#[test]
fn a_fixed_bearing_off_the_supports_is_refused_with_its_key() {
    let b = BoxGirderParams {
        fixed_bearing_support: 2,
        ..section()
    };
    // One span: support lines 0 and 1.
    let e = b.validate(2);
    let bad = e
        .iter()
        .find(|e| e.key == "bridge.box_girder.fixed_bearing_support")
        .unwrap_or_else(|| panic!("no error for the bearing line: {e:?}"));
    assert!(bad.allowed.contains("0 … 1"), "{}", bad.allowed);
    assert!(b.validate(3).is_empty(), "two spans have line 2");
}
