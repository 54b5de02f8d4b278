//! The `[road]` table: the deck (and approach) surface profile.

use interfaces::{Checker, ParamError};
use serde::{Deserialize, Serialize};

/// Kind of road profile.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ProfileKind {
    /// r(x) = 0.
    #[default]
    Smooth,
    /// Random profile from the ISO 8608 / GB/T 7031 displacement PSD.
    Iso8608,
    /// Measured profile read from a CSV file.
    File,
}

/// How a random profile's harmonic sum is evaluated on the run's grid.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Synthesis {
    /// Inverse FFT of the harmonics (O(M log M)); the grid spacing is
    /// adjusted down from `grid_spacing` to fit the FFT. Same harmonics,
    /// phases and spectrum as `harmonic`; values equal to round-off.
    #[default]
    Fft,
    /// Direct summation of every harmonic at every grid point (the reference).
    Harmonic,
}

/// How the right wheel track relates to the left one.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum TrackCorrelation {
    /// Both tracks carry the same profile.
    #[default]
    Identical,
    /// Independent random phases.
    Independent,
    /// Partially correlated with the exponential coherence γ(n) = exp(−p n D).
    Coherent,
}

fn default_n0() -> Option<f64> {
    None
}
fn default_waviness() -> f64 {
    2.0
}
fn default_band() -> [f64; 2] {
    [0.011, 2.83]
}
fn default_harmonics() -> usize {
    2000
}
fn default_coherence_p() -> f64 {
    1.0
}
fn default_grid() -> f64 {
    0.02
}

/// `[road]`: the deck (and approach) surface profile.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RoadParams {
    /// `smooth` | `iso8608` | `file`.
    #[serde(default)]
    pub profile: ProfileKind,
    /// ISO 8608 class `A`…`H` (Gd(n₀) = 16·4^k ×10⁻⁶ m³ at n₀ = 0.1 cycle/m), or
    /// `very-good` | `good` | `average` | `poor` (5, 20, 80, 256 ×10⁻⁶ m³/cycle at
    /// n₀ = 1/(2π) cycle/m, Wang & Huang 1992).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub class: Option<String>,
    /// Explicit Gd(n₀), m³ (overrides the class value).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub gd_n0: Option<f64>,
    /// Reference spatial frequency n₀, cycle/m (default 0.1, or 1/(2π) for the
    /// Wang & Huang classes).
    #[serde(default = "default_n0", skip_serializing_if = "Option::is_none")]
    pub n0: Option<f64>,
    /// Waviness w of Gd(n) = Gd(n₀)(n/n₀)^−w.
    #[serde(default = "default_waviness")]
    pub waviness: f64,
    /// Spatial frequency band [n₁, n₂], cycle/m.
    #[serde(default = "default_band")]
    pub band: [f64; 2],
    /// Number of harmonics of the superposition.
    #[serde(default = "default_harmonics")]
    pub harmonics: usize,
    /// Seed of the random phases (ChaCha8; the same seed gives the same profile everywhere).
    #[serde(default)]
    pub seed: u64,
    /// Relation of the right wheel track to the left one.
    #[serde(default)]
    pub tracks: TrackCorrelation,
    /// Decay constant p of the exponential coherence, 1 (dimensionless).
    #[serde(default = "default_coherence_p")]
    pub coherence_p: f64,
    /// Distance between the wheel tracks for the coherence, m (default 1.8).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub track_distance: Option<f64>,
    /// Measured profile: CSV `x_m,left_m[,right_m]` (relative paths are relative to the scenario file).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub file: Option<String>,
    /// Moving-average tyre-envelope filter length for measured profiles, m (0 = off).
    #[serde(default)]
    pub envelope_length: f64,
    /// Spacing of the precomputed evaluation grid of random profiles, m
    /// (with `synthesis = "fft"`: the upper bound of the spacing used).
    #[serde(default = "default_grid")]
    pub grid_spacing: f64,
    /// `fft` (default) | `harmonic`: how the harmonic sum is evaluated on the grid.
    #[serde(default, skip_serializing_if = "is_fft")]
    pub synthesis: Synthesis,
    /// Cross-slope of the road surface, % (rise over run), positive when the
    /// surface falls toward the left (+y): the superelevation of a curve
    /// whose centre is on the left (vbi's curved decks). Vehicles with
    /// lateral dynamics feel its in-plane gravity; default 0.
    #[serde(default, skip_serializing_if = "is_zero")]
    pub cross_slope_pct: f64,
}

fn is_zero(v: &f64) -> bool {
    *v == 0.0
}

/// Largest FFT of the `fft` synthesis (2²¹ points, 4 spectra ≈ 134 MB).
pub const MAX_FFT_SIZE: usize = 1 << 21;

fn is_fft(s: &Synthesis) -> bool {
    *s == Synthesis::Fft
}

impl Default for RoadParams {
    fn default() -> Self {
        Self {
            profile: ProfileKind::Smooth,
            class: None,
            gd_n0: None,
            n0: None,
            waviness: default_waviness(),
            band: default_band(),
            harmonics: default_harmonics(),
            seed: 0,
            tracks: TrackCorrelation::Identical,
            coherence_p: default_coherence_p(),
            track_distance: None,
            file: None,
            envelope_length: 0.0,
            grid_spacing: default_grid(),
            synthesis: Synthesis::Fft,
            cross_slope_pct: 0.0,
        }
    }
}

/// ISO 8608 class letters, A (best) to H.
pub const ISO_CLASSES: [&str; 8] = ["A", "B", "C", "D", "E", "F", "G", "H"];

/// Gd(n₀) of ISO 8608 class `k` (0 = A), m³, at n₀ = 0.1 cycle/m.
#[must_use]
pub fn iso_class_gd(k: usize) -> f64 {
    16e-6 * 4f64.powi(k as i32)
}

impl RoadParams {
    /// `(Gd(n₀) m³, n₀ cycle/m)` of a random profile, from `gd_n0`/`n0` or the class.
    #[must_use]
    pub fn psd_reference(&self) -> Option<(f64, f64)> {
        let (class_gd, class_n0) = match self.class.as_deref() {
            Some(c) => {
                if let Some(k) = ISO_CLASSES.iter().position(|x| x.eq_ignore_ascii_case(c)) {
                    (Some(iso_class_gd(k)), 0.1)
                } else {
                    let wh = match c {
                        "very-good" => 5e-6,
                        "good" => 20e-6,
                        "average" => 80e-6,
                        "poor" => 256e-6,
                        _ => return None,
                    };
                    (Some(wh), 1.0 / (2.0 * std::f64::consts::PI))
                }
            }
            None => (None, 0.1),
        };
        let gd = self.gd_n0.or(class_gd)?;
        Some((gd, self.n0.unwrap_or(class_n0)))
    }

    /// Range checks; empty when valid.
    #[must_use]
    pub fn validate(&self) -> Vec<ParamError> {
        let mut c = Checker::new("road");
        c.range(
            "cross_slope_pct",
            self.cross_slope_pct,
            -20.0,
            20.0,
            false,
            "%, positive falling to the left",
        );
        if let Some(cl) = &self.class {
            let ok = ISO_CLASSES.iter().any(|x| x.eq_ignore_ascii_case(cl))
                || ["very-good", "good", "average", "poor"].contains(&cl.as_str());
            if !ok {
                c.fail(
                    "class",
                    cl.clone(),
                    "must be A…H (ISO 8608) or very-good | good | average | poor".into(),
                );
            }
        }
        match self.profile {
            ProfileKind::Smooth => {}
            ProfileKind::Iso8608 => {
                if self.gd_n0.is_none() && self.class.is_none() {
                    c.fail(
                        "class",
                        "missing".into(),
                        "an iso8608 profile needs `class` or `gd_n0`".into(),
                    );
                }
                if let Some(g) = self.gd_n0 {
                    c.range("gd_n0", g, 1e-9, 1.0, false, "m³");
                }
                if let Some(n0) = self.n0 {
                    c.range("n0", n0, 1e-3, 10.0, false, "cycle/m");
                }
                c.range("waviness", self.waviness, 0.5, 4.0, false, "1");
                c.range("band[0]", self.band[0], 1e-4, 100.0, false, "cycle/m");
                c.range("band[1]", self.band[1], 1e-4, 100.0, false, "cycle/m");
                if self.band[1] <= self.band[0] {
                    c.fail(
                        "band",
                        format!("{:?}", self.band),
                        "must be [n₁, n₂] with n₁ < n₂ (cycle/m)".into(),
                    );
                }
                c.count("harmonics", self.harmonics, 1, 100_000);
                c.range("coherence_p", self.coherence_p, 0.0, 100.0, false, "1");
                if let Some(d) = self.track_distance {
                    c.range("track_distance", d, 0.0, 10.0, false, "m");
                }
                c.range("grid_spacing", self.grid_spacing, 1e-4, 1.0, false, "m");
                if self.synthesis == Synthesis::Fft && self.band[1] > self.band[0] {
                    // FFT size M ≥ 1 / (Δn · grid_spacing), four complex spectra of M.
                    let dn = (self.band[1] - self.band[0]) / self.harmonics.max(1) as f64;
                    let m = (1.0 / (dn * self.grid_spacing)).ceil();
                    if m > MAX_FFT_SIZE as f64 {
                        c.fail(
                            "synthesis",
                            "fft".into(),
                            format!(
                                "needs an FFT of {m:.0} points (> {MAX_FFT_SIZE}) for {} harmonics at grid_spacing = {} m: use fewer harmonics, a larger grid_spacing, or synthesis = \"harmonic\"",
                                self.harmonics, self.grid_spacing
                            ),
                        );
                    }
                }
            }
            ProfileKind::File => {
                if self.file.is_none() {
                    c.fail(
                        "file",
                        "missing".into(),
                        "a file profile needs `file` (CSV x_m,left_m[,right_m])".into(),
                    );
                }
                c.range(
                    "envelope_length",
                    self.envelope_length,
                    0.0,
                    5.0,
                    false,
                    "m",
                );
            }
        }
        c.finish()
    }
}
