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
//!
//! An imported model's integrator space is its deck quantities (`3 · nodes`:
//! `w`, `θt`, `θn`) followed by the nodal surface strains its file carries
//! (`nodes` per component): a strain point is then a linear functional like
//! a deflection, `Σ ψⱼ qⱼ` by modal superposition. An imported model has no
//! stiffness matrix, so no static correction: a strain is as converged as
//! the file's modes make it.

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
use std::sync::{Arc, Mutex};

use crate::deck::DeckPoint;
use crate::solver::{
    dense_flexibility, probe, rayleigh, Basis, FixedId, Flex, Flexibility, Functional, Integrator,
    DENSE_CORRECTION_DOFS,
};
use crate::sparse::Factor;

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
    /// The kept modes' surface strains (imported models whose file has them).
    deck_strains: [Option<Vec<Vec<f64>>>; 4],
    model: Option<FrameModel>,
    integrator: Integrator,
    lane_factor: f64,
    loads: ContactLoads,
    /// Per monitor: deflection, moment, torque.
    monitors: Vec<(FixedId, Option<(FixedId, FixedId)>)>,
    /// Per support line: its reaction (grillage).
    reactions: Vec<FixedId>,
    /// Per output point: its functional and what it reports (0 value,
    /// 1 rate, 2 acceleration) with the sign (points are downward positive).
    points: Vec<(FixedId, u8, f64)>,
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
            BridgeKind::Beam | BridgeKind::BoxGirder | BridgeKind::SlabOnGirder => {
                return Err(BuildError::Model(format!(
                    "model {:?} is not built by DeckBridge",
                    p.model
                )))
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
        let offered = modal_deck.map(ModalDeck::strain_components);
        let strains = offered
            .as_deref()
            .map(|offered| crate::points::FileStrains {
                file: setup.params.modal_file.as_deref().unwrap_or_default(),
                offered,
            });
        let (probes, points) = crate::points::deck(
            &config.points,
            grid,
            setup.params.grillage.as_ref().map(|g| g.deck_width_m),
            model.is_some(),
            strains,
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
            mesh: None,
            contact_interface: {
                let horizontal = model.is_some()
                    && p.grillage
                        .as_ref()
                        .is_some_and(|g| g.horizontal_wheel_forces);
                interfaces::ContactInterface {
                    lateral_force: horizontal,
                    longitudinal_force: horizontal,
                    lateral_motion: horizontal,
                    rotation: true,
                }
            },
            // Stepped throughout (no at-rest shortcut in this model yet).
            rests_until_loaded: false,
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
                    crate::cache::modes(p, count, "dense", || Modes::solve(&m.k, &m.m, count))?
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
        // Imported: the deck quantities, then the kept modes' strains by
        // component (`strain_slot` of each).
        let nn = grid.nodes();
        let (deck_strains, strain_slot) = match &modal_deck {
            Some(d) => {
                let count = deck_shapes.len();
                let kept: [Option<Vec<Vec<f64>>>; 4] =
                    std::array::from_fn(|c| d.strains[c].as_ref().map(|v| v[..count].to_vec()));
                let mut slot = [usize::MAX; 4];
                for (k, c) in d.strain_components().into_iter().enumerate() {
                    slot[c as usize] = k;
                }
                (kept, slot)
            }
            None => (Default::default(), [usize::MAX; 4]),
        };
        let n_strains = strain_slot.iter().filter(|&&k| k != usize::MAX).count();
        let n_space = match &model {
            Some(m) => m.n_free,
            None => (3 + n_strains) * nn,
        };
        let columns: Vec<Vec<f64>> = deck_shapes
            .iter()
            .enumerate()
            .map(|(j, shape)| {
                let mut col = shape.clone();
                for c in crate::imported::StrainComponent::ALL {
                    if let Some(v) = &deck_strains[c as usize] {
                        col.extend_from_slice(&v[j]);
                    }
                }
                col
            })
            .collect();
        // Deck quantity q → DOF of the integrator's space.
        let space_of = |q: usize| -> usize {
            match &model {
                Some(m) => m.deck_dof(q),
                None => q,
            }
        };
        let mut integrator = match (p.solver, &model) {
            (BridgeSolver::Modal, m) => {
                let basis = match (m, &fe_modes) {
                    (Some(_), Some(modes)) => Basis::from_matrix(&modes.shapes),
                    _ => Basis::from_columns(n_space, &columns),
                };
                let flex = match m {
                    Some(m) if p.static_correction && omega.len() < m.n_free => {
                        Some(correction(m, &basis, &omega)?)
                    }
                    _ => None,
                };
                // Only an imported model stays modal when quasi-static (FE
                // models get the static solver from the setup).
                Integrator::modal(
                    omega.clone(),
                    zeta.clone(),
                    Arc::new(basis),
                    flex,
                    setup.quasi_static,
                )
            }
            (BridgeSolver::Direct, Some(m)) => {
                let (alpha, beta) =
                    rayleigh(omega[0], omega[1.min(omega.len() - 1)], p.damping_ratio);
                Integrator::direct(Arc::new(m.system()), alpha, beta).map_err(BuildError::Model)?
            }
            (BridgeSolver::Static, Some(m)) => {
                // Influence lines: K⁻¹ by columns, no modes.
                let basis = Basis {
                    n: m.n_free,
                    modes: 0,
                    rows: Vec::new(),
                };
                let flex = correction(m, &basis, &[])?;
                Integrator::modal(Vec::new(), Vec::new(), Arc::new(basis), Some(flex), false)
            }
            (_, None) => {
                return Err(BuildError::Model(
                    "an imported modal model can only be integrated by `modal`".into(),
                ))
            }
        };
        let deck_functional = |at: &DeckPoint, scale: f64| -> Functional {
            let mut f: Functional = Vec::new();
            for i in 0..at.len {
                let d = space_of(at.index[i]);
                if d != crate::grillage::FIXED && at.value[i] != 0.0 {
                    match f.iter_mut().find(|e| e.0 == d) {
                        Some(e) => e.1 += scale * at.value[i],
                        None => f.push((d, scale * at.value[i])),
                    }
                }
            }
            f
        };
        let monitors = monitors
            .iter()
            .map(|&(s, g)| {
                let y = grid.offsets_m[g];
                let w = grid
                    .locate(s, y)
                    .map_or_else(Vec::new, |at| deck_functional(&at, -1.0));
                let forces = model.as_ref().map(|m| {
                    let cands = m.girder_dofs(g, s);
                    (
                        probe(m.n_free, &cands, |u| m.girder_forces(u, g, s).0),
                        probe(m.n_free, &cands, |u| m.girder_forces(u, g, s).1),
                    )
                });
                (
                    integrator.register(w),
                    forces.map(|(mo, t)| (integrator.register(mo), integrator.register(t))),
                )
            })
            .collect();
        let reactions = model.as_ref().map_or_else(Vec::new, |m| {
            m.reaction_rows
                .iter()
                .map(|row| integrator.register(row.clone()))
                .collect()
        });
        let points = probes
            .iter()
            .map(|probe_| match probe_ {
                Probe::Deck { at, what } => {
                    (integrator.register(deck_functional(at, -1.0)), *what, 1.0)
                }
                Probe::Girder { line, s, what } => {
                    let m = model.as_ref().expect("girder points need a grillage");
                    let (line, s) = (*line, *s);
                    // Lateral velocity and acceleration: the rates of the
                    // lateral deflection's functional.
                    let report = what.saturating_sub(2);
                    let f = match what {
                        0 => probe(m.n_free, &m.girder_dofs(line, s), |u| {
                            m.girder_forces(u, line, s).0
                        }),
                        1 => probe(m.n_free, &m.girder_dofs(line, s), |u| {
                            m.girder_forces(u, line, s).1
                        }),
                        _ => {
                            // u_n of the line's nodes, linear between stations.
                            let st = &grid.stations_m;
                            let k = st.partition_point(|&x| x <= s).clamp(1, st.len() - 1) - 1;
                            let xi = ((s - st[k]) / (st[k + 1] - st[k])).clamp(0.0, 1.0);
                            let mut f = Vec::new();
                            for (kk, wgt) in [(k, 1.0 - xi), (k + 1, xi)] {
                                let d = m.free_index[6 * grid.node(line, kk) + 1];
                                if d != crate::grillage::FIXED && wgt != 0.0 {
                                    f.push((d, wgt));
                                }
                            }
                            f
                        }
                    };
                    (integrator.register(f), report, 1.0)
                }
                Probe::Strain { nodes, parts } => {
                    let mut f: Functional = Vec::new();
                    for &(c, factor) in parts {
                        let base = (3 + strain_slot[c as usize]) * nn;
                        for &(node, wgt) in nodes {
                            f.push((base + node, factor * wgt));
                        }
                    }
                    (integrator.register(f), 0, 1.0)
                }
                Probe::Beam { .. } => unreachable!("deck models have no beam points"),
            })
            .collect();
        let lane_factor = grid
            .radius_m
            .map_or(1.0, |r| r / (r - config.lane_offset_m));
        info.dofs = dofs;
        info.frequencies_hz = omega
            .iter()
            .map(|w| w / (2.0 * std::f64::consts::PI))
            .collect();
        info.mode_types = mode_types;
        let modal = integrator.is_modal() && !omega.is_empty();
        Ok(Self {
            info,
            lifecycle: Lifecycle::default(),
            deck_shapes: if modal { deck_shapes } else { Vec::new() },
            deck_strains,
            integrator,
            monitors,
            reactions,
            points,
            lane_factor,
            loads: ContactLoads::default(),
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
            strains: self.deck_strains.clone(),
            source: format!("vbi {} ({} DOFs)", self.info.model, self.info.dofs),
        })
    }

    /// The current displacement of node DOF `6 · node + i` of a vbi-built
    /// grillage (0 where restrained), m or rad.
    pub fn nodal_displacement(&mut self, node_dof: usize) -> f64 {
        let f = self
            .model
            .as_ref()
            .map_or(crate::grillage::FIXED, |m| m.free_index[node_dof]);
        if f == crate::grillage::FIXED {
            0.0
        } else {
            self.integrator.at(f).0
        }
    }

    /// The integrator's DOF of deck quantity `q`.
    fn space_of(&self, q: usize) -> usize {
        match &self.model {
            Some(m) => m.deck_dof(q),
            None => q,
        }
    }

    /// Locates the contacts and puts their loads into the integrator: the
    /// vertical force through the deck's Hermite weights; on a grillage the
    /// lateral and longitudinal forces at the deck plane (above the girder
    /// centroids, so they also twist and bend the girders).
    fn assemble_loads(&mut self) {
        self.integrator.loads().clear();
        for i in 0..self.loads.count as usize {
            let (p, f) = (self.loads.points[i], self.loads.force_down_n[i]);
            let s = p.x_m * self.lane_factor;
            if let Some(loc) = self.grid.locate(s, p.y_m) {
                for k in 0..loc.len {
                    let d = self.space_of(loc.index[k]);
                    if d != crate::grillage::FIXED {
                        // Downward force on an up-positive field.
                        self.integrator.loads().add(d, -f * loc.value[k]);
                    }
                }
            }
            let (fl, fx) = (
                self.loads.force_lateral_n[i],
                self.loads.force_longitudinal_n[i],
            );
            if fl == 0.0 && fx == 0.0 {
                continue;
            }
            if !self.info.contact_interface.lateral_force {
                continue;
            }
            let Some(at) = self.model.as_ref().and_then(|m| m.in_plane(s, p.y_m)) else {
                continue;
            };
            for (list, force) in [(&at.lateral, fl), (&at.longitudinal, fx)] {
                for &(d, w, _) in list.as_slice() {
                    self.integrator.loads().add(d, force * w);
                }
            }
        }
    }

    /// Lateral displacement (m, + left) and its total rate along the path
    /// (`∂u/∂t + ṡ ∂u/∂s`), and the cross-section rotation (rad, left side
    /// up), of the deck plane at contact `p` — zeros where the model has no
    /// such motion (an imported deck's file has no lateral motion; its
    /// rotation is the nodal twist).
    fn in_plane_motion(&mut self, p: &interfaces::ContactPoint) -> (f64, f64, f64) {
        let s = p.x_m * self.lane_factor;
        let sdot = p.vx_mps * self.lane_factor;
        let answers = self.info.contact_interface.lateral_motion;
        if let Some(at) = self
            .model
            .as_ref()
            .filter(|_| answers)
            .and_then(|m| m.in_plane(s, p.y_m))
        {
            let (mut u, mut rate, mut rot) = (0.0, 0.0, 0.0);
            for &(d, w, dw) in at.lateral.as_slice() {
                let (x, v, _) = self.integrator.at(d);
                u += w * x;
                rate += w * v + sdot * dw * x;
            }
            for &(d, w, _) in at.rotation.as_slice() {
                rot += w * self.integrator.at(d).0;
            }
            return (u, rate, rot);
        }
        let Some(cells) = self.grid.in_plane(s, p.y_m) else {
            return (0.0, 0.0, 0.0);
        };
        let mut rot = 0.0;
        for &(node, w, _) in cells.as_slice() {
            let d = self.space_of(3 * node + crate::deck::TWIST);
            if d != crate::grillage::FIXED {
                rot += w * self.integrator.at(d).0;
            }
        }
        (0.0, 0.0, rot)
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
        Ok(StepOutcome::Ok)
    }

    fn exit_initialization_mode(&mut self) -> Result<StepOutcome, SlaveError> {
        self.lifecycle.exit_initialization()?;
        // At rest, unloaded history: M ẍ₀ = F₀.
        self.assemble_loads();
        self.integrator.begin()?;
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
        for i in 0..self.loads.count as usize {
            let p = self.loads.points[i];
            match self.grid.locate(p.x_m * self.lane_factor, p.y_m) {
                Some(loc) => {
                    let (mut w, mut wd, mut dw) = (0.0, 0.0, 0.0);
                    for k in 0..loc.len {
                        let d = self.space_of(loc.index[k]);
                        if d != crate::grillage::FIXED {
                            let (u, v, _) = self.integrator.at(d);
                            w += loc.value[k] * u;
                            wd += loc.value[k] * v;
                            dw += loc.slope[k] * u;
                        }
                    }
                    out.deflection_m[i] = -w;
                    out.deflection_rate_mps[i] = -(wd + p.vx_mps * self.lane_factor * dw);
                }
                None => {
                    out.deflection_m[i] = 0.0;
                    out.deflection_rate_mps[i] = 0.0;
                }
            }
            let (u, rate, rot) = self.in_plane_motion(&p);
            out.lateral_deflection_m[i] = u;
            out.lateral_deflection_rate_mps[i] = rate;
            out.rotation_rad[i] = rot;
        }
        out.monitor_count = self.monitors.len() as u32;
        for (j, &(w, forces)) in self.monitors.iter().enumerate() {
            out.monitor_deflection_m[j] = self.integrator.fixed(w).0;
            let (m, t) = forces.map_or((0.0, 0.0), |(m, t)| {
                (self.integrator.fixed(m).0, self.integrator.fixed(t).0)
            });
            out.monitor_moment_nm[j] = m;
            out.monitor_torque_nm[j] = t;
        }
        out.point_count = self.points.len() as u32;
        for (k, &(id, what, sign)) in self.points.iter().enumerate() {
            let (u, v, a) = self.integrator.fixed(id);
            out.point_value[k] = sign
                * match what {
                    0 => u,
                    1 => v,
                    _ => a,
                };
        }
        out.reaction_count = self.reactions.len() as u32;
        for (j, &r) in self.reactions.iter().enumerate() {
            out.reaction_n[j] = self.integrator.fixed(r).0;
        }
        Ok(())
    }

    fn do_step(&mut self, current: Ticks, step: Ticks) -> Result<StepOutcome, SlaveError> {
        self.lifecycle
            .begin_step(current, self.integrator.tick(), step)?;
        self.assemble_loads();
        self.integrator.step(step)?;
        Ok(StepOutcome::Ok)
    }

    fn save_state(&mut self) -> Result<(), SlaveError> {
        self.lifecycle.require_step_mode("save_state")?;
        self.integrator.save();
        Ok(())
    }

    fn restore_state(&mut self) -> Result<(), SlaveError> {
        self.lifecycle.require_step_mode("restore_state")?;
        self.integrator.restore()
    }

    fn terminate(&mut self) -> Result<(), SlaveError> {
        self.lifecycle.terminate()
    }
}

/// The residual flexibility of a grillage: dense up to
/// [`DENSE_CORRECTION_DOFS`] free DOFs, else by columns at the deck DOFs.
fn correction(m: &FrameModel, basis: &Basis, omega: &[f64]) -> Result<Flex, BuildError> {
    let system = m.system();
    let sym = system.symbolic().map_err(BuildError::Model)?;
    let mut k = Factor::of_combination(&system, &sym, 1.0, 0.0, "K").map_err(BuildError::Model)?;
    if m.n_free <= DENSE_CORRECTION_DOFS {
        return Ok(Flex::Dense(dense_flexibility(&mut k, basis, omega)));
    }
    // The loadable DOFs: the deck quantities and the in-plane translations
    // (lateral and longitudinal wheel forces).
    let mut domain: Vec<usize> = (0..3 * m.grid.nodes())
        .map(|q| m.deck_dof(q))
        .chain((0..m.grid.nodes()).flat_map(|n| [m.free_index[6 * n], m.free_index[6 * n + 1]]))
        .filter(|&d| d != crate::grillage::FIXED)
        .collect();
    domain.sort_unstable();
    domain.dedup();
    let modal = (!omega.is_empty()).then(|| {
        (
            Arc::new(basis.clone()),
            omega.iter().map(|w| 1.0 / (w * w)).collect(),
        )
    });
    Ok(Flex::Columns(Arc::new(Mutex::new(Flexibility::new(
        k, domain, modal,
    )))))
}
