//! Road (deck surface) profiles seen by the wheels.
//!
//! The vehicle partition owns the road: a profile `r(x, y)` (m, up positive)
//! and its slope enter the tyre forces with the total-derivative contact
//! velocity `v r′(x)`.

/// A road surface profile.
pub trait Road: std::fmt::Debug + Send {
    /// Elevation `r` (m, up positive) and slope `dr/dx` at `(x, y)`.
    fn elevation_and_slope(&self, x_m: f64, y_m: f64) -> (f64, f64);
}

/// A perfectly smooth road.
#[derive(Clone, Copy, Debug, Default)]
pub struct Smooth;

impl Road for Smooth {
    fn elevation_and_slope(&self, _x_m: f64, _y_m: f64) -> (f64, f64) {
        (0.0, 0.0)
    }
}
