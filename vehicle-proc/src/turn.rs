//! Steady turns: the lateral model ([`crate::lateral`]) coupled with the
//! vertical statics of the vehicle — the state a vehicle enters a curve in,
//! the crawl-speed state of the static reference, the steady-turn limits
//! (sliding, wheel lift-off), and the driver's closed-loop stability check.
//!
//! A steady turn is solved as a fixed point: the lateral equilibrium
//! (Newton) with the tyres at given normal loads, then the vertical static
//! equilibrium `K_tot z = K_t s + Q_transfer + Q_slope` under the load
//! transfer of the lateral forces, which gives new normal loads, until they
//! change by less than 1e-11 of the weight.

use interfaces::{Checker, LateralLimits, ParamError};
use nalgebra::DVector;

use crate::lateral::{Kinematics, LateralModel, SteadyFailure, SteerLaw, TyreState};
use crate::model::LinearVehicle;
use crate::params::{DriverModel, DriverParams};

/// The vertical statics of a vehicle: `K_tot` factorised.
#[derive(Debug)]
pub struct Statics<'a> {
    vehicle: &'a LinearVehicle,
    lu: nalgebra::LU<f64, nalgebra::Dyn, nalgebra::Dyn>,
    /// Vertical generalised force of the cross-slope (reduced), if θ ≠ 0.
    pub slope_force: Option<DVector<f64>>,
}

/// A steady turn with the vertical state that carries it.
#[derive(Clone, Debug, PartialEq)]
pub struct Turn {
    /// Lateral reduced coordinates.
    pub q: DVector<f64>,
    /// Tyres (slips, forces, steer).
    pub tyres: TyreState,
    /// Normal load per contact point, N.
    pub normal: Vec<f64>,
    /// Normal load per tyre, N.
    pub tyre_normal: Vec<f64>,
    /// Vertical state.
    pub z: DVector<f64>,
    /// Reduced vertical forces of the load transfer and the slope.
    pub vertical_forces: DVector<f64>,
}

/// `(1 − cos θ) g M r`: the vertical model is in equilibrium under `g`; on
/// a cross-slope only `g cos θ` acts normal to the road (`None` for θ = 0).
#[must_use]
pub fn slope_force(vehicle: &LinearVehicle, slope_rad: f64, gravity: f64) -> Option<DVector<f64>> {
    (slope_rad != 0.0 && vehicle.dofs() > 0)
        .then(|| (&vehicle.m * &vehicle.r_vertical) * ((1.0 - slope_rad.cos()) * gravity))
}

impl<'a> Statics<'a> {
    /// The statics of `vehicle` on a road with cross-slope `slope_rad`.
    #[must_use]
    pub fn new(vehicle: &'a LinearVehicle, slope_rad: f64, gravity: f64) -> Option<Self> {
        let (k_tot, _) = vehicle.with_tyres();
        Some(Self {
            vehicle,
            lu: k_tot.lu(),
            slope_force: slope_force(vehicle, slope_rad, gravity),
        })
    }

    /// Vertical equilibrium on surface `s` (per contact point, m, up) under
    /// the extra generalised forces `extra`: `(z, normal load per point)`.
    #[must_use]
    pub fn solve(&self, s: &[f64], extra: &DVector<f64>) -> (DVector<f64>, Vec<f64>) {
        let v = self.vehicle;
        let mut rhs = extra.clone();
        for (i, w) in v.wheels.iter().enumerate() {
            if let Some(d) = w.dof {
                rhs[d] += w.stiffness * s[i];
            }
        }
        let z = self
            .lu
            .solve(&rhs)
            .unwrap_or_else(|| DVector::zeros(v.dofs()));
        let n = v
            .wheels
            .iter()
            .enumerate()
            .map(|(i, w)| match w.dof {
                Some(d) => w.static_load_n + w.stiffness * (s[i] - z[d]),
                None => w.static_load_n,
            })
            .collect();
        (z, n)
    }
}

/// Normal load per tyre: the sum over its contact points.
#[must_use]
pub fn per_tyre(vehicle: &LinearVehicle, per_point: &[f64]) -> Vec<f64> {
    let mut t = Vec::new();
    per_tyre_into(vehicle, per_point, &mut t);
    t
}

/// [`per_tyre`] into `t` (overwritten).
pub fn per_tyre_into(vehicle: &LinearVehicle, per_point: &[f64], t: &mut Vec<f64>) {
    t.clear();
    t.resize(vehicle.tyres(), 0.0);
    for (w, &f) in vehicle.wheels.iter().zip(per_point) {
        t[w.tyre] += f;
    }
}

/// Reduced vertical forces of the load transfer of `tyres` with lateral
/// accelerations `qddf` (full), plus the slope force.
#[must_use]
pub fn vertical_forces(
    vehicle: &LinearVehicle,
    lm: &LateralModel,
    kin: &Kinematics,
    tyres: &TyreState,
    qddf: &DVector<f64>,
    slope: Option<&DVector<f64>>,
) -> DVector<f64> {
    let full = lm.vertical_forces(kin, &tyres.force, qddf);
    let t = vehicle
        .vertical_t
        .as_ref()
        .expect("a lateral model belongs to a 3-D truck");
    let mut q = t.tr_mul(&full);
    if let Some(s) = slope {
        q += s;
    }
    q
}

/// The steady turn of `kin` on surface `s`: with the driver's `law`, or
/// (`None`) held on the lane centreline with the steer free.
#[allow(clippy::too_many_arguments)]
pub fn steady_turn(
    lm: &LateralModel,
    statics: &Statics<'_>,
    kin: &Kinematics,
    law: Option<&SteerLaw>,
    s: &[f64],
    mu: f64,
    guess: Option<(&DVector<f64>, f64)>,
) -> Result<Turn, SteadyFailure> {
    let v = statics.vehicle;
    let n = v.dofs();
    let zero = DVector::zeros(n);
    let base = statics.slope_force.clone().unwrap_or_else(|| zero.clone());
    let (_, normal) = statics.solve(s, &base);
    let mut fz = per_tyre(v, &normal);
    let weight: f64 = fz.iter().sum::<f64>().abs().max(1.0);
    let zq = DVector::zeros(lm.dofs());
    let mut q_guess = guess.map_or_else(|| zq.clone(), |g| g.0.clone());
    let mut d_guess = guess.map_or(0.0, |g| g.1);
    let zero_acc = DVector::zeros(2 * lm.bodies.len());
    for _ in 0..80 {
        let (q, ty) = lm.steady(kin, law, 0.0, &fz, mu, false, (&q_guess, d_guess))?;
        let qv = vertical_forces(v, lm, kin, &ty, &zero_acc, statics.slope_force.as_ref());
        let (z, normal) = statics.solve(s, &qv);
        let fz_new = per_tyre(v, &normal);
        if let Some(i) = fz_new.iter().position(|&f| f <= 0.0) {
            return Err(SteadyFailure::LiftsOff(i));
        }
        let change = fz_new
            .iter()
            .zip(&fz)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        if change <= 1e-11 * weight {
            return Ok(Turn {
                q,
                tyre_normal: fz_new,
                tyres: ty,
                normal,
                z,
                vertical_forces: qv,
            });
        }
        fz = fz_new;
        d_guess = ty.steer;
        q_guess = q;
    }
    Err(SteadyFailure::NoSolution)
}

/// What a steady-turn failure means, in words.
#[must_use]
pub fn describe_failure(lm: &LateralModel, f: &SteadyFailure) -> String {
    let axle = |i: usize| {
        let t = &lm.tyres[i];
        (
            t.axle + 1,
            lm.bodies[t.body].name.clone(),
            if t.y >= 0.0 { "left" } else { "right" },
        )
    };
    match *f {
        SteadyFailure::Slides(i) => {
            let (a, b, _) = axle(i);
            format!("slides: the tyres of axle {a} ({b}) reach μ F_z")
        }
        SteadyFailure::LiftsOff(i) => {
            let (a, b, side) = axle(i);
            format!("rolls over: the {side} wheel of axle {a} ({b}) lifts off")
        }
        SteadyFailure::NoSolution => "slides: no steady turn exists".into(),
    }
}

/// The steady-turn limits on a flat road surface at curvature `kin.curvature`
/// (the lateral acceleration is scanned, the geometry kept).
#[must_use]
pub fn limits(
    lm: &LateralModel,
    statics: &Statics<'_>,
    kin: &Kinematics,
    mu: f64,
    cross_slope_pct: f64,
) -> LateralLimits {
    let flat = vec![0.0; statics.vehicle.wheels.len()];
    let g = interfaces::GRAVITY_MPS2;
    let mut out = [0.0; 2];
    let mut why = [String::new(), String::new()];
    for (k, dir) in [-1.0f64, 1.0].into_iter().enumerate() {
        let at = |a: f64| Kinematics {
            centripetal: a,
            ..*kin
        };
        let mut lo = 0.0;
        let mut fail = SteadyFailure::NoSolution;
        let mut good = match steady_turn(lm, statics, &at(0.0), None, &flat, mu, None) {
            Ok(t) => (t.q, t.tyres.steer),
            Err(e) => {
                why[k] = describe_failure(lm, &e);
                continue;
            }
        };
        let mut hi = dir * (1.5 * mu * g + kin.slope_gravity.abs() + 1.0);
        if steady_turn(lm, statics, &at(hi), None, &flat, mu, None).is_ok() {
            out[k] = hi;
            why[k] = "holds beyond the scanned range".into();
            continue;
        }
        while (hi - lo).abs() > 1e-4 {
            let mid = 0.5 * (lo + hi);
            match steady_turn(
                lm,
                statics,
                &at(mid),
                None,
                &flat,
                mu,
                Some((&good.0, good.1)),
            ) {
                Ok(t) => {
                    lo = mid;
                    good = (t.q, t.tyres.steer);
                }
                Err(e) => {
                    hi = mid;
                    fail = e;
                }
            }
        }
        out[k] = lo;
        why[k] = describe_failure(lm, &fail);
    }
    LateralLimits {
        friction: mu,
        cross_slope_pct,
        lateral_acceleration_mps2: out,
        reason: why,
    }
}

/// How many [`limits_kept`] answers a process keeps (oldest out first).
const KEPT_LIMITS: usize = 16;

/// [`limits`], kept per process for the last [`KEPT_LIMITS`] inputs: a
/// sweep's runs of one vehicle on one road share them (the scan is ≈ 40
/// steady turns, 3 % of a straight crossing), and a run's description is
/// built more than once (its model's, its static reference's). The key is
/// every input in `Debug` form, whose numbers are their shortest round-trip
/// digits: equal keys are equal inputs bit for bit.
#[must_use]
pub fn limits_kept(
    lm: &LateralModel,
    statics: &Statics<'_>,
    kin: &Kinematics,
    mu: f64,
    cross_slope_pct: f64,
) -> LateralLimits {
    use std::collections::VecDeque;
    use std::sync::Mutex;
    static KEPT: Mutex<VecDeque<(String, LateralLimits)>> = Mutex::new(VecDeque::new());
    let key = format!("{lm:?}|{statics:?}|{kin:?}|{mu:?}|{cross_slope_pct:?}");
    let found = KEPT
        .lock()
        .unwrap_or_else(std::sync::PoisonError::into_inner)
        .iter()
        .find(|(k, _)| *k == key)
        .map(|(_, l)| l.clone());
    if let Some(l) = found {
        return l;
    }
    let l = limits(lm, statics, kin, mu, cross_slope_pct);
    let mut kept = KEPT
        .lock()
        .unwrap_or_else(std::sync::PoisonError::into_inner);
    if kept.len() == KEPT_LIMITS {
        kept.pop_front();
    }
    kept.push_back((key, l.clone()));
    l
}

/// Checks that the driver stabilises the vehicle at the run's speed
/// (linearised closed loop, linear tyres); errors name `vehicle.driver.gain`.
#[must_use]
pub fn driver_check(lm: &LateralModel, kin: &Kinematics, driver: &DriverParams) -> Vec<ParamError> {
    let mut c = Checker::new("vehicle.driver");
    if driver.model == DriverModel::None || kin.speed.is_nan() || kin.speed <= 0.0 {
        return c.finish();
    }
    let worst = |d: &DriverParams| {
        let law = lm.steer_law(kin, d);
        let eig = lm.closed_loop_eigenvalues(kin, &law);
        let size = eig.iter().map(|&(r, i)| r.hypot(i)).fold(0.0, f64::max);
        let w = eig
            .iter()
            .copied()
            .max_by(|a, b| a.0.total_cmp(&b.0))
            .unwrap_or((0.0, 0.0));
        (w, w.0 > 1e-9 * (1.0 + size))
    };
    let ((re, im), unstable) = worst(driver);
    if unstable {
        // The stable range of gains at this preview time, on a log grid.
        let stable: Vec<f64> = (0..=100)
            .map(|i| 10f64.powf(-3.0 + 5.0 * f64::from(i) / 100.0))
            .filter(|&g| {
                let d = DriverParams {
                    gain: g,
                    ..driver.clone()
                };
                !worst(&d).1
            })
            .collect();
        let range = match (stable.first(), stable.last()) {
            (Some(a), Some(b)) => format!(
                "at preview_time_s = {} it is stable for gain ≈ {:.3} … {:.3}",
                driver.preview_time_s, a, b
            ),
            _ => format!(
                "no gain stabilises it at preview_time_s = {}: raise vehicle.driver.preview_time_s",
                driver.preview_time_s
            ),
        };
        c.fail(
            "gain",
            interfaces::validation::number(driver.gain),
            format!(
                "the closed loop of the driver and the vehicle at {:.2} m/s is unstable (eigenvalue {:.4} ± {:.4}i 1/s, {:.3} Hz); {range}",
                kin.speed,
                re,
                im.abs(),
                im.abs() / (2.0 * std::f64::consts::PI)
            ),
        );
    }
    c.finish()
}
