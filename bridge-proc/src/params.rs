//! Bridge model parameters: the `[bridge]` table of a scenario.
//!
//! The bridge partition owns these types and their validation; the
//! orchestrator passes the raw `[bridge]` table and shows the errors, which
//! name the dotted key and the allowed range. Every quantity is SI.

use interfaces::{Checker, ParamError};
use serde::{Deserialize, Serialize};

use crate::grillage::params::GrillageParams;

/// Which bridge model `[bridge]` describes.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum BridgeKind {
    /// The planar Euler–Bernoulli beam (`flexural_rigidity`, `mass_per_length`).
    #[default]
    Beam,
    /// A 3-D grillage of frame members (`[bridge.grillage]`).
    Grillage,
    /// Modes computed elsewhere (ANSYS, ABAQUS, SAP2000, OpenSees, or `vbi modes --export`),
    /// read from `modal_file`.
    ImportedModes,
    /// A single-cell box girder of shell elements (`[bridge.box_girder]`).
    BoxGirder,
    /// A shell deck slab on frame girders (`[bridge.slab_on_girder]`).
    SlabOnGirder,
}

impl BridgeKind {
    /// Whether the model is a shell deck.
    #[must_use]
    pub fn is_shell(self) -> bool {
        matches!(self, BridgeKind::BoxGirder | BridgeKind::SlabOnGirder)
    }
}

/// Time integration of the bridge.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum BridgeSolver {
    /// Modal superposition with `modes` modes (modal damping = damping ratio).
    #[default]
    Modal,
    /// Newmark average acceleration on the full FE system, Rayleigh damping on modes 1–2.
    Direct,
    /// Quasi-static: a static solve at every step (the crawl-speed reference).
    Static,
}

fn default_elements_per_span() -> usize {
    40
}
fn default_modes() -> usize {
    20
}

/// `[bridge]`: an Euler–Bernoulli beam, one span (simply supported) or several
/// (continuous: pinned at the first support, rollers at the others).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BridgeParams {
    /// `beam` (default) | `grillage` | `imported-modes`.
    #[serde(default)]
    pub model: BridgeKind,
    /// Span lengths, m, left to right.
    pub spans: Vec<f64>,
    /// Beam: flexural rigidity EI, N·m².
    #[serde(default)]
    pub flexural_rigidity: f64,
    /// Beam: mass per unit length, kg/m.
    #[serde(default)]
    pub mass_per_length: f64,
    /// Grillage: girders, slab, cross-beams, curvature, bearings.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub grillage: Option<GrillageParams>,
    /// Box girder: the cross-section, material and masses.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub box_girder: Option<crate::shell::params::BoxGirderParams>,
    /// Slab on girders: the slab, girders, cross-beams and masses.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub slab_on_girder: Option<crate::shell::params::SlabOnGirderParams>,
    /// Shell decks: element size and modal cut-off (defaults if absent).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub shell: Option<crate::shell::params::ShellMeshParams>,
    /// Imported modes: the modal model file (`.json` or `.csv`, layout in
    /// bridge-proc's `imported` module), relative to the scenario file.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub modal_file: Option<String>,
    /// Damping ratio (fraction of critical), e.g. 0.02.
    #[serde(default)]
    pub damping_ratio: f64,
    /// Beam elements per span.
    #[serde(default = "default_elements_per_span")]
    pub elements_per_span: usize,
    /// `modal` | `direct` | `static`.
    #[serde(default)]
    pub solver: BridgeSolver,
    /// Number of modes for the modal solver.
    #[serde(default = "default_modes")]
    pub modes: usize,
    /// Modal solver: add the quasi-static response of the truncated modes
    /// (mode-acceleration / residual-flexibility correction). Makes bending
    /// moments under concentrated wheel loads converge with few modes.
    #[serde(default = "default_true")]
    pub static_correction: bool,
}

fn default_true() -> bool {
    true
}

impl Default for BridgeParams {
    /// No spans; the serde defaults of every optional key (a base for struct
    /// update syntax, not a valid bridge).
    fn default() -> Self {
        Self {
            model: BridgeKind::Beam,
            spans: Vec::new(),
            flexural_rigidity: 0.0,
            mass_per_length: 0.0,
            grillage: None,
            box_girder: None,
            slab_on_girder: None,
            shell: None,
            modal_file: None,
            damping_ratio: 0.0,
            elements_per_span: default_elements_per_span(),
            solver: BridgeSolver::Modal,
            modes: default_modes(),
            static_correction: true,
        }
    }
}

impl BridgeParams {
    /// A slave configuration with these parameters as its `[bridge]` table
    /// (for programs that build bridges from typed parameters).
    #[must_use]
    pub fn config(&self, monitors_m: Vec<f64>, lane_offset_m: f64) -> interfaces::BridgeConfig {
        interfaces::BridgeConfig {
            tables: [(
                "bridge".to_owned(),
                serde_json::to_value(self).expect("parameters serialise"),
            )]
            .into(),
            base_dir: None,
            monitors_m,
            lane_offset_m,
            quasi_static: false,
            points: Vec::new(),
        }
    }

    /// Total length, m.
    #[must_use]
    pub fn length_m(&self) -> f64 {
        self.spans.iter().sum()
    }

    /// Range checks; empty when valid.
    #[must_use]
    pub fn validate(&self) -> Vec<ParamError> {
        let mut c = Checker::new("bridge");
        c.count("spans", self.spans.len(), 1, 50);
        for (i, &s) in self.spans.iter().enumerate() {
            c.range(&format!("spans[{i}]"), s, 0.5, 5000.0, false, "m");
        }
        match self.model {
            BridgeKind::Beam => {
                c.positive("flexural_rigidity", self.flexural_rigidity, "N·m²");
                c.positive("mass_per_length", self.mass_per_length, "kg/m");
            }
            BridgeKind::Grillage => match &self.grillage {
                Some(g) => c.extend(g.validate(self.spans.len(), self.length_m())),
                None => c.fail(
                    "grillage",
                    "missing".into(),
                    "model = \"grillage\" needs a [bridge.grillage] table".into(),
                ),
            },
            BridgeKind::BoxGirder => match &self.box_girder {
                Some(b) => c.extend(b.validate(self.spans.len() + 1)),
                None => c.fail(
                    "box_girder",
                    "missing".into(),
                    "model = \"box-girder\" needs a [bridge.box_girder] table".into(),
                ),
            },
            BridgeKind::SlabOnGirder => match &self.slab_on_girder {
                Some(g) => c.extend(g.validate(self.length_m(), self.spans.len() + 1)),
                None => c.fail(
                    "slab_on_girder",
                    "missing".into(),
                    "model = \"slab-on-girder\" needs a [bridge.slab_on_girder] table".into(),
                ),
            },
            BridgeKind::ImportedModes => {
                if self.modal_file.is_none() {
                    c.fail(
                        "modal_file",
                        "missing".into(),
                        "model = \"imported-modes\" needs `modal_file` (a .json or .csv modal model)".into(),
                    );
                }
                if self.solver != BridgeSolver::Modal {
                    c.fail(
                        "solver",
                        format!("{:?}", self.solver).to_lowercase(),
                        "an imported modal model can only be integrated by `modal`".into(),
                    );
                }
            }
        }
        if self.model != BridgeKind::Grillage && self.grillage.is_some() {
            c.fail(
                "grillage",
                "given".into(),
                "[bridge.grillage] is only read with model = \"grillage\"".into(),
            );
        }
        for (given, key, model) in [
            (
                self.box_girder.is_some(),
                "box_girder",
                BridgeKind::BoxGirder,
            ),
            (
                self.slab_on_girder.is_some(),
                "slab_on_girder",
                BridgeKind::SlabOnGirder,
            ),
        ] {
            if given && self.model != model {
                c.fail(
                    key,
                    "given".into(),
                    format!(
                        "[bridge.{key}] is only read with model = \"{}\"",
                        key.replace('_', "-")
                    ),
                );
            }
        }
        if let Some(sh) = &self.shell {
            if !self.model.is_shell() {
                c.fail(
                    "shell",
                    "given".into(),
                    "[bridge.shell] is only read with the shell models (box-girder, slab-on-girder)".into(),
                );
            }
            let mut sc = Checker::new("bridge");
            sh.check(&mut sc);
            c.extend(sc.finish());
        }
        c.range(
            "damping_ratio",
            self.damping_ratio,
            0.0,
            1.0,
            true,
            "fraction of critical",
        );
        c.count("elements_per_span", self.elements_per_span, 1, 2000);
        let nodes = self.spans.len() * self.elements_per_span + 1;
        let dofs = match (&self.model, &self.grillage) {
            (BridgeKind::Grillage, Some(g)) => 6 * nodes * g.girders.len().max(1),
            _ => 2 * nodes,
        };
        if dofs > 8000 && !self.model.is_shell() {
            c.fail(
                "elements_per_span",
                format!("{}", self.elements_per_span),
                format!("the model would have {dofs} DOFs; at most 8000 (dense solver)"),
            );
        }
        let free = dofs.saturating_sub(self.spans.len() + 1);
        if self.model != BridgeKind::ImportedModes && !self.model.is_shell() {
            c.count("modes", self.modes, 1, free.max(1));
        }
        c.finish()
    }
}
