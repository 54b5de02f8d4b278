//! The bridge as a co-simulation slave ([`interfaces::BridgeSlave`]).

use interfaces::newmark::Newmark;
use interfaces::{
    BridgeConfig, BridgeDescription, BuildFailure, Checkpoint, CoSimSlave, ContactLoads,
    DeckResponse, InterfaceData, Lifecycle, SlaveError, SlaveState, StepOutcome, Ticks,
    MAX_MONITORS,
};
use nalgebra::{Cholesky, DMatrix, DVector, Dyn};

use crate::beam::BeamModel;
use crate::modal::{ModalError, Modes};
use crate::params::{BridgeKind, BridgeSolver};
use crate::setup::BridgeSetup;

/// Failure to build a bridge model from its parameters.
#[derive(thiserror::Error, Debug)]
pub enum BuildError {
    /// A parameter is out of range.
    #[error("invalid bridge parameters: {}", .0.iter().map(ToString::to_string).collect::<Vec<_>>().join("; "))]
    Invalid(Vec<interfaces::ParamError>),
    /// Too many monitor points.
    #[error("{0} monitor points requested; at most {MAX_MONITORS}")]
    TooManyMonitors(usize),
    /// The eigen solve failed.
    #[error("modal analysis failed: {0}")]
    Modal(#[from] ModalError),
    /// K is singular (a mechanism).
    #[error("stiffness matrix is singular (check supports)")]
    Singular,
    /// The model could not be built or read (3-D grillage, imported modes).
    #[error("{0}")]
    Model(String),
}

impl From<BuildError> for BuildFailure {
    fn from(e: BuildError) -> Self {
        match e {
            BuildError::Invalid(errors) => BuildFailure {
                message: "invalid bridge parameters".into(),
                errors,
            },
            other => BuildFailure {
                message: other.to_string(),
                errors: Vec::new(),
            },
        }
    }
}

/// The equations a [`BeamBridge`] integrates (see [`BeamBridge::formulation`]).
#[derive(Debug, Clone, Copy)]
pub enum Formulation<'a> {
    /// `q̈ⱼ + 2ζωⱼ q̇ⱼ + ωⱼ² qⱼ = φⱼᵀ F` for the first `count` modes; physical
    /// displacement `u = Φ q + R F` with `R` the residual flexibility (if any),
    /// whose rate is the backward difference of `R F`.
    Modal {
        /// The modes.
        modes: &'a Modes,
        /// Modes kept.
        count: usize,
        /// ζ of every mode.
        damping_ratio: f64,
        /// `K⁻¹ − Φ Ω⁻² Φᵀ`, if the static correction is on.
        residual_flexibility: Option<&'a DMatrix<f64>>,
    },
    /// `M ü + C u̇ + K u = F` over the free DOFs with this Rayleigh `C`.
    Direct {
        /// Damping matrix.
        damping: &'a DMatrix<f64>,
    },
    /// Quasi-static `K u = F`.
    Static,
}

/// Dynamic state: modal coordinates (modal solver) or free DOFs (direct/static).
#[derive(Clone, Debug, PartialEq)]
struct State {
    tick: Ticks,
    x: DVector<f64>,
    xd: DVector<f64>,
    xdd: DVector<f64>,
    /// Modal solver with static correction: `R F` of this step (free DOFs) and
    /// its rate, by backward difference (zero-length otherwise).
    corr: DVector<f64>,
    corr_rate: DVector<f64>,
}

#[derive(Debug)]
enum Solver {
    Modal {
        zeta: f64,
        count: usize,
        /// Residual flexibility `K⁻¹ − Φ Ω⁻² Φᵀ` of the truncated modes, if corrected.
        residual_flexibility: Option<DMatrix<f64>>,
    },
    Direct {
        c: DMatrix<f64>,
        m_chol: Cholesky<f64, Dyn>,
        factor: Option<(Ticks, Cholesky<f64, Dyn>)>,
    },
    Static {
        k_chol: Cholesky<f64, Dyn>,
    },
}

/// A Euler–Bernoulli beam bridge, integrated by modal superposition, direct
/// Newmark, or quasi-statically.
#[derive(Debug)]
pub struct BeamBridge {
    info: BridgeDescription,
    lifecycle: Lifecycle,
    beam: BeamModel,
    modes: Modes,
    solver: Solver,
    monitors_m: Vec<f64>,
    loads: ContactLoads,
    state: State,
    checkpoint: Checkpoint<State>,
    /// Physical displacement/velocity over free DOFs at the current state.
    u: DVector<f64>,
    v: DVector<f64>,
    rhs: DVector<f64>,
}

impl BeamBridge {
    /// Instantiates the bridge (FMI `instantiate`).
    pub fn new(config: &BridgeConfig) -> Result<Self, BuildError> {
        Self::with_setup(&BridgeSetup::parse(config)?, config)
    }

    fn check(setup: &BridgeSetup, config: &BridgeConfig) -> Result<(), BuildError> {
        if setup.params.model != BridgeKind::Beam {
            return Err(BuildError::Model(format!(
                "BeamBridge builds `model = \"beam\"` only (got {:?}); use bridge_proc::Bridge",
                setup.params.model
            )));
        }
        if config.monitors_m.len() > MAX_MONITORS {
            return Err(BuildError::TooManyMonitors(config.monitors_m.len()));
        }
        Ok(())
    }

    fn description(
        beam: &BeamModel,
        setup: &BridgeSetup,
        config: &BridgeConfig,
        frequencies_hz: Vec<f64>,
    ) -> BridgeDescription {
        BridgeDescription {
            model: "euler-bernoulli-beam".into(),
            length_m: beam.length(),
            supports_m: beam.supports_x.clone(),
            dofs: beam.n_free,
            mode_types: vec!["vertical bending".into(); frequencies_hz.len()],
            frequencies_hz,
            monitors_m: config.monitors_m.clone(),
            monitor_lines: Vec::new(),
            line_offsets_m: Vec::new(),
            radius_m: None,
            deck_width_m: None,
            path_length_m: beam.length(),
            tables: setup.tables.clone(),
        }
    }

    /// The description of the beam of `setup`, without the eigen-solve.
    pub fn describe(
        setup: &BridgeSetup,
        config: &BridgeConfig,
    ) -> Result<BridgeDescription, BuildError> {
        Self::check(setup, config)?;
        let beam = BeamModel::new(&setup.params);
        Ok(Self::description(&beam, setup, config, Vec::new()))
    }

    /// Instantiates the beam of `setup` with the monitors of `config`.
    pub fn with_setup(setup: &BridgeSetup, config: &BridgeConfig) -> Result<Self, BuildError> {
        Self::check(setup, config)?;
        let p = &setup.params;
        let beam = BeamModel::new(p);
        let n = beam.n_free;
        let n_modes = match p.solver {
            BridgeSolver::Modal => p.modes.min(n),
            _ => 10.min(n).max(2.min(n)),
        };
        let modes = Modes::solve(&beam.k, &beam.m, n_modes)?;
        let solver = match p.solver {
            BridgeSolver::Modal => {
                let residual_flexibility = if p.static_correction && n_modes < n {
                    let k_inv = beam
                        .k
                        .clone()
                        .cholesky()
                        .ok_or(BuildError::Singular)?
                        .inverse();
                    let mut r = k_inv;
                    for (j, w) in modes.omega.iter().enumerate() {
                        let phi = modes.shapes.column(j);
                        r.ger(-1.0 / (w * w), &phi, &phi, 1.0);
                    }
                    Some(r)
                } else {
                    None
                };
                Solver::Modal {
                    zeta: p.damping_ratio,
                    count: n_modes,
                    residual_flexibility,
                }
            }
            BridgeSolver::Direct => {
                // Rayleigh damping C = α M + β K with ζ on modes 1 and 2.
                let (w1, w2) = (modes.omega[0], modes.omega[1.min(modes.omega.len() - 1)]);
                let zeta = p.damping_ratio;
                let (alpha, beta) = if w1 == w2 {
                    (zeta * w1, zeta / w1)
                } else {
                    (2.0 * zeta * w1 * w2 / (w1 + w2), 2.0 * zeta / (w1 + w2))
                };
                let c = &beam.m * alpha + &beam.k * beta;
                let m_chol = beam
                    .m
                    .clone()
                    .cholesky()
                    .ok_or(BuildError::Modal(ModalError::MassNotPositiveDefinite))?;
                Solver::Direct {
                    c,
                    m_chol,
                    factor: None,
                }
            }
            BridgeSolver::Static => Solver::Static {
                k_chol: beam.k.clone().cholesky().ok_or(BuildError::Singular)?,
            },
        };
        let dim = match solver {
            Solver::Modal { count, .. } => count,
            _ => n,
        };
        let info = Self::description(&beam, setup, config, modes.frequencies_hz());
        let zero = DVector::zeros(dim);
        let n_corr = match &solver {
            Solver::Modal {
                residual_flexibility: Some(_),
                ..
            } => n,
            _ => 0,
        };
        Ok(Self {
            info,
            lifecycle: Lifecycle::default(),
            solver,
            monitors_m: config.monitors_m.clone(),
            loads: ContactLoads::default(),
            state: State {
                tick: Ticks::ZERO,
                x: zero.clone(),
                xd: zero.clone(),
                xdd: zero,
                corr: DVector::zeros(n_corr),
                corr_rate: DVector::zeros(n_corr),
            },
            checkpoint: Checkpoint::default(),
            u: DVector::zeros(n),
            v: DVector::zeros(n),
            rhs: DVector::zeros(n),
            beam,
            modes,
        })
    }

    /// The FE model.
    #[must_use]
    pub fn beam(&self) -> &BeamModel {
        &self.beam
    }

    /// The computed modes.
    #[must_use]
    pub fn modes(&self) -> &Modes {
        &self.modes
    }

    /// The beam's modes as a one-line modal deck (what `vbi modes --export`
    /// writes): `w` up = −w_beam, `θn = dw_beam/dx`, no twist.
    #[must_use]
    pub fn modal_deck(&self) -> crate::imported::ModalDeck {
        let b = &self.beam;
        let nn = b.nodes_x.len();
        let zeta = match &self.solver {
            Solver::Modal { zeta, .. } => *zeta,
            _ => 0.0,
        };
        let at = |col: &nalgebra::DVectorView<'_, f64>, g: usize| match b.free_index[g] {
            crate::beam::FIXED => 0.0,
            f => col[f],
        };
        let shapes = (0..self.modes.omega.len())
            .map(|j| {
                let col = self.modes.shapes.column(j);
                let col = col.as_view();
                let mut q = vec![0.0; 3 * nn];
                for n in 0..nn {
                    q[3 * n + crate::deck::W] = -at(&col, 2 * n);
                    q[3 * n + crate::deck::ROT_N] = at(&col, 2 * n + 1);
                }
                q
            })
            .collect();
        crate::imported::ModalDeck {
            grid: crate::deck::DeckGrid {
                stations_m: b.nodes_x.clone(),
                offsets_m: vec![0.0],
                radius_m: None,
            },
            supports_m: b.supports_x.clone(),
            frequencies_hz: self.modes.frequencies_hz(),
            damping: vec![Some(zeta); self.modes.omega.len()],
            shapes,
            source: format!("vbi euler-bernoulli-beam ({} DOFs)", b.n_free),
        }
    }

    /// How the bridge is integrated, with the matrices a monolithic solver
    /// needs to reproduce it exactly.
    #[must_use]
    pub fn formulation(&self) -> Formulation<'_> {
        match &self.solver {
            Solver::Modal {
                zeta,
                count,
                residual_flexibility,
            } => Formulation::Modal {
                modes: &self.modes,
                count: *count,
                damping_ratio: *zeta,
                residual_flexibility: residual_flexibility.as_ref(),
            },
            Solver::Direct { c, .. } => Formulation::Direct { damping: c },
            Solver::Static { .. } => Formulation::Static,
        }
    }

    /// Consistent nodal load vector of the current inputs, into `self.rhs`.
    fn assemble_loads(&mut self) {
        self.rhs.fill(0.0);
        for (p, &f) in self.loads.points().iter().zip(self.loads.forces()) {
            self.beam.add_point_load(&mut self.rhs, p.x_m, f);
        }
    }

    /// Recomputes the physical fields `u`, `v` from the state.
    fn update_physical(&mut self) {
        match self.solver {
            Solver::Modal { .. } => {
                self.u.gemv(1.0, &self.modes.shapes, &self.state.x, 0.0);
                self.v.gemv(1.0, &self.modes.shapes, &self.state.xd, 0.0);
                if !self.state.corr.is_empty() {
                    self.u += &self.state.corr;
                    self.v += &self.state.corr_rate;
                }
            }
            _ => {
                self.u.copy_from(&self.state.x);
                self.v.copy_from(&self.state.xd);
            }
        }
    }
}

impl CoSimSlave for BeamBridge {
    type Input = ContactLoads;
    type Output = DeckResponse;
    type Info = BridgeDescription;

    fn info(&self) -> &BridgeDescription {
        &self.info
    }

    fn state(&self) -> SlaveState {
        self.lifecycle.state()
    }

    fn enter_initialization_mode(&mut self, start: Ticks) -> Result<StepOutcome, SlaveError> {
        self.lifecycle.enter_initialization()?;
        // The bridge starts at rest and unloaded.
        self.state.tick = start;
        self.state.x.fill(0.0);
        self.state.xd.fill(0.0);
        self.state.xdd.fill(0.0);
        self.state.corr.fill(0.0);
        self.state.corr_rate.fill(0.0);
        self.update_physical();
        Ok(StepOutcome::Ok)
    }

    fn exit_initialization_mode(&mut self) -> Result<StepOutcome, SlaveError> {
        self.lifecycle.exit_initialization()?;
        // Consistent initial acceleration M ẍ₀ = F₀ (at rest: no K, C terms).
        self.assemble_loads();
        match &self.solver {
            Solver::Modal {
                residual_flexibility,
                ..
            } => {
                self.state.xdd = self.modes.shapes.tr_mul(&self.rhs);
                // The truncated modes respond quasi-statically from the start.
                if let Some(r) = residual_flexibility {
                    self.state.corr = r * &self.rhs;
                }
            }
            Solver::Direct { m_chol, .. } => self.state.xdd = m_chol.solve(&self.rhs),
            Solver::Static { k_chol } => self.state.x = k_chol.solve(&self.rhs),
        }
        self.update_physical();
        Ok(StepOutcome::Ok)
    }

    fn set_inputs(&mut self, input: &ContactLoads) -> Result<(), SlaveError> {
        self.lifecycle.require_io("set_inputs")?;
        self.loads.copy_valid_from(input);
        Ok(())
    }

    fn get_outputs(&mut self, out: &mut DeckResponse) -> Result<(), SlaveError> {
        self.lifecycle.require_io("get_outputs")?;
        out.tick = self.state.tick.0;
        out.count = self.loads.count;
        let (u, v) = (self.u.as_slice(), self.v.as_slice());
        for (i, p) in self.loads.points().iter().enumerate() {
            match self.beam.locate(p.x_m) {
                Some(loc) => {
                    let fu = loc.field(u);
                    out.deflection_m[i] = fu.value;
                    out.deflection_rate_mps[i] = loc.field(v).value + p.vx_mps * fu.slope;
                }
                None => {
                    out.deflection_m[i] = 0.0;
                    out.deflection_rate_mps[i] = 0.0;
                }
            }
        }
        out.monitor_count = self.monitors_m.len() as u32;
        for (j, &x) in self.monitors_m.iter().enumerate() {
            out.monitor_deflection_m[j] = self.beam.locate(x).map_or(0.0, |l| l.field(u).value);
            out.monitor_moment_nm[j] = self.beam.moment_at(u, x);
            out.monitor_torque_nm[j] = 0.0;
        }
        let r = self.beam.reactions(u);
        let nr = r.len().min(MAX_MONITORS);
        out.reaction_count = nr as u32;
        out.reaction_n[..nr].copy_from_slice(&r[..nr]);
        Ok(())
    }

    fn do_step(&mut self, current: Ticks, step: Ticks) -> Result<StepOutcome, SlaveError> {
        self.lifecycle.begin_step(current, self.state.tick, step)?;
        let nm = Newmark::average_acceleration(step.as_seconds());
        self.assemble_loads();
        match &mut self.solver {
            Solver::Modal {
                zeta,
                count,
                residual_flexibility,
            } => {
                let f = self.modes.shapes.tr_mul(&self.rhs);
                let s = &mut self.state;
                if let Some(r) = residual_flexibility {
                    let corr = &*r * &self.rhs;
                    s.corr_rate = (&corr - &s.corr) / nm.dt;
                    s.corr = corr;
                }
                for j in 0..*count {
                    let w = self.modes.omega[j];
                    let (q, qd, qdd) =
                        nm.step_scalar(2.0 * *zeta * w, w * w, s.x[j], s.xd[j], s.xdd[j], f[j]);
                    s.x[j] = q;
                    s.xd[j] = qd;
                    s.xdd[j] = qdd;
                }
            }
            Solver::Direct { c, factor, .. } => {
                if factor.as_ref().map(|(t, _)| *t) != Some(step) {
                    let k_eff = &self.beam.k + &self.beam.m * nm.a0 + &*c * nm.a1;
                    let chol = k_eff.cholesky().ok_or_else(|| {
                        SlaveError::Fatal("effective stiffness not positive definite".into())
                    })?;
                    *factor = Some((step, chol));
                }
                let s = &mut self.state;
                let n = s.x.len();
                let mut hm = DVector::zeros(n);
                let mut hc = DVector::zeros(n);
                for i in 0..n {
                    (hm[i], hc[i]) = nm.history(s.x[i], s.xd[i], s.xdd[i]);
                }
                let mut rhs = self.rhs.clone();
                rhs.gemv(1.0, &self.beam.m, &hm, 1.0);
                rhs.gemv(1.0, c, &hc, 1.0);
                let x_new = factor.as_ref().expect("factor built above").1.solve(&rhs);
                for i in 0..n {
                    let (vn, an) = nm.update(s.x[i], s.xd[i], s.xdd[i], x_new[i]);
                    s.xd[i] = vn;
                    s.xdd[i] = an;
                }
                s.x = x_new;
            }
            Solver::Static { k_chol } => {
                self.state.x = k_chol.solve(&self.rhs);
                self.state.xd.fill(0.0);
            }
        }
        self.state.tick = current.plus(step);
        self.update_physical();
        Ok(StepOutcome::Ok)
    }

    fn save_state(&mut self) -> Result<(), SlaveError> {
        self.lifecycle.require_step_mode("save_state")?;
        self.checkpoint.save(&self.state);
        Ok(())
    }

    fn restore_state(&mut self) -> Result<(), SlaveError> {
        self.lifecycle.require_step_mode("restore_state")?;
        self.checkpoint.restore(&mut self.state)?;
        self.update_physical();
        Ok(())
    }

    fn terminate(&mut self) -> Result<(), SlaveError> {
        self.lifecycle.terminate()
    }
}
