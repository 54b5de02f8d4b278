//! Random ISO 8608 / GB/T 7031 profiles by harmonic superposition (see the
//! [module docs](super) for the formulas), and their precomputed grid.

use std::f64::consts::PI;

use rand_chacha::rand_core::{RngCore, SeedableRng};

use super::params::{RoadParams, TrackCorrelation};
use super::{track_of, Road, RoadError};

/// Values and slopes of both wheel tracks on a grid: `[(values, slopes); 2]`.
pub type TrackSamples = [(Vec<f64>, Vec<f64>); 2];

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

    /// Values and slopes of both tracks on a grid from `x0` covering at least
    /// `length` m, by inverse FFT of the same harmonics: the grid spacing
    /// `dx ≤ dx_max` is chosen so that `Δn · dx · M = 1` for a power-of-two
    /// FFT size `M` (the harmonics `nᵢ = n₁′ + i Δn` then sit on FFT bins up
    /// to the common modulation `exp(j 2π n₁′ x)`, applied per point).
    /// Returns `(dx, [(values, slopes); 2])`. Equal to [`Self::sample`] on the
    /// same grid to round-off (see the test), at O(M log M) instead of
    /// O(N · points).
    #[must_use]
    pub fn sample_fft(&self, x0: f64, dx_max: f64, length: f64) -> (f64, TrackSamples) {
        use rustfft::num_complex::Complex;
        let count = self.n.len();
        let dn = if count > 1 {
            (self.n[count - 1] - self.n[0]) / (count - 1) as f64
        } else {
            1.0 / (length.max(dx_max) * 2.0)
        };
        let n_first = self.n.first().copied().unwrap_or(0.0);
        let needed = (1.0 / (dn * dx_max)).ceil().max(count as f64).max(2.0);
        let m = (needed as usize).next_power_of_two();
        let dx = 1.0 / (dn * m as f64);
        let len = ((length / dx).ceil() as usize + 1).max(2);
        // Coefficients per track: values Σ cᵢ e^{j2πik/M}, slopes need Σ i cᵢ e^{…}.
        let mut spectra = vec![vec![Complex::new(0.0, 0.0); m]; 4];
        for i in 0..count {
            let a = self.amplitude[i];
            let shift = 2.0 * PI * i as f64 * dn * x0;
            let (c1, c2) = (self.right[i].0, self.right[i].1);
            let left = Complex::from_polar(a, self.phase[i] + shift);
            let mut right = Complex::new(0.0, 0.0);
            if c1 != 0.0 {
                right += Complex::from_polar(a * c1, self.phase[i] + shift);
            }
            if c2 != 0.0 {
                right += Complex::from_polar(a * c2, self.right[i].2 + shift);
            }
            spectra[0][i] = left;
            spectra[1][i] = left * i as f64;
            spectra[2][i] = right;
            spectra[3][i] = right * i as f64;
        }
        // The scalar planner: the same bits on every x86/ARM machine for a given
        // build (no run-time choice between SIMD kernels). One per thread, so a
        // sweep's runs reuse the plan and its twiddles (planning was a fifth
        // of the synthesis); a plan depends on its length only.
        thread_local! {
            static PLANNER: std::cell::RefCell<rustfft::FftPlannerScalar<f64>> =
                std::cell::RefCell::new(rustfft::FftPlannerScalar::new());
        }
        let fft = PLANNER.with(|p| p.borrow_mut().plan_fft_inverse(m));
        for s in &mut spectra {
            fft.process(s);
        }
        let mut out = [
            (vec![0.0; len], vec![0.0; len]),
            (vec![0.0; len], vec![0.0; len]),
        ];
        let w0 = 2.0 * PI * n_first;
        let wd = 2.0 * PI * dn;
        for k in 0..len {
            let x = x0 + k as f64 * dx;
            let t = w0 * x;
            let e = Complex::new(libm::cos(t), libm::sin(t));
            let b = k % m;
            for track in 0..2 {
                let s = spectra[2 * track][b];
                let ti = spectra[2 * track + 1][b];
                out[track].0[k] = (e * s).re;
                // d/dx Re[e^{j(w₀ + i wd) x} …] = Re[j e (w₀ S + wd T)].
                out[track].1[k] = -(e * (s * w0 + ti * wd)).im;
            }
        }
        (dx, out)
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
    /// Per track, `[value, slope]` at each grid point: a lookup reads two
    /// neighbouring points, 32 contiguous bytes (one cache line mostly),
    /// where separate value and slope arrays cost two — and a sweep's batch
    /// interleaves 16 runs' roads, so those lines are seldom still cached.
    nodes: [Vec<[f64; 2]>; 2],
    exact: HarmonicProfile,
}

/// `(values, slopes)` of a track as `[value, slope]` pairs.
fn interleave(tracks: TrackSamples) -> [Vec<[f64; 2]>; 2] {
    tracks.map(|(values, slopes)| {
        values
            .into_iter()
            .zip(slopes)
            .map(|(v, s)| [v, s])
            .collect()
    })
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
            nodes: interleave(tracks),
            exact: profile,
        }
    }
}

impl GriddedProfile {
    /// Precomputes `profile` over `[x_min, x_max]` by FFT synthesis
    /// ([`HarmonicProfile::sample_fft`]) at a spacing `≤ dx_max`.
    #[must_use]
    pub fn new_fft(profile: HarmonicProfile, x_min: f64, x_max: f64, dx_max: f64) -> Self {
        let (dx, tracks) = profile.sample_fft(x_min, dx_max, x_max - x_min + dx_max);
        Self {
            x0: x_min,
            dx,
            nodes: interleave(tracks),
            exact: profile,
        }
    }

    /// The grid spacing, m.
    #[must_use]
    pub fn spacing(&self) -> f64 {
        self.dx
    }
}

impl Road for GriddedProfile {
    fn elevation_and_slope(&self, x_m: f64, y_m: f64) -> (f64, f64) {
        let track = track_of(y_m);
        let nodes = &self.nodes[track];
        let u = (x_m - self.x0) / self.dx;
        if u.is_nan() || u < 0.0 || u >= (nodes.len() - 1) as f64 {
            return self.exact.evaluate(x_m, track);
        }
        let k = u as usize;
        let t = u - k as f64;
        let ([p0, s0], [p1, s1]) = (nodes[k], nodes[k + 1]);
        let (m0, m1) = (s0 * self.dx, s1 * self.dx);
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
