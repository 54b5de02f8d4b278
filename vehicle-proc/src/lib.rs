//! # vehicle-proc — the vehicle partition of vbi
//!
//! Multibody vehicle models served through the co-simulation contract of
//! [`interfaces`]: it takes [`interfaces::DeckResponse`] (deck deflection and
//! its total time derivative under each tyre) and returns
//! [`interfaces::ContactLoads`] (contact positions and forces, gravity
//! included). It depends on `interfaces` only (and the `fmi` crate for FMUs).
//! The partition owns its models' parameters, presets and validation: the
//! orchestrator passes the raw `[vehicle]`, `[road]` and `[contact]` tables
//! and learns about the vehicle from its [`interfaces::VehicleDescription`].
//!
//! * [`params`] — the `[vehicle]` table: model parameters and presets;
//! * [`contact`] — the `[contact]` table: single point or tyre patch, separation;
//! * [`road`] — the `[road]` table and road profiles under the wheels
//!   (ISO 8608 random, measured), spectra and classification;
//! * [`setup`] — the tables parsed and validated; [`describe`];
//! * [`model`] — linear vehicles assembled from parameters: moving force,
//!   sprung mass, quarter car, planar and 3-D trucks;
//! * [`lateral`] — the 3-D trucks' lateral dynamics on a (curved) lane:
//!   sway and yaw per body, Fiala tyres, the preview driver, the
//!   constant-speed drive and the load transfer into the vertical model;
//! * [`turn`] — steady turns (entry state, the crawl-speed state of the
//!   static reference, sliding and roll-over limits, driver stability);
//! * [`slave`] — [`BuiltinVehicle`], the slave (Newmark average acceleration,
//!   the same family as the bridge);
//! * [`fmu`] — FMI 3.0: vbi vehicles exported as FMUs, third-party FMUs hosted
//!   as [`FmuVehicle`] (with FMU-state rollbacks);
//! * [`any`] — [`Vehicle`], either one behind one slave.

pub mod any;
pub mod contact;
pub mod fmu;
pub mod lateral;
pub mod model;
pub mod params;
pub mod road;
pub mod setup;
pub mod slave;
pub mod turn;

pub use any::Vehicle;
pub use fmu::FmuVehicle;
pub use setup::{describe, VehicleSetup};
pub use slave::{BuildError, BuiltinVehicle, VehicleSnapshot};
