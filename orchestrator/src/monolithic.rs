//! Monolithic reference: the vehicle and the bridge assembled into one coupled
//! system per time step and solved directly (`vbi run --monolithic`).
//!
//! This is the classic coupled VBI formulation, written independently of the
//! slaves' step code: the vehicle's matrices (`LinearVehicle`) and the bridge's
//! (modes or full FE matrices, from `BeamBridge::formulation`) are combined
//! with the time-dependent contact terms at the wheel positions of `tₙ₊₁`, with
//! the same Newmark average-acceleration scheme. A converged partitioned run
//! must reproduce it to round-off; that is what the coupling tests check.
//!
//! Per step, with generalised bridge coordinates ξ (modal q or free DOFs u),
//! contact forces F (N, downward), and Newmark's `ż = a1 z − h_c`, `z̈ = a0 z − h_m`:
//!
//! ```text
//! vehicle:  K̂_v z = M_v h_m + C_v h_c + Σ eᵢ (Fᵢ − F_static,ᵢ)        K̂_v = K_v + a0 M_v + a1 C_v
//! bridge :  K̂_b ξ = M_b h_m + C_b h_c + Σ Pᵢ Fᵢ                      Pᵢ = shape of w at xᵢ
//! contact:  Fᵢ = F_static,ᵢ + k_t (rᵢ − wᵢ − z_w) + c_t (v r′ᵢ − ẇᵢ − ż_w)
//!           wᵢ = Pᵢᵀ ξ + Σ ρᵢⱼ Fⱼ,   ẇᵢ = Pᵢᵀ ξ̇ + v P′ᵢᵀ ξ + d/dt(residual) + v Σ ρ′ᵢⱼ Fⱼ
//! ```
//!
//! The vehicle and bridge blocks are eliminated (their effective stiffnesses
//! are constant) and the condensed `n_contacts × n_contacts` system in F is
//! solved by LU; ρ, ρ′ are the residual-flexibility (static correction) terms
//! of a truncated modal basis.

use std::time::Instant;

use bridge_proc::{BeamBridge, Formulation};
use interfaces::newmark::Newmark;
use interfaces::{BuildFailure, CoSimSlave, Ticks};
use nalgebra::{DMatrix, DVector};
use vehicle_proc::BuiltinVehicle;

use crate::observer::{History, MonitorSample, Observer, StepRecord};
use crate::run::{CouplingStats, RunError, RunOutcome, RunPlan};
use crate::scenario::Scenario;
use crate::transport::TransportError;

/// Bridge in generalised coordinates.
struct BridgeBlock {
    /// Free DOFs → ξ for output: `u = T ξ (+ corr)`.
    t: DMatrix<f64>,
    m: DMatrix<f64>,
    c: DMatrix<f64>,
    k: DMatrix<f64>,
    residual: Option<DMatrix<f64>>,
}

fn dense_shape(
    beam: &bridge_proc::beam::BeamModel,
    x: f64,
    n: usize,
) -> (DVector<f64>, DVector<f64>) {
    let mut v = DVector::zeros(n);
    let mut d = DVector::zeros(n);
    if let Some(loc) = beam.locate(x) {
        for k in 0..4 {
            if loc.dofs[k] != bridge_proc::beam::FIXED {
                v[loc.dofs[k]] += loc.n[k];
                d[loc.dofs[k]] += loc.dn[k];
            }
        }
    }
    (v, d)
}

/// Runs the scenario monolithically (in-process; no slaves, no iteration).
pub fn run_monolithic(s: &Scenario) -> Result<RunOutcome, RunError> {
    let started = Instant::now();
    let plan = RunPlan::new(s);
    if !s.output.points.is_empty() {
        return Err(RunError::Transport(TransportError::Build {
            role: "bridge",
            failure: BuildFailure {
                message: "--monolithic reports the headline monitor only; remove [[output.points]] (run partitioned for them)".into(),
                errors: Vec::new(),
            },
        }));
    }
    // The partitions decide whether their model exposes the equations: the
    // planar beam and the built-in (linear) vehicles do.
    let bridge = BeamBridge::new(&plan.bridge).map_err(|e| {
        let failure = match e {
            bridge_proc::BuildError::Model(_) => BuildFailure {
                message: format!(
                    "--monolithic assembles the planar beam only; 3-D and imported bridges run partitioned (compare them with `bridge.solver = \"direct\"`), not `{}`",
                    s.bridge.model
                ),
                errors: Vec::new(),
            },
            other => other.into(),
        };
        RunError::Transport(TransportError::Build {
            role: "bridge",
            failure,
        })
    })?;
    let vehicle_slave = BuiltinVehicle::new(&plan.vehicle).map_err(|e| {
        let failure = match e {
            vehicle_proc::BuildError::Fmu(_) => BuildFailure {
                message: "--monolithic assembles built-in vehicles only; an FMU's equations are not available".into(),
                errors: Vec::new(),
            },
            other => other.into(),
        };
        RunError::Transport(TransportError::Build {
            role: "vehicle",
            failure,
        })
    })?;
    let road = vehicle_slave.road();
    let veh = vehicle_slave.model();
    let beam = bridge.beam();
    let nf = beam.n_free;
    let block = match bridge.formulation() {
        Formulation::Modal {
            modes,
            count,
            damping_ratio,
            residual_flexibility,
        } => {
            let om = &modes.omega[..count];
            BridgeBlock {
                t: modes.shapes.columns(0, count).into_owned(),
                m: DMatrix::identity(count, count),
                c: DMatrix::from_diagonal(&DVector::from_iterator(
                    count,
                    om.iter().map(|w| 2.0 * damping_ratio * w),
                )),
                k: DMatrix::from_diagonal(&DVector::from_iterator(count, om.iter().map(|w| w * w))),
                residual: residual_flexibility,
            }
        }
        Formulation::Direct { damping } => BridgeBlock {
            t: DMatrix::identity(nf, nf),
            m: beam.m.clone(),
            c: damping,
            k: beam.k.clone(),
            residual: None,
        },
        Formulation::Static => {
            return Err(RunError::Slave(interfaces::SlaveError::InvalidInput(
                "the monolithic reference needs a dynamic bridge solver (modal or direct)".into(),
            )))
        }
    };
    let nb = block.m.nrows();
    let nv = veh.dofs();
    let nc = veh.wheels.len();
    let (k_tot, _) = veh.with_tyres();
    let v = plan.vehicle.speed_mps;
    let front = |tick: Ticks| plan.vehicle.front_axle_start_m + v * tick.as_seconds();
    let monitor = plan.bridge.monitors_m[0];
    let dt = plan.step.as_seconds();
    let nm = Newmark::average_acceleration(dt);

    // Vehicle state and its constant effective stiffness with influence columns.
    let (mut z, mut zd, mut zdd) = (DVector::zeros(nv), DVector::zeros(nv), DVector::zeros(nv));
    let kv_hat = (&veh.k + &veh.m * nm.a0 + &veh.c * nm.a1).cholesky();
    let z_cols: Vec<DVector<f64>> = veh
        .wheels
        .iter()
        .map(|w| match (w.dof, &kv_hat) {
            (Some(d), Some(ch)) => {
                let mut e = DVector::zeros(nv);
                e[d] = 1.0;
                ch.solve(&e)
            }
            _ => DVector::zeros(nv),
        })
        .collect();
    // Bridge state.
    let (mut xi, mut xid) = (DVector::zeros(nb), DVector::zeros(nb));
    let kb_hat = (&block.k + &block.m * nm.a0 + &block.c * nm.a1)
        .cholesky()
        .ok_or_else(|| {
            RunError::Slave(interfaces::SlaveError::Fatal(
                "bridge effective stiffness singular".into(),
            ))
        })?;
    let mut corr = DVector::zeros(nf);

    let points = |tick: Ticks| -> Vec<(f64, f64, f64, f64)> {
        veh.wheels
            .iter()
            .map(|w| {
                let x = front(tick) + w.offset_x_m;
                let (r, dr) = road.elevation_and_slope(x, w.y_m);
                (x, w.y_m, r, dr)
            })
            .collect()
    };
    let physical = |xi: &DVector<f64>, corr: &DVector<f64>| -> DVector<f64> {
        let mut u = &block.t * xi;
        if block.residual.is_some() {
            u += corr;
        }
        u
    };

    // Initialization (mirrors the slaves): vehicle in static equilibrium on
    // the road, deck at rest and unloaded.
    let pts = points(Ticks::ZERO);
    let mut stiff = DVector::zeros(nv);
    for (i, w) in veh.wheels.iter().enumerate() {
        if let Some(d) = w.dof {
            stiff[d] += w.stiffness * pts[i].2;
        }
    }
    if nv > 0 && stiff.iter().any(|&x| x != 0.0) {
        z = k_tot
            .clone()
            .lu()
            .solve(&stiff)
            .expect("vehicle stiffness with tyres is regular");
    }
    let mut f = DVector::zeros(nc);
    for (i, w) in veh.wheels.iter().enumerate() {
        f[i] = match w.dof {
            None => w.static_load_n,
            Some(d) => {
                w.static_load_n + w.stiffness * (pts[i].2 - z[d]) + w.damping * (v * pts[i].3)
            }
        };
    }
    let mut load = DVector::zeros(nf);
    for (i, p) in pts.iter().enumerate() {
        beam.add_point_load(load.as_mut_slice(), p.0, f[i]);
    }
    let mut xidd = block
        .m
        .clone()
        .cholesky()
        .expect("bridge mass positive definite")
        .solve(&(block.t.transpose() * &load));
    if let Some(r) = &block.residual {
        corr = r * &load;
    }
    if nv > 0 {
        let mut exc = DVector::zeros(nv);
        for (i, w) in veh.wheels.iter().enumerate() {
            if let Some(d) = w.dof {
                exc[d] += w.stiffness * pts[i].2 + w.damping * v * pts[i].3;
            }
        }
        zdd = veh
            .m
            .clone()
            .cholesky()
            .expect("vehicle mass positive definite")
            .solve(&(exc - &k_tot * &z));
    }
    let mut history = History::default();
    let record =
        |tick: Ticks, z: &DVector<f64>, zdd: &DVector<f64>, u: &DVector<f64>, f: &DVector<f64>| {
            let (b, pitch) = veh.body.map_or((None, None), |(b, p)| (Some(b), p));
            StepRecord {
                t: tick.as_seconds(),
                vehicle_x: front(tick),
                deflection_m: beam
                    .locate(monitor)
                    .map_or(0.0, |l| l.field(u.as_slice()).value),
                moment_nm: beam.moment_at(u.as_slice(), monitor),
                contact_force_n: f.iter().sum(),
                body_displacement_m: b.map_or(0.0, |b| z[b]),
                body_acceleration_mps2: b.map_or(0.0, |b| zdd[b]),
                body_pitch_rad: pitch.map_or(0.0, |p| z[p]),
                body_roll_rad: veh.body_roll_dof().map_or(0.0, |r| z[r]),
                // The monolithic solver couples vertical models only.
                body_lateral_acceleration_mps2: 0.0,
                body_yaw_rate_radps: 0.0,
                lateral_offset_m: 0.0,
                steer_angle_rad: 0.0,
                seat_acceleration_mps2: [
                    0.0,
                    0.0,
                    veh.seat.as_ref().map_or(0.0, |s| s.row_z.dot(zdd)),
                ],
                iterations: 0,
                residual: 0.0,
                monitors: {
                    let mut m = MonitorSample {
                        count: 1,
                        ..MonitorSample::default()
                    };
                    m.deflection_m[0] = beam
                        .locate(monitor)
                        .map_or(0.0, |l| l.field(u.as_slice()).value);
                    m.moment_nm[0] = beam.moment_at(u.as_slice(), monitor);
                    let r = beam.reactions(u.as_slice());
                    m.reactions = r.len().min(interfaces::MAX_MONITORS);
                    m.reaction_n[..m.reactions].copy_from_slice(&r[..m.reactions]);
                    m
                },
            }
        };
    let ntyres = veh.tyres();
    let per_tyre = |f: &DVector<f64>| -> Vec<f64> {
        let mut t = vec![0.0; ntyres];
        for (w, x) in veh.wheels.iter().zip(f.iter()) {
            t[w.tyre] += x;
        }
        t
    };
    let mut tyre_forces = vec![per_tyre(&f)];
    history.observe(&record(Ticks::ZERO, &z, &zdd, &physical(&xi, &corr), &f));

    for n in 0..plan.steps {
        let tick = Ticks((n + 1) * plan.step.0);
        let pts = points(tick);
        // History terms.
        let (mut hmz, mut hcz) = (DVector::zeros(nv), DVector::zeros(nv));
        for i in 0..nv {
            (hmz[i], hcz[i]) = nm.history(z[i], zd[i], zdd[i]);
        }
        let (mut hmb, mut hcb) = (DVector::zeros(nb), DVector::zeros(nb));
        for i in 0..nb {
            (hmb[i], hcb[i]) = nm.history(xi[i], xid[i], xidd[i]);
        }
        let mut z0 = DVector::zeros(nv);
        if let Some(ch) = &kv_hat {
            let mut rhs = &veh.m * &hmz + &veh.c * &hcz;
            for w in &veh.wheels {
                if let Some(d) = w.dof {
                    rhs[d] -= w.static_load_n;
                }
            }
            z0 = ch.solve(&rhs);
        }
        let xi0 = kb_hat.solve(&(&block.m * &hmb + &block.c * &hcb));
        // Shapes at the contact points.
        let mut p = Vec::with_capacity(nc);
        let mut pd = Vec::with_capacity(nc);
        let mut nvec = Vec::with_capacity(nc);
        let mut ndvec = Vec::with_capacity(nc);
        for q in &pts {
            let (nn, nd) = dense_shape(beam, q.0, nf);
            p.push(block.t.tr_mul(&nn));
            pd.push(block.t.tr_mul(&nd));
            nvec.push(nn);
            ndvec.push(nd);
        }
        let xi_cols: Vec<DVector<f64>> = p.iter().map(|pj| kb_hat.solve(pj)).collect();
        let r_cols: Option<Vec<DVector<f64>>> = block
            .residual
            .as_ref()
            .map(|r| nvec.iter().map(|nn| r * nn).collect());
        // Condensed system G F = b.
        let mut g = DMatrix::zeros(nc, nc);
        let mut b = DVector::zeros(nc);
        for (i, w) in veh.wheels.iter().enumerate() {
            g[(i, i)] = 1.0;
            let Some(di) = w.dof else {
                b[i] = w.static_load_n;
                continue;
            };
            let (kt, ct) = (w.stiffness, w.damping);
            let (r, dr) = (pts[i].2, pts[i].3);
            let cn = nvec[i].dot(&corr);
            let w0 = p[i].dot(&xi0);
            let wd0 = nm.a1 * p[i].dot(&xi0) - p[i].dot(&hcb) + v * pd[i].dot(&xi0)
                - if r_cols.is_some() { cn / dt } else { 0.0 };
            let zw0 = z0[di];
            let zwd0 = nm.a1 * z0[di] - hcz[di];
            b[i] = w.static_load_n + kt * r + ct * v * dr - kt * (w0 + zw0) - ct * (wd0 + zwd0);
            for j in 0..nc {
                let mut wij = p[i].dot(&xi_cols[j]);
                let mut wdij = nm.a1 * wij + v * pd[i].dot(&xi_cols[j]);
                if let Some(rc) = &r_cols {
                    let rho = nvec[i].dot(&rc[j]);
                    let rho_d = ndvec[i].dot(&rc[j]);
                    wij += rho;
                    wdij += rho / dt + v * rho_d;
                }
                let zij = z_cols[j][di];
                let zdij = nm.a1 * zij;
                g[(i, j)] += kt * (wij + zij) + ct * (wdij + zdij);
            }
        }
        f = g.lu().solve(&b).ok_or_else(|| {
            RunError::Slave(interfaces::SlaveError::Fatal(format!(
                "singular coupled system at step {}",
                n + 1
            )))
        })?;
        if vehicle_slave.separation() && f.iter().any(|&x| x < 0.0) {
            return Err(RunError::Slave(interfaces::SlaveError::Fatal(format!(
                "a tyre would pull on the deck at step {} (t = {:.6} s): the monolithic reference is linear; \
                 set contact.separation = false to compare a case where wheels leave the deck",
                n + 1,
                tick.as_seconds()
            ))));
        }
        // Back-substitution and Newmark updates.
        let mut z_new = z0;
        for j in 0..nc {
            z_new.axpy(f[j], &z_cols[j], 1.0);
        }
        let mut xi_new = xi0;
        for j in 0..nc {
            xi_new.axpy(f[j], &xi_cols[j], 1.0);
        }
        for i in 0..nv {
            (zd[i], zdd[i]) = nm.update(z[i], zd[i], zdd[i], z_new[i]);
        }
        z = z_new;
        for i in 0..nb {
            (xid[i], xidd[i]) = nm.update(xi[i], xid[i], xidd[i], xi_new[i]);
        }
        xi = xi_new;
        if let Some(rc) = &r_cols {
            let mut c = DVector::zeros(nf);
            for j in 0..nc {
                c.axpy(f[j], &rc[j], 1.0);
            }
            corr = c;
        }
        history.observe(&record(tick, &z, &zdd, &physical(&xi, &corr), &f));
        tyre_forces.push(per_tyre(&f));
    }
    let steps = plan.steps;
    Ok(RunOutcome {
        history,
        coupling: CouplingStats {
            scheme: "monolithic".into(),
            acceleration: "none".into(),
            predictor: "none".into(),
            measure: "direct solve of the coupled system".into(),
            iterations_total: steps,
            iterations_max: 1,
            iterations_mean: 1.0,
            max_ratio_to_limit: 0.0,
            converged: true,
            warnings: Vec::new(),
            ..CouplingStats::default()
        },
        vehicle: vehicle_slave.info().clone(),
        bridge: bridge.info().clone(),
        failure: None,
        wall_time_s: started.elapsed().as_secs_f64(),
        iteration_log: Vec::new(),
        convergence_log: Vec::new(),
        measure_names: Vec::new(),
        airborne_steps: Vec::new(),
        min_contact_force_n: f64::NAN,
        tyre_forces,
        tyre_horizontal: Vec::new(),
    })
}
