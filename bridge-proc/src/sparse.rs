//! Sparse symmetric matrices on a shared pattern, and their Cholesky factors.
//!
//! The FE models assemble their stiffness `K` and mass `M` on one symmetric
//! pattern (both triangles stored, rows sorted in each column), so that every
//! combination `a K + b M` the solvers factorise (`K`, `K − σM` for the
//! eigen-solver, `K_eff` for Newmark) shares one symbolic analysis, and a
//! product is a plain loop over the pattern.
//!
//! [`Factor`] is a Cholesky factor in one of two forms, chosen from the
//! pattern alone ([`Symbolic::of`]): a **band** factor in the natural DOF
//! order where the pattern is narrow-banded (a beam: half-bandwidth 3 over
//! 120 DOFs), whose factorisation and solve are plain loops over contiguous
//! rows; otherwise faer's sparse Cholesky (AMD ordering, simplicial or
//! supernodal as faer chooses), with its solve scratch allocated once. Either
//! way a solve on the step path allocates nothing, and
//! [`Symbolic::factor_entries`] gives the size of the factor before any
//! numeric work (the memory check of the big models). The two forms agree to
//! round-off (`band_and_sparse_factors_agree_to_round_off`); a solve of the
//! 120-DOF beam (VBI-2D case B) costs ≈ 17 000 instructions in faer's form
//! and ≈ 7 100 in the band form. Either is a chain of dependent rows, so
//! its time falls less than its instruction count.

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

    /// Largest `|i − j|` of a stored entry (the natural order's half-bandwidth).
    #[must_use]
    pub fn half_bandwidth(&self) -> usize {
        (0..self.n)
            .flat_map(|j| {
                self.row_idx[self.col_ptr[j]..self.col_ptr[j + 1]]
                    .iter()
                    .map(move |&i| i.abs_diff(j))
            })
            .max()
            .unwrap_or(0)
    }

    /// `y += a · A x` for values `v` on this pattern.
    #[inline]
    pub fn mul_add(&self, v: &[f64], a: f64, x: &[f64], y: &mut [f64]) {
        let v = &v[..self.nnz()];
        for (j, &x) in x[..self.n].iter().enumerate() {
            let xj = a * x;
            if xj == 0.0 {
                continue;
            }
            let (p0, p1) = (self.col_ptr[j], self.col_ptr[j + 1]);
            for (&i, &vp) in self.row_idx[p0..p1].iter().zip(&v[p0..p1]) {
                y[i] += vp * xj;
            }
        }
    }
}

/// The stiffness and mass of an FE model over its free DOFs on one pattern.
///
/// Built by [`SparseSystem::new`] (or the constructors over it), which also
/// keeps row-major band copies of `K` and `M` where the pattern is narrow
/// ([`BandRows`]); the values are read-only after construction ([`Self::k`],
/// [`Self::m`]), so the copies cannot go stale.
#[derive(Clone, Debug, PartialEq)]
pub struct SparseSystem {
    /// Free DOFs.
    pub n: usize,
    /// The common pattern.
    pub pattern: Arc<Pattern>,
    /// Stiffness values on the pattern, N/m (N·m/rad on rotations).
    k: Vec<f64>,
    /// Mass values on the pattern, kg (kg·m² on rotations).
    m: Vec<f64>,
    /// `K` and `M` as band rows, where the pattern is narrow.
    band: Option<(BandRows, BandRows)>,
}

/// A symmetric matrix of half-bandwidth `b` as dense rows of `2b + 1`
/// entries (`A[i][i − b ..= i + b]`, zero outside the matrix or the
/// pattern), for products: a row is a dot product over contiguous entries
/// and a contiguous window of `x`, where the column form scatters each
/// entry into `y` through its row index (≈ 3× the instructions on the beam).
#[derive(Clone, Debug, PartialEq)]
struct BandRows {
    b: usize,
    rows: Vec<f64>,
}

/// The widest band kept as [`BandRows`] for products.
const BAND_ROWS_MAX_HALF_WIDTH: usize = 16;

impl BandRows {
    /// The band rows of values `v` on `pattern`, if its half-bandwidth is at
    /// most [`BAND_ROWS_MAX_HALF_WIDTH`] and the band at most twice its
    /// stored entries.
    fn of(pattern: &Pattern, v: &[f64]) -> Option<Self> {
        let (n, b) = (pattern.n, pattern.half_bandwidth());
        if n == 0 || b > BAND_ROWS_MAX_HALF_WIDTH || n * (2 * b + 1) > 2 * pattern.nnz() {
            return None;
        }
        let w = 2 * b + 1;
        let mut rows = vec![0.0; n * w];
        for j in 0..n {
            for p in pattern.col_ptr[j]..pattern.col_ptr[j + 1] {
                // Column j, row i holds A[i][j]: row i's entry at j − i + b.
                let i = pattern.row_idx[p];
                rows[i * w + j + b - i] = v[p];
            }
        }
        Some(Self { b, rows })
    }

    /// `y += a · A x`.
    fn mul_add(&self, a: f64, x: &[f64], y: &mut [f64]) {
        match self.b {
            0 => self.mul_add_fixed::<1>(a, x, y),
            1 => self.mul_add_fixed::<3>(a, x, y),
            2 => self.mul_add_fixed::<5>(a, x, y),
            3 => self.mul_add_fixed::<7>(a, x, y),
            4 => self.mul_add_fixed::<9>(a, x, y),
            5 => self.mul_add_fixed::<11>(a, x, y),
            6 => self.mul_add_fixed::<13>(a, x, y),
            7 => self.mul_add_fixed::<15>(a, x, y),
            8 => self.mul_add_fixed::<17>(a, x, y),
            11 => self.mul_add_fixed::<23>(a, x, y),
            _ => self.mul_add_edge(a, x, y, 0..x.len()),
        }
    }

    /// Rows whose window lies inside `x` as fixed-width dot products; the
    /// `b` rows at either end through [`Self::mul_add_edge`].
    fn mul_add_fixed<const W: usize>(&self, a: f64, x: &[f64], y: &mut [f64]) {
        let (n, b) = (x.len(), self.b);
        if n < W {
            return self.mul_add_edge(a, x, y, 0..n);
        }
        self.mul_add_edge(a, x, y, 0..b);
        for i in b..n - b {
            let row: &[f64; W] = self.rows[i * W..(i + 1) * W].try_into().expect("W");
            let xs: &[f64; W] = x[i - b..i - b + W].try_into().expect("W");
            let mut s = 0.0;
            for k in 0..W {
                s += row[k] * xs[k];
            }
            y[i] += a * s;
        }
        self.mul_add_edge(a, x, y, n - b..n);
    }

    /// Rows `range`, any width, windows clipped to `x`.
    fn mul_add_edge(&self, a: f64, x: &[f64], y: &mut [f64], range: std::ops::Range<usize>) {
        let (n, b, w) = (x.len(), self.b, 2 * self.b + 1);
        for i in range {
            let (lo, hi) = (i.saturating_sub(b), (i + b + 1).min(n));
            let row = &self.rows[i * w + lo + b - i..i * w + hi + b - i];
            let s: f64 = row.iter().zip(&x[lo..hi]).map(|(r, x)| r * x).sum();
            y[i] += a * s;
        }
    }
}

impl SparseSystem {
    /// `K` and `M` on `pattern` (values in the pattern's order).
    #[must_use]
    pub fn new(n: usize, pattern: Arc<Pattern>, k: Vec<f64>, m: Vec<f64>) -> Self {
        let band = BandRows::of(&pattern, &k).zip(BandRows::of(&pattern, &m));
        Self {
            n,
            pattern,
            k,
            m,
            band,
        }
    }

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
        Self::new(n, Arc::new(pattern), k, m)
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

    /// Stiffness values on the pattern, N/m (N·m/rad on rotations).
    #[must_use]
    pub fn k(&self) -> &[f64] {
        &self.k
    }

    /// Mass values on the pattern, kg (kg·m² on rotations).
    #[must_use]
    pub fn m(&self) -> &[f64] {
        &self.m
    }

    /// `y += a K x`.
    pub fn k_mul_add(&self, a: f64, x: &[f64], y: &mut [f64]) {
        match &self.band {
            Some((k, _)) => k.mul_add(a, &x[..self.n], &mut y[..self.n]),
            None => self.pattern.mul_add(&self.k, a, x, y),
        }
    }

    /// `y += a M x`.
    pub fn m_mul_add(&self, a: f64, x: &[f64], y: &mut [f64]) {
        match &self.band {
            Some((_, m)) => m.mul_add(a, &x[..self.n], &mut y[..self.n]),
            None => self.pattern.mul_add(&self.m, a, x, y),
        }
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

/// A band factor pays where its entries are at most this many times the
/// sparse factor's: its solve costs ≈ 2–3× fewer instructions per entry.
const BAND_ENTRY_RATIO: usize = 2;

/// The widest band factorised as a band: beyond, faer's supernodal kernels
/// factorise faster than the band's row-by-row loops (a 16 625-DOF slab
/// deck has a half-bandwidth of 233 and would qualify by its entries).
const BAND_MAX_HALF_WIDTH: usize = 16;

/// The symbolic analysis of a pattern, shared by all its numeric factors:
/// the form of the factor ([`Factor`]) and, for the sparse form, faer's AMD
/// ordering and elimination tree.
#[derive(Clone, Debug)]
pub struct Symbolic(Analysis);

#[derive(Clone, Debug)]
enum Analysis {
    /// Natural order, half-bandwidth `b` (`L[i][j] = 0` for `i − j > b`).
    Band {
        n: usize,
        b: usize,
    },
    Sparse(Arc<SymbolicCholesky<usize>>),
}

impl Symbolic {
    /// The form of the factor of `pattern`: band in the natural order where
    /// its half-bandwidth is at most [`BAND_MAX_HALF_WIDTH`] and its entries
    /// within [`BAND_ENTRY_RATIO`] of the sparse factor's (AMD ordering and
    /// elimination tree), sparse otherwise.
    pub fn of(pattern: &Pattern) -> Result<Self, String> {
        let sparse = amd_analysis(pattern)?;
        let n = pattern.n;
        let b = pattern.half_bandwidth();
        if n > 0 && b <= BAND_MAX_HALF_WIDTH && n * (b + 1) <= BAND_ENTRY_RATIO * sparse.len_val() {
            Ok(Self(Analysis::Band { n, b }))
        } else {
            Ok(Self(Analysis::Sparse(Arc::new(sparse))))
        }
    }

    /// The sparse form whatever the pattern (tests: the two forms agree).
    #[cfg(test)]
    fn sparse_of(pattern: &Pattern) -> Self {
        Self(Analysis::Sparse(Arc::new(
            amd_analysis(pattern).expect("symbolic"),
        )))
    }

    /// Entries of the Cholesky factor (8 bytes each), known before the
    /// numeric factorisation.
    #[must_use]
    pub fn factor_entries(&self) -> usize {
        match &self.0 {
            Analysis::Band { n, b } => n * (b + 1),
            Analysis::Sparse(s) => s.len_val(),
        }
    }

    /// Whether the factor takes the band form.
    #[must_use]
    pub fn is_band(&self) -> bool {
        matches!(self.0, Analysis::Band { .. })
    }

    fn n(&self) -> usize {
        match &self.0 {
            Analysis::Band { n, .. } => *n,
            Analysis::Sparse(s) => s.nrows(),
        }
    }
}

/// faer's symbolic sparse Cholesky of `pattern` (AMD ordering, lower side).
fn amd_analysis(pattern: &Pattern) -> Result<SymbolicCholesky<usize>, String> {
    factorize_symbolic_cholesky(
        pattern.symbolic(),
        Side::Lower,
        SymmetricOrdering::Amd,
        Default::default(),
    )
    .map_err(|e| format!("symbolic factorisation failed: {e:?}"))
}

/// A numeric Cholesky factor `A = L Lᵀ` with its own solve scratch.
pub struct Factor {
    symbolic: Symbolic,
    /// Band: row `i` holds `L[i][i−b..i]` and then `1 / L[i][i]` at
    /// `i(b+1)..(i+1)(b+1)` (entries left of column 0 are zero; the
    /// reciprocal because a solve is a chain of dependent rows, and a
    /// multiplication is a third of a division's latency); sparse: faer's
    /// values.
    values: Arc<Vec<f64>>,
    scratch: MemBuffer,
    scratch_cols: usize,
    /// Band of a width not unrolled: the padded right-hand side of a solve.
    pad: Vec<f64>,
}

impl std::fmt::Debug for Factor {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Factor")
            .field("n", &self.symbolic.n())
            .field("band", &self.symbolic.is_band())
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
        let scratch = match &symbolic.0 {
            Analysis::Band { .. } => MemBuffer::new(faer::dyn_stack::StackReq::EMPTY),
            Analysis::Sparse(s) => MemBuffer::new(s.solve_in_place_scratch::<f64>(1, Par::Seq)),
        };
        Self {
            symbolic,
            values,
            scratch,
            scratch_cols: 1,
            pad: Vec::new(),
        }
    }

    /// Factorises `a` (lower triangle read), whose pattern `symbolic` analysed;
    /// `what` names the matrix in the error.
    pub fn new(
        symbolic: &Symbolic,
        a: SparseColMatRef<'_, usize, f64>,
        what: &str,
    ) -> Result<Self, String> {
        let not_pd = |e: &dyn std::fmt::Debug| {
            format!("{what} is not positive definite ({e:?}); check the supports")
        };
        let values = match &symbolic.0 {
            Analysis::Band { n, b } => band_factor(*n, *b, a).map_err(|j| not_pd(&j))?,
            Analysis::Sparse(s) => {
                let mut values = vec![0.0; s.len_val()];
                let mut mem = MemBuffer::new(
                    s.factorize_numeric_llt_scratch::<f64>(Par::Seq, Default::default()),
                );
                s.factorize_numeric_llt(
                    &mut values,
                    a,
                    Side::Lower,
                    LltRegularization::default(),
                    Par::Seq,
                    MemStack::new(&mut mem),
                    Default::default(),
                )
                .map_err(|e| not_pd(&e))?;
                values
            }
        };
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
        self.symbolic.n()
    }

    /// Solves `A x = rhs` in place.
    pub fn solve(&mut self, rhs: &mut [f64]) {
        match &self.symbolic.0 {
            Analysis::Band { b, .. } => band_solve(*b, &self.values, rhs, &mut self.pad),
            Analysis::Sparse(_) => {
                let n = rhs.len();
                self.solve_block(MatMut::from_column_major_slice_mut(rhs, n, 1));
            }
        }
    }

    /// Solves `A X = B` in place for a block of right-hand sides.
    pub fn solve_block(&mut self, mut rhs: MatMut<'_, f64>) {
        match &self.symbolic.0 {
            Analysis::Band { b, .. } => {
                for j in 0..rhs.ncols() {
                    let col = faer::reborrow::ReborrowMut::rb_mut(&mut rhs)
                        .col_mut(j)
                        .try_as_col_major_mut();
                    if let Some(col) = col {
                        band_solve(*b, &self.values, col.as_slice_mut(), &mut self.pad);
                    } else {
                        let mut x: Vec<f64> = (0..rhs.nrows()).map(|i| rhs[(i, j)]).collect();
                        band_solve(*b, &self.values, &mut x, &mut self.pad);
                        for (i, v) in x.into_iter().enumerate() {
                            rhs[(i, j)] = v;
                        }
                    }
                }
            }
            Analysis::Sparse(s) => {
                let k = rhs.ncols();
                if k > self.scratch_cols {
                    self.scratch = MemBuffer::new(s.solve_in_place_scratch::<f64>(k, Par::Seq));
                    self.scratch_cols = k;
                }
                LltRef::new(s, &self.values).solve_in_place_with_conj(
                    Conj::No,
                    rhs,
                    Par::Seq,
                    MemStack::new(&mut self.scratch),
                );
            }
        }
    }
}

/// The band Cholesky factor (row-oriented, Cholesky–Banachiewicz) of the
/// lower triangle of `a` with half-bandwidth `b`, in [`Factor`]'s layout;
/// `Err(j)`: the pivot of row `j` is not positive.
fn band_factor(n: usize, b: usize, a: SparseColMatRef<'_, usize, f64>) -> Result<Vec<f64>, usize> {
    let w = b + 1;
    let mut l = vec![0.0; n * w];
    let (col_ptr, row_idx, v) = (a.symbolic().col_ptr(), a.symbolic().row_idx(), a.val());
    for j in 0..n {
        for p in col_ptr[j]..col_ptr[j + 1] {
            let i = row_idx[p];
            if i >= j {
                debug_assert!(i - j <= b, "entry outside the band");
                l[i * w + (j + b - i)] += v[p];
            }
        }
    }
    for i in 0..n {
        let lo = i.saturating_sub(b);
        for j in lo..=i {
            // L[i][k] and L[j][k] for k in max(lo, j − b)..j, both contiguous.
            let k0 = lo.max(j.saturating_sub(b));
            let (ri, rj) = (i * w + b - i, j * w + b - j);
            let mut s = l[ri + j];
            for k in k0..j {
                s -= l[ri + k] * l[rj + k];
            }
            if i == j {
                if s.is_nan() || s <= 0.0 {
                    return Err(i);
                }
                l[ri + i] = 1.0 / s.sqrt();
            } else {
                l[ri + j] = s * l[rj + j];
            }
        }
    }
    Ok(l)
}

/// Solves `L Lᵀ x = rhs` in place with the band factor `l` (see
/// [`Factor`]). A fixed bandwidth keeps the `b` values a row reads in
/// registers (no padding, no store-to-load round trip on the chain of
/// dependent rows); any other goes through `pad`: `b` zeros, then `x`, so
/// every row is a full-width product (a row's entries left of column 0 are
/// zero). Both do the same operations in the same order.
fn band_solve(b: usize, l: &[f64], x: &mut [f64], pad: &mut Vec<f64>) {
    match b {
        0 => band_solve_fixed::<0>(l, x),
        1 => band_solve_fixed::<1>(l, x),
        2 => band_solve_fixed::<2>(l, x),
        3 => band_solve_fixed::<3>(l, x),
        4 => band_solve_fixed::<4>(l, x),
        5 => band_solve_fixed::<5>(l, x),
        6 => band_solve_fixed::<6>(l, x),
        7 => band_solve_fixed::<7>(l, x),
        8 => band_solve_fixed::<8>(l, x),
        11 => band_solve_fixed::<11>(l, x),
        _ => {
            pad.clear();
            pad.resize(b, 0.0);
            pad.extend_from_slice(x);
            band_solve_any(b, l, pad);
            x.copy_from_slice(&pad[b..]);
        }
    }
}

fn band_solve_fixed<const B: usize>(l: &[f64], x: &mut [f64]) {
    let n = x.len();
    if n == 0 {
        return;
    }
    let l = &l[..n * (B + 1)];
    // Forward, L z = x: `win[k]` is z of row i − B + k (zero before row 0).
    let mut win = [0.0; B];
    for (xi, row) in x.iter_mut().zip(l.chunks_exact(B + 1)) {
        let mut s = *xi;
        for k in 0..B {
            s -= row[k] * win[k];
        }
        let z = s * row[B];
        *xi = z;
        // A new array, not a shift in place: it stays in registers.
        win = std::array::from_fn(|k| if k + 1 < B { win[k + 1] } else { z });
    }
    // Backward, Lᵀ x = z: `cur` is entry i, `win[k]` entry i − B + k, each
    // as updated by the rows after i (entries before 0 are discarded).
    for (k, w) in win.iter_mut().enumerate() {
        *w = (n - 1 + k).checked_sub(B).map_or(0.0, |e| x[e]);
    }
    let mut cur = x[n - 1];
    for i in (0..n).rev() {
        let row = &l[i * (B + 1)..(i + 1) * (B + 1)];
        let xi = cur * row[B];
        x[i] = xi;
        for k in 0..B {
            win[k] -= row[k] * xi;
        }
        if i == 0 {
            break;
        }
        cur = match win.last() {
            Some(&top) => top,
            None => x[i - 1],
        };
        let below = (i - 1).checked_sub(B).map_or(0.0, |e| x[e]);
        win = std::array::from_fn(|k| if k == 0 { below } else { win[k - 1] });
    }
}

fn band_solve_any(b: usize, l: &[f64], y: &mut [f64]) {
    let n = y.len() - b;
    for (i, row) in l.chunks_exact(b + 1).take(n).enumerate() {
        let (off, d) = row.split_at(b);
        let (before, rest) = y[i..].split_at_mut(b);
        let mut s = rest[0];
        for (lik, zk) in off.iter().zip(before.iter()) {
            s -= lik * zk;
        }
        rest[0] = s * d[0];
    }
    for (i, row) in l.chunks_exact(b + 1).take(n).enumerate().rev() {
        let (off, d) = row.split_at(b);
        let (before, rest) = y[i..].split_at_mut(b);
        let xi = rest[0] * d[0];
        rest[0] = xi;
        for (lik, zk) in off.iter().zip(before.iter_mut()) {
            *zk -= lik * xi;
        }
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

    #[test]
    fn band_row_products_match_the_column_form_and_the_dense_product() {
        // Half-bandwidths 1, 3, 5, 9 (the generic width) and 11; a system
        // narrower than its window (2 nodes of 6: n = 12 < 23).
        for (nodes, per) in [(9, 1), (31, 2), (7, 3), (12, 5), (6, 6), (2, 6)] {
            let s = beam_like(nodes, per);
            let b = s.pattern.half_bandwidth();
            assert!(s.band.is_some(), "band rows kept for b = {b}");
            let x: Vec<f64> = (0..s.n).map(|i| (i as f64 * 0.7).cos() - 0.2).collect();
            for (v, band, dense) in [
                (&s.k, &s.band.as_ref().unwrap().0, s.dense(&s.k)),
                (&s.m, &s.band.as_ref().unwrap().1, s.dense(&s.m)),
            ] {
                let (mut by_rows, mut by_columns) = (vec![1.0; s.n], vec![1.0; s.n]);
                band.mul_add(-2.5, &x, &mut by_rows);
                s.pattern.mul_add(v, -2.5, &x, &mut by_columns);
                let exact = nalgebra::DVector::from_element(s.n, 1.0)
                    + &dense * nalgebra::DVector::from_column_slice(&x) * -2.5;
                for i in 0..s.n {
                    let scale = 2.5 * (0..s.n).map(|j| dense[(i, j)].abs()).sum::<f64>() + 1.0;
                    assert!(
                        (by_rows[i] - exact[i]).abs() <= 1e-14 * scale,
                        "b = {b}, row {i}"
                    );
                    assert!(
                        (by_columns[i] - exact[i]).abs() <= 1e-14 * scale,
                        "b = {b}, row {i}"
                    );
                }
            }
        }
        // A wide pattern keeps the column form only: every DOF coupled.
        let n = 40;
        let all: Vec<(usize, usize, f64)> = (0..n)
            .flat_map(|i| (0..n).map(move |j| (i, j, if i == j { 50.0 } else { 0.5 })))
            .collect();
        assert!(SparseSystem::from_triplets(n, &all, &all).band.is_none());
    }

    /// A beam-like system: `nodes` nodes of `per` DOFs, each element
    /// coupling its two nodes' DOFs (half-bandwidth `2 per − 1`), SPD by
    /// diagonal dominance.
    fn beam_like(nodes: usize, per: usize) -> SparseSystem {
        let n = per * nodes;
        let (mut k, mut m) = (Vec::new(), Vec::new());
        for e in 0..nodes - 1 {
            let d: Vec<usize> = (per * e..per * (e + 2)).collect();
            for (a, &i) in d.iter().enumerate() {
                for (c, &j) in d.iter().enumerate() {
                    let x = if i == j {
                        5.0 * per as f64 + (i as f64 * 0.37).sin()
                    } else {
                        -1.0 - 0.1 * ((a * 4 + c + e) as f64).cos().abs()
                    };
                    if i <= j {
                        k.push((i, j, x));
                        if i != j {
                            k.push((j, i, x));
                        }
                    }
                }
                m.push((i, i, 0.5));
            }
        }
        SparseSystem::from_triplets(n, &k, &m)
    }

    #[test]
    fn band_and_sparse_factors_agree_to_round_off() {
        // Half-bandwidths 3 and 11 (unrolled solves) and 9 (the general one).
        for per in [2, 6, 5] {
            band_and_sparse_agree(&beam_like(61, per), 2 * per - 1);
        }
    }

    fn band_and_sparse_agree(s: &SparseSystem, b: usize) {
        assert_eq!(s.pattern.half_bandwidth(), b);
        let band = s.symbolic().unwrap();
        assert!(band.is_band(), "a beam's pattern takes the band form");
        let sparse = Symbolic::sparse_of(&s.pattern);
        assert!(!sparse.is_band());
        let mut fb = Factor::of_combination(s, &band, 1.0, 3.0, "A").unwrap();
        let mut fs = Factor::of_combination(s, &sparse, 1.0, 3.0, "A").unwrap();
        let x: Vec<f64> = (0..s.n).map(|i| (i as f64 * 0.7).cos() + 0.3).collect();
        let mut rhs = vec![0.0; s.n];
        s.k_mul_add(1.0, &x, &mut rhs);
        s.m_mul_add(3.0, &x, &mut rhs);
        let (mut xb, mut xs) = (rhs.clone(), rhs.clone());
        fb.solve(&mut xb);
        fs.solve(&mut xs);
        let scale = x.iter().fold(0.0f64, |a, v| a.max(v.abs()));
        for i in 0..s.n {
            assert!(
                (xb[i] - x[i]).abs() < 1e-13 * scale,
                "band {i}: {} vs {}",
                xb[i],
                x[i]
            );
            assert!((xb[i] - xs[i]).abs() < 1e-13 * scale, "band vs sparse {i}");
        }
        // A block of right-hand sides gives each column's single solve, bit for bit.
        let mut block = [rhs.clone(), x.clone()].concat();
        fb.solve_block(MatMut::from_column_major_slice_mut(&mut block, s.n, 2));
        let mut single = x.clone();
        fb.solve(&mut single);
        assert_eq!(&block[..s.n], &xb[..]);
        assert_eq!(&block[s.n..], &single[..]);
    }

    #[test]
    fn unrolled_band_solves_equal_the_padded_general_form_bit_for_bit() {
        // Every unrolled width, on systems longer than, as long as and
        // shorter than the band (n = 1 included): the register-window solve
        // does the padded form's operations in the same order.
        for b in [0, 1, 2, 3, 4, 5, 6, 7, 8, 11] {
            for n in [1, b.max(1), b + 1, 3 * b + 7] {
                let w = b + 1;
                // A diagonally dominant band matrix, lower triangle by columns.
                let mut trip = Vec::new();
                for j in 0..n {
                    trip.push((j, j, 2.0 * w as f64 + (j as f64 * 0.37).sin()));
                    for i in j + 1..(j + b + 1).min(n) {
                        let v = -0.5 - 0.1 * ((i * 7 + j * 3) % 5) as f64;
                        trip.push((i, j, v));
                    }
                }
                let a = faer::sparse::SparseColMat::<usize, f64>::try_new_from_triplets(
                    n,
                    n,
                    &trip
                        .iter()
                        .map(|&(i, j, v)| faer::sparse::Triplet::new(i, j, v))
                        .collect::<Vec<_>>(),
                )
                .unwrap();
                let l = band_factor(n, b, a.as_ref()).unwrap();
                let rhs: Vec<f64> = (0..n).map(|i| (i as f64 * 1.3).cos() - 0.2).collect();
                let mut fixed = rhs.clone();
                band_solve(b, &l, &mut fixed, &mut Vec::new());
                let mut pad = vec![0.0; b];
                pad.extend_from_slice(&rhs);
                band_solve_any(b, &l, &mut pad);
                assert_eq!(
                    fixed.iter().map(|v| v.to_bits()).collect::<Vec<_>>(),
                    pad[b..].iter().map(|v| v.to_bits()).collect::<Vec<_>>(),
                    "b = {b}, n = {n}"
                );
                // And it is a solve: A x = rhs (A symmetric, from its lower triangle).
                let mut ax = vec![0.0; n];
                for &(i, j, v) in &trip {
                    ax[i] += v * fixed[j];
                    if i != j {
                        ax[j] += v * fixed[i];
                    }
                }
                for i in 0..n {
                    assert!((ax[i] - rhs[i]).abs() < 1e-13, "b = {b}, n = {n}, row {i}");
                }
            }
        }
    }

    #[test]
    fn a_band_factor_refuses_an_indefinite_matrix() {
        let s = beam_like(10, 2);
        let band = s.symbolic().unwrap();
        assert!(band.is_band());
        // K − 100 M: the diagonal (≈ 10 ± 1 + 1, minus 50 or 100) goes negative.
        let e = Factor::of_combination(&s, &band, 1.0, -100.0, "K − σM").unwrap_err();
        assert!(e.contains("K − σM is not positive definite"), "{e}");
    }

    #[test]
    fn a_wide_pattern_keeps_the_sparse_form() {
        // An arrow: every DOF coupled to the last one (natural half-bandwidth
        // n − 1; AMD eliminates the hub last, no fill).
        let n = 40;
        let mut k = vec![(n - 1, n - 1, 4.0 * n as f64)];
        let mut m = Vec::new();
        for i in 0..n - 1 {
            k.extend([(i, i, 4.0), (i, n - 1, -1.0), (n - 1, i, -1.0)]);
            m.push((i, i, 1.0));
        }
        let s = SparseSystem::from_triplets(n, &k, &m);
        let sym = s.symbolic().unwrap();
        assert!(!sym.is_band());
        assert!(sym.factor_entries() < 3 * n);
        // A band wider than BAND_MAX_HALF_WIDTH keeps the sparse form even
        // where its entries would qualify.
        let s = beam_like(61, 9);
        let b = s.pattern.half_bandwidth();
        assert!(b > BAND_MAX_HALF_WIDTH);
        let sparse = Symbolic::sparse_of(&s.pattern).factor_entries();
        assert!(
            s.n * (b + 1) <= BAND_ENTRY_RATIO * sparse,
            "qualifies by entries"
        );
        assert!(!s.symbolic().unwrap().is_band());
    }
}
