//! 3-D deck bridges as a co-simulation slave: a vbi-built grillage
//! ([`FrameModel`]) integrated by modal superposition (default), direct
//! Newmark with a sparse Cholesky factorisation (the reference), or
//! quasi-statically; or an imported [`ModalDeck`].
//!
//! Wheel positions come in lane coordinates: `x` along the vehicle's lane
//! (offset `lane_offset_m`), `y` the wheel's lateral offset. On a curved deck
//! the lane has radius `R − y_lane`, so the reference-line station is
//! `s = x R / (R − y_lane)` and the station rate `ṡ = ẋ R / (R − y_lane)`;
//! the total derivative of the deflection along the path is `∂w/∂t + ṡ ∂w/∂s`.

use interfaces::{
    BridgeConfig, BridgeDescription, CoSimSlave, ContactLoads, DeckResponse, InterfaceData,
    Lifecycle, SlaveError, SlaveState, StepOutcome, Ticks, MAX_MONITORS,
};
use nalgebra::DMatrix;

use crate::deck::DeckGrid;
use crate::grillage::{FrameModel, ModeMix};
use crate::imported::ModalDeck;
use crate::modal::Modes;
use crate::params::{BridgeKind, BridgeSolver};
use crate::points::Probe;
use crate::setup::BridgeSetup;
use crate::slave::BuildError;
use crate::solver::{rayleigh, Integrator};

/// Monitors (station, line), output points and the description of a deck model.
type Geometry = (Vec<(f64, usize)>, Vec<Probe>, BridgeDescription);

/// A 3-D deck bridge slave (grillage or imported modes).
#[derive(Debug)]
pub struct DeckBridge {
    info: BridgeDescription,
    lifecycle: Lifecycle,
    grid: DeckGrid,
    /// Mode shapes on the deck grid (modal integrator; empty otherwise).
    deck_shapes: Vec<Vec<f64>>,
    model: Option<FrameModel>,
    integrator: Integrator,
    monitors: Vec<(f64, usize)>,
    lane_factor: f64,
    loads: ContactLoads,
    /// Deck nodal quantities (displacement, velocity, acceleration if a
    /// point needs it), up positive.
    d: Vec<f64>,
    dv: Vec<f64>,
    da: Vec<f64>,
    /// The named output points.
    probes: Vec<Probe>,
    /// Free-DOF load vector (FE) / nodal deck loads (imported).
    rhs: Vec<f64>,
    deck_rhs: Vec<f64>,
    /// Modal forces (modal integrator), reused every step.
    modal_f: Vec<f64>,
}

impl DeckBridge {
    /// Instantiates the bridge.
    pub fn new(config: &BridgeConfig) -> Result<Self, BuildError> {
        Self::with_setup(&BridgeSetup::parse(config)?, config)
    }

    /// Builds the grillage or reads the modal model of `setup`.
    fn load(setup: &BridgeSetup) -> Result<(Option<FrameModel>, Option<ModalDeck>), BuildError> {
        let p = &setup.params;
        Ok(match p.model {
            BridgeKind::Grillage => (
                Some(FrameModel::grillage(p).map_err(|e| BuildError::Model(e.to_string()))?),
                None,
            ),
            BridgeKind::ImportedModes => {
                let file = p.modal_file.as_deref().unwrap_or_default();
                let deck = ModalDeck::read(std::path::Path::new(file)).map_err(|e| {
                    BuildError::Invalid(vec![interfaces::ParamError {
                        key: "bridge.modal_file".into(),
                        value: format!("{file:?}"),
                        allowed: e.to_string(),
                    }])
                })?;
                (None, Some(deck))
            }
            BridgeKind::Beam => {
                return Err(BuildError::Model(
                    "the beam is built by BeamBridge, not DeckBridge".into(),
                ))
            }
        })
    }

    /// Monitors (station × line), supports and the description without
    /// frequencies, of a loaded model.
    fn geometry(
        setup: &BridgeSetup,
        config: &BridgeConfig,
        model: Option<&FrameModel>,
        modal_deck: Option<&ModalDeck>,
    ) -> Result<Geometry, BuildError> {
        let grid = model.map_or_else(|| &modal_deck.expect("one of them").grid, |m| &m.grid);
        let (probes, points) = crate::points::deck(
            &config.points,
            grid,
            setup.params.grillage.as_ref().map(|g| g.deck_width_m),
            model.is_some(),
        )
        .map_err(BuildError::Invalid)?;
        let girders = grid.offsets_m.len();
        let monitors: Vec<(f64, usize)> = config
            .monitors_m
            .iter()
            .flat_map(|&s| (0..girders).map(move |g| (s, g)))
            .collect();
        if monitors.len() > MAX_MONITORS {
            return Err(BuildError::TooManyMonitors(monitors.len()));
        }
        let supports_m = model.map_or_else(
            || modal_deck.expect("imported").supports_m.clone(),
            |m| m.supports_m.clone(),
        );
        if supports_m.len() > MAX_MONITORS {
            return Err(BuildError::Model(format!(
                "{} support lines; at most {MAX_MONITORS} reactions are reported",
                supports_m.len()
            )));
        }
        let p = &setup.params;
        let length_m = grid.length_m();
        let info = BridgeDescription {
            points,
            model: match p.model {
                BridgeKind::Grillage => "grillage-3d".into(),
                _ => "imported-modes".into(),
            },
            length_m,
            supports_m,
            dofs: match (model, modal_deck) {
                (Some(m), _) => m.n_free,
                (None, Some(d)) => p.modes.min(d.shapes.len()),
                _ => 0,
            },
            frequencies_hz: Vec::new(),
            monitors_m: monitors.iter().map(|m| m.0).collect(),
            monitor_lines: monitors.iter().map(|m| m.1).collect(),
            line_offsets_m: grid.offsets_m.clone(),
            mode_types: Vec::new(),
            radius_m: grid.radius_m,
            deck_width_m: p.grillage.as_ref().map(|g| g.deck_width_m),
            path_length_m: grid
                .radius_m
                .map_or(length_m, |r| length_m * (r - config.lane_offset_m) / r),
            tables: setup.tables.clone(),
        };
        Ok((monitors, probes, info))
    }

    /// The description of the bridge of `setup`, without the eigen-solve.
    pub fn describe(
        setup: &BridgeSetup,
        config: &BridgeConfig,
    ) -> Result<BridgeDescription, BuildError> {
        let (model, modal_deck) = Self::load(setup)?;
        Ok(Self::geometry(setup, config, model.as_ref(), modal_deck.as_ref())?.2)
    }

    /// Instantiates the bridge of `setup` with the monitors and lane of `config`.
    pub fn with_setup(setup: &BridgeSetup, config: &BridgeConfig) -> Result<Self, BuildError> {
        let p = &setup.params;
        let (model, modal_deck) = Self::load(setup)?;
        let (monitors, probes, mut info) =
            Self::geometry(setup, config, model.as_ref(), modal_deck.as_ref())?;
        let accelerations = probes.iter().any(Probe::needs_acceleration);
        let grid = model.as_ref().map_or_else(
            || modal_deck.as_ref().expect("one of them").grid.clone(),
            |m| m.grid.clone(),
        );
        // Modes.
        let (omega, zeta, deck_shapes, mode_types, fe_modes, dofs) = match (&model, &modal_deck) {
            (Some(m), _) => {
                // The quasi-static slave (the static reference of every run)
                // needs no modes: skip the dense eigen-solve.
                let count = match p.solver {
                    BridgeSolver::Modal => p.modes.min(m.n_free),
                    BridgeSolver::Direct => 10.min(m.n_free),
                    BridgeSolver::Static => 0,
                };
                let modes = if count == 0 {
                    Modes {
                        omega: Vec::new(),
                        shapes: DMatrix::zeros(m.n_free, 0),
                    }
                } else {
                    Modes::solve(&m.k, &m.m, count)?
                };
                let shapes: Vec<Vec<f64>> = (0..count)
                    .map(|j| {
                        let col = modes.shapes.column(j);
                        (0..3 * grid.nodes())
                            .map(|q| match m.deck_dof(q) {
                                crate::grillage::FIXED => 0.0,
                                f => col[f],
                            })
                            .collect()
                    })
                    .collect();
                let types = (0..count)
                    .map(|j| {
                        ModeMix::of(m, modes.shapes.column(j).as_slice())
                            .label()
                            .to_owned()
                    })
                    .collect();
                (
                    modes.omega.clone(),
                    vec![p.damping_ratio; count],
                    shapes,
                    types,
                    Some(modes),
                    m.n_free,
                )
            }
            (None, Some(d)) => {
                let count = p.modes.min(d.shapes.len());
                let omega: Vec<f64> = d.frequencies_hz[..count]
                    .iter()
                    .map(|f| 2.0 * std::f64::consts::PI * f)
                    .collect();
                let zeta = d.damping[..count]
                    .iter()
                    .map(|z| z.unwrap_or(p.damping_ratio))
                    .collect();
                let types = d.shapes[..count]
                    .iter()
                    .map(|s| deck_mode_label(&d.grid, s))
                    .collect();
                (omega, zeta, d.shapes[..count].to_vec(), types, None, count)
            }
            _ => unreachable!("a model or a modal deck"),
        };
        let integrator = match (p.solver, &model) {
            (BridgeSolver::Modal, m) => {
                let system = m
                    .as_ref()
                    .filter(|_| p.static_correction)
                    .map(FrameModel::system);
                let fe = match (m, fe_modes) {
                    (Some(_), Some(modes)) => Some((modes.shapes, system.as_ref())),
                    _ => None,
                };
                // Only an imported model stays modal when quasi-static (FE
                // models get the static solver from the setup).
                Integrator::modal(omega.clone(), zeta.clone(), fe, setup.quasi_static)
                    .map_err(BuildError::Model)?
            }
            (BridgeSolver::Direct, Some(m)) => {
                let (alpha, beta) =
                    rayleigh(omega[0], omega[1.min(omega.len() - 1)], p.damping_ratio);
                Integrator::direct(m.system(), alpha, beta)
            }
            (BridgeSolver::Static, Some(m)) => {
                Integrator::quasi_static(&m.system()).map_err(BuildError::Model)?
            }
            (_, None) => {
                return Err(BuildError::Model(
                    "an imported modal model can only be integrated by `modal`".into(),
                ))
            }
        }
        .with_accelerations(accelerations && model.is_some());
        let lane_factor = grid
            .radius_m
            .map_or(1.0, |r| r / (r - config.lane_offset_m));
        let n_free = model.as_ref().map_or(0, |m| m.n_free);
        info.dofs = dofs;
        info.frequencies_hz = omega
            .iter()
            .map(|w| w / (2.0 * std::f64::consts::PI))
            .collect();
        info.mode_types = mode_types;
        let modal = integrator.is_modal();
        let nq = 3 * grid.nodes();
        Ok(Self {
            info,
            lifecycle: Lifecycle::default(),
            modal_f: vec![0.0; if modal { omega.len() } else { 0 }],
            deck_shapes: if modal { deck_shapes } else { Vec::new() },
            integrator,
            monitors,
            lane_factor,
            loads: ContactLoads::default(),
            d: vec![0.0; nq],
            dv: vec![0.0; nq],
            da: vec![0.0; if accelerations { nq } else { 0 }],
            probes,
            rhs: vec![0.0; n_free],
            deck_rhs: vec![0.0; nq],
            grid,
            model,
        })
    }

    /// The FE model (vbi-built grillage only).
    #[must_use]
    pub fn model(&self) -> Option<&FrameModel> {
        self.model.as_ref()
    }

    /// The deck grid.
    #[must_use]
    pub fn grid(&self) -> &DeckGrid {
        &self.grid
    }

    /// The modal deck of this bridge (modal solver): what `vbi modes --export` writes.
    #[must_use]
    pub fn modal_deck(&self) -> Option<ModalDeck> {
        let (omega, zeta) = self.integrator.modal_parameters()?;
        Some(ModalDeck {
            grid: self.grid.clone(),
            supports_m: self.info.supports_m.clone(),
            frequencies_hz: omega
                .iter()
                .map(|w| w / (2.0 * std::f64::consts::PI))
                .collect(),
            damping: zeta.iter().map(|&z| Some(z)).collect(),
            shapes: self.deck_shapes.clone(),
            source: format!("vbi {} ({} DOFs)", self.info.model, self.info.dofs),
        })
    }

    /// Current free-DOF displacement (FE models), m / rad, up positive.
    #[must_use]
    pub fn displacement(&self) -> &[f64] {
        self.integrator.u()
    }

    /// Locates the contacts and assembles their loads.
    fn assemble_loads(&mut self) {
        self.rhs.iter_mut().for_each(|x| *x = 0.0);
        self.deck_rhs.iter_mut().for_each(|x| *x = 0.0);
        for (p, &f) in self.loads.points().iter().zip(self.loads.forces()) {
            let loc = self.grid.locate(p.x_m * self.lane_factor, p.y_m);
            if let Some(loc) = &loc {
                for i in 0..loc.len {
                    // Downward force on an up-positive field.
                    self.deck_rhs[loc.index[i]] -= f * loc.value[i];
                }
            }
        }
        if let Some(m) = &self.model {
            for (q, &val) in self.deck_rhs.iter().enumerate() {
                if val != 0.0 {
                    let f = m.deck_dof(q);
                    if f != crate::grillage::FIXED {
                        self.rhs[f] += val;
                    }
                }
            }
        }
    }

    /// The deck nodal fields from the integrator's state: an FE model's
    /// deck DOFs, or an imported model's shapes times its modal coordinates.
    fn update_physical(&mut self) {
        let acc = !self.da.is_empty();
        match &self.model {
            Some(m) => {
                let (u, v, a) = (
                    self.integrator.u(),
                    self.integrator.v(),
                    self.integrator.a(),
                );
                for q in 0..self.d.len() {
                    let f = m.deck_dof(q);
                    (self.d[q], self.dv[q]) = if f == crate::grillage::FIXED {
                        (0.0, 0.0)
                    } else {
                        (u[f], v[f])
                    };
                    if acc {
                        self.da[q] = if f == crate::grillage::FIXED {
                            0.0
                        } else {
                            a[f]
                        };
                    }
                }
            }
            None => {
                self.d.iter_mut().for_each(|x| *x = 0.0);
                self.dv.iter_mut().for_each(|x| *x = 0.0);
                self.da.iter_mut().for_each(|x| *x = 0.0);
                let (x, xd, xdd) = (
                    self.integrator.q(),
                    self.integrator.qd(),
                    self.integrator.qdd(),
                );
                for (j, shape) in self.deck_shapes.iter().enumerate() {
                    let (q, qd, qdd) = (x[j], xd[j], xdd[j]);
                    for (i, &s) in shape.iter().enumerate() {
                        self.d[i] += s * q;
                        self.dv[i] += s * qd;
                    }
                    if acc {
                        for (i, &s) in shape.iter().enumerate() {
                            self.da[i] += s * qdd;
                        }
                    }
                }
            }
        }
    }

    /// The value of output point `probe` in the current state.
    fn probe(&self, probe: &Probe) -> f64 {
        match *probe {
            Probe::Deck { ref at, what } => {
                let field = match what {
                    0 => &self.d,
                    1 => &self.dv,
                    _ => &self.da,
                };
                // Up-positive nodal fields; points are downward positive.
                -at.sample(|q| field[q]).0
            }
            Probe::Girder { line, s, what } => {
                let model = self.model.as_ref().expect("girder points need a grillage");
                let u = self.integrator.u();
                match what {
                    0 => model.girder_forces(u, line, s).0,
                    1 => model.girder_forces(u, line, s).1,
                    _ => {
                        // u_n of the line's nodes, linear between stations.
                        let st = &self.grid.stations_m;
                        let k = st.partition_point(|&x| x <= s).clamp(1, st.len() - 1) - 1;
                        let xi = ((s - st[k]) / (st[k + 1] - st[k])).clamp(0.0, 1.0);
                        let un = |k: usize| model.at(u, 6 * self.grid.node(line, k) + 1);
                        (1.0 - xi) * un(k) + xi * un(k + 1)
                    }
                }
            }
            Probe::Beam { .. } => unreachable!("deck models have no beam points"),
        }
    }

    /// Modal forces `φⱼᵀ F` into `self.modal_f`.
    fn modal_forces(&mut self) {
        for (f, s) in self.modal_f.iter_mut().zip(&self.deck_shapes) {
            *f = s.iter().zip(&self.deck_rhs).map(|(a, b)| a * b).sum();
        }
    }
}

/// Mode type of a deck-only shape (imported models: from the vertical
/// components and twists; lateral motion is not in the file).
fn deck_mode_label(grid: &DeckGrid, shape: &[f64]) -> String {
    let ns = grid.stations_m.len();
    let ng = grid.offsets_m.len();
    // The file has no masses to weigh twists against translations: girder
    // roll is not told apart here (a vbi-built grillage labels it).
    let (mut bend, mut tors, mut rest) = (0.0, 0.0, 0.0);
    for k in 0..ns {
        let node = |g: usize| g * ns + k;
        let w: Vec<f64> = (0..ng).map(|g| shape[3 * node(g)]).collect();
        let mean = w.iter().sum::<f64>() / ng as f64;
        let ybar = grid.offsets_m.iter().sum::<f64>() / ng as f64;
        let syy: f64 = grid.offsets_m.iter().map(|y| (y - ybar).powi(2)).sum();
        let b = if syy > 0.0 {
            grid.offsets_m
                .iter()
                .zip(&w)
                .map(|(y, w)| (y - ybar) * w)
                .sum::<f64>()
                / syy
        } else {
            0.0
        };
        let total: f64 = w.iter().map(|x| x * x).sum();
        bend += ng as f64 * mean * mean;
        tors += b * b * syy;
        rest += (total - ng as f64 * mean * mean - b * b * syy).max(0.0);
    }
    let mix = ModeMix {
        bending: bend,
        torsion: tors,
        girder_roll: 0.0,
        transverse: rest,
        lateral: 0.0,
        longitudinal: 0.0,
    };
    mix.label().to_owned()
}

impl CoSimSlave for DeckBridge {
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
        self.integrator.reset(start);
        self.update_physical();
        Ok(StepOutcome::Ok)
    }

    fn exit_initialization_mode(&mut self) -> Result<StepOutcome, SlaveError> {
        self.lifecycle.exit_initialization()?;
        // At rest, unloaded history: M ẍ₀ = F₀.
        self.assemble_loads();
        if self.integrator.is_modal() {
            self.modal_forces();
        }
        self.integrator.begin(&self.rhs, &self.modal_f)?;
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
        out.tick = self.integrator.tick().0;
        out.count = self.loads.count;
        for (i, p) in self.loads.points().iter().enumerate() {
            match self.grid.locate(p.x_m * self.lane_factor, p.y_m) {
                Some(loc) => {
                    let (w, dw) = loc.sample(|q| self.d[q]);
                    let (wd, _) = loc.sample(|q| self.dv[q]);
                    out.deflection_m[i] = -w;
                    out.deflection_rate_mps[i] = -(wd + p.vx_mps * self.lane_factor * dw);
                }
                None => {
                    out.deflection_m[i] = 0.0;
                    out.deflection_rate_mps[i] = 0.0;
                }
            }
        }
        out.monitor_count = self.monitors.len() as u32;
        for (j, &(s, g)) in self.monitors.iter().enumerate() {
            let y = self.grid.offsets_m[g];
            out.monitor_deflection_m[j] = self
                .grid
                .locate(s, y)
                .map_or(0.0, |l| -l.sample(|q| self.d[q]).0);
            let (m, t) = self.model.as_ref().map_or((0.0, 0.0), |model| {
                model.girder_forces(self.integrator.u(), g, s)
            });
            out.monitor_moment_nm[j] = m;
            out.monitor_torque_nm[j] = t;
        }
        out.point_count = self.probes.len() as u32;
        for (k, p) in self.probes.iter().enumerate() {
            out.point_value[k] = self.probe(p);
        }
        match &self.model {
            Some(model) => {
                let r = model.reactions(self.integrator.u());
                out.reaction_count = r.len() as u32;
                out.reaction_n[..r.len()].copy_from_slice(&r);
            }
            None => out.reaction_count = 0,
        }
        Ok(())
    }

    fn do_step(&mut self, current: Ticks, step: Ticks) -> Result<StepOutcome, SlaveError> {
        self.lifecycle
            .begin_step(current, self.integrator.tick(), step)?;
        self.assemble_loads();
        if self.integrator.is_modal() {
            self.modal_forces();
        }
        self.integrator.step(&self.rhs, &self.modal_f, step)?;
        self.update_physical();
        Ok(StepOutcome::Ok)
    }

    fn save_state(&mut self) -> Result<(), SlaveError> {
        self.lifecycle.require_step_mode("save_state")?;
        self.integrator.save();
        Ok(())
    }

    fn restore_state(&mut self) -> Result<(), SlaveError> {
        self.lifecycle.require_step_mode("restore_state")?;
        self.integrator.restore()?;
        self.update_physical();
        Ok(())
    }

    fn terminate(&mut self) -> Result<(), SlaveError> {
        self.lifecycle.terminate()
    }
}
