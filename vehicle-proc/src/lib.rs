//! # vehicle-proc — the vehicle partition of vbi
//!
//! Multibody vehicle models served through the co-simulation contract of
//! [`interfaces`]: it takes [`interfaces::DeckResponse`] (deck deflection and
//! its total time derivative under each tyre) and returns
//! [`interfaces::ContactLoads`] (contact positions and forces, gravity
//! included). It depends on `interfaces` only.
//!
//! * [`model`] — linear vehicles assembled from parameters: moving force,
//!   sprung mass, quarter car, planar truck (bounce + pitch on N axles);
//! * [`road`] — road profiles under the wheels;
//! * [`slave`] — [`BuiltinVehicle`], the slave (Newmark average acceleration,
//!   the same family as the bridge).

pub mod model;
pub mod road;
pub mod slave;

pub use slave::{BuildError, BuiltinVehicle};
