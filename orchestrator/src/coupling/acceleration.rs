//! Acceleration of the coupling fixed-point iteration `x ← H(x)`.

use interfaces::params::Checker;
use serde::{Deserialize, Serialize};

/// Chooses the next input from the last input and the partitions' output.
pub trait Acceleration: std::fmt::Debug + Send {
    /// Name for reports.
    fn name(&self) -> &'static str;
    /// Called at the start of every time step.
    fn reset(&mut self);
    /// Overwrites `input` (the iterate the vehicle used) with the next iterate,
    /// given `output = H(input)`.
    fn next(&mut self, input: &mut [f64], output: &[f64]);
}

/// `[coupling] acceleration = { kind = ..., ... }`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case", deny_unknown_fields)]
pub enum AccelerationParams {
    /// Plain fixed point: next input = output.
    #[default]
    None,
    /// Constant under-relaxation: `x ← x + ω (H(x) − x)`.
    Constant {
        /// ω in (0, 1].
        relaxation: f64,
    },
    /// Aitken Δ² dynamic relaxation.
    Aitken {
        /// ω of the first iteration of each step, in (0, 1].
        #[serde(default = "default_initial_relaxation")]
        initial_relaxation: f64,
    },
}

fn default_initial_relaxation() -> f64 {
    0.5
}

impl AccelerationParams {
    pub(crate) fn check(&self, c: &mut Checker) {
        match self {
            AccelerationParams::None => {}
            AccelerationParams::Constant { relaxation } => {
                c.range(
                    "acceleration.relaxation",
                    *relaxation,
                    1e-6,
                    1.0,
                    false,
                    "relaxation factor",
                );
            }
            AccelerationParams::Aitken { initial_relaxation } => {
                c.range(
                    "acceleration.initial_relaxation",
                    *initial_relaxation,
                    1e-6,
                    1.0,
                    false,
                    "relaxation factor",
                );
            }
        }
    }

    /// Builds the acceleration.
    #[must_use]
    pub fn build(&self) -> Box<dyn Acceleration> {
        match *self {
            AccelerationParams::None => Box::new(Constant {
                omega: 1.0,
                name: "none",
            }),
            AccelerationParams::Constant { relaxation } => Box::new(Constant {
                omega: relaxation,
                name: "constant",
            }),
            AccelerationParams::Aitken { initial_relaxation } => Box::new(Aitken {
                initial: initial_relaxation,
                omega: initial_relaxation,
                prev_residual: Vec::new(),
                residual: Vec::new(),
            }),
        }
    }
}

/// Constant relaxation (ω = 1: plain Gauss–Seidel).
#[derive(Debug, Clone)]
struct Constant {
    omega: f64,
    name: &'static str,
}

impl Acceleration for Constant {
    fn name(&self) -> &'static str {
        self.name
    }
    fn reset(&mut self) {}
    fn next(&mut self, input: &mut [f64], output: &[f64]) {
        for (x, h) in input.iter_mut().zip(output) {
            *x += self.omega * (h - *x);
        }
    }
}

/// Aitken: `ωₖ = −ωₖ₋₁ rₖ₋₁ᵀ(rₖ − rₖ₋₁) / ‖rₖ − rₖ₋₁‖²`, `r = H(x) − x`.
#[derive(Debug, Clone)]
struct Aitken {
    initial: f64,
    omega: f64,
    prev_residual: Vec<f64>,
    residual: Vec<f64>,
}

impl Acceleration for Aitken {
    fn name(&self) -> &'static str {
        "aitken"
    }
    fn reset(&mut self) {
        self.prev_residual.clear();
        self.omega = self.initial;
    }
    fn next(&mut self, input: &mut [f64], output: &[f64]) {
        self.residual.clear();
        self.residual
            .extend(input.iter().zip(output).map(|(x, h)| h - x));
        if self.prev_residual.len() == self.residual.len() {
            let (mut num, mut den) = (0.0, 0.0);
            for (r, p) in self.residual.iter().zip(&self.prev_residual) {
                let d = r - p;
                num += p * d;
                den += d * d;
            }
            if den > 0.0 {
                self.omega = -self.omega * num / den;
            }
        } else {
            self.omega = self.initial;
        }
        for (x, r) in input.iter_mut().zip(&self.residual) {
            *x += self.omega * r;
        }
        std::mem::swap(&mut self.prev_residual, &mut self.residual);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A linear contraction-free map H(x) = a x + b with |a| > 1 diverges under
    /// plain fixed-point iteration; Aitken finds its fixed point b / (1 − a).
    #[test]
    fn aitken_solves_a_divergent_linear_map() {
        let (a, b) = (-3.0, 2.0);
        let h = |x: f64| a * x + b;
        let mut acc = AccelerationParams::Aitken {
            initial_relaxation: 0.1,
        }
        .build();
        acc.reset();
        let mut x = [0.0];
        for _ in 0..20 {
            let out = [h(x[0])];
            if (out[0] - x[0]).abs() < 1e-14 {
                break;
            }
            acc.next(&mut x, &out);
        }
        assert!((x[0] - b / (1.0 - a)).abs() < 1e-12, "{}", x[0]);

        let mut plain = AccelerationParams::None.build();
        let mut y = [0.0];
        for _ in 0..20 {
            let out = [h(y[0])];
            plain.next(&mut y, &out);
        }
        assert!(y[0].abs() > 1e6, "plain iteration should diverge");
    }
}
