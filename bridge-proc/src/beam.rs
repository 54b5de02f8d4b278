//! Euler–Bernoulli beam finite elements (2-node Hermite cubics, consistent mass).
//!
//! DOFs per node: deflection `w` (m, downward positive) and slope `θ = dw/dx`.
//! Supports fix `w` only (the beam carries no axial load, so "pinned" and
//! "roller" coincide in the vertical plane). Matrices are dense over the free
//! DOFs; the models of this crate are small (hundreds of DOFs).

use crate::params::BridgeParams;
use nalgebra::DMatrix;

/// Value, slope and curvature of a field at a point.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct PointField {
    /// w, m.
    pub value: f64,
    /// dw/dx.
    pub slope: f64,
    /// d²w/dx², 1/m.
    pub curvature: f64,
}

/// Where a point falls on the mesh: the element, its local coordinate and the
/// four free-DOF indices with their Hermite weights.
#[derive(Clone, Copy, Debug)]
pub struct Locator {
    /// Free-DOF index of (w1, θ1, w2, θ2), `usize::MAX` where constrained.
    pub dofs: [usize; 4],
    /// Shape functions N.
    pub n: [f64; 4],
    /// dN/dx.
    pub dn: [f64; 4],
    /// d²N/dx².
    pub ddn: [f64; 4],
}

/// Constrained-DOF marker in [`Locator::dofs`].
pub const FIXED: usize = usize::MAX;

impl Locator {
    /// Interpolates a free-DOF vector at this point.
    #[inline]
    #[must_use]
    pub fn field(&self, u: &[f64]) -> PointField {
        let mut f = PointField::default();
        for k in 0..4 {
            let d = self.dofs[k];
            if d != FIXED {
                f.value += self.n[k] * u[d];
                f.slope += self.dn[k] * u[d];
                f.curvature += self.ddn[k] * u[d];
            }
        }
        f
    }
}

/// A meshed beam: node positions, free-DOF numbering, K and M.
#[derive(Clone, Debug)]
pub struct BeamModel {
    /// Node x positions, m.
    pub nodes_x: Vec<f64>,
    /// Support x positions, m.
    pub supports_x: Vec<f64>,
    /// Global DOF (2·node + {0: w, 1: θ}) → free index, or `FIXED`.
    pub free_index: Vec<usize>,
    /// Number of free DOFs.
    pub n_free: usize,
    /// Flexural rigidity, N·m².
    pub ei: f64,
    /// Mass per length, kg/m.
    pub mass_per_length: f64,
    /// Stiffness over free DOFs, N/m.
    pub k: DMatrix<f64>,
    /// Consistent mass over free DOFs, kg.
    pub m: DMatrix<f64>,
    /// Per support: `(free dof, K entry)` of its eliminated deflection row.
    pub reaction_rows: Vec<Vec<(usize, f64)>>,
}

impl BeamModel {
    /// Meshes and assembles the beam. Parameters must have passed validation.
    #[must_use]
    pub fn new(p: &BridgeParams) -> Self {
        let (nodes_x, support_nodes) = span_stations(&p.spans, p.elements_per_span);
        let supports_x: Vec<f64> = support_nodes.iter().map(|&k| nodes_x[k]).collect();
        let n_nodes = nodes_x.len();
        let mut free_index = vec![FIXED; 2 * n_nodes];
        let mut n_free = 0;
        for (g, slot) in free_index.iter_mut().enumerate() {
            let node = g / 2;
            let is_w = g % 2 == 0;
            if is_w && support_nodes.contains(&node) {
                continue;
            }
            *slot = n_free;
            n_free += 1;
        }
        let mut k = DMatrix::zeros(n_free, n_free);
        let mut m = DMatrix::zeros(n_free, n_free);
        let mut reaction_rows = vec![Vec::new(); support_nodes.len()];
        let ei = p.flexural_rigidity;
        let mu = p.mass_per_length;
        for e in 0..n_nodes - 1 {
            let l = nodes_x[e + 1] - nodes_x[e];
            let ke = element_stiffness(ei, l);
            let me = element_mass(mu, l);
            let g = [2 * e, 2 * e + 1, 2 * e + 2, 2 * e + 3];
            for a in 0..4 {
                let fa = free_index[g[a]];
                if fa == FIXED {
                    let support = support_nodes.iter().position(|&n| n == g[a] / 2);
                    for b in 0..4 {
                        let fb = free_index[g[b]];
                        if let (Some(s), true) = (support, fb != FIXED) {
                            reaction_rows[s].push((fb, ke[a][b]));
                        }
                    }
                    continue;
                }
                for b in 0..4 {
                    let fb = free_index[g[b]];
                    if fb == FIXED {
                        continue;
                    }
                    k[(fa, fb)] += ke[a][b];
                    m[(fa, fb)] += me[a][b];
                }
            }
        }
        Self {
            nodes_x,
            supports_x,
            free_index,
            n_free,
            ei,
            mass_per_length: mu,
            k,
            m,
            reaction_rows,
        }
    }

    /// Upward reaction of each support, N (the elastic bearing force).
    #[must_use]
    pub fn reactions(&self, u: &[f64]) -> Vec<f64> {
        // K u = F over all DOFs; at a support row F is the support's force on
        // the beam in the downward (w) direction, so the upward reaction is −F.
        self.reaction_rows
            .iter()
            .map(|row| -row.iter().map(|&(j, kv)| kv * u[j]).sum::<f64>())
            .collect()
    }

    /// Total length, m.
    #[must_use]
    pub fn length(&self) -> f64 {
        *self.nodes_x.last().expect("at least two nodes")
    }

    /// Locates `x` on the mesh; `None` off the bridge (x < 0 or x > L).
    #[must_use]
    pub fn locate(&self, x: f64) -> Option<Locator> {
        let len = self.length();
        if !(0.0..=len).contains(&x) {
            return None;
        }
        // Element e spans [nodes_x[e], nodes_x[e+1]].
        let e = match self.nodes_x.partition_point(|&nx| nx <= x) {
            0 => 0,
            i => (i - 1).min(self.nodes_x.len() - 2),
        };
        let x1 = self.nodes_x[e];
        let l = self.nodes_x[e + 1] - x1;
        let xi = ((x - x1) / l).clamp(0.0, 1.0);
        let (n, dn, ddn) = hermite(xi, l);
        let dofs = [2 * e, 2 * e + 1, 2 * e + 2, 2 * e + 3].map(|g| self.free_index[g]);
        Some(Locator { dofs, n, dn, ddn })
    }

    /// Curvature at `x` averaged over the elements meeting there (a node
    /// under a point load has a kink; the average is the usual nodal recovery).
    #[must_use]
    pub fn curvature_at(&self, u: &[f64], x: f64) -> f64 {
        let Some(loc) = self.locate(x) else {
            return 0.0;
        };
        let here = loc.field(u).curvature;
        // Is x (within round-off) an interior node? Then average with the left element.
        let i = self.nodes_x.partition_point(|&nx| nx < x - 1e-9);
        if i > 0 && i < self.nodes_x.len() - 1 && (self.nodes_x[i] - x).abs() < 1e-9 {
            let e = i - 1;
            let l = self.nodes_x[e + 1] - self.nodes_x[e];
            let (_, _, ddn) = hermite(1.0, l);
            let dofs = [2 * e, 2 * e + 1, 2 * e + 2, 2 * e + 3].map(|g| self.free_index[g]);
            let left: f64 = (0..4)
                .filter(|&k| dofs[k] != FIXED)
                .map(|k| ddn[k] * u[dofs[k]])
                .sum();
            let (_, _, ddn_r) = hermite(0.0, self.nodes_x[i + 1] - self.nodes_x[i]);
            let dofs_r = [2 * i, 2 * i + 1, 2 * i + 2, 2 * i + 3].map(|g| self.free_index[g]);
            let right: f64 = (0..4)
                .filter(|&k| dofs_r[k] != FIXED)
                .map(|k| ddn_r[k] * u[dofs_r[k]])
                .sum();
            return 0.5 * (left + right);
        }
        here
    }

    /// Sagging bending moment at `x`, N·m: `M = −EI d²w/dx²` with `w` downward.
    #[must_use]
    pub fn moment_at(&self, u: &[f64], x: f64) -> f64 {
        -self.ei * self.curvature_at(u, x)
    }

    /// Adds the consistent nodal loads of a downward point force `f` (N) at `x`
    /// to `rhs`; ignored off the bridge.
    pub fn add_point_load(&self, rhs: &mut [f64], x: f64, f: f64) {
        if let Some(loc) = self.locate(x) {
            for k in 0..4 {
                if loc.dofs[k] != FIXED {
                    rhs[loc.dofs[k]] += f * loc.n[k];
                }
            }
        }
    }
}

/// Stations of `ne` equal elements per span and the indices of the support
/// stations (the span ends). Positions are computed from each span's start,
/// not by accumulating increments, so supports sit exactly at the span ends.
#[must_use]
pub fn span_stations(spans: &[f64], ne: usize) -> (Vec<f64>, Vec<usize>) {
    span_stations_by(spans, |_| ne)
}

/// As [`span_stations`], with `elements(span)` equal elements in each span
/// (the shell decks: as many as keep elements no longer than the mesh size).
#[must_use]
pub fn span_stations_by(spans: &[f64], elements: impl Fn(f64) -> usize) -> (Vec<f64>, Vec<usize>) {
    let mut stations = vec![0.0];
    let mut supports = vec![0usize];
    let mut x0 = 0.0;
    for &span in spans {
        let ne = elements(span);
        for e in 1..=ne {
            stations.push(if e == ne {
                x0 + span
            } else {
                x0 + span * e as f64 / ne as f64
            });
        }
        x0 += span;
        supports.push(stations.len() - 1);
    }
    (stations, supports)
}

/// Hermite cubic shape functions on an element of length `l` at `ξ ∈ [0, 1]`:
/// N, dN/dx, d²N/dx² for (w1, θ1, w2, θ2).
#[must_use]
pub fn hermite(xi: f64, l: f64) -> ([f64; 4], [f64; 4], [f64; 4]) {
    let x2 = xi * xi;
    let x3 = x2 * xi;
    let n = [
        1.0 - 3.0 * x2 + 2.0 * x3,
        l * (xi - 2.0 * x2 + x3),
        3.0 * x2 - 2.0 * x3,
        l * (x3 - x2),
    ];
    let dn = [
        (-6.0 * xi + 6.0 * x2) / l,
        1.0 - 4.0 * xi + 3.0 * x2,
        (6.0 * xi - 6.0 * x2) / l,
        -2.0 * xi + 3.0 * x2,
    ];
    let ddn = [
        (-6.0 + 12.0 * xi) / (l * l),
        (-4.0 + 6.0 * xi) / l,
        (6.0 - 12.0 * xi) / (l * l),
        (-2.0 + 6.0 * xi) / l,
    ];
    (n, dn, ddn)
}

/// Element stiffness of a Hermite beam element.
#[must_use]
pub fn element_stiffness(ei: f64, l: f64) -> [[f64; 4]; 4] {
    let c = ei / (l * l * l);
    let (l1, l2) = (l, l * l);
    [
        [12.0 * c, 6.0 * l1 * c, -12.0 * c, 6.0 * l1 * c],
        [6.0 * l1 * c, 4.0 * l2 * c, -6.0 * l1 * c, 2.0 * l2 * c],
        [-12.0 * c, -6.0 * l1 * c, 12.0 * c, -6.0 * l1 * c],
        [6.0 * l1 * c, 2.0 * l2 * c, -6.0 * l1 * c, 4.0 * l2 * c],
    ]
}

/// Consistent mass of a Hermite beam element.
#[must_use]
pub fn element_mass(mu: f64, l: f64) -> [[f64; 4]; 4] {
    let c = mu * l / 420.0;
    let (l1, l2) = (l, l * l);
    [
        [156.0 * c, 22.0 * l1 * c, 54.0 * c, -13.0 * l1 * c],
        [22.0 * l1 * c, 4.0 * l2 * c, 13.0 * l1 * c, -3.0 * l2 * c],
        [54.0 * c, 13.0 * l1 * c, 156.0 * c, -22.0 * l1 * c],
        [-13.0 * l1 * c, -3.0 * l2 * c, -22.0 * l1 * c, 4.0 * l2 * c],
    ]
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::params::BridgeSolver;

    fn params(spans: Vec<f64>, ne: usize) -> BridgeParams {
        BridgeParams {
            spans,
            flexural_rigidity: 2.0e9,
            mass_per_length: 1000.0,
            damping_ratio: 0.0,
            elements_per_span: ne,
            solver: BridgeSolver::Static,
            modes: 4,
            static_correction: true,
            ..BridgeParams::default()
        }
    }

    #[test]
    fn mass_matrix_carries_total_mass() {
        // Rigid translation r (w = 1, θ = 0 everywhere, supports included):
        // rᵀ M r = m L. Check on the unconstrained element sum.
        let (mu, l) = (1000.0, 2.5);
        let me = element_mass(mu, l);
        let r = [1.0, 0.0, 1.0, 0.0];
        let total: f64 = (0..4)
            .flat_map(|a| (0..4).map(move |b| (a, b)))
            .map(|(a, b)| r[a] * me[a][b] * r[b])
            .sum();
        assert!((total - mu * l).abs() < 1e-9);
    }

    #[test]
    fn shape_functions_partition_unity_and_interpolate_linear_field() {
        let l = 3.0;
        for &xi in &[0.0, 0.2, 0.5, 0.9, 1.0] {
            let (n, dn, ddn) = hermite(xi, l);
            // w(x) = a + b x with nodal values a, a + b l and slopes b.
            let (a, b) = (0.3, -0.7);
            let u = [a, b, a + b * l, b];
            let w: f64 = (0..4).map(|k| n[k] * u[k]).sum();
            let s: f64 = (0..4).map(|k| dn[k] * u[k]).sum();
            let c: f64 = (0..4).map(|k| ddn[k] * u[k]).sum();
            assert!((w - (a + b * xi * l)).abs() < 1e-12);
            assert!((s - b).abs() < 1e-12);
            assert!(c.abs() < 1e-12);
        }
    }

    #[test]
    fn locate_handles_ends_and_nodes() {
        let b = BeamModel::new(&params(vec![10.0, 10.0], 4));
        assert!(b.locate(-0.01).is_none());
        assert!(b.locate(20.01).is_none());
        assert!(b.locate(0.0).is_some());
        assert!(b.locate(20.0).is_some());
        assert_eq!(b.supports_x, vec![0.0, 10.0, 20.0]);
        // 9 nodes, 18 DOFs, 3 supports fixed.
        assert_eq!(b.n_free, 15);
    }
}
