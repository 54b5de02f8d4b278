//! One coupled crossing: set-up from a scenario, the time loop, the static
//! reference and the impact factor.

use std::time::Instant;

use interfaces::{
    BridgeConfig, BridgeDescription, ContactLoads, DeckResponse, SlaveError, Ticks, VehicleConfig,
    VehicleDescription, GRAVITY_MPS2,
};
use serde::Serialize;

use crate::coupling::{Coupler, CouplingError};
use crate::observer::{History, MonitorSample, Observer, StepRecord};
use crate::scenario::Scenario;
use crate::transport::{self, ShmOptions, Slaves, TransportError, TransportKind};

/// A failed run.
#[derive(thiserror::Error, Debug)]
pub enum RunError {
    /// The slaves could not be created.
    #[error(transparent)]
    Transport(#[from] TransportError),
    /// The coupling failed (non-convergence or a slave error).
    #[error(transparent)]
    Coupling(#[from] CouplingError),
    /// The static reference solve failed.
    #[error("static reference: {0}")]
    Static(SlaveError),
    /// A direct slave call (outside the coupled time loop) failed.
    #[error("slave call failed: {0}")]
    Slave(SlaveError),
}

/// The slave configurations and the time grid of a scenario.
#[derive(Clone, Debug, PartialEq)]
pub struct RunPlan {
    /// Vehicle slave configuration.
    pub vehicle: VehicleConfig,
    /// Bridge slave configuration.
    pub bridge: BridgeConfig,
    /// Step, ticks.
    pub step: Ticks,
    /// Number of steps.
    pub steps: u64,
    /// Monitor whose deflection and moment are the headline response:
    /// `output.girder` of a 3-D model, or `None` = the governing girder (the
    /// largest static deflection; see [`headline_monitor`]). 0 for the beam.
    pub output_monitor: Option<usize>,
    /// Keep the per-step and per-iteration convergence logs
    /// ([`RunOutcome::iteration_log`], [`RunOutcome::convergence_log`]) that
    /// `vbi run --diagnostics` writes; off by default (a sweep or a plain
    /// run would allocate them every step only to drop them).
    pub diagnostics: bool,
    /// Keep each record's per-tyre forces ([`RunOutcome::tyre_forces`],
    /// [`RunOutcome::tyre_horizontal`]: history.csv's tyre columns); on by
    /// default. A sweep writes no history and turns them off (a few small
    /// vectors per step and run; the airborne counts are kept either way).
    pub tyre_logs: bool,
}

impl RunPlan {
    /// Derives the plan from a validated scenario.
    #[must_use]
    pub fn new(s: &Scenario) -> Self {
        let step = Ticks::from_seconds(s.run.time_step).expect("validated time step");
        let steps = (s.duration_s() / step.as_seconds()).ceil().max(1.0) as u64;
        let start = -s.run.approach_length;
        let travelled = s.run.speed_mps() * steps as f64 * step.as_seconds();
        let wheelbase = s.vehicle_length_m();
        Self {
            vehicle: VehicleConfig {
                tables: s.vehicle_tables.clone(),
                base_dir: s.base_dir_text(),
                speed_mps: s.run.speed_mps(),
                front_axle_start_m: start,
                gravity_mps2: GRAVITY_MPS2,
                path_m: [start - wheelbase - 0.5, start + travelled + 0.5],
                lane_offset_m: s.run.lane_offset_m,
                path: s.path(),
            },
            bridge: BridgeConfig {
                tables: s.bridge_tables.clone(),
                base_dir: s.base_dir_text(),
                monitors_m: vec![s.output_point_m()],
                lane_offset_m: s.run.lane_offset_m,
                quasi_static: false,
                points: s.output.points.clone(),
            },
            step,
            steps,
            output_monitor: s.output_girder(),
            diagnostics: false,
            tyre_logs: true,
        }
    }
}

/// Coupling statistics of a run.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct CouplingStats {
    /// `implicit` | `explicit`.
    pub scheme: String,
    /// Acceleration used.
    pub acceleration: String,
    /// Predictor of each step's first iterate: `linear` | `constant`
    /// (`none` for the monolithic reference).
    pub predictor: String,
    /// Convergence measure used.
    pub measure: String,
    /// Sum of iterations over all steps.
    pub iterations_total: u64,
    /// Most iterations in one step.
    pub iterations_max: usize,
    /// Mean iterations per step.
    pub iterations_mean: f64,
    /// Per convergence measure: which criterion accepted each step and the
    /// worst measured quantity relative to that criterion's bound — a proof
    /// of convergence a reader can check (every ratio ≤ 1).
    pub measures: Vec<MeasureStats>,
    /// The largest measured quantity relative to the bound of the criterion
    /// that accepted it, over every measure and accepted step (≤ 1 when every
    /// step converged by its criteria; an unmet measure counts with its value
    /// relative to its limit). Explicit coupling does not iterate: there it
    /// measures the one-pass mismatch.
    pub max_ratio_to_limit: f64,
    /// Steps accepted without convergence (`accept-with-warning`).
    pub unconverged_steps: u64,
    /// Window halvings by `retry-smaller-step`.
    pub step_retries: u64,
    /// Steps that needed more than half of `max_iterations` (and more than 10).
    pub slow_steps: u64,
    /// Whether every step converged.
    pub converged: bool,
    /// Warnings raised by the slaves (first 20).
    pub warnings: Vec<String>,
}

/// The record of one convergence measure over a run.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct MeasureStats {
    /// The measure (kind, data, limit, floor).
    pub measure: String,
    /// Accepted steps at which its value met its limit.
    pub accepted_by_limit: u64,
    /// … at which its absolute update met the floor instead (the data ≈ 0).
    pub accepted_by_floor: u64,
    /// … at which it was not met (the step was accepted by a measure that
    /// `suffices`, by `accept-with-warning`, or is explicit).
    pub unmet: u64,
    /// Worst value / limit over the steps it met its limit.
    pub worst_ratio_to_limit: f64,
    /// Worst absolute update / floor over the steps it met its floor.
    pub worst_ratio_to_floor: f64,
}

/// What a dynamic run produced (also when it failed part-way).
#[derive(Debug)]
pub struct RunOutcome {
    /// Accepted steps, the initial state first.
    pub history: History,
    /// Coupling statistics.
    pub coupling: CouplingStats,
    /// The vehicle's description.
    pub vehicle: VehicleDescription,
    /// The bridge's description.
    pub bridge: BridgeDescription,
    /// Why the run stopped early, if it did.
    pub failure: Option<CouplingError>,
    /// Wall time of the time loop, s.
    pub wall_time_s: f64,
    /// Per step: (step, t, iterations, final measure values); empty unless
    /// [`RunPlan::diagnostics`].
    pub iteration_log: Vec<(u64, f64, usize, Vec<f64>)>,
    /// Per iteration: (step, iteration, measure values); empty unless
    /// [`RunPlan::diagnostics`].
    pub convergence_log: Vec<(u64, usize, Vec<f64>)>,
    /// Names of the measures.
    pub measure_names: Vec<String>,
    /// Per tyre: accepted steps during which no point of it touched the deck.
    pub airborne_steps: Vec<u64>,
    /// Smallest contact force of any point over the run, N.
    pub min_contact_force_n: f64,
    /// Per record: contact force of each tyre (sum over its patch points), N.
    pub tyre_forces: Vec<Vec<f64>>,
    /// Per record: the horizontal forces and slip angle of each tyre; empty
    /// for a vehicle without lateral forces.
    pub tyre_horizontal: Vec<TyreHorizontal>,
}

/// The horizontal contact quantities of every tyre at one record.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct TyreHorizontal {
    /// Lateral force on the deck (sum over the tyre's patch points), N, + left.
    pub lateral_n: Vec<f64>,
    /// Longitudinal force on the deck (sum over its points), N, + forward.
    pub longitudinal_n: Vec<f64>,
    /// Slip angle, rad (the tyre's; every point of a patch has it).
    pub slip_angle_rad: Vec<f64>,
}

impl TyreHorizontal {
    /// The horizontal quantities of `tyres` tyres from the accepted loads.
    #[must_use]
    pub fn of(loads: &interfaces::ContactLoads, tyres: usize) -> Self {
        let mut slip = vec![0.0; tyres];
        let n = loads.count as usize;
        for (p, &a) in loads.points().iter().zip(&loads.slip_angle_rad[..n]).rev() {
            // Reversed, so the first point of each tyre is written last.
            if let Some(t) = slip.get_mut(p.wheel_id as usize) {
                *t = a;
            }
        }
        Self {
            lateral_n: per_tyre(loads, loads.lateral_forces(), tyres),
            longitudinal_n: per_tyre(loads, loads.longitudinal_forces(), tyres),
            slip_angle_rad: slip,
        }
    }
}

/// Contact force per tyre (sum over its points), N.
#[must_use]
pub fn tyre_forces(loads: &interfaces::ContactLoads, tyres: usize) -> Vec<f64> {
    per_tyre(loads, loads.forces(), tyres)
}

fn per_tyre(loads: &interfaces::ContactLoads, values: &[f64], tyres: usize) -> Vec<f64> {
    let mut f = vec![0.0; tyres];
    for (p, &x) in loads.points().iter().zip(values) {
        if let Some(t) = f.get_mut(p.wheel_id as usize) {
            *t += x;
        }
    }
    f
}

impl RunOutcome {
    /// Fraction of the accepted steps each tyre was off the deck.
    #[must_use]
    pub fn airborne_fraction(&self) -> Vec<f64> {
        let steps = self.history.records.len().saturating_sub(1).max(1) as f64;
        self.airborne_steps
            .iter()
            .map(|&a| a as f64 / steps)
            .collect()
    }
}

/// Per-tyre airborne bookkeeping from the accepted loads.
fn tally_contact(
    loads: &interfaces::ContactLoads,
    tyres: usize,
    airborne: &mut [u64],
    min_force: &mut f64,
) {
    let mut touching = vec![false; tyres];
    for (p, &f) in loads.points().iter().zip(loads.forces()) {
        if f > 0.0 {
            if let Some(t) = touching.get_mut(p.wheel_id as usize) {
                *t = true;
            }
        }
        *min_force = min_force.min(f);
    }
    for (a, t) in airborne.iter_mut().zip(touching) {
        if !t {
            *a += 1;
        }
    }
}

/// One window, halved recursively on non-convergence if the policy says so.
fn advance(
    coupler: &mut Coupler,
    slaves: &mut Slaves,
    policy: &crate::coupling::CouplingParams,
    index: u64,
    current: Ticks,
    step: Ticks,
    depth: usize,
) -> Result<crate::coupling::StepReport, CouplingError> {
    use crate::coupling::NonConvergence;
    match coupler.step(
        slaves.vehicle.as_mut(),
        slaves.bridge.as_mut(),
        slaves.relay.as_ref(),
        index,
        current,
        step,
    ) {
        Err(CouplingError::NotConverged { .. })
            if policy.on_nonconvergence == NonConvergence::RetrySmallerStep
                && depth < policy.max_step_halvings
                && step.0 % 2 == 0 =>
        {
            coupler.roll_back(
                slaves.vehicle.as_mut(),
                slaves.bridge.as_mut(),
                index,
                current,
            )?;
            let half = Ticks(step.0 / 2);
            let a = advance(coupler, slaves, policy, index, current, half, depth + 1)?;
            let b = advance(
                coupler,
                slaves,
                policy,
                index,
                current.plus(half),
                half,
                depth + 1,
            )?;
            let mut r = b.clone();
            r.iterations = a.iterations + b.iterations;
            r.retries = 1 + a.retries + b.retries;
            r.history = a.history.into_iter().chain(b.history).collect();
            r.warnings = a.warnings.into_iter().chain(b.warnings).collect();
            r.accepted_unconverged |= a.accepted_unconverged;
            Ok(r)
        }
        other => other,
    }
}

/// A finished crossing: the dynamic run, its quasi-static reference and the
/// impact factors at the headline monitor — the one post-processing every
/// caller (`vbi run`, sweeps, reports) shares.
#[derive(Debug)]
pub struct Crossing {
    /// The plan it ran.
    pub plan: RunPlan,
    /// The dynamic run (its `failure` says if it stopped early).
    pub outcome: RunOutcome,
    /// The static reference at every record (shared: a sweep's runs of
    /// one speed have the same one).
    pub stat: StaticPass,
    /// The steady-turn reference at every record (a steering vehicle on a
    /// curved path): the quasi-static response to the steady turn at the
    /// run speed, centripetal load and load transfer included.
    pub steady: Option<StaticPass>,
    /// Peaks and impact factors at the headline monitor.
    pub impact: ImpactFactor,
    /// The headline monitor (the governing girder of a 3-D bridge unless
    /// `output.girder` is given).
    pub headline: usize,
}

/// Static reference and impact factors of a dynamic run of `s`.
pub fn postprocess(s: &Scenario, outcome: RunOutcome) -> Result<Crossing, RunError> {
    let plan = RunPlan::new(s);
    let stat = static_reference(&plan, &outcome.vehicle, &outcome.history.records)?;
    let steady = steady_turn_reference(&plan, &outcome.vehicle, &outcome.history.records)?;
    let impact = ImpactFactor::compute(&outcome.history.records, &stat, &plan);
    let headline = headline_monitor(&plan, &stat);
    Ok(Crossing {
        plan,
        outcome,
        stat,
        steady,
        impact,
        headline,
    })
}

/// Runs the crossing over `transport` and post-processes it ([`postprocess`]).
pub fn cross(
    s: &Scenario,
    transport: TransportKind,
    opts: &ShmOptions,
) -> Result<Crossing, RunError> {
    postprocess(s, run(s, transport, opts)?)
}

/// The descriptions of the instantiated slaves (in this process): the
/// vehicle's static loads and the bridge's frequencies included.
pub fn describe_instantiated(
    s: &Scenario,
) -> Result<(VehicleDescription, BridgeDescription), RunError> {
    let plan = RunPlan::new(s);
    let slaves = transport::connect(
        TransportKind::Inproc,
        &plan.vehicle,
        &plan.bridge,
        &ShmOptions::default(),
    )?;
    Ok((slaves.vehicle.info().clone(), slaves.bridge.info().clone()))
}

/// Connects the slaves over `transport` and runs the crossing.
pub fn run(
    s: &Scenario,
    transport: TransportKind,
    opts: &ShmOptions,
) -> Result<RunOutcome, RunError> {
    run_planned(s, &RunPlan::new(s), transport, opts)
}

/// As [`run`], with a plan derived from `s` and adjusted by the caller
/// (e.g. [`RunPlan::tyre_logs`] off in a sweep).
pub fn run_planned(
    s: &Scenario,
    plan: &RunPlan,
    transport: TransportKind,
    opts: &ShmOptions,
) -> Result<RunOutcome, RunError> {
    let mut slaves = transport::connect(transport, &plan.vehicle, &plan.bridge, opts)?;
    Ok(simulate(s, plan, &mut slaves, &mut []))
}

fn record(
    coupler: &Coupler,
    tick: Ticks,
    iterations: usize,
    residual: f64,
    output: usize,
) -> StepRecord {
    let loads: &ContactLoads = coupler.loads();
    let deck: &DeckResponse = coupler.deck();
    StepRecord {
        t: tick.as_seconds(),
        vehicle_x: loads.monitor.front_axle_x_m,
        deflection_m: deck.monitor_deflection_m[output],
        moment_nm: deck.monitor_moment_nm[output],
        monitors: MonitorSample::of(deck),
        contact_force_n: loads.total_force_n(),
        body_displacement_m: loads.monitor.body_displacement_m,
        body_acceleration_mps2: loads.monitor.body_acceleration_mps2,
        body_pitch_rad: loads.monitor.body_pitch_rad,
        body_roll_rad: loads.monitor.body_roll_rad,
        body_lateral_acceleration_mps2: loads.monitor.body_lateral_acceleration_mps2,
        body_yaw_rate_radps: loads.monitor.body_yaw_rate_radps,
        lateral_offset_m: loads.monitor.lateral_offset_m,
        steer_angle_rad: loads.monitor.steer_angle_rad,
        seat_acceleration_mps2: loads.monitor.seat_acceleration_mps2,
        iterations,
        residual,
    }
}

/// The time loop over already connected slaves. Never panics on a coupling
/// failure: the outcome carries what was computed up to it.
pub fn simulate(
    s: &Scenario,
    plan: &RunPlan,
    slaves: &mut Slaves,
    observers: &mut [&mut dyn Observer],
) -> RunOutcome {
    let started = Instant::now();
    let mut coupler = Coupler::new(&s.coupling);
    // Every step's record is kept: reserved once (a record is ~1 kB).
    let mut history =
        History::with_capacity(usize::try_from(plan.steps).map_or(0, |n| n.saturating_add(1)));
    let mut stats = CouplingStats {
        scheme: s.coupling.scheme.name().into(),
        acceleration: coupler.acceleration_name().into(),
        predictor: s.coupling.predictor.name().into(),
        measure: coupler.measure_description(),
        converged: true,
        measures: coupler
            .measure_descriptions()
            .into_iter()
            .map(|measure| MeasureStats {
                measure,
                ..MeasureStats::default()
            })
            .collect(),
        ..CouplingStats::default()
    };
    let vehicle = slaves.vehicle.info().clone();
    let bridge = slaves.bridge.info().clone();
    let mut failure = None;
    let mut iteration_log = Vec::new();
    let mut convergence_log = Vec::new();
    let measure_names = coupler.measure_names();
    let tyres = vehicle
        .contacts
        .iter()
        .map(|c| c.wheel_id as usize + 1)
        .max()
        .unwrap_or(0);
    let mut airborne_steps = vec![0u64; tyres];
    let mut min_contact_force_n = f64::INFINITY;
    let mut tyre_force_log = Vec::new();
    let mut tyre_lateral_log = Vec::new();
    let lateral = vehicle.contact_interface.lateral_force;
    let mut log_tyres = |loads: &ContactLoads| {
        if !plan.tyre_logs {
            return;
        }
        tyre_force_log.push(tyre_forces(loads, tyres));
        if lateral {
            tyre_lateral_log.push(TyreHorizontal::of(loads, tyres));
        }
    };
    let mut emit = |rec: StepRecord, history: &mut History| {
        history.observe(&rec);
        for o in observers.iter_mut() {
            o.observe(&rec);
        }
    };
    match coupler.initialize(slaves.vehicle.as_mut(), slaves.bridge.as_mut(), Ticks::ZERO) {
        Ok(w) => stats.warnings.extend(w),
        Err(e) => failure = Some(e),
    }
    if failure.is_none() {
        emit(
            record(
                &coupler,
                Ticks::ZERO,
                0,
                0.0,
                plan.output_monitor.unwrap_or(0),
            ),
            &mut history,
        );
        log_tyres(coupler.loads());
        for n in 0..plan.steps {
            let current = Ticks(n * plan.step.0);
            match advance(
                &mut coupler,
                slaves,
                &s.coupling,
                n + 1,
                current,
                plan.step,
                0,
            ) {
                Ok(rep) => {
                    let t_end = (n + 1) as f64 * plan.step.as_seconds();
                    if rep.accepted_unconverged {
                        stats.unconverged_steps += 1;
                        if stats.unconverged_steps <= 5 {
                            tracing::warn!(
                                "step {} (t = {t_end:.6} s) accepted without convergence: residuals {:?}",
                                n + 1,
                                rep.residuals
                            );
                        }
                    }
                    stats.step_retries += rep.retries as u64;
                    if rep.iterations > 10 && rep.iterations * 2 > s.coupling.max_iterations {
                        stats.slow_steps += 1;
                        if stats.slow_steps == 1 {
                            tracing::warn!(
                                "step {} needed {} coupling iterations (max {}); consider coupling.acceleration",
                                n + 1,
                                rep.iterations,
                                s.coupling.max_iterations
                            );
                        }
                    }
                    if plan.diagnostics {
                        iteration_log.push((n + 1, t_end, rep.iterations, rep.residuals.clone()));
                        for (k, v) in rep.history.iter().enumerate() {
                            convergence_log.push((n + 1, k + 1, v.clone()));
                        }
                    }
                    tally_contact(
                        coupler.loads(),
                        tyres,
                        &mut airborne_steps,
                        &mut min_contact_force_n,
                    );
                    log_tyres(coupler.loads());
                    stats.iterations_total += rep.iterations as u64;
                    stats.iterations_max = stats.iterations_max.max(rep.iterations);
                    for (m, &(criterion, ratio)) in stats.measures.iter_mut().zip(&rep.criteria) {
                        use crate::coupling::convergence::Criterion;
                        match criterion {
                            Criterion::Limit => {
                                m.accepted_by_limit += 1;
                                m.worst_ratio_to_limit = m.worst_ratio_to_limit.max(ratio);
                            }
                            Criterion::Floor => {
                                m.accepted_by_floor += 1;
                                m.worst_ratio_to_floor = m.worst_ratio_to_floor.max(ratio);
                            }
                            Criterion::Unmet => m.unmet += 1,
                        }
                        stats.max_ratio_to_limit = stats.max_ratio_to_limit.max(ratio);
                    }
                    for w in rep.warnings {
                        if stats.warnings.len() < 20 {
                            stats.warnings.push(format!("step {}: {w}", n + 1));
                        }
                    }
                    emit(
                        record(
                            &coupler,
                            Ticks((n + 1) * plan.step.0),
                            rep.iterations,
                            rep.residual,
                            plan.output_monitor.unwrap_or(0),
                        ),
                        &mut history,
                    );
                }
                Err(e) => {
                    tracing::error!("{e}");
                    failure = Some(e);
                    break;
                }
            }
        }
    }
    let _ = slaves.vehicle.terminate();
    let _ = slaves.bridge.terminate();
    let accepted = history.records.len().saturating_sub(1) as f64;
    stats.iterations_mean = if accepted > 0.0 {
        stats.iterations_total as f64 / accepted
    } else {
        0.0
    };
    stats.converged = failure.is_none();
    RunOutcome {
        history,
        coupling: stats,
        vehicle,
        bridge,
        failure,
        wall_time_s: started.elapsed().as_secs_f64(),
        iteration_log,
        convergence_log,
        measure_names,
        airborne_steps,
        min_contact_force_n,
        tyre_forces: tyre_force_log,
        tyre_horizontal: tyre_lateral_log,
    }
}

/// Quasi-static reference at the monitors: the vehicle's static contact
/// loads (vertical, lateral, longitudinal) at each recorded position, solved
/// statically (the crawl-speed limit on the same path: centrifugal effects
/// count as dynamic).
/// Returns every monitored response per record.
///
/// The bridge partition answers a `quasi_static` configuration with its
/// model's quasi-static response (see [`interfaces::BridgeConfig`]).
pub fn static_reference(
    plan: &RunPlan,
    vehicle: &VehicleDescription,
    records: &[StepRecord],
) -> Result<StaticPass, RunError> {
    // The crawl-speed state on the same path: cross-slope and rolling
    // resistance, no centripetal part.
    quasi_static_pass(plan, vehicle, records, |c| {
        [
            c.static_load_n,
            c.static_lateral_load_n,
            c.static_longitudinal_load_n,
        ]
    })
}

/// The steady-turn reference: the vehicle's contact forces of the steady
/// turn at the run speed on the path (`ContactLayout::steady_turn_loads_n`)
/// at each recorded position, solved statically — the reference of an IM
/// that counts the steady centrifugal load as static. `None` unless every
/// contact has them (a steering vehicle on a curved path).
pub fn steady_turn_reference(
    plan: &RunPlan,
    vehicle: &VehicleDescription,
    records: &[StepRecord],
) -> Result<Option<StaticPass>, RunError> {
    if vehicle.contacts.is_empty()
        || vehicle
            .contacts
            .iter()
            .any(|c| c.steady_turn_loads_n.is_none())
    {
        return Ok(None);
    }
    quasi_static_pass(plan, vehicle, records, |c| {
        c.steady_turn_loads_n.expect("checked above")
    })
    .map(Some)
}

/// The quasi-static responses to the contact forces `loads` of each
/// contact (down, lateral, longitudinal) at every recorded position.
fn quasi_static_pass(
    plan: &RunPlan,
    vehicle: &VehicleDescription,
    records: &[StepRecord],
    loads_of: impl Fn(&interfaces::ContactLayout) -> [f64; 3],
) -> Result<StaticPass, RunError> {
    let mut cfg = plan.bridge.clone();
    cfg.quasi_static = true;
    let key = KEEP_QUASI_STATIC_PASSES
        .load(std::sync::atomic::Ordering::Relaxed)
        .then(|| QuasiStaticKey::new(&cfg, plan.step, vehicle, records, &loads_of))
        .flatten();
    if let Some(hit) = key.as_ref().and_then(QuasiStaticKey::lookup) {
        return Ok(hit);
    }
    let mut bridge =
        crate::partitions::bridge_slave(&cfg).map_err(|failure| TransportError::Build {
            role: "bridge",
            failure,
        })?;
    let mut loads = ContactLoads {
        count: vehicle.contacts.len() as u32,
        ..ContactLoads::default()
    };
    let mut deck = DeckResponse::default();
    let place = |loads: &mut ContactLoads, front_x: f64| {
        for (i, c) in vehicle.contacts.iter().enumerate() {
            loads.points[i].x_m = front_x + c.offset_x_m;
            loads.points[i].y_m = c.y_m;
            loads.points[i].wheel_id = c.wheel_id;
            loads.points[i].cell_m = c.cell_m;
            let [down, lateral, longitudinal] = loads_of(c);
            loads.force_down_n[i] = down;
            loads.force_lateral_n[i] = lateral;
            loads.force_longitudinal_n[i] = longitudinal;
        }
    };
    let mut out = Vec::with_capacity(records.len());
    let e = RunError::Static;
    let _ = bridge.enter_initialization_mode(Ticks::ZERO).map_err(e)?;
    place(&mut loads, records.first().map_or(0.0, |r| r.vehicle_x));
    bridge.set_inputs(&loads).map_err(e)?;
    let _ = bridge.exit_initialization_mode().map_err(e)?;
    let mut tick = Ticks::ZERO;
    for r in records {
        place(&mut loads, r.vehicle_x);
        bridge.set_inputs(&loads).map_err(e)?;
        let _ = bridge.do_step(tick, plan.step).map_err(e)?;
        tick = tick.plus(plan.step);
        bridge.get_outputs(&mut deck).map_err(e)?;
        out.push(MonitorSample::of(&deck));
    }
    let out = StaticPass::new(out);
    if let Some(key) = key {
        key.keep(&out);
    }
    Ok(out)
}

/// A quasi-static pass: one sample per record, shared by every run that
/// has it (a kept pass is handed out, not copied: ≈ 2.4 MB for a 3 000-step
/// crossing, which a sweep's batch of 16 runs would otherwise hold 16 times).
pub type StaticPass = std::sync::Arc<Vec<MonitorSample>>;

/// Everything a quasi-static pass depends on, as bytes: the bridge's
/// configuration, the step, each contact's place and loads, and the path of
/// the front axle (bit patterns). A sweep's runs of one speed share it (the
/// road does not enter), so the pass is solved once per speed, not per run.
#[derive(PartialEq)]
struct QuasiStaticKey(Vec<u8>);

/// Whether quasi-static passes are kept for reuse: a sweep turns it on
/// ([`keep_quasi_static_passes`]); a single run solves its pass and drops
/// it (keeping would cost it a copy and nothing else).
static KEEP_QUASI_STATIC_PASSES: std::sync::atomic::AtomicBool =
    std::sync::atomic::AtomicBool::new(false);

/// From now on this process keeps the quasi-static passes it solves (up
/// to 64 MB, oldest dropped first) and answers a repeated pass from them:
/// the same bits, since the pass is deterministic and its key holds every
/// input of it.
pub fn keep_quasi_static_passes() {
    KEEP_QUASI_STATIC_PASSES.store(true, std::sync::atomic::Ordering::Relaxed);
}

/// The passes this process has solved, newest last.
static QUASI_STATIC_PASSES: std::sync::Mutex<Vec<(QuasiStaticKey, StaticPass)>> =
    std::sync::Mutex::new(Vec::new());

/// Memory the kept passes may take (a sample is ≈ 0.8 kB: a 3 000-step
/// crossing's pass 2.4 MB), bytes; the oldest go first.
const QUASI_STATIC_PASSES_BYTES: usize = 64 << 20;

impl QuasiStaticKey {
    /// `None` if the configuration cannot be written (then nothing is kept).
    fn new(
        cfg: &interfaces::BridgeConfig,
        step: Ticks,
        vehicle: &VehicleDescription,
        records: &[StepRecord],
        loads_of: &impl Fn(&interfaces::ContactLayout) -> [f64; 3],
    ) -> Option<Self> {
        let mut b = serde_json::to_vec(cfg).ok()?;
        b.extend_from_slice(&step.0.to_le_bytes());
        for c in &vehicle.contacts {
            let [down, lateral, longitudinal] = loads_of(c);
            for v in [
                c.offset_x_m,
                c.y_m,
                c.cell_m[0],
                c.cell_m[1],
                down,
                lateral,
                longitudinal,
            ] {
                b.extend_from_slice(&v.to_bits().to_le_bytes());
            }
            b.extend_from_slice(&c.wheel_id.to_le_bytes());
        }
        b.extend_from_slice(&(records.len() as u64).to_le_bytes());
        for r in records {
            b.extend_from_slice(&r.vehicle_x.to_bits().to_le_bytes());
        }
        Some(Self(b))
    }

    fn lookup(&self) -> Option<StaticPass> {
        let kept = QUASI_STATIC_PASSES.lock().ok()?;
        kept.iter()
            .find(|(k, _)| k == self)
            .map(|(_, v)| StaticPass::clone(v))
    }

    fn keep(self, pass: &StaticPass) {
        let Ok(mut kept) = QUASI_STATIC_PASSES.lock() else {
            return;
        };
        if kept.iter().any(|(k, _)| *k == self) {
            return;
        }
        let size = |k: &QuasiStaticKey, p: &[MonitorSample]| k.0.len() + std::mem::size_of_val(p);
        let mut total = size(&self, pass) + kept.iter().map(|(k, p)| size(k, p)).sum::<usize>();
        while total > QUASI_STATIC_PASSES_BYTES && !kept.is_empty() {
            let (k, p) = kept.remove(0);
            total -= size(&k, &p);
        }
        if total <= QUASI_STATIC_PASSES_BYTES {
            kept.push((self, StaticPass::clone(pass)));
        }
    }
}

/// The headline monitor: the plan's, or the one with the largest static
/// deflection (the governing girder of a 3-D bridge).
#[must_use]
pub fn headline_monitor(plan: &RunPlan, stat: &[MonitorSample]) -> usize {
    plan.output_monitor.unwrap_or_else(|| {
        let n = stat.first().map_or(1, |s| s.count.max(1));
        (0..n)
            .max_by(|&a, &b| {
                let peak = |i: usize| {
                    stat.iter()
                        .map(|s| s.deflection_m[i])
                        .fold(f64::NEG_INFINITY, f64::max)
                };
                peak(a).total_cmp(&peak(b))
            })
            .unwrap_or(0)
    })
}

/// Peak values and impact factors.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct ImpactFactor {
    /// IM by deflection: max dynamic / max static − 1.
    pub impact_factor: f64,
    /// IM by bending moment.
    pub impact_factor_moment: f64,
    /// Max downward deflection of the coupled run, m.
    pub max_dynamic_deflection_m: f64,
    /// Max downward deflection of the static reference, m.
    pub max_static_deflection_m: f64,
    /// Max sagging moment of the coupled run, N·m.
    pub max_dynamic_moment_nm: f64,
    /// Max sagging moment of the static reference, N·m.
    pub max_static_moment_nm: f64,
}

impl ImpactFactor {
    /// At the headline monitor of `plan` from the dynamic records and the static reference.
    #[must_use]
    pub fn compute(records: &[StepRecord], stat: &[MonitorSample], plan: &RunPlan) -> Self {
        Self::at_monitor(records, stat, headline_monitor(plan, stat))
    }

    /// At monitor `i`.
    #[must_use]
    pub fn at_monitor(records: &[StepRecord], stat: &[MonitorSample], i: usize) -> Self {
        let max = |it: &mut dyn Iterator<Item = f64>| it.fold(f64::NEG_INFINITY, f64::max);
        let dd = max(&mut records.iter().map(|r| r.monitors.deflection_m[i]));
        let dm = max(&mut records.iter().map(|r| r.monitors.moment_nm[i]));
        let sd = max(&mut stat.iter().map(|s| s.deflection_m[i]));
        let sm = max(&mut stat.iter().map(|s| s.moment_nm[i]));
        let ratio = |d: f64, s: f64| if s > 0.0 { d / s - 1.0 } else { f64::NAN };
        Self {
            impact_factor: ratio(dd, sd),
            impact_factor_moment: ratio(dm, sm),
            max_dynamic_deflection_m: dd,
            max_static_deflection_m: sd,
            max_dynamic_moment_nm: dm,
            max_static_moment_nm: sm,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A kept quasi-static pass answers exactly its own inputs: the same
    /// bits for a repeat, and neither a stiffer bridge on the same path nor a
    /// shorter path is answered from it.
    #[test]
    fn a_kept_quasi_static_pass_answers_only_its_own_inputs() {
        let path =
            std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios/quickstart.toml");
        let s = Scenario::load(&path, &[]).unwrap();
        let stiff = Scenario::load(&path, &["bridge.flexural_rigidity=1.0e11".into()]).unwrap();
        let out = run(&s, TransportKind::Inproc, &ShmOptions::default()).unwrap();
        let (plan, records) = (RunPlan::new(&s), &out.history.records);
        keep_quasi_static_passes();
        let solved = static_reference(&plan, &out.vehicle, records).unwrap();
        let again = static_reference(&plan, &out.vehicle, records).unwrap();
        assert_eq!(solved, again);
        let peak = |p: &[MonitorSample]| {
            p.iter()
                .map(|m| m.deflection_m[0])
                .fold(f64::NEG_INFINITY, f64::max)
        };
        // Twice the EI, the same path: half the static deflection (the
        // modal pass with its static correction is the exact static solve).
        let stiffer = static_reference(&RunPlan::new(&stiff), &out.vehicle, records).unwrap();
        let ratio = peak(&stiffer) / peak(&solved);
        assert!((ratio - 0.5).abs() < 1e-9, "stiffer / kept peak = {ratio}");
        // Half the path: its own pass, equal to the first half of the kept one
        // (each position's static answer depends on that position only).
        let half = &records[..records.len() / 2];
        let shorter = static_reference(&plan, &out.vehicle, half).unwrap();
        assert_eq!(shorter.len(), half.len());
        assert_eq!(shorter[..], solved[..half.len()]);
    }
}
