//! Mode types of a shell deck from the kinetic-energy split of each mode
//! (diagonal of the consistent mass, translations): per station, the
//! cross-section's rigid motion — vertical translation (vertical bending),
//! lateral translation, rotation about the longitudinal axis through the
//! mass centre (torsion) — fitted by mass-weighted least squares, the
//! longitudinal motion, and the rest (the section's distortion), which is
//! attributed to the part each node belongs to.
//!
//! Labels: the dominant global type (`vertical bending`, `torsion`,
//! `lateral`, `longitudinal`, `bending-torsion` when both exceed 30 %) when
//! the rigid-section motion carries at least half the energy; otherwise a
//! local mode named after the part with most of the distortion energy —
//! `local deck slab`, `local cantilever`, `local web`, `local bottom slab` —
//! or `distortion` when no part has half of it.

use crate::shell::deck::ShellDeck;
use crate::shell::model::{Part, FIXED};

/// Energy fractions of a mode.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ShellModeMix {
    /// Vertical translation of the sections.
    pub bending: f64,
    /// Rotation of the sections about the longitudinal axis.
    pub torsion: f64,
    /// Lateral translation.
    pub lateral: f64,
    /// Longitudinal motion.
    pub longitudinal: f64,
    /// Distortion, by part: deck slab, cantilever, web, bottom slab, other.
    pub local: [f64; 5],
}

impl ShellModeMix {
    /// The label.
    #[must_use]
    pub fn label(&self) -> String {
        let global = self.bending + self.torsion + self.lateral + self.longitudinal;
        let local: f64 = self.local.iter().sum();
        if global >= local {
            if self.bending > 0.3 && self.torsion > 0.3 {
                return "bending-torsion".into();
            }
            let c = [
                (self.bending, "vertical bending"),
                (self.torsion, "torsion"),
                (self.lateral, "lateral"),
                (self.longitudinal, "longitudinal"),
            ];
            return c
                .iter()
                .max_by(|a, b| a.0.total_cmp(&b.0))
                .map_or("mixed", |x| x.1)
                .into();
        }
        let names = [
            "local deck slab",
            "local cantilever",
            "local web",
            "local bottom slab",
            "distortion",
        ];
        let (i, v) = self
            .local
            .iter()
            .enumerate()
            .max_by(|a, b| a.1.total_cmp(b.1))
            .expect("five parts");
        if *v >= 0.5 * local {
            names[i].into()
        } else {
            "distortion".into()
        }
    }

    /// Classifies mode `phi` (free DOFs) of `deck` with the mass diagonal
    /// `m_diag` (free DOFs).
    #[must_use]
    pub fn of(deck: &ShellDeck, phi: &[f64], m_diag: &[f64]) -> Self {
        let m = &deck.model;
        let nn = m.nodes.len();
        // Part index of each node: the first shell that has it (deck first).
        let mut part = vec![4usize; nn];
        for s in &m.shells {
            let p = match s.part {
                Part::DeckSlab => 0,
                Part::Cantilever => 1,
                Part::Web => 2,
                Part::BottomSlab => 3,
                _ => 4,
            };
            for &n in &s.nodes {
                if part[n] == 4 || p < part[n] {
                    part[n] = p;
                }
            }
        }
        let ns = deck.stations_m.len();
        let mut by_station: Vec<Vec<usize>> = vec![Vec::new(); ns];
        for n in 0..nn {
            by_station[deck.node_station[n]].push(n);
        }
        let val = |n: usize, i: usize| -> (f64, f64) {
            match m.dof(n, i) {
                FIXED => (0.0, 0.0),
                f => (m_diag[f], phi[f]),
            }
        };
        let mut mix = Self::default();
        for nodes in &by_station {
            // Mass centre of the section (vertical DOF masses).
            let (mut ms, mut ys, mut zs) = (0.0, 0.0, 0.0);
            let frame_y = |n: usize| {
                // Offset across in the station frame: position · left normal.
                let q = m.frames[n];
                let p = m.nodes[n];
                q.row(1).transpose().dot(&p)
            };
            for &n in nodes {
                let (mm, _) = val(n, 2);
                ms += mm;
                ys += mm * frame_y(n);
                zs += mm * m.nodes[n].z;
            }
            if ms <= 0.0 {
                continue;
            }
            let (yc, zc) = (ys / ms, zs / ms);
            let (mut a, mut b, mut t, mut mr2, mut mv, mut ml) = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0);
            for &n in nodes {
                let (mz, wz) = val(n, 2);
                let (my, wy) = val(n, 1);
                let (dy, dz) = (frame_y(n) - yc, m.nodes[n].z - zc);
                a += mz * wz;
                b += my * wy;
                t += mz * dy * wz - my * dz * wy;
                mr2 += mz * dy * dy + my * dz * dz;
                mv += mz;
                ml += my;
            }
            let a = if mv > 0.0 { a / mv } else { 0.0 };
            let b = if ml > 0.0 { b / ml } else { 0.0 };
            let th = if mr2 > 0.0 { t / mr2 } else { 0.0 };
            mix.bending += mv * a * a;
            mix.lateral += ml * b * b;
            mix.torsion += th * th * mr2;
            for &n in nodes {
                let (mz, wz) = val(n, 2);
                let (my, wy) = val(n, 1);
                let (mx, wx) = val(n, 0);
                let (dy, dz) = (frame_y(n) - yc, m.nodes[n].z - zc);
                let rz = wz - a - th * dy;
                let ry = wy - b + th * dz;
                mix.longitudinal += mx * wx * wx;
                mix.local[part[n]] += mz * rz * rz + my * ry * ry;
            }
        }
        let total = mix.bending
            + mix.torsion
            + mix.lateral
            + mix.longitudinal
            + mix.local.iter().sum::<f64>();
        if total > 0.0 {
            mix.bending /= total;
            mix.torsion /= total;
            mix.lateral /= total;
            mix.longitudinal /= total;
            mix.local.iter_mut().for_each(|x| *x /= total);
        }
        mix
    }
}
