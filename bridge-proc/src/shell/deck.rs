//! A generated shell deck: the [`ShellModel`] plus the structured surfaces a
//! wheel or an output point is located on (the deck slab with its
//! cantilevers; the bottom slab of a box), the monitored lines and what the
//! responses are as linear functionals of the free-DOF displacement.
//!
//! A surface is a grid of node lines at lateral offsets × the common
//! stations; element `(j, k)` spans lines `j, j + 1` and stations `k, k + 1`
//! with its natural `ξ` along the stations and `η` across. A point
//! `(s, y)` maps to `ξ = 2 (s − s_k)/(s_{k+1} − s_k) − 1`, `η` likewise in
//! `y` — exact on a straight deck; on a curved one the flat elements are
//! chords of the arcs, `O(h²/R)` from the parametric point.

use nalgebra::Vector3;

use crate::shell::element::shape;
use crate::shell::model::{BeamKind, Part, ShellModel, FIXED};
use crate::solver::Functional;

/// A structured surface of shell elements.
#[derive(Clone, Debug)]
pub struct Surface {
    /// Lateral offsets of the node lines, m, ascending.
    pub lines_m: Vec<f64>,
    /// Node of line `j`, station `k`: `nodes[j · stations + k]`.
    pub nodes: Vec<usize>,
    /// Shell element of `(j, k)`: `elements[j · (stations − 1) + k]`.
    pub elements: Vec<usize>,
    /// Thickness of the plate, m (the surfaces are at ±t/2).
    pub thickness_m: f64,
}

/// Where a point falls on a surface.
#[derive(Clone, Copy, Debug)]
pub struct SurfacePoint {
    /// Shell element.
    pub element: usize,
    /// Natural coordinates.
    pub xi: f64,
    /// Natural coordinates.
    pub eta: f64,
    /// `dξ/ds`, 1/m.
    pub dxi_ds: f64,
}

/// The top-face horizontal motion weights of a surface point
/// ([`ShellDeck::in_plane_weights`]); on the stack (every contact, every
/// iteration).
#[derive(Clone, Copy, Debug)]
pub struct InPlaneWeights {
    /// Lateral displacement (+ left): `(dof, weight, ∂weight/∂s)`.
    pub lateral: [(usize, f64, f64); 8],
    /// Longitudinal displacement (+ along the stations).
    pub longitudinal: [(usize, f64, f64); 8],
    /// Rotation about the tangent (left side up): `(dof, weight)`.
    pub rotation: [(usize, f64); 4],
}

/// What kind of shell deck.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum DeckKind {
    /// A single-cell box girder.
    BoxGirder,
    /// A slab on frame girders.
    SlabOnGirder,
}

/// A generated shell deck.
#[derive(Clone, Debug)]
pub struct ShellDeck {
    /// The model.
    pub model: ShellModel,
    /// Kind.
    pub kind: DeckKind,
    /// Stations, m.
    pub stations_m: Vec<f64>,
    /// Support stations, m.
    pub supports_m: Vec<f64>,
    /// The deck slab and cantilevers.
    pub deck: Surface,
    /// The bottom slab of a box girder (its mid-surface `z`).
    pub bottom: Option<(Surface, f64)>,
    /// The monitored lines: webs' centroid (box: one line at 0) or girders.
    pub lines_m: Vec<f64>,
    /// Box: the deck lines of the web tops (section deflection).
    pub web_lines: Vec<usize>,
    /// Deck width, m.
    pub deck_width_m: f64,
    /// Radius, m.
    pub radius_m: Option<f64>,
    /// Target element size, m.
    pub element_size_m: f64,
    /// Height of the section centroid above the deck mid-surface, m (box).
    pub centroid_z_m: f64,
    /// Station index of every node.
    pub node_station: Vec<usize>,
    /// Slab on girders: the depth of each girder line's centroid below the slab, m.
    pub girder_depths: Vec<f64>,
}

impl Surface {
    /// Locates `(s, y)`; `None` outside the surface.
    #[must_use]
    pub fn locate(&self, stations: &[f64], s: f64, y: f64) -> Option<SurfacePoint> {
        let ns = stations.len();
        let (l0, l1) = (self.lines_m[0], *self.lines_m.last()?);
        if !(0.0..=stations[ns - 1]).contains(&s) || y < l0 - 1e-9 || y > l1 + 1e-9 {
            return None;
        }
        let k = stations.partition_point(|&x| x <= s).clamp(1, ns - 1) - 1;
        let nl = self.lines_m.len();
        let j = self.lines_m.partition_point(|&x| x <= y).clamp(1, nl - 1) - 1;
        let ds = stations[k + 1] - stations[k];
        let dy = self.lines_m[j + 1] - self.lines_m[j];
        let xi = (2.0 * (s - stations[k]) / ds - 1.0).clamp(-1.0, 1.0);
        let eta = (2.0 * (y - self.lines_m[j]) / dy - 1.0).clamp(-1.0, 1.0);
        Some(SurfacePoint {
            element: self.elements[j * (ns - 1) + k],
            xi,
            eta,
            dxi_ds: 2.0 / ds,
        })
    }

    /// The points an output point averages over: the elements meeting at
    /// `(s, y)` (one inside an element; two on an edge; four at a node).
    #[must_use]
    pub fn around(&self, stations: &[f64], s: f64, y: f64) -> Vec<SurfacePoint> {
        let eps = 1e-7;
        let mut out: Vec<SurfacePoint> = Vec::new();
        for (ds, dy) in [(-eps, -eps), (eps, -eps), (eps, eps), (-eps, eps)] {
            let Some(p) = self.locate(stations, s + ds, y + dy) else {
                continue;
            };
            if out.iter().all(|q| q.element != p.element) {
                // Re-evaluate at the point itself in that element.
                let mut p = p;
                let e = p.element;
                let q = self.locate_in(stations, e, s, y);
                (p.xi, p.eta) = q;
                out.push(p);
            }
        }
        out
    }

    /// Natural coordinates of `(s, y)` in element `e` of this surface.
    fn locate_in(&self, stations: &[f64], e: usize, s: f64, y: f64) -> (f64, f64) {
        let ns = stations.len();
        let idx = self
            .elements
            .iter()
            .position(|&x| x == e)
            .expect("own element");
        let (j, k) = (idx / (ns - 1), idx % (ns - 1));
        let ds = stations[k + 1] - stations[k];
        let dy = self.lines_m[j + 1] - self.lines_m[j];
        (
            (2.0 * (s - stations[k]) / ds - 1.0).clamp(-1.0, 1.0),
            (2.0 * (y - self.lines_m[j]) / dy - 1.0).clamp(-1.0, 1.0),
        )
    }
}

/// What a point on a shell surface reports.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Field {
    /// Vertical displacement, up positive (m).
    Vertical,
    /// Horizontal displacement across the deck (along the node frames' left
    /// normal) at the offset `z` from the mid-surface, left positive (m).
    Lateral,
    /// Normal strain along the deck (tangent).
    StrainLongitudinal,
    /// Normal strain across the deck.
    StrainTransverse,
    /// Plate moment per length bending the deck longitudinally, sagging positive (N·m/m).
    MomentLongitudinal,
    /// Plate moment per length bending the deck transversely, sagging positive (N·m/m).
    MomentTransverse,
}

impl ShellDeck {
    /// Station tangent (plan) at `s`.
    fn tangent(&self, s: f64) -> Vector3<f64> {
        match self.radius_m {
            None => Vector3::x(),
            Some(r) => Vector3::new((s / r).cos(), (s / r).sin(), 0.0),
        }
    }

    /// Vertical-displacement weights (free DOF, weight) and their `∂/∂s`
    /// weights at a surface point.
    #[must_use]
    pub fn vertical_weights(&self, p: &SurfacePoint) -> ([(usize, f64); 4], [f64; 4]) {
        let (n, dxi, _) = shape(p.xi, p.eta);
        let nodes = self.model.shells[p.element].nodes;
        let mut w = [(FIXED, 0.0); 4];
        let mut d = [0.0; 4];
        for i in 0..4 {
            w[i] = (self.model.dof(nodes[i], 2), n[i]);
            d[i] = dxi[i] * p.dxi_ds;
        }
        (w, d)
    }

    /// Weights of the deck slab's **top-face** horizontal motion at a
    /// surface point, by free DOF `(dof, weight, ∂weight/∂s)`: lateral
    /// (along the node frames' left normal) `u_y − (t/2) θ_x`, longitudinal
    /// (along the tangent) `u_x + (t/2) θ_y` — the wheel stands on the top
    /// face, `t/2` above the mid-surface the DOFs live on, so a horizontal
    /// force there also bends the slab (`θ × (t/2) e_z`), and loading and
    /// answering with the same weights does no spurious work — and the
    /// slab's rotation about the tangent `θ_x` (left side up). Restrained
    /// DOFs carry weight 0 on [`FIXED`].
    #[must_use]
    pub fn in_plane_weights(&self, p: &SurfacePoint) -> InPlaneWeights {
        let (n, dxi, _) = shape(p.xi, p.eta);
        let nodes = self.model.shells[p.element].nodes;
        let h = 0.5 * self.deck.thickness_m;
        let mut out = InPlaneWeights {
            lateral: [(FIXED, 0.0, 0.0); 8],
            longitudinal: [(FIXED, 0.0, 0.0); 8],
            rotation: [(FIXED, 0.0); 4],
        };
        for i in 0..4 {
            let (w, dw) = (n[i], dxi[i] * p.dxi_ds);
            let dof = |k: usize| self.model.dof(nodes[i], k);
            out.lateral[2 * i] = (dof(1), w, dw);
            out.lateral[2 * i + 1] = (dof(3), -h * w, -h * dw);
            out.longitudinal[2 * i] = (dof(0), w, dw);
            out.longitudinal[2 * i + 1] = (dof(4), h * w, h * dw);
            out.rotation[i] = (dof(3), w);
        }
        out
    }

    /// The functional of `field` at the surface points `at` (averaged),
    /// at the offset `z` from the mid-surface (along the element normal).
    #[must_use]
    pub fn functional(&self, at: &[SurfacePoint], field: Field, z: f64, s: f64) -> Functional {
        let mut f: Functional = Vec::new();
        let scale = 1.0 / at.len() as f64;
        let mut push = |d: usize, v: f64| {
            if d == FIXED || v == 0.0 {
                return;
            }
            match f.iter_mut().find(|e| e.0 == d) {
                Some(e) => e.1 += v,
                None => f.push((d, v)),
            }
        };
        let t = self.tangent(s);
        let across = Vector3::z().cross(&t);
        for p in at {
            match field {
                Field::Vertical => {
                    let (w, _) = self.vertical_weights(p);
                    for (d, v) in w {
                        push(d, scale * v);
                    }
                }
                Field::Lateral => {
                    // v + z βy with βy = −θx (the element's through-thickness
                    // kinematics in the node frame).
                    let (n, _, _) = shape(p.xi, p.eta);
                    let nodes = self.model.shells[p.element].nodes;
                    for i in 0..4 {
                        push(self.model.dof(nodes[i], 1), scale * n[i]);
                        push(self.model.dof(nodes[i], 3), -z * scale * n[i]);
                    }
                }
                _ => {
                    let e = &self.model.shells[p.element];
                    let dir = match field {
                        Field::StrainLongitudinal | Field::MomentLongitudinal => t,
                        _ => across,
                    };
                    let (strain, moment) = e.element.directional_rows(p.xi, p.eta, &dir, z);
                    let row = match field {
                        Field::StrainLongitudinal | Field::StrainTransverse => strain,
                        _ => moment,
                    };
                    for (d, v) in self.model.shell_functional(p.element, &row, scale) {
                        push(d, v);
                    }
                }
            }
        }
        f
    }

    /// Box: the section's vertical deflection at `s` (up positive): the mean
    /// of the web tops. Slab on girders: the girder line's.
    #[must_use]
    pub fn line_deflection(&self, line: usize, s: f64) -> Functional {
        let ys: Vec<f64> = match self.kind {
            DeckKind::BoxGirder => self
                .web_lines
                .iter()
                .map(|&j| self.deck.lines_m[j])
                .collect(),
            DeckKind::SlabOnGirder => vec![self.lines_m[line]],
        };
        let mut f: Functional = Vec::new();
        for y in &ys {
            if let Some(p) = self.deck.locate(&self.stations_m, s, *y) {
                for (d, v) in self.functional(&[p], Field::Vertical, 0.0, s) {
                    match f.iter_mut().find(|e| e.0 == d) {
                        Some(e) => e.1 += v / ys.len() as f64,
                        None => f.push((d, v / ys.len() as f64)),
                    }
                }
            }
        }
        f
    }

    /// The sagging moment at station `s`: box — of the whole cross-section
    /// (about its centroid, from the longitudinal membrane forces and plate
    /// moments of every plate cut there); slab on girders — of girder line
    /// `line`: its member's moment plus its axial force times the depth of
    /// its centroid, plus the slab's plate moment over the tributary width.
    #[must_use]
    pub fn line_moment(&self, line: usize, s: f64) -> Functional {
        let m = &self.model;
        let mut f: Functional = Vec::new();
        let mut push = |d: usize, v: f64| {
            if d == FIXED || v == 0.0 {
                return;
            }
            match f.iter_mut().find(|e| e.0 == d) {
                Some(e) => e.1 += v,
                None => f.push((d, v)),
            }
        };
        let ns = self.stations_m.len();
        let k = self
            .stations_m
            .partition_point(|&x| x <= s)
            .clamp(1, ns - 1)
            - 1;
        // Both sides of a node station are averaged.
        let at_node = self
            .stations_m
            .iter()
            .position(|&x| (x - s).abs() < 1e-9)
            .filter(|&i| i > 0 && i < ns - 1);
        let intervals: Vec<(usize, f64)> = match at_node {
            Some(i) => vec![(i - 1, 0.5), (i, 0.5)],
            None => vec![(k, 1.0)],
        };
        let t = self.tangent(s);
        let g = 1.0 / 3f64.sqrt();
        // Line intervals of a surface between offsets lo and hi.
        let strip = |surface: &Surface, lo: f64, hi: f64| -> Vec<usize> {
            (0..surface.lines_m.len() - 1)
                .filter(|&j| surface.lines_m[j + 1] > lo + 1e-9 && surface.lines_m[j] < hi - 1e-9)
                .collect()
        };
        for &(kk, wk) in &intervals {
            let xi = if at_node.is_some() {
                if kk + 1 == at_node.unwrap_or(0) {
                    1.0
                } else {
                    -1.0
                }
            } else {
                (2.0 * (s - self.stations_m[kk]) / (self.stations_m[kk + 1] - self.stations_m[kk])
                    - 1.0)
                    .clamp(-1.0, 1.0)
            };
            match self.kind {
                DeckKind::BoxGirder => {
                    for e in 0..m.shells.len() {
                        let sh = &m.shells[e];
                        if sh.part == Part::Diaphragm {
                            continue;
                        }
                        // Elements of this station interval: nodes at stations kk, kk+1.
                        let st0 = self.station_of(sh.nodes[0]);
                        let st1 = self.station_of(sh.nodes[1]);
                        if (st0, st1) != (kk, kk + 1) {
                            continue;
                        }
                        let el = &sh.element;
                        let sec = el.section;
                        let c = sec.e_pa * sec.thickness_m / (1.0 - sec.poisson * sec.poisson);
                        // Two Gauss points across (η), length of the cut.
                        for eta in [-g, g] {
                            let rows = el.strain_rows(xi, eta);
                            let (n, _, deta) = shape(xi, eta);
                            let pos: Vector3<f64> =
                                (0..4).map(|i| m.nodes[sh.nodes[i]] * n[i]).sum();
                            let dpos: Vector3<f64> =
                                (0..4).map(|i| m.nodes[sh.nodes[i]] * deta[i]).sum();
                            let width = dpos.norm(); // |∂x/∂η| · 1 (weight 1 of 2)
                            let lever = pos.z - self.centroid_z_m;
                            // Local e1 is the element's longitudinal axis.
                            let cos = (el.axes.row(0).transpose()).dot(&t).abs();
                            let nu = sec.poisson;
                            for kdof in 0..24 {
                                let nx = c * (rows[0][kdof] + nu * rows[1][kdof]) * cos;
                                let mx = -sec.bending_rigidity()
                                    * (rows[3][kdof] + nu * rows[4][kdof])
                                    * el.axes[(2, 2)];
                                let v = wk * width * (-nx * lever + mx);
                                if v != 0.0 {
                                    push(m.dof(sh.nodes[kdof / 6], kdof % 6), v);
                                }
                            }
                        }
                    }
                }
                DeckKind::SlabOnGirder => {
                    // The girder member of this interval.
                    let gl = self.lines_m[line];
                    for b in &m.beams {
                        if b.kind != BeamKind::Girder(line) {
                            continue;
                        }
                        if self.station_of(b.nodes[0]) != kk {
                            continue;
                        }
                        let l = b.placed.length;
                        let (_, _, ddn) = crate::beam::hermite(0.5 * (xi + 1.0), l);
                        let depth = self.girder_depth(line);
                        for kdof in 0..12 {
                            // Local DOFs from nodal: row kdof of T.
                            let tcol = |r: usize| b.placed.t[(r, kdof)];
                            let curv = ddn[0] * tcol(2) - ddn[1] * tcol(4) + ddn[2] * tcol(8)
                                - ddn[3] * tcol(10);
                            let axial = (tcol(6) - tcol(0)) / l;
                            let v = wk * (b.props.ei_vertical * curv + b.props.ea * axial * depth);
                            if v != 0.0 {
                                push(m.dof(b.nodes[kdof / 6], kdof % 6), v);
                            }
                        }
                    }
                    // The slab's plate moment over the tributary width.
                    let (lo, hi) = self.tributary(line);
                    let _ = gl;
                    for j in strip(&self.deck, lo, hi) {
                        let e = self.deck.elements[j * (ns - 1) + kk];
                        let el = &m.shells[e].element;
                        let (y0, y1) = (self.deck.lines_m[j], self.deck.lines_m[j + 1]);
                        // Part of the element inside [lo, hi], two Gauss points.
                        let (a, bnd) = (y0.max(lo), y1.min(hi));
                        if bnd <= a {
                            continue;
                        }
                        for gp in [-g, g] {
                            let y = 0.5 * (a + bnd) + 0.5 * (bnd - a) * gp;
                            let eta = 2.0 * (y - y0) / (y1 - y0) - 1.0;
                            let (_, mrow) = el.directional_rows(xi, eta, &t, 0.0);
                            for (d, v) in m.shell_functional(e, &mrow, wk * 0.5 * (bnd - a)) {
                                push(d, v);
                            }
                        }
                    }
                }
            }
        }
        f
    }

    /// Station index of a node.
    #[must_use]
    pub fn station_of(&self, node: usize) -> usize {
        self.node_station[node]
    }

    /// Depth of girder `line`'s centroid below the slab, m.
    fn girder_depth(&self, line: usize) -> f64 {
        self.girder_depths.get(line).copied().unwrap_or(0.0)
    }

    /// Tributary width of girder line `line`: halfway to the neighbours (the
    /// deck edges outside the outer girders).
    fn tributary(&self, line: usize) -> (f64, f64) {
        let l = &self.lines_m;
        let lo = if line == 0 {
            -self.deck_width_m / 2.0
        } else {
            0.5 * (l[line - 1] + l[line])
        };
        let hi = if line + 1 == l.len() {
            self.deck_width_m / 2.0
        } else {
            0.5 * (l[line] + l[line + 1])
        };
        (lo, hi)
    }
}
