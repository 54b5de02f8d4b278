//! The vehicle as a co-simulation slave ([`interfaces::VehicleSlave`]).

use interfaces::newmark::Newmark;
use interfaces::{
    BuildFailure, Checkpoint, CoSimSlave, ContactInterface, ContactLayout, ContactLoads,
    DeckResponse, InterfaceData, Lifecycle, SlaveError, SlaveState, StepOutcome, Ticks,
    VehicleConfig, VehicleDescription, VehicleMode, MAX_CONTACTS,
};
use nalgebra::{Cholesky, DMatrix, DVector, Dyn};

use crate::lateral::{Kinematics, SteerLaw, TyreState};
use crate::model::LinearVehicle;
use crate::params::{LateralOptions, VehicleModel};
use crate::road::{build_road, Road};
use crate::setup::VehicleSetup;
use crate::turn::{self, Statics};

/// Failure to build a vehicle from its parameters.
#[derive(thiserror::Error, Debug)]
pub enum BuildError {
    /// A parameter is out of range.
    #[error("invalid vehicle parameters: {}", .0.iter().map(ToString::to_string).collect::<Vec<_>>().join("; "))]
    Invalid(Vec<interfaces::ParamError>),
    /// Too many contact points for the interface.
    #[error("the vehicle has {0} contact points; the interface carries at most {MAX_CONTACTS}")]
    TooManyContacts(usize),
    /// The mass matrix is singular.
    #[error("vehicle mass matrix is not positive definite")]
    SingularMass,
    /// The road could not be built.
    #[error(transparent)]
    Road(#[from] crate::road::RoadError),
    /// An FMU vehicle could not be loaded (names what is wrong).
    #[error("{0}")]
    Fmu(String),
}

impl From<BuildError> for BuildFailure {
    fn from(e: BuildError) -> Self {
        match e {
            BuildError::Invalid(errors) => BuildFailure {
                message: "invalid vehicle parameters".into(),
                errors,
            },
            other => BuildFailure {
                message: other.to_string(),
                errors: Vec::new(),
            },
        }
    }
}

/// A complete copy of a [`BuiltinVehicle`]'s dynamic state, for any number of
/// saved states (the FMU's `fmi3GetFMUState`) and for serialisation.
#[derive(Clone, Debug, PartialEq)]
pub struct VehicleSnapshot {
    state: State,
    deck_w: Vec<f64>,
    deck_rate: Vec<f64>,
    deck_lateral_rate: Vec<f64>,
    deck_rotation: Vec<f64>,
}

impl VehicleSnapshot {
    /// Little-endian bytes: tick; the vertical DOF, contact, lateral DOF and
    /// tyre counts; z, ż, z̈; the active set; the deck inputs (deflection,
    /// rate, lateral rate, rotation); the lateral q, q̇, q̈; the tyre loads.
    #[must_use]
    pub fn to_bytes(&self) -> Vec<u8> {
        let s = &self.state;
        let mut b = Vec::new();
        b.extend_from_slice(&s.tick.0.to_le_bytes());
        for n in [s.z.len(), s.active.len(), s.lq.len(), s.tyre_fz.len()] {
            b.extend_from_slice(&(n as u64).to_le_bytes());
        }
        for v in s.z.iter().chain(s.zd.iter()).chain(s.zdd.iter()) {
            b.extend_from_slice(&v.to_le_bytes());
        }
        b.extend(s.active.iter().map(|&a| u8::from(a)));
        for v in self
            .deck_w
            .iter()
            .chain(&self.deck_rate)
            .chain(&self.deck_lateral_rate)
            .chain(&self.deck_rotation)
            .chain(s.lq.iter())
            .chain(s.lqd.iter())
            .chain(s.lqdd.iter())
            .chain(&s.tyre_fz)
        {
            b.extend_from_slice(&v.to_le_bytes());
        }
        b
    }

    /// Inverse of [`VehicleSnapshot::to_bytes`]; `None` if malformed.
    #[must_use]
    pub fn from_bytes(b: &[u8]) -> Option<Self> {
        let word = |at: usize| -> Option<u64> {
            Some(u64::from_le_bytes(b.get(at..at + 8)?.try_into().ok()?))
        };
        let tick = word(0)?;
        let n = usize::try_from(word(8)?).ok()?;
        let m = usize::try_from(word(16)?).ok()?;
        let l = usize::try_from(word(24)?).ok()?;
        let t = usize::try_from(word(32)?).ok()?;
        let floats = n
            .checked_mul(3)?
            .checked_add(m.checked_mul(4)?)?
            .checked_add(l.checked_mul(3)?)?
            .checked_add(t)?;
        let expected = floats.checked_mul(8)?.checked_add(m)?.checked_add(40)?;
        if b.len() != expected {
            return None;
        }
        let f = |at: usize| f64::from_le_bytes(b[at..at + 8].try_into().expect("8 bytes"));
        let mut at = 40;
        let mut take = |k: usize| -> Vec<f64> {
            let v = (0..k).map(|i| f(at + 8 * i)).collect();
            at += 8 * k;
            v
        };
        let z = DVector::from_vec(take(n));
        let zd = DVector::from_vec(take(n));
        let zdd = DVector::from_vec(take(n));
        let a0 = 40 + 24 * n;
        let active = b[a0..a0 + m].iter().map(|&x| x != 0).collect();
        let mut at = a0 + m;
        let mut take = |k: usize| -> Vec<f64> {
            let v = (0..k).map(|i| f(at + 8 * i)).collect();
            at += 8 * k;
            v
        };
        let deck_w = take(m);
        let deck_rate = take(m);
        let deck_lateral_rate = take(m);
        let deck_rotation = take(m);
        let lq = DVector::from_vec(take(l));
        let lqd = DVector::from_vec(take(l));
        let lqdd = DVector::from_vec(take(l));
        let tyre_fz = take(t);
        Some(Self {
            state: State {
                tick: Ticks(tick),
                z,
                zd,
                zdd,
                active,
                lq,
                lqd,
                lqdd,
                tyre_fz,
            },
            deck_w,
            deck_rate,
            deck_lateral_rate,
            deck_rotation,
        })
    }
}

#[derive(Debug, PartialEq)]
struct State {
    tick: Ticks,
    z: DVector<f64>,
    zd: DVector<f64>,
    zdd: DVector<f64>,
    /// Which contact points touch the deck (all, without separation).
    active: Vec<bool>,
    /// Lateral reduced coordinates, rates and accelerations (empty without
    /// lateral dynamics).
    lq: DVector<f64>,
    lqd: DVector<f64>,
    lqdd: DVector<f64>,
    /// Normal load per tyre at the state's time, N (the tyres' F_z).
    tyre_fz: Vec<f64>,
}

impl Clone for State {
    fn clone(&self) -> Self {
        Self {
            tick: self.tick,
            z: self.z.clone(),
            zd: self.zd.clone(),
            zdd: self.zdd.clone(),
            active: self.active.clone(),
            lq: self.lq.clone(),
            lqd: self.lqd.clone(),
            lqdd: self.lqdd.clone(),
            tyre_fz: self.tyre_fz.clone(),
        }
    }

    /// Reuses the allocations (the checkpoint of every coupling iteration).
    fn clone_from(&mut self, s: &Self) {
        fn assign(dst: &mut DVector<f64>, src: &DVector<f64>) {
            if dst.len() == src.len() {
                dst.copy_from(src);
            } else {
                *dst = src.clone();
            }
        }
        self.tick = s.tick;
        assign(&mut self.z, &s.z);
        assign(&mut self.zd, &s.zd);
        assign(&mut self.zdd, &s.zdd);
        self.active.clone_from(&s.active);
        assign(&mut self.lq, &s.lq);
        assign(&mut self.lqd, &s.lqd);
        assign(&mut self.lqdd, &s.lqdd);
        self.tyre_fz.clone_from(&s.tyre_fz);
    }
}

/// A built-in linear vehicle driving at constant speed.
#[derive(Debug)]
pub struct BuiltinVehicle {
    info: VehicleDescription,
    lifecycle: Lifecycle,
    vehicle: LinearVehicle,
    config: VehicleConfig,
    /// Tyres carry no tension (`contact.separation`).
    separation: bool,
    road: Box<dyn Road>,
    k_tot: DMatrix<f64>,
    c_tot: DMatrix<f64>,
    m_chol: Option<Cholesky<f64, Dyn>>,
    factor: Option<(Ticks, Cholesky<f64, Dyn>)>,
    deck: DeckResponse,
    state: State,
    checkpoint: Checkpoint<State>,
    start: Ticks,
    /// Deck deflection under each contact at the start (default 0: the deck
    /// at rest and unloaded); the vehicle starts in equilibrium on `r − w₀`.
    initial_deflection: Vec<f64>,
    /// The run as the lateral model sees it (speed, curvature, cross-slope).
    kin: Kinematics,
    /// The driver's steer law at the run's speed.
    law: SteerLaw,
    /// Driver, friction, rolling resistance, seat.
    options: LateralOptions,
    /// Cross-slope angle, rad (positive falling to the left).
    slope: f64,
    /// `(1 − cos θ) g M r` on a cross-slope.
    slope_force: Option<DVector<f64>>,
    /// Contact points of each tyre.
    tyre_points: Vec<Vec<usize>>,
    /// Vertical forces of the load transfer at the initial state.
    initial_forces: Option<DVector<f64>>,
    /// The road `(r, r′)` under each wheel at `road_tick`: a step reads it
    /// for every pass of its active-set and load-transfer loops and every
    /// coupling iteration repeats the step, while it depends on the time
    /// only.
    road_tick: Option<Ticks>,
    road_under: Vec<(f64, f64)>,
    /// The step's work vectors, kept between steps so that a step of the
    /// vertical model allocates nothing (the same operations, the same bits).
    scratch: StepScratch,
    /// The lateral quantities of the outputs at rest, kept from the first
    /// call at rest (only the tyre forces are refreshed: they follow the
    /// loads); a third of a straight crossing's output cost otherwise.
    lateral_rest: Option<LateralOutputsState>,
}

/// What the lateral part of the outputs reads: the full coordinates
/// `(q_f, q̇_f, q̈_f)`, the tyres (slip, forces, steer), and the per-tyre
/// normal and longitudinal forces.
#[derive(Debug)]
struct LateralOutputsState {
    qf: DVector<f64>,
    qdf: DVector<f64>,
    qddf: DVector<f64>,
    tyres: TyreState,
    fz: Vec<f64>,
    fx: Vec<f64>,
}

/// Work vectors of [`BuiltinVehicle::do_step`]: the Newmark history terms,
/// a spare state `(z, ż, z̈)` the step solves into and swaps with the
/// state's, and the contact forces.
#[derive(Debug, Default)]
struct StepScratch {
    hm: DVector<f64>,
    hc: DVector<f64>,
    z: DVector<f64>,
    zd: DVector<f64>,
    zdd: DVector<f64>,
    active: Vec<bool>,
    /// The separation sweep's trial contact set.
    trial: Vec<bool>,
    /// The normal loads the lateral step runs at.
    fz: Vec<f64>,
    normal: Vec<f64>,
}

impl BuiltinVehicle {
    /// Instantiates the vehicle (FMI `instantiate`) on the road of its configuration.
    pub fn new(config: &VehicleConfig) -> Result<Self, BuildError> {
        let setup = VehicleSetup::parse(config)?;
        let road = build_road(&setup.road, config.path_m)?;
        Self::with_setup(config, &setup, road)
    }

    /// The description of a built-in vehicle and its assembled model.
    pub fn description_of(
        setup: &VehicleSetup,
        config: &VehicleConfig,
    ) -> Result<(VehicleDescription, LinearVehicle), BuildError> {
        if matches!(setup.model, VehicleModel::Fmu(_)) {
            return Err(BuildError::Fmu(
                "model = \"fmu\" is hosted by vehicle_proc::FmuVehicle, not BuiltinVehicle".into(),
            ));
        }
        let vehicle = LinearVehicle::assemble(
            &setup.model,
            config.gravity_mps2,
            &setup.contact,
            &setup.lateral.seat,
        );
        if vehicle.wheels.len() > MAX_CONTACTS {
            return Err(BuildError::TooManyContacts(vehicle.wheels.len()));
        }
        let mut contacts = vehicle
            .wheels
            .iter()
            .map(|w| ContactLayout {
                wheel_id: w.tyre as u32,
                cell_m: setup.contact.patch_cell_m(),
                axle: w.axle as u32,
                offset_x_m: w.offset_x_m,
                y_m: w.y_m + config.lane_offset_m,
                static_load_n: w.static_load_n,
                static_lateral_load_n: 0.0,
                static_longitudinal_load_n: 0.0,
                steady_turn_loads_n: None,
            })
            .collect::<Vec<_>>();
        let slope = slope_angle(setup);
        let mut lateral_limits = None;
        if let Some(lm) = &vehicle.lateral {
            let mu = setup.lateral.tyre_road_friction;
            let kappa = config.path.curvature_1pm;
            let g = config.gravity_mps2;
            let run = Kinematics::of_run(config.speed_mps, kappa, slope, g);
            let errors = turn::driver_check(lm, &run, &setup.lateral.driver);
            if !errors.is_empty() {
                return Err(BuildError::Invalid(errors));
            }
            let statics = Statics::new(&vehicle, slope, g).ok_or(BuildError::SingularMass)?;
            // The static reference: the vehicle at crawl speed on the lane
            // centreline (no centripetal acceleration; the slope's gravity).
            let crawl = Kinematics::of_run(0.0, kappa, slope, g);
            let flat = vec![0.0; vehicle.wheels.len()];
            let t = turn::steady_turn(lm, &statics, &crawl, None, &flat, mu, None).map_err(|f| {
                BuildError::Invalid(vec![interfaces::ParamError {
                    key: "road.cross_slope_pct".into(),
                    value: interfaces::validation::number(setup.road.cross_slope_pct),
                    allowed: format!(
                        "the vehicle cannot stand on this cross-slope at crawl speed (μ = {mu}): it {}",
                        turn::describe_failure(lm, &f)
                    ),
                }])
            })?;
            // Each contact's (down, lateral, longitudinal) force of a steady
            // turn, and the tyre offsets from the path of its body positions.
            let contact_forces = |t: &turn::Turn| {
                let qf = lm.full(&t.q, kappa);
                let fx = lm.longitudinal_forces(
                    &t.tyres,
                    &t.tyre_normal,
                    &qf,
                    setup.lateral.rolling_resistance,
                );
                vehicle
                    .wheels
                    .iter()
                    .enumerate()
                    .map(|(p, w)| {
                        let i = w.tyre;
                        let share = if t.tyre_normal[i] > 0.0 {
                            t.normal[p] / t.tyre_normal[i]
                        } else {
                            0.0
                        };
                        let (v, l) = resolve(t.normal[p], t.tyres.force[i] * share, slope);
                        ([v, l, -fx[i] * share], lm.tyre_offset(i, &qf, kappa))
                    })
                    .collect::<Vec<_>>()
            };
            for (c, ([v, l, x], dy)) in contacts.iter_mut().zip(contact_forces(&t)) {
                c.y_m += dy;
                c.static_load_n = v;
                c.static_lateral_load_n = l;
                c.static_longitudinal_load_n = x;
            }
            // The steady turn at the run speed (a speed it cannot hold is
            // refused at load, from the limits below): the reference of the
            // steady-turn IMs.
            if kappa != 0.0 {
                if let Ok(at_speed) = turn::steady_turn(lm, &statics, &run, None, &flat, mu, None) {
                    for (c, (f, _)) in contacts.iter_mut().zip(contact_forces(&at_speed)) {
                        c.steady_turn_loads_n = Some(f);
                    }
                }
            }
            lateral_limits = Some(turn::limits_kept(
                lm,
                &statics,
                &crawl,
                mu,
                setup.road.cross_slope_pct,
            ));
        }
        let modes = vehicle.modes();
        let lateral = vehicle.lateral.is_some();
        let info = VehicleDescription {
            model: vehicle.name.to_string(),
            dof_names: vehicle.dof_names.clone(),
            total_mass_kg: vehicle.total_mass_kg,
            static_axle_loads_n: vehicle.static_axle_loads(),
            wheelbase_m: contacts.iter().map(|c| -c.offset_x_m).fold(0.0, f64::max),
            contacts,
            frequencies_hz: vehicle.frequencies_hz(),
            modes: modes
                .into_iter()
                .map(|(frequency_hz, description)| VehicleMode {
                    frequency_hz,
                    description,
                })
                .collect(),
            can_save_state: true,
            can_vary_step: true,
            monitors: vehicle.monitors(),
            motion_monitors: vehicle.motion_monitors(),
            contact_interface: ContactInterface {
                lateral_force: lateral,
                longitudinal_force: lateral,
                lateral_motion: lateral,
                rotation: false,
            },
            lateral_dof_names: vehicle
                .lateral
                .as_ref()
                .map(|l| l.dof_names.clone())
                .unwrap_or_default(),
            lateral_limits,
            tables: setup.tables.clone(),
        };
        Ok((info, vehicle))
    }

    /// Instantiates the vehicle of `setup` on a given road profile, with the
    /// kinematics (speed, start, lane) of `config`.
    pub fn with_setup(
        config: &VehicleConfig,
        setup: &VehicleSetup,
        road: Box<dyn Road>,
    ) -> Result<Self, BuildError> {
        let (info, vehicle) = Self::description_of(setup, config)?;
        let (k_tot, c_tot) = vehicle.with_tyres();
        let m_chol = if vehicle.dofs() > 0 {
            Some(
                vehicle
                    .m
                    .clone()
                    .cholesky()
                    .ok_or(BuildError::SingularMass)?,
            )
        } else {
            None
        };
        let n = vehicle.dofs();
        let zero = DVector::zeros(n);
        let deck = DeckResponse {
            count: vehicle.wheels.len() as u32,
            ..DeckResponse::default()
        };
        let slope = slope_angle(setup);
        let kin = Kinematics::of_run(
            config.speed_mps,
            config.path.curvature_1pm,
            slope,
            config.gravity_mps2,
        );
        let mut law = vehicle
            .lateral
            .as_ref()
            .map(|l| l.steer_law(&kin, &setup.lateral.driver))
            .unwrap_or_default();
        // The feed-forward of the nonlinear (Fiala, load-transfer) steady turn
        // on the lane centreline of a flat road, where it exists: the
        // feedback is then idle in the steady turn on the lane (the linear
        // feed-forward alone leaves a steady offset where the tyres are no
        // longer linear).
        if let (Some(lm), true) = (&vehicle.lateral, setup.lateral.driver.feedforward) {
            let pushed = kin.field() != 0.0 || kin.curvature != 0.0;
            if pushed && setup.lateral.driver.model == crate::params::DriverModel::Preview {
                if let Some(statics) = Statics::new(&vehicle, slope, config.gravity_mps2) {
                    let flat = vec![0.0; vehicle.wheels.len()];
                    let mu = setup.lateral.tyre_road_friction;
                    if let Ok(t) = turn::steady_turn(lm, &statics, &kin, None, &flat, mu, None) {
                        let qf = lm.full(&t.q, kin.curvature);
                        law.c0 = t.tyres.steer - law.ce * qf[0] - law.cpsi * qf[1];
                    }
                }
            }
        }
        let nl = vehicle.lateral.as_ref().map_or(0, |l| l.dofs());
        let mut tyre_points = vec![Vec::new(); vehicle.tyres()];
        for (p, w) in vehicle.wheels.iter().enumerate() {
            tyre_points[w.tyre].push(p);
        }
        Ok(Self {
            info,
            lifecycle: Lifecycle::default(),
            config: config.clone(),
            separation: setup.contact.separation,
            road,
            k_tot,
            c_tot,
            m_chol,
            factor: None,
            deck,
            state: State {
                active: vec![true; vehicle.wheels.len()],
                tick: Ticks::ZERO,
                z: zero.clone(),
                zd: zero.clone(),
                zdd: zero,
                lq: DVector::zeros(nl),
                lqd: DVector::zeros(nl),
                lqdd: DVector::zeros(nl),
                tyre_fz: vec![0.0; vehicle.tyres()],
            },
            checkpoint: Checkpoint::default(),
            start: Ticks::ZERO,
            initial_deflection: vec![0.0; vehicle.wheels.len()],
            slope_force: turn::slope_force(&vehicle, slope, config.gravity_mps2),
            kin,
            law,
            options: setup.lateral.clone(),
            slope,
            tyre_points,
            initial_forces: None,
            road_tick: None,
            road_under: Vec::new(),
            scratch: StepScratch::default(),
            lateral_rest: None,
            vehicle,
        })
    }

    /// Whether tyres may leave the deck (`contact.separation`).
    #[must_use]
    pub fn separation(&self) -> bool {
        self.separation
    }

    /// The road profile under the wheels.
    #[must_use]
    pub fn road(&self) -> &dyn Road {
        self.road.as_ref()
    }

    /// Sets the deck deflection under each contact at the start (m, downward
    /// positive): `enter_initialization_mode` puts the vehicle in static
    /// equilibrium on `r − w₀` instead of the bare road. Used by the FMU
    /// export, whose inputs are the whole surface.
    pub fn set_initial_deflection(&mut self, w: &[f64]) {
        self.initial_deflection.copy_from_slice(w);
    }

    /// A copy of the dynamic state and the current deck inputs.
    #[must_use]
    pub fn snapshot(&self) -> VehicleSnapshot {
        let n = self.vehicle.wheels.len();
        VehicleSnapshot {
            state: self.state.clone(),
            deck_w: self.deck.deflection_m[..n].to_vec(),
            deck_rate: self.deck.deflection_rate_mps[..n].to_vec(),
            deck_lateral_rate: self.deck.lateral_deflection_rate_mps[..n].to_vec(),
            deck_rotation: self.deck.rotation_rad[..n].to_vec(),
        }
    }

    /// Restores a [`VehicleSnapshot`] of this vehicle.
    pub fn restore_snapshot(&mut self, s: &VehicleSnapshot) -> Result<(), SlaveError> {
        let n = self.vehicle.wheels.len();
        if s.state.z.len() != self.vehicle.dofs()
            || s.deck_w.len() != n
            || s.state.lq.len() != self.state.lq.len()
        {
            return Err(SlaveError::InvalidInput(
                "the snapshot belongs to another vehicle".into(),
            ));
        }
        self.state = s.state.clone();
        self.deck.deflection_m[..n].copy_from_slice(&s.deck_w);
        self.deck.deflection_rate_mps[..n].copy_from_slice(&s.deck_rate);
        self.deck.lateral_deflection_rate_mps[..n].copy_from_slice(&s.deck_lateral_rate);
        self.deck.rotation_rad[..n].copy_from_slice(&s.deck_rotation);
        Ok(())
    }

    /// The assembled model.
    #[must_use]
    pub fn model(&self) -> &LinearVehicle {
        &self.vehicle
    }

    /// The cross-slope, % (for messages).
    fn options_slope_pct(&self) -> f64 {
        self.slope.tan() * 100.0
    }

    /// The driver's steer law (for tests and reports).
    #[must_use]
    pub fn steer_law(&self) -> &SteerLaw {
        &self.law
    }

    /// The run's kinematics as the lateral model sees them.
    #[must_use]
    pub fn kinematics(&self) -> &Kinematics {
        &self.kin
    }

    /// Lateral reduced coordinates and rates of the current state.
    #[must_use]
    pub fn lateral_state(&self) -> (&DVector<f64>, &DVector<f64>, &DVector<f64>) {
        (&self.state.lq, &self.state.lqd, &self.state.lqdd)
    }

    /// Front-axle position at `tick`, m. Computed from the tick, never accumulated.
    #[must_use]
    pub fn front_axle_x(&self, tick: Ticks) -> f64 {
        self.config.front_axle_start_m + self.config.speed_mps * tick.as_seconds()
    }

    /// Surface elevation `s = r − w` (up positive) and its rate at wheel `i`
    /// under the current deck inputs, at time `tick`.
    fn surface(&self, i: usize, tick: Ticks) -> (f64, f64) {
        let (r, dr) = if self.road_tick == Some(tick) {
            self.road_under[i]
        } else {
            self.road_at(i, tick)
        };
        let v = self.config.speed_mps;
        // Total derivative along the path: d/dt[r(x_c)] = v r′; the deck rate
        // already includes ∂w/∂t + v ∂w/∂x.
        (
            r - self.deck.deflection_m[i],
            v * dr - self.deck.deflection_rate_mps[i],
        )
    }

    /// The road `(r, r′)` under wheel `i` at `tick`.
    fn road_at(&self, i: usize, tick: Ticks) -> (f64, f64) {
        let w = &self.vehicle.wheels[i];
        let x = self.front_axle_x(tick) + w.offset_x_m;
        self.road.elevation_and_slope(x, w.y_m)
    }

    /// Keeps the road under the wheels at `tick` for [`Self::surface`].
    fn hold_road_at(&mut self, tick: Ticks) {
        if self.road_tick == Some(tick) {
            return;
        }
        let mut under = std::mem::take(&mut self.road_under);
        under.clear();
        under.extend((0..self.vehicle.wheels.len()).map(|i| self.road_at(i, tick)));
        self.road_under = under;
        self.road_tick = Some(tick);
    }

    /// Road/deck excitation vector `Σ eᵢ (k_t s + c_t ṡ)` at `tick`.
    fn excitation(&self, tick: Ticks) -> DVector<f64> {
        let mut f = DVector::zeros(self.vehicle.dofs());
        self.excitation_into(tick, &mut f);
        f
    }

    /// [`Self::excitation`] into `f` (resized, overwritten).
    fn excitation_into(&self, tick: Ticks, f: &mut DVector<f64>) {
        let n = self.vehicle.dofs();
        if f.len() != n {
            *f = DVector::zeros(n);
        }
        f.fill(0.0);
        for (i, w) in self.vehicle.wheels.iter().enumerate() {
            if let Some(d) = w.dof {
                let (s, sd) = self.surface(i, tick);
                f[d] += w.stiffness * s + w.damping * sd;
            }
        }
    }
}

impl BuiltinVehicle {
    /// The contact loads and monitors of the state at `tick` whose contact
    /// points carry the normal forces `normal` (the body of `get_outputs`).
    /// `rest`: the kept lateral quantities while [`Self::lateral_at_rest`]
    /// holds (the same bits as computing them, which `None` does).
    fn write_outputs(
        &self,
        tick: Ticks,
        normal: &[f64],
        rest: Option<&mut LateralOutputsState>,
        out: &mut ContactLoads,
    ) {
        let x_front = self.front_axle_x(tick);
        let nw = self.vehicle.wheels.len();
        out.tick = tick.0;
        out.count = nw as u32;
        for (i, w) in self.vehicle.wheels.iter().enumerate() {
            let p = &mut out.points[i];
            p.x_m = x_front + w.offset_x_m;
            p.y_m = w.y_m + self.config.lane_offset_m;
            p.vx_mps = self.config.speed_mps;
            p.vy_mps = 0.0;
            p.cell_m = self.info.contacts[i].cell_m;
            p.wheel_id = w.tyre as u32;
            out.force_down_n[i] = normal[i];
            out.force_lateral_n[i] = 0.0;
            out.force_longitudinal_n[i] = 0.0;
            out.slip_angle_rad[i] = 0.0;
        }
        let mon = &mut out.monitor;
        mon.front_axle_x_m = x_front;
        if let Some((b, pitch)) = self.vehicle.body {
            mon.body_displacement_m = self.state.z[b];
            mon.body_acceleration_mps2 = self.state.zdd[b];
            mon.body_pitch_rad = pitch.map_or(0.0, |p| self.state.z[p]);
            mon.body_pitch_acceleration_radps2 = pitch.map_or(0.0, |p| self.state.zdd[p]);
            let roll = self.vehicle.body_roll_dof();
            mon.body_roll_rad = roll.map_or(0.0, |r| self.state.z[r]);
            mon.body_roll_acceleration_radps2 = roll.map_or(0.0, |r| self.state.zdd[r]);
        }
        let seat_z = self
            .vehicle
            .seat
            .as_ref()
            .map_or(0.0, |s| s.row_z.dot(&self.state.zdd));
        mon.seat_acceleration_mps2 = [0.0, 0.0, seat_z];
        let Some(lm) = &self.vehicle.lateral else {
            return;
        };
        let fresh;
        let r: &LateralOutputsState = match rest {
            Some(r) => {
                // At rest only the tyre forces depend on the loads; the slip,
                // the steer and the full coordinates are the kept ones.
                turn::per_tyre_into(&self.vehicle, normal, &mut r.fz);
                lm.reload_tyres(&mut r.tyres, &r.fz, self.options.tyre_road_friction);
                lm.longitudinal_forces_into(
                    &r.tyres,
                    &r.fz,
                    &r.qf,
                    self.options.rolling_resistance,
                    &mut r.fx,
                );
                r
            }
            None => {
                fresh = self.lateral_outputs_state(normal);
                &fresh
            }
        };
        self.write_lateral_outputs(normal, r, out);
    }

    /// The lateral quantities the outputs read, at the current state with
    /// contact forces `normal`.
    fn lateral_outputs_state(&self, normal: &[f64]) -> LateralOutputsState {
        let lm = self.vehicle.lateral.as_ref().expect("lateral model");
        let fz = turn::per_tyre(&self.vehicle, normal);
        let tyres = self.tyres_at(&self.state.lq, &self.state.lqd, &fz);
        let qf = lm.full(&self.state.lq, self.kin.curvature);
        let qdf = &lm.t * &self.state.lqd;
        let qddf = &lm.t * &self.state.lqdd;
        let fx = lm.longitudinal_forces(&tyres, &fz, &qf, self.options.rolling_resistance);
        LateralOutputsState {
            qf,
            qdf,
            qddf,
            tyres,
            fz,
            fx,
        }
    }

    /// The lateral part of the outputs from `r`: forces resolved on the
    /// cross-slope, tyre paths and the lateral monitors.
    fn write_lateral_outputs(
        &self,
        normal: &[f64],
        r: &LateralOutputsState,
        out: &mut ContactLoads,
    ) {
        let lm = self.vehicle.lateral.as_ref().expect("lateral model");
        let (fz, ty, fx) = (&r.fz, &r.tyres, &r.fx);
        let (qf, qdf, qddf) = (&r.qf, &r.qdf, &r.qddf);
        let kappa = self.kin.curvature;
        for (p, w) in self.vehicle.wheels.iter().enumerate() {
            let i = w.tyre;
            let share = if fz[i] > 0.0 { normal[p] / fz[i] } else { 0.0 };
            // The road's cross-slope only: tilting the forces with the deck's
            // elastic rotation too would put its normal force's horizontal
            // part `N θ` on the deck with no reaction in the lateral model
            // (whose gravity term knows the fixed cross-slope only) —
            // unbalanced work; for θ ~ 1e-4 rad it is second order.
            let tilt = self.slope;
            let (v, l) = resolve(normal[p], ty.force[i] * share, tilt);
            out.force_down_n[p] = v;
            out.force_lateral_n[p] = l;
            out.force_longitudinal_n[p] = -fx[i] * share;
            out.slip_angle_rad[p] = ty.alpha[i];
            let pt = &mut out.points[p];
            pt.y_m += lm.tyre_offset(i, qf, kappa);
            pt.vy_mps = lm.tyre_lateral_speed(i, qdf);
        }
        let mon = &mut out.monitor;
        let v = self.kin.speed;
        mon.body_lateral_acceleration_mps2 = qddf[0] + self.kin.centripetal;
        mon.body_yaw_rate_radps = kappa * v + qdf[1];
        mon.lateral_offset_m = qf[0];
        mon.steer_angle_rad = ty.steer;
        if let Some(frame) = self.vehicle.seat.as_ref().and_then(|s| s.frame.as_ref()) {
            // Specific force at the seat in the body's axes: the inertial
            // acceleration minus gravity, which the body's pitch and roll
            // (and the road's cross-slope) tilt into its x and y axes.
            let g = self.config.gravity_mps2;
            let b = frame.body;
            let (theta, theta_dd) = (
                self.state.z[frame.pitch_dof],
                self.state.zdd[frame.pitch_dof],
            );
            let (phi, phi_dd) = (self.state.z[frame.roll_dof], self.state.zdd[frame.roll_dof]);
            let ax = -frame.above_cg * theta_dd + g * theta;
            let ay = qddf[2 * b] + self.kin.centripetal + frame.x * qddf[2 * b + 1]
                - frame.above_cg * phi_dd
                + g * phi
                - self.kin.slope_gravity;
            mon.seat_acceleration_mps2 = [ax, ay, mon.seat_acceleration_mps2[2]];
        }
    }
}

impl BuiltinVehicle {
    /// Newmark displacement at `next` with the tyre points in `active` touching
    /// the deck; the others carry nothing (their static share is no longer
    /// supported: `−F_static` on their DOF). `extra`: generalised forces of
    /// the load transfer (and the cross-slope), if any. The displacement is
    /// written into `z_new`.
    #[allow(clippy::too_many_arguments)]
    fn solve_step(
        &mut self,
        nm: &Newmark,
        step: Ticks,
        next: Ticks,
        active: &[bool],
        hm: &DVector<f64>,
        hc: &DVector<f64>,
        extra: Option<&DVector<f64>>,
        z_new: &mut DVector<f64>,
    ) -> Result<(), SlaveError> {
        let singular =
            || SlaveError::Fatal("vehicle effective stiffness not positive definite".into());
        if active.iter().all(|&a| a) {
            // All in contact: the linear system of the whole run, factorised once.
            if self.factor.as_ref().map(|(t, _)| *t) != Some(step) {
                let k_eff = &self.k_tot + &self.vehicle.m * nm.a0 + &self.c_tot * nm.a1;
                self.factor = Some((step, k_eff.cholesky().ok_or_else(singular)?));
            }
            // The right-hand side is solved in place (`Cholesky::solve` is
            // a copy and `solve_mut`).
            let rhs = z_new;
            self.excitation_into(next, rhs);
            rhs.gemv(1.0, &self.vehicle.m, hm, 1.0);
            rhs.gemv(1.0, &self.c_tot, hc, 1.0);
            if let Some(e) = extra {
                *rhs += e;
            }
            self.factor
                .as_ref()
                .expect("factor built above")
                .1
                .solve_mut(rhs);
            return Ok(());
        }
        let (mut k, mut c) = (self.vehicle.k.clone(), self.vehicle.c.clone());
        let mut rhs = DVector::zeros(self.vehicle.dofs());
        for (i, w) in self.vehicle.wheels.iter().enumerate() {
            let Some(d) = w.dof else { continue };
            if active[i] {
                let (s, sd) = self.surface(i, next);
                k[(d, d)] += w.stiffness;
                c[(d, d)] += w.damping;
                rhs[d] += w.stiffness * s + w.damping * sd;
            } else {
                rhs[d] -= w.static_load_n;
            }
        }
        rhs.gemv(1.0, &self.vehicle.m, hm, 1.0);
        rhs.gemv(1.0, &c, hc, 1.0);
        if let Some(e) = extra {
            rhs += e;
        }
        let k_eff = k + &self.vehicle.m * nm.a0 + c * nm.a1;
        *z_new = k_eff.cholesky().ok_or_else(singular)?.solve(&rhs);
        Ok(())
    }

    /// Normal force of each contact point at `tick` for the vertical state
    /// `(z, ż)` and the active set (with separation: no tension).
    fn normal_forces(
        &self,
        tick: Ticks,
        z: &DVector<f64>,
        zd: &DVector<f64>,
        active: &[bool],
    ) -> Vec<f64> {
        let mut out = Vec::with_capacity(self.vehicle.wheels.len());
        self.normal_forces_into(tick, z, zd, active, &mut out);
        out
    }

    /// [`Self::normal_forces`] into `out` (cleared first).
    fn normal_forces_into(
        &self,
        tick: Ticks,
        z: &DVector<f64>,
        zd: &DVector<f64>,
        active: &[bool],
        out: &mut Vec<f64>,
    ) {
        out.clear();
        out.extend(
            self.vehicle
                .wheels
                .iter()
                .enumerate()
                .map(|(i, w)| match w.dof {
                    None => w.static_load_n,
                    Some(_) if !active[i] => 0.0,
                    Some(d) => {
                        let (s, sd) = self.surface(i, tick);
                        let f =
                            w.static_load_n + w.stiffness * (s - z[d]) + w.damping * (sd - zd[d]);
                        // A tyre carries no tension.
                        if self.separation {
                            f.max(0.0)
                        } else {
                            f
                        }
                    }
                }),
        );
    }

    /// Whether the lateral model is at rest with nothing to move it: a
    /// straight lane with no cross-slope and no constant steer, the lateral
    /// state exactly `+0`, the deck not moving sideways under any tyre. Then
    /// every slip angle and tyre force is zero, the Newton step returns the
    /// zero state after its first residual and the load transfer vanishes,
    /// so the step may skip both (`at_rest_the_lateral_step_returns_its_state`
    /// checks the premise against `LateralModel::step`). A straight beam
    /// bridge crossing is this case throughout; the lateral model was 24 %
    /// of its cost.
    fn lateral_at_rest(&self) -> bool {
        let positive_zero = |v: &[f64]| v.iter().all(|x| x.to_bits() == 0);
        self.vehicle.lateral.is_some()
            && self.kin.curvature == 0.0
            && self.kin.field() == 0.0
            && self.law.c0 == 0.0
            && self.slope_force.is_none()
            && positive_zero(self.state.lq.as_slice())
            && positive_zero(self.state.lqd.as_slice())
            && positive_zero(self.state.lqdd.as_slice())
            && positive_zero(&self.deck.lateral_deflection_rate_mps[..self.vehicle.wheels.len()])
    }

    /// The deck's lateral velocity under each tyre (mean over its points), m/s.
    fn deck_lateral_rate(&self) -> Vec<f64> {
        self.tyre_points
            .iter()
            .map(|pts| {
                if pts.is_empty() {
                    0.0
                } else {
                    pts.iter()
                        .map(|&p| self.deck.lateral_deflection_rate_mps[p])
                        .sum::<f64>()
                        / pts.len() as f64
                }
            })
            .collect()
    }

    /// The tyres at lateral state `(q, q̇)` with normal loads `fz`.
    fn tyres_at(&self, q: &DVector<f64>, qd: &DVector<f64>, fz: &[f64]) -> TyreState {
        let lm = self.vehicle.lateral.as_ref().expect("lateral model");
        let qf = lm.full(q, self.kin.curvature);
        let qdf = &lm.t * qd;
        let steer = self.law.at(&qf);
        lm.tyre_state(
            &self.kin,
            &qf,
            &qdf,
            steer,
            fz,
            &self.deck_lateral_rate(),
            self.options.tyre_road_friction,
            false,
            false,
        )
    }

    /// Reduced vertical forces of the load transfer at lateral state
    /// `(q, q̇, q̈)` with normal loads `fz`, and the cross-slope; `None` when
    /// they vanish (no lateral model, or a straight flat lane with nothing
    /// pushing sideways: the vertical model alone, bit for bit).
    fn transfer_forces(
        &self,
        q: &DVector<f64>,
        qd: &DVector<f64>,
        qdd: &DVector<f64>,
        fz: &[f64],
    ) -> Option<DVector<f64>> {
        let lm = self.vehicle.lateral.as_ref()?;
        let ty = self.tyres_at(q, qd, fz);
        let qddf = &lm.t * qdd;
        let f = turn::vertical_forces(
            &self.vehicle,
            lm,
            &self.kin,
            &ty,
            &qddf,
            self.slope_force.as_ref(),
        );
        f.iter().any(|&x| x != 0.0).then_some(f)
    }
}

impl CoSimSlave for BuiltinVehicle {
    type Input = DeckResponse;
    type Output = ContactLoads;
    type Info = VehicleDescription;

    fn info(&self) -> &VehicleDescription {
        &self.info
    }

    fn state(&self) -> SlaveState {
        self.lifecycle.state()
    }

    fn enter_initialization_mode(&mut self, start: Ticks) -> Result<StepOutcome, SlaveError> {
        self.lifecycle.enter_initialization()?;
        self.start = start;
        self.state.tick = start;
        self.state.z.fill(0.0);
        self.state.zd.fill(0.0);
        self.state.zdd.fill(0.0);
        self.state.lq.fill(0.0);
        self.state.lqd.fill(0.0);
        self.state.lqdd.fill(0.0);
        self.state.active.fill(true);
        self.initial_forces = None;
        // The vehicle enters in static equilibrium on the surface under its
        // wheels (road profile; the deck is at rest and unloaded):
        // K_tot z₀ = Σ e k_t r(x₀), so every tyre carries exactly its static
        // load. (z = 0 is the equilibrium on a flat road.)
        self.deck.deflection_m.fill(0.0);
        self.deck.deflection_rate_mps.fill(0.0);
        self.deck.lateral_deflection_m.fill(0.0);
        self.deck.lateral_deflection_rate_mps.fill(0.0);
        self.deck.rotation_rad.fill(0.0);
        let nw = self.initial_deflection.len();
        self.deck.deflection_m[..nw].copy_from_slice(&self.initial_deflection);
        let n = self.vehicle.dofs();
        if n > 0 {
            let mut stiff = DVector::zeros(n);
            for (i, w) in self.vehicle.wheels.iter().enumerate() {
                if let Some(d) = w.dof {
                    stiff[d] += w.stiffness * self.surface(i, start).0;
                }
            }
            if stiff.iter().any(|&v| v != 0.0) {
                self.state.z = self
                    .k_tot
                    .clone()
                    .lu()
                    .solve(&stiff)
                    .ok_or_else(|| SlaveError::Fatal("vehicle stiffness singular".into()))?;
            }
        }
        // On a curve or a cross-slope: the steady turn the driver holds, with
        // its load transfer (the vehicle enters the run already cornering).
        if let Some(lm) = &self.vehicle.lateral {
            let pushed = self.kin.field() != 0.0 || self.kin.curvature != 0.0;
            let drives = self.options.driver.model == crate::params::DriverModel::Preview;
            if pushed && drives {
                let statics = Statics::new(&self.vehicle, self.slope, self.config.gravity_mps2)
                    .ok_or_else(|| SlaveError::Fatal("vehicle stiffness singular".into()))?;
                let s: Vec<f64> = (0..self.vehicle.wheels.len())
                    .map(|i| self.surface(i, start).0)
                    .collect();
                let t = turn::steady_turn(
                    lm,
                    &statics,
                    &self.kin,
                    Some(&self.law),
                    &s,
                    self.options.tyre_road_friction,
                    None,
                )
                .map_err(|f| {
                    SlaveError::Fatal(format!(
                        "the vehicle cannot hold the steady turn of its lane (curvature {:.6} 1/m, {:.3} m/s², cross-slope {} %): it {}",
                        self.kin.curvature,
                        self.kin.centripetal,
                        self.options_slope_pct(),
                        turn::describe_failure(lm, &f)
                    ))
                })?;
                self.state.z = t.z;
                self.state.lq = t.q;
                self.initial_forces = Some(t.vertical_forces);
            } else if self.slope_force.is_some() {
                // Held straight on a slope (no driver): the normal gravity only.
                let f = self.slope_force.clone().expect("checked");
                self.state.z += self
                    .k_tot
                    .clone()
                    .lu()
                    .solve(&f)
                    .unwrap_or_else(|| DVector::zeros(n));
                self.initial_forces = Some(f);
            }
            let offset = self.options.driver.initial_offset_m;
            if offset != 0.0 {
                // Translate the whole vehicle sideways (e₀ is reduced DOF 0).
                self.state.lq[0] += offset;
            }
        }
        let zd0 = DVector::zeros(n);
        let normal = self.normal_forces(start, &self.state.z, &zd0, &self.state.active);
        self.state.tyre_fz = turn::per_tyre(&self.vehicle, &normal);
        Ok(StepOutcome::Ok)
    }

    fn exit_initialization_mode(&mut self) -> Result<StepOutcome, SlaveError> {
        self.lifecycle.exit_initialization()?;
        // Consistent initial acceleration under the deck inputs exchanged in
        // initialization: M z̈₀ = Σ e (k_t s + c_t ṡ) − K_tot z₀ (+ the load
        // transfer of the steady turn).
        let normal = self.normal_forces(
            self.state.tick,
            &self.state.z,
            &self.state.zd,
            &self.state.active,
        );
        self.state.tyre_fz = turn::per_tyre(&self.vehicle, &normal);
        if let Some(lm) = &self.vehicle.lateral {
            let ty = self.tyres_at(&self.state.lq, &self.state.lqd, &self.state.tyre_fz);
            let q = lm.generalised_forces(&self.kin, &ty);
            if let Some(ch) = lm.m.clone().cholesky() {
                self.state.lqdd = ch.solve(&lm.t.tr_mul(&q));
            }
            self.initial_forces = self.transfer_forces(
                &self.state.lq,
                &self.state.lqd,
                &self.state.lqdd,
                &self.state.tyre_fz,
            );
        }
        if let Some(chol) = &self.m_chol {
            let mut f = self.excitation(self.state.tick) - &self.k_tot * &self.state.z;
            if let Some(e) = &self.initial_forces {
                f += e;
            }
            self.state.zdd = chol.solve(&f);
        }
        Ok(StepOutcome::Ok)
    }

    fn set_inputs(&mut self, input: &DeckResponse) -> Result<(), SlaveError> {
        self.lifecycle.require_io("set_inputs")?;
        if input.count as usize != self.vehicle.wheels.len() {
            return Err(SlaveError::InvalidInput(format!(
                "deck response has {} contact entries, the vehicle has {} contact points",
                input.count,
                self.vehicle.wheels.len()
            )));
        }
        self.deck.copy_valid_from(input);
        Ok(())
    }

    fn get_outputs(&mut self, out: &mut ContactLoads) -> Result<(), SlaveError> {
        self.lifecycle.require_io("get_outputs")?;
        let tick = self.state.tick;
        self.hold_road_at(tick);
        let mut normal = std::mem::take(&mut self.scratch.normal);
        self.normal_forces_into(
            tick,
            &self.state.z,
            &self.state.zd,
            &self.state.active,
            &mut normal,
        );
        // At rest the lateral kinematics are the same in every call (a +0
        // state, a still deck, a straight level lane): computed once.
        let mut rest = if self.vehicle.lateral.is_some() && self.lateral_at_rest() {
            Some(
                self.lateral_rest
                    .take()
                    .unwrap_or_else(|| self.lateral_outputs_state(&normal)),
            )
        } else {
            None
        };
        self.write_outputs(tick, &normal, rest.as_mut(), out);
        if rest.is_some() {
            self.lateral_rest = rest;
        }
        self.scratch.normal = normal;
        Ok(())
    }

    fn do_step(&mut self, current: Ticks, step: Ticks) -> Result<StepOutcome, SlaveError> {
        self.lifecycle.begin_step(current, self.state.tick, step)?;
        let next = current.plus(step);
        self.hold_road_at(next);
        let n = self.vehicle.dofs();
        let mut outcome = StepOutcome::Ok;
        if n > 0 {
            let nm = Newmark::average_acceleration(step.as_seconds());
            // Put back at the end (an error leaves an empty one, refilled
            // at the next step).
            let mut sc = std::mem::take(&mut self.scratch);
            for v in [&mut sc.hm, &mut sc.hc, &mut sc.z, &mut sc.zd, &mut sc.zdd] {
                if v.len() != n {
                    *v = DVector::zeros(n);
                }
            }
            for i in 0..n {
                (sc.hm[i], sc.hc[i]) =
                    nm.history(self.state.z[i], self.state.zd[i], self.state.zdd[i]);
            }
            // The lateral step (Newton, the tyres at the normal loads `fz`)
            // and the vertical step under its load transfer, repeated with the
            // new normal loads until they agree (one pass when nothing pushes
            // sideways).
            sc.fz.clear();
            sc.fz.extend_from_slice(&self.state.tyre_fz);
            let mut passes = 0;
            let at_rest = self.lateral_at_rest();
            let lat = loop {
                let lat = match &self.vehicle.lateral {
                    // Nothing pushes sideways: the step's answer is the state
                    // it starts from, bit for bit (`lateral_at_rest`).
                    Some(_) if at_rest => None,
                    Some(lm) => Some(
                        lm.step(
                            &self.kin,
                            &self.law,
                            &nm,
                            (&self.state.lq, &self.state.lqd, &self.state.lqdd),
                            &sc.fz,
                            &self.deck_lateral_rate(),
                            self.options.tyre_road_friction,
                        )
                        .map_err(SlaveError::Fatal)?,
                    ),
                    None => None,
                };
                let extra = lat
                    .as_ref()
                    .and_then(|(q, qd, qdd)| self.transfer_forces(q, qd, qdd, &sc.fz));
                // Active-set iteration for tyre separation: solve with the points
                // in contact, drop those that would pull, re-admit those that
                // would press, until the set is stable.
                sc.active.clear();
                sc.active.extend_from_slice(&self.state.active);
                let mut sweeps = 0;
                loop {
                    self.solve_step(
                        &nm,
                        step,
                        next,
                        &sc.active,
                        &sc.hm,
                        &sc.hc,
                        extra.as_ref(),
                        &mut sc.z,
                    )?;
                    let (z_new, zd_new, zdd_new) = (&sc.z, &mut sc.zd, &mut sc.zdd);
                    for i in 0..n {
                        (zd_new[i], zdd_new[i]) = nm.update(
                            self.state.z[i],
                            self.state.zd[i],
                            self.state.zdd[i],
                            z_new[i],
                        );
                    }
                    if !self.separation {
                        break;
                    }
                    let (z_new, zd_new) = (&sc.z, &sc.zd);
                    let trial = self
                        .vehicle
                        .wheels
                        .iter()
                        .enumerate()
                        .map(|(i, w)| match w.dof {
                            None => true,
                            Some(d) => {
                                let (s, sd) = self.surface(i, next);
                                w.static_load_n
                                    + w.stiffness * (s - z_new[d])
                                    + w.damping * (sd - zd_new[d])
                                    > 0.0
                            }
                        });
                    sc.trial.clear();
                    sc.trial.extend(trial);
                    if sc.trial == sc.active {
                        break;
                    }
                    sweeps += 1;
                    if sweeps > 30 {
                        outcome = StepOutcome::Warning(
                            "tyre contact set did not settle in 30 sweeps".into(),
                        );
                        break;
                    }
                    std::mem::swap(&mut sc.active, &mut sc.trial);
                }
                if extra.is_none() {
                    break lat;
                }
                self.normal_forces_into(next, &sc.z, &sc.zd, &sc.active, &mut sc.normal);
                let fz_new = turn::per_tyre(&self.vehicle, &sc.normal);
                let scale = fz_new.iter().fold(1.0f64, |a, &b| a.max(b.abs()));
                let change = fz_new
                    .iter()
                    .zip(&sc.fz)
                    .map(|(a, b)| (a - b).abs())
                    .fold(0.0, f64::max);
                passes += 1;
                if change <= 1e-10 * scale || passes >= 30 {
                    if passes >= 30 {
                        outcome = StepOutcome::Warning(
                            "lateral and vertical tyre loads did not agree in 30 passes".into(),
                        );
                    }
                    break lat;
                }
                sc.fz = fz_new;
            };
            self.normal_forces_into(next, &sc.z, &sc.zd, &sc.active, &mut sc.normal);
            let s = &mut self.state;
            // The new state in, the old one's vectors kept for the next step.
            std::mem::swap(&mut s.z, &mut sc.z);
            std::mem::swap(&mut s.zd, &mut sc.zd);
            std::mem::swap(&mut s.zdd, &mut sc.zdd);
            std::mem::swap(&mut s.active, &mut sc.active);
            turn::per_tyre_into(&self.vehicle, &sc.normal, &mut s.tyre_fz);
            self.scratch = sc;
            if let Some((q, qd, qdd)) = lat {
                s.lq = q;
                s.lqd = qd;
                s.lqdd = qdd;
            }
        }
        self.state.tick = next;
        Ok(outcome)
    }

    fn save_state(&mut self) -> Result<(), SlaveError> {
        self.lifecycle.require_step_mode("save_state")?;
        self.checkpoint.save(&self.state);
        Ok(())
    }

    fn restore_state(&mut self) -> Result<(), SlaveError> {
        self.lifecycle.require_step_mode("restore_state")?;
        self.checkpoint.restore(&mut self.state)?;
        Ok(())
    }

    fn terminate(&mut self) -> Result<(), SlaveError> {
        self.lifecycle.terminate()
    }
}

/// The road's cross-slope angle, rad (positive falling to the left).
fn slope_angle(setup: &VehicleSetup) -> f64 {
    (setup.road.cross_slope_pct / 100.0).atan()
}

/// A tyre's normal force `n` (on the vehicle, + up, normal to the road) and
/// lateral force `f` (on the vehicle, + left, in the road plane) on a road
/// tilted by `tilt` (falling to the left) as the force on the deck in the
/// lane's frame: `(vertical, + down; lateral, + left)`.
#[inline]
fn resolve(n: f64, f: f64, tilt: f64) -> (f64, f64) {
    if tilt == 0.0 {
        (n, -f)
    } else {
        let (sn, cs) = tilt.sin_cos();
        (n * cs - f * sn, -(f * cs + n * sn))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The HS20-44 on a smooth straight lane at `speed_mps` over `path_m`.
    fn hs20_44(speed_mps: f64, path_m: [f64; 2]) -> VehicleConfig {
        VehicleConfig {
            tables: [(
                "vehicle".to_string(),
                serde_json::json!({"model": "hs20-44"}),
            )]
            .into(),
            base_dir: None,
            speed_mps,
            front_axle_start_m: 0.0,
            gravity_mps2: 9.81,
            path_m,
            lane_offset_m: 0.0,
            path: Default::default(),
        }
    }

    /// Loads from 0 to 2.5× `base` by a xorshift walk of `u`; entry `i` of
    /// trial `trial` is 0 (airborne) when `trial + i` is a multiple of `every`.
    fn loads_up_to_2_5x(base: &[f64], u: &mut u64, trial: usize, every: usize) -> Vec<f64> {
        base.iter()
            .enumerate()
            .map(|(i, f)| {
                *u ^= *u << 13;
                *u ^= *u >> 7;
                *u ^= *u << 17;
                if (trial + i) % every == 0 {
                    0.0
                } else {
                    f * 2.5 * (*u >> 11) as f64 / (1u64 << 53) as f64
                }
            })
            .collect()
    }

    /// The outputs at rest from the kept lateral quantities are the bits
    /// of computing them afresh (`Debug` of an `f64` is its shortest
    /// round-trip form and keeps the sign of a zero), for normal loads from
    /// airborne to 2.5× static — including a template kept from other loads —
    /// and `get_outputs` uses it only at rest.
    #[test]
    fn at_rest_the_kept_lateral_outputs_are_the_computed_ones() {
        let mut v = BuiltinVehicle::new(&hs20_44(25.0, [-20.0, 80.0])).unwrap();
        let _ = v.enter_initialization_mode(Ticks::ZERO).unwrap();
        let _ = v.exit_initialization_mode().unwrap();
        assert!(v.lateral_at_rest());
        assert!(
            v.options.rolling_resistance > 0.0,
            "the drive must follow the loads"
        );
        let tick = v.state.tick;
        let static_normal = v.normal_forces(tick, &v.state.z, &v.state.zd, &v.state.active);
        let mut kept = v.lateral_outputs_state(&static_normal);
        let mut u = 0x9e37_79b9_7f4a_7c15_u64;
        for trial in 0..200 {
            let normal = loads_up_to_2_5x(&static_normal, &mut u, trial, 7);
            let mut fresh = ContactLoads::default();
            let mut reused = ContactLoads::default();
            v.write_outputs(tick, &normal, None, &mut fresh);
            v.write_outputs(tick, &normal, Some(&mut kept), &mut reused);
            assert_eq!(format!("{fresh:?}"), format!("{reused:?}"), "trial {trial}");
            assert!(fresh.force_longitudinal_n[..normal.len()]
                .iter()
                .any(|&f| f != 0.0));
        }
        let mut fresh = ContactLoads::default();
        let mut through = ContactLoads::default();
        v.write_outputs(tick, &static_normal, None, &mut fresh);
        v.get_outputs(&mut through).unwrap();
        assert!(v.lateral_rest.is_some());
        assert_eq!(format!("{fresh:?}"), format!("{through:?}"));
        // Off rest the outputs are computed: a deck moving sideways gives
        // the tyres a slip the kept template does not have.
        v.deck.lateral_deflection_rate_mps[0] = 1e-3;
        let mut moving = ContactLoads::default();
        v.get_outputs(&mut moving).unwrap();
        assert!(moving.slip_angle_rad[0] != 0.0);
    }

    /// A kept steady-turn limit answers only its own inputs: a repeat gives
    /// the computed answer, another friction its own (not the kept one).
    #[test]
    fn a_kept_steady_turn_limit_answers_only_its_own_inputs() {
        let v = BuiltinVehicle::new(&hs20_44(25.0, [-20.0, 80.0])).unwrap();
        let lm = v.vehicle.lateral.as_ref().unwrap();
        let statics = Statics::new(&v.vehicle, 0.0, 9.81).unwrap();
        let crawl = Kinematics::of_run(0.0, 0.0, 0.0, 9.81);
        let direct = |mu: f64| turn::limits(lm, &statics, &crawl, mu, 0.0);
        let kept = |mu: f64| turn::limits_kept(lm, &statics, &crawl, mu, 0.0);
        let (first, again, other) = (kept(0.8), kept(0.8), kept(0.45));
        assert_eq!(first, direct(0.8));
        assert_eq!(again, first);
        assert_eq!(other, direct(0.45));
        assert!(other.lateral_acceleration_mps2[1] < first.lateral_acceleration_mps2[1]);
    }

    /// The premise of `BuiltinVehicle::lateral_at_rest`: on a straight,
    /// level lane with the lateral state at +0 and the deck still sideways,
    /// `LateralModel::step` returns exactly the +0 state and the load
    /// transfer vanishes, whatever the tyres' normal loads (some airborne).
    /// And the moment the deck moves sideways the predicate is false and the
    /// step is not at rest any more.
    #[test]
    fn at_rest_the_lateral_step_returns_its_state() {
        let mut v = BuiltinVehicle::new(&hs20_44(25.0, [-20.0, 80.0])).unwrap();
        let _ = v.enter_initialization_mode(Ticks::ZERO).unwrap();
        let _ = v.exit_initialization_mode().unwrap();
        assert!(v.lateral_at_rest());
        let nm = Newmark::average_acceleration(0.002);
        let static_fz = v.state.tyre_fz.clone();
        let step = |v: &BuiltinVehicle, fz: &[f64]| {
            let lm = v.vehicle.lateral.as_ref().unwrap();
            lm.step(
                &v.kin,
                &v.law,
                &nm,
                (&v.state.lq, &v.state.lqd, &v.state.lqdd),
                fz,
                &v.deck_lateral_rate(),
                v.options.tyre_road_friction,
            )
            .unwrap()
        };
        let positive_zero = |x: &DVector<f64>| x.iter().all(|v| v.to_bits() == 0);
        // Normal loads from 0 (airborne) to 2.5× static, a fixed pseudo-random walk.
        let mut u = 0x2545_f491_4f6c_dd1d_u64;
        for trial in 0..200 {
            let fz = loads_up_to_2_5x(&static_fz, &mut u, trial, 11);
            let (q, qd, qdd) = step(&v, &fz);
            assert!(
                positive_zero(&q) && positive_zero(&qd) && positive_zero(&qdd),
                "trial {trial}: the step moved off rest: {q:?} {qd:?} {qdd:?}"
            );
            assert!(v.transfer_forces(&q, &qd, &qdd, &fz).is_none());
        }
        v.deck.lateral_deflection_rate_mps[0] = 1e-3;
        assert!(!v.lateral_at_rest());
        let (q, _, _) = step(&v, &static_fz);
        assert!(q.iter().any(|&x| x != 0.0));
    }

    #[test]
    fn snapshots_round_trip_through_bytes_and_restore_the_state() {
        let mut v = BuiltinVehicle::new(&hs20_44(20.0, [-20.0, 50.0])).unwrap();
        let mut deck = DeckResponse {
            count: v.info().contacts.len() as u32,
            ..DeckResponse::default()
        };
        let _ = v.enter_initialization_mode(Ticks::ZERO).unwrap();
        let _ = v.exit_initialization_mode().unwrap();
        let dt = Ticks::from_seconds(0.002).unwrap();
        let mut t = Ticks::ZERO;
        let mut out = ContactLoads::default();
        let mut run = |v: &mut BuiltinVehicle, t: &mut Ticks, n: usize| {
            let mut f = Vec::new();
            for k in 0..n {
                deck.deflection_m[0] = 1e-3 * (k as f64 * 0.3).sin();
                v.set_inputs(&deck).unwrap();
                let _ = v.do_step(*t, dt).unwrap();
                *t = t.plus(dt);
                v.get_outputs(&mut out).unwrap();
                f.push(out.force_down_n[0]);
            }
            f
        };
        let _ = run(&mut v, &mut t, 10);
        let snap = v.snapshot();
        let back = VehicleSnapshot::from_bytes(&snap.to_bytes()).unwrap();
        assert_eq!(back, snap);
        assert!(VehicleSnapshot::from_bytes(&snap.to_bytes()[1..]).is_none());
        let t0 = t;
        let a = run(&mut v, &mut t, 10);
        v.restore_snapshot(&back).unwrap();
        t = t0;
        let b = run(&mut v, &mut t, 10);
        assert_eq!(a, b);
    }
}
