//! The Newmark-β integrator family shared by every partition.
//!
//! Both partitions (and the orchestrator's monolithic reference) integrate with
//! the same scheme, so that a converged partitioned run and the monolithic solve
//! are the same discrete system. Only the scalar coefficients and the
//! slice-level history/update formulas live here; each partition does its own
//! linear algebra.
//!
//! With `u, v, a` at `tₙ` and the unknown `uₙ₊₁`:
//! ```text
//! (K + a0 M + a1 C) uₙ₊₁ = Fₙ₊₁ + M (a0 u + a2 v + a3 a) + C (a1 u + a4 v + a5 a)
//! aₙ₊₁ = a0 (uₙ₊₁ − u) − a2 v − a3 a,     vₙ₊₁ = v + a6 a + a7 aₙ₊₁
//! ```

/// Newmark coefficients for one step size.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Newmark {
    /// β.
    pub beta: f64,
    /// γ.
    pub gamma: f64,
    /// Step, s.
    pub dt: f64,
    /// 1/(β Δt²): multiplies M in the effective stiffness.
    pub a0: f64,
    /// γ/(β Δt): multiplies C in the effective stiffness.
    pub a1: f64,
    a2: f64,
    a3: f64,
    a4: f64,
    a5: f64,
    a6: f64,
    a7: f64,
}

impl Newmark {
    /// Average acceleration (trapezoidal rule): β = 1/4, γ = 1/2 — unconditionally
    /// stable, no numerical damping, second order.
    #[must_use]
    pub fn average_acceleration(dt: f64) -> Self {
        Self::new(0.25, 0.5, dt)
    }

    /// General Newmark coefficients.
    #[must_use]
    pub fn new(beta: f64, gamma: f64, dt: f64) -> Self {
        Self {
            beta,
            gamma,
            dt,
            a0: 1.0 / (beta * dt * dt),
            a1: gamma / (beta * dt),
            a2: 1.0 / (beta * dt),
            a3: 1.0 / (2.0 * beta) - 1.0,
            a4: gamma / beta - 1.0,
            a5: dt / 2.0 * (gamma / beta - 2.0),
            a6: dt * (1.0 - gamma),
            a7: gamma * dt,
        }
    }

    /// History terms: `hm = a0 u + a2 v + a3 a` (to be multiplied by M) and
    /// `hc = a1 u + a4 v + a5 a` (to be multiplied by C).
    #[inline]
    #[must_use]
    pub fn history(&self, u: f64, v: f64, a: f64) -> (f64, f64) {
        (
            self.a0 * u + self.a2 * v + self.a3 * a,
            self.a1 * u + self.a4 * v + self.a5 * a,
        )
    }

    /// Velocity and acceleration at `tₙ₊₁` from the old state and the new displacement.
    #[inline]
    #[must_use]
    pub fn update(&self, u: f64, v: f64, a: f64, u_new: f64) -> (f64, f64) {
        let a_new = self.a0 * (u_new - u) - self.a2 * v - self.a3 * a;
        let v_new = v + self.a6 * a + self.a7 * a_new;
        (v_new, a_new)
    }

    /// One step of the scalar oscillator `q̈ + c q̇ + k q = f` (unit mass) — used
    /// for decoupled modal equations. Returns `(q, q̇, q̈)` at `tₙ₊₁`.
    #[inline]
    #[must_use]
    pub fn step_scalar(
        &self,
        c: f64,
        k: f64,
        q: f64,
        qd: f64,
        qdd: f64,
        f_new: f64,
    ) -> (f64, f64, f64) {
        let (hm, hc) = self.history(q, qd, qdd);
        let q_new = (f_new + hm + c * hc) / (k + self.a0 + self.a1 * c);
        let (qd_new, qdd_new) = self.update(q, qd, qdd, q_new);
        (q_new, qd_new, qdd_new)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn free_oscillator_conserves_energy_and_has_known_period_error() {
        // Average acceleration conserves energy of an undamped oscillator exactly
        // and elongates the period by ≈ (ωΔt)²/12.
        let w: f64 = 2.0 * std::f64::consts::PI; // 1 Hz
        let dt = 0.01;
        let nm = Newmark::average_acceleration(dt);
        let (mut q, mut qd, mut qdd) = (1.0, 0.0, -w * w);
        let mut crossings = Vec::new();
        for n in 0..2000 {
            let (q1, qd1, qdd1) = nm.step_scalar(0.0, w * w, q, qd, qdd, 0.0);
            if q > 0.0 && q1 <= 0.0 {
                crossings.push(n as f64 * dt + dt * q / (q - q1));
            }
            let e = 0.5 * qd1 * qd1 + 0.5 * w * w * q1 * q1;
            assert!((e - 0.5 * w * w).abs() < 1e-9 * w * w, "energy drift {e}");
            (q, qd, qdd) = (q1, qd1, qdd1);
        }
        let period = (crossings[crossings.len() - 1] - crossings[0]) / (crossings.len() - 1) as f64;
        let expected = 1.0 * (1.0 + (w * dt).powi(2) / 12.0);
        assert!(
            (period - expected).abs() / expected < 2e-5,
            "period {period} vs {expected}"
        );
    }
}
