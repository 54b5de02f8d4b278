//! The flat shell element against closed forms: membrane and bending patch
//! tests (round-off), the simply supported plate under a central point load,
//! a central patch load and a uniform load (Navier series: deflection and
//! moments, with the mesh-convergence table printed), its first six natural
//! frequencies, and a thick plate (span/thickness 5) against the Mindlin
//! Navier solution.

use bridge_proc::shell::element::ShellSection;
use bridge_proc::shell::model::{Part, ShellBuilder, ShellModel, FIXED};
use bridge_proc::shell::plate::{rectangular, Edges};
use bridge_proc::sparse::Factor;
use nalgebra::{DMatrix, DVector, Matrix3, Vector3};
use std::f64::consts::PI;

fn steel(t: f64) -> ShellSection {
    ShellSection {
        thickness_m: t,
        e_pa: 2.1e11,
        poisson: 0.3,
        density_kgpm3: 7850.0,
        added_mass_kgpm2: 0.0,
    }
}

/// Static solution of a model for a free-DOF load vector.
fn solve(m: &ShellModel, f: &[f64]) -> Vec<f64> {
    let sym = m.system.symbolic().unwrap();
    let mut fac = Factor::of_combination(&m.system, &sym, 1.0, 0.0, "K").unwrap();
    let mut u = f.to_vec();
    fac.solve(&mut u);
    u
}

// ---------------------------------------------------------------- patch tests

/// The MacNeal–Harder patch: a 0.24 × 0.12 rectangle, four distorted
/// interior nodes, five elements. Returns the builder and the boundary nodes.
fn patch(section: ShellSection) -> (ShellBuilder, Vec<usize>) {
    let mut b = ShellBuilder::default();
    let pts = [
        (0.0, 0.0),
        (0.24, 0.0),
        (0.24, 0.12),
        (0.0, 0.12),
        (0.04, 0.02),
        (0.18, 0.03),
        (0.16, 0.08),
        (0.08, 0.08),
    ];
    for (x, y) in pts {
        b.node(Vector3::new(x, y, 0.0), Matrix3::identity());
    }
    for q in [
        [4, 5, 6, 7],
        [0, 1, 5, 4],
        [1, 2, 6, 5],
        [2, 3, 7, 6],
        [3, 0, 4, 7],
    ] {
        b.shell(q, section, Part::Plate);
    }
    (b, vec![0, 1, 2, 3])
}

/// Solves the patch with the boundary nodes' DOFs prescribed by `field`
/// (node position → 6 DOFs) and returns the interior error and the model.
fn patch_test(field: impl Fn(&Vector3<f64>) -> [f64; 6]) -> (f64, ShellModel, Vec<f64>) {
    let (b, boundary) = patch(steel(0.001));
    let m = b.assemble();
    let n = m.n_free;
    assert_eq!(n, 48, "no restraints: every DOF free");
    let k = m.system.dense(m.system.k());
    let exact: Vec<f64> = (0..8).flat_map(|i| field(&m.nodes[i])).collect();
    let prescribed: Vec<bool> = (0..48).map(|d| boundary.contains(&(d / 6))).collect();
    let free: Vec<usize> = (0..48).filter(|&d| !prescribed[d]).collect();
    let kff = DMatrix::from_fn(free.len(), free.len(), |i, j| k[(free[i], free[j])]);
    let rhs = DVector::from_fn(free.len(), |i, _| {
        -(0..48)
            .filter(|&d| prescribed[d])
            .map(|d| k[(free[i], d)] * exact[d])
            .sum::<f64>()
    });
    let uf = kff.lu().solve(&rhs).expect("interior system is regular");
    let mut u = exact.clone();
    for (i, &d) in free.iter().enumerate() {
        u[d] = uf[i];
    }
    let scale = exact.iter().fold(0.0f64, |a, x| a.max(x.abs()));
    let err = free
        .iter()
        .map(|&d| (u[d] - exact[d]).abs())
        .fold(0.0, f64::max)
        / scale;
    (err, m, u)
}

#[test]
fn membrane_patch_test_is_passed_to_round_off() {
    // u = 1e-3 (x + y/2), v = 1e-3 (y + x/2): εx = εy = 1e-3, γxy = 1e-3,
    // rotation ω = ½(∂v/∂x − ∂u/∂y) = 0; plus a rigid rotation 2e-4 (θz).
    let (e, m, u) = patch_test(|p| {
        let r = 2e-4;
        [
            1e-3 * (p.x + p.y / 2.0) - r * p.y,
            1e-3 * (p.y + p.x / 2.0) + r * p.x,
            0.0,
            0.0,
            0.0,
            r,
        ]
    });
    eprintln!("membrane patch: interior error {e:.2e} of the largest DOF");
    assert!(e < 1e-10, "membrane patch error {e:e}");
    // Strains constant at arbitrary points of every element, in global
    // directions (the element axes of a distorted element are not x, y):
    // εx = εy = 1e-3, and along the diagonal (εx + εy + γxy)/2 = 1.5e-3.
    let diagonal = Vector3::new(1.0, 1.0, 0.0).normalize();
    for (i, s) in m.shells.iter().enumerate() {
        for (xi, eta) in [(0.3, -0.6), (-0.9, 0.9), (0.0, 0.0)] {
            for (dir, want) in [
                (Vector3::x(), 1e-3),
                (Vector3::y(), 1e-3),
                (diagonal, 1.5e-3),
            ] {
                let (row, _) = s.element.directional_rows(xi, eta, &dir, 0.0);
                let val: f64 = (0..24)
                    .map(|k| row[k] * u[6 * s.nodes[k / 6] + k % 6])
                    .sum();
                assert!(
                    (val - want).abs() < 1e-12,
                    "element {i} at ({xi}, {eta}) strain along {dir:?}: {val}"
                );
            }
        }
    }
}

#[test]
fn bending_patch_test_is_passed_to_round_off() {
    // w = ½(a x² + b y² + c x y), rotations of the normal βx = −∂w/∂x = θy,
    // βy = −∂w/∂y = −θx: constant curvatures κx = −a, κy = −b, κxy = −c.
    let (a, b, c) = (2e-3, -1e-3, 1.5e-3);
    let (e, m, u) = patch_test(|p| {
        let w = 0.5 * (a * p.x * p.x + b * p.y * p.y + c * p.x * p.y);
        let wx = a * p.x + 0.5 * c * p.y;
        let wy = b * p.y + 0.5 * c * p.x;
        [0.0, 0.0, w, wy, -wx, 0.0]
    });
    eprintln!("bending patch: interior error {e:.2e} of the largest DOF");
    assert!(e < 1e-10, "bending patch error {e:e}");
    // Constant plate moments (sagging positive) Mx = D (a + ν b),
    // My = D (b + ν a) and surface strains z κ (κx = −a) at arbitrary points
    // of every element.
    let sec = steel(0.001);
    let (d, nu, z) = (sec.bending_rigidity(), sec.poisson, sec.thickness_m / 2.0);
    for (i, s) in m.shells.iter().enumerate() {
        for (xi, eta) in [(0.5, 0.1), (-1.0, 1.0)] {
            for (dir, moment, strain) in [
                (Vector3::x(), d * (a + nu * b), -z * a),
                (Vector3::y(), d * (b + nu * a), -z * b),
            ] {
                let (srow, mrow) = s.element.directional_rows(xi, eta, &dir, z);
                let val = |row: &[f64; 24]| -> f64 {
                    (0..24)
                        .map(|k| row[k] * u[6 * s.nodes[k / 6] + k % 6])
                        .sum()
                };
                let (mv, sv) = (val(&mrow), val(&srow));
                assert!(
                    (mv - moment).abs() < 1e-9 * moment.abs(),
                    "element {i} moment along {dir:?}: {mv} vs {moment}"
                );
                assert!(
                    (sv - strain).abs() < 1e-9 * strain.abs(),
                    "element {i} surface strain along {dir:?}: {sv} vs {strain}"
                );
            }
        }
    }
}

// ---------------------------------------------------------------- Navier

/// Navier series of a simply supported `a × b` plate for the load
/// coefficients `q(m, n)`: deflection and moments `(Mx, My)` at `(x, y)`,
/// with the Mindlin shear term when `kgh` (κ G h) is given.
fn navier(
    a: f64,
    b: f64,
    d: f64,
    nu: f64,
    kgh: Option<f64>,
    terms: usize,
    q: impl Fn(usize, usize) -> f64,
    x: f64,
    y: f64,
) -> (f64, f64, f64) {
    let (mut w, mut mx, mut my) = (0.0, 0.0, 0.0);
    for m in 1..=terms {
        for n in 1..=terms {
            let qmn = q(m, n);
            if qmn == 0.0 {
                continue;
            }
            let (am, bn) = (m as f64 * PI / a, n as f64 * PI / b);
            let k2 = am * am + bn * bn;
            let s = (am * x).sin() * (bn * y).sin();
            let wk = qmn / (d * k2 * k2);
            w += (wk + kgh.map_or(0.0, |g| qmn / (g * k2))) * s;
            mx += d * wk * (am * am + nu * bn * bn) * s;
            my += d * wk * (nu * am * am + bn * bn) * s;
        }
    }
    (w, mx, my)
}

/// Node nearest to `(x, y)` of a rectangular plate model.
fn node_at(m: &ShellModel, x: f64, y: f64) -> usize {
    (0..m.nodes.len())
        .min_by(|&i, &j| {
            let d = |k: usize| (m.nodes[k].x - x).powi(2) + (m.nodes[k].y - y).powi(2);
            d(i).total_cmp(&d(j))
        })
        .unwrap()
}

/// Sagging moments `(Mx, My)` at a node, averaged over the elements meeting
/// there (evaluated at the node's corner of each).
fn nodal_moments(m: &ShellModel, u_free: &[f64], node: usize) -> (f64, f64) {
    let at = |d: usize| match m.free_index[d] {
        FIXED => 0.0,
        f => u_free[f],
    };
    let (mut sx, mut sy, mut count) = (0.0, 0.0, 0.0);
    for s in &m.shells {
        if let Some(c) = s.nodes.iter().position(|&n| n == node) {
            let (xi, eta) = [(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)][c];
            for (dir, acc) in [(Vector3::x(), &mut sx), (Vector3::y(), &mut sy)] {
                let (_, row) = s.element.directional_rows(xi, eta, &dir, 0.0);
                *acc += (0..24)
                    .map(|k| row[k] * at(6 * s.nodes[k / 6] + k % 6))
                    .sum::<f64>();
            }
            count += 1.0;
        }
    }
    (sx / count, sy / count)
}

/// Consistent nodal loads of a pressure `p(x, y)` (N/m², downward) on a
/// plate model, over the free DOFs.
fn pressure(m: &ShellModel, p: impl Fn(f64, f64) -> f64) -> Vec<f64> {
    let mut f = vec![0.0; m.n_free];
    let g = 1.0 / 3f64.sqrt();
    for s in &m.shells {
        let xs: Vec<f64> = s.nodes.iter().map(|&n| m.nodes[n].x).collect();
        let ys: Vec<f64> = s.nodes.iter().map(|&n| m.nodes[n].y).collect();
        // 3 × 3 sub-cells of 2 × 2 Gauss points (patch edges on element edges).
        for (xi, eta) in [(-g, -g), (g, -g), (g, g), (-g, g)] {
            let (n, _, _) = bridge_proc::shell::element::shape(xi, eta);
            let x: f64 = (0..4).map(|i| n[i] * xs[i]).sum();
            let y: f64 = (0..4).map(|i| n[i] * ys[i]).sum();
            let area = s.element.area() / 4.0;
            for i in 0..4 {
                let d = m.free_index[6 * s.nodes[i] + 2];
                if d != FIXED {
                    f[d] -= p(x, y) * n[i] * area;
                }
            }
        }
    }
    f
}

#[test]
fn simply_supported_plate_matches_navier_and_converges() {
    // Thin square plate (a/h = 100): Kirchhoff's Navier series.
    let (a, h) = (1.0, 0.01);
    let sec = steel(h);
    let d = sec.bending_rigidity();
    let nu = sec.poisson;
    let (p, q0, c) = (1000.0, 1000.0, 0.2);
    let terms = 600;
    let odd = |m: usize| if m % 2 == 1 { 1.0 } else { 0.0 };
    let (w_point, _, _) = navier(
        a,
        a,
        d,
        nu,
        None,
        terms,
        |m, n| 4.0 * p / (a * a) * (m as f64 * PI / 2.0).sin() * (n as f64 * PI / 2.0).sin(),
        a / 2.0,
        a / 2.0,
    );
    let (_, mq_point, _) = navier(
        a,
        a,
        d,
        nu,
        None,
        terms,
        |m, n| 4.0 * p / (a * a) * (m as f64 * PI / 2.0).sin() * (n as f64 * PI / 2.0).sin(),
        a / 4.0,
        a / 2.0,
    );
    let patch_q = |m: usize, n: usize| {
        let (mf, nf) = (m as f64, n as f64);
        16.0 * (p / (c * c)) / (PI * PI * mf * nf)
            * (mf * PI / 2.0).sin()
            * (nf * PI / 2.0).sin()
            * (mf * PI * c / (2.0 * a)).sin()
            * (nf * PI * c / (2.0 * a)).sin()
    };
    let (w_patch, m_patch, _) = navier(a, a, d, nu, None, terms, patch_q, a / 2.0, a / 2.0);
    let uni = |m: usize, n: usize| 16.0 * q0 / (PI * PI * m as f64 * n as f64) * odd(m) * odd(n);
    let (w_uni, m_uni, _) = navier(a, a, d, nu, None, terms, uni, a / 2.0, a / 2.0);
    // The textbook coefficients (Timoshenko & Woinowsky-Krieger, tables 8 and 23).
    assert!((w_uni * d / (q0 * a.powi(4)) - 0.004_06).abs() < 1e-5);
    assert!((m_uni / (q0 * a * a) - 0.0479).abs() < 1e-4);
    assert!((w_point * d / (p * a * a) - 0.011_60).abs() < 1e-5);

    eprintln!("mesh | point: w(c) | M(a/4) | patch: w(c) | M(c) | uniform: w(c) | M(c)   (relative errors)");
    let mut last = [0.0; 6];
    for ne in [10, 20, 40, 80] {
        let m = rectangular(a, a, ne, ne, sec, Edges::SimplySupported, true);
        let centre = node_at(&m, a / 2.0, a / 2.0);
        let quarter = node_at(&m, a / 4.0, a / 2.0);
        let wdof = m.free_index[6 * centre + 2];
        // Point load at the centre node.
        let mut f = vec![0.0; m.n_free];
        f[wdof] = -p;
        let u = solve(&m, &f);
        let e_wp = -u[wdof] / w_point - 1.0;
        let e_mp = if ne % 4 == 0 {
            nodal_moments(&m, &u, quarter).0 / mq_point - 1.0
        } else {
            f64::NAN
        };
        // Patch load c × c (element edges on the patch edges).
        let inside =
            |x: f64, y: f64| (x - a / 2.0).abs() < c / 2.0 && (y - a / 2.0).abs() < c / 2.0;
        let u = solve(
            &m,
            &pressure(&m, |x, y| if inside(x, y) { p / (c * c) } else { 0.0 }),
        );
        let e_wpa = -u[wdof] / w_patch - 1.0;
        let e_mpa = nodal_moments(&m, &u, centre).0 / m_patch - 1.0;
        // Uniform load.
        let u = solve(&m, &pressure(&m, |_, _| q0));
        let e_wu = -u[wdof] / w_uni - 1.0;
        let (mx, my) = nodal_moments(&m, &u, centre);
        let e_mu = mx / m_uni - 1.0;
        assert!((mx - my).abs() < 1e-9 * mx, "symmetry: {mx} vs {my}");
        eprintln!(
            "{ne:>3}×{ne:<3} | {e_wp:+.2e} | {e_mp:+.2e} | {e_wpa:+.2e} | {e_mpa:+.2e} | {e_wu:+.2e} | {e_mu:+.2e}"
        );
        last = [e_wp, e_mp, e_wpa, e_mpa, e_wu, e_mu];
    }
    // Converged mesh (80 × 80): every quantity within 1 %.
    for (i, e) in last.iter().enumerate() {
        assert!(e.abs() < 0.01, "quantity {i}: error {e:e}");
    }
}

#[test]
fn thick_plate_matches_the_mindlin_solution() {
    // Span/thickness 5, uniform load, hard simple supports: Mindlin's Navier
    // series W = q/(D k⁴) + q/(κ G h k²).
    let (a, h, q0) = (1.0, 0.2, 1.0e5);
    let sec = steel(h);
    let d = sec.bending_rigidity();
    let kgh = bridge_proc::shell::element::SHEAR_FACTOR * sec.g_pa() * h;
    let odd = |m: usize| if m % 2 == 1 { 1.0 } else { 0.0 };
    let uni = |m: usize, n: usize| 16.0 * q0 / (PI * PI * m as f64 * n as f64) * odd(m) * odd(n);
    let (w_m, m_m, _) = navier(a, a, d, sec.poisson, Some(kgh), 400, uni, a / 2.0, a / 2.0);
    let (w_k, _, _) = navier(a, a, d, sec.poisson, None, 400, uni, a / 2.0, a / 2.0);
    eprintln!(
        "thick plate: Mindlin/Kirchhoff centre deflection {:.4}",
        w_m / w_k
    );
    let mut errors = Vec::new();
    for ne in [10, 20, 40] {
        let m = rectangular(a, a, ne, ne, sec, Edges::SimplySupported, true);
        let centre = node_at(&m, a / 2.0, a / 2.0);
        let u = solve(&m, &pressure(&m, |_, _| q0));
        let w = -u[m.free_index[6 * centre + 2]];
        let (mx, _) = nodal_moments(&m, &u, centre);
        eprintln!(
            "{ne:>3}×{ne:<3} thick: w {:+.2e}, M {:+.2e}",
            w / w_m - 1.0,
            mx / m_m - 1.0
        );
        errors.push((w / w_m - 1.0, mx / m_m - 1.0));
    }
    let (ew, em) = *errors.last().unwrap();
    assert!(
        ew.abs() < 0.01 && em.abs() < 0.01,
        "thick plate: {ew:e}, {em:e}"
    );
    // And the shear deformation is really there: Kirchhoff is ≥ 10 % off.
    assert!(w_m / w_k > 1.1);
}

#[test]
fn plate_frequencies_match_the_closed_form() {
    // Thin simply supported 1 × 1.5 m plate (no repeated frequencies):
    // ω = π² (m²/a² + n²/b²) √(D/ρh), first six.
    let (a, b, h) = (1.0, 1.5, 0.005);
    let sec = steel(h);
    let m = rectangular(a, b, 40, 60, sec, Edges::SimplySupported, true);
    let mut exact: Vec<f64> = (1..6)
        .flat_map(|i| (1..6).map(move |j| (i, j)))
        .map(|(i, j)| {
            PI * PI
                * ((i * i) as f64 / (a * a) + (j * j) as f64 / (b * b))
                * (sec.bending_rigidity() / (sec.density_kgpm3 * h)).sqrt()
        })
        .collect();
    exact.sort_by(f64::total_cmp);
    let sym = m.system.symbolic().unwrap();
    let modes =
        bridge_proc::eigen::solve(&m.system, &sym, 0.0, bridge_proc::eigen::Request::lowest(6))
            .unwrap();
    for j in 0..6 {
        let w = modes.lambda[j].sqrt();
        let e = w / exact[j] - 1.0;
        eprintln!(
            "plate mode {}: {:.4} Hz, error {e:+.2e}, residual {:.1e}",
            j + 1,
            w / (2.0 * PI),
            modes.residuals[j]
        );
        assert!(e.abs() < 0.005, "mode {}: error {e:e}", j + 1);
        assert!(modes.residuals[j] < 1e-8);
    }
}
