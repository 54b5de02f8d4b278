//! 3-D frame element: 2 nodes × 6 DOF (three translations, three rotations),
//! shear-rigid Euler–Bernoulli bending in two planes, St Venant torsion, axial
//! stretching; consistent mass including the polar (torsional) inertia; rigid
//! end offsets (links from the node to the member's centroid).
//!
//! Local axes: `x` from end 1 to end 2, `z` the member's "up" (the component
//! of the reference up-vector normal to `x`), `y = z × x`. Local DOF order per
//! end: `u, v, w, θx, θy, θz`. Vertical bending (displacement `w`, slope
//! `w′ = −θy`) uses `EI_vertical`; lateral bending (`v′ = θz`) uses
//! `EI_lateral`.
//!
//! Nodal DOFs are expressed in a per-node frame (rows = the frame's axes in
//! global coordinates), so skew bearings on a curved deck are plain DOF
//! restraints. The element matrix in nodal DOFs is `Tᵀ k T` with
//! `T = blockdiag(λ Qᵀ …)` plus the offset terms `u_end = u_node + θ × e`.

use nalgebra::{Matrix3, SMatrix, Vector3};

/// 12 × 12 element matrix.
pub type Mat12 = SMatrix<f64, 12, 12>;

/// Stiffness and inertia of a member (already reduced to rigidities).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MemberProperties {
    /// Axial rigidity EA, N.
    pub ea: f64,
    /// Vertical-bending rigidity EI, N·m².
    pub ei_vertical: f64,
    /// Lateral-bending rigidity EI, N·m².
    pub ei_lateral: f64,
    /// Torsional rigidity GJ, N·m².
    pub gj: f64,
    /// Mass per length, kg/m.
    pub mass_per_length: f64,
    /// Polar mass moment per length about the member axis, kg·m²/m.
    pub polar_mass: f64,
    /// Shear rigidity G·A_s for vertical bending, N (`None`: shear-rigid).
    pub shear_vertical: Option<f64>,
    /// Shear rigidity G·A_s for lateral bending, N (`None`: shear-rigid).
    pub shear_lateral: Option<f64>,
}

impl MemberProperties {
    /// From a section of the scenario.
    #[must_use]
    pub fn from_section(s: &crate::grillage::params::SectionParams) -> Self {
        Self {
            ea: s.e_pa * s.area_m2,
            ei_vertical: s.e_pa * s.i_vertical_m4,
            ei_lateral: s.e_pa * s.i_lateral_m4,
            gj: s.shear_modulus() * s.torsion_constant_m4,
            mass_per_length: s.mass_per_length_kgpm,
            polar_mass: s.polar_mass(),
            shear_vertical: s.shear_area_vertical_m2.map(|a| s.shear_modulus() * a),
            shear_lateral: s.shear_area_lateral_m2.map(|a| s.shear_modulus() * a),
        }
    }
}

/// Local stiffness and consistent mass of a member of length `l`.
#[must_use]
pub fn local_matrices(p: &MemberProperties, l: f64) -> (Mat12, Mat12) {
    let mut k = Mat12::zeros();
    let mut m = Mat12::zeros();
    // Axial (u1 = 0, u2 = 6) and torsion (θx1 = 3, θx2 = 9): two-node bars.
    let bar = |mat: &mut Mat12, a: usize, b: usize, kk: f64| {
        mat[(a, a)] += kk;
        mat[(b, b)] += kk;
        mat[(a, b)] -= kk;
        mat[(b, a)] -= kk;
    };
    bar(&mut k, 0, 6, p.ea / l);
    bar(&mut k, 3, 9, p.gj / l);
    let bar_mass = |mat: &mut Mat12, a: usize, b: usize, mm: f64| {
        mat[(a, a)] += mm * l / 3.0;
        mat[(b, b)] += mm * l / 3.0;
        mat[(a, b)] += mm * l / 6.0;
        mat[(b, a)] += mm * l / 6.0;
    };
    bar_mass(&mut m, 0, 6, p.mass_per_length);
    bar_mass(&mut m, 3, 9, p.polar_mass);
    // Bending: the standard matrices in (d1, φ1, d2, φ2) with φ the section
    // rotation (= d′ when shear-rigid); lateral plane d = v, φ = θz (sign +1);
    // vertical plane d = w, φ = −θy (sign −1). With a shear rigidity GA_s the
    // stiffness is Timoshenko's (Przemieniecki 1968, Φ = 12 EI / (GA_s L²));
    // the mass stays the Hermite consistent mass.
    let mb = crate::beam::element_mass(1.0, l);
    for (dofs, sign, ei, ga) in [
        ([1usize, 5, 7, 11], 1.0, p.ei_lateral, p.shear_lateral),
        ([2usize, 4, 8, 10], -1.0, p.ei_vertical, p.shear_vertical),
    ] {
        let kb = timoshenko_stiffness(ei, ga, l);
        let s = [1.0, sign, 1.0, sign];
        for a in 0..4 {
            for b in 0..4 {
                k[(dofs[a], dofs[b])] += kb[a][b] * s[a] * s[b];
                m[(dofs[a], dofs[b])] += p.mass_per_length * mb[a][b] * s[a] * s[b];
            }
        }
    }
    (k, m)
}

/// Bending stiffness in (d1, φ1, d2, φ2): Euler–Bernoulli without `ga`,
/// Timoshenko with shear rigidity `ga` (exact for end loads).
#[must_use]
pub fn timoshenko_stiffness(ei: f64, ga: Option<f64>, l: f64) -> [[f64; 4]; 4] {
    let phi = ga.map_or(0.0, |ga| 12.0 * ei / (ga * l * l));
    let c = ei / ((1.0 + phi) * l * l * l);
    let (l1, l2) = (l, l * l);
    [
        [12.0 * c, 6.0 * l1 * c, -12.0 * c, 6.0 * l1 * c],
        [
            6.0 * l1 * c,
            (4.0 + phi) * l2 * c,
            -6.0 * l1 * c,
            (2.0 - phi) * l2 * c,
        ],
        [-12.0 * c, -6.0 * l1 * c, 12.0 * c, -6.0 * l1 * c],
        [
            6.0 * l1 * c,
            (2.0 - phi) * l2 * c,
            -6.0 * l1 * c,
            (4.0 + phi) * l2 * c,
        ],
    ]
}

/// Direction cosines of a member from `a` to `b` (rows: local x, y, z in
/// global coordinates) with `up` the reference for the local z axis.
#[must_use]
pub fn direction_cosines(a: &Vector3<f64>, b: &Vector3<f64>, up: &Vector3<f64>) -> Matrix3<f64> {
    let x = (b - a).normalize();
    let mut z = up - x * x.dot(up);
    if z.norm() < 1e-9 {
        // A vertical member: take global Y as the reference instead.
        let alt = Vector3::y();
        z = alt - x * x.dot(&alt);
    }
    let z = z.normalize();
    let y = z.cross(&x);
    Matrix3::from_rows(&[x.transpose(), y.transpose(), z.transpose()])
}

/// Skew-symmetric matrix `[e]×` with `[e]× v = e × v`.
fn skew(e: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -e.z, e.y, e.z, 0.0, -e.x, -e.y, e.x, 0.0)
}

/// A member placed in space: node frames, rigid offsets and the transformation.
#[derive(Clone, Debug)]
pub struct PlacedMember {
    /// Member length between the offset end points, m.
    pub length: f64,
    /// Local → nodal transformation `T` (local DOFs = T · nodal DOFs).
    pub t: Mat12,
}

impl PlacedMember {
    /// A member between node positions `xa`, `xb` (global), with rigid offsets
    /// `ea`, `eb` (global vectors from node to member end) and node frames `qa`,
    /// `qb` (rows: node axes in global coordinates).
    #[must_use]
    pub fn new(
        xa: &Vector3<f64>,
        xb: &Vector3<f64>,
        ea: &Vector3<f64>,
        eb: &Vector3<f64>,
        qa: &Matrix3<f64>,
        qb: &Matrix3<f64>,
    ) -> Self {
        let (pa, pb) = (xa + ea, xb + eb);
        let lambda = direction_cosines(&pa, &pb, &Vector3::z());
        let mut t = Mat12::zeros();
        for (end, q, e) in [(0usize, qa, ea), (1usize, qb, eb)] {
            let a = lambda * q.transpose();
            let c = -lambda * skew(e) * q.transpose();
            let o = 6 * end;
            t.fixed_view_mut::<3, 3>(o, o).copy_from(&a);
            t.fixed_view_mut::<3, 3>(o, o + 3).copy_from(&c);
            t.fixed_view_mut::<3, 3>(o + 3, o + 3).copy_from(&a);
        }
        Self {
            length: (pb - pa).norm(),
            t,
        }
    }

    /// Stiffness and mass in nodal DOFs.
    #[must_use]
    pub fn matrices(&self, p: &MemberProperties) -> (Mat12, Mat12) {
        let (kl, ml) = local_matrices(p, self.length);
        (
            self.t.transpose() * kl * self.t,
            self.t.transpose() * ml * self.t,
        )
    }

    /// Local end DOFs from the nodal DOFs.
    #[must_use]
    pub fn local(&self, nodal: &[f64; 12]) -> [f64; 12] {
        let v = self.t * SMatrix::<f64, 12, 1>::from_column_slice(nodal);
        let mut out = [0.0; 12];
        out.copy_from_slice(v.as_slice());
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn props() -> MemberProperties {
        MemberProperties {
            ea: 3.0e10,
            ei_vertical: 2.0e9,
            ei_lateral: 5.0e9,
            gj: 1.0e9,
            mass_per_length: 1000.0,
            polar_mass: 300.0,
            shear_vertical: None,
            shear_lateral: None,
        }
    }

    /// Rigid translations of both nodes (global frame) strain nothing.
    fn translations_are_strain_free(k: &Mat12) {
        for r in 0..3 {
            let mut u = SMatrix::<f64, 12, 1>::zeros();
            u[r] = 1.0;
            u[6 + r] = 1.0;
            let f = k * u;
            assert!(
                f.norm() < 1e-12 * k.norm(),
                "translation {r} strains the member: {}",
                f.norm()
            );
        }
    }

    #[test]
    fn symmetric_and_rigid_translations_free() {
        let (kl, ml) = local_matrices(&props(), 2.5);
        assert!((kl - kl.transpose()).norm() < 1e-6 * kl.norm());
        assert!((ml - ml.transpose()).norm() < 1e-12 * ml.norm());
        let q = Matrix3::identity();
        let m = PlacedMember::new(
            &Vector3::new(1.0, 2.0, 0.0),
            &Vector3::new(2.5, 3.0, 0.0),
            &Vector3::zeros(),
            &Vector3::zeros(),
            &q,
            &q,
        );
        translations_are_strain_free(&m.matrices(&props()).0);
    }

    #[test]
    fn rigid_rotation_is_strain_free_with_offsets_and_skew_frames() {
        // Node frames rotated in plan, offsets below the nodes: a small rigid
        // rotation ω of the whole assembly about the origin must give no force.
        let (xa, xb) = (Vector3::new(0.3, -0.2, 0.0), Vector3::new(3.1, 1.4, 0.0));
        let e = Vector3::new(0.0, 0.0, -1.2);
        let rot =
            |a: f64| Matrix3::new(a.cos(), a.sin(), 0.0, -a.sin(), a.cos(), 0.0, 0.0, 0.0, 1.0);
        let (qa, qb) = (rot(0.4), rot(-0.7));
        let m = PlacedMember::new(&xa, &xb, &e, &e, &qa, &qb);
        let (k, mm) = m.matrices(&props());
        for omega in [Vector3::x(), Vector3::y(), Vector3::z()] {
            let mut u = SMatrix::<f64, 12, 1>::zeros();
            for (end, (x, q)) in [(xa, qa), (xb, qb)].into_iter().enumerate() {
                let disp = q * omega.cross(&x);
                let r = q * omega;
                for i in 0..3 {
                    u[6 * end + i] = disp[i];
                    u[6 * end + 3 + i] = r[i];
                }
            }
            let f = k * u;
            assert!(
                f.norm() < 1e-9 * k.norm(),
                "rigid rotation strains: {}",
                f.norm()
            );
        }
        // Total mass under a unit translation along global X.
        let mut u = SMatrix::<f64, 12, 1>::zeros();
        for (end, q) in [qa, qb].iter().enumerate() {
            let d = q * Vector3::x();
            for i in 0..3 {
                u[6 * end + i] = d[i];
            }
        }
        let mass = (u.transpose() * mm * u)[(0, 0)];
        assert!((mass - 1000.0 * m.length).abs() < 1e-9 * mass);
    }

    #[test]
    fn offset_member_couples_axial_force_and_bending() {
        // A member hung 1 m below its nodes: stretching the nodes apart while
        // their rotations are held gives the axial force N = EA δ/L and nodal
        // moments N·e about the lateral axis.
        let q = Matrix3::identity();
        let e = Vector3::new(0.0, 0.0, -1.0);
        let l = 4.0;
        let m = PlacedMember::new(
            &Vector3::zeros(),
            &Vector3::new(l, 0.0, 0.0),
            &e,
            &e,
            &q,
            &q,
        );
        let (k, _) = m.matrices(&props());
        let mut u = SMatrix::<f64, 12, 1>::zeros();
        u[6] = 1e-3;
        let f = k * u;
        let n = props().ea * 1e-3 / l;
        assert!((f[6] - n).abs() < 1e-9 * n);
        // Moment about global y at node 2: r × F with r = (0,0,−1), F = (N,0,0) → −N.
        assert!((f[10] + n).abs() < 1e-9 * n, "moment {} vs {}", f[10], -n);
    }
}
