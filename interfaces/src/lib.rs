//! # vbi interfaces — the co-simulation contract
//!
//! This crate is the only thing the vehicle partition (`vehicle-proc`), the bridge
//! partition (`bridge-proc`) and the orchestrator (`vbi`) share. It defines
//!
//! * [`slave`] — the co-simulation slave lifecycle, modelled on FMI 3.0
//!   Co-Simulation (instantiate → initialization mode → step mode → terminate,
//!   with `save_state`/`restore_state` for iterative coupling) and its result
//!   types (OK / warning, retryable `Discard`, fatal);
//! * [`data`] — the fixed-capacity, `#[repr(C)]`, heap-free interface data
//!   exchanged every time step and every coupling iteration
//!   ([`ContactLoads`] vehicle → bridge, [`DeckResponse`] bridge → vehicle);
//! * [`params`] — the model parameters a slave is instantiated from (these are
//!   also the scenario file's `[bridge]` and `[vehicle]` keys) with validation
//!   that names the offending key and the allowed range;
//! * [`newmark`] — the Newmark-β integrator family every partition uses;
//! * [`shm`] — the shared-memory wire protocol (iceoryx2) between the
//!   orchestrator and slave processes, and the slave-side server loop;
//! * [`time`] — simulation time as integer nanosecond [`Ticks`], never an
//!   accumulated `f64`.
//!
//! Sign conventions (shared by every crate): deck deflection and contact force
//! are positive **downward**; vehicle coordinates are positive **upward** from
//! static equilibrium; contact forces include gravity.

pub mod data;
pub mod grillage;
pub mod newmark;
pub mod params;
pub mod shm;
pub mod slave;
pub mod time;

pub use data::{
    ContactLoads, ContactPoint, DeckResponse, InterfaceData, VehicleMonitor, MAX_CONTACTS,
    MAX_MONITORS,
};
pub use grillage::{
    BearingParams, CrossBeamParams, GirderParams, GrillageParams, Restraint, SectionParams,
    SlabParams,
};
pub use params::{
    BridgeConfig, BridgeKind, BridgeParams, BridgeSolver, ContactModel, ContactParams, FmuContact,
    FmuParams, ParamError, ProfileKind, RoadParams, TrackCorrelation, VehicleConfig, VehicleModel,
    GRAVITY_MPS2,
};
pub use slave::{
    BridgeInfo, BridgeSlave, Checkpoint, CoSimSlave, ContactLayout, Lifecycle, SlaveError,
    SlaveState, StepOutcome, VehicleInfo, VehicleSlave,
};
pub use time::Ticks;
