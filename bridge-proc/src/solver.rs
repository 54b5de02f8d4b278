//! The structural dynamics every bridge slave shares: modal superposition
//! (with the residual-flexibility static correction), direct Newmark on the
//! sparse FE system, and quasi-static responses — one implementation for the
//! beam, the grillages, the shell decks and imported modal models.
//!
//! A slave puts its loads into [`Integrator::loads`] (a sparse vector over
//! the integrator's DOF space: the free DOFs of an FE model, the deck
//! quantities of an imported one), calls [`Integrator::step`], and reads
//! responses as **linear functionals** of the displacement (`Σ wᵢ u_{dᵢ}`):
//! the deflection under a contact, a strain at a point, a moment, a reaction.
//! Nothing is evaluated over the whole mesh on the step path: a modal
//! integrator evaluates `u_d = Φ_d q + (R F)_d` only at the DOFs a functional
//! reads, with the rows `Φ_d` of the modes and the entries `R_db` of the
//! residual flexibility between those DOFs and the loaded ones; fixed
//! functionals (monitors, output points, reactions: [`Integrator::register`])
//! keep their modal row `cᵀΦ` and their correction vector `R c` precomputed.
//! The step path allocates nothing once every loaded DOF has been seen.
//!
//! * Modal: `q̈ⱼ + 2ζⱼωⱼ q̇ⱼ + ωⱼ² qⱼ = φⱼᵀ F` per mode (Newmark average
//!   acceleration, scalar); with the correction, `u = Φ q + R F` with
//!   `R = K⁻¹ − Φ Ω⁻² Φᵀ` (the mode-acceleration method: the truncated modes
//!   respond quasi-statically), whose rate is a backward difference.
//!   `R F` keeps the quasi-static limit exact whatever the accuracy of the
//!   modes, and because `R` is a fixed matrix, an implicit coupling
//!   iteration converges to the last bits. Up to
//!   [`DENSE_CORRECTION_DOFS`] free DOFs `R` is precomputed densely; above,
//!   its columns at the loadable DOFs are computed from the sparse factor of
//!   `K` the first time a load touches a DOF and kept
//!   ([`Flexibility`], shared by every slave of the same bridge).
//! * Quasi-static: the same with no modes, `u = K⁻¹ F` by influence
//!   columns (the static reference of every run); an imported modal model's
//!   `qⱼ = φⱼᵀ F / ωⱼ²`.
//! * Direct: Newmark average acceleration on `M ü + C u̇ + K u = F` with
//!   Rayleigh `C = αM + βK`; `K_eff` factorised once per step size. A step
//!   is linear in its loads, `u = K_eff⁻¹(H + F) = K_eff⁻¹H + Σ_d F_d K_eff⁻¹e_d`
//!   with `H` the history of the state it starts from, and a coupling
//!   iteration repeats the step from the same checkpoint with new contact
//!   loads only; where the few loaded DOFs make it cheaper
//!   ([`Superposition`]), the step is taken in that form, with `K_eff⁻¹H`
//!   kept per starting state and the columns `K_eff⁻¹e_d` per loaded DOF;
//!   the new state is then not written out but evaluated where it is read
//!   (contacts, monitors) and written once, when it is saved or stepped
//!   from (a restore drops it), so a repeated iteration costs the loaded
//!   DOFs times the DOFs read instead of a solve, two sparse products and
//!   three passes over the mesh. The form is chosen from the model and the
//!   loaded DOFs alone (never from what is cached), and a lazy read
//!   evaluates the expression the write-out does, so results do not depend
//!   on the call history.

use std::sync::{Arc, Mutex};

use interfaces::newmark::Newmark;
use interfaces::{Checkpoint, SlaveError, Ticks};
use nalgebra::DMatrix;

pub use crate::sparse::SparseSystem;
use crate::sparse::{Factor, Symbolic};

/// Largest model (free DOFs) whose residual flexibility is precomputed densely.
pub const DENSE_CORRECTION_DOFS: usize = 256;

/// A linear functional of the displacement: `Σ w u_d` over `(d, w)`.
pub type Functional = Vec<(usize, f64)>;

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

/// A sparse load vector over the integrator's DOF space (duplicates summed).
#[derive(Clone, Debug, Default)]
pub struct Loads {
    dense: Vec<f64>,
    mark: Vec<bool>,
    touched: Vec<usize>,
}

impl Loads {
    fn new(n: usize) -> Self {
        Self {
            dense: vec![0.0; n],
            mark: vec![false; n],
            touched: Vec::with_capacity(64),
        }
    }

    /// Removes every load.
    pub fn clear(&mut self) {
        for &d in &self.touched {
            self.dense[d] = 0.0;
            self.mark[d] = false;
        }
        self.touched.clear();
    }

    /// Adds `v` at DOF `d`.
    #[inline]
    pub fn add(&mut self, d: usize, v: f64) {
        if v == 0.0 {
            return;
        }
        if !self.mark[d] {
            self.mark[d] = true;
            self.touched.push(d);
        }
        self.dense[d] += v;
    }

    /// Puts the loaded DOFs in ascending order (sums over them then run in
    /// the order of a dense product over all DOFs).
    fn sort(&mut self) {
        self.touched.sort_unstable();
    }

    /// The loaded DOFs and their values (ascending after a step begins).
    pub fn entries(&self) -> impl Iterator<Item = (usize, f64)> + '_ {
        self.touched.iter().map(|&d| (d, self.dense[d]))
    }

    /// The dense vector.
    #[must_use]
    pub fn dense(&self) -> &[f64] {
        &self.dense
    }
}

/// Mode shapes stored by rows: `rows[d · modes + j] = φⱼ(d)`.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Basis {
    /// DOFs.
    pub n: usize,
    /// Modes.
    pub modes: usize,
    /// Row-major shapes.
    pub rows: Vec<f64>,
}

impl Basis {
    /// From shape columns (`shapes[j][d]`).
    #[must_use]
    pub fn from_columns(n: usize, shapes: &[Vec<f64>]) -> Self {
        let modes = shapes.len();
        let mut rows = vec![0.0; n * modes];
        for (j, s) in shapes.iter().enumerate() {
            for d in 0..n {
                rows[d * modes + j] = s[d];
            }
        }
        Self { n, modes, rows }
    }

    /// From a dense column matrix (`n × modes`).
    #[must_use]
    pub fn from_matrix(phi: &DMatrix<f64>) -> Self {
        let (n, modes) = phi.shape();
        let mut rows = vec![0.0; n * modes];
        for d in 0..n {
            for j in 0..modes {
                rows[d * modes + j] = phi[(d, j)];
            }
        }
        Self { n, modes, rows }
    }

    /// Row `d`.
    #[inline]
    #[must_use]
    pub fn row(&self, d: usize) -> &[f64] {
        &self.rows[d * self.modes..(d + 1) * self.modes]
    }

    /// `cᵀ Φ` of a functional.
    #[must_use]
    pub fn project(&self, c: &[(usize, f64)]) -> Vec<f64> {
        let mut out = vec![0.0; self.modes];
        for &(d, w) in c {
            for (o, p) in out.iter_mut().zip(self.row(d)) {
                *o += w * p;
            }
        }
        out
    }
}

/// Columns per block solve in [`Flexibility::fill`].
pub const FILL_BLOCK: usize = 64;

/// The columns of `R = K⁻¹ − Φ Ω⁻² Φᵀ` (or of `K⁻¹` without modes) at the
/// loadable DOFs, computed from the sparse factor of `K` when first needed.
#[derive(Debug)]
pub struct Flexibility {
    factor: Factor,
    n: usize,
    /// Loadable DOFs (the entries of every column that are kept).
    domain: Vec<usize>,
    /// DOF → index into `domain`, or `usize::MAX`.
    index: Vec<usize>,
    columns: Vec<Option<Box<[f64]>>>,
    /// The modal part subtracted (`Φ`, `1/ω²`), if any.
    modal: Option<(Arc<Basis>, Vec<f64>)>,
    work: Vec<f64>,
    /// Columns computed so far.
    pub computed: usize,
}

impl Flexibility {
    /// Over the free DOFs of `factor`'s matrix (`K`), keeping entries at
    /// `domain`; with `modal`, the modal part `Φ Ω⁻² Φᵀ` is subtracted.
    #[must_use]
    pub fn new(factor: Factor, domain: Vec<usize>, modal: Option<(Arc<Basis>, Vec<f64>)>) -> Self {
        let n = factor.n();
        let mut index = vec![usize::MAX; n];
        for (i, &d) in domain.iter().enumerate() {
            index[d] = i;
        }
        let m = domain.len();
        Self {
            factor,
            n,
            domain,
            index,
            columns: (0..m).map(|_| None).collect(),
            modal,
            work: vec![0.0; n],
            computed: 0,
        }
    }

    /// A copy that shares the factor but computes its own columns for a
    /// different modal part (or none: `K⁻¹`).
    #[must_use]
    pub fn with_modal(&self, modal: Option<(Arc<Basis>, Vec<f64>)>) -> Self {
        Self::new(self.factor.clone(), self.domain.clone(), modal)
    }

    /// The factor of `K`.
    pub fn factor_mut(&mut self) -> &mut Factor {
        &mut self.factor
    }

    /// Whether `d` is a loadable DOF.
    #[must_use]
    pub fn covers(&self, d: usize) -> bool {
        self.index[d] != usize::MAX
    }

    /// `R e_b` over the domain (computed and kept the first time).
    pub fn column(&mut self, b: usize) -> &[f64] {
        let i = self.index[b];
        assert!(i != usize::MAX, "load on DOF {b} outside the loadable set");
        if self.columns[i].is_none() {
            self.work.iter_mut().for_each(|x| *x = 0.0);
            self.work[b] = 1.0;
            self.factor.solve(&mut self.work);
            let mut col: Vec<f64> = self.domain.iter().map(|&d| self.work[d]).collect();
            if let Some((basis, inv_w2)) = &self.modal {
                let rb: Vec<f64> = basis
                    .row(b)
                    .iter()
                    .zip(inv_w2)
                    .map(|(p, s)| p * s)
                    .collect();
                for (c, &d) in col.iter_mut().zip(&self.domain) {
                    let rd = basis.row(d);
                    *c -= rd.iter().zip(&rb).map(|(a, b)| a * b).sum::<f64>();
                }
            }
            self.columns[i] = Some(col.into_boxed_slice());
            self.computed += 1;
        }
        self.columns[i].as_deref().expect("just computed")
    }

    /// Computes every column not yet computed: the step path then never
    /// solves (a long step would look like a dead peer over shm). Columns
    /// go [`FILL_BLOCK`] at a time through one block solve (the factor is
    /// read once per block, not once per column) and the modal part is
    /// one matrix product per block; the same numbers as
    /// [`Flexibility::column`] to round-off, and the same bits on every
    /// run (the blocks do not depend on the machine).
    pub fn fill(&mut self) {
        let todo: Vec<usize> = (0..self.domain.len())
            .filter(|&i| self.columns[i].is_none())
            .collect();
        if todo.is_empty() {
            return;
        }
        let (n, dn) = (self.n, self.domain.len());
        // The modal rows at the domain, scaled columns built per block.
        let phi_d = self.modal.as_ref().map(|(basis, _)| {
            faer::Mat::<f64>::from_fn(dn, basis.modes, |r, j| basis.row(self.domain[r])[j])
        });
        let mut rhs = faer::Mat::<f64>::zeros(n, FILL_BLOCK);
        for chunk in todo.chunks(FILL_BLOCK) {
            let k = chunk.len();
            let mut block = rhs.as_mut().subcols_mut(0, k);
            block.fill(0.0);
            for (c, &i) in chunk.iter().enumerate() {
                block[(self.domain[i], c)] = 1.0;
            }
            self.factor.solve_block(block.as_mut());
            let mut cols = faer::Mat::<f64>::from_fn(dn, k, |r, c| block[(self.domain[r], c)]);
            if let (Some((basis, inv_w2)), Some(phi_d)) = (&self.modal, &phi_d) {
                // R e_b = K⁻¹ e_b − Φ_D Ω⁻² φ(b)ᵀ for the block's b.
                let scaled = faer::Mat::<f64>::from_fn(basis.modes, k, |j, c| {
                    basis.row(self.domain[chunk[c]])[j] * inv_w2[j]
                });
                faer::linalg::matmul::matmul(
                    cols.as_mut(),
                    faer::Accum::Add,
                    phi_d.as_ref(),
                    scaled.as_ref(),
                    -1.0,
                    faer::Par::Seq,
                );
            }
            for (c, &i) in chunk.iter().enumerate() {
                self.columns[i] = Some(cols.col(c).iter().copied().collect());
                self.computed += 1;
            }
        }
    }

    /// `R_db`.
    pub fn entry(&mut self, d: usize, b: usize) -> f64 {
        let i = self.index[d];
        assert!(
            i != usize::MAX,
            "response at DOF {d} outside the loadable set"
        );
        self.column(b)[i]
    }

    /// `R c` over the domain for a functional `c` (one solve).
    pub fn apply(&mut self, c: &[(usize, f64)]) -> Vec<f64> {
        self.work.iter_mut().for_each(|x| *x = 0.0);
        for &(d, w) in c {
            self.work[d] += w;
        }
        self.factor.solve(&mut self.work);
        let mut out: Vec<f64> = self.domain.iter().map(|&d| self.work[d]).collect();
        if let Some((basis, inv_w2)) = &self.modal {
            let pc = basis.project(c);
            let s: Vec<f64> = pc.iter().zip(inv_w2).map(|(a, b)| a * b).collect();
            for (o, &d) in out.iter_mut().zip(&self.domain) {
                *o -= basis.row(d).iter().zip(&s).map(|(a, b)| a * b).sum::<f64>();
            }
        }
        out
    }

    /// Dimension of the model.
    #[must_use]
    pub fn n(&self) -> usize {
        self.n
    }
}

/// How the correction `R F` is evaluated.
#[derive(Debug)]
enum Correction {
    /// `R` over all DOFs (small models).
    Dense(DMatrix<f64>),
    /// Columns at the loadable DOFs (shared).
    Columns(Arc<Mutex<Flexibility>>),
}

impl Correction {
    /// `(R F)_d` over the sparse loads `f`.
    fn at<'a>(
        &'a self,
        d: usize,
        f: &[(usize, f64)],
        lock: &mut Option<std::sync::MutexGuard<'a, Flexibility>>,
    ) -> f64 {
        match self {
            Correction::Dense(r) => f.iter().map(|&(b, v)| r[(d, b)] * v).sum(),
            Correction::Columns(c) => {
                let g = lock.get_or_insert_with(|| c.lock().expect("flexibility lock"));
                f.iter().map(|&(b, v)| g.entry(d, b) * v).sum()
            }
        }
    }

    /// `R c` as a vector indexed like the loads (dense over all DOFs; zero
    /// outside the loadable domain).
    fn apply(&self, c: &[(usize, f64)], n: usize) -> Vec<f64> {
        match self {
            Correction::Dense(r) => {
                let mut out = vec![0.0; n];
                for &(d, w) in c {
                    for (b, o) in out.iter_mut().enumerate() {
                        *o += w * r[(d, b)];
                    }
                }
                out
            }
            Correction::Columns(cell) => {
                let mut g = cell.lock().expect("flexibility lock");
                let dom = g.apply(c);
                let mut out = vec![0.0; n];
                for (&d, v) in g.domain.iter().zip(dom) {
                    out[d] = v;
                }
                out
            }
        }
    }
}

/// Memory the cached columns `K_eff⁻¹e_d` of [`Superposition`] may take, bytes.
const SUPERPOSITION_BYTES: usize = 64 << 20;

/// The direct step in superposed form, `u = K_eff⁻¹H + Σ_d F_d K_eff⁻¹e_d`
/// (see the module doc): what it keeps and when it is used.
#[derive(Debug, Default)]
struct Superposition {
    /// `(state version, step)` that `free` belongs to.
    key: Option<(u64, Ticks)>,
    /// `K_eff⁻¹H` of that state.
    free: Vec<f64>,
    /// Per fixed functional `c`: `(cᵀ free, cᵀx, cᵀẋ, cᵀẍ)` of the state
    /// `free` belongs to — with each column's `cᵀ K_eff⁻¹e_d` (below), a
    /// fixed functional of a pending step costs one term per load instead
    /// of one displacement per DOF it spans (Newmark's update is linear).
    fixed_free: Vec<[f64; 4]>,
    /// `slot[d]`: index into `columns` of DOF `d`'s column (`u32::MAX`: none).
    slot: Vec<u32>,
    /// `(DOF, K_eff⁻¹e_d, last use, cᵀ K_eff⁻¹e_d per fixed functional c)`.
    columns: Vec<(usize, Vec<f64>, u64, Vec<f64>)>,
    uses: u64,
}

/// `cᵀ v` of functional `c`.
#[inline]
fn apply(c: &[(usize, f64)], v: &[f64]) -> f64 {
    c.iter().map(|&(d, w)| w * v[d]).sum()
}

impl Superposition {
    /// Forgets everything (a new `K_eff`).
    fn clear(&mut self) {
        self.key = None;
        self.slot.clear();
        self.columns.clear();
    }

    /// Whether `loaded` DOFs make the superposed form cheaper: its
    /// per-iteration cost (an update of the DOF vector per loaded DOF) under
    /// that of a solve and the products of the history (flops of each), and
    /// their columns within [`SUPERPOSITION_BYTES`]. A function of the
    /// model and the load count only, so the form does not depend on the
    /// cache.
    fn pays(&self, system: &SparseSystem, symbolic: &Symbolic, beta: f64, loaded: usize) -> bool {
        let n = system.n;
        let products = if beta == 0.0 { 1 } else { 2 } * system.pattern.nnz();
        let plain = 4 * symbolic.factor_entries() + 2 * products + 4 * n;
        loaded > 0 && 2 * loaded * n < plain && loaded * n * 8 <= SUPERPOSITION_BYTES
    }

    /// The index in `columns` of `K_eff⁻¹e_d`, solved the first time and
    /// kept (the least recently used column makes room past
    /// [`SUPERPOSITION_BYTES`]).
    fn column(&mut self, d: usize, llt: &mut Factor, fixed: &[Fixed]) -> usize {
        let n = llt.n();
        self.uses += 1;
        if self.slot.len() != n {
            self.slot = vec![u32::MAX; n];
        }
        let i = self.slot[d];
        if i != u32::MAX {
            self.columns[i as usize].2 = self.uses;
            return i as usize;
        }
        let i = if (self.columns.len() + 1) * n * 8 > SUPERPOSITION_BYTES {
            let (i, _) = self
                .columns
                .iter()
                .enumerate()
                .min_by_key(|(_, c)| c.2)
                .expect("pays() admits at least one column");
            self.slot[self.columns[i].0] = u32::MAX;
            i
        } else {
            self.columns.push((d, vec![0.0; n], 0, Vec::new()));
            self.columns.len() - 1
        };
        let c = &mut self.columns[i];
        c.0 = d;
        c.1.iter_mut().for_each(|x| *x = 0.0);
        c.1[d] = 1.0;
        llt.solve(&mut c.1);
        c.2 = self.uses;
        c.3.clear();
        c.3.extend(fixed.iter().map(|fx| apply(&fx.functional, &c.1)));
        self.slot[d] = u32::try_from(i).expect("fewer columns than u32::MAX");
        i
    }

    /// The new displacement at DOF `d` of a pending step with `loads`
    /// (`(column, F_d)` in ascending DOF order) — the one expression both
    /// the lazy reads and [`Integrator::settle`] evaluate, so they agree to
    /// the bit.
    #[inline]
    fn displacement(&self, loads: &[(usize, f64)], d: usize) -> f64 {
        let mut x = self.free[d];
        for &(c, f) in loads {
            x += f * self.columns[c].1[d];
        }
        x
    }
}

/// A superposed direct step taken but not yet written into the state
/// vectors: they still hold the state it started from, while the tick,
/// loads and version are the new state's. Reads evaluate the new values at
/// the DOFs they need; the vectors are written once the state is saved or
/// stepped from ([`Integrator::settle`]), and a restore simply drops it —
/// so a coupling iteration that is repeated costs the loaded DOFs times
/// the DOFs read, not the mesh.
#[derive(Debug, Default)]
struct Pending {
    /// The step's Newmark constants; `None`: nothing pending.
    nm: Option<Newmark>,
    /// `(column index, F_d)`, ascending DOF.
    loads: Vec<(usize, f64)>,
}

/// A registered fixed functional (see [`Integrator::register`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct FixedId(pub usize);

#[derive(Debug)]
struct Fixed {
    functional: Functional,
    /// Modal: `cᵀΦ`.
    modal: Vec<f64>,
    /// Modal with correction: `R c` over all DOFs (zero outside the loadable set).
    correction: Vec<f64>,
}

// One per slave, built once and never moved on the step path.
#[allow(clippy::large_enum_variant)]
#[derive(Debug)]
enum Core {
    Modal {
        omega: Vec<f64>,
        zeta: Vec<f64>,
        basis: Arc<Basis>,
        correction: Option<Correction>,
        /// `qⱼ = φⱼᵀF/ωⱼ²` instead of the dynamics.
        quasi_static: bool,
    },
    Direct {
        system: Arc<SparseSystem>,
        symbolic: Symbolic,
        alpha: f64,
        beta: f64,
        factor: Option<(Ticks, Factor)>,
        superposition: Superposition,
    },
}

#[derive(Debug)]
struct State {
    tick: Ticks,
    /// Which state this is: fresh on every change but a restore, which
    /// brings back the saved state's (the key of [`Superposition::free`]).
    version: u64,
    x: Vec<f64>,
    xd: Vec<f64>,
    xdd: Vec<f64>,
    /// The loads of this state and of the one before (the correction's rate).
    f_state: Vec<(usize, f64)>,
    f_before: Vec<(usize, f64)>,
    /// The version of the state whose loads `f_before` holds (0: none): a
    /// state's loads never change once it exists, so this names them — the
    /// key of [`Integrator::before_memo`].
    before_of: u64,
    /// Step size from the state before, s (0: no rate yet).
    dt: f64,
}

impl Clone for State {
    fn clone(&self) -> Self {
        Self {
            tick: self.tick,
            version: self.version,
            x: self.x.clone(),
            xd: self.xd.clone(),
            xdd: self.xdd.clone(),
            f_state: self.f_state.clone(),
            f_before: self.f_before.clone(),
            before_of: self.before_of,
            dt: self.dt,
        }
    }

    /// Reuses the allocations (the checkpoint of every coupling iteration).
    fn clone_from(&mut self, s: &Self) {
        self.tick = s.tick;
        self.version = s.version;
        self.x.clone_from(&s.x);
        self.xd.clone_from(&s.xd);
        self.xdd.clone_from(&s.xdd);
        self.f_state.clone_from(&s.f_state);
        self.f_before.clone_from(&s.f_before);
        self.before_of = s.before_of;
        self.dt = s.dt;
    }
}

/// The dynamic state of a bridge and how it advances.
#[derive(Debug)]
pub struct Integrator {
    core: Core,
    n: usize,
    state: State,
    checkpoint: Checkpoint<State>,
    loads: Loads,
    fixed: Vec<Fixed>,
    /// Memo of `(u, v, a)` at DOFs for the current state (generation-stamped).
    memo: Vec<(f64, f64, f64)>,
    stamp: Vec<u32>,
    generation: u32,
    /// Modal with correction: `(R F_before)_d` at DOFs, for the loads named
    /// by `before_stamp[d]` (a [`State::before_of`]; 0: none).
    before_memo: Vec<f64>,
    before_stamp: Vec<u64>,
    /// The last state version handed out.
    versions: u64,
    /// A superposed direct step not yet written into the state vectors.
    pending: Pending,
    /// Per-step scratch: modal forces; three DOF vectors (direct).
    modal_f: Vec<f64>,
    work: [Vec<f64>; 3],
}

impl Integrator {
    fn with_core(core: Core, dim: usize, n: usize) -> Self {
        let zero = vec![0.0; dim];
        let modes = match &core {
            Core::Modal { omega, .. } => omega.len(),
            Core::Direct { .. } => 0,
        };
        let direct = matches!(core, Core::Direct { .. });
        Self {
            core,
            n,
            state: State {
                tick: Ticks::ZERO,
                version: 0,
                x: zero.clone(),
                xd: zero.clone(),
                xdd: zero,
                f_state: Vec::with_capacity(64),
                f_before: Vec::with_capacity(64),
                before_of: 0,
                dt: 0.0,
            },
            checkpoint: Checkpoint::default(),
            loads: Loads::new(n),
            fixed: Vec::new(),
            memo: vec![(0.0, 0.0, 0.0); n],
            stamp: vec![0; n],
            generation: 1,
            before_memo: vec![0.0; n],
            before_stamp: vec![0; n],
            versions: 0,
            pending: Pending::default(),
            modal_f: vec![0.0; modes],
            work: if direct {
                [vec![0.0; n], vec![0.0; n], vec![0.0; n]]
            } else {
                [Vec::new(), Vec::new(), Vec::new()]
            },
        }
    }

    /// Modal superposition over the modes `basis` (rows over `n` DOFs) with
    /// circular frequencies `omega` and ratios `zeta`; `correction` gives the
    /// residual flexibility (`None`: none). `quasi_static`: `q = φᵀF/ω²`.
    #[must_use]
    pub fn modal(
        omega: Vec<f64>,
        zeta: Vec<f64>,
        basis: Arc<Basis>,
        correction: Option<Flex>,
        quasi_static: bool,
    ) -> Self {
        let n = basis.n;
        let dim = omega.len();
        let correction = correction.map(|c| match c {
            Flex::Dense(r) => Correction::Dense(r),
            Flex::Columns(c) => Correction::Columns(c),
        });
        Self::with_core(
            Core::Modal {
                omega,
                zeta,
                basis,
                correction,
                quasi_static,
            },
            dim,
            n,
        )
    }

    /// Direct Newmark on the full system with Rayleigh damping `(α, β)`.
    pub fn direct(system: Arc<SparseSystem>, alpha: f64, beta: f64) -> Result<Self, String> {
        let n = system.n;
        let symbolic = system.symbolic()?;
        Ok(Self::with_core(
            Core::Direct {
                system,
                symbolic,
                alpha,
                beta,
                factor: None,
                superposition: Superposition::default(),
            },
            n,
            n,
        ))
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
            Core::Direct { .. } => None,
        }
    }

    /// Rayleigh coefficients `(α, β)` of a direct integrator.
    #[must_use]
    pub fn rayleigh_coefficients(&self) -> Option<(f64, f64)> {
        match &self.core {
            Core::Direct { alpha, beta, .. } => Some((*alpha, *beta)),
            Core::Modal { .. } => None,
        }
    }

    /// Whether a modal integrator adds the static correction.
    #[must_use]
    pub fn has_correction(&self) -> bool {
        matches!(
            self.core,
            Core::Modal {
                correction: Some(_),
                ..
            }
        )
    }

    /// The slave's time.
    #[must_use]
    pub fn tick(&self) -> Ticks {
        self.state.tick
    }

    /// Advances the time by `step` and keeps the state: for a state at rest
    /// under no load, which a step would return unchanged.
    pub fn advance_at_rest(&mut self, step: Ticks) {
        self.settle();
        self.state.tick = self.state.tick.plus(step);
    }

    /// Modal coordinates (modal) or DOF displacements (direct).
    pub fn q(&mut self) -> &[f64] {
        self.settle();
        &self.state.x
    }

    /// Writes a pending superposed step into the state vectors.
    fn settle(&mut self) {
        let Some(nm) = self.pending.nm.take() else {
            return;
        };
        let Core::Direct {
            superposition: sup, ..
        } = &self.core
        else {
            unreachable!("only a direct step is left pending")
        };
        // `Superposition::displacement` at every DOF, as whole-vector
        // passes in the same order of operations (the same bits).
        let s = &mut self.state;
        let x = &mut self.work[0];
        x.copy_from_slice(&sup.free);
        for &(c, f) in &self.pending.loads {
            for (x, col) in x.iter_mut().zip(&sup.columns[c].1) {
                *x += f * col;
            }
        }
        let old = s.x.iter_mut().zip(s.xd.iter_mut()).zip(s.xdd.iter_mut());
        for (((u, v), a), &x) in old.zip(x.iter()) {
            let (vn, an) = nm.update(*u, *v, *a, x);
            (*u, *v, *a) = (x, vn, an);
        }
    }

    /// `(u, v, a)` at DOF `d` of a direct integrator's current state.
    #[inline]
    fn direct_at(&self, d: usize) -> (f64, f64, f64) {
        let s = &self.state;
        match (&self.pending.nm, &self.core) {
            (
                Some(nm),
                Core::Direct {
                    superposition: sup, ..
                },
            ) => {
                let x = sup.displacement(&self.pending.loads, d);
                let (v, a) = nm.update(s.x[d], s.xd[d], s.xdd[d], x);
                (x, v, a)
            }
            _ => (s.x[d], s.xd[d], s.xdd[d]),
        }
    }

    /// The loads of the next step (cleared by the slave, then filled).
    pub fn loads(&mut self) -> &mut Loads {
        &mut self.loads
    }

    /// Registers a fixed functional (a monitor, an output point, a
    /// reaction): its modal row and correction vector are precomputed.
    pub fn register(&mut self, functional: Functional) -> FixedId {
        // A superposed step keeps every fixed functional's projections of
        // its free response and columns: a new one starts them afresh.
        self.settle();
        if let Core::Direct { superposition, .. } = &mut self.core {
            superposition.clear();
        }
        let (modal, correction) = match &self.core {
            Core::Modal {
                basis, correction, ..
            } => (
                basis.project(&functional),
                correction
                    .as_ref()
                    .map_or_else(Vec::new, |c| c.apply(&functional, self.n)),
            ),
            Core::Direct { .. } => (Vec::new(), Vec::new()),
        };
        self.fixed.push(Fixed {
            functional,
            modal,
            correction,
        });
        FixedId(self.fixed.len() - 1)
    }

    /// Of a modal integrator with correction: the static response of fixed
    /// functional `id` to the load functional `load` (a unit force), split
    /// into what the kept modes carry, `Σ (cᵀφⱼ)(φⱼᵀ f)/ωⱼ²`, and the whole,
    /// `cᵀ K⁻¹ f`.
    #[must_use]
    pub fn static_split(&self, id: FixedId, load: &[(usize, f64)]) -> Option<(f64, f64)> {
        let Core::Modal {
            omega,
            basis,
            correction: Some(_),
            ..
        } = &self.core
        else {
            return None;
        };
        let fx = &self.fixed[id.0];
        let pf = basis.project(load);
        let modal: f64 = (0..omega.len())
            .map(|j| fx.modal[j] * pf[j] / (omega[j] * omega[j]))
            .sum();
        let rest: f64 = load.iter().map(|&(b, w)| fx.correction[b] * w).sum();
        Some((modal, modal + rest))
    }

    /// Marks the state as a new one (see [`State::version`]).
    fn renew(&mut self) {
        self.versions += 1;
        self.state.version = self.versions;
    }

    fn invalidate(&mut self) {
        self.generation = self.generation.wrapping_add(1);
        if self.generation == 0 {
            self.stamp.iter_mut().for_each(|s| *s = 0);
            self.generation = 1;
        }
    }

    /// At rest at `start` (enter initialization mode).
    pub fn reset(&mut self, start: Ticks) {
        self.pending.nm = None;
        let s = &mut self.state;
        s.tick = start;
        for v in [&mut s.x, &mut s.xd, &mut s.xdd] {
            v.iter_mut().for_each(|x| *x = 0.0);
        }
        s.f_state.clear();
        s.f_before.clear();
        s.before_of = 0;
        s.dt = 0.0;
        self.renew();
        self.invalidate();
    }

    fn modal_forces(&mut self) {
        self.loads.sort();
        if let Core::Modal { basis, .. } = &self.core {
            self.modal_f.iter_mut().for_each(|f| *f = 0.0);
            for (d, v) in self.loads.entries() {
                for (f, p) in self.modal_f.iter_mut().zip(basis.row(d)) {
                    *f += v * p;
                }
            }
        }
    }

    /// The consistent initial state under the current loads: at rest,
    /// unloaded history, `M ẍ₀ = F₀`.
    pub fn begin(&mut self) -> Result<(), SlaveError> {
        self.pending.nm = None;
        self.modal_forces();
        match &self.core {
            Core::Modal {
                omega,
                quasi_static,
                ..
            } => {
                if *quasi_static {
                    for (j, w) in omega.iter().enumerate() {
                        self.state.x[j] = self.modal_f[j] / (w * w);
                    }
                } else {
                    self.state.xdd.copy_from_slice(&self.modal_f);
                }
            }
            Core::Direct { system, .. } => {
                let sym = system.symbolic().map_err(SlaveError::Fatal)?;
                let mut llt = Factor::of_combination(system, &sym, 0.0, 1.0, "M")
                    .map_err(SlaveError::Fatal)?;
                let mut a = self.loads.dense().to_vec();
                llt.solve(&mut a);
                self.state.xdd = a;
            }
        }
        self.state.f_state.clear();
        self.state.f_state.extend(self.loads.entries());
        self.state.f_before.clear();
        self.state.before_of = 0;
        self.state.dt = 0.0;
        self.renew();
        self.invalidate();
        Ok(())
    }

    /// Advances from the current tick by `step` under the current loads
    /// (the end-of-step loads).
    pub fn step(&mut self, step: Ticks) -> Result<(), SlaveError> {
        let nm = Newmark::average_acceleration(step.as_seconds());
        self.settle();
        self.modal_forces();
        match &mut self.core {
            Core::Modal {
                omega,
                zeta,
                quasi_static,
                ..
            } => {
                let s = &mut self.state;
                if *quasi_static {
                    for (j, w) in omega.iter().enumerate() {
                        s.x[j] = self.modal_f[j] / (w * w);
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
                            self.modal_f[j],
                        );
                        (s.x[j], s.xd[j], s.xdd[j]) = (q, qd, qdd);
                    }
                }
            }
            Core::Direct {
                system,
                symbolic,
                alpha,
                beta,
                factor: fac,
                superposition: sup,
            } => {
                if fac.as_ref().map(|(t, _)| *t) != Some(step) {
                    let llt = Factor::of_combination(
                        system,
                        symbolic,
                        1.0 + nm.a1 * *beta,
                        nm.a0 + nm.a1 * *alpha,
                        "K_eff",
                    )
                    .map_err(SlaveError::Fatal)?;
                    *fac = Some((step, llt));
                    sup.clear();
                }
                let llt = &mut fac.as_mut().expect("factored above").1;
                let s = &mut self.state;
                let n = s.x.len();
                // rhs = F + M (h_m + α h_c) + β K h_c, C = αM + βK; the new
                // displacement is solved in place of rhs.
                let [mh, hc, r] = &mut self.work;
                let history = |mh: &mut [f64], hc: &mut [f64], r: &mut [f64]| {
                    // Zipped, not indexed: no bounds checks, so the pass
                    // vectorises (the same operations per DOF).
                    let old = s.x.iter().zip(&s.xd).zip(&s.xdd);
                    for ((mh, hc), ((&u, &v), &a)) in mh.iter_mut().zip(hc.iter_mut()).zip(old) {
                        let (hm, c) = nm.history(u, v, a);
                        (*mh, *hc) = (hm + *alpha * c, c);
                    }
                    system.m_mul_add(1.0, mh, r);
                    if *beta != 0.0 {
                        system.k_mul_add(*beta, hc, r);
                    }
                };
                if sup.pays(system, symbolic, *beta, self.loads.touched.len()) {
                    if sup.key != Some((s.version, step)) {
                        r.iter_mut().for_each(|x| *x = 0.0);
                        history(mh, hc, r);
                        llt.solve(r);
                        sup.free.clear();
                        sup.free.extend_from_slice(r);
                        sup.fixed_free.clear();
                        sup.fixed_free.extend(self.fixed.iter().map(|fx| {
                            let c = &fx.functional;
                            [
                                apply(c, r),
                                apply(c, &s.x),
                                apply(c, &s.xd),
                                apply(c, &s.xdd),
                            ]
                        }));
                        sup.key = Some((s.version, step));
                    }
                    let pending = &mut self.pending;
                    pending.loads.clear();
                    for (d, f) in self.loads.entries() {
                        pending.loads.push((sup.column(d, llt, &self.fixed), f));
                    }
                    pending.nm = Some(nm);
                } else {
                    r.copy_from_slice(self.loads.dense());
                    history(mh, hc, r);
                    llt.solve(r);
                    for i in 0..n {
                        let (vn, an) = nm.update(s.x[i], s.xd[i], s.xdd[i], r[i]);
                        s.xd[i] = vn;
                        s.xdd[i] = an;
                    }
                    std::mem::swap(&mut s.x, r);
                }
            }
        }
        let s = &mut self.state;
        std::mem::swap(&mut s.f_before, &mut s.f_state);
        s.before_of = s.version;
        s.f_state.clear();
        s.f_state.extend(self.loads.entries());
        s.dt = nm.dt;
        s.tick = s.tick.plus(step);
        self.renew();
        self.invalidate();
        Ok(())
    }

    /// Saves the state into the checkpoint slot.
    pub fn save(&mut self) {
        self.settle();
        self.checkpoint.save(&self.state);
    }

    /// Restores the checkpoint (a pending step is dropped with the state
    /// it belonged to).
    pub fn restore(&mut self) -> Result<(), SlaveError> {
        self.checkpoint.restore(&mut self.state)?;
        self.pending.nm = None;
        self.invalidate();
        Ok(())
    }

    /// Displacement, velocity and acceleration at DOF `d` in the current
    /// state (modal: the acceleration of the kept modes).
    pub fn at(&mut self, d: usize) -> (f64, f64, f64) {
        if self.stamp[d] == self.generation {
            return self.memo[d];
        }
        let s = &self.state;
        let r = match &self.core {
            Core::Direct { .. } => self.direct_at(d),
            Core::Modal {
                basis, correction, ..
            } => {
                let row = basis.row(d);
                let (mut u, mut v, mut a) = (0.0, 0.0, 0.0);
                for j in 0..row.len() {
                    u += row[j] * s.x[j];
                    v += row[j] * s.xd[j];
                    a += row[j] * s.xdd[j];
                }
                if let Some(c) = correction {
                    let mut lock = None;
                    let now = c.at(d, &s.f_state, &mut lock);
                    u += now;
                    if s.dt > 0.0 {
                        // The loads before are the same in every coupling
                        // iteration of a step (each steps from the same
                        // checkpoint): their correction is kept per DOF.
                        let before = if s.before_of != 0 && self.before_stamp[d] == s.before_of {
                            self.before_memo[d]
                        } else {
                            let b = c.at(d, &s.f_before, &mut lock);
                            (self.before_memo[d], self.before_stamp[d]) = (b, s.before_of);
                            b
                        };
                        v += (now - before) / s.dt;
                    }
                }
                (u, v, a)
            }
        };
        self.memo[d] = r;
        self.stamp[d] = self.generation;
        r
    }

    /// Value, rate and acceleration of a functional in the current state.
    pub fn eval(&mut self, f: &[(usize, f64)]) -> (f64, f64, f64) {
        let (mut u, mut v, mut a) = (0.0, 0.0, 0.0);
        for &(d, w) in f {
            let (du, dv, da) = self.at(d);
            u += w * du;
            v += w * dv;
            a += w * da;
        }
        (u, v, a)
    }

    /// Value, rate and acceleration of registered functional `id`.
    #[must_use]
    pub fn fixed(&self, id: FixedId) -> (f64, f64, f64) {
        let fx = &self.fixed[id.0];
        let s = &self.state;
        match &self.core {
            Core::Direct {
                superposition: sup, ..
            } => {
                if let Some(nm) = &self.pending.nm {
                    // The pending step from its projections (see
                    // `Superposition::fixed_free`): equal to the sum over
                    // the DOFs' lazy reads to round-off.
                    let [free, u0, v0, a0] = sup.fixed_free[id.0];
                    let mut u = free;
                    for &(c, f) in &self.pending.loads {
                        u += f * sup.columns[c].3[id.0];
                    }
                    let (v, a) = nm.update(u0, v0, a0, u);
                    return (u, v, a);
                }
                let (mut u, mut v, mut a) = (0.0, 0.0, 0.0);
                for &(d, w) in &fx.functional {
                    let (du, dv, da) = self.direct_at(d);
                    u += w * du;
                    v += w * dv;
                    a += w * da;
                }
                (u, v, a)
            }
            Core::Modal { .. } => {
                let (mut u, mut v, mut a) = (0.0, 0.0, 0.0);
                for j in 0..fx.modal.len() {
                    u += fx.modal[j] * s.x[j];
                    v += fx.modal[j] * s.xd[j];
                    a += fx.modal[j] * s.xdd[j];
                }
                if !fx.correction.is_empty() {
                    let now: f64 = s.f_state.iter().map(|&(b, w)| fx.correction[b] * w).sum();
                    u += now;
                    if s.dt > 0.0 {
                        let before: f64 =
                            s.f_before.iter().map(|&(b, w)| fx.correction[b] * w).sum();
                        v += (now - before) / s.dt;
                    }
                }
                (u, v, a)
            }
        }
    }
}

/// The residual flexibility handed to [`Integrator::modal`].
#[derive(Debug)]
pub enum Flex {
    /// `R` over all DOFs, dense.
    Dense(DMatrix<f64>),
    /// Columns at the loadable DOFs, computed on demand (shared).
    Columns(Arc<Mutex<Flexibility>>),
}

/// The coefficients of a linear function `f` of a DOF vector of length `n`
/// that depends only on the `candidates` DOFs (probed with unit vectors).
pub fn probe(n: usize, candidates: &[usize], f: impl Fn(&[f64]) -> f64) -> Functional {
    let mut e = vec![0.0; n];
    let mut out = Vec::new();
    let mut seen = Vec::new();
    for &d in candidates {
        if d >= n || seen.contains(&d) {
            continue;
        }
        seen.push(d);
        e[d] = 1.0;
        let v = f(&e);
        e[d] = 0.0;
        if v != 0.0 {
            out.push((d, v));
        }
    }
    out
}

/// `R = K⁻¹ − Φ Ω⁻² Φᵀ` (or `K⁻¹` with no modes), dense, column by column
/// from the factor of `K`.
#[must_use]
pub fn dense_flexibility(factor: &mut Factor, basis: &Basis, omega: &[f64]) -> DMatrix<f64> {
    let n = factor.n();
    let mut r = DMatrix::zeros(n, n);
    let mut e = vec![0.0; n];
    for j in 0..n {
        e.iter_mut().for_each(|x| *x = 0.0);
        e[j] = 1.0;
        factor.solve(&mut e);
        r.column_mut(j).copy_from_slice(&e);
    }
    // Symmetric by construction; average out the solve's round-off.
    let mut r = (&r + r.transpose()) * 0.5;
    // r += (−1/ω²) φ φᵀ, rounded as a rank-one update column by column.
    for (j, w) in omega.iter().enumerate() {
        let alpha = -1.0 / (w * w);
        for b in 0..n {
            let val = alpha * basis.row(b)[j];
            for a in 0..n {
                r[(a, b)] += val * basis.row(a)[j];
            }
        }
    }
    r
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A fixed–free chain of `n` masses (lumped `m`, springs `k`), Rayleigh
    /// damped, and an independent dense Newmark step of it (nalgebra LU).
    fn chain(n: usize) -> (SparseSystem, DMatrix<f64>, DMatrix<f64>) {
        let (k0, m0) = (4.0e6, 1.5e3);
        let mut k = DMatrix::zeros(n, n);
        let mut m = DMatrix::zeros(n, n);
        for i in 0..n {
            k[(i, i)] = if i + 1 < n { 2.0 * k0 } else { k0 };
            if i + 1 < n {
                k[(i, i + 1)] = -k0;
                k[(i + 1, i)] = -k0;
            }
            m[(i, i)] = m0 * (1.0 + 0.1 * i as f64);
        }
        (SparseSystem::from_dense(&k, &m), k, m)
    }

    struct Dense {
        k: DMatrix<f64>,
        m: DMatrix<f64>,
        c: DMatrix<f64>,
        x: nalgebra::DVector<f64>,
        v: nalgebra::DVector<f64>,
        a: nalgebra::DVector<f64>,
    }

    impl Dense {
        fn step(&mut self, dt: f64, f: &nalgebra::DVector<f64>) {
            // Average acceleration, written out: β = 1/4, γ = 1/2.
            let (a0, a1) = (4.0 / (dt * dt), 2.0 / dt);
            let keff = &self.k + &self.m * a0 + &self.c * a1;
            let hm = &self.x * a0 + &self.v * (4.0 / dt) + &self.a;
            let hc = &self.x * a1 + &self.v;
            let rhs = f + &self.m * hm + &self.c * hc;
            let x = keff.lu().solve(&rhs).expect("K_eff regular");
            let a = (&x - &self.x) * a0 - &self.v * (4.0 / dt) - &self.a;
            self.v = &self.v + (&self.a + &a) * (dt / 2.0);
            (self.x, self.a) = (x, a);
        }
    }

    fn load(it: &mut Integrator, f: &[(usize, f64)]) {
        it.loads().clear();
        for &(d, v) in f {
            it.loads().add(d, v);
        }
    }

    /// The correction's rate is the backward difference of `R F` between
    /// the state and the one it was stepped from, whatever the iterations:
    /// repeated iterations from one checkpoint (each with new loads) and
    /// accepted steps, read against `R` applied to the loads by hand.
    #[test]
    fn the_correction_rate_follows_the_loads_of_the_state_stepped_from() {
        let n = 12;
        let (system, k, m) = chain(n);
        let modes = crate::modal::Modes::solve(&k, &m, 3).unwrap();
        let basis = Arc::new(Basis::from_matrix(&modes.shapes));
        let sym = system.symbolic().unwrap();
        let mut kf = Factor::of_combination(&system, &sym, 1.0, 0.0, "K").unwrap();
        let r = dense_flexibility(&mut kf, &basis, &modes.omega);
        let mut it = Integrator::modal(
            modes.omega.clone(),
            vec![0.02; 3],
            basis.clone(),
            Some(Flex::Dense(r.clone())),
            false,
        );
        let rf =
            |f: &[(usize, f64)], d: usize| -> f64 { f.iter().map(|&(b, v)| r[(d, b)] * v).sum() };
        let dt = Ticks::from_seconds(0.01).unwrap();
        it.reset(Ticks::ZERO);
        let mut before = vec![(4usize, 1.0e5)];
        load(&mut it, &before);
        it.begin().unwrap();
        for step in 0..4 {
            it.save();
            let mut accepted = Vec::new();
            for iteration in 0..3 {
                if iteration > 0 {
                    it.restore().unwrap();
                }
                let x = 3.0 + step as f64 + 0.25 * iteration as f64;
                let now = vec![
                    (x as usize, 2.0e5 * (1.0 + iteration as f64)),
                    (9, -5.0e4 * step as f64),
                ];
                load(&mut it, &now);
                it.step(dt).unwrap();
                for d in 0..n {
                    let row = basis.row(d);
                    let modal: f64 = (0..row.len()).map(|j| row[j] * it.state.xd[j]).sum();
                    let want = modal + (rf(&now, d) - rf(&before, d)) / dt.as_seconds();
                    let got = it.at(d).1;
                    assert!(
                        (got - want).abs() <= 1e-9 * want.abs().max(1e-6),
                        "step {step} iteration {iteration} DOF {d}: {got} vs {want}"
                    );
                }
                accepted = now;
            }
            before = accepted;
        }
    }

    /// The direct step agrees with an independent dense Newmark step whether
    /// it is taken superposed (a load on 2 of 60 DOFs) or plain (every DOF
    /// loaded), over repeated coupling iterations from a checkpoint.
    #[test]
    fn direct_steps_superposed_and_plain_match_a_dense_newmark() {
        let n = 60;
        let (system, k, m) = chain(n);
        let (alpha, beta) = (0.3, 2.0e-4);
        let system = Arc::new(system);
        let sym = system.symbolic().unwrap();
        let sup = Superposition::default();
        assert!(
            sup.pays(&system, &sym, beta, 2),
            "2 loaded DOFs: superposed"
        );
        assert!(!sup.pays(&system, &sym, beta, n), "all loaded: plain");
        let c = &m * alpha + &k * beta;
        let dt = Ticks::from_seconds(0.002).unwrap();
        // Fixed functionals (monitors, reactions): one over three DOFs, one
        // over every DOF; on the superposed path they are read from their
        // projections, not from the DOFs' displacements.
        let functionals: [Functional; 2] = [
            vec![(16, 0.3), (17, 0.5), (30, -0.2)],
            (0..n).map(|d| (d, (d as f64 * 0.3).sin())).collect(),
        ];
        for pattern in [vec![17usize, 18], (0..n).collect()] {
            let mut it = Integrator::direct(system.clone(), alpha, beta).unwrap();
            let ids = functionals.clone().map(|f| it.register(f));
            it.reset(Ticks::ZERO);
            it.begin().unwrap();
            let mut dense = Dense {
                k: k.clone(),
                m: m.clone(),
                c: c.clone(),
                x: nalgebra::DVector::zeros(n),
                v: nalgebra::DVector::zeros(n),
                a: nalgebra::DVector::zeros(n),
            };
            for step in 0..40 {
                // Three iterations with different loads; the last is accepted.
                it.save();
                let mut f = Vec::new();
                for iteration in 0..3 {
                    if iteration > 0 {
                        it.restore().unwrap();
                    }
                    let s = f64::from(step) * 0.05 + f64::from(iteration) * 0.3;
                    f = pattern
                        .iter()
                        .map(|&d| (d, -1.0e5 * (1.0 + s.sin()) * (1.0 + d as f64 / 40.0)))
                        .collect();
                    load(&mut it, &f);
                    it.step(dt).unwrap();
                }
                let mut fd = nalgebra::DVector::zeros(n);
                for &(d, v) in &f {
                    fd[d] = v;
                }
                dense.step(dt.as_seconds(), &fd);
                let scale = dense.x.amax();
                for d in 0..n {
                    let (u, v, a) = it.at(d);
                    assert!((u - dense.x[d]).abs() <= 1e-9 * scale, "u[{d}] step {step}");
                    assert!((v - dense.v[d]).abs() <= 1e-9 * dense.v.amax().max(1e-30));
                    assert!((a - dense.a[d]).abs() <= 1e-9 * dense.a.amax().max(1e-30));
                }
                for (id, c) in ids.iter().zip(&functionals) {
                    let (u, v, a) = it.fixed(*id);
                    let exact = |x: &nalgebra::DVector<f64>| apply(c, x.as_slice());
                    let width: f64 = c.iter().map(|&(_, w)| w.abs()).sum();
                    assert!(
                        (u - exact(&dense.x)).abs() <= 1e-9 * width * scale,
                        "step {step}"
                    );
                    assert!((v - exact(&dense.v)).abs() <= 1e-9 * width * dense.v.amax());
                    assert!((a - exact(&dense.a)).abs() <= 1e-9 * width * dense.a.amax());
                }
            }
        }
    }

    /// What the superposed step caches never changes its result: a step
    /// repeated from a restored checkpoint (free part and columns cached) is
    /// bit-identical to the same step taken by a fresh integrator.
    #[test]
    fn a_repeated_direct_step_is_bit_identical_to_a_fresh_one() {
        let (system, _, _) = chain(50);
        let system = Arc::new(system);
        let f1 = [(10usize, -2.0e5), (11, -1.0e5)];
        let f2 = [(11usize, -1.7e5), (12, -0.4e5)];
        let dt = Ticks::from_seconds(0.001).unwrap();
        let run = |first: &[(usize, f64)], warm: bool| {
            let mut it = Integrator::direct(system.clone(), 0.2, 1.0e-4).unwrap();
            it.reset(Ticks::ZERO);
            it.begin().unwrap();
            load(&mut it, first);
            it.step(dt).unwrap();
            it.save();
            if warm {
                load(&mut it, &f1);
                it.step(dt).unwrap();
                it.restore().unwrap();
            }
            load(&mut it, &f2);
            it.step(dt).unwrap();
            (0..50).map(|d| it.at(d)).collect::<Vec<_>>()
        };
        let bits = |v: Vec<(f64, f64, f64)>| {
            v.into_iter()
                .map(|(u, v, a)| (u.to_bits(), v.to_bits(), a.to_bits()))
                .collect::<Vec<_>>()
        };
        assert_eq!(bits(run(&f1, true)), bits(run(&f1, false)));
        // Read where it is needed (the step left pending) or written out
        // into the state (by a save): the same bits.
        let mut it = Integrator::direct(system.clone(), 0.2, 1.0e-4).unwrap();
        it.reset(Ticks::ZERO);
        it.begin().unwrap();
        for f in [&f1, &f2, &f1] {
            load(&mut it, f);
            it.step(dt).unwrap();
        }
        assert!(it.pending.nm.is_some(), "a superposed step is left pending");
        let lazy: Vec<_> = (0..50).map(|d| it.at(d)).collect();
        it.save();
        assert!(it.pending.nm.is_none());
        let settled: Vec<_> = (0..50)
            .map(|d| (it.state.x[d], it.state.xd[d], it.state.xdd[d]))
            .collect();
        assert_eq!(bits(lazy), bits(settled));
        // A different state before the step is not mistaken for the saved one.
        assert_ne!(bits(run(&f1, false)), bits(run(&f2, false)));
    }
}
