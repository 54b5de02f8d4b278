//! The flat 4-node shell element: membrane with incompatible modes and
//! drilling rotations, MITC4 plate bending, consistent mass, and the strain
//! and moment recovery at the top and bottom surfaces.
//!
//! **Geometry.** The element plane is the best plane of the four nodes: the
//! normal `e3` is the cross product of the diagonals, `e1` the mean direction
//! of the edges 1→2 and 4→3 projected on the plane, `e2 = e3 × e1`. Nodes are
//! projected on it; a warped element (nodes off the plane by `z_i`) is joined
//! to its nodes by rigid links (`u_plane = u_node + θ × (−z_i e3)`), so rigid
//! motions stay strain free, and it is reported ([`ShellElement::warping`]).
//! Natural coordinates: node 1 (−1, −1), 2 (1, −1), 3 (1, 1), 4 (−1, 1).
//!
//! **Local DOFs** per node: `u, v, w` (along `e1, e2, e3`), `θx, θy, θz`
//! (right-hand rotations about them). Through the thickness (`z` along `e3`,
//! mid-surface at 0) the displacement is `u + z βx`, `v + z βy` with
//! `βx = θy`, `βy = −θx` (Reissner–Mindlin).
//!
//! **Membrane** (`u, v, θz`): bilinear `u, v` plus the four incompatible
//! modes `(1 − ξ²)`, `(1 − η²)` of each (Wilson–Taylor QM6: their derivatives
//! taken with the centre Jacobian and scaled by `det J₀ / det J`, so that the
//! membrane patch test is passed on any quadrilateral; condensed statically);
//! the drilling rotation `θz` (bilinear) is tied to the in-plane rotation
//! `ω = ½(∂v/∂x − ∂u/∂y)` by the Hughes–Brezzi term `½ γ t ∫ (θz − ω)² dA`,
//! `γ = G`, which vanishes on every linear field (patch test unaffected).
//!
//! **Bending** (`w, θx, θy`): MITC4 (Dvorkin & Bathe 1984): curvatures
//! `κx = ∂βx/∂x`, `κy = ∂βy/∂y`, `κxy = ∂βx/∂y + ∂βy/∂x` from the bilinear
//! rotations; the transverse shear strains from the covariant strains
//! `γ_ξz` tied at the edge midpoints `(0, ±1)` and `γ_ηz` at `(±1, 0)` and
//! interpolated linearly across — no shear locking for thin plates;
//! `D_s = k G t`, `k = 5/6`.
//!
//! **Mass**: consistent, `∫ Nᵢ Nⱼ dA` times `ρ t` (+ the non-structural mass
//! per area) on the translations and `ρ t³/12` on the three rotations (the
//! drilling inertia keeps the mass matrix definite).
//!
//! 2 × 2 Gauss integration throughout.

use nalgebra::{Matrix3, SMatrix, Vector3};

/// 24 × 24 element matrix.
pub type Mat24 = SMatrix<f64, 24, 24>;
/// A row over the 24 element DOFs (6 per node, node order 1–4).
pub type Row24 = [f64; 24];

/// Shear correction factor of the transverse shear stiffness.
pub const SHEAR_FACTOR: f64 = 5.0 / 6.0;

/// Natural coordinates of the nodes.
const XI: [f64; 4] = [-1.0, 1.0, 1.0, -1.0];
const ETA: [f64; 4] = [-1.0, -1.0, 1.0, 1.0];

/// Material and thickness of a shell element.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ShellSection {
    /// Thickness, m.
    pub thickness_m: f64,
    /// Young's modulus, Pa.
    pub e_pa: f64,
    /// Poisson's ratio.
    pub poisson: f64,
    /// Density, kg/m³.
    pub density_kgpm3: f64,
    /// Non-structural mass per area (surfacing, services), kg/m².
    pub added_mass_kgpm2: f64,
}

impl ShellSection {
    /// Shear modulus, Pa.
    #[must_use]
    pub fn g_pa(&self) -> f64 {
        self.e_pa / (2.0 * (1.0 + self.poisson))
    }

    /// Plate bending rigidity `D = E t³ / 12(1 − ν²)`, N·m.
    #[must_use]
    pub fn bending_rigidity(&self) -> f64 {
        self.e_pa * self.thickness_m.powi(3) / (12.0 * (1.0 - self.poisson * self.poisson))
    }

    /// Mass per area, kg/m².
    #[must_use]
    pub fn mass_per_area(&self) -> f64 {
        self.density_kgpm3 * self.thickness_m + self.added_mass_kgpm2
    }

    /// The isotropic plane-stress matrix times `scale`.
    fn plane(&self, scale: f64) -> Matrix3<f64> {
        let nu = self.poisson;
        let c = scale / (1.0 - nu * nu);
        Matrix3::new(
            c,
            c * nu,
            0.0,
            c * nu,
            c,
            0.0,
            0.0,
            0.0,
            c * (1.0 - nu) / 2.0,
        )
    }
}

/// Shape functions and their natural derivatives at `(ξ, η)`.
#[inline]
#[must_use]
pub fn shape(xi: f64, eta: f64) -> ([f64; 4], [f64; 4], [f64; 4]) {
    let mut n = [0.0; 4];
    let mut dxi = [0.0; 4];
    let mut deta = [0.0; 4];
    for i in 0..4 {
        n[i] = 0.25 * (1.0 + xi * XI[i]) * (1.0 + eta * ETA[i]);
        dxi[i] = 0.25 * XI[i] * (1.0 + eta * ETA[i]);
        deta[i] = 0.25 * ETA[i] * (1.0 + xi * XI[i]);
    }
    (n, dxi, deta)
}

/// Skew-symmetric matrix `[e]×`.
fn skew(e: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -e.z, e.y, e.z, 0.0, -e.x, -e.y, e.x, 0.0)
}

/// Cartesian derivatives at a point of the element plane.
#[derive(Clone, Copy, Debug)]
struct Point {
    n: [f64; 4],
    dx: [f64; 4],
    dy: [f64; 4],
    det: f64,
    /// `J⁻¹` (maps natural to Cartesian derivatives: `[∂x; ∂y] = J⁻¹ [∂ξ; ∂η]`).
    jinv: [[f64; 2]; 2],
}

/// An element placed in space, with what its matrices and recovery need.
#[derive(Clone, Debug)]
pub struct ShellElement {
    /// Section.
    pub section: ShellSection,
    /// Local axes (rows `e1, e2, e3` in global coordinates).
    pub axes: Matrix3<f64>,
    /// Local in-plane node coordinates.
    pub x: [f64; 4],
    /// Local in-plane node coordinates.
    pub y: [f64; 4],
    /// Distance of each node from the element plane, m.
    pub z: [f64; 4],
    /// Centroid of the nodes (origin of the local coordinates).
    pub centre: Vector3<f64>,
    /// Local → nodal DOF transformation (local = T · nodal).
    pub t: Mat24,
    /// Incompatible-mode amplitudes from the nodal DOFs (local): `α = A u`.
    alpha: SMatrix<f64, 4, 24>,
    /// Centre Jacobian inverse and determinant (incompatible modes).
    j0inv: [[f64; 2]; 2],
    det0: f64,
}

impl ShellElement {
    /// Places an element on nodes `p` (global positions, counter-clockwise
    /// seen from the side the normal points to) with node frames `q` (rows =
    /// node axes in global coordinates). `None` for a degenerate element.
    #[must_use]
    pub fn new(p: [Vector3<f64>; 4], q: [Matrix3<f64>; 4], section: ShellSection) -> Option<Self> {
        let n = (p[2] - p[0]).cross(&(p[3] - p[1]));
        if n.norm() == 0.0 {
            return None;
        }
        let e3 = n.normalize();
        let mut e1 = (p[1] - p[0]) + (p[2] - p[3]);
        e1 -= e3 * e3.dot(&e1);
        if e1.norm() == 0.0 {
            return None;
        }
        let e1 = e1.normalize();
        let e2 = e3.cross(&e1);
        let axes = Matrix3::from_rows(&[e1.transpose(), e2.transpose(), e3.transpose()]);
        let c = (p[0] + p[1] + p[2] + p[3]) / 4.0;
        let (mut x, mut y, mut z) = ([0.0; 4], [0.0; 4], [0.0; 4]);
        for i in 0..4 {
            let d = p[i] - c;
            x[i] = d.dot(&e1);
            y[i] = d.dot(&e2);
            z[i] = d.dot(&e3);
        }
        let mut t = Mat24::zeros();
        for i in 0..4 {
            let a = axes * q[i].transpose();
            // Rigid link from the node to its projection on the plane.
            let link = -axes * skew(&(-e3 * z[i])) * q[i].transpose();
            let o = 6 * i;
            t.fixed_view_mut::<3, 3>(o, o).copy_from(&a);
            t.fixed_view_mut::<3, 3>(o, o + 3).copy_from(&link);
            t.fixed_view_mut::<3, 3>(o + 3, o + 3).copy_from(&a);
        }
        let mut e = Self {
            section,
            axes,
            x,
            y,
            z,
            centre: c,
            t,
            alpha: SMatrix::zeros(),
            j0inv: [[0.0; 2]; 2],
            det0: 0.0,
        };
        let p0 = e.point(0.0, 0.0)?;
        e.j0inv = p0.jinv;
        e.det0 = p0.det;
        for (xi, eta) in gauss() {
            if e.point(xi, eta)?.det <= 0.0 {
                return None;
            }
        }
        let (_, alpha) = e.membrane_condensed();
        e.alpha = alpha;
        Some(e)
    }

    /// Area, m².
    #[must_use]
    pub fn area(&self) -> f64 {
        gauss()
            .iter()
            .map(|&(xi, eta)| self.point(xi, eta).map_or(0.0, |p| p.det))
            .sum()
    }

    /// Warping: the largest distance of a node from the element plane over
    /// the square root of the area.
    #[must_use]
    pub fn warping(&self) -> f64 {
        self.z.iter().fold(0.0f64, |a, z| a.max(z.abs())) / self.area().sqrt()
    }

    /// Aspect ratio: the longest edge over the shortest.
    #[must_use]
    pub fn aspect_ratio(&self) -> f64 {
        let mut lo = f64::INFINITY;
        let mut hi = 0.0f64;
        for i in 0..4 {
            let j = (i + 1) % 4;
            let l = ((self.x[j] - self.x[i]).powi(2) + (self.y[j] - self.y[i]).powi(2)).sqrt();
            lo = lo.min(l);
            hi = hi.max(l);
        }
        hi / lo
    }

    fn point(&self, xi: f64, eta: f64) -> Option<Point> {
        let (n, dxi, deta) = shape(xi, eta);
        let mut j = [[0.0; 2]; 2];
        for i in 0..4 {
            j[0][0] += dxi[i] * self.x[i];
            j[0][1] += dxi[i] * self.y[i];
            j[1][0] += deta[i] * self.x[i];
            j[1][1] += deta[i] * self.y[i];
        }
        let det = j[0][0] * j[1][1] - j[0][1] * j[1][0];
        if det == 0.0 || !det.is_finite() {
            return None;
        }
        let jinv = [
            [j[1][1] / det, -j[0][1] / det],
            [-j[1][0] / det, j[0][0] / det],
        ];
        let mut dx = [0.0; 4];
        let mut dy = [0.0; 4];
        for i in 0..4 {
            dx[i] = jinv[0][0] * dxi[i] + jinv[0][1] * deta[i];
            dy[i] = jinv[1][0] * dxi[i] + jinv[1][1] * deta[i];
        }
        Some(Point {
            n,
            dx,
            dy,
            det,
            jinv,
        })
    }

    /// Cartesian derivatives of the incompatible modes `(1 − ξ²), (1 − η²)` at
    /// a point, with the centre Jacobian and the `det J₀ / det J` scaling.
    fn incompatible(&self, xi: f64, eta: f64, det: f64) -> [[f64; 2]; 2] {
        let s = self.det0 / det;
        let j = &self.j0inv;
        // (∂/∂x, ∂/∂y) of P1 = 1 − ξ² and P2 = 1 − η².
        let (p1xi, p2eta) = (-2.0 * xi, -2.0 * eta);
        [
            [s * j[0][0] * p1xi, s * j[1][0] * p1xi],
            [s * j[0][1] * p2eta, s * j[1][1] * p2eta],
        ]
    }

    /// Membrane strain rows `(εx, εy, γxy)` and drilling residual row
    /// `θz − ω` at a point: over the 24 local DOFs and the 4 internal modes.
    fn membrane_rows(&self, xi: f64, eta: f64) -> Option<([[f64; 28]; 3], [f64; 28], f64)> {
        let p = self.point(xi, eta)?;
        let mut b = [[0.0; 28]; 3];
        let mut r = [0.0; 28];
        for i in 0..4 {
            let (u, v, tz) = (6 * i, 6 * i + 1, 6 * i + 5);
            b[0][u] = p.dx[i];
            b[1][v] = p.dy[i];
            b[2][u] = p.dy[i];
            b[2][v] = p.dx[i];
            r[tz] = p.n[i];
            r[u] = 0.5 * p.dy[i];
            r[v] = -0.5 * p.dx[i];
        }
        // Internal DOFs 24..28: u·P1, u·P2, v·P1, v·P2.
        let g = self.incompatible(xi, eta, p.det);
        for k in 0..2 {
            let (gx, gy) = (g[k][0], g[k][1]);
            let (au, av) = (24 + k, 26 + k);
            b[0][au] = gx;
            b[1][av] = gy;
            b[2][au] = gy;
            b[2][av] = gx;
            r[au] = 0.5 * gy;
            r[av] = -0.5 * gx;
        }
        Some((b, r, p.det))
    }

    /// Condensed membrane stiffness (local, 24 × 24) and the recovery `α = A u`.
    fn membrane_condensed(&self) -> (Mat24, SMatrix<f64, 4, 24>) {
        let s = &self.section;
        let t = s.thickness_m;
        let d = s.plane(s.e_pa * t);
        let gamma = s.g_pa() * t;
        let mut k = SMatrix::<f64, 28, 28>::zeros();
        for (xi, eta) in gauss() {
            let (b, r, det) = self
                .membrane_rows(xi, eta)
                .expect("checked at construction");
            let bm = SMatrix::<f64, 3, 28>::from_fn(|i, j| b[i][j]);
            let rm = SMatrix::<f64, 1, 28>::from_fn(|_, j| r[j]);
            k += (bm.transpose() * d * bm + rm.transpose() * rm * gamma) * det;
        }
        let kuu = k.fixed_view::<24, 24>(0, 0).into_owned();
        let kua = k.fixed_view::<24, 4>(0, 24).into_owned();
        let kaa = k.fixed_view::<4, 4>(24, 24).into_owned();
        let inv = kaa.try_inverse().unwrap_or_else(SMatrix::zeros);
        let a = -inv * kua.transpose();
        (kuu + kua * a, a)
    }

    /// Curvature rows `(κx, κy, κxy)` at a point (local DOFs).
    fn curvature_rows(p: &Point) -> [Row24; 3] {
        let mut b = [[0.0; 24]; 3];
        for i in 0..4 {
            let (tx, ty) = (6 * i + 3, 6 * i + 4);
            // βx = θy, βy = −θx.
            b[0][ty] = p.dx[i];
            b[1][tx] = -p.dy[i];
            b[2][ty] = p.dy[i];
            b[2][tx] = -p.dx[i];
        }
        b
    }

    /// Covariant transverse shear strain rows `(γ_ξz, γ_ηz)` at `(ξ, η)`.
    fn covariant_shear(&self, xi: f64, eta: f64) -> [Row24; 2] {
        let (n, dxi, deta) = shape(xi, eta);
        let (mut xx, mut yx, mut xe, mut ye) = (0.0, 0.0, 0.0, 0.0);
        for i in 0..4 {
            xx += dxi[i] * self.x[i];
            yx += dxi[i] * self.y[i];
            xe += deta[i] * self.x[i];
            ye += deta[i] * self.y[i];
        }
        let mut g = [[0.0; 24]; 2];
        for i in 0..4 {
            let (w, tx, ty) = (6 * i + 2, 6 * i + 3, 6 * i + 4);
            // γ_ξz = ∂w/∂ξ + βx ∂x/∂ξ + βy ∂y/∂ξ, βx = θy, βy = −θx.
            g[0][w] = dxi[i];
            g[0][ty] = n[i] * xx;
            g[0][tx] = -n[i] * yx;
            g[1][w] = deta[i];
            g[1][ty] = n[i] * xe;
            g[1][tx] = -n[i] * ye;
        }
        g
    }

    /// MITC4 transverse shear rows `(γxz, γyz)` at a point.
    fn shear_rows(&self, xi: f64, eta: f64, p: &Point) -> [Row24; 2] {
        let a = self.covariant_shear(0.0, 1.0)[0];
        let c = self.covariant_shear(0.0, -1.0)[0];
        let b = self.covariant_shear(1.0, 0.0)[1];
        let d = self.covariant_shear(-1.0, 0.0)[1];
        let mut gxi = [0.0; 24];
        let mut geta = [0.0; 24];
        for k in 0..24 {
            gxi[k] = 0.5 * (1.0 + eta) * a[k] + 0.5 * (1.0 - eta) * c[k];
            geta[k] = 0.5 * (1.0 + xi) * b[k] + 0.5 * (1.0 - xi) * d[k];
        }
        let mut out = [[0.0; 24]; 2];
        for k in 0..24 {
            out[0][k] = p.jinv[0][0] * gxi[k] + p.jinv[0][1] * geta[k];
            out[1][k] = p.jinv[1][0] * gxi[k] + p.jinv[1][1] * geta[k];
        }
        out
    }

    /// Local stiffness (24 × 24).
    #[must_use]
    pub fn local_stiffness(&self) -> Mat24 {
        let s = &self.section;
        let t = s.thickness_m;
        let (mut k, _) = self.membrane_condensed();
        let db = s.plane(s.e_pa * t.powi(3) / 12.0);
        let ds = SHEAR_FACTOR * s.g_pa() * t;
        for (xi, eta) in gauss() {
            let p = self.point(xi, eta).expect("checked at construction");
            let bb = Self::curvature_rows(&p);
            let bs = self.shear_rows(xi, eta, &p);
            let bbm = SMatrix::<f64, 3, 24>::from_fn(|i, j| bb[i][j]);
            let bsm = SMatrix::<f64, 2, 24>::from_fn(|i, j| bs[i][j]);
            k += (bbm.transpose() * db * bbm + bsm.transpose() * bsm * ds) * p.det;
        }
        k
    }

    /// Local consistent mass (24 × 24).
    #[must_use]
    pub fn local_mass(&self) -> Mat24 {
        let s = &self.section;
        let mt = s.mass_per_area();
        let mr = s.density_kgpm3 * s.thickness_m.powi(3) / 12.0;
        let mut m = Mat24::zeros();
        for (xi, eta) in gauss() {
            let p = self.point(xi, eta).expect("checked at construction");
            for i in 0..4 {
                for j in 0..4 {
                    let nn = p.n[i] * p.n[j] * p.det;
                    for c in 0..3 {
                        m[(6 * i + c, 6 * j + c)] += mt * nn;
                        m[(6 * i + 3 + c, 6 * j + 3 + c)] += mr * nn;
                    }
                }
            }
        }
        m
    }

    /// Stiffness and mass in nodal DOFs (node frames).
    #[must_use]
    pub fn matrices(&self) -> (Mat24, Mat24) {
        let k = self.local_stiffness();
        let m = self.local_mass();
        (
            self.t.transpose() * k * self.t,
            self.t.transpose() * m * self.t,
        )
    }

    /// Rows (over the 24 nodal DOFs) of the membrane strains and curvatures
    /// in local axes at `(ξ, η)`: `[εx, εy, γxy, κx, κy, κxy]`.
    #[must_use]
    pub fn strain_rows(&self, xi: f64, eta: f64) -> [Row24; 6] {
        let (b, _, _) = self.membrane_rows(xi, eta).expect("a valid element");
        let p = self.point(xi, eta).expect("a valid element");
        let kap = Self::curvature_rows(&p);
        let mut local = [[0.0; 24]; 6];
        for r in 0..3 {
            for k in 0..24 {
                let mut v = b[r][k];
                for a in 0..4 {
                    v += b[r][24 + a] * self.alpha[(a, k)];
                }
                local[r][k] = v;
                local[3 + r][k] = kap[r][k];
            }
        }
        let mut out = [[0.0; 24]; 6];
        for r in 0..6 {
            for j in 0..24 {
                out[r][j] = (0..24).map(|k| local[r][k] * self.t[(k, j)]).sum();
            }
        }
        out
    }

    /// Rows of the normal strain along the in-plane unit direction `d`
    /// (global) at the surface `z` (m from the mid-surface along `e3`), and of
    /// the bending moment per length about the normal to `d` (N·m/m,
    /// positive when it stretches the `−e3` face: sagging for an upward
    /// normal), at `(ξ, η)`.
    #[must_use]
    pub fn directional_rows(&self, xi: f64, eta: f64, d: &Vector3<f64>, z: f64) -> (Row24, Row24) {
        let local = self.axes * d;
        let norm = (local.x * local.x + local.y * local.y).sqrt();
        let (c, s) = (local.x / norm, local.y / norm);
        let rows = self.strain_rows(xi, eta);
        let nu = self.section.poisson;
        let dd = self.section.bending_rigidity();
        let mut strain = [0.0; 24];
        let mut moment = [0.0; 24];
        for k in 0..24 {
            let e = |r: usize| rows[r][k] + z * rows[3 + r][k];
            strain[k] = c * c * e(0) + s * s * e(1) + c * s * e(2);
            // m = D [κx + ν κy, ν κx + κy, (1 − ν)/2 κxy]; sagging = −m.
            let (kx, ky, kxy) = (rows[3][k], rows[4][k], rows[5][k]);
            let mx = dd * (kx + nu * ky);
            let my = dd * (nu * kx + ky);
            let mxy = dd * 0.5 * (1.0 - nu) * kxy;
            moment[k] = -(c * c * mx + s * s * my + 2.0 * c * s * mxy);
        }
        (strain, moment)
    }

    /// Natural coordinates of the projection of the global point `x` on the
    /// element plane (Newton on the bilinear map; inside the element when
    /// both are in [−1, 1]).
    #[must_use]
    pub fn natural(&self, x: &Vector3<f64>) -> (f64, f64) {
        let d = self.axes * (x - self.centre);
        let (px, py) = (d.x, d.y);
        let (mut xi, mut eta) = (0.0, 0.0);
        for _ in 0..20 {
            let (n, dxi, deta) = shape(xi, eta);
            let (mut fx, mut fy) = (-px, -py);
            let mut j = [[0.0; 2]; 2];
            for i in 0..4 {
                fx += n[i] * self.x[i];
                fy += n[i] * self.y[i];
                j[0][0] += dxi[i] * self.x[i];
                j[0][1] += deta[i] * self.x[i];
                j[1][0] += dxi[i] * self.y[i];
                j[1][1] += deta[i] * self.y[i];
            }
            let det = j[0][0] * j[1][1] - j[0][1] * j[1][0];
            let dxi_ = (j[1][1] * fx - j[0][1] * fy) / det;
            let deta_ = (-j[1][0] * fx + j[0][0] * fy) / det;
            xi -= dxi_;
            eta -= deta_;
            if dxi_.abs() + deta_.abs() < 1e-13 {
                break;
            }
        }
        (xi, eta)
    }
}

/// 2 × 2 Gauss points (weights 1).
#[must_use]
pub fn gauss() -> [(f64, f64); 4] {
    let g = 1.0 / 3f64.sqrt();
    [(-g, -g), (g, -g), (g, g), (-g, g)]
}

#[cfg(test)]
mod tests {
    use super::*;

    fn section() -> ShellSection {
        ShellSection {
            thickness_m: 0.2,
            e_pa: 3.0e10,
            poisson: 0.25,
            density_kgpm3: 2500.0,
            added_mass_kgpm2: 0.0,
        }
    }

    fn skewed() -> [Vector3<f64>; 4] {
        [
            Vector3::new(0.1, 0.0, 0.0),
            Vector3::new(2.0, 0.3, 0.0),
            Vector3::new(2.4, 1.9, 0.0),
            Vector3::new(-0.2, 1.4, 0.0),
        ]
    }

    #[test]
    fn rigid_motions_are_strain_free_in_any_orientation() {
        // A rotated, warped element with rotated node frames.
        let rot = nalgebra::Rotation3::from_euler_angles(0.4, -0.7, 1.1);
        let mut p = skewed();
        p[2].z = 0.05; // warped
        let p = p.map(|x| rot * x);
        let q = [0.0, 0.3, -0.5, 1.2]
            .map(|a: f64| *nalgebra::Rotation3::from_euler_angles(a, 0.2 * a, -a).matrix());
        let e = ShellElement::new(p, q, section()).unwrap();
        let (k, _) = e.matrices();
        for c in 0..6 {
            // Unit translation or rotation about the origin, in global axes.
            let mut w = Vector3::zeros();
            let mut tr = Vector3::zeros();
            if c < 3 {
                tr[c] = 1.0;
            } else {
                w[c - 3] = 1.0;
            }
            let mut u = SMatrix::<f64, 24, 1>::zeros();
            for i in 0..4 {
                let disp = q[i] * (tr + w.cross(&p[i]));
                let r = q[i] * w;
                for j in 0..3 {
                    u[6 * i + j] = disp[j];
                    u[6 * i + 3 + j] = r[j];
                }
            }
            let f = k * u;
            assert!(
                f.norm() < 1e-8 * k.norm(),
                "rigid mode {c}: {}",
                f.norm() / k.norm()
            );
        }
        assert!((k - k.transpose()).norm() < 1e-9 * k.norm());
        assert!(e.warping() > 0.0);
    }

    #[test]
    fn mass_carries_the_element_mass() {
        let q = [Matrix3::identity(); 4];
        let e = ShellElement::new(skewed(), q, section()).unwrap();
        let (_, m) = e.matrices();
        let mut u = SMatrix::<f64, 24, 1>::zeros();
        for i in 0..4 {
            u[6 * i + 2] = 1.0;
        }
        let total = (u.transpose() * m * u)[(0, 0)];
        let expect = section().mass_per_area() * e.area();
        assert!((total - expect).abs() < 1e-9 * expect);
        // The natural coordinates of a node and of the centroid.
        let (xi, eta) = e.natural(&skewed()[2]);
        assert!((xi - 1.0).abs() < 1e-12 && (eta - 1.0).abs() < 1e-12);
    }
}
