//! Convergence measures of the coupling iteration (preCICE style).
//!
//! Each measure looks at one kind of interface data, compares the values the
//! vehicle was given (`input`) with what the bridge returned (`output`) — or,
//! for forces, successive iterates — and says whether it is satisfied. Several
//! measures combine: a step converges when every measure is satisfied, or when
//! one marked `suffices` is; `min_iterations` is always honoured.

use interfaces::Checker;
use serde::{Deserialize, Serialize};

/// Result of measuring one iteration.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Measurement {
    /// The measure's value (e.g. the relative update norm).
    pub value: f64,
    /// Whether the measure is satisfied.
    pub converged: bool,
    /// Which criterion holds (if any).
    pub criterion: Criterion,
    /// The measured quantity relative to that criterion's bound (≤ 1 when it
    /// holds; for an unmet measure, the value relative to its limit).
    pub ratio: f64,
}

/// The criterion that satisfied a measure.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Criterion {
    /// The measure's own limit.
    Limit,
    /// The absolute floor of a relative measure (the data are ≈ 0).
    Floor,
    /// Not met.
    #[default]
    Unmet,
}

/// Decides whether a coupling iteration has converged.
pub trait ConvergenceMeasure: std::fmt::Debug + Send {
    /// Name for reports, e.g. `relative(displacement) ≤ 1e-10`.
    fn describe(&self) -> String;
    /// Called at the start of every time step.
    fn reset(&mut self) {}
    /// Measures iteration `iteration` (1-based) from the previous and the new values.
    fn measure(&mut self, iteration: usize, previous: &[f64], new: &[f64]) -> Measurement;
}

fn norms(previous: &[f64], new: &[f64]) -> (f64, f64) {
    let (mut d2, mut o2) = (0.0, 0.0);
    for (p, o) in previous.iter().zip(new) {
        d2 += (o - p) * (o - p);
        o2 += o * o;
    }
    (d2.sqrt(), o2.sqrt())
}

/// Relative measure with an absolute floor: converged when
/// `‖new − previous‖ ≤ limit · ‖new‖` or `‖new − previous‖ ≤ floor`.
#[derive(Clone, Debug, PartialEq)]
pub struct RelativeMeasure {
    /// Relative limit.
    pub limit: f64,
    /// Absolute floor (same unit as the data).
    pub floor: f64,
    /// Data name for reports.
    pub data: &'static str,
}

impl ConvergenceMeasure for RelativeMeasure {
    fn describe(&self) -> String {
        format!(
            "relative({}) ≤ {:e} (floor {:e})",
            self.data, self.limit, self.floor
        )
    }

    fn measure(&mut self, _iteration: usize, previous: &[f64], new: &[f64]) -> Measurement {
        let (d, o) = norms(previous, new);
        // With a zero output (no wheel on the deck) the value is the absolute update.
        let value = if o > 0.0 { d / o } else { d };
        let ratio = |d: f64, bound: f64| if d == 0.0 { 0.0 } else { d / bound };
        let (criterion, r) = if d <= self.limit * o {
            (Criterion::Limit, ratio(d, self.limit * o))
        } else if d <= self.floor {
            (Criterion::Floor, ratio(d, self.floor))
        } else {
            (Criterion::Unmet, value / self.limit)
        };
        Measurement {
            value,
            converged: criterion != Criterion::Unmet,
            criterion,
            ratio: r,
        }
    }
}

/// Absolute measure: `‖new − previous‖ ≤ limit`.
#[derive(Clone, Debug, PartialEq)]
pub struct AbsoluteMeasure {
    /// Limit (unit of the data).
    pub limit: f64,
    /// Data name for reports.
    pub data: &'static str,
}

impl ConvergenceMeasure for AbsoluteMeasure {
    fn describe(&self) -> String {
        format!("absolute({}) ≤ {:e}", self.data, self.limit)
    }

    fn measure(&mut self, _iteration: usize, previous: &[f64], new: &[f64]) -> Measurement {
        let (d, _) = norms(previous, new);
        let converged = d <= self.limit;
        Measurement {
            value: d,
            converged,
            criterion: if converged {
                Criterion::Limit
            } else {
                Criterion::Unmet
            },
            ratio: if d == 0.0 { 0.0 } else { d / self.limit },
        }
    }
}

/// Residual-relative measure: `‖rₖ‖ / ‖r₁‖ ≤ limit`, with `r = new − previous`
/// and `r₁` the first residual of the time step.
#[derive(Clone, Debug, PartialEq)]
pub struct ResidualRelativeMeasure {
    /// Limit.
    pub limit: f64,
    /// Data name for reports.
    pub data: &'static str,
    first: f64,
}

impl ConvergenceMeasure for ResidualRelativeMeasure {
    fn describe(&self) -> String {
        format!("residual-relative({}) ≤ {:e}", self.data, self.limit)
    }

    fn reset(&mut self) {
        self.first = f64::NAN;
    }

    fn measure(&mut self, iteration: usize, previous: &[f64], new: &[f64]) -> Measurement {
        let (d, _) = norms(previous, new);
        if iteration == 1 || self.first.is_nan() {
            self.first = d;
        }
        let value = if self.first > 0.0 {
            d / self.first
        } else {
            0.0
        };
        let converged = self.first == 0.0 || (iteration > 1 && value <= self.limit);
        Measurement {
            value,
            converged,
            criterion: if converged {
                Criterion::Limit
            } else {
                Criterion::Unmet
            },
            ratio: if value == 0.0 {
                0.0
            } else {
                value / self.limit
            },
        }
    }
}

/// Which interface data a measure watches.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum MeasureData {
    /// Deck deflection under the wheels, m.
    Displacement,
    /// Its total rate, m/s.
    Rate,
    /// Contact forces between successive iterations, N.
    Force,
}

impl MeasureData {
    /// Name.
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            MeasureData::Displacement => "displacement",
            MeasureData::Rate => "rate",
            MeasureData::Force => "force",
        }
    }
}

/// Kind of a measure.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum MeasureKind {
    /// `‖Δ‖ ≤ limit`.
    Absolute,
    /// `‖Δ‖ ≤ limit ‖x‖` (or `≤ floor`).
    Relative,
    /// `‖rₖ‖/‖r₁‖ ≤ limit`.
    ResidualRelative,
}

/// `[coupling] measures = [{ kind = "relative", data = "displacement", limit = 1e-10 }, …]`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MeasureSpec {
    /// `absolute` | `relative` | `residual-relative`.
    pub kind: MeasureKind,
    /// `displacement` | `rate` | `force`.
    pub data: MeasureData,
    /// The limit.
    pub limit: f64,
    /// Relative measures: absolute floor (unit of the data; default 1e-15 m, 1e-12 m/s, 1e-6 N).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub floor: Option<f64>,
    /// This measure alone is enough for convergence.
    #[serde(default)]
    pub suffices: bool,
    /// If this measure is not met by `max_iterations`, the run fails whatever
    /// `on_nonconvergence` says.
    #[serde(default)]
    pub strict: bool,
}

impl MeasureSpec {
    /// Default floor of a relative measure on `data`.
    #[must_use]
    pub fn default_floor(data: MeasureData) -> f64 {
        match data {
            MeasureData::Displacement => 1e-15,
            MeasureData::Rate => 1e-12,
            MeasureData::Force => 1e-6,
        }
    }

    /// Builds the measure.
    #[must_use]
    pub fn build(&self) -> Box<dyn ConvergenceMeasure> {
        let data = self.data.name();
        match self.kind {
            MeasureKind::Absolute => Box::new(AbsoluteMeasure {
                limit: self.limit,
                data,
            }),
            MeasureKind::Relative => Box::new(RelativeMeasure {
                limit: self.limit,
                floor: self.floor.unwrap_or_else(|| Self::default_floor(self.data)),
                data,
            }),
            MeasureKind::ResidualRelative => Box::new(ResidualRelativeMeasure {
                limit: self.limit,
                data,
                first: f64::NAN,
            }),
        }
    }

    pub(crate) fn check(&self, c: &mut Checker, i: usize) {
        c.range(
            &format!("measures[{i}].limit"),
            self.limit,
            0.0,
            1e6,
            false,
            "unit of the data (relative: fraction)",
        );
        if let Some(f) = self.floor {
            c.range(
                &format!("measures[{i}].floor"),
                f,
                0.0,
                1e6,
                false,
                "unit of the data",
            );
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
            data: "displacement",
        };
        assert!(m.measure(1, &[1.0, 1.0], &[1.0005, 1.0]).converged);
        assert!(!m.measure(1, &[1.0, 1.0], &[1.01, 1.0]).converged);
        let z = m.measure(1, &[0.0], &[0.0]);
        assert!(z.converged && z.value == 0.0);
        assert!(m.measure(1, &[0.0], &[1e-13]).converged);
        assert!(!m.measure(1, &[0.0], &[1e-9]).converged);
    }

    #[test]
    fn residual_relative_needs_a_reduction() {
        let mut m = ResidualRelativeMeasure {
            limit: 0.01,
            data: "force",
            first: f64::NAN,
        };
        m.reset();
        assert!(!m.measure(1, &[0.0], &[1.0]).converged);
        assert!(!m.measure(2, &[0.0], &[0.1]).converged);
        assert!(m.measure(3, &[0.0], &[0.005]).converged);
    }

    #[test]
    fn absolute() {
        let mut m = AbsoluteMeasure {
            limit: 0.5,
            data: "force",
        };
        assert!(m.measure(1, &[1.0], &[1.4]).converged);
        assert!(!m.measure(1, &[1.0], &[1.6]).converged);
    }
}
