//! The structural dynamics every bridge slave shares: modal superposition
//! (with the residual-flexibility static correction), direct Newmark on the
//! sparse FE system, and quasi-static solves — one implementation for the beam
//! and the 3-D decks.
//!
//! A slave assembles its loads (free-DOF vector `F`, and for modal models the
//! modal forces `φⱼᵀ F`), calls [`Integrator::step`], and reads the state:
//! modal coordinates ([`Integrator::q`]) or the free-DOF displacement and
//! velocity ([`Integrator::u`], [`Integrator::v`]) of an FE model. The
//! integrator owns the dynamic state and its checkpoint; its step path
//! allocates nothing.
//!
//! * Modal: `q̈ⱼ + 2ζⱼωⱼ q̇ⱼ + ωⱼ² qⱼ = φⱼᵀ F` per mode (Newmark average
//!   acceleration, scalar); with the correction, `u = Φ q + K⁻¹F − Φ Ω⁻² Φᵀ F`
//!   (the mode-acceleration method: the truncated modes respond
//!   quasi-statically), whose rate is a backward difference. Quasi-static:
//!   `qⱼ = φⱼᵀ F / ωⱼ²` (a modal model's static response).
//! * Direct: Newmark average acceleration on `M ü + C u̇ + K u = F` with
//!   Rayleigh `C = αM + βK`; `K_eff` factorised once per step size (faer
//!   sparse Cholesky).
//! * Static: `K u = F` with one sparse factor.

use faer::linalg::solvers::Solve;
use faer::sparse::linalg::solvers::Llt;
use faer::sparse::{SparseColMat, Triplet};
use faer::{MatMut, Side};
use interfaces::newmark::Newmark;
use interfaces::{Checkpoint, SlaveError, Ticks};
use nalgebra::DMatrix;

/// A sparse symmetric matrix with a fast product.
#[derive(Debug)]
pub struct Sparse(pub SparseColMat<usize, f64>);

impl Sparse {
    /// `y += a · A x`.
    pub fn mul_add(&self, a: f64, x: &[f64], y: &mut [f64]) {
        let m = self.0.as_ref();
        let (cp, ri, v) = (m.symbolic().col_ptr(), m.symbolic().row_idx(), m.val());
        for j in 0..x.len() {
            let xj = a * x[j];
            if xj == 0.0 {
                continue;
            }
            for p in cp[j]..cp[j + 1] {
                y[ri[p]] += v[p] * xj;
            }
        }
    }
}

/// Sparse Cholesky factor of `a` (lower).
pub fn factor(a: &SparseColMat<usize, f64>, what: &str) -> Result<Llt<usize, f64>, String> {
    a.sp_cholesky(Side::Lower)
        .map_err(|e| format!("{what} is not positive definite ({e:?}); check the supports"))
}

/// Solves in place with a sparse factor.
pub fn solve(llt: &Llt<usize, f64>, rhs: &mut [f64]) {
    let n = rhs.len();
    llt.solve_in_place(MatMut::from_column_major_slice_mut(rhs, n, 1));
}

/// The stiffness and mass of an FE model over its free DOFs, as element
/// triplets `(row, column, value)` (duplicates summed on assembly).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct SparseSystem {
    /// Free DOFs.
    pub n: usize,
    /// Stiffness triplets, N/m (N·m/rad on rotations).
    pub k: Vec<(usize, usize, f64)>,
    /// Mass triplets, kg (kg·m² on rotations).
    pub m: Vec<(usize, usize, f64)>,
}

impl SparseSystem {
    /// The nonzeros of dense `K` and `M`, column by column.
    #[must_use]
    pub fn from_dense(k: &DMatrix<f64>, m: &DMatrix<f64>) -> Self {
        let nz = |a: &DMatrix<f64>| {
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
        Self {
            n: k.nrows(),
            k: nz(k),
            m: nz(m),
        }
    }

    /// `a K + b M` assembled.
    #[must_use]
    pub fn combination(&self, a: f64, b: f64) -> SparseColMat<usize, f64> {
        let mut t: Vec<Triplet<usize, usize, f64>> = self
            .k
            .iter()
            .map(|&(i, j, v)| Triplet::new(i, j, a * v))
            .collect();
        t.extend(self.m.iter().map(|&(i, j, v)| Triplet::new(i, j, b * v)));
        SparseColMat::try_new_from_triplets(self.n, self.n, &t).expect("triplets are in range")
    }
}

/// Rayleigh coefficients `(α, β)` of `C = αM + βK` with damping ratio `zeta`
/// at the circular frequencies `w1` and `w2` (stiffness-and-mass proportional
/// with equal ζ on both; `w1 = w2`: `α = ζω`, `β = ζ/ω`).
#[must_use]
pub fn rayleigh(w1: f64, w2: f64, zeta: f64) -> (f64, f64) {
    if w1 == w2 {
        (zeta * w1, zeta / w1)
    } else {
        (2.0 * zeta * w1 * w2 / (w1 + w2), 2.0 * zeta / (w1 + w2))
    }
}

#[derive(Debug)]
struct ModalFe {
    /// Mode shapes over the free DOFs (one column per mode).
    phi: DMatrix<f64>,
    /// The static (residual-flexibility) correction, if on.
    correction: Option<Correction>,
}

/// How the residual flexibility `R = K⁻¹ − Φ Ω⁻² Φᵀ` is applied to a load.
///
/// `K⁻¹F − Φ Ω⁻² Φᵀ F` keeps the quasi-static limit exact whatever the
/// accuracy of the computed modes (`Φ Ω⁻² Φᵀ F + R F = K⁻¹ F`). Small models
/// precompute `R` densely: one product per evaluation, and `R F` depends on
/// `F` through one fixed matrix, so an implicit coupling iteration converges
/// to the last bits (the large quasi-static part `K⁻¹ F` and the modal part
/// cancel once, at set-up, not at every evaluation). Large models keep the
/// sparse factor of `K` and evaluate both parts each time.
#[derive(Debug)]
enum Correction {
    /// `R`, dense (at most [`DENSE_CORRECTION_DOFS`] free DOFs).
    Dense(DMatrix<f64>),
    /// The factor of `K`.
    Factor(Llt<usize, f64>),
}

/// Largest model (free DOFs) whose residual flexibility is precomputed densely.
pub const DENSE_CORRECTION_DOFS: usize = 256;

// One per slave, built once and never moved on the step path: its size does
// not matter.
#[allow(clippy::large_enum_variant)]
#[derive(Debug)]
enum Core {
    Modal {
        omega: Vec<f64>,
        zeta: Vec<f64>,
        /// FE part (a vbi-built model): shapes over free DOFs, the correction.
        fe: Option<ModalFe>,
        /// `qⱼ = φⱼᵀF/ωⱼ²` instead of the dynamics.
        quasi_static: bool,
    },
    Direct {
        system: SparseSystem,
        k: Sparse,
        m: Sparse,
        alpha: f64,
        beta: f64,
        factor: Option<(Ticks, Llt<usize, f64>)>,
    },
    Static {
        llt: Llt<usize, f64>,
    },
}

#[derive(Clone, Debug, PartialEq)]
struct State {
    tick: Ticks,
    x: Vec<f64>,
    xd: Vec<f64>,
    xdd: Vec<f64>,
    /// Modal solver with static correction: the correction of this step
    /// (free DOFs) and its rate, by backward difference (empty otherwise).
    corr: Vec<f64>,
    corr_rate: Vec<f64>,
}

/// The dynamic state of a bridge and how it advances.
#[derive(Debug)]
pub struct Integrator {
    core: Core,
    state: State,
    checkpoint: Checkpoint<State>,
    /// Free-DOF displacement and velocity (FE models).
    u: Vec<f64>,
    v: Vec<f64>,
    /// Free-DOF acceleration (FE models, when asked for).
    a: Vec<f64>,
    /// Per-step scratch: three free-DOF work vectors.
    work: [Vec<f64>; 3],
}

impl Integrator {
    fn with_core(core: Core, dim: usize, n_free: usize, n_corr: usize) -> Self {
        let zero = vec![0.0; dim];
        Self {
            core,
            state: State {
                tick: Ticks::ZERO,
                x: zero.clone(),
                xd: zero.clone(),
                xdd: zero,
                corr: vec![0.0; n_corr],
                corr_rate: vec![0.0; n_corr],
            },
            checkpoint: Checkpoint::default(),
            u: vec![0.0; n_free],
            v: vec![0.0; n_free],
            a: Vec::new(),
            work: [vec![0.0; n_free], vec![0.0; n_free], vec![0.0; n_free]],
        }
    }

    /// Modal superposition over `omega.len()` modes with ratios `zeta`. For an
    /// FE model, `phi` holds the shapes over its free DOFs and `correction`
    /// (if given) the system whose stiffness gives the static correction.
    pub fn modal(
        omega: Vec<f64>,
        zeta: Vec<f64>,
        fe: Option<(DMatrix<f64>, Option<&SparseSystem>)>,
        quasi_static: bool,
    ) -> Result<Self, String> {
        let (n_free, fe) = match fe {
            None => (0, None),
            Some((phi, system)) => {
                let correction = match system {
                    Some(s) if phi.ncols() < s.n => {
                        let llt = factor(&s.combination(1.0, 0.0), "K")?;
                        Some(if s.n <= DENSE_CORRECTION_DOFS {
                            Correction::Dense(residual_flexibility(&llt, &phi, &omega))
                        } else {
                            Correction::Factor(llt)
                        })
                    }
                    _ => None,
                };
                (phi.nrows(), Some(ModalFe { phi, correction }))
            }
        };
        let n_corr = match &fe {
            Some(ModalFe {
                correction: Some(_),
                ..
            }) => n_free,
            _ => 0,
        };
        let dim = omega.len();
        Ok(Self::with_core(
            Core::Modal {
                omega,
                zeta,
                fe,
                quasi_static,
            },
            dim,
            n_free,
            n_corr,
        ))
    }

    /// Direct Newmark on the full system with Rayleigh damping `(α, β)`.
    #[must_use]
    pub fn direct(system: SparseSystem, alpha: f64, beta: f64) -> Self {
        let n = system.n;
        let k = Sparse(system.combination(1.0, 0.0));
        let m = Sparse(system.combination(0.0, 1.0));
        Self::with_core(
            Core::Direct {
                system,
                k,
                m,
                alpha,
                beta,
                factor: None,
            },
            n,
            n,
            0,
        )
    }

    /// `K u = F` at every step.
    pub fn quasi_static(system: &SparseSystem) -> Result<Self, String> {
        let llt = factor(&system.combination(1.0, 0.0), "K")?;
        Ok(Self::with_core(Core::Static { llt }, system.n, system.n, 0))
    }

    /// Also keeps the free-DOF accelerations ([`Integrator::a`]) of an FE
    /// model (modal: `Φ q̈`; the quasi-static correction carries none).
    #[must_use]
    pub fn with_accelerations(mut self, on: bool) -> Self {
        self.a = if on {
            vec![0.0; self.u.len()]
        } else {
            Vec::new()
        };
        self
    }

    /// Whether the state is modal coordinates.
    #[must_use]
    pub fn is_modal(&self) -> bool {
        matches!(self.core, Core::Modal { .. })
    }

    /// Modal circular frequencies (rad/s) and damping ratios, for a modal integrator.
    #[must_use]
    pub fn modal_parameters(&self) -> Option<(&[f64], &[f64])> {
        match &self.core {
            Core::Modal { omega, zeta, .. } => Some((omega, zeta)),
            _ => None,
        }
    }

    /// Rayleigh coefficients `(α, β)` of a direct integrator.
    #[must_use]
    pub fn rayleigh_coefficients(&self) -> Option<(f64, f64)> {
        match &self.core {
            Core::Direct { alpha, beta, .. } => Some((*alpha, *beta)),
            _ => None,
        }
    }

    /// Whether a modal integrator adds the static correction.
    #[must_use]
    pub fn has_correction(&self) -> bool {
        !self.state.corr.is_empty()
    }

    /// The slave's time.
    #[must_use]
    pub fn tick(&self) -> Ticks {
        self.state.tick
    }

    /// Modal coordinates (modal) or free-DOF displacements (direct, static).
    #[must_use]
    pub fn q(&self) -> &[f64] {
        &self.state.x
    }

    /// Their rates.
    #[must_use]
    pub fn qd(&self) -> &[f64] {
        &self.state.xd
    }

    /// Free-DOF displacement of an FE model (m, rad), correction included.
    #[must_use]
    pub fn u(&self) -> &[f64] {
        &self.u
    }

    /// Free-DOF velocity of an FE model.
    #[must_use]
    pub fn v(&self) -> &[f64] {
        &self.v
    }

    /// Free-DOF acceleration of an FE model (empty unless
    /// [`Integrator::with_accelerations`]).
    #[must_use]
    pub fn a(&self) -> &[f64] {
        &self.a
    }

    /// Modal accelerations (modal) or free-DOF accelerations (direct).
    #[must_use]
    pub fn qdd(&self) -> &[f64] {
        &self.state.xdd
    }

    /// At rest at `start` (enter initialization mode).
    pub fn reset(&mut self, start: Ticks) {
        let s = &mut self.state;
        s.tick = start;
        for v in [
            &mut s.x,
            &mut s.xd,
            &mut s.xdd,
            &mut s.corr,
            &mut s.corr_rate,
        ] {
            v.iter_mut().for_each(|x| *x = 0.0);
        }
        self.update_fields();
    }

    /// The consistent initial state under the first loads `rhs` (free DOFs)
    /// and `modal_f` (modal): at rest, unloaded history, `M ẍ₀ = F₀`.
    pub fn begin(&mut self, rhs: &[f64], modal_f: &[f64]) -> Result<(), SlaveError> {
        match &self.core {
            Core::Modal {
                omega,
                fe,
                quasi_static,
                ..
            } => {
                if *quasi_static {
                    for (j, w) in omega.iter().enumerate() {
                        self.state.x[j] = modal_f[j] / (w * w);
                    }
                } else {
                    self.state.xdd.copy_from_slice(modal_f);
                }
                if let Some(ModalFe {
                    phi,
                    correction: Some(c),
                }) = fe
                {
                    let mut corr = std::mem::take(&mut self.state.corr);
                    residual_static(c, phi, omega, rhs, modal_f, &mut corr);
                    self.state.corr = corr;
                }
            }
            Core::Direct { m, .. } => {
                let llt = factor(&m.0, "M").map_err(SlaveError::Fatal)?;
                let mut a = rhs.to_vec();
                solve(&llt, &mut a);
                self.state.xdd = a;
            }
            Core::Static { llt } => {
                self.state.x.copy_from_slice(rhs);
                solve(llt, &mut self.state.x);
            }
        }
        self.update_fields();
        Ok(())
    }

    /// Advances from the current tick by `step` under the end-of-step loads
    /// `rhs` (free DOFs) and `modal_f` (modal forces).
    pub fn step(&mut self, rhs: &[f64], modal_f: &[f64], step: Ticks) -> Result<(), SlaveError> {
        let nm = Newmark::average_acceleration(step.as_seconds());
        match &mut self.core {
            Core::Modal {
                omega,
                zeta,
                fe,
                quasi_static,
            } => {
                if let Some(ModalFe {
                    phi,
                    correction: Some(c),
                }) = fe
                {
                    let mut corr = std::mem::take(&mut self.work[0]);
                    residual_static(c, phi, omega, rhs, modal_f, &mut corr);
                    let s = &mut self.state;
                    for i in 0..corr.len() {
                        s.corr_rate[i] = (corr[i] - s.corr[i]) / nm.dt;
                    }
                    // The old correction becomes the next step's scratch.
                    self.work[0] = std::mem::replace(&mut s.corr, corr);
                }
                let s = &mut self.state;
                if *quasi_static {
                    for (j, w) in omega.iter().enumerate() {
                        s.x[j] = modal_f[j] / (w * w);
                        s.xd[j] = 0.0;
                    }
                } else {
                    for j in 0..omega.len() {
                        let w = omega[j];
                        let (q, qd, qdd) = nm.step_scalar(
                            2.0 * zeta[j] * w,
                            w * w,
                            s.x[j],
                            s.xd[j],
                            s.xdd[j],
                            modal_f[j],
                        );
                        (s.x[j], s.xd[j], s.xdd[j]) = (q, qd, qdd);
                    }
                }
            }
            Core::Direct {
                system,
                k,
                m,
                alpha,
                beta,
                factor: fac,
            } => {
                if fac.as_ref().map(|(t, _)| *t) != Some(step) {
                    let a = system.combination(1.0 + nm.a1 * *beta, nm.a0 + nm.a1 * *alpha);
                    let llt = factor(&a, "K_eff").map_err(SlaveError::Fatal)?;
                    *fac = Some((step, llt));
                }
                let s = &mut self.state;
                let n = s.x.len();
                // rhs = F + M (h_m + α h_c) + β K h_c, C = αM + βK; the new
                // displacement is solved in place of rhs.
                let [mh, hc, r] = &mut self.work;
                for i in 0..n {
                    let (a, c) = nm.history(s.x[i], s.xd[i], s.xdd[i]);
                    (mh[i], hc[i]) = (a + *alpha * c, c);
                }
                r.copy_from_slice(rhs);
                m.mul_add(1.0, mh, r);
                k.mul_add(*beta, hc, r);
                solve(&fac.as_ref().expect("factored above").1, r);
                for i in 0..n {
                    let (vn, an) = nm.update(s.x[i], s.xd[i], s.xdd[i], r[i]);
                    s.xd[i] = vn;
                    s.xdd[i] = an;
                }
                std::mem::swap(&mut s.x, r);
            }
            Core::Static { llt } => {
                self.state.x.copy_from_slice(rhs);
                solve(llt, &mut self.state.x);
                self.state.xd.iter_mut().for_each(|v| *v = 0.0);
            }
        }
        self.state.tick = self.state.tick.plus(step);
        self.update_fields();
        Ok(())
    }

    /// Saves the state into the checkpoint slot.
    pub fn save(&mut self) {
        self.checkpoint.save(&self.state);
    }

    /// Restores the checkpoint.
    pub fn restore(&mut self) -> Result<(), SlaveError> {
        self.checkpoint.restore(&mut self.state)?;
        self.update_fields();
        Ok(())
    }

    /// Recomputes the free-DOF fields `u`, `v` from the state.
    fn update_fields(&mut self) {
        match &self.core {
            Core::Modal { fe: None, .. } => {}
            Core::Modal { fe: Some(fe), .. } => {
                let n = self.u.len();
                for i in 0..n {
                    let row = fe.phi.row(i);
                    let (mut a, mut b) = (0.0, 0.0);
                    for j in 0..self.state.x.len() {
                        a += row[j] * self.state.x[j];
                        b += row[j] * self.state.xd[j];
                    }
                    self.u[i] = a;
                    self.v[i] = b;
                }
                if !self.state.corr.is_empty() {
                    for i in 0..n {
                        self.u[i] += self.state.corr[i];
                        self.v[i] += self.state.corr_rate[i];
                    }
                }
                if !self.a.is_empty() {
                    for i in 0..n {
                        let row = fe.phi.row(i);
                        self.a[i] = (0..self.state.xdd.len())
                            .map(|j| row[j] * self.state.xdd[j])
                            .sum();
                    }
                }
            }
            _ => {
                self.u.copy_from_slice(&self.state.x);
                self.v.copy_from_slice(&self.state.xd);
                if !self.a.is_empty() {
                    self.a.copy_from_slice(&self.state.xdd);
                }
            }
        }
    }
}

/// `R = K⁻¹ − Φ Ω⁻² Φᵀ`, dense, column by column from the factor of K.
fn residual_flexibility(llt: &Llt<usize, f64>, phi: &DMatrix<f64>, omega: &[f64]) -> DMatrix<f64> {
    let n = phi.nrows();
    let mut r = DMatrix::zeros(n, n);
    let mut e = vec![0.0; n];
    for j in 0..n {
        e.iter_mut().for_each(|x| *x = 0.0);
        e[j] = 1.0;
        solve(llt, &mut e);
        r.column_mut(j).copy_from_slice(&e);
    }
    // Symmetric by construction; average out the solve's round-off.
    let r = (&r + r.transpose()) * 0.5;
    let mut r = r;
    for (j, w) in omega.iter().enumerate() {
        let p = phi.column(j);
        r.ger(-1.0 / (w * w), &p, &p, 1.0);
    }
    r
}

/// `R F = K⁻¹F − Φ Ω⁻² Φᵀ F` over the free DOFs into `out` (the modal
/// forces `Φᵀ F` given).
fn residual_static(
    c: &Correction,
    phi: &DMatrix<f64>,
    omega: &[f64],
    rhs: &[f64],
    modal_f: &[f64],
    out: &mut [f64],
) {
    match c {
        Correction::Dense(r) => {
            for (i, o) in out.iter_mut().enumerate() {
                *o = r.row(i).iter().zip(rhs).map(|(a, b)| a * b).sum();
            }
        }
        Correction::Factor(llt) => {
            out.copy_from_slice(rhs);
            solve(llt, out);
            for (j, w) in omega.iter().enumerate() {
                let c = modal_f[j] / (w * w);
                let col = phi.column(j);
                for i in 0..out.len() {
                    out[i] -= col[i] * c;
                }
            }
        }
    }
}
