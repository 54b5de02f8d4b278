//! # bridge-proc — the bridge partition of vbi
//!
//! Finite-element bridge models served through the co-simulation contract of
//! [`interfaces`]: it takes [`interfaces::ContactLoads`] (where the tyres are
//! and how hard they push) and returns [`interfaces::DeckResponse`] (deck
//! deflection and its total time derivative at those points, plus monitored
//! deflections and moments). It depends on `interfaces` only; the vehicle is
//! never seen except through the contract.
//!
//! * [`beam`] — Euler–Bernoulli beam elements (Hermite cubics, consistent mass),
//!   simply supported or continuous;
//! * [`modal`] — generalised symmetric eigenproblem (faer), mass-normalised modes;
//! * [`slave`] — [`BeamBridge`], the slave: modal superposition, direct Newmark
//!   with Rayleigh damping, or quasi-static.

pub mod beam;
pub mod modal;
pub mod slave;

pub use slave::{BeamBridge, BuildError, Formulation};
