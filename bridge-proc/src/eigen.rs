//! Sparse generalised eigen-solver: the lowest modes of `K φ = λ M φ`
//! (`λ = ω²`) for models of 10⁴–10⁵ DOFs.
//!
//! Shift-invert Lanczos in the `M` inner product with full
//! re-orthogonalisation (classical Gram–Schmidt, twice) and thick restarts
//! (Krylov–Schur; Stewart 2001): the operator is `(K − σM)⁻¹ M` with one
//! sparse Cholesky factor of `K − σM` (`σ` below the lowest eigenvalue, so
//! the factor is definite), whose eigenvalues `θ = 1/(λ − σ)` are largest for
//! the modes wanted. A basis of `p` vectors is built, the projected matrix
//! `H = Vᵀ M op V` diagonalised, and the Ritz pairs whose residual bound
//! `|β y_p|` is below the tolerance accepted; unconverged, the wanted Ritz
//! vectors are kept and the basis refilled. Modes are returned ascending,
//! `M`-normalised, with the largest component positive, and each is checked
//! by its true residual `‖K φ − λ M φ‖ / ‖K φ‖`.
//!
//! Wanted: the lowest `count`, or every mode below a frequency (`max_hz`,
//! the basis grows until the first unconverged Ritz value lies beyond it).
//! Progress is logged with `tracing::info!` (bridge-proc's stderr reaches the
//! orchestrator's log).

use faer::linalg::matmul::matmul;
use faer::{Accum, Mat, MatMut, MatRef, Par, Side};

use crate::sparse::{Factor, SparseSystem, Symbolic};

/// Which modes to compute.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Request {
    /// The lowest `count` modes (with `max_hz`: at most this many).
    pub count: usize,
    /// Every mode below this frequency, Hz (`None`: exactly `count`).
    pub max_hz: Option<f64>,
    /// Relative residual bound of the Ritz pairs on the shifted operator.
    pub tolerance: f64,
}

impl Request {
    /// The lowest `count` modes.
    #[must_use]
    pub fn lowest(count: usize) -> Self {
        Self {
            count,
            max_hz: None,
            tolerance: 1e-12,
        }
    }

    /// Every mode below `max_hz`, at most `count`.
    #[must_use]
    pub fn below(max_hz: f64, count: usize) -> Self {
        Self {
            count,
            max_hz: Some(max_hz),
            tolerance: 1e-12,
        }
    }
}

/// Computed modes.
#[derive(Clone, Debug)]
pub struct SparseModes {
    /// Eigenvalues `λ = ω²`, ascending, rad²/s².
    pub lambda: Vec<f64>,
    /// Mass-normalised shapes, column-major `n × modes`.
    pub shapes: Mat<f64>,
    /// True relative residuals `‖K φ − λ M φ‖ / ‖K φ‖`.
    pub residuals: Vec<f64>,
    /// Operator applications (sparse solves) used.
    pub solves: usize,
    /// Restarts.
    pub restarts: usize,
}

/// Eigen-solver failure.
#[derive(thiserror::Error, Debug, Clone, PartialEq)]
pub enum EigenError {
    /// The shifted matrix could not be factorised.
    #[error("{0}")]
    Factor(String),
    /// No convergence within the restart budget.
    #[error("the Lanczos eigen-solver did not converge: {converged} of {wanted} modes after {restarts} restarts")]
    NoConvergence {
        /// Converged modes.
        converged: usize,
        /// Modes wanted.
        wanted: usize,
        /// Restarts done.
        restarts: usize,
    },
}

/// A deterministic pseudo-random start (splitmix64 of the index).
fn start_vector(n: usize) -> Vec<f64> {
    (0..n)
        .map(|i| {
            let mut z = (i as u64).wrapping_add(0x9E37_79B9_7F4A_7C15);
            z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
            z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
            z ^= z >> 31;
            (z >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        })
        .collect()
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    let mut out = [0.0];
    matmul(
        MatMut::from_column_major_slice_mut(&mut out, 1, 1),
        Accum::Replace,
        MatRef::from_column_major_slice(a, a.len(), 1).transpose(),
        MatRef::from_column_major_slice(b, b.len(), 1),
        1.0,
        Par::Seq,
    );
    out[0]
}

/// The lowest modes of `system` by shift-invert Lanczos. `shift` is `σ`
/// (rad²/s², below the lowest eigenvalue; 0 for a supported structure).
pub fn solve(
    system: &SparseSystem,
    symbolic: &Symbolic,
    shift: f64,
    request: Request,
) -> Result<SparseModes, EigenError> {
    let n = system.n;
    let mut factor = Factor::of_combination(system, symbolic, 1.0, -shift, "K − σM")
        .map_err(EigenError::Factor)?;
    let wanted_max = request.count.min(n);
    if wanted_max == 0 {
        return Ok(SparseModes {
            lambda: Vec::new(),
            shapes: Mat::zeros(n, 0),
            residuals: Vec::new(),
            solves: 0,
            restarts: 0,
        });
    }
    let theta_cut = request
        .max_hz
        .map(|f| 1.0 / ((2.0 * std::f64::consts::PI * f).powi(2) - shift));
    // Basis size: twice the wanted count (at least 20 more), within n.
    let p_max = (2 * wanted_max).max(wanted_max + 20).min(n);
    let mut p = p_max;
    if theta_cut.is_some() {
        // How many modes lie below the cut is unknown: start small, the
        // basis doubles while the wanted ones fill more than half of it.
        p = p.min(80).min(n);
    }
    let mut solves = 0usize;
    let mut mw = vec![0.0; n];
    let op = |x: &[f64], out: &mut [f64], f: &mut Factor, mw: &mut [f64], solves: &mut usize| {
        mw.iter_mut().for_each(|v| *v = 0.0);
        system.m_mul_add(1.0, x, mw);
        out.copy_from_slice(mw);
        f.solve(out);
        *solves += 1;
    };
    let m_norm = |x: &[f64], mw: &mut [f64]| {
        mw.iter_mut().for_each(|v| *v = 0.0);
        system.m_mul_add(1.0, x, mw);
        dot(x, mw).max(0.0).sqrt()
    };
    // Basis (column-major n × p) and the projected matrix.
    let mut v = Mat::<f64>::zeros(n, p);
    let mut h = Mat::<f64>::zeros(p, p);
    let mut w = vec![0.0; n];
    let mut tmp = vec![0.0; n];
    // Start: op applied once (purges components M does not see).
    let s = start_vector(n);
    op(&s, &mut w, &mut factor, &mut mw, &mut solves);
    let nw = m_norm(&w, &mut mw);
    for i in 0..n {
        v[(i, 0)] = w[i] / nw;
    }
    let mut k = 0usize; // kept (Krylov–Schur) vectors at the start of a cycle
    let mut restarts = 0usize;
    let max_restarts = 200;
    loop {
        let mut beta = 0.0;
        for j in k..p {
            let col: Vec<f64> = v.col(j).iter().copied().collect();
            op(&col, &mut w, &mut factor, &mut mw, &mut solves);
            // Two passes of classical Gram–Schmidt in the M inner product.
            let mut hj = vec![0.0; j + 1];
            for _ in 0..2 {
                mw.iter_mut().for_each(|x| *x = 0.0);
                system.m_mul_add(1.0, &w, &mut mw);
                let basis = v.as_ref().subcols(0, j + 1);
                let mut c = Mat::<f64>::zeros(j + 1, 1);
                matmul(
                    c.as_mut(),
                    Accum::Replace,
                    basis.transpose(),
                    MatRef::from_column_major_slice(&mw, n, 1),
                    1.0,
                    Par::Seq,
                );
                matmul(
                    MatMut::from_column_major_slice_mut(&mut w, n, 1),
                    Accum::Add,
                    basis,
                    c.as_ref(),
                    -1.0,
                    Par::Seq,
                );
                for i in 0..=j {
                    hj[i] += c[(i, 0)];
                }
            }
            for i in 0..=j {
                h[(i, j)] = hj[i];
                h[(j, i)] = hj[i];
            }
            beta = m_norm(&w, &mut mw);
            if j + 1 < p {
                h[(j + 1, j)] = beta;
                h[(j, j + 1)] = beta;
                let inv = if beta > 0.0 { 1.0 / beta } else { 0.0 };
                for i in 0..n {
                    v[(i, j + 1)] = w[i] * inv;
                }
            }
        }
        // Ritz pairs of the projected matrix, θ descending.
        let evd = h
            .self_adjoint_eigen(Side::Lower)
            .map_err(|_| EigenError::NoConvergence {
                converged: 0,
                wanted: wanted_max,
                restarts,
            })?;
        let (theta, y) = (evd.S().column_vector(), evd.U());
        let mut order: Vec<usize> = (0..p).collect();
        order.sort_by(|&a, &b| theta[b].total_cmp(&theta[a]));
        let resid = |i: usize| (beta * y[(p - 1, i)]).abs();
        let tol = request.tolerance;
        let converged_at = |r: usize| {
            let i = order[r];
            resid(i) <= tol * theta[i].abs().max(f64::MIN_POSITIVE)
        };
        // Leading run of converged Ritz values.
        let mut lead = 0;
        while lead < p && converged_at(lead) {
            lead += 1;
        }
        let wanted = match theta_cut {
            None => wanted_max,
            Some(tc) => {
                // All modes below the cut (θ above it), up to the maximum.
                let below = order.iter().take_while(|&&i| theta[i] >= tc).count();
                below.min(wanted_max)
            }
        };
        // Done: the wanted ones converged, and with a cut-off the first
        // Ritz value beyond it is converged too (nothing hides in between).
        let done = match theta_cut {
            None => lead >= wanted,
            Some(tc) => {
                lead >= wanted
                    && (wanted == wanted_max || (lead > wanted && theta[order[wanted]] < tc))
            }
        };
        tracing::info!(
            "eigen-solver: {} DOFs, basis {p}, {solves} solves, {lead} Ritz pairs converged of {wanted} wanted",
            n
        );
        if done {
            let modes = finish(system, &v, &y, &order[..wanted], solves, restarts);
            return Ok(modes);
        }
        if restarts >= max_restarts {
            return Err(EigenError::NoConvergence {
                converged: lead,
                wanted,
                restarts,
            });
        }
        // Grow the basis when a cut-off asks for more than it can hold, up
        // to the size a request of the lowest `count` starts with (beyond
        // it, the Gram–Schmidt cost grows faster than restarts do).
        let grow = theta_cut.is_some() && wanted + 20 > p / 2 && p < p_max;
        // Thick restart: keep the wanted Ritz vectors and half of the rest
        // of the converged ones (ARPACK's heuristic).
        let keep = (wanted + lead.min((p - wanted) / 2)).clamp(1, p - 1);
        let mut yk = Mat::<f64>::zeros(p, keep);
        for (c, &i) in order[..keep].iter().enumerate() {
            for r in 0..p {
                yk[(r, c)] = y[(r, i)];
            }
        }
        let new_p = if grow { (2 * p).min(p_max) } else { p };
        let mut nv = Mat::<f64>::zeros(n, new_p);
        matmul(
            nv.as_mut().subcols_mut(0, keep),
            Accum::Replace,
            v.as_ref(),
            yk.as_ref(),
            1.0,
            Par::Seq,
        );
        // The residual direction continues the basis.
        tmp.copy_from_slice(&w);
        let nr = m_norm(&tmp, &mut mw);
        for i in 0..n {
            nv[(i, keep)] = if nr > 0.0 { tmp[i] / nr } else { 0.0 };
        }
        let mut nh = Mat::<f64>::zeros(new_p, new_p);
        for (c, &i) in order[..keep].iter().enumerate() {
            nh[(c, c)] = theta[i];
            let b = beta * y[(p - 1, i)];
            nh[(keep, c)] = b;
            nh[(c, keep)] = b;
        }
        v = nv;
        h = nh;
        p = new_p;
        k = keep;
        restarts += 1;
    }
}

/// Ritz vectors of the chosen pairs, ascending in λ, normalised and checked.
fn finish(
    system: &SparseSystem,
    v: &Mat<f64>,
    y: &MatRef<'_, f64>,
    chosen: &[usize],
    solves: usize,
    restarts: usize,
) -> SparseModes {
    let n = system.n;
    let p = v.ncols();
    let count = chosen.len();
    let mut yc = Mat::<f64>::zeros(p, count);
    for (c, &i) in chosen.iter().enumerate() {
        for r in 0..p {
            yc[(r, c)] = y[(r, i)];
        }
    }
    let mut shapes = Mat::<f64>::zeros(n, count);
    matmul(
        shapes.as_mut(),
        Accum::Replace,
        v.as_ref(),
        yc.as_ref(),
        1.0,
        Par::Seq,
    );
    let mut lambda = Vec::with_capacity(count);
    let mut residuals = Vec::with_capacity(count);
    let mut kx = vec![0.0; n];
    let mut mx = vec![0.0; n];
    for c in 0..count {
        let mut x: Vec<f64> = shapes.col(c).iter().copied().collect();
        mx.iter_mut().for_each(|a| *a = 0.0);
        system.m_mul_add(1.0, &x, &mut mx);
        let nm = dot(&x, &mx).sqrt();
        let imax = (0..n)
            .max_by(|&a, &b| x[a].abs().total_cmp(&x[b].abs()))
            .unwrap_or(0);
        let s = if x[imax] < 0.0 { -1.0 / nm } else { 1.0 / nm };
        x.iter_mut().for_each(|a| *a *= s);
        mx.iter_mut().for_each(|a| *a *= s);
        kx.iter_mut().for_each(|a| *a = 0.0);
        system.k_mul_add(1.0, &x, &mut kx);
        // Rayleigh quotient: the best λ for the vector.
        let l = dot(&x, &kx);
        let r: f64 = kx
            .iter()
            .zip(&mx)
            .map(|(a, b)| (a - l * b).powi(2))
            .sum::<f64>()
            .sqrt();
        let knorm = dot(&kx, &kx).sqrt();
        residuals.push(if knorm > 0.0 { r / knorm } else { r });
        lambda.push(l);
        for (r, a) in x.iter().enumerate() {
            shapes[(r, c)] = *a;
        }
    }
    // Ascending (the θ order already is, up to round-off).
    let mut idx: Vec<usize> = (0..count).collect();
    idx.sort_by(|&a, &b| lambda[a].total_cmp(&lambda[b]));
    let sorted = Mat::from_fn(n, count, |r, c| shapes[(r, idx[c])]);
    SparseModes {
        lambda: idx.iter().map(|&i| lambda[i]).collect(),
        residuals: idx.iter().map(|&i| residuals[i]).collect(),
        shapes: sorted,
        solves,
        restarts,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn spring_chain_matches_the_closed_form() {
        // Fixed–free chain of n unit masses and unit springs:
        // λ_k = 4 sin²((2k − 1)π / (2(2n + 1))).
        let n = 300;
        let mut k = Vec::new();
        let mut m = Vec::new();
        for i in 0..n {
            k.push((i, i, if i + 1 < n { 2.0 } else { 1.0 }));
            m.push((i, i, 1.0));
            if i + 1 < n {
                k.push((i, i + 1, -1.0));
                k.push((i + 1, i, -1.0));
            }
        }
        let s = SparseSystem::from_triplets(n, &k, &m);
        let sym = s.symbolic().unwrap();
        let modes = solve(&s, &sym, 0.0, Request::lowest(12)).unwrap();
        for (j, l) in modes.lambda.iter().enumerate() {
            let a = (2 * j + 1) as f64 * std::f64::consts::PI / (2.0 * (2 * n + 1) as f64);
            let exact = 4.0 * a.sin().powi(2);
            assert!(
                (l - exact).abs() < 1e-10 * exact,
                "mode {j}: {l} vs {exact}"
            );
            assert!(modes.residuals[j] < 1e-8, "residual {}", modes.residuals[j]);
        }
        // All below a frequency: the count of λ below the cut.
        let cut = 0.05f64;
        let hz = cut.sqrt() / (2.0 * std::f64::consts::PI);
        let below = solve(&s, &sym, 0.0, Request::below(hz, 300)).unwrap();
        let expect = (1..=n)
            .filter(|&kk| {
                let a = (2 * kk - 1) as f64 * std::f64::consts::PI / (2.0 * (2 * n + 1) as f64);
                4.0 * a.sin().powi(2) < cut
            })
            .count();
        assert_eq!(below.lambda.len(), expect);
    }
}
