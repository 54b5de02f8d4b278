//! # vehicle-proc — the vehicle partition of vbi
//!
//! Multibody vehicle models served through the co-simulation contract of
//! [`interfaces`]: it takes [`interfaces::DeckResponse`] (deck deflection and
//! its total time derivative under each tyre) and returns
//! [`interfaces::ContactLoads`] (contact positions and forces, gravity
//! included). It depends on `interfaces` only (and the `fmi` crate for FMUs).
//!
//! * [`model`] — linear vehicles assembled from parameters: moving force,
//!   sprung mass, quarter car, planar and 3-D trucks;
//! * [`road`] — road profiles under the wheels;
//! * [`slave`] — [`BuiltinVehicle`], the slave (Newmark average acceleration,
//!   the same family as the bridge);
//! * [`fmu`] — FMI 3.0: vbi vehicles exported as FMUs, third-party FMUs hosted
//!   as [`FmuVehicle`] (with FMU-state rollbacks);
//! * [`any`] — [`Vehicle`], either one behind one slave.

pub mod any;
pub mod fmu;
pub mod model;
pub mod road;
pub mod slave;

pub use any::Vehicle;
pub use fmu::FmuVehicle;
pub use slave::{BuildError, BuiltinVehicle, VehicleSnapshot};
