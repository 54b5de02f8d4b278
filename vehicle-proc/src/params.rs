//! Vehicle model parameters: the `[vehicle]` table of a scenario.
//!
//! The vehicle partition owns these types, their presets (with the published
//! or assumed numbers documented on each) and their validation; the
//! orchestrator passes the raw `[vehicle]` table and shows the errors, which
//! name the dotted key and the allowed range. Every quantity is SI; the unit
//! is stated on each field.

use interfaces::{Checker, ParamError};
use serde::{Deserialize, Serialize};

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
    /// Yaw inertia about the centre of mass, kg·m² (lateral dynamics;
    /// default: the pitch inertia — exact for a box as wide as it is high,
    /// `m(L² + B²)/12` against `m(L² + H²)/12`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub yaw_inertia: Option<f64>,
    /// Height of the centre of mass above the road, m (lateral dynamics: sets
    /// the load transfer in turns; with `axles[].cornering_stiffness` it
    /// switches the lateral model on).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cg_height_m: Option<f64>,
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
    /// Cornering stiffness per wheel, N/rad: `dF_y/dα` at zero slip (lateral
    /// dynamics; the Fiala tyre saturates at μ F_z).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cornering_stiffness: Option<f64>,
    /// Steer ratio: road-wheel angle per unit of the driver's steer angle
    /// (default 1 on the first axle, 0 elsewhere).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub steer: Option<f64>,
    /// Driven axle (constant-speed drive; default: the axles of the first
    /// body behind its first axle).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub driven: Option<bool>,
    /// Roll-centre height above the road, m: where the suspension passes
    /// the lateral forces to the body (default 0.7 m).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub roll_centre_height_m: Option<f64>,
    /// Height of the unsprung masses (wheel centre) above the road, m
    /// (default 0.5 m, the loaded radius of a 22.5-inch truck tyre).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub wheel_centre_height_m: Option<f64>,
}

/// Default roll-centre height, m.
pub const DEFAULT_ROLL_CENTRE_HEIGHT_M: f64 = 0.7;
/// Default wheel-centre height, m.
pub const DEFAULT_WHEEL_CENTRE_HEIGHT_M: f64 = 0.5;
/// Default hinge (fifth-wheel) height, m.
pub const DEFAULT_HINGE_HEIGHT_M: f64 = 1.2;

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
    /// Height of the hinge (fifth-wheel coupling) above the road, m: where
    /// the lateral coupling force acts (lateral dynamics; default 1.2 m). The
    /// hinge ties the bodies' lateral motion at this point; their yaw stays
    /// free (articulation).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub height_m: Option<f64>,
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
    ///
    /// Lateral parameters (assumed; the published set is vertical only), by
    /// the rules shared with the other presets — cornering stiffness per
    /// wheel `C = c F_z,static` with `c = 5.0 rad⁻¹` (0.087 /deg) on the steer
    /// axle and `6.3 rad⁻¹` (0.11 /deg) on the dual-tyred axles (the middle of
    /// the 0.08–0.15 /deg of heavy-truck tyres; duals at half load per tyre
    /// lose less to load sensitivity, which makes the tractor understeer);
    /// roll centres 0.6 m (steer, leaf springs) and 0.75 m (drive and trailer
    /// axles, spring seats); wheel centres 0.5 m; yaw inertia = pitch inertia
    /// (a body as wide as high): tractor centre of mass 1.0 m above the road
    /// (cab-over tractor, sprung only), laden van trailer 1.8 m, fifth wheel
    /// 1.2 m; the drive axle (2) is driven. Static wheel loads 17.8 / 71.1 /
    /// 71.2 kN give `C` = 8.9e4 / 4.48e5 / 4.49e5 N/rad.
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
            cornering_stiffness: None,
            steer: None,
            driven: None,
            roll_centre_height_m: None,
            wheel_centre_height_m: None,
        };
        Self {
            bodies: vec![
                BodySpec {
                    name: "tractor".into(),
                    mass: 2612.0,
                    pitch_inertia: 8544.0,
                    roll_inertia: 2022.0,
                    yaw_inertia: None,
                    cg_height_m: None,
                },
                BodySpec {
                    name: "trailer".into(),
                    mass: 26113.0,
                    pitch_inertia: 181_216.0,
                    roll_inertia: 33153.0,
                    yaw_inertia: None,
                    cg_height_m: None,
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
                height_m: None,
            }],
        }
        .with_lateral(
            &[(1.0, 8544.0), (1.8, 181_216.0)],
            &[
                (8.9e4, 0.6, false),
                (4.48e5, 0.75, true),
                (4.49e5, 0.75, false),
            ],
            1.2,
        )
    }

    /// The preset's lateral parameters: per body `(cg_height_m,
    /// yaw_inertia)`, per axle `(cornering_stiffness, roll_centre_height_m,
    /// driven)`, and the hinges' height. Steer: the first axle; wheel centres
    /// 0.5 m above the road.
    fn with_lateral(
        mut self,
        bodies: &[(f64, f64)],
        axles: &[(f64, f64, bool)],
        hinge_height_m: f64,
    ) -> Self {
        for (b, &(h, j)) in self.bodies.iter_mut().zip(bodies) {
            b.cg_height_m = Some(h);
            b.yaw_inertia = Some(j);
        }
        for (a, &(c, rc, driven)) in self.axles.iter_mut().zip(axles) {
            a.cornering_stiffness = Some(c);
            a.roll_centre_height_m = Some(rc);
            a.driven = Some(driven);
        }
        for h in &mut self.hinges {
            h.height_m = Some(hinge_height_m);
        }
        self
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
                    interfaces::validation::number(a.x),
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
        self.check_lateral(c);
    }

    /// Whether the description carries the lateral parameters (every body's
    /// `cg_height_m` and every axle's `cornering_stiffness`).
    #[must_use]
    pub fn has_lateral(&self) -> bool {
        self.bodies.iter().all(|b| b.cg_height_m.is_some())
            && self.axles.iter().all(|a| a.cornering_stiffness.is_some())
    }

    fn any_lateral_key(&self) -> bool {
        self.bodies
            .iter()
            .any(|b| b.cg_height_m.is_some() || b.yaw_inertia.is_some())
            || self.axles.iter().any(|a| {
                a.cornering_stiffness.is_some()
                    || a.steer.is_some()
                    || a.driven.is_some()
                    || a.roll_centre_height_m.is_some()
                    || a.wheel_centre_height_m.is_some()
            })
            || self.hinges.iter().any(|h| h.height_m.is_some())
    }

    fn check_lateral(&self, c: &mut Checker) {
        if !self.any_lateral_key() {
            return;
        }
        let why =
            "the lateral model needs every body's cg_height_m and every axle's cornering_stiffness";
        for (i, b) in self.bodies.iter().enumerate() {
            match b.cg_height_m {
                Some(h) => c.range(
                    &format!("bodies[{i}].cg_height_m"),
                    h,
                    0.1,
                    6.0,
                    false,
                    "m above the road",
                ),
                None => c.fail(
                    &format!("bodies[{i}].cg_height_m"),
                    "missing".into(),
                    why.into(),
                ),
            }
            if let Some(j) = b.yaw_inertia {
                c.positive(&format!("bodies[{i}].yaw_inertia"), j, "kg·m²");
            }
        }
        for (i, a) in self.axles.iter().enumerate() {
            match a.cornering_stiffness {
                Some(k) => c.range(
                    &format!("axles[{i}].cornering_stiffness"),
                    k,
                    1.0e3,
                    1.0e8,
                    false,
                    "N/rad per wheel",
                ),
                None => c.fail(
                    &format!("axles[{i}].cornering_stiffness"),
                    "missing".into(),
                    why.into(),
                ),
            }
            if a.half_track.is_nan() || a.half_track <= 0.0 {
                c.fail(
                    &format!("axles[{i}].half_track"),
                    interfaces::validation::number(a.half_track),
                    "must be > 0 (m) for the lateral model (the load transfer acts across the track)".into(),
                );
            }
            if let Some(r) = a.steer {
                c.range(
                    &format!("axles[{i}].steer"),
                    r,
                    -2.0,
                    2.0,
                    false,
                    "road-wheel angle per steer angle",
                );
            }
            let hu = a
                .wheel_centre_height_m
                .unwrap_or(DEFAULT_WHEEL_CENTRE_HEIGHT_M);
            if let Some(h) = a.wheel_centre_height_m {
                c.range(
                    &format!("axles[{i}].wheel_centre_height_m"),
                    h,
                    0.1,
                    2.0,
                    false,
                    "m above the road",
                );
            }
            if let Some(h) = a.roll_centre_height_m {
                c.range(
                    &format!("axles[{i}].roll_centre_height_m"),
                    h,
                    0.0,
                    4.0,
                    false,
                    "m above the road",
                );
            }
            let _ = hu;
        }
        for (i, h) in self.hinges.iter().enumerate() {
            if let Some(z) = h.height_m {
                c.range(
                    &format!("hinges[{i}].height_m"),
                    z,
                    0.0,
                    4.0,
                    false,
                    "m above the road",
                );
            }
        }
        if self
            .axles
            .iter()
            .enumerate()
            .all(|(i, a)| a.steer.unwrap_or(if i == 0 { 1.0 } else { 0.0 }) == 0.0)
        {
            c.fail(
                "axles[0].steer",
                "0".into(),
                "at least one axle must steer".into(),
            );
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
    ///
    /// Lateral (assumed, the rules of [`Truck3dParams::hs20_44`]): laden body
    /// centre of mass 1.6 m above the road; yaw inertia `I_pitch + I_roll −
    /// m H²/6` = 1.65e5 kg·m² (the same box); static wheel loads 42.6 / 69.9 /
    /// 54.2 kN give `C` = 2.13e5 / 4.40e5 / 3.42e5 N/rad; the tandem (axles
    /// 2, 3) is driven (6×4).
    #[must_use]
    pub fn three_axle_34t() -> Self {
        let axle = single_body_axle;
        Self {
            bodies: vec![BodySpec {
                name: "body".into(),
                mass: 30800.0,
                pitch_inertia: 1.6e5,
                roll_inertia: 2.6e4,
                yaw_inertia: None,
                cg_height_m: None,
            }],
            axles: vec![
                axle(3.5, 400.0, 3.0e5, 5.0e3, 8.5e5),
                axle(-0.625, 600.0, 1.0e6, 1.0e4, 1.75e6),
                axle(-1.975, 600.0, 1.0e6, 1.0e4, 1.75e6),
            ],
            hinges: Vec::new(),
        }
        .with_lateral(
            &[(1.6, 1.65e5)],
            &[
                (2.13e5, 0.6, false),
                (4.40e5, 0.75, true),
                (3.42e5, 0.75, true),
            ],
            0.0,
        )
    }

    /// A 20 t two-axle truck (as in the curved composite bridge study), assumed:
    /// wheelbase 4.0 m with the front axle 2.8 m ahead of the body centre
    /// (static axle loads ≈ 60 / 136 kN), body 18.5 t, unsprung 300 / 450 kg per
    /// front / rear wheel, per wheel suspension 0.3 / 0.9 MN/m and 5 / 10 kN·s/m,
    /// tyres 0.9 / 1.8 MN/m and 1.5 kN·s/m, track 1.8 m, pitch 9e4 and roll
    /// 1.5e4 kg·m².
    ///
    /// Lateral (assumed, the rules of [`Truck3dParams::hs20_44`]): body centre
    /// of mass 1.5 m; yaw inertia = pitch inertia; static wheel loads 30.2 /
    /// 67.9 kN give `C` = 1.51e5 / 4.28e5 N/rad; the rear axle is driven.
    #[must_use]
    pub fn two_axle_20t() -> Self {
        let axle = single_body_axle;
        Self {
            bodies: vec![BodySpec {
                name: "body".into(),
                mass: 18500.0,
                pitch_inertia: 9.0e4,
                roll_inertia: 1.5e4,
                yaw_inertia: None,
                cg_height_m: None,
            }],
            axles: vec![
                axle(2.8, 300.0, 3.0e5, 5.0e3, 9.0e5),
                axle(-1.2, 450.0, 9.0e5, 1.0e4, 1.8e6),
            ],
            hinges: Vec::new(),
        }
        .with_lateral(
            &[(1.5, 9.0e4)],
            &[(1.51e5, 0.6, false), (4.28e5, 0.75, true)],
            0.0,
        )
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
        cornering_stiffness: None,
        steer: None,
        driven: None,
        roll_centre_height_m: None,
        wheel_centre_height_m: None,
    }
}

/// The driver: how the steer angle follows the lane (`[vehicle.driver]`,
/// any model with lateral dynamics).
///
/// `preview` (default) is a single-point preview (pure-pursuit) driver with
/// a steady-state feed-forward: it looks `L_p = max(v T_p, min_preview_m)`
/// ahead of the front axle, measures the lateral offset `e_p` of that point
/// of the first body's axis from the lane centreline, and steers
/// `δ = δ_ss − K (e_p − e_p,ss)` with the pure-pursuit gain
/// `K = gain · 2 L_w / L_p²` (`L_w`: the first body's wheelbase). `δ_ss`,
/// `e_p,ss` are the steer angle and preview offset of the linear
/// (small-slip) steady turn on the lane, so on the lane in a steady turn the
/// feedback is idle; `feedforward = false` drops them (a pure pursuit, which
/// keeps a steady offset in turns). `none` holds the wheels straight (the
/// vehicle runs off a curve: a test of the dynamics).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DriverParams {
    /// `preview` | `none`.
    #[serde(default)]
    pub model: DriverModel,
    /// Preview time `T_p`, s (default 1.0: drivers look 0.5–2 s ahead).
    #[serde(default = "default_preview_time")]
    pub preview_time_s: f64,
    /// Shortest preview distance, m (default 5).
    #[serde(default = "default_min_preview")]
    pub min_preview_m: f64,
    /// Multiplier of the pure-pursuit gain (default 1).
    #[serde(default = "default_gain")]
    pub gain: f64,
    /// Steer the steady-state angle of the lane's curvature (default true).
    #[serde(default = "yes")]
    pub feedforward: bool,
    /// Lateral offset of the vehicle from the lane centreline at the start, m
    /// (positive left; default 0): the driver steers it back.
    #[serde(default)]
    pub initial_offset_m: f64,
}

/// The driver model.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum DriverModel {
    /// Single-point preview with steady-state feed-forward.
    #[default]
    Preview,
    /// No steering.
    None,
}

fn default_preview_time() -> f64 {
    1.0
}
fn default_min_preview() -> f64 {
    5.0
}
fn default_gain() -> f64 {
    1.0
}

impl Default for DriverParams {
    fn default() -> Self {
        Self {
            model: DriverModel::Preview,
            preview_time_s: default_preview_time(),
            min_preview_m: default_min_preview(),
            gain: default_gain(),
            feedforward: true,
            initial_offset_m: 0.0,
        }
    }
}

impl DriverParams {
    /// Range checks (keys `vehicle.driver.*`).
    #[must_use]
    pub fn validate(&self) -> Vec<ParamError> {
        let mut c = Checker::new("vehicle.driver");
        c.range(
            "preview_time_s",
            self.preview_time_s,
            0.05,
            10.0,
            false,
            "s",
        );
        c.range("min_preview_m", self.min_preview_m, 0.5, 500.0, false, "m");
        c.range(
            "gain",
            self.gain,
            1e-3,
            100.0,
            false,
            "× the pure-pursuit gain",
        );
        c.range(
            "initial_offset_m",
            self.initial_offset_m,
            -5.0,
            5.0,
            false,
            "m",
        );
        c.finish()
    }
}

/// The driver's seat: a point of a body whose acceleration is the input of
/// the ISO 2631-1 ride-comfort evaluation (`[vehicle.seat]`, 3-D trucks).
/// Default: body 0, 0.3 m behind the first axle, 0.5 m left of the
/// centreline (left-hand drive), 1.8 m above the road (a heavy-truck cab).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SeatSpec {
    /// Index of the body (default 0, the cab).
    #[serde(default)]
    pub body: usize,
    /// Longitudinal position from that body's centre of mass, m (+ forward).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub x_m: Option<f64>,
    /// Lateral position, m (+ left; default 0.5).
    #[serde(default = "default_seat_y")]
    pub y_m: f64,
    /// Height above the road, m (default 1.8).
    #[serde(default = "default_seat_height")]
    pub height_m: f64,
}

fn default_seat_y() -> f64 {
    0.5
}
fn default_seat_height() -> f64 {
    1.8
}

impl Default for SeatSpec {
    fn default() -> Self {
        Self {
            body: 0,
            x_m: None,
            y_m: default_seat_y(),
            height_m: default_seat_height(),
        }
    }
}

/// The `[vehicle]` keys of every model with lateral dynamics (taken out of
/// the table before the model's own strict parsing, like `mass_scale`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct LateralOptions {
    /// The driver.
    pub driver: DriverParams,
    /// Tyre–road friction coefficient μ (default 0.8: dry asphalt, truck tyres).
    pub tyre_road_friction: f64,
    /// Rolling-resistance coefficient (default 0.006, truck tyres on asphalt).
    pub rolling_resistance: f64,
    /// The driver's seat.
    pub seat: SeatSpec,
}

impl Default for LateralOptions {
    fn default() -> Self {
        Self {
            driver: DriverParams::default(),
            tyre_road_friction: 0.8,
            rolling_resistance: 0.006,
            seat: SeatSpec::default(),
        }
    }
}

/// `hs20-44`, `three-axle-34t`, `two-axle-20t`, `five-axle-40t`: built-in `truck-3d`s (no parameters).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Hs2044Params {}

/// `[vehicle]`: which built-in model, with its parameters.
///
/// Besides the model's own keys, every model takes `mass_scale`; models with
/// lateral dynamics take `driver`, `tyre_road_friction`,
/// `rolling_resistance` ([`LateralOptions`]) and 3-D trucks `seat`.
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
    /// A 40 t five-axle tractor–semitrailer (two-axle tractor, tridem
    /// semitrailer) as a `truck-3d`.
    #[serde(rename = "five-axle-40t")]
    FiveAxle40t(Hs2044Params),
    /// A third-party (or vbi-exported) FMI 3.0 Co-Simulation FMU, hosted by vehicle-proc.
    Fmu(FmuParams),
}

/// `[vehicle] model = "fmu"`: an FMI 3.0 Co-Simulation FMU as the vehicle.
///
/// The FMU sees the **surface** under each contact point — road profile
/// plus deck, `elevation = r − w` (m, up positive) and its total time
/// derivative along the path (m/s) — and returns the contact force (N,
/// downward positive, gravity included). Inputs set before
/// `fmi3EnterInitializationMode` are the surface the vehicle starts in
/// equilibrium on; outputs are read with the inputs of the time they belong
/// to set.
///
/// Input timing ([`InputTiming`]): by the FMI standard, inputs set before
/// `fmi3DoStep(t, h)` are the values at the start of the step, `t` (the FMU
/// may extrapolate them with the rates); vbi-exported FMUs declare (vendor
/// annotation `org.vbi.co-simulation`) that they take the end of the step,
/// `t + h`, which is what makes them reproduce the built-in vehicles exactly.
/// `input_timing` overrides the declaration.
///
/// Naming convention (used when `contacts` is empty), contact `i = 0, 1, …`:
/// inputs `elevation_<i>`, `elevation_rate_<i>`; output `force_<i>`;
/// constant outputs `x_offset_<i>` (m from the front axle, negative rearward),
/// `y_<i>` (m from the vehicle centreline, positive left) and Int32
/// constants `axle_<i>`, `wheel_<i>`; optional outputs `body_displacement`,
/// `body_acceleration`, `body_pitch`, `body_roll` (see `monitors`).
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
    /// Body monitors: `body_displacement` (m, up), `body_acceleration`
    /// (m/s², up), `body_pitch` (rad, nose up), `body_roll` (rad, left side
    /// up) → the FMU output variable that carries each. Each is optional; a
    /// monitor neither mapped here nor found under its own name is absent
    /// (not written), never zero.
    #[serde(default, skip_serializing_if = "std::collections::BTreeMap::is_empty")]
    pub monitors: std::collections::BTreeMap<String, String>,
    /// When the inputs set before `fmi3DoStep(t, h)` belong (default: what
    /// the FMU declares, else the FMI standard's `start-of-step`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub input_timing: Option<InputTiming>,
    /// The FMU's `loggingOn` (default true): its log messages go to vbi's
    /// log (`RUST_LOG=info` shows all of them; errors always show).
    #[serde(default = "yes")]
    pub logging: bool,
}

fn yes() -> bool {
    true
}

/// The time the inputs set before `fmi3DoStep(t, h)` belong to.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum InputTiming {
    /// `t`: the FMI 3.0 convention; the step's inputs are the surface at its
    /// start, and their rates (the FMU may extrapolate with them).
    StartOfStep,
    /// `t + h`: the surface at the end of the step (implicit coupling; vbi's
    /// own FMUs declare it).
    EndOfStep,
}

/// The body monitors a vehicle may report (the names of
/// `interfaces::VehicleDescription::monitors`).
pub const BODY_MONITORS: [&str; 4] = [
    "body_displacement",
    "body_acceleration",
    "body_pitch",
    "body_roll",
];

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
            VehicleModel::FiveAxle40t(_) => Some(Truck3dParams::five_axle_40t()),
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
            VehicleModel::FiveAxle40t(_) => "five-axle-40t",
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
                            interfaces::validation::number(w[1]),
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
            | VehicleModel::TwoAxle20t(_)
            | VehicleModel::FiveAxle40t(_) => {}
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
                            interfaces::validation::number(*v),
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
                for k in p.monitors.keys() {
                    if !BODY_MONITORS.contains(&k.as_str()) {
                        c.fail(
                            &format!("monitors.{k}"),
                            String::new(),
                            format!(
                                "unknown monitor; expected one of {}",
                                BODY_MONITORS.join(", ")
                            ),
                        );
                    }
                }
            }
        }
        c.finish()
    }
}

impl Truck3dParams {
    /// A 40 t five-axle tractor–semitrailer: a two-axle tractor and a
    /// three-axle (tridem) semitrailer, the common heavy articulated truck on
    /// European roads (EU 96/53/EC: 40 t on five axles) and a usual
    /// configuration of Chinese GB 1589 heavy trucks. No single published
    /// parameter set exists; the values are assumed, each from a stated rule:
    ///
    /// * geometry: tractor wheelbase 3.70 m, fifth wheel 0.60 m ahead of the
    ///   drive axle, kingpin to tridem centre 7.70 m, tridem spacing 1.31 m,
    ///   half tracks 1.00 m (steer), 0.90 m (drive duals, centre of the pair),
    ///   1.02 m (trailer); steer to last axle 12.11 m;
    /// * masses: tractor sprung 6.1 t with its centre of mass 1.12 m behind
    ///   the steer axle (a cab-over tractor carries about 70 % of its unladen
    ///   weight on the steer axle), laden trailer sprung 30.0 t with its
    ///   centre 4.955 m behind the kingpin — the position that puts 210 kN
    ///   on the tridem; unsprung 350 kg per steer and trailer wheel, 550 kg
    ///   per drive wheel (dual tyres, drive axle); total 40.0 t. Static axle
    ///   loads on a flat road: 65.5 / 116.3 / 72.2 / 70.2 / 68.3 kN (6.7 /
    ///   11.9 / 3 × 7.2 t; the rigid trailer's pitch shares the tridem
    ///   unevenly — a load-equalising tridem would carry 70.2 kN per axle);
    /// * inertias: `m (L² + H²)/12`-type box estimates — tractor pitch 1.54e4
    ///   (L ≈ 5.5 m), roll 4.3e3 kg·m² (B = 2.5 m, H = 1.5 m); trailer pitch
    ///   3.7e5 (0.8 of a uniform 13.6 m box, the payload sits between kingpin
    ///   and tridem), roll 3.45e4 kg·m² (B = 2.55 m, H = 2.7 m);
    /// * suspensions per wheel: steer leaf 0.30 MN/m, 10 kN·s/m; drive air
    ///   0.60 MN/m, 15 kN·s/m; trailer air 0.45 MN/m, 10 kN·s/m;
    /// * tyres per wheel: steer 385/65 R22.5 single 0.90 MN/m, drive duals
    ///   2 × 0.85 = 1.70 MN/m, trailer single 1.00 MN/m; damping 1.5 kN·s/m
    ///   per tyre (3.0 for the duals).
    ///
    /// `vbi vehicle info` lists the modes (body bounce ≈ 1.3–2 Hz, wheel hop
    /// ≈ 10–13 Hz).
    ///
    /// Lateral (assumed, the rules of [`Truck3dParams::hs20_44`]): tractor
    /// centre of mass 1.05 m, laden semitrailer 2.0 m above the road (a 40 t
    /// artic carries 1.9–2.2 m), fifth wheel 1.25 m; yaw inertias from the
    /// same boxes, `m (L² + B²)/12` — tractor 1.74e4, semitrailer 3.83e5 kg·m²
    /// (0.8 of the uniform box, as its pitch); static wheel loads 32.8 / 58.1 /
    /// 36.1 / 35.1 / 34.1 kN give `C` = 1.64e5 / 3.66e5 / 2.27e5 / 2.21e5 /
    /// 2.15e5 N/rad (the trailer's singles at the dual-tyre coefficient:
    /// wide-base singles); the drive axle (2) is driven.
    #[must_use]
    pub fn five_axle_40t() -> Self {
        let axle = |body, x, half_track, m, ks, cs, kt, ct| AxleSpec {
            body,
            x,
            half_track,
            unsprung_mass: m,
            suspension_stiffness: ks,
            suspension_damping: cs,
            tyre_stiffness: kt,
            tyre_damping: ct,
            cornering_stiffness: None,
            steer: None,
            driven: None,
            roll_centre_height_m: None,
            wheel_centre_height_m: None,
        };
        Self {
            bodies: vec![
                BodySpec {
                    name: "tractor".into(),
                    mass: 6100.0,
                    pitch_inertia: 1.54e4,
                    roll_inertia: 4.3e3,
                    yaw_inertia: None,
                    cg_height_m: None,
                },
                BodySpec {
                    name: "semitrailer".into(),
                    mass: 30000.0,
                    pitch_inertia: 3.7e5,
                    roll_inertia: 3.45e4,
                    yaw_inertia: None,
                    cg_height_m: None,
                },
            ],
            axles: vec![
                axle(0, 1.12, 1.0, 350.0, 3.0e5, 1.0e4, 9.0e5, 1500.0),
                axle(0, -2.58, 0.9, 550.0, 6.0e5, 1.5e4, 1.7e6, 3000.0),
                axle(1, -1.435, 1.02, 350.0, 4.5e5, 1.0e4, 1.0e6, 1500.0),
                axle(1, -2.745, 1.02, 350.0, 4.5e5, 1.0e4, 1.0e6, 1500.0),
                axle(1, -4.055, 1.02, 350.0, 4.5e5, 1.0e4, 1.0e6, 1500.0),
            ],
            hinges: vec![HingeSpec {
                front_body: 0,
                front_x: -1.98,
                rear_body: 1,
                rear_x: 4.955,
                height_m: None,
            }],
        }
        .with_lateral(
            &[(1.05, 1.74e4), (2.0, 3.83e5)],
            &[
                (1.64e5, 0.6, false),
                (3.66e5, 0.75, true),
                (2.27e5, 0.75, false),
                (2.21e5, 0.75, false),
                (2.15e5, 0.75, false),
            ],
            1.25,
        )
    }
}

impl VehicleModel {
    /// The same vehicle with every mass-like parameter multiplied by `k`
    /// (`[vehicle] mass_scale`): masses, inertias, unsprung masses, and the
    /// axle loads of a moving force. Built-in 3-D trucks become their
    /// `truck-3d` description. An FMU's masses are its own parameters: `None`.
    #[must_use]
    pub fn with_mass_scale(&self, k: f64) -> Option<VehicleModel> {
        use VehicleModel as V;
        let mut v = self.clone();
        match &mut v {
            V::MovingForce(p) => p.axle_loads.iter_mut().for_each(|l| *l *= k),
            V::SprungMass(p) => p.mass *= k,
            V::QuarterCar(p) => {
                p.sprung_mass *= k;
                p.unsprung_mass *= k;
            }
            V::PlanarTruck(p) => {
                p.body_mass *= k;
                p.pitch_inertia *= k;
                p.unsprung_masses.iter_mut().for_each(|m| *m *= k);
            }
            V::HalfCar(p) => {
                p.body_mass *= k;
                p.pitch_inertia *= k;
                p.unsprung_masses.iter_mut().for_each(|m| *m *= k);
            }
            V::Fmu(_) => return None,
            other => {
                let mut t = other.truck_3d().expect("3-D model");
                for b in &mut t.bodies {
                    b.mass *= k;
                    b.pitch_inertia *= k;
                    b.roll_inertia *= k;
                    b.yaw_inertia = b.yaw_inertia.map(|j| j * k);
                }
                // Cornering stiffness follows the load (a constant cornering
                // coefficient C/F_z), so the handling balance is kept.
                for a in &mut t.axles {
                    a.unsprung_mass *= k;
                    a.cornering_stiffness = a.cornering_stiffness.map(|c| c * k);
                }
                v = V::Truck3d(t);
            }
        }
        Some(v)
    }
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

    #[test]
    fn presets_are_valid_truck_3d_descriptions() {
        for m in [
            VehicleModel::Hs2044(Hs2044Params {}),
            VehicleModel::ThreeAxle34t(Hs2044Params {}),
            VehicleModel::TwoAxle20t(Hs2044Params {}),
            VehicleModel::FiveAxle40t(Hs2044Params {}),
        ] {
            let t = m.truck_3d().unwrap();
            let e = VehicleModel::Truck3d(t).validate();
            assert!(e.is_empty(), "{}: {e:?}", m.name());
        }
    }
}
