//! Acceleration of the coupling fixed-point iteration `x ← H(x)`.

use interfaces::Checker;
use serde::{Deserialize, Serialize};

/// Chooses the next input from the last input and the partitions' output.
pub trait Acceleration: std::fmt::Debug + Send {
    /// Name for reports.
    fn name(&self) -> &'static str;
    /// Called at the start of every time step; `weights` scale each interface
    /// entry to comparable units; the first `primary` entries are the
    /// deflections, the coupling variable proper (scalar relaxation is tuned on
    /// them: the rates follow the deflections and would only blur the estimate).
    fn reset(&mut self, weights: &[f64], primary: usize);
    /// Overwrites `input` (the iterate the vehicle used) with the next iterate,
    /// given `output = H(input)`.
    fn next(&mut self, input: &mut [f64], output: &[f64]);
}

/// `[coupling] acceleration = { kind = ..., ... }`, or only the kind's name
/// (`acceleration = "aitken"`) where its parameters may take their defaults.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case", deny_unknown_fields)]
#[serde(remote = "Self")]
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
    /// Interface quasi-Newton with inverse Jacobian from a least-squares fit
    /// (IQN-ILS, Degroote et al. 2009).
    IqnIls {
        /// ω of the very first iteration (no columns yet), in (0, 1].
        #[serde(default = "default_initial_relaxation")]
        initial_relaxation: f64,
        /// Time steps whose columns are reused (0 = only the current step).
        #[serde(default = "default_reuse")]
        reuse_steps: usize,
        /// QR filter: columns whose new direction is below this fraction of their norm are dropped.
        #[serde(default = "default_filter")]
        filter: f64,
    },
}

/// The kinds, as a scenario names them.
const KINDS: &str = "\"none\", \"constant\", \"aitken\", \"iqn-ils\"";

impl Serialize for AccelerationParams {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        Self::serialize(self, s)
    }
}

impl<'de> Deserialize<'de> for AccelerationParams {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct Spec;
        impl<'de> serde::de::Visitor<'de> for Spec {
            type Value = AccelerationParams;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                write!(
                    f,
                    "one of {KINDS} or a table such as {{ kind = \"constant\", relaxation = 0.5 }}"
                )
            }
            fn visit_str<E: serde::de::Error>(self, kind: &str) -> Result<Self::Value, E> {
                match kind {
                    "none" => Ok(AccelerationParams::None),
                    "aitken" => Ok(AccelerationParams::Aitken {
                        initial_relaxation: default_initial_relaxation(),
                    }),
                    "iqn-ils" => Ok(AccelerationParams::IqnIls {
                        initial_relaxation: default_initial_relaxation(),
                        reuse_steps: default_reuse(),
                        filter: default_filter(),
                    }),
                    "constant" => Err(E::custom(
                        "`constant` needs its factor: { kind = \"constant\", relaxation = 0.5 } (relaxation in (0, 1])",
                    )),
                    other => Err(E::custom(format!(
                        "unknown acceleration `{other}`: one of {KINDS}"
                    ))),
                }
            }
            fn visit_map<A: serde::de::MapAccess<'de>>(
                self,
                map: A,
            ) -> Result<Self::Value, A::Error> {
                AccelerationParams::deserialize(serde::de::value::MapAccessDeserializer::new(map))
            }
        }
        d.deserialize_any(Spec)
    }
}

fn default_reuse() -> usize {
    8
}
fn default_filter() -> f64 {
    1e-10
}

fn default_initial_relaxation() -> f64 {
    0.5
}

/// A relaxation factor must be in (0, 1].
fn relaxation_in_range(c: &mut Checker, key: &str, value: f64) {
    c.range(key, value, 1e-6, 1.0, false, "relaxation factor");
}

impl AccelerationParams {
    pub(crate) fn check(&self, c: &mut Checker) {
        match self {
            AccelerationParams::None => {}
            AccelerationParams::Constant { relaxation } => {
                relaxation_in_range(c, "acceleration.relaxation", *relaxation);
            }
            AccelerationParams::Aitken { initial_relaxation } => {
                relaxation_in_range(c, "acceleration.initial_relaxation", *initial_relaxation);
            }
            AccelerationParams::IqnIls {
                initial_relaxation,
                reuse_steps,
                filter,
            } => {
                relaxation_in_range(c, "acceleration.initial_relaxation", *initial_relaxation);
                c.count("acceleration.reuse_steps", *reuse_steps, 0, 100);
                c.range("acceleration.filter", *filter, 0.0, 0.5, false, "fraction");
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
                weights: Vec::new(),
                primary: usize::MAX,
            }),
            AccelerationParams::IqnIls {
                initial_relaxation,
                reuse_steps,
                filter,
            } => Box::new(IqnIls::new(initial_relaxation, reuse_steps, filter)),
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
    fn reset(&mut self, _weights: &[f64], _primary: usize) {}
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
    weights: Vec<f64>,
    primary: usize,
}

impl Acceleration for Aitken {
    fn name(&self) -> &'static str {
        "aitken"
    }
    fn reset(&mut self, weights: &[f64], primary: usize) {
        self.prev_residual.clear();
        self.omega = self.initial;
        self.weights.clear();
        self.weights.extend_from_slice(weights);
        self.primary = primary;
    }
    fn next(&mut self, input: &mut [f64], output: &[f64]) {
        self.residual.clear();
        self.residual
            .extend(input.iter().zip(output).map(|(x, h)| h - x));
        if self.prev_residual.len() == self.residual.len() {
            // Inner products in scaled units, so that no block dominates.
            let (mut num, mut den) = (0.0, 0.0);
            for (i, (r, p)) in self
                .residual
                .iter()
                .zip(&self.prev_residual)
                .enumerate()
                .take(self.primary)
            {
                let w2 = self.weights.get(i).map_or(1.0, |w| w * w);
                let d = r - p;
                num += p * d * w2;
                den += d * d * w2;
            }
            if den > 0.0 {
                self.omega = -self.omega * num / den;
            }
            // A vanishing or runaway factor would freeze or blow up the
            // iteration: restart from the initial relaxation.
            if !self.omega.is_finite() || self.omega.abs() < 1e-4 || self.omega.abs() > 1e4 {
                self.omega = self.initial;
            }
        } else {
            self.omega = self.initial;
        }
        // Relax the deflections; the rates (secondary entries) take the new
        // output directly: their error does not feed back through a relaxed
        // factor tuned for the deflections.
        for (i, (x, r)) in input.iter_mut().zip(&self.residual).enumerate() {
            *x += if i < self.primary { self.omega } else { 1.0 } * r;
        }
        std::mem::swap(&mut self.prev_residual, &mut self.residual);
    }
}

/// One secant pair: Δr (scaled residual difference) and Δx̃ (output difference).
#[derive(Debug, Clone)]
struct Column {
    dr: Vec<f64>,
    dx: Vec<f64>,
    step: u64,
}

/// IQN-ILS: `xₖ₊₁ = x̃ₖ + W α`, `α = argmin ‖V α + rₖ‖` with V the residual
/// differences and W the output differences of this and the last
/// `reuse_steps` time steps. Near-dependent columns are removed by a filtered
/// modified Gram–Schmidt QR (newest kept). If the residual grows twice in a
/// row (a non-smooth operator, e.g. a wheel leaving the deck), the columns are
/// dropped and the iteration falls back to relaxation.
///
/// Every buffer is kept between calls (retired columns are recycled), so an
/// iteration allocates nothing: with a few interface values and a few dozen
/// kept columns the allocations were most of its cost, more than the
/// coupling iterations it saves on a small problem. The QR stops at `n`
/// orthonormal columns (no further column can be kept then).
#[derive(Debug, Clone)]
struct IqnIls {
    initial: f64,
    reuse_steps: usize,
    filter: f64,
    weights: Vec<f64>,
    columns: Vec<Column>,
    /// Retired columns, their vectors reused by the next ones.
    spare: Vec<Column>,
    /// (scaled residual, output) of the previous iteration of this step.
    prev: Option<(Vec<f64>, Vec<f64>)>,
    /// Scratch: the residual of this iteration; the QR's orthonormal columns
    /// (`n` values each, one after another), `R` by columns (`R[i][j]` at
    /// `j·(j+1)/2 + i`), the kept columns' indices, `Qᵀ(−r)` and α.
    r: Vec<f64>,
    q: Vec<f64>,
    rmat: Vec<f64>,
    kept: Vec<usize>,
    rhs: Vec<f64>,
    alpha: Vec<f64>,
    step_index: u64,
    stalls: usize,
    last_norm: f64,
}

impl IqnIls {
    fn new(initial: f64, reuse_steps: usize, filter: f64) -> Self {
        Self {
            initial,
            reuse_steps,
            filter,
            weights: Vec::new(),
            columns: Vec::new(),
            spare: Vec::new(),
            prev: None,
            r: Vec::new(),
            q: Vec::new(),
            rmat: Vec::new(),
            kept: Vec::new(),
            rhs: Vec::new(),
            alpha: Vec::new(),
            step_index: 0,
            stalls: 0,
            last_norm: f64::INFINITY,
        }
    }

    fn relax(&self, input: &mut [f64], output: &[f64], omega: f64) {
        for (x, h) in input.iter_mut().zip(output) {
            *x += omega * (h - *x);
        }
    }

    /// Moves every column into the spares.
    fn retire_all(&mut self) {
        self.spare.append(&mut self.columns);
    }
}

impl Acceleration for IqnIls {
    fn name(&self) -> &'static str {
        "iqn-ils"
    }

    fn reset(&mut self, weights: &[f64], _primary: usize) {
        self.step_index += 1;
        if self.weights.len() != weights.len() {
            self.retire_all();
        }
        self.weights.clear();
        self.weights.extend_from_slice(weights);
        let oldest = self.step_index.saturating_sub(self.reuse_steps as u64);
        let now = self.step_index;
        // `retain`, recycling what it drops (order kept).
        let mut i = 0;
        while i < self.columns.len() {
            let c = &self.columns[i];
            if c.step >= oldest && c.step < now {
                i += 1;
            } else {
                let c = self.columns.remove(i);
                self.spare.push(c);
            }
        }
        if let Some((r, x)) = self.prev.take() {
            // Keep the two vectors' storage for this step's first iteration.
            self.spare.push(Column {
                dr: r,
                dx: x,
                step: 0,
            });
        }
        self.stalls = 0;
        self.last_norm = f64::INFINITY;
    }

    fn next(&mut self, input: &mut [f64], output: &[f64]) {
        let n = input.len();
        let w = |i: usize| self.weights.get(i).copied().unwrap_or(1.0);
        let mut r = std::mem::take(&mut self.r);
        r.clear();
        r.extend((0..n).map(|i| (output[i] - input[i]) * w(i)));
        let norm = r.iter().map(|v| v * v).sum::<f64>().sqrt();
        let prev = self.prev.take();
        let (mut pr, mut px) = match prev {
            Some((pr, px)) => {
                if pr.len() == n {
                    let mut col = self.spare.pop().unwrap_or(Column {
                        dr: Vec::new(),
                        dx: Vec::new(),
                        step: 0,
                    });
                    col.dr.clear();
                    col.dr.extend((0..n).map(|i| r[i] - pr[i]));
                    col.dx.clear();
                    col.dx.extend((0..n).map(|i| output[i] - px[i]));
                    col.step = self.step_index;
                    self.columns.push(col);
                }
                (pr, px)
            }
            None => match self.spare.pop() {
                Some(c) => (c.dr, c.dx),
                None => (Vec::new(), Vec::new()),
            },
        };
        self.stalls = if norm > self.last_norm {
            self.stalls + 1
        } else {
            0
        };
        self.last_norm = norm;
        pr.clear();
        pr.extend_from_slice(&r);
        px.clear();
        px.extend_from_slice(output);
        self.prev = Some((pr, px));
        if self.stalls >= 2 {
            // Non-smooth or inconsistent secant information: start over.
            self.retire_all();
            self.stalls = 0;
            self.relax(input, output, self.initial);
            self.r = r;
            return;
        }
        // Filtered modified Gram–Schmidt, newest column first.
        let (q, rmat, kept) = (&mut self.q, &mut self.rmat, &mut self.kept);
        q.clear();
        rmat.clear();
        kept.clear();
        for (ci, col) in self.columns.iter().enumerate().rev() {
            let m = kept.len();
            if m >= n {
                // `n` orthonormal columns span the space: nothing more is kept.
                break;
            }
            // The candidate `v` lives after the kept columns in `q`.
            q.extend_from_slice(&col.dr);
            let cn = q[m * n..].iter().map(|x| x * x).sum::<f64>().sqrt();
            if cn == 0.0 {
                q.truncate(m * n);
                continue;
            }
            let mark = rmat.len();
            for i in 0..m {
                let (head, v) = q.split_at_mut(m * n);
                let qi = &head[i * n..(i + 1) * n];
                let d: f64 = qi.iter().zip(v.iter()).map(|(a, b)| a * b).sum();
                for (vk, qk) in v.iter_mut().zip(qi) {
                    *vk -= d * qk;
                }
                rmat.push(d);
            }
            let v = &mut q[m * n..];
            let vn = v.iter().map(|x| x * x).sum::<f64>().sqrt();
            if vn < self.filter * cn {
                q.truncate(m * n);
                rmat.truncate(mark);
                continue;
            }
            for vk in v.iter_mut() {
                *vk /= vn;
            }
            rmat.push(vn);
            kept.push(ci);
        }
        if kept.is_empty() {
            self.relax(input, output, self.initial);
            self.r = r;
            return;
        }
        // α = R⁻¹ Qᵀ(−r), back substitution on the upper-triangular R.
        let m = kept.len();
        let at = |i: usize, j: usize| j * (j + 1) / 2 + i; // R[i][j], i ≤ j
        self.rhs.clear();
        self.rhs.extend(
            q.chunks_exact(n)
                .map(|qi| -qi.iter().zip(&r).map(|(a, b)| a * b).sum::<f64>()),
        );
        self.alpha.clear();
        self.alpha.resize(m, 0.0);
        for i in (0..m).rev() {
            let mut s = self.rhs[i];
            for j in i + 1..m {
                s -= rmat[at(i, j)] * self.alpha[j];
            }
            self.alpha[i] = s / rmat[at(i, i)];
        }
        for i in 0..n {
            let mut x = output[i];
            for (j, &ci) in kept.iter().enumerate() {
                x += self.columns[ci].dx[i] * self.alpha[j];
            }
            input[i] = x;
        }
        self.r = r;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    // The IQN-ILS as first written (a vector per column, per iteration and
    // per QR step): the reference the allocation-free one must equal bit for
    // bit.
    /// (Reference) one secant pair: Δr (scaled residual difference) and Δx̃ (output difference).
    #[derive(Debug, Clone)]
    struct RefColumn {
        dr: Vec<f64>,
        dx: Vec<f64>,
        step: u64,
    }

    /// IQN-ILS: `xₖ₊₁ = x̃ₖ + W α`, `α = argmin ‖V α + rₖ‖` with V the residual
    /// differences and W the output differences of this and the last
    /// `reuse_steps` time steps. Near-dependent columns are removed by a filtered
    /// modified Gram–Schmidt QR (newest kept). If the residual grows twice in a
    /// row (a non-smooth operator, e.g. a wheel leaving the deck), the columns are
    /// dropped and the iteration falls back to relaxation.
    #[derive(Debug, Clone)]
    struct ReferenceIqnIls {
        initial: f64,
        reuse_steps: usize,
        filter: f64,
        weights: Vec<f64>,
        columns: Vec<RefColumn>,
        /// (scaled residual, output) of the previous iteration of this step.
        prev: Option<(Vec<f64>, Vec<f64>)>,
        step_index: u64,
        stalls: usize,
        last_norm: f64,
    }

    impl ReferenceIqnIls {
        fn relax(&self, input: &mut [f64], output: &[f64], omega: f64) {
            for (x, h) in input.iter_mut().zip(output) {
                *x += omega * (h - *x);
            }
        }
    }

    impl Acceleration for ReferenceIqnIls {
        fn name(&self) -> &'static str {
            "iqn-ils"
        }

        fn reset(&mut self, weights: &[f64], _primary: usize) {
            self.step_index += 1;
            if self.weights.len() != weights.len() {
                self.columns.clear();
            }
            self.weights.clear();
            self.weights.extend_from_slice(weights);
            let oldest = self.step_index.saturating_sub(self.reuse_steps as u64);
            self.columns
                .retain(|c| c.step >= oldest && c.step < self.step_index);
            self.prev = None;
            self.stalls = 0;
            self.last_norm = f64::INFINITY;
        }

        fn next(&mut self, input: &mut [f64], output: &[f64]) {
            let n = input.len();
            let w = |i: usize| self.weights.get(i).copied().unwrap_or(1.0);
            let r: Vec<f64> = (0..n).map(|i| (output[i] - input[i]) * w(i)).collect();
            let norm = r.iter().map(|v| v * v).sum::<f64>().sqrt();
            if let Some((pr, px)) = self.prev.take() {
                if pr.len() == n {
                    self.columns.push(RefColumn {
                        dr: (0..n).map(|i| r[i] - pr[i]).collect(),
                        dx: (0..n).map(|i| output[i] - px[i]).collect(),
                        step: self.step_index,
                    });
                }
            }
            self.stalls = if norm > self.last_norm {
                self.stalls + 1
            } else {
                0
            };
            self.last_norm = norm;
            self.prev = Some((r.clone(), output.to_vec()));
            if self.stalls >= 2 {
                // Non-smooth or inconsistent secant information: start over.
                self.columns.clear();
                self.stalls = 0;
                self.relax(input, output, self.initial);
                return;
            }
            // Filtered modified Gram–Schmidt, newest column first.
            let mut q: Vec<Vec<f64>> = Vec::new();
            let mut rmat: Vec<Vec<f64>> = Vec::new(); // rmat[j][i] = R[i][j]
            let mut kept: Vec<usize> = Vec::new();
            for (ci, col) in self.columns.iter().enumerate().rev() {
                let mut v = col.dr.clone();
                let cn = v.iter().map(|x| x * x).sum::<f64>().sqrt();
                if cn == 0.0 {
                    continue;
                }
                let mut coeffs = Vec::with_capacity(q.len() + 1);
                for qi in &q {
                    let d: f64 = qi.iter().zip(&v).map(|(a, b)| a * b).sum();
                    for (vk, qk) in v.iter_mut().zip(qi) {
                        *vk -= d * qk;
                    }
                    coeffs.push(d);
                }
                let vn = v.iter().map(|x| x * x).sum::<f64>().sqrt();
                if vn < self.filter * cn || q.len() >= n {
                    continue;
                }
                for vk in &mut v {
                    *vk /= vn;
                }
                coeffs.push(vn);
                q.push(v);
                rmat.push(coeffs);
                kept.push(ci);
            }
            if q.is_empty() {
                self.relax(input, output, self.initial);
                return;
            }
            // α = R⁻¹ Qᵀ(−r), back substitution on the upper-triangular R.
            let m = q.len();
            let rhs: Vec<f64> = q
                .iter()
                .map(|qi| -qi.iter().zip(&r).map(|(a, b)| a * b).sum::<f64>())
                .collect();
            let mut alpha = vec![0.0; m];
            for i in (0..m).rev() {
                let mut s = rhs[i];
                for j in i + 1..m {
                    s -= rmat[j][i] * alpha[j];
                }
                alpha[i] = s / rmat[i][i];
            }
            for i in 0..n {
                let mut x = output[i];
                for (j, &ci) in kept.iter().enumerate() {
                    x += self.columns[ci].dx[i] * alpha[j];
                }
                input[i] = x;
            }
        }
    }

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
        acc.reset(&[1.0], 1);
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

    /// The allocation-free IQN-ILS computes what the first form computed,
    /// bit for bit: over time steps of a smooth map (columns reused across
    /// steps, more columns than unknowns), a non-smooth one (residual
    /// growth: the columns dropped) and an interface whose size changes.
    #[test]
    fn iqn_ils_equals_its_first_form_bit_for_bit() {
        let params = |reuse| AccelerationParams::IqnIls {
            initial_relaxation: 0.3,
            reuse_steps: reuse,
            filter: 1e-10,
        };
        for reuse in [0, 2, 8] {
            let mut lean = params(reuse).build();
            let AccelerationParams::IqnIls {
                initial_relaxation,
                reuse_steps,
                filter,
            } = params(reuse)
            else {
                unreachable!()
            };
            let mut first = ReferenceIqnIls {
                initial: initial_relaxation,
                reuse_steps,
                filter,
                weights: Vec::new(),
                columns: Vec::new(),
                prev: None,
                step_index: 0,
                stalls: 0,
                last_norm: f64::INFINITY,
            };
            let mut calls = 0;
            for step in 0..40usize {
                let n = if step < 25 { 4 } else { 3 };
                let rough = step % 7 == 3;
                let weights: Vec<f64> = (0..n).map(|i| 1.0 + 0.5 * i as f64).collect();
                lean.reset(&weights, 2);
                first.reset(&weights, 2);
                let t = step as f64 * 0.1;
                let h = |x: &[f64]| -> Vec<f64> {
                    (0..n)
                        .map(|i| {
                            let coupling: f64 = (0..n)
                                .map(|j| 0.4 * ((i + 2 * j) as f64 - 2.5).sin() * x[j])
                                .sum();
                            let kink = if rough { 0.8 * (x[i] - 0.1).abs() } else { 0.0 };
                            coupling + 0.2 * x[i].sin() + (t + i as f64).cos() + kink
                        })
                        .collect()
                };
                let (mut a, mut b) = (vec![0.1; n], vec![0.1; n]);
                for _ in 0..12 {
                    let (oa, ob) = (h(&a), h(&b));
                    lean.next(&mut a, &oa);
                    first.next(&mut b, &ob);
                    calls += 1;
                    let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
                    assert_eq!(bits(&a), bits(&b), "reuse {reuse}, step {step}");
                }
            }
            assert_eq!(calls, 480);
        }
    }

    /// IQN-ILS solves a linear fixed point H(x) = A x + b in at most dim + 1
    /// iterations, even when plain iteration diverges.
    #[test]
    fn iqn_ils_solves_a_divergent_linear_system() {
        let a = [[0.5, -2.0, 0.3], [1.5, 0.2, 0.0], [0.0, 0.7, -1.4]];
        let b = [1.0, -2.0, 0.5];
        let h = |x: &[f64]| -> Vec<f64> {
            (0..3)
                .map(|i| (0..3).map(|j| a[i][j] * x[j]).sum::<f64>() + b[i])
                .collect()
        };
        let mut acc = AccelerationParams::IqnIls {
            initial_relaxation: 0.1,
            reuse_steps: 0,
            filter: 1e-12,
        }
        .build();
        acc.reset(&[1.0; 3], 3);
        let mut x = vec![0.0; 3];
        let mut iterations = 0;
        loop {
            let out = h(&x);
            let res: f64 = out
                .iter()
                .zip(&x)
                .map(|(o, i)| (o - i).powi(2))
                .sum::<f64>()
                .sqrt();
            iterations += 1;
            if res < 1e-12 {
                break;
            }
            assert!(iterations <= 6, "IQN-ILS did not converge: residual {res}");
            acc.next(&mut x, &out);
        }
        assert!(iterations <= 5, "{iterations} iterations");
    }
}
