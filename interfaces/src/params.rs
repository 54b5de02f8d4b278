//! Model parameters a slave is instantiated from.
//!
//! These types are also the scenario file's `[bridge]` and `[vehicle]` tables
//! (`serde`, unknown keys rejected), so the keys a user writes are the keys a
//! third-party slave receives. Every quantity is SI; the unit is stated on
//! each field. [`BridgeParams::validate`] and [`VehicleModel::validate`] name the
//! offending key and its allowed range.

use serde::{Deserialize, Serialize};

pub use crate::grillage::{
    BearingParams, BridgeKind, CrossBeamParams, GirderParams, GrillageParams, Restraint,
    SectionParams, SlabParams,
};

/// Standard gravity, m/s².
pub const GRAVITY_MPS2: f64 = 9.81;

/// A parameter outside its allowed range.
#[derive(thiserror::Error, Clone, Debug, PartialEq)]
#[error("key `{key}` = {value}: {allowed}")]
pub struct ParamError {
    /// Dotted key path, e.g. `vehicle.sprung_mass`.
    pub key: String,
    /// The offending value as written.
    pub value: String,
    /// The allowed range, with units.
    pub allowed: String,
}

/// Collects range errors with their key paths.
#[derive(Debug)]
pub struct Checker {
    prefix: String,
    errors: Vec<ParamError>,
}

impl Checker {
    /// A checker whose keys start with `prefix` (e.g. `"vehicle"`).
    #[must_use]
    pub fn new(prefix: &str) -> Self {
        Self {
            prefix: prefix.to_owned(),
            errors: Vec::new(),
        }
    }

    fn push(&mut self, key: &str, value: String, allowed: String) {
        self.errors.push(ParamError {
            key: format!("{}.{}", self.prefix, key),
            value,
            allowed,
        });
    }

    /// `value` must be finite and `> 0`.
    pub fn positive(&mut self, key: &str, value: f64, unit: &str) {
        if !(value.is_finite() && value > 0.0) {
            self.push(
                key,
                format!("{value}"),
                format!("must be a finite number > 0 ({unit})"),
            );
        }
    }

    /// `value` must be finite and `≥ 0`.
    pub fn non_negative(&mut self, key: &str, value: f64, unit: &str) {
        if !(value.is_finite() && value >= 0.0) {
            self.push(
                key,
                format!("{value}"),
                format!("must be a finite number ≥ 0 ({unit})"),
            );
        }
    }

    /// `value` must be finite and within `[lo, hi]` (or `[lo, hi)` if `open_hi`).
    pub fn range(&mut self, key: &str, value: f64, lo: f64, hi: f64, open_hi: bool, unit: &str) {
        let ok = value.is_finite() && value >= lo && if open_hi { value < hi } else { value <= hi };
        if !ok {
            let close = if open_hi { ")" } else { "]" };
            self.push(
                key,
                format!("{value}"),
                format!("must be in [{lo}, {hi}{close} ({unit})"),
            );
        }
    }

    /// Integer `value` within `[lo, hi]`.
    pub fn count(&mut self, key: &str, value: usize, lo: usize, hi: usize) {
        if value < lo || value > hi {
            self.push(
                key,
                format!("{value}"),
                format!("must be an integer in [{lo}, {hi}]"),
            );
        }
    }

    /// A list whose length must be `expected`.
    pub fn length(&mut self, key: &str, len: usize, expected: usize, why: &str) {
        if len != expected {
            self.push(
                key,
                format!("a list of {len}"),
                format!("must have {expected} entries ({why})"),
            );
        }
    }

    /// Every entry positive.
    pub fn all_positive(&mut self, key: &str, values: &[f64], unit: &str) {
        for (i, &v) in values.iter().enumerate() {
            self.positive(&format!("{key}[{i}]"), v, unit);
        }
    }

    /// Every entry non-negative.
    pub fn all_non_negative(&mut self, key: &str, values: &[f64], unit: &str) {
        for (i, &v) in values.iter().enumerate() {
            self.non_negative(&format!("{key}[{i}]"), v, unit);
        }
    }

    /// Records a free-form error.
    pub fn fail(&mut self, key: &str, value: String, allowed: String) {
        self.push(key, value, allowed);
    }

    /// Adds errors found elsewhere.
    pub fn extend(&mut self, errors: Vec<ParamError>) {
        self.errors.extend(errors);
    }

    /// The collected errors.
    #[must_use]
    pub fn finish(self) -> Vec<ParamError> {
        self.errors
    }
}

/// Time integration of the bridge.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum BridgeSolver {
    /// Modal superposition with `modes` modes (modal damping = damping ratio).
    #[default]
    Modal,
    /// Newmark average acceleration on the full FE system, Rayleigh damping on modes 1–2.
    Direct,
    /// Quasi-static: a static solve at every step (the crawl-speed reference).
    Static,
}

fn default_elements_per_span() -> usize {
    40
}
fn default_modes() -> usize {
    20
}

/// `[bridge]`: an Euler–Bernoulli beam, one span (simply supported) or several
/// (continuous: pinned at the first support, rollers at the others).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BridgeParams {
    /// `beam` (default) | `grillage` | `imported-modes`.
    #[serde(default)]
    pub model: BridgeKind,
    /// Span lengths, m, left to right.
    pub spans: Vec<f64>,
    /// Beam: flexural rigidity EI, N·m².
    #[serde(default)]
    pub flexural_rigidity: f64,
    /// Beam: mass per unit length, kg/m.
    #[serde(default)]
    pub mass_per_length: f64,
    /// Grillage: girders, slab, cross-beams, curvature, bearings.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub grillage: Option<GrillageParams>,
    /// Imported modes: the modal model file (`.json` or `.csv`, layout in
    /// bridge-proc's `imported` module), relative to the scenario file.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub modal_file: Option<String>,
    /// Damping ratio (fraction of critical), e.g. 0.02.
    #[serde(default)]
    pub damping_ratio: f64,
    /// Beam elements per span.
    #[serde(default = "default_elements_per_span")]
    pub elements_per_span: usize,
    /// `modal` | `direct` | `static`.
    #[serde(default)]
    pub solver: BridgeSolver,
    /// Number of modes for the modal solver.
    #[serde(default = "default_modes")]
    pub modes: usize,
    /// Modal solver: add the quasi-static response of the truncated modes
    /// (mode-acceleration / residual-flexibility correction). Makes bending
    /// moments under concentrated wheel loads converge with few modes.
    #[serde(default = "default_true")]
    pub static_correction: bool,
}

fn default_true() -> bool {
    true
}

impl Default for BridgeParams {
    /// No spans; the serde defaults of every optional key (a base for struct
    /// update syntax, not a valid bridge).
    fn default() -> Self {
        Self {
            model: BridgeKind::Beam,
            spans: Vec::new(),
            flexural_rigidity: 0.0,
            mass_per_length: 0.0,
            grillage: None,
            modal_file: None,
            damping_ratio: 0.0,
            elements_per_span: default_elements_per_span(),
            solver: BridgeSolver::Modal,
            modes: default_modes(),
            static_correction: true,
        }
    }
}

impl BridgeParams {
    /// Total length, m.
    #[must_use]
    pub fn length_m(&self) -> f64 {
        self.spans.iter().sum()
    }

    /// Range checks; empty when valid.
    #[must_use]
    pub fn validate(&self) -> Vec<ParamError> {
        let mut c = Checker::new("bridge");
        c.count("spans", self.spans.len(), 1, 50);
        for (i, &s) in self.spans.iter().enumerate() {
            c.range(&format!("spans[{i}]"), s, 0.5, 5000.0, false, "m");
        }
        match self.model {
            BridgeKind::Beam => {
                c.positive("flexural_rigidity", self.flexural_rigidity, "N·m²");
                c.positive("mass_per_length", self.mass_per_length, "kg/m");
            }
            BridgeKind::Grillage => match &self.grillage {
                Some(g) => c.extend(g.validate(self.spans.len(), self.length_m())),
                None => c.fail(
                    "grillage",
                    "missing".into(),
                    "model = \"grillage\" needs a [bridge.grillage] table".into(),
                ),
            },
            BridgeKind::ImportedModes => {
                if self.modal_file.is_none() {
                    c.fail(
                        "modal_file",
                        "missing".into(),
                        "model = \"imported-modes\" needs `modal_file` (a .json or .csv modal model)".into(),
                    );
                }
                if self.solver != BridgeSolver::Modal {
                    c.fail(
                        "solver",
                        format!("{:?}", self.solver).to_lowercase(),
                        "an imported modal model can only be integrated by `modal`".into(),
                    );
                }
            }
        }
        if self.model != BridgeKind::Grillage && self.grillage.is_some() {
            c.fail(
                "grillage",
                "given".into(),
                "[bridge.grillage] is only read with model = \"grillage\"".into(),
            );
        }
        c.range(
            "damping_ratio",
            self.damping_ratio,
            0.0,
            1.0,
            true,
            "fraction of critical",
        );
        c.count("elements_per_span", self.elements_per_span, 1, 2000);
        let nodes = self.spans.len() * self.elements_per_span + 1;
        let dofs = match (&self.model, &self.grillage) {
            (BridgeKind::Grillage, Some(g)) => 6 * nodes * g.girders.len().max(1),
            _ => 2 * nodes,
        };
        if dofs > 8000 {
            c.fail(
                "elements_per_span",
                format!("{}", self.elements_per_span),
                format!("the model would have {dofs} DOFs; at most 8000 (dense solver)"),
            );
        }
        let free = dofs.saturating_sub(self.spans.len() + 1);
        if self.model != BridgeKind::ImportedModes {
            c.count("modes", self.modes, 1, free.max(1));
        }
        c.finish()
    }
}

/// What the bridge slave is built from.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct BridgeConfig {
    /// The bridge model.
    pub params: BridgeParams,
    /// Monitor stations, m from the left end along the reference line.
    /// Deflection, moment and torque are reported there — for a 3-D model once
    /// per girder (monitor `station · girders + girder`, girders right to left).
    pub monitors_m: Vec<f64>,
    /// Lateral offset of the vehicle's lane centreline, m (positive left). On a
    /// curved deck the vehicle's path coordinate runs along this lane.
    #[serde(default)]
    pub lane_offset_m: f64,
}

/// `moving-force`: constant axle loads, no dynamics.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MovingForceParams {
    /// Axle loads, N, front to rear.
    pub axle_loads: Vec<f64>,
    /// Distances between consecutive axles, m (length = axles − 1).
    #[serde(default)]
    pub axle_spacings: Vec<f64>,
}

/// `sprung-mass`: one mass on a spring–damper that touches the deck.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SprungMassParams {
    /// Mass, kg.
    pub mass: f64,
    /// Spring stiffness, N/m.
    pub stiffness: f64,
    /// Damping coefficient, N·s/m.
    #[serde(default)]
    pub damping: f64,
}

/// `quarter-car`: sprung mass on a suspension over an unsprung mass on a tyre.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct QuarterCarParams {
    /// Sprung (body) mass, kg.
    pub sprung_mass: f64,
    /// Unsprung (axle/wheel) mass, kg.
    pub unsprung_mass: f64,
    /// Suspension stiffness, N/m.
    pub suspension_stiffness: f64,
    /// Suspension damping, N·s/m.
    #[serde(default)]
    pub suspension_damping: f64,
    /// Tyre stiffness, N/m.
    pub tyre_stiffness: f64,
    /// Tyre damping, N·s/m.
    #[serde(default)]
    pub tyre_damping: f64,
}

/// `planar-truck`: one rigid body (bounce + pitch) on N axles.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlanarTruckParams {
    /// Body mass, kg.
    pub body_mass: f64,
    /// Body pitch inertia about its centre of mass, kg·m².
    pub pitch_inertia: f64,
    /// Axle positions from the body centre of mass, m, positive forward, front axle first.
    pub axle_positions: Vec<f64>,
    /// Unsprung mass per axle, kg.
    pub unsprung_masses: Vec<f64>,
    /// Suspension stiffness per axle, N/m.
    pub suspension_stiffnesses: Vec<f64>,
    /// Suspension damping per axle, N·s/m.
    pub suspension_dampings: Vec<f64>,
    /// Tyre stiffness per axle, N/m.
    pub tyre_stiffnesses: Vec<f64>,
    /// Tyre damping per axle, N·s/m.
    pub tyre_dampings: Vec<f64>,
}

/// `half-car`: a body (bounce, pitch) on a front and a rear axle (4 DOFs).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HalfCarParams {
    /// Body mass, kg.
    pub body_mass: f64,
    /// Pitch inertia, kg·m².
    pub pitch_inertia: f64,
    /// Front axle ahead of the centre of mass, m.
    pub front_distance: f64,
    /// Rear axle behind the centre of mass, m.
    pub rear_distance: f64,
    /// Unsprung masses (front, rear), kg.
    pub unsprung_masses: [f64; 2],
    /// Suspension stiffnesses (front, rear), N/m.
    pub suspension_stiffnesses: [f64; 2],
    /// Suspension dampings (front, rear), N·s/m.
    #[serde(default)]
    pub suspension_dampings: [f64; 2],
    /// Tyre stiffnesses (front, rear), N/m.
    pub tyre_stiffnesses: [f64; 2],
    /// Tyre dampings (front, rear), N·s/m.
    #[serde(default)]
    pub tyre_dampings: [f64; 2],
}

impl HalfCarParams {
    /// The equivalent two-axle planar truck.
    #[must_use]
    pub fn planar(&self) -> PlanarTruckParams {
        PlanarTruckParams {
            body_mass: self.body_mass,
            pitch_inertia: self.pitch_inertia,
            axle_positions: vec![self.front_distance, -self.rear_distance],
            unsprung_masses: self.unsprung_masses.to_vec(),
            suspension_stiffnesses: self.suspension_stiffnesses.to_vec(),
            suspension_dampings: self.suspension_dampings.to_vec(),
            tyre_stiffnesses: self.tyre_stiffnesses.to_vec(),
            tyre_dampings: self.tyre_dampings.to_vec(),
        }
    }
}

/// A rigid body of a `truck-3d` (bounce, pitch, roll).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BodySpec {
    /// Name (for reports).
    pub name: String,
    /// Mass, kg.
    pub mass: f64,
    /// Pitch inertia about the centre of mass, kg·m².
    pub pitch_inertia: f64,
    /// Roll inertia about the centre of mass, kg·m².
    pub roll_inertia: f64,
}

/// An axle of a `truck-3d`: a left and a right wheel, values per wheel.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AxleSpec {
    /// Index of the body it hangs from.
    pub body: usize,
    /// Position from that body's centre of mass, m, + forward.
    pub x: f64,
    /// Half the track width, m (wheels at y = ±half_track).
    pub half_track: f64,
    /// Unsprung mass per wheel, kg.
    pub unsprung_mass: f64,
    /// Suspension stiffness per wheel, N/m.
    pub suspension_stiffness: f64,
    /// Suspension damping per wheel, N·s/m.
    pub suspension_damping: f64,
    /// Tyre stiffness per wheel, N/m.
    pub tyre_stiffness: f64,
    /// Tyre damping per wheel, N·s/m.
    pub tyre_damping: f64,
}

/// A vertical hinge (fifth wheel): point `front_x` of body `front_body` and
/// point `rear_x` of body `rear_body` move together vertically; the rear
/// body's bounce is then not a DOF.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HingeSpec {
    /// Leading body.
    pub front_body: usize,
    /// Hinge position from its centre, m (+ forward).
    pub front_x: f64,
    /// Trailing body (index > front_body).
    pub rear_body: usize,
    /// Hinge position from its centre, m (+ forward).
    pub rear_x: f64,
}

/// `truck-3d`: rigid bodies with bounce, pitch and roll, optional hinges,
/// and per-wheel suspensions and tyres on two wheel tracks.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Truck3dParams {
    /// Bodies, front first.
    pub bodies: Vec<BodySpec>,
    /// Axles, front to rear.
    pub axles: Vec<AxleSpec>,
    /// Hinges between bodies.
    #[serde(default)]
    pub hinges: Vec<HingeSpec>,
}

impl Truck3dParams {
    /// The AASHTO HS20-44 tractor–semitrailer (11 DOFs) with the published
    /// parameters. Of the published inertias, the larger of each pair is the
    /// pitch inertia (tractor 8 544, trailer 181 216 kg·m²) and the smaller the
    /// roll inertia (2 022, 33 153 kg·m²): a body that is much longer than wide
    /// has I_pitch ≈ m L²/12 ≫ I_roll ≈ m B²/12 (tractor ≈ 6 m × 2.4 m:
    /// 7 800 vs 1 250 kg·m²; trailer ≈ 12 m × 2.4 m: 3.1e5 vs 1.3e4 kg·m²), and
    /// only this assignment gives roll and pitch body frequencies in the usual
    /// 1–3 Hz range (see `vbi vehicle info`).
    #[must_use]
    pub fn hs20_44() -> Self {
        let axle = |body, x, m, ks, cs, kt| AxleSpec {
            body,
            x,
            half_track: 1.1,
            unsprung_mass: m,
            suspension_stiffness: ks,
            suspension_damping: cs,
            tyre_stiffness: kt,
            tyre_damping: 2000.0,
        };
        Self {
            bodies: vec![
                BodySpec {
                    name: "tractor".into(),
                    mass: 2612.0,
                    pitch_inertia: 8544.0,
                    roll_inertia: 2022.0,
                },
                BodySpec {
                    name: "trailer".into(),
                    mass: 26113.0,
                    pitch_inertia: 181_216.0,
                    roll_inertia: 33153.0,
                },
            ],
            axles: vec![
                axle(0, 1.698, 490.0, 242_604.0, 2190.0, 875_082.0),
                axle(0, -2.569, 808.0, 1_903_172.0, 7882.0, 3_503_307.0),
                axle(1, -2.283, 653.0, 1_969_034.0, 7182.0, 3_507_429.0),
            ],
            hinges: vec![HingeSpec {
                front_body: 0,
                front_x: -2.215,
                rear_body: 1,
                rear_x: 2.338,
            }],
        }
    }

    /// Longitudinal position of each body's centre relative to body 0's, m.
    #[must_use]
    pub fn body_positions(&self) -> Vec<f64> {
        let mut pos = vec![0.0; self.bodies.len()];
        for h in &self.hinges {
            if h.front_body < pos.len() && h.rear_body < pos.len() {
                pos[h.rear_body] = pos[h.front_body] + h.front_x - h.rear_x;
            }
        }
        pos
    }

    fn check(&self, c: &mut Checker) {
        c.count("bodies", self.bodies.len(), 1, 8);
        c.count("axles", self.axles.len(), 1, 32);
        for (i, b) in self.bodies.iter().enumerate() {
            c.positive(&format!("bodies[{i}].mass"), b.mass, "kg");
            c.positive(
                &format!("bodies[{i}].pitch_inertia"),
                b.pitch_inertia,
                "kg·m²",
            );
            c.positive(
                &format!("bodies[{i}].roll_inertia"),
                b.roll_inertia,
                "kg·m²",
            );
        }
        for (i, h) in self.hinges.iter().enumerate() {
            if h.front_body >= h.rear_body || h.rear_body >= self.bodies.len() {
                c.fail(
                    &format!("hinges[{i}]"),
                    format!("{} → {}", h.front_body, h.rear_body),
                    "needs front_body < rear_body < number of bodies".into(),
                );
            }
        }
        let tied: Vec<usize> = self.hinges.iter().map(|h| h.rear_body).collect();
        for b in 1..self.bodies.len() {
            if !tied.contains(&b) {
                c.fail(
                    &format!("bodies[{b}]"),
                    self.bodies[b].name.clone(),
                    "every body after the first must hang on a hinge".into(),
                );
            }
        }
        let pos = self.body_positions();
        let mut last = f64::INFINITY;
        for (i, a) in self.axles.iter().enumerate() {
            if a.body >= self.bodies.len() {
                c.fail(
                    &format!("axles[{i}].body"),
                    format!("{}", a.body),
                    format!("must be < {} (number of bodies)", self.bodies.len()),
                );
                continue;
            }
            let x = pos[a.body] + a.x;
            if x >= last {
                c.fail(
                    &format!("axles[{i}].x"),
                    format!("{}", a.x),
                    "axles must be listed front to rear".into(),
                );
            }
            last = x;
            c.non_negative(&format!("axles[{i}].half_track"), a.half_track, "m");
            c.positive(&format!("axles[{i}].unsprung_mass"), a.unsprung_mass, "kg");
            c.positive(
                &format!("axles[{i}].suspension_stiffness"),
                a.suspension_stiffness,
                "N/m",
            );
            c.non_negative(
                &format!("axles[{i}].suspension_damping"),
                a.suspension_damping,
                "N·s/m",
            );
            c.positive(
                &format!("axles[{i}].tyre_stiffness"),
                a.tyre_stiffness,
                "N/m",
            );
            c.non_negative(&format!("axles[{i}].tyre_damping"), a.tyre_damping, "N·s/m");
        }
    }
}

impl Truck3dParams {
    /// The 34 t three-axle test truck of the Cao Guanying bridge study as a
    /// `truck-3d`. Given: 34 t, track 1.8 m, front axle 3.5 m ahead of and the
    /// rear group 1.3 m behind the body centre. Assumed (documented in
    /// scenarios/cao-guanying-south.toml): rear tandem at −0.625 / −1.975 m,
    /// body 30.8 t, unsprung 400 kg per front wheel and 600 kg per rear wheel,
    /// per wheel suspension 0.3 / 1.0 MN/m and 5 / 10 kN·s/m, tyres 0.85 / 1.75
    /// MN/m and 1.5 kN·s/m; pitch 1.6e5 kg·m², roll ≈ m (B² + H²)/12 with
    /// B = 2.5 m, H = 2 m: 2.6e4 kg·m².
    #[must_use]
    pub fn three_axle_34t() -> Self {
        let axle = single_body_axle;
        Self {
            bodies: vec![BodySpec {
                name: "body".into(),
                mass: 30800.0,
                pitch_inertia: 1.6e5,
                roll_inertia: 2.6e4,
            }],
            axles: vec![
                axle(3.5, 400.0, 3.0e5, 5.0e3, 8.5e5),
                axle(-0.625, 600.0, 1.0e6, 1.0e4, 1.75e6),
                axle(-1.975, 600.0, 1.0e6, 1.0e4, 1.75e6),
            ],
            hinges: Vec::new(),
        }
    }

    /// A 20 t two-axle truck (as in the curved composite bridge study), assumed:
    /// wheelbase 4.0 m with the front axle 2.8 m ahead of the body centre
    /// (static axle loads ≈ 60 / 136 kN), body 18.5 t, unsprung 300 / 450 kg per
    /// front / rear wheel, per wheel suspension 0.3 / 0.9 MN/m and 5 / 10 kN·s/m,
    /// tyres 0.9 / 1.8 MN/m and 1.5 kN·s/m, track 1.8 m, pitch 9e4 and roll
    /// 1.5e4 kg·m².
    #[must_use]
    pub fn two_axle_20t() -> Self {
        let axle = single_body_axle;
        Self {
            bodies: vec![BodySpec {
                name: "body".into(),
                mass: 18500.0,
                pitch_inertia: 9.0e4,
                roll_inertia: 1.5e4,
            }],
            axles: vec![
                axle(2.8, 300.0, 3.0e5, 5.0e3, 9.0e5),
                axle(-1.2, 450.0, 9.0e5, 1.0e4, 1.8e6),
            ],
            hinges: Vec::new(),
        }
    }
}

/// An axle of a single-body truck with a 1.8 m track and 1.5 kN·s/m tyre damping.
fn single_body_axle(x: f64, m: f64, ks: f64, cs: f64, kt: f64) -> AxleSpec {
    AxleSpec {
        body: 0,
        x,
        half_track: 0.9,
        unsprung_mass: m,
        suspension_stiffness: ks,
        suspension_damping: cs,
        tyre_stiffness: kt,
        tyre_damping: 1500.0,
    }
}

/// `hs20-44`, `three-axle-34t`, `two-axle-20t`: built-in `truck-3d`s (no parameters).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Hs2044Params {}

/// `[vehicle]`: which built-in model, with its parameters.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "model", rename_all = "kebab-case")]
pub enum VehicleModel {
    /// Constant axle loads (no dynamics).
    MovingForce(MovingForceParams),
    /// 1-DOF mass on a spring–damper.
    SprungMass(SprungMassParams),
    /// 2-DOF quarter car.
    QuarterCar(QuarterCarParams),
    /// Rigid body (bounce, pitch) on N axles.
    PlanarTruck(PlanarTruckParams),
    /// General linear 3-D truck (bodies with bounce, pitch, roll; hinges; two wheel tracks).
    #[serde(rename = "truck-3d")]
    Truck3d(Truck3dParams),
    /// AASHTO HS20-44 tractor–semitrailer (11 DOFs, published parameters).
    #[serde(rename = "hs20-44")]
    Hs2044(Hs2044Params),
    /// Body (bounce, pitch) on two axles (4 DOFs).
    HalfCar(HalfCarParams),
    /// The 34 t three-axle test truck (Cao Guanying study) as a `truck-3d`.
    #[serde(rename = "three-axle-34t")]
    ThreeAxle34t(Hs2044Params),
    /// A 20 t two-axle truck as a `truck-3d`.
    #[serde(rename = "two-axle-20t")]
    TwoAxle20t(Hs2044Params),
    /// A third-party (or vbi-exported) FMI 3.0 Co-Simulation FMU, hosted by vehicle-proc.
    Fmu(FmuParams),
}

/// `[vehicle] model = "fmu"`: an FMI 3.0 Co-Simulation FMU as the vehicle.
///
/// The FMU sees the **surface** under each contact point — road profile
/// plus deck, `elevation = r − w` (m, up positive) and its total time
/// derivative along the path (m/s) — and returns the contact force (N,
/// downward positive, gravity included). Inputs set before `fmi3DoStep(t, h)`
/// are the surface at `t + h` (the end of the step: implicit coupling), and
/// inputs set before `fmi3EnterInitializationMode` are the surface the vehicle
/// starts in equilibrium on.
///
/// Naming convention (used when `contacts` is empty), contact `i = 0, 1, …`:
/// inputs `elevation_<i>`, `elevation_rate_<i>`; output `force_<i>`;
/// constant outputs `x_offset_<i>` (m from the front axle, negative rearward),
/// `y_<i>` (m from the vehicle centreline, positive left) and Int32
/// constants `axle_<i>`, `wheel_<i>`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FmuParams {
    /// Path of the `.fmu` file (relative to the scenario).
    pub fmu: String,
    /// Values for the FMU's parameters, by variable name.
    #[serde(default, skip_serializing_if = "std::collections::BTreeMap::is_empty")]
    pub parameters: std::collections::BTreeMap<String, f64>,
    /// Explicit mapping of FMU variables to contact points (instead of the naming convention).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub contacts: Vec<FmuContact>,
}

/// One contact point of an FMU vehicle, mapped by variable names.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FmuContact {
    /// Position behind the front axle, m (0 or negative).
    pub x_offset_m: f64,
    /// Lateral position from the vehicle centreline, m (positive left).
    #[serde(default)]
    pub y_m: f64,
    /// Axle index (front = 0).
    #[serde(default)]
    pub axle: u32,
    /// Input variable: surface elevation, m.
    pub elevation: String,
    /// Input variable: surface elevation rate, m/s (optional).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub elevation_rate: Option<String>,
    /// Output variable: contact force, N, downward positive.
    pub force: String,
}

impl VehicleModel {
    /// The `truck-3d` description of a 3-D model (built-in or user-defined).
    #[must_use]
    pub fn truck_3d(&self) -> Option<Truck3dParams> {
        match self {
            VehicleModel::Truck3d(p) => Some(p.clone()),
            VehicleModel::Hs2044(_) => Some(Truck3dParams::hs20_44()),
            VehicleModel::ThreeAxle34t(_) => Some(Truck3dParams::three_axle_34t()),
            VehicleModel::TwoAxle20t(_) => Some(Truck3dParams::two_axle_20t()),
            _ => None,
        }
    }
}

impl VehicleModel {
    /// The model's name as written in scenarios.
    #[must_use]
    pub fn name(&self) -> &'static str {
        match self {
            VehicleModel::MovingForce(_) => "moving-force",
            VehicleModel::SprungMass(_) => "sprung-mass",
            VehicleModel::QuarterCar(_) => "quarter-car",
            VehicleModel::PlanarTruck(_) => "planar-truck",
            VehicleModel::Truck3d(_) => "truck-3d",
            VehicleModel::Hs2044(_) => "hs20-44",
            VehicleModel::HalfCar(_) => "half-car",
            VehicleModel::ThreeAxle34t(_) => "three-axle-34t",
            VehicleModel::TwoAxle20t(_) => "two-axle-20t",
            VehicleModel::Fmu(_) => "fmu",
        }
    }

    /// Range checks; empty when valid.
    #[must_use]
    pub fn validate(&self) -> Vec<ParamError> {
        let mut c = Checker::new("vehicle");
        match self {
            VehicleModel::MovingForce(p) => {
                c.count("axle_loads", p.axle_loads.len(), 1, 64);
                c.all_positive("axle_loads", &p.axle_loads, "N");
                c.length(
                    "axle_spacings",
                    p.axle_spacings.len(),
                    p.axle_loads.len().saturating_sub(1),
                    "axles − 1",
                );
                c.all_positive("axle_spacings", &p.axle_spacings, "m");
            }
            VehicleModel::SprungMass(p) => {
                c.positive("mass", p.mass, "kg");
                c.positive("stiffness", p.stiffness, "N/m");
                c.non_negative("damping", p.damping, "N·s/m");
            }
            VehicleModel::QuarterCar(p) => {
                c.positive("sprung_mass", p.sprung_mass, "kg");
                c.positive("unsprung_mass", p.unsprung_mass, "kg");
                c.positive("suspension_stiffness", p.suspension_stiffness, "N/m");
                c.non_negative("suspension_damping", p.suspension_damping, "N·s/m");
                c.positive("tyre_stiffness", p.tyre_stiffness, "N/m");
                c.non_negative("tyre_damping", p.tyre_damping, "N·s/m");
            }
            VehicleModel::PlanarTruck(p) => {
                c.positive("body_mass", p.body_mass, "kg");
                c.positive("pitch_inertia", p.pitch_inertia, "kg·m²");
                let n = p.axle_positions.len();
                c.count("axle_positions", n, 1, 64);
                for (i, w) in p.axle_positions.windows(2).enumerate() {
                    if w[1].partial_cmp(&w[0]) != Some(std::cmp::Ordering::Less) {
                        c.fail(
                            &format!("axle_positions[{}]", i + 1),
                            format!("{}", w[1]),
                            "axles must be listed front to rear (strictly decreasing, m from the body centre, + forward)".into(),
                        );
                    }
                }
                for (key, v) in [
                    ("unsprung_masses", &p.unsprung_masses),
                    ("suspension_stiffnesses", &p.suspension_stiffnesses),
                    ("suspension_dampings", &p.suspension_dampings),
                    ("tyre_stiffnesses", &p.tyre_stiffnesses),
                    ("tyre_dampings", &p.tyre_dampings),
                ] {
                    c.length(key, v.len(), n, "one per axle");
                }
                c.all_positive("unsprung_masses", &p.unsprung_masses, "kg");
                c.all_positive("suspension_stiffnesses", &p.suspension_stiffnesses, "N/m");
                c.all_non_negative("suspension_dampings", &p.suspension_dampings, "N·s/m");
                c.all_positive("tyre_stiffnesses", &p.tyre_stiffnesses, "N/m");
                c.all_non_negative("tyre_dampings", &p.tyre_dampings, "N·s/m");
                if n == 1 {
                    c.fail(
                        "axle_positions",
                        "a list of 1".into(),
                        "a pitching body needs at least 2 axles (use quarter-car for one)".into(),
                    );
                }
            }
            VehicleModel::Truck3d(p) => p.check(&mut c),
            VehicleModel::Hs2044(_)
            | VehicleModel::ThreeAxle34t(_)
            | VehicleModel::TwoAxle20t(_) => {}
            VehicleModel::HalfCar(p) => {
                let mut inner = VehicleModel::PlanarTruck(p.planar()).validate();
                for e in &mut inner {
                    e.key = e
                        .key
                        .replace("axle_positions", "front_distance/rear_distance");
                }
                c.extend(inner);
                c.positive("front_distance", p.front_distance, "m");
                c.positive("rear_distance", p.rear_distance, "m");
            }
            VehicleModel::Fmu(p) => {
                if p.fmu.trim().is_empty() {
                    c.fail(
                        "fmu",
                        "\"\"".into(),
                        "the path of an FMI 3.0 .fmu file".into(),
                    );
                }
                for (k, v) in &p.parameters {
                    if !v.is_finite() {
                        c.fail(
                            &format!("parameters.{k}"),
                            format!("{v}"),
                            "a finite number".into(),
                        );
                    }
                }
                for (i, m) in p.contacts.iter().enumerate() {
                    c.range(
                        &format!("contacts[{i}].x_offset_m"),
                        m.x_offset_m,
                        -100.0,
                        0.0,
                        false,
                        "m behind the front axle",
                    );
                }
            }
        }
        c.finish()
    }
}

/// Kind of road profile.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ProfileKind {
    /// r(x) = 0.
    #[default]
    Smooth,
    /// Random profile from the ISO 8608 / GB/T 7031 displacement PSD.
    Iso8608,
    /// Measured profile read from a CSV file.
    File,
}

/// How the right wheel track relates to the left one.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum TrackCorrelation {
    /// Both tracks carry the same profile.
    #[default]
    Identical,
    /// Independent random phases.
    Independent,
    /// Partially correlated with the exponential coherence γ(n) = exp(−p n D).
    Coherent,
}

fn default_n0() -> Option<f64> {
    None
}
fn default_waviness() -> f64 {
    2.0
}
fn default_band() -> [f64; 2] {
    [0.011, 2.83]
}
fn default_harmonics() -> usize {
    2000
}
fn default_coherence_p() -> f64 {
    1.0
}
fn default_grid() -> f64 {
    0.02
}

/// `[road]`: the deck (and approach) surface profile.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RoadParams {
    /// `smooth` | `iso8608` | `file`.
    #[serde(default)]
    pub profile: ProfileKind,
    /// ISO 8608 class `A`…`H` (Gd(n₀) = 16·4^k ×10⁻⁶ m³ at n₀ = 0.1 cycle/m), or
    /// `very-good` | `good` | `average` | `poor` (5, 20, 80, 256 ×10⁻⁶ m³/cycle at
    /// n₀ = 1/(2π) cycle/m, Wang & Huang 1992).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub class: Option<String>,
    /// Explicit Gd(n₀), m³ (overrides the class value).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub gd_n0: Option<f64>,
    /// Reference spatial frequency n₀, cycle/m (default 0.1, or 1/(2π) for the
    /// Wang & Huang classes).
    #[serde(default = "default_n0", skip_serializing_if = "Option::is_none")]
    pub n0: Option<f64>,
    /// Waviness w of Gd(n) = Gd(n₀)(n/n₀)^−w.
    #[serde(default = "default_waviness")]
    pub waviness: f64,
    /// Spatial frequency band [n₁, n₂], cycle/m.
    #[serde(default = "default_band")]
    pub band: [f64; 2],
    /// Number of harmonics of the superposition.
    #[serde(default = "default_harmonics")]
    pub harmonics: usize,
    /// Seed of the random phases (ChaCha8; the same seed gives the same profile everywhere).
    #[serde(default)]
    pub seed: u64,
    /// Relation of the right wheel track to the left one.
    #[serde(default)]
    pub tracks: TrackCorrelation,
    /// Decay constant p of the exponential coherence, 1 (dimensionless).
    #[serde(default = "default_coherence_p")]
    pub coherence_p: f64,
    /// Distance between the wheel tracks for the coherence, m (default 1.8).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub track_distance: Option<f64>,
    /// Measured profile: CSV `x_m,left_m[,right_m]` (relative paths are relative to the scenario file).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub file: Option<String>,
    /// Moving-average tyre-envelope filter length for measured profiles, m (0 = off).
    #[serde(default)]
    pub envelope_length: f64,
    /// Spacing of the precomputed evaluation grid of random profiles, m.
    #[serde(default = "default_grid")]
    pub grid_spacing: f64,
}

impl Default for RoadParams {
    fn default() -> Self {
        Self {
            profile: ProfileKind::Smooth,
            class: None,
            gd_n0: None,
            n0: None,
            waviness: default_waviness(),
            band: default_band(),
            harmonics: default_harmonics(),
            seed: 0,
            tracks: TrackCorrelation::Identical,
            coherence_p: default_coherence_p(),
            track_distance: None,
            file: None,
            envelope_length: 0.0,
            grid_spacing: default_grid(),
        }
    }
}

/// ISO 8608 class letters, A (best) to H.
pub const ISO_CLASSES: [&str; 8] = ["A", "B", "C", "D", "E", "F", "G", "H"];

/// Gd(n₀) of ISO 8608 class `k` (0 = A), m³, at n₀ = 0.1 cycle/m.
#[must_use]
pub fn iso_class_gd(k: usize) -> f64 {
    16e-6 * 4f64.powi(k as i32)
}

impl RoadParams {
    /// `(Gd(n₀) m³, n₀ cycle/m)` of a random profile, from `gd_n0`/`n0` or the class.
    #[must_use]
    pub fn psd_reference(&self) -> Option<(f64, f64)> {
        let (class_gd, class_n0) = match self.class.as_deref() {
            Some(c) => {
                if let Some(k) = ISO_CLASSES.iter().position(|x| x.eq_ignore_ascii_case(c)) {
                    (Some(iso_class_gd(k)), 0.1)
                } else {
                    let wh = match c {
                        "very-good" => 5e-6,
                        "good" => 20e-6,
                        "average" => 80e-6,
                        "poor" => 256e-6,
                        _ => return None,
                    };
                    (Some(wh), 1.0 / (2.0 * std::f64::consts::PI))
                }
            }
            None => (None, 0.1),
        };
        let gd = self.gd_n0.or(class_gd)?;
        Some((gd, self.n0.unwrap_or(class_n0)))
    }

    /// Range checks; empty when valid.
    #[must_use]
    pub fn validate(&self) -> Vec<ParamError> {
        let mut c = Checker::new("road");
        if let Some(cl) = &self.class {
            let ok = ISO_CLASSES.iter().any(|x| x.eq_ignore_ascii_case(cl))
                || ["very-good", "good", "average", "poor"].contains(&cl.as_str());
            if !ok {
                c.fail(
                    "class",
                    cl.clone(),
                    "must be A…H (ISO 8608) or very-good | good | average | poor".into(),
                );
            }
        }
        match self.profile {
            ProfileKind::Smooth => {}
            ProfileKind::Iso8608 => {
                if self.gd_n0.is_none() && self.class.is_none() {
                    c.fail(
                        "class",
                        "missing".into(),
                        "an iso8608 profile needs `class` or `gd_n0`".into(),
                    );
                }
                if let Some(g) = self.gd_n0 {
                    c.range("gd_n0", g, 1e-9, 1.0, false, "m³");
                }
                if let Some(n0) = self.n0 {
                    c.range("n0", n0, 1e-3, 10.0, false, "cycle/m");
                }
                c.range("waviness", self.waviness, 0.5, 4.0, false, "1");
                c.range("band[0]", self.band[0], 1e-4, 100.0, false, "cycle/m");
                c.range("band[1]", self.band[1], 1e-4, 100.0, false, "cycle/m");
                if self.band[1] <= self.band[0] {
                    c.fail(
                        "band",
                        format!("{:?}", self.band),
                        "must be [n₁, n₂] with n₁ < n₂ (cycle/m)".into(),
                    );
                }
                c.count("harmonics", self.harmonics, 1, 100_000);
                c.range("coherence_p", self.coherence_p, 0.0, 100.0, false, "1");
                if let Some(d) = self.track_distance {
                    c.range("track_distance", d, 0.0, 10.0, false, "m");
                }
                c.range("grid_spacing", self.grid_spacing, 1e-4, 1.0, false, "m");
            }
            ProfileKind::File => {
                if self.file.is_none() {
                    c.fail(
                        "file",
                        "missing".into(),
                        "a file profile needs `file` (CSV x_m,left_m[,right_m])".into(),
                    );
                }
                c.range(
                    "envelope_length",
                    self.envelope_length,
                    0.0,
                    5.0,
                    false,
                    "m",
                );
            }
        }
        c.finish()
    }
}

/// Wheel–deck contact model.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ContactModel {
    /// One contact point per wheel.
    #[default]
    SinglePoint,
    /// A rectangular tyre patch carried by a grid of points, each with k/N and c/N.
    MultiPoint,
}

fn default_patch_length() -> f64 {
    0.20
}
fn default_patch_width() -> f64 {
    0.30
}
fn default_patch_grid() -> f64 {
    0.10
}

/// `[contact]`: how each tyre touches the deck.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ContactParams {
    /// `single-point` (default) | `multi-point`.
    #[serde(default)]
    pub model: ContactModel,
    /// Patch length along the road, m (multi-point; default 0.20, JTG D60-2015).
    #[serde(default = "default_patch_length")]
    pub patch_length: f64,
    /// Patch width, m (multi-point; default 0.30).
    #[serde(default = "default_patch_width")]
    pub patch_width: f64,
    /// Grid spacing of the patch points, m (default 0.10: 3 × 4 = 12 points).
    #[serde(default = "default_patch_grid")]
    pub grid_spacing: f64,
    /// Tyres carry no tension: a contact force that would be negative is zero
    /// and the wheel leaves the deck (default true).
    #[serde(default = "default_true")]
    pub separation: bool,
}

impl Default for ContactParams {
    fn default() -> Self {
        Self {
            model: ContactModel::SinglePoint,
            patch_length: default_patch_length(),
            patch_width: default_patch_width(),
            grid_spacing: default_patch_grid(),
            separation: true,
        }
    }
}

impl ContactParams {
    /// Offsets `(dx, dy)` of the points of one tyre patch, m (one point for single-point).
    #[must_use]
    pub fn patch_points(&self) -> Vec<(f64, f64)> {
        match self.model {
            ContactModel::SinglePoint => vec![(0.0, 0.0)],
            ContactModel::MultiPoint => {
                let nx = (self.patch_length / self.grid_spacing).round().max(0.0) as usize + 1;
                let ny = (self.patch_width / self.grid_spacing).round().max(0.0) as usize + 1;
                let at = |n: usize, len: f64, i: usize| {
                    if n == 1 {
                        0.0
                    } else {
                        -len / 2.0 + len * i as f64 / (n - 1) as f64
                    }
                };
                (0..nx)
                    .flat_map(|i| {
                        (0..ny).map(move |j| {
                            (at(nx, self.patch_length, i), at(ny, self.patch_width, j))
                        })
                    })
                    .collect()
            }
        }
    }

    /// Range checks.
    #[must_use]
    pub fn validate(&self) -> Vec<ParamError> {
        let mut c = Checker::new("contact");
        c.range("patch_length", self.patch_length, 0.0, 2.0, false, "m");
        c.range("patch_width", self.patch_width, 0.0, 2.0, false, "m");
        c.range("grid_spacing", self.grid_spacing, 0.005, 2.0, false, "m");
        let n = self.patch_points().len();
        if n > 64 {
            c.fail(
                "grid_spacing",
                format!("{}", self.grid_spacing),
                format!("gives {n} points per tyre; at most 64"),
            );
        }
        c.finish()
    }
}

/// What the vehicle slave is built from.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct VehicleConfig {
    /// The model.
    pub model: VehicleModel,
    /// Constant forward speed, m/s.
    pub speed_mps: f64,
    /// Front-axle position at tick 0, m from the left bridge end (negative on the approach).
    pub front_axle_start_m: f64,
    /// Gravity, m/s².
    pub gravity_mps2: f64,
    /// The road under the wheels.
    #[serde(default)]
    pub road: RoadParams,
    /// Range of x the wheels will cover, m (for precomputing the road).
    #[serde(default)]
    pub path_m: [f64; 2],
    /// Wheel–deck contact.
    #[serde(default)]
    pub contact: ContactParams,
    /// Lateral offset of the lane centreline from the deck reference line, m
    /// (positive left): added to every contact's `y_m`. The road profile is
    /// looked up in vehicle coordinates (its tracks move with the lane).
    #[serde(default)]
    pub lane_offset_m: f64,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn vehicle_model_is_tagged_and_strict() {
        let v: VehicleModel =
            serde_json::from_str(r#"{"model":"sprung-mass","mass":1000.0,"stiffness":1e6}"#)
                .unwrap();
        assert_eq!(v.name(), "sprung-mass");
        let err = serde_json::from_str::<VehicleModel>(
            r#"{"model":"sprung-mass","mass":1000.0,"stiffness":1e6,"stifness":2}"#,
        )
        .unwrap_err();
        assert!(err.to_string().contains("stifness"), "{err}");
    }

    #[test]
    fn validation_names_key_and_range() {
        let v = VehicleModel::SprungMass(SprungMassParams {
            mass: -5.0,
            stiffness: 1.0,
            damping: 0.0,
        });
        let e = v.validate();
        assert_eq!(e.len(), 1);
        assert_eq!(e[0].key, "vehicle.mass");
        assert!(e[0].to_string().contains("> 0 (kg)"), "{}", e[0]);
    }
}
