//! The variable layout of a vbi-exported vehicle FMU: which value reference
//! is which quantity, the parameters (numeric keys of the vehicle
//! description), and the `modelDescription.xml` that declares them.
//!
//! The exporter (`vbi fmu export`) and the FMU's shared library both derive
//! the layout from the same `resources/vehicle.json`, so they agree on every
//! value reference; the instantiation token is a hash of that file.

use interfaces::{ContactLayout, VehicleConfig};

use crate::contact::ContactParams;
use crate::params::VehicleModel;
use crate::road::{RoadParams, Smooth};
use crate::setup::VehicleSetup;
use serde::{Deserialize, Serialize};
use serde_json::Value;

use crate::slave::{BuildError, BuiltinVehicle};

/// `modelIdentifier` of vbi-exported vehicle FMUs (the binary is `<id>.so`).
pub const MODEL_IDENTIFIER: &str = "vbi_vehicle";

/// Value reference of the independent variable `time`.
pub const VR_TIME: u32 = 0;
const VR_X_OFFSET: u32 = 100_000;
const VR_Y: u32 = 200_000;
const VR_AXLE: u32 = 300_000;
const VR_WHEEL: u32 = 400_000;
/// Value reference of `body_displacement` (then `body_acceleration`, `body_pitch`, `body_roll`).
pub const VR_BODY: u32 = 500_000;
const VR_PARAM: u32 = 1_000_000;

/// Keys that set the contact geometry; not FMU parameters (the contact
/// positions are constants of the FMU).
const GEOMETRY_KEYS: [&str; 8] = [
    "x",
    "half_track",
    "front_x",
    "rear_x",
    "axle_positions",
    "front_distance",
    "rear_distance",
    "axle_spacings",
];

/// What a vbi vehicle FMU is built from (`resources/vehicle.json`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FmuSpec {
    /// The vehicle model.
    pub model: VehicleModel,
    /// Contact model (patch points become separate contacts).
    #[serde(default)]
    pub contact: ContactParams,
    /// Gravity, m/s².
    pub gravity_mps2: f64,
    /// Whether the FMU offers `fmi3GetFMUState`/`fmi3SetFMUState` (true for
    /// vbi's exports; `false` only to test importers' handling of FMUs without it).
    #[serde(default = "yes")]
    pub can_get_and_set_state: bool,
}

fn yes() -> bool {
    true
}

/// One FMU parameter: a numeric leaf of the vehicle description.
#[derive(Clone, Debug, PartialEq)]
pub struct Parameter {
    /// Variable name (`vehicle.<key>[.<key>|[i]]…`).
    pub name: String,
    /// Value reference.
    pub vr: u32,
    /// Value in the description (the start value).
    pub value: f64,
    path: Vec<Seg>,
}

#[derive(Clone, Debug, PartialEq)]
enum Seg {
    Key(String),
    Index(usize),
}

/// The layout of one FMU.
#[derive(Clone, Debug)]
pub struct Layout {
    /// The description it was derived from.
    pub spec: FmuSpec,
    /// Contact points (geometry and static loads on a flat deck).
    pub contacts: Vec<ContactLayout>,
    /// Parameters.
    pub parameters: Vec<Parameter>,
    /// `instantiationToken`.
    pub token: String,
    /// The body monitors the vehicle reports (see
    /// [`crate::params::BODY_MONITORS`]; the FMU declares only these).
    pub monitors: Vec<String>,
}

/// Value reference of contact `i`'s surface elevation input.
#[must_use]
pub fn vr_elevation(i: usize) -> u32 {
    1 + 3 * i as u32
}

/// Value reference of contact `i`'s surface elevation-rate input.
#[must_use]
pub fn vr_elevation_rate(i: usize) -> u32 {
    2 + 3 * i as u32
}

/// Value reference of contact `i`'s force output.
#[must_use]
pub fn vr_force(i: usize) -> u32 {
    3 + 3 * i as u32
}

/// What a value reference of a vbi FMU means.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Quantity {
    /// `time`.
    Time,
    /// Input: surface elevation under contact `i`, m.
    Elevation(usize),
    /// Input: its rate, m/s.
    ElevationRate(usize),
    /// Output: contact force, N (downward).
    Force(usize),
    /// Constant: x offset of contact `i`, m.
    XOffset(usize),
    /// Constant: lateral position, m.
    Y(usize),
    /// Constant (Int32): axle index.
    Axle(usize),
    /// Constant (Int32): wheel index.
    Wheel(usize),
    /// Output: body displacement (0), acceleration (1), pitch (2), roll (3).
    Body(usize),
    /// Parameter `k`.
    Parameter(usize),
}

fn fnv1a(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325u64, |h, &b| {
        (h ^ u64::from(b)).wrapping_mul(0x0000_0100_0000_01b3)
    })
}

impl Layout {
    /// Derives the layout (builds the vehicle once for its contacts and loads).
    pub fn new(spec: &FmuSpec) -> Result<Self, BuildError> {
        let v = build_vehicle(spec)?;
        let info = interfaces::CoSimSlave::info(&v).clone();
        let json = serde_json::to_value(&spec.model).expect("serialisable");
        let mut parameters = Vec::new();
        flatten(&json, &mut Vec::new(), &mut parameters);
        for (k, p) in parameters.iter_mut().enumerate() {
            p.vr = VR_PARAM + k as u32;
        }
        let text = serde_json::to_string(spec).expect("serialisable");
        Ok(Self {
            token: format!("{{vbi-vehicle-{:016x}}}", fnv1a(text.as_bytes())),
            contacts: info.contacts.clone(),
            parameters,
            monitors: info.monitors.clone(),
            spec: spec.clone(),
        })
    }

    /// Reads `resources/vehicle.json`.
    pub fn from_resources(dir: &std::path::Path) -> Result<Self, BuildError> {
        let path = dir.join("vehicle.json");
        let text = std::fs::read_to_string(&path)
            .map_err(|e| BuildError::Fmu(format!("cannot read {}: {e}", path.display())))?;
        let spec: FmuSpec = serde_json::from_str(&text)
            .map_err(|e| BuildError::Fmu(format!("{}: {e}", path.display())))?;
        Self::new(&spec)
    }

    /// What value reference `vr` means, if anything.
    #[must_use]
    pub fn quantity(&self, vr: u32) -> Option<Quantity> {
        let n = self.contacts.len();
        let q = match vr {
            VR_TIME => Quantity::Time,
            v if v >= VR_PARAM => Quantity::Parameter((v - VR_PARAM) as usize),
            v if v >= VR_BODY => Quantity::Body((v - VR_BODY) as usize),
            v if v >= VR_WHEEL => Quantity::Wheel((v - VR_WHEEL) as usize),
            v if v >= VR_AXLE => Quantity::Axle((v - VR_AXLE) as usize),
            v if v >= VR_Y => Quantity::Y((v - VR_Y) as usize),
            v if v >= VR_X_OFFSET => Quantity::XOffset((v - VR_X_OFFSET) as usize),
            v => {
                let i = ((v - 1) / 3) as usize;
                match (v - 1) % 3 {
                    0 => Quantity::Elevation(i),
                    1 => Quantity::ElevationRate(i),
                    _ => Quantity::Force(i),
                }
            }
        };
        let ok = match q {
            Quantity::Time => true,
            Quantity::Parameter(k) => k < self.parameters.len(),
            Quantity::Body(k) => crate::params::BODY_MONITORS
                .get(k)
                .is_some_and(|m| self.monitors.iter().any(|x| x == m)),
            Quantity::Elevation(i)
            | Quantity::ElevationRate(i)
            | Quantity::Force(i)
            | Quantity::XOffset(i)
            | Quantity::Y(i)
            | Quantity::Axle(i)
            | Quantity::Wheel(i) => i < n,
        };
        ok.then_some(q)
    }

    /// The vehicle description with parameter values `values` (one per parameter).
    pub fn spec_with(&self, values: &[f64]) -> Result<FmuSpec, BuildError> {
        let mut json = serde_json::to_value(&self.spec.model).expect("serialisable");
        for (p, &v) in self.parameters.iter().zip(values) {
            let mut at = &mut json;
            for s in &p.path {
                at = match s {
                    Seg::Key(k) => &mut at[k.as_str()],
                    Seg::Index(i) => &mut at[*i],
                };
            }
            *at = serde_json::Number::from_f64(v)
                .map(Value::Number)
                .ok_or_else(|| BuildError::Fmu(format!("{} = {v} is not finite", p.name)))?;
        }
        let model: VehicleModel =
            serde_json::from_value(json).map_err(|e| BuildError::Fmu(e.to_string()))?;
        let errors = model.validate();
        if !errors.is_empty() {
            return Err(BuildError::Invalid(errors));
        }
        Ok(FmuSpec {
            model,
            ..self.spec.clone()
        })
    }

    /// `modelDescription.xml`.
    #[must_use]
    pub fn model_description(&self) -> String {
        use std::fmt::Write as _;
        let esc = |s: &str| {
            s.replace('&', "&amp;")
                .replace('<', "&lt;")
                .replace('>', "&gt;")
                .replace('"', "&quot;")
        };
        let state = self.spec.can_get_and_set_state;
        let mut x = String::new();
        let _ = writeln!(x, r#"<?xml version="1.0" encoding="UTF-8"?>"#);
        let _ = writeln!(
            x,
            r#"<fmiModelDescription fmiVersion="3.0" modelName="vbi {name} vehicle" instantiationToken="{tok}" description="vbi built-in vehicle ({name}); inputs: surface elevation r - w and its rate under each contact (set before fmi3DoStep(t, h) = the surface at t + h); outputs: contact forces (N, downward, gravity included)" generationTool="vbi {ver}" variableNamingConvention="flat">"#,
            name = esc(self.spec.model.name()),
            tok = self.token,
            ver = env!("CARGO_PKG_VERSION"),
        );
        let _ = writeln!(
            x,
            r#"  <CoSimulation modelIdentifier="{MODEL_IDENTIFIER}" canGetAndSetFMUState="{state}" canSerializeFMUState="{state}" canHandleVariableCommunicationStepSize="true" hasEventMode="false"/>"#
        );
        let _ = writeln!(x, "  <UnitDefinitions>");
        for (u, m, kg, s, rad) in [
            ("m", 1, 0, 0, 0),
            ("m/s", 1, 0, -1, 0),
            ("m/s2", 1, 0, -2, 0),
            ("N", 1, 1, -2, 0),
            ("s", 0, 0, 1, 0),
            ("rad", 0, 0, 0, 1),
        ] {
            let mut attrs = String::new();
            for (k, v) in [("m", m), ("kg", kg), ("s", s), ("rad", rad)] {
                if v != 0 {
                    let _ = write!(attrs, r#" {k}="{v}""#);
                }
            }
            let _ = writeln!(x, r#"    <Unit name="{u}"><BaseUnit{attrs}/></Unit>"#);
        }
        let _ = writeln!(x, "  </UnitDefinitions>");
        let _ = writeln!(
            x,
            r#"  <DefaultExperiment startTime="0" stepSize="0.001"/>"#
        );
        let _ = writeln!(x, "  <ModelVariables>");
        let _ = writeln!(
            x,
            r#"    <Float64 name="time" valueReference="{VR_TIME}" causality="independent" variability="continuous" unit="s"/>"#
        );
        let mut outputs = Vec::new();
        let mut initial_unknowns = Vec::new();
        for (i, c) in self.contacts.iter().enumerate() {
            let _ = writeln!(
                x,
                r#"    <Float64 name="elevation_{i}" valueReference="{}" causality="input" variability="continuous" unit="m" start="0" description="surface r - w under contact {i}, up positive"/>"#,
                vr_elevation(i)
            );
            let _ = writeln!(
                x,
                r#"    <Float64 name="elevation_rate_{i}" valueReference="{}" causality="input" variability="continuous" unit="m/s" start="0" description="total time derivative of elevation_{i} along the path"/>"#,
                vr_elevation_rate(i)
            );
            let _ = writeln!(
                x,
                r#"    <Float64 name="force_{i}" valueReference="{}" causality="output" variability="continuous" initial="calculated" unit="N" description="contact force, downward positive, gravity included"/>"#,
                vr_force(i)
            );
            outputs.push(vr_force(i));
            initial_unknowns.push(vr_force(i));
            let _ = writeln!(
                x,
                r#"    <Float64 name="x_offset_{i}" valueReference="{}" causality="output" variability="constant" unit="m" start="{:?}" description="position behind the front axle"/>"#,
                VR_X_OFFSET + i as u32,
                c.offset_x_m
            );
            let _ = writeln!(
                x,
                r#"    <Float64 name="y_{i}" valueReference="{}" causality="output" variability="constant" unit="m" start="{:?}" description="lateral position from the vehicle centreline, positive left"/>"#,
                VR_Y + i as u32,
                c.y_m
            );
            let _ = writeln!(
                x,
                r#"    <Int32 name="axle_{i}" valueReference="{}" causality="output" variability="constant" start="{}"/>"#,
                VR_AXLE + i as u32,
                c.axle
            );
            let _ = writeln!(
                x,
                r#"    <Int32 name="wheel_{i}" valueReference="{}" causality="output" variability="constant" start="{}"/>"#,
                VR_WHEEL + i as u32,
                c.wheel_id
            );
            outputs.extend([
                VR_X_OFFSET + i as u32,
                VR_Y + i as u32,
                VR_AXLE + i as u32,
                VR_WHEEL + i as u32,
            ]);
        }
        for (k, (name, unit)) in [
            ("body_displacement", "m"),
            ("body_acceleration", "m/s2"),
            ("body_pitch", "rad"),
            ("body_roll", "rad"),
        ]
        .iter()
        .enumerate()
        {
            if self.monitors.iter().any(|m| m == name) {
                let vr = VR_BODY + k as u32;
                let _ = writeln!(
                    x,
                    r#"    <Float64 name="{name}" valueReference="{vr}" causality="output" variability="continuous" initial="calculated" unit="{unit}" description="first body, from static equilibrium, up / nose-up positive"/>"#
                );
                outputs.push(vr);
                initial_unknowns.push(vr);
            }
        }
        for p in &self.parameters {
            let _ = writeln!(
                x,
                r#"    <Float64 name="{}" valueReference="{}" causality="parameter" variability="fixed" start="{:?}"/>"#,
                esc(&p.name),
                p.vr,
                p.value
            );
        }
        let _ = writeln!(x, "  </ModelVariables>");
        let _ = writeln!(x, "  <ModelStructure>");
        for vr in &outputs {
            let _ = writeln!(x, r#"    <Output valueReference="{vr}"/>"#);
        }
        for vr in &initial_unknowns {
            let _ = writeln!(x, r#"    <InitialUnknown valueReference="{vr}"/>"#);
        }
        let _ = writeln!(x, "  </ModelStructure>");
        // vbi's FMUs integrate with the surface of the step's end (implicit
        // coupling), unlike the FMI default: said in a vendor annotation,
        // which vbi's host honours and other importers may ignore.
        let _ = writeln!(x, "  <Annotations>");
        let _ = writeln!(
            x,
            r#"    <Annotation type="{}"><InputTiming>end-of-step</InputTiming></Annotation>"#,
            super::description::VBI_ANNOTATION
        );
        let _ = writeln!(x, "  </Annotations>");
        let _ = writeln!(x, "</fmiModelDescription>");
        x
    }
}

/// The vehicle of a spec on a smooth road (the FMU's inputs carry the road).
pub fn build_vehicle(spec: &FmuSpec) -> Result<BuiltinVehicle, BuildError> {
    let errors = spec.model.validate();
    if !errors.is_empty() {
        return Err(BuildError::Invalid(errors));
    }
    let setup = VehicleSetup {
        model: spec.model.clone(),
        road: RoadParams::default(),
        contact: spec.contact.clone(),
        lateral: Default::default(),
        tables: Default::default(),
    };
    let kinematics = VehicleConfig {
        tables: Default::default(),
        base_dir: None,
        speed_mps: 1.0,
        front_axle_start_m: 0.0,
        gravity_mps2: spec.gravity_mps2,
        path_m: [-1.0, 1.0],
        lane_offset_m: 0.0,
        path: Default::default(),
    };
    BuiltinVehicle::with_setup(&kinematics, &setup, Box::new(Smooth))
}

fn flatten(v: &Value, path: &mut Vec<Seg>, out: &mut Vec<Parameter>) {
    match v {
        Value::Object(m) => {
            for (k, x) in m {
                if k == "model" || GEOMETRY_KEYS.contains(&k.as_str()) {
                    continue;
                }
                path.push(Seg::Key(k.clone()));
                flatten(x, path, out);
                path.pop();
            }
        }
        Value::Array(a) => {
            for (i, x) in a.iter().enumerate() {
                path.push(Seg::Index(i));
                flatten(x, path, out);
                path.pop();
            }
        }
        Value::Number(n) => {
            let mut name = String::from("vehicle");
            for s in path.iter() {
                match s {
                    Seg::Key(k) => {
                        name.push('.');
                        name.push_str(k);
                    }
                    Seg::Index(i) => name.push_str(&format!("[{i}]")),
                }
            }
            // Integer-valued keys (body indices of axles) are structure, not parameters.
            if n.is_f64() {
                out.push(Parameter {
                    name,
                    vr: 0,
                    value: n.as_f64().unwrap_or(0.0),
                    path: path.clone(),
                });
            }
        }
        _ => {}
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn spec(model: VehicleModel) -> FmuSpec {
        FmuSpec {
            model,
            contact: ContactParams::default(),
            gravity_mps2: 9.81,
            can_get_and_set_state: true,
        }
    }

    #[test]
    fn value_references_are_unambiguous_and_parameters_skip_geometry() {
        let t = crate::params::Truck3dParams::hs20_44();
        let l = Layout::new(&spec(VehicleModel::Truck3d(t))).unwrap();
        assert_eq!(l.contacts.len(), 6);
        for i in 0..6 {
            assert_eq!(l.quantity(vr_elevation(i)), Some(Quantity::Elevation(i)));
            assert_eq!(
                l.quantity(vr_elevation_rate(i)),
                Some(Quantity::ElevationRate(i))
            );
            assert_eq!(l.quantity(vr_force(i)), Some(Quantity::Force(i)));
        }
        assert_eq!(l.quantity(vr_force(6)), None, "beyond the contacts");
        assert!(l
            .parameters
            .iter()
            .all(|p| !p.name.ends_with(".x") && !p.name.contains("half_track")));
        assert!(l
            .parameters
            .iter()
            .any(|p| p.name == "vehicle.bodies[0].mass"));
        // Unchanged values give back the same model; a change lands where it should.
        let values: Vec<f64> = l.parameters.iter().map(|p| p.value).collect();
        assert_eq!(l.spec_with(&values).unwrap(), l.spec);
        let k = l
            .parameters
            .iter()
            .position(|p| p.name == "vehicle.bodies[0].mass")
            .unwrap();
        let mut v2 = values.clone();
        v2[k] = 1234.5;
        let VehicleModel::Truck3d(t2) = l.spec_with(&v2).unwrap().model else {
            panic!("truck-3d")
        };
        assert_eq!(t2.bodies[0].mass, 1234.5);
        // The description names every variable once.
        let md = l.model_description();
        assert_eq!(md.matches("name=\"force_").count(), 6);
        assert!(md.contains("canGetAndSetFMUState=\"true\""));
    }
}
