//! Generalised symmetric eigenproblem `K φ = ω² M φ` (faer).
//!
//! Reduced to standard form with the Cholesky factor of the mass matrix,
//! `M = L Lᵀ`, `A = L⁻¹ K L⁻ᵀ`, solved by faer's self-adjoint eigensolver, and
//! mapped back `φ = L⁻ᵀ y`, which makes the modes mass-normalised (`φᵀ M φ = 1`).

use faer::{Mat, Side};
use nalgebra::{DMatrix, DVector};

use crate::sparse::SparseSystem;

/// Natural modes of a structure.
#[derive(Clone, Debug)]
pub struct Modes {
    /// Circular frequencies ω, rad/s, ascending.
    pub omega: Vec<f64>,
    /// Mass-normalised mode shapes, one column per mode (free DOFs).
    pub shapes: DMatrix<f64>,
}

/// Eigen-solver failure.
#[derive(thiserror::Error, Debug, Clone, PartialEq, Eq)]
pub enum ModalError {
    /// M is not positive definite.
    #[error("mass matrix is not positive definite")]
    MassNotPositiveDefinite,
    /// The eigensolver did not converge.
    #[error("eigensolver did not converge")]
    NoConvergence,
    /// The sparse (Lanczos) eigensolver failed.
    #[error("{0}")]
    Sparse(String),
}

impl Modes {
    /// The lowest `count` modes of `(K, M)`.
    pub fn solve(k: &DMatrix<f64>, m: &DMatrix<f64>, count: usize) -> Result<Self, ModalError> {
        let n = k.nrows();
        let chol = m
            .clone()
            .cholesky()
            .ok_or(ModalError::MassNotPositiveDefinite)?;
        let l = chol.l();
        // X = L⁻¹ K, then A = L⁻¹ Xᵀ (= L⁻¹ K L⁻ᵀ, K symmetric).
        let x = l
            .solve_lower_triangular(k)
            .ok_or(ModalError::MassNotPositiveDefinite)?;
        let a = l
            .solve_lower_triangular(&x.transpose())
            .ok_or(ModalError::MassNotPositiveDefinite)?;
        let a_faer = Mat::<f64>::from_fn(n, n, |i, j| 0.5 * (a[(i, j)] + a[(j, i)]));
        let evd = a_faer
            .self_adjoint_eigen(Side::Lower)
            .map_err(|_| ModalError::NoConvergence)?;
        let s = evd.S().column_vector();
        let u = evd.U();
        let count = count.min(n);
        let lt = l.transpose();
        let mut omega = Vec::with_capacity(count);
        let mut shapes = DMatrix::zeros(n, count);
        for j in 0..count {
            omega.push(s[j].max(0.0).sqrt());
            let y = DVector::from_fn(n, |i, _| u[(i, j)]);
            let mut phi = lt
                .solve_upper_triangular(&y)
                .ok_or(ModalError::MassNotPositiveDefinite)?;
            // Sign convention: the largest component positive (deterministic output).
            let imax = phi.iamax();
            if phi[imax] < 0.0 {
                phi.neg_mut();
            }
            shapes.set_column(j, &phi);
        }
        Ok(Self { omega, shapes })
    }

    /// The lowest `count` modes of the sparse `system` by shift-invert
    /// Lanczos ([`crate::eigen`]): for a model that needs only a few of its
    /// modes (the direct solver's Rayleigh fit and reported frequencies),
    /// where the dense reduction and full eigendecomposition cost `O(n³)`.
    /// Supported structures only (`K` positive definite: shift 0).
    pub fn solve_sparse(system: &SparseSystem, count: usize) -> Result<Self, ModalError> {
        let symbolic = system
            .symbolic()
            .map_err(|e| ModalError::Sparse(e.to_string()))?;
        let m = crate::eigen::solve(system, &symbolic, 0.0, crate::eigen::Request::lowest(count))
            .map_err(|e| ModalError::Sparse(e.to_string()))?;
        let n = system.n;
        let shapes = DMatrix::from_fn(n, m.lambda.len(), |i, j| m.shapes[(i, j)]);
        let omega = m.lambda.iter().map(|l| l.max(0.0).sqrt()).collect();
        Ok(Self { omega, shapes })
    }

    /// Frequencies, Hz.
    #[must_use]
    pub fn frequencies_hz(&self) -> Vec<f64> {
        self.omega
            .iter()
            .map(|w| w / (2.0 * std::f64::consts::PI))
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn two_dof_chain_matches_closed_form() {
        // m = diag(1, 1), k = [[2, -1], [-1, 1]] · k0: ω² = k0 (3 ∓ √5)/2.
        let k0 = 4.0;
        let k = DMatrix::from_row_slice(2, 2, &[2.0 * k0, -k0, -k0, k0]);
        let m = DMatrix::identity(2, 2);
        let modes = Modes::solve(&k, &m, 2).unwrap();
        let expect = [
            (k0 * (3.0 - 5f64.sqrt()) / 2.0).sqrt(),
            (k0 * (3.0 + 5f64.sqrt()) / 2.0).sqrt(),
        ];
        for j in 0..2 {
            assert!((modes.omega[j] - expect[j]).abs() < 1e-12);
            let phi = modes.shapes.column(j);
            assert!(((phi.transpose() * &m * phi)[(0, 0)] - 1.0).abs() < 1e-12);
        }
    }
}
