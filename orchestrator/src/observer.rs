//! Observers receive every accepted step (libcosim style); the history is one.

use serde::Serialize;

/// Everything reported about one accepted time step.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct StepRecord {
    /// Time, s.
    pub t: f64,
    /// Front-axle position, m from the left end (negative on the approach).
    pub vehicle_x: f64,
    /// Deflection at the response point, m, downward positive.
    pub deflection_m: f64,
    /// Sagging bending moment at the response point, N·m.
    pub moment_nm: f64,
    /// Sum of the contact forces, N (gravity included).
    pub contact_force_n: f64,
    /// First body vertical displacement from equilibrium, m (up positive).
    pub body_displacement_m: f64,
    /// First body vertical acceleration, m/s² (up positive; 0 for moving-force).
    pub body_acceleration_mps2: f64,
    /// First body pitch, rad (nose up positive).
    pub body_pitch_rad: f64,
    /// Coupling iterations of this step.
    pub iterations: usize,
    /// Final coupling residual of this step.
    pub residual: f64,
}

/// Receives accepted steps.
pub trait Observer {
    /// Called once per accepted step (and once for the initial state).
    fn observe(&mut self, record: &StepRecord);
}

/// Keeps every record in memory.
#[derive(Clone, Debug, Default)]
pub struct History {
    /// The records, in time order.
    pub records: Vec<StepRecord>,
}

impl Observer for History {
    fn observe(&mut self, record: &StepRecord) {
        self.records.push(*record);
    }
}
