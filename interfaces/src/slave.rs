//! The co-simulation slave lifecycle (FMI 3.0 Co-Simulation–like).
//!
//! ```text
//!   instantiate (constructor from parameters)
//!        │
//!        ▼
//!   enter_initialization_mode(start) ── set_inputs / get_outputs allowed
//!        │
//!   exit_initialization_mode()
//!        │
//!        ▼
//!   step mode: ┌─ save_state()            (checkpoint at the start of a window)
//!              │  set_inputs(u)
//!              │  do_step(t, Δt)          (advance t → t+Δt with inputs held)
//!              │  get_outputs(y)
//!              └─ restore_state()         (roll back to the checkpoint, iterate)
//!        │
//!   terminate()
//! ```
//!
//! * `do_step(current, step)` must be called with `current` equal to the
//!   slave's own time; after a `restore_state` the slave's time is the
//!   checkpoint's.
//! * Inputs passed to `set_inputs` before `do_step(t, Δt)` are the values at
//!   the *end* of the step, `t + Δt` (implicit coupling: the step is solved with
//!   the end-of-step interface values; explicit coupling passes the latest
//!   known values).
//! * Outputs read after `do_step` belong to `t + Δt`.
//! * Results: `Ok(StepOutcome::Ok)`, `Ok(StepOutcome::Warning(_))` (FMI
//!   `Warning`: go on, but report), `Err(SlaveError::Discard(_))` (FMI
//!   `Discard`: the step was rejected, the slave is unchanged and the master may
//!   retry, e.g. with a smaller step), `Err(SlaveError::Fatal(_))` (stop).

use serde::{Deserialize, Serialize};

use crate::config::Tables;
use crate::data::{ContactLoads, DeckResponse};
use crate::time::Ticks;
use crate::validation::ParamError;

/// Lifecycle state of a slave.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum SlaveState {
    /// Constructed from parameters; not yet initializing.
    Instantiated,
    /// Between `enter_initialization_mode` and `exit_initialization_mode`.
    Initialization,
    /// Stepping.
    StepMode,
    /// `terminate` was called; only dropping is allowed.
    Terminated,
}

/// Non-fatal outcome of a call.
#[derive(Clone, Debug, PartialEq, Eq)]
#[must_use]
pub enum StepOutcome {
    /// Everything fine.
    Ok,
    /// Fine, but the master should report this.
    Warning(String),
}

/// Failure of a slave call.
#[derive(thiserror::Error, Clone, Debug, PartialEq, Eq)]
pub enum SlaveError {
    /// The step was rejected and the slave left unchanged; the master may retry
    /// (FMI `Discard`).
    #[error("step discarded: {0}")]
    Discard(String),
    /// Unrecoverable failure (FMI `Error`/`Fatal`).
    #[error("fatal: {0}")]
    Fatal(String),
    /// The call is not allowed in the slave's current lifecycle state.
    #[error("`{call}` is not allowed in state {state:?}")]
    Lifecycle {
        /// The offending call.
        call: &'static str,
        /// The state the slave was in.
        state: SlaveState,
    },
    /// The step's start time is not the slave's current time.
    #[error("do_step at tick {requested} but the slave is at tick {actual}")]
    TimeMismatch {
        /// `current` passed to `do_step`.
        requested: u64,
        /// The slave's time.
        actual: u64,
    },
    /// Inputs are inconsistent with the model (e.g. too many contact points).
    #[error("invalid input: {0}")]
    InvalidInput(String),
}

/// A co-simulation slave. The associated types fix which interface data flows in
/// and out; [`VehicleSlave`] and [`BridgeSlave`] are the two roles of vbi.
pub trait CoSimSlave {
    /// Interface values set by the master before a step.
    type Input;
    /// Interface values read by the master after a step.
    type Output;
    /// The model description, available right after instantiation.
    type Info;

    /// The model description (what the master may know of the model).
    fn info(&self) -> &Self::Info;
    /// Current lifecycle state.
    fn state(&self) -> SlaveState;
    /// Enters initialization mode at simulation time `start`.
    fn enter_initialization_mode(&mut self, start: Ticks) -> Result<StepOutcome, SlaveError>;
    /// Leaves initialization mode; the slave is then in step mode at `start`.
    fn exit_initialization_mode(&mut self) -> Result<StepOutcome, SlaveError>;
    /// Sets the inputs for the next step (values at the end of that step).
    fn set_inputs(&mut self, input: &Self::Input) -> Result<(), SlaveError>;
    /// Writes the outputs at the slave's current time into `output`.
    fn get_outputs(&mut self, output: &mut Self::Output) -> Result<(), SlaveError>;
    /// Advances from `current` to `current + step`.
    fn do_step(&mut self, current: Ticks, step: Ticks) -> Result<StepOutcome, SlaveError>;
    /// Starts `do_step(current, step)` without waiting for it, so that a
    /// master can run several slaves at once (a parallel coupling scheme over
    /// a transport whose slaves live elsewhere). `Ok(Some(outcome))`: the step
    /// has already completed (the default: it simply runs `do_step`);
    /// `Ok(None)`: it is running and [`CoSimSlave::finish_step`] waits for it.
    /// No other call may come between the two.
    fn start_step(
        &mut self,
        current: Ticks,
        step: Ticks,
    ) -> Result<Option<StepOutcome>, SlaveError> {
        self.do_step(current, step).map(Some)
    }
    /// Waits for the step started by [`CoSimSlave::start_step`] that returned
    /// `Ok(None)`.
    fn finish_step(&mut self) -> Result<StepOutcome, SlaveError> {
        Err(SlaveError::Fatal(
            "finish_step without a running step".into(),
        ))
    }
    /// Saves the dynamic state (time included; the inputs are not part of it)
    /// into the slave's checkpoint slot.
    fn save_state(&mut self) -> Result<(), SlaveError>;
    /// Restores the state saved by the last `save_state`.
    fn restore_state(&mut self) -> Result<(), SlaveError>;
    /// Ends the simulation; frees resources.
    fn terminate(&mut self) -> Result<(), SlaveError>;
}

/// The vehicle role: deck motion in, contact loads out.
pub trait VehicleSlave:
    CoSimSlave<Input = DeckResponse, Output = ContactLoads, Info = VehicleDescription>
{
}
impl<T> VehicleSlave for T where
    T: CoSimSlave<Input = DeckResponse, Output = ContactLoads, Info = VehicleDescription> + ?Sized
{
}

/// The bridge role: contact loads in, deck motion out.
pub trait BridgeSlave:
    CoSimSlave<Input = ContactLoads, Output = DeckResponse, Info = BridgeDescription>
{
}
impl<T> BridgeSlave for T where
    T: CoSimSlave<Input = ContactLoads, Output = DeckResponse, Info = BridgeDescription> + ?Sized
{
}

/// One contact point of a vehicle, relative to its front axle.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ContactLayout {
    /// Wheel this point belongs to.
    pub wheel_id: u32,
    /// The patch cell this point stands for, m (along, across; `[0, 0]` = a
    /// point), as in [`crate::ContactPoint::cell_m`]. Since v6.
    #[serde(default)]
    pub cell_m: [f64; 2],
    /// Axle index, 0 = front.
    pub axle: u32,
    /// Longitudinal offset from the front axle, m (≤ 0: behind it).
    pub offset_x_m: f64,
    /// Lateral offset, m (positive to the left; the lane offset included).
    pub y_m: f64,
    /// Static contact force (weight share) of this point, N, downward
    /// positive: the crawl-speed state on the configured path (on a
    /// cross-slope the downhill wheels carry more).
    pub static_load_n: f64,
    /// Static lateral force on the deck at this point, N, positive left (the
    /// crawl-speed state: nonzero only on a cross-slope). Since v5.
    #[serde(default)]
    pub static_lateral_load_n: f64,
    /// Static longitudinal force on the deck at this point, N, positive in
    /// the direction of travel (rolling resistance and the drive that
    /// balances it at crawl speed). Since v5.
    #[serde(default)]
    pub static_longitudinal_load_n: f64,
    /// The steady turn at the run speed on the configured path: the
    /// contact's (down, lateral + left, longitudinal + forward) force, N —
    /// the crawl state plus the centripetal load and its load transfer,
    /// which is the quasi-static reference of an IM that does not count
    /// the steady centrifugal effects as dynamic. `None` where the vehicle
    /// has no lateral model or the path is straight (it is then the crawl
    /// state). Since v7.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub steady_turn_loads_n: Option<[f64; 3]>,
}

/// Which components of the contact vectors a partition models (protocol
/// v5). The vertical force and the vertical deck motion are always part of
/// the contract; a `false` component is 0 in the messages.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct ContactInterface {
    /// Lateral contact forces: the vehicle computes them / the bridge
    /// applies them at deck level.
    #[serde(default)]
    pub lateral_force: bool,
    /// Longitudinal contact forces: computed / applied.
    #[serde(default)]
    pub longitudinal_force: bool,
    /// The deck's lateral displacement and rate at the contacts: the bridge
    /// answers them / the vehicle uses them (tyre slip relative to the deck).
    #[serde(default)]
    pub lateral_motion: bool,
    /// The deck cross-section rotation at the contacts: answered / used (the
    /// tilt of the contact forces).
    #[serde(default)]
    pub rotation: bool,
}

/// The steady-turn limits of a vehicle: the horizontal centripetal
/// acceleration `v²/R` (positive for a left turn) between which it can hold
/// a steady circular turn on the configured road (friction, cross-slope).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct LateralLimits {
    /// Tyre–road friction coefficient μ used.
    pub friction: f64,
    /// Cross-slope of the road surface used, % (positive: falling to the left).
    pub cross_slope_pct: f64,
    /// `[right-turn limit (≤ 0), left-turn limit (≥ 0)]`, m/s².
    pub lateral_acceleration_mps2: [f64; 2],
    /// What happens beyond each limit, e.g. `slides: axle 3 reaches μ F_z`
    /// or `rolls over: the left wheel of axle 2 lifts off`.
    pub reason: [String; 2],
}

/// One natural mode of a vehicle on a rigid road.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct VehicleMode {
    /// Undamped natural frequency, Hz.
    pub frequency_hz: f64,
    /// What moves (e.g. `body bounce 71 %, pitch 20 %`).
    pub description: String,
}

/// What the orchestrator may know of a vehicle model: the description a
/// vehicle slave returns after instantiation (as an FMU's model description).
///
/// A partition can also give it before instantiation (`describe`), when some
/// quantities are only known after it (e.g. the static loads of an FMU, which
/// need an instance) — those are then empty.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct VehicleDescription {
    /// Model name (e.g. `two-mass-oscillator`).
    pub model: String,
    /// Names of the degrees of freedom (units in the name).
    pub dof_names: Vec<String>,
    /// Total mass, kg.
    pub total_mass_kg: f64,
    /// Contact points in the order of [`ContactLoads`]; their `y_m` give the
    /// wheel tracks, their `axle` the axles.
    pub contacts: Vec<ContactLayout>,
    /// Static axle loads, N, front to rear.
    pub static_axle_loads_n: Vec<f64>,
    /// Length of the vehicle on the deck: distance from the front to the
    /// rearmost contact, m.
    pub wheelbase_m: f64,
    /// Undamped natural frequencies on a rigid road, Hz, ascending.
    pub frequencies_hz: Vec<f64>,
    /// The same modes with what moves in each (empty when the model does not
    /// say, e.g. a hosted FMU).
    #[serde(default)]
    pub modes: Vec<VehicleMode>,
    /// Whether the vehicle can save and restore its state (`save_state` /
    /// `restore_state`): needed for implicit (iterative) coupling.
    #[serde(default = "yes")]
    pub can_save_state: bool,
    /// Whether the vehicle accepts steps of different sizes (the
    /// orchestrator's `retry-smaller-step` halves a window).
    #[serde(default = "yes")]
    pub can_vary_step: bool,
    /// The monitored quantities the vehicle reports in
    /// [`crate::VehicleMonitor`]: any of `body_displacement`,
    /// `body_acceleration`, `body_pitch`, `body_roll`. The others are absent
    /// (not zero) and are not written.
    #[serde(default)]
    pub monitors: Vec<String>,
    /// The v5 monitors the vehicle reports in [`crate::VehicleMonitor`]: any
    /// of `body_lateral_acceleration`, `body_pitch_acceleration`,
    /// `body_roll_acceleration`, `body_yaw_rate`, `lateral_offset`,
    /// `steer_angle`, `seat_acceleration_x`, `seat_acceleration_y`,
    /// `seat_acceleration_z`. Absent ones are not written.
    #[serde(default)]
    pub motion_monitors: Vec<String>,
    /// Which contact components the vehicle computes (forces) and uses (deck
    /// motion). Default: vertical only.
    #[serde(default)]
    pub contact_interface: ContactInterface,
    /// Names of the lateral degrees of freedom (sway, yaw; units in the
    /// name), after `dof_names`; empty for a vehicle without lateral dynamics.
    #[serde(default)]
    pub lateral_dof_names: Vec<String>,
    /// Steady-turn limits (sliding, wheel lift-off), if the vehicle has
    /// lateral dynamics: the orchestrator refuses a lane it cannot follow.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub lateral_limits: Option<LateralLimits>,
    /// The partition's tables as it understood them (defaults filled in), for
    /// the record of the run.
    #[serde(default, skip_serializing_if = "Tables::is_empty")]
    pub tables: Tables,
}

/// What the orchestrator may know of a bridge model: the description a bridge
/// slave returns after instantiation.
///
/// A partition can also give it before instantiation (`describe`): the
/// geometry is then complete, the frequencies and mode types (which need the
/// eigen-solve) are empty.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct BridgeDescription {
    /// Model name (e.g. `euler-bernoulli-beam`).
    pub model: String,
    /// Total deck length along the reference line, m.
    pub length_m: f64,
    /// Support positions, m from the left end.
    pub supports_m: Vec<f64>,
    /// Number of free degrees of freedom of the FE model (the number of modes
    /// of a modal model).
    pub dofs: usize,
    /// Natural frequencies, Hz, ascending (the lowest few).
    pub frequencies_hz: Vec<f64>,
    /// Monitor point positions, m, in the order of [`DeckResponse`]'s monitors.
    pub monitors_m: Vec<f64>,
    /// Deck line of each monitor (index into `line_offsets_m`; empty for a
    /// planar model).
    #[serde(default)]
    pub monitor_lines: Vec<usize>,
    /// Lateral offsets of the longitudinal deck lines whose responses are
    /// monitored, m, right to left (empty for a planar model).
    #[serde(default)]
    pub line_offsets_m: Vec<f64>,
    /// Type of each mode in `frequencies_hz` (e.g. `vertical bending`,
    /// `torsion`, `lateral`).
    #[serde(default)]
    pub mode_types: Vec<String>,
    /// Horizontal radius of the reference line, m (`None` = straight).
    #[serde(default)]
    pub radius_m: Option<f64>,
    /// Deck width, m: lanes lie within ±width/2 of the reference line
    /// (`None`: the model has no width, e.g. a planar beam).
    #[serde(default)]
    pub deck_width_m: Option<f64>,
    /// The named output points the bridge reports (those of its
    /// configuration, with their units), in the order of
    /// [`DeckResponse::point_value`].
    #[serde(default)]
    pub points: Vec<PointDescription>,
    /// Length of the vehicle's path on the deck along the configured lane, m
    /// (`length_m` on a straight deck; `length_m (R − y)/R` on a lane at
    /// offset `y` of a deck with radius `R`).
    #[serde(default)]
    pub path_length_m: f64,
    /// The partition's tables as it understood them (defaults filled in).
    #[serde(default, skip_serializing_if = "Tables::is_empty")]
    pub tables: Tables,
    /// The model's mesh and solver, in one line (e.g. nodes, elements,
    /// element size, DOFs, modes kept), for the summary.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mesh: Option<String>,
    /// Which contact components the bridge applies and answers (since v6):
    /// `lateral_force`/`longitudinal_force` — it applies them at deck level
    /// (eccentric to the structure's axis, so they also bend and twist it);
    /// `lateral_motion`/`rotation` — it answers the deck's lateral
    /// displacement and rate and the cross-section rotation at the contacts.
    /// A `false` component is ignored (forces) or answered as 0.
    #[serde(default)]
    pub contact_interface: ContactInterface,
    /// The bridge stays at rest until a load reaches its deck: from
    /// initialization until the first step with a contact on the deck, its
    /// state and outputs do not change (0 at the contacts, the monitors as
    /// at initialization), and it accepts one `do_step` over any interval
    /// then (answering as after that many steps). The master may
    /// then stop stepping it while every contact is still before the deck
    /// (`x_m < 0`: the approach) and catch it up in one call when the first
    /// one arrives. `false` (the default: an FMU, a model with its own
    /// excitation) makes the master step it every time.
    #[serde(default)]
    pub rests_until_loaded: bool,
}

/// One named output point as the bridge reports it.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct PointDescription {
    /// Name.
    pub name: String,
    /// Quantity.
    pub quantity: String,
    /// Unit suffix of its history.csv column (e.g. `m`, `Nm`, `mps2`; empty
    /// for a strain).
    pub unit: String,
    /// The sign convention, in words (e.g. `downward positive`).
    pub sign: String,
    /// Of a modal model with the static correction: the fraction of the
    /// point's static response to a unit load at the point that the kept
    /// modes carry (the rest is the correction's).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub static_fraction_of_kept_modes: Option<f64>,
}

/// Why a slave could not be instantiated, as it crosses a process boundary:
/// the message and, for parameter errors, every [`ParamError`] with its key.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct BuildFailure {
    /// What went wrong, in one line.
    pub message: String,
    /// Parameter errors (empty for other failures).
    #[serde(default)]
    pub errors: Vec<ParamError>,
}

impl std::fmt::Display for BuildFailure {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        if self.errors.is_empty() {
            f.write_str(&self.message)
        } else {
            let e: Vec<String> = self.errors.iter().map(ToString::to_string).collect();
            f.write_str(&e.join("; "))
        }
    }
}

fn yes() -> bool {
    true
}

/// Lifecycle bookkeeping shared by slave implementations: checks that each call
/// is allowed in the current state.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Lifecycle {
    state: SlaveState,
}

impl Default for Lifecycle {
    fn default() -> Self {
        Self {
            state: SlaveState::Instantiated,
        }
    }
}

impl Lifecycle {
    /// Current state.
    #[must_use]
    pub fn state(&self) -> SlaveState {
        self.state
    }

    /// Fails unless the state is one of `allowed`.
    pub fn require(&self, call: &'static str, allowed: &[SlaveState]) -> Result<(), SlaveError> {
        if allowed.contains(&self.state) {
            Ok(())
        } else {
            Err(SlaveError::Lifecycle {
                call,
                state: self.state,
            })
        }
    }

    /// `enter_initialization_mode`: Instantiated → Initialization.
    pub fn enter_initialization(&mut self) -> Result<(), SlaveError> {
        self.require("enter_initialization_mode", &[SlaveState::Instantiated])?;
        self.state = SlaveState::Initialization;
        Ok(())
    }

    /// `exit_initialization_mode`: Initialization → StepMode.
    pub fn exit_initialization(&mut self) -> Result<(), SlaveError> {
        self.require("exit_initialization_mode", &[SlaveState::Initialization])?;
        self.state = SlaveState::StepMode;
        Ok(())
    }

    /// `terminate`: any state but Terminated → Terminated.
    pub fn terminate(&mut self) -> Result<(), SlaveError> {
        self.require(
            "terminate",
            &[
                SlaveState::Instantiated,
                SlaveState::Initialization,
                SlaveState::StepMode,
            ],
        )?;
        self.state = SlaveState::Terminated;
        Ok(())
    }

    /// Calls allowed once initializing: setting/getting values.
    pub fn require_io(&self, call: &'static str) -> Result<(), SlaveError> {
        self.require(call, &[SlaveState::Initialization, SlaveState::StepMode])
    }

    /// Calls allowed only in step mode: stepping and checkpoints.
    pub fn require_step_mode(&self, call: &'static str) -> Result<(), SlaveError> {
        self.require(call, &[SlaveState::StepMode])
    }

    /// The checks every `do_step(current, step)` makes: step mode, `current`
    /// equal to the slave's own time `now`, and a non-empty step.
    pub fn begin_step(&self, current: Ticks, now: Ticks, step: Ticks) -> Result<(), SlaveError> {
        self.require_step_mode("do_step")?;
        if current != now {
            return Err(SlaveError::TimeMismatch {
                requested: current.0,
                actual: now.0,
            });
        }
        if step.0 == 0 {
            return Err(SlaveError::InvalidInput("step of zero ticks".into()));
        }
        Ok(())
    }
}

/// The single checkpoint slot of a slave (`save_state` / `restore_state`).
#[derive(Clone, Debug)]
pub struct Checkpoint<T: Clone> {
    saved: Option<T>,
}

impl<T: Clone> Default for Checkpoint<T> {
    fn default() -> Self {
        Self { saved: None }
    }
}

impl<T: Clone> Checkpoint<T> {
    /// Saves `state` (reusing the slot's allocation).
    pub fn save(&mut self, state: &T) {
        match &mut self.saved {
            Some(c) => c.clone_from(state),
            None => self.saved = Some(state.clone()),
        }
    }

    /// Overwrites `state` with the saved one.
    pub fn restore(&self, state: &mut T) -> Result<(), SlaveError> {
        let c = self
            .saved
            .as_ref()
            .ok_or_else(|| SlaveError::Fatal("restore_state without save_state".into()))?;
        state.clone_from(c);
        Ok(())
    }
}

/// Implements [`CoSimSlave`] for an enum whose variants each hold a boxed
/// slave with the same interface types, by delegating every call to the
/// variant present. Used by the partitions' "any model" slaves
/// (`bridge_proc::Bridge`, `vehicle_proc::Vehicle`).
///
/// ```
/// use interfaces::{delegate_slave, BridgeDescription, CoSimSlave, ContactLoads, DeckResponse};
/// # #[derive(Debug)] struct A; #[derive(Debug)] struct B;
/// # macro_rules! stub { ($t:ty) => { impl CoSimSlave for $t {
/// #   type Input = ContactLoads; type Output = DeckResponse; type Info = BridgeDescription;
/// #   fn info(&self) -> &BridgeDescription { unimplemented!() }
/// #   fn state(&self) -> interfaces::SlaveState { interfaces::SlaveState::Instantiated }
/// #   fn enter_initialization_mode(&mut self, _: interfaces::Ticks) -> Result<interfaces::StepOutcome, interfaces::SlaveError> { Ok(interfaces::StepOutcome::Ok) }
/// #   fn exit_initialization_mode(&mut self) -> Result<interfaces::StepOutcome, interfaces::SlaveError> { Ok(interfaces::StepOutcome::Ok) }
/// #   fn set_inputs(&mut self, _: &ContactLoads) -> Result<(), interfaces::SlaveError> { Ok(()) }
/// #   fn get_outputs(&mut self, _: &mut DeckResponse) -> Result<(), interfaces::SlaveError> { Ok(()) }
/// #   fn do_step(&mut self, _: interfaces::Ticks, _: interfaces::Ticks) -> Result<interfaces::StepOutcome, interfaces::SlaveError> { Ok(interfaces::StepOutcome::Ok) }
/// #   fn save_state(&mut self) -> Result<(), interfaces::SlaveError> { Ok(()) }
/// #   fn restore_state(&mut self) -> Result<(), interfaces::SlaveError> { Ok(()) }
/// #   fn terminate(&mut self) -> Result<(), interfaces::SlaveError> { Ok(()) } } } }
/// # stub!(A); stub!(B);
/// enum Either { A(Box<A>), B(Box<B>) }
/// delegate_slave!(Either { A, B }: ContactLoads => DeckResponse, BridgeDescription);
/// let mut s = Either::B(Box::new(B));
/// assert!(s.terminate().is_ok());
/// ```
#[macro_export]
macro_rules! delegate_slave {
    ($ty:ident { $($variant:ident),+ $(,)? }: $input:ty => $output:ty, $info:ty) => {
        impl $crate::CoSimSlave for $ty {
            type Input = $input;
            type Output = $output;
            type Info = $info;

            fn info(&self) -> &$info {
                match self { $(Self::$variant(s) => $crate::CoSimSlave::info(&**s),)+ }
            }

            fn state(&self) -> $crate::SlaveState {
                match self { $(Self::$variant(s) => $crate::CoSimSlave::state(&**s),)+ }
            }

            fn enter_initialization_mode(
                &mut self,
                start: $crate::Ticks,
            ) -> Result<$crate::StepOutcome, $crate::SlaveError> {
                match self { $(Self::$variant(s) => $crate::CoSimSlave::enter_initialization_mode(&mut **s, start),)+ }
            }

            fn exit_initialization_mode(
                &mut self,
            ) -> Result<$crate::StepOutcome, $crate::SlaveError> {
                match self { $(Self::$variant(s) => $crate::CoSimSlave::exit_initialization_mode(&mut **s),)+ }
            }

            fn set_inputs(&mut self, input: &$input) -> Result<(), $crate::SlaveError> {
                match self { $(Self::$variant(s) => $crate::CoSimSlave::set_inputs(&mut **s, input),)+ }
            }

            fn get_outputs(&mut self, out: &mut $output) -> Result<(), $crate::SlaveError> {
                match self { $(Self::$variant(s) => $crate::CoSimSlave::get_outputs(&mut **s, out),)+ }
            }

            fn do_step(
                &mut self,
                current: $crate::Ticks,
                step: $crate::Ticks,
            ) -> Result<$crate::StepOutcome, $crate::SlaveError> {
                match self { $(Self::$variant(s) => $crate::CoSimSlave::do_step(&mut **s, current, step),)+ }
            }

            fn save_state(&mut self) -> Result<(), $crate::SlaveError> {
                match self { $(Self::$variant(s) => $crate::CoSimSlave::save_state(&mut **s),)+ }
            }

            fn restore_state(&mut self) -> Result<(), $crate::SlaveError> {
                match self { $(Self::$variant(s) => $crate::CoSimSlave::restore_state(&mut **s),)+ }
            }

            fn terminate(&mut self) -> Result<(), $crate::SlaveError> {
                match self { $(Self::$variant(s) => $crate::CoSimSlave::terminate(&mut **s),)+ }
            }
        }
    };
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lifecycle_enforces_order() {
        let mut l = Lifecycle::default();
        assert!(l.require_step_mode("do_step").is_err());
        assert!(l.exit_initialization().is_err());
        l.enter_initialization().unwrap();
        assert!(l.require_io("set_inputs").is_ok());
        assert!(l.require_step_mode("do_step").is_err());
        l.exit_initialization().unwrap();
        assert!(l.require_step_mode("do_step").is_ok());
        l.terminate().unwrap();
        assert_eq!(
            l.require_io("get_outputs"),
            Err(SlaveError::Lifecycle {
                call: "get_outputs",
                state: SlaveState::Terminated
            })
        );
        assert!(l.terminate().is_err());
    }
}
