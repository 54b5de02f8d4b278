//! The tables of the shell deck models: `[bridge.box_girder]` (`model =
//! "box-girder"`) and `[bridge.slab_on_girder]` (`model = "slab-on-girder"`),
//! and `[bridge.shell]`, the mesh and eigen-solver keys both share.
//!
//! Every length is in metres, measured on the mid-surfaces of the plates:
//! the deck slab's mid-surface is the reference plane (z = 0), lateral
//! offsets are positive to the left of the direction of travel.

use interfaces::{Checker, ParamError};
use serde::{Deserialize, Serialize};

use crate::grillage::params::{CrossBeamParams, SectionParams};

fn default_element_size() -> f64 {
    0.5
}
fn default_max_frequency() -> f64 {
    60.0
}
fn default_concrete_e() -> f64 {
    3.45e10
}
fn default_concrete_nu() -> f64 {
    0.2
}
fn default_concrete_rho() -> f64 {
    2600.0
}
fn default_max_modes() -> usize {
    400
}
fn default_max_factor_gb() -> f64 {
    4.0
}

/// `[bridge.shell]`: mesh and solver keys of every shell deck model.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ShellMeshParams {
    /// Target element size, m (default 0.5): elements are at most this long,
    /// with nodes on every web, girder and deck edge line.
    #[serde(default = "default_element_size")]
    pub element_size_m: f64,
    /// Modal solver: every mode below this frequency, Hz (default 60), at
    /// most `max_modes`; the static correction carries the rest.
    #[serde(default = "default_max_frequency")]
    pub max_frequency_hz: f64,
    /// Modal solver: the most modes kept (default 400).
    #[serde(default = "default_max_modes")]
    pub max_modes: usize,
    /// The largest sparse factor allowed, GB (default 4): refused with the
    /// estimate before factorising.
    #[serde(default = "default_max_factor_gb")]
    pub max_factor_gb: f64,
    /// How a contact point's force reaches the slab: `patch-pressure`
    /// (default: uniformly over the patch cell the point stands for, 3 × 3
    /// Gauss points; the deck answers the cell's mean motion) or `points`
    /// (at the point, by the element's shape functions). A single-point
    /// contact has no cell and loads its point either way. A point load
    /// crossing elements has nodal loads with kinks at every element edge,
    /// which excite the slab's local modes at multiples of v/h; the pressure
    /// over a cell smooths them.
    #[serde(default)]
    pub wheel_load: WheelLoad,
    /// Apply the tyres' lateral and longitudinal forces on the slab's top
    /// face and answer its horizontal motion and rotation: `true`, `false`
    /// (vertical components only), default on a curved deck and off on a
    /// straight one. Where they are on, the modal solver's static correction
    /// also covers the deck nodes' in-plane DOFs and rotations (5 × the
    /// influence columns), which makes a crossing ≈ 2.6 × slower; on a
    /// straight deck a straight-running truck's horizontal forces are its
    /// rolling resistance, whose effect on the IMs is below 1e-3
    /// (docs/shell-decks.md).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub horizontal_wheel_forces: Option<bool>,
}

/// How wheel contact forces are applied to a shell deck.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum WheelLoad {
    /// Each contact point's force at the point.
    Points,
    /// Each contact point's force as a uniform pressure over its patch cell
    /// (a tyre's contact pressure).
    #[default]
    PatchPressure,
}

impl Default for ShellMeshParams {
    fn default() -> Self {
        Self {
            element_size_m: default_element_size(),
            max_frequency_hz: default_max_frequency(),
            max_modes: default_max_modes(),
            max_factor_gb: default_max_factor_gb(),
            wheel_load: WheelLoad::default(),
            horizontal_wheel_forces: None,
        }
    }
}

impl ShellMeshParams {
    /// Range checks.
    pub fn check(&self, c: &mut Checker) {
        c.range(
            "shell.element_size_m",
            self.element_size_m,
            0.02,
            10.0,
            false,
            "m",
        );
        c.range(
            "shell.max_frequency_hz",
            self.max_frequency_hz,
            0.1,
            1000.0,
            false,
            "Hz",
        );
        c.count("shell.max_modes", self.max_modes, 1, 5000);
        c.range(
            "shell.max_factor_gb",
            self.max_factor_gb,
            0.001,
            1000.0,
            false,
            "GB",
        );
    }
}

/// Concrete (or any isotropic) material of the plates.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Material {
    /// Young's modulus, Pa (default 3.45e10, C50 concrete).
    #[serde(default = "default_concrete_e")]
    pub e_pa: f64,
    /// Poisson's ratio (default 0.2).
    #[serde(default = "default_concrete_nu")]
    pub poisson: f64,
    /// Density, kg/m³ (default 2600, reinforced concrete).
    #[serde(default = "default_concrete_rho")]
    pub density_kgpm3: f64,
}

impl Default for Material {
    fn default() -> Self {
        Self {
            e_pa: default_concrete_e(),
            poisson: default_concrete_nu(),
            density_kgpm3: default_concrete_rho(),
        }
    }
}

impl Material {
    fn check(&self, c: &mut Checker, key: &str) {
        c.positive(&format!("{key}.e_pa"), self.e_pa, "Pa");
        c.range(&format!("{key}.poisson"), self.poisson, 0.0, 0.5, true, "-");
        c.positive(&format!("{key}.density_kgpm3"), self.density_kgpm3, "kg/m³");
    }
}

/// `[bridge.box_girder]`: a single-cell box girder of constant section.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BoxGirderParams {
    /// Overall deck width, m (cantilever tip to tip).
    pub deck_width_m: f64,
    /// Overall depth, m (top of the deck slab to the soffit).
    pub depth_m: f64,
    /// Distance between the web centrelines at the deck slab's mid-surface, m.
    pub web_spacing_top_m: f64,
    /// Distance between the web centrelines at the bottom slab's
    /// mid-surface, m (default: `web_spacing_top_m`, vertical webs).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub web_spacing_bottom_m: Option<f64>,
    /// Deck slab (and cantilevers) thickness, m.
    pub top_slab_thickness_m: f64,
    /// Bottom slab thickness, m.
    pub bottom_slab_thickness_m: f64,
    /// Web thickness, m (normal to the web).
    pub web_thickness_m: f64,
    /// Diaphragm thickness at every support, m (default 0.8).
    #[serde(default = "default_diaphragm")]
    pub diaphragm_thickness_m: f64,
    /// Plate material.
    #[serde(default)]
    pub material: Material,
    /// Surfacing and other non-structural mass on the deck, kg/m².
    #[serde(default)]
    pub surfacing_kgpm2: f64,
    /// Line mass of each barrier at the deck edges, kg/m.
    #[serde(default)]
    pub barrier_kgpm: f64,
    /// Horizontal radius of the reference line, m (absent = straight; centre
    /// on the left).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub radius_m: Option<f64>,
    /// The support line (0-based, left to right) whose right-web bearing
    /// holds the deck longitudinally (default 0, the left abutment; e.g. 1
    /// for the first pier of a continuous girder).
    #[serde(default)]
    pub fixed_bearing_support: usize,
    /// Where that longitudinal restraint acts: `bearing` (default: the
    /// bearing under the right web, at the bottom slab — the real layout,
    /// which couples the deck's longitudinal motion with its bending) or
    /// `centroid` (the right web at the section's centroid height, a node
    /// row added there — beam theory's idealisation, no such coupling).
    #[serde(default)]
    pub longitudinal_restraint: LongitudinalRestraint,
}

/// Where a box girder's longitudinal restraint acts.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum LongitudinalRestraint {
    /// At the bearing, under the web at the bottom slab.
    #[default]
    Bearing,
    /// On the web at the section's centroid height.
    Centroid,
}

/// `fixed_bearing_support` must name one of the `supports` lines.
fn check_fixed_bearing(c: &mut Checker, line: usize, supports: usize) {
    if line >= supports {
        c.fail(
            "fixed_bearing_support",
            line.to_string(),
            format!(
                "a support line 0 … {} (left to right; bridge.spans has {} spans)",
                supports.saturating_sub(1),
                supports.saturating_sub(1)
            ),
        );
    }
}

fn default_diaphragm() -> f64 {
    0.8
}

impl BoxGirderParams {
    /// Web spacing at the bottom slab, m.
    #[must_use]
    pub fn web_spacing_bottom(&self) -> f64 {
        self.web_spacing_bottom_m.unwrap_or(self.web_spacing_top_m)
    }

    /// Depth between the deck and the bottom slab mid-surfaces, m.
    #[must_use]
    pub fn web_height(&self) -> f64 {
        self.depth_m - 0.5 * (self.top_slab_thickness_m + self.bottom_slab_thickness_m)
    }

    /// Range checks (`supports`: the number of support lines, spans + 1).
    #[must_use]
    pub fn validate(&self, supports: usize) -> Vec<ParamError> {
        let mut c = Checker::new("bridge.box_girder");
        check_fixed_bearing(&mut c, self.fixed_bearing_support, supports);
        c.range("deck_width_m", self.deck_width_m, 1.0, 60.0, false, "m");
        c.range("depth_m", self.depth_m, 0.3, 20.0, false, "m");
        c.range(
            "web_spacing_top_m",
            self.web_spacing_top_m,
            0.5,
            self.deck_width_m,
            false,
            "m, at most deck_width_m",
        );
        c.range(
            "web_spacing_bottom_m",
            self.web_spacing_bottom(),
            0.3,
            self.deck_width_m,
            false,
            "m",
        );
        for (k, v) in [
            ("top_slab_thickness_m", self.top_slab_thickness_m),
            ("bottom_slab_thickness_m", self.bottom_slab_thickness_m),
            ("web_thickness_m", self.web_thickness_m),
            ("diaphragm_thickness_m", self.diaphragm_thickness_m),
        ] {
            c.range(k, v, 0.02, 3.0, false, "m");
        }
        if self.web_height() <= 0.2 {
            c.fail(
                "depth_m",
                interfaces::validation::number(self.depth_m),
                "must exceed the two slab half-thicknesses by 0.2 m".into(),
            );
        }
        self.material.check(&mut c, "material");
        c.non_negative("surfacing_kgpm2", self.surfacing_kgpm2, "kg/m²");
        c.non_negative("barrier_kgpm", self.barrier_kgpm, "kg/m");
        if let Some(r) = self.radius_m {
            c.range("radius_m", r, 5.0 * self.deck_width_m, 1e6, false, "m");
        }
        c.finish()
    }
}

/// One girder of a slab-on-girder deck.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ShellGirderParams {
    /// Lateral offset of the girder line, m (positive left).
    pub offset_m: f64,
    /// Depth of the girder section's centroid below the slab's mid-surface,
    /// m (rigid links: the composite action).
    pub centroid_below_slab_m: f64,
    /// The girder's own section, without the slab (mass per length: the
    /// girder alone; the slab's is the shells').
    pub section: SectionParams,
}

/// `[bridge.slab_on_girder]`: a shell deck slab on eccentric frame girders.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SlabOnGirderParams {
    /// Deck width, m.
    pub deck_width_m: f64,
    /// Slab thickness, m.
    pub slab_thickness_m: f64,
    /// Slab material.
    #[serde(default)]
    pub material: Material,
    /// Girders.
    pub girders: Vec<ShellGirderParams>,
    /// Cross-beams (diaphragms) as frame members between the girders at
    /// their centroids.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cross_beams: Option<CrossBeamParams>,
    /// Surfacing and other non-structural mass on the deck, kg/m².
    #[serde(default)]
    pub surfacing_kgpm2: f64,
    /// Line mass of each barrier at the deck edges, kg/m.
    #[serde(default)]
    pub barrier_kgpm: f64,
    /// Horizontal radius of the reference line, m (absent = straight).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub radius_m: Option<f64>,
    /// The support line (0-based, left to right) whose bearings hold the
    /// deck longitudinally (under every girder, at the slab; default 0, the
    /// left abutment).
    #[serde(default)]
    pub fixed_bearing_support: usize,
}

impl SlabOnGirderParams {
    /// Girder offsets ascending.
    #[must_use]
    pub fn sorted_girders(&self) -> Vec<&ShellGirderParams> {
        let mut g: Vec<_> = self.girders.iter().collect();
        g.sort_by(|a, b| a.offset_m.total_cmp(&b.offset_m));
        g
    }

    /// Range checks.
    #[must_use]
    pub fn validate(&self, length_m: f64, supports: usize) -> Vec<ParamError> {
        let mut c = Checker::new("bridge.slab_on_girder");
        check_fixed_bearing(&mut c, self.fixed_bearing_support, supports);
        c.range("deck_width_m", self.deck_width_m, 1.0, 60.0, false, "m");
        c.range(
            "slab_thickness_m",
            self.slab_thickness_m,
            0.02,
            2.0,
            false,
            "m",
        );
        self.material.check(&mut c, "material");
        c.count("girders", self.girders.len(), 1, 32);
        for (i, g) in self.girders.iter().enumerate() {
            g.section
                .check(&mut c, &format!("girders[{i}].section"), true);
            c.range(
                &format!("girders[{i}].offset_m"),
                g.offset_m,
                -self.deck_width_m / 2.0,
                self.deck_width_m / 2.0,
                false,
                "m, within ±deck_width_m/2",
            );
            c.range(
                &format!("girders[{i}].centroid_below_slab_m"),
                g.centroid_below_slab_m,
                0.0,
                10.0,
                false,
                "m",
            );
        }
        let o: Vec<f64> = self.sorted_girders().iter().map(|g| g.offset_m).collect();
        for w in o.windows(2) {
            if w[1] - w[0] < 0.1 {
                c.fail(
                    "girders",
                    format!("offsets {} and {}", w[0], w[1]),
                    "girder offsets must differ by at least 0.1 m".into(),
                );
            }
        }
        if let Some(x) = &self.cross_beams {
            x.section.check(&mut c, "cross_beams.section", true);
            match (x.count, x.stations_m.is_empty()) {
                (Some(n), true) => c.count("cross_beams.count", n, 2, 1000),
                (None, false) => {
                    for (i, &s) in x.stations_m.iter().enumerate() {
                        c.range(
                            &format!("cross_beams.stations_m[{i}]"),
                            s,
                            0.0,
                            length_m,
                            false,
                            "m",
                        );
                    }
                }
                _ => c.fail(
                    "cross_beams",
                    "count and stations_m".into(),
                    "give exactly one of `count` or `stations_m`".into(),
                ),
            }
        }
        c.non_negative("surfacing_kgpm2", self.surfacing_kgpm2, "kg/m²");
        c.non_negative("barrier_kgpm", self.barrier_kgpm, "kg/m");
        if let Some(r) = self.radius_m {
            c.range("radius_m", r, 5.0 * self.deck_width_m, 1e6, false, "m");
        }
        c.finish()
    }
}
