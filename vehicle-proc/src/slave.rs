//! The vehicle as a co-simulation slave ([`interfaces::VehicleSlave`]).

use interfaces::newmark::Newmark;
use interfaces::{
    BuildFailure, Checkpoint, CoSimSlave, ContactLayout, ContactLoads, DeckResponse, InterfaceData,
    Lifecycle, SlaveError, SlaveState, StepOutcome, Ticks, VehicleConfig, VehicleDescription,
    VehicleMode, MAX_CONTACTS,
};
use nalgebra::{Cholesky, DMatrix, DVector, Dyn};

use crate::model::LinearVehicle;
use crate::params::VehicleModel;
use crate::road::{build_road, Road};
use crate::setup::VehicleSetup;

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
}

impl VehicleSnapshot {
    /// Little-endian bytes: tick, DOF and contact counts, z, ż, z̈, the
    /// active set and the deck inputs.
    #[must_use]
    pub fn to_bytes(&self) -> Vec<u8> {
        let s = &self.state;
        let mut b = Vec::new();
        b.extend_from_slice(&s.tick.0.to_le_bytes());
        b.extend_from_slice(&(s.z.len() as u64).to_le_bytes());
        b.extend_from_slice(&(s.active.len() as u64).to_le_bytes());
        for v in s.z.iter().chain(s.zd.iter()).chain(s.zdd.iter()) {
            b.extend_from_slice(&v.to_le_bytes());
        }
        b.extend(s.active.iter().map(|&a| u8::from(a)));
        for v in self.deck_w.iter().chain(&self.deck_rate) {
            b.extend_from_slice(&v.to_le_bytes());
        }
        b
    }

    /// Inverse of [`VehicleSnapshot::to_bytes`]; `None` if malformed.
    #[must_use]
    pub fn from_bytes(b: &[u8]) -> Option<Self> {
        let mut at = 0usize;
        let mut u64_ = |b: &[u8]| -> Option<u64> {
            let v = u64::from_le_bytes(b.get(at..at + 8)?.try_into().ok()?);
            at += 8;
            Some(v)
        };
        let tick = u64_(b)?;
        let n = usize::try_from(u64_(b)?).ok()?;
        let m = usize::try_from(u64_(b)?).ok()?;
        let expected = n
            .checked_mul(24)
            .and_then(|x| x.checked_add(m.checked_mul(17)?))
            .and_then(|x| x.checked_add(24))?;
        if b.len() != expected {
            return None;
        }
        let f =
            |i: usize| f64::from_le_bytes(b[24 + 8 * i..32 + 8 * i].try_into().expect("8 bytes"));
        let z = DVector::from_fn(n, |i, _| f(i));
        let zd = DVector::from_fn(n, |i, _| f(n + i));
        let zdd = DVector::from_fn(n, |i, _| f(2 * n + i));
        let a0 = 24 + 24 * n;
        let active = b[a0..a0 + m].iter().map(|&x| x != 0).collect();
        let g = |i: usize| {
            f64::from_le_bytes(
                b[a0 + m + 8 * i..a0 + m + 8 * i + 8]
                    .try_into()
                    .expect("8 bytes"),
            )
        };
        Some(Self {
            state: State {
                tick: Ticks(tick),
                z,
                zd,
                zdd,
                active,
            },
            deck_w: (0..m).map(g).collect(),
            deck_rate: (0..m).map(|i| g(m + i)).collect(),
        })
    }
}

#[derive(Clone, Debug, PartialEq)]
struct State {
    tick: Ticks,
    z: DVector<f64>,
    zd: DVector<f64>,
    zdd: DVector<f64>,
    /// Which contact points touch the deck (all, without separation).
    active: Vec<bool>,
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
        let vehicle =
            LinearVehicle::with_contact(&setup.model, config.gravity_mps2, &setup.contact);
        if vehicle.wheels.len() > MAX_CONTACTS {
            return Err(BuildError::TooManyContacts(vehicle.wheels.len()));
        }
        let contacts = vehicle
            .wheels
            .iter()
            .map(|w| ContactLayout {
                wheel_id: w.tyre as u32,
                axle: w.axle as u32,
                offset_x_m: w.offset_x_m,
                y_m: w.y_m + config.lane_offset_m,
                static_load_n: w.static_load_n,
            })
            .collect::<Vec<_>>();
        let modes = vehicle.modes();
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
            },
            checkpoint: Checkpoint::default(),
            start: Ticks::ZERO,
            initial_deflection: vec![0.0; vehicle.wheels.len()],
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
        }
    }

    /// Restores a [`VehicleSnapshot`] of this vehicle.
    pub fn restore_snapshot(&mut self, s: &VehicleSnapshot) -> Result<(), SlaveError> {
        let n = self.vehicle.wheels.len();
        if s.state.z.len() != self.vehicle.dofs() || s.deck_w.len() != n {
            return Err(SlaveError::InvalidInput(
                "the snapshot belongs to another vehicle".into(),
            ));
        }
        self.state = s.state.clone();
        self.deck.deflection_m[..n].copy_from_slice(&s.deck_w);
        self.deck.deflection_rate_mps[..n].copy_from_slice(&s.deck_rate);
        Ok(())
    }

    /// The assembled model.
    #[must_use]
    pub fn model(&self) -> &LinearVehicle {
        &self.vehicle
    }

    /// Front-axle position at `tick`, m. Computed from the tick, never accumulated.
    #[must_use]
    pub fn front_axle_x(&self, tick: Ticks) -> f64 {
        self.config.front_axle_start_m + self.config.speed_mps * tick.as_seconds()
    }

    /// Surface elevation `s = r − w` (up positive) and its rate at wheel `i`
    /// under the current deck inputs, at time `tick`.
    fn surface(&self, i: usize, tick: Ticks) -> (f64, f64) {
        let w = &self.vehicle.wheels[i];
        let x = self.front_axle_x(tick) + w.offset_x_m;
        let (r, dr) = self.road.elevation_and_slope(x, w.y_m);
        let v = self.config.speed_mps;
        // Total derivative along the path: d/dt[r(x_c)] = v r′; the deck rate
        // already includes ∂w/∂t + v ∂w/∂x.
        (
            r - self.deck.deflection_m[i],
            v * dr - self.deck.deflection_rate_mps[i],
        )
    }

    /// Road/deck excitation vector `Σ eᵢ (k_t s + c_t ṡ)` at `tick`.
    fn excitation(&self, tick: Ticks) -> DVector<f64> {
        let mut f = DVector::zeros(self.vehicle.dofs());
        for (i, w) in self.vehicle.wheels.iter().enumerate() {
            if let Some(d) = w.dof {
                let (s, sd) = self.surface(i, tick);
                f[d] += w.stiffness * s + w.damping * sd;
            }
        }
        f
    }
}

impl BuiltinVehicle {
    /// Newmark displacement at `next` with the tyre points in `active` touching
    /// the deck; the others carry nothing (their static share is no longer
    /// supported: `−F_static` on their DOF).
    fn solve_step(
        &mut self,
        nm: &Newmark,
        step: Ticks,
        next: Ticks,
        active: &[bool],
        hm: &DVector<f64>,
        hc: &DVector<f64>,
    ) -> Result<DVector<f64>, SlaveError> {
        let singular =
            || SlaveError::Fatal("vehicle effective stiffness not positive definite".into());
        if active.iter().all(|&a| a) {
            // All in contact: the linear system of the whole run, factorised once.
            if self.factor.as_ref().map(|(t, _)| *t) != Some(step) {
                let k_eff = &self.k_tot + &self.vehicle.m * nm.a0 + &self.c_tot * nm.a1;
                self.factor = Some((step, k_eff.cholesky().ok_or_else(singular)?));
            }
            let mut rhs = self.excitation(next);
            rhs.gemv(1.0, &self.vehicle.m, hm, 1.0);
            rhs.gemv(1.0, &self.c_tot, hc, 1.0);
            return Ok(self
                .factor
                .as_ref()
                .expect("factor built above")
                .1
                .solve(&rhs));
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
        let k_eff = k + &self.vehicle.m * nm.a0 + c * nm.a1;
        Ok(k_eff.cholesky().ok_or_else(singular)?.solve(&rhs))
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
        self.state.active.fill(true);
        // The vehicle enters in static equilibrium on the surface under its
        // wheels (road profile; the deck is at rest and unloaded):
        // K_tot z₀ = Σ e k_t r(x₀), so every tyre carries exactly its static
        // load. (z = 0 is the equilibrium on a flat road.)
        self.deck.deflection_m.fill(0.0);
        self.deck.deflection_rate_mps.fill(0.0);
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
        Ok(StepOutcome::Ok)
    }

    fn exit_initialization_mode(&mut self) -> Result<StepOutcome, SlaveError> {
        self.lifecycle.exit_initialization()?;
        // Consistent initial acceleration under the deck inputs exchanged in
        // initialization: M z̈₀ = Σ e (k_t s + c_t ṡ) − K_tot z₀.
        if let Some(chol) = &self.m_chol {
            let f = self.excitation(self.state.tick) - &self.k_tot * &self.state.z;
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
        let x_front = self.front_axle_x(tick);
        out.tick = tick.0;
        out.count = self.vehicle.wheels.len() as u32;
        for (i, w) in self.vehicle.wheels.iter().enumerate() {
            let p = &mut out.points[i];
            p.x_m = x_front + w.offset_x_m;
            p.y_m = w.y_m + self.config.lane_offset_m;
            p.vx_mps = self.config.speed_mps;
            p.wheel_id = w.tyre as u32;
            out.force_down_n[i] = match w.dof {
                None => w.static_load_n,
                Some(_) if !self.state.active[i] => 0.0,
                Some(d) => {
                    let (s, sd) = self.surface(i, tick);
                    let f = w.static_load_n
                        + w.stiffness * (s - self.state.z[d])
                        + w.damping * (sd - self.state.zd[d]);
                    // A tyre carries no tension.
                    if self.separation {
                        f.max(0.0)
                    } else {
                        f
                    }
                }
            };
        }
        out.monitor.front_axle_x_m = x_front;
        if let Some((b, pitch)) = self.vehicle.body {
            out.monitor.body_displacement_m = self.state.z[b];
            out.monitor.body_acceleration_mps2 = self.state.zdd[b];
            out.monitor.body_pitch_rad = pitch.map_or(0.0, |p| self.state.z[p]);
            out.monitor.body_roll_rad = self
                .vehicle
                .body_roll_dof()
                .map_or(0.0, |r| self.state.z[r]);
        }
        Ok(())
    }

    fn do_step(&mut self, current: Ticks, step: Ticks) -> Result<StepOutcome, SlaveError> {
        self.lifecycle.begin_step(current, self.state.tick, step)?;
        let next = current.plus(step);
        let n = self.vehicle.dofs();
        let mut outcome = StepOutcome::Ok;
        if n > 0 {
            let nm = Newmark::average_acceleration(step.as_seconds());
            let mut hm = DVector::zeros(n);
            let mut hc = DVector::zeros(n);
            for i in 0..n {
                (hm[i], hc[i]) = nm.history(self.state.z[i], self.state.zd[i], self.state.zdd[i]);
            }
            // Active-set iteration for tyre separation: solve with the points
            // in contact, drop those that would pull, re-admit those that
            // would press, until the set is stable.
            let mut active = self.state.active.clone();
            let mut sweeps = 0;
            let (z_new, zd_new, zdd_new) = loop {
                let z_new = self.solve_step(&nm, step, next, &active, &hm, &hc)?;
                let mut zd_new = DVector::zeros(n);
                let mut zdd_new = DVector::zeros(n);
                for i in 0..n {
                    (zd_new[i], zdd_new[i]) = nm.update(
                        self.state.z[i],
                        self.state.zd[i],
                        self.state.zdd[i],
                        z_new[i],
                    );
                }
                if !self.separation {
                    break (z_new, zd_new, zdd_new);
                }
                let trial: Vec<bool> = self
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
                    })
                    .collect();
                if trial == active {
                    break (z_new, zd_new, zdd_new);
                }
                sweeps += 1;
                if sweeps > 30 {
                    outcome =
                        StepOutcome::Warning("tyre contact set did not settle in 30 sweeps".into());
                    break (z_new, zd_new, zdd_new);
                }
                active = trial;
            };
            let s = &mut self.state;
            s.z = z_new;
            s.zd = zd_new;
            s.zdd = zdd_new;
            s.active = active;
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn snapshots_round_trip_through_bytes_and_restore_the_state() {
        let cfg = VehicleConfig {
            tables: [(
                "vehicle".to_string(),
                serde_json::json!({"model": "hs20-44"}),
            )]
            .into(),
            base_dir: None,
            speed_mps: 20.0,
            front_axle_start_m: 0.0,
            gravity_mps2: 9.81,
            path_m: [-20.0, 50.0],
            lane_offset_m: 0.0,
        };
        let mut v = BuiltinVehicle::new(&cfg).unwrap();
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
