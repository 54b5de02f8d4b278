//! Partitioned coupling of the vehicle and bridge slaves.
//!
//! One module per concern, as in preCICE:
//! * [`convergence`] — when is a coupling iteration converged ([`ConvergenceMeasure`]);
//! * [`acceleration`] — how the next iterate is chosen ([`Acceleration`]);
//! * [`scheme`] — the per-step protocol: explicit or serial-implicit ([`Coupler`]).
//!
//! The interface vector that is iterated on is the bridge → vehicle data,
//! `x = [w₁ … wₙ, ẇ₁ … ẇₙ]` (deck deflection and its total rate at the contact
//! points); convergence is measured on the deflection part.

pub mod acceleration;
pub mod convergence;
pub mod scheme;

pub use acceleration::{Acceleration, AccelerationParams};
pub use convergence::{ConvergenceMeasure, MeasureData, MeasureKind, MeasureSpec, RelativeMeasure};
pub use scheme::{Coupler, CouplingError, Partition, StepReport};

use interfaces::Checker;
use interfaces::ParamError;
use serde::{Deserialize, Serialize};

/// Coupling scheme.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum SchemeKind {
    /// Serial implicit (Gauss–Seidel): vehicle, then bridge, iterate to convergence.
    #[default]
    #[serde(alias = "serial-implicit")]
    Implicit,
    /// Parallel implicit (Jacobi): both partitions step from the previous
    /// iterate of the other's outputs; iterate to convergence.
    ParallelImplicit,
    /// One vehicle pass and one bridge pass per step, no iteration (lagged deck).
    Explicit,
}

/// What happens when a step does not converge within `max_iterations`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum NonConvergence {
    /// Stop with an error naming the step, the time and the residual history.
    #[default]
    Fail,
    /// Accept the last iterate, count and report it.
    AcceptWithWarning,
    /// Roll back and redo the window in two half steps (recursively, up to
    /// `max_step_halvings`), like an FMI `Discard`.
    RetrySmallerStep,
}

/// Initial guess of the deck response at the start of a step.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Predictor {
    /// The value accepted at the previous step.
    Constant,
    /// Linear extrapolation from the last two accepted steps (the first
    /// step after initialization starts from the constant guess). Its error
    /// is O(Δt²) against the constant guess's O(Δt), which saves 3–25 % of
    /// the iterations on the shipped scenarios (README, "Coupling schemes").
    #[default]
    Linear,
}

impl Predictor {
    /// The predictor's name as written in scenarios.
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Predictor::Constant => "constant",
            Predictor::Linear => "linear",
        }
    }
}

impl SchemeKind {
    /// The scheme's name as written in scenarios.
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            SchemeKind::Implicit => "implicit",
            SchemeKind::ParallelImplicit => "parallel-implicit",
            SchemeKind::Explicit => "explicit",
        }
    }
}

fn default_tolerance() -> f64 {
    1e-10
}
fn default_max_iterations() -> usize {
    50
}
fn default_absolute_tolerance() -> f64 {
    1e-15
}

/// `[coupling]`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CouplingParams {
    /// `implicit` (serial Gauss–Seidel) | `explicit`.
    #[serde(default)]
    pub scheme: SchemeKind,
    /// Relative tolerance on the deck-deflection update, ‖Δw‖/‖w‖.
    #[serde(default = "default_tolerance")]
    pub tolerance: f64,
    /// Absolute floor of the deflection update, m (‖Δw‖ below it is converged,
    /// e.g. while no wheel is on the bridge).
    #[serde(default = "default_absolute_tolerance")]
    pub absolute_tolerance: f64,
    /// Iterations per step before the step fails.
    #[serde(default = "default_max_iterations")]
    pub max_iterations: usize,
    /// Iterations per step at least (implicit schemes).
    #[serde(default = "default_min_iterations")]
    pub min_iterations: usize,
    /// Convergence measures; default: relative on displacement and on rate with `tolerance`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub measures: Option<Vec<MeasureSpec>>,
    /// Acceleration of the fixed-point iteration.
    #[serde(default)]
    pub acceleration: AccelerationParams,
    /// Initial guess of each step.
    #[serde(default)]
    pub predictor: Predictor,
    /// `fail` | `accept-with-warning` | `retry-smaller-step`.
    #[serde(default)]
    pub on_nonconvergence: NonConvergence,
    /// Halvings allowed per window by `retry-smaller-step`.
    #[serde(default = "default_halvings")]
    pub max_step_halvings: usize,
    /// Serial schemes: leave a bridge that rests until loaded
    /// (`BridgeDescription::rests_until_loaded`) unstepped while every
    /// contact is still before the deck, and catch it up in one step when
    /// the first arrives (the same results, bit for bit; `false` steps it
    /// throughout).
    #[serde(default = "default_true")]
    pub skip_bridge_at_rest: bool,
}

fn default_true() -> bool {
    true
}

fn default_min_iterations() -> usize {
    1
}
fn default_halvings() -> usize {
    4
}

impl Default for CouplingParams {
    fn default() -> Self {
        Self {
            scheme: SchemeKind::default(),
            tolerance: default_tolerance(),
            absolute_tolerance: default_absolute_tolerance(),
            max_iterations: default_max_iterations(),
            min_iterations: default_min_iterations(),
            measures: None,
            acceleration: AccelerationParams::default(),
            predictor: Predictor::default(),
            on_nonconvergence: NonConvergence::default(),
            max_step_halvings: default_halvings(),
            skip_bridge_at_rest: true,
        }
    }
}

impl CouplingParams {
    /// Range checks.
    #[must_use]
    pub fn validate(&self) -> Vec<ParamError> {
        let mut c = Checker::new("coupling");
        c.range("tolerance", self.tolerance, 1e-15, 0.1, false, "relative");
        c.range(
            "absolute_tolerance",
            self.absolute_tolerance,
            0.0,
            1e-3,
            false,
            "m",
        );
        c.count("max_iterations", self.max_iterations, 1, 10_000);
        c.count(
            "min_iterations",
            self.min_iterations,
            1,
            self.max_iterations.max(1),
        );
        c.count("max_step_halvings", self.max_step_halvings, 0, 20);
        if let Some(m) = &self.measures {
            if m.is_empty() {
                c.fail(
                    "measures",
                    "[]".into(),
                    "give at least one measure, or omit the key".into(),
                );
            }
            for (i, spec) in m.iter().enumerate() {
                spec.check(&mut c, i);
            }
        }
        self.acceleration.check(&mut c);
        c.finish()
    }

    /// The measures in force (explicit list or the default pair).
    #[must_use]
    pub fn measure_specs(&self) -> Vec<MeasureSpec> {
        self.measures.clone().unwrap_or_else(|| {
            let mut v = vec![
                MeasureSpec {
                    kind: MeasureKind::Relative,
                    data: MeasureData::Displacement,
                    limit: self.tolerance,
                    floor: Some(self.absolute_tolerance),
                    suffices: false,
                    strict: false,
                },
                MeasureSpec {
                    kind: MeasureKind::Relative,
                    data: MeasureData::Rate,
                    limit: self.tolerance,
                    floor: Some(self.absolute_tolerance * 1e3),
                    suffices: false,
                    strict: false,
                },
            ];
            if self.scheme == SchemeKind::ParallelImplicit {
                // Jacobi iterates the loads too: they must have settled as well.
                v.push(MeasureSpec {
                    kind: MeasureKind::Relative,
                    data: MeasureData::Force,
                    limit: self.tolerance,
                    floor: None,
                    suffices: false,
                    strict: false,
                });
            }
            v
        })
    }
}
