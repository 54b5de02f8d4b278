//! Shell decks as a co-simulation slave: a generated box girder or slab on
//! girders ([`ShellDeck`]) integrated by modal superposition with every
//! mode below a cut-off plus the static correction (default), by direct
//! Newmark on the sparse system (the reference), or quasi-statically by
//! influence columns.
//!
//! Each tyre-patch point's force goes to the deck element under it by that
//! element's bilinear shape functions; the deflection and its total rate
//! under each point come back the same way. Output points report the
//! deflection, the surface strains and the plate moments of the deck slab
//! (or, `surface = "soffit"`, of the box's bottom slab) in the deck's
//! longitudinal and transverse directions.
//!
//! The mesh, the factor of `K`, the modes and the flexibility columns are
//! prepared once per distinct bridge in the process ([`crate::cache`]).

use std::sync::{Arc, Mutex};
use std::time::Instant;

use interfaces::{
    BridgeConfig, BridgeDescription, CoSimSlave, ContactLoads, DeckResponse, InterfaceData,
    Lifecycle, OutputPoint, ParamError, PointDescription, SlaveError, SlaveState, StepOutcome,
    Ticks, MAX_MONITORS, MAX_POINTS,
};

use crate::eigen::{self, Request};
use crate::params::{BridgeKind, BridgeParams, BridgeSolver};
use crate::setup::BridgeSetup;
use crate::shell::deck::{DeckKind, Field, ShellDeck, Surface, SurfacePoint};
use crate::shell::labels::ShellModeMix;
use crate::shell::params::ShellMeshParams;
use crate::slave::BuildError;
use crate::solver::{rayleigh, Basis, FixedId, Flex, Flexibility, Functional, Integrator};
use crate::sparse::{Factor, SparseSystem, Symbolic};

/// A bridge prepared once per process: the mesh, the system and its factor.
#[derive(Debug)]
pub struct Prepared {
    /// The generated deck.
    pub deck: ShellDeck,
    /// `K`, `M`.
    pub system: Arc<SparseSystem>,
    /// Symbolic analysis of the pattern.
    pub symbolic: Symbolic,
    /// Mesh warnings (logged at every instantiation).
    pub warnings: Vec<String>,
    /// Seconds to generate and assemble.
    pub build_s: f64,
    /// Horizontal wheel forces applied (`horizontal_wheel_forces`): the
    /// loadable set includes the deck nodes' in-plane DOFs and rotations.
    pub horizontal: bool,
    /// The factor of `K` and its influence columns `K⁻¹` (static slaves),
    /// made when first needed.
    kinv: Mutex<Option<Arc<Mutex<Flexibility>>>>,
    /// Modal sets by request.
    modal: Mutex<Vec<(String, Arc<ModalSet>)>>,
}

/// Modes of a prepared bridge and their residual flexibility.
#[derive(Debug)]
pub struct ModalSet {
    /// Circular frequencies, rad/s.
    pub omega: Vec<f64>,
    /// Shapes by rows.
    pub basis: Arc<Basis>,
    /// Largest relative residual `‖Kφ − λMφ‖/‖Kφ‖`.
    pub max_residual: f64,
    /// Mode types.
    pub labels: Vec<String>,
    /// `R = K⁻¹ − ΦΩ⁻²Φᵀ` at the deck DOFs, by columns.
    pub flex: Arc<Mutex<Flexibility>>,
    /// Seconds of the eigen-solve.
    pub solve_s: f64,
}

/// The deck DOFs where loads go: the vertical DOFs of the deck surface
/// nodes, and with `horizontal` wheel forces their in-plane displacements
/// and the rotations the top-face eccentricity loads.
fn deck_domain(deck: &ShellDeck, horizontal: bool) -> Vec<usize> {
    let kinds: &[usize] = if horizontal { &[0, 1, 2, 3, 4] } else { &[2] };
    let mut d: Vec<usize> = deck
        .deck
        .nodes
        .iter()
        .flat_map(|&n| kinds.iter().map(move |&k| deck.model.dof(n, k)))
        .filter(|&f| f != crate::shell::model::FIXED)
        .collect();
    d.sort_unstable();
    d.dedup();
    d
}

impl Prepared {
    fn build(p: &BridgeParams, mesh: &ShellMeshParams) -> Result<Self, BuildError> {
        let t0 = Instant::now();
        let (deck, warnings) = match p.model {
            BridgeKind::BoxGirder => crate::shell::generate::box_girder(
                p,
                p.box_girder.as_ref().expect("validated"),
                mesh,
            ),
            _ => crate::shell::generate::slab_on_girder(
                p,
                p.slab_on_girder.as_ref().expect("validated"),
                mesh,
            ),
        };
        if !deck.model.degenerate.is_empty() {
            return Err(BuildError::Model(format!(
                "{} degenerate shell elements (first on nodes {:?}); check the section dimensions",
                deck.model.degenerate.len(),
                deck.model.degenerate[0]
            )));
        }
        let system = Arc::new(deck.model.system.clone());
        let symbolic = system.symbolic().map_err(BuildError::Model)?;
        // The factor's size is known before any numeric work: refuse what
        // would not fit, with the numbers and the keys to change.
        let entries = symbolic.factor_entries();
        let gb = entries as f64 * 8.0 / 1e9;
        if gb > mesh.max_factor_gb {
            return Err(BuildError::Invalid(vec![ParamError {
                key: "bridge.shell.element_size_m".into(),
                value: interfaces::validation::number(mesh.element_size_m),
                allowed: format!(
                    "the mesh has {} free DOFs and its sparse factor would take {:.2} GB ({entries} entries), more than bridge.shell.max_factor_gb = {}; use larger elements or raise the limit",
                    system.n, gb, mesh.max_factor_gb
                ),
            }]));
        }
        tracing::info!(
            "shell deck: {} nodes, {} shells, {} DOFs, factor {:.2} GB",
            deck.model.nodes.len(),
            deck.model.shells.len(),
            system.n,
            gb
        );
        let horizontal = mesh
            .horizontal_wheel_forces
            .unwrap_or(deck.radius_m.is_some());
        Ok(Self {
            deck,
            system,
            symbolic,
            warnings,
            build_s: t0.elapsed().as_secs_f64(),
            horizontal,
            kinv: Mutex::new(None),
            modal: Mutex::new(Vec::new()),
        })
    }

    fn k_factor(&self) -> Result<Factor, BuildError> {
        Factor::of_combination(&self.system, &self.symbolic, 1.0, 0.0, "K")
            .map_err(BuildError::Model)
    }

    /// Influence columns `K⁻¹` at the deck DOFs (shared by static slaves).
    fn kinv(&self) -> Result<Arc<Mutex<Flexibility>>, BuildError> {
        let mut g = self.kinv.lock().expect("kinv lock");
        if let Some(f) = &*g {
            return Ok(f.clone());
        }
        let mut flex = Flexibility::new(
            self.k_factor()?,
            deck_domain(&self.deck, self.horizontal),
            None,
        );
        let t0 = Instant::now();
        flex.fill();
        tracing::info!(
            "shell deck: {} influence columns K⁻¹ in {:.1} s",
            flex.computed,
            t0.elapsed().as_secs_f64()
        );
        let f = Arc::new(Mutex::new(flex));
        *g = Some(f.clone());
        Ok(f)
    }

    /// The modes of a request (computed once).
    fn modes(&self, request: Request) -> Result<Arc<ModalSet>, BuildError> {
        let key = format!("{:?}", request);
        let mut g = self.modal.lock().expect("modal lock");
        if let Some((_, m)) = g.iter().find(|(k, _)| *k == key) {
            return Ok(m.clone());
        }
        let t0 = Instant::now();
        tracing::info!(
            "shell deck: eigen-solve of {} DOFs ({})",
            self.system.n,
            match request.max_hz {
                Some(f) => format!("every mode below {f} Hz, at most {}", request.count),
                None => format!("lowest {}", request.count),
            }
        );
        let modes = eigen::solve(&self.system, &self.symbolic, 0.0, request)
            .map_err(|e| BuildError::Model(e.to_string()))?;
        let n = self.system.n;
        let count = modes.lambda.len();
        let shapes: Vec<Vec<f64>> = (0..count)
            .map(|j| modes.shapes.col(j).iter().copied().collect())
            .collect();
        let basis = Arc::new(Basis::from_columns(n, &shapes));
        let omega: Vec<f64> = modes.lambda.iter().map(|l| l.max(0.0).sqrt()).collect();
        // Mass diagonal for the labels.
        let pat = &self.system.pattern;
        let mut m_diag = vec![0.0; n];
        for j in 0..n {
            if let Some(p) = pat.position(j, j) {
                m_diag[j] = self.system.m()[p];
            }
        }
        let labels = shapes
            .iter()
            .map(|s| ShellModeMix::of(&self.deck, s, &m_diag).label())
            .collect();
        let inv_w2 = omega.iter().map(|w| 1.0 / (w * w)).collect();
        // Every column now: the step path never solves.
        let mut flex = Flexibility::new(
            self.k_factor()?,
            deck_domain(&self.deck, self.horizontal),
            Some((basis.clone(), inv_w2)),
        );
        flex.fill();
        let flex = Arc::new(Mutex::new(flex));
        let set = Arc::new(ModalSet {
            omega,
            basis,
            max_residual: modes.residuals.iter().fold(0.0, |a: f64, b| a.max(*b)),
            labels,
            flex,
            solve_s: t0.elapsed().as_secs_f64(),
        });
        tracing::info!(
            "shell deck: {count} modes in {:.1} s ({} solves, {} restarts), largest residual {:.1e}",
            set.solve_s,
            modes.solves,
            modes.restarts,
            set.max_residual
        );
        g.push((key, set.clone()));
        Ok(set)
    }
}

/// The prepared bridge of `p` (from the process-wide cache).
pub fn prepare(p: &BridgeParams, base_dir: Option<&str>) -> Result<Arc<Prepared>, BuildError> {
    // The model does not depend on the solver keys.
    let mut key_params = p.clone();
    key_params.solver = BridgeSolver::Modal;
    key_params.damping_ratio = 0.0;
    key_params.modes = 0;
    key_params.static_correction = true;
    let mut mesh = p.shell.clone().unwrap_or_default();
    let (fmax, nmax) = (mesh.max_frequency_hz, mesh.max_modes);
    mesh.max_frequency_hz = 0.0;
    mesh.max_modes = 0;
    key_params.shell = Some(mesh.clone());
    let key = format!(
        "shell:{}:{}",
        serde_json::to_string(&key_params).expect("parameters serialise"),
        base_dir.unwrap_or("")
    );
    mesh.max_frequency_hz = fmax;
    mesh.max_modes = nmax;
    crate::cache::get_or_insert(&key, || Prepared::build(p, &mesh))
}

/// What an output point evaluates.
#[derive(Clone, Debug)]
struct PointPlan {
    functional: Functional,
    /// 0 value, 1 rate, 2 acceleration.
    what: u8,
    /// The unit downward load at the point's plan position (static fraction).
    load: Functional,
}

const QUANTITIES: [(&str, &str, &str); 10] = [
    ("deflection", "m", "downward positive"),
    ("velocity", "mps", "downward positive"),
    ("acceleration", "mps2", "downward positive"),
    ("strain_longitudinal", "", "tension positive"),
    ("strain_transverse", "", "tension positive"),
    (
        "moment_longitudinal",
        "Nmpm",
        "sagging positive (tension at the bottom face)",
    ),
    (
        "moment_transverse",
        "Nmpm",
        "sagging positive (tension at the bottom face)",
    ),
    ("lateral_deflection", "m", "positive left"),
    ("lateral_velocity", "mps", "positive left"),
    ("lateral_acceleration", "mps2", "positive left"),
];

/// First of the lateral quantities in [`QUANTITIES`].
const LATERAL: usize = 7;

/// Resolves the output points on a shell deck (errors name
/// `output.points[i].…`).
fn resolve_points(
    points: &[OutputPoint],
    deck: &ShellDeck,
) -> Result<(Vec<PointPlan>, Vec<PointDescription>), Vec<ParamError>> {
    let mut e = Vec::new();
    if points.len() > MAX_POINTS {
        e.push(ParamError {
            key: "output.points".into(),
            value: format!("{} points", points.len()),
            allowed: format!("at most {MAX_POINTS}"),
        });
    }
    let length = deck.stations_m[deck.stations_m.len() - 1];
    let mut plans = Vec::new();
    let mut desc = Vec::new();
    for (i, p) in points.iter().enumerate() {
        let key = |k: &str| format!("output.points[{i}].{k}");
        let ok_name = !p.name.is_empty()
            && p.name
                .chars()
                .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-');
        if !ok_name {
            e.push(ParamError {
                key: key("name"),
                value: format!("{:?}", p.name),
                allowed: "letters, digits, `_` or `-` (it names history.csv columns)".into(),
            });
        }
        if points[..i]
            .iter()
            .any(|q| q.name == p.name && q.quantity == p.quantity)
        {
            e.push(ParamError {
                key: format!("output.points[{i}]"),
                value: format!("{} {}", p.name, p.quantity),
                allowed: "each name and quantity once".into(),
            });
        }
        let Some(q) = QUANTITIES.iter().position(|(n, _, _)| *n == p.quantity) else {
            e.push(ParamError {
                key: key("quantity"),
                value: format!("{:?}", p.quantity),
                allowed: format!(
                    "a shell deck reports {}",
                    QUANTITIES.map(|q| q.0).join(", ")
                ),
            });
            continue;
        };
        let station = match p.station(i, length) {
            Ok(x) => x,
            Err(err) => {
                e.push(err);
                continue;
            }
        };
        let surface = p.surface.as_deref().unwrap_or("mid");
        let (plate, z): (&Surface, f64) = match surface {
            "top" | "bottom" | "mid" => {
                let t = deck.deck.thickness_m;
                (
                    &deck.deck,
                    match surface {
                        "top" => t / 2.0,
                        "bottom" => -t / 2.0,
                        _ => 0.0,
                    },
                )
            }
            "soffit" => match &deck.bottom {
                Some((b, _)) => (b, -b.thickness_m / 2.0),
                None => {
                    e.push(ParamError {
                        key: key("surface"),
                        value: "\"soffit\"".into(),
                        allowed: "only a box girder has a soffit (its bottom slab); top, bottom or mid of the deck slab".into(),
                    });
                    continue;
                }
            },
            other => {
                e.push(ParamError {
                    key: key("surface"),
                    value: format!("{other:?}"),
                    allowed: "top, bottom or mid (of the deck slab; default mid), or soffit (of a box's bottom slab)".into(),
                });
                continue;
            }
        };
        let (lo, hi) = (plate.lines_m[0], plate.lines_m[plate.lines_m.len() - 1]);
        if !(p.offset_m.is_finite() && p.offset_m >= lo - 1e-9 && p.offset_m <= hi + 1e-9) {
            e.push(ParamError {
                key: key("offset_m"),
                value: interfaces::validation::number(p.offset_m),
                allowed: format!(
                    "off the {}: must be within [{}, {}] m",
                    if surface == "soffit" {
                        "bottom slab"
                    } else {
                        "deck"
                    },
                    interfaces::validation::number(lo),
                    interfaces::validation::number(hi)
                ),
            });
            continue;
        }
        let at: Vec<SurfacePoint> = plate.around(&deck.stations_m, station, p.offset_m);
        let field = match q {
            0..=2 => Field::Vertical,
            3 => Field::StrainLongitudinal,
            4 => Field::StrainTransverse,
            5 => Field::MomentLongitudinal,
            6 => Field::MomentTransverse,
            _ => Field::Lateral,
        };
        if (3..LATERAL).contains(&q) {
            // A local quantity needs elements small against the slab's span
            // between webs or girders (and against a tyre patch).
            let span = deck_span(deck);
            let limit = (span / 8.0).min(1.0);
            if deck.element_size_m > limit + 1e-12 {
                e.push(ParamError {
                    key: "bridge.shell.element_size_m".into(),
                    value: interfaces::validation::number(deck.element_size_m),
                    allowed: format!(
                        "output.points[{i}] ({}) needs elements of at most {} m (1/8 of the {} m slab span between webs or girders, and 1 m)",
                        p.quantity,
                        interfaces::validation::number(limit),
                        interfaces::validation::number(span)
                    ),
                });
                continue;
            }
        }
        let mut functional = deck.functional(&at, field, z, station);
        let sign = if field == Field::Vertical { -1.0 } else { 1.0 };
        if sign < 0.0 {
            functional.iter_mut().for_each(|x| x.1 = -x.1);
        }
        // The static fraction of a lateral quantity: under a unit lateral
        // load at the point itself.
        let lateral_load = (q >= LATERAL).then(|| functional.clone());
        let load = deck
            .deck
            .locate(
                &deck.stations_m,
                station,
                p.offset_m.clamp(
                    deck.deck.lines_m[0],
                    *deck.deck.lines_m.last().expect("lines"),
                ),
            )
            .map_or_else(Vec::new, |sp| {
                let (w, _) = deck.vertical_weights(&sp);
                w.iter()
                    .filter(|(d, v)| *d != crate::shell::model::FIXED && *v != 0.0)
                    .map(|&(d, v)| (d, -v))
                    .collect()
            });
        let load = lateral_load.unwrap_or(load);
        plans.push(PointPlan {
            functional,
            what: match q {
                0..=2 => q as u8,
                _ if q >= LATERAL => (q - LATERAL) as u8,
                _ => 0,
            },
            load,
        });
        desc.push(PointDescription {
            name: p.name.clone(),
            quantity: p.quantity.clone(),
            unit: QUANTITIES[q].1.into(),
            sign: QUANTITIES[q].2.into(),
            static_fraction_of_kept_modes: None,
        });
    }
    if e.is_empty() {
        Ok((plans, desc))
    } else {
        Err(e)
    }
}

/// The deck slab's largest span between webs or girders, m.
fn deck_span(deck: &ShellDeck) -> f64 {
    let ys: Vec<f64> = match deck.kind {
        DeckKind::BoxGirder => deck
            .web_lines
            .iter()
            .map(|&j| deck.deck.lines_m[j])
            .collect(),
        DeckKind::SlabOnGirder => deck.lines_m.clone(),
    };
    ys.windows(2)
        .map(|w| w[1] - w[0])
        .fold(0.0, f64::max)
        .max(deck.deck_width_m / 4.0)
}

/// A shell deck bridge slave.
#[derive(Debug)]
pub struct ShellBridge {
    info: BridgeDescription,
    lifecycle: Lifecycle,
    prepared: Arc<Prepared>,
    modal: Option<Arc<ModalSet>>,
    integrator: Integrator,
    lane_factor: f64,
    loads: ContactLoads,
    monitors: Vec<(FixedId, FixedId)>,
    reactions: Vec<FixedId>,
    points: Vec<(FixedId, u8)>,
    /// Wheel forces over their patch cells (`wheel_load = "patch-pressure"`).
    pressure: bool,
}

/// 3-point Gauss rule on [−1/2, 1/2]: (position, weight).
const GAUSS3: [(f64, f64); 3] = [
    (-0.387_298_334_620_741_7, 5.0 / 18.0),
    (0.0, 8.0 / 18.0),
    (0.387_298_334_620_741_7, 5.0 / 18.0),
];

/// The samples `(s, y, weight)` of contact point `p` (station from the lane
/// position): the point itself, or the 3 × 3 Gauss points of its patch cell.
fn contact_samples(
    p: &interfaces::ContactPoint,
    lane_factor: f64,
    pressure: bool,
) -> ([(f64, f64, f64); 9], usize) {
    // On the stack: this runs for every contact every iteration.
    let (s, y) = (p.x_m * lane_factor, p.y_m);
    let [cx, cy] = p.cell_m;
    let mut out = [(s, y, 1.0); 9];
    if !pressure || (cx <= 0.0 && cy <= 0.0) {
        return (out, 1);
    }
    for (i, (a, wa)) in GAUSS3.into_iter().enumerate() {
        for (j, (b, wb)) in GAUSS3.into_iter().enumerate() {
            out[3 * i + j] = (s + a * cx * lane_factor, y + b * cy, wa * wb);
        }
    }
    (out, 9)
}

impl ShellBridge {
    /// Instantiates the bridge.
    pub fn new(config: &BridgeConfig) -> Result<Self, BuildError> {
        Self::with_setup(&BridgeSetup::parse(config)?, config)
    }

    fn description(
        prep: &Prepared,
        setup: &BridgeSetup,
        config: &BridgeConfig,
        points: Vec<PointDescription>,
    ) -> Result<BridgeDescription, BuildError> {
        let deck = &prep.deck;
        let lines = deck.lines_m.len();
        let monitors: Vec<(f64, usize)> = config
            .monitors_m
            .iter()
            .flat_map(|&s| (0..lines).map(move |g| (s, g)))
            .collect();
        if monitors.len() > MAX_MONITORS {
            return Err(BuildError::TooManyMonitors(monitors.len()));
        }
        if deck.supports_m.len() > MAX_MONITORS {
            return Err(BuildError::Model(format!(
                "{} support lines; at most {MAX_MONITORS} reactions are reported",
                deck.supports_m.len()
            )));
        }
        let length_m = deck.stations_m[deck.stations_m.len() - 1];
        let m = &deck.model;
        Ok(BridgeDescription {
            points,
            model: match deck.kind {
                DeckKind::BoxGirder => "box-girder-shell".into(),
                DeckKind::SlabOnGirder => "slab-on-girder-shell".into(),
            },
            length_m,
            supports_m: deck.supports_m.clone(),
            dofs: m.n_free,
            frequencies_hz: Vec::new(),
            monitors_m: monitors.iter().map(|m| m.0).collect(),
            monitor_lines: monitors.iter().map(|m| m.1).collect(),
            line_offsets_m: deck.lines_m.clone(),
            mode_types: Vec::new(),
            radius_m: deck.radius_m,
            deck_width_m: Some(deck.deck_width_m),
            path_length_m: deck
                .radius_m
                .map_or(length_m, |r| length_m * (r - config.lane_offset_m) / r),
            tables: setup.tables.clone(),
            mesh: Some(format!(
                "{} nodes, {} shell elements (≤ {} m), {} frame members, {} free DOFs, factor {:.3} GB",
                m.nodes.len(),
                m.shells.len(),
                deck.element_size_m,
                m.beams.len(),
                m.n_free,
                prep.symbolic.factor_entries() as f64 * 8e-9
            )),
            // Horizontal wheel forces on the slab's top face, its
            // horizontal motion and rotation answered (unless switched off).
            contact_interface: interfaces::ContactInterface {
                lateral_force: prep.horizontal,
                longitudinal_force: prep.horizontal,
                lateral_motion: prep.horizontal,
                rotation: prep.horizontal,
            },
            // Stepped throughout (no at-rest shortcut in this model yet).
            rests_until_loaded: false,
        })
    }

    /// The description without the eigen-solve.
    pub fn describe(
        setup: &BridgeSetup,
        config: &BridgeConfig,
    ) -> Result<BridgeDescription, BuildError> {
        let prep = prepare(&setup.params, config.base_dir.as_deref())?;
        let (_, points) =
            resolve_points(&config.points, &prep.deck).map_err(BuildError::Invalid)?;
        Self::description(&prep, setup, config, points)
    }

    /// Instantiates the bridge of `setup`.
    pub fn with_setup(setup: &BridgeSetup, config: &BridgeConfig) -> Result<Self, BuildError> {
        let p = &setup.params;
        let prep = prepare(p, config.base_dir.as_deref())?;
        for w in &prep.warnings {
            tracing::warn!("{w}");
        }
        let (plans, mut point_info) =
            resolve_points(&config.points, &prep.deck).map_err(BuildError::Invalid)?;
        let mut info = Self::description(&prep, setup, config, Vec::new())?;
        let mesh = p.shell.clone().unwrap_or_default();
        let n = prep.system.n;
        let empty = || {
            Arc::new(Basis {
                n,
                modes: 0,
                rows: Vec::new(),
            })
        };
        let (modal, mut integrator) = match p.solver {
            BridgeSolver::Modal => {
                let set = prep.modes(Request::below(mesh.max_frequency_hz, mesh.max_modes))?;
                let flex = p.static_correction.then(|| Flex::Columns(set.flex.clone()));
                let it = Integrator::modal(
                    set.omega.clone(),
                    vec![p.damping_ratio; set.omega.len()],
                    set.basis.clone(),
                    flex,
                    false,
                );
                (Some(set), it)
            }
            BridgeSolver::Direct => {
                let set = prep.modes(Request::lowest(2))?;
                let (alpha, beta) = rayleigh(set.omega[0], set.omega[1], p.damping_ratio);
                let it = Integrator::direct(prep.system.clone(), alpha, beta)
                    .map_err(BuildError::Model)?;
                (Some(set), it)
            }
            BridgeSolver::Static => {
                let flex = Flex::Columns(prep.kinv()?);
                (
                    None,
                    Integrator::modal(Vec::new(), Vec::new(), empty(), Some(flex), false),
                )
            }
        };
        let deck = &prep.deck;
        let monitors = config
            .monitors_m
            .iter()
            .flat_map(|&s| (0..deck.lines_m.len()).map(move |g| (s, g)))
            .map(|(s, g)| {
                let mut w = deck.line_deflection(g, s);
                w.iter_mut().for_each(|x| x.1 = -x.1);
                (
                    integrator.register(w),
                    integrator.register(deck.line_moment(g, s)),
                )
            })
            .collect();
        let reactions = deck
            .model
            .reaction_rows
            .iter()
            .map(|row| integrator.register(row.clone()))
            .collect();
        let mut points = Vec::new();
        for (k, plan) in plans.iter().enumerate() {
            let id = integrator.register(plan.functional.clone());
            if let Some((modal, total)) = integrator.static_split(id, &plan.load) {
                if total != 0.0 {
                    point_info[k].static_fraction_of_kept_modes = Some(modal / total);
                }
            }
            points.push((id, plan.what));
        }
        info.points = point_info;
        if let Some(set) = &modal {
            if p.solver == BridgeSolver::Modal {
                info.frequencies_hz = set
                    .omega
                    .iter()
                    .map(|w| w / (2.0 * std::f64::consts::PI))
                    .collect();
                info.mode_types = set.labels.clone();
                if let Some(m) = &mut info.mesh {
                    m.push_str(&format!(
                        "; {} modes below {} Hz (eigen-solve {:.1} s, largest residual {:.1e})",
                        set.omega.len(),
                        mesh.max_frequency_hz,
                        set.solve_s,
                        set.max_residual
                    ));
                }
            } else {
                info.frequencies_hz = set
                    .omega
                    .iter()
                    .map(|w| w / (2.0 * std::f64::consts::PI))
                    .collect();
                info.mode_types = set.labels.clone();
            }
        }
        let lane_factor = deck
            .radius_m
            .map_or(1.0, |r| r / (r - config.lane_offset_m));
        Ok(Self {
            info,
            lifecycle: Lifecycle::default(),
            modal,
            integrator,
            lane_factor,
            loads: ContactLoads::default(),
            monitors,
            reactions,
            points,
            prepared: prep,
            pressure: mesh.wheel_load == crate::shell::params::WheelLoad::PatchPressure,
        })
    }

    /// The generated deck.
    #[must_use]
    pub fn deck(&self) -> &ShellDeck {
        &self.prepared.deck
    }

    /// The modal model on the deck surface grid (modal solver): the deck
    /// lines × stations with `w` and the rotations (`θt = ∂w/∂y`,
    /// `θn = −∂w/∂s`) of every kept mode, and the deck slab's surface strains
    /// at every node (top and bottom face, longitudinal and transverse,
    /// tension positive: exactly what an output point `strain_longitudinal`
    /// / `strain_transverse` at that node and surface reads, the mean over
    /// the elements meeting there) — what `vbi modes --export` writes.
    #[must_use]
    pub fn modal_deck(&self) -> Option<crate::imported::ModalDeck> {
        let set = self.modal.as_ref()?;
        if !self.integrator.is_modal() {
            return None;
        }
        let deck = &self.prepared.deck;
        let m = &deck.model;
        let ns = deck.stations_m.len();
        let nl = deck.deck.lines_m.len();
        let (_, zeta) = self.integrator.modal_parameters()?;
        let shapes = (0..set.omega.len())
            .map(|j| {
                let mut q = vec![0.0; 3 * nl * ns];
                for line in 0..nl {
                    for k in 0..ns {
                        let node = deck.deck.nodes[line * ns + k];
                        let at = |i: usize| match m.dof(node, i) {
                            crate::shell::model::FIXED => 0.0,
                            f => set.basis.row(f)[j],
                        };
                        let g = line * ns + k;
                        // Node frame (tangent, left normal, up): θt = rotation
                        // about the tangent, θn about the left normal.
                        q[3 * g + crate::deck::W] = at(2);
                        q[3 * g + crate::deck::TWIST] = at(3);
                        q[3 * g + crate::deck::ROT_N] = at(4);
                    }
                }
                q
            })
            .collect();
        // Modal strains ψⱼ = cᵀφⱼ of each node's output-point functional c.
        let t = deck.deck.thickness_m;
        let mut strains: [Option<Vec<Vec<f64>>>; 4] = Default::default();
        for c in crate::imported::StrainComponent::ALL {
            use crate::imported::StrainComponent as C;
            let (field, z) = match c {
                C::LongitudinalTop => (Field::StrainLongitudinal, t / 2.0),
                C::LongitudinalBottom => (Field::StrainLongitudinal, -t / 2.0),
                C::TransverseTop => (Field::StrainTransverse, t / 2.0),
                C::TransverseBottom => (Field::StrainTransverse, -t / 2.0),
            };
            let mut per_mode = vec![vec![0.0; nl * ns]; set.omega.len()];
            for line in 0..nl {
                for (k, &s) in deck.stations_m.iter().enumerate() {
                    let at = deck
                        .deck
                        .around(&deck.stations_m, s, deck.deck.lines_m[line]);
                    let psi = set.basis.project(&deck.functional(&at, field, z, s));
                    for (j, v) in psi.into_iter().enumerate() {
                        per_mode[j][line * ns + k] = v;
                    }
                }
            }
            strains[c as usize] = Some(per_mode);
        }
        Some(crate::imported::ModalDeck {
            grid: crate::deck::DeckGrid {
                stations_m: deck.stations_m.clone(),
                offsets_m: deck.deck.lines_m.clone(),
                radius_m: deck.radius_m,
            },
            supports_m: deck.supports_m.clone(),
            frequencies_hz: set
                .omega
                .iter()
                .map(|w| w / (2.0 * std::f64::consts::PI))
                .collect(),
            damping: zeta.iter().map(|&z| Some(z)).collect(),
            shapes,
            strains,
            source: format!("vbi {} ({} DOFs)", self.info.model, self.info.dofs),
        })
    }

    /// The modes (modal and direct solvers).
    #[must_use]
    pub fn modal_set(&self) -> Option<&ModalSet> {
        self.modal.as_deref()
    }

    fn assemble_loads(&mut self) {
        let deck = &self.prepared.deck;
        let loads = self.integrator.loads();
        loads.clear();
        for i in 0..self.loads.count as usize {
            let (p, f) = (self.loads.points[i], self.loads.force_down_n[i]);
            let (fl, fx) = if self.prepared.horizontal {
                (
                    self.loads.force_lateral_n[i],
                    self.loads.force_longitudinal_n[i],
                )
            } else {
                (0.0, 0.0)
            };
            let (samples, n) = contact_samples(&p, self.lane_factor, self.pressure);
            for &(s, y, share) in &samples[..n] {
                if let Some(sp) = deck.deck.locate(&deck.stations_m, s, y) {
                    let (w, _) = deck.vertical_weights(&sp);
                    for (d, v) in w {
                        if d != crate::shell::model::FIXED {
                            loads.add(d, -f * share * v);
                        }
                    }
                    if fl == 0.0 && fx == 0.0 {
                        continue;
                    }
                    let at = deck.in_plane_weights(&sp);
                    for (list, force) in [(&at.lateral, fl), (&at.longitudinal, fx)] {
                        for &(d, v, _) in list {
                            if d != crate::shell::model::FIXED {
                                loads.add(d, force * share * v);
                            }
                        }
                    }
                }
            }
        }
    }
}

impl CoSimSlave for ShellBridge {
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
        let prep = self.prepared.clone();
        let deck = &prep.deck;
        for i in 0..self.loads.count as usize {
            let p = self.loads.points[i];
            // The cell's mean motion (the transpose of the load spreading);
            // a sample off the deck moves 0.
            let (mut u, mut ud, mut slope) = (0.0, 0.0, 0.0);
            let (mut lat, mut lat_rate, mut rot) = (0.0, 0.0, 0.0);
            let sdot = p.vx_mps * self.lane_factor;
            let mut on_deck = false;
            let (samples, n) = contact_samples(&p, self.lane_factor, self.pressure);
            for &(s, y, share) in &samples[..n] {
                if let Some(sp) = deck.deck.locate(&deck.stations_m, s, y) {
                    on_deck = true;
                    let (w, dw) = deck.vertical_weights(&sp);
                    for k in 0..4 {
                        let d = w[k].0;
                        if d != crate::shell::model::FIXED {
                            let (a, b, _) = self.integrator.at(d);
                            u += share * w[k].1 * a;
                            ud += share * w[k].1 * b;
                            slope += share * dw[k] * a;
                        }
                    }
                    if self.prepared.horizontal {
                        let at = deck.in_plane_weights(&sp);
                        for &(d, w, dw) in &at.lateral {
                            if d != crate::shell::model::FIXED {
                                let (a, b, _) = self.integrator.at(d);
                                lat += share * w * a;
                                lat_rate += share * (w * b + sdot * dw * a);
                            }
                        }
                        for &(d, w) in &at.rotation {
                            if d != crate::shell::model::FIXED {
                                rot += share * w * self.integrator.at(d).0;
                            }
                        }
                    }
                }
            }
            out.lateral_deflection_m[i] = lat;
            out.lateral_deflection_rate_mps[i] = lat_rate;
            out.rotation_rad[i] = rot;
            if on_deck {
                out.deflection_m[i] = -u;
                out.deflection_rate_mps[i] = -(ud + sdot * slope);
            } else {
                out.deflection_m[i] = 0.0;
                out.deflection_rate_mps[i] = 0.0;
            }
        }
        out.monitor_count = self.monitors.len() as u32;
        for (j, &(w, m)) in self.monitors.iter().enumerate() {
            out.monitor_deflection_m[j] = self.integrator.fixed(w).0;
            out.monitor_moment_nm[j] = self.integrator.fixed(m).0;
            out.monitor_torque_nm[j] = 0.0;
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
