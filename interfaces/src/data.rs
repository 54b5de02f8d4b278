//! Interface data exchanged every coupling iteration.
//!
//! All types are `#[repr(C)]`, `Copy`, fixed-capacity and heap-free, so a
//! transport can place them in shared memory and the peer can read them in
//! place (no serialisation on the per-step path). Only the first `count`
//! entries of each array are meaningful; entries beyond it are unspecified, and
//! [`InterfaceData::copy_valid_from`] copies just the meaningful part (a few
//! hundred bytes for a few wheels instead of the full capacity; short prefixes
//! as a fixed block of 8 entries, so up to 8 entries of each array may be
//! carried over).
//!
//! * vehicle → bridge: [`ContactLoads`] — where each tyre touches the deck and
//!   the force it exerts on the deck there, as a vector in the frame of the
//!   lane (protocol v5): vertical (N, downward positive, gravity included),
//!   lateral (N, horizontal, perpendicular to the lane, positive to the left)
//!   and longitudinal (N, horizontal, along the lane, positive in the
//!   direction of travel);
//! * bridge → vehicle: [`DeckResponse`] — deck deflection (m, downward
//!   positive) at each of those points and its *total* time derivative along
//!   the path, `∂w/∂t + vₓ ∂w/∂x + v_y ∂w/∂y` (the road term `vₓ r′` is added
//!   by the vehicle, which owns the road profile); since v5 also the deck's
//!   lateral displacement (m, positive left) and its total rate, and the
//!   deck cross-section's rotation (rad, right-hand about the direction of
//!   travel: left side up positive) at each point — a bridge that does not
//!   model them leaves them 0 and says so in its description
//!   ([`crate::ContactInterface`]); plus the bridge's monitored responses.

/// Capacity of contact points per message (every tyre patch point of every wheel).
pub const MAX_CONTACTS: usize = 256;
const _: () = assert!(
    MAX_CONTACTS >= 256,
    "the contract promises at least 256 contact points"
);
/// Capacity of monitored bridge response points (and of support-line reactions).
pub const MAX_MONITORS: usize = 16;
/// Capacity of named output points ([`crate::config::OutputPoint`]).
pub const MAX_POINTS: usize = 32;

/// Interface data with a fixed capacity and a valid prefix.
pub trait InterfaceData: Copy {
    /// Copies the header and the valid entries of `src` into `self`.
    fn copy_valid_from(&mut self, src: &Self);
    /// Whether the header and the valid entries of `self` and `other` hold
    /// the same bits (what [`InterfaceData::copy_valid_from`] would carry
    /// over; a NaN equals the same NaN, `0.0` differs from `-0.0`).
    fn valid_eq(&self, other: &Self) -> bool;
}

/// Bitwise equality of two `f64` slices.
fn same_bits(a: &[f64], b: &[f64]) -> bool {
    a.len() == b.len() && a.iter().zip(b).all(|(x, y)| x.to_bits() == y.to_bits())
}

/// Copies `src[..n]` into `dst[..n]` (`n` a valid count, at most either
/// length). Up to [`COPY_BLOCK`] entries it copies a whole block of that many
/// instead: a fixed-size copy is a few inline vector moves, where a `memcpy`
/// call for a few bytes costs its dispatch, and an interface copy is a dozen
/// such arrays — over shm each coupling iteration makes several, which made
/// `memcpy` the orchestrator's largest entry. The entries past `n` it carries
/// over are unspecified anyway (see the module docs); both arrays are plain
/// old data, initialised in full (defaults, or shared memory).
#[inline(always)]
fn copy_prefix<T: Copy>(dst: &mut [T], src: &[T], n: usize) {
    if n <= COPY_BLOCK && dst.len() >= COPY_BLOCK && src.len() >= COPY_BLOCK {
        dst[..COPY_BLOCK].copy_from_slice(&src[..COPY_BLOCK]);
    } else {
        dst[..n].copy_from_slice(&src[..n]);
    }
}

/// Entries [`copy_prefix`] copies as one block (a few wheels, a few monitors).
const COPY_BLOCK: usize = 8;

impl ContactPoint {
    fn same_bits(&self, o: &Self) -> bool {
        same_bits(
            &[
                self.x_m,
                self.y_m,
                self.vx_mps,
                self.vy_mps,
                self.cell_m[0],
                self.cell_m[1],
            ],
            &[o.x_m, o.y_m, o.vx_mps, o.vy_mps, o.cell_m[0], o.cell_m[1]],
        ) && self.wheel_id == o.wheel_id
            && self.reserved == o.reserved
    }
}

// `same_bits` / `fields` list every field: a new field must be added there.
const _: () = assert!(std::mem::size_of::<ContactPoint>() == 6 * 8 + 2 * 4);
const _: () = assert!(std::mem::size_of::<VehicleMonitor>() == 14 * 8);

impl VehicleMonitor {
    fn fields(&self) -> [f64; 14] {
        let [sx, sy, sz] = self.seat_acceleration_mps2;
        [
            self.front_axle_x_m,
            self.body_displacement_m,
            self.body_acceleration_mps2,
            self.body_pitch_rad,
            self.body_roll_rad,
            self.body_lateral_acceleration_mps2,
            self.body_pitch_acceleration_radps2,
            self.body_roll_acceleration_radps2,
            self.body_yaw_rate_radps,
            self.lateral_offset_m,
            self.steer_angle_rad,
            sx,
            sy,
            sz,
        ]
    }
}

/// One point where a tyre touches the deck.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ContactPoint {
    /// Longitudinal position from the left bridge end, m (negative on the approach).
    pub x_m: f64,
    /// Lateral offset from the deck reference line, m (positive to the left).
    pub y_m: f64,
    /// Longitudinal speed of the point, m/s (used for the convective term of
    /// the total derivative).
    pub vx_mps: f64,
    /// Lateral speed of the point across the deck, m/s, positive to the left
    /// (the vehicle's sway and yaw; 0 for a vehicle without lateral motion):
    /// the convective term `v_y ∂w/∂y` of the total derivative.
    pub vy_mps: f64,
    /// The patch area this point stands for, m (along the lane, across it;
    /// since v6): a point of a multi-point tyre patch carries the pressure
    /// of a cell of the patch grid. `[0, 0]` = a point load. A deck model may
    /// spread the point's force uniformly over the cell and answer the
    /// cell's mean motion (the shell decks' `wheel_load = "patch-pressure"`).
    pub cell_m: [f64; 2],
    /// Which wheel this point belongs to (index into the vehicle's wheel list).
    pub wheel_id: u32,
    /// Padding; always zero.
    pub reserved: u32,
}

/// Vehicle-side monitored quantities sent along with the loads (for output
/// only). Which of them a vehicle reports is in its description
/// ([`crate::VehicleDescription::monitors`], by the field names without the
/// unit suffix); the others are meaningless.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct VehicleMonitor {
    /// Position of the front axle, m from the left bridge end.
    pub front_axle_x_m: f64,
    /// Vertical displacement of the first body from static equilibrium, m (up positive).
    pub body_displacement_m: f64,
    /// Vertical acceleration of the first body, m/s² (up positive).
    pub body_acceleration_mps2: f64,
    /// Pitch of the first body, rad (nose up positive); 0 if it has no pitch DOF.
    pub body_pitch_rad: f64,
    /// Roll of the first body, rad (right-hand about the direction of travel:
    /// left side up positive); 0 if it has no roll DOF.
    pub body_roll_rad: f64,
    /// Lateral acceleration of the first body's centre of mass, m/s²
    /// (inertial, horizontal, positive to the left: `v²/R` in a steady left
    /// turn). Since v5; the v5 monitors a vehicle reports are listed in
    /// [`crate::VehicleDescription::motion_monitors`].
    pub body_lateral_acceleration_mps2: f64,
    /// Pitch acceleration of the first body, rad/s² (nose up positive).
    pub body_pitch_acceleration_radps2: f64,
    /// Roll acceleration of the first body, rad/s² (left side up positive).
    pub body_roll_acceleration_radps2: f64,
    /// Yaw rate of the first body, rad/s (counter-clockwise seen from above,
    /// i.e. turning left, positive: `v/R` in a steady left turn).
    pub body_yaw_rate_radps: f64,
    /// Lateral offset of the first body's centre of mass from the lane
    /// centreline, m (positive left): the driver's tracking error.
    pub lateral_offset_m: f64,
    /// Steer angle of the steered road wheels, rad (positive to the left).
    pub steer_angle_rad: f64,
    /// Specific force at the driver's seat (what a seat-pad accelerometer
    /// measures), m/s², along the body's axes: `[x` forward, `y` left,
    /// `z` up`]` — the input of the ISO 2631-1 ride-comfort evaluation.
    pub seat_acceleration_mps2: [f64; 3],
}

/// Vehicle → bridge: contact points and the force vector the tyre exerts on
/// the deck at each (in the lane's frame: vertical, lateral, longitudinal).
///
/// Every array starts on a 64-byte cache line (protocol v13), so the valid
/// prefix of a few entries lies in as few lines as it can: over shm each
/// line is written by one process and read by another, and a prefix that
/// straddled two lines cost two transfers between cores instead of one.
#[repr(C, align(64))]
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ContactLoads {
    /// Simulation time these loads belong to, ticks.
    pub tick: u64,
    /// Number of valid entries in `points` and the force arrays.
    pub count: u32,
    /// Padding; always zero.
    pub reserved: u32,
    /// Padding to the next cache line (its value is not meaningful).
    pub align_points: [u64; 6],
    /// Contact points.
    pub points: [ContactPoint; MAX_CONTACTS],
    /// Vertical contact force at each point, N, downward positive, gravity included.
    pub force_down_n: [f64; MAX_CONTACTS],
    /// Lateral force on the deck at each point, N: horizontal, perpendicular
    /// to the lane, positive to the left (in a left turn the tyres push the
    /// deck to the right: negative). 0 for a vehicle without lateral
    /// dynamics ([`crate::VehicleDescription::contact_interface`]).
    pub force_lateral_n: [f64; MAX_CONTACTS],
    /// Longitudinal force on the deck at each point, N: horizontal, along
    /// the lane, positive in the direction of travel (a driven tyre pushes
    /// the deck backwards: negative; rolling resistance drags it forwards).
    pub force_longitudinal_n: [f64; MAX_CONTACTS],
    /// Slip angle of the tyre each point belongs to, rad (the angle of the
    /// tyre's velocity relative to the deck from its heading, positive when
    /// the tyre moves to the left of where it points). For observers.
    pub slip_angle_rad: [f64; MAX_CONTACTS],
    /// Vehicle-side outputs for observers.
    pub monitor: VehicleMonitor,
}

impl Default for ContactLoads {
    fn default() -> Self {
        Self {
            tick: 0,
            count: 0,
            reserved: 0,
            align_points: [0; 6],
            points: [ContactPoint::default(); MAX_CONTACTS],
            force_down_n: [0.0; MAX_CONTACTS],
            force_lateral_n: [0.0; MAX_CONTACTS],
            force_longitudinal_n: [0.0; MAX_CONTACTS],
            slip_angle_rad: [0.0; MAX_CONTACTS],
            monitor: VehicleMonitor::default(),
        }
    }
}

impl InterfaceData for ContactLoads {
    fn copy_valid_from(&mut self, src: &Self) {
        let n = (src.count as usize).min(MAX_CONTACTS);
        self.tick = src.tick;
        self.count = src.count;
        self.reserved = 0;
        copy_prefix(&mut self.points, &src.points, n);
        copy_prefix(&mut self.force_down_n, &src.force_down_n, n);
        copy_prefix(&mut self.force_lateral_n, &src.force_lateral_n, n);
        copy_prefix(&mut self.force_longitudinal_n, &src.force_longitudinal_n, n);
        copy_prefix(&mut self.slip_angle_rad, &src.slip_angle_rad, n);
        self.monitor = src.monitor;
    }

    fn valid_eq(&self, o: &Self) -> bool {
        let n = (self.count as usize).min(MAX_CONTACTS);
        self.tick == o.tick
            && self.count == o.count
            && self.points[..n]
                .iter()
                .zip(&o.points[..n])
                .all(|(a, b)| a.same_bits(b))
            && same_bits(&self.force_down_n[..n], &o.force_down_n[..n])
            && same_bits(&self.force_lateral_n[..n], &o.force_lateral_n[..n])
            && same_bits(
                &self.force_longitudinal_n[..n],
                &o.force_longitudinal_n[..n],
            )
            && same_bits(&self.slip_angle_rad[..n], &o.slip_angle_rad[..n])
            && same_bits(&self.monitor.fields(), &o.monitor.fields())
    }
}

impl ContactLoads {
    /// The valid contact points.
    #[must_use]
    pub fn points(&self) -> &[ContactPoint] {
        &self.points[..self.count as usize]
    }

    /// The valid forces, N (downward positive).
    #[must_use]
    pub fn forces(&self) -> &[f64] {
        &self.force_down_n[..self.count as usize]
    }

    /// Sum of all contact forces, N.
    #[must_use]
    pub fn total_force_n(&self) -> f64 {
        self.forces().iter().sum()
    }

    /// The valid lateral forces on the deck, N (positive left).
    #[must_use]
    pub fn lateral_forces(&self) -> &[f64] {
        &self.force_lateral_n[..self.count as usize]
    }

    /// The valid longitudinal forces on the deck, N (positive forward).
    #[must_use]
    pub fn longitudinal_forces(&self) -> &[f64] {
        &self.force_longitudinal_n[..self.count as usize]
    }
}

/// Bridge → vehicle: deck motion at the contact points, and monitored responses.
///
/// Every array starts on a 64-byte cache line (protocol v13), as in
/// [`ContactLoads`].
#[repr(C, align(64))]
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DeckResponse {
    /// Simulation time this response belongs to, ticks.
    pub tick: u64,
    /// Number of valid contact entries (equals the `count` of the loads it answers).
    pub count: u32,
    /// Number of valid monitor entries.
    pub monitor_count: u32,
    /// Padding to the next cache line (its value is not meaningful).
    pub align_contacts: [u64; 6],
    /// Deck deflection at each contact point, m, downward positive (0 off the bridge).
    pub deflection_m: [f64; MAX_CONTACTS],
    /// Total time derivative of the deflection along the contact path,
    /// `∂w/∂t + vₓ ∂w/∂x`, m/s, downward positive.
    pub deflection_rate_mps: [f64; MAX_CONTACTS],
    /// Deflection at each monitor point, m, downward positive.
    pub monitor_deflection_m: [f64; MAX_MONITORS],
    /// Bending moment at each monitor point, N·m, sagging positive.
    pub monitor_moment_nm: [f64; MAX_MONITORS],
    /// Torque at each monitor point, N·m (right-hand about the direction of
    /// travel; 0 for the planar beam).
    pub monitor_torque_nm: [f64; MAX_MONITORS],
    /// Number of valid entries in `reaction_n`.
    pub reaction_count: u32,
    /// Number of valid entries in `point_value`.
    pub point_count: u32,
    /// Padding to the next cache line (its value is not meaningful).
    pub align_reactions: [u64; 7],
    /// Vertical reaction of each support line (sum over its bearings), N,
    /// upward positive: the elastic bearing forces `K_rf u`.
    pub reaction_n: [f64; MAX_MONITORS],
    /// The value of each named output point, in the configuration's order
    /// (units and signs in the bridge's description).
    pub point_value: [f64; MAX_POINTS],
    /// Lateral displacement of the deck surface at each contact point, m,
    /// positive to the left (perpendicular to the lane, horizontal). Since
    /// v5; 0 from a bridge that does not answer it
    /// ([`crate::ContactInterface::lateral_motion`]).
    pub lateral_deflection_m: [f64; MAX_CONTACTS],
    /// Total time derivative of `lateral_deflection_m` along the contact
    /// path, m/s, positive to the left.
    pub lateral_deflection_rate_mps: [f64; MAX_CONTACTS],
    /// Rotation of the deck cross-section at each contact point, rad,
    /// right-hand about the direction of travel (left side up positive);
    /// 0 from a bridge that does not answer it
    /// ([`crate::ContactInterface::rotation`]).
    pub rotation_rad: [f64; MAX_CONTACTS],
}

impl Default for DeckResponse {
    fn default() -> Self {
        Self {
            tick: 0,
            count: 0,
            monitor_count: 0,
            align_contacts: [0; 6],
            deflection_m: [0.0; MAX_CONTACTS],
            deflection_rate_mps: [0.0; MAX_CONTACTS],
            monitor_deflection_m: [0.0; MAX_MONITORS],
            monitor_moment_nm: [0.0; MAX_MONITORS],
            monitor_torque_nm: [0.0; MAX_MONITORS],
            reaction_count: 0,
            point_count: 0,
            align_reactions: [0; 7],
            reaction_n: [0.0; MAX_MONITORS],
            point_value: [0.0; MAX_POINTS],
            lateral_deflection_m: [0.0; MAX_CONTACTS],
            lateral_deflection_rate_mps: [0.0; MAX_CONTACTS],
            rotation_rad: [0.0; MAX_CONTACTS],
        }
    }
}

impl InterfaceData for DeckResponse {
    fn copy_valid_from(&mut self, src: &Self) {
        let n = (src.count as usize).min(MAX_CONTACTS);
        let m = (src.monitor_count as usize).min(MAX_MONITORS);
        self.tick = src.tick;
        self.count = src.count;
        self.monitor_count = src.monitor_count;
        copy_prefix(&mut self.deflection_m, &src.deflection_m, n);
        copy_prefix(&mut self.deflection_rate_mps, &src.deflection_rate_mps, n);
        copy_prefix(&mut self.monitor_deflection_m, &src.monitor_deflection_m, m);
        copy_prefix(&mut self.monitor_moment_nm, &src.monitor_moment_nm, m);
        copy_prefix(&mut self.monitor_torque_nm, &src.monitor_torque_nm, m);
        let r = (src.reaction_count as usize).min(MAX_MONITORS);
        self.reaction_count = src.reaction_count;
        copy_prefix(&mut self.reaction_n, &src.reaction_n, r);
        let p = (src.point_count as usize).min(MAX_POINTS);
        self.point_count = src.point_count;
        copy_prefix(&mut self.point_value, &src.point_value, p);
        copy_prefix(&mut self.lateral_deflection_m, &src.lateral_deflection_m, n);
        copy_prefix(
            &mut self.lateral_deflection_rate_mps,
            &src.lateral_deflection_rate_mps,
            n,
        );
        copy_prefix(&mut self.rotation_rad, &src.rotation_rad, n);
    }

    fn valid_eq(&self, o: &Self) -> bool {
        let n = (self.count as usize).min(MAX_CONTACTS);
        let m = (self.monitor_count as usize).min(MAX_MONITORS);
        let r = (self.reaction_count as usize).min(MAX_MONITORS);
        let p = (self.point_count as usize).min(MAX_POINTS);
        self.tick == o.tick
            && self.count == o.count
            && self.monitor_count == o.monitor_count
            && self.reaction_count == o.reaction_count
            && self.point_count == o.point_count
            && same_bits(&self.deflection_m[..n], &o.deflection_m[..n])
            && same_bits(&self.deflection_rate_mps[..n], &o.deflection_rate_mps[..n])
            && same_bits(
                &self.monitor_deflection_m[..m],
                &o.monitor_deflection_m[..m],
            )
            && same_bits(&self.monitor_moment_nm[..m], &o.monitor_moment_nm[..m])
            && same_bits(&self.monitor_torque_nm[..m], &o.monitor_torque_nm[..m])
            && same_bits(&self.reaction_n[..r], &o.reaction_n[..r])
            && same_bits(&self.point_value[..p], &o.point_value[..p])
            && same_bits(
                &self.lateral_deflection_m[..n],
                &o.lateral_deflection_m[..n],
            )
            && same_bits(
                &self.lateral_deflection_rate_mps[..n],
                &o.lateral_deflection_rate_mps[..n],
            )
            && same_bits(&self.rotation_rad[..n], &o.rotation_rad[..n])
    }
}

impl DeckResponse {
    /// The valid contact deflections, m.
    #[must_use]
    pub fn deflections(&self) -> &[f64] {
        &self.deflection_m[..self.count as usize]
    }

    /// The valid contact deflection rates, m/s.
    #[must_use]
    pub fn deflection_rates(&self) -> &[f64] {
        &self.deflection_rate_mps[..self.count as usize]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn layout_is_plain_and_stable() {
        // The shared-memory handshake compares these sizes; a change here is a
        // protocol change and must bump the protocol version.
        // v6: the patch cell (2 × f64) in every contact point.
        // v13: every array on a 64-byte line.
        assert_eq!(std::mem::size_of::<ContactPoint>(), 56);
        assert_eq!(std::mem::size_of::<VehicleMonitor>(), 40 + 9 * 8);
        assert_eq!(
            std::mem::size_of::<ContactLoads>(),
            64 + MAX_CONTACTS * 56 + 4 * MAX_CONTACTS * 8 + 128
        );
        assert_eq!(
            std::mem::size_of::<DeckResponse>(),
            64 + 2 * MAX_CONTACTS * 8
                + 3 * MAX_MONITORS * 8
                + 64
                + MAX_MONITORS * 8
                + MAX_POINTS * 8
                + 3 * MAX_CONTACTS * 8
        );
        use std::mem::offset_of;
        let loads = [
            offset_of!(ContactLoads, points),
            offset_of!(ContactLoads, force_down_n),
            offset_of!(ContactLoads, force_lateral_n),
            offset_of!(ContactLoads, force_longitudinal_n),
            offset_of!(ContactLoads, slip_angle_rad),
            offset_of!(ContactLoads, monitor),
        ];
        let deck = [
            offset_of!(DeckResponse, deflection_m),
            offset_of!(DeckResponse, deflection_rate_mps),
            offset_of!(DeckResponse, monitor_deflection_m),
            offset_of!(DeckResponse, monitor_moment_nm),
            offset_of!(DeckResponse, monitor_torque_nm),
            offset_of!(DeckResponse, reaction_n),
            offset_of!(DeckResponse, point_value),
            offset_of!(DeckResponse, lateral_deflection_m),
            offset_of!(DeckResponse, lateral_deflection_rate_mps),
            offset_of!(DeckResponse, rotation_rad),
        ];
        for (what, offsets) in [("contact loads", &loads[..]), ("deck response", &deck[..])] {
            for o in offsets {
                assert_eq!(o % 64, 0, "{what}: an array at offset {o}, not on a line");
            }
        }
        assert_eq!(std::mem::align_of::<ContactLoads>(), 64);
        assert_eq!(std::mem::align_of::<DeckResponse>(), 64);
    }

    #[test]
    fn copy_valid_copies_the_meaningful_prefix() {
        let mut src = ContactLoads {
            count: 2,
            tick: 7,
            ..ContactLoads::default()
        };
        src.force_down_n[1] = 3.0;
        src.points[1].x_m = 4.0;
        // Past the count and past the block copied in one go.
        src.force_down_n[COPY_BLOCK + 1] = 99.0;
        let mut dst = ContactLoads::default();
        dst.copy_valid_from(&src);
        assert_eq!(dst.forces(), src.forces());
        assert_eq!(dst.points(), src.points());
        assert_eq!((dst.tick, dst.count), (7, 2));
        assert_eq!(
            dst.force_down_n[COPY_BLOCK + 1],
            0.0,
            "beyond the count and the block: not copied"
        );
        let mut d = DeckResponse {
            count: 1,
            monitor_count: 1,
            ..DeckResponse::default()
        };
        d.deflection_m[0] = 1.5;
        d.monitor_moment_nm[0] = 2.5;
        let mut e = DeckResponse::default();
        e.copy_valid_from(&d);
        assert_eq!(e, d);
    }

    /// Below, at and above the block size [`copy_prefix`] copies in one go,
    /// into a destination that held other data: every valid entry arrives.
    #[test]
    fn copy_valid_from_carries_every_valid_entry_whatever_the_count() {
        for n in [0usize, 1, 5, 7, 8, 9, 16, 40, MAX_CONTACTS] {
            let v = |i: usize, k: f64| (i as f64 + 1.0) * k;
            let mut l = ContactLoads {
                count: n as u32,
                ..ContactLoads::default()
            };
            let mut d = DeckResponse {
                count: n as u32,
                monitor_count: n.min(MAX_MONITORS) as u32,
                reaction_count: n.min(MAX_MONITORS) as u32,
                point_count: n.min(MAX_POINTS) as u32,
                ..DeckResponse::default()
            };
            for i in 0..n {
                l.points[i].x_m = v(i, 0.5);
                l.points[i].wheel_id = i as u32;
                l.force_down_n[i] = v(i, 1e4);
                l.force_lateral_n[i] = v(i, -3.0);
                l.force_longitudinal_n[i] = v(i, 7.0);
                l.slip_angle_rad[i] = v(i, 1e-3);
                d.deflection_m[i] = v(i, 1e-3);
                d.deflection_rate_mps[i] = v(i, -2e-3);
                d.lateral_deflection_m[i] = v(i, 3e-4);
                d.lateral_deflection_rate_mps[i] = v(i, 5e-4);
                d.rotation_rad[i] = v(i, 1e-5);
            }
            for i in 0..n.min(MAX_MONITORS) {
                d.monitor_deflection_m[i] = v(i, 2e-3);
                d.monitor_moment_nm[i] = v(i, 1e6);
                d.monitor_torque_nm[i] = v(i, -1e5);
                d.reaction_n[i] = v(i, 2e5);
            }
            for i in 0..n.min(MAX_POINTS) {
                d.point_value[i] = v(i, 9.0);
            }
            let mut l2 = ContactLoads::default();
            l2.force_down_n.fill(-1.0);
            l2.points.iter_mut().for_each(|p| p.x_m = -1.0);
            l2.copy_valid_from(&l);
            assert!(l2.valid_eq(&l), "contact loads, {n} entries");
            let mut d2 = DeckResponse::default();
            d2.deflection_m.fill(-1.0);
            d2.monitor_moment_nm.fill(-1.0);
            d2.point_value.fill(-1.0);
            d2.copy_valid_from(&d);
            assert!(d2.valid_eq(&d), "deck response, {n} entries");
            assert_eq!(d2.deflections(), d.deflections());
        }
    }

    #[test]
    fn slices_respect_count() {
        let mut l = ContactLoads {
            count: 2,
            ..ContactLoads::default()
        };
        l.force_down_n[0] = 1.0;
        l.force_down_n[1] = 2.5;
        l.force_down_n[2] = 100.0; // beyond count: ignored
        assert_eq!(l.forces(), &[1.0, 2.5]);
        assert_eq!(l.total_force_n(), 3.5);
    }

    #[test]
    fn valid_eq_compares_the_valid_entries_bit_for_bit() {
        let mut a = ContactLoads {
            count: 2,
            ..ContactLoads::default()
        };
        a.force_down_n[..2].copy_from_slice(&[1.0, f64::NAN]);
        a.monitor.body_acceleration_mps2 = f64::NAN; // an FMU may say NaN
        let mut b = ContactLoads::default();
        b.copy_valid_from(&a);
        b.force_down_n[5] = 7.0; // beyond count: not compared
        assert!(a.valid_eq(&b), "the same bits, NaNs included");
        b.force_down_n[0] = 1.0 + f64::EPSILON;
        assert!(!a.valid_eq(&b));
        b.force_down_n[0] = 1.0;
        b.points[1].x_m = -0.0; // 0.0 in `a`: other bits
        assert!(!a.valid_eq(&b));
        let mut d = DeckResponse {
            count: 1,
            ..DeckResponse::default()
        };
        d.deflection_m[0] = f64::NAN;
        let mut e = DeckResponse::default();
        e.copy_valid_from(&d);
        assert!(d.valid_eq(&e));
        e.rotation_rad[0] = 1e-300;
        assert!(!d.valid_eq(&e));
    }
}
