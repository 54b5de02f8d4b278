//! Road (deck surface) profiles seen by the wheels.
//!
//! The vehicle partition owns the road: a profile `r(x, track)` (m, up
//! positive) and its slope `r′` enter the tyre forces with the
//! total-derivative contact velocity `v r′(x)`. A contact point with `y ≥ 0`
//! runs on the left wheel track, `y < 0` on the right one.
//!
//! Random profiles ([`HarmonicProfile`]) follow ISO 8608 / GB/T 7031:
//! `Gd(n) = Gd(n₀) (n/n₀)^−w` on the band `[n₁, n₂]`, realised by harmonic
//! superposition `r(x) = Σ √(2 Gd(nᵢ) Δn) cos(2π nᵢ x + θᵢ)` with `N` harmonics at
//! the midpoints of equal bands `Δn = (n₂ − n₁)/N` and phases θᵢ uniform on
//! [0, 2π) from ChaCha8 seeded with the scenario's `seed` (the phase of harmonic
//! i is `2π · u`, `u = (next_u64 >> 11) · 2⁻⁵³`, drawn in order i = 0…N−1 for the
//! left track, then for the second set). All arithmetic is IEEE with the
//! pure-Rust `libm`, so a seed gives the same bits on every machine.
//!
//! The right track of a `coherent` pair is built from two independent phase
//! sets θ, φ: `r_R = Σ aᵢ [γᵢ cos(ψᵢ + θᵢ) + √(1 − γᵢ²) cos(ψᵢ + φᵢ)]` with
//! `γᵢ = exp(−p nᵢ D)`, so that both tracks have the target PSD and their
//! (amplitude) coherence |S_LR| / √(S_LL S_RR) is γ(n).
//!
//! During a run the profile is evaluated at every contact point every
//! iteration; it is precomputed on a grid (values and exact slopes by a
//! rotation recurrence) and interpolated with cubic Hermite polynomials
//! ([`GriddedProfile`]) — see `grid_matches_analytic_evaluation` for the accuracy.
//! The grid is filled by inverse FFT of the harmonics (`synthesis = "fft"`,
//! the default: the harmonics sit on FFT bins up to one common modulation,
//! so the values equal the direct sum to round-off at O(M log M)), or by the
//! direct sum (`synthesis = "harmonic"`, the reference, O(N · points)).

//!
//! * [`params`] — the `[road]` table ([`RoadParams`]);
//! * [`harmonic`] — random ISO 8608 profiles by harmonic superposition, gridded;
//! * [`measured`] — measured profiles read from CSV;
//! * [`analysis`] — Welch spectra, ISO 8608 classification, profile CSV and PSD plots.

pub mod analysis;
pub mod harmonic;
pub mod measured;
pub mod params;

pub use harmonic::{GriddedProfile, HarmonicProfile};
pub use measured::MeasuredProfile;
pub use params::{iso_class_gd, ProfileKind, RoadParams, Synthesis, TrackCorrelation, ISO_CLASSES};

use std::path::Path;

/// A road surface profile.
pub trait Road: std::fmt::Debug + Send {
    /// Elevation `r` (m, up positive) and slope `dr/dx` at `(x, y)`.
    fn elevation_and_slope(&self, x_m: f64, y_m: f64) -> (f64, f64);
}

/// A perfectly smooth road.
#[derive(Clone, Copy, Debug, Default)]
pub struct Smooth;

impl Road for Smooth {
    fn elevation_and_slope(&self, _x_m: f64, _y_m: f64) -> (f64, f64) {
        (0.0, 0.0)
    }
}

/// Failure to build a road.
#[derive(thiserror::Error, Debug, Clone, PartialEq)]
pub enum RoadError {
    /// Parameters out of range.
    #[error("road: {0}")]
    Invalid(String),
    /// The measured profile file could not be used.
    #[error("road file `{path}`: {message}")]
    File {
        /// The file.
        path: String,
        /// What is wrong.
        message: String,
    },
}

/// Which wheel track a lateral position runs on (0 = left, 1 = right).
#[inline]
#[must_use]
pub fn track_of(y_m: f64) -> usize {
    usize::from(y_m < 0.0)
}

/// Builds the road of `[road]` for wheels that will cover `path = [x_min, x_max]`.
pub fn build_road(p: &RoadParams, path: [f64; 2]) -> Result<Box<dyn Road>, RoadError> {
    let errors = p.validate();
    if !errors.is_empty() {
        return Err(RoadError::Invalid(
            errors
                .iter()
                .map(ToString::to_string)
                .collect::<Vec<_>>()
                .join("; "),
        ));
    }
    match p.profile {
        ProfileKind::Smooth => Ok(Box::new(Smooth)),
        ProfileKind::Iso8608 => {
            let h = HarmonicProfile::new(p)?;
            let margin = 1.0;
            let (x0, x1) = (path[0] - margin, path[1] + margin);
            Ok(Box::new(match p.synthesis {
                Synthesis::Fft => GriddedProfile::new_fft(h, x0, x1, p.grid_spacing),
                Synthesis::Harmonic => GriddedProfile::new(h, x0, x1, p.grid_spacing),
            }))
        }
        ProfileKind::File => {
            let file = p.file.as_deref().expect("validated");
            let m = MeasuredProfile::read(Path::new(file))?.enveloped(p.envelope_length);
            let (first, last) = (m.x[0], m.x[m.x.len() - 1]);
            if path[0] < first - 1e-9 || path[1] > last + 1e-9 {
                return Err(RoadError::File {
                    path: file.to_owned(),
                    message: format!(
                        "covers x = {first} … {last} m but the wheels travel x = {:.3} … {:.3} m (approach, bridge and free vibration)",
                        path[0], path[1]
                    ),
                });
            }
            Ok(Box::new(m))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    fn class(c: &str) -> RoadParams {
        RoadParams {
            profile: ProfileKind::Iso8608,
            class: Some(c.into()),
            seed: 3,
            harmonics: 400,
            ..RoadParams::default()
        }
    }

    #[test]
    fn grid_matches_analytic_evaluation() {
        let h = HarmonicProfile::new(&class("C")).unwrap();
        let g = GriddedProfile::new(h.clone(), -50.0, 150.0, 0.02);
        let rms = h.variance().sqrt();
        let mut max_e = 0.0f64;
        let mut max_s = 0.0f64;
        for i in 0..4000 {
            let x = -49.0 + i as f64 * 0.0497;
            let (a, sa) = h.evaluate(x, 0);
            let (b, sb) = g.elevation_and_slope(x, 1.0);
            max_e = max_e.max((a - b).abs());
            max_s = max_s.max((sa - sb).abs());
        }
        // Cubic Hermite on a 2 cm grid: elevation error ~1e-6 of the RMS.
        assert!(
            max_e < 1e-5 * rms,
            "elevation error {max_e:e} vs rms {rms:e}"
        );
        assert!(
            max_s < 1e-3 * rms * 2.0 * PI * 2.83,
            "slope error {max_s:e}"
        );
    }

    #[test]
    fn fft_synthesis_equals_the_direct_sum() {
        for tracks in [
            TrackCorrelation::Identical,
            TrackCorrelation::Independent,
            TrackCorrelation::Coherent,
        ] {
            let mut p = class("D");
            p.tracks = tracks;
            p.harmonics = 2000;
            let h = HarmonicProfile::new(&p).unwrap();
            let rms = h.variance().sqrt();
            let (dx, s) = h.sample_fft(-37.3, 0.02, 900.0);
            assert!(dx <= 0.02 && dx > 0.01, "dx {dx}");
            assert!(s[0].0.len() as f64 * dx >= 900.0);
            let slope_scale = rms * 2.0 * PI * 2.83;
            for k in [0, 1, 777, 4095, 4096, 20_000, s[0].0.len() - 1] {
                let x = -37.3 + k as f64 * dx;
                for t in 0..2 {
                    let (r, dr) = h.evaluate(x, t);
                    assert!(
                        (s[t].0[k] - r).abs() < 1e-11 * rms,
                        "{tracks:?} track {t} k {k}: {} vs {r}",
                        s[t].0[k]
                    );
                    assert!(
                        (s[t].1[k] - dr).abs() < 1e-10 * slope_scale,
                        "{tracks:?} slope track {t} k {k}"
                    );
                }
            }
        }
    }

    #[test]
    fn fft_grid_matches_analytic_evaluation() {
        let h = HarmonicProfile::new(&class("C")).unwrap();
        let g = GriddedProfile::new_fft(h.clone(), -50.0, 150.0, 0.02);
        assert!(g.spacing() <= 0.02);
        let rms = h.variance().sqrt();
        for i in 0..4000 {
            let x = -49.0 + i as f64 * 0.0497;
            let (a, _) = h.evaluate(x, 0);
            let (b, _) = g.elevation_and_slope(x, 1.0);
            assert!((a - b).abs() < 1e-5 * rms, "x {x}: {a} vs {b}");
        }
    }

    #[test]
    fn same_seed_same_bits_other_seed_other_profile() {
        let a = HarmonicProfile::new(&class("B"))
            .unwrap()
            .sample(0.0, 0.1, 500);
        let b = HarmonicProfile::new(&class("B"))
            .unwrap()
            .sample(0.0, 0.1, 500);
        assert!(a[0]
            .0
            .iter()
            .zip(&b[0].0)
            .all(|(x, y)| x.to_bits() == y.to_bits()));
        let mut other = class("B");
        other.seed = 4;
        let c = HarmonicProfile::new(&other).unwrap().sample(0.0, 0.1, 500);
        assert!(a[0].0.iter().zip(&c[0].0).any(|(x, y)| x != y));
    }

    #[test]
    fn sample_recurrence_equals_direct_sum() {
        let mut p = class("D");
        p.tracks = TrackCorrelation::Coherent;
        let h = HarmonicProfile::new(&p).unwrap();
        let s = h.sample(-10.0, 0.05, 3000);
        for k in [0, 1, 511, 512, 1777, 2999] {
            let x = -10.0 + k as f64 * 0.05;
            for t in 0..2 {
                let (r, dr) = h.evaluate(x, t);
                assert!((s[t].0[k] - r).abs() < 1e-12, "track {t} k {k}");
                assert!((s[t].1[k] - dr).abs() < 1e-10, "slope track {t} k {k}");
            }
        }
    }

    #[test]
    fn measured_csv_parses_interpolates_and_filters() {
        let m = MeasuredProfile::parse("x_m,left_m\n0,0\n1,0.01\n2,0\n", "t.csv").unwrap();
        assert_eq!(m.elevation_and_slope(0.5, 0.0), (0.005, 0.01));
        assert_eq!(m.elevation_and_slope(1.5, -1.0), (0.005, -0.01));
        let f = m.enveloped(1.0);
        // Mean of the triangle over [0.5, 1.5] = 0.0075.
        assert!((f.tracks[0][1] - 0.0075).abs() < 1e-12);
        let e = MeasuredProfile::parse("0,0\n0,1\n", "bad.csv").unwrap_err();
        assert!(
            e.to_string().contains("bad.csv") && e.to_string().contains("increase"),
            "{e}"
        );
    }
}
