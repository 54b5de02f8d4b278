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

use std::f64::consts::PI;
use std::path::Path;

use interfaces::{ProfileKind, RoadParams, TrackCorrelation};
use rand_chacha::rand_core::{RngCore, SeedableRng};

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

/// A harmonic-superposition random profile (two tracks).
#[derive(Clone, Debug, PartialEq)]
pub struct HarmonicProfile {
    /// Spatial frequencies nᵢ, cycle/m.
    pub n: Vec<f64>,
    /// Amplitudes √(2 Gd(nᵢ) Δn), m.
    pub amplitude: Vec<f64>,
    /// Left-track phases θᵢ.
    pub phase: Vec<f64>,
    /// Right track as `(weight, phase)` pairs per harmonic: the right track is
    /// `Σ aᵢ [cᵢ cos(ψ + θᵢ) + sᵢ cos(ψ + φᵢ)]`.
    pub right: Vec<(f64, f64, f64)>,
}

fn unit(rng: &mut rand_chacha::ChaCha8Rng) -> f64 {
    (rng.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
}

impl HarmonicProfile {
    /// Builds the harmonics of a random profile from `[road]` parameters.
    pub fn new(p: &RoadParams) -> Result<Self, RoadError> {
        let (gd0, n0) = p.psd_reference().ok_or_else(|| {
            RoadError::Invalid("an iso8608 profile needs `class` or `gd_n0`".into())
        })?;
        let [n1, n2] = p.band;
        let count = p.harmonics;
        let dn = (n2 - n1) / count as f64;
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(p.seed);
        let n: Vec<f64> = (0..count).map(|i| n1 + (i as f64 + 0.5) * dn).collect();
        let amplitude: Vec<f64> = n
            .iter()
            .map(|&ni| (2.0 * gd0 * libm::pow(ni / n0, -p.waviness) * dn).sqrt())
            .collect();
        let phase: Vec<f64> = (0..count).map(|_| 2.0 * PI * unit(&mut rng)).collect();
        let second: Vec<f64> = (0..count).map(|_| 2.0 * PI * unit(&mut rng)).collect();
        let d = p.track_distance.unwrap_or(1.8);
        let right = (0..count)
            .map(|i| match p.tracks {
                TrackCorrelation::Identical => (1.0, 0.0, second[i]),
                TrackCorrelation::Independent => (0.0, 1.0, second[i]),
                TrackCorrelation::Coherent => {
                    let g = libm::exp(-p.coherence_p * n[i] * d);
                    (g, (1.0 - g * g).max(0.0).sqrt(), second[i])
                }
            })
            .collect();
        Ok(Self {
            n,
            amplitude,
            phase,
            right,
        })
    }

    /// Elevation and slope at `x` on `track`, by direct summation (reference path).
    #[must_use]
    pub fn evaluate(&self, x: f64, track: usize) -> (f64, f64) {
        let (mut r, mut s) = (0.0, 0.0);
        for i in 0..self.n.len() {
            let w = 2.0 * PI * self.n[i];
            let psi = w * x;
            let a = self.amplitude[i];
            let (c1, c2) = if track == 0 {
                (1.0, 0.0)
            } else {
                (self.right[i].0, self.right[i].1)
            };
            let t1 = psi + self.phase[i];
            r += a * c1 * libm::cos(t1);
            s -= a * c1 * w * libm::sin(t1);
            if c2 != 0.0 {
                let t2 = psi + self.right[i].2;
                r += a * c2 * libm::cos(t2);
                s -= a * c2 * w * libm::sin(t2);
            }
        }
        (r, s)
    }

    /// Values and slopes of both tracks on the grid `x₀ + k·dx`, `k < len`, by a
    /// rotation recurrence per harmonic (one complex multiply per point).
    #[must_use]
    pub fn sample(&self, x0: f64, dx: f64, len: usize) -> [(Vec<f64>, Vec<f64>); 2] {
        let mut out = [
            (vec![0.0; len], vec![0.0; len]),
            (vec![0.0; len], vec![0.0; len]),
        ];
        // Re-anchor the recurrence every block to keep round-off at ~1e-15.
        const BLOCK: usize = 512;
        for i in 0..self.n.len() {
            let w = 2.0 * PI * self.n[i];
            let a = self.amplitude[i];
            let (cr, sr) = (libm::cos(w * dx), libm::sin(w * dx));
            let sets: [(f64, f64, usize); 3] = [
                (self.phase[i], 1.0, 0),
                (self.phase[i], self.right[i].0, 1),
                (self.right[i].2, self.right[i].1, 1),
            ];
            for &(ph, weight, track) in &sets {
                if weight == 0.0 {
                    continue;
                }
                let (vals, slopes) = &mut out[track];
                let mut k0 = 0;
                while k0 < len {
                    let t = w * (x0 + k0 as f64 * dx) + ph;
                    let (mut c, mut s) = (libm::cos(t), libm::sin(t));
                    for k in k0..(k0 + BLOCK).min(len) {
                        vals[k] += a * weight * c;
                        slopes[k] -= a * weight * w * s;
                        let c2 = c * cr - s * sr;
                        s = s * cr + c * sr;
                        c = c2;
                    }
                    k0 += BLOCK;
                }
            }
        }
        out
    }

    /// Mean-square elevation of one track implied by the harmonics, m².
    #[must_use]
    pub fn variance(&self) -> f64 {
        self.amplitude.iter().map(|a| a * a / 2.0).sum()
    }
}

/// A profile precomputed on a uniform grid and interpolated by cubic Hermite
/// polynomials from exact values and slopes; outside the grid it falls back
/// to direct summation.
#[derive(Clone, Debug)]
pub struct GriddedProfile {
    x0: f64,
    dx: f64,
    tracks: [(Vec<f64>, Vec<f64>); 2],
    exact: HarmonicProfile,
}

impl GriddedProfile {
    /// Precomputes `profile` over `[x_min, x_max]` at spacing `dx`.
    #[must_use]
    pub fn new(profile: HarmonicProfile, x_min: f64, x_max: f64, dx: f64) -> Self {
        let len = (((x_max - x_min) / dx).ceil() as usize + 2).max(2);
        let tracks = profile.sample(x_min, dx, len);
        Self {
            x0: x_min,
            dx,
            tracks,
            exact: profile,
        }
    }
}

impl Road for GriddedProfile {
    fn elevation_and_slope(&self, x_m: f64, y_m: f64) -> (f64, f64) {
        let track = track_of(y_m);
        let (vals, slopes) = &self.tracks[track];
        let u = (x_m - self.x0) / self.dx;
        if u.is_nan() || u < 0.0 || u >= (vals.len() - 1) as f64 {
            return self.exact.evaluate(x_m, track);
        }
        let k = u as usize;
        let t = u - k as f64;
        let (p0, p1) = (vals[k], vals[k + 1]);
        let (m0, m1) = (slopes[k] * self.dx, slopes[k + 1] * self.dx);
        let t2 = t * t;
        let t3 = t2 * t;
        let r = (2.0 * t3 - 3.0 * t2 + 1.0) * p0
            + (t3 - 2.0 * t2 + t) * m0
            + (-2.0 * t3 + 3.0 * t2) * p1
            + (t3 - t2) * m1;
        let dr = ((6.0 * t2 - 6.0 * t) * p0
            + (3.0 * t2 - 4.0 * t + 1.0) * m0
            + (-6.0 * t2 + 6.0 * t) * p1
            + (3.0 * t2 - 2.0 * t) * m1)
            / self.dx;
        (r, dr)
    }
}

impl Road for HarmonicProfile {
    fn elevation_and_slope(&self, x_m: f64, y_m: f64) -> (f64, f64) {
        self.evaluate(x_m, track_of(y_m))
    }
}

/// A measured profile: piecewise-linear between the given points.
#[derive(Clone, Debug, PartialEq)]
pub struct MeasuredProfile {
    /// Stations, m, strictly increasing.
    pub x: Vec<f64>,
    /// Elevations per track (the right track equals the left one if the file has one column).
    pub tracks: [Vec<f64>; 2],
}

impl MeasuredProfile {
    /// Parses CSV text `x_m,left_m[,right_m]` (a header line and `#` comments are skipped).
    pub fn parse(text: &str, name: &str) -> Result<Self, RoadError> {
        let err = |message: String| RoadError::File {
            path: name.to_owned(),
            message,
        };
        let mut x = Vec::new();
        let mut l = Vec::new();
        let mut r = Vec::new();
        let mut columns = None;
        for (lineno, line) in text.lines().enumerate() {
            let line = line.trim();
            if line.is_empty() || line.starts_with('#') {
                continue;
            }
            let fields: Vec<&str> = line.split(',').map(str::trim).collect();
            let nums: Result<Vec<f64>, _> = fields.iter().map(|f| f.parse::<f64>()).collect();
            let Ok(nums) = nums else {
                if x.is_empty() {
                    continue; // header
                }
                return Err(err(format!(
                    "line {}: not a number in `{line}`",
                    lineno + 1
                )));
            };
            if !(2..=3).contains(&nums.len()) {
                return Err(err(format!(
                    "line {}: expected x_m,left_m[,right_m], found {} columns",
                    lineno + 1,
                    nums.len()
                )));
            }
            if *columns.get_or_insert(nums.len()) != nums.len() {
                return Err(err(format!("line {}: column count changes", lineno + 1)));
            }
            if nums.iter().any(|v| !v.is_finite()) {
                return Err(err(format!("line {}: non-finite value", lineno + 1)));
            }
            if let Some(&last) = x.last() {
                if nums[0] <= last {
                    return Err(err(format!(
                        "line {}: x_m must increase strictly ({} after {last})",
                        lineno + 1,
                        nums[0]
                    )));
                }
            }
            x.push(nums[0]);
            l.push(nums[1]);
            r.push(*nums.get(2).unwrap_or(&nums[1]));
        }
        if x.len() < 2 {
            return Err(err("needs at least two rows of x_m,left_m[,right_m]".into()));
        }
        Ok(Self { x, tracks: [l, r] })
    }

    /// Reads and parses a CSV file.
    pub fn read(path: &Path) -> Result<Self, RoadError> {
        let name = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|e| RoadError::File {
            path: name.clone(),
            message: e.to_string(),
        })?;
        Self::parse(&text, &name)
    }

    /// Moving-average tyre-envelope filter of length `len` m: each station's
    /// elevation becomes the mean of the piecewise-linear profile over
    /// `[x − len/2, x + len/2]` (clipped at the ends).
    #[must_use]
    pub fn enveloped(&self, len: f64) -> Self {
        if len <= 0.0 {
            return self.clone();
        }
        let n = self.x.len();
        let mut tracks = [Vec::with_capacity(n), Vec::with_capacity(n)];
        for t in 0..2 {
            // Cumulative trapezoid integral at the stations.
            let y = &self.tracks[t];
            let mut cum = vec![0.0; n];
            for k in 1..n {
                cum[k] = cum[k - 1] + 0.5 * (y[k] + y[k - 1]) * (self.x[k] - self.x[k - 1]);
            }
            let integral = |xq: f64| -> f64 {
                let xq = xq.clamp(self.x[0], self.x[n - 1]);
                let k = self.x.partition_point(|&v| v <= xq).clamp(1, n - 1) - 1;
                let h = xq - self.x[k];
                let slope = (y[k + 1] - y[k]) / (self.x[k + 1] - self.x[k]);
                cum[k] + y[k] * h + 0.5 * slope * h * h
            };
            for k in 0..n {
                let a = (self.x[k] - len / 2.0).max(self.x[0]);
                let b = (self.x[k] + len / 2.0).min(self.x[n - 1]);
                tracks[t].push(if b > a {
                    (integral(b) - integral(a)) / (b - a)
                } else {
                    y[k]
                });
            }
        }
        Self {
            x: self.x.clone(),
            tracks,
        }
    }
}

impl Road for MeasuredProfile {
    fn elevation_and_slope(&self, x_m: f64, y_m: f64) -> (f64, f64) {
        let y = &self.tracks[track_of(y_m)];
        let n = self.x.len();
        let k = self.x.partition_point(|&v| v <= x_m).clamp(1, n - 1) - 1;
        let slope = (y[k + 1] - y[k]) / (self.x[k + 1] - self.x[k]);
        // Beyond the ends the profile is held at the end value (checked to
        // cover the path when the road is built).
        if x_m <= self.x[0] {
            return (y[0], 0.0);
        }
        if x_m >= self.x[n - 1] {
            return (y[n - 1], 0.0);
        }
        (y[k] + slope * (x_m - self.x[k]), slope)
    }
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
            Ok(Box::new(GriddedProfile::new(
                h,
                path[0] - margin,
                path[1] + margin,
                p.grid_spacing,
            )))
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
