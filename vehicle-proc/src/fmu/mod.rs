//! FMI 3.0 Co-Simulation: vbi vehicles exported as FMUs, and FMUs hosted as
//! vbi's vehicle.
//!
//! * [`layout`] — the variables of a vbi vehicle FMU and its
//!   `modelDescription.xml` (shared with the FMU's shared library, crate
//!   `vbi-vehicle-fmu`);
//! * [`package`] — writes the `.fmu` archive;
//! * [`host`] — [`FmuVehicle`]: any FMI 3.0 CS FMU (vbi's or a third party's)
//!   served through the vehicle contract, with FMU-state rollbacks.

pub mod host;
pub mod layout;
pub mod package;

pub use host::{fmu_contacts, FmuVehicle};
