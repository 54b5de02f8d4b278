//! Observers receive every accepted step (libcosim style); the history is one.

use interfaces::{DeckResponse, MAX_MONITORS, MAX_POINTS};
use serde::Serialize;

/// Every monitored bridge response of one step (all girders of a 3-D model).
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct MonitorSample {
    /// Valid monitors.
    pub count: usize,
    /// Deflection per monitor, m, downward positive.
    #[serde(skip)]
    pub deflection_m: [f64; MAX_MONITORS],
    /// Sagging moment per monitor, N·m.
    #[serde(skip)]
    pub moment_nm: [f64; MAX_MONITORS],
    /// Torque per monitor, N·m.
    #[serde(skip)]
    pub torque_nm: [f64; MAX_MONITORS],
    /// Valid reactions.
    pub reactions: usize,
    /// Upward reaction per support line, N.
    #[serde(skip)]
    pub reaction_n: [f64; MAX_MONITORS],
    /// Valid named output points.
    pub points: usize,
    /// Value per named output point (units in the bridge's description).
    #[serde(skip)]
    pub point_value: [f64; MAX_POINTS],
}

impl Default for MonitorSample {
    fn default() -> Self {
        Self {
            count: 0,
            deflection_m: [0.0; MAX_MONITORS],
            moment_nm: [0.0; MAX_MONITORS],
            torque_nm: [0.0; MAX_MONITORS],
            reactions: 0,
            reaction_n: [0.0; MAX_MONITORS],
            points: 0,
            point_value: [0.0; MAX_POINTS],
        }
    }
}

impl MonitorSample {
    /// Copies the monitored part of a deck response.
    #[must_use]
    pub fn of(deck: &DeckResponse) -> Self {
        let n = (deck.monitor_count as usize).min(MAX_MONITORS);
        let r = (deck.reaction_count as usize).min(MAX_MONITORS);
        let mut s = Self {
            count: n,
            reactions: r,
            ..Self::default()
        };
        s.deflection_m[..n].copy_from_slice(&deck.monitor_deflection_m[..n]);
        s.moment_nm[..n].copy_from_slice(&deck.monitor_moment_nm[..n]);
        s.torque_nm[..n].copy_from_slice(&deck.monitor_torque_nm[..n]);
        s.reaction_n[..r].copy_from_slice(&deck.reaction_n[..r]);
        let p = (deck.point_count as usize).min(MAX_POINTS);
        s.points = p;
        s.point_value[..p].copy_from_slice(&deck.point_value[..p]);
        s
    }
}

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
    /// First body roll, rad (left side up positive; 3-D trucks).
    pub body_roll_rad: f64,
    /// First body lateral acceleration, m/s² (+ left, the centripetal
    /// part included; steering 3-D trucks).
    pub body_lateral_acceleration_mps2: f64,
    /// First body yaw rate, rad/s (+ left).
    pub body_yaw_rate_radps: f64,
    /// First body's lateral offset from the lane centreline, m (+ left).
    pub lateral_offset_m: f64,
    /// Driver's road-wheel steer angle, rad (+ left).
    pub steer_angle_rad: f64,
    /// Specific force at the driver's seat, m/s², body axes `[x, y, z]` (the
    /// ISO 2631-1 input; components the vehicle does not report are 0).
    #[serde(skip)]
    pub seat_acceleration_mps2: [f64; 3],
    /// Coupling iterations of this step.
    pub iterations: usize,
    /// Final coupling residual of this step.
    pub residual: f64,
    /// All monitored responses (every girder, reactions).
    #[serde(skip)]
    pub monitors: MonitorSample,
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

/// Spare record buffers kept per thread ([`History::recycle`]): as many as a
/// batch has runs.
const SPARE_HISTORIES: usize = interfaces::shm::MAX_BATCH;

thread_local! {
    /// Emptied record buffers of this thread's finished runs.
    static SPARE: std::cell::RefCell<Vec<Vec<StepRecord>>> =
        const { std::cell::RefCell::new(Vec::new()) };
}

impl History {
    /// An empty history with room for `records` records: a buffer a finished
    /// run of this thread gave back ([`History::recycle`]) if there is one.
    #[must_use]
    pub fn with_capacity(records: usize) -> Self {
        let records = match SPARE.with(|s| s.borrow_mut().pop()) {
            Some(buf) if buf.capacity() >= records => buf,
            // (Not grown: a reallocation would copy the old block.)
            _ => Vec::with_capacity(records),
        };
        Self { records }
    }

    /// Gives the record buffer back for the next run of this thread (a
    /// sweep's). A crossing's records are a few MB (≈ 1 kB per step), one
    /// allocation each, which the allocator takes fresh from the kernel (a
    /// huge page, zeroed) and returns when the run ends: a sweep's batch of
    /// 64 runs zeroed them all again every batch — 4–5 % of a study's CPU
    /// samples. Reused, they are zeroed once per worker.
    pub fn recycle(self) {
        let mut buf = self.records;
        buf.clear();
        SPARE.with(|s| {
            let mut s = s.borrow_mut();
            if s.len() < SPARE_HISTORIES {
                s.push(buf);
            }
        });
    }
}

#[cfg(test)]
mod recycle_tests {
    use super::*;

    /// A history given back is the next run's buffer, empty; one too small
    /// for the next run is not grown (a new one is taken).
    #[test]
    fn a_recycled_history_is_the_next_runs_buffer_emptied() {
        let mut h = History::with_capacity(100);
        for _ in 0..100 {
            h.observe(&StepRecord::default());
        }
        let at = h.records.as_ptr();
        h.recycle();
        let next = History::with_capacity(80);
        assert!(next.records.is_empty());
        assert_eq!(next.records.as_ptr(), at);
        next.recycle();
        let bigger = History::with_capacity(1000);
        assert!(bigger.records.capacity() >= 1000);
        assert_ne!(bigger.records.as_ptr(), at);
    }
}
