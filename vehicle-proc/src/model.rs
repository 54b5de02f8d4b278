//! Linear multibody vehicle models assembled from parameters.
//!
//! Every built-in vehicle is a linear system `M z̈ + C z̋ + K z = Σ eᵢ Fᵢ` in
//! coordinates measured **upward from static equilibrium** (so gravity and the
//! static spring forces cancel), with one tyre spring–damper per wheel between
//! a DOF and the road surface. The contact force on the deck is
//! `Fᵢ = F_static,ᵢ + k_t (s − z_w) + c_t (ṡ − ż_w)` with `s = r(x) − w(x)` the
//! surface elevation (road profile minus downward deck deflection).

use crate::contact::ContactParams;
use crate::lateral::LateralModel;
use crate::params::{
    HingeSpec, MovingForceParams, PlanarTruckParams, QuarterCarParams, SeatSpec, SprungMassParams,
    Truck3dParams, VehicleModel,
};
use nalgebra::{DMatrix, DVector};

/// One contact point of a tyre (a whole tyre for single-point contact).
#[derive(Clone, Debug, PartialEq)]
pub struct Wheel {
    /// The tyre this point belongs to (index among the vehicle's tyres).
    pub tyre: usize,
    /// The DOF the tyre acts on; `None` for a moving force (no dynamics).
    pub dof: Option<usize>,
    /// Axle index, 0 = front.
    pub axle: usize,
    /// Offset from the front axle, m (≤ 0).
    pub offset_x_m: f64,
    /// Lateral offset, m.
    pub y_m: f64,
    /// Tyre stiffness, N/m.
    pub stiffness: f64,
    /// Tyre damping, N·s/m.
    pub damping: f64,
    /// Static load, N (filled in by [`LinearVehicle::new`]).
    pub static_load_n: f64,
}

/// A linear vehicle: matrices over its DOFs (tyres excluded) and its wheels.
#[derive(Clone, Debug)]
pub struct LinearVehicle {
    /// Model name.
    pub name: &'static str,
    /// DOF names with units.
    pub dof_names: Vec<String>,
    /// Mass matrix, kg (kg·m² on rotations).
    pub m: DMatrix<f64>,
    /// Damping (suspension only), N·s/m.
    pub c: DMatrix<f64>,
    /// Stiffness (suspension only), N/m.
    pub k: DMatrix<f64>,
    /// Rigid vertical translation influence vector (1 on vertical DOFs, 0 on rotations).
    pub r_vertical: DVector<f64>,
    /// Wheels, front to rear.
    pub wheels: Vec<Wheel>,
    /// Index of the first body's bounce DOF and, if any, its pitch DOF.
    pub body: Option<(usize, Option<usize>)>,
    /// Total mass, kg.
    pub total_mass_kg: f64,
    /// Lateral dynamics (3-D trucks with their lateral parameters).
    pub lateral: Option<LateralModel>,
    /// 3-D trucks: full vertical coordinates (z, θ, φ per body, then one per
    /// wheel) × the reduced DOFs.
    pub vertical_t: Option<DMatrix<f64>>,
    /// The driver's seat (the ride-comfort point), if the model has a body.
    pub seat: Option<Seat>,
}

/// The driver's seat on a body.
#[derive(Clone, Debug, PartialEq)]
pub struct Seat {
    /// Vertical acceleration of the seat per DOF acceleration: `a_z = row · z̈`.
    pub row_z: DVector<f64>,
    /// 3-D trucks with lateral dynamics: the body, its pitch and roll DOFs
    /// (reduced), the seat's position from the body's centre (x, height above
    /// the body's centre of mass).
    pub frame: Option<SeatFrame>,
}

/// Where a 3-D truck's seat is, for its horizontal accelerations.
#[derive(Clone, Debug, PartialEq)]
pub struct SeatFrame {
    /// Body index.
    pub body: usize,
    /// Reduced pitch and roll DOFs of the body.
    pub pitch_dof: usize,
    /// Reduced roll DOF.
    pub roll_dof: usize,
    /// Longitudinal position from the body's centre, m.
    pub x: f64,
    /// Height above the body's centre of mass, m.
    pub above_cg: f64,
}

impl LinearVehicle {
    /// The monitored quantities this model reports (see
    /// [`interfaces::VehicleDescription::monitors`]): bounce and acceleration
    /// of the first body if it has one, its pitch and roll if it has them.
    #[must_use]
    pub fn monitors(&self) -> Vec<String> {
        let mut m = Vec::new();
        if let Some((_, pitch)) = self.body {
            m.push("body_displacement".to_owned());
            m.push("body_acceleration".to_owned());
            if pitch.is_some() {
                m.push("body_pitch".to_owned());
            }
            if self.body_roll_dof().is_some() {
                m.push("body_roll".to_owned());
            }
        }
        m
    }

    /// The v5 monitors this model reports (see
    /// [`interfaces::VehicleDescription::motion_monitors`]): the first body's
    /// pitch and roll accelerations where it has them, the seat's vertical
    /// acceleration for every model with a body, and with lateral dynamics
    /// the lateral acceleration, yaw rate, tracking offset, steer angle and
    /// the seat's horizontal accelerations.
    #[must_use]
    pub fn motion_monitors(&self) -> Vec<String> {
        let mut m = Vec::new();
        if let Some((_, pitch)) = self.body {
            if self.lateral.is_some() {
                m.push("body_lateral_acceleration");
            }
            if pitch.is_some() {
                m.push("body_pitch_acceleration");
            }
            if self.body_roll_dof().is_some() {
                m.push("body_roll_acceleration");
            }
            if self.lateral.is_some() {
                m.extend([
                    "body_yaw_rate",
                    "lateral_offset",
                    "steer_angle",
                    "seat_acceleration_x",
                    "seat_acceleration_y",
                ]);
            }
            m.push("seat_acceleration_z");
        }
        m.into_iter().map(str::to_owned).collect()
    }

    /// The first body's roll DOF, if the model has one (3-D trucks).
    #[must_use]
    pub fn body_roll_dof(&self) -> Option<usize> {
        self.dof_names.iter().position(|n| n.ends_with("roll_rad"))
    }

    /// Assembles a built-in model; parameters must have passed validation.
    #[must_use]
    pub fn new(model: &VehicleModel, gravity: f64) -> Self {
        Self::with_contact(model, gravity, &ContactParams::default())
    }

    /// Assembles a built-in model with a contact model: each tyre becomes the
    /// points of its patch, each with `k/N`, `c/N` and `F_static/N`, so the
    /// tyre's total spring–damper and static load are unchanged.
    #[must_use]
    pub fn with_contact(model: &VehicleModel, gravity: f64, contact: &ContactParams) -> Self {
        Self::assemble(model, gravity, contact, &SeatSpec::default())
    }

    /// [`LinearVehicle::with_contact`] with the driver's seat `seat` (used by
    /// 3-D trucks; the other models' seat is their first body's centre).
    #[must_use]
    pub fn assemble(
        model: &VehicleModel,
        gravity: f64,
        contact: &ContactParams,
        seat: &SeatSpec,
    ) -> Self {
        let mut v = match model {
            VehicleModel::MovingForce(p) => moving_force(p, gravity),
            VehicleModel::SprungMass(p) => sprung_mass(p),
            VehicleModel::QuarterCar(p) => quarter_car(p),
            VehicleModel::PlanarTruck(p) => planar_truck(p),
            VehicleModel::HalfCar(p) => LinearVehicle {
                name: "half-car",
                ..planar_truck(&p.planar())
            },
            other => truck_3d(
                &other.truck_3d().expect("3-D models have a description"),
                other.name(),
                seat,
            ),
        };
        if v.seat.is_none() {
            if let Some((b, _)) = v.body {
                let mut row = DVector::zeros(v.dofs());
                row[b] = 1.0;
                v.seat = Some(Seat {
                    row_z: row,
                    frame: None,
                });
            }
        }
        for (i, w) in v.wheels.iter_mut().enumerate() {
            w.tyre = i;
        }
        v.compute_static_loads(gravity);
        let patch = contact.patch_points();
        if patch.len() > 1 {
            let n = patch.len() as f64;
            v.wheels = v
                .wheels
                .iter()
                .flat_map(|w| {
                    patch.iter().map(move |&(dx, dy)| Wheel {
                        offset_x_m: w.offset_x_m + dx,
                        y_m: w.y_m + dy,
                        stiffness: w.stiffness / n,
                        damping: w.damping / n,
                        static_load_n: w.static_load_n / n,
                        ..w.clone()
                    })
                })
                .collect();
        }
        v
    }

    /// Number of tyres.
    #[must_use]
    pub fn tyres(&self) -> usize {
        self.wheels.iter().map(|w| w.tyre + 1).max().unwrap_or(0)
    }

    /// Number of DOFs.
    #[must_use]
    pub fn dofs(&self) -> usize {
        self.m.nrows()
    }

    /// K and C with the tyres added (rigid road below the tyres).
    #[must_use]
    pub fn with_tyres(&self) -> (DMatrix<f64>, DMatrix<f64>) {
        let mut k = self.k.clone();
        let mut c = self.c.clone();
        for w in &self.wheels {
            if let Some(d) = w.dof {
                k[(d, d)] += w.stiffness;
                c[(d, d)] += w.damping;
            }
        }
        (k, c)
    }

    /// Static wheel loads from equilibrium on a rigid, flat road:
    /// `K_tot z = −g M r`, load = `−k_t z_w` (tyre compression).
    fn compute_static_loads(&mut self, gravity: f64) {
        if self.dofs() == 0 {
            return; // moving forces carry their loads already
        }
        let (k_tot, _) = self.with_tyres();
        let g = -(&self.m * &self.r_vertical) * gravity;
        let z = k_tot
            .lu()
            .solve(&g)
            .expect("vehicle stiffness with tyres is non-singular");
        for w in &mut self.wheels {
            let d = w.dof.expect("dynamic vehicle wheels act on a DOF");
            w.static_load_n = -w.stiffness * z[d];
        }
    }

    /// Static axle loads, N, front to rear.
    #[must_use]
    pub fn static_axle_loads(&self) -> Vec<f64> {
        let n = self.wheels.iter().map(|w| w.axle + 1).max().unwrap_or(0);
        let mut loads = vec![0.0; n];
        for w in &self.wheels {
            loads[w.axle] += w.static_load_n;
        }
        loads
    }

    /// Undamped modes on a rigid road: `(frequency Hz, description)`, ascending.
    /// A mode is described by the DOFs that carry its kinetic energy
    /// (`mᵢᵢ φᵢ²`): bounce, pitch, or wheel hop of an axle; DOFs with ≥ 25 % are named.
    #[must_use]
    pub fn modes(&self) -> Vec<(f64, String)> {
        let n = self.dofs();
        if n == 0 {
            return Vec::new();
        }
        let (k_tot, _) = self.with_tyres();
        let Some(chol) = self.m.clone().cholesky() else {
            return Vec::new();
        };
        let l = chol.l();
        let Some(x) = l.solve_lower_triangular(&k_tot) else {
            return Vec::new();
        };
        let Some(a) = l.solve_lower_triangular(&x.transpose()) else {
            return Vec::new();
        };
        let eig = ((&a + a.transpose()) * 0.5).symmetric_eigen();
        let lt = l.transpose();
        let mut out: Vec<(f64, String)> = (0..n)
            .map(|j| {
                let f = eig.eigenvalues[j].max(0.0).sqrt() / (2.0 * std::f64::consts::PI);
                let phi = lt
                    .solve_upper_triangular(&eig.eigenvectors.column(j).into_owned())
                    .unwrap_or_else(|| DVector::zeros(n));
                let energy: Vec<f64> = (0..n).map(|i| self.m[(i, i)] * phi[i] * phi[i]).collect();
                let total: f64 = energy.iter().sum::<f64>().max(f64::MIN_POSITIVE);
                let mut parts: Vec<(f64, String)> = energy
                    .iter()
                    .enumerate()
                    .filter(|(_, e)| **e / total >= 0.25)
                    .map(|(i, e)| (e / total, describe_dof(&self.dof_names[i])))
                    .collect();
                parts.sort_by(|a, b| b.0.total_cmp(&a.0));
                let mut words: Vec<String> = Vec::new();
                for (_, d) in parts {
                    if !words.contains(&d) {
                        words.push(d);
                    }
                }
                let text = words.join(" + ");
                (f, text)
            })
            .collect();
        out.sort_by(|a, b| a.0.total_cmp(&b.0));
        out
    }

    /// Undamped natural frequencies on a rigid road, Hz, ascending.
    #[must_use]
    pub fn frequencies_hz(&self) -> Vec<f64> {
        self.modes().into_iter().map(|(f, _)| f).collect()
    }
}

/// Mode-description words of a DOF name: `bounce`, `pitch`, `roll` (with the
/// body's name for multi-body trucks), or `wheel hop (axle k)`.
fn describe_dof(name: &str) -> String {
    if let Some(axle) = name.strip_prefix("axle").and_then(|r| r.split('_').next()) {
        return format!("wheel hop (axle {axle})");
    }
    if name.starts_with("unsprung") {
        return "wheel hop".into();
    }
    let kind = if name.contains("pitch") {
        "pitch"
    } else if name.contains("roll") {
        "roll"
    } else {
        "bounce"
    };
    match name.split('_').next() {
        Some(body) if !["body", "sprung", "mass"].contains(&body) => format!("{body} {kind}"),
        _ => kind.into(),
    }
}

fn moving_force(p: &MovingForceParams, gravity: f64) -> LinearVehicle {
    let mut offset = 0.0;
    let wheels = p
        .axle_loads
        .iter()
        .enumerate()
        .map(|(i, &load)| {
            if i > 0 {
                offset -= p.axle_spacings[i - 1];
            }
            Wheel {
                tyre: i,
                dof: None,
                axle: i,
                offset_x_m: offset,
                y_m: 0.0,
                stiffness: 0.0,
                damping: 0.0,
                static_load_n: load,
            }
        })
        .collect();
    LinearVehicle {
        name: "moving-force",
        dof_names: Vec::new(),
        m: DMatrix::zeros(0, 0),
        c: DMatrix::zeros(0, 0),
        k: DMatrix::zeros(0, 0),
        r_vertical: DVector::zeros(0),
        wheels,
        body: None,
        total_mass_kg: p.axle_loads.iter().sum::<f64>() / gravity,
        lateral: None,
        vertical_t: None,
        seat: None,
    }
}

fn sprung_mass(p: &SprungMassParams) -> LinearVehicle {
    LinearVehicle {
        name: "sprung-mass",
        dof_names: vec!["mass_bounce_m".into()],
        m: DMatrix::from_element(1, 1, p.mass),
        c: DMatrix::zeros(1, 1),
        k: DMatrix::zeros(1, 1),
        r_vertical: DVector::from_element(1, 1.0),
        wheels: vec![Wheel {
            tyre: 0,
            dof: Some(0),
            axle: 0,
            offset_x_m: 0.0,
            y_m: 0.0,
            stiffness: p.stiffness,
            damping: p.damping,
            static_load_n: 0.0,
        }],
        body: Some((0, None)),
        total_mass_kg: p.mass,
        lateral: None,
        vertical_t: None,
        seat: None,
    }
}

/// Adds a spring–damper between `Σ tᵢ zᵢ` and ground-free DOFs: `K += k t tᵀ`.
fn add_link(
    k: &mut DMatrix<f64>,
    c: &mut DMatrix<f64>,
    t: &[(usize, f64)],
    stiffness: f64,
    damping: f64,
) {
    for &(i, ti) in t {
        for &(j, tj) in t {
            k[(i, j)] += stiffness * ti * tj;
            c[(i, j)] += damping * ti * tj;
        }
    }
}

fn quarter_car(p: &QuarterCarParams) -> LinearVehicle {
    let mut k = DMatrix::zeros(2, 2);
    let mut c = DMatrix::zeros(2, 2);
    add_link(
        &mut k,
        &mut c,
        &[(0, 1.0), (1, -1.0)],
        p.suspension_stiffness,
        p.suspension_damping,
    );
    LinearVehicle {
        name: "quarter-car",
        dof_names: vec!["sprung_bounce_m".into(), "unsprung_bounce_m".into()],
        m: DMatrix::from_diagonal(&DVector::from_vec(vec![p.sprung_mass, p.unsprung_mass])),
        c,
        k,
        r_vertical: DVector::from_element(2, 1.0),
        wheels: vec![Wheel {
            tyre: 0,
            dof: Some(1),
            axle: 0,
            offset_x_m: 0.0,
            y_m: 0.0,
            stiffness: p.tyre_stiffness,
            damping: p.tyre_damping,
            static_load_n: 0.0,
        }],
        body: Some((0, None)),
        total_mass_kg: p.sprung_mass + p.unsprung_mass,
        lateral: None,
        vertical_t: None,
        seat: None,
    }
}

fn planar_truck(p: &PlanarTruckParams) -> LinearVehicle {
    let na = p.axle_positions.len();
    let n = 2 + na;
    let mut mdiag = vec![p.body_mass, p.pitch_inertia];
    mdiag.extend_from_slice(&p.unsprung_masses);
    let mut k = DMatrix::zeros(n, n);
    let mut c = DMatrix::zeros(n, n);
    let mut dof_names = vec!["body_bounce_m".to_string(), "body_pitch_rad".to_string()];
    let mut r = vec![1.0, 0.0];
    let front = p.axle_positions[0];
    let mut wheels = Vec::with_capacity(na);
    for i in 0..na {
        let a = p.axle_positions[i];
        // Suspension stretch: z_axle − (z_body + a θ).
        add_link(
            &mut k,
            &mut c,
            &[(2 + i, 1.0), (0, -1.0), (1, -a)],
            p.suspension_stiffnesses[i],
            p.suspension_dampings[i],
        );
        dof_names.push(format!("axle{}_bounce_m", i + 1));
        r.push(1.0);
        wheels.push(Wheel {
            tyre: i,
            dof: Some(2 + i),
            axle: i,
            offset_x_m: a - front,
            y_m: 0.0,
            stiffness: p.tyre_stiffnesses[i],
            damping: p.tyre_dampings[i],
            static_load_n: 0.0,
        });
    }
    LinearVehicle {
        name: "planar-truck",
        dof_names,
        m: DMatrix::from_diagonal(&DVector::from_vec(mdiag)),
        c,
        k,
        r_vertical: DVector::from_vec(r),
        wheels,
        body: Some((0, Some(1))),
        total_mass_kg: p.body_mass + p.unsprung_masses.iter().sum::<f64>(),
        lateral: None,
        vertical_t: None,
        seat: None,
    }
}

/// Assembles a `truck-3d` from its description.
///
/// Full coordinates: per body (z, θ pitch nose-up, φ roll left-side-up), then
/// one vertical DOF per wheel (left, right per axle). A point (x, y) of body b
/// moves `z + x θ + y φ`. A hinge ties the rear body's bounce,
/// `z_r = z_f + x_f θ_f − x_r θ_r`, so the reduced coordinates are `q_full = T q`
/// and `M = Tᵀ M_full T` (likewise K, C); gravity follows as `−g M r`.
fn truck_3d(p: &Truck3dParams, name: &'static str, seat: &SeatSpec) -> LinearVehicle {
    let nb = p.bodies.len();
    let nw = 2 * p.axles.len();
    let nfull = 3 * nb + nw;
    let tied: Vec<Option<&HingeSpec>> = (0..nb)
        .map(|b| p.hinges.iter().find(|h| h.rear_body == b))
        .collect();
    // Reduced DOF numbering and names.
    let mut names = Vec::new();
    let mut red_of_full = vec![usize::MAX; nfull];
    for (b, body) in p.bodies.iter().enumerate() {
        for (k, what) in ["bounce_m", "pitch_rad", "roll_rad"].iter().enumerate() {
            if k == 0 && tied[b].is_some() {
                continue;
            }
            red_of_full[3 * b + k] = names.len();
            names.push(format!("{}_{what}", body.name));
        }
    }
    for a in 0..p.axles.len() {
        for side in ["left", "right"] {
            red_of_full
                [3 * nb + names.len() - names.len() + 2 * a + usize::from(side == "right")] =
                names.len();
            names.push(format!("axle{}_{side}_bounce_m", a + 1));
        }
    }
    let n = names.len();
    // T: full × reduced.
    let mut t = DMatrix::<f64>::zeros(nfull, n);
    for f in 0..nfull {
        if red_of_full[f] != usize::MAX {
            t[(f, red_of_full[f])] = 1.0;
        }
    }
    for (b, h) in tied.iter().enumerate() {
        if let Some(h) = h {
            // Rows of z_f, θ_f, θ_r are final (bodies in front order).
            let row = t.row(3 * h.front_body).into_owned()
                + t.row(3 * h.front_body + 1).into_owned() * h.front_x
                - t.row(3 * b + 1).into_owned() * h.rear_x;
            t.set_row(3 * b, &row);
        }
    }
    let mut m_full = DMatrix::zeros(nfull, nfull);
    let mut k_full = DMatrix::zeros(nfull, nfull);
    let mut c_full = DMatrix::zeros(nfull, nfull);
    for (b, body) in p.bodies.iter().enumerate() {
        m_full[(3 * b, 3 * b)] = body.mass;
        m_full[(3 * b + 1, 3 * b + 1)] = body.pitch_inertia;
        m_full[(3 * b + 2, 3 * b + 2)] = body.roll_inertia;
    }
    let pos = p.body_positions();
    let front_x = pos[p.axles[0].body] + p.axles[0].x;
    let mut wheels = Vec::with_capacity(nw);
    for (a, ax) in p.axles.iter().enumerate() {
        for (side, y) in [(0usize, ax.half_track), (1, -ax.half_track)] {
            let wf = 3 * nb + 2 * a + side;
            m_full[(wf, wf)] = ax.unsprung_mass;
            let b = ax.body;
            add_link(
                &mut k_full,
                &mut c_full,
                &[
                    (wf, 1.0),
                    (3 * b, -1.0),
                    (3 * b + 1, -ax.x),
                    (3 * b + 2, -y),
                ],
                ax.suspension_stiffness,
                ax.suspension_damping,
            );
            wheels.push(Wheel {
                tyre: 0,
                dof: Some(red_of_full[wf]),
                axle: a,
                offset_x_m: pos[b] + ax.x - front_x,
                y_m: y,
                stiffness: ax.tyre_stiffness,
                damping: ax.tyre_damping,
                static_load_n: 0.0,
            });
        }
    }
    let m = t.transpose() * &m_full * &t;
    let k = t.transpose() * &k_full * &t;
    let c = t.transpose() * &c_full * &t;
    // Rigid vertical translation: bounces and wheels 1, rotations 0.
    let r = DVector::from_iterator(
        n,
        names
            .iter()
            .map(|nm| if nm.ends_with("bounce_m") { 1.0 } else { 0.0 }),
    );
    let total = p.bodies.iter().map(|b| b.mass).sum::<f64>()
        + p.axles.iter().map(|a| 2.0 * a.unsprung_mass).sum::<f64>();
    let lateral = LateralModel::new(p);
    // The seat: default 0.3 m behind the first axle on body 0.
    let sb = seat.body.min(nb - 1);
    let sx = seat.x_m.unwrap_or(if sb == p.axles[0].body {
        p.axles[0].x - 0.3
    } else {
        0.0
    });
    let row_z = (t.row(3 * sb) + t.row(3 * sb + 1) * sx + t.row(3 * sb + 2) * seat.y_m).transpose();
    let frame = lateral.as_ref().map(|l| SeatFrame {
        body: sb,
        pitch_dof: red_of_full[3 * sb + 1],
        roll_dof: red_of_full[3 * sb + 2],
        x: sx,
        above_cg: seat.height_m - l.bodies[sb].cg_height,
    });
    LinearVehicle {
        name,
        dof_names: names,
        m,
        c,
        k,
        r_vertical: r,
        wheels,
        body: Some((0, Some(1))),
        total_mass_kg: total,
        lateral,
        vertical_t: Some(t),
        seat: Some(Seat { row_z, frame }),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use interfaces::GRAVITY_MPS2 as G;

    fn qc() -> QuarterCarParams {
        QuarterCarParams {
            sprung_mass: 4000.0,
            unsprung_mass: 400.0,
            suspension_stiffness: 2.0e5,
            suspension_damping: 0.0,
            tyre_stiffness: 1.6e6,
            tyre_damping: 0.0,
        }
    }

    #[test]
    fn quarter_car_frequencies_match_two_dof_closed_form() {
        let p = qc();
        let v = LinearVehicle::new(&VehicleModel::QuarterCar(p.clone()), G);
        // det(K − ω² M) = 0 for [[ks, −ks], [−ks, ks + kt]], diag(ms, mu).
        let (ms, mu, ks, kt) = (
            p.sprung_mass,
            p.unsprung_mass,
            p.suspension_stiffness,
            p.tyre_stiffness,
        );
        let b = ks / ms + (ks + kt) / mu;
        let cc = ks * kt / (ms * mu);
        let disc = (b * b - 4.0 * cc).sqrt();
        let w1 = ((b - disc) / 2.0).sqrt();
        let w2 = ((b + disc) / 2.0).sqrt();
        let f = v.frequencies_hz();
        let tp = 2.0 * std::f64::consts::PI;
        assert!((f[0] - w1 / tp).abs() / (w1 / tp) < 1e-12, "{f:?}");
        assert!((f[1] - w2 / tp).abs() / (w2 / tp) < 1e-12, "{f:?}");
    }

    #[test]
    fn hs20_44_static_axle_loads_and_spacings() {
        let v = LinearVehicle::new(&VehicleModel::Hs2044(Default::default()), G);
        assert_eq!(v.dofs(), 11);
        let loads = v.static_axle_loads();
        println!(
            "HS20-44 static axle loads {:?} kN",
            loads.iter().map(|l| l / 1e3).collect::<Vec<_>>()
        );
        for (l, want) in loads.iter().zip([35.6e3, 142.3e3, 142.3e3]) {
            assert!((l - want).abs() / want < 0.005, "{l} vs {want}");
        }
        let offsets: Vec<f64> = v.wheels.iter().step_by(2).map(|w| w.offset_x_m).collect();
        assert!(
            (offsets[1] - -4.267).abs() < 1e-9 && (offsets[2] - -8.534).abs() < 1e-9,
            "{offsets:?}"
        );
        assert!(
            (loads.iter().sum::<f64>() - v.total_mass_kg * G).abs() < 1e-6 * v.total_mass_kg * G
        );
        for (f, d) in v.modes() {
            println!("  {f:8.3} Hz  {d}");
        }
    }

    #[test]
    fn modes_are_described() {
        let v = LinearVehicle::new(&VehicleModel::QuarterCar(qc()), G);
        let m = v.modes();
        assert_eq!(m.len(), 2);
        assert_eq!(m[0].1, "bounce");
        assert_eq!(m[1].1, "wheel hop");
        let f = v.frequencies_hz();
        assert!((m[0].0 - f[0]).abs() < 1e-9 && (m[1].0 - f[1]).abs() < 1e-9);
    }

    #[test]
    fn static_loads_balance_weight_and_follow_lever_rule() {
        let p = PlanarTruckParams {
            body_mass: 20000.0,
            pitch_inertia: 1.0e5,
            axle_positions: vec![3.0, -2.0],
            unsprung_masses: vec![600.0, 1000.0],
            suspension_stiffnesses: vec![5e5, 1e6],
            suspension_dampings: vec![1e4, 2e4],
            tyre_stiffnesses: vec![1.5e6, 3e6],
            tyre_dampings: vec![0.0, 0.0],
        };
        let v = LinearVehicle::new(&VehicleModel::PlanarTruck(p), G);
        let loads = v.static_axle_loads();
        // Two axles: statically determinate lever rule for the body, plus unsprung weights.
        let front = 20000.0 * G * 2.0 / 5.0 + 600.0 * G;
        let rear = 20000.0 * G * 3.0 / 5.0 + 1000.0 * G;
        assert!((loads[0] - front).abs() < 1e-6 * front, "{loads:?}");
        assert!((loads[1] - rear).abs() < 1e-6 * rear, "{loads:?}");
        assert!((loads.iter().sum::<f64>() - v.total_mass_kg * G).abs() < 1e-6);
        assert_eq!(v.wheels[1].offset_x_m, -5.0);
    }
}
