//! Scenario files: raw TOML → validated [`Scenario`].
//!
//! The orchestrator owns and parses `[run]`, `[coupling]` and `[output]`. The
//! partition tables — `[vehicle]`, `[road]`, `[contact]` for the vehicle,
//! `[bridge]` for the bridge — are passed to the partitions raw (TOML
//! converted to JSON values): each partition parses and validates its own and
//! returns its model's description ([`partitions::describe_vehicle`],
//! [`partitions::describe_bridge`]), from which the orchestrator learns what
//! it needs (vehicle length, bridge length, deck width, lines, state
//! support). Parsing is strict (unknown keys are errors) and every error names
//! the file, the dotted key and the allowed range. `--set key=value`
//! overrides are applied to the TOML tree first, so they are checked the same
//! way.

use std::path::{Path, PathBuf};

use interfaces::validation::parse_table;
use interfaces::{
    BridgeConfig, BridgeDescription, BuildFailure, Checker, ParamError, Tables, VehicleConfig,
    VehicleDescription, GRAVITY_MPS2,
};
use serde::{Deserialize, Serialize};

use crate::coupling::CouplingParams;
use crate::partitions::{self, Describer};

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
    /// TOML syntax error, unknown table or a missing one.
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
    /// One or more values are out of range (or a key is unknown or of the wrong type).
    #[error("{path}: {}", .errors.iter().map(ToString::to_string).collect::<Vec<_>>().join("\n  "))]
    Invalid {
        /// The file.
        path: PathBuf,
        /// Every error found.
        errors: Vec<ParamError>,
    },
    /// A partition could not describe its model (not a parameter error).
    #[error("{path}: {role}: {message}")]
    Partition {
        /// The file.
        path: PathBuf,
        /// `vehicle` or `bridge`.
        role: &'static str,
        /// The partition's message.
        message: String,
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
    /// Named response points (`[[output.points]]`: `name`, `station_m`,
    /// `offset_m`, `surface`, `quantity`), reported every step with their
    /// dynamic and static peaks and impact factors; the quantities a bridge
    /// model offers are listed in `bridge_proc::points`.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub points: Vec<interfaces::OutputPoint>,
}

/// The tables a scenario file may have.
const TABLES: [&str; 8] = [
    "description",
    "bridge",
    "vehicle",
    "road",
    "contact",
    "run",
    "coupling",
    "output",
];
/// The tables the vehicle partition owns.
const VEHICLE_TABLES: [&str; 3] = ["vehicle", "road", "contact"];

/// How the partitions are asked about their models while loading.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Describers {
    /// The vehicle partition.
    pub vehicle: Describer,
    /// The bridge partition.
    pub bridge: Describer,
}

/// A whole scenario: the orchestrator's tables typed and validated, the
/// partitions' tables raw, and the partitions' descriptions of their models.
#[derive(Clone, Debug, PartialEq)]
pub struct Scenario {
    /// Free text describing the case.
    pub description: Option<String>,
    /// Raw tables of the vehicle partition (`vehicle`, and `road`, `contact` if given).
    pub vehicle_tables: Tables,
    /// Raw tables of the bridge partition (`bridge`).
    pub bridge_tables: Tables,
    /// Time stepping and kinematics.
    pub run: RunParams,
    /// Coupling scheme and convergence control.
    pub coupling: CouplingParams,
    /// What is reported.
    pub output: OutputParams,
    /// Directory of the scenario file (relative paths in it are relative to this).
    pub base_dir: Option<PathBuf>,
    /// The vehicle partition's description of its model (before instantiation).
    pub vehicle: VehicleDescription,
    /// The bridge partition's description of its model (before instantiation:
    /// no frequencies yet).
    pub bridge: BridgeDescription,
}

fn to_json(v: &toml::Value) -> serde_json::Value {
    serde_json::to_value(v).expect("TOML values are JSON values")
}

impl Scenario {
    /// Reads, overrides and validates a scenario file.
    pub fn load(path: &Path, overrides: &[String]) -> Result<Self, ScenarioError> {
        Self::load_with(path, overrides, &Describers::default())
    }

    /// [`Scenario::load`], asking the given describers about the models.
    pub fn load_with(
        path: &Path,
        overrides: &[String],
        describers: &Describers,
    ) -> Result<Self, ScenarioError> {
        let text = std::fs::read_to_string(path).map_err(|source| ScenarioError::Read {
            path: path.to_owned(),
            source,
        })?;
        Self::from_toml_with(&text, path, overrides, describers)
    }

    /// Parses scenario text; `path` is used in messages and for relative paths.
    pub fn from_toml(text: &str, path: &Path, overrides: &[String]) -> Result<Self, ScenarioError> {
        Self::from_toml_with(text, path, overrides, &Describers::default())
    }

    /// [`Scenario::from_toml`], asking the given describers about the models.
    pub fn from_toml_with(
        text: &str,
        path: &Path,
        overrides: &[String],
        describers: &Describers,
    ) -> Result<Self, ScenarioError> {
        let parse_err = |message: String| ScenarioError::Parse {
            path: path.to_owned(),
            message,
        };
        let table: toml::Table = toml::from_str(text).map_err(|e| parse_err(e.to_string()))?;
        let serde_json::Value::Object(mut table) = to_json(&toml::Value::Table(table)) else {
            unreachable!("a TOML table is a JSON object")
        };
        for o in overrides {
            apply_override(&mut table, o)?;
        }
        if let Some(k) = table.keys().find(|k| !TABLES.contains(&k.as_str())) {
            return Err(parse_err(format!(
                "unknown field `{k}`, expected one of {}",
                TABLES.map(|t| format!("`{t}`")).join(", ")
            )));
        }
        for required in ["bridge", "vehicle", "run"] {
            if !table.contains_key(required) {
                return Err(parse_err(format!("missing field `{required}`")));
            }
        }
        let description = match table.get("description") {
            None => None,
            Some(serde_json::Value::String(s)) => Some(s.clone()),
            Some(other) => {
                return Err(parse_err(format!(
                    "key `description`: a string, not `{other}`"
                )))
            }
        };
        let json = |k: &str| table.get(k).cloned();
        let mut errors = Vec::new();
        let run = parse_table::<RunParams>("run", json("run").as_ref());
        let coupling = parse_table::<CouplingParams>("coupling", json("coupling").as_ref());
        let output = parse_table::<OutputParams>("output", json("output").as_ref());
        let (run, coupling, output) = match (run, coupling, output) {
            (Ok(r), Ok(c), Ok(o)) => (r, c, o),
            (r, c, o) => {
                errors.extend([r.err(), c.err(), o.err()].into_iter().flatten());
                return Err(ScenarioError::Invalid {
                    path: path.to_owned(),
                    errors,
                });
            }
        };
        let base_dir = Some(
            path.parent()
                .map(|p| {
                    if p.as_os_str().is_empty() {
                        Path::new(".")
                    } else {
                        p
                    }
                    .to_owned()
                })
                .unwrap_or_else(|| PathBuf::from(".")),
        );
        let vehicle_tables: Tables = VEHICLE_TABLES
            .iter()
            .filter_map(|k| json(k).map(|v| ((*k).to_owned(), v)))
            .collect();
        let bridge_tables: Tables = json("bridge")
            .map(|v| ("bridge".to_owned(), v))
            .into_iter()
            .collect();
        errors.extend(validate_run(&run));
        errors.extend(coupling.validate());
        let base = base_dir.as_ref().map(|b| b.to_string_lossy().into_owned());
        let vehicle_config = VehicleConfig {
            tables: vehicle_tables.clone(),
            base_dir: base.clone(),
            speed_mps: run.speed_mps(),
            front_axle_start_m: -run.approach_length,
            gravity_mps2: GRAVITY_MPS2,
            path_m: [0.0, 0.0],
            lane_offset_m: run.lane_offset_m,
            path: interfaces::PathGeometry::default(),
        };
        let bridge_config = BridgeConfig {
            tables: bridge_tables.clone(),
            base_dir: base,
            monitors_m: Vec::new(),
            lane_offset_m: run.lane_offset_m,
            quasi_static: false,
            points: output.points.clone(),
        };
        let mut partition_error = None;
        let mut take = |role: &'static str, f: BuildFailure, errors: &mut Vec<ParamError>| {
            if f.errors.is_empty() {
                partition_error.get_or_insert((role, f.message));
            } else {
                errors.extend(f.errors);
            }
        };
        // The bridge first: its plan geometry is the vehicle's path (a lane at
        // offset y of a deck with radius R is a circle of radius R − y).
        let bridge = partitions::describe_bridge(&bridge_config, &describers.bridge)
            .map_err(|f| take("bridge", f, &mut errors))
            .ok();
        let mut vehicle_config = vehicle_config;
        if let Some(b) = &bridge {
            vehicle_config.path = interfaces::PathGeometry::of_lane(b.radius_m, run.lane_offset_m);
        }
        let vehicle = partitions::describe_vehicle(&vehicle_config, &describers.vehicle)
            .map_err(|f| take("vehicle", f, &mut errors))
            .ok();
        if let Some((role, message)) = partition_error {
            if errors.is_empty() {
                return Err(ScenarioError::Partition {
                    path: path.to_owned(),
                    role,
                    message,
                });
            }
        }
        let (Some(vehicle), Some(bridge)) = (vehicle, bridge) else {
            return Err(ScenarioError::Invalid {
                path: path.to_owned(),
                errors,
            });
        };
        let scenario = Scenario {
            description,
            vehicle_tables,
            bridge_tables,
            run,
            coupling,
            output,
            base_dir,
            vehicle,
            bridge,
        };
        errors.extend(scenario.cross_checks());
        if errors.is_empty() {
            errors.extend(scenario.step_count_check());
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

    /// Checks between the tables and the partitions' descriptions.
    fn cross_checks(&self) -> Vec<ParamError> {
        let mut c = Checker::new("");
        if let Some(p) = self.output.point {
            c.range(
                "output.point",
                p,
                0.0,
                self.bridge.length_m,
                false,
                "m from the left end, on the bridge",
            );
        }
        if let Some(w) = self.bridge.deck_width_m {
            c.range(
                "run.lane_offset_m",
                self.run.lane_offset_m,
                -w / 2.0,
                w / 2.0,
                false,
                "m, within ±deck_width_m/2 of the reference line",
            );
        }
        if let (Some(limits), Some(_)) = (&self.vehicle.lateral_limits, self.bridge.radius_m) {
            // A lane the vehicle cannot follow at this speed is refused here
            // with the numbers, not found as a coupling failure mid-run.
            let path = self.path();
            let v = self.run.speed_mps();
            let a = v * v * path.curvature_1pm;
            let [right, left] = limits.lateral_acceleration_mps2;
            if a < right || a > left {
                let (limit, reason) = if a > left {
                    (left, &limits.reason[1])
                } else {
                    (right, &limits.reason[0])
                };
                let (key, value) = match self.run.speed_kmh {
                    Some(kmh) => ("run.speed_kmh", kmh),
                    None => ("run.speed", v),
                };
                c.fail(
                    key,
                    interfaces::validation::number(value),
                    format!(
                        "on the lane at {} m (radius {:.1} m, curvature {:.5} 1/m) the vehicle `{}` needs a lateral acceleration v²κ = {a:.3} m/s², beyond its steady-turn limit {limit:.3} m/s² (μ = {}, cross-slope {} %): it {reason}; at most {:.1} km/h on this lane",
                        self.run.lane_offset_m,
                        1.0 / path.curvature_1pm,
                        path.curvature_1pm,
                        self.vehicle.model,
                        limits.friction,
                        limits.cross_slope_pct,
                        3.6 * (limit / path.curvature_1pm).abs().sqrt(),
                    ),
                );
            }
        }
        if let Some(g) = self.output.girder {
            c.count(
                "output.girder",
                g,
                0,
                self.bridge.line_offsets_m.len().saturating_sub(1),
            );
        }
        if !self.vehicle.can_save_state && self.coupling.scheme.name() != "explicit" {
            c.fail(
                "coupling.scheme",
                format!("\"{}\"", self.coupling.scheme.name()),
                format!(
                    "the vehicle `{}` cannot save and restore its state (for an FMU: canGetAndSetFMUState is not true), which iterative coupling needs for its rollbacks; use \"explicit\"",
                    self.vehicle.model
                ),
            );
        }
        if !self.vehicle.can_vary_step
            && self.coupling.on_nonconvergence == crate::coupling::NonConvergence::RetrySmallerStep
        {
            c.fail(
                "coupling.on_nonconvergence",
                "\"retry-smaller-step\"".into(),
                format!(
                    "the vehicle `{}` cannot change its step size (for an FMU: canHandleVariableCommunicationStepSize is not true), so a window cannot be halved; use \"fail\" or \"accept-with-warning\", or a smaller run.time_step",
                    self.vehicle.model
                ),
            );
        }
        c.finish()
    }

    /// The vehicle's path: the configured lane on the bridge's plan geometry.
    #[must_use]
    pub fn path(&self) -> interfaces::PathGeometry {
        interfaces::PathGeometry::of_lane(self.bridge.radius_m, self.run.lane_offset_m)
    }

    /// Keeps a typo from asking for 10⁹ steps.
    fn step_count_check(&self) -> Vec<ParamError> {
        let mut c = Checker::new("run");
        let steps = self.duration_s() / self.run.time_step;
        if steps > 5.0e7 {
            c.fail(
                "time_step",
                interfaces::validation::number(self.run.time_step),
                format!("the run would take {steps:.3e} steps; at most 5e7"),
            );
        }
        c.finish()
    }

    /// The response point, m.
    #[must_use]
    pub fn output_point_m(&self) -> f64 {
        self.output.point.unwrap_or_else(|| {
            let s = &self.bridge.supports_m;
            if s.len() >= 2 {
                (s[1] - s[0]) / 2.0
            } else {
                self.bridge.length_m / 2.0
            }
        })
    }

    /// Lateral offsets of the bridge's deck lines, m, right to left (empty for
    /// a planar model).
    #[must_use]
    pub fn girder_offsets_m(&self) -> Vec<f64> {
        self.bridge.line_offsets_m.clone()
    }

    /// Index of the headline monitor: `output.girder`; `None` for a bridge
    /// with deck lines without it (the governing girder is chosen after the
    /// static reference); 0 for a planar bridge.
    #[must_use]
    pub fn output_girder(&self) -> Option<usize> {
        if self.bridge.line_offsets_m.is_empty() {
            return Some(0);
        }
        self.output.girder
    }

    /// Front-to-rear contact distance of the vehicle, m.
    #[must_use]
    pub fn vehicle_length_m(&self) -> f64 {
        self.vehicle.wheelbase_m
    }

    /// Simulated duration, s: approach + the lane's path over the deck +
    /// vehicle length, then free vibration. On a curved deck the path is the
    /// lane's arc (`L (R − y)/R` at offset `y`), not the reference line.
    #[must_use]
    pub fn duration_s(&self) -> f64 {
        (self.run.approach_length + self.bridge.path_length_m + self.vehicle_length_m())
            / self.run.speed_mps()
            + self.run.free_vibration
    }

    /// The directory relative paths are resolved against, as text.
    #[must_use]
    pub fn base_dir_text(&self) -> Option<String> {
        self.base_dir
            .as_ref()
            .map(|b| b.to_string_lossy().into_owned())
    }

    /// The scenario as run, for the record (summary.json): the orchestrator's
    /// tables and the partitions' tables as they understood them (defaults
    /// filled in).
    #[must_use]
    pub fn record(&self) -> serde_json::Value {
        let mut m = serde_json::Map::new();
        if let Some(d) = &self.description {
            m.insert("description".into(), d.clone().into());
        }
        let pick = |name: &str, understood: &Tables, raw: &Tables| {
            understood.get(name).or_else(|| raw.get(name)).cloned()
        };
        if let Some(b) = pick("bridge", &self.bridge.tables, &self.bridge_tables) {
            m.insert("bridge".into(), b);
        }
        for t in VEHICLE_TABLES {
            if let Some(v) = pick(t, &self.vehicle.tables, &self.vehicle_tables) {
                m.insert(t.into(), v);
            }
        }
        let json = |v: Result<serde_json::Value, serde_json::Error>| v.expect("serialises");
        m.insert("run".into(), json(serde_json::to_value(&self.run)));
        m.insert(
            "coupling".into(),
            json(serde_json::to_value(&self.coupling)),
        );
        m.insert("output".into(), json(serde_json::to_value(&self.output)));
        serde_json::Value::Object(m)
    }
}

/// One raw table of a scenario file (TOML as JSON), without validating the
/// scenario (e.g. the `[vehicle]` mapping of an FMU for `vbi fmu info`).
pub fn raw_table(path: &Path, name: &str) -> Result<Option<serde_json::Value>, ScenarioError> {
    let text = std::fs::read_to_string(path).map_err(|source| ScenarioError::Read {
        path: path.to_owned(),
        source,
    })?;
    let table: toml::Table = toml::from_str(&text).map_err(|e| ScenarioError::Parse {
        path: path.to_owned(),
        message: e.to_string(),
    })?;
    Ok(table.get(name).map(to_json))
}

fn validate_run(run: &RunParams) -> Vec<ParamError> {
    let mut c = Checker::new("run");
    match (run.speed, run.speed_kmh) {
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
    c.range("time_step", run.time_step, 1e-6, 0.1, false, "s");
    c.range(
        "approach_length",
        run.approach_length,
        0.0,
        10_000.0,
        false,
        "m",
    );
    c.range("free_vibration", run.free_vibration, 0.0, 600.0, false, "s");
    c.range("lane_offset_m", run.lane_offset_m, -50.0, 50.0, false, "m");
    c.finish()
}

/// Applies `a.b.c=value` to the scenario tree. The value is parsed as TOML
/// (numbers, booleans, arrays, inline tables, quoted strings); an unsigned
/// integer beyond TOML's 64-bit signed range (a derived seed) stays an
/// integer; anything else is a bare string.
fn apply_override(
    table: &mut serde_json::Map<String, serde_json::Value>,
    spec: &str,
) -> Result<(), ScenarioError> {
    let (key, raw) = spec
        .split_once('=')
        .ok_or_else(|| ScenarioError::BadOverride(spec.into()))?;
    let parts: Vec<&str> = key.trim().split('.').collect();
    if parts.iter().any(|p| p.is_empty()) {
        return Err(ScenarioError::BadOverride(spec.into()));
    }
    let raw = raw.trim();
    let value = toml::from_str::<toml::Table>(&format!("v = {raw}"))
        .ok()
        .and_then(|mut t| t.remove("v"))
        .map(|v| to_json(&v))
        .or_else(|| raw.parse::<u64>().ok().map(serde_json::Value::from))
        .unwrap_or_else(|| serde_json::Value::String(raw.to_owned()));
    let mut node = table;
    for p in &parts[..parts.len() - 1] {
        node = node
            .entry((*p).to_owned())
            .or_insert_with(|| serde_json::Value::Object(serde_json::Map::new()))
            .as_object_mut()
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
        assert_eq!(
            s.record()["bridge"]["elements_per_span"],
            serde_json::json!(40)
        );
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
        let e = Scenario::from_toml(BASE, Path::new("z.toml"), &["vehicle.stifness=3".into()])
            .unwrap_err();
        let msg = e.to_string();
        assert!(
            msg.contains("z.toml") && msg.contains("vehicle") && msg.contains("stifness"),
            "{msg}"
        );
    }

    #[test]
    fn an_acceleration_is_named_or_tabled() {
        use crate::coupling::acceleration::AccelerationParams;
        let with = |a: &str| {
            Scenario::from_toml(
                &format!("{BASE}\n[coupling]\nacceleration = {a}\n"),
                Path::new("c.toml"),
                &[],
            )
        };
        // The name alone means the kind with its documented defaults.
        for (name, table) in [
            ("none", r#"{ kind = "none" }"#),
            ("aitken", r#"{ kind = "aitken", initial_relaxation = 0.5 }"#),
            (
                "iqn-ils",
                r#"{ kind = "iqn-ils", initial_relaxation = 0.5, reuse_steps = 8, filter = 1e-10 }"#,
            ),
        ] {
            let named = with(&format!("\"{name}\"")).unwrap().coupling.acceleration;
            assert_eq!(named, with(table).unwrap().coupling.acceleration, "{name}");
        }
        assert_eq!(
            with(r#"{ kind = "aitken", initial_relaxation = 0.3 }"#)
                .unwrap()
                .coupling
                .acceleration,
            AccelerationParams::Aitken {
                initial_relaxation: 0.3
            }
        );
        // A kind without defaults, an unknown one, a wrong type: the file,
        // the key and what is allowed.
        for (bad, says) in [
            ("\"constant\"", "relaxation"),
            ("\"aitkin\"", "\"aitken\", \"iqn-ils\""),
            ("3", "\"aitken\", \"iqn-ils\""),
            (r#"{ kind = "constant" }"#, "relaxation"),
        ] {
            let msg = with(bad).unwrap_err().to_string();
            assert!(
                msg.contains("c.toml")
                    && msg.contains("coupling.acceleration")
                    && msg.contains(says),
                "{bad}: {msg}"
            );
        }
    }

    #[test]
    fn speed_kmh_converts() {
        let text = BASE.replace("speed = 20.0", "speed_kmh = 72.0");
        let s = Scenario::from_toml(&text, Path::new("x.toml"), &[]).unwrap();
        assert!((s.run.speed_mps() - 20.0).abs() < 1e-12);
    }
}
