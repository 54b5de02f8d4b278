//! FMI 3.0 Co-Simulation: vbi vehicles exported as FMUs, and FMUs hosted as
//! vbi's vehicle.
//!
//! * [`layout`] — the variables of a vbi vehicle FMU and its
//!   `modelDescription.xml` (shared with the FMU's shared library, crate
//!   `vbi-vehicle`);
//! * [`package`] — writes the `.fmu` archive;
//! * [`description`] — unpacks an FMU, reads its model description, maps
//!   the contacts onto its variables;
//! * [`binding`] — the FMU's library and one instance (raw FMI 3.0 calls);
//! * [`slave`] — [`FmuVehicle`]: any FMI 3.0 CS FMU (vbi's or a third
//!   party's) served through the vehicle contract, with FMU-state rollbacks;
//! * [`standalone`] — an FMU run on a table of inputs, and its summary.

pub mod binding;
pub mod description;
pub mod layout;
pub mod package;
pub mod slave;
pub mod standalone;

pub use slave::{describe, FmuVehicle};
