//! Lateral dynamics of the 3-D trucks: sway and yaw of every body along a
//! (possibly curved) lane, Fiala tyres, a preview driver, the constant-speed
//! drive, and the load transfer into the vertical model.
//!
//! **Coordinates (path frame).** Every body `b` has a lateral offset `e_b`
//! of its centre of mass from the lane centreline (m, + left) and a heading
//! `ψ_b` relative to the lane's tangent at its station (rad, + left). A
//! hinge (fifth wheel) ties the rear body's offset, `e_r = e_f + x_f ψ_f −
//! x_r ψ_r − κ (x_f² − x_r²)/2`, so the reduced coordinates are `q` with
//! `q_full = T q + κ o` (the constant `o` is the curvature's bow between the
//! two body stations). The unsprung masses move laterally with their body
//! (the suspensions are rigid sideways). Small heading errors, constant
//! forward speed `v` along the lane, constant curvature `κ`.
//!
//! **Kinematics.** A point `x` ahead of a body's centre has the lateral
//! velocity, in the body's frame, `ė − v ψ + x (κ v + ψ̇)` and the inertial
//! lateral acceleration `ë + x ψ̈ + κ v²`: following the curve needs the
//! centripetal `κ v²`, which only the tyres can supply — a vehicle that does
//! not steer runs off the curve. The equations of motion are
//! `M q̈ = Tᵀ [Σᵢ Fᵢ gᵢ + (g sin θ − κ v²) l]` with `gᵢ` the tyre's
//! generalised direction (1 on `e_b`, `xᵢ` on `ψ_b`), `l` the mass vector
//! (mass and first moment of each body with its unsprung masses) and `θ`
//! the road's cross-slope (positive falling to the left).
//!
//! **Tyres (Fiala).** Slip angle `αᵢ = (ė_b − v ψ_b + xᵢ (κ v + ψ̇_b) −
//! u̇ᵢ)/v − rᵢ δ` (`u̇ᵢ`: the deck's lateral velocity under the tyre, `rᵢ` the
//! axle's steer ratio, `δ` the driver's steer angle); with `z = tan α`,
//! `F = −C z + C² z|z|/(3 μ F_z) − C³ z³/(27 μ² F_z²)` up to full sliding
//! `|z| = 3 μ F_z / C`, then `F = −μ F_z sign z`: the linear cornering
//! stiffness `C` at small slip and saturation at `μ F_z` (F_z the tyre's
//! current normal load). The brush model gives the same curve for a
//! parabolic pressure distribution; Fiala is the usual closed form of it.
//!
//! **Load transfer (one way).** Each lateral force does virtual work on the
//! roll coordinates through its lever: a tyre force (at the road) on the
//! body's roll through `h_b − h_rc` (the roll centre, where the suspension
//! passes it to the body, below the body's centre of mass) and on the axle's
//! roll `(z_L − z_R)/(2 t/2)` through `h_rc` (the geometric transfer); the
//! inertia and gravity of the unsprung masses likewise through `h_b − h_rc`
//! and `h_rc − h_u`; a hinge force through `h_b − h_h` on both bodies. The
//! bodies roll about their centres of mass, as in the vertical model, so
//! their own inertia has no roll lever. In a steady turn the wheel loads then
//! carry exactly the overturning moment `Σ m_p a_y h_p = m a_y h`. The
//! reverse coupling — roll moving the contact points and the centres of mass
//! sideways — is not modelled: on a straight lane the lateral state stays
//! exactly zero and the vertical results are those of the vertical model.

use nalgebra::{DMatrix, DVector};

use crate::params::{
    Truck3dParams, DEFAULT_HINGE_HEIGHT_M, DEFAULT_ROLL_CENTRE_HEIGHT_M,
    DEFAULT_WHEEL_CENTRE_HEIGHT_M,
};

/// A body of the lateral model.
#[derive(Clone, Debug, PartialEq)]
pub struct LatBody {
    /// Name (DOF names).
    pub name: String,
    /// Sprung mass, kg.
    pub mass: f64,
    /// Yaw inertia about its centre of mass, kg·m².
    pub yaw_inertia: f64,
    /// Centre-of-mass height above the road, m.
    pub cg_height: f64,
}

/// An axle of the lateral model (its two unsprung masses).
#[derive(Clone, Debug, PartialEq)]
pub struct LatAxle {
    /// Body it hangs from.
    pub body: usize,
    /// Position from the body's centre, m (+ forward).
    pub x: f64,
    /// Unsprung mass of both wheels, kg.
    pub mass: f64,
    /// Height of the unsprung masses, m.
    pub wheel_height: f64,
    /// Roll-centre height, m.
    pub roll_centre: f64,
    /// Half track, m.
    pub half_track: f64,
    /// Full vertical indices of the left and right wheel DOFs.
    pub wheels_v: [usize; 2],
}

/// A tyre of the lateral model.
#[derive(Clone, Debug, PartialEq)]
pub struct LatTyre {
    /// Body.
    pub body: usize,
    /// Axle.
    pub axle: usize,
    /// Position from the body's centre, m (+ forward).
    pub x: f64,
    /// Lateral position, m (+ left).
    pub y: f64,
    /// Cornering stiffness, N/rad.
    pub cornering: f64,
    /// Steer ratio.
    pub steer: f64,
    /// Driven.
    pub driven: bool,
}

/// A hinge of the lateral model.
#[derive(Clone, Debug, PartialEq)]
pub struct LatHinge {
    /// Leading body.
    pub front: usize,
    /// Trailing body.
    pub rear: usize,
    /// Position on the leading body, m.
    pub front_x: f64,
    /// Position on the trailing body, m.
    pub rear_x: f64,
    /// Height above the road, m.
    pub height: f64,
}

/// The lateral model of a 3-D truck.
#[derive(Clone, Debug)]
pub struct LateralModel {
    /// Reduced DOF names.
    pub dof_names: Vec<String>,
    /// Bodies.
    pub bodies: Vec<LatBody>,
    /// Axles.
    pub axles: Vec<LatAxle>,
    /// Tyres, in the vehicle's tyre order (axle by axle, left then right).
    pub tyres: Vec<LatTyre>,
    /// Hinges.
    pub hinges: Vec<LatHinge>,
    /// Full (`e_b`, `ψ_b` per body) × reduced.
    pub t: DMatrix<f64>,
    /// Full offsets per unit curvature: `q_full = T q + κ o`.
    pub offset: DVector<f64>,
    /// Full mass matrix.
    pub m_full: DMatrix<f64>,
    /// Reduced mass matrix `Tᵀ M_full T`.
    pub m: DMatrix<f64>,
    /// Full mass vector `l` (mass, first moment of each body with its
    /// unsprung masses): the generalised force of a uniform lateral
    /// acceleration field.
    pub load: DVector<f64>,
    /// The front axle's position in body 0's frame, m (preview origin).
    pub front_x: f64,
    /// Body 0's wheelbase (front axle to the mean of its other axles), m.
    pub wheelbase: f64,
    /// Number of full vertical coordinates (3 per body, 1 per wheel).
    pub vertical_full: usize,
}

/// The run's kinematics as the lateral model sees them.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Kinematics {
    /// Forward speed, m/s.
    pub speed: f64,
    /// Lane curvature, 1/m (+ left).
    pub curvature: f64,
    /// Centripetal acceleration the lane asks for, m/s² (`κ v²`).
    pub centripetal: f64,
    /// In-plane gravity of the cross-slope, m/s² (`g sin θ`, + to the left).
    pub slope_gravity: f64,
}

impl Kinematics {
    /// The kinematics of a run at `speed` on a lane of curvature `κ` and
    /// cross-slope angle `θ`.
    #[must_use]
    pub fn of_run(speed: f64, curvature: f64, slope_rad: f64, gravity: f64) -> Self {
        Self {
            speed,
            curvature,
            centripetal: curvature * speed * speed,
            slope_gravity: gravity * slope_rad.sin(),
        }
    }

    /// Net in-plane acceleration field on every mass, m/s² (+ left).
    #[must_use]
    pub fn field(&self) -> f64 {
        self.slope_gravity - self.centripetal
    }
}

/// Reduced lateral coordinates, rates and accelerations `(q, q̇, q̈)`.
pub type LateralState = (DVector<f64>, DVector<f64>, DVector<f64>);

/// The steer law: `δ = c0 + c_e e_0 + c_ψ ψ_0` (full coordinates of body 0).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct SteerLaw {
    /// Constant part, rad.
    pub c0: f64,
    /// Per metre of body 0's offset, rad/m.
    pub ce: f64,
    /// Per radian of body 0's heading.
    pub cpsi: f64,
}

impl SteerLaw {
    /// The steer angle at full coordinates `qf`.
    #[must_use]
    pub fn at(&self, qf: &DVector<f64>) -> f64 {
        self.c0 + self.ce * qf[0] + self.cpsi * qf[1]
    }
}

/// Fiala's lateral tyre force `F(α)` and its slope `dF/dα`.
#[must_use]
pub fn fiala(alpha: f64, fz: f64, c: f64, mu: f64) -> (f64, f64) {
    if fz <= 0.0 {
        return (0.0, 0.0);
    }
    let z = alpha.tan();
    let dz = 1.0 + z * z;
    let cap = mu * fz;
    if c * z.abs() >= 3.0 * cap {
        return (-cap * z.signum(), 0.0);
    }
    let a = c * c / (3.0 * cap);
    let b = c * c * c / (27.0 * cap * cap);
    let f = -c * z + a * z * z.abs() - b * z * z * z;
    let df = -c + 2.0 * a * z.abs() - 3.0 * b * z * z;
    (f, df * dz)
}

/// Whether a tyre at slip `alpha` slides fully.
#[must_use]
pub fn sliding(alpha: f64, fz: f64, c: f64, mu: f64) -> bool {
    fz <= 0.0 || c * alpha.tan().abs() >= 3.0 * mu * fz
}

/// What the tyres do at one state.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct TyreState {
    /// Slip angle per tyre, rad.
    pub alpha: Vec<f64>,
    /// Lateral force on the vehicle per tyre, N (+ left, in the deck plane).
    pub force: Vec<f64>,
    /// `dF/dα` per tyre.
    pub slope: Vec<f64>,
    /// Steer angle, rad.
    pub steer: f64,
}

/// Why a steady turn does not exist.
#[derive(Clone, Debug, PartialEq)]
pub enum SteadyFailure {
    /// A tyre slides fully (index of the tyre).
    Slides(usize),
    /// A wheel's normal load would be negative (index of the tyre).
    LiftsOff(usize),
    /// Newton did not converge (the turn is beyond what the tyres hold).
    NoSolution,
}

/// A steady turn.
#[derive(Clone, Debug, PartialEq)]
pub struct SteadyTurn {
    /// Reduced coordinates.
    pub q: DVector<f64>,
    /// Steer angle, rad.
    pub steer: f64,
    /// Tyres.
    pub tyres: TyreState,
    /// Normal load per tyre, N.
    pub normal: Vec<f64>,
    /// Vertical generalised forces (reduced) of the load transfer.
    pub vertical_forces: DVector<f64>,
}

impl LateralModel {
    /// Assembles the lateral model of a `truck-3d` that has its lateral
    /// parameters; `None` otherwise. `vertical_full` is the number of full
    /// vertical coordinates of the truck's vertical model.
    #[must_use]
    pub fn new(p: &Truck3dParams) -> Option<Self> {
        if !p.has_lateral() {
            return None;
        }
        let nb = p.bodies.len();
        let pos = p.body_positions();
        let bodies: Vec<LatBody> = p
            .bodies
            .iter()
            .map(|b| LatBody {
                name: b.name.clone(),
                mass: b.mass,
                yaw_inertia: b.yaw_inertia.unwrap_or(b.pitch_inertia),
                cg_height: b.cg_height_m.expect("has_lateral"),
            })
            .collect();
        let mut axles = Vec::new();
        let mut tyres = Vec::new();
        let first_on = |b: usize| p.axles.iter().position(|a| a.body == b);
        for (a, ax) in p.axles.iter().enumerate() {
            axles.push(LatAxle {
                body: ax.body,
                x: ax.x,
                mass: 2.0 * ax.unsprung_mass,
                wheel_height: ax
                    .wheel_centre_height_m
                    .unwrap_or(DEFAULT_WHEEL_CENTRE_HEIGHT_M),
                roll_centre: ax
                    .roll_centre_height_m
                    .unwrap_or(DEFAULT_ROLL_CENTRE_HEIGHT_M),
                half_track: ax.half_track,
                wheels_v: [3 * nb + 2 * a, 3 * nb + 2 * a + 1],
            });
            let steer = ax.steer.unwrap_or(if a == 0 { 1.0 } else { 0.0 });
            let driven = ax
                .driven
                .unwrap_or(ax.body == 0 && first_on(0).is_some_and(|f| a > f));
            for y in [ax.half_track, -ax.half_track] {
                tyres.push(LatTyre {
                    body: ax.body,
                    axle: a,
                    x: ax.x,
                    y,
                    cornering: ax.cornering_stiffness.expect("has_lateral"),
                    steer,
                    driven,
                });
            }
        }
        let hinges: Vec<LatHinge> = p
            .hinges
            .iter()
            .map(|h| LatHinge {
                front: h.front_body,
                rear: h.rear_body,
                front_x: h.front_x,
                rear_x: h.rear_x,
                height: h.height_m.unwrap_or(DEFAULT_HINGE_HEIGHT_M),
            })
            .collect();
        // Reduced coordinates: e_b of untied bodies, ψ_b of every body.
        let tied: Vec<Option<&LatHinge>> = (0..nb)
            .map(|b| hinges.iter().find(|h| h.rear == b))
            .collect();
        let mut names = Vec::new();
        let mut red = vec![usize::MAX; 2 * nb];
        for (b, body) in bodies.iter().enumerate() {
            if tied[b].is_none() {
                red[2 * b] = names.len();
                names.push(format!("{}_lateral_m", body.name));
            }
            red[2 * b + 1] = names.len();
            names.push(format!("{}_yaw_rad", body.name));
        }
        let nq = names.len();
        let mut t = DMatrix::<f64>::zeros(2 * nb, nq);
        let mut offset = DVector::<f64>::zeros(2 * nb);
        for f in 0..2 * nb {
            if red[f] != usize::MAX {
                t[(f, red[f])] = 1.0;
            }
        }
        for (b, h) in tied.iter().enumerate() {
            if let Some(h) = h {
                // Bodies come front first, so the leading body's rows are final.
                let row = t.row(2 * h.front).into_owned() + t.row(2 * h.front + 1) * h.front_x
                    - t.row(2 * b + 1) * h.rear_x;
                t.set_row(2 * b, &row);
                offset[2 * b] =
                    offset[2 * h.front] - (h.front_x * h.front_x - h.rear_x * h.rear_x) / 2.0;
            }
        }
        let mut m_full = DMatrix::zeros(2 * nb, 2 * nb);
        let mut load = DVector::zeros(2 * nb);
        for (b, body) in bodies.iter().enumerate() {
            m_full[(2 * b, 2 * b)] += body.mass;
            m_full[(2 * b + 1, 2 * b + 1)] += body.yaw_inertia;
            load[2 * b] += body.mass;
        }
        for ax in &axles {
            let (e, y) = (2 * ax.body, 2 * ax.body + 1);
            m_full[(e, e)] += ax.mass;
            m_full[(e, y)] += ax.mass * ax.x;
            m_full[(y, e)] += ax.mass * ax.x;
            m_full[(y, y)] += ax.mass * ax.x * ax.x;
            load[e] += ax.mass;
            load[y] += ax.mass * ax.x;
        }
        let m = t.transpose() * &m_full * &t;
        let front_x = p.axles[0].x + pos[p.axles[0].body];
        let rear: Vec<f64> = p
            .axles
            .iter()
            .skip(1)
            .filter(|a| a.body == 0)
            .map(|a| a.x)
            .collect();
        let wheelbase = if rear.is_empty() {
            // A single-axle front body: the wheelbase to the next axle.
            p.axles
                .get(1)
                .map_or(1.0, |a| front_x - (pos[a.body] + a.x))
        } else {
            front_x - rear.iter().sum::<f64>() / rear.len() as f64
        };
        Some(Self {
            dof_names: names,
            bodies,
            axles,
            tyres,
            hinges,
            t,
            offset,
            m_full,
            m,
            load,
            front_x,
            wheelbase: wheelbase.max(0.1),
            vertical_full: 3 * nb + 2 * p.axles.len(),
        })
    }

    /// Number of reduced DOFs.
    #[must_use]
    pub fn dofs(&self) -> usize {
        self.m.nrows()
    }

    /// Full coordinates of reduced `q` on a lane of curvature `κ`.
    #[must_use]
    pub fn full(&self, q: &DVector<f64>, curvature: f64) -> DVector<f64> {
        &self.t * q + &self.offset * curvature
    }

    /// Total mass with the unsprung masses, kg.
    #[must_use]
    pub fn total_mass(&self) -> f64 {
        self.bodies.iter().map(|b| b.mass).sum::<f64>()
            + self.axles.iter().map(|a| a.mass).sum::<f64>()
    }

    /// Height of the whole vehicle's centre of mass, m.
    #[must_use]
    pub fn cg_height(&self) -> f64 {
        (self
            .bodies
            .iter()
            .map(|b| b.mass * b.cg_height)
            .sum::<f64>()
            + self
                .axles
                .iter()
                .map(|a| a.mass * a.wheel_height)
                .sum::<f64>())
            / self.total_mass()
    }

    /// Lateral offset of tyre `i`'s contact from the lane centreline, m
    /// (full coordinates `qf`; the tyre's own `y` not included): the
    /// off-tracking of the axles behind the first in a turn.
    #[must_use]
    pub fn tyre_offset(&self, i: usize, qf: &DVector<f64>, curvature: f64) -> f64 {
        let t = &self.tyres[i];
        qf[2 * t.body] + t.x * qf[2 * t.body + 1] - curvature * t.x * t.x / 2.0
    }

    /// Lateral velocity of tyre `i`'s contact across the deck, m/s.
    #[must_use]
    pub fn tyre_lateral_speed(&self, i: usize, qdf: &DVector<f64>) -> f64 {
        let t = &self.tyres[i];
        qdf[2 * t.body] + t.x * qdf[2 * t.body + 1]
    }

    /// The preview driver's law for `kin`, or a fixed zero steer (`none`).
    ///
    /// `gain` multiplies the pure-pursuit gain `2 L_w / L_p²`; with
    /// `feedforward`, the law is centred on the linear steady turn.
    #[must_use]
    pub fn steer_law(&self, kin: &Kinematics, driver: &crate::params::DriverParams) -> SteerLaw {
        use crate::params::DriverModel;
        if driver.model == DriverModel::None {
            return SteerLaw::default();
        }
        let lp = (kin.speed * driver.preview_time_s).max(driver.min_preview_m);
        let xp = self.front_x + lp;
        let k = driver.gain * 2.0 * self.wheelbase / (lp * lp);
        // e_p = e_0 + x_p ψ_0 − κ x_p²/2 (the lane bends away from the tangent).
        let bow = kin.curvature * xp * xp / 2.0;
        let (delta_ss, ep_ss) = if driver.feedforward {
            match self.linear_steady(kin) {
                Some((q, d)) => {
                    let qf = self.full(&q, kin.curvature);
                    (d, qf[0] + xp * qf[1] - bow)
                }
                None => (0.0, 0.0),
            }
        } else {
            (0.0, 0.0)
        };
        SteerLaw {
            c0: delta_ss + k * (bow + ep_ss),
            ce: -k,
            cpsi: -k * xp,
        }
    }

    /// Tyre slips, forces and their slopes at full state (`qf`, `qdf`),
    /// normal loads `fz`, the deck's lateral velocity under each tyre
    /// `deck_rate`, and steer `steer`. `steady`: the slip of a steady turn
    /// (no rates; independent of the speed).
    #[allow(clippy::too_many_arguments)]
    #[must_use]
    pub fn tyre_state(
        &self,
        kin: &Kinematics,
        qf: &DVector<f64>,
        qdf: &DVector<f64>,
        steer: f64,
        fz: &[f64],
        deck_rate: &[f64],
        mu: f64,
        steady: bool,
        linear: bool,
    ) -> TyreState {
        let n = self.tyres.len();
        let mut s = TyreState {
            alpha: Vec::with_capacity(n),
            force: Vec::with_capacity(n),
            slope: Vec::with_capacity(n),
            steer,
        };
        for (i, t) in self.tyres.iter().enumerate() {
            let (e, y) = (2 * t.body, 2 * t.body + 1);
            let kinematic = if steady {
                -qf[y] + t.x * kin.curvature
            } else {
                (qdf[e] - kin.speed * qf[y] + t.x * (kin.curvature * kin.speed + qdf[y])
                    - deck_rate[i])
                    / kin.speed
            };
            let alpha = kinematic - t.steer * steer;
            let (f, df) = if linear {
                (-t.cornering * alpha, -t.cornering)
            } else {
                fiala(alpha, fz[i], t.cornering, mu)
            };
            s.alpha.push(alpha);
            s.force.push(f);
            s.slope.push(df);
        }
        s
    }

    /// The (nonlinear) tyre forces and slopes of `s` for new normal loads
    /// `fz`, at its slip angles: what [`Self::tyre_state`] computes when only
    /// the loads differ (the slip does not depend on them).
    pub fn reload_tyres(&self, s: &mut TyreState, fz: &[f64], mu: f64) {
        for (i, t) in self.tyres.iter().enumerate() {
            let (f, df) = fiala(s.alpha[i], fz[i], t.cornering, mu);
            s.force[i] = f;
            s.slope[i] = df;
        }
    }

    /// Full generalised forces of the tyres and the acceleration field.
    #[must_use]
    pub fn generalised_forces(&self, kin: &Kinematics, tyres: &TyreState) -> DVector<f64> {
        let mut q = &self.load * kin.field();
        for (t, &f) in self.tyres.iter().zip(&tyres.force) {
            q[2 * t.body] += f;
            q[2 * t.body + 1] += t.x * f;
        }
        q
    }

    /// `∂Q_full/∂qf` and `∂Q_full/∂q̇f` of the tyre forces (the steer law
    /// included), full × full.
    fn force_jacobians(
        &self,
        kin: &Kinematics,
        tyres: &TyreState,
        law: &SteerLaw,
        steady: bool,
    ) -> (DMatrix<f64>, DMatrix<f64>) {
        let nf = 2 * self.bodies.len();
        let mut dq = DMatrix::zeros(nf, nf);
        let mut dqd = DMatrix::zeros(nf, nf);
        for (t, &df) in self.tyres.iter().zip(&tyres.slope) {
            if df == 0.0 {
                continue;
            }
            let (e, y) = (2 * t.body, 2 * t.body + 1);
            // ∂α/∂qf and ∂α/∂q̇f.
            let a = [(y, -1.0), (0, -t.steer * law.ce), (1, -t.steer * law.cpsi)];
            let b = if steady {
                Vec::new()
            } else {
                vec![(e, 1.0 / kin.speed), (y, t.x / kin.speed)]
            };
            for (row, w) in [(e, 1.0), (y, t.x)] {
                for &(col, da) in &a {
                    dq[(row, col)] += w * df * da;
                }
                for &(col, db) in &b {
                    dqd[(row, col)] += w * df * db;
                }
            }
        }
        (dq, dqd)
    }

    /// One Newmark step of the lateral DOFs: Newton on
    /// `M q̈ − Tᵀ Q(q, q̇) = 0` with `q̈ = a0 q − h_m`, `q̇ = a1 q − h_c`.
    /// Returns `(q, q̇, q̈)` at the end of the step.
    #[allow(clippy::too_many_arguments)]
    pub fn step(
        &self,
        kin: &Kinematics,
        law: &SteerLaw,
        nm: &interfaces::newmark::Newmark,
        state: (&DVector<f64>, &DVector<f64>, &DVector<f64>),
        fz: &[f64],
        deck_rate: &[f64],
        mu: f64,
    ) -> Result<LateralState, String> {
        let n = self.dofs();
        let (q0, qd0, qdd0) = state;
        let mut hm = DVector::zeros(n);
        let mut hc = DVector::zeros(n);
        for i in 0..n {
            (hm[i], hc[i]) = nm.history(q0[i], qd0[i], qdd0[i]);
        }
        let mut q = q0.clone();
        let scale = 1.0 + q0.amax();
        for it in 0..50 {
            let qd = &q * nm.a1 - &hc;
            let qdd = &q * nm.a0 - &hm;
            let qf = self.full(&q, kin.curvature);
            let qdf = &self.t * &qd;
            let steer = law.at(&qf);
            let ty = self.tyre_state(kin, &qf, &qdf, steer, fz, deck_rate, mu, false, false);
            let qg = self.generalised_forces(kin, &ty);
            let r = &self.m * &qdd - self.t.tr_mul(&qg);
            let (dq, dqd) = self.force_jacobians(kin, &ty, law, false);
            let jac = &self.m * nm.a0 - self.t.tr_mul(&((dq + dqd * nm.a1) * &self.t));
            let dx = jac
                .lu()
                .solve(&r)
                .ok_or_else(|| "lateral step: singular Jacobian".to_owned())?;
            q -= &dx;
            let small = dx.amax();
            if small <= 1e-12 * scale || r.amax() == 0.0 || (it >= 49 && small <= 1e-9 * scale) {
                let qd = &q * nm.a1 - &hc;
                let qdd = &q * nm.a0 - &hm;
                return Ok((q, qd, qdd));
            }
        }
        Err("lateral step: Newton did not converge in 50 iterations".into())
    }

    /// A steady turn with the tyres at normal loads `fz`: either the driver's
    /// `law` sets the steer, or (`None`) the steer is free and body 0 stays
    /// on the lane centreline at `e_0 = target`. `linear`: linear tyres.
    #[allow(clippy::too_many_arguments)]
    pub fn steady(
        &self,
        kin: &Kinematics,
        law: Option<&SteerLaw>,
        target: f64,
        fz: &[f64],
        mu: f64,
        linear: bool,
        guess: (&DVector<f64>, f64),
    ) -> Result<(DVector<f64>, TyreState), SteadyFailure> {
        let n = self.dofs();
        let free = law.is_none();
        let nu = n + usize::from(free);
        let mut q = guess.0.clone();
        let mut steer = guess.1;
        let zero_rate = vec![0.0; self.tyres.len()];
        let zero_f = DVector::zeros(2 * self.bodies.len());
        let fixed = SteerLaw::default();
        for it in 0..100 {
            let qf = self.full(&q, kin.curvature);
            if let Some(l) = law {
                steer = l.at(&qf);
            }
            let ty = self.tyre_state(kin, &qf, &zero_f, steer, fz, &zero_rate, mu, true, linear);
            let qg = self.generalised_forces(kin, &ty);
            let mut r = DVector::zeros(nu);
            r.rows_mut(0, n).copy_from(&-self.t.tr_mul(&qg));
            let (dq, _) = self.force_jacobians(kin, &ty, law.unwrap_or(&fixed), true);
            let mut jac = DMatrix::zeros(nu, nu);
            jac.view_mut((0, 0), (n, n))
                .copy_from(&-self.t.tr_mul(&(&dq * &self.t)));
            if free {
                r[n] = qf[0] - target;
                // ∂Q/∂δ = Σ F′ (−r) g.
                for (t, &df) in self.tyres.iter().zip(&ty.slope) {
                    let mut g = DVector::zeros(2 * self.bodies.len());
                    g[2 * t.body] = 1.0;
                    g[2 * t.body + 1] = t.x;
                    let col = -self.t.tr_mul(&g) * (df * -t.steer);
                    for i in 0..n {
                        jac[(i, n)] += col[i];
                    }
                }
                for j in 0..n {
                    jac[(n, j)] = self.t[(0, j)];
                }
            }
            let Some(dx) = jac.lu().solve(&r) else {
                return Err(SteadyFailure::NoSolution);
            };
            if !dx.iter().all(|v| v.is_finite()) {
                return Err(SteadyFailure::NoSolution);
            }
            for i in 0..n {
                q[i] -= dx[i];
            }
            if free {
                steer -= dx[n];
            }
            let small = dx.amax();
            let scale = 1.0 + q.amax() + steer.abs();
            if small <= 1e-13 * scale || (it >= 60 && small <= 1e-10 * scale) {
                let qf = self.full(&q, kin.curvature);
                if let Some(l) = law {
                    steer = l.at(&qf);
                }
                let ty =
                    self.tyre_state(kin, &qf, &zero_f, steer, fz, &zero_rate, mu, true, linear);
                if !linear {
                    for (i, t) in self.tyres.iter().enumerate() {
                        if sliding(ty.alpha[i], fz[i], t.cornering, mu) && fz[i] > 0.0 {
                            return Err(SteadyFailure::Slides(i));
                        }
                    }
                }
                return Ok((q, ty));
            }
        }
        Err(SteadyFailure::NoSolution)
    }

    /// The linear (small-slip) steady turn on the lane centreline: `(q, δ)`.
    #[must_use]
    pub fn linear_steady(&self, kin: &Kinematics) -> Option<(DVector<f64>, f64)> {
        let n = self.dofs();
        let fz = vec![1.0; self.tyres.len()];
        self.steady(kin, None, 0.0, &fz, 1.0, true, (&DVector::zeros(n), 0.0))
            .ok()
            .map(|(q, ty)| (q, ty.steer))
    }

    /// Full vertical generalised forces of the load transfer: tyre forces
    /// `fy` (on the vehicle, + left), the full lateral accelerations `qddf`
    /// and the acceleration field of `kin`.
    #[must_use]
    pub fn vertical_forces(
        &self,
        kin: &Kinematics,
        fy: &[f64],
        qddf: &DVector<f64>,
    ) -> DVector<f64> {
        let nb = self.bodies.len();
        let field = kin.field();
        let mut qv = DVector::zeros(self.vertical_full);
        let roll = |b: usize| 3 * b + 2;
        // Lateral force of each unit on the road side of its hinge: r_b.
        let mut unit = vec![0.0; nb];
        for (b, body) in self.bodies.iter().enumerate() {
            unit[b] += body.mass * (field - qddf[2 * b]);
        }
        for (t, &f) in self.tyres.iter().zip(fy) {
            let ax = &self.axles[t.axle];
            unit[t.body] += f;
            qv[roll(t.body)] += f * (self.bodies[t.body].cg_height - ax.roll_centre);
            let w = f * ax.roll_centre / (2.0 * ax.half_track);
            qv[ax.wheels_v[0]] += w;
            qv[ax.wheels_v[1]] -= w;
        }
        for ax in &self.axles {
            let b = ax.body;
            let f = ax.mass * (field - (qddf[2 * b] + ax.x * qddf[2 * b + 1]));
            unit[b] += f;
            qv[roll(b)] += f * (self.bodies[b].cg_height - ax.roll_centre);
            let w = f * (ax.roll_centre - ax.wheel_height) / (2.0 * ax.half_track);
            qv[ax.wheels_v[0]] += w;
            qv[ax.wheels_v[1]] -= w;
        }
        // Hinge forces from the rear: H on the trailing body balances its unit
        // and the hinges behind it.
        let mut into = vec![0.0; nb];
        for b in (1..nb).rev() {
            let behind: f64 = self
                .hinges
                .iter()
                .filter(|h| h.front == b)
                .map(|h| into[h.rear])
                .sum();
            into[b] = -(unit[b] - behind);
        }
        for h in &self.hinges {
            let f = into[h.rear];
            qv[roll(h.rear)] += f * (self.bodies[h.rear].cg_height - h.height);
            qv[roll(h.front)] -= f * (self.bodies[h.front].cg_height - h.height);
        }
        qv
    }

    /// Longitudinal tyre forces on the vehicle, N (+ forward): rolling
    /// resistance `−f_r F_z` on every tyre and the drive that keeps the speed
    /// constant, `Σ Fₓ = Σ F_y (ψ_b + rᵢ δ)` (the tangential balance along the
    /// lane), shared by the driven tyres in proportion to their loads.
    #[must_use]
    pub fn longitudinal_forces(
        &self,
        tyres: &TyreState,
        fz: &[f64],
        qf: &DVector<f64>,
        rolling_resistance: f64,
    ) -> Vec<f64> {
        let mut fx = Vec::new();
        self.longitudinal_forces_into(tyres, fz, qf, rolling_resistance, &mut fx);
        fx
    }

    /// [`Self::longitudinal_forces`] into `fx` (overwritten).
    pub fn longitudinal_forces_into(
        &self,
        tyres: &TyreState,
        fz: &[f64],
        qf: &DVector<f64>,
        rolling_resistance: f64,
        fx: &mut Vec<f64>,
    ) {
        fx.clear();
        fx.extend(fz.iter().map(|&n| -rolling_resistance * n.max(0.0)));
        let mut need = fz
            .iter()
            .map(|&n| rolling_resistance * n.max(0.0))
            .sum::<f64>();
        for (t, &f) in self.tyres.iter().zip(&tyres.force) {
            need += f * (qf[2 * t.body + 1] + t.steer * tyres.steer);
        }
        let driven: f64 = self
            .tyres
            .iter()
            .zip(fz)
            .filter(|(t, _)| t.driven)
            .map(|(_, &n)| n.max(0.0))
            .sum();
        if driven > 0.0 {
            for (i, t) in self.tyres.iter().enumerate() {
                if t.driven {
                    fx[i] += need * fz[i].max(0.0) / driven;
                }
            }
        }
    }

    /// Eigenvalues `(re, im)` of the linearised closed loop (linear tyres,
    /// the steer law `law`) at the speed of `kin`.
    #[must_use]
    pub fn closed_loop_eigenvalues(&self, kin: &Kinematics, law: &SteerLaw) -> Vec<(f64, f64)> {
        let n = self.dofs();
        let nf = 2 * self.bodies.len();
        let ones = vec![1.0; self.tyres.len()];
        let zero = DVector::zeros(nf);
        let ty = self.tyre_state(
            kin,
            &zero,
            &zero,
            0.0,
            &ones,
            &vec![0.0; self.tyres.len()],
            1.0,
            false,
            true,
        );
        let (dq, dqd) = self.force_jacobians(kin, &ty, law, false);
        let k = -self.t.tr_mul(&(dq * &self.t));
        let c = -self.t.tr_mul(&(dqd * &self.t));
        let Some(chol) = self.m.clone().cholesky() else {
            return Vec::new();
        };
        let mut a = DMatrix::zeros(2 * n, 2 * n);
        for i in 0..n {
            a[(i, n + i)] = 1.0;
        }
        a.view_mut((n, 0), (n, n)).copy_from(&-chol.solve(&k));
        a.view_mut((n, n), (n, n)).copy_from(&-chol.solve(&c));
        a.complex_eigenvalues()
            .iter()
            .map(|z| (z.re, z.im))
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fiala_is_linear_at_small_slip_smooth_at_sliding_and_saturates() {
        let (c, fz, mu) = (2.0e5, 3.0e4, 0.8);
        let (f, df) = fiala(1e-6, fz, c, mu);
        assert!((f / (-c * 1e-6) - 1.0).abs() < 1e-4 && (df / -c - 1.0).abs() < 1e-4);
        let sl = (3.0 * mu * fz / c).atan();
        let (f1, d1) = fiala(sl * (1.0 - 1e-9), fz, c, mu);
        assert!(
            (f1 + mu * fz).abs() < 1e-6 * fz && d1.abs() < 1e-3 * c,
            "{f1} {d1}"
        );
        assert_eq!(fiala(2.0 * sl, fz, c, mu).0, -mu * fz);
        assert_eq!(fiala(-2.0 * sl, fz, c, mu).0, mu * fz);
        assert_eq!(fiala(0.1, 0.0, c, mu), (0.0, 0.0));
        // The slope is the derivative.
        for a in [0.01, 0.03, -0.05] {
            let h = 1e-7;
            let num = (fiala(a + h, fz, c, mu).0 - fiala(a - h, fz, c, mu).0) / (2.0 * h);
            assert!((num - fiala(a, fz, c, mu).1).abs() < 1e-5 * c, "{a}");
        }
    }
}
