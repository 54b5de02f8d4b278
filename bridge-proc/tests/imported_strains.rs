//! Imported modal models with surface strains: a simply supported plate's
//! analytic modes and modal strains, written by the test, imported and
//! loaded statically by a central point force, give the truncated Navier
//! series of the same modes to round-off and approach the converged series
//! as modes are added; a shell slab on girders exported with its nodal
//! strains and re-imported reports the shell model's own modal (no static
//! correction) point strains at grid nodes; strain points a file cannot
//! serve are refused, naming the key, the file and what it offers.

use bridge_proc::imported::{ModalDeck, StrainComponent};
use bridge_proc::Bridge;
use interfaces::{BridgeConfig, CoSimSlave, ContactLoads, DeckResponse, Ticks};
use serde_json::{json, Value};
use std::f64::consts::PI;
use std::path::{Path, PathBuf};

/// A bridge configuration from its `[bridge]` table and output points (by
/// serde, as a scenario gives them).
fn config(bridge: Value, points: Value, quasi_static: bool) -> BridgeConfig {
    serde_json::from_value(json!({
        "tables": { "bridge": bridge },
        "monitors_m": [],
        "quasi_static": quasi_static,
        "points": points,
    }))
    .expect("a bridge configuration")
}

fn temp_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("vbi-{name}-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// Point loads `(x, y, F down)` held from t = 0: the responses after `steps`
/// steps of `dt`, one `DeckResponse` per step.
fn hold(b: &mut Bridge, loads: &[(f64, f64, f64)], steps: usize, dt: f64) -> Vec<DeckResponse> {
    let mut l = ContactLoads {
        count: loads.len() as u32,
        ..ContactLoads::default()
    };
    for (i, &(x, y, f)) in loads.iter().enumerate() {
        l.points[i].x_m = x;
        l.points[i].y_m = y;
        l.force_down_n[i] = f;
    }
    let _ = b.enter_initialization_mode(Ticks::ZERO).unwrap();
    b.set_inputs(&l).unwrap();
    let _ = b.exit_initialization_mode().unwrap();
    let dt = Ticks::from_seconds(dt).unwrap();
    let mut t = Ticks::ZERO;
    let mut out = Vec::new();
    for _ in 0..steps {
        b.set_inputs(&l).unwrap();
        let _ = b.do_step(t, dt).unwrap();
        t = t.plus(dt);
        let mut o = DeckResponse::default();
        b.get_outputs(&mut o).unwrap();
        out.push(o);
    }
    out
}

// ------------------------------------------------------- the Navier plate

/// A simply supported rectangular plate on `0 ≤ x ≤ a`, `0 ≤ y' ≤ b`; on
/// the deck grid, station `s = x` and offset `y = y' − b/2`.
struct Plate {
    a: f64,
    b: f64,
    h: f64,
    d: f64,
    rho_h: f64,
}

impl Plate {
    fn new() -> Self {
        let (e, nu, rho, h) = (3.0e10, 0.2, 2500.0, 0.2);
        Self {
            a: 8.0,
            b: 5.0,
            h,
            d: e * h.powi(3) / (12.0 * (1.0 - nu * nu)),
            rho_h: rho * h,
        }
    }

    /// `(m, n)` of the modes up to m, n ≤ `max`, in ascending frequency.
    fn modes(&self, max: usize) -> Vec<(usize, usize)> {
        let mut v: Vec<(usize, usize)> = (1..=max)
            .flat_map(|m| (1..=max).map(move |n| (m, n)))
            .collect();
        v.sort_by(|p, q| self.omega(*p).total_cmp(&self.omega(*q)));
        v
    }

    fn k2(&self, (m, n): (usize, usize)) -> f64 {
        (m as f64 * PI / self.a).powi(2) + (n as f64 * PI / self.b).powi(2)
    }

    fn omega(&self, mn: (usize, usize)) -> f64 {
        self.k2(mn) * (self.d / self.rho_h).sqrt()
    }

    /// The modal file: every mode of `modes` on a `ns × nl` node grid, with
    /// the exact rotations and the four surface strains
    /// `ε_top = −(h/2) ∂²φ/∂x²`, `ε_bottom = +(h/2) ∂²φ/∂x²` (y likewise).
    fn deck(&self, modes: &[(usize, usize)], ns: usize, nl: usize) -> ModalDeck {
        let stations: Vec<f64> = (0..ns)
            .map(|k| self.a * k as f64 / (ns - 1) as f64)
            .collect();
        let offsets: Vec<f64> = (0..nl)
            .map(|g| self.b * g as f64 / (nl - 1) as f64 - self.b / 2.0)
            .collect();
        let grid = bridge_proc::deck::DeckGrid {
            stations_m: stations.clone(),
            offsets_m: offsets.clone(),
            radius_m: None,
        };
        let n = grid.nodes();
        let mut strains: [Option<Vec<Vec<f64>>>; 4] = Default::default();
        for c in StrainComponent::ALL {
            strains[c as usize] = Some(Vec::new());
        }
        let mut shapes = Vec::new();
        for &(m, nn) in modes {
            let (km, kn) = (m as f64 * PI / self.a, nn as f64 * PI / self.b);
            let mut q = vec![0.0; 3 * n];
            let mut e = vec![vec![0.0; n]; 4];
            for (g, &y) in offsets.iter().enumerate() {
                let yp = y + self.b / 2.0;
                for (k, &x) in stations.iter().enumerate() {
                    let node = grid.node(g, k);
                    // The mass-normalised shape (up positive) and its derivatives.
                    let c = 2.0 / (self.rho_h * self.a * self.b).sqrt();
                    let (sx, cx) = (km * x).sin_cos();
                    let (sy, cy) = (kn * yp).sin_cos();
                    let phi = c * sx * sy;
                    q[3 * node + bridge_proc::deck::W] = phi;
                    q[3 * node + bridge_proc::deck::TWIST] = c * sx * kn * cy;
                    q[3 * node + bridge_proc::deck::ROT_N] = -c * km * cx * sy;
                    // ∂²φ/∂x² = −km² φ, ∂²φ/∂y² = −kn² φ.
                    let (wxx, wyy) = (-km * km * phi, -kn * kn * phi);
                    e[StrainComponent::LongitudinalTop as usize][node] = -self.h / 2.0 * wxx;
                    e[StrainComponent::LongitudinalBottom as usize][node] = self.h / 2.0 * wxx;
                    e[StrainComponent::TransverseTop as usize][node] = -self.h / 2.0 * wyy;
                    e[StrainComponent::TransverseBottom as usize][node] = self.h / 2.0 * wyy;
                }
            }
            shapes.push(q);
            for (c, v) in e.into_iter().enumerate() {
                strains[c].as_mut().unwrap().push(v);
            }
        }
        ModalDeck {
            grid,
            supports_m: vec![0.0, self.a],
            frequencies_hz: modes
                .iter()
                .map(|&mn| self.omega(mn) / (2.0 * PI))
                .collect(),
            damping: vec![Some(0.0); modes.len()],
            shapes,
            strains,
            source: "analytic simply supported plate".into(),
        }
    }

    /// Navier series over `modes` for a downward point force `p` at
    /// `(x0, y0')`, at `(x, y')`: deflection (down positive), bottom
    /// longitudinal strain, top transverse strain (tension positive).
    fn navier(
        &self,
        modes: &[(usize, usize)],
        p: f64,
        (x0, y0): (f64, f64),
        (x, y): (f64, f64),
    ) -> (f64, f64, f64) {
        let (mut w, mut ex, mut ey) = (0.0, 0.0, 0.0);
        for &(m, n) in modes {
            let (km, kn) = (m as f64 * PI / self.a, n as f64 * PI / self.b);
            let amp = 4.0 * p / (self.a * self.b * self.d * self.k2((m, n)).powi(2))
                * (km * x0).sin()
                * (kn * y0).sin();
            let s = (km * x).sin() * (kn * y).sin();
            w += amp * s;
            // W down: ε_x,bottom = −(h/2) W_xx, ε_y,top = +(h/2) W_yy.
            ex += self.h / 2.0 * km * km * amp * s;
            ey -= self.h / 2.0 * kn * kn * amp * s;
        }
        (w, ex, ey)
    }
}

#[test]
fn imported_plate_modes_give_the_navier_series_of_their_strains() {
    let plate = Plate::new();
    let all = plate.modes(14);
    let kept = 150;
    let modes = &all[..kept];
    // A 0.5 m grid: the centre (4, 0) and the strain node (2, −1) are nodes.
    let file = plate.deck(modes, 17, 11);
    let dir = temp_dir("plate-strains");
    let p = 1.0e5;
    let (centre, node) = ((4.0, 0.0), (2.0, -1.0));
    let plate_yp = |(x, y): (f64, f64)| (x, y + plate.b / 2.0);
    let points = json!([
        { "name": "C", "station_m": centre.0, "offset_m": centre.1, "quantity": "deflection" },
        { "name": "N", "station_m": node.0, "offset_m": node.1, "quantity": "strain_longitudinal", "surface": "bottom" },
        { "name": "N", "station_m": node.0, "offset_m": node.1, "quantity": "strain_transverse", "surface": "top" },
        { "name": "M", "station_m": node.0, "offset_m": node.1, "quantity": "strain_longitudinal" },
    ]);
    let run = |path: &Path, count: usize| -> [f64; 4] {
        let c = config(
            json!({ "model": "imported-modes", "spans": [plate.a],
                    "modal_file": path.to_str().unwrap(), "modes": count }),
            points.clone(),
            true,
        );
        let mut b = Bridge::new(&c).unwrap();
        let info = b.info().points.clone();
        assert_eq!(info[1].unit, "");
        assert_eq!(info[1].sign, "tension positive");
        let out = hold(&mut b, &[(centre.0, centre.1, p)], 1, 0.01);
        let o = &out[0];
        // The deflection under the load equals the point's.
        assert!((o.deflection_m[0] - o.point_value[0]).abs() <= 1e-15 * o.deflection_m[0].abs());
        [
            o.point_value[0],
            o.point_value[1],
            o.point_value[2],
            o.point_value[3],
        ]
    };
    // Both layouts, bit for bit.
    let (json_path, csv_path) = (dir.join("plate.json"), dir.join("plate.csv"));
    file.write(&json_path).unwrap();
    file.write(&csv_path).unwrap();
    assert_eq!(run(&json_path, kept), run(&csv_path, kept));
    // The converged series (m, n ≤ 2000; its own change from m, n ≤ 1000
    // bounds its error, asserted small against the errors it measures).
    let square = |max: usize| -> Vec<(usize, usize)> {
        (1..=max)
            .flat_map(|m| (1..=max).map(move |n| (m, n)))
            .collect()
    };
    let conv = plate.navier(&square(2000), p, plate_yp(centre), plate_yp(centre));
    let conv_e = plate.navier(&square(2000), p, plate_yp(centre), plate_yp(node));
    let coarse_e = plate.navier(&square(1000), p, plate_yp(centre), plate_yp(node));
    let conv_w = plate.navier(&square(1000), p, plate_yp(centre), plate_yp(centre));
    let ref_err = [
        (conv.0 / conv_w.0 - 1.0).abs(),
        (conv_e.1 / coarse_e.1 - 1.0).abs(),
        (conv_e.2 / coarse_e.2 - 1.0).abs(),
    ];
    eprintln!("converged Navier series: w {:.6e} m, ε_x,bottom {:.6e}, ε_y,top {:.6e} (change from m, n ≤ 1000: {:.1e}, {:.1e}, {:.1e})",
        conv.0, conv_e.1, conv_e.2, ref_err[0], ref_err[1], ref_err[2]);
    // Every truncation 1…150: the import equals the series of its modes.
    let mut err = Vec::new();
    let mut worst = 0.0f64;
    for count in 1..=kept {
        let got = run(&json_path, count);
        let (w, _, _) = plate.navier(&modes[..count], p, plate_yp(centre), plate_yp(centre));
        let (_, ex, ey) = plate.navier(&modes[..count], p, plate_yp(centre), plate_yp(node));
        for (k, (g, t)) in [(got[0], w), (got[1], ex), (got[2], ey)]
            .into_iter()
            .enumerate()
        {
            worst = worst.max((g / t - 1.0).abs());
            assert!(
                (g / t - 1.0).abs() <= 1e-10,
                "{count} modes, quantity {k}: {g:e} vs the truncated series {t:e}"
            );
        }
        // A plate in pure bending: no strain at its mid-surface.
        assert!(
            got[3].abs() <= 1e-12 * got[1].abs(),
            "mid-surface {:e}",
            got[3]
        );
        err.push([
            (got[0] / conv.0 - 1.0).abs(),
            (got[1] / conv_e.1 - 1.0).abs(),
            (got[2] / conv_e.2 - 1.0).abs(),
        ]);
        if [1, 10, 100, kept].contains(&count) {
            eprintln!(
                "{count:>3} modes: w {:.6e} m, ε_x,bottom {:.6e}, ε_y,top {:.6e}; vs converged {:.2e} {:.2e} {:.2e}",
                got[0], got[1], got[2], err[count - 1][0], err[count - 1][1], err[count - 1][2]
            );
        }
    }
    eprintln!("1…{kept} modes: largest relative difference to the truncated series {worst:.1e}");
    // Convergence: the largest error of any truncation from N modes on
    // shrinks as N grows by decades (a point force's strain series converges
    // only conditionally: single truncations oscillate — ε_y,top is 10 % off
    // at 20 modes, 5 % at 4 — so the envelope is what decreases).
    let envelope = |from: usize, k: usize| err[from - 1..].iter().map(|e| e[k]).fold(0.0, f64::max);
    for k in 0..3 {
        let levels: Vec<f64> = [1, 10, 100, kept].iter().map(|&n| envelope(n, k)).collect();
        eprintln!(
            "quantity {k}: error envelope from 1, 10, 100, 150 modes on: {:?}",
            levels
                .iter()
                .map(|e| format!("{e:.2e}"))
                .collect::<Vec<_>>()
        );
        for w in levels.windows(2) {
            assert!(
                w[1] < w[0],
                "quantity {k}: envelope {levels:?} does not decrease"
            );
        }
        assert!(
            ref_err[k] < 0.1 * err[kept - 1][k],
            "the reference is converged well past the error it measures"
        );
    }
    // The deflection under the load is a series of positive terms: its error
    // decreases with every mode that loads the centre.
    assert!(err.windows(2).all(|e| e[1][0] <= e[0][0]));
    std::fs::remove_dir_all(&dir).unwrap();
}

// ------------------------------------------------------------- refusals

#[test]
fn strain_points_the_file_cannot_serve_are_refused() {
    let plate = Plate::new();
    let modes = plate.modes(3);
    let dir = temp_dir("strain-refusals");
    let mut no_strains = plate.deck(&modes, 9, 5);
    no_strains.strains = Default::default();
    let bare = dir.join("bare.json");
    no_strains.write(&bare).unwrap();
    let mut top_only = plate.deck(&modes, 9, 5);
    top_only.strains[StrainComponent::LongitudinalBottom as usize] = None;
    top_only.strains[StrainComponent::TransverseBottom as usize] = None;
    let top = dir.join("top.csv");
    top_only.write(&top).unwrap();
    let err = |path: &Path, point: Value| -> String {
        let c = config(
            json!({ "model": "imported-modes", "spans": [plate.a],
                    "modal_file": path.to_str().unwrap(), "modes": 9 }),
            json!([point]),
            false,
        );
        Bridge::new(&c).unwrap_err().to_string()
    };
    let e = err(
        &bare,
        json!({ "name": "S", "station_m": 2.0, "offset_m": 0.0, "quantity": "strain_transverse", "surface": "top" }),
    );
    assert!(e.contains("output.points[0].quantity"), "{e}");
    assert!(e.contains("bare.json"), "{e}");
    assert!(e.contains("has no surface strains"), "{e}");
    let e = err(
        &top,
        json!({ "name": "S", "station_m": 2.0, "offset_m": 0.0, "quantity": "strain_longitudinal", "surface": "bottom" }),
    );
    assert!(e.contains("output.points[0].surface"), "{e}");
    assert!(e.contains("top.csv"), "{e}");
    assert!(e.contains("needs `strain_longitudinal_bottom`"), "{e}");
    assert!(
        e.contains("it offers strain_longitudinal_top, strain_transverse_top"),
        "{e}"
    );
    // mid needs both faces.
    let e = err(
        &top,
        json!({ "name": "S", "station_m": 2.0, "offset_m": 0.0, "quantity": "strain_transverse" }),
    );
    assert!(
        e.contains("output.points[0].surface") && e.contains("strain_transverse_bottom"),
        "{e}"
    );
    let e = err(
        &top,
        json!({ "name": "S", "station_m": 2.0, "offset_m": 0.0, "quantity": "strain_transverse", "surface": "soffit" }),
    );
    assert!(
        e.contains("output.points[0].surface") && e.contains("soffit"),
        "{e}"
    );
    // Off the file's lines: no extrapolation.
    let e = err(
        &top,
        json!({ "name": "S", "station_m": 2.0, "offset_m": 2.6, "quantity": "strain_transverse", "surface": "top" }),
    );
    assert!(
        e.contains("output.points[0].offset_m") && e.contains("outermost lines"),
        "{e}"
    );
    // A surface on a deflection point is still refused.
    let e = err(
        &top,
        json!({ "name": "S", "station_m": 2.0, "offset_m": 0.0, "quantity": "deflection", "surface": "top" }),
    );
    assert!(e.contains("output.points[0].surface"), "{e}");
    // A misspelt strain column names the column.
    let text = std::fs::read_to_string(&top)
        .unwrap()
        .replace("strain_transverse_top", "strain_transvers_top");
    let bad = dir.join("bad.csv");
    std::fs::write(&bad, text).unwrap();
    let e = ModalDeck::read(&bad).unwrap_err();
    assert!(
        matches!(e, bridge_proc::imported::ImportError::Invalid { .. }),
        "{e}"
    );
    let e = e.to_string();
    assert!(
        e.contains("unknown column `strain_transvers_top`") && e.contains("bad.csv"),
        "{e}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

// ----------------------------------------------------- shell export round trip

#[test]
fn exported_shell_modes_reimport_with_the_shell_models_modal_strains() {
    // A 6 m slab on two girders 2 m apart, 0.25 m elements (1/8 of the slab
    // span: what a local strain point needs).
    let section = json!({ "e_pa": 3.45e10, "poisson": 0.2, "area_m2": 0.3,
        "i_vertical_m4": 0.02, "i_lateral_m4": 0.002, "torsion_constant_m4": 0.003,
        "mass_per_length_kgpm": 750.0 });
    let shell = json!({
        "model": "slab-on-girder", "spans": [6.0], "damping_ratio": 0.02,
        "solver": "modal", "static_correction": false,
        "shell": { "element_size_m": 0.25, "max_frequency_hz": 400.0, "max_modes": 40 },
        "slab_on_girder": { "deck_width_m": 4.0, "slab_thickness_m": 0.2,
            "girders": [
                { "offset_m": -1.0, "centroid_below_slab_m": 0.5, "section": section },
                { "offset_m": 1.0, "centroid_below_slab_m": 0.5, "section": section } ] }
    });
    // Grid nodes: on the deck between the girders, over a girder, and on
    // the cantilever.
    let points = json!([
        { "name": "A", "station_m": 3.0, "offset_m": 0.0, "quantity": "strain_transverse", "surface": "bottom" },
        { "name": "A", "station_m": 3.0, "offset_m": 0.0, "quantity": "strain_longitudinal", "surface": "bottom" },
        { "name": "B", "station_m": 3.0, "offset_m": 1.0, "quantity": "strain_transverse", "surface": "top" },
        { "name": "B", "station_m": 3.0, "offset_m": 1.0, "quantity": "strain_longitudinal", "surface": "top" },
        { "name": "C", "station_m": 1.5, "offset_m": 0.5, "quantity": "strain_longitudinal", "surface": "mid" },
        { "name": "D", "station_m": 2.0, "offset_m": -1.5, "quantity": "strain_transverse", "surface": "top" },
        { "name": "A", "station_m": 3.0, "offset_m": 0.0, "quantity": "deflection" },
    ]);
    let mut native = Bridge::new(&config(shell, points.clone(), false)).unwrap();
    let modal = native.modal_deck().expect("modal");
    assert_eq!(modal.strain_components().len(), 4);
    let dir = temp_dir("shell-export");
    let path = dir.join("slab.json");
    modal.write(&path).unwrap();
    let back = ModalDeck::read(&path).unwrap();
    assert_eq!(back.strains, modal.strains, "bit for bit");
    let count = modal.frequencies_hz.len();
    eprintln!(
        "exported {count} modes ({:.2}–{:.2} Hz) on {} lines × {} stations",
        modal.frequencies_hz[0],
        modal.frequencies_hz[count - 1],
        modal.grid.offsets_m.len(),
        modal.grid.stations_m.len()
    );
    let mut imported = Bridge::new(&config(
        json!({ "model": "imported-modes", "spans": [6.0], "modal_file": path.to_str().unwrap(),
                "modes": count, "damping_ratio": 0.02 }),
        points,
        false,
    ))
    .unwrap();
    // A wheel held at a grid node (3, 0.5) from rest: the dynamic modal
    // response, both models integrating the same modes.
    let load = [(3.0, 0.5, 5.0e4)];
    let a = hold(&mut native, &load, 60, 0.002);
    let b = hold(&mut imported, &load, 60, 0.002);
    let n = a[0].point_count as usize;
    assert_eq!(n, b[0].point_count as usize);
    for k in 0..n {
        let peak = a.iter().fold(0.0f64, |m, o| m.max(o.point_value[k].abs()));
        let diff = a.iter().zip(&b).fold(0.0f64, |m, (x, y)| {
            m.max((x.point_value[k] - y.point_value[k]).abs())
        });
        eprintln!(
            "point {k}: peak {peak:.4e}, largest difference {:.1e} of it",
            diff / peak
        );
        assert!(peak > 0.0);
        // At a grid node the file's value is the shell's own point
        // functional of each mode (interpolation is exact there) and the
        // frequencies go through Hz and back: round-off only.
        assert!(diff <= 1e-12 * peak, "point {k}: {diff:e} of {peak:e}");
    }
    std::fs::remove_dir_all(&dir).unwrap();
}
