//! The per-step coupling protocol: explicit, serial-implicit (Gauss–Seidel) or
//! parallel-implicit (Jacobi: both slaves step at once, `start_step` /
//! `finish_step`, so over shm they compute concurrently).
//!
//! ```text
//! serial-implicit, step tₙ → tₙ₊₁:
//!   save_state(vehicle), save_state(bridge)          checkpoint
//!   x⁰ = 2 x(tₙ) − x(tₙ₋₁)   (linear predictor; `constant`: x(tₙ))
//!   loop k = 1, 2, …:
//!     vehicle.set_inputs(xᵏ⁻¹); vehicle.do_step; loads = vehicle.get_outputs
//!     bridge.set_inputs(loads); bridge.do_step;  H(xᵏ⁻¹) = bridge.get_outputs
//!     converged(xᵏ⁻¹, H)?  → accept, done
//!     restore_state(both); xᵏ = acceleration(xᵏ⁻¹, H)
//!   after max_iterations: CouplingError::NotConverged (step, time, residuals)
//! ```

use interfaces::{
    BridgeSlave, ContactLoads, DeckResponse, InterfaceData, SlaveError, StepOutcome, Ticks,
    VehicleSlave,
};

use super::acceleration::Acceleration;
use super::convergence::{ConvergenceMeasure, MeasureData, MeasureSpec};
use super::{CouplingParams, NonConvergence, Predictor, SchemeKind};

/// Which partition a failure came from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Partition {
    /// The vehicle slave.
    Vehicle,
    /// The bridge slave.
    Bridge,
}

impl std::fmt::Display for Partition {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Partition::Vehicle => "vehicle",
            Partition::Bridge => "bridge",
        })
    }
}

/// A failed coupling step.
#[derive(thiserror::Error, Debug, Clone, PartialEq)]
pub enum CouplingError {
    /// The iteration did not converge within `max_iterations`.
    #[error(
        "coupling did not converge at step {step} (t = {time_s:.6} s) after {} iterations; \
         residual history [{}] (limit {limit:e}); raise coupling.max_iterations, \
         add coupling.acceleration or reduce run.time_step",
        residuals.len(),
        abbreviated(residuals)
    )]
    NotConverged {
        /// Step index (1-based: the step ending at `time_s`).
        step: u64,
        /// End time of the step, s.
        time_s: f64,
        /// Residual of every iteration.
        residuals: Vec<f64>,
        /// The tolerance.
        limit: f64,
    },
    /// A slave call failed.
    #[error("{partition} slave failed in `{call}` at step {step} (t = {time_s:.6} s): {error}")]
    Slave {
        /// Which slave.
        partition: Partition,
        /// The call.
        call: &'static str,
        /// Step index.
        step: u64,
        /// Time, s.
        time_s: f64,
        /// The slave's error.
        error: SlaveError,
    },
}

/// The residual history for a message: all of it if short, else first and last five.
fn abbreviated(r: &[f64]) -> String {
    let f = |v: &[f64]| {
        v.iter()
            .map(|x| format!("{x:.3e}"))
            .collect::<Vec<_>>()
            .join(", ")
    };
    if r.len() <= 12 {
        f(r)
    } else {
        format!("{}, …, {}", f(&r[..5]), f(&r[r.len() - 5..]))
    }
}

/// What one accepted step took.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct StepReport {
    /// Coupling iterations (1 for explicit).
    pub iterations: usize,
    /// Final value of the first convergence measure.
    pub residual: f64,
    /// Final value of every measure.
    pub residuals: Vec<f64>,
    /// Per measure: the criterion that held at acceptance and the measured
    /// quantity relative to its bound.
    pub criteria: Vec<(crate::coupling::convergence::Criterion, f64)>,
    /// Every iteration's measure values (for `convergence.csv`).
    pub history: Vec<Vec<f64>>,
    /// Accepted without convergence (`accept-with-warning`).
    pub accepted_unconverged: bool,
    /// Halvings of the window needed (`retry-smaller-step`).
    pub retries: usize,
    /// Warnings raised by the slaves.
    pub warnings: Vec<String>,
}

/// Runs the coupling of one vehicle and one bridge slave.
#[derive(Debug)]
pub struct Coupler {
    scheme: SchemeKind,
    max_iterations: usize,
    min_iterations: usize,
    specs: Vec<MeasureSpec>,
    measures: Vec<Box<dyn ConvergenceMeasure>>,
    acceleration: Box<dyn Acceleration>,
    predictor: Predictor,
    accept_unconverged: bool,
    /// Deck response accepted at the current time, and at the step before.
    deck: DeckResponse,
    /// (Boxed and updated in place: taking a whole `DeckResponse` out of
    /// the `Option` and putting it back copied every array twice per step.)
    deck_prev: Option<Box<DeckResponse>>,
    /// Time from `deck_prev` to `deck`.
    deck_gap: Ticks,
    /// Iterate the vehicle is fed.
    deck_in: DeckResponse,
    /// Bridge output of the current iteration.
    deck_out: DeckResponse,
    /// Vehicle output of the current (finally: accepted) iteration.
    loads: ContactLoads,
    /// Parallel scheme: loads the bridge is fed; serial: previous iteration's loads.
    loads_in: ContactLoads,
    x_in: Vec<f64>,
    x_out: Vec<f64>,
    /// Contact forces before and after the current iteration (the force
    /// measure's input), kept as vectors: a `ContactLoads` copy is 23 kB.
    forces_before: Vec<f64>,
    forces_now: Vec<f64>,
    weights: Vec<f64>,
    residuals: Vec<f64>,
    /// Which measures were met at the last iteration.
    last_flags: Vec<bool>,
    limit: f64,
    /// `[coupling] skip_bridge_at_rest`.
    skip_at_rest: bool,
    /// The bridge rests (it said it stays at rest until loaded, and no
    /// contact has reached the deck yet) and has not been stepped since
    /// `rest_tick`: its answer is the accepted one, at rest.
    resting: bool,
    rest_tick: Ticks,
    /// The bridge's state was saved in this step (it may rest through one).
    bridge_saved: bool,
}

struct Ctx {
    step: u64,
    time_s: f64,
}

impl Ctx {
    fn wrap<T>(
        &self,
        partition: Partition,
        call: &'static str,
        r: Result<T, SlaveError>,
    ) -> Result<T, CouplingError> {
        r.map_err(|error| CouplingError::Slave {
            partition,
            call,
            step: self.step,
            time_s: self.time_s,
            error,
        })
    }
}

fn note(outcome: StepOutcome, who: Partition, warnings: &mut Vec<String>) {
    if let StepOutcome::Warning(w) = outcome {
        warnings.push(format!("{who}: {w}"));
    }
}

fn block_weight(v: &[f64]) -> f64 {
    let n = v.iter().map(|x| x * x).sum::<f64>().sqrt();
    if n > 0.0 && n.is_finite() {
        1.0 / n
    } else {
        1.0
    }
}

impl Coupler {
    /// A coupler configured from `[coupling]`.
    #[must_use]
    pub fn new(params: &CouplingParams) -> Self {
        let specs = params.measure_specs();
        Self {
            scheme: params.scheme,
            max_iterations: params.max_iterations,
            min_iterations: params.min_iterations,
            measures: specs.iter().map(MeasureSpec::build).collect(),
            specs,
            acceleration: params.acceleration.build(),
            predictor: params.predictor,
            accept_unconverged: params.on_nonconvergence == NonConvergence::AcceptWithWarning,
            deck: DeckResponse::default(),
            deck_prev: None,
            deck_gap: Ticks::ZERO,
            deck_in: DeckResponse::default(),
            deck_out: DeckResponse::default(),
            loads: ContactLoads::default(),
            loads_in: ContactLoads::default(),
            x_in: Vec::new(),
            x_out: Vec::new(),
            forces_before: Vec::new(),
            forces_now: Vec::new(),
            weights: Vec::new(),
            residuals: Vec::new(),
            last_flags: Vec::new(),
            limit: params.tolerance,
            skip_at_rest: params.skip_bridge_at_rest,
            resting: false,
            rest_tick: Ticks::ZERO,
            bridge_saved: false,
        }
    }

    /// The accepted deck response (monitors included) at the current time.
    #[must_use]
    pub fn deck(&self) -> &DeckResponse {
        &self.deck
    }

    /// The accepted contact loads at the current time.
    #[must_use]
    pub fn loads(&self) -> &ContactLoads {
        &self.loads
    }

    /// Description of the convergence measures.
    #[must_use]
    pub fn measure_description(&self) -> String {
        self.measures
            .iter()
            .map(|m| m.describe())
            .collect::<Vec<_>>()
            .join(" and ")
    }

    /// Description of each convergence measure.
    #[must_use]
    pub fn measure_descriptions(&self) -> Vec<String> {
        self.measures.iter().map(|m| m.describe()).collect()
    }

    /// Names of the measures (columns of `convergence.csv`).
    #[must_use]
    pub fn measure_names(&self) -> Vec<String> {
        self.specs
            .iter()
            .map(|s| format!("{:?}_{}", s.kind, s.data.name()).to_lowercase())
            .collect()
    }

    /// Name of the acceleration.
    #[must_use]
    pub fn acceleration_name(&self) -> &'static str {
        self.acceleration.name()
    }

    /// Initialization: both slaves enter initialization at `start`, exchange
    /// their initial interface values (vehicle loads at rest → bridge → deck
    /// response → vehicle) and exit to step mode.
    pub fn initialize(
        &mut self,
        vehicle: &mut dyn VehicleSlave,
        bridge: &mut dyn BridgeSlave,
        start: Ticks,
    ) -> Result<Vec<String>, CouplingError> {
        let ctx = Ctx {
            step: 0,
            time_s: start.as_seconds(),
        };
        let mut warnings = Vec::new();
        use Partition::{Bridge as B, Vehicle as V};
        note(
            ctx.wrap(
                V,
                "enter_initialization_mode",
                vehicle.enter_initialization_mode(start),
            )?,
            V,
            &mut warnings,
        );
        note(
            ctx.wrap(
                B,
                "enter_initialization_mode",
                bridge.enter_initialization_mode(start),
            )?,
            B,
            &mut warnings,
        );
        ctx.wrap(V, "get_outputs", vehicle.get_outputs(&mut self.loads))?;
        ctx.wrap(B, "set_inputs", bridge.set_inputs(&self.loads))?;
        ctx.wrap(B, "get_outputs", bridge.get_outputs(&mut self.deck))?;
        ctx.wrap(V, "set_inputs", vehicle.set_inputs(&self.deck))?;
        note(
            ctx.wrap(
                V,
                "exit_initialization_mode",
                vehicle.exit_initialization_mode(),
            )?,
            V,
            &mut warnings,
        );
        note(
            ctx.wrap(
                B,
                "exit_initialization_mode",
                bridge.exit_initialization_mode(),
            )?,
            B,
            &mut warnings,
        );
        // Outputs after initialization (initial accelerations are now consistent).
        ctx.wrap(V, "get_outputs", vehicle.get_outputs(&mut self.loads))?;
        ctx.wrap(B, "get_outputs", bridge.get_outputs(&mut self.deck))?;
        self.deck_prev = None;
        self.resting = self.skip_at_rest
            && self.scheme != SchemeKind::ParallelImplicit
            && bridge.info().rests_until_loaded
            && before_the_deck(&self.loads);
        self.rest_tick = start;
        Ok(warnings)
    }

    /// Brings a resting bridge up to `current` in one step (it answers as
    /// after every skipped one) and stops resting.
    fn wake_bridge(
        &mut self,
        bridge: &mut dyn BridgeSlave,
        ctx: &Ctx,
        current: Ticks,
        warnings: &mut Vec<String>,
    ) -> Result<(), CouplingError> {
        self.resting = false;
        if current.0 > self.rest_tick.0 {
            let lag = Ticks(current.0 - self.rest_tick.0);
            note(
                ctx.wrap(
                    Partition::Bridge,
                    "do_step",
                    bridge.do_step(self.rest_tick, lag),
                )?,
                Partition::Bridge,
                warnings,
            );
        }
        Ok(())
    }

    /// Restores both slaves to the checkpoint of the current window (used by
    /// `retry-smaller-step` after a failed step) and forgets the failed iterate.
    pub fn roll_back(
        &mut self,
        vehicle: &mut dyn VehicleSlave,
        bridge: &mut dyn BridgeSlave,
        index: u64,
        current: Ticks,
    ) -> Result<(), CouplingError> {
        let ctx = Ctx {
            step: index,
            time_s: current.as_seconds(),
        };
        ctx.wrap(Partition::Vehicle, "restore_state", vehicle.restore_state())?;
        if self.bridge_saved {
            ctx.wrap(Partition::Bridge, "restore_state", bridge.restore_state())?;
        }
        Ok(())
    }

    /// The first iterate of a step of `step` ticks.
    fn predict(&mut self, step: Ticks) {
        self.deck_in.copy_valid_from(&self.deck);
        if let (Predictor::Linear, Some(prev)) = (self.predictor, &self.deck_prev) {
            let n = self.deck.count as usize;
            if prev.count as usize == n && self.deck_gap.0 > 0 {
                // Extrapolate over this step's length, not the last one's: a
                // halved window (`retry-smaller-step`) goes half as far.
                let r = step.0 as f64 / self.deck_gap.0 as f64;
                let (d, p) = (&self.deck, prev);
                for i in 0..n {
                    self.deck_in.deflection_m[i] =
                        d.deflection_m[i] + r * (d.deflection_m[i] - p.deflection_m[i]);
                    self.deck_in.deflection_rate_mps[i] = d.deflection_rate_mps[i]
                        + r * (d.deflection_rate_mps[i] - p.deflection_rate_mps[i]);
                }
            }
        }
    }

    /// Accepts the current iteration's deck response as that of a step of
    /// `step` ticks.
    fn accept(&mut self, step: Ticks) {
        match &mut self.deck_prev {
            Some(prev) => prev.copy_valid_from(&self.deck),
            None => self.deck_prev = Some(Box::new(self.deck)),
        }
        self.deck.copy_valid_from(&self.deck_out);
        self.deck_gap = step;
    }

    /// Advances both slaves by one step, `current → current + step`.
    /// `relay`: the transport can hand the vehicle's loads straight to the
    /// bridge (shm); the serial scheme arms it before each vehicle step,
    /// since it feeds the bridge exactly those loads.
    pub fn step(
        &mut self,
        vehicle: &mut dyn VehicleSlave,
        bridge: &mut dyn BridgeSlave,
        relay: Option<&crate::transport::RelayArm>,
        index: u64,
        current: Ticks,
        step: Ticks,
    ) -> Result<StepReport, CouplingError> {
        let ctx = Ctx {
            step: index,
            time_s: current.plus(step).as_seconds(),
        };
        use Partition::{Bridge as B, Vehicle as V};
        let mut report = StepReport::default();
        let implicit = self.scheme != SchemeKind::Explicit;
        let parallel = self.scheme == SchemeKind::ParallelImplicit;
        self.bridge_saved = false;
        if implicit {
            ctx.wrap(V, "save_state", vehicle.save_state())?;
            if !self.resting {
                ctx.wrap(B, "save_state", bridge.save_state())?;
                self.bridge_saved = true;
            }
        }
        self.predict(step);
        // Serial: the force measure compares each iteration's loads with the
        // previous iteration's (the accepted step's for the first).
        self.forces_before.clear();
        self.forces_before.extend_from_slice(self.loads.forces());
        self.loads_in.copy_valid_from(&self.loads);
        if parallel {
            // Jacobi's first bridge pass runs before the vehicle reports its new
            // contact positions: advance them kinematically (constant speed).
            let dt = step.as_seconds();
            for p in &mut self.loads_in.points[..self.loads.count as usize] {
                p.x_m += p.vx_mps * dt;
            }
        }
        for m in &mut self.measures {
            m.reset();
        }
        // Interface vector x = [w…, ẇ…] (serial) or [w…, ẇ…, F…] (parallel),
        // each block scaled to unit norm for the quasi-Newton least squares.
        let n = self.deck.count as usize;
        let nl = self.loads.count as usize;
        self.weights.clear();
        self.weights.extend(std::iter::repeat_n(
            block_weight(self.deck.deflections()),
            n,
        ));
        self.weights.extend(std::iter::repeat_n(
            block_weight(self.deck.deflection_rates()),
            n,
        ));
        if parallel {
            self.weights
                .extend(std::iter::repeat_n(block_weight(self.loads.forces()), nl));
        }
        self.acceleration.reset(&self.weights, n);
        self.residuals.clear();
        for k in 1..=self.max_iterations {
            ctx.wrap(V, "set_inputs", vehicle.set_inputs(&self.deck_in))?;
            if parallel {
                // Jacobi: the bridge steps with the previous iterate's loads,
                // both slaves at once where the transport allows it.
                ctx.wrap(B, "set_inputs", bridge.set_inputs(&self.loads_in))?;
                let v_started = ctx.wrap(V, "do_step", vehicle.start_step(current, step))?;
                let b_started = bridge.start_step(current, step);
                let v_done = match v_started {
                    Some(o) => Ok(o),
                    None => vehicle.finish_step(),
                };
                let b_done = match b_started {
                    Ok(Some(o)) => Ok(o),
                    Ok(None) => bridge.finish_step(),
                    Err(e) => Err(e),
                };
                note(ctx.wrap(V, "do_step", v_done)?, V, &mut report.warnings);
                note(ctx.wrap(B, "do_step", b_done)?, B, &mut report.warnings);
                ctx.wrap(V, "get_outputs", vehicle.get_outputs(&mut self.loads))?;
            } else {
                if let Some(r) = relay {
                    // (A resting bridge is not handed the loads.)
                    if !self.resting {
                        r.arm();
                    }
                }
                note(
                    ctx.wrap(V, "do_step", vehicle.do_step(current, step))?,
                    V,
                    &mut report.warnings,
                );
                ctx.wrap(V, "get_outputs", vehicle.get_outputs(&mut self.loads))?;
                if self.resting && before_the_deck(&self.loads) {
                    // Still on the approach: the bridge would answer what it
                    // answered at rest (the accepted response), at this time.
                    self.deck_out.copy_valid_from(&self.deck);
                    self.deck_out.tick = current.plus(step).0;
                    let n = self.loads.count as usize;
                    self.deck_out.count = self.loads.count;
                    self.deck_out.deflection_m[..n].fill(0.0);
                    self.deck_out.deflection_rate_mps[..n].fill(0.0);
                } else {
                    if self.resting {
                        self.wake_bridge(bridge, &ctx, current, &mut report.warnings)?;
                    }
                    if implicit && !self.bridge_saved {
                        ctx.wrap(B, "save_state", bridge.save_state())?;
                        self.bridge_saved = true;
                    }
                    ctx.wrap(B, "set_inputs", bridge.set_inputs(&self.loads))?;
                    note(
                        ctx.wrap(B, "do_step", bridge.do_step(current, step))?,
                        B,
                        &mut report.warnings,
                    );
                    ctx.wrap(B, "get_outputs", bridge.get_outputs(&mut self.deck_out))?;
                }
            }
            if parallel {
                ctx.wrap(B, "get_outputs", bridge.get_outputs(&mut self.deck_out))?;
            }

            pack(&self.deck_in, &mut self.x_in);
            pack(&self.deck_out, &mut self.x_out);
            if parallel {
                self.forces_before.clear();
                self.forces_before.extend_from_slice(self.loads_in.forces());
            }
            self.forces_now.clear();
            self.forces_now.extend_from_slice(self.loads.forces());
            let (forces_before, forces_now) = (&self.forces_before, &self.forces_now);
            if parallel {
                self.x_in.extend_from_slice(forces_before);
                self.x_out.extend_from_slice(forces_now);
            }
            let mut all = true;
            let mut any_sufficient = false;
            let mut values = Vec::with_capacity(self.measures.len());
            let mut flags = Vec::with_capacity(self.measures.len());
            report.criteria.clear();
            for (spec, m) in self.specs.iter().zip(self.measures.iter_mut()) {
                let r = match spec.data {
                    MeasureData::Displacement => m.measure(k, &self.x_in[..n], &self.x_out[..n]),
                    MeasureData::Rate => m.measure(k, &self.x_in[n..2 * n], &self.x_out[n..2 * n]),
                    MeasureData::Force => m.measure(k, forces_before, forces_now),
                };
                values.push(r.value);
                flags.push(r.converged);
                report.criteria.push((r.criterion, r.ratio));
                all &= r.converged;
                any_sufficient |= spec.suffices && r.converged;
            }
            // Serial: this iteration's loads are the next one's "before".
            std::mem::swap(&mut self.forces_before, &mut self.forces_now);
            self.last_flags = flags;
            self.residuals.push(values[0]);
            report.iterations = k;
            report.residual = values[0];
            report.residuals.clone_from(&values);
            report.history.push(values);
            let converged = (all || any_sufficient) && k >= self.min_iterations;
            if !implicit || converged {
                self.accept(step);
                return Ok(report);
            }
            if k == self.max_iterations {
                break;
            }
            ctx.wrap(V, "restore_state", vehicle.restore_state())?;
            if self.bridge_saved {
                ctx.wrap(B, "restore_state", bridge.restore_state())?;
            }
            self.acceleration.next(&mut self.x_in, &self.x_out);
            // The next iterate: the bridge's latest answer in every field
            // (the horizontal ones — lateral displacement, its rate, the
            // section rotation — are not accelerated: plain Gauss–Seidel),
            // with the accelerated `x = [w…, ẇ…]` written over it.
            self.deck_in.copy_valid_from(&self.deck_out);
            unpack(&self.x_in, &mut self.deck_in);
            if parallel {
                self.loads_in.force_down_n[..nl].copy_from_slice(&self.x_in[2 * n..2 * n + nl]);
                // Positions and monitors come from the vehicle's latest output.
                for i in 0..nl {
                    self.loads_in.points[i] = self.loads.points[i];
                }
                self.loads_in.monitor = self.loads.monitor;
                self.loads_in.tick = self.loads.tick;
            }
        }
        let strict_unmet = self
            .specs
            .iter()
            .zip(&self.last_flags)
            .any(|(s, &ok)| s.strict && !ok);
        if self.accept_unconverged && !strict_unmet {
            report.accepted_unconverged = true;
            self.accept(step);
            return Ok(report);
        }
        Err(CouplingError::NotConverged {
            step: index,
            time_s: ctx.time_s,
            residuals: self.residuals.clone(),
            limit: self.limit,
        })
    }
}

/// Whether every contact is still before the deck (on the approach).
fn before_the_deck(loads: &ContactLoads) -> bool {
    loads.points().iter().all(|p| p.x_m < 0.0)
}

/// `x = [w…, ẇ…]` from a deck response.
fn pack(d: &DeckResponse, x: &mut Vec<f64>) {
    x.clear();
    x.extend_from_slice(d.deflections());
    x.extend_from_slice(d.deflection_rates());
}

/// Writes `x = [w…, ẇ…]` back into the contact arrays of `d`.
fn unpack(x: &[f64], d: &mut DeckResponse) {
    let n = d.count as usize;
    d.deflection_m[..n].copy_from_slice(&x[..n]);
    d.deflection_rate_mps[..n].copy_from_slice(&x[n..2 * n]);
}

#[cfg(test)]
mod tests {
    use super::*;
    use interfaces::{BridgeDescription, CoSimSlave, SlaveState, VehicleDescription};
    use std::cell::RefCell;
    use std::rc::Rc;

    /// One contact: the vehicle pushes `F = F₀ − k w − c v_lat` from the
    /// deck deflection `w` and lateral rate `v_lat` it was given, and logs
    /// the lateral rate of every step it takes.
    struct Car {
        info: VehicleDescription,
        deck: DeckResponse,
        seen: Rc<RefCell<Vec<f64>>>,
    }

    /// The bridge answers `w = F/K`, `ẇ = F/K/τ` and a lateral rate that
    /// depends on the load and the time, logging every answer.
    struct Deck {
        info: BridgeDescription,
        f: f64,
        t: f64,
        answered: Rc<RefCell<Vec<f64>>>,
    }

    /// The description of a mock vehicle (nothing in it is read).
    fn mock_vehicle_info() -> VehicleDescription {
        serde_json::from_value(serde_json::json!({
            "model": "test", "dof_names": [], "total_mass_kg": 1.0, "contacts": [],
            "static_axle_loads_n": [], "wheelbase_m": 0.0, "frequencies_hz": [], "modes": [],
            "can_save_state": true, "can_vary_step": true, "monitors": [], "motion_monitors": [],
            "contact_interface": {}, "lateral_dof_names": [], "lateral_limits": null,
            "tables": {}
        }))
        .expect("a vehicle description")
    }

    /// The lifecycle calls of a stateless mock: every one succeeds (the
    /// coupler's checkpoints have nothing to save).
    macro_rules! stateless_lifecycle {
        () => {
            fn state(&self) -> SlaveState {
                SlaveState::StepMode
            }
            fn enter_initialization_mode(&mut self, _: Ticks) -> Result<StepOutcome, SlaveError> {
                Ok(StepOutcome::Ok)
            }
            fn exit_initialization_mode(&mut self) -> Result<StepOutcome, SlaveError> {
                Ok(StepOutcome::Ok)
            }
            fn save_state(&mut self) -> Result<(), SlaveError> {
                Ok(())
            }
            fn restore_state(&mut self) -> Result<(), SlaveError> {
                Ok(())
            }
            fn terminate(&mut self) -> Result<(), SlaveError> {
                Ok(())
            }
        };
    }

    impl CoSimSlave for Car {
        type Input = DeckResponse;
        type Output = ContactLoads;
        type Info = VehicleDescription;
        fn info(&self) -> &VehicleDescription {
            &self.info
        }
        stateless_lifecycle!();
        fn set_inputs(&mut self, input: &DeckResponse) -> Result<(), SlaveError> {
            self.deck.copy_valid_from(input);
            Ok(())
        }
        fn get_outputs(&mut self, out: &mut ContactLoads) -> Result<(), SlaveError> {
            out.count = 1;
            out.force_down_n[0] = 1.0e4
                - 2.0e6 * self.deck.deflection_m[0]
                - 3.0e3 * self.deck.lateral_deflection_rate_mps[0];
            Ok(())
        }
        fn do_step(&mut self, _: Ticks, _: Ticks) -> Result<StepOutcome, SlaveError> {
            self.seen
                .borrow_mut()
                .push(self.deck.lateral_deflection_rate_mps[0]);
            Ok(StepOutcome::Ok)
        }
    }

    impl CoSimSlave for Deck {
        type Input = ContactLoads;
        type Output = DeckResponse;
        type Info = BridgeDescription;
        fn info(&self) -> &BridgeDescription {
            &self.info
        }
        stateless_lifecycle!();
        fn set_inputs(&mut self, input: &ContactLoads) -> Result<(), SlaveError> {
            self.f = input.force_down_n[0];
            Ok(())
        }
        fn get_outputs(&mut self, out: &mut DeckResponse) -> Result<(), SlaveError> {
            out.count = 1;
            out.deflection_m[0] = self.f / 1.0e8;
            out.deflection_rate_mps[0] = self.f / 1.0e7;
            out.lateral_deflection_rate_mps[0] = 1.0e-6 * self.f + 0.1 * self.t;
            self.answered
                .borrow_mut()
                .push(out.lateral_deflection_rate_mps[0]);
            Ok(())
        }
        fn do_step(&mut self, current: Ticks, step: Ticks) -> Result<StepOutcome, SlaveError> {
            self.t = current.plus(step).as_seconds();
            Ok(StepOutcome::Ok)
        }
    }

    /// Within a serial-implicit step the vehicle is fed, at every iteration
    /// after the first, the lateral rate the bridge answered at the one
    /// before — not the last accepted step's — so the accepted step's
    /// horizontal deck motion is this step's.
    #[test]
    fn each_iteration_feeds_the_vehicle_the_bridges_latest_lateral_answer() {
        let seen = Rc::new(RefCell::new(Vec::new()));
        let answered = Rc::new(RefCell::new(Vec::new()));
        let info = mock_vehicle_info();
        let mut car = Car {
            info,
            deck: DeckResponse::default(),
            seen: seen.clone(),
        };
        let mut deck = Deck {
            info: BridgeDescription::default(),
            f: 0.0,
            t: 0.0,
            answered: answered.clone(),
        };
        let params = CouplingParams {
            tolerance: 1e-12,
            ..CouplingParams::default()
        };
        let mut c = Coupler::new(&params);
        c.initialize(&mut car, &mut deck, Ticks::ZERO).unwrap();
        let dt = Ticks::from_seconds(0.01).unwrap();
        let mut t = Ticks::ZERO;
        for index in 1..=5 {
            seen.borrow_mut().clear();
            answered.borrow_mut().clear();
            let r = c.step(&mut car, &mut deck, None, index, t, dt).unwrap();
            t = t.plus(dt);
            let (seen, answered) = (seen.borrow(), answered.borrow());
            assert!(
                r.iterations >= 3,
                "step {index}: {} iterations",
                r.iterations
            );
            assert_eq!(seen.len(), r.iterations);
            for k in 1..r.iterations {
                assert_eq!(
                    seen[k].to_bits(),
                    answered[k - 1].to_bits(),
                    "step {index}, iteration {}: the vehicle saw {} where the bridge had answered {}",
                    k + 1,
                    seen[k],
                    answered[k - 1]
                );
            }
            // Converged: the last answer differs from what the vehicle was
            // given only by the last iteration's update.
            let last = *answered.last().unwrap();
            assert!((seen[r.iterations - 1] - last).abs() <= 1e-9 * last.abs());
        }
    }

    /// Calls a bridge mock received: (name, current tick, step ticks).
    type CallLog = Rc<RefCell<Vec<(&'static str, u64, u64)>>>;

    /// One wheel rolling from 5 cm before the deck at 10 m/s.
    struct Rolling {
        info: VehicleDescription,
        deck: DeckResponse,
        t: f64,
    }

    /// A bridge that rests until loaded, logging every call it gets; it
    /// answers `w = F/K` under a wheel on the deck and 0 off it.
    struct Logged {
        info: BridgeDescription,
        loads: ContactLoads,
        tick: u64,
        log: CallLog,
    }

    impl Rolling {
        fn x(&self) -> f64 {
            -0.05 + 10.0 * self.t
        }
    }

    impl CoSimSlave for Rolling {
        type Input = DeckResponse;
        type Output = ContactLoads;
        type Info = VehicleDescription;
        fn info(&self) -> &VehicleDescription {
            &self.info
        }
        stateless_lifecycle!();
        fn set_inputs(&mut self, input: &DeckResponse) -> Result<(), SlaveError> {
            self.deck.copy_valid_from(input);
            Ok(())
        }
        fn get_outputs(&mut self, out: &mut ContactLoads) -> Result<(), SlaveError> {
            out.count = 1;
            out.points[0].x_m = self.x();
            out.points[0].vx_mps = 10.0;
            out.force_down_n[0] = 1.0e4 - 2.0e6 * self.deck.deflection_m[0];
            Ok(())
        }
        fn do_step(&mut self, current: Ticks, step: Ticks) -> Result<StepOutcome, SlaveError> {
            self.t = current.plus(step).as_seconds();
            Ok(StepOutcome::Ok)
        }
    }

    impl CoSimSlave for Logged {
        type Input = ContactLoads;
        type Output = DeckResponse;
        type Info = BridgeDescription;
        fn info(&self) -> &BridgeDescription {
            &self.info
        }
        fn state(&self) -> SlaveState {
            SlaveState::StepMode
        }
        fn enter_initialization_mode(&mut self, t: Ticks) -> Result<StepOutcome, SlaveError> {
            self.log.borrow_mut().push(("enter", t.0, 0));
            Ok(StepOutcome::Ok)
        }
        fn exit_initialization_mode(&mut self) -> Result<StepOutcome, SlaveError> {
            Ok(StepOutcome::Ok)
        }
        fn save_state(&mut self) -> Result<(), SlaveError> {
            self.log.borrow_mut().push(("save_state", 0, 0));
            Ok(())
        }
        fn restore_state(&mut self) -> Result<(), SlaveError> {
            self.log.borrow_mut().push(("restore_state", 0, 0));
            Ok(())
        }
        fn terminate(&mut self) -> Result<(), SlaveError> {
            Ok(())
        }
        fn set_inputs(&mut self, input: &ContactLoads) -> Result<(), SlaveError> {
            self.log.borrow_mut().push(("set_inputs", 0, 0));
            self.loads.copy_valid_from(input);
            Ok(())
        }
        fn get_outputs(&mut self, out: &mut DeckResponse) -> Result<(), SlaveError> {
            out.tick = self.tick;
            out.count = self.loads.count;
            let on = self.loads.points[0].x_m >= 0.0;
            out.deflection_m[0] = if on {
                self.loads.force_down_n[0] / 1.0e8
            } else {
                0.0
            };
            out.deflection_rate_mps[0] = if on {
                self.loads.force_down_n[0] / 1.0e7
            } else {
                0.0
            };
            out.monitor_count = 1;
            out.monitor_deflection_m[0] = out.deflection_m[0];
            Ok(())
        }
        fn do_step(&mut self, current: Ticks, step: Ticks) -> Result<StepOutcome, SlaveError> {
            self.log.borrow_mut().push(("do_step", current.0, step.0));
            self.tick = current.plus(step).0;
            Ok(StepOutcome::Ok)
        }
    }

    /// A bridge that rests until loaded is not called while the wheel is
    /// still before the deck, is caught up in one step over the whole
    /// approach when it arrives, and every accepted deck response is the
    /// same, bit for bit, as when it is stepped throughout.
    #[test]
    fn a_resting_bridge_is_skipped_on_the_approach_and_caught_up_in_one_step() {
        let vehicle_info = mock_vehicle_info();
        let dt = Ticks::from_seconds(0.001).unwrap();
        let run = |skip: bool, scheme: SchemeKind| {
            let log = Rc::new(RefCell::new(Vec::new()));
            let mut car = Rolling {
                info: vehicle_info.clone(),
                deck: DeckResponse::default(),
                t: 0.0,
            };
            let mut deck = Logged {
                info: BridgeDescription {
                    rests_until_loaded: true,
                    ..BridgeDescription::default()
                },
                loads: ContactLoads::default(),
                tick: 0,
                log: log.clone(),
            };
            let params = CouplingParams {
                scheme,
                tolerance: 1e-12,
                skip_bridge_at_rest: skip,
                ..CouplingParams::default()
            };
            let mut c = Coupler::new(&params);
            c.initialize(&mut car, &mut deck, Ticks::ZERO).unwrap();
            log.borrow_mut().clear();
            let mut t = Ticks::ZERO;
            let mut decks = Vec::new();
            let mut first_call = None;
            for index in 1..=12u64 {
                let before = log.borrow().len();
                c.step(&mut car, &mut deck, None, index, t, dt).unwrap();
                if first_call.is_none() && log.borrow().len() > before {
                    first_call = Some(index);
                }
                t = t.plus(dt);
                let d = c.deck();
                decks.push((
                    d.tick,
                    d.deflection_m[0].to_bits(),
                    d.deflection_rate_mps[0].to_bits(),
                    d.monitor_deflection_m[0].to_bits(),
                ));
            }
            (decks, log.take(), first_call)
        };
        for scheme in [SchemeKind::Implicit, SchemeKind::Explicit] {
            let (skipped, log, first) = run(true, scheme);
            let (stepped, all, first_all) = run(false, scheme);
            assert_eq!(skipped, stepped, "{scheme:?}: the same accepted responses");
            // The wheel is at x = −0.05 + 0.01 k after step k: on the deck from step 5.
            assert_eq!(first, Some(5), "{scheme:?}: {log:?}");
            assert_eq!(first_all, Some(1));
            let steps: Vec<(u64, u64)> = log
                .iter()
                .filter(|c| c.0 == "do_step")
                .map(|c| (c.1, c.2))
                .collect();
            // One catch-up step over the four skipped ones, then step by step.
            assert_eq!(steps[0], (0, 4 * dt.0), "{scheme:?}");
            assert_eq!(steps[1], (4 * dt.0, dt.0), "{scheme:?}");
            // (Implicit: one per iteration, from the same start.)
            assert!(steps[1..].iter().all(|s| s.1 == dt.0));
            assert!(steps
                .windows(2)
                .skip(1)
                .all(|w| w[1].0 == w[0].0 || w[1].0 == w[0].0 + dt.0));
            assert_eq!(steps.last().unwrap().0, 11 * dt.0);
            assert!(all.iter().filter(|c| c.0 == "do_step").count() > steps.len());
            if scheme == SchemeKind::Implicit {
                // The checkpoint is taken after the catch-up, at the step's start.
                let pos = |name: &str| log.iter().position(|c| c.0 == name).unwrap();
                assert!(pos("save_state") > pos("do_step"), "{log:?}");
            }
        }
    }
}
