//! Scenario files: raw TOML → validated [`Scenario`].
//!
//! Parsing is strict (unknown keys are errors) and every range error names the
//! file, the dotted key and the allowed range. `--set key=value` overrides are
//! applied to the TOML tree before validation, so they are checked the same way.

use std::path::{Path, PathBuf};

use interfaces::params::Checker;
use interfaces::{BridgeKind, BridgeParams, ContactParams, ParamError, RoadParams, VehicleModel};
use serde::{Deserialize, Serialize};

use crate::coupling::CouplingParams;

/// Why a scenario could not be loaded.
#[derive(thiserror::Error, Debug)]
pub enum ScenarioError {
    /// The file could not be read.
    #[error("cannot read scenario file `{path}`: {source}")]
    Read {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// TOML syntax error, unknown key or wrong type.
    #[error("{path}: {message}")]
    Parse {
        /// The file.
        path: PathBuf,
        /// The parser's message (names the key).
        message: String,
    },
    /// A `--set` override is malformed.
    #[error("--set `{0}`: expected KEY=VALUE with a dotted KEY such as run.speed=20")]
    BadOverride(String),
    /// One or more values are out of range.
    #[error("{path}: {}", .errors.iter().map(ToString::to_string).collect::<Vec<_>>().join("\n  "))]
    Invalid {
        /// The file.
        path: PathBuf,
        /// Every range error found.
        errors: Vec<ParamError>,
    },
}

/// `[run]`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RunParams {
    /// Vehicle speed, m/s (give this or `speed_kmh`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub speed: Option<f64>,
    /// Vehicle speed, km/h (alternative input to `speed`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub speed_kmh: Option<f64>,
    /// Time step, s.
    pub time_step: f64,
    /// Distance travelled before the front axle reaches the bridge, m.
    #[serde(default)]
    pub approach_length: f64,
    /// Time simulated after the last axle leaves the bridge, s.
    #[serde(default)]
    pub free_vibration: f64,
    /// Lateral offset of the lane centreline from the deck reference line, m
    /// (positive left; 3-D bridges). On a curved deck the vehicle follows the
    /// arc at this offset.
    #[serde(default)]
    pub lane_offset_m: f64,
}

impl RunParams {
    /// The speed in m/s (validated: exactly one of `speed`, `speed_kmh`).
    #[must_use]
    pub fn speed_mps(&self) -> f64 {
        self.speed
            .unwrap_or_else(|| self.speed_kmh.unwrap_or(0.0) / 3.6)
    }
}

/// `[output]`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OutputParams {
    /// Response point, m from the left end (default: midspan of the first span).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub point: Option<f64>,
    /// 3-D bridges: the girder whose response is the headline (index right to
    /// left, 0-based; default: the governing girder, i.e. the one with the
    /// largest static deflection). Every girder is reported in summary.json
    /// and history.csv anyway.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub girder: Option<usize>,
}

/// A whole scenario file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    /// Free text describing the case.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub description: Option<String>,
    /// The bridge.
    pub bridge: BridgeParams,
    /// The vehicle.
    pub vehicle: VehicleModel,
    /// The road (deck and approach) profile.
    #[serde(default)]
    pub road: RoadParams,
    /// Wheel–deck contact (single- or multi-point, separation).
    #[serde(default)]
    pub contact: ContactParams,
    /// Time stepping and kinematics.
    pub run: RunParams,
    /// Coupling scheme and convergence control.
    #[serde(default)]
    pub coupling: CouplingParams,
    /// What is reported.
    #[serde(default)]
    pub output: OutputParams,
    /// Directory of the scenario file (relative paths in it are relative to this).
    #[serde(skip)]
    pub base_dir: Option<PathBuf>,
    /// Imported modal model: the lateral offsets of its deck lines, m (read at load).
    #[serde(skip)]
    pub imported_lines_m: Vec<f64>,
    /// FMU vehicle: front-to-rear contact distance, m (read at load).
    #[serde(skip)]
    pub fmu_length_m: f64,
}

impl Scenario {
    /// Reads, overrides and validates a scenario file.
    pub fn load(path: &Path, overrides: &[String]) -> Result<Self, ScenarioError> {
        let text = std::fs::read_to_string(path).map_err(|source| ScenarioError::Read {
            path: path.to_owned(),
            source,
        })?;
        Self::from_toml(&text, path, overrides)
    }

    /// Parses scenario text; `path` is used in messages only.
    pub fn from_toml(text: &str, path: &Path, overrides: &[String]) -> Result<Self, ScenarioError> {
        let parse_err = |message: String| ScenarioError::Parse {
            path: path.to_owned(),
            message,
        };
        let mut table: toml::Table = toml::from_str(text).map_err(|e| parse_err(e.to_string()))?;
        for o in overrides {
            apply_override(&mut table, o)?;
        }
        let mut scenario: Scenario = table
            .try_into()
            .map_err(|e: toml::de::Error| parse_err(e.to_string()))?;
        scenario.base_dir = path.parent().map(|p| {
            if p.as_os_str().is_empty() {
                Path::new(".")
            } else {
                p
            }
            .to_owned()
        });
        let mut errors = scenario.validate();
        if errors.is_empty() && scenario.bridge.model == BridgeKind::ImportedModes {
            let file = scenario.resolved_bridge().modal_file.unwrap_or_default();
            match bridge_proc::imported::ModalDeck::read(Path::new(&file)) {
                Ok(deck) => scenario.imported_lines_m = deck.grid.offsets_m,
                Err(e) => errors.push(ParamError {
                    key: "bridge.modal_file".into(),
                    value: format!("{file:?}"),
                    allowed: e.to_string(),
                }),
            }
            errors.extend(scenario.check_lane());
        }
        if errors.is_empty() {
            if let VehicleModel::Fmu(p) = &scenario.resolved_vehicle() {
                match vehicle_proc::fmu::fmu_contacts(p) {
                    Ok((contacts, can_state)) => {
                        scenario.fmu_length_m = contacts.iter().map(|c| -c.0).fold(0.0, f64::max);
                        if !can_state && scenario.coupling.scheme.name() != "explicit" {
                            errors.push(ParamError {
                                key: "coupling.scheme".into(),
                                value: format!("\"{}\"", scenario.coupling.scheme.name()),
                                allowed: format!(
                                    "the FMU `{}` cannot save and restore its state (canGetAndSetFMUState is not true), which iterative coupling needs for its rollbacks; use \"explicit\"",
                                    p.fmu
                                ),
                            });
                        }
                    }
                    Err(e) => errors.push(ParamError {
                        key: "vehicle.fmu".into(),
                        value: format!("{:?}", p.fmu),
                        allowed: e.to_string(),
                    }),
                }
            }
        }
        if errors.is_empty() {
            Ok(scenario)
        } else {
            Err(ScenarioError::Invalid {
                path: path.to_owned(),
                errors,
            })
        }
    }

    /// The response point, m.
    #[must_use]
    pub fn output_point_m(&self) -> f64 {
        self.output
            .point
            .unwrap_or_else(|| self.bridge.spans.first().copied().unwrap_or(0.0) / 2.0)
    }

    /// Every range error of the scenario.
    #[must_use]
    pub fn validate(&self) -> Vec<ParamError> {
        let mut errors = self.bridge.validate();
        errors.extend(self.vehicle.validate());
        errors.extend(self.road.validate());
        errors.extend(self.contact.validate());
        let mut c = Checker::new("run");
        match (self.run.speed, self.run.speed_kmh) {
            (Some(v), None) => c.range("speed", v, 0.01, 150.0, false, "m/s"),
            (None, Some(v)) => c.range("speed_kmh", v, 0.036, 540.0, false, "km/h"),
            (Some(_), Some(_)) => c.fail(
                "speed",
                "both `speed` and `speed_kmh`".into(),
                "give exactly one of `speed` (m/s) or `speed_kmh` (km/h)".into(),
            ),
            (None, None) => c.fail(
                "speed",
                "missing".into(),
                "give `speed` (m/s) or `speed_kmh` (km/h)".into(),
            ),
        }
        c.range("time_step", self.run.time_step, 1e-6, 0.1, false, "s");
        c.range(
            "approach_length",
            self.run.approach_length,
            0.0,
            10_000.0,
            false,
            "m",
        );
        c.range(
            "free_vibration",
            self.run.free_vibration,
            0.0,
            600.0,
            false,
            "s",
        );
        c.range(
            "lane_offset_m",
            self.run.lane_offset_m,
            -50.0,
            50.0,
            false,
            "m",
        );
        errors.extend(c.finish());
        if self.bridge.model == BridgeKind::Grillage {
            errors.extend(self.check_lane());
        }
        errors.extend(self.coupling.validate());
        let mut c = Checker::new("output");
        if let Some(p) = self.output.point {
            c.range(
                "point",
                p,
                0.0,
                self.bridge.length_m(),
                false,
                "m from the left end, on the bridge",
            );
        }
        errors.extend(c.finish());
        // Step count bound (keeps a typo from asking for 10⁹ steps).
        if errors.is_empty() {
            let steps = self.duration_s() / self.run.time_step;
            if steps > 5.0e7 {
                let mut c = Checker::new("run");
                c.fail(
                    "time_step",
                    format!("{}", self.run.time_step),
                    format!("the run would take {steps:.3e} steps; at most 5e7"),
                );
                errors.extend(c.finish());
            }
        }
        errors
    }

    /// Girder line offsets of a 3-D bridge, m, right to left (empty for the beam).
    #[must_use]
    pub fn girder_offsets_m(&self) -> Vec<f64> {
        match (&self.bridge.model, &self.bridge.grillage) {
            (BridgeKind::Grillage, Some(g)) => g.sorted_offsets(),
            (BridgeKind::ImportedModes, _) => self.imported_lines_m.clone(),
            _ => Vec::new(),
        }
    }

    /// Index of the headline monitor: `output.girder`; `None` for a 3-D
    /// bridge without it (the governing girder is chosen after the static
    /// reference); 0 for the beam.
    #[must_use]
    pub fn output_girder(&self) -> Option<usize> {
        if self.girder_offsets_m().is_empty() {
            return Some(0);
        }
        self.output.girder
    }

    /// Lane and output-girder checks of a 3-D bridge.
    fn check_lane(&self) -> Vec<ParamError> {
        let mut c = Checker::new("run");
        let half = match &self.bridge.grillage {
            Some(g) if self.bridge.model == BridgeKind::Grillage => g.deck_width_m / 2.0,
            _ => f64::INFINITY,
        };
        if half.is_finite() {
            c.range(
                "lane_offset_m",
                self.run.lane_offset_m,
                -half,
                half,
                false,
                "m, within ±deck_width_m/2 of the reference line",
            );
        }
        let mut errors = c.finish();
        let n = self.girder_offsets_m().len();
        if let Some(g) = self.output.girder {
            let mut c = Checker::new("output");
            c.count("girder", g, 0, n.saturating_sub(1));
            errors.extend(c.finish());
        }
        errors
    }

    /// The bridge with a relative `modal_file` resolved against the scenario's directory.
    #[must_use]
    pub fn resolved_bridge(&self) -> BridgeParams {
        let mut b = self.bridge.clone();
        if let (Some(f), Some(base)) = (&b.modal_file, &self.base_dir) {
            let p = Path::new(f);
            if p.is_relative() {
                b.modal_file = Some(base.join(p).to_string_lossy().into_owned());
            }
        }
        b
    }

    /// The vehicle with a relative `fmu` path resolved against the scenario's directory.
    #[must_use]
    pub fn resolved_vehicle(&self) -> VehicleModel {
        let mut v = self.vehicle.clone();
        if let (VehicleModel::Fmu(p), Some(base)) = (&mut v, &self.base_dir) {
            if Path::new(&p.fmu).is_relative() {
                p.fmu = base.join(&p.fmu).to_string_lossy().into_owned();
            }
        }
        v
    }

    /// Front-to-rear axle distance, m.
    #[must_use]
    pub fn vehicle_length_m(&self) -> f64 {
        match self.vehicle {
            VehicleModel::Fmu(_) => self.fmu_length_m,
            ref v => vehicle_length_m(v),
        }
    }

    /// The road with a relative `file` resolved against the scenario's directory.
    #[must_use]
    pub fn resolved_road(&self) -> RoadParams {
        let mut r = self.road.clone();
        if let (Some(f), Some(base)) = (&r.file, &self.base_dir) {
            let p = Path::new(f);
            if p.is_relative() {
                r.file = Some(base.join(p).to_string_lossy().into_owned());
            }
        }
        r
    }

    /// Simulated duration, s: approach + bridge + vehicle length, then free vibration.
    #[must_use]
    pub fn duration_s(&self) -> f64 {
        let wheelbase = self.vehicle_length_m();
        (self.run.approach_length + self.bridge.length_m() + wheelbase) / self.run.speed_mps()
            + self.run.free_vibration
    }
}

/// Distance from the front to the rear axle, m.
#[must_use]
pub fn vehicle_length_m(v: &VehicleModel) -> f64 {
    match v {
        VehicleModel::MovingForce(p) => p.axle_spacings.iter().sum(),
        VehicleModel::PlanarTruck(p) => {
            p.axle_positions.first().copied().unwrap_or(0.0)
                - p.axle_positions.last().copied().unwrap_or(0.0)
        }
        VehicleModel::SprungMass(_) | VehicleModel::QuarterCar(_) => 0.0,
        VehicleModel::HalfCar(p) => p.front_distance + p.rear_distance,
        other => other.truck_3d().map_or(0.0, |t| truck_3d_length(&t)),
    }
}

fn truck_3d_length(p: &interfaces::params::Truck3dParams) -> f64 {
    let pos = p.body_positions();
    let x: Vec<f64> = p
        .axles
        .iter()
        .filter(|a| a.body < pos.len())
        .map(|a| pos[a.body] + a.x)
        .collect();
    match (x.first(), x.last()) {
        (Some(f), Some(r)) => f - r,
        _ => 0.0,
    }
}

/// Applies `a.b.c=value` to the TOML tree. The value is parsed as TOML
/// (numbers, booleans, arrays, quoted strings); anything else is a bare string.
fn apply_override(table: &mut toml::Table, spec: &str) -> Result<(), ScenarioError> {
    let (key, raw) = spec
        .split_once('=')
        .ok_or_else(|| ScenarioError::BadOverride(spec.into()))?;
    let parts: Vec<&str> = key.trim().split('.').collect();
    if parts.iter().any(|p| p.is_empty()) {
        return Err(ScenarioError::BadOverride(spec.into()));
    }
    let value = toml::from_str::<toml::Table>(&format!("v = {}", raw.trim()))
        .ok()
        .and_then(|mut t| t.remove("v"))
        .unwrap_or_else(|| toml::Value::String(raw.trim().to_owned()));
    let mut node = table;
    for p in &parts[..parts.len() - 1] {
        node = node
            .entry((*p).to_owned())
            .or_insert_with(|| toml::Value::Table(toml::Table::new()))
            .as_table_mut()
            .ok_or_else(|| ScenarioError::BadOverride(spec.into()))?;
    }
    node.insert(parts[parts.len() - 1].to_owned(), value);
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    const BASE: &str = r#"
[bridge]
spans = [30.0]
flexural_rigidity = 5.0e10
mass_per_length = 12000.0
[vehicle]
model = "sprung-mass"
mass = 10000.0
stiffness = 1.0e6
[run]
speed = 20.0
time_step = 0.001
"#;

    #[test]
    fn parses_with_defaults() {
        let s = Scenario::from_toml(BASE, Path::new("x.toml"), &[]).unwrap();
        assert_eq!(s.output_point_m(), 15.0);
        assert_eq!(s.bridge.elements_per_span, 40);
        assert!((s.duration_s() - 1.5).abs() < 1e-12);
    }

    #[test]
    fn overrides_apply_and_are_validated() {
        let s = Scenario::from_toml(BASE, Path::new("x.toml"), &["run.speed=25".into()]).unwrap();
        assert_eq!(s.run.speed, Some(25.0));
        let e = Scenario::from_toml(BASE, Path::new("x.toml"), &["vehicle.mass=-3".into()])
            .unwrap_err();
        let msg = e.to_string();
        assert!(
            msg.contains("x.toml") && msg.contains("vehicle.mass") && msg.contains("> 0"),
            "{msg}"
        );
    }

    #[test]
    fn unknown_key_is_named() {
        let e = Scenario::from_toml(&format!("{BASE}\nspeeed = 3\n"), Path::new("y.toml"), &[])
            .unwrap_err();
        let msg = e.to_string();
        assert!(msg.contains("y.toml") && msg.contains("speeed"), "{msg}");
    }

    #[test]
    fn speed_kmh_converts() {
        let text = BASE.replace("speed = 20.0", "speed_kmh = 72.0");
        let s = Scenario::from_toml(&text, Path::new("x.toml"), &[]).unwrap();
        assert!((s.run.speed_mps() - 20.0).abs() < 1e-12);
    }
}
