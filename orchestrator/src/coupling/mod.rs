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
pub use convergence::{ConvergenceMeasure, RelativeMeasure};
pub use scheme::{Coupler, CouplingError, Partition, StepReport};

use interfaces::params::Checker;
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
    /// One vehicle pass and one bridge pass per step, no iteration (lagged deck).
    Explicit,
}

impl SchemeKind {
    /// The scheme's name as written in scenarios.
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            SchemeKind::Implicit => "implicit",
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
    /// Acceleration of the fixed-point iteration.
    #[serde(default)]
    pub acceleration: AccelerationParams,
}

impl Default for CouplingParams {
    fn default() -> Self {
        Self {
            scheme: SchemeKind::default(),
            tolerance: default_tolerance(),
            absolute_tolerance: default_absolute_tolerance(),
            max_iterations: default_max_iterations(),
            acceleration: AccelerationParams::default(),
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
        self.acceleration.check(&mut c);
        c.finish()
    }
}
