//! Simulation time as integer ticks.
//!
//! One tick is one nanosecond. Time is always `start + n · step` in ticks and
//! converted to seconds only where physics needs it, so a 10 s run with 10⁴
//! steps ends at exactly 10 s, whatever the transport, and two runs agree to
//! the bit.

use serde::{Deserialize, Serialize};

/// Ticks per second (1 tick = 1 ns).
pub const TICKS_PER_SECOND: u64 = 1_000_000_000;

/// A point in (or a span of) simulation time, in nanoseconds.
#[derive(
    Clone, Copy, Debug, Default, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize,
)]
#[repr(transparent)]
pub struct Ticks(pub u64);

impl Ticks {
    /// Zero time.
    pub const ZERO: Ticks = Ticks(0);

    /// Converts seconds to the nearest tick; `None` for negative, non-finite or
    /// out-of-range values.
    #[must_use]
    pub fn from_seconds(seconds: f64) -> Option<Ticks> {
        if !seconds.is_finite() || seconds < 0.0 {
            return None;
        }
        let t = (seconds * TICKS_PER_SECOND as f64).round();
        if t > u64::MAX as f64 / 2.0 {
            return None;
        }
        Some(Ticks(t as u64))
    }

    /// This time in seconds.
    #[must_use]
    pub fn as_seconds(self) -> f64 {
        // Split to keep full precision for long runs: whole seconds + remainder.
        let whole = self.0 / TICKS_PER_SECOND;
        let rem = self.0 % TICKS_PER_SECOND;
        whole as f64 + rem as f64 / TICKS_PER_SECOND as f64
    }

    /// `self + other`, saturating (never wraps).
    #[must_use]
    pub fn plus(self, other: Ticks) -> Ticks {
        Ticks(self.0.saturating_add(other.0))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn seconds_round_trip_exactly_for_step_multiples() {
        let dt = Ticks::from_seconds(0.001).unwrap();
        assert_eq!(dt, Ticks(1_000_000));
        let t = Ticks(dt.0 * 10_000);
        assert_eq!(t.as_seconds(), 10.0);
    }

    #[test]
    fn rejects_negative_and_nan() {
        assert!(Ticks::from_seconds(-1.0).is_none());
        assert!(Ticks::from_seconds(f64::NAN).is_none());
        assert!(Ticks::from_seconds(f64::INFINITY).is_none());
    }
}
