//! The bridge as a co-simulation slave ([`interfaces::BridgeSlave`]).

use interfaces::{
    BridgeConfig, BridgeDescription, BuildFailure, CoSimSlave, ContactLoads, DeckResponse,
    InterfaceData, Lifecycle, SlaveError, SlaveState, StepOutcome, Ticks, MAX_MONITORS,
};
use nalgebra::DMatrix;

use crate::beam::{BeamModel, Locator};
use crate::modal::{ModalError, Modes};
use crate::params::{BridgeKind, BridgeSolver};
use crate::setup::BridgeSetup;
use std::sync::{Arc, Mutex};

use crate::solver::{
    dense_flexibility, probe, rayleigh, Basis, FixedId, Flex, Flexibility, Functional, Integrator,
    SparseSystem, DENSE_CORRECTION_DOFS,
};
use crate::sparse::Factor;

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
#[derive(Debug, Clone)]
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
        /// `K⁻¹ − Φ Ω⁻² Φᵀ` (dense), if the static correction is on.
        residual_flexibility: Option<DMatrix<f64>>,
    },
    /// `M ü + C u̇ + K u = F` over the free DOFs with this Rayleigh `C` (dense).
    Direct {
        /// Damping matrix.
        damping: DMatrix<f64>,
    },
    /// Quasi-static `K u = F`.
    Static,
}

/// A Euler–Bernoulli beam bridge, integrated by modal superposition, direct
/// Newmark, or quasi-statically.
#[derive(Debug)]
pub struct BeamBridge {
    info: BridgeDescription,
    lifecycle: Lifecycle,
    beam: BeamModel,
    modes: Modes,
    /// Modal damping ratio (modal solver).
    zeta: f64,
    integrator: Integrator,
    loads: ContactLoads,
    /// Per monitor: deflection and moment functionals.
    monitors: Vec<(FixedId, FixedId)>,
    /// Per support: its reaction.
    reactions: Vec<FixedId>,
    /// Per output point: its functional and what it reports (0 value, 1
    /// rate, 2 acceleration).
    points: Vec<(FixedId, u8)>,
    /// Per contact: the station last located and where it fell. A contact
    /// moves once per step but is read every coupling iteration (loads and
    /// deck response), and the mesh search was 5 % of a sweep.
    located: Vec<(f64, Option<Locator>)>,
    /// No contact has been on the deck since initialization: the state is
    /// still the initial one, at rest ([`BridgeDescription::rests_until_loaded`]).
    resting: bool,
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
        points: Vec<interfaces::PointDescription>,
    ) -> BridgeDescription {
        BridgeDescription {
            points,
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
            // No self-weight or other load but the contacts' (deflections
            // are from the dead-load state): at rest until one arrives.
            rests_until_loaded: true,
            ..BridgeDescription::default()
        }
    }

    /// The description of the beam of `setup`, without the eigen-solve.
    pub fn describe(
        setup: &BridgeSetup,
        config: &BridgeConfig,
    ) -> Result<BridgeDescription, BuildError> {
        Self::check(setup, config)?;
        let beam = BeamModel::new(&setup.params);
        let (_, points) =
            crate::points::beam(&config.points, beam.length()).map_err(BuildError::Invalid)?;
        Ok(Self::description(&beam, setup, config, Vec::new(), points))
    }

    /// Instantiates the beam of `setup` with the monitors of `config`.
    pub fn with_setup(setup: &BridgeSetup, config: &BridgeConfig) -> Result<Self, BuildError> {
        Self::check(setup, config)?;
        let p = &setup.params;
        let beam = BeamModel::new(p);
        let (probes, point_info) =
            crate::points::beam(&config.points, beam.length()).map_err(BuildError::Invalid)?;
        let n = beam.n_free;
        // The quasi-static slave (the static reference of every run) needs
        // no modes: no eigen-solve.
        let n_modes = match p.solver {
            BridgeSolver::Modal => p.modes.min(n),
            BridgeSolver::Direct => 10.min(n).max(2.min(n)),
            BridgeSolver::Static => 0,
        };
        let system = Arc::new(SparseSystem::from_dense(&beam.k, &beam.m));
        let modes = match p.solver {
            _ if n_modes == 0 => Modes {
                omega: Vec::new(),
                shapes: DMatrix::zeros(n, 0),
            },
            // The direct solver needs a few modes of all n (Rayleigh fit, the
            // reported frequencies): Lanczos on the sparse system.
            BridgeSolver::Direct => crate::cache::modes(p, n_modes, "lanczos", || {
                Modes::solve_sparse(&system, n_modes)
            })?,
            _ => crate::cache::modes(p, n_modes, "dense", || {
                Modes::solve(&beam.k, &beam.m, n_modes)
            })?,
        };
        let singular = |_| BuildError::Singular;
        let correction = |basis: &Basis, omega: &[f64]| -> Result<Flex, BuildError> {
            let sym = system.symbolic().map_err(BuildError::Model)?;
            let mut k = Factor::of_combination(&system, &sym, 1.0, 0.0, "K").map_err(singular)?;
            Ok(if n <= DENSE_CORRECTION_DOFS {
                Flex::Dense(dense_flexibility(&mut k, basis, omega))
            } else {
                let modal = (!omega.is_empty()).then(|| {
                    (
                        Arc::new(basis.clone()),
                        omega.iter().map(|w| 1.0 / (w * w)).collect(),
                    )
                });
                Flex::Columns(Arc::new(Mutex::new(Flexibility::new(
                    k,
                    (0..n).collect(),
                    modal,
                ))))
            })
        };
        let mut integrator = match p.solver {
            BridgeSolver::Modal => {
                let basis = Basis::from_matrix(&modes.shapes);
                let flex = if p.static_correction && n_modes < n {
                    Some(correction(&basis, &modes.omega)?)
                } else {
                    None
                };
                Integrator::modal(
                    modes.omega.clone(),
                    vec![p.damping_ratio; n_modes],
                    Arc::new(basis),
                    flex,
                    false,
                )
            }
            BridgeSolver::Direct => {
                // Rayleigh damping C = α M + β K with ζ on modes 1 and 2.
                let (w1, w2) = (modes.omega[0], modes.omega[1.min(modes.omega.len() - 1)]);
                let (alpha, beta) = rayleigh(w1, w2, p.damping_ratio);
                Integrator::direct(system.clone(), alpha, beta).map_err(BuildError::Model)?
            }
            BridgeSolver::Static => {
                // Influence lines: K⁻¹ by columns, no modes.
                let basis = Basis {
                    n,
                    modes: 0,
                    rows: Vec::new(),
                };
                let flex = correction(&basis, &[])?;
                Integrator::modal(Vec::new(), Vec::new(), Arc::new(basis), Some(flex), false)
            }
        };
        let deflection = |x: f64| -> Functional {
            beam.locate(x).map_or_else(Vec::new, |l| {
                (0..4)
                    .filter(|&k| l.dofs[k] != crate::beam::FIXED && l.n[k] != 0.0)
                    .map(|k| (l.dofs[k], l.n[k]))
                    .collect()
            })
        };
        let moment = |x: f64| -> Functional {
            // The DOFs of the elements on either side of x.
            let h = 1e-9;
            let cands: Vec<usize> = [x - h, x, x + h]
                .iter()
                .filter_map(|&y| beam.locate(y))
                .flat_map(|l| l.dofs)
                .filter(|&d| d != crate::beam::FIXED)
                .collect();
            probe(n, &cands, |u| beam.moment_at(u, x))
        };
        let monitors = config
            .monitors_m
            .iter()
            .map(|&x| {
                (
                    integrator.register(deflection(x)),
                    integrator.register(moment(x)),
                )
            })
            .collect();
        let reactions = beam
            .reaction_rows
            .iter()
            .map(|row| integrator.register(row.iter().map(|&(j, k)| (j, -k)).collect()))
            .collect();
        let points = probes
            .iter()
            .map(|probe| {
                let crate::points::Probe::Beam { x, what } = *probe else {
                    unreachable!("beam probes")
                };
                match what {
                    3 => (integrator.register(moment(x)), 0),
                    w => (integrator.register(deflection(x)), w),
                }
            })
            .collect();
        let info = Self::description(&beam, setup, config, modes.frequencies_hz(), point_info);
        Ok(Self {
            info,
            lifecycle: Lifecycle::default(),
            zeta: p.damping_ratio,
            integrator,
            loads: ContactLoads::default(),
            monitors,
            reactions,
            points,
            beam,
            modes,
            located: Vec::new(),
            resting: false,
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
        let zeta = if self.integrator.is_modal() {
            self.zeta
        } else {
            0.0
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
            // A beam has no deck plate.
            strains: Default::default(),
            source: format!("vbi euler-bernoulli-beam ({} DOFs)", b.n_free),
        }
    }

    /// How the bridge is integrated, with the matrices a monolithic solver
    /// needs to reproduce it (dense; computed on each call).
    #[must_use]
    pub fn formulation(&self) -> Formulation<'_> {
        if let Some((alpha, beta)) = self.integrator.rayleigh_coefficients() {
            return Formulation::Direct {
                damping: &self.beam.m * alpha + &self.beam.k * beta,
            };
        }
        if !self.integrator.is_modal() {
            return Formulation::Static;
        }
        let residual_flexibility = self.integrator.has_correction().then(|| {
            let mut r = self
                .beam
                .k
                .clone()
                .cholesky()
                .expect("K factorised at instantiation")
                .inverse();
            for (j, w) in self.modes.omega.iter().enumerate() {
                let phi = self.modes.shapes.column(j);
                r.ger(-1.0 / (w * w), &phi, &phi, 1.0);
            }
            r
        });
        Formulation::Modal {
            modes: &self.modes,
            count: self.modes.omega.len(),
            damping_ratio: self.zeta,
            residual_flexibility,
        }
    }

    /// Where contact `i` at station `x` falls on the mesh, from the cache
    /// when it has not moved (the same `locate`, so the same bits).
    fn locate_contact(&mut self, i: usize, x: f64) -> Option<Locator> {
        if self.located.len() <= i {
            self.located.resize(i + 1, (f64::NAN, None));
        }
        let (cached_x, loc) = &mut self.located[i];
        if cached_x.to_bits() != x.to_bits() {
            *cached_x = x;
            *loc = self.beam.locate(x);
        }
        *loc
    }

    /// Whether any contact of the current inputs is on the deck.
    fn any_contact_on_deck(&mut self) -> bool {
        for i in 0..self.loads.points().len() {
            let x = self.loads.points()[i].x_m;
            if self.locate_contact(i, x).is_some() {
                return true;
            }
        }
        false
    }

    /// Consistent nodal loads of the current inputs into the integrator.
    fn assemble_loads(&mut self) {
        self.integrator.loads().clear();
        for i in 0..self.loads.points().len() {
            let (x, f) = (self.loads.points()[i].x_m, self.loads.forces()[i]);
            let located = self.locate_contact(i, x);
            let loads = self.integrator.loads();
            if let Some(loc) = located {
                for k in 0..4 {
                    if loc.dofs[k] != crate::beam::FIXED {
                        loads.add(loc.dofs[k], f * loc.n[k]);
                    }
                }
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
        self.integrator.reset(start);
        Ok(StepOutcome::Ok)
    }

    fn exit_initialization_mode(&mut self) -> Result<StepOutcome, SlaveError> {
        self.lifecycle.exit_initialization()?;
        // Consistent initial acceleration M ẍ₀ = F₀ (at rest: no K, C terms);
        // the truncated modes respond quasi-statically from the start.
        self.assemble_loads();
        self.integrator.begin()?;
        // At rest and unloaded unless a wheel starts on the deck.
        self.resting = !self.any_contact_on_deck();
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
        for i in 0..self.loads.points().len() {
            let (x, vx) = (self.loads.points()[i].x_m, self.loads.points()[i].vx_mps);
            match self.locate_contact(i, x) {
                Some(loc) => {
                    let (mut w, mut wd, mut slope) = (0.0, 0.0, 0.0);
                    for k in 0..4 {
                        let d = loc.dofs[k];
                        if d != crate::beam::FIXED {
                            let (u, v, _) = self.integrator.at(d);
                            w += loc.n[k] * u;
                            wd += loc.n[k] * v;
                            slope += loc.dn[k] * u;
                        }
                    }
                    out.deflection_m[i] = w;
                    out.deflection_rate_mps[i] = wd + vx * slope;
                }
                None => {
                    out.deflection_m[i] = 0.0;
                    out.deflection_rate_mps[i] = 0.0;
                }
            }
        }
        out.monitor_count = self.monitors.len() as u32;
        for (j, &(w, m)) in self.monitors.iter().enumerate() {
            out.monitor_deflection_m[j] = self.integrator.fixed(w).0;
            out.monitor_moment_nm[j] = self.integrator.fixed(m).0;
            out.monitor_torque_nm[j] = 0.0;
        }
        let nr = self.reactions.len().min(MAX_MONITORS);
        out.reaction_count = nr as u32;
        for (j, &r) in self.reactions[..nr].iter().enumerate() {
            out.reaction_n[j] = self.integrator.fixed(r).0;
        }
        out.point_count = self.points.len() as u32;
        for (k, &(id, what)) in self.points.iter().enumerate() {
            let (u, v, a) = self.integrator.fixed(id);
            out.point_value[k] = match what {
                0 => u,
                1 => v,
                _ => a,
            };
        }
        Ok(())
    }

    fn do_step(&mut self, current: Ticks, step: Ticks) -> Result<StepOutcome, SlaveError> {
        self.lifecycle
            .begin_step(current, self.integrator.tick(), step)?;
        if self.resting && !self.any_contact_on_deck() {
            // At rest under no load, Newmark's update (and a quasi-static
            // solve) returns the same state, every term zero: only the time
            // moves, over any interval (`rests_until_loaded`).
            self.integrator.advance_at_rest(step);
            return Ok(StepOutcome::Ok);
        }
        self.resting = false;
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::params::{BridgeParams, BridgeSolver};

    /// The at-rest shortcut returns what the steps it skips return, bit for
    /// bit: a beam left at rest while its wheel is on the approach (and
    /// caught up in one long step) against the same beam made to take every
    /// step, over the approach and the crossing — modal with its residual
    /// correction, direct, and quasi-static (the static reference's slave).
    #[test]
    fn resting_on_the_approach_changes_no_bit() {
        for (solver, quasi_static) in [
            (BridgeSolver::Modal, false),
            (BridgeSolver::Direct, false),
            (BridgeSolver::Modal, true),
            (BridgeSolver::Direct, true),
        ] {
            let params = BridgeParams {
                spans: vec![20.0],
                flexural_rigidity: 5.0e9,
                mass_per_length: 8000.0,
                damping_ratio: 0.02,
                elements_per_span: 16,
                solver,
                modes: 6,
                ..BridgeParams::default()
            };
            let mut config = params.config(vec![10.0, 5.0], 0.0);
            config.quasi_static = quasi_static;
            let dt = Ticks::from_seconds(0.002).unwrap();
            let mut skipping = BeamBridge::new(&config).unwrap();
            let mut stepping = BeamBridge::new(&config).unwrap();
            assert!(skipping.info().rests_until_loaded);
            // Two wheels 4 m apart at 20 m/s, the front one 1 m before the deck.
            let loads_at = |t: f64| {
                let mut l = ContactLoads {
                    count: 2,
                    ..ContactLoads::default()
                };
                for (i, offset) in [0.0, -4.0].into_iter().enumerate() {
                    l.points[i].x_m = -1.0 + offset + 20.0 * t;
                    l.points[i].vx_mps = 20.0;
                    l.force_down_n[i] = 5.0e4 * (1.0 + 0.1 * (7.0 * t).sin());
                }
                l
            };
            for b in [&mut skipping, &mut stepping] {
                assert!(matches!(
                    b.enter_initialization_mode(Ticks::ZERO).unwrap(),
                    StepOutcome::Ok
                ));
                b.set_inputs(&loads_at(0.0)).unwrap();
                assert!(matches!(
                    b.exit_initialization_mode().unwrap(),
                    StepOutcome::Ok
                ));
            }
            assert!(skipping.resting);
            stepping.resting = false; // every step taken
            let mut t = Ticks::ZERO;
            let mut skipped_from = None;
            for k in 0..600 {
                let loads = loads_at(t.plus(dt).as_seconds());
                let before = loads.points[..2].iter().all(|p| p.x_m < 0.0);
                // The master leaves the resting beam alone on the approach
                // and catches it up when a wheel arrives (coupling::scheme).
                if before && skipped_from.is_none() {
                    skipped_from = Some(t);
                }
                if !before {
                    if let Some(t0) = skipped_from.take() {
                        if t0 != t {
                            assert!(matches!(
                                skipping.do_step(t0, Ticks(t.0 - t0.0)).unwrap(),
                                StepOutcome::Ok
                            ));
                        }
                    }
                    skipping.set_inputs(&loads).unwrap();
                    assert!(matches!(skipping.do_step(t, dt).unwrap(), StepOutcome::Ok));
                }
                stepping.set_inputs(&loads).unwrap();
                assert!(matches!(stepping.do_step(t, dt).unwrap(), StepOutcome::Ok));
                t = t.plus(dt);
                if skipped_from.is_none() {
                    let (mut a, mut b) = (DeckResponse::default(), DeckResponse::default());
                    skipping.get_outputs(&mut a).unwrap();
                    stepping.get_outputs(&mut b).unwrap();
                    assert!(
                        a.valid_eq(&b),
                        "{solver:?}, quasi-static {quasi_static}, step {k}: {:?} vs {:?}",
                        &a.monitor_deflection_m[..2],
                        &b.monitor_deflection_m[..2]
                    );
                }
            }
            assert!(!skipping.resting);
        }
    }
}
