//! Rectangular plate models (the closed-form checks of the shell element):
//! an `a × b` plate in the global x–y plane meshed `nx × ny`, simply
//! supported or clamped on its edges, bending only or with membrane.

use nalgebra::{Matrix3, Vector3};

use crate::shell::element::ShellSection;
use crate::shell::model::{Part, ShellBuilder, ShellModel};

/// Edge condition of a plate test model.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Edges {
    /// "Hard" simple support: `w = 0` and the rotation about the edge normal
    /// (the rotation along the edge) `= 0` — Navier's (Kirchhoff) support.
    SimplySupported,
    /// `w = 0` and both rotations fixed.
    Clamped,
}

/// A rectangular plate: node `j · (nx + 1) + i` at `(i a/nx, j b/ny)`;
/// membrane DOFs (`u, v, θz`) restrained everywhere when `bending_only`.
#[must_use]
pub fn rectangular(
    a: f64,
    b: f64,
    nx: usize,
    ny: usize,
    section: ShellSection,
    edges: Edges,
    bending_only: bool,
) -> ShellModel {
    let mut m = ShellBuilder::default();
    for j in 0..=ny {
        for i in 0..=nx {
            let x = a * i as f64 / nx as f64;
            let y = b * j as f64 / ny as f64;
            m.node(Vector3::new(x, y, 0.0), Matrix3::identity());
        }
    }
    let id = |i: usize, j: usize| j * (nx + 1) + i;
    for j in 0..ny {
        for i in 0..nx {
            m.shell(
                [id(i, j), id(i + 1, j), id(i + 1, j + 1), id(i, j + 1)],
                section,
                Part::Plate,
            );
        }
    }
    for j in 0..=ny {
        for i in 0..=nx {
            let n = id(i, j);
            let x_edge = i == 0 || i == nx;
            let y_edge = j == 0 || j == ny;
            if x_edge || y_edge {
                m.restrain(n, 2, None);
                match edges {
                    Edges::Clamped => {
                        m.restrain(n, 3, None);
                        m.restrain(n, 4, None);
                    }
                    Edges::SimplySupported => {
                        // Edge along y (x = const): the rotation about y… is
                        // free; the rotation about x (along the edge) is 0.
                        if x_edge {
                            m.restrain(n, 3, None);
                        }
                        if y_edge {
                            m.restrain(n, 4, None);
                        }
                    }
                }
            }
            if bending_only {
                for d in [0, 1, 5] {
                    m.restrain(n, d, None);
                }
            }
        }
    }
    m.assemble()
}
