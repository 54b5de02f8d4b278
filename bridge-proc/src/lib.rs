//! # bridge-proc — the bridge partition of vbi
//!
//! Finite-element bridge models served through the co-simulation contract of
//! [`interfaces`]: it takes [`interfaces::ContactLoads`] (where the tyres are
//! and how hard they push) and returns [`interfaces::DeckResponse`] (deck
//! deflection and its total time derivative at those points, plus monitored
//! deflections, moments, torques and support reactions). It depends on
//! `interfaces` only; the vehicle is never seen except through the contract.
//! The partition owns its models' parameters and validation: the orchestrator
//! passes the raw `[bridge]` table and learns about the bridge from its
//! [`interfaces::BridgeDescription`].
//!
//! * [`params`] — the `[bridge]` table: model, spans, solver;
//! * [`setup`] — the table parsed and validated; [`describe`];
//! * [`points`] — the named output points each model reports;
//! * [`beam`] — planar Euler–Bernoulli beam elements (Hermite cubics,
//!   consistent mass), simply supported or continuous;
//! * [`frame`] — the 3-D frame element (6 DOF per node, torsion, rigid offsets);
//! * [`grillage`] — the `[bridge.grillage]` table and the grillage generator
//!   (girders, slab, cross-beams, bearings, straight or curved), the assembled
//!   [`grillage::FrameModel`];
//! * [`deck`] — the deck surface grid: wheel position → nodal weights;
//! * [`imported`] — modal deck models read from / written to JSON or CSV;
//! * [`eigen`] — sparse shift-invert Lanczos for the big models;
//! * [`modal`] — generalised symmetric eigenproblem (faer), mass-normalised modes;
//! * [`shell`] — the flat shell element, shell models and their generators;
//! * [`sparse`] — sparse symmetric matrices on one pattern and their factors;
//! * [`solver`] — the structural dynamics every slave shares: modal (with the
//!   static correction), direct Newmark on the sparse system, quasi-static;
//! * [`slave`] — [`BeamBridge`]; [`deck_slave`] — [`DeckBridge`] (3-D and
//!   imported); [`shell_slave`] — [`ShellBridge`] (box girders, slabs on
//!   girders); [`any`] — [`Bridge`], any of them behind one slave;
//! * [`cache`] — the process-wide cache of prepared bridges.

pub mod any;
pub mod beam;
pub mod cache;
pub mod deck;
pub mod deck_slave;
pub mod eigen;
pub mod frame;
pub mod grillage;
pub mod imported;
pub mod modal;
pub mod params;
pub mod points;
pub mod setup;
pub mod shell;
pub mod shell_slave;
pub mod slave;
pub mod solver;
pub mod sparse;

pub use any::Bridge;
pub use deck_slave::DeckBridge;
pub use setup::{describe, BridgeSetup};
pub use shell_slave::ShellBridge;
pub use slave::{BeamBridge, BuildError, Formulation};
