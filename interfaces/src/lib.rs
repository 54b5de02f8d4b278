//! # vbi interfaces — the co-simulation contract
//!
//! This crate is the only thing the vehicle partition (`vehicle-proc`), the bridge
//! partition (`bridge-proc`) and the orchestrator (`vbi`) share, and it knows no
//! model: a partition adds or changes models without touching it. It defines
//!
//! * [`slave`] — the co-simulation slave lifecycle, modelled on FMI 3.0
//!   Co-Simulation (instantiate → initialization mode → step mode → terminate,
//!   with `save_state`/`restore_state` for iterative coupling), its result
//!   types (OK / warning, retryable `Discard`, fatal), and the two model
//!   *descriptions* a slave returns after instantiation ([`VehicleDescription`],
//!   [`BridgeDescription`]) — all the orchestrator may know of a model;
//! * [`config`] — what a slave is instantiated from: the raw scenario tables
//!   its partition owns, plus the run's kinematics;
//! * [`data`] — the fixed-capacity, `#[repr(C)]`, heap-free interface data
//!   exchanged every time step and every coupling iteration
//!   ([`ContactLoads`] vehicle → bridge, [`DeckResponse`] bridge → vehicle);
//! * [`validation`] — [`ParamError`] and [`Checker`], which name the
//!   offending key and the allowed range, for every partition's parameters;
//! * [`newmark`] — the Newmark-β integrator family every partition (and the
//!   monolithic reference) uses, so that coupled and monolithic solutions are
//!   the same discrete system;
//! * [`shm`] — the shared-memory wire protocol (iceoryx2) between the
//!   orchestrator and slave processes, and the slave-side server loop;
//! * [`time`] — simulation time as integer nanosecond [`Ticks`], never an
//!   accumulated `f64`.
//!
//! Sign conventions (shared by every crate): deck deflection and contact force
//! are positive **downward**; vehicle coordinates are positive **upward** from
//! static equilibrium; contact forces include gravity.

pub mod config;
pub mod data;
pub mod newmark;
pub mod shm;
pub mod slave;
pub mod time;
pub mod validation;

pub use config::{BridgeConfig, OutputPoint, PathGeometry, Tables, VehicleConfig, GRAVITY_MPS2};
pub use data::{
    ContactLoads, ContactPoint, DeckResponse, InterfaceData, VehicleMonitor, MAX_CONTACTS,
    MAX_MONITORS, MAX_POINTS,
};
pub use slave::{
    BridgeDescription, BridgeSlave, BuildFailure, Checkpoint, CoSimSlave, ContactInterface,
    ContactLayout, LateralLimits, Lifecycle, PointDescription, SlaveError, SlaveState, StepOutcome,
    VehicleDescription, VehicleMode, VehicleSlave,
};
pub use time::Ticks;
pub use validation::{Checker, ParamError};
