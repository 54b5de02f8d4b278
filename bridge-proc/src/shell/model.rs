//! An assembled shell model: nodes with frames, shell elements, frame
//! members (girders, diaphragms, line masses) with rigid offsets, restraints,
//! and `K`, `M` on one sparse pattern over the free DOFs.
//!
//! Nodal DOFs are `u_1, u_2, u_3, θ_1, θ_2, θ_3` in the node's frame (rows of
//! [`ShellModel::frames`] = the frame's axes in global coordinates); the
//! generators use (tangent, left normal, up) frames, so the deck's vertical
//! displacement is DOF 2 of a deck node.

use nalgebra::{Matrix3, Vector3};

use crate::frame::{MemberProperties, PlacedMember};
use crate::shell::element::{ShellElement, ShellSection};
use crate::sparse::{Pattern, SparseSystem};

/// Constrained-DOF marker.
pub const FIXED: usize = usize::MAX;

/// Which part of a bridge a shell element belongs to (outputs, mode labels).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Part {
    /// The deck slab between the outer webs or girders.
    DeckSlab,
    /// A deck cantilever (outside the outer webs or girders).
    Cantilever,
    /// A web of a box girder.
    Web,
    /// The bottom slab of a box girder.
    BottomSlab,
    /// A diaphragm.
    Diaphragm,
    /// A plate of a test model.
    Plate,
}

impl Part {
    /// A readable name (mode labels).
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Part::DeckSlab => "deck slab",
            Part::Cantilever => "cantilever",
            Part::Web => "web",
            Part::BottomSlab => "bottom slab",
            Part::Diaphragm => "diaphragm",
            Part::Plate => "plate",
        }
    }
}

/// A shell element of the model.
#[derive(Clone, Debug)]
pub struct Shell {
    /// Nodes (counter-clockwise about the element normal).
    pub nodes: [usize; 4],
    /// The placed element.
    pub element: ShellElement,
    /// Its part.
    pub part: Part,
}

/// What a frame member represents.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum BeamKind {
    /// A longitudinal girder on line `g`.
    Girder(usize),
    /// A cross-beam or diaphragm.
    CrossBeam,
    /// A mass-only member (barrier, kerb, services).
    LineMass,
}

/// A frame member of the model.
#[derive(Clone, Debug)]
pub struct Beam {
    /// End nodes.
    pub nodes: [usize; 2],
    /// Placement (length, transformation with rigid offsets).
    pub placed: PlacedMember,
    /// Rigidities and inertia.
    pub props: MemberProperties,
    /// What it is.
    pub kind: BeamKind,
}

/// A model under construction.
#[derive(Clone, Debug, Default)]
pub struct ShellBuilder {
    /// Node positions, m.
    pub nodes: Vec<Vector3<f64>>,
    /// Node frames (rows = axes in global coordinates).
    pub frames: Vec<Matrix3<f64>>,
    /// Shell elements.
    pub shells: Vec<Shell>,
    /// Frame members.
    pub beams: Vec<Beam>,
    /// Restrained node DOFs `6 · node + i` and, for a vertical bearing, the
    /// support line whose reaction it contributes to.
    pub restraints: Vec<(usize, Option<usize>)>,
    /// Elements that could not be placed (degenerate), by their nodes.
    pub degenerate: Vec<[usize; 4]>,
}

impl ShellBuilder {
    /// Adds a node; returns its index.
    pub fn node(&mut self, x: Vector3<f64>, frame: Matrix3<f64>) -> usize {
        self.nodes.push(x);
        self.frames.push(frame);
        self.nodes.len() - 1
    }

    /// Adds a shell element on four nodes (counter-clockwise about the
    /// intended normal).
    pub fn shell(&mut self, nodes: [usize; 4], section: ShellSection, part: Part) {
        let p = nodes.map(|n| self.nodes[n]);
        let q = nodes.map(|n| self.frames[n]);
        match ShellElement::new(p, q, section) {
            Some(element) => self.shells.push(Shell {
                nodes,
                element,
                part,
            }),
            None => self.degenerate.push(nodes),
        }
    }

    /// Adds a frame member between nodes `a`, `b` with rigid offsets `ea`,
    /// `eb` (global vectors from each node to the member's end).
    pub fn beam(
        &mut self,
        a: usize,
        b: usize,
        ea: Vector3<f64>,
        eb: Vector3<f64>,
        props: MemberProperties,
        kind: BeamKind,
    ) {
        let placed = PlacedMember::new(
            &self.nodes[a],
            &self.nodes[b],
            &ea,
            &eb,
            &self.frames[a],
            &self.frames[b],
        );
        self.beams.push(Beam {
            nodes: [a, b],
            placed,
            props,
            kind,
        });
    }

    /// Restrains DOF `i` (node frame) of `node`; `line` names the support
    /// line of a vertical bearing (its reaction is reported).
    pub fn restrain(&mut self, node: usize, i: usize, line: Option<usize>) {
        self.restraints.push((6 * node + i, line));
    }

    /// Numbers the free DOFs and assembles `K`, `M`.
    #[must_use]
    pub fn assemble(self) -> ShellModel {
        let nn = self.nodes.len();
        let mut line_of = vec![None; 6 * nn];
        let mut fixed = vec![false; 6 * nn];
        let mut lines = 0;
        for &(d, line) in &self.restraints {
            fixed[d] = true;
            if let Some(l) = line {
                line_of[d] = Some(l);
                lines = lines.max(l + 1);
            }
        }
        let mut free_index = vec![FIXED; 6 * nn];
        let mut n_free = 0;
        for d in 0..6 * nn {
            if !fixed[d] {
                free_index[d] = n_free;
                n_free += 1;
            }
        }
        let shell_dofs =
            |s: &Shell| -> [usize; 24] { std::array::from_fn(|k| 6 * s.nodes[k / 6] + k % 6) };
        let beam_dofs =
            |b: &Beam| -> [usize; 12] { std::array::from_fn(|k| 6 * b.nodes[k / 6] + k % 6) };
        let free = |d: usize| free_index[d];
        let lists: Vec<Vec<usize>> = self
            .shells
            .iter()
            .map(|s| shell_dofs(s).map(free).to_vec())
            .chain(self.beams.iter().map(|b| beam_dofs(b).map(free).to_vec()))
            .collect();
        let pattern = Pattern::from_elements(n_free, lists.iter().map(Vec::as_slice));
        let mut k = vec![0.0; pattern.nnz()];
        let mut m = vec![0.0; pattern.nnz()];
        let mut reaction_rows: Vec<Vec<(usize, f64)>> = vec![Vec::new(); lines];
        let mut scatter =
            |dofs: &[usize], ke: &dyn Fn(usize, usize) -> f64, me: &dyn Fn(usize, usize) -> f64| {
                for (a, &da) in dofs.iter().enumerate() {
                    let fa = free_index[da];
                    for (b, &db) in dofs.iter().enumerate() {
                        let fb = free_index[db];
                        if fb == FIXED {
                            continue;
                        }
                        if fa == FIXED {
                            if let Some(l) = line_of[da] {
                                let v = ke(a, b);
                                if v != 0.0 {
                                    reaction_rows[l].push((fb, v));
                                }
                            }
                            continue;
                        }
                        let p = pattern.position(fa, fb).expect("in the pattern");
                        k[p] += ke(a, b);
                        m[p] += me(a, b);
                    }
                }
            };
        for s in &self.shells {
            let (ke, me) = s.element.matrices();
            scatter(&shell_dofs(s), &|a, b| ke[(a, b)], &|a, b| me[(a, b)]);
        }
        for b in &self.beams {
            let (ke, me) = b.placed.matrices(&b.props);
            scatter(&beam_dofs(b), &|i, j| ke[(i, j)], &|i, j| me[(i, j)]);
        }
        ShellModel {
            nodes: self.nodes,
            frames: self.frames,
            shells: self.shells,
            beams: self.beams,
            free_index,
            n_free,
            system: SparseSystem::new(n_free, std::sync::Arc::new(pattern), k, m),
            reaction_rows,
            degenerate: self.degenerate,
        }
    }
}

/// An assembled shell model.
#[derive(Clone, Debug)]
pub struct ShellModel {
    /// Node positions, m.
    pub nodes: Vec<Vector3<f64>>,
    /// Node frames.
    pub frames: Vec<Matrix3<f64>>,
    /// Shell elements.
    pub shells: Vec<Shell>,
    /// Frame members.
    pub beams: Vec<Beam>,
    /// Node DOF → free index, or [`FIXED`].
    pub free_index: Vec<usize>,
    /// Free DOFs.
    pub n_free: usize,
    /// `K`, `M` over the free DOFs.
    pub system: SparseSystem,
    /// Per support line: `(free dof, K entry)` of its vertical bearing rows
    /// (`R = Σ K_rf u_f`, the upward reaction, N).
    pub reaction_rows: Vec<Vec<(usize, f64)>>,
    /// Elements that could not be placed.
    pub degenerate: Vec<[usize; 4]>,
}

impl ShellModel {
    /// Free index of node DOF `6 · node + i`.
    #[inline]
    #[must_use]
    pub fn dof(&self, node: usize, i: usize) -> usize {
        self.free_index[6 * node + i]
    }

    /// A row over an element's 24 nodal DOFs as a sparse functional over the
    /// free DOFs (restrained DOFs dropped).
    #[must_use]
    pub fn shell_functional(&self, e: usize, row: &[f64; 24], scale: f64) -> Vec<(usize, f64)> {
        let s = &self.shells[e];
        (0..24)
            .filter(|&k| row[k] != 0.0)
            .filter_map(|k| {
                let f = self.dof(s.nodes[k / 6], k % 6);
                (f != FIXED).then_some((f, scale * row[k]))
            })
            .collect()
    }

    /// The upward support reactions of a free-DOF displacement, N.
    #[must_use]
    pub fn reactions(&self, u: &[f64]) -> Vec<f64> {
        self.reaction_rows
            .iter()
            .map(|row| row.iter().map(|&(f, k)| k * u[f]).sum())
            .collect()
    }

    /// Total mass of the model (translation along global z), kg.
    #[must_use]
    pub fn vertical_mass(&self) -> f64 {
        let mut r = vec![0.0; self.n_free];
        for n in 0..self.nodes.len() {
            let up = Vector3::z();
            let local = self.frames[n] * up;
            for i in 0..3 {
                let f = self.dof(n, i);
                if f != FIXED {
                    r[f] = local[i];
                }
            }
        }
        let mut mr = vec![0.0; self.n_free];
        self.system.m_mul_add(1.0, &r, &mut mr);
        r.iter().zip(&mr).map(|(a, b)| a * b).sum()
    }
}
