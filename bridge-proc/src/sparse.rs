//! Sparse symmetric matrices on a shared pattern, and their Cholesky factors.
//!
//! The FE models assemble their stiffness `K` and mass `M` on one symmetric
//! pattern (both triangles stored, rows sorted in each column), so that every
//! combination `a K + b M` the solvers factorise (`K`, `K − σM` for the
//! eigen-solver, `K_eff` for Newmark) shares one symbolic analysis, and a
//! product is a plain loop over the pattern.
//!
//! [`Factor`] wraps faer's sparse Cholesky (AMD ordering, simplicial or
//! supernodal as faer chooses) with its solve scratch allocated once, so a
//! solve on the step path allocates nothing; [`Symbolic::factor_entries`]
//! gives the size of the factor before any numeric work (the memory check of
//! the big models).

use std::sync::Arc;

use faer::dyn_stack::{MemBuffer, MemStack};
use faer::linalg::cholesky::llt::factor::LltRegularization;
use faer::sparse::linalg::cholesky::{
    factorize_symbolic_cholesky, LltRef, SymbolicCholesky, SymmetricOrdering,
};
use faer::sparse::{SparseColMatRef, SymbolicSparseColMatRef};
use faer::{Conj, MatMut, Par, Side};

/// A symmetric sparsity pattern: both triangles, rows ascending per column.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Pattern {
    /// Dimension.
    pub n: usize,
    /// Column pointers (`n + 1`).
    pub col_ptr: Vec<usize>,
    /// Row indices.
    pub row_idx: Vec<usize>,
}

impl Pattern {
    /// The pattern of the index pairs `(row, column)` and their transposes.
    #[must_use]
    pub fn from_pairs(n: usize, pairs: impl Iterator<Item = (usize, usize)>) -> Self {
        let mut cols: Vec<Vec<usize>> = vec![Vec::new(); n];
        for (i, j) in pairs {
            cols[j].push(i);
            cols[i].push(j);
        }
        Self::from_columns(cols)
    }

    /// The pattern of columns given as (unsorted, possibly repeated) row lists.
    #[must_use]
    pub fn from_columns(mut cols: Vec<Vec<usize>>) -> Self {
        let n = cols.len();
        let mut col_ptr = Vec::with_capacity(n + 1);
        col_ptr.push(0);
        let mut row_idx = Vec::new();
        for c in &mut cols {
            c.sort_unstable();
            c.dedup();
            row_idx.extend_from_slice(c);
            col_ptr.push(row_idx.len());
        }
        Self {
            n,
            col_ptr,
            row_idx,
        }
    }

    /// The pattern of an assembly of elements, each coupling all of its DOFs
    /// (entries `usize::MAX` are constrained and skipped).
    #[must_use]
    pub fn from_elements<'a>(n: usize, elements: impl Iterator<Item = &'a [usize]>) -> Self {
        let mut cols: Vec<Vec<usize>> = vec![Vec::new(); n];
        for dofs in elements {
            for &j in dofs {
                if j == usize::MAX {
                    continue;
                }
                cols[j].extend(dofs.iter().copied().filter(|&i| i != usize::MAX));
            }
        }
        Self::from_columns(cols)
    }

    /// Stored entries.
    #[must_use]
    pub fn nnz(&self) -> usize {
        self.row_idx.len()
    }

    /// Position of entry `(i, j)` in the value array.
    #[inline]
    #[must_use]
    pub fn position(&self, i: usize, j: usize) -> Option<usize> {
        let (a, b) = (self.col_ptr[j], self.col_ptr[j + 1]);
        self.row_idx[a..b].binary_search(&i).ok().map(|p| a + p)
    }

    /// The faer view of this pattern.
    #[must_use]
    pub fn symbolic(&self) -> SymbolicSparseColMatRef<'_, usize> {
        SymbolicSparseColMatRef::new_checked(self.n, self.n, &self.col_ptr, None, &self.row_idx)
    }

    /// `y += a · A x` for values `v` on this pattern.
    #[inline]
    pub fn mul_add(&self, v: &[f64], a: f64, x: &[f64], y: &mut [f64]) {
        for j in 0..self.n {
            let xj = a * x[j];
            if xj == 0.0 {
                continue;
            }
            for p in self.col_ptr[j]..self.col_ptr[j + 1] {
                y[self.row_idx[p]] += v[p] * xj;
            }
        }
    }
}

/// The stiffness and mass of an FE model over its free DOFs on one pattern.
#[derive(Clone, Debug, PartialEq)]
pub struct SparseSystem {
    /// Free DOFs.
    pub n: usize,
    /// The common pattern.
    pub pattern: Arc<Pattern>,
    /// Stiffness values on the pattern, N/m (N·m/rad on rotations).
    pub k: Vec<f64>,
    /// Mass values on the pattern, kg (kg·m² on rotations).
    pub m: Vec<f64>,
}

impl SparseSystem {
    /// From element triplets `(row, column, value)` (duplicates summed).
    #[must_use]
    pub fn from_triplets(n: usize, k: &[(usize, usize, f64)], m: &[(usize, usize, f64)]) -> Self {
        let pattern = Pattern::from_pairs(n, k.iter().chain(m).map(|&(i, j, _)| (i, j)));
        let scatter = |t: &[(usize, usize, f64)]| {
            let mut v = vec![0.0; pattern.nnz()];
            for &(i, j, x) in t {
                v[pattern.position(i, j).expect("in the pattern")] += x;
            }
            v
        };
        let (k, m) = (scatter(k), scatter(m));
        Self {
            n,
            pattern: Arc::new(pattern),
            k,
            m,
        }
    }

    /// The nonzeros of dense `K` and `M`.
    #[must_use]
    pub fn from_dense(k: &nalgebra::DMatrix<f64>, m: &nalgebra::DMatrix<f64>) -> Self {
        let nz = |a: &nalgebra::DMatrix<f64>| {
            let mut t = Vec::new();
            for j in 0..a.ncols() {
                for i in 0..a.nrows() {
                    if a[(i, j)] != 0.0 {
                        t.push((i, j, a[(i, j)]));
                    }
                }
            }
            t
        };
        Self::from_triplets(k.nrows(), &nz(k), &nz(m))
    }

    /// Values of `a K + b M` on the pattern.
    #[must_use]
    pub fn combination(&self, a: f64, b: f64) -> Vec<f64> {
        self.k
            .iter()
            .zip(&self.m)
            .map(|(k, m)| a * k + b * m)
            .collect()
    }

    /// The faer view of values `v` on the pattern.
    #[must_use]
    pub fn view<'a>(&'a self, v: &'a [f64]) -> SparseColMatRef<'a, usize, f64> {
        SparseColMatRef::new(self.pattern.symbolic(), v)
    }

    /// `y += a K x`.
    pub fn k_mul_add(&self, a: f64, x: &[f64], y: &mut [f64]) {
        self.pattern.mul_add(&self.k, a, x, y);
    }

    /// `y += a M x`.
    pub fn m_mul_add(&self, a: f64, x: &[f64], y: &mut [f64]) {
        self.pattern.mul_add(&self.m, a, x, y);
    }

    /// Dense `K` (small models and tests).
    #[must_use]
    pub fn dense(&self, values: &[f64]) -> nalgebra::DMatrix<f64> {
        let mut d = nalgebra::DMatrix::zeros(self.n, self.n);
        for j in 0..self.n {
            for p in self.pattern.col_ptr[j]..self.pattern.col_ptr[j + 1] {
                d[(self.pattern.row_idx[p], j)] = values[p];
            }
        }
        d
    }

    /// The symbolic Cholesky analysis of the pattern (AMD ordering).
    pub fn symbolic(&self) -> Result<Symbolic, String> {
        Symbolic::of(&self.pattern)
    }
}

/// The symbolic analysis of a pattern, shared by all its numeric factors.
#[derive(Clone, Debug)]
pub struct Symbolic(Arc<SymbolicCholesky<usize>>);

impl Symbolic {
    /// AMD ordering and elimination tree of `pattern`.
    pub fn of(pattern: &Pattern) -> Result<Self, String> {
        factorize_symbolic_cholesky(
            pattern.symbolic(),
            Side::Lower,
            SymmetricOrdering::Amd,
            Default::default(),
        )
        .map(|s| Self(Arc::new(s)))
        .map_err(|e| format!("symbolic factorisation failed: {e:?}"))
    }

    /// Entries of the Cholesky factor (8 bytes each), known before the
    /// numeric factorisation.
    #[must_use]
    pub fn factor_entries(&self) -> usize {
        self.0.len_val()
    }
}

/// A numeric sparse Cholesky factor `A = L Lᵀ` with its own solve scratch.
pub struct Factor {
    symbolic: Symbolic,
    values: Arc<Vec<f64>>,
    scratch: MemBuffer,
    scratch_cols: usize,
}

impl std::fmt::Debug for Factor {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Factor")
            .field("n", &self.symbolic.0.nrows())
            .field("entries", &self.values.len())
            .finish()
    }
}

impl Clone for Factor {
    /// Shares the numeric factor; a fresh scratch.
    fn clone(&self) -> Self {
        Self::with_values(self.symbolic.clone(), self.values.clone())
    }
}

impl Factor {
    fn with_values(symbolic: Symbolic, values: Arc<Vec<f64>>) -> Self {
        let scratch = MemBuffer::new(symbolic.0.solve_in_place_scratch::<f64>(1, Par::Seq));
        Self {
            symbolic,
            values,
            scratch,
            scratch_cols: 1,
        }
    }

    /// Factorises `a` (lower triangle read), whose pattern `symbolic` analysed;
    /// `what` names the matrix in the error.
    pub fn new(
        symbolic: &Symbolic,
        a: SparseColMatRef<'_, usize, f64>,
        what: &str,
    ) -> Result<Self, String> {
        let s = &symbolic.0;
        let mut values = vec![0.0; s.len_val()];
        let mut mem =
            MemBuffer::new(s.factorize_numeric_llt_scratch::<f64>(Par::Seq, Default::default()));
        s.factorize_numeric_llt(
            &mut values,
            a,
            Side::Lower,
            LltRegularization::default(),
            Par::Seq,
            MemStack::new(&mut mem),
            Default::default(),
        )
        .map_err(|e| format!("{what} is not positive definite ({e:?}); check the supports"))?;
        Ok(Self::with_values(symbolic.clone(), Arc::new(values)))
    }

    /// Factorises `a K + b M` of `system`.
    pub fn of_combination(
        system: &SparseSystem,
        symbolic: &Symbolic,
        a: f64,
        b: f64,
        what: &str,
    ) -> Result<Self, String> {
        let v = system.combination(a, b);
        Self::new(symbolic, system.view(&v), what)
    }

    /// Dimension.
    #[must_use]
    pub fn n(&self) -> usize {
        self.symbolic.0.nrows()
    }

    /// Solves `A x = rhs` in place.
    pub fn solve(&mut self, rhs: &mut [f64]) {
        let n = rhs.len();
        self.solve_block(MatMut::from_column_major_slice_mut(rhs, n, 1));
    }

    /// Solves `A X = B` in place for a block of right-hand sides.
    pub fn solve_block(&mut self, rhs: MatMut<'_, f64>) {
        let k = rhs.ncols();
        if k > self.scratch_cols {
            self.scratch =
                MemBuffer::new(self.symbolic.0.solve_in_place_scratch::<f64>(k, Par::Seq));
            self.scratch_cols = k;
        }
        LltRef::new(&self.symbolic.0, &self.values).solve_in_place_with_conj(
            Conj::No,
            rhs,
            Par::Seq,
            MemStack::new(&mut self.scratch),
        );
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn factor_solves_a_spd_system_and_the_product_matches() {
        // Tridiagonal 2, -1 (n = 6) plus a mass 0.5 I.
        let n = 6;
        let mut k = Vec::new();
        let mut m = Vec::new();
        for i in 0..n {
            k.push((i, i, 2.0));
            m.push((i, i, 0.5));
            if i + 1 < n {
                k.push((i, i + 1, -1.0));
                k.push((i + 1, i, -1.0));
            }
        }
        let s = SparseSystem::from_triplets(n, &k, &m);
        let sym = s.symbolic().unwrap();
        assert!(sym.factor_entries() >= n);
        let mut f = Factor::of_combination(&s, &sym, 1.0, 2.0, "A").unwrap();
        let x: Vec<f64> = (0..n).map(|i| (i as f64).sin() + 1.0).collect();
        let mut b = vec![0.0; n];
        s.k_mul_add(1.0, &x, &mut b);
        s.m_mul_add(2.0, &x, &mut b);
        f.solve(&mut b);
        for i in 0..n {
            assert!((b[i] - x[i]).abs() < 1e-13, "{i}: {} vs {}", b[i], x[i]);
        }
    }
}
