//! Modal deck models: natural frequencies, modal damping and mass-normalised
//! mode shapes sampled on a deck grid — computed by vbi's own grillage or
//! shell decks, or imported from ANSYS, ABAQUS, SAP2000, OpenSees … and
//! written back out.
//!
//! # File layouts
//!
//! Shapes are **mass-normalised** (`φᵀ M φ = 1`, so a vertical component is in
//! m/√kg), sampled at the nodes of a structured deck grid: girder (or deck)
//! **lines** at lateral offsets (m, positive left, right to left) × common
//! **stations** along the reference line (m from the left end). Components per
//! node: `w` vertical (up positive), optionally `twist` (rotation about the
//! line's tangent = ∂w/∂y) and `rot_n` (rotation about the horizontal normal;
//! the slope along the line is −rot_n). Missing rotations are estimated from
//! the neighbouring nodes (central differences), which is what a w-only export
//! from a shell model gives.
//!
//! **Surface strains** (optional, any subset of the four, each for every mode
//! or for none): the normal strains of the deck plate in deck directions at
//! its faces, per node — `strain_longitudinal_top`,
//! `strain_longitudinal_bottom` (along the reference line's tangent),
//! `strain_transverse_top`, `strain_transverse_bottom` (across, along the left
//! normal). **Tension positive**; *top* is the face on the upward side of the
//! plate's mid-surface (`z = +t/2`), *bottom* the other (`z = −t/2`): the
//! quantities and surfaces of a shell deck's output points. They are the
//! strains of the mass-normalised shape — strain per unit modal coordinate,
//! in 1/(m·√kg) — so a plate in bending has `ε_top = −(t/2) ∂²φ/∂x²` and
//! `ε_bottom = +(t/2) ∂²φ/∂x²` (φ up positive; `y` for the transverse ones).
//! Output points `strain_longitudinal` / `strain_transverse` on an imported
//! deck superpose them (bilinear on the grid cell); with no stiffness matrix
//! in the file there is **no static (residual-flexibility) correction**: the
//! truncated modes' quasi-static part of a local strain is missing, and the
//! file must hold enough modes for the strain wanted.
//!
//! **JSON** (`.json`):
//! ```json
//! { "format": "vbi-modal-deck/1", "source": "…", "radius_m": null,
//!   "stations_m": [0.0, 1.25, …], "offsets_m": [-3.0, 3.0], "supports_m": [0.0, 50.0],
//!   "modes": [ { "frequency_hz": 1.83, "damping_ratio": 0.01,
//!                "w": [ line 0 at every station, then line 1, … ],
//!                "twist": [ … ], "rot_n": [ … ],
//!                "strain_longitudinal_top": [ … ], "strain_longitudinal_bottom": [ … ],
//!                "strain_transverse_top": [ … ], "strain_transverse_bottom": [ … ] } ] }
//! ```
//! **CSV** (`.csv`), one row per mode and node, header required, `#` comments:
//! `mode,frequency_hz,damping_ratio,offset_m,station_m,w[,twist,rot_n]`, then
//! optionally any of the strain columns (by header name; a strain column holds
//! a value in every row). Unknown or repeated columns are refused (a misspelt
//! strain column would otherwise vanish). `damping_ratio` may be empty: the
//! scenario's `bridge.damping_ratio` is used. A `# radius_m = R` comment line
//! gives a curved reference line and `# supports_m = 0 35 70` the support
//! stations.
//!
//! The strains are an optional extension of `vbi-modal-deck/1`: files
//! without them are unchanged (written and read as before), so the tag stays.
//! A vbi older than the strains refuses a JSON file that has them (unknown
//! field) and ignores the CSV columns — neither can report strain points.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::deck::{DeckGrid, ROT_N, TWIST, W};

/// Format tag of the JSON layout.
pub const FORMAT: &str = "vbi-modal-deck/1";

/// A modal deck model.
#[derive(Clone, Debug, PartialEq)]
pub struct ModalDeck {
    /// Deck grid the shapes are sampled on.
    pub grid: DeckGrid,
    /// Support stations, m (informational).
    pub supports_m: Vec<f64>,
    /// Natural frequencies, Hz, ascending.
    pub frequencies_hz: Vec<f64>,
    /// Modal damping ratios (`None` = use the scenario's).
    pub damping: Vec<Option<f64>>,
    /// Per mode: nodal quantities (node · 3 + {W, TWIST, ROT_N}).
    pub shapes: Vec<Vec<f64>>,
    /// Modal deck-surface strains, by [`StrainComponent`] (`[c as usize]`):
    /// per mode the nodal values (node order as `w`: line 0 at every
    /// station, then line 1, …), strain per unit modal coordinate, 1/(m·√kg);
    /// `None` where the model does not carry the component.
    pub strains: [Option<Vec<Vec<f64>>>; 4],
    /// Free text (where the modes came from).
    pub source: String,
}

/// A deck-surface strain component a modal model may carry at its nodes:
/// the normal strain in a deck direction at the top or bottom face of the
/// deck plate, tension positive — the quantities `strain_longitudinal` and
/// `strain_transverse` of a shell deck's output points at `surface = "top"`
/// or `"bottom"`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum StrainComponent {
    /// `strain_longitudinal_top`: along the reference line's tangent, top face.
    LongitudinalTop = 0,
    /// `strain_longitudinal_bottom`: along the tangent, bottom face.
    LongitudinalBottom = 1,
    /// `strain_transverse_top`: across the deck (the left normal), top face.
    TransverseTop = 2,
    /// `strain_transverse_bottom`: across the deck, bottom face.
    TransverseBottom = 3,
}

impl StrainComponent {
    /// Every component, in the order of [`ModalDeck::strains`] and of the
    /// written columns.
    pub const ALL: [Self; 4] = [
        Self::LongitudinalTop,
        Self::LongitudinalBottom,
        Self::TransverseTop,
        Self::TransverseBottom,
    ];

    /// Its JSON key and CSV column.
    #[must_use]
    pub fn key(self) -> &'static str {
        match self {
            Self::LongitudinalTop => "strain_longitudinal_top",
            Self::LongitudinalBottom => "strain_longitudinal_bottom",
            Self::TransverseTop => "strain_transverse_top",
            Self::TransverseBottom => "strain_transverse_bottom",
        }
    }

    /// The component of an output point's `quantity` at a `surface` (`top`
    /// or `bottom`); `None` for anything else.
    #[must_use]
    pub fn of(quantity: &str, surface: &str) -> Option<Self> {
        Some(match (quantity, surface) {
            ("strain_longitudinal", "top") => Self::LongitudinalTop,
            ("strain_longitudinal", "bottom") => Self::LongitudinalBottom,
            ("strain_transverse", "top") => Self::TransverseTop,
            ("strain_transverse", "bottom") => Self::TransverseBottom,
            _ => return None,
        })
    }
}

impl ModalDeck {
    /// The strain components the model carries.
    #[must_use]
    pub fn strain_components(&self) -> Vec<StrainComponent> {
        StrainComponent::ALL
            .into_iter()
            .filter(|c| self.strains[*c as usize].is_some())
            .collect()
    }
}

/// Why a modal model file could not be read.
#[derive(thiserror::Error, Debug)]
pub enum ImportError {
    /// I/O.
    #[error("cannot read modal model `{path}`: {source}")]
    Read {
        /// The file.
        path: PathBuf,
        /// The error.
        source: std::io::Error,
    },
    /// Malformed content.
    #[error("modal model `{path}`: {message}")]
    Invalid {
        /// The file.
        path: PathBuf,
        /// What is wrong (names the field, row or mode).
        message: String,
    },
}

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct JsonMode {
    frequency_hz: f64,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    damping_ratio: Option<f64>,
    w: Vec<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    twist: Option<Vec<f64>>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    rot_n: Option<Vec<f64>>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    strain_longitudinal_top: Option<Vec<f64>>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    strain_longitudinal_bottom: Option<Vec<f64>>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    strain_transverse_top: Option<Vec<f64>>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    strain_transverse_bottom: Option<Vec<f64>>,
}

impl JsonMode {
    /// The strain arrays, in [`StrainComponent::ALL`] order.
    fn strains(&self) -> [&Option<Vec<f64>>; 4] {
        [
            &self.strain_longitudinal_top,
            &self.strain_longitudinal_bottom,
            &self.strain_transverse_top,
            &self.strain_transverse_bottom,
        ]
    }
}

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct JsonDeck {
    format: String,
    #[serde(default)]
    source: String,
    #[serde(default)]
    radius_m: Option<f64>,
    stations_m: Vec<f64>,
    offsets_m: Vec<f64>,
    #[serde(default)]
    supports_m: Vec<f64>,
    modes: Vec<JsonMode>,
}

impl ModalDeck {
    /// Reads a `.json` or `.csv` modal model.
    pub fn read(path: &Path) -> Result<Self, ImportError> {
        let text = std::fs::read_to_string(path).map_err(|source| ImportError::Read {
            path: path.to_owned(),
            source,
        })?;
        let bad = |message: String| ImportError::Invalid {
            path: path.to_owned(),
            message,
        };
        let is_csv = path
            .extension()
            .is_some_and(|e| e.eq_ignore_ascii_case("csv"));
        let deck = if is_csv {
            parse_csv(&text).map_err(bad)?
        } else {
            let j: JsonDeck = serde_json::from_str(&text).map_err(|e| bad(e.to_string()))?;
            from_json(j).map_err(bad)?
        };
        deck.check().map_err(|m| ImportError::Invalid {
            path: path.to_owned(),
            message: m,
        })?;
        Ok(deck)
    }

    /// Writes the model as JSON (`.json`) or CSV (any other extension).
    /// Numbers are written in Rust's shortest round-trip form, so reading the
    /// file back gives the same bits.
    pub fn write(&self, path: &Path) -> std::io::Result<()> {
        let is_json = path
            .extension()
            .is_some_and(|e| e.eq_ignore_ascii_case("json"));
        let text = if is_json {
            let n = self.grid.nodes();
            let pick = |s: &[f64], q: usize| (0..n).map(|i| s[3 * i + q]).collect::<Vec<_>>();
            let j = JsonDeck {
                format: FORMAT.into(),
                source: self.source.clone(),
                radius_m: self.grid.radius_m,
                stations_m: self.grid.stations_m.clone(),
                offsets_m: self.grid.offsets_m.clone(),
                supports_m: self.supports_m.clone(),
                modes: self
                    .shapes
                    .iter()
                    .enumerate()
                    .map(|(j, s)| {
                        let strain = |c: StrainComponent| {
                            self.strains[c as usize].as_ref().map(|v| v[j].clone())
                        };
                        JsonMode {
                            frequency_hz: self.frequencies_hz[j],
                            damping_ratio: self.damping[j],
                            w: pick(s, W),
                            twist: Some(pick(s, TWIST)),
                            rot_n: Some(pick(s, ROT_N)),
                            strain_longitudinal_top: strain(StrainComponent::LongitudinalTop),
                            strain_longitudinal_bottom: strain(StrainComponent::LongitudinalBottom),
                            strain_transverse_top: strain(StrainComponent::TransverseTop),
                            strain_transverse_bottom: strain(StrainComponent::TransverseBottom),
                        }
                    })
                    .collect(),
            };
            serde_json::to_string_pretty(&j).expect("serialisable")
        } else {
            use std::fmt::Write as _;
            let mut t = String::new();
            let _ = writeln!(t, "# {FORMAT} (CSV layout); {}", self.source);
            if let Some(r) = self.grid.radius_m {
                let _ = writeln!(t, "# radius_m = {r:?}");
            }
            if !self.supports_m.is_empty() {
                let s: Vec<String> = self.supports_m.iter().map(|x| format!("{x:?}")).collect();
                let _ = writeln!(t, "# supports_m = {}", s.join(" "));
            }
            t.push_str("mode,frequency_hz,damping_ratio,offset_m,station_m,w,twist,rot_n");
            let strains = self.strain_components();
            for c in &strains {
                t.push(',');
                t.push_str(c.key());
            }
            t.push('\n');
            let ns = self.grid.stations_m.len();
            for (j, s) in self.shapes.iter().enumerate() {
                let d = self.damping[j]
                    .map(|d| format!("{d:?}"))
                    .unwrap_or_default();
                for (g, &y) in self.grid.offsets_m.iter().enumerate() {
                    for (k, &st) in self.grid.stations_m.iter().enumerate() {
                        let n = g * ns + k;
                        let _ = write!(
                            t,
                            "{},{:?},{},{:?},{:?},{:?},{:?},{:?}",
                            j + 1,
                            self.frequencies_hz[j],
                            d,
                            y,
                            st,
                            s[3 * n + W],
                            s[3 * n + TWIST],
                            s[3 * n + ROT_N]
                        );
                        for &c in &strains {
                            let v = self.strains[c as usize].as_ref().expect("present")[j][n];
                            let _ = write!(t, ",{v:?}");
                        }
                        t.push('\n');
                    }
                }
            }
            t
        };
        std::fs::write(path, text)
    }

    fn check(&self) -> Result<(), String> {
        let g = &self.grid;
        if g.stations_m.len() < 2 {
            return Err("at least two stations are needed".into());
        }
        if g.stations_m[0].abs() > 1e-9 {
            return Err(format!(
                "stations must start at 0 (the left end of the deck); first is {}",
                g.stations_m[0]
            ));
        }
        for w in g.stations_m.windows(2) {
            if w[1] <= w[0] {
                return Err(format!("stations must increase: {} then {}", w[0], w[1]));
            }
        }
        for w in g.offsets_m.windows(2) {
            if w[1] <= w[0] {
                return Err(format!(
                    "line offsets must increase: {} then {}",
                    w[0], w[1]
                ));
            }
        }
        if g.offsets_m.is_empty() {
            return Err("no deck lines".into());
        }
        if self.shapes.is_empty() {
            return Err("no modes".into());
        }
        for (j, f) in self.frequencies_hz.iter().enumerate() {
            if !(f.is_finite() && *f > 0.0) {
                return Err(format!("mode {}: frequency_hz = {f} must be > 0", j + 1));
            }
            if let Some(d) = self.damping[j] {
                if !(0.0..1.0).contains(&d) {
                    return Err(format!(
                        "mode {}: damping_ratio = {d} must be in [0, 1)",
                        j + 1
                    ));
                }
            }
            if j > 0 && *f < self.frequencies_hz[j - 1] {
                return Err(format!(
                    "modes must be in ascending frequency: mode {} ({} Hz) after {} Hz",
                    j + 1,
                    f,
                    self.frequencies_hz[j - 1]
                ));
            }
            if self.shapes[j].iter().any(|x| !x.is_finite()) {
                return Err(format!("mode {}: non-finite shape value", j + 1));
            }
        }
        for c in self.strain_components() {
            let v = self.strains[c as usize].as_ref().expect("present");
            if v.len() != self.shapes.len() || v.iter().any(|m| m.len() != g.nodes()) {
                return Err(format!(
                    "`{}`: one array of {} nodal values per mode is needed",
                    c.key(),
                    g.nodes()
                ));
            }
            if let Some(j) = v.iter().position(|m| m.iter().any(|x| !x.is_finite())) {
                return Err(format!("mode {}: non-finite `{}` value", j + 1, c.key()));
            }
        }
        if let Some(r) = g.radius_m {
            if !(r.is_finite() && r > g.offsets_m.last().copied().unwrap_or(0.0)) {
                return Err(format!(
                    "radius_m = {r} must exceed the largest line offset"
                ));
            }
        }
        Ok(())
    }
}

fn from_json(j: JsonDeck) -> Result<ModalDeck, String> {
    if j.format != FORMAT {
        return Err(format!("format = {:?}; expected {FORMAT:?}", j.format));
    }
    let grid = DeckGrid {
        stations_m: j.stations_m,
        offsets_m: j.offsets_m,
        radius_m: j.radius_m,
    };
    let n = grid.nodes();
    let mut deck = ModalDeck {
        supports_m: j.supports_m,
        frequencies_hz: Vec::new(),
        damping: Vec::new(),
        shapes: Vec::new(),
        strains: Default::default(),
        source: j.source,
        grid,
    };
    // A component is carried by every mode or by none: which, mode 1 says.
    if let Some(first) = j.modes.first() {
        for (c, v) in StrainComponent::ALL.into_iter().zip(first.strains()) {
            if v.is_some() {
                deck.strains[c as usize] = Some(Vec::with_capacity(j.modes.len()));
            }
        }
    }
    for (i, m) in j.modes.into_iter().enumerate() {
        for (c, v) in StrainComponent::ALL.into_iter().zip(m.strains()) {
            len_ok_strain(v, c.key(), i, n)?;
            match (&mut deck.strains[c as usize], v) {
                (Some(all), Some(v)) => all.push(v.clone()),
                (None, None) => {}
                (Some(_), None) => {
                    return Err(format!(
                        "mode {}: lacks `{}`, which mode 1 has (a strain component is given for every mode or for none)",
                        i + 1,
                        c.key()
                    ))
                }
                (None, Some(_)) => {
                    return Err(format!(
                        "mode {}: has `{}`, which mode 1 lacks (a strain component is given for every mode or for none)",
                        i + 1,
                        c.key()
                    ))
                }
            }
        }
        let len_ok = |v: &Option<Vec<f64>>, what: &str| match v {
            Some(v) if v.len() != n => Err(format!(
                "mode {}: `{what}` has {} values; the grid has {n} nodes (lines × stations)",
                i + 1,
                v.len()
            )),
            _ => Ok(()),
        };
        len_ok(&Some(m.w.clone()), "w")?;
        len_ok(&m.twist, "twist")?;
        len_ok(&m.rot_n, "rot_n")?;
        deck.frequencies_hz.push(m.frequency_hz);
        deck.damping.push(m.damping_ratio);
        deck.shapes.push(assemble(
            &deck.grid,
            &m.w,
            m.twist.as_deref(),
            m.rot_n.as_deref(),
        ));
    }
    Ok(deck)
}

/// Checks the length of a mode's strain array.
fn len_ok_strain(v: &Option<Vec<f64>>, what: &str, mode: usize, n: usize) -> Result<(), String> {
    match v {
        Some(v) if v.len() != n => Err(format!(
            "mode {}: `{what}` has {} values; the grid has {n} nodes (lines × stations)",
            mode + 1,
            v.len()
        )),
        _ => Ok(()),
    }
}

/// Nodal quantities from components, estimating missing rotations.
fn assemble(grid: &DeckGrid, w: &[f64], twist: Option<&[f64]>, rot_n: Option<&[f64]>) -> Vec<f64> {
    let (ng, ns) = (grid.offsets_m.len(), grid.stations_m.len());
    let mut q = vec![0.0; 3 * ng * ns];
    let diff = |x: &[f64], v: &dyn Fn(usize) -> f64, i: usize| -> f64 {
        let n = x.len();
        if n < 2 {
            return 0.0;
        }
        let (a, b) = match i {
            0 => (0, 1),
            i if i == n - 1 => (n - 2, n - 1),
            i => (i - 1, i + 1),
        };
        (v(b) - v(a)) / (x[b] - x[a])
    };
    for g in 0..ng {
        let stretch = grid.stretch(grid.offsets_m[g]);
        for k in 0..ns {
            let node = g * ns + k;
            q[3 * node + W] = w[node];
            q[3 * node + TWIST] = match twist {
                Some(t) => t[node],
                None => diff(&grid.offsets_m, &|gg| w[gg * ns + k], g),
            };
            q[3 * node + ROT_N] = match rot_n {
                Some(r) => r[node],
                // ∂w/∂ℓ = (∂w/∂s)/stretch and θn = −∂w/∂ℓ.
                None => -diff(&grid.stations_m, &|kk| w[g * ns + kk], k) / stretch,
            };
        }
    }
    q
}

/// The CSV columns besides the strain components.
const CSV_COLUMNS: [&str; 8] = [
    "mode",
    "frequency_hz",
    "damping_ratio",
    "offset_m",
    "station_m",
    "w",
    "twist",
    "rot_n",
];

fn parse_csv(text: &str) -> Result<ModalDeck, String> {
    let mut radius = None;
    let mut supports = Vec::new();
    let mut header: Option<Vec<String>> = None;
    struct Row {
        mode: usize,
        f: f64,
        d: Option<f64>,
        y: f64,
        s: f64,
        w: f64,
        t: Option<f64>,
        r: Option<f64>,
        /// Values of `strain_cols`, in their order.
        e: Vec<f64>,
    }
    let mut strain_cols: Vec<StrainComponent> = Vec::new();
    let mut rows = Vec::new();
    for (ln, line) in text.lines().enumerate() {
        let line = line.trim();
        if line.is_empty() {
            continue;
        }
        if let Some(c) = line.strip_prefix('#') {
            if let Some((k, v)) = c.split_once('=') {
                match k.trim() {
                    "radius_m" => {
                        radius = Some(v.trim().parse::<f64>().map_err(|e| {
                            format!("line {}: radius_m = {:?}: {e}", ln + 1, v.trim())
                        })?)
                    }
                    "supports_m" => {
                        supports = v
                            .split_whitespace()
                            .map(|x| x.parse::<f64>())
                            .collect::<Result<_, _>>()
                            .map_err(|e| format!("line {}: supports_m: {e}", ln + 1))?
                    }
                    _ => {}
                }
            }
            continue;
        }
        let cells: Vec<&str> = line.split(',').map(str::trim).collect();
        let Some(h) = &header else {
            let h: Vec<String> = cells.iter().map(|c| c.to_ascii_lowercase()).collect();
            for need in ["mode", "frequency_hz", "offset_m", "station_m", "w"] {
                if !h.iter().any(|c| c == need) {
                    return Err(format!(
                        "line {}: header lacks column `{need}` (needs mode, frequency_hz, damping_ratio, offset_m, station_m, w[, twist, rot_n][, strain columns])",
                        ln + 1
                    ));
                }
            }
            // A misspelt column would silently drop what it holds (a strain
            // component the points then lack): every column must be known.
            for (i, c) in h.iter().enumerate() {
                let known = CSV_COLUMNS.contains(&c.as_str())
                    || StrainComponent::ALL.iter().any(|s| s.key() == c);
                if !known {
                    return Err(format!(
                        "line {}: unknown column `{c}` (known: {}, {})",
                        ln + 1,
                        CSV_COLUMNS.join(", "),
                        StrainComponent::ALL.map(StrainComponent::key).join(", ")
                    ));
                }
                if h[..i].contains(c) {
                    return Err(format!("line {}: column `{c}` appears twice", ln + 1));
                }
            }
            strain_cols = StrainComponent::ALL
                .into_iter()
                .filter(|s| h.iter().any(|c| c == s.key()))
                .collect();
            header = Some(h);
            continue;
        };
        let col = |name: &str| h.iter().position(|c| c == name);
        let get = |name: &str| -> Result<Option<f64>, String> {
            match col(name).and_then(|i| cells.get(i)) {
                None | Some(&"") => Ok(None),
                Some(v) => v
                    .parse::<f64>()
                    .map(Some)
                    .map_err(|e| format!("line {}: `{name}` = {v:?}: {e}", ln + 1)),
            }
        };
        let req = |name: &str| -> Result<f64, String> {
            get(name)?.ok_or_else(|| format!("line {}: `{name}` is empty", ln + 1))
        };
        let mode = req("mode")?;
        if mode < 1.0 || mode.fract() != 0.0 {
            return Err(format!(
                "line {}: mode = {mode} must be an integer ≥ 1",
                ln + 1
            ));
        }
        rows.push(Row {
            mode: mode as usize,
            f: req("frequency_hz")?,
            d: get("damping_ratio")?,
            y: req("offset_m")?,
            s: req("station_m")?,
            w: req("w")?,
            t: get("twist")?,
            r: get("rot_n")?,
            // A strain column holds a value in every row (a component is
            // given at every node of every mode, or not at all).
            e: strain_cols
                .iter()
                .map(|c| {
                    get(c.key())?.ok_or_else(|| {
                        format!(
                            "line {}: `{}` is empty (a strain column needs a value in every row)",
                            ln + 1,
                            c.key()
                        )
                    })
                })
                .collect::<Result<_, _>>()?,
        });
    }
    if rows.is_empty() {
        return Err("no data rows".into());
    }
    let uniq = |mut v: Vec<f64>| {
        v.sort_by(f64::total_cmp);
        v.dedup_by(|a, b| (*a - *b).abs() <= 1e-9 * (1.0 + b.abs()));
        v
    };
    let offsets = uniq(rows.iter().map(|r| r.y).collect());
    let stations = uniq(rows.iter().map(|r| r.s).collect());
    let n_modes = rows.iter().map(|r| r.mode).max().unwrap_or(0);
    let grid = DeckGrid {
        stations_m: stations,
        offsets_m: offsets,
        radius_m: radius,
    };
    let (ng, ns) = (grid.offsets_m.len(), grid.stations_m.len());
    let find = |v: &[f64], x: f64| {
        v.iter()
            .position(|&a| (a - x).abs() <= 1e-9 * (1.0 + a.abs()))
    };
    let mut w = vec![vec![f64::NAN; ng * ns]; n_modes];
    let mut t = vec![vec![f64::NAN; ng * ns]; n_modes];
    let mut r = vec![vec![f64::NAN; ng * ns]; n_modes];
    let mut e = vec![vec![vec![f64::NAN; ng * ns]; n_modes]; strain_cols.len()];
    let mut f = vec![f64::NAN; n_modes];
    let mut d = vec![None; n_modes];
    for row in &rows {
        let g = find(&grid.offsets_m, row.y).expect("offset from the rows");
        let k = find(&grid.stations_m, row.s).expect("station from the rows");
        let m = row.mode - 1;
        if !f[m].is_nan() && f[m] != row.f {
            return Err(format!(
                "mode {}: frequency_hz differs between rows ({} and {})",
                row.mode, f[m], row.f
            ));
        }
        f[m] = row.f;
        d[m] = row.d.or(d[m]);
        let n = g * ns + k;
        if !w[m][n].is_nan() {
            return Err(format!(
                "mode {}: node (offset {}, station {}) given twice",
                row.mode, row.y, row.s
            ));
        }
        w[m][n] = row.w;
        t[m][n] = row.t.unwrap_or(f64::NAN);
        r[m][n] = row.r.unwrap_or(f64::NAN);
        for (c, v) in row.e.iter().enumerate() {
            e[c][m][n] = *v;
        }
    }
    let mut deck = ModalDeck {
        supports_m: supports,
        frequencies_hz: Vec::new(),
        damping: Vec::new(),
        shapes: Vec::new(),
        strains: Default::default(),
        source: "CSV import".into(),
        grid,
    };
    for (c, values) in strain_cols.iter().zip(e) {
        deck.strains[*c as usize] = Some(values);
    }
    for m in 0..n_modes {
        if f[m].is_nan() {
            return Err(format!(
                "mode {} has no rows (modes must be numbered 1…{n_modes})",
                m + 1
            ));
        }
        if let Some(n) = w[m].iter().position(|x| x.is_nan()) {
            return Err(format!(
                "mode {}: no row for the node at offset {} m, station {} m (every mode needs every node of the {ng} × {ns} grid)",
                m + 1,
                deck.grid.offsets_m[n / ns],
                deck.grid.stations_m[n % ns]
            ));
        }
        let all = |v: &Vec<f64>| v.iter().all(|x| !x.is_nan());
        let tw = all(&t[m]).then_some(t[m].as_slice());
        let rn = all(&r[m]).then_some(r[m].as_slice());
        deck.frequencies_hz.push(f[m]);
        deck.damping.push(d[m]);
        deck.shapes.push(assemble(&deck.grid, &w[m], tw, rn));
    }
    Ok(deck)
}

/// Converts a nodal table in **global** coordinates — what FE programs print
/// for mass-normalised modes — into a modal deck.
///
/// Input CSV (header required, `#` comments): `mode,frequency_hz,damping_ratio,x_m,y_m,uz`
/// and optionally `rx,ry` (rotations about global X and Y, rad). The deck's
/// reference line starts at the origin heading +X; with `radius_m` it is the
/// arc of that radius with the centre at (0, R) (curving left). Each node is
/// mapped to its station `s` along the reference line and its lateral offset
/// `y` (positive left); rotations are turned into the line's frame (`twist`
/// about the tangent, `rot_n` about the left normal). Nodes must lie on lines
/// of constant offset at common stations (a girder-line / deck-line mesh).
/// Surface-strain columns (`strain_longitudinal_top`, …) are passed through:
/// they must already be in the deck's directions (an FE program's strains in
/// a local coordinate system along the deck — `RSYS` in ANSYS, an
/// `*ORIENTATION` in ABAQUS).
pub fn from_global_table(text: &str, radius_m: Option<f64>) -> Result<ModalDeck, String> {
    use std::fmt::Write as _;
    let mut out = String::new();
    if let Some(r) = radius_m {
        let _ = writeln!(out, "# radius_m = {r:?}");
    }
    out.push_str("mode,frequency_hz,damping_ratio,offset_m,station_m,w,twist,rot_n");
    let mut strain_cols: Vec<StrainComponent> = Vec::new();
    let mut header: Option<Vec<String>> = None;
    for (ln, line) in text.lines().enumerate() {
        let line = line.trim();
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        let cells: Vec<&str> = line.split(',').map(str::trim).collect();
        let Some(h) = &header else {
            let h: Vec<String> = cells.iter().map(|c| c.to_ascii_lowercase()).collect();
            for need in ["mode", "frequency_hz", "x_m", "y_m", "uz"] {
                if !h.iter().any(|c| c == need) {
                    return Err(format!("line {}: header lacks column `{need}`", ln + 1));
                }
            }
            strain_cols = StrainComponent::ALL
                .into_iter()
                .filter(|c| h.iter().any(|x| x == c.key()))
                .collect();
            for c in &strain_cols {
                out.push(',');
                out.push_str(c.key());
            }
            out.push('\n');
            header = Some(h);
            continue;
        };
        let get = |name: &str| -> Result<Option<f64>, String> {
            match h.iter().position(|c| c == name).and_then(|i| cells.get(i)) {
                None | Some(&"") => Ok(None),
                Some(v) => v
                    .parse::<f64>()
                    .map(Some)
                    .map_err(|e| format!("line {}: `{name}` = {v:?}: {e}", ln + 1)),
            }
        };
        let req =
            |name: &str| get(name)?.ok_or_else(|| format!("line {}: `{name}` is empty", ln + 1));
        let (x, y) = (req("x_m")?, req("y_m")?);
        let (s, off, th) = match radius_m {
            None => (x, y, 0.0),
            Some(r) => {
                let th = x.atan2(r - y);
                (r * th, r - x.hypot(r - y), th)
            }
        };
        let (rx, ry) = (get("rx")?, get("ry")?);
        let (twist, rot_n) = match (rx, ry) {
            (Some(rx), Some(ry)) => (
                format!("{:?}", rx * th.cos() + ry * th.sin()),
                format!("{:?}", -rx * th.sin() + ry * th.cos()),
            ),
            _ => (String::new(), String::new()),
        };
        let d = get("damping_ratio")?
            .map(|d| format!("{d:?}"))
            .unwrap_or_default();
        let _ = write!(
            out,
            "{},{:?},{d},{off:?},{s:?},{:?},{twist},{rot_n}",
            req("mode")?,
            req("frequency_hz")?,
            req("uz")?
        );
        for c in &strain_cols {
            let _ = write!(out, ",{:?}", req(c.key())?);
        }
        out.push('\n');
    }
    let mut deck = parse_csv(&out)?;
    deck.source = "converted from a global nodal table".into();
    deck.check()?;
    Ok(deck)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn global_nodal_tables_convert_to_the_deck_layout() {
        // A curved deck's modes written as an FE program would (global X, Y,
        // rotations about X and Y), converted back: the same deck.
        let d = sample_with_strains();
        let r = d.grid.radius_m.unwrap();
        let mut t = String::from(
            "mode,frequency_hz,damping_ratio,x_m,y_m,uz,rx,ry,strain_longitudinal_top,strain_transverse_bottom\n",
        );
        let ns = d.grid.stations_m.len();
        for (j, shape) in d.shapes.iter().enumerate() {
            for (g, &y) in d.grid.offsets_m.iter().enumerate() {
                for (k, &s) in d.grid.stations_m.iter().enumerate() {
                    let (gx, gy) = d.grid.plan(s, y);
                    let th = s / r;
                    let n = g * ns + k;
                    let (tw, rn) = (shape[3 * n + TWIST], shape[3 * n + ROT_N]);
                    // Rotation vector = tw·t + rn·n with t = (cos, sin), n = (−sin, cos).
                    let (rx, ry) = (tw * th.cos() - rn * th.sin(), tw * th.sin() + rn * th.cos());
                    let damping = d.damping[j].map(|z| format!("{z}")).unwrap_or_default();
                    let e = |c: StrainComponent| d.strains[c as usize].as_ref().unwrap()[j][n];
                    t.push_str(&format!(
                        "{},{},{damping},{gx},{gy},{},{rx},{ry},{:?},{:?}\n",
                        j + 1,
                        d.frequencies_hz[j],
                        shape[3 * n + W],
                        e(StrainComponent::LongitudinalTop),
                        e(StrainComponent::TransverseBottom)
                    ));
                }
            }
        }
        let back = from_global_table(&t, Some(r)).unwrap();
        assert_eq!(back.grid.offsets_m.len(), d.grid.offsets_m.len());
        for (a, b) in back.grid.offsets_m.iter().zip(&d.grid.offsets_m) {
            assert!((a - b).abs() < 1e-9);
        }
        for (a, b) in back.grid.stations_m.iter().zip(&d.grid.stations_m) {
            assert!((a - b).abs() < 1e-9);
        }
        for (sa, sb) in back.shapes.iter().zip(&d.shapes) {
            for (a, b) in sa.iter().zip(sb) {
                assert!((a - b).abs() < 1e-12, "{a} vs {b}");
            }
        }
        // Strains in deck directions pass through (the nodes sorted back
        // into the deck's order).
        assert_eq!(back.strains, d.strains);
        assert!(from_global_table("mode,x_m\n", None)
            .unwrap_err()
            .contains("frequency_hz"));
    }

    fn sample() -> ModalDeck {
        let grid = DeckGrid {
            stations_m: vec![0.0, 5.0, 10.0],
            offsets_m: vec![-1.0, 1.0],
            radius_m: Some(120.0),
        };
        let n = grid.nodes();
        ModalDeck {
            supports_m: vec![0.0, 10.0],
            frequencies_hz: vec![3.0, 7.5],
            damping: vec![Some(0.02), None],
            shapes: vec![
                (0..3 * n)
                    .map(|i| (i as f64 * 0.37).sin() / 300.0)
                    .collect(),
                (0..3 * n)
                    .map(|i| (i as f64 * 0.11).cos() / 700.0)
                    .collect(),
            ],
            strains: Default::default(),
            source: "unit test".into(),
            grid,
        }
    }

    /// `sample()` with two of the four strain components (a subset).
    fn sample_with_strains() -> ModalDeck {
        let mut d = sample();
        let n = d.grid.nodes();
        let field = |a: f64| {
            (0..2)
                .map(|j| {
                    (0..n)
                        .map(|i| (a * (i + 7 * j) as f64).sin() * 1e-5 / 3.0)
                        .collect()
                })
                .collect()
        };
        d.strains[StrainComponent::LongitudinalTop as usize] = Some(field(0.71));
        d.strains[StrainComponent::TransverseBottom as usize] = Some(field(1.3));
        d
    }

    #[test]
    fn json_and_csv_round_trip_bit_for_bit() {
        let dir = std::env::temp_dir().join(format!("vbi-modal-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        for d in [sample(), sample_with_strains()] {
            for name in ["m.json", "m.csv"] {
                let p = dir.join(name);
                d.write(&p).unwrap();
                let back = ModalDeck::read(&p).unwrap();
                assert_eq!(back.grid, d.grid, "{name}");
                assert_eq!(back.frequencies_hz, d.frequencies_hz, "{name}");
                assert_eq!(back.damping, d.damping, "{name}");
                assert_eq!(back.shapes, d.shapes, "{name}");
                assert_eq!(back.strains, d.strains, "{name}");
                let text = std::fs::read_to_string(&p).unwrap();
                assert_eq!(
                    text.contains("strain_longitudinal_top"),
                    d.strains[0].is_some(),
                    "{name}: strain columns only where the model has strains"
                );
                assert!(!text.contains("strain_longitudinal_bottom"), "{name}");
            }
        }
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn malformed_files_name_the_problem() {
        let dir = std::env::temp_dir().join(format!("vbi-modal-bad-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let cases = [
            ("a.csv", "mode,frequency_hz,offset_m,station_m\n1,2,0,0\n", "lacks column `w`"),
            (
                "b.csv",
                "mode,frequency_hz,damping_ratio,offset_m,station_m,w\n1,2,,0,0,1\n1,2,,0,5,1\n2,3,,0,0,1\n",
                "no row for the node at offset 0 m, station 5 m",
            ),
            (
                "c.csv",
                "mode,frequency_hz,damping_ratio,offset_m,station_m,w\n1,2,,0,0,x\n",
                "`w` = \"x\"",
            ),
            (
                "d.json",
                r#"{"format":"vbi-modal-deck/1","stations_m":[0,5],"offsets_m":[0],"modes":[{"frequency_hz":2,"w":[1]}]}"#,
                "`w` has 1 values; the grid has 2 nodes",
            ),
            (
                "e.json",
                r#"{"format":"other","stations_m":[0,5],"offsets_m":[0],"modes":[]}"#,
                "expected \"vbi-modal-deck/1\"",
            ),
            (
                "f.csv",
                "mode,frequency_hz,damping_ratio,offset_m,station_m,w\n1,5,,0,0,1\n1,5,,0,5,1\n2,3,,0,0,1\n2,3,,0,5,1\n",
                "ascending frequency",
            ),
            (
                "g.csv",
                "mode,frequency_hz,damping_ratio,offset_m,station_m,w,strain_longitudinal_tpo\n1,2,,0,0,1,0\n",
                "unknown column `strain_longitudinal_tpo`",
            ),
            (
                "h.csv",
                "mode,frequency_hz,damping_ratio,offset_m,station_m,w,strain_transverse_top,strain_transverse_top\n1,2,,0,0,1,0,0\n",
                "column `strain_transverse_top` appears twice",
            ),
            (
                "i.csv",
                "mode,frequency_hz,damping_ratio,offset_m,station_m,w,strain_transverse_bottom\n1,2,,0,0,1,1e-6\n1,2,,0,5,1,\n",
                "line 3: `strain_transverse_bottom` is empty",
            ),
            (
                "j.json",
                r#"{"format":"vbi-modal-deck/1","stations_m":[0,5],"offsets_m":[0],"modes":[{"frequency_hz":2,"w":[0,1],"strain_transverse_top":[0,1]},{"frequency_hz":3,"w":[1,0]}]}"#,
                "mode 2: lacks `strain_transverse_top`, which mode 1 has",
            ),
            (
                "k.json",
                r#"{"format":"vbi-modal-deck/1","stations_m":[0,5],"offsets_m":[0],"modes":[{"frequency_hz":2,"w":[0,1],"strain_longitudinal_bottom":[0]}]}"#,
                "`strain_longitudinal_bottom` has 1 values; the grid has 2 nodes",
            ),
        ];
        for (name, text, expect) in cases {
            let p = dir.join(name);
            std::fs::write(&p, text).unwrap();
            let e = ModalDeck::read(&p).unwrap_err().to_string();
            assert!(e.contains(expect), "{name}: {e}");
            assert!(e.contains(name), "{name}: the error names the file: {e}");
        }
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
