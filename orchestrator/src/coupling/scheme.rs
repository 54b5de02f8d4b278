//! The per-step coupling protocol: explicit or serial-implicit (Gauss–Seidel).
//!
//! ```text
//! serial-implicit, step tₙ → tₙ₊₁:
//!   save_state(vehicle), save_state(bridge)          checkpoint
//!   x⁰ = deck response accepted at tₙ                 constant predictor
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
use super::convergence::{ConvergenceMeasure, RelativeMeasure};
use super::{CouplingParams, SchemeKind};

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
        residuals.iter().map(|r| format!("{r:.3e}")).collect::<Vec<_>>().join(", ")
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

/// What one accepted step took.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct StepReport {
    /// Coupling iterations (1 for explicit).
    pub iterations: usize,
    /// Final convergence-measure value.
    pub residual: f64,
    /// Warnings raised by the slaves.
    pub warnings: Vec<String>,
}

/// Runs the coupling of one vehicle and one bridge slave.
#[derive(Debug)]
pub struct Coupler {
    scheme: SchemeKind,
    max_iterations: usize,
    measure: Box<dyn ConvergenceMeasure>,
    acceleration: Box<dyn Acceleration>,
    /// Deck response accepted at the current time.
    deck: DeckResponse,
    /// Iterate the vehicle is fed.
    deck_in: DeckResponse,
    /// Bridge output of the current iteration.
    deck_out: DeckResponse,
    /// Vehicle output of the current (finally: accepted) iteration.
    loads: ContactLoads,
    x_in: Vec<f64>,
    x_out: Vec<f64>,
    residuals: Vec<f64>,
    limit: f64,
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

impl Coupler {
    /// A coupler configured from `[coupling]`.
    #[must_use]
    pub fn new(params: &CouplingParams) -> Self {
        Self {
            scheme: params.scheme,
            max_iterations: params.max_iterations,
            measure: Box::new(RelativeMeasure {
                limit: params.tolerance,
                floor: params.absolute_tolerance,
            }),
            acceleration: params.acceleration.build(),
            deck: DeckResponse::default(),
            deck_in: DeckResponse::default(),
            deck_out: DeckResponse::default(),
            loads: ContactLoads::default(),
            x_in: Vec::new(),
            x_out: Vec::new(),
            residuals: Vec::new(),
            limit: params.tolerance,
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

    /// Description of the convergence measure.
    #[must_use]
    pub fn measure_description(&self) -> String {
        self.measure.describe()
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
        Ok(warnings)
    }

    /// Advances both slaves by one step, `current → current + step`.
    pub fn step(
        &mut self,
        vehicle: &mut dyn VehicleSlave,
        bridge: &mut dyn BridgeSlave,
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
        let implicit = self.scheme == SchemeKind::Implicit;
        if implicit {
            ctx.wrap(V, "save_state", vehicle.save_state())?;
            ctx.wrap(B, "save_state", bridge.save_state())?;
        }
        self.deck_in.copy_valid_from(&self.deck);
        self.measure.reset();
        self.acceleration.reset();
        self.residuals.clear();
        for k in 1..=self.max_iterations {
            ctx.wrap(V, "set_inputs", vehicle.set_inputs(&self.deck_in))?;
            note(
                ctx.wrap(V, "do_step", vehicle.do_step(current, step))?,
                V,
                &mut report.warnings,
            );
            ctx.wrap(V, "get_outputs", vehicle.get_outputs(&mut self.loads))?;
            ctx.wrap(B, "set_inputs", bridge.set_inputs(&self.loads))?;
            note(
                ctx.wrap(B, "do_step", bridge.do_step(current, step))?,
                B,
                &mut report.warnings,
            );
            ctx.wrap(B, "get_outputs", bridge.get_outputs(&mut self.deck_out))?;

            pack(&self.deck_in, &mut self.x_in);
            pack(&self.deck_out, &mut self.x_out);
            let n = self.deck_out.count as usize;
            let m = self.measure.measure(k, &self.x_in[..n], &self.x_out[..n]);
            self.residuals.push(m.value);
            report.iterations = k;
            report.residual = m.value;
            if !implicit || m.converged {
                self.deck.copy_valid_from(&self.deck_out);
                return Ok(report);
            }
            if k == self.max_iterations {
                break;
            }
            ctx.wrap(V, "restore_state", vehicle.restore_state())?;
            ctx.wrap(B, "restore_state", bridge.restore_state())?;
            self.acceleration.next(&mut self.x_in, &self.x_out);
            unpack(&self.x_in, &mut self.deck_in);
        }
        // Keep the last iterate as the state the run reports up to.
        self.deck.copy_valid_from(&self.deck_out);
        Err(CouplingError::NotConverged {
            step: index,
            time_s: ctx.time_s,
            residuals: self.residuals.clone(),
            limit: self.limit,
        })
    }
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
