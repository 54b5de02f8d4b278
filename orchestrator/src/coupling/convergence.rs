//! Convergence measures of the coupling iteration.

/// Result of measuring one iteration.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Measurement {
    /// The measure's value (e.g. the relative update norm).
    pub value: f64,
    /// Whether the measure is satisfied.
    pub converged: bool,
}

/// Decides whether a coupling iteration has converged, from the interface
/// values the vehicle used (`input`) and those the bridge returned (`output`).
pub trait ConvergenceMeasure: std::fmt::Debug + Send {
    /// Name for reports, e.g. `relative(displacement) ≤ 1e-10`.
    fn describe(&self) -> String;
    /// Called at the start of every time step.
    fn reset(&mut self) {}
    /// Measures iteration `iteration` (1-based).
    fn measure(&mut self, iteration: usize, input: &[f64], output: &[f64]) -> Measurement;
}

/// Relative measure with an absolute floor: converged when
/// `‖out − in‖ ≤ limit · ‖out‖` or `‖out − in‖ ≤ floor`.
#[derive(Clone, Debug, PartialEq)]
pub struct RelativeMeasure {
    /// Relative limit.
    pub limit: f64,
    /// Absolute floor (same unit as the data).
    pub floor: f64,
}

impl ConvergenceMeasure for RelativeMeasure {
    fn describe(&self) -> String {
        format!(
            "relative(displacement) ≤ {:e} (floor {:e} m)",
            self.limit, self.floor
        )
    }

    fn measure(&mut self, _iteration: usize, input: &[f64], output: &[f64]) -> Measurement {
        let (mut d2, mut o2) = (0.0, 0.0);
        for (i, o) in input.iter().zip(output) {
            d2 += (o - i) * (o - i);
            o2 += o * o;
        }
        let (d, o) = (d2.sqrt(), o2.sqrt());
        let value = if o > 0.0 {
            d / o
        } else if d > 0.0 {
            f64::INFINITY
        } else {
            0.0
        };
        Measurement {
            value,
            converged: d <= self.limit * o || d <= self.floor,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn relative_with_floor() {
        let mut m = RelativeMeasure {
            limit: 1e-3,
            floor: 1e-12,
        };
        assert!(m.measure(1, &[1.0, 1.0], &[1.0005, 1.0]).converged);
        assert!(!m.measure(1, &[1.0, 1.0], &[1.01, 1.0]).converged);
        let z = m.measure(1, &[0.0], &[0.0]);
        assert!(z.converged && z.value == 0.0);
        assert!(m.measure(1, &[0.0], &[1e-13]).converged);
        assert!(!m.measure(1, &[0.0], &[1e-9]).converged);
    }
}
