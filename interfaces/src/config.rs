//! What a slave is instantiated from.
//!
//! A partition receives the scenario tables it owns **raw**, as the user wrote
//! them (TOML converted to JSON values, `--set` overrides applied): the
//! vehicle partition `vehicle`, `road` and `contact`, the bridge partition
//! `bridge`. The contract does not know what is in them — each partition
//! parses and validates its own tables (reporting errors with dotted keys,
//! see [`crate::validation`]) — so a new model, or a third-party slave
//! process, needs no change here. Beside the tables, the configuration
//! carries what the orchestrator decides for the run (speed, start position,
//! monitor stations …), in SI units.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use crate::ParamError;
use serde::{Deserialize, Serialize};

/// Standard gravity, m/s².
pub const GRAVITY_MPS2: f64 = 9.81;

/// Raw scenario tables by name (e.g. `"vehicle"` → the `[vehicle]` table).
pub type Tables = BTreeMap<String, serde_json::Value>;

/// Resolves `path` against `base_dir` when it is relative.
#[must_use]
pub fn resolve_path(base_dir: Option<&str>, path: &str) -> PathBuf {
    let p = Path::new(path);
    match base_dir {
        Some(b) if p.is_relative() => Path::new(b).join(p),
        _ => p.to_owned(),
    }
}

/// What the vehicle slave is built from.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct VehicleConfig {
    /// The partition's raw tables: `vehicle`, and, if the scenario has them,
    /// `road` and `contact`.
    pub tables: Tables,
    /// Directory that relative file paths in the tables are relative to (the
    /// scenario file's directory).
    #[serde(default)]
    pub base_dir: Option<String>,
    /// Constant forward speed, m/s.
    pub speed_mps: f64,
    /// Front-axle position at tick 0, m from the left bridge end (negative on the approach).
    pub front_axle_start_m: f64,
    /// Gravity, m/s².
    pub gravity_mps2: f64,
    /// Range of x the wheels will cover, m (for precomputing the road).
    #[serde(default)]
    pub path_m: [f64; 2],
    /// Lateral offset of the lane centreline from the deck reference line, m
    /// (positive left): added to every contact's `y_m`.
    #[serde(default)]
    pub lane_offset_m: f64,
    /// Plan geometry of the lane centreline the vehicle drives along (since
    /// protocol v5; default: straight).
    #[serde(default, skip_serializing_if = "PathGeometry::is_straight")]
    pub path: PathGeometry,
}

/// Plan geometry of the lane centreline a vehicle drives along.
///
/// The orchestrator derives it from the bridge's description: a deck with
/// horizontal radius `R` (centre of curvature on the left) and a lane at
/// offset `y` give a circular lane of radius `R − y`, i.e. a curvature
/// `1/(R − y)`. The curve is taken to extend over the whole run (approach
/// and run-out included), so the vehicle enters in steady cornering. The
/// cross-slope (superelevation) is a property of the road surface and
/// belongs to the vehicle partition's `[road]` table.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PathGeometry {
    /// Curvature of the lane centreline, 1/m: positive when it turns left
    /// (centre of curvature on the left), 0 = straight.
    #[serde(default)]
    pub curvature_1pm: f64,
}

impl PathGeometry {
    /// The lane of a deck with horizontal radius `radius_m` (`None` =
    /// straight; centre on the left) at lateral offset `lane_offset_m`.
    #[must_use]
    pub fn of_lane(radius_m: Option<f64>, lane_offset_m: f64) -> Self {
        Self {
            curvature_1pm: radius_m.map_or(0.0, |r| 1.0 / (r - lane_offset_m)),
        }
    }

    /// Whether the path is straight.
    #[must_use]
    pub fn is_straight(&self) -> bool {
        self.curvature_1pm == 0.0
    }
}

/// A named response point the bridge reports every step (`[[output.points]]`).
///
/// Which `quantity` names a bridge model supports, with their units and
/// signs, is the bridge partition's to say (its description lists the points
/// it accepted, [`crate::BridgeDescription::points`]); errors about a point
/// name the key `output.points[i].<field>`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OutputPoint {
    /// Name (a column of history.csv, e.g. `L1`).
    pub name: String,
    /// Station along the reference line, m from the left end (give this or
    /// `station_fraction`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub station_m: Option<f64>,
    /// Station as a fraction of the deck length along the reference line
    /// (0 left end, 0.5 mid-length, 1 right end), instead of `station_m`: a
    /// point that stays at mid-span when a sweep changes the span.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub station_fraction: Option<f64>,
    /// Lateral offset from the reference line, m (positive left).
    #[serde(default)]
    pub offset_m: f64,
    /// Surface of a plate or shell model: `top`, `bottom` or `mid` (default).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub surface: Option<String>,
    /// The response, e.g. `deflection`, `moment`, `acceleration`.
    pub quantity: String,
}

impl OutputPoint {
    /// The point's station, m from the left end, on a deck `length_m` long:
    /// `station_m`, or `station_fraction × length_m`; the error (for point
    /// `i`) names the key and the allowed range.
    pub fn station(&self, i: usize, length_m: f64) -> Result<f64, ParamError> {
        let bad = |field: &str, value: String, allowed: String| ParamError {
            key: format!("output.points[{i}].{field}"),
            value,
            allowed,
        };
        match (self.station_m, self.station_fraction) {
            (Some(_), Some(_)) => Err(bad(
                "station_fraction",
                "given with station_m".into(),
                "either station_m (m) or station_fraction (of the deck length), not both".into(),
            )),
            (None, None) => Err(bad(
                "station_m",
                "missing".into(),
                "station_m (m from the left end) or station_fraction (0 … 1 of the deck length)"
                    .into(),
            )),
            (Some(x), None) if x.is_finite() && (0.0..=length_m).contains(&x) => Ok(x),
            (Some(x), None) => Err(bad(
                "station_m",
                crate::validation::number(x),
                format!(
                    "must be in [0, {}] (m along the deck)",
                    crate::validation::number(length_m)
                ),
            )),
            (None, Some(f)) if f.is_finite() && (0.0..=1.0).contains(&f) => Ok(f * length_m),
            (None, Some(f)) => Err(bad(
                "station_fraction",
                crate::validation::number(f),
                "must be in [0, 1] (of the deck length)".into(),
            )),
        }
    }
}

/// What the bridge slave is built from.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct BridgeConfig {
    /// The partition's raw tables: `bridge`.
    pub tables: Tables,
    /// Directory that relative file paths in the tables are relative to.
    #[serde(default)]
    pub base_dir: Option<String>,
    /// Monitor stations, m from the left end along the reference line.
    /// Deflection, moment and torque are reported there — for a model with
    /// several longitudinal deck lines once per line (monitor
    /// `station · lines + line`, lines right to left).
    pub monitors_m: Vec<f64>,
    /// Lateral offset of the vehicle's lane centreline, m (positive left). On a
    /// curved deck the vehicle's path coordinate runs along this lane.
    #[serde(default)]
    pub lane_offset_m: f64,
    /// Answer every step with the quasi-static response to the step's loads
    /// (the crawl-speed limit, used for the static reference of the impact
    /// factor) instead of integrating the dynamics.
    #[serde(default)]
    pub quasi_static: bool,
    /// Named response points reported every step, in the order of
    /// [`crate::DeckResponse::point_value`] (at most [`crate::MAX_POINTS`]).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub points: Vec<OutputPoint>,
}

impl VehicleConfig {
    /// The raw table `name`, if the scenario has it.
    #[must_use]
    pub fn table(&self, name: &str) -> Option<&serde_json::Value> {
        self.tables.get(name)
    }

    /// `path` resolved against [`VehicleConfig::base_dir`].
    #[must_use]
    pub fn resolve(&self, path: &str) -> PathBuf {
        resolve_path(self.base_dir.as_deref(), path)
    }
}

impl BridgeConfig {
    /// The raw table `name`, if the scenario has it.
    #[must_use]
    pub fn table(&self, name: &str) -> Option<&serde_json::Value> {
        self.tables.get(name)
    }

    /// `path` resolved against [`BridgeConfig::base_dir`].
    #[must_use]
    pub fn resolve(&self, path: &str) -> PathBuf {
        resolve_path(self.base_dir.as_deref(), path)
    }
}

#[cfg(test)]
mod tests {
    use super::OutputPoint;

    fn point(station_m: Option<f64>, station_fraction: Option<f64>) -> OutputPoint {
        OutputPoint {
            name: "P".into(),
            station_m,
            station_fraction,
            offset_m: 0.0,
            surface: None,
            quantity: "deflection".into(),
        }
    }

    #[test]
    fn a_station_is_given_in_metres_or_as_a_fraction_of_the_deck() {
        assert_eq!(point(Some(12.5), None).station(0, 40.0).unwrap(), 12.5);
        assert_eq!(point(None, Some(0.25)).station(0, 40.0).unwrap(), 10.0);
        let both = point(Some(1.0), Some(0.5)).station(3, 40.0).unwrap_err();
        assert_eq!(both.key, "output.points[3].station_fraction");
        let neither = point(None, None).station(1, 40.0).unwrap_err();
        assert_eq!(neither.key, "output.points[1].station_m");
        let off = point(Some(41.0), None).station(0, 40.0).unwrap_err();
        assert!(off.allowed.contains("[0, 40]"), "{}", off.allowed);
        let frac = point(None, Some(1.5)).station(2, 40.0).unwrap_err();
        assert_eq!(frac.key, "output.points[2].station_fraction");
    }
}
